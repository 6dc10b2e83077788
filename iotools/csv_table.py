"""One CSV reader for cycles and logs: strings, stripped headers, blank lines kept as rows so that
row ``i`` is line ``i + 2`` of the file (for error messages)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from formulations.errors import InputError


def read_csv_strings(path: Path, expected: str) -> pd.DataFrame:
    """Read a CSV file as strings, with stripped column names and blank lines kept as rows.

    Row ``i`` of the frame is line ``i + 2`` of the file, whatever blank lines it has, so that callers
    can name the line in their error messages.

    Parameters
    ----------
    path : Path
        The CSV file.
    expected : str
        What the file should hold (e.g. ``"a header 'time_s,speed_kmh' and rows"``), for the message.

    Returns
    -------
    pandas.DataFrame
        Every cell as a string (empty strings for missing values), one row per line after the header.

    Raises
    ------
    InputError
        If the file is empty or not a readable CSV file.
    """
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True, skip_blank_lines=False)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: file is empty (expected {expected})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({str(exc).strip().splitlines()[0]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame


