"""The speed split of eq. (26) in speed coupling: at each step pick ω_MG1 (ω_MG2 from eq. 5)
minimising the electrical power within the speed and torque limits.

Torques are fixed by eq. (6), so ``T1·ω1 + T2·ω2 = T_c·ω_c`` whatever the split and minimising
electrical power is minimising ``P_loss,1(ω1) + P_loss,2(ω2(ω1))``. This module holds the batched
problem (every speed-coupling step of every design at once) and the grid reference solver: a
grid of ``n_points`` speeds over the feasible interval, then, for convex (parametric) motor models,
a golden-section refinement inside the bracket around the best grid point (exact up to ``xtol``).
The CasADi and CVXPY programs of ``formulations.programs.split`` solve the same problem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formulations.motor import MotorModel
from formulations.planetary import (
    carrier_torque_from_mg1,
    carrier_torque_from_mg2,
    coupling_mg2_speed,
    coupling_speed_bounds,
    coupling_torques,
)

SPLIT_METHODS = ("grid", "casadi", "cvxpy")
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class SplitProblem:
    """A batch of speed-coupling steps, arrays of shape (n,)."""

    mg1: MotorModel
    mg2: MotorModel
    k: np.ndarray
    i1: np.ndarray
    omega_c: np.ndarray  # carrier speed, rad/s
    torque_mg1: np.ndarray  # N·m (eq. 6)
    torque_mg2: np.ndarray
    lo: np.ndarray  # bounds of ω_MG1, rad/s
    hi: np.ndarray
    feasible: np.ndarray  # bool

    @property
    def size(self) -> int:
        return int(self.omega_c.size)

    def mg2_speed(self, omega_mg1):
        """ω_MG2 for a given ω_MG1 (eq. 5); ``omega_mg1`` of shape (n,) or (n, m)."""
        return coupling_mg2_speed(_align(self.k, omega_mg1), _align(self.i1, omega_mg1),
                                  _align(self.omega_c, omega_mg1), omega_mg1)

    def loss_w(self, omega_mg1):
        """Total motor loss at ω_MG1, W (shape of ``omega_mg1``)."""
        return self.mg1.loss_w(omega_mg1, _align(self.torque_mg1, omega_mg1)) + self.mg2.loss_w(
            self.mg2_speed(omega_mg1), _align(self.torque_mg2, omega_mg1)
        )

    def electrical_power_w(self, omega_mg1):
        """Total DC electrical power at ω_MG1, W (shape of ``omega_mg1``)."""
        return (
            self.mg1.electrical_power_w(omega_mg1, _align(self.torque_mg1, omega_mg1))
            + self.mg2.electrical_power_w(self.mg2_speed(omega_mg1), _align(self.torque_mg2, omega_mg1))
        )


def _align(per_step: np.ndarray, like) -> np.ndarray:
    """A per-step array (n,) shaped to broadcast against ``like`` ((n,) or (n, m))."""
    return per_step if np.ndim(like) == 1 else per_step[:, None]


def build_split_problem(mg1: MotorModel, mg2: MotorModel, k, i1, omega_c, torque_c) -> SplitProblem:
    """Flattened problem for carrier speeds/torques ``omega_c``, ``torque_c`` (n,) of designs k, i1 (n,)."""
    arrays = np.broadcast_arrays(k, i1, omega_c, torque_c)
    k, i1, omega_c, torque_c = (np.asarray(a, dtype=float).ravel() for a in arrays)
    t1, t2 = coupling_torques(k, i1, torque_c)
    lo, hi, feasible = coupling_speed_bounds(k, i1, omega_c, t1, t2, mg1, mg2)
    return SplitProblem(mg1, mg2, k, i1, omega_c, t1, t2, lo, hi, feasible)


@dataclass(frozen=True)
class SplitSolution:
    """Optimal split per step: ω_MG1, ω_MG2 (rad/s), total loss and electrical power (W);
    infeasible steps carry NaN speeds and +inf power."""

    omega_mg1: np.ndarray
    omega_mg2: np.ndarray
    loss_w: np.ndarray
    electrical_power_w: np.ndarray
    feasible: np.ndarray
    method: str


def finish(problem: SplitProblem, omega_mg1: np.ndarray, method: str) -> SplitSolution:
    """Package a chosen ω_MG1 (NaN where infeasible) into a :class:`SplitSolution`."""
    ok = problem.feasible
    w1 = np.where(ok, omega_mg1, np.nan)
    w1_eval = np.where(ok, w1, 0.0)
    loss = np.where(ok, problem.loss_w(w1_eval), np.inf)
    power = np.where(ok, problem.electrical_power_w(w1_eval), np.inf)
    return SplitSolution(w1, np.where(ok, problem.mg2_speed(w1_eval), np.nan), loss, power, ok.copy(), method)


def solve_split_grid(
    problem: SplitProblem, n_points: int = 61, refine: bool | None = None, xtol_rad_s: float = 1e-5,
    chunk: int = 200_000,
) -> SplitSolution:
    """Grid reference: ``n_points`` speeds spanning [lo, hi] of each step; with ``refine`` (default:
    when both motor models are convex) a golden-section search in the bracket of the best point."""
    if n_points < 2:
        raise ValueError("n_points must be ≥ 2")
    if refine is None:
        refine = problem.mg1.convex and problem.mg2.convex
    n = problem.size
    lo = np.where(problem.feasible, problem.lo, 0.0)
    hi = np.where(problem.feasible, problem.hi, 0.0)
    best = np.empty(n)
    step = (hi - lo) / (n_points - 1)
    frac = np.linspace(0.0, 1.0, n_points)
    rows = max(1, chunk // n_points)
    for start in range(0, n, rows):  # chunks bound the memory of the (n, n_points) grid
        sl = slice(start, start + rows)
        sub = _subproblem(problem, sl)
        grid = lo[sl, None] + (hi[sl] - lo[sl])[:, None] * frac[None, :]
        best[sl] = grid[np.arange(grid.shape[0]), np.argmin(sub.loss_w(grid), axis=1)]
    if refine:
        a = np.maximum(lo, best - step)
        b = np.minimum(hi, best + step)
        best = golden_section(problem.loss_w, a, b, xtol_rad_s)
    return finish(problem, best, "grid")


def golden_section(fun, a: np.ndarray, b: np.ndarray, xtol: float) -> np.ndarray:
    """Vectorised golden-section minimisation of a unimodal ``fun`` on each [a_i, b_i]
    (one evaluation of ``fun`` over the batch per iteration)."""
    a, b = a.astype(float), b.astype(float)
    width = float(np.max(b - a)) if a.size else 0.0
    if width <= xtol:
        return 0.5 * (a + b)
    c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    fc, fd = fun(c), fun(d)
    for _ in range(int(np.ceil(np.log(xtol / width) / np.log(_GOLDEN)))):
        left = fc < fd  # the minimum lies in [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        c_new = np.where(left, b - _GOLDEN * (b - a), d)
        d_new = np.where(left, c, a + _GOLDEN * (b - a))
        f_new = fun(np.where(left, c_new, d_new))
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
    return 0.5 * (a + b)


def _subproblem(p: SplitProblem, sl: slice) -> SplitProblem:
    return SplitProblem(
        p.mg1, p.mg2, p.k[sl], p.i1[sl], p.omega_c[sl], p.torque_mg1[sl], p.torque_mg2[sl], p.lo[sl], p.hi[sl],
        p.feasible[sl],
    )


def park_idle_sun(torque_mg1, lo, hi, omega_mg1):
    """ω_MG1 with the sun parked where speed coupling carries no torque (``T_MG1 = 0``, so by eq. 6
    ``T_MG2 = 0`` too and every split costs nothing): ω_MG1 = 0 if [lo, hi] allows it, else the
    nearest bound. Elsewhere ``omega_mg1`` unchanged. Arrays broadcast."""
    return np.where(torque_mg1 == 0.0, np.clip(0.0, lo, hi), omega_mg1)


def solve_split(problem: SplitProblem, method: str = "grid", **options) -> SplitSolution:
    """Solve with ``grid`` (reference), ``casadi`` (IPOPT) or ``cvxpy`` (Clarabel)."""
    if method == "grid":
        return solve_split_grid(problem, **options)
    if method in ("casadi", "cvxpy"):
        from formulations.programs import split as programs  # optional heavy imports

        return programs.solve(problem, method, **options)
    raise ValueError(f"unknown split method {method!r}; choose one of {', '.join(SPLIT_METHODS)}")


def coupling_torque_capacity_nm(mg1: MotorModel, mg2: MotorModel, k, i1, omega_c, n_points: int = 61) -> np.ndarray:
    """Largest carrier torque speed coupling can deliver at ``omega_c`` (any sign of torque), N·m.

    ``max over ω1 of min((1+k)·T1_max(ω1), i1·(1+k)/k·T2_max(ω2(ω1)))`` on a grid of ω1 over
    MG1's speed range (a feasible point, so a lower bound of the true capacity); 0 where no ω1
    keeps both motors within their maximum speeds. Arrays (n,).
    """
    k, i1, omega_c = (np.asarray(a, dtype=float).ravel() for a in np.broadcast_arrays(k, i1, omega_c))
    w1 = mg1.spec.max_speed_rad_s * np.linspace(-1.0, 1.0, n_points)[None, :]
    w2 = coupling_mg2_speed(k[:, None], i1[:, None], omega_c[:, None], w1)
    kc, i1c = k[:, None], i1[:, None]
    cap = np.minimum(carrier_torque_from_mg1(kc, mg1.max_torque_nm(w1)),
                     carrier_torque_from_mg2(kc, i1c, mg2.max_torque_nm(w2)))
    return cap.max(axis=1)
