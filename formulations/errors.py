"""The one exception type for bad input (files, configs, design values).

Command lines catch it and exit with code 2 and its message on one line (no traceback without
``--debug``). Messages name the file, the row and the column (or the parameter) and what was wrong.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a file, a row, a column or a parameter that cannot be used.

    Parameters
    ----------
    message : str
        The one-line message.
    keys : tuple of str, optional
        The parameters (field names) the error is about, e.g. ``("rated_power_w", "rated_torque_nm")``: the
        configuration names their keys, values and files (:func:`iotools.config._built`).
    """

    def __init__(self, message: str = "", *, keys: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.keys = tuple(keys)
