"""Output folders: the toolkit writes only its own files, and each folder whole or not at all.

Every command that writes a folder (``simulate``, ``report``, ``tune``, ``export``,
``population``) checks it before any work (:func:`check_output_dir`) and writes through
:func:`atomic_dir`. The rules:

* Each folder a command writes holds a marker, :data:`MARKER`: a small JSON file naming the
  command, the toolkit's version and every file and folder the command wrote there.
* A missing or empty folder is created whole: the files go into a temporary sibling folder that
  takes the folder's place in one rename once everything is written.
* A folder that holds exactly a previous run of the same command (its marker lists every entry
  in it) is replaced the same way, in one atomic exchange.
* A folder that holds anything else (no marker, the marker of another command, an entry the
  marker does not list) is refused before any work, naming the folder and one such entry.
* With ``--force`` (``force=True``) the command writes into such a folder: each of its files is
  staged inside the folder and renamed into place (a file of the same name is replaced), the
  files of a previous run of the same command that this run does not write again (figures no
  longer produced) are removed, and nothing else is touched or deleted; the marker then lists
  what this run wrote. The folder where the shell stands (``--out .``) and a mount point are
  always written this way, never renamed.
* A symbolic link is followed: its target is written, the link stays.
* Folders and files are created with the modes the umask gives (``0o777`` and ``0o666`` less
  the umask), like any other program's.
* Writability is probed before any work where the rename will happen (the parent folder), so an
  unwritable or immutable parent is refused at once, not after the work.
* Concurrent writers of one folder take an advisory lock (``flock``) on its parent while they
  swap, and each uses its own temporary name: the folder ends as one writer's whole result, with
  no temporary folder left.

An interrupted run (Ctrl-C, an error) removes its temporary folder and leaves the old folder as
it was. (A run written into a folder file by file can be cut only during its last renames, which
take milliseconds; the files renamed by then are whole, the marker is written last.)
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import json
import os
import secrets
import shutil
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from .errors import InvalidParameterError

__all__ = ["MARKER", "FORCE_HELP", "OutputState", "output_state", "check_output_dir",
           "atomic_dir", "atomic_write_bytes"]

#: name of the marker file in every folder a command wrote
MARKER = ".adrc-design.json"

#: help text of every verb's ``--force`` option
FORCE_HELP = ("write into --out even when it holds files this command did not write: only the "
              "command's own files are written (a file of the same name is replaced) and those "
              "of its previous run there removed; nothing else in the folder is touched")

_FORMAT = "adrc-design output folder"
_STAGE = ".adrc-design-tmp-"  # staging folder inside the target (in-place writes)
_PROBE = ".adrc-design-probe-"  # made and removed at once by a writability check
_MAX_MARKER_BYTES = 1 << 20


@dataclass(frozen=True)
class OutputState:
    """What an output folder holds, seen from one command.

    Attributes
    ----------
    path : pathlib.Path
        The folder, absolute, symbolic links resolved.
    kind : str
        ``"missing"``, ``"empty"``, ``"own"`` (exactly a previous run of the command) or
        ``"other"`` (anything else).
    entry : str or None
        For ``"other"``: the first entry (relative path, folders end in ``/``) that makes it so.
    verb : str or None
        The command named by a valid marker in the folder.
    own_files : tuple of str
        Files (relative paths) that the folder's marker attributes to the command, when the
        marker is the command's; removing them never touches anything else.
    """

    path: Path
    kind: str
    entry: str | None = None
    verb: str | None = None
    own_files: tuple = ()


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("adrc-design")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown"


def _force_word(option: str) -> str:
    return "--force" if option.startswith("-") else "force=True"


def _resolve(path, option: str, check: bool = True) -> Path:
    """The absolute folder ``path`` names, symbolic links followed; refuse what cannot be one
    (``check``) or only what is no path at all."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{option} must be a folder path, got {type(path).__name__}")
    try:
        raw = os.fspath(path)
    except TypeError:
        raise TypeError(f"{option} must be a folder path, got {type(path).__name__}") from None
    if isinstance(raw, bytes):
        raise TypeError(f"{option} must be a folder path (str), got bytes")
    if raw == "":
        raise InvalidParameterError(f"{option} must be a folder path, got an empty string")
    if "\x00" in raw:
        raise InvalidParameterError(f"{option} {raw!r} contains a NUL character")
    try:
        p = Path(raw).expanduser().absolute()
    except RuntimeError as exc:  # ~user of no such user
        raise InvalidParameterError(f"{option} {raw!r}: {exc}") from None
    try:
        os.stat(p)
    except FileNotFoundError:
        pass  # missing (or a dangling link, whose target will be created)
    except NotADirectoryError:
        pass  # below a file: reported with the nearest existing entry below
    except OSError as exc:
        raise InvalidParameterError(f"{option} {raw!r}: {exc.strerror or exc}") from None
    p = Path(os.path.realpath(p))
    if not check:
        return p
    if p.exists() and not p.is_dir():
        raise InvalidParameterError(f"{option} {raw!r} exists and is not a folder")
    base = p
    while not base.exists() and base.parent != base:
        base = base.parent
    if not base.is_dir():
        raise InvalidParameterError(f"{option} {raw!r} lies below {str(base)!r}, which is a file")
    return p


def _safe_rel(name) -> bool:
    """A relative path inside the folder (no absolute path, no ``..``), as a marker lists."""
    if not isinstance(name, str) or not name or name.startswith("/") or "\x00" in name:
        return False
    return all(part not in ("", ".", "..") for part in name.split("/"))


def _read_marker(folder: Path):
    """The folder's marker as a dict, None when there is none, False when it is not valid."""
    m = folder / MARKER
    try:
        st = os.lstat(m)
    except FileNotFoundError:
        return None
    except OSError:
        return False
    import stat

    if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_MARKER_BYTES:
        return False
    try:
        doc = json.loads(m.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not (isinstance(doc, dict) and doc.get("format") == _FORMAT
            and isinstance(doc.get("verb"), str)):
        return False
    for key in ("files", "folders", "later"):
        v = doc.get(key, [])
        if not isinstance(v, list) or not all(_safe_rel(x) for x in v):
            return False
    return doc


def _scan(folder: Path, marker, ignore: str | None):
    """(first entry the marker does not account for, own regular files), without following links.

    Only folders the marker accounts for are entered, so a foreign tree is never walked.
    """
    files = set(marker.get("files", [])) if marker else set()
    later = list(marker.get("later", [])) if marker else []
    dirs = set(marker.get("folders", [])) if marker else set()
    dir_patterns = set()  # folders the command creates later (a population's shards)
    for f in [*files, *later]:
        parts = f.split("/")[:-1]
        for i in range(1, len(parts) + 1):
            d = "/".join(parts[:i])
            (dir_patterns if any(c in "*?[" for c in d) else dirs).add(d)
    first = None
    own = []

    def walk(rel_dir: str) -> None:
        nonlocal first
        with os.scandir(folder / rel_dir if rel_dir else folder) as it:
            entries = sorted(it, key=lambda e: e.name)
        for e in entries:
            rel = rel_dir + e.name
            if not rel_dir and (e.name == ignore or (e.name == MARKER and marker)
                                or e.name.startswith(_PROBE)):
                continue  # another writer's check lasts a moment
            if e.is_dir(follow_symlinks=False):
                if rel in dirs or any(fnmatch.fnmatchcase(rel, p) for p in dir_patterns):
                    walk(rel + "/")
                    continue
                rel += "/"
            elif e.is_file(follow_symlinks=False) and (
                    rel in files or any(fnmatch.fnmatchcase(rel, p) for p in later)):
                own.append(rel)
                continue
            if first is None:
                first = rel

    walk("")
    return first, own


def output_state(path, verb: str, option: str = "--out", *, _ignore: str | None = None) -> OutputState:
    """What the folder ``path`` holds, for the command ``verb`` (nothing is written).

    Parameters
    ----------
    path : str or path-like
        The folder.
    verb : str
        The command that would write it (``"simulate"``, ``"report"``, ...).
    option : str
        The option or key the user wrote, named in messages.

    Returns
    -------
    OutputState

    Raises
    ------
    InvalidParameterError
        ``path`` is empty, an existing file, below a file, or cannot be read.
    TypeError
        ``path`` is not a string or path.
    """
    p = _resolve(path, option)
    for attempt in range(3):
        if not p.exists():
            return OutputState(p, "missing")
        try:
            marker = _read_marker(p)
            if marker is False:
                first, own = _scan(p, None, _ignore)
                return OutputState(p, "other", MARKER if first is None else first)
            first, own = _scan(p, marker, _ignore)
            break
        except FileNotFoundError:
            if attempt == 2:  # another writer replaces the folder as we read it: read again
                raise InvalidParameterError(f"{option} {str(path)!r}: the folder keeps "
                                            "changing while it is read") from None
        except OSError as exc:
            raise InvalidParameterError(f"{option} {str(path)!r}: cannot read the folder "
                                        f"({exc.strerror or exc})") from None
    found = None if marker is None else marker["verb"]
    if marker is not None and found != verb:
        return OutputState(p, "other", MARKER, found)
    if first is not None:
        return OutputState(p, "other", first, found, tuple(own))
    return OutputState(p, "empty" if marker is None else "own", None, found, tuple(own))


def _refusal(path, option: str, verb: str, st: OutputState) -> InvalidParameterError:
    where = f"{option} {str(path)!r}"
    if st.entry == MARKER and st.verb is not None and st.verb != verb:
        what = f"holds the output of 'adrc-design {st.verb}' ({MARKER}), not of {verb}"
    else:
        what = f"holds {st.entry!r}, which 'adrc-design {verb}' did not write"
    return InvalidParameterError(f"{where} {what}: choose another folder, or {_force_word(option)} "
                                 "writes into it (keeping its other files)")


def _probe(folder: Path, path, option: str) -> None:
    """Create and remove a folder in ``folder``: the rename there will work."""
    try:
        probe = _mkdir_unique(folder, _PROBE)
    except OSError as exc:
        raise InvalidParameterError(
            f"{option} {str(path)!r}: cannot create files in {str(folder)!r} "
            f"({exc.strerror or exc})") from None
    with contextlib.suppress(OSError):  # a concurrent writer may have moved the folder
        os.rmdir(probe)


def _in_use(p: Path) -> bool:
    """The folder is a mount point or holds the current directory: write into it, never rename."""
    if os.path.ismount(p):
        return True
    try:
        cwd = Path(os.path.realpath(os.getcwd()))
    except OSError:
        return False
    return cwd == p or p in cwd.parents


def _plan(path, option: str, verb: str, force: bool):
    """The folder's state and how to write it (``"swap"`` or ``"in place"``), checked."""
    if not isinstance(verb, str) or not verb:
        raise TypeError("verb must be the name of the command writing the folder")
    parent = _resolve(path, option, check=False).parent
    # read under the writers' lock: never a folder half-way through another writer's swap
    with _locked(parent) if parent.is_dir() else contextlib.nullcontext():
        st = output_state(path, verb, option)
        p = st.path
        if st.kind in ("missing", "empty", "own"):
            mode = "in place" if st.kind != "missing" and _in_use(p) else "swap"
        elif force:
            mode = "in place"
        else:
            raise _refusal(path, option, verb, st)
        if mode == "swap":
            base = p.parent
            while not base.exists() and base.parent != base:
                base = base.parent
            _probe(base, path, option)  # where the rename happens
            if st.kind != "missing" and not os.access(p, os.W_OK | os.X_OK):
                # the old run is removed from there
                raise InvalidParameterError(f"{option} {str(path)!r}: cannot remove the "
                                            f"previous run from {str(p)!r} (not writable)")
        else:
            _probe(p, path, option)  # staged inside the folder
    return st, mode


def check_output_dir(path, option: str = "--out", *, verb: str, force: bool = False) -> Path:
    """Check, before any work, that the command ``verb`` may write the folder ``path``.

    See the module's rules. Nothing is created.

    Parameters
    ----------
    path : str or path-like
        The folder (it may not exist yet; its missing parents are created when writing).
    option : str
        The option or key the user wrote, named in the message.
    verb : str
        The command that writes it; its marker marks the folder as its own.
    force : bool
        Write into a folder that holds other files (see :data:`FORCE_HELP`).

    Returns
    -------
    pathlib.Path
        The absolute folder, symbolic links resolved.

    Raises
    ------
    InvalidParameterError
        ``path`` is empty, an existing file, below a file, not writable where the rename
        happens, or holds files ``verb`` did not write (without ``force``).
    TypeError
        ``path`` is not a string or path.
    """
    return _plan(path, option, verb, bool(force))[0].path


def _mkdir_unique(parent: Path, prefix: str) -> Path:
    """A new folder ``parent/prefix<random>``, with the mode the umask gives (not 0700)."""
    for _ in range(100):
        p = parent / f"{prefix}{secrets.token_hex(6)}"
        try:
            os.mkdir(p, 0o777)
            return p
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(parent))


def _make_parents(folder: Path) -> list:
    """Create the missing folders up to ``folder``; the ones created, deepest first."""
    missing = []
    p = folder
    while not p.exists() and p.parent != p:
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        with contextlib.suppress(FileExistsError):
            os.mkdir(d, 0o777)
    return missing


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """An exclusive ``flock`` on ``folder`` (no lock file); a no-op where there is none."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        yield
        return
    try:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False if unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _listing(folder: Path) -> tuple[list, list]:
    files, dirs = [], []
    for root, dnames, fnames in os.walk(folder):
        rel = os.path.relpath(root, folder).replace(os.sep, "/")
        pre = "" if rel == "." else rel + "/"
        dirs += [pre + d for d in dnames]
        files += [pre + f for f in fnames]
    return sorted(files), sorted(dirs)


def _write_marker(folder: Path, verb: str, files: list, dirs: list, later: Sequence[str]) -> None:
    doc = {"format": _FORMAT, "verb": verb, "version": _version(),
           "files": [f for f in files if f != MARKER], "folders": dirs, "later": list(later)}
    (folder / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def _swap(tmp: Path, target: Path, path, option: str, verb: str) -> Path | None:
    """Put ``tmp`` in place of ``target`` (under the lock); the old folder to remove, if any."""
    st = output_state(target, verb, option)
    if st.kind == "other":  # something appeared while the command worked
        raise _refusal(path, option, verb, st)
    if st.kind == "missing":
        os.rename(tmp, target)
        return None
    if _exchange(tmp, target):
        return tmp  # now holds the old folder
    old = target.parent / f".{target.name}.old-{secrets.token_hex(6)}"
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old, target)
        raise
    return old


def _move_in(tmp: Path, target: Path, path, option: str, verb: str, force: bool,
             files: list, dirs: list) -> None:
    """Rename the staged files into ``target`` (under the lock); remove the previous run's stale
    files; nothing else in ``target`` is touched."""
    st = output_state(target, verb, option, _ignore=tmp.name)
    if not force and st.kind not in ("empty", "own"):
        raise _refusal(path, option, verb, st)
    new = set(files)
    stale = [f for f in st.own_files if f not in new] if st.verb == verb else []
    try:
        for d in dirs:
            dst = target / d
            if not dst.is_dir():
                os.mkdir(dst, 0o777)
        for f in files:
            if f != MARKER:
                os.replace(tmp / f, target / f)
        os.replace(tmp / MARKER, target / MARKER)  # last: it lists what is there
    except (FileExistsError, IsADirectoryError, NotADirectoryError) as exc:
        raise InvalidParameterError(
            f"{option} {str(path)!r}: {exc.filename2 or exc.filename or 'an entry'} is in the way "
            f"of a file this command writes ({exc.strerror})") from None
    except OSError as exc:
        raise InvalidParameterError(f"{option} {str(path)!r}: cannot write "
                                    f"{exc.filename2 or exc.filename or 'into it'} "
                                    f"({exc.strerror or exc})") from None
    for f in stale:
        with contextlib.suppress(OSError):
            os.unlink(target / f)
    for f in sorted({"/".join(s.split("/")[:i]) for s in stale for i in range(1, s.count("/") + 1)},
                    key=lambda d: -d.count("/")):
        if f not in dirs:
            with contextlib.suppress(OSError):
                os.rmdir(target / f)  # only when the stale files were all it held


@contextlib.contextmanager
def atomic_dir(path, option: str = "--out", *, verb: str, force: bool = False,
               later: Sequence[str] = ()) -> Iterator[Path]:
    """Write the folder ``path`` whole: yield a temporary folder, then put it in place.

    The rules are the module's: a missing, empty or own folder is replaced in one rename; a
    folder holding other files is refused, or with ``force`` written into file by file.

    Parameters
    ----------
    path : str or path-like
        The target folder.
    option : str
        Named in messages (see :func:`check_output_dir`).
    verb : str
        The command writing it, recorded in the marker.
    force : bool
        Write into a folder that holds other files, keeping them.
    later : sequence of str
        Names or glob patterns (relative paths) of files the command writes into the folder
        afterwards (a population's parts, its summary): listed in the marker as the command's.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Raises
    ------
    InvalidParameterError
        As :func:`check_output_dir`, also when something the command did not write appeared
        in the folder while it worked.
    """
    later = list(later)
    if not all(_safe_rel(x) for x in later):
        raise ValueError(f"later must hold relative paths inside the folder, got {later!r}")
    force = bool(force)
    st, mode = _plan(path, option, verb, force)
    target = st.path
    created = _make_parents(target.parent)
    tmp = _mkdir_unique(target.parent if mode == "swap" else target,
                        f".{target.name}.tmp-" if mode == "swap" else _STAGE)
    old = None
    try:
        yield tmp
        files, dirs = _listing(tmp)
        _write_marker(tmp, verb, files, dirs, later)
        with _locked(target.parent):
            if mode == "swap":
                try:
                    old = _swap(tmp, target, path, option, verb)
                except OSError as exc:
                    raise InvalidParameterError(f"{option} {str(path)!r}: cannot put the new "
                                                f"folder in place ({exc.strerror or exc})") from None
            else:
                _move_in(tmp, target, path, option, verb, force, files, dirs)
                old = tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for d in created:
            with contextlib.suppress(OSError):
                os.rmdir(d)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write one file atomically (a new file in the same folder, then rename).

    Parameters
    ----------
    path : str or path-like
        The file.
    data : bytes
        Its content.

    Returns
    -------
    pathlib.Path
        The path written (its mode is ``0o666`` less the umask).
    """
    p = Path(path)
    while True:
        tmp = p.parent / f".{p.name}.{secrets.token_hex(6)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return p
