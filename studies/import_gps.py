"""``python -m studies.import_gps LOG.gpx|LOG.csv|LOG.json --out CYCLE.csv``: a logged drive -> 1 Hz cycle.

Writes ``time_s,speed_kmh`` (1 Hz, time from 0) that :func:`formulations.cycle.load_cycle` accepts, through the
pipeline of :mod:`iotools.log_pipeline` (haversine distance, held-fix/outage repair, or de-hold of a logged speed;
centred moving average; the unchanged cycle validator). Prints one summary line. Bad input exits 2 with a
one-line error (a traceback only with ``--debug``); no partial output is left behind: the cycle is written to a
temporary file in the output folder, checked with ``load_cycle`` and then renamed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from formulations.cycle import DriveCycle
from formulations.errors import InputError
from iotools.cycles import load_cycle
from iotools.log_pipeline import DEFAULT_MAX_JUMP_SPEED_KMH, DEFAULT_SMOOTH_S, log_to_cycle
from studies.common import add_debug_flag, run_cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m studies.import_gps",
        description="Turn a GPS log (GPX, CSV with time + lat/lon, barefoot JSON) or a speed log (CSV with time + "
        "speed) into a validated 1 Hz time_s,speed_kmh cycle.",
    )
    parser.add_argument("log", type=Path, help="the log: .gpx, .csv or .json")
    parser.add_argument("--out", type=Path, required=True, help="the cycle CSV to write")
    parser.add_argument(
        "--smooth-s",
        type=float,
        default=DEFAULT_SMOOTH_S,
        metavar="N",
        help=f"centred moving-average window in samples at 1 Hz (odd; 0 or 1 = off; default {DEFAULT_SMOOTH_S})",
    )
    parser.add_argument(
        "--use",
        choices=("auto", "gps", "speed"),
        default="auto",
        help="positions (gps), a logged speed column (speed), or auto: positions when present (default)",
    )
    parser.add_argument("--speed-column", help="name of the speed column (km/h) for --use speed")
    parser.add_argument(
        "--stop-speed-kmh",
        type=float,
        default=None,
        help="gps: held fixes after a slower step are a stop (default 15); speed: de-hold keeps runs below "
        "this flat (default 0.5)",
    )
    parser.add_argument(
        "--max-jump-speed-kmh",
        type=float,
        default=DEFAULT_MAX_JUMP_SPEED_KMH,
        help=f"gps: apparent speeds above this are jumps/outages (default {DEFAULT_MAX_JUMP_SPEED_KMH:g})",
    )
    parser.add_argument("--no-dehold", action="store_true", help="speed: keep sample-and-hold runs as logged")
    parser.add_argument("--name", help="cycle name in the summary (default: the log's stem)")
    add_debug_flag(parser)
    return parser


def write_cycle_csv(cycle: DriveCycle, out: Path) -> DriveCycle:
    """Write ``time_s,speed_kmh`` atomically (temporary file in the same folder, checked, then renamed); return
    the cycle as read back by ``load_cycle``."""
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{out}: output folder {folder} does not exist")
    if out.is_dir():
        raise InputError(f"{out}: is a folder, expected a CSV file name")
    t = cycle.time_s - cycle.time_s[0]
    speed = np.round(cycle.speed_kmh, 3)
    lines = ["time_s,speed_kmh"] + [f"{ti:.0f},{vi:.3f}" for ti, vi in zip(t, speed, strict=True)]
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"{out}: cannot write in {folder} ({exc.strerror})") from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write("\n".join(lines) + "\n")
        written = load_cycle(tmp, name=cycle.name)  # the written values pass the validator
        os.replace(tmp, out)
    except OSError as exc:
        raise InputError(f"{out}: cannot write ({exc.strerror})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return written


def summary_line(cycle: DriveCycle, out: Path) -> str:
    m = cycle.meta
    if m.get("method") == "gps positions":
        repairs = (
            f"repairs: {m['outages']} outage(s)/{m['held_fixes']} held fix(es), {m['jumps']} jump(s), "
            f"{m['discontinuities']} discontinuit{'y' if m['discontinuities'] == 1 else 'ies'}"
        )
        what = f"{m['n_records']} fixes"
    else:
        repairs = f"repairs: {m['held_samples_replaced']} held sample(s) de-held, {m['time_gaps']} gap(s) bridged"
        what = f"{m['n_records']} samples ({m['method']})"
    dropped = m.get("dropped_date_glitch_rows", 0) + m.get("dropped_duplicate_records", 0)
    if dropped:
        repairs += f", {dropped} bad row(s) dropped"
    return (
        f"{cycle.name}: {what} -> {cycle.n_samples} s at 1 Hz, {cycle.duration_s:.0f} s, "
        f"{cycle.distance_km:.3f} km (before processing {m['distance_before_m'] / 1e3:.3f} km, "
        f"{100 * m['distance_change_rel']:+.2f} %), max |a| {np.max(np.abs(cycle.accel_ms2)):.2f} m/s²; {repairs}; "
        f"filter: {m['filter']} -> {out}"
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    cycle = log_to_cycle(
        args.log,
        use=args.use,
        name=args.name,
        smooth_s=args.smooth_s,
        stop_speed_kmh=args.stop_speed_kmh,
        max_jump_speed_kmh=args.max_jump_speed_kmh,
        dehold_runs=not args.no_dehold,
        speed_column=args.speed_column,
    )
    written = write_cycle_csv(cycle, args.out)
    meta = dict(cycle.meta)
    print(summary_line(DriveCycle(cycle.name, written.time_s, written.speed_kmh, meta=meta), args.out))
    return 0


if __name__ == "__main__":
    run_cli(main)
