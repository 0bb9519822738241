"""The paper's swimmers as :class:`bem.swimmer.Swimmer` objects, with their closed forms.

Parameters go by the paper's names: ``beta = b/a``, ``eps``, ``amplitude``
(``At = A/a``), ``theta0`` (radians here; degrees on the command line),
``lam`` (``L/a``).  ``radius`` a, radian ``frequency`` omega and
``viscosity`` mu default to 1; the density is set from ``re_p`` through
``Re_p = rho_p a^2 omega / mu`` with a the radius of sphere a (the paper's
length scale).  Each builder returns a :class:`Builtin`: the swimmer, the
component of the generalised velocity that is the paper's net motion, and
the corrected closed-form slope ``d<net>/dRe_p`` where one exists (the
modules of ``validation`` hold those forms; ``validation/ERRATA.md`` says
what the paper printed and why it changed).  The geometry comes from the
generators of :mod:`meshes`.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

import meshes
from bem.rotations import about_axis
from bem.swimmer import DeformingPart, RigidPart, Swimmer
from validation import deforming_sphere as ref_deforming
from validation import rotator as ref_rotator
from validation import scallop as ref_scallop
from validation import two_spheres as ref_two_spheres
from validation.presets import SCALLOP_GAP


@dataclass(frozen=True)
class Builtin:
    """A built-in swimmer and what the paper says of it.

    net_component : index into ``(Ux, Uy, Uz, Ox, Oy, Oz)`` of the paper's
        net motion (lab components).
    asymptotic_slope : corrected closed form of ``d<net>/dRe_p`` (None if none).
    asymptotic_name : which formula.
    eps : the expansion parameter the form is truncated in (None: the form is exact).
    truncation_order : the order in eps of the form's own relative remainder
        (validation/ERRATA.md; None: exact).
    model_error : what else the form leaves out, in words ("" for nothing).
    """

    name: str
    swimmer: Swimmer
    net_component: int
    asymptotic_slope: float | None
    asymptotic_name: str
    eps: float | None = None
    truncation_order: int | None = None
    model_error: str = ""

    def truncation(self) -> str:
        """The form's own error in words, e.g. ``relative O(eps^2): eps^2 = 0.01 at eps = 0.1, ...``
        (the order from validation/ERRATA.md; its coefficient is not known, so eps^order gives the
        trend, not the size); ``exact`` when the form has no truncation."""
        if self.truncation_order is None:
            return "exact" + (f" ({self.model_error})" if self.model_error else "")
        power = "" if self.truncation_order == 1 else f"^{self.truncation_order}"
        text = (f"relative O(eps{power}): eps{power} = {self.eps ** self.truncation_order:.2g} at eps = "
                f"{self.eps:g}, times a coefficient the form does not give (a difference that shrinks so as "
                "eps -> 0)")
        return text + (f"; plus {self.model_error}" if self.model_error else "")


def _swimmer(parts: tuple, frequency: float, viscosity: float, re_p: float, a: float, **options) -> Swimmer:
    """A swimmer of the given parts whose density gives ``re_p`` with a the length in Re_p."""
    if not (np.isfinite(re_p) and re_p >= 0):
        raise ValueError(f"Re_p must be >= 0, got {re_p}")
    return Swimmer(parts, 2 * np.pi / frequency, 0.0, viscosity, length=a, **options).with_re_p(re_p)


def two_spheres(beta: float = 2.0, eps: float = 0.1, amplitude: float = 1.0, re_p: float = 0.01,
                radius: float = 1.0, frequency: float = 1.0, viscosity: float = 1.0,
                subdivisions: int = 3) -> Builtin:
    """Sphere a at ``z = +L/2``, sphere b = beta a at ``z = -L/2``, P the midpoint,
    ``L(t) = (a/eps)(1 + eps At sin(omega t))`` (paper sec 3.1); all six DOF free.
    Net motion ``U_z`` (positive: the smaller sphere leads for beta > 1).  The
    asymptotic slope is ERRATA's two-term form for exact two-sphere hydrodynamics."""
    a, b = radius, beta * radius
    if not (beta > 0 and 0 < eps and eps * amplitude < 1 and (a + b) * eps * 1.05 < a * (1 - eps * amplitude)):
        raise ValueError(f"two-spheres: eps = {eps}, At = {amplitude}, beta = {beta} make the spheres touch")

    def separation(t: float) -> float:
        return (a / eps) * (1.0 + eps * amplitude * np.sin(frequency * t))

    parts = (RigidPart(meshes.sphere(a, subdivisions), lambda t: (np.eye(3), np.array([0, 0, separation(t) / 2]))),
             RigidPart(meshes.sphere(b, subdivisions), lambda t: (np.eye(3), np.array([0, 0, -separation(t) / 2]))))
    swimmer = _swimmer(parts, frequency, viscosity, re_p, a)
    slope = ref_two_spheres.dimensional(ref_two_spheres.corrected_two_term(beta, eps, amplitude), eps, 1.0,
                                        a, frequency)
    return Builtin("two-spheres", swimmer, 2, slope, "ERRATA two-term <W> (exact hydrodynamics)", eps, 2)


def rotator(beta: float = 2.0, eps: float = 0.1, amplitude: float = 1.0, theta0: float = np.pi / 4,
            re_p: float = 0.01, radius: float = 1.0, frequency: float = 1.0, viscosity: float = 1.0,
            subdivisions: int = 3) -> Builtin:
    """Spheres a and b = beta a on arms of length ``R = a / (2 eps sin theta0)`` about the fixed
    point P (paper sec 3.2): sphere a at ``R (cos theta, sin theta, 0)``, b at
    ``R (cos theta, -sin theta, 0)``, ``theta = theta0 + eps At sin(theta0) sin(omega t)``
    (``theta1 = At / (2 Rt) sin tau``, ``Rt = 1 / (2 sin theta0)``).  Each sphere turns with its
    arm (it does not keep its orientation), an O(a^2/R^2) effect the paper leaves out.  Only
    ``Omega_z`` is free (positive: sphere a leads)."""
    a, b = radius, beta * radius
    orbit = a / (2.0 * eps * np.sin(theta0))

    def theta(t: float) -> float:
        return theta0 + eps * amplitude * np.sin(theta0) * np.sin(frequency * t)

    if 2 * orbit * np.sin(theta0 - eps * amplitude * np.sin(theta0)) <= 1.05 * (a + b):
        raise ValueError(f"rotator: eps = {eps}, theta0 = {np.degrees(theta0):.4g} deg make the spheres touch")
    sphere_a = meshes.sphere(a, subdivisions, center=(orbit, 0.0, 0.0))
    sphere_b = meshes.sphere(b, subdivisions, center=(orbit, 0.0, 0.0))
    parts = (RigidPart(sphere_a, lambda t: (about_axis(2, theta(t)), np.zeros(3))),
             RigidPart(sphere_b, lambda t: (about_axis(2, -theta(t)), np.zeros(3))))
    swimmer = _swimmer(parts, frequency, viscosity, re_p, a, free=np.array([False] * 5 + [True]))
    slope = ref_rotator.dimensional(ref_rotator.corrected(beta, eps, theta0, amplitude), eps, 1.0, frequency)
    return Builtin("rotator", swimmer, 5, slope, "ERRATA eq 4.8/4.9 <Omega> (point forces)", eps, 1)


def scallop(eps: float = 0.1, theta0: float = np.radians(28.52), lam: float = 10.0, re_p: float = 0.01,
            radius: float = 1.0, frequency: float = 1.0, viscosity: float = 1.0, gap: float = SCALLOP_GAP,
            elements_per_arm: int = 1200) -> Builtin:
    """Two capsules (radius a, tip-to-tip length ``L = lam a``) hinged at P with opening
    half-angle ``theta = theta0 + eps sin(omega t)`` (paper sec 3.3), axes along
    ``(+-sin theta, 0, -cos theta)``.  The hinge is left open by ``gap a`` (``gap`` in units of
    a, like ``lam``: each near tip at ``gap a / 2`` from P), so the arms never touch; it does not
    follow theta0, so a sweep over theta0 is at one gap.  The default,
    ``validation.presets.SCALLOP_GAP`` = 8.14, leaves a/2 between the arms at 20 deg - 0.1 rad
    (``bem validate``'s gap); smaller angles need a larger gap (refused, with the gap they need).
    Only ``U_z`` is free (positive: the hinge leads).  The asymptotic slope is the paper's
    resistive-force result (ERRATA eq 5.5), which neglects arm interactions and the hinge."""
    a = radius
    length = lam * a
    smallest = theta0 - eps
    if not (0 < smallest and theta0 + eps < np.pi / 2):
        raise ValueError(f"scallop: theta0 +- eps must stay in (0, 90) deg, got {np.degrees(theta0):.4g} +- "
                         f"{np.degrees(eps):.4g}")
    if not (np.isfinite(gap) and gap > 0):
        raise ValueError(f"scallop: gap must be a positive number (units of a), got {gap}")
    if meshes.scallop_clearance(1.0, smallest, gap) <= 0:
        touching = 2 * (1 / np.sin(smallest) - 1)  # clearance 0 (meshes.scallop_clearance)
        raise ValueError(f"scallop: gap {gap:.4g} a lets the arms touch at theta0 - eps = "
                         f"{np.degrees(smallest):.4g} deg: give a gap above {touching:.4g} (a clearance of a/2 "
                         f"needs {meshes.scallop_gap(smallest, clearance=0.5):.4g}, of one radius "
                         f"{meshes.scallop_gap(smallest):.4g})")
    arm = meshes.scallop_arm(a, length, gap * a, elements_per_arm)
    mirror = meshes.mirrored_x(arm)

    def theta(t: float) -> float:
        return theta0 + eps * np.sin(frequency * t)

    parts = (RigidPart(arm, lambda t: (about_axis(1, -theta(t)), np.zeros(3))),
             RigidPart(mirror, lambda t: (about_axis(1, theta(t)), np.zeros(3))))
    swimmer = _swimmer(parts, frequency, viscosity, re_p, a, free=np.array([False, False, True, False, False, False]))
    slope = ref_scallop.dimensional(ref_scallop.corrected(theta0, eps, lam), 1.0, lam, a, frequency)
    return Builtin("scallop", swimmer, 2, slope, "ERRATA eq 5.5 <W> (resistive force theory)", eps, 2,
                   f"resistive-force theory's O(1/ln lambda) = {1 / np.log(lam):.2g}, with no arm interaction "
                   "or hinge")


def deforming_sphere(eps: float = 0.1, re_p: float = 0.01, radius: float = 1.0, frequency: float = 1.0,
                     viscosity: float = 1.0, subdivisions: int = 3) -> Builtin:
    """``R(theta, t) = a (1 + eps^2 alpha0 + eps alpha1 cos theta)``, ``alpha1 = sin^2(omega t)``,
    alpha0 from exact volume conservation (paper sec 3.4, ERRATA); the nodes move radially,
    as the paper's ``u' = dR/dt e_r``.  P is the centre of the undeformed sphere; all DOF
    free; net motion ``U_z``.  Asymptotic slope: eq 6.18, ``-(2/405) eps^3 omega a``."""
    a = radius
    ref = meshes.sphere(1.0, subdivisions)
    directions = ref.nodes / np.linalg.norm(ref.nodes, axis=1)[:, None]
    cos_theta = directions[:, 2]

    def nodes(t: float) -> np.ndarray:
        x = eps * np.sin(frequency * t) ** 2
        p = ref_deforming.volume_radius_shift(np.array(x))
        return (a * (p + x * cos_theta))[:, None] * directions

    swimmer = _swimmer((DeformingPart(ref.elements, nodes),), frequency, viscosity, re_p, a)
    slope = ref_deforming.dimensional(ref_deforming.corrected(eps), eps, 1.0, a, frequency)
    return Builtin("deforming-sphere", swimmer, 2, slope, "eq 6.18 <U>", eps, 2)


def squirmer(slip: float = 0.1, re_p: float = 0.01, radius: float = 1.0, frequency: float = 1.0,
             viscosity: float = 1.0, subdivisions: int = 3) -> Builtin:
    """Rigid sphere with the tangential slip ``u' = B1(t) sin(theta) e_theta``,
    ``B1 = slip cos(omega t)`` (paper sec 2): reciprocal, so no net motion at any Re_p
    (eq 2.4, 2.5).  ``sin(theta) e_theta = -(I - n n) e_z`` on the sphere."""
    a = radius

    def slip_velocity(t: float, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        b1 = slip * np.cos(frequency * t)
        ez = np.array([0.0, 0.0, 1.0])
        return -b1 * (ez[None, :] - normals[:, 2:3] * normals)

    part = RigidPart(meshes.sphere(a, subdivisions), None, slip_velocity)
    swimmer = _swimmer((part,), frequency, viscosity, re_p, a)
    return Builtin("squirmer", swimmer, 2, 0.0, "eq 2.4: zero for reciprocal slip")


BUILTINS = {"two-spheres": two_spheres, "rotator": rotator, "scallop": scallop,
            "deforming-sphere": deforming_sphere, "squirmer": squirmer}


def element_count(name: str, **parameters: float) -> int:
    """Elements of built-in ``name`` with the given builder keywords (the rest at their defaults),
    known before meshing: ``20 * 4**subdivisions`` per sphere, ``elements_per_arm`` per scallop arm."""
    defaults = {k: p.default for k, p in inspect.signature(BUILTINS[name]).parameters.items()}
    values = {**defaults, **parameters}
    if name == "scallop":
        return 2 * int(values["elements_per_arm"])
    spheres = 2 if name in ("two-spheres", "rotator") else 1
    return spheres * 20 * 4 ** int(values["subdivisions"])
