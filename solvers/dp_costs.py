"""Transition costs of the dynamic programme: rotor kinetic energy through the motors, shift energy
and an optional drivability penalty between consecutive intervals (DESIGN §3 "DP benchmark")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formulations.errors import InputError
from formulations.planetary import DualMotorPowertrain

MODE_REST = -1  # pseudo-mode of the rotors at rest before and after the cycle (no shift counted)



DEFAULT_MOTOR_EFFICIENCY = 0.9  # nominal η for rotor kinetic energy passing through a motor



DEFAULT_SHIFT_ENERGY_J = 50.0  # brake actuation per mode change (e.g. ~100 W for 0.5 s)



@dataclass(frozen=True)
class TransitionCosts:
    """Parameters of the transition cost between consecutive intervals (DESIGN §3).

    Attributes
    ----------
    inertia_mg1_kg_m2, inertia_mg2_kg_m2 : float
        Rotor inertias of MG1 and MG2, kg·m², ≥ 0.
    motor_efficiency : float
        Nominal efficiency η, in (0, 1], through which rotor kinetic energy passes.
    shift_energy_j : float
        Energy per mode change (brake actuation), J, ≥ 0.
    drivability_penalty_j : float
        Cost per mode change that is not energy (reported as a penalty), J, ≥ 0.
    """

    inertia_mg1_kg_m2: float
    inertia_mg2_kg_m2: float
    motor_efficiency: float = DEFAULT_MOTOR_EFFICIENCY
    shift_energy_j: float = DEFAULT_SHIFT_ENERGY_J
    drivability_penalty_j: float = 0.0

    def __post_init__(self) -> None:
        for name in ("inertia_mg1_kg_m2", "inertia_mg2_kg_m2", "shift_energy_j", "drivability_penalty_j"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"DP transition costs: {name} must be a finite number ≥ 0, got {value!r}")
        if not 0.0 < self.motor_efficiency <= 1.0:
            raise InputError(f"DP transition costs: motor_efficiency must be in (0, 1], got {self.motor_efficiency!r}")

    @classmethod
    def for_powertrain(cls, powertrain: DualMotorPowertrain, **overrides) -> TransitionCosts:
        """Transition costs with the rotor inertias of a powertrain's motors.

        Parameters
        ----------
        powertrain : DualMotorPowertrain
            Its motors' ``MotorSpec.rotor_inertia_kg_m2`` give the inertias.
        **overrides
            Other fields (``motor_efficiency``, ``shift_energy_j``, ``drivability_penalty_j``).

        Returns
        -------
        TransitionCosts
            The costs.
        """
        return cls(powertrain.mg1.spec.rotor_inertia_kg_m2, powertrain.mg2.spec.rotor_inertia_kg_m2, **overrides)

    @classmethod
    def zero(cls) -> TransitionCosts:
        """Transition costs that vanish: no coupling between steps, so the DP reduces to the per-step optimum.

        Returns
        -------
        TransitionCosts
            Zero inertias and shift energy, η = 1.
        """
        return cls(0.0, 0.0, 1.0, 0.0, 0.0)



def transition_cost_j(costs: TransitionCosts, mode_a, w1_a, w2_a, mode_b, w1_b, w2_b):
    """Cost of going from operating state a to state b at the next interval.

    The one function used by the recursion, by the rule's accounting and by the re-simulation check.

    Parameters
    ----------
    costs : TransitionCosts
        Inertias, nominal efficiency and shift costs.
    mode_a, mode_b : array_like of int
        Modes of the two states (``MODE_MG1``, ``MODE_MG2``, ``MODE_DUAL`` or ``MODE_REST``).
    w1_a, w2_a, w1_b, w2_b : array_like
        MG1 and MG2 speeds in the two states, rad/s. All six arrays broadcast together.

    Returns
    -------
    energy_j : ndarray
        Energy, J: Σ over the two rotors of ``max(ΔE/η, ΔE·η)`` plus ``shift_energy_j`` per mode change.
    penalty_j : ndarray
        ``drivability_penalty_j`` per mode change, J.

    Notes
    -----
    Each rotor's kinetic-energy change ``ΔE = ½·J·(ω_b² − ω_a²)`` passes through its motor: spinning up draws
    ΔE/η, spinning down returns ΔE·η. ``MODE_REST`` on either side is no shift. The cycle starts and ends with
    the rotors at rest, so over a cycle the lossless part of the kinetic-energy term telescopes to zero and
    what remains (the 1/η − η losses and the shifts) is what couples the steps; without it the DP would be
    the per-step optimum (tests/test_dp.py checks that limit exactly). The term counts the rotors' full
    energy change, part of which the rotating-mass factor δ of the road load also represents; both the DP
    and the rule are charged by this function, so their comparison is consistent.
    """
    eta = costs.motor_efficiency
    energy = 0.0
    for inertia, w_a, w_b in ((costs.inertia_mg1_kg_m2, w1_a, w1_b), (costs.inertia_mg2_kg_m2, w2_a, w2_b)):
        ke_a, ke_b = 0.5 * inertia * np.square(w_a), 0.5 * inertia * np.square(w_b)  # before broadcasting
        energy = energy + np.maximum(ke_b / eta - ke_a / eta, ke_b * eta - ke_a * eta)  # max(ΔE/η, ΔE·η)
    shift = is_shift(mode_a, mode_b)
    return energy + costs.shift_energy_j * shift, costs.drivability_penalty_j * shift



def is_shift(mode_a, mode_b):
    """Tell where two consecutive modes are a mode change.

    Parameters
    ----------
    mode_a, mode_b : array_like of int
        Modes of consecutive intervals; ``MODE_REST`` (before/after the cycle) is never a shift.

    Returns
    -------
    ndarray of bool
        True where the modes differ and neither is ``MODE_REST``, of the broadcast shape.
    """
    mode_a, mode_b = np.asarray(mode_a), np.asarray(mode_b)
    return (mode_a != mode_b) & (mode_a != MODE_REST) & (mode_b != MODE_REST)



def trajectory_transitions(costs: TransitionCosts, mode, omega_mg1, omega_mg2):
    """Total transition energy, penalty and number of shifts of trajectories, from rest to rest.

    Parameters
    ----------
    costs : TransitionCosts
        The transition costs.
    mode : array_like of int
        Mode of each interval, shape (n, T) (or (T,) for one trajectory).
    omega_mg1, omega_mg2 : array_like
        MG1 and MG2 speeds, rad/s, shape (n, T).

    Returns
    -------
    energy_j : ndarray
        Transition energy, J, shape (n,).
    penalty_j : ndarray
        Drivability penalty, J, shape (n,).
    shifts : ndarray of int
        Number of mode changes, shape (n,).
    """
    mode = np.atleast_2d(mode)
    n = mode.shape[0]
    rest_mode = np.full((n, 1), MODE_REST)
    zero = np.zeros((n, 1))
    m = np.concatenate([rest_mode, mode, rest_mode], axis=1)
    w1 = np.concatenate([zero, np.atleast_2d(omega_mg1), zero], axis=1)
    w2 = np.concatenate([zero, np.atleast_2d(omega_mg2), zero], axis=1)
    energy, penalty = transition_cost_j(costs, m[:, :-1], w1[:, :-1], w2[:, :-1], m[:, 1:], w1[:, 1:], w2[:, 1:])
    shifts = is_shift(m[:, :-1], m[:, 1:]).sum(axis=1)
    return energy.sum(axis=1), penalty.sum(axis=1), shifts
