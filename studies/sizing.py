"""Section 3.1: demand power (eqs. (7)–(10) and battery (eqs. (11)–(12), closed forms beside the CVXPY
programs and the paper's numbers; Table 1 (the vehicle) ours vs paper.

Inputs come from the configuration: the vehicle and its targets, the baseline motor and final drive
(Table 1), the pack voltage U and the cells in series of eq. (12) (``[battery] nominal_voltage_v``,
``n_series``). The paper's rounding steps and ζ_SOC are the module constants below.

results.json ``sizing``: ``p_max1_kw``, ``p_max2_kw`` (the most demanding acceleration target),
``p_max3_kw``, ``p_max_kw`` (after rounding up to 10 kW), ``battery_energy_kwh`` (W_1 of eq. (11)),
``battery_capacity_required_ah``, ``battery_capacity_ah`` (rounded up to 5 Ah), ``pack_voltage_v``;
extra keys: the program optima, the binding requirement and the paper's values.
"""

from __future__ import annotations

import pandas as pd

from formulations.motor_spec import MotorSpec
from formulations.programs import sizing as programs
from formulations.units import W_PER_KW, j_to_kwh
from formulations.vehicle import BatterySizing, Vehicle, round_up, size_battery, size_power
from iotools.paths import paper_values
from studies.common import StudyContext, StudyResult, pct_diff

POWER_ROUNDING_KW = 10.0  # section 3.1.1: "after rounding" 77.5 -> 80 kW
CAPACITY_ROUNDING_AH = 5.0  # section 3.1.2: 141 Ah plus redundancy -> 145 Ah
CELL_VOLTAGE_V = 3.7  # the paper's cell voltage: 98 x 3.7 V = 362.6 V, rounded to the pack's 360 V
SOC_WINDOW = 0.9  # zeta_SOC of eq. (12)


def battery_sizing(ctx: StudyContext) -> BatterySizing:
    """Eqs. (11)-(12) for the configured vehicle with U = the configured pack voltage (the paper's 360 V by
    default), rounded up to 5 Ah as the paper does."""
    pack_voltage_v = float(ctx.config.get("battery", "nominal_voltage_v"))
    return size_battery(ctx.vehicle, pack_voltage_v, SOC_WINDOW, rounding_ah=CAPACITY_ROUNDING_AH)


def run(ctx: StudyContext) -> StudyResult:
    vehicle = ctx.vehicle
    paper = paper_values()
    n_series = ctx.config.get("battery", "n_series")
    power = size_power(vehicle, rounding_w=POWER_ROUNDING_KW * W_PER_KW)
    battery = battery_sizing(ctx)
    reqs_w = programs.power_requirements_w(vehicle)
    # every requirement alone and all together: the program of eq. (10) with one or all targets
    per_target_kw = {name: programs.solve_power(vehicle, [name]).value for name in reqs_w}
    power_program = programs.solve_power(vehicle)
    battery_program = programs.solve_battery(vehicle, battery.pack_voltage_v, SOC_WINDOW)

    results = {
        "p_max1_kw": power.p_max1_w / W_PER_KW,
        "p_max2_kw": power.p_max2_w / W_PER_KW,
        "p_max3_kw": power.p_max3_w / W_PER_KW,
        "p_max_kw": power.p_max_w / W_PER_KW,
        "battery_energy_kwh": j_to_kwh(battery.energy_required_j),
        "battery_capacity_required_ah": battery.capacity_required_ah,
        "battery_capacity_ah": battery.capacity_ah,
        "pack_voltage_v": battery.pack_voltage_v,
        # extra keys
        "p_max_unrounded_kw": max(power.p_max1_w, power.p_max2_w, power.p_max3_w) / W_PER_KW,
        "p_max2_by_target_kw": {k: v / W_PER_KW for k, v in reqs_w.items() if k.startswith("accel")},
        "binding_requirement": list(power_program.binding),
        "pack_voltage_cells_v": CELL_VOLTAGE_V * n_series,
        "programs": {
            "solver": "CLARABEL",
            "p_max_unrounded_kw": power_program.value,
            "p_max_kw": round_up(power_program.value, POWER_ROUNDING_KW),
            "per_target_kw": per_target_kw,
            "battery_capacity_required_ah": battery_program.value,
            "battery_capacity_ah": round_up(battery_program.value, CAPACITY_ROUNDING_AH),
        },
        "paper": dict(paper["sizing"]),
    }
    tables = {
        "table1_vehicle": table1(vehicle, ctx.motor_spec("baseline"), ctx.config.get("design", "single_i0"),
                                 paper["table1"]),
        "sizing": sizing_table(results, reqs_w, paper, vehicle),
    }
    summary = [
        f"P_max1/2/3 = {results['p_max1_kw']:.1f}/{results['p_max2_kw']:.1f}/{results['p_max3_kw']:.1f} kW "
        f"-> {results['p_max_kw']:.0f} kW (paper {paper['sizing']['p_max_kw']}); battery "
        f"{results['battery_capacity_required_ah']:.1f} -> {results['battery_capacity_ah']:.0f} Ah "
        f"(paper {paper['sizing']['battery_capacity_required_ah']} -> {paper['sizing']['battery_capacity_ah']})"
    ]
    return StudyResult("sizing", results, tables, summary)


def table1(vehicle: Vehicle, baseline: MotorSpec, final_drive: float, paper: dict) -> pd.DataFrame:
    """Table 1: the model's inputs (the vehicle, the baseline motor, its final drive) beside the paper."""
    accel = dict(vehicle.accel_targets)
    rows = [
        ("Full load mass, m", "mass_kg", "kg", vehicle.mass_kg, "Vehicle"),
        ("Frontal area, A", "frontal_area_m2", "m2", vehicle.frontal_area_m2, "Vehicle"),
        ("Air drag coefficient, C_D", "drag_coefficient", "-", vehicle.drag_coefficient, "Vehicle"),
        ("Rolling resistance coefficient, f", "rolling_coefficient", "-", vehicle.rolling_coefficient, "Vehicle"),
        ("Tyre rolling radius, r", "wheel_radius_m", "m", vehicle.wheel_radius_m, "Vehicle"),
        ("Transmission efficiency, eta_t", "transmission_efficiency", "-", vehicle.transmission_efficiency,
         "Vehicle"),
        ("Rotating mass factor, delta", "rotating_mass_factor", "-", vehicle.rotating_mass_factor, "Vehicle"),
        ("Final reduction ratio, i_0", "final_drive_ratio", "-", final_drive, "[design] single_i0"),
        ("Motor rated speed", "rated_speed_rpm", "rpm", baseline.rated_speed_rpm, "[motors.baseline]"),
        ("Motor maximum speed", "max_speed_rpm", "rpm", baseline.max_speed_rpm, "[motors.baseline]"),
        ("Motor rated torque", "rated_torque_nm", "N m", baseline.rated_torque_nm, "[motors.baseline]"),
        ("Motor maximum torque", "max_torque_nm", "N m", baseline.max_torque_nm, "[motors.baseline]"),
        ("Motor rated power", "rated_power_kw", "kW", baseline.rated_power_w / W_PER_KW, "[motors.baseline]"),
        ("Motor peak power", "peak_power_kw", "kW", baseline.peak_power_w / W_PER_KW, "[motors.baseline]"),
        ("Maximum vehicle speed", "max_vehicle_speed_kmh", "km/h", vehicle.max_speed_kmh, "Vehicle (target)"),
        ("Acceleration time 0-50 km/h", "accel_0_50_s", "s", accel.get(50.0), "Vehicle (target)"),
        ("Acceleration time 0-100 km/h", "accel_0_100_s", "s", accel.get(100.0), "Vehicle (target)"),
        ("Maximum climbing grade", "max_grade_pct", "%", vehicle.max_grade_pct, "Vehicle (target)"),
        ("Speed of the grade target", "grade_speed_kmh", "km/h", vehicle.grade_speed_kmh, "Vehicle (target)"),
        ("Cruise range", "cruise_range_km", "km", vehicle.cruise_range_km, "Vehicle (target)"),
        ("Cruise speed", "cruise_speed_kmh", "km/h", vehicle.cruise_speed_kmh, "Vehicle (target)"),
    ]
    frame = pd.DataFrame(
        [
            {"item": item, "key": key, "unit": unit, "paper": paper.get(key), "ours": ours, "source": source}
            for item, key, unit, ours, source in rows
        ]
    )
    frame["matches"] = [
        p is not None and o is not None and abs(p - o) < 1e-9 for p, o in zip(frame.paper, frame.ours, strict=True)
    ]
    return frame


def sizing_table(results: dict, reqs_w: dict[str, float], paper: dict, vehicle: Vehicle) -> pd.DataFrame:
    """Section 3.1 numbers: closed form, CVXPY program, paper (blank where the paper prints none)."""
    prog = results["programs"]
    sizing_paper = paper["sizing"]
    rows = [
        (f"P_max1: top speed {vehicle.max_speed_kmh:g} km/h", "7", "kW", results["p_max1_kw"],
         prog["per_target_kw"]["top_speed_eq7"], None),
    ]
    for name, value_w in reqs_w.items():
        if name.startswith("accel"):
            speed_kmh, time_s = name.removeprefix("accel_0_").removesuffix("s_eq8").split("kmh_")
            label = f"0-{speed_kmh} km/h in {time_s} s"
            program_kw = prog["per_target_kw"][name]
            rows.append((f"P_max2 candidate: {label}", "8", "kW", value_w / W_PER_KW, program_kw, None))
    rows += [
        ("P_max2: most demanding acceleration target", "8", "kW", results["p_max2_kw"],
         max(v for k, v in prog["per_target_kw"].items() if k.startswith("accel")), None),
        (f"P_max3: {vehicle.max_grade_pct:g} % grade at {vehicle.grade_speed_kmh:g} km/h", "9", "kW",
         results["p_max3_kw"], prog["per_target_kw"]["grade_eq9"], None),
        ("P_max = max(P_max1, P_max2, P_max3)", "10", "kW", results["p_max_unrounded_kw"],
         prog["p_max_unrounded_kw"], None),
        ("P_max design value (rounded up to 10 kW)", "10", "kW", results["p_max_kw"], prog["p_max_kw"],
         sizing_paper["p_max_kw"]),
        (f"W_1: energy for {vehicle.cruise_range_km:g} km at {vehicle.cruise_speed_kmh:g} km/h", "11", "kWh",
         results["battery_energy_kwh"], None, None),
        ("Pack voltage U (configured; the paper: 98 cells x 3.7 V, rounded)", "12", "V", results["pack_voltage_v"],
         None, sizing_paper["pack_voltage_v"]),
        ("C required", "12", "Ah", results["battery_capacity_required_ah"], prog["battery_capacity_required_ah"],
         sizing_paper["battery_capacity_required_ah"]),
        ("C chosen (rounded up to 5 Ah)", "12", "Ah", results["battery_capacity_ah"], prog["battery_capacity_ah"],
         sizing_paper["battery_capacity_ah"]),
    ]
    records = []
    for quantity, equation, unit, closed, program, paper_value in rows:
        note = "the paper prints no value" if paper_value is None else ""
        if "required" in quantity:
            note = "the paper prints 141 (rounded)"
        records.append({
            "quantity": quantity, "equation": equation, "unit": unit, "closed_form": closed, "program": program,
            "paper": paper_value,
            "program_minus_closed_rel": None if program is None else (program - closed) / closed,
            "deviation_from_paper_pct": pct_diff(closed, paper_value), "note": note,
        })
    return pd.DataFrame(records)
