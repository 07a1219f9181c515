"""Reading the user's input files: regular files of bounded size, refused before any parsing.

Every file the toolkit reads (a TOML case, a CSV of measured data) goes through
:func:`read_input_file`. It opens only a regular file: a FIFO would block until a writer comes,
a device such as ``/dev/zero`` never ends and a directory holds no data, so each is refused at
once, naming what it is. It reads at most the file's limit (:data:`MAX_CONFIG_BYTES` for a
case file, :data:`MAX_DATA_BYTES` for measured data) and refuses a larger file from its size,
before reading it. The file is opened without blocking and checked again once open, so a path
swapped for a FIFO between the check and the read cannot hang the reader either.

A refusal is an :class:`InputFileError` (a ``ValueError``) whose message starts with the file's
name as the caller gave it; the command line puts the option that named the file in front.
"""

from __future__ import annotations

import os
import stat

from .errors import InvalidParameterError

__all__ = ["InputFileError", "read_input_file", "file_kind", "MAX_CONFIG_BYTES",
           "MAX_DATA_BYTES"]

#: the largest case (TOML) file read, bytes: a case is a few kilobytes of tables
MAX_CONFIG_BYTES = 1 * 2**20
#: the largest measured-data (CSV) file read, bytes: room for a million rows of a few columns
MAX_DATA_BYTES = 64 * 2**20


class InputFileError(InvalidParameterError):
    """A file cannot be read as input; the message starts with the file's name.

    Parameters
    ----------
    message : str
        One line, starting with the file's name.
    path : str or os.PathLike, optional
        The file.
    reason : str, optional
        The message without the file's name (``"is a FIFO (named pipe), ..."``), for a caller
        that says it its own way.

    Attributes
    ----------
    path : str or None
        The file's name as the caller gave it.
    reason : str or None
        As given.
    """

    def __init__(self, message: str, path=None, reason: str | None = None):
        super().__init__(message)
        self.path = None if path is None else os.fspath(path)
        self.reason = reason


def file_kind(mode: int) -> str:
    """What a file of this ``st_mode`` is, in words (``"a FIFO (named pipe)"``, ...).

    Parameters
    ----------
    mode : int
        ``os.stat(...).st_mode``.

    Returns
    -------
    str
    """
    for test, what in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a directory"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


def _size(n: int) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n} bytes"


def read_input_file(path, *, max_bytes: int, what: str = "an input file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    max_bytes : int
        The largest size read (:data:`MAX_CONFIG_BYTES`, :data:`MAX_DATA_BYTES`).
    what : str, optional
        What the file is, for the size message (``"a case file"``).

    Returns
    -------
    bytes

    Raises
    ------
    InputFileError
        No such file, unreadable, not a regular file (a FIFO, a device, a directory, a socket)
        or larger than ``max_bytes``; the message starts with the file's name.
    """
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except OSError as exc:
        raise _unreadable(name, exc) from None
    _check_stat(name, st, max_bytes, what)
    # non-blocking: a FIFO put in the file's place since the check opens at once (and is refused)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(name, flags)
    except OSError as exc:
        raise _unreadable(name, exc) from None
    try:
        _check_stat(name, os.fstat(fd), max_bytes, what)
        chunks, total = [], 0
        while total <= max_bytes:
            chunk = os.read(fd, min(max_bytes + 1 - total, 2**20) or 1)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise _unreadable(name, exc) from None
    finally:
        os.close(fd)
    if total > max_bytes:  # it grew while read
        raise _refused(name, f"is larger than the {_size(max_bytes)} {what} may have")
    return b"".join(chunks)


def _refused(name: str, reason: str) -> InputFileError:
    return InputFileError(f"{name} {reason}", name, reason)


def _unreadable(name: str, exc: OSError) -> InputFileError:
    reason = f"cannot read the file ({exc.strerror})"
    return InputFileError(f"{name}: {reason}", name, reason)


def _check_stat(name: str, st, max_bytes: int, what: str) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise _refused(name, f"is {file_kind(st.st_mode)}, not a regular file (only a regular "
                             "file is read)")
    if st.st_size > max_bytes:
        raise _refused(name, f"is {_size(st.st_size)}, more than the {_size(max_bytes)} {what} "
                             "may have")
