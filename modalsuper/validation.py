"""Validation helpers shared by the stages: checked numbers with errors that name the parameter.

>>> real_number("speed", 2)
2.0
>>> real_number("speed", -1.0, positive=True, unit="m/s")
Traceback (most recent call last):
...
modalsuper.errors.InputError: speed must be > 0 m/s, got -1.0
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
from .errors import InputError, InputTypeError

__all__ = ["real_number"]


def real_number(name, value, *, positive=False, nonneg=False, unit=""):
    """`value` as a finite float, or an error naming `name`, the value and what is valid.

    Parameters
    ----------
    name : str
        The parameter's name as the user wrote it.
    value : object
    positive, nonneg : bool, optional
        Require ``> 0`` or ``>= 0``.
    unit : str, optional
        SI unit for the message.

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number (bools are not).
    ValueError
        Not finite, or outside the range asked.
    """
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise InputTypeError(f"{name} must be a real number{unit and ' in ' + unit}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise InputError(f"{name} must be > 0{unit and ' ' + unit}, got {value!r}")
    if nonneg and not v >= 0:
        raise InputError(f"{name} must be >= 0{unit and ' ' + unit}, got {value!r}")
    return v
