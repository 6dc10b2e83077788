"""What a drive cycle asks of the wheels: the road load of eq. (18) on the simulation's interval
scheme (:func:`wheel_demand`) and at the samples (:func:`demand_power_w`, Tables 3-4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formulations.cycle import DriveCycle
from formulations.units import grade_pct_to_rad
from formulations.vehicle import Vehicle, road_load_force_n


@dataclass(frozen=True)
class WheelDemand:
    """What the cycle asks of the wheels in each interval; arrays (n_steps,)."""

    dt_s: np.ndarray
    speed_ms: np.ndarray  # v̄
    omega_rad_s: np.ndarray  # wheel speed v̄/r
    torque_nm: np.ndarray  # F·r
    power_w: np.ndarray  # F·v̄
    moving: np.ndarray


def wheel_demand(cycle: DriveCycle, vehicle: Vehicle) -> WheelDemand:
    """Road load of each interval (eq. (18)'s bracket on the interval scheme)."""
    v = cycle.mean_speed_ms
    force = road_load_force_n(vehicle, v, cycle.accel_ms2, cycle.grade_rad, cycle.moving)
    r = vehicle.wheel_radius_m
    return WheelDemand(cycle.dt_s, v, v / r, force * r, force * v, cycle.moving)


def demand_power_w(cycle: DriveCycle, vehicle: Vehicle) -> np.ndarray:
    """Eq. (18): demand power at each sample but the last, W, ``ΔP = v_k·F(v_k, a_k, α_k)/η_t``
    with the forward difference ``a_k = (v_{k+1} − v_k)/dt``.

    This sample-wise form (not the simulation's interval scheme) is what reproduces the paper's
    Table 3 maximum powers: within 0.05 kW on six of the seven public cycles (ECE: 0.19 kW).
    """
    v = cycle.speed_ms[:-1]
    grade = grade_pct_to_rad(cycle.grade_pct[:-1]) if cycle.grade_pct is not None else 0.0
    force = road_load_force_n(vehicle, v, cycle.accel_ms2, grade)
    return v * force / vehicle.transmission_efficiency


