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
    """The time-sharing LP over one cycle: ``min Σ c·λ`` s.t. ``λ[t] ∈ Δ³``, ``λ = 0`` on excluded
    modes, ``½·Σ_t ‖λ[t] − λ[t−1]‖₁ ≤ shift_budget``. Returns the problem and its variables/constraints."""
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

