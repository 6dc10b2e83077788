"""Drive-cycle statistics of Tables 3-4.

Convention (reproduces the paper's Table 3, see data/cycles/README.md): a band share is the share
of 1 Hz *samples* with lo ≤ v < hi, standstill included; average speed is distance/duration with
stops included; power statistics use eq. (18) at the samples
(:func:`formulations.demand.demand_power_w`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formulations.cycle import DriveCycle
from formulations.demand import demand_power_w
from formulations.units import W_PER_KW
from formulations.vehicle import Vehicle


def _in_band(speed_kmh: np.ndarray, band_kmh: tuple[float, float]) -> np.ndarray:
    """Samples with lo ≤ v < hi (the Table 3 convention)."""
    lo, hi = band_kmh
    return (speed_kmh >= lo) & (speed_kmh < hi)


def band_share_pct(cycle: DriveCycle, band_kmh: tuple[float, float]) -> float:
    """Share of samples with lo ≤ v < hi, standstill included (Table 3 convention).

    Parameters
    ----------
    cycle : DriveCycle
        The drive cycle (its per-sample speeds).
    band_kmh : tuple of float
        Speed band (lo, hi), km/h; lo inclusive, hi exclusive.

    Returns
    -------
    float
        Share of all samples inside the band, %.
    """
    return float(100.0 * np.mean(_in_band(cycle.speed_kmh, band_kmh)))


def band_speeds_kmh(cycle: DriveCycle, band_kmh: tuple[float, float], moving_only: bool = True) -> np.ndarray:
    """Speeds of the samples inside the band (lo ≤ v < hi), used for a band's representative speed
    (eq. (13)).

    Parameters
    ----------
    cycle : DriveCycle
        The drive cycle (its per-sample speeds).
    band_kmh : tuple of float
        Speed band (lo, hi), km/h; lo inclusive, hi exclusive.
    moving_only : bool
        Drop standstill samples (v = 0), which a band starting at 0 km/h otherwise counts.

    Returns
    -------
    ndarray
        Speeds of the selected samples, km/h, shape (n_selected,), in time order.
    """
    v = cycle.speed_kmh
    mask = _in_band(v, band_kmh) & (v > 0.0) if moving_only else _in_band(v, band_kmh)
    return v[mask]


def power_share_pct(power_w: np.ndarray, band_kw: tuple[float, float]) -> float:
    """Share of samples whose demand power lies in lo ≤ P < hi (the power-range column of Tables 3-4).

    Parameters
    ----------
    power_w : ndarray
        Demand power per sample, W, shape (n,) (e.g. :func:`formulations.demand.demand_power_w`).
    band_kw : tuple of float
        Power band (lo, hi), kW; lo inclusive, hi exclusive.

    Returns
    -------
    float
        Share of the samples inside the band, %.
    """
    lo, hi = band_kw
    p_kw = power_w / W_PER_KW
    return float(100.0 * np.mean((p_kw >= lo) & (p_kw < hi)))


@dataclass(frozen=True)
class CycleStatistics:
    """The columns of Tables 3-4 for one cycle.

    Attributes
    ----------
    name : str
        Cycle name.
    duration_s : float
        Duration, s.
    distance_km : float
        Trapezoidal distance, km.
    avg_speed_kmh : float
        Distance/duration, stops included, km/h.
    band_kmh : tuple of float
        Speed band (lo, hi), km/h.
    band_share_pct : float
        Share of samples in ``band_kmh``, standstill included, %.
    max_power_kw : float
        Largest demand power of eq. (18) at the samples, kW.
    power_band_kw : tuple of float
        Power band (lo, hi), kW.
    power_share_pct : float
        Share of samples whose demand power lies in ``power_band_kw``, %.
    """

    name: str
    duration_s: float
    distance_km: float
    avg_speed_kmh: float
    band_kmh: tuple[float, float]
    band_share_pct: float
    max_power_kw: float
    power_band_kw: tuple[float, float]
    power_share_pct: float

    def as_dict(self) -> dict:
        """The statistics as a JSON-ready mapping (without the name; bands as lists).

        Returns
        -------
        dict
            One entry per attribute but ``name``, keyed by the attribute name.
        """
        return {
            "duration_s": self.duration_s,
            "distance_km": self.distance_km,
            "avg_speed_kmh": self.avg_speed_kmh,
            "band_kmh": list(self.band_kmh),
            "band_share_pct": self.band_share_pct,
            "max_power_kw": self.max_power_kw,
            "power_band_kw": list(self.power_band_kw),
            "power_share_pct": self.power_share_pct,
        }


def cycle_statistics(
    cycle: DriveCycle, vehicle: Vehicle, band_kmh: tuple[float, float], power_band_kw: tuple[float, float]
) -> CycleStatistics:
    """Tables 3-4 statistics of ``cycle`` for ``vehicle`` in the given speed and power bands.

    Parameters
    ----------
    cycle : DriveCycle
        The drive cycle.
    vehicle : Vehicle
        The vehicle whose demand power (eq. (18), at the samples) is evaluated.
    band_kmh : tuple of float
        Speed band (lo, hi), km/h (e.g. the cycle's high-frequency speed range).
    power_band_kw : tuple of float
        Power band (lo, hi), kW.

    Returns
    -------
    CycleStatistics
        Duration, distance, average speed, band share, maximum power and power-band share.
    """
    power = demand_power_w(cycle, vehicle)
    return CycleStatistics(
        name=cycle.name,
        duration_s=cycle.duration_s,
        distance_km=cycle.distance_km,
        avg_speed_kmh=cycle.avg_speed_kmh,
        band_kmh=tuple(band_kmh),
        band_share_pct=band_share_pct(cycle, band_kmh),
        max_power_kw=float(power.max() / W_PER_KW),
        power_band_kw=tuple(power_band_kw),
        power_share_pct=power_share_pct(power, power_band_kw),
    )
