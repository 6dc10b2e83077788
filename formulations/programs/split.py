"""Eq. (26), the speed split in speed coupling, as explicit optimisation programs over a whole batch.

For every speed-coupling step ``i`` of a batch (a :class:`solvers.split.SplitProblem`: all dual-mode
steps of a cycle, of any number of designs) the torques are fixed by eq. (6), so eq. (26)

    min over ω_MG1,i in [lo_i, hi_i]  of  P_loss,1(ω_MG1,i; T_MG1,i) + P_loss,2(ω_MG2,i; T_MG2,i),
    ω_MG2,i = (i1/k)·((1+k)·ω_c,i − ω_MG1,i)                                      (eq. (5))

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
  DPP (per-step loss coefficients, bounds and the affine map of eq. (5) are ``cp.Parameter``), so a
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

from dataclasses import dataclass
from functools import lru_cache

import casadi
import cvxpy as cp
import numpy as np

from formulations.errors import InputError
from formulations.motor import MotorModel, ParametricMotor, evaluate_polynomial
from formulations.planetary import coupling_mg2_speed
from formulations.programs.split_problem import SplitProblem
from formulations.units import W_PER_KW

METHODS = ("casadi", "cvxpy")
MIN_BATCH = 32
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
            "       x2_i = coupling_mg2_speed(k_i, i1_i, ω_c,i, ω_b1·x1_i)/ω_b2   (eq. (5))\n"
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
                f"x1 = ω_MG1/ω_b1, x2 = x2_offset + x2_slope·x1 (eq. (5)), power in kW:\n{self.problem}")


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


def clear_program_caches() -> None:
    """Forget the built programs (benchmarks time a cold build with it)."""
    _casadi_program_cached.cache_clear()
    _cvxpy_program_cached.cache_clear()


def motors_supported(mg1: MotorModel, mg2: MotorModel) -> bool:
    """True when both motor models can be used by the split programs (parametric loss)."""
    return isinstance(mg1, ParametricMotor) and isinstance(mg2, ParametricMotor)
