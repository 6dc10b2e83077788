"""Timing benchmarks (DESIGN §5/§7): ``python benchmarks/run.py [--quick] --json`` prints one JSON
line. A key whose part is not built yet is ``null``. Wall-clock numbers on this machine; they are
measured here and reported, never asserted in tests.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout without install

from formulations.cycle import load_cycle  # noqa: E402
from formulations.motor import MG1_SPEC, MG2_SPEC, make_motor  # noqa: E402
from formulations.planetary import DualMotorPowertrain  # noqa: E402
from formulations.vehicle import Vehicle  # noqa: E402
from solvers.simulate import simulate_dual, wheel_demand  # noqa: E402


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def random_designs(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(1.5, 4.0, n), rng.uniform(1.2, 2.6, n), rng.uniform(3.0, 5.0, n)])


def design_cycle_ms(n_designs: int, cycle: str, repeat: int) -> float:
    """Wall ms per design for one ``simulate_dual`` call with ``n_designs`` designs (rule-based +
    grid split, battery included)."""
    vehicle = Vehicle()
    mg1, mg2 = make_motor(MG1_SPEC), make_motor(MG2_SPEC)
    d = random_designs(n_designs)
    powertrain = DualMotorPowertrain(mg1, mg2, d[:, 0], d[:, 1], d[:, 2])
    c = load_cycle(cycle)
    demand = wheel_demand(c, vehicle)
    return 1e3 * best_of(lambda: simulate_dual(c, vehicle, powertrain, demand=demand), repeat) / n_designs


def bench_split(quick: bool) -> dict[str, float | None]:
    """Time of each split solver on a whole UDDS (issue: explicit programs)."""
    return {"split_casadi_udds_s": None, "split_cvxpy_udds_s": None}


def bench_pso(quick: bool) -> dict[str, float | None]:
    """PSO wall time with the paper's settings (issue: PSO and DP)."""
    return {"pso_paper_s": None}


def bench_dp(quick: bool) -> dict[str, float | None]:
    """DP time on UDDS, 3 modes × 61 MG1 speeds (issue: PSO and DP)."""
    return {"dp_udds_s": None}


def bench_grid(quick: bool) -> dict[str, float | None]:
    """Exhaustive design-grid throughput, designs per second (issue: PSO and DP)."""
    return {"grid_designs_per_s": None}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and smaller runs")
    parser.add_argument("--json", action="store_true", help="print one JSON line (the default output)")
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else 10
    out: dict[str, float | None] = {
        "design_cycle_ms": design_cycle_ms(50, "UDDS", repeat),
        "design_cycle_ms_single_call": design_cycle_ms(1, "UDDS", repeat),
        "design_cycle_ms_wltc": design_cycle_ms(50, "WLTC", repeat),
        "design_cycle_ms_wltc_single_call": design_cycle_ms(1, "WLTC", repeat),
    }
    for part in (bench_split, bench_pso, bench_dp, bench_grid):
        out.update(part(args.quick))
    print(json.dumps({k: (round(v, 6) if isinstance(v, float) else v) for k, v in out.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
