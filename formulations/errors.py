"""The one exception type for bad input (files, configs, design values).

Command lines catch it and exit with code 2 and its message on one line (no traceback without
``--debug``). Messages name the file, the row and the column (or the parameter) and what was wrong.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a file, a row, a column or a parameter that cannot be used."""
