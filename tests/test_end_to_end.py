"""A new user's path through the README, and run-to-run determinism (issue 7)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

MY_CAR = """
[vehicle]
mass_kg = 1450.0
frontal_area_m2 = 2.2
[motors]
model = "map-pm49"
[design]
k = 2.2
i1 = 1.7
i0 = 4.3
[study]
objective_cycles = ["mycycle.csv"]
"""


def _cli(args, cwd, timeout=300):
    env = dict(os.environ, PYTHONHASHSEED="0")
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=env)


def _my_cycle(path: Path) -> None:
    """A made-up 10-minute urban drive with a grade: stop-and-go up to 50 km/h."""
    t = np.arange(0, 601)
    v = np.clip(50 * np.sin(np.pi * t / 120.0) ** 2, 0, None)
    grade = 2.0 * np.sin(np.pi * t / 300.0)
    path.write_text("time_s,speed_kmh,grade_pct\n" + "".join(f"{a},{b:.3f},{c:.3f}\n" for a, b, c in zip(t, v, grade,
                                                                                                        strict=True)))


def test_readme_user_path_own_car_own_cycle_and_pso(tmp_path):
    (tmp_path / "mycar.toml").write_text(MY_CAR)
    _my_cycle(tmp_path / "mycycle.csv")
    done = _cli(["studies.evaluate", "--config", "mycar.toml", "--cycle", "mycycle.csv", "--json"], tmp_path)
    assert done.returncode == 0, done.stderr
    mine = json.loads(done.stdout)
    assert mine["cycle"] == "mycycle" and mine["trace_miss"]["steps"] == 0
    paper = json.loads(_cli(["studies.evaluate", "--cycle", "mycycle.csv", "--json"], tmp_path).stdout)
    assert mine["energy_kwh"] != paper["energy_kwh"]  # the config reached the simulation
    # the grade column is used: the same trace on a level road needs a different energy
    level = tmp_path / "level.csv"
    rows = (tmp_path / "mycycle.csv").read_text().splitlines()
    level.write_text("time_s,speed_kmh\n" + "\n".join(",".join(r.split(",")[:2]) for r in rows[1:]) + "\n")
    flat = json.loads(_cli(["studies.evaluate", "--config", "mycar.toml", "--cycle", "level.csv", "--json"],
                           tmp_path).stdout)
    assert flat["energy_kwh"] != pytest.approx(mine["energy_kwh"], rel=1e-6)

    # the PSO for this car on this cycle (Table 5's "optimized" column)
    done = _cli(["studies.reproduce_tables", "--config", "mycar.toml", "--only", "transmission", "--quick",
                 "--no-pdf", "--no-progress", "--out", "build-mycar"], tmp_path)
    assert done.returncode == 0, done.stderr
    results = json.loads((tmp_path / "build-mycar" / "results.json").read_text())
    best = results["transmission"]["optimized"]
    assert 1.5 <= best["k"] <= 4.0 and best["i1"] > 0 and best["i0"] > 0
    assert list(results["transmission"]["pso"]["per_cycle_kwh"]) == ["mycycle"]
    assert (tmp_path / "build-mycar" / "report.tex").is_file()


def test_quick_run_is_byte_identical_for_a_seed(tmp_path):
    outs = []
    for name in ("a", "b"):
        done = _cli(["studies.reproduce_tables", "--quick", "--no-pdf", "--no-progress", "--seed", "3", "--out",
                     str(tmp_path / name)], tmp_path, timeout=600)
        assert done.returncode == 0, done.stderr
        outs.append((tmp_path / name / "results.json").read_bytes())
    assert outs[0] == outs[1]
    assert json.loads(outs[0])["run"]["seed"] == 3
