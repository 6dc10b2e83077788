"""The shift-budget linear program of the mode-choice relaxation (solved and certified by
:mod:`solvers.relaxation`).

Per step ``t`` mode ``m`` costs ``c[t, m]``; the one-hot mode choice is relaxed to time shares
``λ[t, ·]`` in the simplex, and the shift budget ``½·Σ_t ‖λ[t] − λ[t−1]‖₁ ≤ N`` bounds the number
of mode changes (for one-hot λ the left side counts the shifts).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from formulations.errors import InputError
from formulations.planetary import MODE_NAMES

N_MODES = len(MODE_NAMES)


def shift_lp(costs_kwh: np.ndarray, allowed: np.ndarray, shift_budget: float) -> tuple[cp.Problem, dict]:
    """The time-sharing LP of one design over one cycle (CVXPY).

    ``min Σ_t Σ_m c[t, m]·λ[t, m]`` s.t. ``λ[t] ∈ Δ³``, ``λ = 0`` on excluded modes and
    ``½·Σ_t ‖λ[t] − λ[t−1]‖₁ ≤ shift_budget`` (the ℓ1 norms through the epigraph variable ``jump``).

    Parameters
    ----------
    costs_kwh : ndarray
        Cost of each mode at each step, kWh, shape (n_steps, 3), modes in the order of ``MODE_NAMES``;
        entries of excluded modes are ignored.
    allowed : ndarray of bool
        Modes that can deliver each step, shape (n_steps, 3); every step needs one.
    shift_budget : float
        Bound ``N`` on the relaxed number of mode changes.

    Returns
    -------
    problem : cvxpy.Problem
        The LP (objective in kWh).
    parts : dict
        ``lambda`` (the time shares, (n_steps, 3)), ``jump`` ((n_steps − 1, 3)) and ``budget`` (the
        shift-budget constraint, whose dual value is the multiplier μ, kWh per shift).

    Raises
    ------
    InputError
        On mismatched shapes or a step with no allowed mode.
    """
    n_steps = costs_kwh.shape[0]
    if costs_kwh.shape != (n_steps, N_MODES) or allowed.shape != costs_kwh.shape:
        raise InputError(f"shift LP: costs and allowed modes must be (n_steps, {N_MODES})")
    if not allowed.any(axis=1).all():
        raise InputError("shift LP: a step has no allowed mode")
    lam = cp.Variable((n_steps, N_MODES), nonneg=True, name="lambda")
    jump = cp.Variable((max(n_steps - 1, 0), N_MODES), nonneg=True, name="jump")
    c = np.where(allowed, costs_kwh, 0.0)
    budget = 0.5 * cp.sum(jump) <= shift_budget
    constraints = [cp.sum(lam, axis=1) == 1, lam <= allowed.astype(float), budget]
    if n_steps > 1:
        constraints += [jump >= lam[1:] - lam[:-1], jump >= lam[:-1] - lam[1:]]
    problem = cp.Problem(cp.Minimize(cp.sum(cp.multiply(c, lam))), constraints)
    return problem, {"lambda": lam, "jump": jump, "budget": budget}

