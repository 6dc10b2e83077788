"""Text assembled from results.json: the headline, study notes, provenance. Only the studies'
numbers, formatted (and simple differences/extremes of them); no physics."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from report.latex import Latex, fmt_number, is_number, join, latex_escape
from report.registry import STATIC_PROVENANCE

NB = Latex("~")  # a non-breaking space between a number and its unit


def _get(block: Any, *keys: str) -> Any:
    """``block[k1][k2]...`` or None."""
    for key in keys:
        if not isinstance(block, dict):
            return None
        block = block.get(key)
    return block


def _n(value: Any, spec: str = "sig4") -> Latex:
    return fmt_number(value, spec)


def _paper(value: Any, spec: str = "sig4", unit: str = "") -> list[Any]:
    """`` (paper X unit)`` when the paper's value is known, else nothing."""
    return [" (paper ", _n(value, spec), *((NB, unit) if unit else ()), ")"] if is_number(value) else []


def _sizing(s: dict) -> Latex | None:
    if not is_number(s.get("p_max_kw")):
        return None
    paper = s.get("paper") or {}
    parts: list[Any] = ["Sizing: P_max = ", _n(s["p_max_kw"]), NB, "kW after rounding", *_paper(paper.get("p_max_kw"))]
    if is_number(s.get("battery_capacity_ah")):
        parts += ["; battery ", _n(s.get("battery_capacity_required_ah"), ".1f"), NB, "Ah required",
                  *_paper(paper.get("battery_capacity_required_ah")), ", ", _n(s["battery_capacity_ah"]),
                  NB, "Ah chosen", *_paper(paper.get("battery_capacity_ah"))]
    return join(parts + ["."])


def _cycle_stats(c: dict) -> Latex | None:
    public = {
        name: e for name, e in c.items()
        if isinstance(e, dict) and is_number(_get(e, "deviation", "avg_speed_kmh"))
        and not str(e.get("data", "")).startswith("stand-in")
    }
    if not public:
        return None
    worst = max(public, key=lambda n: abs(public[n]["deviation"]["avg_speed_kmh"]))
    parts: list[Any] = [
        f"Cycle statistics (Table 3): over the {len(public)} public cycles the average speed is within ",
        _n(abs(public[worst]["deviation"]["avg_speed_kmh"]), ".2f"), NB, "km/h of the paper's (largest: ", worst, ")",
    ]
    shares = {n: e["deviation"].get("band_share_pp") for n, e in public.items()}
    shares = {n: v for n, v in shares.items() if is_number(v)}
    if shares:
        w = max(shares, key=lambda n: abs(shares[n]))
        parts += [" and the speed-band share within ", _n(abs(shares[w]), ".2f"), NB, "pp (largest: ", w, ")"]
    stand_ins = sorted(n for n, e in c.items() if isinstance(e, dict) and str(e.get("data", "")).startswith("stand-in"))
    if stand_ins:
        parts += ["; the real-road rows (", ", ".join(stand_ins), ") are public stand-ins for the paper's traces"]
    return join(parts + ["."])


def _motor_matching(m: dict) -> Latex | None:
    parts: list[Any] = []
    for key, name in (("mg1", "MG1"), ("mg2", "MG2")):
        block = m.get(key)
        if not isinstance(block, dict) or not is_number(block.get("rated_power_kw")):
            continue
        paper = block.get("paper") or {}
        parts.append(join([name, " ", _n(block["rated_power_kw"]), "/", _n(block.get("peak_power_kw")),
                           NB, "kW rated/peak", *_paper_pair(paper.get("rated_power_kw"), paper.get("peak_power_kw"))]))
    if not parts:
        return None
    return join(["Motor matching: ", join(parts, sep="; "), "."])


def _paper_pair(a: Any, b: Any) -> list[Any]:
    if is_number(a) and is_number(b):
        return [" (paper ", _n(a), "/", _n(b), ")"]
    return []


def _design(d: dict) -> Latex:
    return join(["(k, i1, i0) = (", _n(d.get("k")), ", ", _n(d.get("i1")), ", ", _n(d.get("i0")), ")"])


def _transmission(t: dict) -> Latex | None:
    parts: list[Any] = []
    po, paper = t.get("paper_optimized"), _get(t, "paper", "optimized") or {}
    if isinstance(po, dict):
        parts += ["Transmission: the paper's optimised design ", _design(po), " reaches ",
                  _n(po.get("max_speed_kmh"), ".1f"), NB, "km/h", *_paper(paper.get("max_speed_kmh")), " and ",
                  _n(po.get("max_grade_pct"), ".1f"), NB, "% grade", *_paper(paper.get("max_grade_pct")),
                  " in our model"]
        if is_number(po.get("nedc_energy_kwh")):
            parts += [" and uses ", _n(po["nedc_energy_kwh"], ".3f"), NB, "kWh on NEDC",
                      *_paper(paper.get("nedc_energy_kwh"))]
    ours = t.get("optimized")
    if isinstance(ours, dict):
        parts += ["; " if parts else "Transmission: ", "our PSO's best design is ", _design(ours)]
        if is_number(ours.get("nedc_energy_kwh")):
            parts += [" with ", _n(ours["nedc_energy_kwh"], ".3f"), NB, "kWh on NEDC"]
    elif parts:
        parts += ["; our PSO has not produced a design in this build"]
    return join(parts + ["."]) if parts else None


def _energy_entries(e: dict) -> dict[str, dict]:
    return {name: v for name, v in e.items()
            if isinstance(v, dict) and is_number(v.get("saving_pct")) and is_number(v.get("single_kwh"))}


def _paper_saving(entry: dict) -> float | None:
    """The paper's saving for a cycle entry of energy_comparison, if the study carries it."""
    for value in (_get(entry, "paper", "saving_pct"), entry.get("saving_pct_paper")):
        if is_number(value):
            return float(value)
    return None


def _energy(e: dict) -> Latex | None:
    entries = _energy_entries(e)
    if not entries:
        return None
    items = []
    # the cycles the paper compares first, then the extra ones
    entries = dict(sorted(entries.items(), key=lambda kv: (_paper_saving(kv[1]) is None, kv[0])))
    for name, v in entries.items():
        paper = _paper_saving(v)
        items.append(join([name, " ", _n(v["saving_pct"], ".1f"), NB, "%", *_paper(paper, ".1f", "%")]))
    saves = [n for n, v in entries.items() if v["saving_pct"] > 0]
    loses = [n for n in entries if n not in saves]
    if not loses:
        verdict = f"The dual-motor car uses less energy than the single-motor car on all {len(entries)} cycles."
    elif not saves:
        verdict = f"The dual-motor car does not save energy on any of the {len(entries)} cycles."
    else:
        verdict = (f"The dual-motor car saves energy on {len(saves)} of {len(entries)} cycles and does not on "
                   f"{', '.join(loses)}.")
    return join(["Energy (Table 7, dual-motor saving): ", join(items, sep="; "), ". ", verdict])


def _sensitivity(rows: list, results: dict) -> Latex | None:
    """Per motor model and regeneration setting: the dual-motor saving on each cycle, whether it saves,
    and the paper's savings for comparison (energy_sensitivity rows of the energy study)."""
    rows = [r for r in rows if isinstance(r, dict) and is_number(r.get("saving_pct"))]
    if not rows:
        return None
    paper = {name: _paper_saving(v) for name, v in _energy_entries(results.get("energy_comparison") or {}).items()}
    groups: dict[tuple[str, bool], list[dict]] = {}
    for r in rows:
        groups.setdefault((str(r.get("motor_model")), bool(r.get("regen"))), []).append(r)
    items = []
    for (model, regen), group in groups.items():
        cells = join([join([g["cycle"], " ", _n(g["saving_pct"], ".1f"), NB, "%"]) for g in group], sep=", ")
        saves = sum(g["saving_pct"] > 0 for g in group)
        items.append(join([Latex(r"\texttt{"), model, Latex("}"), " (regeneration ", "on" if regen else "off",
                           "): ", cells, f"; saves on {saves} of {len(group)}"]))
    ref = join([join([n, " ", _n(v, ".1f"), NB, "%"]) for n, v in paper.items() if v is not None], sep=", ")
    return join(["Saving under each motor model: ", join(items, sep="; "), ". The paper reports ", ref, "."])


def _pso_vs_dp(p: dict) -> Latex | None:
    parts: list[Any] = []
    if is_number(p.get("design_gap_pct")):
        gap = p["design_gap_pct"]
        parts += ["the PSO's design is ", _n(abs(gap), ".2f"), NB, "% ", "below" if gap < 0 else "above",
                  " the best of the design grid"]
    if is_number(p.get("control_gap_pct")):
        parts += ["; " if parts else "", "the rule-based controller is ", _n(p["control_gap_pct"], ".2f"),
                  NB, "% above dynamic programming"]
        if is_number(p.get("rule_energy_kwh")) and is_number(p.get("dp_energy_kwh")):
            parts += [" (", _n(p["rule_energy_kwh"], ".3f"), " vs ", _n(p["dp_energy_kwh"], ".3f"), " kWh)"]
    return join(["Benchmarks: ", *parts, "."]) if parts else None


def _relaxation(r: dict) -> Latex | None:
    gaps = {n: v["gap_pct"] for n, v in r.items() if isinstance(v, dict) and is_number(v.get("gap_pct"))}
    if not gaps:
        return None
    lo, hi = min(gaps.values()), max(gaps.values())
    return join(["Relaxation: the rule-based controller is ", _n(lo, ".2f"), "-", _n(hi, ".2f"),
                 NB, f"% above the lower bound over {len(gaps)} cycle(s)."])


def _performance(p: dict) -> Latex | None:
    items = [join([name, " ", _n(v["accel_0_100_s"], ".1f"), NB, "s"]) for name, v in p.items()
             if isinstance(v, dict) and is_number(v.get("accel_0_100_s"))]
    return join(["Performance, 0-100 km/h: ", join(items, sep="; "), "."]) if items else None


def _pareto(p: Any) -> Latex | None:
    if isinstance(p, dict):
        p = p.get("points", p.get("front"))
    if not isinstance(p, list) or not p:
        return None
    return join([f"Trade-off: {len(p)} designs on the energy-acceleration front."])


HEADLINE = (
    ("sizing", _sizing), ("cycle_stats", _cycle_stats), ("motor_matching", _motor_matching),
    ("transmission", _transmission), ("energy_comparison", _energy), ("energy_sensitivity", _sensitivity),
    ("relaxation", _relaxation), ("pso_vs_dp", _pso_vs_dp), ("performance", _performance), ("pareto", _pareto),
)
_NEEDS_ALL_RESULTS = {_sensitivity}


def headline(results: dict) -> list[Latex]:
    """One sentence per study present in ``results`` (studies that give nothing usable are skipped)."""
    out = []
    for key, sentence in HEADLINE:
        block = results.get(key)
        if isinstance(block, (dict, list)) and block:
            text = sentence(block, results) if sentence in _NEEDS_ALL_RESULTS else sentence(block)
            if text:
                out.append(text)
    return out


def study_note(results: dict, studies: Iterable[str]) -> list[Latex]:
    """The ``note`` strings that the section's studies put into results.json."""
    return [latex_escape(results[s]["note"]) for s in studies
            if isinstance(results.get(s), dict) and isinstance(results[s].get("note"), str) and results[s]["note"]]


def _provenance_item(item: Any) -> Latex:
    if isinstance(item, dict):
        name = item.get("name") or item.get("source") or item.get("dataset") or ""
        rest = [f"{k}: {v}" for k, v in item.items() if k not in ("name", "source", "dataset") and v]
        return join([Latex(r"\textbf{"), name, Latex("}"), Latex(" -- " if rest else ""), "; ".join(rest)])
    return latex_escape(item)


def provenance(results: dict) -> tuple[list[Latex], bool]:
    """Data sources: from the studies' ``provenance`` entries in results.json, else the static list;
    returns (items, whether they came from results.json)."""
    items: list[Latex] = []
    for block in results.values():
        prov = block.get("provenance") if isinstance(block, dict) else None
        if isinstance(prov, dict):
            prov = [{"name": k, **(v if isinstance(v, dict) else {"what": v})} for k, v in prov.items()]
        if isinstance(prov, str):
            prov = [prov]
        for entry in prov or ():
            text = _provenance_item(entry)
            if text not in items:
                items.append(text)
    if items:
        return items, True
    return [join([Latex(r"\textbf{"), s.name, Latex("}"), Latex(" -- "), s.what,
                  *((" (licence: ", s.licence, ")") if s.licence else ())]) for s in STATIC_PROVENANCE], False
