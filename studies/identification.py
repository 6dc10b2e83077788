"""Identification: what must the paper's unpublished motors have been? Every donor motor model is fitted to
the paper's single-motor energies (Table 7), then asked, without refitting, for the paper's dual-motor
energies (Tables 5 and 7); the model that predicts those best becomes the reproduction's default.

Why (issue 12). The paper's efficiency maps (Fig. 3, eq. (23)) are pictures, its auxiliary consumption is
not stated and its text says nothing about regenerative braking, so the energies of Table 7 rest on
unknowns. Before this study the default (``param-pm100``) was an arbitrary donor; here the published
numbers choose.

Targets. The paper's single-motor Table 7 energies (NEDC 2.21, UDDS 2.36, WLTC 5.95 kWh), read from
``data/paper/paper_tables.toml`` (:func:`iotools.paths.paper_values`). Energy is the paper's figure,
ΔSOC × nominal pack energy (eqs. (24)–(25) with the pack of eqs. (11)–(12)), from the configured initial SOC,
simulated by :class:`studies.energy_comparison.Setup` — the same cars, strategy, battery and code path as
Table 7 (vehicle of Table 1, single motor through i0 = 8.28, road load of eq. (18)). The residuals are
**relative** errors ``E_c(θ)/E*_c − 1``: the three targets differ by a factor 2.7 in size but are published
to the same three digits, so each cycle counts alike.

Unknowns (per model, ≤ 3 continuous for 3 targets).

* ``aux_kw``, a constant auxiliary electrical load P_aux ∈ [0, 3] kW (HVAC, 12 V DC/DC, pumps, controllers:
  a few hundred W to ~3 kW in a passenger EV), drawn from the battery at every step, standstill included
  (:func:`solvers.simulate.simulate_single`). It adds ``P_aux × duration`` before the battery, so it
  separates from the motor losses by the cycles' durations (1180, 1369, 1800 s) against their loss
  content, which differ in ratio from cycle to cycle.
* ``loss_scale`` s ∈ [0.2, 5]: multiplies the donor's loss everywhere (the map's shape kept, its level free;
  :func:`iotools.components.make_motor`). A parametric model stays convex (its coefficients × s).
* ``regen`` on/off: discrete, both fitted. The fit decides where it can: the variant with the lower fit
  error is kept, unless the two fit errors differ by less than the targets' rounding (δ below), when the
  three energies cannot tell them apart and the hold-out error decides (like the model choice itself).
  Both variants are reported.

So a donor model has two continuous unknowns for three targets: one degree of freedom is left, and the
fit error says whether the donor's *shape* (how its loss moves between NEDC, UDDS and WLTC) is consistent
with the paper.

The free model (``free``): the parametric loss of :mod:`formulations.motor` (:class:`ParametricMotor`,
the one loss definition) restricted to ``P_loss = C + k_c·T² + k_e·ω²`` with normalised coefficients
(per peak power, peak torque and corner speed, :func:`formulations.motor.scaled_coefficients`), copper
(k_c) and iron (k_e) losses, physically bounded: k_c,n ∈ [0, 0.2] (copper loss at peak torque ≤ 20 % of
peak power) and k_e,n ∈ [0, 0.02] (no-load loss at the corner speed ≤ 2 % of peak power, ≤ 18 % at three
times the corner speed). Its two coefficients are a loss scale (k_c + k_e) and one shape coefficient
(k_e/(k_c + k_e)); with P_aux that makes three unknowns, the limit. The constant C is left at 0: it acts
while a motor is on, P_aux always, and the moving share of the three cycles is nearly the same, so C and
P_aux are the same unknown for these targets (``free_model.constant_vs_aux_cosine`` in results.json:
the cosine of their Jacobian columns). The free model is not a ``--motor-model`` name, so it is reported
beside the donors but cannot become the default.

``ideal`` is not a candidate: it has no loss to scale.

Fit. Bounded least squares (:func:`scipy.optimize.least_squares`, trust-region reflective) on the exact
simulator, started from the best point of a grid: the loss parameters on nodes (geometric in s; a k_c × k_e
grid for the free model) and, at each node, one vectorised simulation of all auxiliary loads on 5 nodes
(``auxiliary_power_w`` as an array, one battery run), a cubic in P_aux. ``fit_error_pct`` = RMS of the
three relative errors, %.

Determination. δ = half the last published digit over the smallest target (0.005/2.21 = 0.23 %): a
change below δ is invisible in the paper's numbers. (i) The Jacobian J of the residuals at the fit, its
columns × each parameter's bound width; its singular values and right singular vectors are the
combinations of parameters the targets see. A combination is *identified* when the change along it that
moves the RMS residual by δ is less than half the bound range (half-width ``δ·√3/σ`` < 0.5); ``rank`` counts
those. (ii) A 1-D profile of each parameter (the others refitted at each value, on the grid above, a smooth
interpolant between nodes): ``interval`` = the values whose profiled RMS stays within fit + δ, i.e. those the
paper's rounding cannot exclude.

Hold-out. Without refitting, each fitted model predicts the paper's four *distinct* dual-motor energies:
Table 7 NEDC 2.10, UDDS 2.18, WLTC 5.58 kWh on the optimised design (2.4, 1.8, 4.1) and Table 5's NEDC
2.26 kWh on the primary design (2.6, 1.9, 3.7) (Table 5's optimised 2.10 is Table 7's NEDC run, counted
once); designs and energies from paper_tables.toml. ``holdout_error_pct`` = RMS of those four relative
errors, %. The predicted savings (Table 7's "cost reduction") follow from the fitted single and predicted
dual energies.

Default by evidence. ``chosen_model`` = the eligible model (a ``--motor-model`` name) with the lowest
hold-out error, with its fitted P_aux, s and regeneration. Choosing by the hold-out spends it: once it has
picked the model, **no published number remains untouched** to test the choice (the Zibo column of
Table 7 is not one either: its traces are not public and ours are stand-ins). The hold-out error of the
chosen model is therefore an optimistic estimate of its error, not a test. :func:`shipped_default` gives
the rounded values the shipped configuration records (``data/configs``; ``python -m studies.identification
--write-default`` writes them) and ``reproduce_tables`` applies to every later study of its run; a test
recomputes the identification and fails when the shipped default differs.

The premise (the paper's Fig. 7/8 text: the single motor works mostly in the low-efficiency area at low
torque load; the dual motors move to higher efficiency and load). For every model at its fitted values,
on UDDS: the share of motor electrical energy (``|P_el|·dt``) and of motor-on points drawn at η < 80 % (eq. (23),
both quadrants) and the load rate (``|T|/T_peak``, mean over motor-on points), per motor and pooled.

results.json ``identification``: ``chosen_model``, ``chosen`` {model, aux_kw, loss_scale, regen},
``applied`` (whether this run's later studies use it), ``targets``, ``holdout_targets``, ``models[NAME]``
(``fit_error_pct``, ``holdout_error_pct``, ``aux_kw``, ``loss_scale``, ``regen``, ``determination``,
``single_kwh``, ``dual_kwh``, ``holdout``, ``saving_pct``, ``variants``), ``premise`` (list of rows),
``free_model``, ``delta_pct``. Tables ``identification_models`` and ``identification_premise``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import RegularGridInterpolator
from scipy.optimize import least_squares

from formulations.errors import InputError
from formulations.motor import MotorModel, ParametricMotor
from formulations.motor_losses import LOSS_TERMS
from formulations.planetary import DualMotorPowertrain
from formulations.units import W_PER_KW
from iotools.components import MOTOR_MODELS, make_motor
from iotools.config import CONFIG_DIR, load_config
from iotools.cycles import load_cycle
from iotools.paths import paper_values
from studies.common import StudyContext, StudyResult, add_config_flags, add_debug_flag, jsonable, run_cli
from studies.energy_comparison import Setup, saving_pct

CYCLES = ("NEDC", "UDDS", "WLTC")
AUX_BOUNDS_KW = (0.0, 3.0)
LOSS_SCALE_BOUNDS = (0.2, 5.0)
FREE_MODEL = "free"
FREE_BOUNDS = {"kc": (0.0, 0.2), "ke": (0.0, 0.02)}
LOW_EFFICIENCY = 0.80
PREMISE_CYCLE = "UDDS"
AUX_NODES = 5  # a cubic in P_aux through 5 nodes reproduces the simulator to < 1e-6 (relative)
IDENTIFIED_HALF_WIDTH = 0.5  # of the bound range
# rounding of the shipped default (and of what a run applies): 0.1 W of P_aux, 1e-4 of the loss scale
AUX_DECIMALS_KW = 4
SCALE_DECIMALS = 4
WHICH = ("mg1", "mg2", "baseline")


def candidate_models() -> tuple[str, ...]:
    """The donor models fitted (every ``--motor-model`` name but ``ideal``) and the free model."""
    return tuple(m for m in MOTOR_MODELS if m != "ideal") + (FREE_MODEL,)


# --------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class HoldoutTarget:
    label: str
    cycle: str
    design: str  # "optimized" or "primary" (Table 5's names)
    kwh: float


@dataclass(frozen=True)
class Targets:
    """The fit targets (single-motor energies, kWh) and the hold-out (dual-motor energies)."""

    single_kwh: dict[str, float]
    holdout: tuple[HoldoutTarget, ...]
    designs: dict[str, tuple[float, float, float]]  # (k, i1, i0)
    saving_pct: dict[str, float]

    @property
    def delta_pct(self) -> float:
        """Half the last published digit (0.005 kWh) over the smallest single-motor target, %."""
        return 100.0 * 0.005 / min(self.single_kwh.values())


def paper_targets() -> Targets:
    """Table 7's single- and dual-motor energies, Table 5's primary NEDC energy and both designs."""
    paper = paper_values()
    t5, t7 = paper["table5"], paper["table7"]
    designs = {name: (float(t5[name]["k"]), float(t5[name]["i1"]), float(t5[name]["i0"]))
               for name in ("optimized", "primary")}
    if abs(t5["optimized"]["nedc_energy_kwh"] - t7["NEDC"]["dual_kwh"]) > 1e-12:
        raise InputError("paper tables: Table 5's optimised NEDC energy is expected to be Table 7's NEDC dual run")
    holdout = tuple(HoldoutTarget(f"Table 7 {c}", c, "optimized", float(t7[c]["dual_kwh"])) for c in CYCLES)
    holdout += (HoldoutTarget("Table 5 NEDC primary", "NEDC", "primary", float(t5["primary"]["nedc_energy_kwh"])),)
    return Targets({c: float(t7[c]["single_kwh"]) for c in CYCLES}, holdout, designs,
                   {c: float(t7[c]["saving_pct"]) for c in CYCLES})


# --------------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class Candidate:
    """A motor model and its unknowns: ``aux_kw`` first, then the loss parameters."""

    name: str
    parameters: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @classmethod
    def of(cls, name: str) -> Candidate:
        if name == FREE_MODEL:
            return cls(name, ("aux_kw", "kc", "ke"), (AUX_BOUNDS_KW[0], FREE_BOUNDS["kc"][0], FREE_BOUNDS["ke"][0]),
                       (AUX_BOUNDS_KW[1], FREE_BOUNDS["kc"][1], FREE_BOUNDS["ke"][1]))
        if name not in MOTOR_MODELS or name == "ideal":
            raise InputError(f"identification: unknown candidate {name!r}; choose from {', '.join(candidate_models())}")
        return cls(name, ("aux_kw", "loss_scale"), (AUX_BOUNDS_KW[0], LOSS_SCALE_BOUNDS[0]),
                   (AUX_BOUNDS_KW[1], LOSS_SCALE_BOUNDS[1]))

    @property
    def eligible(self) -> bool:
        """Whether the model can become the default (a name ``--motor-model`` accepts)."""
        return self.name in MOTOR_MODELS

    @property
    def width(self) -> np.ndarray:
        return np.subtract(self.upper, self.lower)

    def motors(self, ctx: StudyContext, loss_params) -> dict[str, MotorModel]:
        """The three motors (``mg1``, ``mg2``, ``baseline``) at the loss parameters (all but aux_kw)."""
        specs = {w: ctx.motor_spec(w) for w in WHICH}
        if self.name == FREE_MODEL:
            kc, ke = (float(x) for x in loss_params)
            normalised = dict.fromkeys(LOSS_TERMS, 0.0) | {"kc": kc, "ke": ke}
            return {w: ParametricMotor(s, normalised, FREE_MODEL) for w, s in specs.items()}
        (scale,) = (float(x) for x in loss_params)
        return {w: make_motor(s, self.name, loss_scale=scale) for w, s in specs.items()}


def _cycles(ctx: StudyContext, names) -> dict:
    """The named cycles, loaded once per context."""
    cache = ctx.cache.setdefault("identification_cycles", {})
    for name in names:
        if name not in cache:
            cache[name] = load_cycle(name)
    return {name: cache[name] for name in names}


class Problem:
    """One candidate under one regeneration setting: the simulated energies as functions of its parameters."""

    def __init__(self, ctx: StudyContext, candidate: Candidate, regen: bool, targets: dict[str, float]) -> None:
        self.ctx, self.candidate, self.regen = ctx, candidate, regen
        self.targets = dict(targets)
        self.cycles = _cycles(ctx, self.targets)
        self.target_array = np.array(list(self.targets.values()))

    def setup(self, theta) -> Setup:
        """Both cars at ``theta`` = (aux_kw, loss parameters...)."""
        motors = self.candidate.motors(self.ctx, theta[1:])
        return Setup.from_motors(self.ctx, motors, self.regen, float(theta[0]) * W_PER_KW)

    def single_kwh(self, theta) -> np.ndarray:
        """Single-motor energy on every target cycle, kWh (n_cycles,)."""
        setup = self.setup(theta)
        return np.array([setup.single_result(c).energies_kwh()[0] for c in self.cycles.values()])

    def single_kwh_aux(self, loss_params, aux_kw: np.ndarray) -> np.ndarray:
        """Single-motor energies at many auxiliary loads, one vectorised run per cycle, kWh (n_cycles, n_aux)."""
        setup = self.setup((0.0, *loss_params))
        aux_w = np.asarray(aux_kw, dtype=float) * W_PER_KW
        return np.array([setup.single_result(c, auxiliary_power_w=aux_w).energies_kwh() for c in self.cycles.values()])

    def residuals(self, theta) -> np.ndarray:
        return self.single_kwh(theta) / self.target_array - 1.0


# --------------------------------------------------------------------------- fit
@dataclass
class Fit:
    """A fitted candidate variant (one regeneration setting)."""

    model: str
    regen: bool
    parameters: tuple[str, ...]
    theta: np.ndarray
    single_kwh: dict[str, float]
    fit_residual_pct: dict[str, float]  # per target cycle, %
    fit_error_pct: float
    jacobian: np.ndarray  # (n_targets, n_params), d residual / d parameter (parameter units)
    singular_values: np.ndarray  # of J × bound widths
    combinations: list[dict]
    rank: int
    profiles: dict[str, dict]
    at_bound: dict[str, bool]
    surrogate_min_rms_pct: float
    dual_kwh: dict[str, dict[str, float]] = field(default_factory=dict)  # design -> cycle -> kWh
    holdout: list[dict] = field(default_factory=list)
    holdout_error_pct: float = math.nan
    saving_pct: dict[str, float] = field(default_factory=dict)

    @property
    def values(self) -> dict[str, float]:
        return dict(zip(self.parameters, (float(x) for x in self.theta), strict=True))

    def as_dict(self) -> dict:
        v = self.values
        return {
            "regen": self.regen, "aux_kw": v["aux_kw"], "loss_scale": v.get("loss_scale"),
            "fitted": v, "at_bound": self.at_bound,
            "fit_error_pct": self.fit_error_pct, "holdout_error_pct": self.holdout_error_pct,
            "fit_residual_pct": self.fit_residual_pct, "single_kwh": self.single_kwh, "dual_kwh": self.dual_kwh,
            "holdout": self.holdout,
            "saving_pct": self.saving_pct,
            "determination": {
                "jacobian": {p: self.jacobian[:, j] for j, p in enumerate(self.parameters)},
                "singular_values": self.singular_values, "combinations": self.combinations, "rank": self.rank,
                "profiles": self.profiles, "surrogate_min_rms_pct": self.surrogate_min_rms_pct,
            },
        }


def _rms_pct(residuals: np.ndarray, axis=0) -> np.ndarray:
    return 100.0 * np.sqrt(np.mean(np.square(residuals), axis=axis))


def _nodes(candidate: Candidate, quick: bool) -> list[np.ndarray]:
    """Nodes of the loss parameters (geometric in the loss scale, uniform in the free coefficients)."""
    if candidate.name == FREE_MODEL:
        n = 4 if quick else 6
        return [np.linspace(lo, hi, n) for lo, hi in zip(candidate.lower[1:], candidate.upper[1:], strict=True)]
    n = 7 if quick else 11
    return [np.geomspace(*LOSS_SCALE_BOUNDS, n)]


class Surrogate:
    """Single-motor energies on the loss-parameter nodes × a cubic in P_aux (one vectorised run per node
    and cycle), interpolated between nodes by cubic splines: the start of the fit and its profiles."""

    def __init__(self, problem: Problem, nodes: list[np.ndarray]) -> None:
        self.problem, self.nodes = problem, nodes
        aux_nodes = np.linspace(*AUX_BOUNDS_KW, AUX_NODES)
        shape = tuple(n.size for n in nodes)
        coeffs = np.zeros(shape + (len(problem.targets), 4))
        worst = 0.0
        for idx in np.ndindex(*shape):
            e = problem.single_kwh_aux([nodes[d][i] for d, i in enumerate(idx)], aux_nodes)  # (n_c, n_aux)
            c = np.polynomial.polynomial.polyfit(aux_nodes, e.T, 3)  # (4, n_c)
            worst = max(worst, float(np.max(np.abs(np.polynomial.polynomial.polyval(aux_nodes, c) - e) / e)))
            coeffs[idx] = c.T
        self.coeffs = coeffs
        self.aux_fit_error = worst  # largest relative error of the cubics at their nodes
        method = "cubic" if min(shape) >= 4 else "linear"
        self._interp = RegularGridInterpolator(tuple(nodes), coeffs, method=method)

    def energies(self, loss_points: np.ndarray, aux_kw: np.ndarray) -> np.ndarray:
        """Energies (n_points, n_aux, n_cycles) at loss-parameter points (n_points, n_loss)."""
        c = self._interp(loss_points)  # (n_points, n_c, 4)
        powers = np.asarray(aux_kw, dtype=float)[:, None] ** np.arange(4)  # (n_aux, 4)
        return np.einsum("pcj,aj->pac", c, powers)

    def rms_pct(self, loss_points: np.ndarray, aux_kw: np.ndarray) -> np.ndarray:
        """RMS relative error (n_points, n_aux), %."""
        e = self.energies(loss_points, aux_kw)
        return _rms_pct(e / self.problem.target_array - 1.0, axis=-1)


def _fine_axes(candidate: Candidate, nodes: list[np.ndarray]) -> list[np.ndarray]:
    """The surrogate's evaluation grid: P_aux, then each loss parameter between its first and last node."""
    free = candidate.name == FREE_MODEL
    aux = np.linspace(candidate.lower[0], candidate.upper[0], 121 if free else 301)
    loss = [np.linspace(n[0], n[-1], 61) if free else np.geomspace(n[0], n[-1], 241) for n in nodes]
    return [aux, *loss]


def _profile(axis_values: np.ndarray, rms: np.ndarray, threshold: float) -> dict:
    """Interval of ``axis_values`` where the profiled ``rms`` ≤ threshold (linear between samples)."""
    inside = rms <= threshold
    if not inside.any():
        best = int(np.argmin(rms))
        lo = hi = float(axis_values[best])
    else:
        idx = np.flatnonzero(inside)
        lo, hi = float(axis_values[idx[0]]), float(axis_values[idx[-1]])
        i, j = idx[0], idx[-1]
        if i > 0:  # refine the crossing linearly
            lo = float(np.interp(threshold, [rms[i], rms[i - 1]], [axis_values[i], axis_values[i - 1]]))
        if j < axis_values.size - 1:
            hi = float(np.interp(threshold, [rms[j], rms[j + 1]], [axis_values[j], axis_values[j + 1]]))
    return {"interval": [lo, hi], "width": hi - lo,
            "spans_bounds": bool(inside[0] and inside[-1]) if inside.any() else False}


def _jacobian(problem: Problem, theta: np.ndarray) -> np.ndarray:
    """d residual / d parameter at ``theta`` by central differences (one-sided at a bound)."""
    c = problem.candidate
    lower, upper = np.array(c.lower), np.array(c.upper)
    jac = np.zeros((len(problem.targets), theta.size))
    for j in range(theta.size):
        h = 1e-3 * c.width[j]
        up, down = theta.copy(), theta.copy()
        up[j] = min(theta[j] + h, upper[j])
        down[j] = max(theta[j] - h, lower[j])
        jac[:, j] = (problem.residuals(up) - problem.residuals(down)) / (up[j] - down[j])
    return jac


def fit_candidate(ctx: StudyContext, model: str, regen: bool, targets: dict[str, float], quick: bool = False,
                  delta_pct: float | None = None) -> Fit:
    """Fit one candidate model with one regeneration setting to single-motor ``targets`` (cycle -> kWh).

    Parameters
    ----------
    ctx : StudyContext
        The configuration (vehicle, battery, specs, strategy, design).
    model : str
        A donor model name (``MOTOR_MODELS`` but ``ideal``) or ``free``.
    regen : bool
        Regenerative braking on or off.
    targets : dict
        Single-motor energies to fit, kWh (ΔSOC × nominal pack energy).
    quick : bool
        Fewer surrogate nodes (the fit itself is exact either way).
    delta_pct : float, optional
        Profile threshold above the fit's RMS error, % (default: the targets' rounding, 0.005 kWh over the
        smallest target).

    Returns
    -------
    Fit
        Fitted values, fit error (RMS of the relative errors, %), Jacobian, singular values, identified
        combinations and 1-D profiles.
    """
    candidate = Candidate.of(model)
    problem = Problem(ctx, candidate, regen, targets)
    delta = 100.0 * 0.005 / min(targets.values()) if delta_pct is None else delta_pct
    nodes = _nodes(candidate, quick)
    surrogate = Surrogate(problem, nodes)
    axes = _fine_axes(candidate, nodes)
    mesh = np.stack(np.meshgrid(*axes[1:], indexing="ij"), axis=-1).reshape(-1, len(nodes))
    rms = surrogate.rms_pct(mesh, axes[0])  # (n_loss_points, n_aux)
    best_loss, best_aux = np.unravel_index(int(np.argmin(rms)), rms.shape)
    x0 = np.array([axes[0][best_aux], *mesh[best_loss]])
    lower, upper = np.array(candidate.lower), np.array(candidate.upper)
    x0 = np.clip(x0, lower + 1e-9 * candidate.width, upper - 1e-9 * candidate.width)
    # the Jacobian by central differences with steps on the parameters' scale (1e-3 of the bound widths): scipy's
    # relative steps (x·diff_step) fall below the energies' rounding where a parameter sits near 0 (aux)
    sol = least_squares(problem.residuals, x0, jac=lambda th: _jacobian(problem, th), bounds=(lower, upper),
                        method="trf", x_scale=candidate.width, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
    theta = np.clip(sol.x, lower, upper)
    res = problem.residuals(theta)
    fit_rms = float(_rms_pct(res))
    jac = _jacobian(problem, theta)
    jw = jac * candidate.width[None, :]
    _, sv, vt = np.linalg.svd(jw, full_matrices=False)
    n_t = len(targets)
    combinations = []
    for s, v in zip(sv, vt, strict=True):
        v = v * np.sign(v[np.argmax(np.abs(v))])
        half = (delta / 100.0) * math.sqrt(n_t) / s if s > 0 else math.inf
        combinations.append({"vector": dict(zip(candidate.parameters, v, strict=True)), "singular_value": float(s),
                             "half_width": half, "identified": bool(half < IDENTIFIED_HALF_WIDTH)})
    # profiles on the surrogate: min over the other parameters, parameter by parameter
    grid = rms.reshape(tuple(a.size for a in axes[1:]) + (axes[0].size,))
    grid = np.moveaxis(grid, -1, 0)  # (aux, loss...)
    threshold = fit_rms + delta
    profiles = {}
    for j, name in enumerate(candidate.parameters):
        other = tuple(d for d in range(grid.ndim) if d != j)
        prof = grid.min(axis=other)
        profiles[name] = {**_profile(axes[j], prof, threshold), "values": axes[j][:: max(1, axes[j].size // 40)],
                          "rms_pct": prof[:: max(1, axes[j].size // 40)]}
    tol = 1e-6 * candidate.width
    at_bound = {p: bool(theta[j] <= lower[j] + tol[j] or theta[j] >= upper[j] - tol[j])
                for j, p in enumerate(candidate.parameters)}
    e = problem.single_kwh(theta)
    return Fit(model, regen, candidate.parameters, theta, dict(zip(problem.targets, e.tolist(), strict=True)),
               dict(zip(problem.targets, (100.0 * res).tolist(), strict=True)), fit_rms, jac, sv, combinations,
               sum(c["identified"] for c in combinations), profiles, at_bound,
               float(rms.min()))


def predict_holdout(ctx: StudyContext, fit: Fit, targets: Targets) -> Fit:
    """Dual-motor energies of ``fit`` on both paper designs (no refit), the hold-out errors and the savings."""
    problem = Problem(ctx, Candidate.of(fit.model), fit.regen, targets.single_kwh)
    setup = problem.setup(fit.theta)
    names = list(targets.designs)
    k, i1, i0 = (np.array([targets.designs[n][j] for n in names]) for j in range(3))
    setup = replace(setup, dual=DualMotorPowertrain(setup.dual.mg1, setup.dual.mg2, k, i1, i0))
    dual: dict[str, dict[str, float]] = {n: {} for n in names}
    for cycle, c in _cycles(ctx, sorted({h.cycle for h in targets.holdout})).items():
        e = setup.dual_result(c).energies_kwh()
        for n, value in zip(names, e, strict=True):
            dual[n][cycle] = float(value)
    rows, errors = [], []
    for h in targets.holdout:
        predicted = dual[h.design][h.cycle]
        err = predicted / h.kwh - 1.0
        errors.append(err)
        rows.append({"label": h.label, "cycle": h.cycle, "design": h.design, "paper_kwh": h.kwh,
                     "predicted_kwh": predicted, "error_pct": 100.0 * err})
    fit.dual_kwh = dual
    fit.holdout = rows
    fit.holdout_error_pct = float(_rms_pct(np.array(errors)))
    fit.saving_pct = {c: saving_pct(fit.single_kwh[c], dual["optimized"][c]) for c in fit.single_kwh}
    return fit


def _choose_variant(on: Fit, off: Fit, delta_pct: float) -> tuple[Fit, str]:
    if abs(on.fit_error_pct - off.fit_error_pct) > delta_pct:
        return (on, "fit") if on.fit_error_pct < off.fit_error_pct else (off, "fit")
    return (on, "holdout") if on.holdout_error_pct <= off.holdout_error_pct else (off, "holdout")


# --------------------------------------------------------------------------- premise (Figs 7-8)
def premise_rows(ctx: StudyContext, model: str, theta, regen: bool, at: str, cycle_name: str = PREMISE_CYCLE
                 ) -> list[dict]:
    """Share of motor energy and of motor-on points at η < 80 % (eq. (23)), efficiency over the cycle and load
    rate (``|T|/T_peak``), single and dual car, with ``model`` at ``theta`` = (aux_kw, loss parameters...).

    Parameters
    ----------
    ctx : StudyContext
        The configuration.
    model : str
        A candidate name.
    theta : sequence of float
        (aux_kw, loss parameters...), e.g. a fit's values or (0, 1) for a donor as shipped.
    regen : bool
        Regenerative braking.
    at : str
        Label of the parameter set (``fitted`` or ``as shipped``).
    cycle_name : str
        The cycle (UDDS, as the paper's Figs 7-8).

    Returns
    -------
    list of dict
        One row per motor (baseline; MG1, MG2 and both pooled).
    """
    problem = Problem(ctx, Candidate.of(model), regen, {cycle_name: 1.0})
    setup = problem.setup(np.asarray(theta, dtype=float))
    rs, rd = setup.compare(problem.cycles[cycle_name])
    motors = {
        "single": [("baseline", setup.single.motor, rs.omega_mg1_rad_s[0], rs.torque_mg1_nm[0], rs.dt_s)],
        "dual": [("MG1", setup.dual.mg1, rd.omega_mg1_rad_s[0], rd.torque_mg1_nm[0], rd.dt_s),
                 ("MG2", setup.dual.mg2, rd.omega_mg2_rad_s[0], rd.torque_mg2_nm[0], rd.dt_s)],
    }
    rows = []
    label = {"model": model, "at": at, "regen": regen, "aux_kw": float(theta[0])}
    for powertrain, items in motors.items():
        pooled = []
        for name, motor, w, t, dt in items:
            on = t != 0.0
            p_mech, p_el = t[on] * w[on], motor.electrical_power_w(w[on], t[on])
            points = (motor.efficiency(w[on], t[on]), np.abs(p_el) * dt[on],
                      np.where(p_mech >= 0, p_mech, -p_el) * dt[on], np.where(p_mech >= 0, p_el, -p_mech) * dt[on],
                      np.abs(t[on]) / motor.spec.max_torque_nm, dt[on])
            pooled.append(points)
            rows.append(label | {"powertrain": powertrain, "motor": name} | _premise_metrics(*points))
        if len(pooled) > 1:
            both = (np.concatenate(p) for p in zip(*pooled, strict=True))
            rows.append(label | {"powertrain": powertrain, "motor": "all"} | _premise_metrics(*both))
    return rows


def _premise_metrics(eta, energy, out, into, load, dt) -> dict:
    low = eta < LOW_EFFICIENCY
    total_e, total_t, total_in = float(energy.sum()), float(dt.sum()), float(into.sum())

    def share(num: float, den: float) -> float:
        return 100.0 * num / den if den > 0 else math.nan

    return {
        "energy_share_low_eta_pct": share(float(energy[low].sum()), total_e),
        "point_share_low_eta_pct": share(float(dt[low].sum()), total_t),
        "cycle_efficiency_pct": share(float(out.sum()), total_in),
        "load_rate_mean_pct": share(float((load * dt).sum()), total_t),
        "load_rate_energy_weighted_pct": share(float((load * energy).sum()), total_e),
        "on_time_s": total_t,
    }


# --------------------------------------------------------------------------- the identification
@dataclass
class Identification:
    targets: Targets
    variants: dict[str, dict[bool, Fit]]
    chosen_variant: dict[str, tuple[Fit, str]]
    chosen_model: str
    premise: list[dict]
    free_model: dict

    @property
    def chosen(self) -> Fit:
        return self.chosen_variant[self.chosen_model][0]


def identify(ctx: StudyContext, models: tuple[str, ...] | None = None, quick: bool = False,
             progress: bool = False, premise: bool = True) -> Identification:
    """Fit every candidate (both regeneration settings), predict the hold-out, choose the default.

    Parameters
    ----------
    ctx : StudyContext
        The configuration the cars are built from (its motor model, loss scale, auxiliary load and
        regeneration are not used: those are the unknowns).
    models : tuple of str, optional
        Candidates (default :func:`candidate_models`); at least one must be eligible.
    quick : bool
        Fewer surrogate nodes (profiles coarser; the fits are exact either way).
    progress : bool
        A tqdm bar over the candidates.
    premise : bool
        Also compute the premise table (UDDS operating points).

    Returns
    -------
    Identification
    """
    targets = paper_targets()
    models = candidate_models() if models is None else tuple(models)
    if not any(Candidate.of(m).eligible for m in models):
        raise InputError("identification: no eligible (--motor-model) candidate among " + ", ".join(models))
    delta = targets.delta_pct
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=2 * len(models), desc="identification", unit="fit", leave=False)
    variants: dict[str, dict[bool, Fit]] = {}
    for model in models:
        variants[model] = {}
        for regen in (True, False):
            fit = fit_candidate(ctx, model, regen, targets.single_kwh, quick, delta)
            variants[model][regen] = predict_holdout(ctx, fit, targets)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    chosen_variant = {m: _choose_variant(v[True], v[False], delta) for m, v in variants.items()}
    eligible = [m for m in models if Candidate.of(m).eligible]
    chosen_model = min(eligible, key=lambda m: (chosen_variant[m][0].holdout_error_pct, eligible.index(m)))
    rows = []
    if premise:
        for m in models:
            fit = chosen_variant[m][0]
            rows += premise_rows(ctx, m, fit.theta, fit.regen, "fitted")
            if m != FREE_MODEL:  # the donor as shipped: loss scale 1, no auxiliary load, regeneration on
                rows += premise_rows(ctx, m, (0.0, 1.0), True, "as shipped")
    free = _free_model_note(ctx, chosen_variant[FREE_MODEL][0], targets) if FREE_MODEL in models else {}
    return Identification(targets, variants, chosen_variant, chosen_model, rows, free)


def _free_model_note(ctx: StudyContext, fit: Fit, targets: Targets) -> dict:
    """Why the free model has no constant loss C: the cosine of the C and P_aux Jacobian columns at its fit."""
    problem = Problem(ctx, Candidate.of(FREE_MODEL), fit.regen, targets.single_kwh)
    base = problem.setup(fit.theta)
    h_c = 1e-3  # normalised constant loss (0.1 % of peak power)
    specs = {w: ctx.motor_spec(w) for w in WHICH}
    normalised = dict.fromkeys(LOSS_TERMS, 0.0) | {"kc": float(fit.theta[1]), "ke": float(fit.theta[2]), "C": h_c}
    with_c = Setup.from_motors(ctx, {w: ParametricMotor(s, normalised, FREE_MODEL) for w, s in specs.items()},
                               fit.regen, float(fit.theta[0]) * W_PER_KW)
    e0 = np.array([base.single_result(c).energies_kwh()[0] for c in problem.cycles.values()])
    e_c = np.array([with_c.single_result(c).energies_kwh()[0] for c in problem.cycles.values()])
    col_c = (e_c - e0) / problem.target_array
    col_aux = fit.jacobian[:, 0]
    cosine = float(col_c @ col_aux / (np.linalg.norm(col_c) * np.linalg.norm(col_aux)))
    return {"constant_vs_aux_cosine": cosine, "bounds": {k: list(v) for k, v in FREE_BOUNDS.items()},
            "eligible": False,
            "note": "not a --motor-model name: reported beside the donors, never the default"}


def convex_twin(model: str) -> str:
    """The model the convex programs (CasADi/CVXPY split, relaxation certificate, ratio NLP) need: a parametric
    model itself, a map model's fitted parametric twin (``map-<donor>`` -> ``param-<donor>``).

    Parameters
    ----------
    model : str
        A ``--motor-model`` name.

    Returns
    -------
    str
        A parametric (convex) model name, or ``ideal``.
    """
    family, _, donor = model.partition("-")
    return f"param-{donor}" if family == "map" else model


def shipped_default(ident: Identification) -> dict[str, dict]:
    """The configuration values the identification chooses (rounded as the shipped default records them)."""
    fit = ident.chosen
    v = fit.values
    return {
        "motors": {"model": ident.chosen_model, "loss_scale": round(v["loss_scale"], SCALE_DECIMALS)},
        "vehicle": {"auxiliary_power_kw": round(v["aux_kw"], AUX_DECIMALS_KW)},
        "strategy": {"regen": bool(fit.regen)},
    }


def configured_default(config) -> dict[str, dict]:
    """The same keys as :func:`shipped_default`, read from a configuration."""
    return {
        "motors": {"model": config.get("motors", "model"), "loss_scale": config.get("motors", "loss_scale")},
        "vehicle": {"auxiliary_power_kw": config.get("vehicle", "auxiliary_power_kw")},
        "strategy": {"regen": config.get("strategy", "regen")},
    }


# --------------------------------------------------------------------------- study
def _model_rows(ident: Identification) -> list[dict]:
    rows = []
    for model, variants in ident.variants.items():
        chosen, rule = ident.chosen_variant[model]
        for regen, fit in variants.items():
            v = fit.values
            row = {
                "model": model, "regen": regen, "kept": fit is chosen, "regen_decided_by": rule,
                "eligible": Candidate.of(model).eligible, "chosen_model": model == ident.chosen_model,
                "aux_kw": v["aux_kw"], "loss_scale": v.get("loss_scale", math.nan),
                "kc_norm": v.get("kc", math.nan), "ke_norm": v.get("ke", math.nan),
                "fit_error_pct": fit.fit_error_pct, "holdout_error_pct": fit.holdout_error_pct,
                "rank": fit.rank, "n_parameters": len(fit.parameters),
            }
            for p in fit.parameters:
                lo, hi = fit.profiles[p]["interval"]
                row[f"{p}_profile_lo"], row[f"{p}_profile_hi"] = lo, hi
            for c in CYCLES:
                row[f"single_{c}_kwh"] = fit.single_kwh[c]
                row[f"dual_{c}_kwh"] = fit.dual_kwh["optimized"][c]
                row[f"saving_{c}_pct"] = fit.saving_pct[c]
            row["dual_NEDC_primary_kwh"] = fit.dual_kwh["primary"]["NEDC"]
            rows.append(row)
    return rows


def _results(ident: Identification, applied: bool) -> dict:
    t = ident.targets
    models = {}
    for model, variants in ident.variants.items():
        chosen, rule = ident.chosen_variant[model]
        models[model] = {
            **chosen.as_dict(), "eligible": Candidate.of(model).eligible, "regen_decided_by": rule,
            "variants": {("regen_on" if r else "regen_off"): f.as_dict() for r, f in variants.items()},
        }
    default = shipped_default(ident)
    return {
        "chosen_model": ident.chosen_model,
        "chosen": {"model": ident.chosen_model, "aux_kw": default["vehicle"]["auxiliary_power_kw"],
                   "loss_scale": default["motors"]["loss_scale"], "regen": default["strategy"]["regen"]},
        "applied": applied,
        # a map winner would need its parametric twin in the convex programs; a parametric winner is its own
        "convex_programs_model": convex_twin(ident.chosen_model),
        "rule": "lowest hold-out error among --motor-model names; choosing by the hold-out leaves no untouched "
                "published number to test the choice",
        "targets": {"single_kwh": t.single_kwh, "saving_pct_paper": t.saving_pct},
        "holdout_targets": [{"label": h.label, "cycle": h.cycle, "design": h.design, "kwh": h.kwh}
                            for h in t.holdout],
        "designs": {n: dict(zip(("k", "i1", "i0"), d, strict=True)) for n, d in t.designs.items()},
        "delta_pct": t.delta_pct,
        "bounds": {"aux_kw": list(AUX_BOUNDS_KW), "loss_scale": list(LOSS_SCALE_BOUNDS),
                   **{k: list(v) for k, v in FREE_BOUNDS.items()}},
        "models": models,
        "premise": ident.premise,
        "free_model": ident.free_model,
    }


def apply_choice(ctx: StudyContext, ident: Identification) -> bool:
    """Make the identified model, loss scale, auxiliary load and regeneration the run's configuration,
    unless the user configured any of them (then nothing is changed). Returns whether it was applied."""
    default = shipped_default(ident)
    if not all(ctx.config.is_default(s, k) for s, items in default.items() for k in items):
        return False
    ctx.config = ctx.config.with_values(default, "identification")
    return True


def run(ctx: StudyContext) -> StudyResult:
    ident = identify(ctx, quick=ctx.quick, progress=ctx.options.progress)
    applied = apply_choice(ctx, ident)
    results = _results(ident, applied)
    tables = {"identification_models": pd.DataFrame(_model_rows(ident)),
              "identification_premise": pd.DataFrame(ident.premise)}
    c = ident.chosen
    summary = [
        f"chosen {ident.chosen_model} (regen {'on' if c.regen else 'off'}, aux {c.values['aux_kw']:.3f} kW, "
        f"loss scale {c.values['loss_scale']:.3f}): fit {c.fit_error_pct:.2f} %, hold-out {c.holdout_error_pct:.2f} %"
        + ("" if applied else " (not applied: the configuration sets these keys)"),
        "savings NEDC/UDDS/WLTC " + " / ".join(f"{c.saving_pct[k]:.1f}" for k in CYCLES) + " % (paper "
        + " / ".join(f"{ident.targets.saving_pct[k]:.1f}" for k in CYCLES) + " %)",
    ]
    return StudyResult("identification", results, tables, summary)


# --------------------------------------------------------------------------- shipped default (CLI)
_DEFAULT_FILES = {"motors": "motors.toml", "vehicle": "vehicle.toml", "strategy": "strategy.toml"}


def _toml_literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(float(value))


def write_default(values: dict[str, dict], config_dir: Path = CONFIG_DIR) -> list[Path]:
    """Write ``values`` ({section: {key: value}}) into the shipped TOML files, keeping their comments; a key
    missing from its section is added after the section header."""
    written = []
    for section, items in values.items():
        path = Path(config_dir) / _DEFAULT_FILES[section]
        lines = path.read_text().splitlines(keepends=True)
        for key, value in items.items():
            lines = _set_key(lines, section, key, _toml_literal(value), path)
        path.write_text("".join(lines))
        written.append(path)
    return written


def _set_key(lines: list[str], section: str, key: str, literal: str, path: Path) -> list[str]:
    current, header = None, None
    pattern = re.compile(rf"^(\s*{re.escape(key)}\s*=\s*)([^#\n]*?)(\s*#.*)?(\n?)$")
    for i, line in enumerate(lines):
        m = re.match(r"^\s*\[([^\]]+)\]", line)
        if m:
            current = m.group(1).strip()
            if current == section:
                header = i
            continue
        if current == section:
            km = pattern.match(line)
            if km:
                comment = km.group(3) or ""
                lines[i] = f"{km.group(1)}{literal}{comment}{km.group(4)}"
                return lines
    if header is None:
        raise InputError(f"{path}: no [{section}] section to record {key}")
    lines.insert(header + 1, f"{key} = {literal}\n")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m studies.identification",
        description="Fit every motor model to the paper's single-motor energies, predict its dual-motor energies, "
        "print the table and (with --write-default) record the winner as the shipped default.")
    parser.add_argument("--quick", action="store_true", help="coarser profiles (the fits are exact either way)")
    parser.add_argument("--models", default=None, help="comma-separated candidates (default: all)")
    parser.add_argument("--write-default", action="store_true",
                        help="write the winner into data/configs (motors.toml, vehicle.toml, strategy.toml)")
    parser.add_argument("--json", action="store_true", help="print results.json's identification entry")
    add_config_flags(parser)
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    ctx = StudyContext(config=load_config(args.config, args.set))
    models = tuple(m.strip() for m in args.models.split(",")) if args.models else None
    ident = identify(ctx, models, quick=args.quick, progress=sys.stderr.isatty())
    if args.json:
        print(json.dumps(jsonable(_results(ident, False)), sort_keys=True))
    else:
        table = pd.DataFrame(_model_rows(ident))
        cols = ["model", "regen", "kept", "aux_kw", "loss_scale", "kc_norm", "ke_norm", "fit_error_pct",
                "holdout_error_pct", "rank", "saving_NEDC_pct", "saving_UDDS_pct", "saving_WLTC_pct"]
        with pd.option_context("display.width", 200, "display.max_columns", 20):
            print(table[cols].to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print(f"chosen: {shipped_default(ident)}")
    if args.write_default:
        if args.config or args.set:
            raise InputError("--write-default records the shipped default: run it without --config/--set")
        for path in write_default(shipped_default(ident)):
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run_cli(main)
