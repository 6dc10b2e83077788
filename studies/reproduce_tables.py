"""``python -m studies.reproduce_tables``: run the studies, write results.json, the tables
(CSV), the figures and the report (LaTeX, and PDF when a TeX engine is present).

Studies run in the order of ``STUDIES``; a later study may use an earlier one's results through
the context (the PSO runs once and is shared by transmission, pso_vs_dp, performance and pareto).
The identification runs first when selected: it sets the motor model, loss scale, auxiliary load and
regeneration of every later study of the run (``ctx.config``), unless the user configured them.
"""

from __future__ import annotations

import argparse
import importlib
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from formulations.errors import InputError
from iotools.config import load_config
from report.build import build as build_report
from report.compile import ReportBuildError
from studies.common import (
    StudyContext,
    StudyOptions,
    StudyResult,
    add_config_flags,
    add_debug_flag,
    jsonable,
    run_cli,
)

STUDIES: dict[str, str] = {
    # first: its chosen motor model, loss scale, auxiliary load and regeneration become the run's configuration
    "identification": "studies.identification",
    "sizing": "studies.sizing",
    "cycle_stats": "studies.cycle_stats",
    "motor_matching": "studies.motor_matching",
    "transmission": "studies.transmission_pso",
    "energy_comparison": "studies.energy_comparison",
    "relaxation": "studies.relaxation",
    "pso_vs_dp": "studies.pso_vs_dp",
    "controller": "studies.controller",
    "performance": "studies.performance",
    "pareto": "studies.pareto",
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m studies.reproduce_tables",
        description="Rebuild every table and figure of the study (results.json, tables/*.csv, "
        "figures/*.png, report.tex and report.pdf when a TeX engine is present).",
    )
    parser.add_argument("--out", type=Path, default=Path("build"), help="output folder (default: build/)")
    parser.add_argument(
        "--only", default=None, help=f"comma-separated studies to run (of: {', '.join(STUDIES)})"
    )
    parser.add_argument("--quick", action="store_true", help="shrink PSO/DP/grid sizes (well under a minute)")
    parser.add_argument("--seed", type=int, default=None, help="seed of every stochastic step (default: config, 0)")
    parser.add_argument("--no-pdf", action="store_true", help="write report.tex but do not compile it")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_config_flags(parser)
    add_debug_flag(parser)
    return parser.parse_args(argv)


def selected_studies(only: str | None) -> list[str]:
    if only is None:
        return list(STUDIES)
    names = [n.strip() for n in only.split(",") if n.strip()]
    unknown = [n for n in names if n not in STUDIES]
    if unknown or not names:
        given = ", ".join(unknown) or "(none given)"
        raise InputError(f"--only: unknown study {given}; choose from {', '.join(STUDIES)}")
    return [n for n in STUDIES if n in names]


def run_studies(ctx: StudyContext, names: list[str], log=print) -> dict[str, StudyResult]:
    for i, name in enumerate(names, 1):
        module = importlib.import_module(STUDIES[name])
        start = time.perf_counter()
        log(f"[{i}/{len(names)}] {name} ...")
        result = module.run(ctx)
        ctx.results[name] = result
        log(f"[{i}/{len(names)}] {name}: done in {time.perf_counter() - start:.1f} s")
    return ctx.results


def write_outputs(out_dir: Path, results: dict[str, StudyResult], run_info: dict | None = None) -> list[Path]:
    """Write results.json (the studies' keys, their ``also`` keys and ``run``) and ``tables/*.csv``;
    returns the files written."""
    tables_dir = out_dir / "tables"
    tables_dir.mkdir(parents=True, exist_ok=True)
    written = []
    payload = {name: jsonable(r.results) for name, r in results.items()}
    if run_info is not None:
        payload["run"] = jsonable(run_info)
    for r in results.values():
        payload.update({key: jsonable(value) for key, value in r.also.items()})
    path = out_dir / "results.json"
    path.write_text(json.dumps(payload, indent=2, sort_keys=True, allow_nan=False) + "\n")
    written.append(path)
    for r in results.values():
        for table_name, frame in r.tables.items():
            p = tables_dir / f"{table_name}.csv"
            frame.to_csv(p, index=False, float_format="%.10g", lineterminator="\n")
            written.append(p)
    return written


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    names = selected_studies(args.only)
    config = load_config(args.config, args.set + ([f"study.seed={args.seed}"] if args.seed is not None else []))
    seed = config.get("study", "seed")
    options = StudyOptions(out_dir=args.out, quick=args.quick, seed=seed, progress=not args.no_progress)
    ctx = StudyContext(options, config=config)
    started = time.perf_counter()
    log = lambda s: print(s, file=sys.stderr)  # noqa: E731
    # Build into a temporary folder and move it into place at the end, so that a failed study leaves
    # no partial output behind. A failed LaTeX run still delivers the .tex and its log.
    args.out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".reproduce-", dir=args.out.parent))
    report_error = None
    try:
        ctx.options.out_dir = staging
        results = run_studies(ctx, names, log=log)
        run_info = {"quick": args.quick, "seed": seed, "studies": list(results), "config_files": args.config}
        written = write_outputs(staging, results, run_info)
        try:
            written += build_report(staging, pdf=not args.no_pdf, log=log, atlas_dir=args.out / "atlas")
        except ReportBuildError as exc:
            report_error = exc
        _move_into(staging, args.out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    print(f"wrote {len(written)} files to {args.out}/ in {time.perf_counter() - started:.1f} s")
    for r in results.values():
        for line in r.summary:
            print(f"  {r.name}: {line}")
    if report_error is not None:
        print(f"error: report: {report_error} (report.tex and its log are in {args.out}/)", file=sys.stderr)
        return 1
    return 0


def _move_into(staging: Path, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for item in staging.iterdir():
        target = out / item.name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        shutil.move(str(item), target)


if __name__ == "__main__":
    run_cli(main)
