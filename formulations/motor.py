"""Traction motors: the rated/peak specification, torque envelopes and loss models, built from numbers
and arrays only (the files behind them are read by :mod:`iotools.components` and
:mod:`iotools.motor_map`).

A motor is a loss model: ``P_elec = T·ω + P_loss(ω, T)`` with ``P_loss ≥ 0`` in both quadrants
(DESIGN §2). The paper's efficiency maps (Fig. 3, eq. (23)) are pictures, so two families stand in:

* :class:`ParametricMotor` (``param-<donor>``, default ``param-pm100``): the parametric loss
  ``P_loss = C + k_c·T² + k_i·abs(ω) + k_e·ω² + k_w·abs(ω)³ + k_1·abs(T) + k_cw·T²·abs(ω)`` with coefficients
  normalised from a real donor map (model M3 fitted to all envelope points, see
  :func:`fit_normalised_coefficients`) and rescaled to each motor's peak power, peak torque and corner
  speed (:func:`scaled_coefficients`). At a fixed torque it is a cubic in abs(ω) with non-negative
  coefficients (convex in ω), which makes eq. (26) a convex program. The default donor is the UQM
  PowerPhase 100: its peak efficiency sits near its corner speed, which matches the paper's premise
  that efficiency is highest around the rated point (rated-point efficiency 0.91 for MG1, MG2 and the
  baseline).
* :class:`MapMotor` (``map-<donor>``, or a user's own map file): a loss table on a rectilinear
  (speed, abs(torque)) grid (:class:`LossGrid`), interpolated bilinearly in loss, either as given
  (``scaling="none"``) or scaled by ADVISOR's rule (``scaling="linear"``: speed axis × the
  corner-speed ratio, torque axis × the peak-torque ratio, loss × both, i.e. η'(ω, T) = η(ω/s_ω, T/s_T)).
  A grid says what it does outside its data (``LossGrid.outside``): ``"error"`` (own maps: NaN cells,
  an operating point inside the motor's envelope but outside the data is an :class:`InputError`, never
  an extrapolation; the whole envelope is checked when the model is built) or ``"hold"`` (shipped
  donors: edge values held, as ADVISOR does).

:attr:`MotorModel.convex` is the one definition of "convex in speed": the loss at fixed torque is a
polynomial in abs(ω) with non-negative coefficients (``MotorModel.coefficients``), which the CasADi/CVXPY
programs, the golden-section split refinement and the relaxation certificate rely on. The polynomial
in abs(ω) is written once (:func:`speed_polynomial` and :func:`evaluate_polynomial`) and used as is by
numpy, CasADi and CVXPY; callers pass ``abs(ω)`` in their own algebra.

``loss_scale`` (≥ 0) multiplies a model's loss: a parametric model scales its coefficients (so it stays
convex), a map model its table; the ideal motor has none to scale.

A motor whose torque command is exactly zero is switched off (inverter off): it draws no power
and its drag is neglected. The envelope of both quadrants is ``min(T_peak, P_peak/abs(ω))`` up to
the maximum speed (the same for regeneration, as the paper gives no regeneration curve), unless a
:class:`TorqueEnvelope` (an envelope file) overrides the torque limits; the spec's peak power still caps.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import LinearNDInterpolator
from scipy.optimize import least_squares, nnls

from formulations.errors import InputError
from formulations.units import rad_s_to_rpm, rpm_to_rad_s

MAP_SCALINGS = ("none", "linear")
MAP_OUTSIDE = ("error", "hold")

# Physical ranges of a traction motor's data (MotorSpec; the config schema uses the same bounds). Wide enough for
# any road vehicle's motor, tight enough to catch unit slips (W for kW, N·m for kN·m) that would otherwise run:
# - power ≤ 1 MW: the strongest road-vehicle traction motors (hypercar, heavy-truck and bus drives) stay below
#   ~0.6 MW each; mining haul trucks and locomotives (1-3 MW) are not vehicles of this suite;
# - torque ≤ 5000 N·m at the shaft: heavy-duty truck and bus direct drives reach ~3500 N·m, passenger-car motors
#   200-800 N·m (a gear's output torque is not a motor's);
# - speed ≤ 30 000 rpm: production traction motors top out near 20 000-25 000 rpm.
MAX_MOTOR_POWER_W = 1.0e6
MAX_MOTOR_TORQUE_NM = 5000.0
MAX_MOTOR_SPEED_RPM = 30000.0
# Rated power and rated torque × rated speed are one operating point (P = T·ω): they may differ by rounding of
# the published figures, not more. The paper's own motors: MG1 70 N·m × 2000 rpm = 14.66 kW vs 15 kW (-2.3 %),
# MG2 95 N·m × 3000 rpm = 29.85 kW vs 30 kW (-0.5 %), baseline 116 N·m × 3300 rpm = 40.09 kW vs 40 kW (+0.2 %).
# The peak power needs no such check: the corner speed is defined by it (P_peak / T_max), and the maximum speed
# must lie above that corner.
RATED_POWER_TOLERANCE = 0.05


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
        limits = {"rated_power_w": MAX_MOTOR_POWER_W, "peak_power_w": MAX_MOTOR_POWER_W,
                  "rated_torque_nm": MAX_MOTOR_TORQUE_NM, "max_torque_nm": MAX_MOTOR_TORQUE_NM,
                  "rated_speed_rpm": MAX_MOTOR_SPEED_RPM, "max_speed_rpm": MAX_MOTOR_SPEED_RPM}
        for field_name, hi in limits.items():
            value = getattr(self, field_name)
            if not (_is_number(value) and math.isfinite(value) and value > 0):
                raise InputError(f"motor {self.name}: {field_name} must be a positive number, got {value!r}",
                                 keys=(field_name,))
            if value > hi:
                raise InputError(f"motor {self.name}: {field_name} {value:g} is outside the physical range (0, {hi:g}] "
                                 "of a road-vehicle traction motor (a unit slip?)", keys=(field_name,))
        inertia = self.rotor_inertia_kg_m2
        if not (_is_number(inertia) and math.isfinite(inertia) and inertia >= 0):
            raise InputError(f"motor {self.name}: rotor_inertia_kg_m2 must be a number ≥ 0, got {inertia!r}",
                             keys=("rotor_inertia_kg_m2",))
        if self.peak_power_w < self.rated_power_w or self.max_torque_nm < self.rated_torque_nm:
            raise InputError(
                f"motor {self.name}: peak power/torque must be ≥ rated power/torque (got {self.peak_power_w:g} W vs "
                f"{self.rated_power_w:g} W, {self.max_torque_nm:g} N·m vs {self.rated_torque_nm:g} N·m)",
                keys=("peak_power_w", "rated_power_w") if self.peak_power_w < self.rated_power_w
                else ("max_torque_nm", "rated_torque_nm"),
            )
        if self.max_speed_rpm <= rad_s_to_rpm(self.corner_speed_rad_s):
            raise InputError(
                f"motor {self.name}: max_speed_rpm {self.max_speed_rpm:g} must exceed the corner speed "
                f"P_peak/T_max = {rad_s_to_rpm(self.corner_speed_rad_s):.0f} rpm",
                keys=("max_speed_rpm", "peak_power_w", "max_torque_nm"),
            )
        if self.rated_speed_rpm > self.max_speed_rpm:
            raise InputError(f"motor {self.name}: rated_speed_rpm {self.rated_speed_rpm:g} exceeds max_speed_rpm "
                             f"{self.max_speed_rpm:g}", keys=("rated_speed_rpm", "max_speed_rpm"))
        at_rated_w = self.rated_torque_nm * rpm_to_rad_s(self.rated_speed_rpm)
        off = at_rated_w / self.rated_power_w - 1.0
        if abs(off) > RATED_POWER_TOLERANCE:
            raise InputError(
                f"motor {self.name}: rated power {self.rated_power_w / 1e3:g} kW contradicts rated torque × rated "
                f"speed = {self.rated_torque_nm:g} N·m × {self.rated_speed_rpm:g} rpm = {at_rated_w / 1e3:.4g} kW "
                f"({100 * off:+.1f} %, more than ±{100 * RATED_POWER_TOLERANCE:g} %: P = T·ω)",
                keys=("rated_power_w", "rated_torque_nm", "rated_speed_rpm"),
            )

    @property
    def corner_speed_rad_s(self) -> float:
        """Speed where the peak-torque and peak-power limits meet, rad/s."""
        return self.peak_power_w / self.max_torque_nm

    @property
    def max_speed_rad_s(self) -> float:
        return rpm_to_rad_s(self.max_speed_rpm)


def _is_number(value) -> bool:
    """A real number, not a bool (``True`` is an ``int`` to Python, not a rating)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


# The paper's motors: Table 1 (single-motor baseline) and Table 6 (MG1, MG2).


def torque_at_power_nm(power_w, speed_rpm):
    """Shaft torque that carries a power at a speed: T = P/ω (e.g. the rated torque from the rated power
    and speed).

    Parameters
    ----------
    power_w : float or ndarray
        Shaft power, W.
    speed_rpm : float or ndarray
        Shaft speed, rpm.

    Returns
    -------
    float or ndarray
        Torque, N·m.
    """
    return power_w / rpm_to_rad_s(speed_rpm)


def max_torque_nm(spec: MotorSpec, omega_rad_s):
    """Torque envelope magnitude of a spec: ``min(T_max, P_peak/abs(ω))``, 0 beyond the maximum speed.

    Parameters
    ----------
    spec : MotorSpec
        The motor.
    omega_rad_s : float or ndarray
        Shaft speed (either sign), rad/s.

    Returns
    -------
    ndarray
        The largest abs(T) at each speed, N·m (both quadrants).
    """
    w = np.abs(np.asarray(omega_rad_s, dtype=float))
    with np.errstate(divide="ignore"):
        env = np.minimum(spec.max_torque_nm, spec.peak_power_w / w)
    return np.where(w <= spec.max_speed_rad_s * (1 + 1e-12), env, 0.0)


def envelope_constraint_values(spec: MotorSpec, omega_rad_s, torque_nm):
    """The limits behind :func:`max_torque_nm` as smooth ``g ≤ 0`` values (dimensionless), for
    optimisation programs: speed ``(ω/ω_max)² − 1``, torque ``(T/T_max)² − 1`` and power
    ``(T·ω/P_peak)² − 1``. ``abs(T) ≤ max_torque_nm(ω)`` and ``abs(ω) ≤ ω_max`` hold exactly when all three
    are ≤ 0. Products only, so numpy arrays and CasADi expressions both work.

    Parameters
    ----------
    spec : MotorSpec
        The motor.
    omega_rad_s, torque_nm : ndarray or CasADi expression
        Speed (rad/s) and torque (N·m).

    Returns
    -------
    tuple
        The three constraint values (dimensionless), each ≤ 0 inside the envelope.
    """
    return (
        (omega_rad_s / spec.max_speed_rad_s) ** 2 - 1.0,
        (torque_nm / spec.max_torque_nm) ** 2 - 1.0,
        (torque_nm * omega_rad_s / spec.peak_power_w) ** 2 - 1.0,
    )


@dataclass(frozen=True)
class TorqueEnvelope:
    """A measured torque envelope (an envelope file) that overrides the spec's torque limits.

    ``speed_rad_s`` increasing from 0, ``max_torque_nm`` ≥ 0 (magnitude, both quadrants). The motor's
    limit is ``min(interp(ω), P_peak/abs(ω))`` (the spec's peak power still caps), 0 beyond the last
    speed of the table or the spec's maximum speed, whichever is lower: never extrapolated.
    """

    speed_rad_s: np.ndarray
    max_torque_nm: np.ndarray
    source: str = ""

    def torque_nm(self, spec: MotorSpec, omega_rad_s):
        """The envelope magnitude for a motor.

        Parameters
        ----------
        spec : MotorSpec
            The motor (its peak power caps, its maximum speed ends the envelope).
        omega_rad_s : float or ndarray
            Shaft speed (either sign), rad/s.

        Returns
        -------
        ndarray
            The largest abs(T) at each speed, N·m.
        """
        w = np.abs(np.asarray(omega_rad_s, dtype=float))
        with np.errstate(divide="ignore"):
            env = np.minimum(np.interp(w, self.speed_rad_s, self.max_torque_nm), spec.peak_power_w / w)
        top = min(float(self.speed_rad_s[-1]), spec.max_speed_rad_s)
        return np.where(w <= top * (1 + 1e-12), env, 0.0)

    def check(self, spec: MotorSpec, model_name: str) -> None:
        """Raise :class:`InputError` unless the envelope fits the spec the design constraints use
        (peak torque ≤ the spec's ``max_torque_nm``; defined up to the spec's ``max_speed_rpm``).

        Parameters
        ----------
        spec : MotorSpec
            The motor.
        model_name : str
            The model's name, for the message.
        """
        peak = float(np.max(self.max_torque_nm))
        if peak > spec.max_torque_nm * (1 + 1e-9):
            raise InputError(
                f"motor {spec.name} ({model_name}): the envelope {self.source} reaches {peak:g} N·m, above the "
                f"motor's max_torque_nm {spec.max_torque_nm:g} (which eqs. (19)–(21) and the split limits use): "
                f"raise max_torque_nm to {peak:g} or lower the envelope"
            )
        last_rpm = rad_s_to_rpm(float(self.speed_rad_s[-1]))
        if last_rpm < spec.max_speed_rpm * (1 - 1e-9):
            raise InputError(
                f"motor {spec.name} ({model_name}): the envelope {self.source} ends at {last_rpm:.0f} rpm, below the "
                f"motor's max_speed_rpm {spec.max_speed_rpm:g}: extend it (it is never extrapolated) or lower "
                "max_speed_rpm"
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

    def scaled(self, factor: float) -> LossCoefficients:
        """Every coefficient times a factor: the loss × factor, still convex in speed.

        Parameters
        ----------
        factor : float
            The factor, ≥ 0.

        Returns
        -------
        LossCoefficients
        """
        return LossCoefficients(*(value * factor for value in self.__dict__.values()))


ZERO_LOSS = LossCoefficients(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
# Normalised coefficient names, in the order of LossCoefficients; the M1 (Larminie–Lowry) model uses four.
LOSS_TERMS = ("C", "kc", "ki", "ke", "kw", "k1", "kcw")
M1_TERMS = ("C", "kc", "ki", "kw")


def speed_polynomial(c: LossCoefficients, torque_nm, torque_abs=None):
    """Coefficients (a0, a1, a2, a3) of the loss as a cubic in abs(ω) at fixed torque, W.

    ``P_loss = a0 + a1·abs(ω) + a2·ω² + a3·abs(ω)³`` with a0 = C + k_c·T² + k_1·abs(T), a1 = k_i + k_cw·T².
    ``torque_nm`` may be a number or an array; the result broadcasts. ``torque_abs`` = abs(T) in the
    caller's own algebra (e.g. a CasADi expression whose sign is known): when given, ``torque_nm``
    is used as is (numpy or CasADi), as :func:`evaluate_polynomial` leaves abs(ω) to the caller.

    Parameters
    ----------
    c : LossCoefficients
        SI coefficients.
    torque_nm : float, ndarray or CasADi expression
        Torque, N·m.
    torque_abs : optional
        abs(T) in the caller's algebra.

    Returns
    -------
    tuple
        (a0 in W, a1 in W/(rad/s), a2 in W/(rad/s)², a3 in W/(rad/s)³).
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
    """``a0 + a1·s + a2·s² + a3·s³`` for ``s = abs(ω) ≥ 0``; works on numpy, CasADi and CVXPY
    expressions alike (the caller takes abs(ω) with its own algebra). numpy arrays are evaluated in
    Horner form (same polynomial, fewer operations); symbolic ones in monomial form, which CVXPY
    needs to recognise convexity.

    Parameters
    ----------
    speed_abs : ndarray or expression
        abs(ω), rad/s (or a scaled speed with correspondingly scaled coefficients).
    a0, a1, a2, a3 : float, ndarray or expression
        The polynomial's coefficients (:func:`speed_polynomial`).

    Returns
    -------
    ndarray or expression
        The loss, W (in the coefficients' unit).
    """
    if isinstance(speed_abs, np.ndarray):
        return a0 + speed_abs * (a1 + speed_abs * (a2 + speed_abs * a3))
    return a0 + a1 * speed_abs + a2 * speed_abs**2 + a3 * speed_abs**3


def loss_normalisers(peak_power_w: float, peak_torque_nm: float) -> dict[str, float]:
    """SI coefficient per unit normalised coefficient, from P_pk, T_pk and ω_b = P_pk/T_pk (README rule).

    Parameters
    ----------
    peak_power_w : float
        Peak power, W.
    peak_torque_nm : float
        Peak torque, N·m.

    Returns
    -------
    dict
        Factor by the names of :data:`LOSS_TERMS` (SI units of each term per unit).
    """
    p, t = peak_power_w, peak_torque_nm
    wb = p / t
    return {"C": p, "kc": p / t**2, "ki": p / wb, "ke": p / wb**2, "kw": p / wb**3, "k1": p / t, "kcw": p / (t**2 * wb)}


def scaled_coefficients(spec: MotorSpec, normalised: dict[str, float]) -> LossCoefficients:
    """Rescale normalised coefficients to a motor (P_pk, T_pk, ω_b = P_pk/T_pk); see
    data/components/README.md, "Scaling conventions".

    Parameters
    ----------
    spec : MotorSpec
        The motor.
    normalised : dict
        Normalised coefficients by the names of :data:`LOSS_TERMS`.

    Returns
    -------
    LossCoefficients
        SI coefficients.
    """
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


def loss_basis(speed_abs, torque_nm, peak_power_w: float, peak_torque_nm: float, terms=LOSS_TERMS) -> np.ndarray:
    """The loss model's terms at the points, each times its normaliser (n_points, n_terms), W: the loss
    is ``basis @ c_norm`` for normalised coefficients ``c_norm`` of ``terms``.

    Parameters
    ----------
    speed_abs, torque_nm : array_like
        Points: abs(ω) in rad/s, T in N·m.
    peak_power_w, peak_torque_nm : float
        The normalising peak power (W) and torque (N·m).
    terms : sequence of str
        Names of :data:`LOSS_TERMS` to include, in order.

    Returns
    -------
    ndarray
        (n_points, n_terms), W per unit coefficient.
    """
    w = np.asarray(speed_abs, dtype=float)
    t = np.asarray(torque_nm, dtype=float)
    columns = {"C": np.ones_like(w), "kc": t * t, "ki": w, "ke": w * w, "kw": w**3, "k1": np.abs(t), "kcw": t * t * w}
    scale = loss_normalisers(peak_power_w, peak_torque_nm)
    return np.stack([columns[k] * scale[k] for k in terms], axis=1)


@dataclass(frozen=True)
class LossFit:
    """A fitted normalised loss model: coefficients (every name of :data:`LOSS_TERMS`; 0 for the terms
    the model leaves out) and the efficiency errors in percentage points."""

    normalised: dict[str, float]
    rms_eff_err_pp: float
    max_eff_err_pp: float
    n_points: int


def fit_normalised_coefficients(speed_rad_s, torque_nm, efficiency, peak_power_w: float, peak_torque_nm: float,
                                terms=LOSS_TERMS) -> LossFit:
    """Fit the parametric loss to motoring map points, as ``fitted_loss_coefficients.csv`` was made.

    Bounded least squares on **efficiency** ``η = P/(P + basis·c)`` with every coefficient ≥ 0 (the
    convexity of eq. (26)), started from non-negative least squares (NNLS) on the loss
    ``P·(1/η − 1)``; coefficients normalised by the donor's peak power, peak torque and corner speed
    (:func:`loss_basis`). Deterministic: the same points give the same coefficients.

    Parameters
    ----------
    speed_rad_s, torque_nm, efficiency : array_like
        Map points with speed > 0 and torque > 0 (motoring), rad/s, N·m and fraction.
    peak_power_w, peak_torque_nm : float
        The donor's peak power (W) and peak torque (N·m) that normalise the coefficients.
    terms : sequence of str
        The model's terms: :data:`LOSS_TERMS` (M3) or :data:`M1_TERMS`.

    Returns
    -------
    LossFit
        Normalised coefficients and the efficiency errors over the points (percentage points).
    """
    w = np.asarray(speed_rad_s, dtype=float)
    t = np.asarray(torque_nm, dtype=float)
    eta = np.asarray(efficiency, dtype=float)
    if w.size < len(terms) or np.any(w <= 0) or np.any(t <= 0) or np.any((eta <= 0) | (eta > 1)):
        raise InputError(f"loss fit: needs ≥ {len(terms)} motoring points with speed, torque > 0 and 0 < η ≤ 1")
    power = w * t
    basis = loss_basis(w, t, peak_power_w, peak_torque_nm, terms)
    start, _ = nnls(basis, power * (1.0 / eta - 1.0))

    def residual(c):
        return power / (power + basis @ c) - eta

    fit = least_squares(residual, start, bounds=(0.0, np.inf), method="trf", x_scale="jac",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=100_000)
    err = residual(fit.x)
    normalised = dict.fromkeys(LOSS_TERMS, 0.0)
    normalised.update({k: float(v) for k, v in zip(terms, fit.x, strict=True)})
    return LossFit(normalised, float(np.sqrt(np.mean(err**2)) * 100.0), float(np.max(np.abs(err)) * 100.0), int(w.size))


# --------------------------------------------------------------------------- models
def _checked_loss_scale(loss_scale, name: str) -> float:
    if not (isinstance(loss_scale, (int, float)) and math.isfinite(loss_scale) and loss_scale >= 0):
        raise InputError(f"motor model {name}: loss_scale must be a number ≥ 0, got {loss_scale!r}")
    return float(loss_scale)


class MotorModel:
    """Common interface: envelope, loss and electrical power of one motor.

    Attributes every model has: ``spec``, ``model_name``, ``loss_scale``, ``coefficients`` (the
    polynomial loss of a convex model, else None), ``envelope`` (an override of the spec's torque
    limits, else None) and what the loss data include: ``includes_inverter``, ``includes_gear_loss``
    (True for a drive unit whose map contains its reduction gear: with the vehicle's transmission
    efficiency on top, gearing is counted twice), ``mirrored_regen`` (regeneration uses the motoring
    loss: loss(ω, −T) = loss(ω, T)).
    """

    spec: MotorSpec
    model_name: str
    loss_scale: float = 1.0
    coefficients: LossCoefficients | None = None
    envelope: TorqueEnvelope | None = None
    includes_inverter: bool = True
    includes_gear_loss: bool = False
    mirrored_regen: bool = False

    @property
    def convex(self) -> bool:
        """True when the loss at fixed torque is a polynomial in abs(ω) with non-negative coefficients
        (:attr:`coefficients`, :meth:`speed_polynomial`): convex in speed. The one test used by the
        CasADi/CVXPY split and ratio programs, the grid split's refinement and the relaxation's
        certificate."""
        return self.coefficients is not None

    @property
    def data_notes(self) -> tuple[str, ...]:
        """What a reader of results must know about this model's data, one clause each (for reports)."""
        notes = []
        if self.mirrored_regen:
            notes.append("regeneration mirrors the motoring loss")
        if self.includes_gear_loss:
            notes.append("the map includes its reduction gear's losses (counted twice with the transmission "
                         "efficiency)")
        if not self.includes_inverter:
            notes.append("motor-only data (no inverter loss)")
        if self.loss_scale != 1.0:
            notes.append(f"loss × {self.loss_scale:g}")
        return tuple(notes)

    def speed_polynomial(self, torque_nm, torque_abs=None):
        """The loss as a cubic in abs(ω) at fixed torque (:func:`speed_polynomial`); convex models only.

        Parameters
        ----------
        torque_nm : float, ndarray or CasADi expression
            Torque, N·m.
        torque_abs : optional
            abs(T) in the caller's algebra.

        Returns
        -------
        tuple
            (a0, a1, a2, a3), W per power of rad/s.
        """
        if self.coefficients is None:
            raise InputError(f"motor model {self.model_name!r} has no polynomial loss (not convex in speed)")
        return speed_polynomial(self.coefficients, torque_nm, torque_abs)

    def max_torque_nm(self, omega_rad_s):
        """Torque envelope magnitude (both quadrants; 0 beyond the maximum speed).

        Parameters
        ----------
        omega_rad_s : float or ndarray
            Shaft speed (either sign), rad/s.

        Returns
        -------
        ndarray
            The largest abs(T), N·m: the spec's ``min(T_max, P_peak/abs(ω))`` or the envelope file's.
        """
        if self.envelope is None:
            return max_torque_nm(self.spec, omega_rad_s)
        return self.envelope.torque_nm(self.spec, omega_rad_s)

    def loss_w(self, omega_rad_s, torque_nm):
        """Loss ≥ 0; zero where the torque command is zero (motor off).

        Parameters
        ----------
        omega_rad_s, torque_nm : float or ndarray
            Shaft speed (rad/s) and torque (N·m), broadcast together.

        Returns
        -------
        ndarray
            P_loss, W.
        """
        t = np.asarray(torque_nm, dtype=float)
        return np.where(t == 0.0, 0.0, self._loss_w(np.abs(np.asarray(omega_rad_s, dtype=float)), t))

    def electrical_power_w(self, omega_rad_s, torque_nm):
        """DC electrical power ``T·ω + P_loss`` (positive = drawn).

        Parameters
        ----------
        omega_rad_s, torque_nm : float or ndarray
            Shaft speed (rad/s) and torque (N·m).

        Returns
        -------
        ndarray
            P_elec, W.
        """
        return np.asarray(torque_nm) * np.asarray(omega_rad_s) + self.loss_w(omega_rad_s, torque_nm)

    def efficiency(self, omega_rad_s, torque_nm):
        """η(ω, T) of eq. (23): motoring mechanical/electrical, regenerating electrical/mechanical.

        Parameters
        ----------
        omega_rad_s, torque_nm : float or ndarray
            Shaft speed (rad/s) and torque (N·m).

        Returns
        -------
        ndarray
            Efficiency (fraction); NaN where both powers are 0.
        """
        p_mech = np.asarray(torque_nm) * np.asarray(omega_rad_s)
        p_el = self.electrical_power_w(omega_rad_s, torque_nm)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(p_mech >= 0, p_mech / p_el, p_el / p_mech)

    def _loss_w(self, speed_abs, torque_nm):  # pragma: no cover - abstract
        raise NotImplementedError


class ParametricMotor(MotorModel):
    """Parametric loss model (convex in speed at fixed torque). Fitted to motoring points and even in T, so
    regeneration mirrors the motoring loss (``mirrored_regen``).

    Parameters
    ----------
    spec : MotorSpec
        The motor the coefficients are rescaled to.
    normalised : dict
        Normalised coefficients by the names of :data:`LOSS_TERMS` (a donor's fitted row).
    name : str
        The model name (e.g. ``param-pm100``).
    loss_scale : float
        Multiplies every coefficient (≥ 0; 1 = the donor's loss level).
    includes_inverter, includes_gear_loss : bool
        What the donor's loss data include (carried over from the map the coefficients were fitted to).
    """

    def __init__(self, spec: MotorSpec, normalised: dict[str, float], name: str, loss_scale: float = 1.0,
                 includes_inverter: bool = True, includes_gear_loss: bool = False) -> None:
        self.spec = spec
        self.model_name = name
        self.normalised = dict(normalised)
        self.loss_scale = _checked_loss_scale(loss_scale, name)
        coefficients = scaled_coefficients(spec, self.normalised)
        self.coefficients = coefficients if self.loss_scale == 1.0 else coefficients.scaled(self.loss_scale)
        self.includes_inverter = includes_inverter
        self.includes_gear_loss = includes_gear_loss
        self.mirrored_regen = True

    def _loss_w(self, speed_abs, torque_nm):
        return evaluate_polynomial(speed_abs, *self.speed_polynomial(torque_nm))


class IdealMotor(MotorModel):
    """A lossless motor (efficiency 1) with the spec's envelope: for cross-checks of the books. Its loss
    is the zero polynomial, so it counts as convex."""

    coefficients = ZERO_LOSS

    def __init__(self, spec: MotorSpec, loss_scale: float = 1.0) -> None:
        self.spec = spec
        self.model_name = "ideal"
        self.loss_scale = _checked_loss_scale(loss_scale, "ideal")

    def _loss_w(self, speed_abs, torque_nm):
        return np.zeros(np.broadcast(speed_abs, torque_nm).shape)


# --------------------------------------------------------------------------- map model
@dataclass(frozen=True)
class LossGrid:
    """A motor's loss on a rectilinear (speed, abs(torque)) grid, W, per quadrant.

    ``loss_motoring_w`` is (n_speed, n_torque) over ``speed_rad_s`` × ``torque_nm`` (abs(T) ≥ 0, increasing);
    the regeneration quadrant has its own table (``loss_regen_w`` over ``speed_rad_s_regen`` (None: the
    motoring speeds) × ``torque_nm_regen``, abs(T)), or None: regeneration then mirrors the motoring loss.
    ``peak_torque_nm`` and ``corner_speed_rad_s`` are the map's own (linear scaling divides by them).

    ``outside`` is what the model does where the table has no data: ``"hold"`` (every cell finite; edge
    values are held beyond the grid) or ``"error"`` (cells outside the data's hull are NaN; an operating
    point there inside the motor's envelope is an :class:`InputError`; ``filled_*`` hold finite
    stand-ins used only at points outside the motor's envelope, which callers evaluate and discard).
    ``hull_motoring``/``hull_regen``: the data points (n, 3: ω, abs(T), loss) behind an ``"error"`` grid; where
    the grid's cell has a NaN corner (the cells the data's boundary cuts), the model interpolates linearly on
    their Delaunay triangulation instead, so the whole convex hull of the data is used and nothing beyond it.
    ``quadrant_by_power``: the quadrant is the sign of T·ω (own maps; reverse rotation is the mirror
    image); False keeps the legacy rule of the ADVISOR donors (the sign of T).
    """

    speed_rad_s: np.ndarray
    torque_nm: np.ndarray
    loss_motoring_w: np.ndarray
    torque_nm_regen: np.ndarray | None
    loss_regen_w: np.ndarray | None
    peak_torque_nm: float
    corner_speed_rad_s: float
    speed_rad_s_regen: np.ndarray | None = None
    outside: str = "hold"
    filled_motoring_w: np.ndarray | None = None
    filled_regen_w: np.ndarray | None = None
    quadrant_by_power: bool = False
    hull_motoring: np.ndarray | None = None
    hull_regen: np.ndarray | None = None
    source: str = ""
    includes_inverter: bool = True
    includes_gear_loss: bool = False

    def __post_init__(self) -> None:
        if self.outside not in MAP_OUTSIDE:
            raise InputError(f"loss grid {self.source}: outside must be one of {', '.join(MAP_OUTSIDE)}")
        if self.outside == "error" and self.filled_motoring_w is None:
            raise InputError(f"loss grid {self.source}: outside='error' needs the filled stand-in tables")

    @property
    def regen_speed_rad_s(self) -> np.ndarray:
        return self.speed_rad_s if self.speed_rad_s_regen is None else self.speed_rad_s_regen


class MapMotor(MotorModel):
    """A loss table (:class:`LossGrid`) interpolated bilinearly, as given or scaled to ``spec``.

    Parameters
    ----------
    spec : MotorSpec
        The motor.
    grid : LossGrid
        The loss table (a donor's or the user's own map).
    name : str
        The model name (``map-pm25``, ``map-file:my_motor.csv``, ...).
    scaling : {"linear", "none"}
        ``linear``: ADVISOR's rule (speed × ``spec`` corner speed / map corner speed, torque × peak-torque
        ratio, loss × both); ``none``: the map as given (then, for an ``outside="error"`` grid, the motor's
        envelope must lie inside the map's data, else an :class:`InputError` naming the point).
    loss_scale : float
        Multiplies the loss (≥ 0).
    envelope : TorqueEnvelope or None
        Overrides the spec's torque limits (the spec's peak power still caps).
    """

    def __init__(self, spec: MotorSpec, grid: LossGrid, name: str, scaling: str = "linear", loss_scale: float = 1.0,
                 envelope: TorqueEnvelope | None = None) -> None:
        if scaling not in MAP_SCALINGS:
            raise InputError(f"motor {spec.name} ({name}): map_scaling must be one of {', '.join(MAP_SCALINGS)}, "
                             f"got {scaling!r}")
        self.spec = spec
        self.grid = grid
        self.model_name = name
        self.map_scaling = scaling
        self.loss_scale = _checked_loss_scale(loss_scale, name)
        if envelope is not None:
            envelope.check(spec, name)
        self.envelope = envelope
        if scaling == "linear":
            self._speed_scale = spec.corner_speed_rad_s / grid.corner_speed_rad_s
            self._torque_scale = spec.max_torque_nm / grid.peak_torque_nm
        else:
            self._speed_scale = self._torque_scale = 1.0
        self.mirrored_regen = grid.loss_regen_w is None
        self.includes_inverter = grid.includes_inverter
        self.includes_gear_loss = grid.includes_gear_loss
        self._triangulations: dict[bool, LinearNDInterpolator] = {}
        if grid.outside == "error":
            self._check_coverage()

    def loss_w(self, omega_rad_s, torque_nm):
        """Loss ≥ 0; zero where the torque command is zero (motor off). For maps whose quadrant is the
        sign of T·ω, reverse rotation is the mirror image: loss(−ω, T) = loss(ω, −T).

        Parameters
        ----------
        omega_rad_s, torque_nm : float or ndarray
            Shaft speed (rad/s) and torque (N·m).

        Returns
        -------
        ndarray
            P_loss, W; an :class:`InputError` for a point inside the envelope but outside an own map's data.
        """
        if self.grid.quadrant_by_power:
            w = np.asarray(omega_rad_s, dtype=float)
            t = np.asarray(torque_nm, dtype=float)
            torque_nm = np.where(w < 0.0, -t, t)
        return super().loss_w(omega_rad_s, torque_nm)

    def _loss_w(self, speed_abs, torque_nm):
        g = self.grid
        w = speed_abs / self._speed_scale
        t = torque_nm / self._torque_scale
        motoring = bilinear(g.speed_rad_s, g.torque_nm, g.loss_motoring_w, w, np.abs(t))
        if g.loss_regen_w is not None:
            regen = bilinear(g.regen_speed_rad_s, g.torque_nm_regen, g.loss_regen_w, w, np.abs(t))
            motoring = np.where(t < 0, regen, motoring)
        if g.outside == "error":
            motoring = self._guarded(w, t, motoring)
        return motoring * self._speed_scale * self._torque_scale * self.loss_scale

    # -- outside the data ("error" grids)
    def _uncovered(self, w, t, loss):
        """NaN cells and points off the grid (map coordinates), as a mask broadcast like ``loss``."""
        g = self.grid
        y = np.abs(t)
        off = (w < g.speed_rad_s[0]) | (w > g.speed_rad_s[-1]) | (y < g.torque_nm[0]) | (y > g.torque_nm[-1])
        if g.loss_regen_w is not None:
            sr, tr = g.regen_speed_rad_s, g.torque_nm_regen
            off_regen = (w < sr[0]) | (w > sr[-1]) | (y < tr[0]) | (y > tr[-1])
            off = np.where(t < 0, off_regen, off)
        return np.isnan(loss) | off

    def _hull_values(self, w, t):
        """Linear interpolation on the Delaunay triangulation of the data (map coordinates); NaN outside the
        data's convex hull."""
        g = self.grid
        regen = (t < 0) & (g.hull_regen is not None)
        out = np.full(np.shape(w), np.nan)
        for quadrant in (False, True):
            sel = regen == quadrant
            if not sel.any():
                continue
            if quadrant not in self._triangulations:
                pts = g.hull_regen if quadrant else g.hull_motoring
                if pts is None:
                    continue
                self._triangulations[quadrant] = LinearNDInterpolator(pts[:, :2], pts[:, 2], rescale=True)
            out[sel] = self._triangulations[quadrant](w[sel], np.abs(t[sel]))
        return out

    def _guarded(self, w, t, loss):
        bad = self._uncovered(w, t, loss)
        if not bad.any():
            return loss
        wb = np.broadcast_to(w, bad.shape)[bad]
        tb = np.broadcast_to(t, bad.shape)[bad]
        hull = self._hull_values(wb, tb)
        out = np.array(np.broadcast_to(loss, bad.shape), dtype=float)
        found = ~np.isnan(hull)
        out[bad] = np.where(found, hull, np.nan)
        if found.all():
            return out
        bad_idx = np.flatnonzero(bad.ravel())[~found]
        wb, tb = wb[~found], tb[~found]
        speed, torque = wb * self._speed_scale, tb * self._torque_scale
        inside = (tb != 0.0) & (np.abs(torque) <= self.max_torque_nm(speed) * (1 + 1e-9))
        if inside.any():
            i = int(np.argmax(inside))
            raise InputError(
                f"motor {self.spec.name} ({self.model_name}): operating point {rad_s_to_rpm(speed[i]):.0f} rpm, "
                f"{torque[i]:.2f} N·m is inside the motor's envelope but outside the data of the map "
                f"{self.grid.source} ({self._range_text()}); the map is never extrapolated"
            )
        g = self.grid
        fill = bilinear(g.speed_rad_s, g.torque_nm, g.filled_motoring_w, wb, np.abs(tb))
        if g.loss_regen_w is not None:
            fill = np.where(tb < 0, bilinear(g.regen_speed_rad_s, g.torque_nm_regen, g.filled_regen_w, wb,
                                             np.abs(tb)), fill)
        out.flat[bad_idx] = fill
        return out

    def _range_text(self) -> str:
        g = self.grid
        s_w, s_t = self._speed_scale, self._torque_scale
        rpm = rad_s_to_rpm(np.array([g.speed_rad_s[0], g.speed_rad_s[-1]]) * s_w)
        text = f"data at {rpm[0]:.0f}–{rpm[1]:.0f} rpm, abs(T) {g.torque_nm[0] * s_t:g}–{g.torque_nm[-1] * s_t:g} N·m"
        if g.loss_regen_w is None:
            text += ", regeneration mirrored"
        return text + (", after linear scaling" if self.map_scaling == "linear" else "")

    def _check_coverage(self) -> None:
        """Every point of the motor's envelope (speeds 0…ω_max, torques ±envelope) must lie inside the data."""
        spec = self.spec
        speed = np.unique(np.concatenate([np.linspace(0.0, spec.max_speed_rad_s, 301), [spec.corner_speed_rad_s]]))
        speed = speed[speed <= spec.max_speed_rad_s]
        frac = np.concatenate([np.linspace(-1.0, -0.01, 100), np.linspace(0.01, 1.0, 100)])
        torque = frac[None, :] * self.max_torque_nm(speed)[:, None]
        w = np.broadcast_to(speed[:, None], torque.shape)
        oriented = torque  # speeds ≥ 0 here: the quadrant is the torque's sign
        wm, tm = w / self._speed_scale, oriented / self._torque_scale
        g = self.grid
        loss = bilinear(g.speed_rad_s, g.torque_nm, g.loss_motoring_w, wm, np.abs(tm))
        if g.loss_regen_w is not None:
            loss = np.where(tm < 0, bilinear(g.regen_speed_rad_s, g.torque_nm_regen, g.loss_regen_w, wm, np.abs(tm)),
                            loss)
        bad = self._uncovered(wm, tm, loss) & (torque != 0.0)
        if bad.any():  # the cells the data's boundary cuts: the triangulation decides
            bad[bad] = np.isnan(self._hull_values(wm[bad], tm[bad]))
        if bad.any():
            i, j = np.argwhere(bad)[0]
            top = float(self.max_torque_nm(speed[i]))
            side = np.sign(torque[i, j]) == np.sign(torque[i])
            reach = np.abs(torque[i][side & ~bad[i]])
            reach_text = f"the data reach about {reach.max():.1f} N·m there" if reach.size else "no data there"
            raise InputError(
                f"motor {spec.name} ({self.model_name}): the map {g.source} does not cover the motor's envelope "
                f"(map_scaling = {self.map_scaling!r}): {rad_s_to_rpm(speed[i]):.0f} rpm, {torque[i, j]:.2f} N·m "
                f"(envelope there ±{top:.1f} N·m; {reach_text}) is outside its {self._range_text()}; the map is never "
                "extrapolated: give a map that covers the envelope (rows down to zero speed and torque), an "
                "envelope_file, or map_scaling = \"linear\""
            )


def bilinear(x_grid: np.ndarray, y_grid: np.ndarray, values: np.ndarray, x, y):
    """Bilinear interpolation on a rectilinear grid, clamped to its edges (vectorised).

    Written here because scipy's RegularGridInterpolator is several times slower on the
    millions of points a PSO run asks for and does not clamp without extra copies. A NaN corner
    makes the result NaN (map models use that to find points outside their data).

    Parameters
    ----------
    x_grid, y_grid : ndarray
        Increasing axes (at least two nodes each).
    values : ndarray
        (x_grid.size, y_grid.size) table.
    x, y : float or ndarray
        Query points (broadcast together).

    Returns
    -------
    ndarray
        The interpolated values.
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
