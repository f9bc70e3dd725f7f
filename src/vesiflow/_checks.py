"""Argument checks shared by the modules: each raises ValueError naming the argument and the allowed range."""

from __future__ import annotations

import math


def finite(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def positive_finite(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def nonnegative_finite(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is finite and ≥ 0."""
    v = finite(name, value) if not isinstance(value, bool) else None
    if v is None or v < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v
