"""argparse front end: a thin layer over the library, ``main(argv=None) -> int``.

Exit codes: 0 done; 2 a user error (a `modalsuper.errors.ModalsuperError`, a
file that is missing, a folder where a file should be, a file that is not
text where text is expected): one line ``modalsuper <command>: <what is
wrong>`` on stderr, the traceback with ``--debug``; 1 anything else (a bug:
its traceback is shown).
"""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..errors import ModalsuperError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modalsuper",
        description="Closed-form modal-superposition elastodynamics of free elastic bodies.",
    )
    parser.add_argument("--version", action="version", version=f"modalsuper {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of a user error instead of one line")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    from . import animate, demo
    from . import modes
    from . import run
    from . import sweep

    modes.add_parser(sub)
    run.add_parser(sub)
    sweep.add_parser(sub)
    demo.add_parser(sub)
    animate.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line with `argv` (default: ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except USER_ERRORS as exc:
        if args.debug:
            raise
        print(f"modalsuper {args.command}: {_one_line(exc)}", file=sys.stderr)
        return 2


def entry() -> None:
    """The ``modalsuper`` console script: `main`, then exit with its code, quickly.

    After a normal return the exit handlers run (`atexit`: logging, temporary
    folders, multiprocessing's children) and the standard streams are flushed,
    then the process ends with ``os._exit``, skipping the interpreter's own
    finalisation: tearing down every module and object one by one took
    0.3-0.4 s after ``modalsuper demo --quick`` (7 s), 0.1 s after a bare
    import. An exception (a bug's traceback, ``SystemExit`` from ``--help``)
    leaves the normal way, as does a Python without ``atexit._run_exitfuncs``.
    Threads are not joined (``os._exit`` ends them): the commands start none
    that outlive them (the sweep closes its Dask client first); a command that
    does must join its threads before it returns.
    """
    import atexit
    import os

    code = main()
    run_exit_handlers = getattr(atexit, "_run_exitfuncs", None)
    if run_exit_handlers is None:   # pragma: no cover - not CPython
        sys.exit(code)
    run_exit_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):   # closed or replaced streams
            pass
    os._exit(code)


#: What counts as the user's error at the command line (exit 2, one line).
USER_ERRORS = (ModalsuperError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
               PermissionError, UnicodeDecodeError)


def _one_line(exc) -> str:
    if isinstance(exc, UnicodeDecodeError):
        return f"not a text file ({exc.reason} at byte {exc.start})"
    if isinstance(exc, OSError) and not isinstance(exc, ModalsuperError) and exc.filename:
        return f"{exc.strerror or type(exc).__name__}: {exc.filename}"
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    entry()
