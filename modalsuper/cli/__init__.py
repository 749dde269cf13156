"""Command-line interface: ``modalsuper <command>``; see `main`."""

from .main import main

__all__ = ["main"]
