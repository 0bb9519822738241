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
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import meshio
import numpy as np

from bem import linalg
from bem.atomic import atomic_path
from bem.geometry import Surface
from bem.failures import ProblemTooLarge
from bem.operator import QuadratureOptions, discretise, single_layer_field_and_winding
from bem.towed import TowedSolution, rigid_velocities

FIELD_QUADRATURE = QuadratureOptions(max_depth=40)
"""Quadrature of field evaluation: the solver's, with 40 subdivision levels near the surface."""

CHUNK_POINTS = 2048
"""Field points per numba call (the unit of the progress bar)."""

BYTES_PER_POINT = 600
"""Peak memory per grid point of ``bem flow`` with a VTU output, with a margin: measured 0.33 kB
for a 100^3 box (the arrays here, meshio's copies and its XML encoding)."""


@dataclass(frozen=True)
class FlowField:
    """Fluid velocity and pressure at field points.

    points : (P, 3) where the field was evaluated (user's length units).
    velocity : (P, 3) fluid velocity, lab frame (fluid at rest at infinity);
        NaN inside the bodies.
    pressure : (P,) pressure relative to infinity; NaN inside and on the
        surface.
    inside : (P,) True where the point lies inside a body.
    on_surface : (P,) True where the point is on the surface to within about
        1e-12 element sizes (velocity valid, pressure NaN).
    interior_error : for rigid motion, ``max |u - (U + Omega x (x - c))|``
        over the inside points (grid points and the bodies' volume centroids)
        of the single layer before masking, per the largest surface speed;
        ``None`` when unknown (no rigid motion given, or no point inside).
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
        return tuple(a.size for a in self.axes)

    @property
    def size(self) -> int:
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


def check_memory(n_points: int) -> None:
    """Refuse a grid whose field and output do not fit in memory (:class:`ProblemTooLarge`, one line)."""
    need = BYTES_PER_POINT * n_points
    have = linalg.available_memory()
    if need > 0.5 * have:
        raise ProblemTooLarge(f"{n_points} field points need about {need / 2**30:.1f} GiB but "
                              f"{have / 2**30:.1f} GiB are available: use a lower resolution "
                              f"(at most about {int(0.5 * have / BYTES_PER_POINT)} points)")


def towed_flow(solution: TowedSolution, velocity: Sequence[float], points: np.ndarray,
               quadrature: QuadratureOptions | None = None, progress: bool = False) -> FlowField:
    """The flow when the bodies of ``solution`` move rigidly with ``velocity``.

    velocity : (6,) ``(Ux, Uy, Uz, Ox, Oy, Oz)``, translation of
        ``solution.center`` and angular velocity (rad / time) of all bodies
        together.
    points : (P, 3) field points, anywhere (inside points come back masked).
    quadrature : field quadrature (default :data:`FIELD_QUADRATURE`).
    progress : show a progress bar on stderr.
    """
    v = np.asarray(velocity, dtype=float).reshape(6)
    surface = solution.surface
    density = -np.einsum("nac,c->na", solution.traction, v)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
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
    return _masked(points, u[:n], p[:n], winding[:n], interior)


def single_layer_flow(surface: Surface, density: np.ndarray, points: np.ndarray, viscosity: float,
                      quadrature: QuadratureOptions | None = None, progress: bool = False) -> FlowField:
    """The flow of any element-constant force density on the fluid, ``density`` (N, 3).

    For a body that is not rigid (a swimmer) the density must be the full
    one, rigid and deformation parts combined: ``-f`` of the actual motion.
    ``interior_error`` is ``None`` (the interior flow is then not rigid).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    u, p, winding = _evaluate(surface, np.asarray(density, dtype=float), points, viscosity, quadrature, progress)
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


def _masked(points: np.ndarray, velocity: np.ndarray, pressure: np.ndarray, winding: np.ndarray,
            interior: float | None) -> FlowField:
    on_surface = np.isnan(winding)
    inside = winding > 0.5
    velocity = np.where(inside[:, None], np.nan, velocity)
    pressure = np.where(inside | on_surface, np.nan, pressure)
    return FlowField(points, velocity, pressure, inside, on_surface, interior)


def write_vtu(path: str, grid: Grid, field: FlowField) -> None:
    """Write the grid with point data ``velocity`` (P, 3), ``pressure`` (P,), ``inside`` (P,, 0/1).

    Quad cells on a plane, hexahedra in a box (VTK XML unstructured grid,
    readable by meshio and ParaView); NaN marks the masked values.  Written
    atomically (:func:`bem.atomic.atomic_path`).
    """
    if not str(path).endswith(".vtu"):
        raise ValueError(f"{path}: the flow file must end in .vtu")
    mesh = meshio.Mesh(grid.points, [grid.cells()],
                       point_data={"velocity": field.velocity, "pressure": field.pressure,
                                   "inside": field.inside.astype(np.uint8)})
    with atomic_path(path) as temporary:
        meshio.write(temporary, mesh, file_format="vtu")
