"""Towed rigid bodies: tractions and resistance from the single-layer equation.

For rigid motion of body k with generalised velocity ``V_k = (U, Omega)``
about its reference point ``c_k``, the surface velocity is
``u = U + Omega x (x - c_k)``, and (bem/DESIGN.md section 2)::

    u(x) = 1/(8 pi mu) int_S G(x - y) q(y) dS_y,      q = -f,

with ``f = sigma . n`` the traction the fluid exerts on the body (n points
into the fluid).  Six right-hand sides per body give the force density per
unit generalised velocity, and the resistance

    R = int_S [I ; (x - x_P) x] Q dS,     (F, L_P) = -R V.

Null space: ``int_Sk G n dS = 0`` on each closed component, so ``q`` is
fixed only up to ``c_k n`` there.  The discrete system is deflated with the
rank-one term ``n_i (int_Sk n . q dS) / l_k`` per body (``l_k`` its
equal-area radius), which selects ``int_Sk q . n dS = 0`` and leaves F and
L unchanged.  The physical traction is then recovered exactly: the single
layer's interior flow is the rigid motion with a uniform pressure ``p_k``,
and the jump relation gives ``f = -(q + p_k n)``.  ``p_k`` is evaluated at
the body's volume centroid (or, if that lies outside a non-convex body, at
a point just inside its largest element).
"""
from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from bem import linalg, results
from bem.arguments import reference_point
from bem.failures import NotConvergedWarning
from bem.geometry import Surface, facet_error, outward_volumes
from bem.operator import Discretisation, QuadratureOptions, single_layer_field
from bem.rotations import rigid_velocities, transfer
from bem.single_layer import single_layer_operator

if TYPE_CHECKING:
    import pandas
    import pyvista


INTERIOR_VELOCITY_LIMIT = 5e-2
"""Largest interior velocity error of a trusted solve.  Measured on sound meshes: 1.8e-6 (sphere,
1280 elements) to 1.2e-2 (20-element icosahedron) and 1.6e-2 (two 80-element spheres 0.5 a apart);
a body that crosses itself or a curved element whose edge node leaves the surface reads 0.1 to 0.9."""

ASYMMETRY_LIMIT = 1e-3
"""Largest ``||R - R^T|| / ||R||`` of a trusted solve (measured 1e-14 to 1.6e-5 on sound meshes, from
spheres to 40:1 capsules)."""


def _checked(info: linalg.SolveInfo, interior: float, asymmetry: float) -> tuple[bool, str]:
    """Whether a solve can be trusted by its own diagnostics, and the sentence that says so."""
    if not info.success:
        return False, info.message
    if not interior <= INTERIOR_VELOCITY_LIMIT:
        return False, (f"interior velocity error {interior:.2g} exceeds {INTERIOR_VELOCITY_LIMIT:g}: the mesh does "
                       "not resolve the body (check for self-intersection or misplaced edge nodes; refine it)")
    if not asymmetry <= ASYMMETRY_LIMIT:
        return False, (f"asymmetry of R {asymmetry:.2g} exceeds {ASYMMETRY_LIMIT:g}: the mesh does not resolve the "
                       "body; refine it")
    return True, info.message


@dataclass(frozen=True)
class Diagnostics:
    """Free indicators of solve quality.

    asymmetry : ``||R - R^T||_F / ||R||_F`` (the exact R is symmetric).
    residual : relative residual of the linear solve.
    condition : LAPACK condition estimate of the deflated matrix (LU only).
    interior_velocity_error : max over bodies and the six motions of
        ``|u(c_k) - u_rigid(c_k)| / |u_rigid|`` with ``u`` the single layer
        evaluated inside the body (it must reproduce the rigid motion there).
    method, iterations : what the linear solver did.
    compression, operator_bytes : entries stored / (3N)^2 and bytes of the operator
        (:class:`bem.linalg.SolveInfo`).
    assembly_seconds, solve_seconds : wall time of the two stages.
    success, message : the linear solve reached its tolerance (:class:`bem.linalg.SolveInfo`)
        and the interior velocity error and the asymmetry are within
        :data:`INTERIOR_VELOCITY_LIMIT` and :data:`ASYMMETRY_LIMIT`; the
        message says how the solve ended or which check failed.
    facet_error : for a mesh of flat facets (3-node input), the relative volume difference from
        the smooth curved fit through its vertices (:func:`bem.geometry.facet_error`): an error
        of the geometry the other indicators do not see (R is off by 0.4 to 1.2 times it on a
        sphere); None for curved elements or a body with sharp edges.
    """

    asymmetry: float
    residual: float
    condition: float
    interior_velocity_error: float
    method: str
    iterations: int
    assembly_seconds: float
    solve_seconds: float
    success: bool
    message: str
    compression: float = 1.0
    operator_bytes: int = 0
    facet_error: float | None = None

    @property
    def geometry_bound(self) -> bool:
        """Whether the flat facets, not the solver, bound the error: the facet error exceeds
        the solver's own indicators (residual, asymmetry, interior velocity error)."""
        return self.facet_error is not None and self.facet_error > max(
            self.residual, self.asymmetry, self.interior_velocity_error)


@dataclass(frozen=True)
class TowedSolution:
    """Resistance and tractions of one or more rigid bodies.

    resistance : (6, 6) all bodies moving as one rigid body about ``center``;
        order ``Ux Uy Uz Ox Oy Oz``; hydrodynamic (F, L_center) = -R V.
    center : (3,) reference point of ``resistance`` and ``traction``.
    grand_resistance : (6K, 6K) body k moving alone about its own volume
        centroid ``body_centers[k]``; block (k, l) is the force/torque on k
        (about ``c_k``) per unit motion of l, with the minus sign as above.
    body_centers : (K, 3) volume centroids.
    traction : (N, 3, 6) traction ``f = sigma . n`` on each element per
        unit component of V (combined motion), units of viscosity / length.
    grand_traction : (N, 3, 6K) the same per unit motion of each body alone.
    viscosity : mu.
    """

    surface: Surface
    resistance: np.ndarray
    center: np.ndarray
    grand_resistance: np.ndarray
    body_centers: np.ndarray
    traction: np.ndarray
    grand_traction: np.ndarray
    viscosity: float
    diagnostics: Diagnostics
    seconds: float

    @property
    def mobility(self) -> np.ndarray:
        """(6, 6) inverse of ``resistance``: V about ``center`` per unit applied force and torque
        about ``center`` (the same order and sign as ``resistance``).

        The inverse is taken where it is well conditioned, of R about the mean of the bodies'
        centroids ``p`` (built from ``grand_resistance``), and moved to ``center`` exactly:
        ``M_center = T^-1 M_p T^-T`` with ``T = transfer(p - center)``.  Inverting R about a far
        ``center`` itself would lose the rotation block to the cancellation of its ``|r|^2``
        terms (at ``|r| = 1e9`` a units even the signs); this M is invariant to ``center``
        as R is.
        """
        p = self.body_centers.mean(axis=0)
        big_t = np.concatenate([transfer(c - p) for c in self.body_centers], axis=0)
        mobility_p = np.linalg.inv(big_t.T @ self.grand_resistance @ big_t)
        back = transfer(self.center - p)  # T^-1 of T = transfer(p - center)
        return back @ mobility_p @ back.T

    @property
    def stokes_radius(self) -> float:
        """Radius of the sphere with the same mean translational drag, ``tr(R_FU) / (18 pi mu)``."""
        return float(np.trace(self.resistance[:3, :3]) / (18.0 * np.pi * self.viscosity))

    def __repr__(self) -> str:
        """A few lines: size, diag R with units, solver quality, success, seconds (no arrays)."""
        return results.towed_summary(self)

    def to_dict(self) -> dict:
        """JSON-safe summary, the keys of ``bem resistance --json`` (:func:`bem.results.towed_dict`)."""
        return results.towed_dict(self)

    def to_dataframe(self, grand: bool = False) -> pandas.DataFrame:
        """R (``grand``: the 6K x 6K grand resistance) as a pandas table labelled ``Ux .. Oz``
        (:func:`bem.results.towed_frame`; needs the extra ``dataframe``)."""
        return results.towed_frame(self, grand)

    def to_pyvista(self) -> pyvista.PolyData:
        """The surface with cell data ``traction_Ux .. traction_Oz`` (:func:`bem.results.towed_polydata`;
        needs the extra ``viz``)."""
        return results.towed_polydata(self)


def solve_towed(surface: Surface, viscosity: float = 1.0, center: np.ndarray | None = None,
                method: str = "auto", quadrature: QuadratureOptions | None = None) -> TowedSolution:
    """Tractions and resistance of the rigid bodies of ``surface``.

    ``center`` defaults to the volume centroid of all bodies together; a centre farther than
    :data:`bem.arguments.FARTHEST_CENTER` body sizes is refused (ValueError).
    ``method`` is "hmatrix" (:mod:`bem.hmatrix`), "dense" (the dense matrix, LU or GMRES as
    :mod:`bem.linalg` picks), "lu" or "gmres" (dense, forced), or "auto": dense up to
    :data:`bem.hmatrix.CROSSOVER_ELEMENTS` elements, the hierarchical matrix above
    (:func:`bem.single_layer.single_layer_operator`, which checks the memory first).  Tractions
    come back in the element order of ``surface``.

    The solve runs on the surface moved so that the mean of its element
    nodes is the origin (every quadrature point, moment arm and interior
    point is small there), and the body centres are moved back: a body far
    from the origin of its coordinates gets the resistance and tractions it
    gets near it, to the rounding its coordinates carry.
    """
    if viscosity <= 0 or not np.isfinite(viscosity):
        raise ValueError(f"viscosity must be positive and finite, got {viscosity}")
    if center is not None:
        center = reference_point("center", center, surface.nodes)
    order = np.argsort(surface.body, kind="stable")
    if np.any(order != np.arange(order.size)):  # the solve wants each body's elements contiguous
        by_body = Surface(surface.nodes, surface.elements[order], surface.body[order])
        sol = solve_towed(by_body, viscosity, center, method, quadrature)
        back = np.argsort(order)
        return replace(sol, surface=surface, traction=sol.traction[back], grand_traction=sol.grand_traction[back])
    return solved_near_origin(surface, center, lambda local, c: _solve_local(local, viscosity, c, method, quadrature))


LinearSolve = Callable[[np.ndarray], tuple[np.ndarray, linalg.SolveInfo, float]]
"""``rhs (3N, C) -> (x, info, assembly seconds)``: solves ``(A + deflation) x = rhs``
(:mod:`bem.single_layer`); the seconds are those of the assembly done inside the call (0 for an
operator assembled before it)."""


def _solve_local(surface: Surface, viscosity: float, center: np.ndarray | None, method: str,
                 quadrature: QuadratureOptions | None) -> TowedSolution:
    """:func:`solve_towed` on a surface whose bodies are contiguous and near the origin."""
    start = time.perf_counter()
    operator = single_layer_operator(surface, method, quadrature, n_rhs=6 * surface.n_bodies)
    # assembled already: its seconds count from ``start``, in the diagnostics' assembly time
    return towed_solution(operator.discretisation, viscosity, center, lambda rhs: (*operator.solve(rhs), 0.0), start)


def local_origin(surface: Surface) -> np.ndarray:
    """(3,) the mean of the element nodes: the origin the solves work about (:func:`solved_near_origin`)."""
    return surface.element_nodes().reshape(-1, 3).mean(axis=0)


def solved_near_origin(surface: Surface, center: np.ndarray | None,
                       solve: Callable[[Surface, np.ndarray | None], TowedSolution]) -> TowedSolution:
    """``solve(local surface, local center)`` on ``surface`` moved by ``-local_origin(surface)``,
    its answer moved back.

    The matrix, the tractions and R do not change under a translation; the
    body centres and ``center`` move with it (``center`` None: ``solve``'s
    own choice, the volume centroid of :func:`towed_solution`, moved back).
    Working near the origin keeps the digits that the quadrature points,
    moment arms and interior points of a far body would round away.
    """
    origin = local_origin(surface)
    local_center = None if center is None else np.asarray(center, dtype=float).reshape(3) - origin
    sol = solve(surface.translated(-origin), local_center)
    center = sol.center + origin if center is None else np.asarray(center, dtype=float).reshape(3)
    return replace(sol, surface=surface, center=center, body_centers=sol.body_centers + origin)


def towed_solution(disc: Discretisation, viscosity: float, center: np.ndarray | None, solve: LinearSolve,
                   start: float | None = None) -> TowedSolution:
    """The towed problem on ``disc`` (elements grouped by body) with the linear solve ``solve``.

    ``solve`` gets the rigid-motion right-hand sides, six per body
    (velocities at the collocation points, unit motions about each body's
    volume centroid), and returns ``x = q / (8 pi mu)`` for the deflated
    matrix of :func:`bem.single_layer.deflation`.  ``start`` is the ``time.perf_counter()``
    the timings count from (default: now).
    """
    start = time.perf_counter() if start is None else start
    surface = disc.surface
    body = surface.body
    vols = outward_volumes(surface)
    k_bodies = surface.n_bodies
    if center is None:
        center = (vols.centroid * vols.volume[:, None]).sum(axis=0) / vols.volume.sum()
    center = np.asarray(center, dtype=float).reshape(3)
    n = surface.n_elements
    rhs = np.zeros((n, 3, 6 * k_bodies))
    for k in range(k_bodies):
        on = body == k
        rhs[on, :, 6 * k:6 * k + 6] = rigid_velocities(disc.collocation[on], vols.centroid[k])
    begin = time.perf_counter()
    x, info, assembly_seconds = solve(rhs.reshape(3 * n, -1))
    solved = time.perf_counter()
    density = (8.0 * np.pi * viscosity) * x.reshape(n, 3, -1)

    grand = _grand_resistance(disc, density, vols.centroid)
    transfers = [transfer(vols.centroid[k] - center) for k in range(k_bodies)]
    big_t = np.concatenate(transfers, axis=0)  # (6K, 6)
    resistance = big_t.T @ grand @ big_t
    inside = _interior_points(disc, vols.centroid)
    velocity, pressure = single_layer_field(disc, density / viscosity, inside)
    traction_grand = _traction(disc, density, viscosity * pressure / (8.0 * np.pi))
    traction = np.einsum("nac,cd->nad", traction_grand, big_t)
    interior = _interior_velocity_error(disc, velocity / (8.0 * np.pi), inside, vols.centroid)
    asym = float(np.linalg.norm(resistance - resistance.T) / np.linalg.norm(resistance))
    success, message = _checked(info, interior, asym)
    if info.success and not success:
        warnings.warn(message, NotConvergedWarning, stacklevel=3)
    diag = Diagnostics(asym, info.residual, info.condition, interior, info.method, info.iterations,
                       (begin - start) + assembly_seconds, solved - begin - assembly_seconds, success, message,
                       compression=info.compression, operator_bytes=info.operator_bytes,
                       facet_error=facet_error(surface))
    return TowedSolution(surface, resistance, center, grand, vols.centroid, traction, traction_grand,
                         float(viscosity), diag, time.perf_counter() - start)


def _body_ranges(surface: Surface) -> list[slice]:
    edges = np.searchsorted(surface.body, np.arange(surface.n_bodies + 1))
    return [slice(int(edges[k]), int(edges[k + 1])) for k in range(surface.n_bodies)]


def _grand_resistance(disc: Discretisation, density: np.ndarray, centers: np.ndarray) -> np.ndarray:
    m = disc.moments
    k_bodies = centers.shape[0]
    grand = np.zeros((6 * k_bodies, density.shape[2]))
    for k, rows in enumerate(_body_ranges(disc.surface)):
        q = density[rows]
        grand[6 * k:6 * k + 3] = np.einsum("j,jac->ac", m.area[rows], q)
        arm = m.first[rows] - m.area[rows, None] * centers[k]
        grand[6 * k + 3:6 * k + 6] = np.cross(arm[:, :, None], q, axis=1).sum(axis=0)
    return grand


def _interior_points(disc: Discretisation, centers: np.ndarray) -> np.ndarray:
    """A point well inside each body: its centroid when inside, else just below its largest element."""
    points = centers.copy()
    ones = np.ones((disc.surface.n_elements, 3, 1))
    for k, rows in enumerate(_body_ranges(disc.surface)):
        only = np.zeros_like(ones)
        only[rows] = ones[rows] * disc.normals[rows, :, None]
        # The single layer of density n has interior pressure -1 (solid angle 4 pi): inside test.
        _, p = single_layer_field(disc, only, centers[k:k + 1])
        if abs(p[0, 0] / (8.0 * np.pi) + 1.0) > 1e-3:
            # the first element within 1e-6 of the largest area: rounding cannot switch between equals
            area = disc.moments.area[rows]
            j = rows.start + int(np.argmax(area >= (1.0 - 1e-6) * area.max()))
            points[k] = disc.collocation[j] - 0.5 * disc.radii[j] * disc.normals[j]
    return points


def _traction(disc: Discretisation, density: np.ndarray, pressure: np.ndarray) -> np.ndarray:
    """Physical traction ``f = -(q + p_k n)``; ``pressure`` (K, C) inside each body."""
    out = -density.copy()
    for k, rows in enumerate(_body_ranges(disc.surface)):
        out[rows] -= disc.normals[rows, :, None] * pressure[k][None, None, :]
    return out


def _interior_velocity_error(disc: Discretisation, velocity: np.ndarray, inside: np.ndarray,
                             centers: np.ndarray) -> float:
    """Largest ``|u - u_rigid|`` at the interior points, per unit velocity scale.

    velocity : (K, 3, 6K) single-layer velocity at ``inside`` (K, 3).  The
    scale is 1 for a unit translation and the body's equal-area radius for a
    unit rotation.
    """
    k_bodies = centers.shape[0]
    scale = np.ones(6 * k_bodies)
    for k, rows in enumerate(_body_ranges(disc.surface)):
        scale[6 * k + 3:6 * k + 6] = np.sqrt(disc.moments.area[rows].sum() / (4.0 * np.pi))
    exact = np.zeros_like(velocity)
    for k in range(k_bodies):
        exact[k, :, 6 * k:6 * k + 6] = rigid_velocities(inside[k:k + 1], centers[k])[0]
    return float((np.linalg.norm(velocity - exact, axis=1) / scale).max())
