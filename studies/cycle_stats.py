"""Tables 3 and 4: statistics of the typical driving cycles and of the real-road traces, ours beside
the paper's, with the deviation and a note on every known difference.

Statistics: :func:`formulations.cycle.cycle_statistics` (band share = samples with lo ≤ v < hi
over all 1 Hz samples, standstill included; average speed = distance/duration; demand power =
eq. (18) at the samples). Bands are the paper's (``paper_values()["cycle_stats"]``).

Rows beyond the paper's: ``WLTC_3b`` (the regulation class 3b, compared with the paper's WLTC
values) and ``Munich_suburban`` (a second suburban stand-in, compared with Zibo_suburban) when
:mod:`iotools.real_road` provides it. China_CITY is not public: its row keeps the paper's
values and ours stay blank. The Zibo traces are not public either: their rows use stand-ins
loaded by ``load_cycle("Zibo_urban")`` etc. through :mod:`iotools.real_road`; while that
module is missing the rows say "stand-in not available".

results.json ``cycle_stats``: one entry per cycle we could compute (DESIGN §7 keys plus
``group``, ``paper``, ``deviation``, ``data``, ``note``).
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from formulations.cycle import DriveCycle
from formulations.cycle_statistics import cycle_statistics
from formulations.errors import InputError
from formulations.vehicle import Vehicle
from iotools.cycles import load_cycle
from iotools.paths import paper_values
from iotools.real_road import REAL_ROAD_STAND_INS
from studies.common import StudyContext, StudyResult, pct_diff

README = "data/cycles/README.md"
POWER_NOTE = (
    "power share: 0 <= P < hi over all samples, P = eq. (18) at the samples (braking samples fall outside "
    "the band); the paper does not state its convention - this one reproduces WLTC to 0.01 pp"
)
NOTES = {
    "China_CITY": "not public: no copy under a known licence was found (data/cycles/README.md section 3); "
    "the paper's values are kept, ours are blank",
    "WVUCITY": f"band share +0.27 pp: small unexplained difference, no convention tried gives 79.63 % ({README})",
    "ECE": "ADVISOR's simplified ECE (ece.csv) matches the paper's 18.4 km/h; the paper's 0-35 km/h share "
    f"(76.41 % = 149/195) is not reproduced by any convention or variant tried (regulation ECE-15: 77.55 %): "
    f"unexplained ({README})",
    "EUDC": "ADVISOR's EUDC has 401 samples (225/401 = 56.11 %); the paper's 56.25 % = 225/400, i.e. the "
    "regulation EUDC taken as NEDC t = 780-1179 s",
    "WLTC": "the carculator_utils class-3 variant (wltc_class3_carculator.csv) reproduces the paper's WLTC "
    "numbers; the regulation class 3b is the extra row WLTC_3b",
    "WLTC_3b": "extra row: regulation UN GTR No. 15 class 3b (wltc_class3.csv) against the paper's WLTC values; "
    "it differs from the variant in the High phase (t = 1154-1305 s), hence -1.05 pp in the 30-80 km/h share",
    "Zibo_urban": "stand-in, not the paper's trace: the excerpt was chosen for its average speed, so only the "
    "other columns are independent evidence; bands are the paper's",
    "Zibo_suburban": "stand-in, not the paper's trace; bands are the paper's",
    "Munich_suburban": "extra stand-in compared with the paper's Zibo_suburban values and bands",
}
# Extra rows: name -> the paper row whose bands and values they are compared with.
EXTRA_ROWS = {"WLTC_3b": "WLTC", "Munich_suburban": "Zibo_suburban"}


@dataclass(frozen=True)
class CycleEntry:
    """One row of Tables 3-4: the cycle (None when not available), its paper reference and notes."""

    name: str
    paper_name: str
    group: str
    real_road: bool
    cycle: DriveCycle | None
    data: str  # what the numbers are computed from
    note: str


def row_names() -> list[str]:
    """The paper's cycles in its order, each extra row after the row it is compared with."""
    names = []
    for name in paper_values()["cycle_stats"]:
        names.append(name)
        names += [extra for extra, ref in EXTRA_ROWS.items() if ref == name]
    return names


def study_cycles(ctx: StudyContext | None = None) -> dict[str, CycleEntry]:
    """Load every row's cycle once (cached in ``ctx.cache["cycle_stats"]``)."""
    if ctx is not None and "cycle_stats" in ctx.cache:
        return ctx.cache["cycle_stats"]
    paper = paper_values()["cycle_stats"]
    entries = {}
    for name in row_names():
        paper_name = EXTRA_ROWS.get(name, name)
        ref = paper[paper_name]
        real_road = bool(ref.get("real_road", False))
        note = NOTES.get(name, "")
        cycle, data = None, ""
        if real_road:
            try:
                cycle = load_cycle(name)
            except InputError as exc:  # a stand-in whose data do not load
                data = f"stand-in not available: {REAL_ROAD_STAND_INS[name]} ({type(exc).__name__}: {exc})"
            else:  # the loader's own record of what it built, when it gives one
                data = f"stand-in: {cycle.meta.get('description', REAL_ROAD_STAND_INS[name])}"
                source = cycle.meta.get("source_file") or cycle.source.rsplit("/", 1)[-1]
                data += f" ({source})" if source else ""
            if name == "Munich_suburban" and cycle is None:
                continue  # an optional extra row: shown only when real_road provides it
        elif ref.get("public", True):
            cycle = load_cycle(name)
            data = cycle.source.rsplit("/", 1)[-1]
        else:
            data = "not public"
        entries[name] = CycleEntry(name, paper_name, ref["group"], real_road, cycle, data, note)
    if ctx is not None:
        ctx.cache["cycle_stats"] = entries
    return entries


def statistics_of(entry: CycleEntry, vehicle: Vehicle) -> dict | None:
    """DESIGN §7 statistics of one row in the paper's bands, or None when the cycle is missing."""
    if entry.cycle is None:
        return None
    ref = paper_values()["cycle_stats"][entry.paper_name]
    stats = cycle_statistics(entry.cycle, vehicle, tuple(ref["band_kmh"]), tuple(ref["power_band_kw"]))
    return stats.as_dict()


def _deviation(ours: dict, ref: dict) -> dict:
    return {
        "avg_speed_kmh": ours["avg_speed_kmh"] - ref["avg_speed_kmh"],
        "band_share_pp": ours["band_share_pct"] - ref["band_share_pct"],
        "max_power_pct": pct_diff(ours["max_power_kw"], ref["max_power_kw"]),
        "power_share_pp": ours["power_share_pct"] - ref["power_share_pct"],
    }


def run(ctx: StudyContext) -> StudyResult:
    vehicle = ctx.vehicle
    paper = paper_values()["cycle_stats"]
    entries = study_cycles(ctx)
    results, rows = {}, []
    for name, entry in entries.items():
        ref = paper[entry.paper_name]
        ours = statistics_of(entry, vehicle)
        dev = _deviation(ours, ref) if ours is not None else None
        note = entry.note
        if dev is not None and not entry.real_road and abs(dev["power_share_pp"]) > 1.0:
            note = f"{note}; {POWER_NOTE}" if note else POWER_NOTE
        if ours is not None:
            paper_keys = ("avg_speed_kmh", "band_share_pct", "max_power_kw", "power_share_pct")
            results[name] = {
                **ours,
                "group": entry.group,
                "paper": {"cycle": entry.paper_name, **{k: ref[k] for k in paper_keys}},
                "deviation": dev,
                "data": entry.data,
                "note": note,
            }
        rows.append(_table_row(entry, ref, ours, dev, note))
    frame = pd.DataFrame(rows)
    tables = {
        "table3_cycle_stats": frame[~frame.real_road].drop(columns="real_road").reset_index(drop=True),
        "table4_real_road_stats": frame[frame.real_road].drop(columns="real_road").reset_index(drop=True),
    }
    public = [n for n, e in entries.items() if not e.real_road and e.cycle is not None]
    worst = max(public, key=lambda n: abs(results[n]["deviation"]["avg_speed_kmh"]))
    missing = [n for n, e in entries.items() if e.cycle is None]
    summary = [
        f"{len(results)} cycles; largest average-speed deviation {results[worst]['deviation']['avg_speed_kmh']:+.2f} "
        f"km/h ({worst}); not available: {', '.join(missing) or 'none'}"
    ]
    return StudyResult("cycle_stats", results, tables, summary)


def _table_row(entry: CycleEntry, ref: dict, ours: dict | None, dev: dict | None, note: str) -> dict:
    def band(values) -> str:
        return f"{values[0]:g}-{values[1]:g}"

    get = (lambda key: ours[key]) if ours is not None else (lambda key: None)
    return {
        "group": entry.group,
        "cycle": entry.name,
        "compared_with": entry.paper_name,
        "real_road": entry.real_road,
        "data": entry.data,
        "duration_s": get("duration_s"),
        "distance_km": get("distance_km"),
        "avg_speed_kmh": get("avg_speed_kmh"),
        "paper_avg_speed_kmh": ref["avg_speed_kmh"],
        "avg_speed_dev_kmh": dev and dev["avg_speed_kmh"],
        "band_kmh": band(ref["band_kmh"]),
        "band_share_pct": get("band_share_pct"),
        "paper_band_share_pct": ref["band_share_pct"],
        "band_share_dev_pp": dev and dev["band_share_pp"],
        "max_power_kw": get("max_power_kw"),
        "paper_max_power_kw": ref["max_power_kw"],
        "max_power_dev_pct": dev and dev["max_power_pct"],
        "power_band_kw": band(ref["power_band_kw"]),
        "power_share_pct": get("power_share_pct"),
        "paper_power_share_pct": ref["power_share_pct"],
        "power_share_dev_pp": dev and dev["power_share_pp"],
        "note": note,
    }
