"""Reshaped tables: a study's tidy CSV (or results.json list) turned into the rows and columns a reader
needs — pivots, filters, sorting and excerpts of long tables. Reshapes only: every number shown is a
cell of the source (or the smallest/largest of such cells); nothing is computed from physics.

A view takes the source frame (``None`` when the CSV is absent) and results.json, and returns a
:class:`View` (the reshaped frame, the spec to render it with and remarks for under the table), or
``None`` when there is nothing to show.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from report.latex import Latex, fmt_number, is_number, join, latex_escape
from report.registry import Column, TableSpec

L = Latex
SAVING_CYCLES = ("NEDC", "UDDS", "WLTC", "Zibo")  # the headline's columns, in this order when present


@dataclass
class View:
    """A reshaped table: render ``frame`` by ``spec``; ``remarks`` go under the table."""

    frame: pd.DataFrame
    spec: TableSpec
    remarks: list[Latex] = field(default_factory=list)


def nested_get(block, *keys):
    """``block[k1][k2]...``, or None where a level is missing or not a dict."""
    for key in keys:
        if not isinstance(block, dict):
            return None
        block = block.get(key)
    return block


def _truthy(value) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes", "on")
    return bool(value) and not (isinstance(value, float) and np.isnan(value))


def _tt(name) -> Latex:
    return join([L(r"\texttt{"), str(name), L("}")])


# ----------------------------------------------------------------------------- energy sensitivity


def sensitivity_rows(frame: pd.DataFrame | None, results: dict) -> pd.DataFrame | None:
    """The energy_sensitivity rows (motor_model, regen, cycle, single_kwh, dual_kwh, saving_pct): from
    results.json's ``energy_sensitivity`` list, else from ``tables/energy_sensitivity.csv``.

    Parameters
    ----------
    frame : pandas.DataFrame or None
        ``tables/energy_sensitivity.csv``, if read.
    results : dict
        results.json.

    Returns
    -------
    pandas.DataFrame or None
        The rows (``regen`` as bool), or ``None`` when neither source has them.
    """
    rows = results.get("energy_sensitivity")
    if isinstance(rows, list) and rows and all(isinstance(r, dict) for r in rows):
        data = pd.DataFrame(rows)
    elif frame is not None and not frame.empty:
        data = frame.copy()
    else:
        return None
    if not {"motor_model", "regen", "cycle", "saving_pct"} <= set(data.columns):
        return None
    data["regen"] = data["regen"].map(_truthy)
    data["motor_model"] = data["motor_model"].astype(str)
    data["cycle"] = data["cycle"].astype(str)
    return data


def table7_model(results: dict) -> tuple[str | None, str]:
    """The motor model Table 7 used and where that was read: results.json ``energy_comparison.motor_model``,
    else the run's configured model (``run.motor_model`` / ``run.config.motors.model``).

    Parameters
    ----------
    results : dict
        results.json.

    Returns
    -------
    tuple of (str or None, str)
        The model name (``None`` when not recorded) and the key it was read from.
    """
    model = nested_get(results, "energy_comparison", "motor_model")
    if isinstance(model, str) and model:
        return model, "results.json energy_comparison.motor_model"
    for keys in (("run", "motor_model"), ("run", "config", "motors", "model")):
        model = nested_get(results, *keys)
        if isinstance(model, str) and model:
            return model, "the configured default (results.json " + ".".join(keys) + ")"
    return None, ""


def _cycles(data: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(data["cycle"]))
    return [c for c in SAVING_CYCLES if c in present] + [c for c in present if c not in SAVING_CYCLES]


def _paper_saving(results: dict, cycle: str):
    entry = nested_get(results, "energy_comparison", cycle)
    for value in (nested_get(entry, "paper", "saving_pct"), nested_get(entry, "saving_pct_paper")):
        if is_number(value):
            return float(value)
    return None


def _regen_label(regen: bool) -> str:
    return "regen on" if regen else "regen off"


def saving_headline(frame: pd.DataFrame | None, results: dict, spec: TableSpec) -> View | None:
    """The headline: dual-vs-single saving per cycle (columns: cycle x regeneration on/off) under each
    motor model (rows), the model Table 7 used marked, and the band (lowest/highest over the models).

    Parameters
    ----------
    frame : pandas.DataFrame or None
        The source CSV (``tables/<spec.source or spec.stem>.csv``), ``None`` when absent.
    results : dict
        results.json.
    spec : TableSpec
        The registry's spec (stem, section, caption).

    Returns
    -------
    View or None
        The reshaped table, or ``None`` when there is nothing to show.
    """
    data = sensitivity_rows(frame, results)
    if data is None:
        return None
    cycles, regens = _cycles(data), [r for r in (True, False) if r in set(data["regen"])]
    models = list(dict.fromkeys(data["motor_model"]))
    saving = {(m, c, r): v for m, c, r, v in zip(data["motor_model"], data["cycle"], data["regen"],
                                                 data["saving_pct"], strict=True)}
    chosen, where = table7_model(results)
    rows = [{"block": "motor model", "model": f"{m} (Table 7)" if m == chosen else m,
             **{f"{c}|{r}": saving.get((m, c, r), np.nan) for c in cycles for r in regens}} for m in models]
    band = {"block": f"band over the {len(models)} models"}
    for extreme, fn in (("lowest", np.nanmin), ("highest", np.nanmax)):
        row = dict(band, model=extreme)
        for c in cycles:
            for r in regens:
                values = [x[f"{c}|{r}"] for x in rows[: len(models)] if is_number(x[f"{c}|{r}"])]
                row[f"{c}|{r}"] = fn(values) if values else np.nan
        rows.append(row)
    columns = [Column("model", L("Motor model"), "text")]
    for c in cycles:
        paper = _paper_saving(results, c)
        group = join([c, *((" (paper ", fmt_number(paper, ".1f"), L(r"~\%)")) if paper is not None else ())])
        columns += [Column(f"{c}|{r}", latex_escape(_regen_label(r)), "+.1f", group) for r in regens]
    remarks = [join(["Dual-motor saving, % of the single-motor energy (the paper's way: ",
                     L(r"$\Delta$SOC $\times$ nominal pack energy"), "); one row per motor model, ",
                     L(r"\texttt{param-}"), ": parametric loss model fitted to a donor map, ", L(r"\texttt{map-}"),
                     ": the donor map scaled. Band: the lowest and highest saving over the models."])]
    if chosen and chosen in models:
        remarks.append(join(["(Table 7): the model Table 7 used, ", _tt(chosen), " (", where, ")."]))
    elif chosen:
        remarks.append(join(["Table 7 used ", _tt(chosen), " (", where, "), which is not among these rows."]))
    else:
        remarks.append(latex_escape("results.json does not record the model Table 7 used."))
    spec = replace(spec, columns=tuple(columns), group_by="block", label_col="model", notes=(), hidden=())
    return View(pd.DataFrame(rows), spec, remarks)


def energy_pivot(frame: pd.DataFrame | None, results: dict, spec: TableSpec) -> View | None:
    """The sensitivity list as a model x cycle pivot of the single- and dual-motor energies, one block of
    rows per regeneration setting.

    Parameters
    ----------
    frame : pandas.DataFrame or None
        The source CSV (``tables/<spec.source or spec.stem>.csv``), ``None`` when absent.
    results : dict
        results.json.
    spec : TableSpec
        The registry's spec (stem, section, caption).

    Returns
    -------
    View or None
        The reshaped table, or ``None`` when there is nothing to show.
    """
    data = sensitivity_rows(frame, results)
    if data is None or not {"single_kwh", "dual_kwh"} <= set(data.columns):
        return None
    cycles = _cycles(data)
    models = list(dict.fromkeys(data["motor_model"]))
    chosen, _ = table7_model(results)
    rows = []
    for regen in (True, False):
        part = data[data["regen"] == regen]
        if part.empty:
            continue
        for m in models:
            sel = part[part["motor_model"] == m].set_index("cycle")
            if sel.empty:
                continue
            row = {"block": f"regeneration {'on' if regen else 'off'}",
                   "model": f"{m} (Table 7)" if m == chosen else m}
            for c in cycles:
                for key in ("single_kwh", "dual_kwh"):
                    row[f"{c}|{key}"] = sel[key].get(c, np.nan)
            rows.append(row)
    columns = [Column("model", L("Motor model"), "text")]
    for c in cycles:
        columns += [Column(f"{c}|single_kwh", L("single"), ".3f", latex_escape(f"{c} [kWh]")),
                    Column(f"{c}|dual_kwh", L("dual"), ".3f", latex_escape(f"{c} [kWh]"))]
    spec = replace(spec, columns=tuple(columns), group_by="block", label_col="model", notes=(), hidden=())
    return View(pd.DataFrame(rows), spec, [latex_escape(
        f"The savings of these energies are the headline table's. Long format: tables/{spec.stem}.csv.")])


# ----------------------------------------------------------------------------- Pareto front


def _knee(energy: np.ndarray, time: np.ndarray) -> int:
    """Index of the front point farthest from the line joining its two ends (both axes scaled to the
    front's range): where trading one objective for the other stops paying."""
    e = (energy - energy.min()) / (np.ptp(energy) or 1.0)
    t = (time - time.min()) / (np.ptp(time) or 1.0)
    a, b = int(np.argmin(energy)), int(np.argmin(time))
    d = np.array([e[b] - e[a], t[b] - t[a]])
    dist = np.abs(d[0] * (t - t[a]) - d[1] * (e - e[a])) / (np.hypot(*d) or 1.0)
    return int(np.argmax(dist))


def pareto_excerpt(frame: pd.DataFrame | None, results: dict, spec: TableSpec) -> View | None:
    """The front's two ends and its knee, then the named designs; the full front stays in the CSV.

    Parameters
    ----------
    frame : pandas.DataFrame or None
        The source CSV (``tables/<spec.source or spec.stem>.csv``), ``None`` when absent.
    results : dict
        results.json.
    spec : TableSpec
        The registry's spec (stem, section, caption).

    Returns
    -------
    View or None
        The reshaped table, or ``None`` when there is nothing to show.
    """
    if frame is None or frame.empty or not {"energy_kwh", "accel_0_100_s"} <= set(frame.columns):
        return None
    labels = frame["label"].fillna("").astype(str) if "label" in frame.columns else pd.Series("", index=frame.index)
    front_mask = labels.isin(["front", ""])
    front, named = frame[front_mask], frame[~front_mask]
    picks: list[tuple[str, int]] = []
    if len(front) >= 3:
        energy, time = front["energy_kwh"].to_numpy(float), front["accel_0_100_s"].to_numpy(float)
        for what, i in (("least energy", int(np.argmin(energy))), ("knee", _knee(energy, time)),
                        ("quickest", int(np.argmin(time)))):
            if all(i != j for _, j in picks):
                picks.append((what, i))
        shown = front.iloc[[i for _, i in picks]].copy()
        shown["label"] = [f"front: {what}" for what, _ in picks]
    else:
        shown = front.copy()
    out = pd.concat([shown, named], ignore_index=True)
    remark = (f"Shown: the front's two ends and its knee (the point farthest from the line joining the ends, both "
              f"axes scaled to the front's range) of {len(front)} front designs, and the named designs; full table: "
              f"tables/{spec.stem}.csv.")
    return View(out, spec, [latex_escape(remark)])


# ----------------------------------------------------------------------------- identification


def identification_models(frame: pd.DataFrame | None, results: dict, spec: TableSpec) -> View | None:
    """One row per motor model (the regeneration variant the identification kept), sorted by hold-out
    error; the chosen model marked.

    Parameters
    ----------
    frame : pandas.DataFrame or None
        The source CSV (``tables/<spec.source or spec.stem>.csv``), ``None`` when absent.
    results : dict
        results.json.
    spec : TableSpec
        The registry's spec (stem, section, caption).

    Returns
    -------
    View or None
        The reshaped table, or ``None`` when there is nothing to show.
    """
    if frame is None or frame.empty or "model" not in frame.columns:
        return None
    data = frame.copy()
    if "kept" in data.columns:
        data = data[data["kept"].map(_truthy)]
    if "holdout_error_pct" in data.columns:
        data = data.sort_values("holdout_error_pct", kind="stable", na_position="last")
    chosen = nested_get(results, "identification", "chosen_model")
    flags = data["chosen_model"].map(_truthy) if "chosen_model" in data.columns else data["model"].eq(chosen)
    data["model"] = [f"{m} (chosen)" if f else str(m) for m, f in zip(data["model"], flags, strict=True)]
    if "regen" in data.columns:
        data["regen"] = data["regen"].map(lambda r: "on" if _truthy(r) else "off")
    if "eligible" in data.columns:
        data["note"] = data["eligible"].map(lambda e: "" if _truthy(e) else "not a selectable motor model: "
                                            "reported beside the donors, cannot be the default")
    paper = nested_get(results, "identification", "targets", "saving_pct_paper") or {}
    columns = [Column("model", L("Motor model"), "text"), Column("regen", L("Regen."), "text", align="c"),
               Column("aux_kw", L("Aux. [kW]"), ".3f", L("Fitted")),
               Column("loss_scale", L("Loss scale"), ".3f", L("Fitted")),
               Column("fit_error_pct", L(r"Fit [\%]"), ".2f", L("RMS error")),
               Column("holdout_error_pct", L(r"Hold-out [\%]"), ".2f", L("RMS error")),
               Column("rank", L("Rank"), "int")]
    saving_cols = [c for c in data.columns if c.startswith("saving_") and c.endswith("_pct")]
    for col in saving_cols:
        cycle = col.removeprefix("saving_").removesuffix("_pct")
        ref = paper.get(cycle) if isinstance(paper, dict) else None
        header = join([cycle, *((" (", fmt_number(ref, ".1f"), ")") if is_number(ref) else ())])
        columns.append(Column(col, header, "+.1f", L(r"Predicted saving [\%] (paper)")))
    spec = replace(spec, columns=tuple(columns), notes=(("note", ""),), hidden=(), only_listed=True)
    remarks = []
    if "kept" in frame.columns and len(data) < len(frame):
        remarks.append(latex_escape(f"Each model with the regeneration setting the identification kept; both "
                                    f"settings: tables/{spec.stem}.csv."))
    return View(data.reset_index(drop=True), spec, remarks)


PREMISE_METRICS = (  # two-line group headers, about as wide as their two columns
    ("energy_share_low_eta_pct", L(r"\shortstack{Energy at\\$\eta<80\%$ [\%]}")),
    ("point_share_low_eta_pct", L(r"\shortstack{Points at\\$\eta<80\%$ [\%]}")),
    ("cycle_efficiency_pct", L(r"\shortstack{Cycle\\efficiency [\%]}")),
    ("load_rate_mean_pct", L(r"\shortstack{Load\\rate [\%]}")),
)


def identification_premise(frame: pd.DataFrame | None, results: dict, spec: TableSpec) -> View | None:
    """The premise (the paper's Figs. 7-8) as model rows: per metric the single motor beside the two dual
    motors pooled (per-motor rows stay in the CSV).

    Parameters
    ----------
    frame : pandas.DataFrame or None
        The source CSV (``tables/<spec.source or spec.stem>.csv``), ``None`` when absent.
    results : dict
        results.json.
    spec : TableSpec
        The registry's spec (stem, section, caption).

    Returns
    -------
    View or None
        The reshaped table, or ``None`` when there is nothing to show.
    """
    if frame is None or frame.empty or not {"model", "powertrain", "motor"} <= set(frame.columns):
        return None
    data = frame.copy()
    pooled = data[(data["powertrain"].astype(str) == "single") | (data["motor"].astype(str) == "all")]
    keys = ["at", "model"] if "at" in data.columns else ["model"]
    metrics = [(m, h) for m, h in PREMISE_METRICS if m in data.columns]
    rows = []
    for key, part in pooled.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(keys, key, strict=True))
        for metric, _ in metrics:
            for powertrain in ("single", "dual"):
                sel = part[part["powertrain"].astype(str) == powertrain][metric]
                row[f"{metric}|{powertrain}"] = sel.iloc[0] if len(sel) else np.nan
        rows.append(row)
    if not rows:
        return None
    out = pd.DataFrame(rows)
    if "at" in out.columns:  # one block per parameter set, in the order the study wrote them
        order = {a: i for i, a in enumerate(dict.fromkeys(out["at"]))}
        out = out.sort_values("at", key=lambda a: a.map(order), kind="stable").reset_index(drop=True)
        out["at"] = out["at"].map(lambda a: f"each model {a}")
    columns = [Column("model", L("Motor model"), "text")]
    for metric, header in metrics:
        columns += [Column(f"{metric}|single", L("single"), ".1f", header),
                    Column(f"{metric}|dual", L("dual"), ".1f", header)]
    spec = replace(spec, columns=tuple(columns), group_by="at" if "at" in out.columns else None, notes=(),
                   hidden=(), only_listed=True)
    return View(out, spec, [latex_escape(
        f"Single: the single-motor baseline; dual: MG1 and MG2 pooled. Per motor: tables/{spec.stem}.csv.")])


VIEWS: dict[str, Callable[[pd.DataFrame | None, dict, TableSpec], View | None]] = {
    "saving_headline": saving_headline,
    "energy_pivot": energy_pivot,
    "pareto_excerpt": pareto_excerpt,
    "identification_models": identification_models,
    "identification_premise": identification_premise,
}
