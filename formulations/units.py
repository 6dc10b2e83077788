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
    """Convert a speed from km/h to m/s.

    Parameters
    ----------
    speed_kmh : float or ndarray
        Speed, km/h, any shape.

    Returns
    -------
    float or ndarray
        Speed, m/s, same shape.
    """
    return speed_kmh / KMH_PER_MS


def ms_to_kmh(speed_ms):
    """Convert a speed from m/s to km/h.

    Parameters
    ----------
    speed_ms : float or ndarray
        Speed, m/s, any shape.

    Returns
    -------
    float or ndarray
        Speed, km/h, same shape.
    """
    return speed_ms * KMH_PER_MS


def rpm_to_rad_s(speed_rpm):
    """Convert a rotational speed from rev/min to rad/s.

    Parameters
    ----------
    speed_rpm : float or ndarray
        Rotational speed, rpm, any shape.

    Returns
    -------
    float or ndarray
        Rotational speed, rad/s, same shape.
    """
    return speed_rpm / RPM_PER_RAD_S


def rad_s_to_rpm(omega_rad_s):
    """Convert a rotational speed from rad/s to rev/min.

    Parameters
    ----------
    omega_rad_s : float or ndarray
        Rotational speed, rad/s, any shape.

    Returns
    -------
    float or ndarray
        Rotational speed, rpm, same shape.
    """
    return omega_rad_s * RPM_PER_RAD_S


def j_to_kwh(energy_j):
    """Convert an energy from J to kWh.

    Parameters
    ----------
    energy_j : float or ndarray
        Energy, J, any shape.

    Returns
    -------
    float or ndarray
        Energy, kWh, same shape.
    """
    return energy_j / J_PER_KWH


def kwh_to_j(energy_kwh):
    """Convert an energy from kWh to J.

    Parameters
    ----------
    energy_kwh : float or ndarray
        Energy, kWh, any shape.

    Returns
    -------
    float or ndarray
        Energy, J, same shape.
    """
    return energy_kwh * J_PER_KWH


def grade_pct_to_rad(grade_pct):
    """Convert a road grade in percent (100·tan α) to the road angle α.

    Parameters
    ----------
    grade_pct : float or array_like
        Road grade, % (100·tan α), any shape.

    Returns
    -------
    float or ndarray
        Road angle α, rad, same shape (numpy float).
    """
    return np.arctan(np.asarray(grade_pct, dtype=float) / 100.0)


def rad_to_grade_pct(angle_rad):
    """Convert a road angle α to the road grade in percent (100·tan α).

    Parameters
    ----------
    angle_rad : float or ndarray
        Road angle α, rad, any shape.

    Returns
    -------
    float or ndarray
        Road grade, % (100·tan α), same shape.
    """
    return 100.0 * np.tan(angle_rad)
