"""Near-uniform point sets on convex surfaces by spring relaxation (distmesh).

The method is Persson & Strang's *distmesh* (SIAM Review 46, 2004, sec. 2 and
its surface variant ``distmeshsurface``): every edge of the current
triangulation is a spring that pushes its ends apart when it is shorter than
the target length ``L0 = 1.2 * rms(L)``; points move by ``0.2`` times the
net force, are put back on the exact surface, and the triangulation is
rebuilt.  Here the triangulation is rebuilt from the convex hull of the
points (``scipy.spatial.ConvexHull``, a valid surface triangulation of points
on a strictly convex surface) followed by Delaunay edge flips for the true
edge lengths.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

_FSCALE = 1.2       # target length / rms edge length (distmesh's Fscale)
_DT = 0.2           # pseudo time step (distmesh's deltat)


def hull_triangles(points: np.ndarray) -> np.ndarray:
    """Outward-oriented triangles of the convex hull of ``points`` (all must be hull vertices).

    Parameters
    ----------
    points : (n, 3) float, on a strictly convex surface

    Returns
    -------
    (m, 3) int, counter-clockwise seen from outside.
    """
    from scipy.spatial import ConvexHull  # imported on first use (bem --help stays fast)

    hull = ConvexHull(points)
    if hull.vertices.size != points.shape[0]:
        raise RuntimeError(f"{points.shape[0] - hull.vertices.size} points are not on the "
                           "convex hull: the surface is not strictly convex")
    tri = hull.simplices.copy()
    x = points[tri]
    normal = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    flip = np.einsum("md,md->m", normal, hull.equations[:, :3]) < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri


def _edges(triangles: np.ndarray) -> np.ndarray:
    """Unique undirected edges (k, 2) of a triangulation."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _cot(apex: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Cotangent of the angle at ``apex`` of the triangles ``(apex, p, q)``, (k,)."""
    u, v = p - apex, q - apex
    return np.einsum("kd,kd->k", u, v) / np.linalg.norm(np.cross(u, v), axis=1)


def _flip_round(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, int]:
    """One round of Delaunay edge flips on a manifold triangulation of surface points.

    An edge ``ab`` shared by ``(a, b, c)`` and ``(b, a, d)`` is flipped to
    ``cd`` when the opposite angles sum to more than pi
    (``cot C + cot D < 0``: Lawson's criterion; Edelsbrunner, *Geometry and
    Topology for Mesh Generation*, 2001, ch. 1).  Per round each triangle
    takes part in at most one flip (the worst violation), and no flip may
    create an edge that already exists.  Boundary edges are never flipped.
    """
    n = points.shape[0]
    m = triangles.shape[0]
    a = triangles.ravel()                              # half-edge k of triangle t: a -> b
    b = triangles[:, [1, 2, 0]].ravel()
    c = triangles[:, [2, 0, 1]].ravel()
    tri = np.repeat(np.arange(m), 3)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    pair = np.flatnonzero(key_sorted[1:] == key_sorted[:-1])
    h1, h2 = order[pair], order[pair + 1]              # the two half-edges of each interior edge
    cot_sum = (_cot(points[c[h1]], points[a[h1]], points[b[h1]])
               + _cot(points[c[h2]], points[a[h2]], points[b[h2]]))
    bad = np.flatnonzero(cot_sum < -1e-12)
    if bad.size == 0:
        return triangles, 0
    bad = bad[np.argsort(cot_sum[bad])]                # worst first
    new_key = np.minimum(c[h1[bad]], c[h2[bad]]) * n + np.maximum(c[h1[bad]], c[h2[bad]])
    ok = ~np.isin(new_key, key)
    _, first = np.unique(new_key, return_index=True)
    unique_new = np.zeros(bad.size, bool)
    unique_new[first] = True
    bad = bad[ok & unique_new]
    # each triangle in at most one flip: keep an edge if it is the first (worst) claim on both
    t1, t2 = tri[h1[bad]], tri[h2[bad]]
    claims = np.concatenate([t1, t2])
    _, first_claim = np.unique(claims, return_index=True)
    owner = np.full(m, -1)
    owner[claims[first_claim]] = np.concatenate([np.arange(bad.size)] * 2)[first_claim]
    flip = bad[(owner[t1] == np.arange(bad.size)) & (owner[t2] == np.arange(bad.size))]
    e1, e2 = h1[flip], h2[flip]
    # (a, b, c) + (b, a, d)  ->  (a, d, c) + (d, b, c)
    out = triangles.copy()
    out[tri[e1]] = np.stack([a[e1], c[e2], c[e1]], axis=1)
    out[tri[e2]] = np.stack([c[e2], b[e1], c[e1]], axis=1)
    return out, int(flip.size)


def delaunay_flips(points: np.ndarray, triangles: np.ndarray, max_rounds: int = 200) -> np.ndarray:
    """Flip edges until the triangulation is Delaunay for the flat corner triangles."""
    for _ in range(max_rounds):
        triangles, flipped = _flip_round(points, triangles)
        if flipped == 0:
            return triangles
    raise RuntimeError(f"Delaunay edge flipping did not finish in {max_rounds} rounds")


def relax(points: np.ndarray, project: Callable[[np.ndarray], np.ndarray],
          iterations: int, n_fixed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Spring-relax points on a convex surface toward uniform edge length.

    Every step triangulates afresh: convex hull, then Delaunay edge flips
    (:func:`delaunay_flips`).  On an anisotropic surface such as a 5:1
    ellipsoid the hull alone is a poor triangulation (it is the affine image
    of the parameter sphere's Delaunay triangulation); the flips make it
    Delaunay for the true edge lengths.  (Keeping the connectivity between
    steps and only flipping was tried: moved points can fold a triangle,
    which flips do not repair.)

    Parameters
    ----------
    points : (n, 3) float
        Start positions on the surface.  The first ``n_fixed`` never move.
    project : callable, (k, 3) -> (k, 3)
        Puts points back on the exact surface.
    iterations : int
        Number of force / move / project / flip steps.
    n_fixed : int
        With ``n_fixed > 0`` the fixed points are a boundary loop in the
        plane ``z = 0`` (the rim of a cap over ``z > 0``): hull faces made
        only of fixed points (the flat base) are dropped, and every free
        point is also pushed off that plane by a spring to its mirror image
        (a reflection boundary condition).  Without it the pressure of the
        springs squeezes free points onto the rim between fixed points,
        making slivers.

    Returns
    -------
    points : (n, 3) float, relaxed, on the surface
    triangles : (m, 3) int, outward-oriented triangulation of them
    """
    p = np.array(points, dtype=float)

    def triangulate(q: np.ndarray) -> np.ndarray:
        tri = hull_triangles(q)
        if n_fixed:
            tri = tri[~(tri < n_fixed).all(axis=1)]
        return delaunay_flips(q, tri)

    for _ in range(iterations):
        bars = _edges(triangulate(p))
        vec = p[bars[:, 1]] - p[bars[:, 0]]
        length = np.linalg.norm(vec, axis=1)
        target = _FSCALE * np.sqrt(np.mean(length ** 2))
        push = (np.maximum(target - length, 0.0) / length)[:, None] * vec
        force = np.zeros_like(p)
        np.add.at(force, bars[:, 1], push)
        np.add.at(force, bars[:, 0], -push)
        if n_fixed:
            force[:, 2] += np.maximum(target - 2.0 * p[:, 2], 0.0)
        p[n_fixed:] = project(p[n_fixed:] + _DT * force[n_fixed:])
    return p, triangulate(p)
