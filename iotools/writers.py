"""Writing a user's output file (``import_gps --out``, ``log_stats --out``) without losing anything.

The target is checked before any work: never one of the command's inputs (``--out`` equal to the log would
overwrite it), never a folder, a device, a FIFO or any other non-regular file. The text goes to a temporary file
in the target's folder (optionally checked there), which then replaces the target in one ``os.replace``: the
file is either the old one or the whole new one. An existing file keeps its permission bits (and, where the
process may set it, its owner and group); a new one gets the usual ``0o666 & ~umask``. A symbolic link to a
regular file is written through: the link stays, its target gets the new content.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from formulations.errors import InputError


def check_output_path(out: str | Path, inputs: Iterable[str | Path] = (), *, make_parents: bool = False) -> Path:
    """Check that a file may be written at ``out``, before any work is done.

    Parameters
    ----------
    out : str or Path
        The output file.
    inputs : iterable of str or Path
        The files the command reads; ``out`` must not be any of them (compared as files, so another spelling
        of the path or a hard link counts too).
    make_parents : bool
        Missing parent folders are fine (:func:`write_text_atomic` creates them) if the nearest existing one is a
        folder; else a missing folder is an error. Nothing is created here.

    Returns
    -------
    Path
        The path to replace: ``out``, or the target of ``out`` when it is a symbolic link.

    Raises
    ------
    InputError
        If ``out`` is an input, a folder, a device, FIFO, socket or other non-regular file (or a link to one),
        or its folder is missing (without ``make_parents``) or is not a folder.
    """
    out = Path(out)
    target = Path(os.path.realpath(out)) if out.is_symlink() else out
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise InputError(f"{out}: cannot use as the output ({exc.strerror or type(exc).__name__})") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"{out}: is a folder, expected a file name for the output")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"{out}: not a regular file (a device, FIFO or socket): refusing to replace it with the "
                             "output")
        for source in inputs:
            try:
                same = os.path.samefile(target, source)
            except OSError:
                same = False
            if same:
                raise InputError(f"{out}: is the input {source}: refusing to overwrite it (choose another --out)")
    folder = target.parent
    if make_parents:
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{out}: output folder {folder} does not exist" if not folder.exists()
                         else f"{out}: {folder} is not a folder")
    return target


def write_text_atomic(
    out: str | Path,
    text: str,
    inputs: Iterable[str | Path] = (),
    *,
    check: Callable[[Path], object] | None = None,
    make_parents: bool = False,
) -> object:
    """Write a text file whole, in place of ``out``, keeping an existing file's permissions.

    Parameters
    ----------
    out : str or Path
        The output file (checked by :func:`check_output_path`).
    text : str
        The content, written as UTF-8 with ``\\n`` line ends.
    inputs : iterable of str or Path
        The files the command read; ``out`` must not be one of them.
    check : callable, optional
        Called with the temporary file once it is written (e.g. to read it back and validate it); an exception
        leaves ``out`` untouched. Its return value is returned.
    make_parents : bool
        Create missing parent folders.

    Returns
    -------
    object
        What ``check`` returned, else None.

    Raises
    ------
    InputError
        If the target is refused (:func:`check_output_path`) or cannot be written; nothing is left behind.
    """
    inputs = list(inputs)
    target = check_output_path(out, inputs, make_parents=make_parents)
    if make_parents and not target.parent.exists():
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{out}: cannot create the output folder {target.parent} ({exc.strerror})") from None
    try:
        old = os.stat(target)
    except FileNotFoundError:
        old = None
    except OSError as exc:
        raise InputError(f"{out}: cannot write ({exc.strerror})") from None
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise InputError(f"{out}: cannot write in {target.parent} ({exc.strerror})") from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, stat.S_IMODE(old.st_mode) if old is not None else 0o666 & ~_umask())
        if old is not None and (old.st_uid, old.st_gid) != (os.getuid(), os.getgid()):
            with contextlib.suppress(OSError):  # only root may give a file away; the mode is kept either way
                os.chown(tmp, old.st_uid, old.st_gid)
        result = check(tmp) if check is not None else None
        check_output_path(out, inputs)  # the target may have changed while we wrote
        os.replace(tmp, target)
    except OSError as exc:
        raise InputError(f"{out}: cannot write ({exc.strerror or type(exc).__name__})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return result


def _umask() -> int:
    """The process's file-creation mask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
