"""Checks of library arguments: one-line ``ValueError``s that name the argument and the fix.

Every public function of the project that takes a length, a viscosity, a
period, a point or a named choice checks it here, at the door, so the messages read the same
everywhere.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def positive(name: str, value: float) -> float:
    """``value`` as a float, or ValueError if it is not a finite number > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def point3(name: str, value: Sequence[float]) -> np.ndarray:
    """``value`` as a (3,) float array, or ValueError if it is not three finite numbers."""
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three finite numbers, got {value!r}") from None
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be three finite numbers, got {value!r}")
    return p


SOLVERS = ("recycled", "direct")
"""The towed solvers of a swimmer's period (:func:`bem.sampling.sample_period`), the default first."""

FRAMES = ("lab", "body")
"""The frames a flow is given in (:mod:`bem.flow`): fluid at rest at infinity, or moving with the body."""


def one_of(name: str, value: str, choices: Sequence[str]) -> str:
    """``value``, or ValueError naming the choices if it is not one of them."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, not {value!r}")
    return value
