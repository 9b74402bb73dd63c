"""Checks of numeric arguments shared by the modules (each failure an InputError naming the field)."""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["nonnegative_friction", "positive_number"]


def positive_number(value, name: str) -> float:
    """``value`` as a float if it is a finite real number > 0, else an InputError on field ``name``."""
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer))
            or not np.isfinite(value) or value <= 0):
        raise InputError(f"{name} must be a finite number > 0, got {value!r}", field=name)
    return float(value)


def nonnegative_friction(value, name: str = "friction") -> float:
    """``value`` as a float if it is a finite real number ≥ 0 (0: frictionless), else an InputError."""
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer))
            or not np.isfinite(value) or value < 0):
        raise InputError(f"{name} must be a finite number ≥ 0, got {value!r}", field=name)
    return float(value)
