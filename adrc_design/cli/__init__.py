"""The ``adrc-design`` command line: one verb per module, dispatched here.

Each verb module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. Verb modules keep heavy imports (casadi, matplotlib,
numba kernels) inside ``run`` so that ``adrc-design --help`` stays fast.

Errors are mapped to exit codes in one place, the dispatcher (first match wins): invalid
input (``ValueError``/``TypeError``, the toolkit's
:class:`~adrc_design.errors.InvalidParameterError` and ``ConfigError`` among them) exits 2, the
argparse convention for usage errors; a stated failure of the computation (a diverging
simulation, a numerically unreliable result, an undecided verdict, a standard output that
cannot be written) exits 1; Ctrl-C exits 130. Each is one line on stderr naming the parameter
or the cause.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence

__all__ = ["main", "build_parser", "UsageError", "EXIT_USAGE", "EXIT_FAILURE", "EXIT_INTERRUPTED"]

# verb -> module implementing it (imported lazily, in this order in --help)
_COMMANDS: dict[str, str] = {
    "gains": "adrc_design.cli.gains",
    "margins": "adrc_design.cli.margins",
    "report": "adrc_design.cli.report",
    "tune": "adrc_design.cli.tune",
    "simulate": "adrc_design.cli.simulate",
    "export": "adrc_design.cli.export",
    "wordlength": "adrc_design.cli.wordlength",
    "identify": "adrc_design.cli.identify",
    "design": "adrc_design.cli.design",
    "population": "adrc_design.cli.population",
}

#: exit status for invalid input, as argparse uses
EXIT_USAGE = 2
#: exit status of a stated failure (the run diverged, the numbers cannot be trusted)
EXIT_FAILURE = 1
#: exit status after Ctrl-C (128 + SIGINT)
EXIT_INTERRUPTED = 130


def _exit_codes():
    # imported when an error is mapped, so that --help stays light
    from sim.closed_loop import SimulationDivergedError

    from adrc_design.errors import NumericallyUnreliableError

    # first match wins: the unreliable-numerics error is also a ValueError
    return ((SimulationDivergedError, EXIT_FAILURE), (NumericallyUnreliableError, EXIT_FAILURE),
            (ValueError, EXIT_USAGE), (TypeError, EXIT_USAGE))


class UsageError(ValueError):
    """Invalid command-line input; printed as one line, exit status 2."""


class _OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) and exit 2.

    It also takes negative numbers in scientific notation (``--b0 -1.78e10``) as values:
    argparse's own test only knows ``-5`` and ``-.5``, so ``-1e7`` would read as an option.
    """

    # also -inf / -nan, so that "--wo -inf" reaches the option's own range check
    _NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|inf(inity)?|nan)$",
                                  re.IGNORECASE)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse consults this (private, stable since Python 2.7) attribute
        self._negative_number_matcher = self._NEGATIVE_NUMBER

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("adrc-design")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown (not installed)"


class _Interrupts:
    """Counts SIGINTs itself: a Ctrl-C that arrives while a library swallows KeyboardInterrupt
    (numba does while it loads its cache) still ends the run with status 130.

    A KeyboardInterrupt raised where Python cannot propagate it (a weakref callback or a
    finalizer, e.g. matplotlib's while figures are saved) would be printed as "Exception
    ignored in ..." with its traceback: the unraisable hook drops those (the interrupt is
    counted, and the run ends with the one line of :func:`main`) and passes every other
    unraisable exception on. It stays in place for the process once an interrupt was counted,
    since the interpreter's shutdown may still run such callbacks.
    """

    def __init__(self):
        self.count = 0
        self._old = None
        self._old_hook = None

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
            self._old_hook = sys.unraisablehook
            sys.unraisablehook = self._unraisable
        return self

    def _handler(self, signum, frame):
        self.count += 1
        raise KeyboardInterrupt

    def _unraisable(self, info):
        if info.exc_type is not None and issubclass(info.exc_type, KeyboardInterrupt):
            self.count = max(self.count, 1)
            return
        (self._old_hook or sys.__unraisablehook__)(info)

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            if not self.count and sys.unraisablehook == self._unraisable:
                sys.unraisablehook = self._old_hook
        return False


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with one sub-parser per verb.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = _OneLineParser(
        prog="adrc-design",
        description="Design, analyse and tune Linear ADRC (paper scenario by default).",
    )
    parser.add_argument("--version", action="version", version=f"adrc-design {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    sub.required = True
    for name, modname in _COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        # the options naming input files: a refusal of the file names the option (main)
        files = tuple((a.dest, a.option_strings[0]) for a in p._actions
                      if a.metavar == "FILE" and a.option_strings)
        # the options a library parameter of the same name comes from (``--h`` -> ``h``)
        named = {a.dest: a.option_strings[0] for a in p._actions
                 if a.option_strings and a.option_strings[0] == "--" + a.dest.replace("_", "-")}
        p.set_defaults(_run=mod.run, _file_options=files, _named_options=named)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``adrc-design`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        Exit status: 0 on success, 1 on a stated failure, 2 on invalid input, 130 when
        interrupted.
    """
    interrupts = _Interrupts()
    command = "adrc-design"
    args = None
    try:
        with interrupts, _GuardedStdout():
            # the verbs' imports run inside the handler too: a Ctrl-C there is an interrupt
            args, unknown = build_parser().parse_known_args(argv)
            command = f"adrc-design {args.command}"
            if unknown:
                # argparse reports these from the top-level parser, without the verb
                raise UsageError(f"unrecognized arguments: {' '.join(unknown)} (adrc-design "
                                 f"{args.command} --help lists its options)")
            status = int(args._run(args) or 0)
            # a stdout that cannot take the output (a full disk, /dev/full) fails here at the
            # latest, while the error can still be reported
            sys.stdout.flush()
        if interrupts.count:
            raise KeyboardInterrupt
        return status
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader closed the pipe (`adrc-design margins | head`): its choice, not an error
        _silence_stdout()
        return 0
    except _StdoutFailed as exc:
        err = exc.__cause__
        print(f"{command}: error: cannot write the output to stdout "
              f"({getattr(err, 'strerror', None) or err})", file=sys.stderr)
        _silence_stdout()
        return EXIT_FAILURE
    except Exception as exc:
        if interrupts.count:
            # a Ctrl-C a library swallowed, and the error it left behind ("Invalid bounding
            # box" from matplotlib): the user interrupted, whatever followed
            print(f"{command}: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        code = next((c for cls, c in _exit_codes() if isinstance(exc, cls)), None)
        if code is None:
            raise
        # one line, naming the parameter (the library's messages do)
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        msg = _with_option(_with_file_option(msg, args), args,
                           sys.argv[1:] if argv is None else list(argv))
        print(f"{command}: error: {msg}", file=sys.stderr)
        return code


def _with_file_option(msg: str, args) -> str:
    """A message that starts with a file given on the command line, preceded by its option
    (``--plant-frd data.csv, line 3, ...``): the readers name the file, the verb its option."""
    import os

    for dest, option in getattr(args, "_file_options", ()):
        value = getattr(args, dest, None)
        if not isinstance(value, str) or not value:
            continue
        for name in dict.fromkeys((value, os.path.normpath(value))):
            if msg.startswith(name) and msg[len(name):len(name) + 1] in (" ", ",", ":"):
                return f"{option} {msg}"
    return msg


def _with_option(msg: str, args, argv: list) -> str:
    """A library message that names a parameter the user gave as an option of the same name
    (``h must be ... got 0.0`` after ``--h 0``), preceded by that option: the user reads the
    option they typed."""
    m = re.match(r"([A-Za-z_]\w*) ", msg)
    option = getattr(args, "_named_options", {}).get(m.group(1)) if m else None
    if option and any(a == option or a.startswith(option + "=") for a in argv):
        return f"{option}: {msg}"
    return msg


class _StdoutFailed(Exception):
    """Writing to stdout failed (its OSError is the cause)."""


class _Stream:
    """stdout as the verbs see it: a failed write (a full disk, /dev/full) raises
    :class:`_StdoutFailed`, which :func:`main` reports in one line; a closed pipe stays a
    ``BrokenPipeError``."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _StdoutFailed from exc

    def flush(self):
        try:
            return self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise _StdoutFailed from exc

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _GuardedStdout:
    """Installs :class:`_Stream` over ``sys.stdout`` for the verb's run."""

    def __enter__(self):
        self._old = sys.stdout
        if sys.stdout is not None:
            sys.stdout = _Stream(sys.stdout)
        return self

    def __exit__(self, *exc):
        sys.stdout = self._old
        return False


def _silence_stdout() -> None:
    """Point stdout at devnull so that the interpreter's final flush stays quiet."""
    import os

    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # not a file descriptor (captured output)
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
