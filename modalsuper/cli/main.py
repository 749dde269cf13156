"""argparse front end: a thin layer over the library, ``main(argv=None) -> int``."""

from __future__ import annotations

import argparse
import sys

from .. import __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modalsuper",
        description="Closed-form modal-superposition elastodynamics of free elastic bodies.",
    )
    parser.add_argument("--version", action="version", version=f"modalsuper {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    from . import demo
    from . import modes
    from . import run

    modes.add_parser(sub)
    run.add_parser(sub)
    demo.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line with `argv` (default: ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
