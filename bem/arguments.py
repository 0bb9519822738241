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


FARTHEST_CENTER = 1e6
"""Farthest a reference point of a rigid motion may be from the bodies, in body sizes (half the
diagonal of the nodes' bounding box; :func:`reference_point`).  Moved by d body sizes, a
resistance ``T^T R T`` adds lever-arm terms d^2 times the body's own, so rounding leaves the
body's own terms about d^2 x 1e-16 of their size: measured on the 80- and 320-element spheres
(tests/test_cli_resistance.py), moving R by d and back is off by 1e-6 to 3e-6 of its largest entry
at d = 1e5, 1e-4 to 3.4e-4 at 1e6, up to 4.5e-2 at 1e7 and more than 1 (no digit left) at 1e8:
1e6 keeps three digits."""


def reference_point(name: str, value: Sequence[float], nodes: np.ndarray) -> np.ndarray:
    """``value`` as a (3,) float array (:func:`point3`) no farther than :data:`FARTHEST_CENTER`
    body sizes from the bodies of ``nodes`` (M, 3), or ValueError naming ``name`` and the fix."""
    p = point3(name, value)
    lower, upper = nodes.min(axis=0), nodes.max(axis=0)
    size = 0.5 * float(np.linalg.norm(upper - lower))
    distance = float(np.linalg.norm(p - 0.5 * (lower + upper)))
    if not distance <= FARTHEST_CENTER * size:
        raise ValueError(f"{name} {' '.join(f'{c:g}' for c in p)}: {distance / size:.3g} body sizes from the bodies, "
                         f"beyond {FARTHEST_CENTER:g}, where the lever arms leave fewer than three digits of the "
                         "body's own resistance: give a point near the bodies and move the result "
                         "(bem.rotations.transfer) if you need it elsewhere")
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
