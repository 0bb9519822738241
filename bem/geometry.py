"""Curved 6-node triangulated surfaces: the geometry every solve works on.

A :class:`Surface` holds one or more closed components ("bodies") made of
isoparametric quadratic triangles.  Node order inside an element follows
Gmsh / VTK / meshio ``triangle6``::

    0, 1, 2   corners, counter-clockwise seen from the fluid (outward normal
              ``(x1 - x0) x (x2 - x0)`` points into the fluid)
    3, 4, 5   edge nodes on edges 0-1, 1-2, 2-0

The parametric coordinates ``(s, t)`` live on the reference triangle
``s >= 0, t >= 0, s + t <= 1`` with corner 0 at ``(0, 0)``, corner 1 at
``(1, 0)`` and corner 2 at ``(0, 1)``.  Lengths are in the user's units.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bem.quadrature import TriangleRule, gauss_triangle

_MAX_LISTED = 5
"""Element indices quoted in a :class:`MeshError` message."""


class MeshError(ValueError):
    """A mesh that cannot be solved on; ``str(err)`` is one line naming the fix.

    Raised by :class:`Surface` for arrays that are no surface (wrong shape
    or type, NaN/inf nodes, indices out of range), by
    :func:`bem.mesh_io.load_surface` for every defect of a file or mesh
    object (:mod:`bem.mesh_checks`) and by :func:`outward_volumes` for
    inward bodies.
    """


def mesh_error(name: str, defect: str, fix: str, elements: np.ndarray | None = None) -> MeshError:
    """``<name>: <defect> in <n> element(s) (e.g. ...): <fix>`` (element part optional)."""
    if elements is None:
        return MeshError(f"{name}: {defect}: {fix}")
    elements = np.unique(elements)
    listed = ", ".join(str(int(e)) for e in elements[:_MAX_LISTED])
    if elements.size > _MAX_LISTED:
        listed += ", ..."
    return MeshError(f"{name}: {defect} in {elements.size} element(s) (e.g. {listed}): {fix}")


def real_array(value, dtype: type, field: str, name: str = "Surface") -> np.ndarray:
    """``value`` as a contiguous array of ``dtype`` (``np.float64`` or ``np.int64``).

    MeshError instead of numpy's silent casts: ragged nested sequences,
    complex values (imaginary part dropped), non-integer indices (truncated)
    or non-numbers.  Empty arrays of any numeric type pass.  ``field`` and
    ``name`` (the mesh's) go into the message.
    """
    try:
        array = np.asarray(value)
    except ValueError:  # ragged nested sequences
        array = np.empty(0, dtype=object)
    allowed = "iuf" if dtype is np.float64 else "iu"
    if array.dtype.kind == "O":
        raise mesh_error(name, f"{field} is a ragged or non-numeric array",
                         f"pass {field} as one rectangular array of numbers")
    if array.dtype.kind == "c":
        raise mesh_error(name, f"{field} has complex dtype {array.dtype}", f"pass real {field}")
    if array.dtype.kind not in allowed and not (array.size == 0 and array.dtype.kind in "iuf"):
        kind = "real numbers" if dtype is np.float64 else "integers"
        raise mesh_error(name, f"{field} has dtype {array.dtype}", f"pass {field} as {kind}")
    return np.ascontiguousarray(array, dtype=dtype)


@dataclass(frozen=True)
class Surface:
    """A set of closed surfaces discretised by 6-node triangles.

    Attributes
    ----------
    nodes : (n_nodes, 3) float64
        Node coordinates.
    elements : (n_elements, 6) int64
        Node indices per element, in the ``triangle6`` order above.
    body : (n_elements,) int64
        Index ``0 .. n_bodies - 1`` of the closed component each element
        belongs to.

    Raises
    ------
    MeshError
        If the arrays are no surface: wrong shapes, ragged, complex or
        non-integer index arrays, node indices out of range, NaN or infinite
        coordinates of a node an element uses, negative body indices.  The
        topology (closed, oriented, apart) is checked by
        :func:`bem.mesh_checks.check_surface`, the orientation of a hand-built
        surface by :func:`outward_volumes` before a solve.
    """

    nodes: np.ndarray
    elements: np.ndarray
    body: np.ndarray

    def __post_init__(self) -> None:
        nodes = real_array(self.nodes, np.float64, "nodes")
        elements = real_array(self.elements, np.int64, "elements")
        body = real_array(self.body, np.int64, "body")
        if nodes.ndim != 2 or nodes.shape[1] != 3:
            raise mesh_error("Surface", f"nodes have shape {nodes.shape}", "pass node coordinates (n, 3)")
        if elements.ndim != 2 or elements.shape[1] != 6:
            raise mesh_error("Surface", f"elements have shape {elements.shape}",
                             "pass 6 node indices per element, (m, 6)")
        if body.shape != (elements.shape[0],):
            raise mesh_error("Surface", f"body has shape {body.shape}",
                             f"pass one body index per element, ({elements.shape[0]},)")
        out_of_range = ((elements < 0) | (elements >= nodes.shape[0])).any(axis=1)
        if out_of_range.any():
            raise mesh_error("Surface", f"node index out of range 0..{nodes.shape[0] - 1}",
                             "make every element index an existing node (0-based)", np.flatnonzero(out_of_range))
        not_finite = ~np.isfinite(nodes[elements]).all(axis=(1, 2))
        if not_finite.any():
            raise mesh_error("Surface", "NaN or infinite node coordinates", "fix or remove these nodes",
                             np.flatnonzero(not_finite))
        if (body < 0).any():
            raise mesh_error("Surface", "negative body index", "number the bodies 0, 1, ...",
                             np.flatnonzero(body < 0))
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "elements", elements)
        object.__setattr__(self, "body", body)

    @property
    def n_elements(self) -> int:
        """Number of elements m (rows of ``elements``)."""
        return int(self.elements.shape[0])

    @property
    def n_bodies(self) -> int:
        """Number of closed components K (``body.max() + 1``; 0 for an empty surface)."""
        return int(self.body.max()) + 1 if self.body.size else 0

    def element_nodes(self) -> np.ndarray:
        """Node coordinates per element, shape ``(n_elements, 6, 3)``."""
        return self.nodes[self.elements]

    def translated(self, shift: np.ndarray) -> "Surface":
        """The same surface with every node moved by ``shift`` (3,), in length units."""
        return Surface(self.nodes + np.asarray(shift, float), self.elements, self.body)


def from_triangles(points: np.ndarray, triangles: np.ndarray,
                   body: np.ndarray | None = None) -> Surface:
    """Flat 3-node triangles as 6-node elements with straight edges.

    Each edge gets one shared mid-edge node at its midpoint, so the 6-node
    surface is exactly the flat one and the same solver serves both.

    Parameters
    ----------
    points : (n, 3) float
    triangles : (m, 3) int, counter-clockwise seen from outside
    body : (m,) int, optional; component index per triangle (default all 0)
    """
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    mid = 0.5 * (points[unique[:, 0]] + points[unique[:, 1]])
    m = triangles.shape[0]
    edge_node = points.shape[0] + inverse.reshape(3, m).T
    elements = np.concatenate([triangles, edge_node], axis=1)
    if body is None:
        body = np.zeros(m, dtype=np.int64)
    return Surface(np.concatenate([points, mid]), elements, body)


def concatenate(surfaces: list[Surface]) -> Surface:
    """Join surfaces into one; bodies are renumbered consecutively."""
    nodes, elements, body = [], [], []
    node_offset, body_offset = 0, 0
    for s in surfaces:
        nodes.append(s.nodes)
        elements.append(s.elements + node_offset)
        body.append(s.body + body_offset)
        node_offset += s.nodes.shape[0]
        body_offset += s.n_bodies
    return Surface(np.concatenate(nodes), np.concatenate(elements), np.concatenate(body))


# ---------------------------------------------------------------------------
# Shape functions of the quadratic triangle

def shape_functions(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Quadratic shape functions ``N_k(s, t)``, shape ``(..., 6)``."""
    u = 1.0 - s - t
    return np.stack([u * (2 * u - 1), s * (2 * s - 1), t * (2 * t - 1),
                     4 * u * s, 4 * s * t, 4 * t * u], axis=-1)


def shape_derivatives(s: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``dN/ds`` and ``dN/dt``, each shape ``(..., 6)``."""
    u = 1.0 - s - t
    ds = np.stack([1 - 4 * u, 4 * s - 1, 0 * s, 4 * (u - s), 4 * t, -4 * t], axis=-1)
    dt = np.stack([1 - 4 * u, 0 * s, 4 * t - 1, -4 * s, 4 * s, 4 * (u - t)], axis=-1)
    return ds, dt


@dataclass(frozen=True)
class SurfaceSamples:
    """Points, area weights and unit normals at a rule's points on every element.

    ``points``: (m, q, 3); ``weights``: (m, q), ``w * |x_s x x_t|`` so that
    ``sum(weights * g)`` approximates ``integral g dS``; ``normals``: (m, q, 3)
    outward unit normals.
    """

    points: np.ndarray
    weights: np.ndarray
    normals: np.ndarray


def sample(surface: Surface, rule: TriangleRule) -> SurfaceSamples:
    """Evaluate the isoparametric map at the points of ``rule`` on every element.

    ``rule.s, rule.t, rule.w`` are either (q,), the same rule on every
    element, or (m, q), one rule per element.
    """
    m = surface.n_elements
    s, t, w = (np.ascontiguousarray(np.broadcast_to(a, (m, a.shape[-1])), dtype=np.float64)
               for a in (rule.s, rule.t, rule.w))
    points = np.empty((m, s.shape[1], 3))
    weights = np.empty((m, s.shape[1]))
    normals = np.empty((m, s.shape[1], 3))
    from bem import kernels  # numba: loaded on first use, not with the package (bem --help)

    kernels.map_points(np.ascontiguousarray(surface.element_nodes()), s, t, w, points, weights, normals)
    return SurfaceSamples(points, weights, normals)


def metric_factors(surface: Surface, s: float, t: float) -> np.ndarray:
    """Upper-triangular ``L`` (m, 2, 2) with ``L^T L = J^T J`` at ``(s, t)``.

    ``J = [x_s, x_t]`` is the 3x2 Jacobian of each element's map; ``|L dxi|``
    is the physical length of a small parametric step ``dxi``.
    """
    x = surface.element_nodes()
    ds, dt = shape_derivatives(np.array(s), np.array(t))
    xs = np.einsum("k,mkd->md", ds, x)
    xt = np.einsum("k,mkd->md", dt, x)
    l11 = np.linalg.norm(xs, axis=1)
    l12 = np.einsum("md,md->m", xs, xt) / l11
    l22 = np.sqrt(np.einsum("md,md->m", xt, xt) - l12 ** 2)
    out = np.zeros((surface.n_elements, 2, 2))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 1] = l11, l12, l22
    return out


def centroids(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """Collocation points and unit normals at the parametric centroid ``(1/3, 1/3)``."""
    third = np.array([1.0 / 3.0])
    c = sample(surface, TriangleRule(third, third, np.array([0.5])))
    return c.points[:, 0], c.normals[:, 0]


@dataclass(frozen=True)
class ElementMoments:
    """Exact (to round-off) surface moments per element.

    ``area``: (m,); ``first``: (m, 3) ``integral x dS``;
    ``normal``: (m, 3) ``integral n dS``.
    """

    area: np.ndarray
    first: np.ndarray
    normal: np.ndarray


def element_moments(surface: Surface) -> ElementMoments:
    """Area, first moment and integrated normal of each element (:class:`ElementMoments`), by an
    8-point Gauss rule, exact to round-off on the quadratic elements."""
    smp = sample(surface, gauss_triangle(8))
    area = smp.weights.sum(axis=1)
    first = np.einsum("mq,mqd->md", smp.weights, smp.points)
    normal = np.einsum("mq,mqd->md", smp.weights, smp.normals)
    return ElementMoments(area, first, normal)


def body_frames(surface: Surface) -> tuple[Surface, np.ndarray]:
    """Each body moved so that the mean of its element nodes is the origin.

    Returns the moved surface and the (K, 3) ``offset`` of each body, so that
    ``x = x_local + offset[k]`` on body k.  Moments integrated about the
    global origin cancel for a body far from it (``int |x|^2 n dS`` of a
    body of size a at distance D loses ``(D/a)^2`` of its digits); about the
    body's own node mean nothing cancels.  The nodes are duplicated per
    element so that a node shared by two bodies moves with each.
    """
    x = surface.element_nodes()
    k = surface.n_bodies
    count = 6.0 * np.bincount(surface.body, minlength=k)
    offset = np.stack([np.bincount(surface.body, x[:, :, d].sum(axis=1), minlength=k) for d in range(3)],
                      axis=1) / count[:, None]
    m = surface.n_elements
    local = x - offset[surface.body][:, None, :]
    return Surface(local.reshape(-1, 3), np.arange(6 * m).reshape(m, 6), surface.body), offset


@dataclass(frozen=True)
class BodyVolume:
    """Volume and volume centroid of each closed component (divergence theorem).

    ``volume``: (K,) ; ``centroid``: (K, 3).  A negative volume means the
    component's normals point inward.
    """

    volume: np.ndarray
    centroid: np.ndarray


def body_volumes(surface: Surface) -> BodyVolume:
    """``V = (1/3) int x.n dS`` and ``x_G = (1/2V) int |x|^2 n dS`` per body.

    Both are integrated with x measured from the body's node mean
    (:func:`body_frames`), so that they do not depend on where the body
    sits.  For quadratic elements the integrands are polynomials of degree
    6 in ``(s, t)`` (times the Jacobian vector, which the rule integrates as
    a polynomial because ``n dS = x_s x x_t ds dt``); the degree-8 rule makes
    both exact to round-off.
    """
    samples, offset = body_samples(surface)
    volume, centroid = frame_volumes(samples, surface.body, surface.n_bodies)
    return BodyVolume(volume, offset + centroid)


def body_samples(surface: Surface) -> tuple[SurfaceSamples, np.ndarray]:
    """The degree-8 rule's samples (:func:`sample`) of each body about its own node mean
    (:func:`body_frames`), and the (K, 3) node means: what the moments of :func:`body_volumes`
    and :func:`bem.mass.mass_properties` integrate."""
    local, offset = body_frames(surface)
    return sample(local, gauss_triangle(8)), offset


def frame_volumes(samples: SurfaceSamples, body: np.ndarray, n_bodies: int) -> tuple[np.ndarray, np.ndarray]:
    """(K,) volume and (K, 3) volume centroid of each body from :func:`body_samples` (the centroid
    about the body's node mean)."""
    nds = samples.normals * samples.weights[..., None]
    vol_e = np.einsum("mqd,mqd->m", samples.points, nds) / 3.0
    mom_e = 0.5 * np.einsum("mq,mqd->md", np.einsum("mqd,mqd->mq", samples.points, samples.points), nds)
    volume = np.bincount(body, vol_e, minlength=n_bodies)
    moment = np.stack([np.bincount(body, mom_e[:, d], minlength=n_bodies) for d in range(3)], axis=1)
    return volume, moment / volume[:, None]


def outward_volumes(surface: Surface) -> BodyVolume:
    """:func:`body_volumes`, refusing any body whose volume is not positive.

    A negative volume means the body's normals point into it (corners
    clockwise seen from the fluid); solving on it would give tractions of
    the wrong sign, so it is refused rather than flipped behind the caller's
    back (:func:`bem.mesh_io.load_surface` flips inward bodies and says so).

    Raises
    ------
    MeshError
        Naming the first such body and its elements.
    """
    vols = body_volumes(surface)
    bad = np.flatnonzero(~(vols.volume > 0))
    if bad.size:
        k = int(bad[0])
        raise mesh_error("Surface", f"body {k} has volume {vols.volume[k]:.6g} <= 0 (normals point inward)",
                         "reverse the node order of its elements ([0, 2, 1, 5, 4, 3]) or read the mesh "
                         "with bem.load_surface, which flips inward bodies", np.flatnonzero(surface.body == k))
    return vols


# ---------------------------------------------------------------------------
# Flat input: how far the facets are from a smooth surface, and a curved fit

FLAT_TOLERANCE = 1e-9
"""An element is flat when each edge node lies within this fraction of its edge's length of the
edge's midpoint (what :func:`from_triangles` makes of 3-node input, to round-off)."""

CREASE_ANGLE = 60.0
"""Largest angle (degrees) between the normals of two facets that share an edge for
:func:`curved_fit` to take them as samples of one smooth surface.  An icosphere's facets meet at
22 deg at 80 facets and 11 deg at 320; a cube's at 90 deg: its edges are the geometry, not a
sampling artefact, and are not rounded off.  The tips of a 600-element 1:2:4 ellipsoid
(meshes.ellipsoid) meet at 43 deg."""


def flat_elements(surface: Surface) -> np.ndarray:
    """(m,) bool: the elements whose three edge nodes sit at their edges' midpoints
    (:data:`FLAT_TOLERANCE`): straight-edged facets, as 3-node input becomes."""
    x = surface.element_nodes()
    off = 0.0
    for a, b, mid in ((0, 1, 3), (1, 2, 4), (2, 0, 5)):
        length = np.linalg.norm(x[:, b] - x[:, a], axis=1)
        gap = np.linalg.norm(x[:, mid] - 0.5 * (x[:, a] + x[:, b]), axis=1)
        off = np.maximum(off, gap / np.where(length > 0, length, 1.0))
    return off <= FLAT_TOLERANCE


def vertex_normals(surface: Surface) -> np.ndarray:
    """(n_nodes, 3) unit normals at the corner nodes from the facets (corner triangles) that meet
    there, each facet's ``e1 x e2`` weighted by ``1 / (|e1|^2 |e2|^2)``, e1 and e2 its two edges
    from the node (Max, "Weights for computing vertex normals from facet normals", 1999): exact
    for vertices on a sphere (the area-weighted mean is 1.2e-2 rad off on a 1280-facet
    icosphere), and as good as it elsewhere; zero rows at edge nodes."""
    x, corners = surface.nodes, surface.elements[:, :3]
    total = np.zeros_like(x)
    for k in range(3):
        node, e1, e2 = corners[:, k], x[corners[:, (k + 1) % 3]], x[corners[:, (k + 2) % 3]]
        e1, e2 = e1 - x[node], e2 - x[node]
        weight = np.einsum("md,md->m", e1, e1) * np.einsum("md,md->m", e2, e2)
        np.add.at(total, node, np.cross(e1, e2) / weight[:, None])
    size = np.linalg.norm(total, axis=1)
    return np.divide(total, size[:, None], out=np.zeros_like(total), where=size[:, None] > 0)


def _crease_elements(surface: Surface) -> tuple[np.ndarray, float]:
    """Elements with an edge where two facets meet at more than :data:`CREASE_ANGLE`, and the
    largest such angle (degrees) over the surface."""
    x, el = surface.nodes, surface.elements
    facet = np.cross(x[el[:, 1]] - x[el[:, 0]], x[el[:, 2]] - x[el[:, 0]])
    facet /= np.linalg.norm(facet, axis=1)[:, None]
    mids = el[:, 3:].ravel()  # one edge node per edge, shared by the two facets of the edge
    order = np.argsort(mids, kind="stable")
    owner = np.repeat(np.arange(len(el)), 3)[order]
    first, second = owner[0::2], owner[1::2]
    cosine = np.clip(np.einsum("ed,ed->e", facet[first], facet[second]), -1.0, 1.0)
    angle = np.degrees(np.arccos(cosine))
    sharp = angle > CREASE_ANGLE
    return np.unique(np.concatenate([first[sharp], second[sharp]])), float(angle.max())


def curved_fit(surface: Surface, name: str = "Surface") -> Surface:
    """Flat facets raised to curved 6-node elements on the smooth surface their vertex normals imply.

    Every edge node moves to the midpoint of the cubic curve of a curved PN triangle (Vlachos,
    Peters, Boyd and Mitchell, "Curved PN triangles", 2001) through its edge's two corners
    ``P0, P1`` with their vertex normals ``N0, N1`` (:func:`vertex_normals`):

        x_mid = (P0 + P1) / 2 - (w01 N0 + w10 N1) / 8,   w01 = (P1 - P0) . N0,  w10 = (P0 - P1) . N1,

    the Bezier edge's point at its parameter 1/2.  On a sphere with exact normals it lies
    ``(3/8) alpha^4`` of the radius inside (alpha half the angle the edge subtends), against
    ``alpha^2 / 2`` for the straight midpoint; corners do not move.  A 1280-facet icosphere's
    drag goes from 3.3e-3 to 1.9e-5 off Stokes' law
    (``tests/test_mesh_io.py::test_curved_fit_of_flat_spheres_and_spheroids``).

    Raises
    ------
    MeshError
        An element that is not flat (the surface has curved elements already), or facets that meet
        at a sharp edge (above :data:`CREASE_ANGLE`: a fit would round it off), or an edge node not
        shared by exactly two elements (the surface is not closed).
    """
    flat = flat_elements(surface)
    if not flat.all():
        raise mesh_error(name, "has curved 6-node elements already", "fit only flat (3-node) input",
                         np.flatnonzero(~flat))
    counts = np.bincount(surface.elements[:, 3:].ravel(), minlength=len(surface.nodes))
    open_edges = (counts[surface.elements[:, 3:]] != 2).any(axis=1)
    if open_edges.any():
        raise mesh_error(name, "has edges not shared by exactly two elements", "close the surface before "
                         "fitting it (bem.load_surface checks it)", np.flatnonzero(open_edges))
    sharp, largest = _crease_elements(surface)
    if sharp.size:
        raise mesh_error(name, f"has sharp edges: facets meet at up to {largest:.3g} deg, above the "
                         f"{CREASE_ANGLE:g} deg a smooth fit takes", "leave the flat facets as they are "
                         "(the edges are the body's), or refine the mesh", sharp)
    x, el = surface.nodes, surface.elements
    normal = vertex_normals(surface)
    nodes = x.copy()
    for a, b, mid in ((0, 1, 3), (1, 2, 4), (2, 0, 5)):
        p0, p1, n0, n1 = x[el[:, a]], x[el[:, b]], normal[el[:, a]], normal[el[:, b]]
        w01 = np.einsum("md,md->m", p1 - p0, n0)[:, None]
        w10 = np.einsum("md,md->m", p0 - p1, n1)[:, None]
        nodes[el[:, mid]] = 0.5 * (p0 + p1) - (w01 * n0 + w10 * n1) / 8.0
    return Surface(nodes, el, surface.body)


def facet_error(surface: Surface) -> float | None:
    """How far flat facets are from the smooth body they sample: the largest relative volume
    difference ``|V_flat / V_fit - 1|`` over the bodies, the fit of :func:`curved_fit`.

    It measures the error of a flat mesh where the solver's own diagnostics cannot see it: on
    icospheres of 80 to 1280 facets the drag is off by 0.39-0.42 of it and the rotational
    resistance by 1.17-1.23 (sizes scale as V^(1/3) and V), on a 1:1:2 spheroid by 0.40 and 1.22
    (``tests/test_mesh_io.py::test_facet_error_says_the_geometry_bounds_a_flat_mesh``).  None
    when the surface has a curved element, sharp edges (the facets are the body) or an open edge:
    then there is no fit to compare with.
    """
    if not flat_elements(surface).all():
        return None
    try:
        fit = curved_fit(surface)
    except MeshError:
        return None
    return float(np.abs(body_volumes(surface).volume / body_volumes(fit).volume - 1).max())
