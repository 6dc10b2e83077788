"""Build the report from a reproduce_tables output folder: ``results.json`` and ``tables/*.csv`` in,
``figures/*.png``, ``report.tex`` and (with a TeX engine) ``report.pdf`` out.

Renders only: no solver calls, no physics. Sections appear for the studies whose data exist, so a
partial run (``--only sizing``) gives a partial report. Every string from the data reaches LaTeX
through :func:`report.latex.latex_escape` (enforced by the jinja ``finalize`` hook).
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd

from report import content
from report.compile import ReportBuildError, compile_pdf, tex_engine
from report.figures import BUILDERS, FigureDataError
from report.latex import Latex, fmt_number, is_number, join, label_id, latex_escape
from report.registry import FIGURE_ONLY, Registry, TableSpec
from report.tables import RenderedTable, generic_spec, read_table, render_table
from report.views import VIEWS

__all__ = ["ReportBuildError", "build", "render_tex"]

TEMPLATE_DIR = Path(__file__).parent / "templates"
MAIN_TEMPLATE = "report.tex.j2"
TEX_NAME = "report.tex"


def _finalize(value: Any) -> Any:
    """Every ``((( value )))`` of the templates: LaTeX as is, numbers formatted, the rest escaped."""
    if isinstance(value, Latex):
        return value
    if value is None:
        return ""
    if is_number(value) or isinstance(value, bool):
        return fmt_number(value)
    return latex_escape(value)


def make_environment(template_dir: Path | None = None) -> jinja2.Environment:
    """Jinja with LaTeX-friendly delimiters: ``((* block *))``, ``((( value )))``, ``((= comment =))``."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir or TEMPLATE_DIR)),
        block_start_string="((*", block_end_string="*))",
        variable_start_string="(((", variable_end_string=")))",
        comment_start_string="((=", comment_end_string="=))",
        trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        autoescape=False, undefined=jinja2.StrictUndefined, finalize=_finalize,
    )


def read_inputs(out_dir: Path, log: Callable[[str], None] = print,
                atlas_dir: Path | None = None) -> tuple[dict, dict[str, pd.DataFrame]]:
    """``results.json`` (``{}`` if absent) and every ``tables/*.csv`` by stem; plus, when a design atlas
    (``python -m studies.atlas``) is in ``atlas_dir`` (default ``out_dir/atlas``), its table as ``atlas`` and
    its ``atlas.json`` as ``results["atlas"]`` (optional: no atlas, no atlas figure)."""
    path = out_dir / "results.json"
    results: dict = {}
    if path.exists():
        try:
            results = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ReportBuildError(f"{path}: not valid JSON ({exc})") from exc
        if not isinstance(results, dict):
            raise ReportBuildError(f"{path}: expected a JSON object at the top level")
    else:
        log(f"report: {path} not found; building from the tables only")
    frames = {}
    for csv in sorted((out_dir / "tables").glob("*.csv")):
        try:
            frames[csv.stem] = read_table(csv)
        except pd.errors.EmptyDataError:
            frames[csv.stem] = pd.DataFrame()
        except (pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise ReportBuildError(f"{csv}: cannot read the table ({exc})") from exc
    atlas = Path(atlas_dir) if atlas_dir is not None else out_dir / "atlas"
    if (atlas / "atlas.parquet").is_file() and (atlas / "atlas.json").is_file():
        try:
            frames["atlas"] = pd.read_parquet(atlas / "atlas.parquet")
            results.setdefault("atlas", json.loads((atlas / "atlas.json").read_text()))
        except (OSError, ValueError) as exc:
            log(f"report: design atlas in {atlas} not read ({exc})")
            frames.pop("atlas", None)
    return results, frames


def _table_item(table: RenderedTable) -> dict:
    return {"kind": "table", "table": table}


def _figures(registry: Registry, frames: dict[str, pd.DataFrame], results: dict, out_dir: Path,
             log: Callable[[str], None]) -> tuple[dict[str, list[dict]], list[Path]]:
    items: dict[str, list[dict]] = {}
    written = []
    for stem, spec in registry.figures.items():
        if stem not in frames:
            continue
        data = {stem: frames[stem]} | {s: frames[s] for s in spec.also if s in frames}
        path = out_dir / "figures" / f"{stem}.png"
        try:
            BUILDERS[spec.builder](data, results, path)
        except FigureDataError as exc:
            log(f"report: figure {stem} skipped: {exc}")
            items.setdefault(spec.section, []).append(
                {"kind": "problem", "text": join(["Figure from tables/", stem, ".csv not drawn: ", str(exc), "."])})
            continue
        written.append(path)
        items.setdefault(spec.section, []).append({
            "kind": "figure", "file": Latex(f"figures/{path.name}"), "caption": spec.caption,
            "label": Latex("fig:" + label_id(stem)), "width": Latex(spec.width),
        })
    return items, written


def _render(spec: TableSpec, frames: dict[str, pd.DataFrame], results: dict) -> RenderedTable | None:
    """One registered table: the CSV ``spec.source or spec.stem`` rendered as it is, or reshaped by the
    spec's view first (a view may also read results.json); None when there is nothing to show."""
    frame = frames.get(spec.source or spec.stem)
    if not spec.view:
        return None if frame is None else render_table(frame, spec)
    view = VIEWS[spec.view](frame, results, spec)
    return None if view is None else render_table(view.frame, view.spec, view.remarks, derived=True)


def _tables(registry: Registry, frames: dict[str, pd.DataFrame], results: dict | None = None
            ) -> tuple[dict[str, list[dict]], list[dict], list[dict]]:
    """Section items, appendix items and the Summary's headline tables (each also first in its section)."""
    results = results or {}
    items: dict[str, list[dict]] = {}
    summary = []
    for spec in registry.headline_tables:
        table = _render(spec, frames, results)
        if table is None:
            continue
        summary.append(_table_item(table))
        again = copy.copy(table)
        again.label = Latex(f"{table.label}-{label_id(spec.section)}")
        again.caption = join([table.caption, " (As in the Summary.)"])
        items.setdefault(spec.section, []).append(_table_item(again) | {"headline": True})
    for spec in registry.tables.values():
        table = _render(spec, frames, results) if spec.table else None
        if table is not None:
            items.setdefault(spec.section, []).append(_table_item(table))
    appendix = []
    for stem, frame in frames.items():
        if stem in registry.tables or stem in registry.figures or stem in FIGURE_ONLY:
            continue
        caption = join(["Table ", Latex(r"\texttt{"), f"tables/{stem}.csv", Latex("}"),
                        " (not known to the report; rendered generically)."])
        spec: TableSpec = generic_spec(stem, "appendix", caption)
        appendix.append(_table_item(render_table(frame, spec)))
    return items, appendix, summary


def _run_value(value: Any) -> str:
    """A ``run`` entry of results.json as text: lists comma-separated (``none`` when empty)."""
    if isinstance(value, list):
        return ", ".join(str(v) for v in value) or "none"
    return str(value)


def context(results: dict, frames: dict[str, pd.DataFrame], out_dir: Path, log: Callable[[str], None] = print,
            registry: Registry | None = None) -> tuple[dict, list[Path]]:
    """The template context (and the figure files written)."""
    registry = registry or Registry()
    figure_items, written = _figures(registry, frames, results, out_dir, log)
    table_items, appendix, summary_tables = _tables(registry, frames, results)
    sections, missing = [], []
    for section in registry.sections:
        items = table_items.get(section.key, []) + figure_items.get(section.key, [])
        has_results = any(results.get(s) not in (None, {}, []) for s in section.studies)
        texts = content.section_text(section.key, results)
        headline_items = [i for i in items if i.get("headline")]
        if headline_items and texts:  # the section opens with its headline table, then its text
            items = headline_items + [{"kind": "text", "text": t} for t in texts] + \
                [i for i in items if not i.get("headline")]
            texts = []
        if not items and not has_results:
            missing.append(section)
            continue
        sections.append({
            "key": section.key, "label": Latex("sec:" + label_id(section.key)), "title": section.title,
            "intro": section.intro, "items": items, "notes": content.study_note(results, section.studies),
            "texts": texts,
            "no_tables": not items,
        })
    provenance, from_results = content.provenance(results)
    run_info = results.get("run") if isinstance(results.get("run"), dict) else {}
    ctx = {
        "headline": content.headline(results),
        "summary_tables": summary_tables,
        "sections": sections,
        "missing": [{"title": s.title, "run_name": s.run_name} for s in missing],
        "appendix": appendix,
        "provenance": provenance,
        "provenance_from_results": from_results,
        "run_info": [(str(k), _run_value(v)) for k, v in run_info.items()],
    }
    return ctx, written


def render_tex(out_dir: Path, log: Callable[[str], None] = print, template_dir: Path | None = None,
               atlas_dir: Path | None = None) -> list[Path]:
    """Write the figures and ``report.tex``; returns the files written (figures first)."""
    out_dir = Path(out_dir)
    results, frames = read_inputs(out_dir, log, atlas_dir)
    ctx, written = context(results, frames, out_dir, log)
    template = make_environment(template_dir or TEMPLATE_DIR).get_template(MAIN_TEMPLATE)
    tex = out_dir / TEX_NAME
    tex.write_text(template.render(**ctx))
    log(f"report: wrote {tex} ({len(ctx['sections'])} sections, {len(written)} figures)")
    return [*written, tex]


def build(out_dir: Path, pdf: bool = True, log: Callable[[str], None] = print,
          atlas_dir: Path | None = None) -> list[Path]:
    """Render ``out_dir``'s results into figures, ``report.tex`` and, when ``pdf`` and a TeX engine is
    on PATH, ``report.pdf`` (+ ``report.log``). Returns the files written. Raises
    :class:`ReportBuildError` (with the first LaTeX error line) if LaTeX fails; the .tex is kept.
    ``atlas_dir``: where a design atlas may be (default ``out_dir/atlas``)."""
    out_dir = Path(out_dir)
    written = render_tex(out_dir, log, TEMPLATE_DIR, atlas_dir)
    if not pdf:
        return written
    if tex_engine() is None:
        log("report: no TeX engine (latexmk/pdflatex) on PATH; report.pdf not built")
        return written
    pdf_path, log_path = compile_pdf(out_dir / TEX_NAME, log)
    log(f"report: wrote {pdf_path}")
    return [*written, pdf_path, log_path]
