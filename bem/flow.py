"""The flow around towed rigid bodies: fluid velocity and pressure at any points.

The towed solve (:mod:`bem.towed`) gives the traction ``f = sigma . n`` on
every element per unit generalised velocity.  For the bodies moving rigidly
with ``V = (U, Omega)`` about the solution's ``center`` (all bodies as one
rigid body), the force density the surface exerts on the fluid is
``q = -f V``, and the flow everywhere off the surface is the same single
layer the solver inverted (bem/DESIGN.md section 2)::

    u(x) = 1/(8 pi mu) int_S G(x - y) q(y) dS_y,     G = I / r + r r^T / r^3,
    p(x) = 1/(4 pi)    int_S r . q(y) / r^3 dS_y,    r = x - y.

Conventions: ``u`` is the velocity of the fluid in the lab frame, in which
the fluid is at rest at infinity and the body moves with ``V``; ``p`` is the
pressure relative to the pressure at infinity (units of viscosity x
velocity / length).  Check: a sphere of radius a towed with U gives
``q = 3 mu U / (2a)``, Stokes' ``u`` and ``p = (3/2) mu a U . x / |x|^3``,
positive ahead of the sphere (tests/test_flow.py).

Accuracy.  Elements near a field point are integrated by the adaptive
subdivision of :func:`bem.kernels.adaptive_element`, down to
:data:`FIELD_QUADRATURE` ``.max_depth`` = 40 levels (leaves of 1e-12
element sizes), so the quadrature stays exact however close the point is
and the error is that of the discrete density alone; with the far rule only
it grows like 1/distance inside one element size (measured in
tests/test_flow.py).  The pressure close to the surface (within about one
element size) carries the O(h) error of the element-constant density.

Inside the bodies.  The winding number, the solid angle the curved surface
subtends at the point over 4 pi, is integrated in the same pass with the
exact normal of every curved element (no flat approximation, so points
between the flat triangles and the curved surface are classified as the
solver sees the body), 1 inside, 0 outside; a point is inside when it
exceeds 1/2.  The single layer's own interior flow is no test: it matches
the rigid motion just inside the surface and equals it, by continuity, just
outside.  Points within 1e-12 element sizes of the surface, where the
solid angle cannot be resolved, count as on the surface: their velocity is
still accurate (the surface velocity), their pressure is NaN.  Inside
points get NaN velocity and pressure in the returned field; before the
masking their single-layer velocity is compared with the rigid motion, the
diagnostic :attr:`FlowField.interior_error`.

Swimmers (:func:`swimmer_flow`).  At time t of its stroke a swimmer's
surface moves with the rigid velocity ``V = (U_P, Omega)`` of its body
frame plus its own motion in that frame: the rigid parts' prescribed
motion, the deforming parts' node velocities and the tangential slip
(:func:`bem.swimmer.shape_velocity`, :meth:`bem.swimmer.Swimmer.slip`).
The single layer is solved for that surface velocity
(:func:`single_layer_density`) and evaluated as above.  Points
and components are in the body frame's axes with P at the origin.  Inside
a rigid part without slip the single layer equals that part's rigid
motion, the interior diagnostic; inside a part with slip (a squirmer) or
a deforming part it is the interior Stokes flow of the surface's velocity,
not a rigid motion, so those parts are left out of it.

Frames.  "lab": the fluid at rest at infinity; "body": the velocity
relative to the body frame, ``u - (U + Omega x (x - c))`` with ``V`` the
bodies' (towed) or the body frame's (swimmer) rigid velocity about ``c``
(the towed solution's center, or P); the pressure is the same in both.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import meshio
import numpy as np

from bem import linalg
from bem.arguments import FRAMES, one_of
from bem.geometry import Surface, centroids, outward_volumes
from bem.linalg import SolveInfo
from bem.mesh_io import write_vtu_mesh
from bem.operator import QuadratureOptions, discretise, single_layer_field_and_winding
from bem.rotations import rigid_velocities
from bem.single_layer import single_layer_operator
from bem.swimmer import Swimmer, shape_velocity
from bem.towed import TowedSolution, local_origin

FIELD_QUADRATURE = QuadratureOptions(max_depth=40)
"""Quadrature of field evaluation: the solver's, with 40 subdivision levels near the surface."""

CHUNK_POINTS = 2048
"""Field points per numba call (the unit of the progress bar)."""

BYTES_PER_POINT = 600
"""Peak memory per grid point of ``bem flow`` with a VTU output, with a margin: measured 0.33 kB
for a 100^3 box (the arrays here, meshio's copies and its XML encoding)."""

LARGEST_COORDINATE = 1e100
"""Largest coordinate of a field point (:func:`check_points`): the kernels form ``r^3``, which
overflows the double range (1.8e308) at r = 5.6e102."""

LARGEST_SPEED = 1e150
"""Largest rigid speed ``|U| + |Omega| d`` (d the farthest point or node from the centre) of a
motion (:func:`check_velocity`): the norms square the velocities, which overflows at 1.3e154; the
margin covers the sums of the quadrature."""

VTU_BYTES_PER_POINT = 160
"""Bytes of a grid point in the ``.vtu`` file (:func:`write_vtu`), an upper bound: 130 bytes
uncompressed (the point, velocity, pressure as float64, ``inside``, and one hexahedron's eight
int64 node numbers, offset and type), against 56 measured for a field of random numbers, which
meshio's zlib cannot compress."""


@dataclass(frozen=True)
class FlowField:
    """Fluid velocity and pressure at field points.

    points : (P, 3) where the field was evaluated (user's length units).
    velocity : (P, 3) fluid velocity, lab frame (fluid at rest at infinity)
        unless made otherwise (``frame``, module doc); NaN inside the bodies.
    pressure : (P,) pressure relative to infinity; NaN inside and on the
        surface.
    inside : (P,) True where the point lies inside a body.
    on_surface : (P,) True where the point is on the surface to within about
        1e-12 element sizes (velocity valid, pressure NaN).
    interior_error : for rigid motion, ``max |u - (U + Omega x (x - c))|``
        over the inside points (grid points and the bodies' volume centroids)
        of the single layer before masking, per the largest surface speed;
        for a swimmer the same over the points inside its rigid parts
        without slip, each against its own rigid motion; ``None`` when
        unknown (no rigid motion given, no such part, or no point inside).
    """

    points: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    inside: np.ndarray
    on_surface: np.ndarray
    interior_error: float | None

    @property
    def speed(self) -> np.ndarray:
        """(P,) ``|u|``, NaN inside."""
        return np.linalg.norm(self.velocity, axis=1)


@dataclass(frozen=True)
class Grid:
    """Regular grid of field points.

    axes : coordinates along x, y and z; a plane has exactly one axis of
        length 1, the one ``normal`` names (0, 1, 2), a box has none.
    Points are ordered with the z index fastest (numpy ``indexing="ij"``).
    """

    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    normal: int | None

    @property
    def shape(self) -> tuple[int, int, int]:
        """Points along x, y and z (1 along a plane's normal)."""
        return tuple(a.size for a in self.axes)

    @property
    def size(self) -> int:
        """Number of grid points P."""
        return int(np.prod(self.shape))

    @property
    def points(self) -> np.ndarray:
        """(P, 3) grid points."""
        return np.stack(np.meshgrid(*self.axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def cells(self) -> tuple[str, np.ndarray]:
        """VTK cells joining the points: ``("quad", (C, 4))`` on a plane, ``("hexahedron", (C, 8))`` in a box."""
        index = np.arange(self.size).reshape(self.shape)
        if self.normal is None:
            corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
            n = [s - 1 for s in self.shape]
            cells = [index[a:a + n[0], b:b + n[1], c:c + n[2]].ravel() for a, b, c in corners]
            return "hexahedron", np.stack(cells, axis=1)
        flat = np.squeeze(index, axis=self.normal)
        n0, n1 = flat.shape[0] - 1, flat.shape[1] - 1
        cells = [flat[a:a + n0, b:b + n1].ravel() for a, b in ((0, 0), (1, 0), (1, 1), (0, 1))]
        return "quad", np.stack(cells, axis=1)


def body_bounds(surface: Surface, margin: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the surface's nodes, widened on every side by ``margin`` times its longest side."""
    lower, upper = surface.nodes.min(axis=0), surface.nodes.max(axis=0)
    pad = margin * float((upper - lower).max())
    return lower - pad, upper + pad


def plane_grid(normal: int, offset: float, lower: Sequence[float], upper: Sequence[float],
               resolution: int) -> Grid:
    """``resolution`` x ``resolution`` points on the plane ``x[normal] = offset``.

    The in-plane axes span ``lower .. upper`` (3-vectors; their ``normal``
    component is ignored), ends included.
    """
    if normal not in (0, 1, 2):
        raise ValueError(f"normal must be 0, 1 or 2 (x, y, z), got {normal}")
    axes = list(_axes(lower, upper, resolution, skip=normal))
    axes[normal] = np.array([float(offset)])
    return Grid(tuple(axes), normal)


def box_grid(lower: Sequence[float], upper: Sequence[float], resolution: int) -> Grid:
    """``resolution`` points per side of the box ``lower .. upper``, ends included."""
    return Grid(_axes(lower, upper, resolution, skip=None), None)


def _axes(lower: Sequence[float], upper: Sequence[float], resolution: int,
          skip: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if int(resolution) != resolution or resolution < 2:
        raise ValueError(f"resolution must be an integer of at least 2, got {resolution}")
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    for d in range(3):
        if d != skip and not (np.isfinite(lower[d]) and np.isfinite(upper[d]) and lower[d] < upper[d]):
            raise ValueError(f"grid bounds along {'xyz'[d]}: need finite lower < upper, got "
                             f"{lower[d]:g} .. {upper[d]:g}")
    return tuple(np.linspace(lower[d], upper[d], int(resolution)) for d in range(3))


def check_memory(n_points: int, out: str | None = None) -> None:
    """Refuse a grid whose field and output do not fit in memory, or whose ``.vtu`` file ``out``
    does not fit on its disk (:func:`bem.linalg.check_fits`: :class:`ProblemTooLarge`, one line)."""
    linalg.check_fits(f"{n_points} field points", BYTES_PER_POINT * n_points,
                      lambda fraction: f"use a lower resolution (at most about {int(fraction * n_points)} points)",
                      disk=0 if out is None else VTU_BYTES_PER_POINT * n_points,
                      folder=None if out is None else Path(out).parent)


def check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """``points`` as a (P, 3) float array of finite coordinates no larger than :data:`LARGEST_COORDINATE`
    (a NaN point would keep the adaptive quadrature subdividing to its deepest level).

    Raises
    ------
    ValueError
        naming ``name``, the first bad point and its index.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim == 0 or points.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (P, 3), got {points.shape}")
    points = points.reshape(-1, 3)
    bad = ~np.isfinite(points).all(axis=1) | (np.abs(points) > LARGEST_COORDINATE).any(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}[{i}] = {points[i].tolist()}: coordinates must be finite and at most "
                         f"{LARGEST_COORDINATE:g} in magnitude ({int(bad.sum())} such point(s))")
    return points


def check_velocity(velocity: Sequence[float], center: np.ndarray, points: np.ndarray,
                   name: str = "velocity") -> np.ndarray:
    """``velocity`` = (U, Omega) as a (6,) float array, finite, whose rigid speed at ``points``
    (those and the surface's nodes: (M, 3)) about ``center`` stays below :data:`LARGEST_SPEED`.

    Raises
    ------
    ValueError
        naming ``name``, the defect and the bound.
    """
    v = np.asarray(velocity, dtype=float)
    if v.size != 6:
        raise ValueError(f"{name} must have 6 components (Ux, Uy, Uz, Ox, Oy, Oz), got shape {v.shape}")
    v = v.reshape(6)
    if not np.isfinite(v).all():
        raise ValueError(f"{name} = {v.tolist()}: the six components must be finite")
    reach = float(np.abs(np.asarray(points, dtype=float) - center).max(initial=0.0))
    speed = np.linalg.norm(v[:3] / LARGEST_SPEED) + np.linalg.norm(v[3:] / LARGEST_SPEED) * reach
    if not speed <= 1.0:  # scaled first: the products themselves may overflow
        raise ValueError(f"{name} = {v.tolist()}: gives rigid speeds of about {speed * LARGEST_SPEED:.3g} at "
                         f"points up to {reach:.3g} from the centre, beyond {LARGEST_SPEED:g}, where the flow's norms "
                         "overflow: scale the velocity down (the flow is linear in it)")
    return v


def towed_flow(solution: TowedSolution, velocity: Sequence[float], points: np.ndarray,
               quadrature: QuadratureOptions | None = None, progress: bool = False,
               frame: str = "lab") -> FlowField:
    """The flow when the bodies of ``solution`` move rigidly with ``velocity``.

    velocity : (6,) ``(Ux, Uy, Uz, Ox, Oy, Oz)``, translation of
        ``solution.center`` and angular velocity (rad / time) of all bodies
        together.
    points : (P, 3) field points, anywhere (inside points come back masked).
    quadrature : field quadrature (default :data:`FIELD_QUADRATURE`).
    progress : show a progress bar on stderr.
    frame : "lab" (fluid at rest at infinity) or "body" (moving with the
        bodies: at rest on their surface), module doc.

    Raises
    ------
    ValueError
        for a point that is not finite or beyond :data:`LARGEST_COORDINATE` (:func:`check_points`),
        or a velocity that is not finite or whose rigid speeds pass :data:`LARGEST_SPEED`
        (:func:`check_velocity`), before any work.
    """
    one_of("frame", frame, FRAMES)
    points = check_points(points)
    surface = solution.surface
    v = check_velocity(velocity, solution.center, np.concatenate([points, surface.nodes]))
    density = -np.einsum("nac,c->na", solution.traction, v)
    probes = np.concatenate([points, solution.body_centers])
    u, p, winding = _evaluate(surface, density, probes, solution.viscosity, quadrature, progress)
    inside = winding > 0.5
    rigid = rigid_velocities(probes[inside], solution.center) @ v
    scale = float(np.linalg.norm(rigid_velocities(surface.nodes, solution.center) @ v, axis=1).max())
    interior = None
    if inside.any():  # the volume centroids are inside unless a body is far from convex
        error = float(np.linalg.norm(u[inside] - rigid, axis=1).max())
        interior = error / scale if scale > 0 else error
    n = points.shape[0]
    return in_frame(_masked(points, u[:n], p[:n], winding[:n], interior), v, solution.center, frame)


@dataclass(frozen=True)
class SwimmerFlow:
    """The flow around a swimmer at one instant of its stroke (:func:`swimmer_flow`).

    field : velocity (in ``frame``) and pressure; points and components in
        the body frame's axes, P at the origin.
    surface : the swimmer's shape at ``time``, body frame.
    time : t from the start of the period (time units).
    rigid_velocity : (6,) ``V = (U_P, Omega)`` of the body frame that was
        used, body components (length/time, rad/time).
    frame : "lab" or "body".
    rigid_bodies : the bodies (indices into ``surface``) of rigid parts
        without slip, over which ``field.interior_error`` is measured.
    solve : what the linear solve of the single layer did.
    """

    field: FlowField
    surface: Surface
    time: float
    rigid_velocity: np.ndarray
    frame: str
    rigid_bodies: tuple[int, ...]
    solve: SolveInfo


def single_layer_density(surface: Surface, velocity: np.ndarray, viscosity: float = 1.0, method: str = "auto",
                         quadrature: QuadratureOptions | None = None) -> tuple[np.ndarray, linalg.SolveInfo]:
    """The force density on the fluid whose single layer has the given surface velocity.

    velocity : (N, 3) velocity of the surface at the collocation points, the
        elements' parametric centroids (:func:`bem.geometry.centroids`); any
        motion, rigid or not (a swimmer's rigid motion plus its deformation
        and slip), lab frame (fluid at rest at infinity).
    method : the operator and its solve (:data:`bem.single_layer.METHODS`): "auto" dense up to
        :data:`bem.hmatrix.CROSSOVER_ELEMENTS` elements, the hierarchical matrix above; its memory
        is checked first (:func:`bem.single_layer.single_layer_operator`).
    Returns ``q`` (N, 3), element-constant, in the units of viscosity x
    velocity / length, with ``int_Sk q . n dS = 0`` on every body (the
    deflation, :func:`bem.single_layer.deflation`: ``q`` is fixed up to
    ``c_k n``, which moves no fluid outside the bodies), and what the linear
    solve did.  The single layer carries no net flux through a closed
    surface, so the velocity's flux ``int_Sk u . n dS`` should vanish on
    every body (it does for rigid motion and volume-preserving deformation);
    the part that does not is not represented.  Solved, as
    :func:`bem.towed.solve_towed`, on the surface moved so that its node
    mean is the origin.
    """
    if viscosity <= 0 or not np.isfinite(viscosity):
        raise ValueError(f"viscosity must be positive and finite, got {viscosity}")
    velocity = np.asarray(velocity, dtype=float)
    if velocity.shape != (surface.n_elements, 3) or not np.isfinite(velocity).all():
        raise ValueError(f"velocity must be finite, ({surface.n_elements}, 3), got shape {velocity.shape}")
    operator = single_layer_operator(surface.translated(-local_origin(surface)), method, quadrature, n_rhs=1)
    x, info = operator.solve(velocity.reshape(-1, 1))
    return (8.0 * np.pi * viscosity) * x.reshape(-1, 3), info


def swimmer_flow(swimmer: Swimmer, velocity: Sequence[float], time: float, points: np.ndarray,
                 frame: str = "lab", method: str = "auto", quadrature: QuadratureOptions | None = None,
                 progress: bool = False) -> SwimmerFlow:
    """The flow around ``swimmer`` at ``time`` when its body frame moves with ``velocity``.

    velocity : (6,) ``V = (U_P, Omega)`` of the body frame at ``time``, body
        components, e.g. :meth:`bem.swimming.SwimResult.velocity_at` of the
        swimmer's solved period.
    time : t in time units from the start of the period.
    points : (P, 3) field points in the body frame (P at the origin).
    frame : "lab" (fluid at rest at infinity) or "body" (relative to the body frame).
    method : the operator and its solve (:data:`bem.single_layer.METHODS`, :func:`single_layer_density`).
    quadrature : field quadrature (default :data:`FIELD_QUADRATURE`); progress : a progress bar on stderr.

    The surface velocity at the collocation points is
    ``U + Omega x x + u'``, ``u'`` the shape velocity plus slip (module doc);
    every body is evaluated on its own, so the inside points are told apart
    by body and compared, inside rigid parts without slip, with
    ``U + Omega x x + omega_k x (x - d_k) + d_k'`` (the part's pose
    ``(Rot, d)`` and its rates, :class:`bem.swimmer.Configuration`).

    Raises ValueError, before any work, for a time that is not finite, and for points and velocity
    as :func:`towed_flow` does.
    """
    one_of("frame", frame, FRAMES)
    if not np.isfinite(time):
        raise ValueError(f"time must be finite, got {time}")
    points = check_points(points)
    configuration = swimmer.configuration(float(time))
    surface = configuration.surface
    v = check_velocity(velocity, np.zeros(3), np.concatenate([points, surface.nodes]))
    collocation, normals = centroids(surface)
    third = np.array([1.0 / 3.0])
    own = (shape_velocity(configuration, third, third)
           + swimmer.slip(float(time), collocation[:, None], normals[:, None]))[:, 0]
    origin = np.zeros(3)
    surface_velocity = rigid_velocities(collocation, origin) @ v + own
    density, info = single_layer_density(surface, surface_velocity, swimmer.viscosity, method)
    rigid = tuple(b for b in range(surface.n_bodies)
                  if configuration.rigid_velocity[configuration.part_of_body[b]] is not None
                  and swimmer.parts[configuration.part_of_body[b]].slip is None)
    probes = np.concatenate([points, outward_volumes(surface).centroid[list(rigid)]])
    u, p, winding = _evaluate_bodies(surface, density, probes, swimmer.viscosity, quadrature, progress)
    errors = []
    for b in rigid:
        inside = winding[:, b] > 0.5
        if inside.any():  # the volume centroid is inside unless the body is far from convex
            omega, d_dot, d = configuration.rigid_velocity[configuration.part_of_body[b]]
            x = probes[inside]
            exact = rigid_velocities(x, origin) @ v + np.cross(omega, x - d) + d_dot
            errors.append(float(np.linalg.norm(u[inside] - exact, axis=1).max()))
    scale = float(np.linalg.norm(surface_velocity, axis=1).max())
    interior = None if not errors else (max(errors) / scale if scale > 0 else max(errors))
    n = points.shape[0]
    field = _masked(points, u[:n], p[:n], winding[:n].sum(axis=1), interior)
    return SwimmerFlow(in_frame(field, v, origin, frame), surface, float(time), v, frame, rigid, info)


def in_frame(field: FlowField, velocity: Sequence[float], center: np.ndarray, frame: str) -> FlowField:
    """``field`` in ``frame``: "lab" as it is, "body" minus the rigid velocity ``U + Omega x (x - center)``
    of ``velocity`` = (U, Omega) at every point (module doc); masked points stay NaN."""
    one_of("frame", frame, FRAMES)
    center = check_points(center, "center")[0]
    v = check_velocity(velocity, center, field.points)
    if frame == "lab":
        return field
    rigid = rigid_velocities(field.points, center) @ v
    return replace(field, velocity=field.velocity - rigid)


def single_layer_flow(surface: Surface, density: np.ndarray, points: np.ndarray, viscosity: float,
                      quadrature: QuadratureOptions | None = None, progress: bool = False) -> FlowField:
    """The flow of any element-constant force density on the fluid, ``density`` (N, 3).

    For a body that is not rigid (a swimmer) the density must be the full
    one, rigid and deformation parts combined: ``-f`` of the actual motion.
    ``interior_error`` is ``None`` (the interior flow is then not rigid).

    Raises
    ------
    ValueError
        for a point that is not finite or beyond :data:`LARGEST_COORDINATE` (:func:`check_points`),
        or a density that is not finite or beyond :data:`LARGEST_SPEED` in magnitude.
    """
    points = check_points(points)
    density = np.asarray(density, dtype=float)
    if not (np.isfinite(density).all() and np.abs(density).max(initial=0.0) <= LARGEST_SPEED):
        raise ValueError(f"density must be finite and at most {LARGEST_SPEED:g} in magnitude, got largest "
                         f"{np.abs(density).max():.3g}: scale it down (the flow is linear in it)")
    u, p, winding = _evaluate(surface, density, points, viscosity, quadrature, progress)
    return _masked(points, u, p, winding, None)


def _evaluate(surface: Surface, density: np.ndarray, points: np.ndarray, viscosity: float,
              quadrature: QuadratureOptions | None, progress: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Raw velocity (P, 3), pressure (P,) and winding number (P,) of the single layer, in chunks."""
    if density.shape != (surface.n_elements, 3):
        raise ValueError(f"density must be ({surface.n_elements}, 3), got {density.shape}")
    if not (viscosity > 0 and np.isfinite(viscosity)):
        raise ValueError(f"viscosity must be positive and finite, got {viscosity}")
    disc = discretise(surface, quadrature or FIELD_QUADRATURE)
    column = density[:, :, None]
    n = points.shape[0]
    velocity, pressure, winding = np.empty((n, 3)), np.empty(n), np.empty(n)
    starts = range(0, n, CHUNK_POINTS)
    if progress:
        from tqdm import tqdm
        starts = tqdm(starts, desc="field points", unit="chunk", leave=False)
    for start in starts:
        rows = slice(start, min(start + CHUNK_POINTS, n))
        u, p, w = single_layer_field_and_winding(disc, column, points[rows])
        velocity[rows] = u[:, :, 0] / (8.0 * np.pi * viscosity)
        pressure[rows] = p[:, 0] / (8.0 * np.pi)
        winding[rows] = w
    return velocity, pressure, winding


def _evaluate_bodies(surface: Surface, density: np.ndarray, points: np.ndarray, viscosity: float,
                     quadrature: QuadratureOptions | None,
                     progress: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_evaluate` one body at a time: summed velocity (P, 3) and pressure (P,), and the winding
    number of each body (P, K), so that a point inside is known by its body (the same work as one pass)."""
    n = points.shape[0]
    velocity, pressure, winding = np.zeros((n, 3)), np.zeros(n), np.empty((n, surface.n_bodies))
    for b in range(surface.n_bodies):
        on = surface.body == b
        one = Surface(surface.nodes, surface.elements[on], np.zeros(int(on.sum()), dtype=np.int64))
        u, p, w = _evaluate(one, density[on], points, viscosity, quadrature, progress)
        velocity += u
        pressure += p
        winding[:, b] = w
    return velocity, pressure, winding


def _masked(points: np.ndarray, velocity: np.ndarray, pressure: np.ndarray, winding: np.ndarray,
            interior: float | None) -> FlowField:
    on_surface = np.isnan(winding)
    inside = winding > 0.5
    velocity = np.where(inside[:, None], np.nan, velocity)
    pressure = np.where(inside | on_surface, np.nan, pressure)
    return FlowField(points, velocity, pressure, inside, on_surface, interior)


def write_vtu(path: str, grid: Grid, field: FlowField, field_data: dict[str, object] | None = None) -> None:
    """Write the grid with point data ``velocity`` (P, 3), ``pressure`` (P,), ``inside`` (P,, 0/1).

    Quad cells on a plane, hexahedra in a box (VTK XML unstructured grid,
    readable by meshio and ParaView); NaN marks the masked values.  Written
    atomically; ``field_data`` (name -> numbers of the whole grid: the bodies'
    velocity, the viscosity, the centre, as ``bem flow --out`` writes them) as
    the file's field data (:func:`bem.mesh_io.write_vtu_mesh`).
    """
    if not str(path).endswith(".vtu"):
        raise ValueError(f"{path}: the flow file must end in .vtu")
    mesh = meshio.Mesh(grid.points, [grid.cells()],
                       point_data={"velocity": field.velocity, "pressure": field.pressure,
                                   "inside": field.inside.astype(np.uint8)})
    write_vtu_mesh(path, mesh, field_data)
