"""Argument checks shared by the generators: one-line ValueErrors naming the fix."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def positive(name: str, value: float) -> float:
    """``value`` as a float, or ValueError if it is not a finite number > 0."""
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value}")
    return value


def point3(name: str, value: Sequence[float]) -> np.ndarray:
    """``value`` as a (3,) float array, or ValueError if it is not three finite numbers."""
    p = np.asarray(value, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be three finite numbers, got {value}")
    return p


def even_element_count(elements: int, minimum: int) -> int:
    """Requested element count rounded up to even.

    A closed genus-0 triangulation with V vertices has ``2 V - 4`` triangles
    (Euler's formula), so only even counts exist.
    """
    if int(elements) != elements or elements < minimum:
        raise ValueError(f"elements must be an integer >= {minimum}, got {elements}")
    return int(elements) + int(elements) % 2
