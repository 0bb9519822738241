"""Checks and repairs that turn raw mesh arrays into a solvable :class:`bem.geometry.Surface`.

:func:`check_surface` runs them in order on ``points (n, 3)`` and
``cells (m, 3|6)``: closed, consistently and outwardly oriented bodies that
do not overlap.  Repairs are made silently (duplicate nodes merged) or with a
note (inward bodies flipped); every defect raises :class:`MeshError` with a
one-line message ``<name>: <defect> in <count> element(s) (e.g. i, j, ...):
<fix>`` (:func:`mesh_error`), element indices being 0-based positions among
the input's triangle cells.  Reading files and objects is
:mod:`bem.mesh_io`'s job.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from bem.geometry import Surface, body_volumes, from_triangles, mesh_error, shape_derivatives

MERGE_TOLERANCE = 1e-10
"""Nodes closer than this times the bounding-box diagonal are one node."""

DEGENERATE_AREA = 1e-12
"""Elements with corner-triangle area below this times the mean are degenerate."""

SLIVER_RATIO = 1e-6
"""Smallest ratio of an element's smallest height to its longest edge (its corner triangle's
``2 A / L_max^2``; 0.87 equilateral): below it an element is a sliver, refused.  Measured on the
320-element flat sphere with one element split by a node moved off the middle of an edge by q
edge lengths: the drag is right to 1e-7 down to q = 2e-8, and the solve fails (a singular matrix)
at 1e-8; 1e-6 leaves a factor 50 of margin, far below the worst built-in element (0.106, the
10:1 ellipsoid of 2000 elements; the 1280-element sphere 0.69)."""

FLIP_TRIANGLE6 = np.array([0, 2, 1, 5, 4, 3])
"""``triangle6`` node order of the same element with the opposite normal."""

MAX_NORMAL_TURN = 75.0
"""Largest angle (degrees) between a 6-node element's normal ``x_s x x_t`` and its corners' plane normal.

Measured with :func:`normal_turn` (``tests/test_mesh_checks.py`` repeats
these): built-in meshes reach 5.4 deg (``sphere`` 1280 elements), 13.9 deg (``ellipsoid``
(1, 2, 3) 2000), 49.8 deg (``ellipsoid`` (10, 1, 1) 2000, the sharp tips),
54.8 deg (``ellipsoid`` (4, 1, 1) 100, the worst found), 12.8 deg
(``capsule`` and ``scallop`` arms at 1200), 10.9 deg (``legendre_sphere``
{2: 0.3, 3: 0.1} 1280), 34.8 deg (``sphere`` 20 elements).  On the
1280-element sphere, one edge node moved along its edge by 0.25 of the edge
length gives 88 deg (the quarter-point: the Jacobian vanishes at a corner),
by 0.35 gives 164 deg (folded: Jacobian reversed); moved across the edge in
the tangent plane by 0.4 gives 175 deg; moved off the surface along the
normal by 0.5, 0.7 and 1.0 edge lengths gives 67, 72 and 77 deg.  75 deg
leaves 20 deg of margin above every built-in mesh; the price is that an edge
node pushed off the surface by less than about 0.9 edge lengths is not
refused (it gives the same normal turn as a coarse element on a sharply
curved valid surface).
"""

_MAX_PROBES = 64  # elements whose sides are probed for overlapping bodies
_LATTICE = 4  # the Jacobian check samples (i, j) / _LATTICE, i + j <= _LATTICE
_CHUNK = 1 << 16  # candidate triangle pairs per exact intersection test


# ---------------------------------------------------------------------------
# Checks on nodes and elements

def _used_nodes(points: np.ndarray, cells: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Drop nodes no element uses (Gmsh keeps geometry points); check index range."""
    cells = np.asarray(cells, dtype=np.int64)
    bad = np.flatnonzero(((cells < 0) | (cells >= len(points))).any(axis=1))
    if bad.size:
        raise mesh_error(name, f"node index out of range 0..{len(points) - 1}", "make every element index "
                         "an existing node (0-based)", bad)
    used, inverse = np.unique(cells, return_inverse=True)
    return points[used], inverse.reshape(cells.shape)


def _check_finite(points: np.ndarray, cells: np.ndarray, name: str) -> None:
    bad = np.flatnonzero(~np.isfinite(points[cells]).all(axis=(1, 2)))
    if bad.size:
        raise mesh_error(name, "NaN or infinite node coordinates", "fix or remove these nodes", bad)


def _merge_duplicate_nodes(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Make nodes within ``MERGE_TOLERANCE`` x bounding-box diagonal one node.

    Clusters are the connected components of the "closer than the tolerance"
    relation; each keeps the coordinates of its lowest-numbered node.
    Corner and edge nodes are merged alike.
    """
    tolerance = MERGE_TOLERANCE * np.linalg.norm(np.ptp(points, axis=0))
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_clusters, cluster = connected_components(graph, directed=False)
    first = np.full(n_clusters, n)
    np.minimum.at(first, cluster, np.arange(n))
    order = np.argsort(first)
    renumber = np.empty(n_clusters, dtype=np.int64)
    renumber[order] = np.arange(n_clusters)
    return points[first[order]], renumber[cluster][cells]


def _check_degenerate(points: np.ndarray, cells: np.ndarray, name: str) -> None:
    """Repeated node in an element, corner-triangle area below the threshold, or a sliver
(:data:`SLIVER_RATIO`)."""
    sorted_nodes = np.sort(cells, axis=1)
    repeated = (sorted_nodes[:, 1:] == sorted_nodes[:, :-1]).any(axis=1)
    x = points[cells[:, :3]]
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    bad = np.flatnonzero(repeated | (area <= DEGENERATE_AREA * area.mean()))
    if bad.size:
        raise mesh_error(name, "degenerate elements (zero area or a repeated node)",
                         "remove or repair these elements", bad)
    edges = np.linalg.norm(x - np.roll(x, 1, axis=1), axis=2).max(axis=1)
    ratio = 2.0 * area / edges ** 2
    slivers = np.flatnonzero(ratio < SLIVER_RATIO)
    if slivers.size:
        worst = int(slivers[np.argmin(ratio[slivers])])
        raise mesh_error(name, f"sliver elements, smallest height / longest edge below {SLIVER_RATIO:g} (element "
                         f"{worst}: {ratio[worst]:.2g}, area {area[worst]:.3g} for a longest edge of "
                         f"{edges[worst]:.3g})", "remesh them, e.g. collapse their shortest edge or flip the "
                         "edge they share with a neighbour", slivers)


def _check_duplicate_faces(points: np.ndarray, cells: np.ndarray, name: str) -> None:
    """No two elements with the same three corners (unless bodies overlapping on a shared grid made them)."""
    _, inverse, counts = np.unique(np.sort(cells[:, :3], axis=1), axis=0,
                                   return_inverse=True, return_counts=True)
    bad = np.flatnonzero(counts[inverse.ravel()] > 1)
    if bad.size:
        _check_not_overlapping(points, cells, bad, name, probe_defects=False)
        raise mesh_error(name, "duplicate elements (same three corners)",
                         "delete the repeated copies", bad)


def _bodies(corners: np.ndarray) -> np.ndarray:
    """Component index per element through shared corners, numbered by first appearance."""
    n = corners.max() + 1
    graph = coo_matrix((np.ones(2 * len(corners)),
                        (corners[:, [0, 1]].ravel(), corners[:, [1, 2]].ravel())), shape=(n, n))
    _, node_label = connected_components(graph, directed=False)
    label = node_label[corners[:, 0]]
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[inverse.ravel()]


@dataclass(frozen=True)
class _Edges:
    """Half-edges ``h = k m + e`` (edge k of element e: corners k -> k+1 mod 3).

    ``edge``: (3m,) undirected edge index per half-edge; ``count``: elements
    per undirected edge; ``forward``: whether the half-edge runs from the
    lower to the higher node index.
    """

    edge: np.ndarray
    count: np.ndarray
    forward: np.ndarray

    def pairs(self) -> np.ndarray:
        """The two half-edges of every edge, (n_edges, 2); valid once every count is 2."""
        return np.argsort(self.edge, kind="stable").reshape(-1, 2)


def _edges(corners: np.ndarray) -> _Edges:
    half = np.concatenate([corners[:, [0, 1]], corners[:, [1, 2]], corners[:, [2, 0]]])
    _, edge, count = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True, return_counts=True)
    return _Edges(edge.ravel(), count, half[:, 0] < half[:, 1])


def _check_closed(points: np.ndarray, cells: np.ndarray, edges: _Edges, name: str) -> None:
    """Every edge in exactly two elements; for 6-node input, both share its edge node.

    Edges in more than two elements (non-manifold) are reported before
    boundary edges (holes), and only once overlapping bodies are ruled out
    (:func:`_check_not_overlapping`).
    """
    m = len(cells)
    branch = edges.count > 2
    if branch.any():
        bad = np.flatnonzero(branch[edges.edge]) % m
        _check_not_overlapping(points, cells, bad, name)
        raise mesh_error(name, f"non-manifold surface ({int(branch.sum())} edge(s) shared by more than two "
                         "elements)", "separate the surfaces so that every edge belongs to exactly two elements",
                         bad)
    boundary = edges.count == 1
    if boundary.any():
        raise mesh_error(name, f"surface not closed ({int(boundary.sum())} boundary edge(s))",
                         "close the holes so that every edge belongs to exactly two elements",
                         np.flatnonzero(boundary[edges.edge]) % m)
    if cells.shape[1] == 6:
        halves = edges.pairs()
        mid = cells[:, 3:].T.ravel()  # half-edge h has its edge node at mid[h]
        split = halves[mid[halves[:, 0]] != mid[halves[:, 1]]]
        if split.size:
            raise mesh_error(name, "neighbouring elements have different edge nodes on a shared edge",
                             "make adjacent 6-node elements share their mid-edge node", split.ravel() % m)


def normal_turn(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Largest angle (degrees) per element between its normal and its corners' plane normal, (m,).

    At the 15 points ``(s, t) = (i, j) / 4`` (corners, edge midpoints and
    interior points) the angle between the Jacobian normal ``x_s x x_t`` of
    the quadratic map of a ``triangle6`` element (``cells`` (m, 6)) and the
    flat normal ``(x1 - x0) x (x2 - x0)``.  0 for a flat element; about the
    angle the surface turns over the element for a curved one; above 90 deg
    where the Jacobian changes sign (the element folds over).
    ``x_s x x_t`` is quadratic in ``(s, t)``, so a reversal confined between
    lattice points (narrower than 1/4 of the element) would be missed.  A
    vanishing Jacobian counts as 90 deg.
    """
    i, j = np.meshgrid(np.arange(_LATTICE + 1), np.arange(_LATTICE + 1), indexing="ij")
    on = i + j <= _LATTICE
    ds, dt = shape_derivatives(i[on] / _LATTICE, j[on] / _LATTICE)  # (15, 6)
    x = points[cells]
    jacobian = np.cross(np.einsum("qk,mkd->mqd", ds, x), np.einsum("qk,mkd->mqd", dt, x))
    flat = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    along = np.einsum("mqd,md->mq", jacobian, flat)
    size = np.linalg.norm(jacobian, axis=2) * np.linalg.norm(flat, axis=1)[:, None]
    cosine = np.divide(along, size, out=np.zeros_like(along), where=size > 0)
    return np.degrees(np.arccos(np.clip(cosine.min(axis=1), -1.0, 1.0)))


def _check_jacobian(points: np.ndarray, cells: np.ndarray, name: str) -> None:
    """6-node elements whose edge nodes fold them or leave the surface: :func:`normal_turn`
    above ``MAX_NORMAL_TURN``.  3-node input is flat: nothing to check."""
    if cells.shape[1] != 6:
        return
    bad = np.flatnonzero(normal_turn(points, cells) > MAX_NORMAL_TURN)
    if bad.size:
        raise mesh_error(name, f"distorted curved elements (the normal turns by more than {MAX_NORMAL_TURN:g} deg "
                         "from the corners' plane: an edge node folds the element or lies off the surface)",
                         "put each edge node near the middle of its edge, on the surface", bad)


def _check_pinched(points: np.ndarray, cells: np.ndarray, body: np.ndarray, edges: _Edges, name: str) -> None:
    """Elements of one body must connect through edges, not only through a node.

    Two closed surfaces that share a node form one vertex-connected body but
    two edge-connected ones; the shared node is a non-manifold vertex
    (reported once overlapping bodies are ruled out, :func:`_check_not_overlapping`).
    """
    corners = cells[:, :3]
    m = len(corners)
    halves = edges.pairs() % m
    graph = coo_matrix((np.ones(len(halves)), (halves[:, 0], halves[:, 1])), shape=(m, m))
    n_sheets, sheet = connected_components(graph, directed=False)
    if n_sheets == body.max() + 1:
        return
    node_sheets = np.unique(np.stack([corners.ravel(), np.repeat(sheet, 3)], axis=1), axis=0)
    shared, count = np.unique(node_sheets[:, 0], return_counts=True)
    pinch = np.flatnonzero(np.isin(corners, shared[count > 1]).any(axis=1))
    _check_not_overlapping(points, cells, pinch, name)
    raise mesh_error(name, "surfaces touching at a single node (non-manifold vertex)",
                     "separate the surfaces so that they share no node", pinch)


def _check_orientation(body: np.ndarray, edges: _Edges, name: str) -> None:
    """Each edge must be traversed in opposite directions by its two elements.

    Relative orientation is propagated over element adjacency with a doubled
    graph: element e has states e (as given) and e + m (reversed); a
    consistent pair joins like states, an inconsistent pair opposite ones.
    Per body, the elements whose state joins the reversed state of the body's
    first element are out of step; the smaller of the two groups is reported.
    """
    m = len(body)
    halves = edges.pairs()
    a, b = halves[:, 0] % m, halves[:, 1] % m
    consistent = edges.forward[halves[:, 0]] != edges.forward[halves[:, 1]]
    b_state = np.where(consistent, b, b + m)
    graph = coo_matrix((np.ones(2 * len(a)), (np.concatenate([a, a + m]),
                        np.concatenate([b_state, (b_state + m) % (2 * m)]))), shape=(2 * m, 2 * m))
    _, state = connected_components(graph, directed=False)
    non_orientable = state[:m] == state[m:]
    if non_orientable.any():
        raise mesh_error(name, "non-orientable surface", "give closed orientable surfaces",
                         np.flatnonzero(non_orientable))
    seed = np.unique(body, return_index=True)[1]
    reversed_ = state[:m] != state[seed[body]]
    n_reversed = np.bincount(body, reversed_)
    minority = np.where(n_reversed[body] <= 0.5 * np.bincount(body)[body], reversed_, ~reversed_)
    if reversed_.any():
        raise mesh_error(name, "inconsistent orientation (element normals disagree with their neighbours')",
                         "reverse the node order of these elements (e.g. trimesh.repair.fix_winding)",
                         np.flatnonzero(minority))


# ---------------------------------------------------------------------------
# Outward normals and separate bodies

def _orient_outward(surface: Surface) -> tuple[Surface, tuple[str, ...]]:
    """Flip every body whose signed volume (:func:`body_volumes`) is negative."""
    volume = body_volumes(surface).volume
    inward = volume < 0
    if not inward.any():
        return surface, ()
    flip = inward[surface.body]
    elements = surface.elements.copy()
    elements[flip] = elements[flip][:, FLIP_TRIANGLE6]
    counts = np.bincount(surface.body, minlength=len(volume))
    notes = tuple(f"body {k}: normals pointed inward; flipped {counts[k]} elements"
                  for k in np.flatnonzero(inward))
    return Surface(surface.nodes, elements, surface.body), notes


_SUB_TRIANGLES = np.array([[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]])
"""The four flat triangles through the six nodes of a ``triangle6`` element."""


def _segments_hit_triangles(p: np.ndarray, q: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Whether segment ``p q`` meets triangle ``tri`` (closed), rows paired, (k,) bool.

    Moller & Trumbore, J. Graphics Tools 2 (1997) 21, with the ray parameter
    restricted to the segment; a segment parallel to the triangle's plane
    (coplanar contact) does not count.
    """
    d = q - p
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    h = np.cross(d, e2)
    det = np.einsum("kd,kd->k", e1, h)
    scale = np.linalg.norm(d, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    transverse = np.abs(det) > 1e-12 * scale
    det = np.where(transverse, det, 1.0)
    s = p - tri[:, 0]
    u = np.einsum("kd,kd->k", s, h) / det
    sxe1 = np.cross(s, e1)
    v = np.einsum("kd,kd->k", d, sxe1) / det
    t = np.einsum("kd,kd->k", e2, sxe1) / det
    return transverse & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def _triangles_cross(ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
    """Whether flat triangles ``ta[k]`` and ``tb[k]`` intersect, (k,) bool.

    Two non-coplanar triangles meet iff an edge of one meets the other: the
    ends of their common segment lie on edges.
    """
    hit = np.zeros(len(ta), dtype=bool)
    for first, second in ((ta, tb), (tb, ta)):
        for k in range(3):
            hit |= _segments_hit_triangles(first[:, k], first[:, (k + 1) % 3], second)
    return hit


def _winding_number(point: np.ndarray, tri: np.ndarray) -> float:
    """Generalised winding number of closed triangles ``tri`` (T, 3, 3) about ``point``.

    Sum of the signed solid angles ``Omega / (4 pi)``, each from
    ``tan(Omega/2) = det[a b c] / (abc + (a.b)c + (b.c)a + (c.a)b)``
    (Van Oosterom & Strackee, IEEE Trans. Biomed. Eng. 30 (1983) 125):
    1 inside an outward-oriented closed surface, 0 outside.
    """
    r = tri - point
    a, b, c = r[:, 0], r[:, 1], r[:, 2]
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.einsum("kd,kd->k", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("kd,kd->k", a, b) * lc
           + np.einsum("kd,kd->k", b, c) * la + np.einsum("kd,kd->k", c, a) * lb)
    return float(2.0 * np.arctan2(det, den).sum() / (4.0 * np.pi))


def _element_triangles(points: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat triangles standing for the elements, (T, 3, 3), and the element of each, (T,).

    A 3-node element is its triangle.  A 6-node element whose edge nodes are the midpoints of its corners' edges (flat
    input, :func:`bem.geometry.from_triangles`) is its corner triangle; any
    other is the four flat triangles through its six nodes
    (``_SUB_TRIANGLES``).  Neighbours share their edge nodes, so the
    triangles of a closed body form a closed surface.
    """
    x = points[cells]
    if cells.shape[1] == 3:
        return x, np.arange(len(cells))
    midpoints = 0.5 * (x[:, [0, 1, 2]] + x[:, [1, 2, 0]])
    flat = (np.abs(x[:, 3:] - midpoints) <= 1e-12 * np.abs(x).max()).all(axis=(1, 2))
    curved = np.flatnonzero(~flat)
    tri = np.concatenate([x[flat, :3], x[curved][:, _SUB_TRIANGLES].reshape(-1, 3, 3)])
    return tri, np.concatenate([np.flatnonzero(flat), np.repeat(curved, 4)])


def _near_pairs(ta: np.ndarray, tb: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Index pairs ``(i, j)`` of triangles of ``ta`` and ``tb`` that may meet, in chunks.

    Triangles can meet only if their centroids are closer than the sum of
    their centroid-to-corner radii.  Both sets are split into classes of
    radii within a factor 2 and each pair of classes is searched (k-d trees)
    with the sum of its largest radii, so a few large triangles (a
    stretched strip) do not widen the search around every small one.
    """
    centre_a, centre_b = ta.mean(axis=1), tb.mean(axis=1)
    radius_a = np.linalg.norm(ta - centre_a[:, None], axis=2).max(axis=1)
    radius_b = np.linalg.norm(tb - centre_b[:, None], axis=2).max(axis=1)
    smallest = min(radius_a.min(), radius_b.min())
    groups = []
    for centre, radius in ((centre_a, radius_a), (centre_b, radius_b)):
        size_class = np.floor(np.log2(radius / smallest)).astype(np.int64)
        members = [np.flatnonzero(size_class == c) for c in np.unique(size_class)]
        groups.append([(m, cKDTree(centre[m]), radius[m].max()) for m in members])
    for members_a, tree_a, reach_a in groups[0]:
        for members_b, tree_b, reach_b in groups[1]:
            pairs = tree_a.sparse_distance_matrix(tree_b, reach_a + reach_b, output_type="ndarray")
            for start in range(0, len(pairs), _CHUNK):
                chunk = pairs[start:start + _CHUNK]
                yield members_a[chunk["i"]], members_b[chunk["j"]]


def _crossing_elements(ta: np.ndarray, tb: np.ndarray,
                       keep: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of triangles of ``ta`` and of ``tb`` (each (T, 3, 3)) that meet the other set.

    Candidate pairs from :func:`_near_pairs`, then ``keep(i, j)`` (a bool
    mask over candidate index pairs, if given), then overlapping bounding
    boxes; then the exact test (:func:`_triangles_cross`), chunk by chunk so
    memory stays bounded.
    """
    empty = np.empty(0, dtype=np.int64)
    if len(ta) == 0 or len(tb) == 0:
        return empty, empty
    lo_a, hi_a, lo_b, hi_b = ta.min(axis=1), ta.max(axis=1), tb.min(axis=1), tb.max(axis=1)
    hits_a, hits_b = [], []
    for i, j in _near_pairs(ta, tb):
        if keep is not None:
            kept = keep(i, j)
            i, j = i[kept], j[kept]
        boxes = ((lo_a[i] <= hi_b[j]) & (lo_b[j] <= hi_a[i])).all(axis=1)
        i, j = i[boxes], j[boxes]
        hit = _triangles_cross(ta[i], tb[j])
        hits_a.append(i[hit])
        hits_b.append(j[hit])
    return np.concatenate(hits_a or [empty]), np.concatenate(hits_b or [empty])


def check_bodies_apart(surface: Surface, name: str) -> None:
    """No two bodies may cross or contain one another.

    Each body is represented by flat triangles (:func:`_element_triangles`).
    Pairs with overlapping bounding boxes are tested for crossing triangles
    (:func:`_crossing_elements`); if none cross, one node of each body has
    winding number 0 about the other unless one contains it.  Coplanar
    touching is not detected.  Cost: k-d trees over triangle centroids
    limit the exact test to nearby pairs; measured (best of 5, shared
    2-core machine) 0.02-0.04 s for two flat 5120-element spheres whose
    bounding boxes overlap, 0.05-0.06 s curved.
    """
    tri, owner = _element_triangles(surface.nodes, surface.elements)
    tri_body = surface.body[owner]
    x = surface.element_nodes()
    members = [np.flatnonzero(tri_body == b) for b in range(surface.n_bodies)]
    lo = np.array([tri[t].min(axis=(0, 1)) for t in members])
    hi = np.array([tri[t].max(axis=(0, 1)) for t in members])
    for a in range(surface.n_bodies):
        for b in range(a + 1, surface.n_bodies):
            box_lo, box_hi = np.maximum(lo[a], lo[b]), np.minimum(hi[a], hi[b])
            if (box_lo > box_hi).any():
                continue
            ta, tb = (t[((tri[t].min(axis=1) <= box_hi) & (tri[t].max(axis=1) >= box_lo)).all(axis=1)]
                      for t in (members[a], members[b]))
            ia, ib = _crossing_elements(tri[ta], tri[tb])
            if ia.size:
                raise mesh_error(name, f"bodies {a} and {b} intersect", "move the bodies apart or remesh "
                                 "them so that no two bodies overlap", owner[np.concatenate([ta[ia], tb[ib]])])
            for outer, inner in ((a, b), (b, a)):
                first_node = x[np.flatnonzero(surface.body == inner)[0], 0]
                if abs(_winding_number(first_node, tri[members[outer]])) > 0.5:
                    raise mesh_error(name, f"body {inner} lies inside body {outer}", "remove the inner "
                                     "body or move it out: the fluid must surround every body",
                                     np.flatnonzero(surface.body == inner))


def _check_body_crosses_itself(surface: Surface, name: str) -> None:
    """No body may cross itself.

    The exact crossing test of :func:`check_bodies_apart` applied to each
    body against itself, over the pairs of elements that share no node:
    elements that share a node (or are one element) meet there by
    construction, and a fold within them is :func:`_check_jacobian`'s to
    find.  Measured (best of 5, shared 2-core machine) on a 5120-element
    sphere: 0.03-0.06 s flat (5120 triangles), 0.11-0.13 s curved (20480
    sub-triangles).  Coplanar overlap within a body is not detected.
    """
    tri, owner = _element_triangles(surface.nodes, surface.elements)
    corners = surface.elements[:, :3]
    for b in range(surface.n_bodies):
        mine = np.flatnonzero(surface.body[owner] == b)

        def apart(i: np.ndarray, j: np.ndarray) -> np.ndarray:
            keep = i < j
            ci, cj = corners[owner[mine[i[keep]]]], corners[owner[mine[j[keep]]]]
            keep[keep] = ~(ci[:, :, None] == cj[:, None, :]).any(axis=(1, 2))
            return keep

        ia, ib = _crossing_elements(tri[mine], tri[mine], keep=apart)
        if ia.size:
            raise mesh_error(name, f"body {b} intersects itself", "remesh it so that its surface does not "
                             "cross itself", owner[mine[np.concatenate([ia, ib])]])


def _check_not_overlapping(points: np.ndarray, cells: np.ndarray, defect: np.ndarray, name: str,
                           probe_defects: bool = True) -> None:
    """Refuse bodies that overlap on a shared grid before their merged nodes are misreported.

    Two closed bodies meshed on one grid that overlap share the nodes (after
    merging) where their surfaces cross, and look like one body with
    non-manifold edges or nodes, or duplicate elements where their faces
    coincide.  The sum of closed surfaces has an integer winding number
    (:func:`_winding_number`, over the triangles of
    :func:`_element_triangles`); a point just off an element, on either
    side, has winding number 0 on the fluid side.  An element with
    ``|w| >= 1`` on both sides lies inside a body: the bodies intersect.
    Probed: up to ``_MAX_PROBES`` elements sharing a corner with the
    ``defect`` elements (without the defect elements themselves if
    ``probe_defects`` is false, e.g. duplicates whose own sides are
    ambiguous), at their middle sub-triangle's centroid offset by 1e-3 of
    its size along its normal.
    """
    corners = cells[:, :3]
    near = np.flatnonzero(np.isin(corners, corners[defect]).any(axis=1))
    if not probe_defects:
        near = np.setdiff1d(near, defect)
    near = near[::max(1, len(near) // _MAX_PROBES)][:_MAX_PROBES]
    tri, _ = _element_triangles(points, cells)
    probe = points[cells[near][:, [3, 4, 5]] if cells.shape[1] == 6 else cells[near]]
    normal = np.cross(probe[:, 1] - probe[:, 0], probe[:, 2] - probe[:, 0])
    twice_area = np.linalg.norm(normal, axis=1)[:, None]
    offset = 1e-3 * np.sqrt(0.5 * twice_area) * normal / twice_area
    centre = probe.mean(axis=1)
    winding = np.array([[_winding_number(c + o, tri), _winding_number(c - o, tri)]
                        for c, o in zip(centre, offset)]).reshape(-1, 2)
    buried = near[np.abs(winding).min(axis=1) > 0.5]
    if buried.size:
        raise mesh_error(name, "bodies intersect (these elements lie inside another body; the surfaces share "
                         "nodes where they cross)", "move the bodies apart or remesh them so that no two "
                         "bodies overlap", buried)


# ---------------------------------------------------------------------------
# All checks in order

def check_surface(points: np.ndarray, cells: np.ndarray, name: str) -> tuple[Surface, tuple[str, ...]]:
    """Check and repair a closed surface mesh given as arrays.

    Parameters
    ----------
    points : (n, 3) float
        Node coordinates; nodes no element uses are dropped unchecked.
    cells : (m, 3) or (m, 6) int
        Flat triangles or ``triangle6`` elements, corners counter-clockwise
        seen from outside (inward bodies are flipped).
    name : str
        Name used in messages.

    Returns
    -------
    surface : Surface
        3-node triangles as 6-node elements with straight edges
        (:func:`bem.geometry.from_triangles`); 6-node input keeps its edge
        nodes.  Same elements in the same order.
    notes : tuple of str
        One line per repair made, e.g.
        ``"body 1: normals pointed inward; flipped 1280 elements"``.

    Raises
    ------
    MeshError
        Node index out of range, NaN/inf coordinates, degenerate or
        duplicate elements, open or non-manifold surfaces (edges or single
        nodes), inconsistent orientation, folded or distorted 6-node
        elements, a body crossing itself, bodies that cross or contain one
        another.

    Notes
    -----
    Processing order: node indices in range; finite coordinates; merge nodes
    closer than ``MERGE_TOLERANCE`` x bounding-box diagonal; degenerate
    elements (repeated node, area <= ``DEGENERATE_AREA`` x mean, smallest height below
    ``SLIVER_RATIO`` x longest edge); duplicate
    elements; bodies = components connected through shared corners, numbered
    by first appearance; no edge in more than two elements, then no boundary
    edge, and shared edge nodes; no node shared by surfaces that share no
    edge (duplicates and non-manifold edges or nodes are first probed for
    bodies overlapping on a shared grid, reported as intersecting); consistent
    orientation; 6-node elements not folded or off the surface
    (``MAX_NORMAL_TURN``); signed volume per body (negative: flip); no body
    crossing itself; bodies apart.
    """
    points, cells = _used_nodes(points, cells, name)
    _check_finite(points, cells, name)
    points, cells = _merge_duplicate_nodes(points, cells)
    _check_degenerate(points, cells, name)
    _check_duplicate_faces(points, cells, name)
    body = _bodies(cells[:, :3])
    edges = _edges(cells[:, :3])
    _check_closed(points, cells, edges, name)
    _check_pinched(points, cells, body, edges, name)
    _check_orientation(body, edges, name)
    _check_jacobian(points, cells, name)
    if cells.shape[1] == 3:
        surface = from_triangles(points, cells, body)
    else:
        surface = Surface(points, cells, body)
    surface, notes = _orient_outward(surface)
    _check_body_crosses_itself(surface, name)
    check_bodies_apart(surface, name)
    return surface, notes
