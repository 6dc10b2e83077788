"""report.tex -> report.pdf with latexmk (preferred) or pdflatex run twice, then pdflatex again while
the log asks for a rerun: no shell escape, non-interactive, halting on the first error, with a
timeout. Aux files go to a scratch folder."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

TIMEOUT_S = 180.0  # per engine call
AUX_DIR = ".latex"
MAX_EXTRA_RUNS = 3
RERUN = re.compile(r"Rerun to get|Label\(s\) may have changed")
COMMON = ["-no-shell-escape", "-interaction=nonstopmode", "-halt-on-error", "-file-line-error"]


class ReportBuildError(RuntimeError):
    """The report could not be built (LaTeX failed, timed out, or the inputs are unreadable)."""


def tex_engine() -> str | None:
    """``latexmk`` or ``pdflatex`` when on PATH, else None."""
    for name in ("latexmk", "pdflatex"):
        if shutil.which(name):
            return name
    return None


def first_error(log_text: str) -> str:
    """The first LaTeX error of a log (with its input line when given), or ''."""
    lines = log_text.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"^(?:\S+?:\d+: |! )(.*)$", line)
        if m and not line.startswith("!  ==>"):
            where = next((x for x in lines[i + 1 : i + 12] if re.match(r"^l\.\d+", x)), "")
            return m.group(0).strip() + (f" [{where.strip()}]" if where else "")
    return ""


def _commands(engine: str, tex: Path) -> list[list[str]]:
    if engine == "latexmk":
        return [["latexmk", "-norc", "-pdf", "-silent", *COMMON, f"-outdir={AUX_DIR}", tex.name]]
    one = ["pdflatex", *COMMON, f"-output-directory={AUX_DIR}", tex.name]
    return [one, one]  # twice: references and labels


def _run(cmd: list[str], folder: Path, env: dict, engine: str, tex: Path, aux_log: Path, log_out: Path,
         log: Callable[[str], None]) -> None:
    log(f"report: {' '.join(cmd)}")
    try:
        proc = subprocess.run(cmd, cwd=folder, stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              errors="replace", timeout=TIMEOUT_S, env=env, check=False)
    except subprocess.TimeoutExpired as exc:
        _keep_log(aux_log, log_out, f"{exc}\n")
        raise ReportBuildError(f"{engine} timed out after {TIMEOUT_S:.0f} s on {tex} (log: {log_out})") from exc
    if proc.returncode != 0:
        text = _keep_log(aux_log, log_out, proc.stdout + proc.stderr)
        err = first_error(text) or first_error(proc.stdout) or f"{engine} exited with code {proc.returncode}"
        raise ReportBuildError(f"LaTeX failed on {tex.name}: {err} (the .tex is kept: {tex}; log: {log_out})")


def compile_pdf(tex: Path, log: Callable[[str], None] = print, engine: str | None = None) -> tuple[Path, Path]:
    """Compile ``tex`` in its folder; returns (pdf, log). Raises :class:`ReportBuildError` with the
    first LaTeX error line; ``tex`` is kept and the LaTeX log copied next to it.

    latexmk decides on reruns from file times and sizes and can stop one run early when runs are
    fast, so the log is checked afterwards and pdflatex rerun (at most ``MAX_EXTRA_RUNS`` times)
    while LaTeX still asks for it."""
    engine = engine or tex_engine()
    if engine is None:
        raise ReportBuildError("no TeX engine (latexmk or pdflatex) on PATH")
    folder = tex.parent
    aux = folder / AUX_DIR
    aux.mkdir(exist_ok=True)
    stem = tex.stem
    aux_log, log_out = aux / f"{stem}.log", folder / f"{stem}.log"
    env = {**os.environ, "openout_any": "p", "openin_any": "p", "shell_escape": "f"}
    try:
        for cmd in _commands(engine, tex):
            _run(cmd, folder, env, engine, tex, aux_log, log_out, log)
        for _ in range(MAX_EXTRA_RUNS):
            if not (aux_log.exists() and RERUN.search(aux_log.read_text(errors="replace"))):
                break
            _run(_commands("pdflatex", tex)[0], folder, env, "pdflatex", tex, aux_log, log_out, log)
        _keep_log(aux_log, log_out, "")
        pdf = aux / f"{stem}.pdf"
        if not pdf.exists():
            raise ReportBuildError(f"{engine} wrote no PDF for {tex} (log: {log_out})")
        target = folder / f"{stem}.pdf"
        shutil.move(str(pdf), target)
    finally:
        shutil.rmtree(aux, ignore_errors=True)
    return target, log_out


def _keep_log(src: Path, dst: Path, fallback: str) -> str:
    """Copy the engine's log next to the .tex (or write ``fallback`` if there is none); its text."""
    text = src.read_text(errors="replace") if src.exists() else fallback
    dst.write_text(text)
    return text
