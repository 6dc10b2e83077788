"""GPX track (or route) points in one streaming expat pass: linear time, the line of every point at
hand for messages, bounded nesting, comments ignored, no external entities."""

from __future__ import annotations

import xml.parsers.expat
from pathlib import Path

import numpy as np

from formulations.errors import InputError
from iotools.log_records import LogRecords, finish_records, read_text
from iotools.log_times import iso_stamps

# Column names accepted in CSV logs (matched case-insensitively, surrounding blanks ignored), by priority.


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
    text = read_text(path)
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
    stamps = iso_stamps(path, [r.strip() for r in raw_times], where, "element 'time'", default_utc=True)
    return finish_records(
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
