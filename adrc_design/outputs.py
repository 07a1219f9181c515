"""Output folders written whole or not at all.

Every command that writes files (``report``, ``simulate --out``, ``tune --out``, ``export``)
checks its folder before any work (:func:`check_output_dir`: an existing file, a path under a
file, an unwritable or virtual file system such as ``/proc`` are refused with the option's name)
and writes through :func:`atomic_dir`: the files go into a temporary sibling folder that replaces
the target only when everything is written. An interrupted run (Ctrl-C, an error) leaves the old
folder as it was, with no truncated file and no stale figure from an earlier run beside new ones.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import InvalidParameterError

__all__ = ["check_output_dir", "atomic_dir", "atomic_write_bytes"]


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_output_dir(path, option: str = "--out") -> Path:
    """Check that ``path`` can become an output folder, before any work is done.

    Parameters
    ----------
    path : str or path-like
        The folder (it may not exist yet; its missing parents are created later).
    option : str
        The option or key the user wrote, named in the message.

    Returns
    -------
    pathlib.Path
        The absolute path.

    Raises
    ------
    InvalidParameterError
        ``path`` is empty, an existing file, below an existing file, or not writable.
    TypeError
        ``path`` is not a string or path.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{option} must be a folder path, got {type(path).__name__}")
    if str(path) == "":
        raise InvalidParameterError(f"{option} must be a folder path, got an empty string")
    p = Path(path).expanduser().absolute()
    if p.exists() and not p.is_dir():
        raise InvalidParameterError(f"{option} {str(path)!r} exists and is not a folder")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise InvalidParameterError(f"{option} {str(path)!r} lies below {str(base)!r}, which is a file")
    try:
        probe = tempfile.mkdtemp(prefix=".adrc-probe-", dir=base)
    except OSError as exc:
        raise InvalidParameterError(
            f"{option} {str(path)!r}: cannot create files in {str(base)!r} "
            f"({exc.strerror or exc})") from None
    os.rmdir(probe)
    return p


@contextlib.contextmanager
def atomic_dir(path, option: str = "--out") -> Iterator[Path]:
    """Write a folder whole: yield a temporary folder, then put it in place of ``path``.

    Parameters
    ----------
    path : str or path-like
        The target folder; an existing one is replaced (its old content removed) only after the
        body finished without an exception.
    option : str
        Named in messages (see :func:`check_output_dir`).

    Yields
    ------
    pathlib.Path
        The temporary folder to write into (a sibling of ``path``).

    Raises
    ------
    InvalidParameterError
        As :func:`check_output_dir`.
    """
    target = check_output_dir(path, option)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rmdir(old)
        os.replace(target, old)
    try:
        os.replace(tmp, target)
    except BaseException:
        if old is not None:
            os.replace(old, target)
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write one file atomically (temporary file in the same folder, then rename).

    Parameters
    ----------
    path : str or path-like
        The file.
    data : bytes
        Its content.

    Returns
    -------
    pathlib.Path
        The path written.
    """
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return p
