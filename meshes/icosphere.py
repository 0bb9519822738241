"""Subdivided icosahedron: near-uniform triangulation of the unit sphere."""
from __future__ import annotations

import numpy as np


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """The 12 vertices (on the unit sphere) and 20 outward faces of the icosahedron."""
    g = (1.0 + np.sqrt(5.0)) / 2.0
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0],
                  [0, -1, g], [0, 1, g], [0, -1, -g], [0, 1, -g],
                  [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], dtype=float)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                  [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _subdivide(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints, pushed onto the unit sphere."""
    m = triangles.shape[0]
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    unique, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    mid = points[unique[:, 0]] + points[unique[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    e01, e12, e20 = (points.shape[0] + inverse.reshape(3, m))
    a, b, c = triangles.T
    children = np.concatenate([np.stack([a, e01, e20], axis=1),
                               np.stack([e01, b, e12], axis=1),
                               np.stack([e20, e12, c], axis=1),
                               np.stack([e01, e12, e20], axis=1)])
    return np.concatenate([points, mid]), children


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-sphere points and outward triangles of the ``subdivisions``-times split icosahedron.

    Parameters
    ----------
    subdivisions : int >= 0
        Each level splits every triangle into four (new vertices at the
        normalised edge midpoints), so there are ``20 * 4**subdivisions``
        triangles and ``10 * 4**subdivisions + 2`` points.

    Returns
    -------
    points : (n, 3) float, unit vectors
    triangles : (20 * 4**subdivisions, 3) int, counter-clockwise seen from outside
    """
    if int(subdivisions) != subdivisions or subdivisions < 0:
        raise ValueError(f"subdivisions must be an integer >= 0, got {subdivisions}")
    points, triangles = _icosahedron()
    for _ in range(int(subdivisions)):
        points, triangles = _subdivide(points, triangles)
    return points, triangles
