"""``python -m studies.evaluate``: simulate one design on one cycle (DESIGN §7).

Prints a short human summary, or with ``--json`` one JSON object with the keys of DESIGN §7
(``energy_kwh`` is ΔSOC × nominal pack energy, as the paper reports it).
"""

from __future__ import annotations

import argparse
import json

from formulations.cycle import load_cycle
from formulations.errors import InputError
from formulations.motor import BASELINE_SPEC, DEFAULT_MOTOR_MODEL, MG1_SPEC, MG2_SPEC, MOTOR_MODELS, make_motor
from formulations.planetary import DualMotorPowertrain, SingleMotorPowertrain
from formulations.transmission import PAPER_OPTIMIZED_DESIGN, SINGLE_FINAL_DRIVE, PlanetaryDesign
from formulations.vehicle import Vehicle
from solvers.simulate import simulate_dual, simulate_single
from solvers.split import SPLIT_METHODS
from solvers.strategy import RuleBasedStrategy
from studies.common import add_debug_flag, jsonable, run_cli


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m studies.evaluate", description="Simulate one design on one cycle.")
    p.add_argument("--cycle", required=True, help="a shipped cycle name (UDDS, NEDC, WLTC, Zibo_urban, ...) or a CSV")
    p.add_argument("--powertrain", choices=("single", "dual"), default="dual")
    d = PAPER_OPTIMIZED_DESIGN
    p.add_argument("--k", type=float, default=d.k, help=f"planetary ring/sun ratio (default {d.k})")
    p.add_argument("--i1", type=float, default=d.i1, help=f"MG2 fixed gear ratio (default {d.i1})")
    p.add_argument("--i0", type=float, default=None,
                   help=f"final drive ratio (default {d.i0} dual, {SINGLE_FINAL_DRIVE} single)")
    p.add_argument("--strategy", choices=("rule", "dp"), default="rule", help="rule-based (default) or the DP optimum")
    p.add_argument("--split", choices=SPLIT_METHODS, default="grid", help="speed-split solver in speed coupling")
    p.add_argument("--no-regen", action="store_true", help="no regenerative braking (friction brakes only)")
    p.add_argument("--motor-model", choices=MOTOR_MODELS, default=DEFAULT_MOTOR_MODEL)
    p.add_argument("--soc-init", type=float, default=0.9, help="initial SOC (default 0.9)")
    p.add_argument("--json", action="store_true", help="print one JSON object (DESIGN §7 keys)")
    add_debug_flag(p)
    return p


def evaluate(args: argparse.Namespace) -> dict:
    if not 0.0 < args.soc_init <= 1.0:
        raise InputError(f"--soc-init must be in (0, 1], got {args.soc_init}")
    cycle = load_cycle(args.cycle)
    vehicle = Vehicle()
    if args.powertrain == "single":
        motor = make_motor(BASELINE_SPEC, args.motor_model)
        result = simulate_single(cycle, vehicle, SingleMotorPowertrain(motor, args.i0 or SINGLE_FINAL_DRIVE),
                                 regen=not args.no_regen, soc_init=args.soc_init)
        return result.summary()
    design = PlanetaryDesign(args.k, args.i1, args.i0 if args.i0 is not None else PAPER_OPTIMIZED_DESIGN.i0)
    mg1, mg2 = make_motor(MG1_SPEC, args.motor_model), make_motor(MG2_SPEC, args.motor_model)
    powertrain = DualMotorPowertrain(mg1, mg2, design.k, design.i1, design.i0)
    strategy = RuleBasedStrategy(regen=not args.no_regen, split=args.split)
    if args.strategy == "dp":
        try:
            from solvers.dp import evaluate_dp
        except ModuleNotFoundError:
            raise InputError("--strategy dp: the DP benchmark is not built yet") from None
        return evaluate_dp(cycle, vehicle, powertrain, strategy, soc_init=args.soc_init)
    return simulate_dual(cycle, vehicle, powertrain, strategy, soc_init=args.soc_init).summary()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    summary = evaluate(args)
    if args.json:
        print(json.dumps(jsonable(summary), sort_keys=True))
        return 0
    print(f"{summary['cycle']}: {summary['distance_km']:.3f} km in {summary['duration_s']:.0f} s")
    print(f"  energy (ΔSOC × U·C) {summary['energy_kwh']:.4f} kWh, terminal {summary['terminal_energy_kwh']:.4f} kWh, "
          f"final SOC {summary['final_soc']:.4f}")
    print(f"  losses: motors {summary['motor_loss_kwh']:.4f}, transmission {summary['transmission_loss_kwh']:.4f}, "
          f"battery {summary['battery_loss_kwh']:.4f}, friction brakes {summary['friction_brake_kwh']:.4f} kWh")
    if "mode_share_pct" in summary:
        share = summary["mode_share_pct"]
        print(f"  modes (moving time): MG1 {share['mg1']:.1f} %, MG2 {share['mg2']:.1f} %, dual {share['dual']:.1f} %")
    miss = summary["trace_miss"]
    print(f"  trace misses: {miss['steps']} steps, largest shortfall {miss['max_shortfall_kw']:.2f} kW")
    return 0


if __name__ == "__main__":
    run_cli(main)
