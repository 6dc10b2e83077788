"""Eq. (26), the speed split in speed coupling, as explicit optimisation programs over a whole batch.

For every speed-coupling step ``i`` of a batch (a :class:`solvers.split.SplitProblem`: all dual-mode
steps of a cycle, of any number of designs) the torques are fixed by eq. (6), so eq. (26)

    min over ω_MG1,i in [lo_i, hi_i]  of  P_loss,1(ω_MG1,i; T_MG1,i) + P_loss,2(ω_MG2,i; T_MG2,i),
    ω_MG2,i = (i1/k)·((1+k)·ω_c,i − ω_MG1,i)                                      (eq. 5)

is separable: a program holds many steps at once, its objective the sum of the steps' losses (the
mechanical part T1·ω1 + T2·ω2 = T_c·ω_c does not depend on the split). Two programs:

* **CasADi / IPOPT** (:func:`build_casadi_program`, :func:`solve_casadi`): an NLP over the
  stacked vector ``(x1, s1, s2)`` of all steps. ``|ω|`` is handled exactly, not smoothed: the loss
  is a polynomial in ``|ω|`` with non-negative coefficients, hence increasing in ``|ω|``, so the
  epigraph variables ``s ≥ x, s ≥ −x`` equal ``|x|`` at the optimum and the program is a smooth
  convex NLP (convex objective, linear constraints) with the same optimum as eq. (26) — no ε error
  bound is needed, and intervals that straddle 0 need no special case.
* **CVXPY / Clarabel** (:func:`build_cvxpy_program`, :func:`solve_cvxpy`): the same convex program
  written with ``cp.abs`` (DCP: a non-negative combination of ``|x|, x², |x|³``), parametrised for
  DPP (per-step loss coefficients, bounds and the affine map of eq. 5 are ``cp.Parameter``), so a
  re-solve for a new design or cycle re-uses the canonicalisation (see "Batches" below).

Both build the loss from the one definition in :mod:`formulations.motor`: the per-step coefficients
come from ``ParametricMotor.speed_polynomial`` (torque-dependent, so they are numeric parameters of
the program) and the objective is :func:`formulations.motor.evaluate_polynomial` applied to the
program's own ``|x|``; ω_MG2 comes from :func:`formulations.planetary.coupling_mg2_speed`.

Scaling (DESIGN §3): the decision variables are speeds divided by each motor's corner speed
(``x = ω/ω_b``) and the objective is in kW, i.e. the coefficients of the same polynomial after the
change of variable ``|ω| = ω_b·|x|`` (:func:`scaled_polynomial`); with rad/s and W Clarabel returns
``optimal_inaccurate`` on a UDDS-sized batch.

Batches. The CasADi NLP holds all steps at once, padded to a power of two (≥ 32) with trivial
steps (``x ∈ [−1, 1]``, loss ``|x|``, optimum 0) so that it is built once per padded size and
cached. The CVXPY program is built once for :data:`CVXPY_BLOCK` (128) steps and the batch goes
through it a block at a time (the last block padded), each block a DPP re-solve with new parameter
values — eq. (26) is separable, so blocking changes no optimum. Why not one CVXPY program over all
steps: CVXPY's DPP canonicalisation stores the problem data as a tensor over (constraint rows ×
variables) × parameter entries and re-orders it for the conic solver, which costs time quadratic
in the number of steps per program (measured here: 0.08 s for 128 steps, 1.3 s for 512, 17-40 s
for 2048), while Clarabel's solve is linear (≈ 50 µs per step). Infeasible steps of the problem are
padded the same way and come back NaN (``finish``).

Every solve is checked, per step, whatever the solver's status: :func:`certified_gap_w` bounds how
far the returned split's loss lies above the true minimum (the loss is convex in ω_MG1, so samples
around the answer give a piecewise-linear lower bound of the minimum, :func:`convex_lower_bound`);
a step whose gap exceeds ``CERT_ATOL_W + CERT_RTOL·loss`` (1 mW + 1e-7 of the loss), or whose
program did not report ``optimal`` (CVXPY), is reported by index in a ``warnings.warn`` and falls
back to a fallback solver — ``solvers.split.solve_split`` passes the grid reference; without one the
steps raise :class:`SplitNotConverged`; an unconverged number is never
returned. Only parametric (convex, polynomial) motor models are accepted; a map model raises
:class:`~formulations.errors.InputError` (use ``split="grid"``).

Build functions return printable program objects (``print(program)``); solve functions take a
program and a problem (python-control style). :func:`solve` is what ``solvers.split.solve_split``
dispatches to.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import casadi
import cvxpy as cp
import numpy as np

from formulations.errors import InputError
from formulations.motor import MotorModel, ParametricMotor, evaluate_polynomial
from formulations.planetary import coupling_mg2_speed
from formulations.programs.split_problem import SplitProblem, SplitSolution, finish
from formulations.units import W_PER_KW

METHODS = ("casadi", "cvxpy")
MIN_BATCH = 32
CERT_STEP_RAD_S = 1e-4  # smallest sample offset of the optimality certificate, rad/s
CERT_ATOL_W = 1e-3  # a step passes when its certified gap ≤ CERT_ATOL_W + CERT_RTOL·loss
CERT_RTOL = 1e-7
CVXPY_ACCEPTED = ("optimal",)
CVXPY_BLOCK = 128  # steps per CVXPY program (see the module notes: DPP canonicalisation cost)


# --------------------------------------------------------------------------- shared pieces
def check_parametric(problem: SplitProblem) -> None:
    """Raise :class:`InputError` unless both motors are parametric (polynomial, convex) models."""
    for name, motor in (("MG1", problem.mg1), ("MG2", problem.mg2)):
        if not isinstance(motor, ParametricMotor):
            raise InputError(
                f"split programs (casadi/cvxpy) need a parametric convex loss model; {name} is "
                f"{getattr(motor, 'model_name', type(motor).__name__)!r} — use split='grid' for map models"
            )


def scaled_polynomial(motor: ParametricMotor, torque_nm, speed_scale_rad_s: float, power_scale_w: float = W_PER_KW):
    """Coefficients of the motor's loss polynomial in ``x = |ω|/speed_scale`` and in units of
    ``power_scale`` (kW by default): the change of variable ``|ω| = speed_scale·x`` applied to
    ``motor.speed_polynomial(torque_nm)`` — the same loss, not a new model. Returns (b0, b1, b2, b3)."""
    a = motor.speed_polynomial(torque_nm)
    return tuple(np.asarray(a_j, dtype=float) * speed_scale_rad_s**j / power_scale_w for j, a_j in enumerate(a))


def padded_size(n: int) -> int:
    """Batch size a program is built for: the next power of two, at least :data:`MIN_BATCH`."""
    return max(MIN_BATCH, 1 << max(0, int(n - 1).bit_length()))


@dataclass(frozen=True)
class ProgramData:
    """Numeric parameter values of one padded batch (scaled: speeds / corner speed, power in kW).

    ``active`` marks the problem's feasible steps (the first ``n`` slots); all other slots are
    trivial padding (``x ∈ [−1, 1]``, loss ``|x|``)."""

    n: int
    size: int
    active: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    b1: tuple  # (b0, b1, b2, b3) of MG1; b0, b1 per step (size,), b2, b3 scalars
    b2: tuple
    k: np.ndarray
    i1: np.ndarray
    omega_c: np.ndarray  # rad/s
    x2_offset: np.ndarray  # eq. (5) in scaled speeds: x2 = x2_offset + x2_slope·x1
    x2_slope: np.ndarray
    scale1_rad_s: float
    scale2_rad_s: float


def program_data(problem: SplitProblem, size: int | None = None) -> ProgramData:
    """Scaled parameter values of ``problem`` padded to ``size`` (default :func:`padded_size`)."""
    check_parametric(problem)
    n = problem.size
    size = padded_size(n) if size is None else int(size)
    if size < n:
        raise InputError(f"split program: {n} steps do not fit a program of {size}")
    active = np.zeros(size, dtype=bool)
    active[:n] = problem.feasible
    w1s, w2s = problem.mg1.spec.corner_speed_rad_s, problem.mg2.spec.corner_speed_rad_s

    def pad(values, fill):
        out = np.full(size, fill, dtype=float)
        out[:n] = values
        return np.where(active, out, fill)

    lo, hi = pad(problem.lo / w1s, -1.0), pad(problem.hi / w1s, 1.0)
    c1 = scaled_polynomial(problem.mg1, problem.torque_mg1, w1s)
    c2 = scaled_polynomial(problem.mg2, problem.torque_mg2, w2s)
    b1 = (pad(c1[0], 0.0), pad(c1[1], 1.0), float(c1[2]), float(c1[3]))
    b2 = (pad(c2[0], 0.0), pad(c2[1], 1.0), float(c2[2]), float(c2[3]))
    k, i1, wc = pad(problem.k, 1.0), pad(problem.i1, 1.0), pad(problem.omega_c, 0.0)
    # eq. (5) is affine in ω_MG1: its offset and slope, from the one definition, in scaled speeds
    offset = coupling_mg2_speed(k, i1, wc, 0.0) / w2s
    slope = (coupling_mg2_speed(k, i1, wc, w1s) - coupling_mg2_speed(k, i1, wc, 0.0)) / w2s
    return ProgramData(n, size, active, lo, hi, b1, b2, k, i1, wc, offset, slope, w1s, w2s)


@dataclass
class SolveReport:
    """What a program solve did: solver status, the indices (into the problem) of steps that failed
    the check and fell back to the grid, and wall times (s)."""

    method: str
    status: str
    n_steps: int
    fallback_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    solve_time_s: float = float("nan")  # the solver's own time (all blocks), s
    iterations: int | None = None  # solver iterations (summed over blocks)
    max_certified_gap_w: float = float("nan")  # largest certified gap of the accepted steps, W


def convex_lower_bound(fun, lo: np.ndarray, hi: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Certified lower bound of ``min over [lo, hi]`` of a convex ``fun`` from samples, per row.

    ``points`` (n, m) are sample abscissae inside [lo_i, hi_i] (any order, repeats allowed); the
    end points are added. Between two neighbouring samples a convex function lies above the
    extension of each neighbouring chord (the chords left and right of the segment); the minimum
    over a segment of the larger of those two lines is taken exactly (at an end or where they
    cross). ``fun`` maps an (n, m) array to losses of the same shape."""
    t = np.sort(np.concatenate([lo[:, None], np.clip(points, lo[:, None], hi[:, None]), hi[:, None]], axis=1), axis=1)
    f = fun(t)
    dt = np.diff(t, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(dt > 0, np.diff(f, axis=1) / dt, np.nan)  # chord slopes, (n, m+1)
    n_seg = dt.shape[1]
    # chord left of segment j: the last non-empty chord before j; right: the first one after j
    idx = np.broadcast_to(np.arange(n_seg), dt.shape)
    valid = dt > 0
    left_idx = np.maximum.accumulate(np.where(valid, idx, -1), axis=1)  # last valid chord ≤ j
    left_idx = np.concatenate([np.full((dt.shape[0], 1), -1), left_idx[:, :-1]], axis=1)  # strictly before j
    right_src = np.where(valid, idx, n_seg)
    right_idx = np.minimum.accumulate(right_src[:, ::-1], axis=1)[:, ::-1]
    right_idx = np.concatenate([right_idx[:, 1:], np.full((dt.shape[0], 1), n_seg)], axis=1)  # strictly after j
    rows = np.arange(dt.shape[0])[:, None]

    def line(chord, at):  # the chord's line (through its right end) evaluated at ``at``
        c = np.clip(chord, 0, n_seg - 1)
        return f[rows, c + 1] + slope[rows, c] * (at - t[rows, c + 1])

    a, b = t[:, :-1], t[:, 1:]
    has_l, has_r = left_idx >= 0, right_idx < n_seg
    with np.errstate(invalid="ignore"):
        la, lb = line(left_idx, a), line(left_idx, b)
        ra, rb = line(right_idx, a), line(right_idx, b)
        la, lb = np.where(has_l, la, -np.inf), np.where(has_l, lb, -np.inf)
        ra, rb = np.where(has_r, ra, -np.inf), np.where(has_r, rb, -np.inf)
        ends = np.minimum(np.maximum(la, ra), np.maximum(lb, rb))
        # crossing of the two lines inside the segment (the max of two lines is smallest there)
        sl, sr = slope[rows, np.clip(left_idx, 0, n_seg - 1)], slope[rows, np.clip(right_idx, 0, n_seg - 1)]
        y = a + (ra - la) / (sl - sr)
        inside = has_l & has_r & (sl != sr) & (y > a) & (y < b)
        cross = np.where(inside, line(left_idx, np.where(inside, y, a)), np.inf)
    seg_min = np.where(valid, np.minimum(ends, cross), np.inf)
    bound = np.min(seg_min, axis=1)
    return np.where(np.any(valid, axis=1), bound, f[:, 0])  # a point interval: its value


def certified_gap_w(problem: SplitProblem, omega_mg1: np.ndarray) -> np.ndarray:
    """Certified bound on ``loss(ω) − min loss`` per step, W (0 on infeasible steps, inf on NaN or
    out-of-interval speeds): the loss is convex in ω_MG1 on [lo, hi] (parametric models), so
    :func:`convex_lower_bound` with samples at ``ω ± 10⁻⁴·4^j`` rad/s (j = 0..9) bounds the minimum."""
    ok = problem.feasible
    lo, hi = np.where(ok, problem.lo, 0.0), np.where(ok, problem.hi, 0.0)
    w = np.where(ok, omega_mg1, 0.0)
    slack = 1e-9 * np.maximum(1.0, np.abs(lo) + np.abs(hi))
    good = np.isfinite(w) & (w >= lo - slack) & (w <= hi + slack)
    w = np.clip(np.where(good, w, lo), lo, hi)
    offsets = CERT_STEP_RAD_S * 4.0 ** np.arange(10)
    points = w[:, None] + np.concatenate([-offsets, [0.0], offsets])[None, :]
    gap = problem.loss_w(w) - convex_lower_bound(problem.loss_w, lo, hi, points)
    return np.where(~ok, 0.0, np.where(good, np.maximum(gap, 0.0), np.inf))


def certify(problem: SplitProblem, omega_mg1: np.ndarray, atol_w: float = CERT_ATOL_W,
            rtol: float = CERT_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """``(passed, gap_w)`` per step: the certified gap and whether it is ≤ ``atol_w + rtol·loss``."""
    gap = certified_gap_w(problem, omega_mg1)
    ok = problem.feasible
    lo, hi = np.where(ok, problem.lo, 0.0), np.where(ok, problem.hi, 0.0)
    w = np.clip(np.nan_to_num(np.where(ok, omega_mg1, 0.0)), lo, hi)
    return gap <= atol_w + rtol * np.abs(problem.loss_w(w)), gap


Fallback = Callable[[SplitProblem], SplitSolution]


class SplitNotConverged(RuntimeError):
    """Steps the program did not solve to certified optimality, and no fallback was given."""


def _checked(problem: SplitProblem, omega_mg1: np.ndarray, report: SolveReport,
             fallback: Fallback | None) -> SplitSolution:
    """Certify the program's answer per step; failing steps are named and, with a ``fallback``
    solver (``solvers.split`` passes the grid reference), re-solved by it with a warning — else an
    error. An unconverged number is never returned."""
    ok = problem.feasible
    w = np.clip(np.where(ok, omega_mg1, np.nan), problem.lo, problem.hi)
    passed, gap = certify(problem, w)
    bad = np.flatnonzero(~passed)
    report.fallback_steps = bad
    report.max_certified_gap_w = float(np.max(gap[passed], initial=0.0))
    if bad.size:
        shown = ", ".join(str(i) for i in bad[:20]) + (" ..." if bad.size > 20 else "")
        what = (f"split ({report.method}): solver status {report.status!r}; {bad.size} of {problem.size} steps "
                f"not converged (indices {shown})")
        if fallback is None:
            raise SplitNotConverged(what)
        warnings.warn(f"{what} — using the fallback solver for them", RuntimeWarning, stacklevel=4)
        w[bad] = fallback(problem.take(bad)).omega_mg1
    return finish(problem, w, report.method)


# --------------------------------------------------------------------------- CasADi / IPOPT
IPOPT_DEFAULTS = {"tol": 1e-10, "acceptable_tol": 1e-8, "max_iter": 200, "print_level": 0, "sb": "yes",
                  "mu_strategy": "adaptive"}


@dataclass(frozen=True)
class CasadiSplitProgram:
    """The eq. (26) NLP for ``size`` steps: decision ``x = [x1; s1; s2]`` (scaled ω_MG1 and the
    epigraph variables of |x1|, |x2|), parameter vector ``p`` (per-step b0, b1 of both motors, k,
    i1, ω_c; scalar b2, b3 of both motors and the two corner speeds), constraints ``g ≥ 0``."""

    size: int
    nlp: dict
    solver: casadi.Function
    ipopt_options: dict

    def parameter_vector(self, d: ProgramData) -> np.ndarray:
        return np.concatenate([d.b1[0], d.b1[1], d.b2[0], d.b2[1], d.k, d.i1, d.omega_c,
                               [d.b1[2], d.b1[3], d.b2[2], d.b2[3], d.scale1_rad_s, d.scale2_rad_s]])

    def __str__(self) -> str:
        n = self.size
        return (
            f"eq. (26) speed-split NLP (CasADi, IPOPT), {n} steps, separable:\n"
            "  min_x  Σ_i  P1(s1_i) + P2(s2_i)                          [kW]\n"
            "    P_m(s) = evaluate_polynomial(s, b0_m,i, b1_m,i, b2_m, b3_m)  (speed_polynomial, scaled)\n"
            "  s.t. lo_i ≤ x1_i ≤ hi_i                                   (x1 = ω_MG1/ω_b1)\n"
            "       x2_i = coupling_mg2_speed(k_i, i1_i, ω_c,i, ω_b1·x1_i)/ω_b2   (eq. 5)\n"
            "       s1_i ≥ ±x1_i,  s2_i ≥ ±x2_i                          (exact |x|: loss increasing in |x|)\n"
            f"  variables {self.nlp['x'].numel()}, parameters {self.nlp['p'].numel()}, "
            f"constraints {self.nlp['g'].numel()}\n"
            f"  objective: {_short(self.nlp['f'])}"
        )


def _short(expr, limit: int = 300) -> str:
    text = str(expr)
    return text if len(text) <= limit else text[:limit] + " ..."


@lru_cache(maxsize=16)
def _casadi_program_cached(size: int, options: tuple) -> CasadiSplitProgram:
    ipopt = dict(options)
    sym = casadi.SX.sym
    x1, s1, s2 = sym("x1", size), sym("s1", size), sym("s2", size)
    b01, b11, b02, b12, k, i1, wc = (sym(name, size) for name in ("b0_1", "b1_1", "b0_2", "b1_2", "k", "i1", "omega_c"))
    b21, b31, b22, b32, w1s, w2s = (sym(name) for name in ("b2_1", "b3_1", "b2_2", "b3_2", "wb1", "wb2"))
    x2 = coupling_mg2_speed(k, i1, wc, w1s * x1) / w2s  # eq. (5)
    f = casadi.sum1(evaluate_polynomial(s1, b01, b11, b21, b31) + evaluate_polynomial(s2, b02, b12, b22, b32))
    g = casadi.vertcat(s1 - x1, s1 + x1, s2 - x2, s2 + x2)
    p = casadi.vertcat(b01, b11, b02, b12, k, i1, wc, b21, b31, b22, b32, w1s, w2s)
    nlp = {"x": casadi.vertcat(x1, s1, s2), "p": p, "f": f, "g": g}
    solver = casadi.nlpsol("split26", "ipopt", nlp, {"ipopt": ipopt, "print_time": False})
    return CasadiSplitProgram(size, nlp, solver, ipopt)


def build_casadi_program(size: int, **ipopt_options) -> CasadiSplitProgram:
    """The eq. (26) NLP for a batch of ``size`` steps (use :func:`padded_size`); cached per size and
    options. ``ipopt_options`` override :data:`IPOPT_DEFAULTS`."""
    if size < 1:
        raise InputError(f"split program: batch size must be ≥ 1, got {size}")
    options = {**IPOPT_DEFAULTS, **ipopt_options}
    return _casadi_program_cached(int(size), tuple(sorted(options.items())))


def solve_casadi(program: CasadiSplitProgram, problem: SplitProblem,
                 fallback: Fallback | None = None) -> tuple[SplitSolution, SolveReport]:
    """Solve ``problem`` with a built NLP; returns the checked solution and a :class:`SolveReport`."""
    d = program_data(problem)
    if d.size != program.size:
        raise InputError(f"split program built for {program.size} steps, problem padded to {d.size}")
    x0_1 = np.clip(0.5 * (d.lo + d.hi), d.lo, d.hi)
    x0_2 = d.x2_offset + d.x2_slope * x0_1
    x0 = np.concatenate([x0_1, np.abs(x0_1) + 0.1, np.abs(x0_2) + 0.1])
    inf = np.full(d.size, np.inf)
    lbx = np.concatenate([d.lo, np.zeros(2 * d.size)])
    ubx = np.concatenate([d.hi, inf, inf])
    out = program.solver(x0=x0, p=program.parameter_vector(d), lbx=lbx, ubx=ubx, lbg=0.0, ubg=np.inf)
    stats = program.solver.stats()
    report = SolveReport("casadi", str(stats.get("return_status")), problem.size,
                         solve_time_s=float(stats.get("t_wall_total", np.nan)), iterations=stats.get("iter_count"))
    # whatever the status, each step is certified on its own (an unconverged step fails and falls back)
    x1 = np.asarray(out["x"]).ravel()[: d.n] * d.scale1_rad_s
    return _checked(problem, x1, report, fallback), report


# --------------------------------------------------------------------------- CVXPY / Clarabel
class _Elementwise:
    """A per-step coefficient whose ``*`` is elementwise, as it is in numpy and CasADi (in CVXPY
    ``*`` between two vectors is a matrix product), so :func:`evaluate_polynomial` can be used as is."""

    def __init__(self, value) -> None:
        self.value = value

    def __mul__(self, other):
        return cp.multiply(self.value, other)

    __rmul__ = __mul__


@dataclass(frozen=True)
class CvxpySplitProgram:
    """The eq. (26) convex program for ``size`` steps (DPP): variable ``x1`` (ω_MG1/ω_b1) and the
    parameters in ``params``; ``problem`` is the :class:`cvxpy.Problem` (print it)."""

    size: int
    problem: cp.Problem
    x1: cp.Variable
    params: dict

    def set_parameters(self, d: ProgramData) -> None:
        values = {"lo": d.lo, "hi": d.hi, "x2_offset": d.x2_offset, "x2_slope": d.x2_slope,
                  "b0_1": d.b1[0], "b1_1": d.b1[1], "b2_1": d.b1[2], "b3_1": d.b1[3],
                  "b0_2": d.b2[0], "b1_2": d.b2[1], "b2_2": d.b2[2], "b3_2": d.b2[3]}
        for name, value in values.items():
            self.params[name].value = value

    def __str__(self) -> str:
        return (f"eq. (26) speed-split convex program (CVXPY, DPP={self.problem.is_dpp()}), {self.size} steps, "
                f"x1 = ω_MG1/ω_b1, x2 = x2_offset + x2_slope·x1 (eq. 5), power in kW:\n{self.problem}")


@lru_cache(maxsize=16)
def _cvxpy_program_cached(size: int) -> CvxpySplitProgram:
    x1 = cp.Variable(size, name="x1")
    par = {name: cp.Parameter(size, name=name) for name in ("lo", "hi", "x2_offset", "x2_slope")}
    for m in ("1", "2"):
        par[f"b0_{m}"] = cp.Parameter(size, nonneg=True, name=f"b0_{m}")
        par[f"b1_{m}"] = cp.Parameter(size, nonneg=True, name=f"b1_{m}")
        par[f"b2_{m}"] = cp.Parameter(nonneg=True, name=f"b2_{m}")
        par[f"b3_{m}"] = cp.Parameter(nonneg=True, name=f"b3_{m}")
    # eq. (5), affine in x1; x2 is a variable of its own so that the loss's arguments are
    # parameter-free (DPP: a parameter may multiply only parameter-free expressions)
    x2 = cp.Variable(size, name="x2")

    def loss(x, m):
        return evaluate_polynomial(cp.abs(x), par[f"b0_{m}"], _Elementwise(par[f"b1_{m}"]), par[f"b2_{m}"],
                                   par[f"b3_{m}"])

    objective = cp.Minimize(cp.sum(loss(x1, "1") + loss(x2, "2")))
    constraints = [x1 >= par["lo"], x1 <= par["hi"], x2 == par["x2_offset"] + cp.multiply(par["x2_slope"], x1)]
    problem = cp.Problem(objective, constraints)
    if not problem.is_dcp(dpp=True):  # pragma: no cover - a modelling error, not an input error
        raise RuntimeError("eq. (26) CVXPY program is not DPP")
    return CvxpySplitProgram(size, problem, x1, par)


def build_cvxpy_program(size: int = CVXPY_BLOCK) -> CvxpySplitProgram:
    """The eq. (26) convex program for ``size`` steps (default :data:`CVXPY_BLOCK`), cached per size."""
    if size < 1:
        raise InputError(f"split program: batch size must be ≥ 1, got {size}")
    return _cvxpy_program_cached(int(size))


def solve_cvxpy(program: CvxpySplitProgram, problem: SplitProblem, solver: str = cp.CLARABEL,
                solver_options: dict | None = None,
                fallback: Fallback | None = None) -> tuple[SplitSolution, SolveReport]:
    """Solve ``problem`` with a built convex program (Clarabel by default): the steps go through the
    program ``program.size`` at a time (the last block padded), each block a DPP re-solve."""
    size = program.size
    x1 = np.full(problem.size, np.nan)
    statuses, solve_time, iterations = [], 0.0, 0
    for start in range(0, problem.size, size):
        block = slice(start, min(start + size, problem.size))
        d = program_data(problem.take(block), size)
        program.set_parameters(d)
        try:
            program.problem.solve(solver=solver, **(solver_options or {}))
            status = str(program.problem.status)
        except cp.error.SolverError as exc:
            status = f"solver error: {exc}"
        statuses.append(status)
        stats = program.problem.solver_stats
        if stats is not None:
            solve_time += float(stats.solve_time or 0.0)
            iterations += int(stats.num_iters or 0)
        value = program.x1.value
        if status in CVXPY_ACCEPTED and value is not None:  # otherwise nothing is trusted: NaN -> fallback
            x1[block] = np.asarray(value, dtype=float)[: d.n] * d.scale1_rad_s
    status = statuses[0] if len(set(statuses)) == 1 else "; ".join(sorted(set(statuses)))
    report = SolveReport("cvxpy", status, problem.size, solve_time_s=solve_time, iterations=iterations)
    return _checked(problem, x1, report, fallback), report


# --------------------------------------------------------------------------- entry point
def solve_detailed(problem: SplitProblem, method: str, fallback: Fallback | None = None,
                   **options) -> tuple[SplitSolution, SolveReport]:
    """:func:`solve` plus its :class:`SolveReport`. ``options``: for ``casadi`` IPOPT options
    (``ipopt={...}``), for ``cvxpy`` ``solver`` / ``solver_options`` / ``block`` (steps per program).
    ``fallback`` re-solves steps that fail certification (see :func:`_checked`)."""
    check_parametric(problem)
    if method not in METHODS:
        raise InputError(f"split program: method must be one of {', '.join(METHODS)}, got {method!r}")
    if problem.size == 0:
        return finish(problem, np.zeros(0), method), SolveReport(method, "empty", 0)
    rest = dict(options)
    if method == "casadi":
        program = build_casadi_program(padded_size(problem.size), **rest.pop("ipopt", {}))
        if rest:
            raise InputError(f"split (casadi): unknown options {', '.join(rest)}")
        return solve_casadi(program, problem, fallback)
    program = build_cvxpy_program(int(rest.pop("block", CVXPY_BLOCK)))
    unknown = set(rest) - {"solver", "solver_options"}
    if unknown:
        raise InputError(f"split (cvxpy): unknown options {', '.join(sorted(unknown))}")
    return solve_cvxpy(program, problem, **rest, fallback=fallback)


def solve(problem: SplitProblem, method: str, fallback: Fallback | None = None, **options) -> SplitSolution:
    """Eq. (26) for every step of ``problem`` with ``casadi`` (IPOPT) or ``cvxpy`` (Clarabel), checked
    per step (failures go to ``fallback`` with a warning, or raise :class:`SplitNotConverged`)."""
    return solve_detailed(problem, method, fallback, **options)[0]


def clear_program_caches() -> None:
    """Forget the built programs (benchmarks time a cold build with it)."""
    _casadi_program_cached.cache_clear()
    _cvxpy_program_cached.cache_clear()


def motors_supported(mg1: MotorModel, mg2: MotorModel) -> bool:
    """True when both motor models can be used by the split programs (parametric loss)."""
    return isinstance(mg1, ParametricMotor) and isinstance(mg2, ParametricMotor)
