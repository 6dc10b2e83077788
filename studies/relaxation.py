"""Relaxation study: a certified lower bound on the cycle DC-bus energy of the configured design (the
paper's optimised 2.4, 1.8, 4.1 by default) beside the rule-based strategy's energy, per cycle.

The bound is :mod:`formulations.programs.relaxed`'s: the time-sharing LP over the three modes with
the shift budget of the rule-based schedule (no more mode changes than the rule-based controller
makes on that cycle), certified by its Lagrangian dual; ``oracle_kwh`` is the per-step minimum (no
budget), a lower bound for every controller. Energies are DC-bus (battery-terminal) energies, kWh —
the rule-based figure is the simulation's ``terminal_energy_kwh``, not the ΔSOC figure.

results.json ``relaxation``: per cycle ``lower_bound_kwh``, ``rule_kwh``, ``gap_pct`` (DESIGN §7)
plus ``oracle_kwh``, ``oracle_gap_pct``, ``lp_kwh``, ``shift_budget``, ``certified`` (False only
for map motor models, whose loss is not convex in speed), ``k``, ``i1``, ``i0``.
Cycles: NEDC, UDDS, WLTC and the real-road stand-ins whose data load (Zibo_urban, Zibo_suburban,
Munich_suburban). Table ``relaxation`` (tables/relaxation.csv).
"""

from __future__ import annotations

import pandas as pd

from formulations.planetary import DualMotorPowertrain
from iotools.cycles import load_cycle
from solvers.relaxation import relaxation_bounds
from solvers.simulate import simulate_dual
from studies.common import REAL_ROAD_CYCLES, StudyContext, StudyResult, available_cycles

CYCLES = ("NEDC", "UDDS", "WLTC")


def run(ctx: StudyContext) -> StudyResult:
    design = ctx.design  # configured; the paper's optimised (2.4, 1.8, 4.1) by default
    vehicle, strategy = ctx.vehicle, ctx.strategy
    powertrain = DualMotorPowertrain(ctx.motor("mg1"), ctx.motor("mg2"), design.k, design.i1, design.i0)
    results, rows = {}, []
    cycles = {name: load_cycle(name) for name in CYCLES} | available_cycles(REAL_ROAD_CYCLES)
    for name, cycle in cycles.items():
        bound = relaxation_bounds(cycle, vehicle, powertrain, strategy)[0]
        oracle_gap = 100.0 * (bound.rule_kwh - bound.oracle_kwh) / bound.rule_kwh
        entry = {
            "lower_bound_kwh": bound.lower_bound_kwh,
            "rule_kwh": bound.rule_kwh,
            "gap_pct": bound.gap_pct,
            "oracle_kwh": bound.oracle_kwh,
            "oracle_gap_pct": oracle_gap,
            "lp_kwh": bound.lp_kwh,
            "shift_budget": bound.shift_budget,
            "certified": bound.certified,
            # the rule-based run the bound is compared with: its missed steps (the energies cover less than the cycle)
            "trace_miss_steps": int(simulate_dual(cycle, vehicle, powertrain, strategy, battery=None)
                                    .trace_miss_mask()[0].sum()),
            **design.as_dict(),
        }
        results[name] = entry
        rows.append({"cycle": name, "real_road_stand_in": name in REAL_ROAD_CYCLES, **entry,
                     "energy_basis": "DC bus (battery terminal)"})
    table = pd.DataFrame(rows)
    summary = [
        f"{r['cycle']}: bound {r['lower_bound_kwh']:.4f} kWh vs rule {r['rule_kwh']:.4f} kWh "
        f"(gap {r['gap_pct']:.2f} %, oracle gap {r['oracle_gap_pct']:.2f} %)"
        + (f" -- MISSED TRACE ({r['trace_miss_steps']} steps)" if r["trace_miss_steps"] else "")
        for r in rows
    ]
    return StudyResult("relaxation", results, {"relaxation": table}, summary)
