"""Where the shipped data live (the ``dualmotor_data`` package, i.e. the repository's ``data/``)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import dualmotor_data

DATA_DIR = Path(dualmotor_data.__file__).resolve().parent
CYCLES_DIR = DATA_DIR / "cycles"
COMPONENTS_DIR = DATA_DIR / "components"
REAL_ROAD_DIR = DATA_DIR / "real_road"
PAPER_TABLES = DATA_DIR / "paper" / "paper_tables.toml"


def paper_values() -> dict:
    """The paper's published table values (``data/paper/paper_tables.toml``).

    Returns
    -------
    dict
        The parsed TOML, one table per paper table.
    """
    with PAPER_TABLES.open("rb") as fh:
        return tomllib.load(fh)
