"""Eq. (26), the speed split in speed coupling, as explicit convex programs over a batch of steps.

At every step ``i`` of a :class:`~formulations.programs.split_problem.SplitProblem` the torques are
fixed by eq. (6), so eq. (26) is, separably over the steps (``T1·ω1 + T2·ω2 = T_c·ω_c`` whatever the split)::

    min over ω_MG1,i in [lo_i, hi_i]  of  P_loss,1(ω_MG1,i; T_MG1,i) + P_loss,2(ω_MG2,i; T_MG2,i),
    ω_MG2,i = (i1/k)·((1+k)·ω_c,i − ω_MG1,i)                                      (eq. (5))

This module builds, from arrays only, the CasADi NLP for IPOPT (:func:`build_casadi_program`) and the
CVXPY DPP program for Clarabel (:func:`build_cvxpy_program`), both printable (``print(program)``), and the
scaled parameter values of a batch (:func:`program_data`: speeds over each motor's corner speed, power in
kW). The loss is the one of :mod:`formulations.motor` (the model's ``speed_polynomial`` evaluated by
:func:`formulations.motor.evaluate_polynomial`) and ω_MG2 comes from
:func:`formulations.planetary.coupling_mg2_speed`. Only convex motor models (``motor.convex``: polynomial
loss) are accepted. Solving the programs and certifying every step is :mod:`solvers.split_programs`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi
import cvxpy as cp
import numpy as np

from formulations.errors import InputError
from formulations.motor import MotorModel
from formulations.motor_losses import evaluate_polynomial
from formulations.planetary import coupling_mg2_speed
from formulations.programs import IPOPT_BASE
from formulations.programs.split_problem import SplitProblem
from formulations.units import W_PER_KW

METHODS = ("casadi", "cvxpy")
MIN_BATCH = 32
CVXPY_BLOCK = 128  # steps per CVXPY program (see build_cvxpy_program's notes: DPP canonicalisation cost)


# --------------------------------------------------------------------------- shared pieces
def check_parametric(problem: SplitProblem) -> None:
    """Raise :class:`InputError` unless both motor models are convex (``motor.convex``: polynomial loss).

    Parameters
    ----------
    problem : SplitProblem
        The batch whose ``mg1`` and ``mg2`` are checked.

    Raises
    ------
    InputError
        When a motor is a map (non-convex) model; use ``split="grid"`` for those.
    """
    for name, motor in (("MG1", problem.mg1), ("MG2", problem.mg2)):
        if not motor.convex:
            raise InputError(
                f"split programs (casadi/cvxpy) need a parametric convex loss model; {name} is "
                f"{getattr(motor, 'model_name', type(motor).__name__)!r} — use split='grid' for map models"
            )


def scaled_polynomial(motor: MotorModel, torque_nm, speed_scale_rad_s: float, power_scale_w: float = W_PER_KW):
    """Coefficients of the motor's loss polynomial in ``x = |ω|/speed_scale``, in units of ``power_scale``.

    The change of variable ``|ω| = speed_scale·x`` applied to ``motor.speed_polynomial(torque_nm)``:
    the same loss, not a new model.

    Parameters
    ----------
    motor : MotorModel
        A convex motor model (``motor.convex``) whose loss polynomial is scaled.
    torque_nm : float or ndarray
        Motor torque, N·m, shape (n,) (one per step) or scalar.
    speed_scale_rad_s : float
        Speed unit of ``x``, rad/s (the programs use the motor's corner speed).
    power_scale_w : float
        Power unit of the result, W (default 1000: kW).

    Returns
    -------
    tuple of ndarray
        ``(b0, b1, b2, b3)`` with ``P_loss/power_scale = b0 + b1·x + b2·x² + b3·x³``; ``b0``, ``b1``
        have the shape of ``torque_nm``, ``b2``, ``b3`` are 0-d (torque-independent).

    Notes
    -----
    Scaling (DESIGN §3): the programs' variables are speeds over each motor's corner speed
    (``x = ω/ω_b``) and their objective is in kW, so that every coefficient is O(1); with rad/s and W
    Clarabel returns ``optimal_inaccurate`` on a UDDS-sized batch.
    """
    a = motor.speed_polynomial(torque_nm)
    return tuple(np.asarray(a_j, dtype=float) * speed_scale_rad_s**j / power_scale_w for j, a_j in enumerate(a))


def padded_size(n: int) -> int:
    """Batch size a program is built for: the next power of two, at least :data:`MIN_BATCH`.

    Parameters
    ----------
    n : int
        Number of steps of the problem.

    Returns
    -------
    int
        The smallest power of two ≥ ``n``, and at least :data:`MIN_BATCH` (32).

    Notes
    -----
    The CasADi NLP holds all steps at once; padding the batch to a power of two with trivial steps
    (``x ∈ [−1, 1]``, loss ``|x|``, optimum 0) means it is built once per padded size and cached.
    """
    return max(MIN_BATCH, 1 << max(0, int(n - 1).bit_length()))


@dataclass(frozen=True)
class ProgramData:
    """Numeric parameter values of one padded batch (scaled: speeds / corner speed, power in kW).

    All per-step arrays have shape (size,); the first ``n`` slots are the problem's steps, the
    others trivial padding (``x ∈ [−1, 1]``, loss ``|x|``), as are the problem's infeasible steps.

    Attributes
    ----------
    n : int
        Number of steps of the problem.
    size : int
        Number of slots of the program (≥ ``n``).
    active : ndarray of bool
        The problem's feasible steps (False on padding).
    lo, hi : ndarray
        Bounds of ``x1 = ω_MG1/ω_b1``, dimensionless.
    b1, b2 : tuple
        ``(b0, b1, b2, b3)`` of MG1's (``b1``) and MG2's (``b2``) scaled loss polynomial, kW
        (:func:`scaled_polynomial`); b0, b1 per step (size,), b2, b3 scalars.
    k, i1 : ndarray
        Planetary characteristic parameter and fixed-gear ratio of each step's design.
    omega_c : ndarray
        Carrier speed, rad/s.
    x2_offset, x2_slope : ndarray
        Eq. (5) in scaled speeds: ``x2 = x2_offset + x2_slope·x1``.
    scale1_rad_s, scale2_rad_s : float
        Corner speeds ω_b1, ω_b2 of MG1 and MG2, rad/s (the speed units of ``x1``, ``x2``).
    """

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
    """Scaled parameter values of ``problem`` padded to ``size`` (default :func:`padded_size`).

    Parameters
    ----------
    problem : SplitProblem
        The batch of speed-coupling steps (parametric motor models only).
    size : int, optional
        Number of program slots, ≥ ``problem.size`` (default :func:`padded_size` of it).

    Returns
    -------
    ProgramData
        The parameter values; infeasible steps are padded like the extra slots (trivial, optimum 0)
        and come back NaN from :func:`formulations.programs.split_problem.finish`.

    Raises
    ------
    InputError
        For a map motor model, or when the steps do not fit ``size``.
    """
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
IPOPT_DEFAULTS = {**IPOPT_BASE, "tol": 1e-10, "acceptable_tol": 1e-8, "max_iter": 200}


@dataclass(frozen=True)
class CasadiSplitProgram:
    """The eq. (26) NLP for ``size`` steps (CasADi, solved by IPOPT); ``print`` it to read it.

    Decision ``x = [x1; s1; s2]`` (scaled ω_MG1 and the epigraph variables of ``|x1|``, ``|x2|``),
    parameter vector ``p`` (per-step b0, b1 of both motors, k, i1, ω_c; scalar b2, b3 of both motors
    and the two corner speeds), constraints ``g ≥ 0``.

    Attributes
    ----------
    size : int
        Number of steps (slots) of the program.
    nlp : dict
        The CasADi NLP: ``x``, ``p``, ``f`` (objective, kW) and ``g``.
    solver : casadi.Function
        The IPOPT solver built from ``nlp``.
    ipopt_options : dict
        The IPOPT options it was built with.
    """

    size: int
    nlp: dict
    solver: casadi.Function
    ipopt_options: dict

    def parameter_vector(self, d: ProgramData) -> np.ndarray:
        """The numeric parameter vector ``p`` of the NLP for one batch.

        Parameters
        ----------
        d : ProgramData
            Scaled parameter values padded to ``self.size`` (:func:`program_data`).

        Returns
        -------
        ndarray
            ``p``, shape (7·size + 6,), in the order of the NLP's parameters.
        """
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
    """The eq. (26) NLP for a batch of ``size`` steps; cached per size and options.

    Parameters
    ----------
    size : int
        Number of steps (use :func:`padded_size`), ≥ 1.
    **ipopt_options
        IPOPT options overriding :data:`IPOPT_DEFAULTS`.

    Returns
    -------
    CasadiSplitProgram
        The NLP and its IPOPT solver.

    Notes
    -----
    An NLP over the stacked vector ``(x1, s1, s2)`` of all steps. ``|ω|`` is handled exactly, not
    smoothed: the loss is a polynomial in ``|ω|`` with non-negative coefficients, hence increasing in
    ``|ω|``, so the epigraph variables ``s ≥ x, s ≥ −x`` equal ``|x|`` at the optimum and the program
    is a smooth convex NLP (convex objective, linear constraints) with the same optimum as eq. (26):
    no ε error bound is needed, and intervals that straddle 0 need no special case.
    """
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
    """The eq. (26) convex program for ``size`` steps (CVXPY, DPP); ``print`` it to read it.

    Attributes
    ----------
    size : int
        Number of steps (slots) of the program.
    problem : cvxpy.Problem
        The program; objective in kW.
    x1 : cvxpy.Variable
        Scaled MG1 speed ``ω_MG1/ω_b1``, shape (size,).
    params : dict
        The ``cp.Parameter`` objects by name: ``lo``, ``hi``, ``x2_offset``, ``x2_slope`` and
        ``b0_m`` … ``b3_m`` for m = 1, 2.
    """

    size: int
    problem: cp.Problem
    x1: cp.Variable
    params: dict

    def set_parameters(self, d: ProgramData) -> None:
        """Set the program's parameter values to one batch (a DPP re-solve follows).

        Parameters
        ----------
        d : ProgramData
            Scaled parameter values padded to ``self.size`` (:func:`program_data`).
        """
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
    """The eq. (26) convex program for ``size`` steps, cached per size.

    Parameters
    ----------
    size : int
        Number of steps per program, ≥ 1 (default :data:`CVXPY_BLOCK`, 128).

    Returns
    -------
    CvxpySplitProgram
        The DPP program and its parameters.

    Notes
    -----
    The same convex program as the CasADi NLP, written with ``cp.abs`` (DCP: a non-negative
    combination of ``|x|, x², |x|³``) and parametrised for DPP (per-step loss coefficients, bounds and
    the affine map of eq. (5) are ``cp.Parameter``), so a re-solve for a new design or cycle re-uses
    the canonicalisation. A batch goes through the program a block of ``size`` steps at a time (the
    last block padded), each block a DPP re-solve with new parameter values; eq. (26) is separable,
    so blocking changes no optimum. One program over all steps would be slower: CVXPY's DPP
    canonicalisation stores the problem data as a tensor over (constraint rows × variables) ×
    parameter entries and re-orders it for the conic solver, at a cost quadratic in the number of
    steps per program, while Clarabel's solve is linear in it.
    """
    if size < 1:
        raise InputError(f"split program: batch size must be ≥ 1, got {size}")
    return _cvxpy_program_cached(int(size))


def clear_program_caches() -> None:
    """Forget the built programs (benchmarks time a cold build with it)."""
    _casadi_program_cached.cache_clear()
    _cvxpy_program_cached.cache_clear()


def motors_supported(mg1: MotorModel, mg2: MotorModel) -> bool:
    """Whether both motor models can be used by the split programs (parametric loss).

    Parameters
    ----------
    mg1, mg2 : MotorModel
        The two motor models.

    Returns
    -------
    bool
        True when both are convex (:attr:`formulations.motor.MotorModel.convex`: polynomial loss).
    """
    return mg1.convex and mg2.convex
