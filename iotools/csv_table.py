"""One CSV reader for cycles and logs: strings, stripped headers, blank lines kept as rows so that
row ``i`` is line ``i + 2`` of the file (for error messages)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from formulations.errors import InputError


def read_csv_strings(path: Path, expected: str) -> pd.DataFrame:
    """A CSV file as strings with stripped column names, blank lines kept as rows (so row i is line
    i + 2 of the file, whatever blank lines it has); an :class:`InputError` if it is empty or unreadable.
    ``expected`` says what the file should hold, for the message."""
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True, skip_blank_lines=False)
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: file is empty (expected {expected})") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV file ({str(exc).strip().splitlines()[0]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame


