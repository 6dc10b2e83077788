"""Traction motors: the rated/peak specification, torque envelopes and loss models.

A motor is a loss model: ``P_elec = T·ω + P_loss(ω, T)`` with ``P_loss ≥ 0`` in both quadrants
(DESIGN §2). The paper's efficiency maps (Fig. 3, eq. 23) are pictures, so two families stand in:

* ``param-<donor>`` (default ``param-pm100``): the parametric loss
  ``P_loss = C + k_c·T² + k_i·|ω| + k_e·ω² + k_w·|ω|³ + k_1·|T| + k_cw·T²·|ω|`` with coefficients
  normalised from a real donor map (``data/components/fitted_loss_coefficients.csv``, model M3
  fitted to all envelope points) and rescaled to each motor's peak power, peak torque and corner
  speed. At a fixed torque it is a cubic in |ω| with non-negative coefficients (convex in ω),
  which makes eq. (26) a convex program. The default donor is the UQM PowerPhase 100: its peak
  efficiency sits near its corner speed, which matches the paper's premise that efficiency is
  highest around the rated point (rated-point efficiency 0.91 for MG1, MG2 and the baseline).
* ``map-<donor>``: the donor's measured efficiency map itself, scaled by ADVISOR's rule
  (η'(ω, T) = η(ω/s_ω, T/s_T)) and interpolated bilinearly in loss, clamped at the grid edges.

The polynomial in |ω| is written once (:func:`speed_polynomial` and :func:`evaluate_polynomial`)
and used as is by numpy, CasADi and CVXPY; callers pass ``|ω|`` in their own algebra.

A motor whose torque command is exactly zero is switched off (inverter off): it draws no power
and its drag is neglected. The envelope of both quadrants is ``min(T_peak, P_peak/|ω|)`` up to
the maximum speed (the same for regeneration, as the paper gives no regeneration curve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import pandas as pd

from formulations.errors import InputError
from formulations.units import rad_s_to_rpm, rpm_to_rad_s
from iotools.paths import COMPONENTS_DIR

DEFAULT_MOTOR_MODEL = "param-pm100"
DONORS = {"pm25": "MC_PM25", "pm49": "MC_PM49", "pm100": "MC_PM100_UQM"}
_DONOR_FILES = {
    "pm25": ("advisor_mc_pm25_eff_grid.csv", "advisor_mc_pm25_max_torque_peak.csv", None),
    "pm49": ("advisor_mc_pm49_eff_grid.csv", "advisor_mc_pm49_max_torque.csv", "advisor_mc_pm49_regen_eff_grid.csv"),
    "pm100": ("advisor_mc_pm100_uqm_eff_grid.csv", "advisor_mc_pm100_uqm_max_torque_peak.csv", None),
}


@dataclass(frozen=True)
class MotorSpec:
    """Rated and peak data of a motor (Table 1 baseline, Table 6 MG1/MG2), SI units.

    ``rotor_inertia_kg_m2`` is not in the paper: it is our estimate for a PMSM rotor of this
    power class, used only by the DP benchmark's transition costs.
    """

    name: str
    rated_power_w: float
    peak_power_w: float
    rated_torque_nm: float
    max_torque_nm: float
    rated_speed_rpm: float
    max_speed_rpm: float
    rotor_inertia_kg_m2: float = 0.0

    def __post_init__(self) -> None:
        for field_name in ("rated_power_w", "peak_power_w", "rated_torque_nm", "max_torque_nm",
                           "rated_speed_rpm", "max_speed_rpm"):
            value = getattr(self, field_name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"motor {self.name}: {field_name} must be a positive number, got {value!r}")
        inertia = self.rotor_inertia_kg_m2
        if not (isinstance(inertia, (int, float)) and math.isfinite(inertia) and inertia >= 0):
            raise InputError(f"motor {self.name}: rotor_inertia_kg_m2 must be a number ≥ 0, got {inertia!r}")
        if self.peak_power_w < self.rated_power_w or self.max_torque_nm < self.rated_torque_nm:
            raise InputError(
                f"motor {self.name}: peak power/torque must be ≥ rated power/torque (got {self.peak_power_w:g} W vs "
                f"{self.rated_power_w:g} W, {self.max_torque_nm:g} N·m vs {self.rated_torque_nm:g} N·m)"
            )
        if self.max_speed_rpm <= rad_s_to_rpm(self.corner_speed_rad_s):
            raise InputError(
                f"motor {self.name}: max_speed_rpm {self.max_speed_rpm:g} must exceed the corner speed "
                f"P_peak/T_max = {rad_s_to_rpm(self.corner_speed_rad_s):.0f} rpm"
            )

    @property
    def corner_speed_rad_s(self) -> float:
        """Speed where the peak-torque and peak-power limits meet, rad/s."""
        return self.peak_power_w / self.max_torque_nm

    @property
    def max_speed_rad_s(self) -> float:
        return rpm_to_rad_s(self.max_speed_rpm)


# The paper's motors: Table 1 (single-motor baseline) and Table 6 (MG1, MG2).
BASELINE_SPEC = MotorSpec("baseline", 40e3, 80e3, 116.0, 230.0, 3300.0, 10000.0, rotor_inertia_kg_m2=0.05)
MG1_SPEC = MotorSpec("MG1", 15e3, 30e3, 70.0, 145.0, 2000.0, 6200.0, rotor_inertia_kg_m2=0.02)
MG2_SPEC = MotorSpec("MG2", 30e3, 60e3, 95.0, 190.0, 3000.0, 7500.0, rotor_inertia_kg_m2=0.04)


def torque_at_power_nm(power_w, speed_rpm):
    """Shaft torque that carries ``power_w`` at ``speed_rpm``: T = P/ω, N·m (e.g. the rated torque
    from the rated power and speed)."""
    return power_w / rpm_to_rad_s(speed_rpm)


def max_torque_nm(spec: MotorSpec, omega_rad_s):
    """Torque envelope magnitude ``min(T_max, P_peak/|ω|)``, N·m; 0 beyond the maximum speed."""
    w = np.abs(np.asarray(omega_rad_s, dtype=float))
    with np.errstate(divide="ignore"):
        env = np.minimum(spec.max_torque_nm, spec.peak_power_w / w)
    return np.where(w <= spec.max_speed_rad_s * (1 + 1e-12), env, 0.0)


def envelope_constraint_values(spec: MotorSpec, omega_rad_s, torque_nm):
    """The limits behind :func:`max_torque_nm` as smooth ``g ≤ 0`` values (dimensionless), for
    optimisation programs: speed ``(ω/ω_max)² − 1``, torque ``(T/T_max)² − 1`` and power
    ``(T·ω/P_peak)² − 1``. ``|T| ≤ max_torque_nm(ω)`` and ``|ω| ≤ ω_max`` hold exactly when all three
    are ≤ 0. Products only, so numpy arrays and CasADi expressions both work."""
    return (
        (omega_rad_s / spec.max_speed_rad_s) ** 2 - 1.0,
        (torque_nm / spec.max_torque_nm) ** 2 - 1.0,
        (torque_nm * omega_rad_s / spec.peak_power_w) ** 2 - 1.0,
    )


# --------------------------------------------------------------------------- parametric model
@dataclass(frozen=True)
class LossCoefficients:
    """SI coefficients of the parametric loss (all ≥ 0)."""

    const_w: float  # C
    torque_sq: float  # k_c, W/(N·m)²
    speed: float  # k_i, W/(rad/s)
    speed_sq: float  # k_e
    speed_cube: float  # k_w
    torque_abs: float  # k_1, W/(N·m)
    torque_sq_speed: float  # k_cw

    def __post_init__(self) -> None:
        if min(self.__dict__.values()) < 0:
            raise InputError(f"loss coefficients must be ≥ 0 (convexity), got {self}")


def speed_polynomial(c: LossCoefficients, torque_nm, torque_abs=None):
    """Coefficients (a0, a1, a2, a3) of the loss as a cubic in |ω| at fixed torque, W.

    ``P_loss = a0 + a1·|ω| + a2·ω² + a3·|ω|³`` with a0 = C + k_c·T² + k_1·|T|, a1 = k_i + k_cw·T².
    ``torque_nm`` may be a number or an array; the result broadcasts. ``torque_abs`` = |T| in the
    caller's own algebra (e.g. a CasADi expression whose sign is known): when given, ``torque_nm``
    is used as is (numpy or CasADi), as :func:`evaluate_polynomial` leaves |ω| to the caller.
    """
    if torque_abs is None:
        t = np.asarray(torque_nm, dtype=float)
        torque_abs = np.abs(t)
    else:
        t = torque_nm
    t_sq = t * t
    a0 = c.const_w + c.torque_sq * t_sq + c.torque_abs * torque_abs
    a1 = c.speed + c.torque_sq_speed * t_sq
    return a0, a1, c.speed_sq, c.speed_cube


def evaluate_polynomial(speed_abs, a0, a1, a2, a3):
    """``a0 + a1·s + a2·s² + a3·s³`` for ``s = |ω| ≥ 0``; works on numpy, CasADi and CVXPY
    expressions alike (the caller takes |ω| with its own algebra). numpy arrays are evaluated in
    Horner form (same polynomial, fewer operations); symbolic ones in monomial form, which CVXPY
    needs to recognise convexity."""
    if isinstance(speed_abs, np.ndarray):
        return a0 + speed_abs * (a1 + speed_abs * (a2 + speed_abs * a3))
    return a0 + a1 * speed_abs + a2 * speed_abs**2 + a3 * speed_abs**3


@cache
def fitted_normalised_coefficients(donor: str, model: str = "M3", fit_points: str = "all") -> dict[str, float]:
    """Normalised loss coefficients of a donor map (fitted_loss_coefficients.csv)."""
    if donor not in DONORS:
        raise InputError(f"unknown motor loss donor {donor!r}; known: {', '.join(DONORS)}")
    table = pd.read_csv(COMPONENTS_DIR / "fitted_loss_coefficients.csv")
    row = table[(table.donor_map == DONORS[donor]) & (table.model == model) & (table.fit_points == fit_points)]
    if len(row) != 1:
        raise InputError(f"no fitted loss coefficients for donor {donor!r}, model {model!r}, points {fit_points!r}")
    r = row.iloc[0]
    return {
        "C": r.C_norm, "kc": r.kc_T2_norm, "ki": r.ki_w_norm, "ke": r.ke_w2_norm,
        "kw": r.kw_w3_norm, "k1": r.k1_absT_norm, "kcw": r.kcw_T2w_norm,
    }


def scaled_coefficients(spec: MotorSpec, normalised: dict[str, float]) -> LossCoefficients:
    """Rescale normalised coefficients to ``spec`` (P_pk, T_pk, ω_b = P_pk/T_pk); see
    data/components/README.md, "Scaling conventions"."""
    p, t, wb = spec.peak_power_w, spec.max_torque_nm, spec.corner_speed_rad_s
    n = normalised
    return LossCoefficients(
        const_w=n["C"] * p,
        torque_sq=n["kc"] * p / t**2,
        speed=n["ki"] * p / wb,
        speed_sq=n["ke"] * p / wb**2,
        speed_cube=n["kw"] * p / wb**3,
        torque_abs=n["k1"] * p / t,
        torque_sq_speed=n["kcw"] * p / (t**2 * wb),
    )


class MotorModel:
    """Common interface: envelope, loss and electrical power of one motor."""

    spec: MotorSpec
    model_name: str
    convex: bool = False

    def max_torque_nm(self, omega_rad_s):
        return max_torque_nm(self.spec, omega_rad_s)

    def loss_w(self, omega_rad_s, torque_nm):
        """Loss ≥ 0, W; zero where the torque command is zero (motor off)."""
        t = np.asarray(torque_nm, dtype=float)
        return np.where(t == 0.0, 0.0, self._loss_w(np.abs(np.asarray(omega_rad_s, dtype=float)), t))

    def electrical_power_w(self, omega_rad_s, torque_nm):
        """DC electrical power (positive = drawn), W: ``T·ω + P_loss``."""
        return np.asarray(torque_nm) * np.asarray(omega_rad_s) + self.loss_w(omega_rad_s, torque_nm)

    def efficiency(self, omega_rad_s, torque_nm):
        """η(ω, T) of eq. (23): motoring mechanical/electrical, regenerating electrical/mechanical (NaN where
        both powers are 0)."""
        p_mech = np.asarray(torque_nm) * np.asarray(omega_rad_s)
        p_el = self.electrical_power_w(omega_rad_s, torque_nm)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(p_mech >= 0, p_mech / p_el, p_el / p_mech)

    def _loss_w(self, speed_abs, torque_nm):  # pragma: no cover - abstract
        raise NotImplementedError


class ParametricMotor(MotorModel):
    """Parametric loss model (convex in speed at fixed torque)."""

    convex = True

    def __init__(self, spec: MotorSpec, donor: str = "pm100") -> None:
        self.spec = spec
        self.donor = donor
        self.model_name = f"param-{donor}"
        self.coefficients = scaled_coefficients(spec, fitted_normalised_coefficients(donor))

    def speed_polynomial(self, torque_nm, torque_abs=None):
        return speed_polynomial(self.coefficients, torque_nm, torque_abs)

    def _loss_w(self, speed_abs, torque_nm):
        return evaluate_polynomial(speed_abs, *self.speed_polynomial(torque_nm))


class IdealMotor(MotorModel):
    """A lossless motor (efficiency 1) with the spec's envelope: for cross-checks of the books."""

    convex = True

    def __init__(self, spec: MotorSpec) -> None:
        self.spec = spec
        self.model_name = "ideal"

    def _loss_w(self, speed_abs, torque_nm):
        return np.zeros(np.broadcast(speed_abs, torque_nm).shape)


class MapMotor(MotorModel):
    """A donor's efficiency map scaled to ``spec`` (ADVISOR's linear speed/torque scaling)."""

    def __init__(self, spec: MotorSpec, donor: str = "pm25") -> None:
        self.spec = spec
        self.donor = donor
        self.model_name = f"map-{donor}"
        grid = donor_loss_grid(donor)
        self._speed_scale = spec.corner_speed_rad_s / grid.corner_speed_rad_s
        self._torque_scale = spec.max_torque_nm / grid.peak_torque_nm
        self._grid = grid

    def _loss_w(self, speed_abs, torque_nm):
        g = self._grid
        w = speed_abs / self._speed_scale
        t = torque_nm / self._torque_scale
        motoring = bilinear(g.speed_rad_s, g.torque_nm, g.loss_motoring_w, w, np.abs(t))
        if g.loss_regen_w is not None:
            regen = bilinear(g.speed_rad_s, g.torque_nm_regen, g.loss_regen_w, w, np.abs(t))
            motoring = np.where(t < 0, regen, motoring)
        return motoring * self._speed_scale * self._torque_scale


@dataclass(frozen=True)
class DonorLossGrid:
    """A donor map as loss on a rectilinear (speed, |torque|) grid, W."""

    speed_rad_s: np.ndarray
    torque_nm: np.ndarray
    loss_motoring_w: np.ndarray  # (n_speed, n_torque)
    torque_nm_regen: np.ndarray | None
    loss_regen_w: np.ndarray | None
    peak_torque_nm: float
    corner_speed_rad_s: float


@cache
def donor_loss_grid(donor: str) -> DonorLossGrid:
    """Read a donor's efficiency grid and envelope; points above the envelope (filler in the
    source) take the efficiency of the highest valid torque at the same speed."""
    if donor not in _DONOR_FILES:
        raise InputError(f"unknown motor map donor {donor!r}; known: {', '.join(sorted(_DONOR_FILES))}")
    eff_file, env_file, regen_file = _DONOR_FILES[donor]
    env = pd.read_csv(COMPONENTS_DIR / env_file)
    env_speed = rpm_to_rad_s(env.speed_rpm.to_numpy(float))
    env_torque = env.max_torque_nm.to_numpy(float)
    peak_torque = float(env_torque.max())
    peak_power = float(np.max(env_speed * env_torque))

    def grid(file: str, sign: float):
        table = pd.read_csv(COMPONENTS_DIR / file)
        speeds = np.unique(table.speed_rpm.to_numpy(float))
        torques = np.unique(np.abs(table.torque_nm.to_numpy(float)))
        eff = (
            table.assign(t_abs=np.abs(table.torque_nm))
            .pivot(index="speed_rpm", columns="t_abs", values="efficiency")
            .reindex(index=speeds, columns=torques)
            .to_numpy(float, copy=True)
        )
        w = rpm_to_rad_s(speeds)
        limit = np.interp(w, env_speed, env_torque)
        valid = (torques[None, :] <= limit[:, None] * (1 + 1e-9)) & np.isfinite(eff)
        for i in range(eff.shape[0]):  # fill above the envelope along torque
            last = np.flatnonzero(valid[i])
            fill = eff[i, last[-1]] if last.size else np.nanmax(eff[valid])
            eff[i, ~valid[i]] = fill
        power = torques[None, :] * w[:, None]
        loss = (1.0 / eff - 1.0) * power if sign > 0 else (1.0 - eff) * power
        return w, torques, loss

    w, t, loss = grid(eff_file, +1.0)
    t_regen = loss_regen = None
    if regen_file is not None:
        _, t_regen, loss_regen = grid(regen_file, -1.0)
    return DonorLossGrid(w, t, loss, t_regen, loss_regen, peak_torque, peak_power / peak_torque)


def bilinear(x_grid: np.ndarray, y_grid: np.ndarray, values: np.ndarray, x, y):
    """Bilinear interpolation on a rectilinear grid, clamped to its edges (vectorised).

    Written here because scipy's RegularGridInterpolator is several times slower on the
    millions of points a PSO run asks for and does not clamp without extra copies.
    """
    x = np.clip(x, x_grid[0], x_grid[-1])
    y = np.clip(y, y_grid[0], y_grid[-1])
    i = np.clip(np.searchsorted(x_grid, x, side="right") - 1, 0, x_grid.size - 2)
    j = np.clip(np.searchsorted(y_grid, y, side="right") - 1, 0, y_grid.size - 2)
    fx = (x - x_grid[i]) / (x_grid[i + 1] - x_grid[i])
    fy = (y - y_grid[j]) / (y_grid[j + 1] - y_grid[j])
    v00, v01 = values[i, j], values[i, j + 1]
    v10, v11 = values[i + 1, j], values[i + 1, j + 1]
    return (1 - fx) * ((1 - fy) * v00 + fy * v01) + fx * ((1 - fy) * v10 + fy * v11)


MOTOR_MODELS = tuple(f"param-{d}" for d in DONORS) + tuple(f"map-{d}" for d in DONORS) + ("ideal",)


def make_motor(spec: MotorSpec, model: str = DEFAULT_MOTOR_MODEL) -> MotorModel:
    """Build a motor model by name: ``param-pm100`` (default), ``param-pm25``, ``param-pm49``,
    ``map-pm25``, ``map-pm49``, ``map-pm100`` or ``ideal`` (lossless)."""
    family, _, donor = model.partition("-")
    if model not in MOTOR_MODELS:
        raise InputError(f"unknown motor model {model!r}; choose one of {', '.join(MOTOR_MODELS)}")
    if model == "ideal":
        return IdealMotor(spec)
    return ParametricMotor(spec, donor) if family == "param" else MapMotor(spec, donor)
