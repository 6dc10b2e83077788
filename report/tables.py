"""CSV table -> booktabs table (as template data): column selection, headers, number formats,
row groups and notes. Renders only; every value comes from the CSV."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from report.latex import (
    Latex,
    auto_spec,
    fmt_number,
    is_missing,
    is_number,
    label_id,
    latex_escape,
    pretty_header,
    signed_column,
)
from report.registry import Column, TableSpec

LONG_TEXT = 30  # string columns longer than this (at their longest) go to the notes of a generic table
MISS_MARK = Latex(r"\textsuperscript{\dag}")  # on the label of a row that rests on a missed trace


def miss_columns(frame: pd.DataFrame) -> list[str]:
    """The trace-miss columns of a study's table: ``trace_miss_steps`` and every ``*miss_steps`` column.

    Parameters
    ----------
    frame : DataFrame
        A study's CSV table.

    Returns
    -------
    list of str
        The numeric columns that count missed steps (steps of a simulation whose shortfall exceeds
        :data:`solvers.simulate.TRACE_MISS_RELATIVE`).
    """
    return [c for c in frame.columns if str(c).endswith("miss_steps") and pd.api.types.is_numeric_dtype(frame[c])]


def missed_rows(frame: pd.DataFrame) -> pd.Series:
    """Rows whose numbers rest on a missed trace (any trace-miss column > 0), a boolean Series."""
    cols = miss_columns(frame)
    if not cols:
        return pd.Series(False, index=frame.index)
    return (frame[cols].fillna(0) > 0).any(axis=1)


@dataclass
class RenderedTable:
    """Everything the table template needs; all strings are LaTeX."""

    stem: str
    label: Latex
    caption: Latex
    colspec: str
    columns: list[str]  # the CSV column of each rendered column
    group_header: list[tuple[Latex, int]]  # (text, span) over all columns; empty: no group row
    group_rules: list[Latex]  # \cmidrule commands under the group row
    headers: list[Latex]
    rows: list[tuple[str, list[Latex]]]  # ("row", cells) or ("group", [label])
    notes: list[tuple[str, Latex]] = field(default_factory=list)  # (letter, text)
    remarks: list[Latex] = field(default_factory=list)
    source: Latex = Latex("")
    size: Latex = Latex(r"\small")
    derived: bool = False  # reshaped by a view (report.views): its rows and columns are not the CSV's


def read_table(path: Path) -> pd.DataFrame:
    """A study's CSV table."""
    return pd.read_csv(path)


def generic_spec(stem: str, section: str, caption: Latex) -> TableSpec:
    """The spec of a table the registry does not know."""
    return TableSpec(stem, section, caption)


def _text(value) -> Latex:
    if isinstance(value, (bool, np.bool_)):
        return Latex("yes" if value else "no")
    if is_missing(value):
        return Latex("")
    if is_number(value) and float(value) == int(float(value)):
        return latex_escape(int(float(value)))
    return latex_escape(value)


def resolve_columns(frame: pd.DataFrame, spec: TableSpec) -> tuple[list[Column], list[tuple[str, str]]]:
    """The columns shown and the note columns: the spec's (those present in the CSV) and, appended,
    every other CSV column that the spec neither shows, notes nor hides."""
    present = set(frame.columns)
    columns = [c for c in (spec.columns or ()) if c.src in present]
    notes = [(c, p) for c, p in spec.notes if c in present]
    used = {c.src for c in columns} | {c for c, _ in notes} | set(spec.hidden)
    if spec.group_by:
        used.add(spec.group_by)
    for name in frame.columns:
        if name in used or spec.only_listed:
            continue
        values = frame[name]
        if pd.api.types.is_bool_dtype(values):
            columns.append(Column(name, pretty_header(name), "text", align="c"))
        elif pd.api.types.is_numeric_dtype(values):
            columns.append(Column(name, pretty_header(name), "+auto" if signed_column(name) else "auto"))
        elif values.dropna().astype(str).str.len().max() > LONG_TEXT if values.notna().any() else False:
            notes.append((name, f"{name}: "))
        else:
            columns.append(Column(name, pretty_header(name), "text"))
    return columns, notes


def _column_spec(column: Column, values: pd.Series) -> str:
    """The number format of a column (``auto`` resolved over the whole column)."""
    if column.fmt.lstrip("+") != "auto":
        return column.fmt
    return auto_spec(values.tolist(), signed=column.fmt.startswith("+"))


def _is_text(column: Column, values: pd.Series) -> bool:
    return column.fmt == "text" or not (pd.api.types.is_numeric_dtype(values) or values.map(is_number).all())


def _letters(i: int) -> str:
    out = ""
    i += 1
    while i:
        i, r = divmod(i - 1, 26)
        out = chr(ord("a") + r) + out
    return out


def _note_parts(value, prefix: str) -> list[str]:
    """A note cell as note texts: a prefixed cell is one note; an unprefixed one is split at "; " so
    that a clause shared by several rows becomes one shared note."""
    if is_missing(value):
        return []
    if prefix:
        return [f"{prefix}{value}"]
    return [part.strip() for part in str(value).split("; ") if part.strip()]


def _keep(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, str):
        return value.strip().lower() not in ("", "false", "0", "no")
    return not is_missing(value) and bool(value)


def render_table(frame: pd.DataFrame, spec: TableSpec, remarks: list[Latex] | None = None,
                 derived: bool = False) -> RenderedTable:
    """Render ``frame`` (a study's CSV, or its reshaping by a view when ``derived``) by ``spec``; ``remarks``
    go under the table."""
    remarks = list(remarks or [])
    if spec.row_filter and spec.row_filter in frame.columns:
        frame = frame[frame[spec.row_filter].map(_keep)].reset_index(drop=True)
        if frame.empty:
            remarks.append(latex_escape(f"No row has a {spec.row_filter}."))
    total = len(frame)
    if total > spec.max_rows:
        frame = frame.iloc[: spec.max_rows]
        remarks.append(latex_escape(f"First {spec.max_rows} of {total} rows; all rows are in tables/{spec.stem}.csv."))
    columns, note_cols = resolve_columns(frame, spec)
    if not columns:
        columns = [Column("(empty)", Latex("(no columns)"), "text")]
        frame = frame.assign(**{"(empty)": ""})
    text_cols = [_is_text(c, frame[c.src]) for c in columns]
    specs = [None if t else _column_spec(c, frame[c.src]) for c, t in zip(columns, text_cols, strict=True)]
    has_notes = bool(note_cols) and any(not is_missing(v) for c, _ in note_cols for v in frame[c])
    aligns = [c.align or ("l" if t else "r") for c, t in zip(columns, text_cols, strict=True)]

    notes: dict[str, str] = {}  # note text -> letter
    rows: list[tuple[str, list[Latex]]] = []
    group = object()
    missed = missed_rows(frame)
    if missed.any():
        remarks.append(Latex(MISS_MARK + latex_escape(
            f" {int(missed.sum())} of {len(frame)} rows rest on a simulation that missed the trace (the car fell "
            f"behind the cycle; steps in column {', '.join(miss_columns(frame))}): their energies cover less than "
            f"the cycle and are not comparable.")))
    for index, record in frame.iterrows():
        if spec.group_by and spec.group_by in frame.columns and record[spec.group_by] != group:
            group = record[spec.group_by]
            rows.append(("group", [_text(group)]))
        cells = [
            _text(record[c.src]) if t else fmt_number(record[c.src], s)
            for c, t, s in zip(columns, text_cols, specs, strict=True)
        ]
        if has_notes:
            letters = []
            for col, prefix in note_cols:
                for text in _note_parts(record[col], prefix):
                    letters.append(notes.setdefault(text, _letters(len(notes))))
            cells.append(Latex(",".join(letters)))
        if missed[index]:
            cells[0] = Latex(cells[0] + MISS_MARK)
        rows.append(("row", cells))

    headers = [c.header for c in columns] + ([Latex("Note")] if has_notes else [])
    n = len(headers)
    group_header, group_rules = _groups([c.group for c in columns] + ([Latex("")] if has_notes else []))
    return RenderedTable(
        stem=spec.stem,
        label=Latex("tab:" + label_id(spec.stem)),
        caption=spec.caption,
        colspec="".join(aligns) + ("l" if has_notes else ""),
        columns=[c.src for c in columns],
        group_header=group_header if any(text for text, _ in group_header) else [],
        group_rules=group_rules,
        headers=headers[:n],
        rows=rows,
        notes=[(letter, latex_escape(text)) for text, letter in notes.items()],
        remarks=remarks,
        source=latex_escape(f"tables/{spec.source or spec.stem}.csv"),
        size=Latex(r"\small" if len(rows) <= 30 else r"\footnotesize"),
        derived=derived,
    )


def _groups(groups: list[Latex]) -> tuple[list[tuple[Latex, int]], list[Latex]]:
    """Merge runs of equal group names into spans; a \\cmidrule under each named span."""
    spans: list[tuple[Latex, int]] = []
    for g in groups:
        if spans and g and spans[-1][0] == g:
            spans[-1] = (g, spans[-1][1] + 1)
        else:
            spans.append((g, 1))
    rules, start = [], 1
    for text, span in spans:
        if text:
            rules.append(Latex(f"\\cmidrule(lr){{{start}-{start + span - 1}}}"))
        start += span
    return spans, rules
