"""Battery pack: an internal-resistance (Rint) model built from shipped cell data, and the
current-integration SOC of eqs. (24)–(25).

Pack: ``OCV_pack = n_s·OCV_cell(SOC)``, ``R_pack = n_s·R_cell(SOC)·(C_cell/C_pack)`` (ADVISOR's
scaling, DESIGN §3), discharge and charge resistances apart. Terminal power P (positive =
discharge) and current obey ``P = (U_oc − I·R)·I``; the loss is ``I²·R``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import pandas as pd

from formulations.errors import InputError
from formulations.units import S_PER_H
from iotools.paths import COMPONENTS_DIR

CELLS = {
    # name: (file, nominal capacity Ah, description)
    "samsung94": ("simses_samsung94ah_nmc_cell_25C_1C.csv", 94.0, "Samsung 94 Ah NMC (SimSES lab data, 25 °C, 1 C)"),
    "saft6": ("advisor_ess_li7_saft_cell_25C.csv", 7.035, "Saft 6 Ah-class Li-ion (ADVISOR ESS_LI7, 25 °C)"),
}


@dataclass(frozen=True)
class CellData:
    """Per-cell OCV and resistances against SOC (fractions), V and Ω."""

    name: str
    soc: np.ndarray
    ocv_v: np.ndarray
    r_dis_ohm: np.ndarray
    r_chg_ohm: np.ndarray
    capacity_ah: float
    description: str


@cache
def load_cell(name: str = "samsung94") -> CellData:
    """A shipped cell data set by name (``samsung94`` default, ``saft6``)."""
    if name not in CELLS:
        raise InputError(f"unknown cell data set {name!r}; choose one of {', '.join(CELLS)}")
    file, capacity_ah, description = CELLS[name]
    t = pd.read_csv(COMPONENTS_DIR / file).sort_values("soc")
    return CellData(
        name, t.soc.to_numpy(float), t.ocv_v.to_numpy(float), t.r_dis_ohm.to_numpy(float),
        t.r_chg_ohm.to_numpy(float), capacity_ah, description,
    )


@dataclass(frozen=True)
class BatteryPack:
    """Series string of ``n_series`` cells scaled to ``capacity_ah`` (Table 6: 98 s, 145 Ah, 360 V).

    ``nominal_voltage_v`` converts ΔSOC into the paper's energy figure (ΔSOC·U·C).
    """

    cell: CellData
    n_series: int = 98
    capacity_ah: float = 145.0
    nominal_voltage_v: float = 360.0

    def __post_init__(self) -> None:
        if self.n_series < 1 or self.capacity_ah <= 0 or self.nominal_voltage_v <= 0:
            raise InputError(
                "battery: n_series (≥ 1), capacity_ah and nominal_voltage_v (> 0) must be positive, got "
                f"{self.n_series!r}, {self.capacity_ah!r}, {self.nominal_voltage_v!r}"
            )

    @property
    def nominal_energy_j(self) -> float:
        """U·C, J."""
        return self.nominal_voltage_v * self.capacity_ah * S_PER_H

    @property
    def resistance_scale(self) -> float:
        """R_pack/R_cell = n_s·C_cell/C_pack (dimensionless)."""
        return self.n_series * self.cell.capacity_ah / self.capacity_ah

    def ocv_v(self, soc):
        """Pack open-circuit voltage, V."""
        return self.n_series * np.interp(soc, self.cell.soc, self.cell.ocv_v)

    def resistance_ohm(self, soc, charging):
        """Pack resistance, Ω: the charge curve where ``charging``, else the discharge curve."""
        r_dis = np.interp(soc, self.cell.soc, self.cell.r_dis_ohm)
        r_chg = np.interp(soc, self.cell.soc, self.cell.r_chg_ohm)
        return self.resistance_scale * np.where(charging, r_chg, r_dis)


def default_pack() -> BatteryPack:
    """The paper's pack (98 s, 145 Ah, 360 V) from the Samsung 94 Ah NMC cell."""
    return BatteryPack(load_cell("samsung94"))


@dataclass(frozen=True)
class PackTrace:
    """Battery response over a cycle; arrays (n_designs, n_steps) unless noted."""

    current_a: np.ndarray
    ocv_v: np.ndarray
    resistance_ohm: np.ndarray
    soc: np.ndarray  # (n_designs, n_steps + 1), eq. (24)
    loss_w: np.ndarray  # I²·R ≥ 0
    over_limit: np.ndarray  # power above U²/(4R): current capped, recorded, never hidden
    iterations: int


def simulate_pack(
    pack: BatteryPack, power_w, dt_s, soc_init: float, tol: float = 1e-13, max_iter: int = 50
) -> PackTrace:
    """SOC by current integration, eqs. (24)–(25): ``SOC_{k+1} = SOC_k − I_k·dt_k/(3600·C)`` (C in Ah).

    OCV and R of each interval are taken at the SOC at its start. Solved as a fixed point over
    the whole cycle (vectorised; each sweep is a cumulative sum): the SOC trajectory is iterated
    until it changes by less than ``tol``, which gives the sequential (explicit) result.
    """
    if not 0.0 < soc_init <= 1.0:
        raise InputError(f"battery: soc_init must be in (0, 1], got {soc_init!r}")
    p = np.atleast_2d(np.asarray(power_w, dtype=float))
    dt = np.asarray(dt_s, dtype=float)
    charge_as = S_PER_H * pack.capacity_ah
    charging = p < 0.0
    soc_start = np.full_like(p, soc_init)
    for sweep in range(1, max_iter + 1):  # noqa: B007 - the count is returned
        u = pack.ocv_v(soc_start)
        r = pack.resistance_ohm(soc_start, charging)
        disc = u * u - 4.0 * r * p
        over = disc < 0.0
        # I = 2P / (U + sqrt(U² − 4RP)): the root that tends to P/U for small R (stable near P = 0)
        with np.errstate(divide="ignore"):  # r = 0 (an ideal cell) is never "over"
            current = np.where(over, u / (2.0 * r), 2.0 * p / (u + np.sqrt(np.maximum(disc, 0.0))))
        soc = soc_init - np.concatenate(
            [np.zeros((p.shape[0], 1)), np.cumsum(current * dt, axis=1) / charge_as], axis=1
        )
        change = np.max(np.abs(soc[:, :-1] - soc_start)) if p.size else 0.0
        soc_start = soc[:, :-1]
        if change < tol:
            break
    else:
        raise RuntimeError(f"battery SOC fixed point did not converge in {max_iter} sweeps (last change {change:.2e})")
    return PackTrace(current, u, r, soc, current * current * r, over, sweep)
