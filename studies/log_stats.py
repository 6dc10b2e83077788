"""``python -m studies.log_stats PATH [PATH ...]``: the statistics of Tables 3-4 for your own
drives — a folder of logs (GPX, GPS CSV, ``time_s,speed_kmh`` cycle CSV) or single files.

Each log goes through the same loader as everywhere else (:func:`formulations.cycle.load_cycle`:
GPS logs are repaired and smoothed by :mod:`iotools.log_pipeline`), and the statistics are those of
:func:`formulations.cycle.cycle_statistics` for the configured vehicle.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import pandas as pd

from formulations.cycle_statistics import cycle_statistics
from formulations.errors import InputError
from iotools.config import build_vehicle, load_config
from iotools.cycles import load_cycle
from studies.common import add_config_flags, add_debug_flag, run_cli

LOG_SUFFIXES = (".csv", ".gpx", ".json")


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO,HI (two numbers), got {text!r}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"need LO < HI, got {text!r}")
    return lo, hi


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m studies.log_stats", description=__doc__.splitlines()[0])
    p.add_argument("paths", nargs="+", type=Path, help="log files or folders of logs (.csv, .gpx, .json)")
    p.add_argument("--band-kmh", type=_band, default=(0.0, 30.0), help="speed band LO,HI in km/h (default 0,30)")
    p.add_argument("--power-band-kw", type=_band, default=(0.0, 15.0), help="power band LO,HI in kW (default 0,15)")
    p.add_argument("--out", type=Path, help="also write the table as CSV")
    add_config_flags(p)
    add_debug_flag(p)
    return p


def log_files(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix.lower() in LOG_SUFFIXES)
            if not found:
                raise InputError(f"{path}: no .csv, .gpx or .json logs in this folder")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise InputError(f"{path}: no such file or folder")
    return files


def statistics_table(files: list[Path], vehicle, band_kmh, power_band_kw) -> pd.DataFrame:
    rows = []
    for path in files:
        stats = cycle_statistics(load_cycle(path), vehicle, band_kmh, power_band_kw)
        rows.append({"log": path.name, **stats.as_dict()})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    vehicle = build_vehicle(load_config(args.config, args.set))
    table = statistics_table(log_files(args.paths), vehicle, args.band_kmh, args.power_band_kw)
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(table.drop(columns=["band_kmh", "power_band_kw"]).round(3).to_string(index=False))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".csv.tmp")
        os.close(fd)
        try:
            table.to_csv(tmp, index=False)
            os.replace(tmp, args.out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return 0


if __name__ == "__main__":
    run_cli(main)
