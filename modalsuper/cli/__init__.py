"""Command-line interface: ``modalsuper <command>``; see `main`."""

from .main import entry, main

__all__ = ["main", "entry"]
