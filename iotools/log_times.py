"""Time stamps of logs: ISO 8601 text (zones all present or all absent) and numeric times (seconds
since start, or epoch seconds/milliseconds/microseconds/nanoseconds told apart by size or by the
column's name) -> seconds."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from formulations.errors import InputError

# Column names accepted in CSV logs (matched case-insensitively, surrounding blanks ignored), by priority.


def iso_stamps(path: Path, raw: list[str], where: tuple[str, ...], label: str, default_utc: bool) -> np.ndarray:
    """ISO 8601 time stamps -> POSIX seconds, vectorised.

    Parameters
    ----------
    path : Path
        The file, for messages.
    raw : list of str
        The stamps as written.
    where : tuple of str
        Each record's place in the file.
    label : str
        What the stamps are called in the file (column or element).
    default_utc : bool
        Zone-less stamps are UTC (GPX) rather than local-naive.

    Returns
    -------
    ndarray
        Seconds since the epoch.

    Raises
    ------
    InputError
        At the first stamp that is not ISO 8601, or when some stamps carry a zone and others do not.
    """
    for i, r in enumerate(raw):
        if not _ISO_RE.match(r):
            raise InputError(f"{path}: {where[i]}, {label}: unparseable time stamp {r!r} (expected ISO 8601)")
    zoned = np.array([bool(_ZONE_RE.search(r)) for r in raw])
    if zoned.any() and not zoned.all():
        i = int(np.argmax(zoned != zoned[0]))
        raise InputError(f"{path}: {where[i]}, {label}: time stamp {raw[i]!r} "
                         f"{'has' if zoned[i] else 'lacks'} a time zone while {raw[0]!r} (the first) "
                         f"{'has' if zoned[0] else 'lacks'} one: mixed zones are ambiguous")
    try:
        parsed = pd.to_datetime(pd.Series(raw), format="ISO8601", utc=bool(zoned[0]) or default_utc)
    except (ValueError, TypeError, OverflowError):
        for i, r in enumerate(raw):
            try:
                pd.Timestamp(r)
            except (ValueError, TypeError, OverflowError):
                raise InputError(f"{path}: {where[i]}, {label}: unparseable time stamp {r!r}") from None
        raise InputError(f"{path}: {label}: unparseable time stamps") from None
    if parsed.isna().any():
        i = int(np.argmax(parsed.isna().to_numpy()))
        raise InputError(f"{path}: {where[i]}, {label}: unparseable time stamp {raw[i]!r}")
    try:  # at microseconds (±290 000 years), not pandas' nanoseconds (1677-2262)
        naive = parsed.dt.tz_convert("UTC").dt.tz_localize(None) if parsed.dt.tz is not None else parsed
        micro = naive.to_numpy().astype("datetime64[us]")
    except (ValueError, OverflowError):
        raise InputError(f"{path}: {label}: time stamps out of range (e.g. {raw[0]!r})") from None
    return (micro - np.datetime64(0, "us")).astype(np.int64) / 1e6



_ISO_RE = re.compile(r"^\d{4}-\d{2}-\d{2}([T ]\d{2}:\d{2}(:\d{2}(\.\d+)?)?)?(Z|[+-]\d\d:?\d\d)?$", re.IGNORECASE)



_ZONE_RE = re.compile(r"(Z|[+-]\d\d:?\d\d)$", re.IGNORECASE)



# Numeric time stamps: seconds since some start (below 1e8 s = 3.2 years), or a count since the Unix epoch told
# apart by its size. From 1973-03-03 (1e8 s) to 5138 (1e11 s) an epoch count has 9-11 digits in s, 12-14 in ms,
# 15-17 in µs and 18-20 in ns: the ranges do not overlap, so the unit is not a guess for any date a log can
# carry. Every record of a log must fall in the same range.
EPOCH_RANGES = ((1e8, 1e11, 1.0, "epoch seconds"), (1e11, 1e14, 1e-3, "epoch milliseconds"),
                (1e14, 1e17, 1e-6, "epoch microseconds"), (1e17, 1e20, 1e-9, "epoch nanoseconds"))



def numeric_time_s(path: Path, values: np.ndarray, where: tuple[str, ...], column: str) -> tuple[np.ndarray, str]:
    """Convert numeric time stamps to seconds and say which unit they were in.

    A column named with its unit (:data:`NUMERIC_TIME_COLUMNS`) is taken in that unit; otherwise the unit is
    read from the size of the values (:data:`EPOCH_RANGES`).

    Parameters
    ----------
    path : Path
        The file, for messages.
    values : ndarray
        The finite time stamps as written, shape (n_records,).
    where : tuple of str
        Each record's place in the file (e.g. ``"line 17"``), for messages.
    column : str
        The column (or key) name.

    Returns
    -------
    seconds : ndarray
        The time stamps, s (since the epoch, or since the log's own start), shape (n_records,).
    unit : str
        What the values were, e.g. ``"seconds"`` or ``"epoch milliseconds (told by the size of the values:
        12-14 digits)"``, for the records' ``notes["time_unit"]``.

    Raises
    ------
    InputError
        Values of mixed ranges, values ≥ 1e20, or a ``time_s`` column holding epoch milliseconds or finer;
        the message names the record.
    """
    label = f"column '{column}'"
    factor = NUMERIC_TIME_COLUMNS.get(column.lower())
    if factor is not None and factor != 1.0:
        return values * factor, f"milliseconds (column name '{column}')"
    # per record: -1 = seconds since a start, else the index into EPOCH_RANGES (len(EPOCH_RANGES): too large)
    cls = np.where(values < EPOCH_RANGES[0][0], -1, np.searchsorted([r[1] for r in EPOCH_RANGES], values, "right"))
    first = int(cls[0])
    odd = cls != first
    if odd.any():
        i = int(np.argmax(odd))
        raise InputError(f"{path}: {where[i]}, {label}: time {values[i]:.15g} is not in the range of the first "
                         f"record's {values[0]:.15g} ({_range_name(first)} vs {_range_name(int(cls[i]))}): "
                         "mixed time units")
    if first == len(EPOCH_RANGES):
        raise InputError(f"{path}: {where[0]}, {label}: time {values[0]:.15g} is too large for any time unit "
                         "(≥ 1e20: not epoch seconds, ms, µs or ns)")
    if first == -1:
        return values, "seconds"
    lo, _, scale, name = EPOCH_RANGES[first]
    if factor == 1.0 and scale != 1.0:
        raise InputError(f"{path}: {where[0]}, {label}: time {values[0]:.15g} looks like {name}, but the column "
                         f"name says seconds; rename the column (e.g. to 'timestamp' or 'time_ms')")
    digits = f"{round(math.log10(lo)) + 1}-{round(math.log10(lo)) + 3} digits"
    return values * scale, f"{name} (told by the size of the values: {digits})"



def _range_name(k: int) -> str:
    return "seconds since a start" if k == -1 else EPOCH_RANGES[k][3] if k < len(EPOCH_RANGES) else "too large"


NUMERIC_TIME_COLUMNS = {"time_s": 1.0, "time_ms": 1e-3, "timestamp_ms": 1e-3}  # name -> s per unit (names say it)
