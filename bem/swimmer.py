"""Swimmers: rigid and deforming parts, and the configuration at any instant (bem/DESIGN.md section 3).

A swimmer is a set of closed components in a body frame whose origin is
the reference point P.  Each part is

* a :class:`RigidPart`: a reference surface moved rigidly relative to the
  body frame, ``x = Rot(t) X + d(t)``; or
* a :class:`DeformingPart`: fixed connectivity, prescribed node positions
  ``xi(t)``;

and either may carry a tangential slip velocity (squirming) that moves no
mass.  The deformational velocity ``u'`` is the body-frame velocity of the
surface points (shape motion plus slip).  :meth:`Swimmer.configuration`
gives the surface and its node velocities at one time, and
:func:`shape_velocity` and :meth:`Swimmer.slip` the deformational velocity
at any points of its elements (the one definition the thrust of
:mod:`bem.sampling` and the flow of :mod:`bem.flow` use); :mod:`bem.sampling`
samples a period, :mod:`bem.swimming` solves the motion.

Time derivatives of the prescribed motion are taken by a fourth-order
central difference of the callables with step ``1e-4 T`` (truncation about
1e-15 and round-off about 1e-12 relative for smooth strokes), unless a part
gives them itself (``RigidPart.rates``, ``DeformingPart.velocity``).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from bem.arguments import positive
from bem.geometry import Surface, concatenate, shape_functions
from bem.mass import mass_properties
from bem.rotations import axial

DOF_NAMES = ("Ux", "Uy", "Uz", "Ox", "Oy", "Oz")
"""Names of the six generalised velocity components of P, in their order (velocity, angular velocity)."""

Motion = Callable[[float], tuple[np.ndarray, np.ndarray]]
"""``t -> (rotation (3, 3), offset (3,))``: body-frame pose ``x = Rot X + d``."""

Slip = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""``(t, points (P, 3), normals (P, 3)) -> (P, 3)`` tangential slip velocity, body frame."""

Rates = Callable[[float], tuple[np.ndarray, np.ndarray]]
"""``t -> (omega (3,), d_dot (3,))``: angular velocity and offset rate of a :data:`Motion`, body frame."""

_STEP = 1e-4


@dataclass(frozen=True)
class RigidPart:
    """Closed component(s) moving rigidly in the body frame.

    surface : reference shape (body frame, at ``motion``'s reference pose).
    motion : pose ``t -> (Rot, d)``; None for a part fixed in the body frame.
    slip : optional tangential slip velocity.
    rates : optional ``t -> (omega, d_dot)``, the pose's exact rates; default the fourth-order
        differences of ``motion`` (give them when ``d`` is far larger than its changes: the
        differences of a far ``d`` keep only ``1e-16 |d| / (1e-4 T)`` of its rate).
    """

    surface: Surface
    motion: Motion | None = None
    slip: Slip | None = None
    rates: Rates | None = None

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Rot (3, 3), d (3,))`` of the part at time ``t``, body frame; identity and zero without ``motion``."""
        if self.motion is None:
            return np.eye(3), np.zeros(3)
        rot, d = self.motion(t)
        return np.asarray(rot, float), np.asarray(d, float)

    def nodes(self, t: float) -> np.ndarray:
        """(n, 3) node positions at time ``t``, body frame: ``Rot X + d``."""
        rot, d = self.pose(t)
        return self.surface.nodes @ rot.T + d

    @property
    def elements(self) -> np.ndarray:
        """(m, 6) ``triangle6`` connectivity of the part's surface."""
        return self.surface.elements

    @property
    def body(self) -> np.ndarray:
        """(m,) closed-component index of each element."""
        return self.surface.body


@dataclass(frozen=True)
class DeformingPart:
    """Closed component(s) with prescribed node positions and fixed connectivity.

    elements : (m, 6) ``triangle6`` connectivity; nodes : ``t -> (n, 3)``
    body-frame positions; bodies : optional (m,) component index per element
    (default: one component); velocity : optional ``t -> (n, 3)``, the nodes'
    exact velocities (default the fourth-order differences of ``nodes``; give
    them for a part far from P, whose positions keep only ``1e-16 |x|`` of their
    changes).
    """

    elements: np.ndarray
    nodes: Callable[[float], np.ndarray]
    slip: Slip | None = None
    bodies: np.ndarray | None = None
    velocity: Callable[[float], np.ndarray] | None = None

    @property
    def body(self) -> np.ndarray:
        """(m,) closed-component index of each element (all 0 without ``bodies``)."""
        if self.bodies is None:
            return np.zeros(len(self.elements), dtype=np.int64)
        return np.asarray(self.bodies, dtype=np.int64)


Part = RigidPart | DeformingPart
"""A part of a :class:`Swimmer`: rigid or deforming."""


def _derivative(f: Callable[[float], np.ndarray], t: float, h: float) -> np.ndarray:
    """Fourth-order central difference ``f'(t)``."""
    return (8.0 * (f(t + h) - f(t - h)) - (f(t + 2 * h) - f(t - 2 * h))) / (12.0 * h)


def pose_rates(motion: Motion, t: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """``(omega, d_dot)`` (3,) of the pose ``motion`` at ``t``: ``omega = axial(Rot' Rot^T)``, with
    ``Rot'`` and ``d'`` the fourth-order central differences of step ``1e-4 period``."""
    h = _STEP * period
    rot = np.asarray(motion(t)[0], float)
    rot_dot = _derivative(lambda s: np.asarray(motion(s)[0], float), t, h)
    d_dot = _derivative(lambda s: np.asarray(motion(s)[1], float), t, h)
    return axial(rot_dot @ rot.T), d_dot


@dataclass(frozen=True)
class Configuration:
    """The swimmer at one instant, in the body frame.

    surface: all parts together (body index per closed component).
    node_velocity : (n_nodes, 3) shape velocity of the nodes (no slip).
    part_of_body : (K,) which part each body belongs to.
    rigid_velocity : per part ``(omega, d_dot, d)`` for rigid parts, else None.
    """

    surface: Surface
    node_velocity: np.ndarray
    part_of_body: np.ndarray
    rigid_velocity: tuple


def shape_velocity(configuration: Configuration, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(m, q, 3) shape velocity (no slip) at the parametric points ``(s, t)`` (q,) of every element:
    the node velocities interpolated by the 6-node shape functions, the surface's own map."""
    weights = shape_functions(np.asarray(s, float), np.asarray(t, float))  # (q, 6)
    return np.matmul(weights, configuration.node_velocity[configuration.surface.elements])  # (m, q, 3)


@dataclass(frozen=True)
class Swimmer:
    """A swimmer in a fluid of viscosity ``viscosity`` and density ``fluid_density``, uniform body
    density ``density``.

    parts : the rigid and deforming parts (each one or more closed components).
    period : T of the stroke (``omega = 2 pi / T``).
    free : (6,) bool, which of ``(Ux, Uy, Uz, Ox, Oy, Oz)`` of P are free
        (the others are held at zero by reactions that do no work).
    gravity : (3,) lab-frame acceleration of gravity (default none).
    length : the length a in ``Re_p = density a^2 omega / viscosity``;
        default the equal-volume radius at t = 0.
    fluid_density : rho_f >= 0 (default 0).  It enters the weight alone: gravity
        pulls with ``(rho_p - rho_f) V g`` at the centroid (the weight less the
        buoyancy; a neutrally buoyant body feels no gravity), while the inertia
        stays ``rho_p``: in Stokes flow the fluid has no inertia
        (bem/DESIGN.md section 4).
    """

    parts: Sequence[Part]
    period: float
    density: float
    viscosity: float = 1.0
    free: np.ndarray = field(default_factory=lambda: np.ones(6, dtype=bool))
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float | None = None
    fluid_density: float = 0.0

    def __post_init__(self) -> None:
        for name in ("period", "viscosity"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if not (np.isfinite(self.density) and self.density >= 0):
            raise ValueError(f"density must be >= 0 and finite, got {self.density}")
        if not (np.isfinite(self.fluid_density) and self.fluid_density >= 0):
            raise ValueError(f"fluid_density must be >= 0 and finite, got {self.fluid_density}")
        free = np.asarray(self.free, dtype=bool).reshape(-1)
        if free.shape != (6,) or not free.any():
            raise ValueError("free must be six booleans (Ux Uy Uz Ox Oy Oz) with at least one True")
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "gravity", np.asarray(self.gravity, float).reshape(3))
        if not self.parts:
            raise ValueError("a swimmer needs at least one part")

    @property
    def omega(self) -> float:
        """Radian frequency ``2 pi / period`` (rad/time)."""
        return 2.0 * np.pi / self.period

    @property
    def reference_length(self) -> float:
        """The length a of ``Re_p = rho_p a^2 omega / mu``: ``length``, or the equal-volume radius at t = 0
        (bem/DESIGN.md section 1)."""
        if self.length is not None:
            return float(self.length)
        return float((3.0 * mass_properties(self.configuration(0.0).surface).volume / (4.0 * np.pi)) ** (1 / 3))

    @property
    def has_stroke(self) -> bool:
        """Whether anything moves in the body frame (a rigid motion, a deformation or a slip); without
        a stroke the period only sets the time sampling, and ``Re_p`` (built on omega) means nothing."""
        return any(isinstance(part, DeformingPart) or part.motion is not None or part.slip is not None
                   for part in self.parts)

    @property
    def re_p(self) -> float:
        """Particle Reynolds number ``rho_p a^2 omega / mu``."""
        return self.density * self.reference_length ** 2 * self.omega / self.viscosity

    def with_re_p(self, re_p: float) -> "Swimmer":
        """The same swimmer with the density that gives ``re_p``."""
        return replace(self, density=re_p * self.viscosity / (self.reference_length ** 2 * self.omega))

    def slip(self, t: float, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(m, q, 3) tangential slip velocity at time t, body frame, zero on parts without slip.

        points, normals : (m, q, 3) on the elements of :meth:`configuration` (t),
        the parts' elements in order.  The slip a part prescribes is made
        tangential by removing its component along the normal.
        """
        out = np.zeros_like(points, dtype=float)
        offset = 0
        for part in self.parts:
            m = len(part.elements)
            if part.slip is not None:
                pts = points[offset:offset + m].reshape(-1, 3)
                nrm = normals[offset:offset + m].reshape(-1, 3)
                slip = np.asarray(part.slip(t, pts, nrm), float)
                slip = slip - np.einsum("pd,pd->p", slip, nrm)[:, None] * nrm  # tangential by definition
                out[offset:offset + m] = slip.reshape(m, -1, 3)
            offset += m
        return out

    def configuration(self, t: float) -> Configuration:
        """Surface and node velocities at time t."""
        h = _STEP * self.period
        surfaces, velocities, owner, rigid = [], [], [], []
        for k, part in enumerate(self.parts):
            nodes = part.nodes(t)
            body = part.body
            surfaces.append(Surface(nodes, part.elements, body))
            if isinstance(part, RigidPart):
                rot, d = part.pose(t)
                rates = part.rates(t) if part.rates is not None else pose_rates(part.pose, t, self.period)
                omega, d_dot = (np.asarray(r, float).reshape(3) for r in rates)
                velocities.append(np.cross(omega, nodes - d) + d_dot)
                rigid.append((omega, d_dot, d))
            else:
                velocities.append(_derivative(part.nodes, t, h) if part.velocity is None
                                  else np.asarray(part.velocity(t), float).reshape(nodes.shape))
                rigid.append(None)
            owner += [k] * (int(body.max()) + 1)
        return Configuration(concatenate(surfaces), np.concatenate(velocities), np.array(owner), tuple(rigid))
