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
    """Share of samples with lo ≤ v < hi, standstill included, % (Table 3 convention)."""
    return float(100.0 * np.mean(_in_band(cycle.speed_kmh, band_kmh)))


def band_speeds_kmh(cycle: DriveCycle, band_kmh: tuple[float, float], moving_only: bool = True) -> np.ndarray:
    """Speeds of the samples inside the band (lo ≤ v < hi), km/h; ``moving_only`` drops standstill
    (v = 0), which a 0-x band otherwise counts. Used for a band's representative speed (eq. (13))."""
    v = cycle.speed_kmh
    mask = _in_band(v, band_kmh) & (v > 0.0) if moving_only else _in_band(v, band_kmh)
    return v[mask]


def power_share_pct(power_w: np.ndarray, band_kw: tuple[float, float]) -> float:
    """Share of samples whose demand power lies in lo ≤ P < hi (kW), %."""
    lo, hi = band_kw
    p_kw = power_w / W_PER_KW
    return float(100.0 * np.mean((p_kw >= lo) & (p_kw < hi)))


@dataclass(frozen=True)
class CycleStatistics:
    """The columns of Tables 3-4 for one cycle."""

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
    """Tables 3-4 statistics of ``cycle`` for ``vehicle`` in the given speed and power bands."""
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
