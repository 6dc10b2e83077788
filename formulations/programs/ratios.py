"""Transmission design (k, i1, i0) as a CasADi NLP solved by IPOPT: the gradient-based cross-check of
the PSO (section 3.3.2).

Program (:func:`build_ratio_program`; ``print(program)`` shows it)::

    min   Σ_cycles Σ_t dt_t·(P_MG1,t + P_MG2,t) / 3.6e6              [kWh, DC bus; eq. (17) with the loss model]
    over  X = [k, i1, i0] (eq. 16); per speed-coupling step the split x1 = ω_MG1/ω_b1 (and epigraph s1, s2 of
          |x1|, |x2|); per regenerating step the regenerated share β ∈ [0, 1] of the braking torque
    s.t.  (19)-(21): transmission.constraint_values(k, i1, i0) ≤ −margin   (one definition with the PSO)
          1.5 ≤ k ≤ 4 (K_BOUNDS); i1, i0 within the PSO's search box (solvers.objective.search_box)
          each active motor within its envelope at every step: motor.envelope_constraint_values ≤ 0
          s1 ≥ ±x1, s2 ≥ ±x2 (exact |x|, as in formulations.programs.split)

Physics from the one definition of each piece: carrier torque :func:`planetary.carrier_torque_nm`
(it is ∝ 1/i0, so ``carrier_torque_nm(T_w, 1, η_t)/i0``), modes :func:`planetary.mg1_mode`,
:func:`planetary.mg2_mode`, :func:`planetary.coupling_torques`, eq. (5)
:func:`planetary.coupling_mg2_speed`, the loss ``ParametricMotor.speed_polynomial`` +
:func:`motor.evaluate_polynomial` (smooth: the signs of ω and T are known per step in single modes;
in speed coupling |ω| goes through the epigraph variables).

Held fixed: the **mode schedule** — the rule-based strategy's modes on each cycle at a reference
design (default: the paper's primary 2.6, 1.9, 3.7) — so the program is smooth. Modelling choices
that differ from the simulator, stated so the two energies are read correctly:

* braking: the simulator regenerates as much as the envelope allows (and not at all where that
  draws power); here each regenerating step of the reference (one that returned energy) regenerates
  a share β chosen by the optimiser (≤ what the envelope allows), the rest by friction; braking steps
  the reference left to friction stay at zero;
* steps where the reference misses the trace are dropped (counted in ``dropped_steps``);
* at β → 0 the polynomial keeps its spin loss, while the simulator switches the motor off.

A property of the problem that the NLP makes visible: with the final drive, eqs (1)-(6) depend on
(k, i1, i0) only through the MG1-mode ratio ``R1 = i0·(1+k)`` and the MG2-mode ratio
``R2 = i0·i1·(1+k)/k`` (T_MG1 = T_c·i0/R1, T_MG2 = T_c·i0/R2 and eq. (5) reads
``ω_MG2 = (R2/R1)·(R1·ω_wheel − ω_MG1)``), and so do (19)-(21). The optimum is therefore a curve in
(k, i1, i0), not a point: starts end at different (k, i1, i0) with the same two ratios and the same
energy (``StartResult.total_ratios``), and k itself is not identified by the energy.

So the NLP's objective is a model of the simulated energy, not the same number; every design is
therefore **re-simulated** with :func:`solvers.simulate.simulate_dual` and the rule-based strategy,
and both figures are reported. Starts are deterministic: the reference design plus a Latin
hypercube (``scipy.stats.qmc``, seeded) over k, i1 and the MG1-mode ratio ``i0·(1+k)`` within the
(19)-(20) interval. Every start's status is reported; failed or infeasible starts are kept in the
result, not hidden, and the best design is the lowest NLP objective among the converged, feasible
starts.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi
import numpy as np
from scipy.stats import qmc

from formulations.cycle import DriveCycle
from formulations.demand import wheel_demand
from formulations.errors import InputError
from formulations.motor import (
    MG1_SPEC,
    MG2_SPEC,
    ParametricMotor,
    envelope_constraint_values,
    evaluate_polynomial,
    make_motor,
)
from formulations.planetary import (
    MODE_DUAL,
    MODE_MG1,
    MODE_MG2,
    DualMotorPowertrain,
    carrier_torque_nm,
    coupling_mg2_speed,
    coupling_torques,
    mg1_mode,
    mg2_mode,
)
from formulations.programs.split_problem import build_split_problem
from formulations.strategy import RuleBasedStrategy
from formulations.transmission import (
    K_BOUNDS,
    PAPER_OPTIMIZED_DESIGN,
    PRIMARY_DESIGN,
    PlanetaryDesign,
    constraint_values,
    is_feasible,
    max_mg1_ratio,
    mg1_ratio,
    mg2_ratio,
    min_mg1_ratio,
)
from formulations.units import J_PER_KWH
from formulations.vehicle import Vehicle
from iotools.cycles import load_cycle
from solvers.simulate import simulate_dual
from solvers.split import solve_split_grid

DEFAULT_CYCLES = ("NEDC", "UDDS")
CONSTRAINT_MARGIN = 1e-7  # (19)-(21) imposed as g ≤ −margin so that IPOPT's answer passes is_feasible exactly
IPOPT_DEFAULTS = {"tol": 1e-9, "max_iter": 500, "print_level": 0, "sb": "yes", "bound_relax_factor": 0.0,
                  "mu_strategy": "adaptive"}


@dataclass(frozen=True)
class _Steps:
    """The active steps of all cycles, concatenated (numpy)."""

    cycle_index: np.ndarray
    dt_s: np.ndarray
    wheel_omega_rad_s: np.ndarray
    torque_per_i0: np.ndarray  # carrier torque × i0 (N·m): carrier_torque_nm(T_w, 1, η_t)
    mode: np.ndarray
    regen: np.ndarray  # bool: β is a decision variable
    dropped: dict  # cycle name -> number of trace-miss steps of the reference left out
    reference_miss: dict  # cycle name -> (n_steps,) bool, the reference's trace misses


@dataclass
class RatioProgram:
    """The built NLP (see the module notes). ``layout`` maps variable groups to slices of ``x``."""

    nlp: dict
    solver: casadi.Function
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    layout: dict
    steps: _Steps
    cycles: list[DriveCycle]
    vehicle: Vehicle
    powertrain_motors: tuple
    reference: PlanetaryDesign
    strategy: RuleBasedStrategy
    counts: dict
    ipopt_options: dict
    objective_fn: casadi.Function

    def __str__(self) -> str:
        c = self.counts
        names = ", ".join(cy.name for cy in self.cycles)
        return (
            f"transmission design NLP (CasADi, IPOPT) on {names}; modes fixed from the rule-based strategy "
            f"at {self.reference.as_dict()}\n"
            "  min  Σ_cycles Σ_t dt·(P_MG1 + P_MG2)/3.6e6   [kWh, DC bus]\n"
            "  over k, i1, i0; split x1 (+ epigraph s1, s2) per speed-coupling step; β per regenerating step\n"
            f"  s.t. (19)-(21) = constraint_values(k, i1, i0) ≤ −{CONSTRAINT_MARGIN:g};  "
            f"{K_BOUNDS[0]} ≤ k ≤ {K_BOUNDS[1]};\n"
            "       envelope_constraint_values(motor, ω, T) ≤ 0 for each active motor and step;  s ≥ ±x\n"
            f"  steps: {c['mg1']} MG1, {c['mg2']} MG2, {c['dual']} speed coupling ({c['regen']} regenerating); "
            f"dropped (reference misses the trace): {sum(self.steps.dropped.values())}\n"
            f"  variables {self.nlp['x'].numel()}, constraints {self.nlp['g'].numel()} "
            f"(+{c['constant_rows']} design-independent envelope rows checked once)"
        )

    # ------------------------------------------------------------------ initial guesses
    def initial_guess(self, design) -> np.ndarray:
        """A start: ``design`` and, per speed-coupling step, the grid split at that design."""
        k, i1, i0 = (float(v) for v in design)
        x0 = np.zeros(self.nlp["x"].numel())
        x0[self.layout["design"]] = (k, i1, i0)
        st = self.steps
        dual = st.mode == MODE_DUAL
        mg1, mg2 = self.powertrain_motors
        if dual.any():
            omega_c = st.wheel_omega_rad_s[dual] * i0
            problem = build_split_problem(mg1, mg2, k, i1, omega_c, st.torque_per_i0[dual] / i0)
            w1 = np.nan_to_num(solve_split_grid(problem, n_points=21).omega_mg1, nan=0.0)
            w2 = coupling_mg2_speed(k, i1, omega_c, w1)
            x1 = w1 / mg1.spec.corner_speed_rad_s
            x0[self.layout["x1"]] = x1
            x0[self.layout["s1"]] = np.abs(x1) + 1e-3
            x0[self.layout["s2"]] = np.abs(w2 / mg2.spec.corner_speed_rad_s) + 1e-3
        x0[self.layout["beta"]] = 0.9
        return np.clip(x0, self.lbx, self.ubx)


def _reference_steps(cycles: Sequence[DriveCycle], vehicle: Vehicle, powertrain: DualMotorPowertrain,
                     strategy: RuleBasedStrategy) -> _Steps:
    parts, dropped, ref_miss = [], {}, {}
    eta = vehicle.transmission_efficiency
    for c_idx, cycle in enumerate(cycles):
        demand = wheel_demand(cycle, vehicle)
        ref = simulate_dual(cycle, vehicle, powertrain, strategy, battery=False, demand=demand)
        tau = carrier_torque_nm(demand.torque_nm, 1.0, eta)  # ∝ 1/i0: the carrier torque is tau/i0
        miss = ref.trace_miss_mask()[0]
        ref_miss[cycle.name] = miss
        driving = (tau > 0) & ~miss
        regen = (tau < 0) & (ref.battery_power_w[0] < 0)  # the reference returned energy here
        active = driving | regen
        dropped[cycle.name] = int(np.count_nonzero(miss & (tau > 0)))
        parts.append((np.full(active.sum(), c_idx), demand.dt_s[active], demand.omega_rad_s[active], tau[active],
                      ref.mode[0][active], regen[active]))
    cat = [np.concatenate([p[j] for p in parts]) for j in range(6)]
    return _Steps(cat[0].astype(int), cat[1], cat[2], cat[3], cat[4].astype(int), cat[5].astype(bool), dropped,
                  ref_miss)


def _design_bounds(vehicle: Vehicle, mg1, mg2) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds of (k, i1, i0): the PSO's search box (bounds only; the constraints are (19)-(21))."""
    from solvers.objective import search_box

    box = search_box(vehicle, mg1.spec, mg2.spec)
    return np.asarray(box.lower, dtype=float), np.asarray(box.upper, dtype=float)


def build_ratio_program(
    cycles: Sequence[str | DriveCycle] = DEFAULT_CYCLES,
    vehicle: Vehicle | None = None,
    mg1: ParametricMotor | None = None,
    mg2: ParametricMotor | None = None,
    reference: PlanetaryDesign = PRIMARY_DESIGN,
    strategy: RuleBasedStrategy | None = None,
    ipopt_options: dict | None = None,
) -> RatioProgram:
    """Build the transmission-design NLP over ``cycles`` (names or :class:`DriveCycle`)."""
    vehicle = vehicle or Vehicle()
    mg1 = mg1 or make_motor(MG1_SPEC)
    mg2 = mg2 or make_motor(MG2_SPEC)
    if not (isinstance(mg1, ParametricMotor) and isinstance(mg2, ParametricMotor)):
        raise InputError("ratio NLP: needs the smooth parametric loss model (param-*) for both motors")
    strategy = strategy or RuleBasedStrategy()
    cycle_list = [c if isinstance(c, DriveCycle) else load_cycle(c) for c in cycles]
    if not cycle_list:
        raise InputError("ratio NLP: give at least one cycle")
    ref_pt = DualMotorPowertrain(mg1, mg2, reference.k, reference.i1, reference.i0)
    st = _reference_steps(cycle_list, vehicle, ref_pt, strategy)

    n = st.dt_s.size
    dual_idx = np.flatnonzero(st.mode == MODE_DUAL)
    regen_idx = np.flatnonzero(st.regen)
    nd, nr = dual_idx.size, regen_idx.size
    sym = casadi.SX.sym
    z, x1, s1, s2, beta_var = sym("design", 3), sym("x1", nd), sym("s1", nd), sym("s2", nd), sym("beta", nr)
    k, i1, i0 = z[0], z[1], z[2]
    beta = casadi.SX.ones(n)
    if nr:
        beta[regen_idx.tolist()] = beta_var
    omega_c = casadi.DM(st.wheel_omega_rad_s) * i0
    torque_c = casadi.DM(st.torque_per_i0) * beta / i0
    sign_t = np.sign(st.torque_per_i0)  # the sign of every motor torque in the step (eqs 2, 4, 6)
    wb1, wb2 = mg1.spec.corner_speed_rad_s, mg2.spec.corner_speed_rad_s

    power = casadi.SX.zeros(n)
    envelope = []
    for mode in (MODE_MG1, MODE_MG2):
        idx = np.flatnonzero(st.mode == mode)
        if not idx.size:
            continue
        sel = idx.tolist()
        motor = mg1 if mode == MODE_MG1 else mg2
        w, t = mg1_mode(k, omega_c[sel], torque_c[sel]) if mode == MODE_MG1 else mg2_mode(k, i1, omega_c[sel],
                                                                                          torque_c[sel])
        # ω ≥ 0 (forward driving), |T| = sign·T: both signs are known, so the loss is smooth
        loss = evaluate_polynomial(w, *motor.speed_polynomial(t, torque_abs=casadi.DM(sign_t[idx]) * t))
        power[sel] = t * w + loss
        envelope += list(envelope_constraint_values(motor.spec, w, t))
    epigraph = []
    if nd:
        sel = dual_idx.tolist()
        t1, t2 = coupling_torques(k, i1, torque_c[sel])  # eq. (6)
        w1 = wb1 * x1
        w2 = coupling_mg2_speed(k, i1, omega_c[sel], w1)  # eq. (5)
        sg = casadi.DM(sign_t[dual_idx])
        loss1 = evaluate_polynomial(wb1 * s1, *mg1.speed_polynomial(t1, torque_abs=sg * t1))
        loss2 = evaluate_polynomial(wb2 * s2, *mg2.speed_polynomial(t2, torque_abs=sg * t2))
        power[sel] = t1 * w1 + t2 * w2 + loss1 + loss2
        envelope += list(envelope_constraint_values(mg1.spec, w1, t1))
        envelope += list(envelope_constraint_values(mg2.spec, w2, t2))
        epigraph = [s1 - x1, s1 + x1, wb2 * s2 - w2, wb2 * s2 + w2]
    objective = casadi.dot(casadi.DM(st.dt_s), power) / J_PER_KWH

    x = casadi.vertcat(z, x1, s1, s2, beta_var)
    g_env = casadi.vertcat(*envelope) if envelope else casadi.SX(0, 1)
    # rows that do not depend on the decision variables (e.g. T·ω = carrier power in a single mode)
    rows = np.unique(np.asarray(casadi.jacobian(g_env, x).sparsity().row(), dtype=int)) if g_env.numel() else []
    const_rows = np.setdiff1d(np.arange(g_env.numel()), rows)
    if const_rows.size:
        values = np.asarray(casadi.evalf(g_env[const_rows.tolist()])).ravel()
        if np.any(values > 1e-9):
            raise InputError(f"ratio NLP: the reference schedule violates a motor limit at {np.sum(values > 1e-9)} "
                             "design-independent rows")
    g_env = g_env[rows.tolist()] if len(rows) else casadi.SX(0, 1)
    g_design = constraint_values(k, i1, i0, vehicle, mg1.spec, mg2.spec)  # (19)-(21)
    g_epi = casadi.vertcat(*epigraph) if epigraph else casadi.SX(0, 1)
    g = casadi.vertcat(g_design, g_env, g_epi)
    n_design, n_env, n_epi = 3, g_env.numel(), g_epi.numel()
    lbg = np.concatenate([np.full(n_design + n_env, -np.inf), np.zeros(n_epi)])
    ubg = np.concatenate([np.full(n_design, -CONSTRAINT_MARGIN), np.zeros(n_env), np.full(n_epi, np.inf)])

    lo, hi = _design_bounds(vehicle, mg1, mg2)
    x1_max1 = mg1.spec.max_speed_rad_s / wb1
    lbx = np.concatenate([lo, np.full(nd, -x1_max1), np.zeros(2 * nd), np.zeros(nr)])
    ubx = np.concatenate([hi, np.full(nd, x1_max1), np.full(2 * nd, np.inf), np.ones(nr)])
    layout = {"design": slice(0, 3), "x1": slice(3, 3 + nd), "s1": slice(3 + nd, 3 + 2 * nd),
              "s2": slice(3 + 2 * nd, 3 + 3 * nd), "beta": slice(3 + 3 * nd, 3 + 3 * nd + nr)}
    options = {**IPOPT_DEFAULTS, **(ipopt_options or {})}
    nlp = {"x": x, "f": objective, "g": g}
    solver = casadi.nlpsol("ratios", "ipopt", nlp, {"ipopt": options, "print_time": False})
    counts = {"mg1": int(np.sum(st.mode == MODE_MG1)), "mg2": int(np.sum(st.mode == MODE_MG2)), "dual": int(nd),
              "regen": int(nr), "constant_rows": int(const_rows.size)}
    objective_fn = casadi.Function("ratios_objective", [x], [objective])
    return RatioProgram(nlp, solver, lbx, ubx, lbg, ubg, layout, st, cycle_list, vehicle, (mg1, mg2), reference,
                        strategy, counts, options, objective_fn)


# --------------------------------------------------------------------------- solving
@dataclass
class StartResult:
    """One IPOPT run: its start, status and answer (the answer is kept whatever the status)."""

    start: tuple[float, float, float]
    status: str
    success: bool
    design: tuple[float, float, float]
    nlp_kwh: float
    feasible: bool  # transmission.is_feasible of the answer
    simulated_kwh: float = float("nan")  # rule-based re-simulation, DC-bus energy summed over the cycles
    trace_miss_steps: int = 0  # steps of the re-simulation that miss the trace
    new_misses: int = 0  # of those, steps the reference delivered (must be 0 for the start to count)
    iterations: int | None = None
    wall_s: float = float("nan")

    @property
    def total_ratios(self) -> tuple[float, float]:
        """The answer's MG1-mode and MG2-mode total ratios ``i0·(1+k)`` and ``i0·i1·(1+k)/k``."""
        k, i1, i0 = self.design
        return float(mg1_ratio(k, i0)), float(mg2_ratio(k, i1, i0))


@dataclass
class DesignEnergy:
    """A design's NLP objective (inner problem at the fixed design) and its simulated energies."""

    design: PlanetaryDesign
    nlp_kwh: float
    nlp_status: str
    simulated_kwh: float  # DC-bus (terminal) energy, summed over the cycles
    simulated_soc_kwh: float  # ΔSOC × nominal pack energy, summed over the cycles
    per_cycle_kwh: dict = field(default_factory=dict)  # cycle -> DC-bus energy
    trace_miss_steps: int = 0
    missed_wheel_kwh: float = 0.0  # wheel energy asked for but not delivered, summed over the cycles


@dataclass
class RatioResult:
    """The multi-start NLP: the best design (None if no start converged to a feasible point), its
    energies, every start, and the same figures for the paper's primary and optimised designs."""

    best: DesignEnergy | None
    starts: list[StartResult]
    comparisons: dict[str, DesignEnergy]
    cycles: list[str]
    reference: PlanetaryDesign
    program_text: str


def _solve_once(program: RatioProgram, x0: np.ndarray, lbx=None, ubx=None) -> tuple[np.ndarray, dict, float]:
    start = time.perf_counter()
    out = program.solver(x0=x0, lbx=program.lbx if lbx is None else lbx, ubx=program.ubx if ubx is None else ubx,
                         lbg=program.lbg, ubg=program.ubg)
    stats = program.solver.stats()
    return np.asarray(out["x"]).ravel(), stats, time.perf_counter() - start


def nlp_energy_at(program: RatioProgram, design: PlanetaryDesign) -> tuple[float, str]:
    """The NLP objective at a fixed design (its inner variables optimised), kWh, and IPOPT's status."""
    d = np.array([design.k, design.i1, design.i0])
    lbx, ubx = program.lbx.copy(), program.ubx.copy()
    lbx[program.layout["design"]] = ubx[program.layout["design"]] = d
    x, stats, _ = _solve_once(program, program.initial_guess(d), lbx, ubx)
    return _objective(program, x), str(stats["return_status"])


def _objective(program: RatioProgram, x: np.ndarray) -> float:
    return float(program.objective_fn(x))


@dataclass(frozen=True)
class Simulated:
    """Rule-based re-simulation of n designs on the program's cycles (kWh, arrays (n,))."""

    dc_kwh: np.ndarray  # DC-bus (terminal) energy, summed over the cycles
    soc_kwh: np.ndarray  # ΔSOC × nominal pack energy, summed over the cycles
    per_cycle_kwh: dict  # cycle -> (n,) DC-bus energy
    miss_steps: np.ndarray  # trace-miss steps, summed over the cycles
    new_misses: np.ndarray  # trace-miss steps the reference design delivered
    missed_wheel_kwh: np.ndarray  # wheel energy not delivered


def simulate_designs(program: RatioProgram, designs: Sequence[Sequence[float]]) -> Simulated:
    """Rule-based re-simulation of ``designs`` (n, 3) on the program's cycles (battery included).
    A design that misses the trace where the reference did not is not cheaper, it is infeasible:
    ``new_misses`` counts those steps."""
    mg1, mg2 = program.powertrain_motors
    arr = np.asarray(designs, dtype=float).reshape(-1, 3)
    powertrain = DualMotorPowertrain(mg1, mg2, arr[:, 0], arr[:, 1], arr[:, 2])
    n = len(arr)
    dc, soc, missed = np.zeros(n), np.zeros(n), np.zeros(n)
    steps, new = np.zeros(n, dtype=int), np.zeros(n, dtype=int)
    per_cycle = {}
    for cycle in program.cycles:
        res = simulate_dual(cycle, program.vehicle, powertrain, program.strategy)
        e = res.energy_kwh(res.battery_power_w)
        per_cycle[cycle.name] = e
        dc += e
        soc += res.energies_kwh()
        miss = res.trace_miss_mask()
        steps += miss.sum(axis=1)
        new += (miss & ~program.steps.reference_miss[cycle.name][None, :]).sum(axis=1)
        missed += res.energy_kwh(np.where(miss, res.shortfall_w, 0.0))
    return Simulated(dc, soc, per_cycle, steps, new, missed)


def starting_designs(vehicle: Vehicle, mg1, mg2, n: int, seed: int) -> np.ndarray:
    """``n`` Latin-hypercube starts (seeded): k and i1 over the box, i0 from the MG1-mode ratio
    ``i0·(1+k)`` drawn inside the (19)-(20) interval (then clipped to the box), so (19)-(20) hold at
    the starts; (21) may not, IPOPT has to restore it."""
    lo, hi = _design_bounds(vehicle, mg1, mg2)
    u = qmc.LatinHypercube(d=3, seed=seed).random(n)
    k = lo[0] + u[:, 0] * (hi[0] - lo[0])
    i1 = lo[1] + u[:, 1] * (hi[1] - lo[1])
    r_lo, r_hi = min_mg1_ratio(vehicle, mg1.spec), max_mg1_ratio(vehicle, mg1.spec)
    i0 = np.clip((r_lo + u[:, 2] * (r_hi - r_lo)) / (1 + k), lo[2], hi[2])
    return np.column_stack([k, i1, i0])


def solve_ratio_program(program: RatioProgram, n_starts: int = 6, seed: int = 0,
                        include_reference: bool = True) -> RatioResult:
    """Multi-start IPOPT on a built program; every start reported, designs re-simulated."""
    mg1, mg2 = program.powertrain_motors
    starts = starting_designs(program.vehicle, mg1, mg2, n_starts, seed) if n_starts > 0 else np.zeros((0, 3))
    if include_reference:
        r = program.reference
        starts = np.vstack([[r.k, r.i1, r.i0], starts])
    if not len(starts):
        raise InputError("ratio NLP: no starts (n_starts = 0 and no reference start)")
    runs = []
    for s in starts:
        x, stats, wall = _solve_once(program, program.initial_guess(s))
        d = tuple(float(v) for v in x[program.layout["design"]])
        feasible = bool(is_feasible(*d, program.vehicle, mg1.spec, mg2.spec))
        runs.append(StartResult(tuple(float(v) for v in s), str(stats["return_status"]), bool(stats["success"]), d,
                                _objective(program, x), feasible, iterations=stats.get("iter_count"), wall_s=wall))
    sim = simulate_designs(program, [r.design for r in runs])
    for j, r in enumerate(runs):
        r.simulated_kwh = float(sim.dc_kwh[j])
        r.trace_miss_steps, r.new_misses = int(sim.miss_steps[j]), int(sim.new_misses[j])
    good = [r for r in runs if r.success and r.feasible and r.new_misses == 0 and np.isfinite(r.simulated_kwh)]
    best = None
    if good:
        b = min(good, key=lambda r: r.nlp_kwh)
        best = _design_energy(program, PlanetaryDesign(*b.design), nlp=(b.nlp_kwh, b.status))
    comparisons = {name: _design_energy(program, d) for name, d in
                   (("primary", PRIMARY_DESIGN), ("paper_optimized", PAPER_OPTIMIZED_DESIGN),
                    ("reference", program.reference))}
    return RatioResult(best, runs, comparisons, [c.name for c in program.cycles], program.reference, str(program))


def _design_energy(program: RatioProgram, design: PlanetaryDesign, nlp: tuple | None = None) -> DesignEnergy:
    nlp_kwh, status = nlp if nlp is not None else nlp_energy_at(program, design)
    sim = simulate_designs(program, [[design.k, design.i1, design.i0]])
    return DesignEnergy(design, float(nlp_kwh), status, float(sim.dc_kwh[0]), float(sim.soc_kwh[0]),
                        {name: float(e[0]) for name, e in sim.per_cycle_kwh.items()}, int(sim.miss_steps[0]),
                        float(sim.missed_wheel_kwh[0]))


def optimise_ratios(cycles: Sequence[str | DriveCycle] = DEFAULT_CYCLES, n_starts: int = 6, seed: int = 0,
                    **build_options) -> RatioResult:
    """Build and solve the transmission-design NLP (see :func:`build_ratio_program`)."""
    return solve_ratio_program(build_ratio_program(cycles, **build_options), n_starts=n_starts, seed=seed)
