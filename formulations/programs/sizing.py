"""The sizing conditions of section 3 as explicit convex programs (CVXPY, solved with Clarabel).

Each program is built by a ``*_problem`` function that returns the :class:`cvxpy.Problem` (print
it, or :func:`program_text` for the parameter values too) and solved by a ``solve_*`` function
that checks the solver status and raises :class:`SizingSolveError` unless it is ``optimal``.

The requirement coefficients come from the same functions as the closed forms
(:mod:`formulations.vehicle`, :mod:`formulations.transmission`), so the programs and the closed
forms state each requirement once and must agree (tests: to 1e-6 relative):

* eq. (10) over eqs. (7)–(9): ``min P  s.t.  P ≥ P_req,i`` for every target (top speed, each
  acceleration target, grade); optimum = ``max_i P_req,i`` before rounding;
* eq. (12) over eq. (11): ``min C  s.t.  U·C·ζ_SOC/1000 ≥ W_1`` (C in Ah, W_1 in kWh);
* eq. (14): ``min T_MG1  s.t.  T_MG1·i_MGX·η_t/r ≥ F_climb`` (F_climb = eq. (14)'s bracket);
* eq. (15): two LPs, min and max of ``Σi`` subject to the grade bound
  ``T_max·Σi·η_t/r ≥ m·g·(f·cos α + sin α)`` and the top-speed bound ``u(n_max, Σi) ≥ u_max``
  (eq. (13) kinematics, written linearly as ``Σi·u_max ≤ n_max·0.377·r``);
* (19)-(20): the same two LPs for ``i0·(1+k)`` with MG1's peak torque, grade below and adhesion
  ``F_Z·φ`` above.

Scaling: powers in kW, energies in kWh, so every coefficient is O(1)-O(100) for Clarabel.
Rounding to the design values (80 kW, 145 Ah) is not part of the programs (it is not convex);
callers apply :func:`formulations.vehicle.round_up` to the optimum, as the closed forms do.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
from cvxpy.constraints import Inequality

from formulations.errors import InputError
from formulations.motor import MG1_SPEC, MotorSpec
from formulations.transmission import (
    _traction_per_torque,
    adhesion_force_n,
    climb_force_n,
    grade_force_n,
    speed_ratio_kmh_per_rpm,
)
from formulations.units import W_PER_KW, j_to_kwh
from formulations.vehicle import (
    Vehicle,
    cruise_energy_j,
    p_max_acceleration_w,
    p_max_grade_w,
    p_max_top_speed_w,
)

SOLVER = cp.CLARABEL


class SizingSolveError(RuntimeError):
    """A sizing program did not solve to optimality (the message names the program and status)."""


@dataclass(frozen=True)
class ProgramSolution:
    """Optimum of one program: ``value`` in ``unit``; ``binding`` names the active constraints."""

    name: str
    value: float
    unit: str
    status: str
    binding: tuple[str, ...] = ()


def _parameter(name: str, value: float) -> cp.Parameter:
    return cp.Parameter(name=name, value=float(value))


def program_text(problem: cp.Problem) -> str:
    """The program as CVXPY prints it, followed by the value of every named parameter."""
    lines = [str(problem), "where"]
    lines += [f"  {p.name()} = {float(p.value):.10g}" for p in sorted(problem.parameters(), key=lambda p: p.name())]
    return "\n".join(lines)


def _solve(problem: cp.Problem, name: str, variable: cp.Variable, unit: str) -> ProgramSolution:
    """Solve with Clarabel; raise unless the status is ``optimal`` (never return an unconverged number).

    ``binding`` lists the inequality constraints with a nonzero multiplier (the active requirements)."""
    try:
        problem.solve(solver=SOLVER)
    except cp.error.SolverError as exc:
        raise SizingSolveError(f"sizing program {name!r}: Clarabel failed ({exc})") from exc
    if problem.status != cp.OPTIMAL or variable.value is None:
        raise SizingSolveError(
            f"sizing program {name!r}: solver status {problem.status!r} (expected 'optimal'); "
            f"the requirements are inconsistent or badly scaled:\n{program_text(problem)}"
        )
    binding = tuple(
        getattr(c, "constr_id_name", str(c))
        for c in problem.constraints
        if isinstance(c, Inequality) and c.dual_value is not None and abs(float(c.dual_value)) > 1e-7
    )
    return ProgramSolution(name, float(variable.value), unit, problem.status, binding)


def _named(constraint: cp.Constraint, name: str) -> cp.Constraint:
    constraint.constr_id_name = name  # plain attribute, read back by _solve to report binding constraints
    return constraint


# --------------------------------------------------------------------------- eqs. (7)–(10)
def power_requirements_w(vehicle: Vehicle) -> dict[str, float]:
    """Right-hand sides of eqs. (7)–(9), W: top speed, each acceleration target, grade."""
    reqs = {"top_speed_eq7": p_max_top_speed_w(vehicle)}
    for speed_kmh, time_s in vehicle.accel_targets:
        reqs[f"accel_0_{speed_kmh:g}kmh_{time_s:g}s_eq8"] = p_max_acceleration_w(vehicle, speed_kmh, time_s)
    reqs["grade_eq9"] = p_max_grade_w(vehicle)
    return reqs


def power_problem(vehicle: Vehicle, targets: list[str] | None = None) -> cp.Problem:
    """Eq. (10): ``min P_max [kW]  s.t.  P_max ≥ P_req,i`` for the chosen ``targets`` (default:
    every key of :func:`power_requirements_w`)."""
    reqs = power_requirements_w(vehicle)
    names = list(reqs) if targets is None else list(targets)
    unknown = [n for n in names if n not in reqs]
    if unknown or not names:
        raise InputError(f"power_problem: unknown or no targets {unknown}; choose from {list(reqs)}")
    p_kw = cp.Variable(name="p_max_kw")
    constraints = [_named(p_kw >= _parameter(f"p_req_{n}_kw", reqs[n] / W_PER_KW), n) for n in names]
    return cp.Problem(cp.Minimize(p_kw), constraints)


def solve_power(vehicle: Vehicle, targets: list[str] | None = None) -> ProgramSolution:
    """Minimum peak power of eq. (10), kW (before rounding)."""
    problem = power_problem(vehicle, targets)
    return _solve(problem, "peak power (eq. (10))", problem.variables()[0], "kW")


# --------------------------------------------------------------------------- eqs. (11)–(12)
def battery_problem(vehicle: Vehicle, pack_voltage_v: float = 360.0, soc_window: float = 0.9) -> cp.Problem:
    """Eq. (12): ``min C [Ah]  s.t.  W_act = U·C·ζ_SOC/1000 ≥ W_1 [kWh]`` with W_1 from eq. (11).

    The nominal pack energy ``U·C/1000`` is its own variable so that every product has one
    parameter (DPP) and the printed program reads like eq. (12)."""
    capacity_ah = cp.Variable(name="capacity_ah", nonneg=True)
    pack_energy_kwh = cp.Variable(name="pack_energy_kwh", nonneg=True)
    u_v = _parameter("pack_voltage_v", pack_voltage_v)
    zeta = _parameter("soc_window", soc_window)
    w1_kwh = _parameter("energy_required_kwh", j_to_kwh(cruise_energy_j(vehicle)))
    constraints = [
        _named(pack_energy_kwh == u_v * capacity_ah / W_PER_KW, "pack_energy"),  # V·Ah = Wh -> kWh
        _named(zeta * pack_energy_kwh >= w1_kwh, "range_eq12"),
    ]
    return cp.Problem(cp.Minimize(capacity_ah), constraints)


def solve_battery(vehicle: Vehicle, pack_voltage_v: float = 360.0, soc_window: float = 0.9) -> ProgramSolution:
    """Minimum battery capacity of eq. (12), Ah (before rounding)."""
    problem = battery_problem(vehicle, pack_voltage_v, soc_window)
    capacity = next(v for v in problem.variables() if v.name() == "capacity_ah")
    return _solve(problem, "battery capacity (eq. (12))", capacity, "Ah")


# --------------------------------------------------------------------------- eq. (14)
def mg1_torque_problem(vehicle: Vehicle, total_ratio: float) -> cp.Problem:
    """Eq. (14): ``min T_MG1 [N·m]  s.t.  T_MG1·i_MGX/(r/η_t) ≥ F_climb`` — MG1 alone climbs the
    target grade at the climbing speed through the MG1-mode total ratio ``i_MGX = i0·(1+k)``."""
    torque_nm = cp.Variable(name="t_mg1_max_nm", nonneg=True)
    force_per_torque_1_m = _parameter("wheel_force_per_mg1_torque_1_m", total_ratio / _traction_per_torque(vehicle))
    climb_n = _parameter("climb_force_n", climb_force_n(vehicle))
    return cp.Problem(cp.Minimize(torque_nm), [_named(force_per_torque_1_m * torque_nm >= climb_n, "grade_eq14")])


def solve_mg1_torque(vehicle: Vehicle, total_ratio: float) -> ProgramSolution:
    """Minimum MG1 peak torque of eq. (14), N·m."""
    problem = mg1_torque_problem(vehicle, total_ratio)
    return _solve(problem, "MG1 torque (eq. (14))", problem.variables()[0], "N·m")


# --------------------------------------------------------------------------- eq. (15), (19)-(20)
def ratio_problem(vehicle: Vehicle, max_torque_nm: float, max_speed_rpm: float, sense: str) -> cp.Problem:
    """Eq. (15): ``min`` (``sense="min"``) or ``max`` of the total ratio Σi subject to the grade
    bound (traction of ``max_torque_nm`` through Σi ≥ ``m·g·(f·cos α + sin α)``) and the top-speed
    bound (eq. (13) at ``max_speed_rpm`` through Σi reaches ``u_max``)."""
    ratio = cp.Variable(name="total_ratio", nonneg=True)
    force_per_ratio_n = _parameter("wheel_force_per_unit_ratio_n", max_torque_nm / _traction_per_torque(vehicle))
    grade_n = _parameter("grade_force_n", grade_force_n(vehicle))
    speed_at_unit_ratio_kmh = _parameter(
        "speed_at_max_rpm_unit_ratio_kmh", max_speed_rpm * float(speed_ratio_kmh_per_rpm(vehicle, 1.0))
    )
    u_max_kmh = _parameter("max_speed_kmh", vehicle.max_speed_kmh)
    constraints = [
        _named(force_per_ratio_n * ratio >= grade_n, "grade_eq15"),
        _named(u_max_kmh * ratio <= speed_at_unit_ratio_kmh, "top_speed_eq15"),
    ]
    return cp.Problem(_objective(ratio, sense), constraints)


def mg1_ratio_problem(vehicle: Vehicle, sense: str, mg1: MotorSpec = MG1_SPEC) -> cp.Problem:
    """(19)-(20): ``min``/``max`` of ``i0·(1+k)`` subject to MG1's peak torque climbing the grade
    (19) and its tractive force staying below adhesion ``F_Z·φ`` (20)."""
    ratio = cp.Variable(name="mg1_total_ratio", nonneg=True)
    force_per_ratio_n = _parameter("wheel_force_per_unit_ratio_n", mg1.max_torque_nm / _traction_per_torque(vehicle))
    grade_n = _parameter("grade_force_n", grade_force_n(vehicle))
    adhesion_n = _parameter("adhesion_force_n", adhesion_force_n(vehicle))
    constraints = [
        _named(force_per_ratio_n * ratio >= grade_n, "grade_eq19"),
        _named(force_per_ratio_n * ratio <= adhesion_n, "adhesion_eq20"),
    ]
    return cp.Problem(_objective(ratio, sense), constraints)


def _objective(variable: cp.Variable, sense: str):
    if sense == "min":
        return cp.Minimize(variable)
    if sense == "max":
        return cp.Maximize(variable)
    raise InputError(f"sense must be 'min' or 'max', got {sense!r}")


def solve_ratio_interval(vehicle: Vehicle, max_torque_nm: float, max_speed_rpm: float) -> tuple[float, float]:
    """Eq. (15) interval ``(Σi_min, Σi_max)`` from the two LPs; raises if it is empty."""
    bounds = []
    for sense in ("min", "max"):
        problem = ratio_problem(vehicle, max_torque_nm, max_speed_rpm, sense)
        bounds.append(_solve(problem, f"total ratio {sense} (eq. (15))", problem.variables()[0], "-").value)
    return bounds[0], bounds[1]


def solve_mg1_ratio_interval(vehicle: Vehicle, mg1: MotorSpec = MG1_SPEC) -> tuple[float, float]:
    """(19)-(20) interval of ``i0·(1+k)`` from the two LPs; raises if it is empty."""
    bounds = []
    for sense in ("min", "max"):
        problem = mg1_ratio_problem(vehicle, sense, mg1)
        bounds.append(_solve(problem, f"MG1 total ratio {sense} (19)-(20)", problem.variables()[0], "-").value)
    return bounds[0], bounds[1]
