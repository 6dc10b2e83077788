"""Energy against acceleration: the Pareto front of the transmission design (k, i1, i0).

pymoo's NSGA-II over the (k, i1, i0) box of :func:`solvers.objective.search_box` with two
objectives, both minimised:

* energy: the sum over NEDC and UDDS (default ``cycles``; the PSO's objective uses the paper's
  three cycles, this trade-off the two standard cycles of the energy comparison) of the paper's
  figure, ΔSOC × nominal pack energy (``DesignObjective(measure="soc")``, SOC from 0.9), under the
  rule-based strategy with the optimal split — the objective of :mod:`solvers.objective`;
* 0-100 km/h time at full load (:func:`solvers.performance.acceleration_times_s`, best mode at
  each speed, adhesion cap of (20));

subject to (19)-(21) (:func:`formulations.transmission.constraint_values`) and trace-miss-free
driving of both cycles (the objective's fourth constraint), as pymoo inequality constraints. The
whole population goes to one objective call per generation. The front is the set of feasible
non-dominated designs among *all* designs evaluated during the run (an archive; it contains the
final population's front). Deterministic for a given seed.

results.json ``pareto``: the list of front points {``k``, ``i1``, ``i0``, ``energy_kwh``,
``accel_0_100_s``} (DESIGN §7; extra keys: per-cycle energies), sorted by energy;
``named_designs`` (a top-level key of its own, since ``pareto`` is a list): the paper's primary and
optimised designs and our PSO's (when the transmission study ran), evaluated with the same two
objectives, with ``feasible`` and ``dominated_by_front``; ``pareto_settings``: the NSGA-II settings.
Table ``pareto``: the front and the named designs, with a ``label`` column.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.callback import Callback
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from formulations.errors import InputError
from formulations.planetary import DualMotorPowertrain
from formulations.transmission import PAPER_OPTIMIZED_DESIGN, PRIMARY_DESIGN, is_feasible, search_box
from solvers.objective import CONSTRAINT_NAMES, DesignObjective, objective_cycles
from solvers.performance import DEFAULT_COUPLING_POINTS, acceleration_times_s
from studies.common import StudyContext, StudyResult, pso_design

DEFAULT_CYCLES = ("NEDC", "UDDS")
_INFEASIBLE_VALUE = 1e6  # objective value handed to pymoo for a design that was not simulated (finite, huge)


@dataclass(frozen=True)
class ParetoSettings:
    """NSGA-II settings (pymoo 0.6 defaults otherwise: random initial population, SBX crossover
    η = 15, polynomial mutation η = 20, binary tournament, rank-and-crowding survival)."""

    pop_size: int = 40
    n_gen: int = 40
    cycles: tuple[str, ...] = DEFAULT_CYCLES
    accel_speed_kmh: float = 100.0
    coupling_points: int = DEFAULT_COUPLING_POINTS

    def __post_init__(self) -> None:
        if self.pop_size < 4 or self.n_gen < 1:
            raise InputError("pareto: pop_size must be ≥ 4 and n_gen ≥ 1")
        if not self.cycles:
            raise InputError("pareto: give at least one cycle")

    @classmethod
    def for_context(cls, ctx: StudyContext) -> ParetoSettings:
        """Full settings, or a few-second version with ``--quick``."""
        return cls(pop_size=12, n_gen=5) if ctx.quick else cls()


class TwoObjectives:
    """Energy (ΔSOC, summed over the cycles) and 0-100 km/h time of a batch of designs (n, 3)."""

    def __init__(self, ctx: StudyContext, settings: ParetoSettings) -> None:
        self.vehicle = ctx.vehicle
        self.mg1, self.mg2 = ctx.motor("mg1"), ctx.motor("mg2")
        self.settings = settings
        self.energy = DesignObjective(
            cycles=objective_cycles(settings.cycles), vehicle=self.vehicle, mg1=self.mg1, mg2=self.mg2,
            strategy=ctx.strategy, measure="soc", soc_init=ctx.config.get("battery", "soc_init"),
            battery=ctx.battery,
        )

    def evaluate(self, x: np.ndarray) -> dict[str, np.ndarray]:
        values = self.energy.evaluate(x)
        accel = np.full(x.shape[0], np.inf)
        run = values.simulated  # designs that pass (19)-(21); the others are infeasible anyway
        if run.any():
            powertrain = DualMotorPowertrain(self.mg1, self.mg2, x[run, 0], x[run, 1], x[run, 2])
            accel[run] = acceleration_times_s(self.vehicle, powertrain, [self.settings.accel_speed_kmh],
                                              coupling_points=self.settings.coupling_points)[:, 0]
        return {"energy_kwh": values.energy_kwh, "per_cycle_kwh": values.per_cycle_kwh, "accel_s": accel,
                "constraints": values.constraints, "feasible": values.feasible & np.isfinite(accel)}


class _Problem(Problem):
    """pymoo problem: F = (energy, 0-100 time), G = the objective's four constraints; every
    evaluation is archived."""

    def __init__(self, objectives: TwoObjectives, lower: np.ndarray, upper: np.ndarray) -> None:
        super().__init__(n_var=3, n_obj=2, n_ieq_constr=len(CONSTRAINT_NAMES), xl=lower, xu=upper,
                         elementwise=False)
        self.objectives = objectives
        self.archive: list[tuple[np.ndarray, dict]] = []

    def _evaluate(self, x, out, *args, **kwargs):
        x = np.asarray(x, dtype=float)
        values = self.objectives.evaluate(x)
        self.archive.append((x.copy(), values))
        f = np.c_[values["energy_kwh"], values["accel_s"]]
        out["F"] = np.where(np.isfinite(f), f, _INFEASIBLE_VALUE)
        out["G"] = values["constraints"]


class _Progress(Callback):
    def __init__(self, n_gen: int, progress: bool) -> None:
        super().__init__()
        self.bar = None
        if progress:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=n_gen, desc="Pareto NSGA-II", unit="gen", leave=False)

    def notify(self, algorithm):
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_nsga2(objectives: TwoObjectives, settings: ParetoSettings, seed: int, progress: bool = False):
    """Run NSGA-II; returns (front designs (m, 3), their evaluation dict, number of evaluations)."""
    box = search_box(objectives.vehicle, objectives.mg1.spec, objectives.mg2.spec)
    problem = _Problem(objectives, box.lower, box.upper)
    callback = _Progress(settings.n_gen, progress)
    try:
        minimize(problem, NSGA2(pop_size=settings.pop_size), ("n_gen", settings.n_gen), seed=seed,
                 callback=callback, verbose=False)
    finally:
        callback.close()
    x = np.concatenate([a for a, _ in problem.archive])
    values = {key: np.concatenate([v[key] for _, v in problem.archive]) for key in problem.archive[0][1]}
    n_evaluated = x.shape[0]
    ok = np.flatnonzero(values["feasible"])
    if ok.size == 0:
        raise RuntimeError("pareto: NSGA-II found no feasible design; raise pop_size/n_gen")
    # drop repeated designs (pymoo removes duplicates within a generation, not across the run)
    _, first = np.unique(x[ok], axis=0, return_index=True)
    ok = ok[np.sort(first)]
    f = np.c_[values["energy_kwh"][ok], values["accel_s"][ok]]
    front = ok[NonDominatedSorting().do(f, only_non_dominated_front=True)]
    front = front[np.argsort(values["energy_kwh"][front], kind="stable")]
    return x[front], {key: v[front] for key, v in values.items()}, n_evaluated


def dominated(point: np.ndarray, front: np.ndarray) -> bool:
    """Whether some front point is no worse in both objectives and better in one."""
    return bool(np.any(np.all(front <= point, axis=1) & np.any(front < point, axis=1)))


def run(ctx: StudyContext) -> StudyResult:
    settings = ParetoSettings.for_context(ctx)
    objectives = TwoObjectives(ctx, settings)
    x_front, v_front, n_evaluated = run_nsga2(objectives, settings, ctx.seed, ctx.options.progress)
    names = [c.name for c in objectives.energy.cycles]

    def point(x: np.ndarray, values: dict, i: int) -> dict:
        p = {"k": float(x[i, 0]), "i1": float(x[i, 1]), "i0": float(x[i, 2]),
             "energy_kwh": float(values["energy_kwh"][i]), "accel_0_100_s": float(values["accel_s"][i])}
        p.update({f"{name.lower()}_kwh": float(values["per_cycle_kwh"][i, c]) for c, name in enumerate(names)})
        return p

    front = [point(x_front, v_front, i) for i in range(x_front.shape[0])]

    named_designs = {"paper primary": PRIMARY_DESIGN, "paper optimized": PAPER_OPTIMIZED_DESIGN}
    ours = pso_design(ctx)
    if ours is not None:
        named_designs["PSO"] = ours
    x_named = np.array([[d.k, d.i1, d.i0] for d in named_designs.values()])
    v_named = objectives.evaluate(x_named)
    f_front = np.c_[v_front["energy_kwh"], v_front["accel_s"]]
    named = {}
    for i, label in enumerate(named_designs):
        p = point(x_named, v_named, i)
        p["feasible"] = bool(v_named["feasible"][i])
        p["dominated_by_front"] = dominated(np.array([p["energy_kwh"], p["accel_0_100_s"]]), f_front)
        named[label] = p
    vehicle = objectives.vehicle
    feasible_front = is_feasible(x_front[:, 0], x_front[:, 1], x_front[:, 2], vehicle,
                                 objectives.mg1.spec, objectives.mg2.spec)
    if not np.all(feasible_front):  # the objective's constraints are (19)-(21); a mismatch is a bug
        raise RuntimeError("pareto: a front point violates (19)-(21)")

    table = pd.DataFrame([{"label": "front", **p, "feasible": True, "dominated_by_front": False} for p in front]
                         + [{"label": label, **p} for label, p in named.items()])
    box = search_box(vehicle, objectives.mg1.spec, objectives.mg2.spec)
    settings_out = {**asdict(settings), "cycles": names, "seed": ctx.seed, "evaluations": n_evaluated,
                    "energy_measure": "delta_soc_x_nominal_pack_energy, summed over the cycles",
                    "search_box": box.as_dict(), "algorithm": "pymoo NSGA-II"}
    e = [p["energy_kwh"] for p in front]
    t = [p["accel_0_100_s"] for p in front]
    summary = [
        f"NSGA-II ({settings.pop_size} x {settings.n_gen}, {n_evaluated} evaluations, {' + '.join(names)}): "
        f"{len(front)} front points, energy {min(e):.4f}-{max(e):.4f} kWh, 0-100 km/h {min(t):.2f}-{max(t):.2f} s",
    ] + [
        f"{label}: {p['energy_kwh']:.4f} kWh, {p['accel_0_100_s']:.2f} s"
        f"{' (dominated by the front)' if p['dominated_by_front'] else ' (on/beyond the front)'}"
        for label, p in named.items()
    ]
    return StudyResult("pareto", front, {"pareto": table}, summary,
                       also={"named_designs": named, "pareto_settings": settings_out})
