"""Progress messages of the commands: on a terminal, silent with --quiet and when not interactive."""

from __future__ import annotations

import sys
import time


def add_progress_options(p) -> None:
    """``--quiet`` and ``--progress`` on a subcommand parser."""
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--progress", action="store_true",
                   help="show progress messages even when stderr is not a terminal")


def progress_printer(args):
    """A ``say(message)`` callable, or a no-op when progress should not show.

    Messages go to stderr with the elapsed time, when stderr is a terminal or
    ``--progress`` was given, and never with ``--quiet``.
    """
    if args.quiet or not (args.progress or sys.stderr.isatty()):
        return lambda message: None
    t0 = time.perf_counter()

    def say(message):
        print(f"[{time.perf_counter() - t0:7.1f} s] {message}", file=sys.stderr, flush=True)

    return say
