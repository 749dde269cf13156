"""The package's user errors: one family, each also the matching built-in exception.

Every error modalsuper raises on purpose, because an input is wrong, belongs to
`ModalsuperError` (as python-control's ``ControlDimension(ValueError)``): a
caller can catch the family, and ``except ValueError`` still works. The command
line prints a `ModalsuperError` as one line and exits with 2; anything else is a
bug and shows its traceback (exit 1).

>>> try:
...     raise InputError("E must be > 0 Pa, got -1.0")
... except ValueError as exc:
...     print(type(exc).__name__, isinstance(exc, ModalsuperError), exc)
InputError True E must be > 0 Pa, got -1.0
"""

from __future__ import annotations

__all__ = ["ModalsuperError", "InputError", "InputTypeError", "InputKeyError",
           "InputFileError", "ModalsuperWarning", "CacheWarning"]


class ModalsuperError(Exception):
    """Base of every error modalsuper raises on purpose (a user error, not a bug)."""


class InputError(ModalsuperError, ValueError):
    """A value is wrong (out of range, wrong shape, inconsistent with the rest)."""


class InputTypeError(ModalsuperError, TypeError):
    """An argument has the wrong type."""


class InputKeyError(ModalsuperError, KeyError):
    """A name is unknown (a sensor, a node set, a region, a key)."""

    def __str__(self) -> str:  # KeyError quotes its message; say it plainly
        return str(self.args[0]) if self.args else ""


class InputFileError(ModalsuperError, FileNotFoundError):
    """A file the user named does not exist or cannot be read as what it should be."""


class ModalsuperWarning(UserWarning):
    """Base of the package's warnings."""


class CacheWarning(ModalsuperWarning):
    """A cache location or file could not be used (the result is computed without it)."""
