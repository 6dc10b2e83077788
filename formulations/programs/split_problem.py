"""The batched speed-split problem of eq. (26): every speed-coupling step of every design at once.

At each step the torques are fixed by eq. (6) and ω_MG1 is free within the bounds that the speed
and torque limits give (eq. (26), :func:`formulations.planetary.coupling_speed_bounds`); ω_MG2
follows from eq. (5). Since ``T1·ω1 + T2·ω2 = T_c·ω_c`` whatever the split, minimising electrical
power is minimising ``P_loss,1(ω1) + P_loss,2(ω2(ω1))``. This module holds the problem object and
the solution packaging only; solvers are in :mod:`solvers.split` (grid reference) and
:mod:`formulations.programs.split` (the CasADi NLP and the CVXPY convex program).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formulations.motor import MotorModel
from formulations.planetary import coupling_mg2_speed, coupling_speed_bounds, coupling_torques


@dataclass(frozen=True)
class SplitProblem:
    """A batch of speed-coupling steps, arrays of shape (n,)."""

    mg1: MotorModel
    mg2: MotorModel
    k: np.ndarray
    i1: np.ndarray
    omega_c: np.ndarray  # carrier speed, rad/s
    torque_mg1: np.ndarray  # N·m (eq. (6))
    torque_mg2: np.ndarray
    lo: np.ndarray  # bounds of ω_MG1, rad/s
    hi: np.ndarray
    feasible: np.ndarray  # bool

    @property
    def size(self) -> int:
        return int(self.omega_c.size)

    def take(self, index) -> SplitProblem:
        """The sub-problem of the steps ``index`` (a slice, an index array or a mask)."""
        return SplitProblem(self.mg1, self.mg2, self.k[index], self.i1[index], self.omega_c[index],
                            self.torque_mg1[index], self.torque_mg2[index], self.lo[index], self.hi[index],
                            self.feasible[index])

    def mg2_speed(self, omega_mg1):
        """ω_MG2 for a given ω_MG1 (eq. (5)); ``omega_mg1`` of shape (n,) or (n, m)."""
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
