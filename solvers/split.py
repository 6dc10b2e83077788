"""The speed split of eq. (26) in speed coupling: at each step pick ω_MG1 (ω_MG2 from eq. (5))
minimising the electrical power within the speed and torque limits.

Torques are fixed by eq. (6), so ``T1·ω1 + T2·ω2 = T_c·ω_c`` whatever the split and minimising
electrical power is minimising ``P_loss,1(ω1) + P_loss,2(ω2(ω1))``. The batched problem (every
speed-coupling step of every design at once) is :mod:`formulations.programs.split_problem`; this
module holds the grid reference solver (:func:`solve_split_grid`) and the dispatcher
(:func:`solve_split`), which hands the CasADi and CVXPY programs (built in
:mod:`formulations.programs.split`, solved and certified in :mod:`solvers.split_programs`) the grid
as their fallback.
"""

from __future__ import annotations

import numpy as np

from formulations.programs.split_problem import (  # noqa: F401 - re-exported: the problem lives in formulations
    SplitProblem,
    SplitSolution,
    build_split_problem,
    finish,
)
from formulations.strategy import SPLIT_METHODS
from solvers import split_programs

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def solve_split_grid(
    problem: SplitProblem, n_points: int = 61, refine: bool | None = None, xtol_rad_s: float = 1e-5,
    chunk: int = 200_000,
) -> SplitSolution:
    """Grid reference solver of eq. (26): the best of ``n_points`` speeds spanning [lo, hi] of each step.

    With ``refine``, a golden-section search in the bracket around the best grid point follows
    (exact up to ``xtol_rad_s`` for convex motor models).

    Parameters
    ----------
    problem : SplitProblem
        The batch of speed-coupling steps.
    n_points : int
        Grid points per step, ≥ 2.
    refine : bool, optional
        Refine by golden section (default: when both motor models are convex).
    xtol_rad_s : float
        Width of the final golden-section bracket, rad/s.
    chunk : int
        Largest number of grid evaluations (steps × ``n_points``) held in memory at once.

    Returns
    -------
    SplitSolution
        The split of every step (``method="grid"``): speeds (rad/s), loss and electrical power (W).

    Raises
    ------
    ValueError
        When ``n_points < 2``.
    """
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
        sub = problem.take(sl)
        grid = lo[sl, None] + (hi[sl] - lo[sl])[:, None] * frac[None, :]
        best[sl] = grid[np.arange(grid.shape[0]), np.argmin(sub.loss_w(grid), axis=1)]
    if refine:
        a = np.maximum(lo, best - step)
        b = np.minimum(hi, best + step)
        best = golden_section(problem.loss_w, a, b, xtol_rad_s)
    return finish(problem, best, "grid")


def golden_section(fun, a: np.ndarray, b: np.ndarray, xtol: float) -> np.ndarray:
    """Vectorised golden-section minimisation of a unimodal ``fun`` on each [a_i, b_i].

    One evaluation of ``fun`` over the batch per iteration; the number of iterations is set by the
    widest bracket.

    Parameters
    ----------
    fun : callable
        Maps an array of shape (n,) to values of the same shape (unimodal in each entry).
    a, b : ndarray
        Brackets, shape (n,), ``a ≤ b``.
    xtol : float
        Width of the final bracket, in the unit of ``a`` and ``b``.

    Returns
    -------
    ndarray
        Midpoints of the final brackets, shape (n,).
    """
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


def park_idle_sun(torque_mg1, lo, hi, omega_mg1):
    """ω_MG1 with the sun parked where speed coupling carries no torque.

    Where ``T_MG1 = 0`` (so by eq. (6) ``T_MG2 = 0`` too and every split costs nothing) ω_MG1 = 0 if
    [lo, hi] allows it, else the nearest bound; elsewhere ``omega_mg1`` unchanged. Arrays broadcast.

    Parameters
    ----------
    torque_mg1 : ndarray
        MG1 torque, N·m.
    lo, hi : ndarray
        Bounds of ω_MG1, rad/s.
    omega_mg1 : ndarray
        The chosen MG1 speed, rad/s.

    Returns
    -------
    ndarray
        MG1 speed, rad/s, the broadcast shape of the inputs.
    """
    return np.where(torque_mg1 == 0.0, np.clip(0.0, lo, hi), omega_mg1)


def solve_split(problem: SplitProblem, method: str = "grid", **options) -> SplitSolution:
    """Solve eq. (26) for every step with ``grid`` (reference), ``casadi`` (IPOPT) or ``cvxpy`` (Clarabel).

    The programs' steps that fail certification fall back to the grid with a warning.

    Parameters
    ----------
    problem : SplitProblem
        The batch of speed-coupling steps.
    method : str
        One of :data:`formulations.strategy.SPLIT_METHODS`: ``grid``, ``casadi`` or ``cvxpy``.
    **options
        Options of :func:`solve_split_grid` (``n_points``, ``refine``, ``xtol_rad_s``, ``chunk``; for
        the programs they configure the fallback) and, for the programs, those of
        :func:`solvers.split_programs.solve_detailed`.

    Returns
    -------
    SplitSolution
        The split of every step: speeds (rad/s), loss and electrical power (W).

    Raises
    ------
    ValueError
        For an unknown method.
    """
    if method == "grid":
        return solve_split_grid(problem, **options)
    if method in ("casadi", "cvxpy"):
        grid_keys = {"n_points", "refine", "xtol_rad_s", "chunk"}
        grid_options = {key: value for key, value in options.items() if key in grid_keys}
        rest = {key: value for key, value in options.items() if key not in grid_keys}
        # steps the program does not solve to certified optimality are re-solved by the grid reference
        return split_programs.solve(problem, method, lambda sub: solve_split_grid(sub, **grid_options), **rest)
    raise ValueError(f"unknown split method {method!r}; choose one of {', '.join(SPLIT_METHODS)}")


