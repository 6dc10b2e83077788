"""Readers of logged drives: GPX, CSV (time + lat/lon and/or a speed column) and barefoot JSON
-> :class:`LogRecords` (time in seconds since the first record, positions and/or speed).

Every reader fails with an :class:`~formulations.errors.InputError` that names the file, the line
(the record for JSON) and the column or element. Exact duplicate records are dropped (counted in
``notes``); any other non-increasing time is an error. :mod:`iotools.log_pipeline` turns the
records into a 1 Hz cycle.
"""


from __future__ import annotations

import json
import math
import re
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from formulations.cycle import MAX_SPEED_KMH
from formulations.errors import InputError
from formulations.units import KMH_PER_MS
from iotools.csv_table import read_csv_strings

# Column names accepted in CSV logs (matched case-insensitively, surrounding blanks ignored), by priority.
TIME_COLUMNS = ("time_s", "time_ms", "time", "timestamp", "timestamp_ms", "datetime", "date_time", "utc")
NUMERIC_TIME_COLUMNS = {"time_s": 1.0, "time_ms": 1e-3, "timestamp_ms": 1e-3}  # name -> s per unit (names say it)
LAT_COLUMNS = ("lat", "latitude", "lat_deg")
LON_COLUMNS = ("lon", "lng", "long", "longitude", "lon_deg")
SPEED_COLUMNS = {  # name -> factor to km/h
    "speed_kmh": 1.0, "speed": 1.0, "speed_ms": KMH_PER_MS, "speed_mps": KMH_PER_MS, "speed_m_s": KMH_PER_MS,
}
DATE_FORMAT = "%m/%d/%Y"  # a separate ``Date`` column (the Rabat logs: M/D/Y)


# --------------------------------------------------------------------------- records
@dataclass(frozen=True)
class LogRecords:
    """The usable records of a log, in time order.

    Positions or speed (or both) are present; all arrays have shape (n_records,).

    Attributes
    ----------
    source : str
        The file read.
    time_s : ndarray
        Time since the first record, s, strictly increasing (exact duplicate records are dropped).
    where : tuple of str
        Each record's place in the source (e.g. ``"line 17"``, ``"record 3"``), for error messages.
    lat_deg, lon_deg : ndarray or None
        Latitude and longitude, degrees (WGS 84); ``None`` when the log has no positions.
    speed_kmh : ndarray or None
        Logged speed, km/h; ``None`` when the log has no speed column.
    speed_column : str
        Name of the speed column used (``""`` if none).
    start_time : str
        Time stamp of the first record as written in the file.
    notes : dict
        What the reader repaired, e.g. ``dropped_duplicate_records``, ``dropped_date_glitch_rows``.
    """

    source: str
    time_s: np.ndarray
    where: tuple[str, ...]
    lat_deg: np.ndarray | None = None
    lon_deg: np.ndarray | None = None
    speed_kmh: np.ndarray | None = None
    speed_column: str = ""
    start_time: str = ""
    notes: dict = field(default_factory=dict)

    @property
    def n_records(self) -> int:
        return int(self.time_s.size)

    @property
    def has_positions(self) -> bool:
        return self.lat_deg is not None

    @property
    def has_speed(self) -> bool:
        return self.speed_kmh is not None



def read_log(path: str | Path, *, date_glitches: str = "drop", speed_column: str | None = None) -> LogRecords:
    """Read a logged drive, choosing the reader by the file suffix.

    Parameters
    ----------
    path : str or Path
        A GPX (``.gpx``), CSV (``.csv`` or ``.txt``) or barefoot JSON (``.json``) log.
    date_glitches : {"drop", "error"}
        CSV logs only: what to do with rows whose separate ``Date`` does not parse (see
        :func:`read_csv_log`).
    speed_column : str, optional
        CSV logs only: name of the speed column (km/h) to use instead of :data:`SPEED_COLUMNS`.

    Returns
    -------
    LogRecords
        The records in time order, time in s since the first record.

    Raises
    ------
    InputError
        If the file is missing, has an unknown suffix, or its reader rejects it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: log file not found")
    suffix = path.suffix.lower()
    if suffix == ".gpx":
        return read_gpx(path)
    if suffix == ".json":
        return read_barefoot_json(path)
    if suffix in (".csv", ".txt"):
        return read_csv_log(path, date_glitches=date_glitches, speed_column=speed_column)
    raise InputError(f"{path}: unknown log format {suffix or '(no suffix)'!r} (expected .gpx, .csv, .txt or .json)")


def read_gpx(path: str | Path) -> LogRecords:
    """Read the track points (else the route points) of a GPX file.

    Parameters
    ----------
    path : str or Path
        The GPX file; every point needs numeric ``lat``/``lon`` attributes and an ISO 8601 ``time``
        element (UTC when it carries no zone; all points with a zone or all without).

    Returns
    -------
    LogRecords
        Positions in degrees, time in s since the first point; ``where`` names the line and point.

    Raises
    ------
    InputError
        If the file is empty, not well-formed XML (or nested deeper than :data:`MAX_XML_DEPTH`), has no
        points, a point lacks a valid position or time, or the time stamps mix zones; the message names
        the line.
    """
    path = Path(path)
    text = _read_text(path)
    if not text.strip():
        raise InputError(f"{path}: file is empty (expected a GPX document with track points)")
    points = _gpx_points(path, text)
    tag = "trkpt" if points["trkpt"] else "rtept"
    found = points[tag]
    if not found:
        raise InputError(f"{path}: no track points (<trkpt>) or route points (<rtept>) found")
    where = tuple(f"line {line} (<{tag}> {i + 1})" for i, (line, _, _, _) in enumerate(found))
    lat = np.array([pt[1] for pt in found], dtype=float)
    lon = np.array([pt[2] for pt in found], dtype=float)
    raw_times = [pt[3] for pt in found]
    for i, raw in enumerate(raw_times):
        if raw is None or not raw.strip():
            raise InputError(f"{path}: {where[i]}, element 'time': missing time stamp")
    stamps = _iso_stamps(path, [r.strip() for r in raw_times], where, "element 'time'", default_utc=True)
    return _finish(
        path,
        stamps,
        where,
        "element 'time'",
        lat=lat,
        lon=lon,
        lat_label="attribute 'lat'",
        lon_label="attribute 'lon'",
        start_time=raw_times[0].strip(),
    )


MAX_XML_DEPTH = 256  # deeper nesting than any GPX needs is refused (bounded memory, no recursion anywhere)


def _gpx_points(path: Path, text: str) -> dict[str, list[tuple[int, float, float, str | None]]]:
    """Stream the document once with expat: (line, lat, lon, raw time or None) of every ``<trkpt>`` and
    ``<rtept>`` in document order.

    Written on expat directly (not gpxpy): one linear pass with the line of every point at hand, no
    tree and no deep copies (gpxpy copies the tree and crashed the interpreter on deeply nested
    ``<extensions>``), comments and CDATA ignored by the parser itself; expat fetches no external
    entities and limits entity amplification.

    Parameters
    ----------
    path : Path
        The file, for messages.
    text : str
        Its content.

    Returns
    -------
    dict
        ``{"trkpt": [...], "rtept": [...]}``.

    Raises
    ------
    InputError
        Malformed XML, nesting deeper than :data:`MAX_XML_DEPTH`, or a point whose ``lat``/``lon`` is
        missing or not a number (with its line).
    """
    out: dict[str, list] = {"trkpt": [], "rtept": []}
    parser = xml.parsers.expat.ParserCreate()
    state = {"depth": 0, "point": None, "in_time": False, "time": None}

    def local(name: str) -> str:
        return name.rsplit(":", 1)[-1]

    def start(name, attrs):
        state["depth"] += 1
        if state["depth"] > MAX_XML_DEPTH:
            raise InputError(f"{path}: line {parser.CurrentLineNumber}: XML nested deeper than {MAX_XML_DEPTH} "
                             "elements (not a GPX track)")
        tag = local(name)
        if tag in out and state["point"] is None:
            line = parser.CurrentLineNumber
            values = []
            for attr in ("lat", "lon"):
                raw = attrs.get(attr)
                if raw is None:
                    raise InputError(f"{path}: line {line} (<{tag}> {len(out[tag]) + 1}), attribute '{attr}': missing")
                try:
                    values.append(float(raw))
                except ValueError:
                    raise InputError(
                        f"{path}: line {line} (<{tag}> {len(out[tag]) + 1}), attribute '{attr}': not a number {raw!r}"
                    ) from None
            state["point"] = (tag, line, values[0], values[1], state["depth"])
            state["time"] = None
        elif tag == "time" and state["point"] is not None and state["depth"] == state["point"][4] + 1:
            state["in_time"] = True
            state["time"] = ""

    def end(name):
        point = state["point"]
        if point is not None and state["depth"] == point[4] and local(name) == point[0]:
            out[point[0]].append((point[1], point[2], point[3], state["time"]))
            state["point"] = None
        if state["in_time"] and local(name) == "time":
            state["in_time"] = False
        state["depth"] -= 1

    def chars(data):
        if state["in_time"]:
            state["time"] += data

    parser.StartElementHandler, parser.EndElementHandler, parser.CharacterDataHandler = start, end, chars
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        reason = xml.parsers.expat.ErrorString(exc.code)
        raise InputError(f"{path}: not a readable GPX file (line {exc.lineno}: {reason})") from None
    return out


def _iso_stamps(path: Path, raw: list[str], where: tuple[str, ...], label: str, default_utc: bool) -> np.ndarray:
    """ISO 8601 time stamps -> POSIX seconds, vectorised; all with a zone or all without (zone-less ones
    are UTC when ``default_utc``), else an error naming the first record that breaks the rule."""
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


_POINT_RE = re.compile(r"^\s*POINT\s*\(\s*(\S+)\s+(\S+)\s*\)\s*$", re.IGNORECASE)


def read_barefoot_json(path: str | Path) -> LogRecords:
    """Read a barefoot test-trace JSON file.

    Parameters
    ----------
    path : str or Path
        A JSON list of records ``{"point": "POINT(lon lat)", "time": "...", ...}`` (WKT order: longitude
        first, degrees; date-time strings, UTC when they carry no zone).

    Returns
    -------
    LogRecords
        Positions in degrees, time in s since the first record; ``where`` is ``"record N"``.

    Raises
    ------
    InputError
        If the file is not a JSON list of such records; the message names the record and the key.
    """
    path = Path(path)
    text = _read_text(path)
    if not text.strip():
        raise InputError(f"{path}: file is empty (expected a JSON list of {{point, time}} records)")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply to read (a barefoot log is a flat list of records)") from None
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a JSON list of records, found {type(data).__name__}")
    where = tuple(f"record {i + 1}" for i in range(len(data)))
    lat, lon, times = np.empty(len(data)), np.empty(len(data)), []
    for i, rec in enumerate(data):
        if not isinstance(rec, dict):
            raise InputError(f"{path}: {where[i]}: expected an object with keys 'point' and 'time'")
        for key in ("point", "time"):
            if key not in rec:
                raise InputError(f"{path}: {where[i]}, key '{key}': missing")
        m = _POINT_RE.match(str(rec["point"]))
        try:
            lon[i], lat[i] = float(m.group(1)), float(m.group(2))  # WKT order: lon lat
        except (AttributeError, ValueError):
            raise InputError(
                f"{path}: {where[i]}, key 'point': expected 'POINT(lon lat)', got {_short(rec['point'])}"
            ) from None
        times.append(rec["time"])
    stamps, notes = _json_times(path, times, where)
    return _finish(
        path,
        stamps,
        where,
        "key 'time'",
        lat=lat,
        lon=lon,
        lat_label="key 'point'",
        lon_label="key 'point'",
        start_time=str(times[0]) if times else "",
        notes=notes,
    )


def _json_times(path: Path, times: list, where: tuple[str, ...]) -> tuple[np.ndarray, dict]:
    """The ``time`` of every record: all ISO 8601 strings (:func:`_iso_stamps`, UTC when zone-less) or all
    numbers (:func:`numeric_time_s`, the unit read from their size), never a mix."""
    label = "key 'time'"
    if not times:
        return np.empty(0), {}
    numeric = np.array([isinstance(t, (int, float)) and not isinstance(t, bool) for t in times])
    if numeric.all():
        values = np.array(times, dtype=float)
        if not np.isfinite(values).all():
            i = int(np.argmax(~np.isfinite(values)))
            raise InputError(f"{path}: {where[i]}, {label}: not a finite number {times[i]!r}")
        stamps, unit = numeric_time_s(path, values, where, "time")
        return stamps, {"time_unit": unit}
    strings = np.array([isinstance(t, str) for t in times])
    same = numeric if numeric[0] else strings
    if not same.all():
        i = int(np.argmax(~same))
        like = f" like the first record's {times[0]!r}" if i else ""
        raise InputError(f"{path}: {where[i]}, {label}: expected an ISO 8601 string or a number{like}, "
                         f"got {_short(times[i])}")
    stamps = _iso_stamps(path, [t.strip() for t in times], where, label, default_utc=True)
    return stamps, {"time_unit": "ISO 8601 date-time"}


def read_csv_log(path: str | Path, *, date_glitches: str = "drop", speed_column: str | None = None) -> LogRecords:
    """Read a CSV log with a time column and lat/lon and/or a speed column.

    Column names are matched case-insensitively against :data:`TIME_COLUMNS`, :data:`LAT_COLUMNS`,
    :data:`LON_COLUMNS` and :data:`SPEED_COLUMNS` (in priority order). Time is a numeric column (s), a
    date-time column (ISO 8601 or similar), or separate ``Date`` (:data:`DATE_FORMAT`, M/D/Y) and ``Time``
    (H:M:S) columns. Blank lines are skipped.

    Parameters
    ----------
    path : str or Path
        The CSV log.
    date_glitches : {"drop", "error"}
        With separate ``Date``/``Time`` columns, rows whose ``Date`` does not parse are logger glitches
        (the Rabat logs): ``"drop"`` drops them (counted in ``notes``), ``"error"`` rejects the file.
    speed_column : str, optional
        Name of the speed column to use, taken as km/h, instead of the defaults of :data:`SPEED_COLUMNS`
        (whose m/s columns are converted to km/h).

    Returns
    -------
    LogRecords
        Time in s since the first record; positions in degrees and/or speed in km/h.

    Raises
    ------
    InputError
        If a required column is missing or a value does not parse; the message names the line and column.
    """
    if date_glitches not in ("drop", "error"):
        raise InputError(f"date_glitches must be 'drop' or 'error', got {date_glitches!r}")
    path = Path(path)
    frame = read_csv_strings(path, "a header with time and lat/lon or speed columns")
    lines = np.arange(len(frame)) + 2  # line 1 is the header; blank lines are kept as rows, then dropped
    blank = (frame.apply(lambda col: col.str.strip()) == "").all(axis=1).to_numpy() if len(frame.columns) else []
    if len(frame):
        frame, lines = frame.loc[~blank].reset_index(drop=True), lines[~blank]
    by_lower = {c.lower(): c for c in frame.columns}
    found = ", ".join(frame.columns) or "none"

    def pick(names) -> str | None:
        return next((by_lower[n] for n in names if n in by_lower), None)

    lat_col, lon_col = pick(LAT_COLUMNS), pick(LON_COLUMNS)
    if (lat_col is None) != (lon_col is None):
        missing = "longitude (lon/lng/longitude)" if lon_col is None else "latitude (lat/latitude)"
        raise InputError(f"{path}: line 1: missing column {missing} (found {found})")
    if speed_column is not None:
        spd_col = by_lower.get(speed_column.strip().lower())
        if spd_col is None:
            raise InputError(f"{path}: line 1: missing speed column {speed_column!r} (found {found})")
        spd_factor = 1.0
    else:
        spd_col = pick(SPEED_COLUMNS)
        spd_factor = SPEED_COLUMNS[spd_col.lower()] if spd_col else 1.0
    date_col = by_lower.get("date")
    time_col = pick(TIME_COLUMNS)
    if time_col is None:
        raise InputError(
            f"{path}: line 1: missing time column (one of {', '.join(TIME_COLUMNS)}, or Date + Time) (found {found})"
        )
    if lat_col is None and spd_col is None:
        raise InputError(
            f"{path}: line 1: missing position columns (lat/latitude + lon/lng/longitude) "
            f"or a speed column ({', '.join(SPEED_COLUMNS)}) (found {found})"
        )
    if frame.empty:
        raise InputError(f"{path}: no data rows after the header")

    notes: dict = {}
    if date_col is not None and time_col.lower() == "time":
        raw_date = frame[date_col].str.strip()
        day = pd.to_datetime(raw_date, format=DATE_FORMAT, errors="coerce")
        bad = day.isna().to_numpy()
        if bad.any():
            i = int(np.argmax(bad))
            if date_glitches == "error" or bad.all():
                raise InputError(
                    f"{path}: line {lines[i]}, column '{date_col}': unparseable date {raw_date.iloc[i]!r} "
                    f"(expected M/D/Y)"
                )
            notes["dropped_date_glitch_rows"] = int(bad.sum())
            notes["first_date_glitch_line"] = int(lines[i])
            frame, lines, day = frame.loc[~bad].reset_index(drop=True), lines[~bad], day[~bad].reset_index(drop=True)
        where = tuple(f"line {n}" for n in lines)
        raw_time = frame[time_col].str.strip()
        tod = pd.to_timedelta(raw_time.where(raw_time != "", "x"), errors="coerce")
        if tod.isna().any():
            i = int(np.argmax(tod.isna().to_numpy()))
            raise InputError(f"{path}: {where[i]}, column '{time_col}': unparseable time {raw_time.iloc[i]!r} (H:M:S)")
        stamps = ((day + tod) - pd.Timestamp(0)).dt.total_seconds().to_numpy()
        start_time = f"{frame[date_col].iloc[0]} {raw_time.iloc[0]}"
    else:
        where = tuple(f"line {n}" for n in lines)
        raw_time = frame[time_col].str.strip()
        numeric = pd.to_numeric(raw_time, errors="coerce")
        if numeric.notna().all():
            stamps = numeric.to_numpy(dtype=float)
            if not np.isfinite(stamps).all():
                i = int(np.argmax(~np.isfinite(stamps)))
                raise InputError(f"{path}: {where[i]}, column '{time_col}': not a finite number {raw_time.iloc[i]!r}")
            stamps, notes["time_unit"] = numeric_time_s(path, stamps, where, time_col)
        else:
            if numeric.notna().any() and numeric.isna().any() and time_col.lower() in NUMERIC_TIME_COLUMNS:
                i = int(np.argmax(numeric.isna().to_numpy()))
                what = "empty value" if raw_time.iloc[i] == "" else f"not a number: {raw_time.iloc[i]!r}"
                raise InputError(f"{path}: {where[i]}, column '{time_col}': {what}")
            stamps = _iso_stamps(path, raw_time.tolist(), where, f"column '{time_col}'", default_utc=True)
            notes["time_unit"] = "ISO 8601 date-time"
        start_time = raw_time.iloc[0]

    lat = lon = speed = None
    if lat_col is not None:
        lat = _numeric(path, frame, lat_col, where)
        lon = _numeric(path, frame, lon_col, where)
    if spd_col is not None:
        speed = _numeric(path, frame, spd_col, where) * spd_factor
    return _finish(
        path,
        stamps,
        where,
        f"column '{time_col}'",
        lat=lat,
        lon=lon,
        lat_label=f"column '{lat_col}'",
        lon_label=f"column '{lon_col}'",
        speed_kmh=speed,
        speed_label=f"column '{spd_col}'",
        speed_column=spd_col or "",
        start_time=start_time,
        notes=notes,
    )


# --------------------------------------------------------------------------- reader helpers
def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file ({_one_line(exc)})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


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


def _short(value: object, limit: int = 60) -> str:
    """``repr`` of a value cut to ``limit`` characters (deeply nested or long values stay one short line)."""
    try:
        text = repr(value)
    except RecursionError:
        text = f"a deeply nested {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _range_name(k: int) -> str:
    return "seconds since a start" if k == -1 else EPOCH_RANGES[k][3] if k < len(EPOCH_RANGES) else "too large"


def _numeric(path: Path, frame: pd.DataFrame, column: str, where: tuple[str, ...]) -> np.ndarray:
    raw = frame[column].str.strip()
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        what = "empty value" if raw.iloc[i] == "" else f"not a finite number: {raw.iloc[i]!r}"
        raise InputError(f"{path}: {where[i]}, column '{column}': {what}")
    return values


def _finish(
    path: Path,
    stamps: np.ndarray,
    where: tuple[str, ...],
    time_label: str,
    *,
    lat=None,
    lon=None,
    lat_label: str = "",
    lon_label: str = "",
    speed_kmh=None,
    speed_label: str = "",
    speed_column: str = "",
    start_time: str = "",
    notes: dict | None = None,
) -> LogRecords:
    """Common checks: value ranges, time order (exact duplicate records dropped), at least two records."""
    notes = dict(notes or {})
    n = stamps.size
    if n == 0:
        raise InputError(f"{path}: no records (fixes) found")
    if lat is not None:
        for arr, label, lim, what in ((lat, lat_label, 90.0, "latitude"), (lon, lon_label, 180.0, "longitude")):
            bad = ~np.isfinite(arr) | (np.abs(arr) > lim)
            if bad.any():
                i = int(np.argmax(bad))
                raise InputError(f"{path}: {where[i]}, {label}: {what} {arr[i]:g} outside ±{lim:g}°")
    if speed_kmh is not None:
        for bad, what in ((speed_kmh < 0, "negative speed"), (speed_kmh > MAX_SPEED_KMH, "implausible speed")):
            if bad.any():
                i = int(np.argmax(bad))
                limit = f" (> {MAX_SPEED_KMH:g} km/h)" if what.startswith("impl") else ""
                raise InputError(f"{path}: {where[i]}, {speed_label}: {what} {speed_kmh[i]:g} km/h{limit}")
    step = np.diff(stamps)
    if (step < 0).any():
        i = int(np.argmax(step < 0)) + 1
        raise InputError(
            f"{path}: {where[i]}, {time_label}: time goes backwards ({step[i - 1]:+g} s after {where[i - 1]})"
        )
    dup = np.concatenate([[False], step == 0])
    if dup.any():
        same = np.ones(n, dtype=bool)
        for arr in (lat, lon, speed_kmh):
            if arr is not None:
                same[1:] &= arr[1:] == arr[:-1]
        conflict = dup & ~same
        if conflict.any():
            i = int(np.argmax(conflict))
            raise InputError(
                f"{path}: {where[i]}, {time_label}: duplicate time stamp with a different "
                f"{'position' if lat is not None else 'speed'} than {where[i - 1]} (cannot be repaired)"
            )
        keep = ~dup
        notes["dropped_duplicate_records"] = int(dup.sum())
        stamps, where = stamps[keep], tuple(w for w, k in zip(where, keep, strict=True) if k)
        lat = lat[keep] if lat is not None else None
        lon = lon[keep] if lon is not None else None
        speed_kmh = speed_kmh[keep] if speed_kmh is not None else None
    if stamps.size < 2:
        raise InputError(f"{path}: needs at least two records (fixes) with distinct times, found {stamps.size}")
    return LogRecords(
        source=str(path),
        time_s=stamps - stamps[0],
        where=where,
        lat_deg=lat,
        lon_deg=lon,
        speed_kmh=speed_kmh,
        speed_column=speed_column,
        start_time=start_time,
        notes=notes,
    )


