"""Transmission design limits: the ratio bounds of eq. (15), constraints (19)-(21), and the
maximum speed and maximum grade of a planetary design (k, i1, i0) — Table 5's columns.

One definition of each constraint serves the sizing programs, the ratios NLP, the PSO and the
grid search; every function broadcasts over arrays of designs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formulations.design import K_BOUNDS, SINGLE_FINAL_DRIVE
from formulations.errors import InputError
from formulations.motor import MG1_SPEC, MG2_SPEC, MotorSpec
from formulations.planetary import mg1_carrier_ratio, mg2_carrier_ratio
from formulations.units import grade_pct_to_rad, kmh_to_ms, rad_to_grade_pct
from formulations.vehicle import Vehicle, road_load_force_n

KMH_PER_RPM_M = 2.0 * math.pi * 3.6 / 60.0  # eq. (13): u [km/h] = 0.377·r [m]·n [rpm]/i, 0.377 = 2π·3.6/60 exactly
PAPER_KMH_PER_RPM_M = 0.377  # the paper's rounded constant of eq. (13), used only where Table 5 is printed


def _traction_per_torque(vehicle: Vehicle) -> float:
    """r/η_t: wheel-torque to motor-side conversion used in (15), (19), (20), m."""
    return vehicle.wheel_radius_m / vehicle.transmission_efficiency


def grade_force_n(vehicle: Vehicle, grade_pct: float | None = None) -> float:
    """m·g·(f·cos α + sin α) at the target grade (Table 1: 28 %), N: the road load (eq. (18) with grade)
    without aero and inertia, as in (15) and (19)."""
    alpha = grade_pct_to_rad(vehicle.max_grade_pct if grade_pct is None else grade_pct)
    return float(road_load_force_n(vehicle, 0.0, grade_rad=alpha, moving=True))


def ratio_bounds(vehicle: Vehicle, max_torque_nm: float, max_speed_rpm: float) -> tuple[float, float]:
    """Eq. (15): total-ratio interval [grade limit, top-speed limit] for one motor."""
    low = grade_force_n(vehicle) * _traction_per_torque(vehicle) / max_torque_nm
    high = KMH_PER_RPM_M * max_speed_rpm * vehicle.wheel_radius_m / vehicle.max_speed_kmh
    return low, high


def min_mg1_ratio(vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC) -> float:
    """Lower bound of i0·(1+k) from (19): MG1 alone climbs the target grade (eq. (15)'s grade limit for MG1)."""
    return ratio_bounds(vehicle, mg1.max_torque_nm, mg1.max_speed_rpm)[0]


def adhesion_force_n(vehicle: Vehicle) -> float:
    """``F_Z·φ`` of (20): the driven axle's share of the weight times the adhesion coefficient, N."""
    return vehicle.driven_axle_load_share * vehicle.weight_n * vehicle.adhesion_coefficient


def max_mg1_ratio(vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC) -> float:
    """Upper bound of i0·(1+k) from (20): MG1's peak tractive force stays below adhesion
    ``F_Z·φ`` (F_Z = driven-axle share of the weight)."""
    return adhesion_force_n(vehicle) * _traction_per_torque(vehicle) / mg1.max_torque_nm


def climb_force_n(vehicle: Vehicle) -> float:
    """Bracket of eq. (14): ``m·g·(f·cos α + sin α) + C_D·A·u_i²/21.15`` at the target grade and
    climbing speed (Table 1: 28 % at 20 km/h), N — the road load of eq. (18) with a = 0."""
    alpha = grade_pct_to_rad(vehicle.max_grade_pct)
    return float(road_load_force_n(vehicle, kmh_to_ms(vehicle.grade_speed_kmh), grade_rad=alpha))


def mg1_min_torque_nm(vehicle: Vehicle, total_ratio):
    """Eq. (14): smallest MG1 peak torque that climbs the target grade at ``grade_speed_kmh``
    through the MG1-mode total ratio ``i_MGX = i0·(1+k)``, N·m: ``F_climb·r/(i_MGX·η_t)``."""
    return climb_force_n(vehicle) * _traction_per_torque(vehicle) / np.asarray(total_ratio, dtype=float)


def coupled_max_speed_kmh(k, i1, i0, vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC, mg2: MotorSpec = MG2_SPEC,
                          kmh_per_rpm_m: float = KMH_PER_RPM_M):
    """Kinematic top speed in speed coupling, both motors at maximum speed (Willis, eq. (5)), km/h.

    ``u = 0.377·r·(n1/(1+k) + k·n2/(i1·(1+k)))/i0`` — the right-hand side of (21) solved for u.

    Parameters
    ----------
    k, i1, i0 : array_like
        Design parameters (broadcast).
    vehicle : Vehicle
        Wheel radius.
    mg1, mg2 : MotorSpec
        Maximum speeds of the motors.
    kmh_per_rpm_m : float
        The constant of eq. (13): exact 2π·3.6/60 by default; :data:`PAPER_KMH_PER_RPM_M` reproduces
        the paper's rounding (Table 5).

    Returns
    -------
    ndarray
        Top speed, km/h.
    """
    k, i1, i0 = _as_arrays(k, i1, i0)
    carrier_rpm = mg1.max_speed_rpm / (1 + k) + k * mg2.max_speed_rpm / (i1 * (1 + k))
    return kmh_per_rpm_m * carrier_rpm * vehicle.wheel_radius_m / i0


def constraint_values(k, i1, i0, vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC, mg2: MotorSpec = MG2_SPEC):
    """Constraints (19)-(21) as ``g ≤ 0`` (dimensionless, scaled by their bound), shape (..., 3).

    (19) grade: ``min_ratio − i0·(1+k) ≤ 0``; (20) adhesion: ``i0·(1+k) − max_ratio ≤ 0``;
    (21) top speed: ``u_max − coupled_max_speed ≤ 0``.
    Symbolic (CasADi) k, i1, i0 pass through: the result is then the column ``vertcat(g19, g20, g21)``.
    """
    k, i1, i0 = _as_arrays(k, i1, i0)
    total = i0 * (1 + k)
    lo, hi = min_mg1_ratio(vehicle, mg1), max_mg1_ratio(vehicle, mg1)
    g19 = (lo - total) / lo
    g20 = (total - hi) / hi
    g21 = (vehicle.max_speed_kmh - coupled_max_speed_kmh(k, i1, i0, vehicle, mg1, mg2)) / vehicle.max_speed_kmh
    if _is_symbolic(g19):
        import casadi  # only reached with CasADi arguments

        return casadi.vertcat(g19, g20, g21)
    return np.stack([g19, g20, g21], axis=-1)


def _is_symbolic(x) -> bool:
    """True for CasADi expressions (SX/MX/DM), which the constraint functions pass through unchanged."""
    return type(x).__module__.split(".")[0] == "casadi"


def _as_arrays(*values):
    """numpy float arrays, or the values unchanged when any is a CasADi expression (one body, two algebras)."""
    if any(_is_symbolic(v) for v in values):
        return values
    return tuple(np.asarray(v, dtype=float) for v in values)


def is_feasible(k, i1, i0, vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC, mg2: MotorSpec = MG2_SPEC, tol: float = 1e-12):
    """True where (19)-(21) and the k bounds hold."""
    k_arr = np.asarray(k, dtype=float)
    in_bounds = (k_arr >= K_BOUNDS[0]) & (k_arr <= K_BOUNDS[1])
    return in_bounds & np.all(constraint_values(k, i1, i0, vehicle, mg1, mg2) <= tol, axis=-1)


def grade_from_force(vehicle: Vehicle, force_n):
    """Steepest grade (%) where ``m·g·(f·cos α + sin α) = force_n`` (no aero, as in eq. (19))."""
    f = vehicle.rolling_coefficient
    x = np.clip(np.asarray(force_n, dtype=float) / (vehicle.weight_n * np.hypot(1.0, f)), -1.0, 1.0)
    return rad_to_grade_pct(np.arcsin(x) - np.arctan(f))


def mg1_max_grade_pct(k, i0, vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC):
    """Maximum grade in MG1 mode at MG1's stall torque (eq. (2)), %: Table 5's climbing grade.

    Speed coupling cannot exceed it (its carrier torque is capped by MG1's share, eq. (6)); MG2 mode
    can when ``i1/k > T_MG1,max/T_MG2,max`` — :mod:`solvers.performance` takes the best mode."""
    force = mg1.max_torque_nm * mg1_ratio(k, i0) / _traction_per_torque(vehicle)
    return grade_from_force(vehicle, force)


def single_max_speed_kmh(vehicle: Vehicle, spec: MotorSpec, ratio: float = SINGLE_FINAL_DRIVE) -> float:
    """Kinematic top speed of the single-motor car (eq. (13) at the maximum speed), km/h."""
    return float(spec.max_speed_rpm * speed_ratio_kmh_per_rpm(vehicle, ratio))


def speed_ratio_kmh_per_rpm(vehicle: Vehicle, total_ratio):
    """Eq. (13): vehicle speed per motor rpm for a total ratio, ``u = 0.377·r·n/i`` (km/h/rpm)."""
    return KMH_PER_RPM_M * vehicle.wheel_radius_m / np.asarray(total_ratio, dtype=float)


def motor_rpm_at(vehicle: Vehicle, speed_kmh, total_ratio):
    """Eq. (13) solved for n: motor speed (rpm) at a vehicle speed (km/h) through ``total_ratio``."""
    return np.asarray(speed_kmh, dtype=float) / speed_ratio_kmh_per_rpm(vehicle, total_ratio)


def mg1_ratio(k, i0):
    """Total ratio MG1 -> wheel in MG1 mode, ``i0·(1+k)``: eq. (1) times the final drive.

    Parameters
    ----------
    k, i0 : array_like
        Planetary characteristic parameter and final-drive ratio.

    Returns
    -------
    ndarray
        ω_MG1/ω_wheel.
    """
    return np.asarray(i0, float) * mg1_carrier_ratio(np.asarray(k, float))


def mg2_ratio(k, i1, i0):
    """Total ratio MG2 -> wheel in MG2 mode, ``i0·i1·(1+k)/k``: eq. (3) times the final drive.

    Parameters
    ----------
    k, i1, i0 : array_like
        Planetary characteristic parameter, MG2 gear ratio and final-drive ratio.

    Returns
    -------
    ndarray
        ω_MG2/ω_wheel.
    """
    return np.asarray(i0, float) * mg2_carrier_ratio(np.asarray(k, float), np.asarray(i1, float))


@dataclass(frozen=True)
class SearchBox:
    """Bounds of (k, i1, i0) for the PSO and the grid, with where each comes from."""

    lower: np.ndarray  # (3,)
    upper: np.ndarray
    notes: dict[str, str]

    def as_dict(self) -> dict:
        return {name: [float(lo), float(hi)] for name, lo, hi in zip(("k", "i1", "i0"), self.lower, self.upper,
                                                                      strict=True)}


def search_box(vehicle: Vehicle | None = None, mg1=MG1_SPEC, mg2=MG2_SPEC) -> SearchBox:
    """The (k, i1, i0) box, derived from the structural k range, eq. (15) and (19)-(21).

    * k ∈ K_BOUNDS = [1.5, 4] (section 3.3.1).
    * i0: (19)-(20) confine the MG1-mode ratio ``i0·(1+k)`` to [grade bound, adhesion bound]; over
      k ∈ [1.5, 4] that gives ``i0 ∈ [ratio_lo/(1+k_max), ratio_hi/(1+k_min)]``.
    * i1, upper: (21) — the top speed in speed coupling falls with i1 — at the box's most lenient
      corner (k_max, smallest i0).
    * i1, lower: eq. (15)'s grade end applied to MG2 mode (MG2 alone could climb the target grade
      through ``i0·i1·(1+k)/k``) at the corner where that allows the smallest i1 (k_min, largest i0).
      This is a bound of the box only; the problem's constraints stay (19)-(21).
    """
    vehicle = vehicle or Vehicle()
    k_lo, k_hi = K_BOUNDS
    ratio_lo, ratio_hi = min_mg1_ratio(vehicle, mg1), max_mg1_ratio(vehicle, mg1)
    i0_lo, i0_hi = ratio_lo / (1.0 + k_hi), ratio_hi / (1.0 + k_lo)
    # (21): u_max(i1) = a + b/i1 (eq. (5) with both motors at top speed); solve u_max(i1) = target
    a = float(coupled_max_speed_kmh(k_hi, np.inf, i0_lo, vehicle, mg1, mg2))
    b = float(coupled_max_speed_kmh(k_hi, 1.0, i0_lo, vehicle, mg1, mg2)) - a
    if vehicle.max_speed_kmh <= a:
        raise InputError("search box: MG1 alone already exceeds the top-speed target; (21) gives no i1 bound")
    i1_hi = b / (vehicle.max_speed_kmh - a)
    mg2_grade_ratio = ratio_bounds(vehicle, mg2.max_torque_nm, mg2.max_speed_rpm)[0]
    i1_lo = mg2_grade_ratio * k_lo / (i0_hi * (1.0 + k_lo))
    notes = {
        "k": "structural range of the planetary (section 3.3.1)",
        "i0": "(19)-(20): i0*(1+k) within [grade, adhesion] bounds, over the k range",
        "i1": "upper: (21) at (k_max, i0_min); lower: eq. (15) grade end for MG2 mode at (k_min, i0_max)",
    }
    return SearchBox(np.array([k_lo, i1_lo, i0_lo]), np.array([k_hi, i1_hi, i0_hi]), notes)
