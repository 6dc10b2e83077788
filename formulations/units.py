"""Unit conversions used at the edges (I/O, tables). Only conversions, no physics.

Inside the code everything is SI (m, s, kg, rad/s, N·m, W, J); paper units (km/h, rpm, kW, kWh)
appear only in names that say so (``speed_kmh``, ``speed_rpm``, ``energy_kwh``). Every function
takes a float or a numpy array.
"""

from __future__ import annotations

import math

import numpy as np

KMH_PER_MS = 3.6
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
J_PER_KWH = 3.6e6
W_PER_KW = 1e3
S_PER_H = 3600.0  # also A·s per A·h (charge) and J per W·h
G_M_S2 = 9.81  # gravitational acceleration, m/s², as in the paper's formulas


def kmh_to_ms(speed_kmh):
    """km/h -> m/s."""
    return speed_kmh / KMH_PER_MS


def ms_to_kmh(speed_ms):
    """m/s -> km/h."""
    return speed_ms * KMH_PER_MS


def rpm_to_rad_s(speed_rpm):
    """rev/min -> rad/s."""
    return speed_rpm / RPM_PER_RAD_S


def rad_s_to_rpm(omega_rad_s):
    """rad/s -> rev/min."""
    return omega_rad_s * RPM_PER_RAD_S


def j_to_kwh(energy_j):
    """J -> kWh."""
    return energy_j / J_PER_KWH


def kwh_to_j(energy_kwh):
    """kWh -> J."""
    return energy_kwh * J_PER_KWH


def grade_pct_to_rad(grade_pct):
    """Road grade in percent (100·tan α) -> angle α in rad."""
    return np.arctan(np.asarray(grade_pct, dtype=float) / 100.0)


def rad_to_grade_pct(angle_rad):
    """Angle α in rad -> road grade in percent (100·tan α)."""
    return 100.0 * np.tan(angle_rad)
