"""Single closed bodies: sphere, Legendre-deformed sphere, ellipsoid, capsule.

Every generator returns a :class:`bem.geometry.Surface` with one body.  With
``curved=True`` (default) all six nodes of each quadratic element, corners
and edge nodes, lie on the exact surface; with ``curved=False`` the elements
are the flat corner triangles (:func:`bem.geometry.from_triangles`).
Lengths are in the user's units.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from bem.arguments import point3, positive
from bem.geometry import Surface
from bem.rotations import rotation_from_z
from meshes.elements import orient_outward, rigidly_moved, six_node_surface
from meshes.relax import relax

_SEED = 20240601            # fixed seed: every generator is deterministic
_RELAX_ITERATIONS = 100     # distmesh steps; measured min angle > 38 deg at 2000 elements

ICOSPHERE_BYTES_PER_ELEMENT = 1000
"""Peak memory of a sphere or Legendre sphere of the icosphere per element, with a margin
(:func:`icosphere`): measured 0.72 and 0.65 kB at 81920 and 327680 elements, curved or flat,
writing included (:func:`bem.mesh_io.write`)."""

GENERATED_BYTES_PER_ELEMENT = 3000
"""Peak memory of the relaxed meshes (ellipsoid, capsule, scallop arms) per element
(:func:`even_element_count`): measured at most 3.0 kB at 20000 elements and 1.4 kB at 80000."""


def even_element_count(elements: int, minimum: int) -> int:
    """Requested element count rounded up to even.

    A closed genus-0 triangulation with V vertices has ``2 V - 4`` triangles
    (Euler's formula), so only even counts exist.
    """
    if int(elements) != elements or elements < minimum:
        raise ValueError(f"elements must be an integer >= {minimum}, got {elements}")
    from bem.linalg import check_fits  # heavy (scipy): imported on first use, not with the package (bem --help)

    check_fits(f"elements = {elements}: {elements} elements", GENERATED_BYTES_PER_ELEMENT * elements,
               lambda fraction: f"use at most about {int(fraction * elements)} elements")
    return int(elements) + int(elements) % 2


# ---------------------------------------------------------------------------
# Sphere and Legendre-deformed sphere (radial maps of the icosphere)

def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-sphere points (n, 3) and outward triangles (20 * 4**subdivisions, 3) of the split icosahedron.

    ``trimesh.creation.icosphere``: each level splits every triangle into
    four, new vertices at the normalised edge midpoints.
    """
    if int(subdivisions) != subdivisions or subdivisions < 0:
        raise ValueError(f"subdivisions must be an integer >= 0, got {subdivisions}")
    from bem.linalg import check_fits  # heavy (scipy): imported on first use, not with the package (bem --help)

    def fix(fraction: float) -> str:
        levels = int(subdivisions) + int(np.floor(np.log(fraction) / np.log(4)))  # each level: 4 x the elements
        return f"use at most subdivisions = {levels}"

    n = 20 * 4 ** int(subdivisions)
    check_fits(f"subdivisions = {subdivisions}: {n} elements", ICOSPHERE_BYTES_PER_ELEMENT * n, fix)
    import trimesh  # heavy: imported on first use, not with the package (bem --help)

    mesh = trimesh.creation.icosphere(subdivisions=int(subdivisions), radius=1.0)
    return np.array(mesh.vertices, dtype=float), np.array(mesh.faces, dtype=np.int64)


def _normalised_mid_direction(center: np.ndarray):
    """Edge point builder: direction of ``(x0 + x1)/2 - center``, to be mapped radially."""
    def mid_direction(x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        d = 0.5 * (x0 + x1) - center
        return d / np.linalg.norm(d, axis=1, keepdims=True)
    return mid_direction


def sphere(radius: float = 1.0, subdivisions: int = 3,
           center: Sequence[float] = (0.0, 0.0, 0.0), curved: bool = True) -> Surface:
    """Icosphere of ``20 * 4**subdivisions`` elements (320, 1280, 5120 for 2, 3, 4).

    Corners are the subdivided icosahedron's vertices; curved edge nodes sit
    at the normalised midpoint directions (the next level's vertices).

    Parameters
    ----------
    radius : float > 0
    subdivisions : int >= 0
    center : (3,) float
    curved : bool
    """
    r = positive("radius", radius)
    c = point3("center", center)
    directions, triangles = icosphere(subdivisions)
    mid = _normalised_mid_direction(c)
    return six_node_surface(c + r * directions, triangles,
                            lambda x0, x1: c + r * mid(x0, x1), curved)


def legendre_radius(radius: float, coefficients: Mapping[int, float],
                    cos_theta: np.ndarray) -> np.ndarray:
    """``R(theta) = a (1 + sum_n c_n P_n(cos theta))``, theta measured from +z."""
    series = np.zeros(max(coefficients, default=0) + 1)
    for n, c in coefficients.items():
        series[n] = c
    return radius * (1.0 + np.polynomial.legendre.legval(cos_theta, series))


def legendre_sphere(radius: float = 1.0,
                    coefficients: Mapping[int, float] | None = None,
                    subdivisions: int = 3, curved: bool = True) -> Surface:
    """Axisymmetric body ``R(theta) = a (1 + sum_n c_n P_n(cos theta))`` about the origin.

    The icosphere's directions ``e`` are mapped radially to ``R(theta(e)) e``;
    curved edge nodes are the normalised mid-directions mapped the same way,
    so every node is on the exact surface.  ``20 * 4**subdivisions`` elements.

    Parameters
    ----------
    radius : float > 0
        ``a``.
    coefficients : {n: c_n}, default ``{1: 0.1, 2: 0.05}``
        Legendre coefficients, integer degrees ``n >= 0``.
    subdivisions : int >= 0
    curved : bool

    Raises
    ------
    ValueError
        If ``R(theta) <= 0`` for some theta (checked on 2001 points of
        ``cos theta`` in [-1, 1] and at every node direction).
    """
    a = positive("radius", radius)
    coeffs = {1: 0.1, 2: 0.05} if coefficients is None else dict(coefficients)
    for n, c in coeffs.items():
        if int(n) != n or n < 0 or not np.isfinite(c):
            raise ValueError(f"Legendre coefficient {n}: {c} needs an integer degree >= 0 "
                             "and a finite value")
    directions, triangles = icosphere(subdivisions)
    mu = np.concatenate([np.linspace(-1.0, 1.0, 2001), directions[:, 2]])
    if legendre_radius(a, coeffs, mu).min() <= 0:
        raise ValueError(f"R(theta) = a (1 + sum c_n P_n(cos theta)) <= 0 somewhere for "
                         f"coefficients {coeffs}: make them smaller")

    def on_surface(e: np.ndarray) -> np.ndarray:
        return legendre_radius(a, coeffs, e[:, 2])[:, None] * e

    mid = _normalised_mid_direction(np.zeros(3))
    return six_node_surface(on_surface(directions), triangles,
                            lambda x0, x1: on_surface(mid(x0, x1)), curved)


# ---------------------------------------------------------------------------
# Ellipsoid (distmesh relaxation on the exact surface)

def _area_uniform_directions(n: int, area_density, density_max: float,
                             rng: np.random.Generator) -> np.ndarray:
    """``n`` unit vectors whose images are uniform by area (rejection sampling).

    Uniform directions ``e`` are kept with probability
    ``area_density(e) / density_max`` (``area_density`` proportional to the
    image's area per unit sphere area, ``density_max`` its maximum).
    """
    accepted: list[np.ndarray] = []
    count = 0
    while count < n:
        e = rng.normal(size=(4 * n, 3))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        keep = e[rng.random(4 * n) * density_max < area_density(e)]
        accepted.append(keep)
        count += keep.shape[0]
    return np.concatenate(accepted)[:n]


def ellipsoid_projection(semi_axes: np.ndarray):
    """Near-orthogonal projection onto ``phi(x) = sum (x_i / s_i)^2 - 1 = 0`` (centre at the origin).

    Three Newton steps along the gradient, ``x <- x - phi grad(phi) / |grad(phi)|^2``
    (the distmesh projection; Persson & Strang 2004), which move a point
    close to the surface along its normal, then the radial snap
    ``x / sqrt(phi + 1)``, which puts it on the surface to round-off and moves
    it only by the (quadratically small) Newton residual.  A projection along
    the normal matters: a purely radial projection turns the outward push of
    the springs on a curved surface into a tangential drift that, on a 5:1
    spheroid, gathers points toward the middle.
    """
    inverse_square = 1.0 / semi_axes ** 2

    def project(x: np.ndarray) -> np.ndarray:
        for _ in range(3):
            phi = np.sum(x * x * inverse_square, axis=1, keepdims=True) - 1.0
            grad = 2.0 * x * inverse_square
            x = x - phi * grad / np.sum(grad * grad, axis=1, keepdims=True)
        return x / np.sqrt(np.sum(x * x * inverse_square, axis=1, keepdims=True))
    return project


ANISOTROPY = 0.65
"""Default stretch exponent of :func:`ellipsoid` elements along its longer axes."""


def ellipsoid(semi_axes: Sequence[float] = (1.0, 1.0, 1.0), elements: int = 2000,
              curved: bool = True, center: Sequence[float] = (0.0, 0.0, 0.0),
              anisotropy: float = ANISOTROPY) -> Surface:
    """Ellipsoid ``sum ((x_i - c_i) / s_i)^2 = 1``, axes along x, y, z.

    The elements are stretched along the flatter directions: the mesh is
    made near-uniform (see below) on the ellipsoid of semi-axes
    ``s_i / k_i``, ``k_i = (s_i / min s)^anisotropy``, then scaled by
    ``k_i``.  The scaling is linear, so every node stays exactly on the
    target surface.  On a 5:1 body the tips and rims, where curvature and
    traction vary fastest, get smaller elements across the sharp direction,
    and the flat sides get longer ones; at 2000 elements this cuts the
    largest resistance error of the (5, 1, 1) spheroid from 5.9e-4
    (``anisotropy=0``, uniform) to 5.1e-5, and of the (1, 1, 0.2) one from
    2.7e-3 to 8.1e-5 (tests/test_towed.py).  ``anisotropy=0`` gives the
    near-uniform mesh of the target itself.

    Near-uniform meshing: points are drawn uniformly by area on the exact surface (fixed seed) and
    spring-relaxed toward a uniform edge length (:func:`meshes.relax.relax`),
    triangulated by their convex hull repaired by Delaunay flips; curved edge
    nodes are the chord midpoints projected onto the surface along the normal
    (:func:`ellipsoid_projection`).  Element size and shape are near-uniform
    whatever the aspect ratio (a scaled icosphere would give slivers): at
    2000 elements the smallest angle is 38.8 deg for (5, 1, 1) and 38.0 deg
    for (1, 2, 3), longest/shortest edge 1.78 and 1.77.  About 1 s for 2000
    elements, 5 s for 8000.

    Parameters
    ----------
    semi_axes : (3,) float > 0
        ``(a, b, c)`` along x, y, z.
    elements : int >= 20
        Element count; odd values are rounded up to the next even number
        (a closed genus-0 triangulation with V vertices has 2V - 4 triangles).
    curved : bool
    center : (3,) float
    anisotropy : float >= 0
        Stretch exponent (above); 0 for elements of near-uniform size and shape.
    """
    target = point3("semi_axes", semi_axes)
    for name, v in zip("abc", target):
        positive(f"semi-axis {name}", v)
    if not anisotropy >= 0:
        raise ValueError(f"anisotropy must be >= 0, got {anisotropy}")
    c = point3("center", center)
    m = even_element_count(elements, 20)
    stretch = (target / target.min()) ** anisotropy
    s = target / stretch
    project = ellipsoid_projection(s)

    def area_density(e: np.ndarray) -> np.ndarray:
        # x = diag(s) e maps the unit sphere onto the ellipsoid with area ratio
        # dS / dS_sphere = det(diag s) |diag(s)^-T e| = abc |e / s|; abc is a constant
        return np.sqrt(np.sum((e / s) ** 2, axis=1))

    def edge_point(x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        return project(0.5 * (x0 + x1))

    start = s * _area_uniform_directions(m // 2 + 2, area_density, 1.0 / s.min(),
                                         np.random.default_rng(_SEED))
    points, triangles = relax(start, project, _RELAX_ITERATIONS)
    uniform = six_node_surface(points, triangles, edge_point, curved)
    return Surface(uniform.nodes * stretch, uniform.elements, uniform.body).translated(c)


# ---------------------------------------------------------------------------
# Capsule (structured cylinder, relaxed hemispherical caps)

def capsule_projection(radius: float, half_cylinder: float):
    """Closest point on the capsule ``dist(x, segment z in [-h, h]) = radius`` (axis z).

    Exact for every point off the axis segment: ``q + radius (x - q)/|x - q|``
    with ``q`` the closest point of the segment.
    """
    def project(x: np.ndarray) -> np.ndarray:
        q = np.zeros_like(x)
        q[:, 2] = np.clip(x[:, 2], -half_cylinder, half_cylinder)
        d = x - q
        return q + radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return project


def _cap(n_rim: int, n_interior: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Unit hemisphere z >= 0 with rim points at angles ``2 pi i / n_rim`` (indices 0..n_rim-1).

    Returns points ``(n_rim + n_interior, 3)`` and outward triangles
    ``(2 n_interior + n_rim - 2, 3)`` (Euler's formula for a disk).
    """
    phi = 2 * np.pi * np.arange(n_rim) / n_rim
    rim = np.stack([np.cos(phi), np.sin(phi), np.zeros(n_rim)], axis=1)
    z = rng.uniform(0.05, 1.0, n_interior)              # uniform z = uniform area
    psi = rng.uniform(0.0, 2 * np.pi, n_interior)
    rho = np.sqrt(1 - z ** 2)
    inner = np.stack([rho * np.cos(psi), rho * np.sin(psi), z], axis=1)

    def onto_upper_hemisphere(x: np.ndarray) -> np.ndarray:
        x = np.column_stack([x[:, :2], np.abs(x[:, 2])])
        return x / np.linalg.norm(x, axis=1, keepdims=True)

    return relax(np.concatenate([rim, inner]), onto_upper_hemisphere, _RELAX_ITERATIONS,
                 n_fixed=n_rim)


def _capsule_counts(radius: float, cylinder: float, elements: int) -> tuple[int, int, int]:
    """Rim points n, ring gaps m, cap interior points k with ``2nm + 4k + 2n - 4 = elements``.

    Among ``(n, m)`` near the equilateral estimate, picks the pair whose
    cylinder triangles are closest to equilateral (ring gap
    ``cylinder / m`` against ``sqrt(3)/2`` times the rim step) and whose caps
    get closest to their fair share of triangles (cap area over the
    cylinder's triangle area): an over-full cap would squeeze points onto
    its rim.  Each cap has ``2k + n - 2`` triangles (Euler's formula for a
    disk with n boundary and k interior points).
    """
    area = 2 * np.pi * radius * cylinder + 4 * np.pi * radius ** 2
    h = np.sqrt(4 * area / (np.sqrt(3) * elements))     # equilateral edge for this count
    n0 = int(round(2 * np.pi * radius / h))
    m0 = int(round(cylinder / (np.sqrt(3) / 2 * h)))
    best, best_cost = None, np.inf
    for n in range(max(6, n0 - 3), max(6, n0 + 3) + 1):
        step = 2 * np.pi * radius / n
        m_range = range(1, m0 + 4) if cylinder > 0 else (0,)
        for m in m_range:
            rest = elements - 2 * n * m - 2 * n + 4
            if rest % 4 or rest < 4:
                continue
            k = rest // 4
            cap_area_per_triangle = 2 * np.pi * radius ** 2 / (2 * k + n - 2)
            equilateral = np.sqrt(3) / 4 * step ** 2
            cost = abs(np.log(cap_area_per_triangle / equilateral))
            if m:
                cost += abs(np.log(cylinder / m / (np.sqrt(3) / 2 * step)))
            if cost < best_cost:
                best, best_cost = (n, m, k), cost
    if best is None:
        raise ValueError(f"elements = {elements} is too few for a capsule of radius {radius} "
                         f"and cylinder length {cylinder}: ask for more")
    return best


def _cylinder(radius: float, half: float, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Rings ``j = 0..m`` of ``n`` points at ``z_j = -half + 2 half j / m``, ring j turned by
    ``j pi / n``; point ``(j, i)`` has index ``j n + i``.  Returns points ``((m+1) n, 3)`` and
    the ``2 n m`` triangles between consecutive rings (orientation fixed later)."""
    j, i = np.meshgrid(np.arange(m + 1), np.arange(n), indexing="ij")
    phi = (2 * np.pi * (i + 0.5 * j) / n).ravel()
    z = (-half + 2 * half * j / max(m, 1)).ravel()
    points = np.stack([radius * np.cos(phi), radius * np.sin(phi), z], axis=1)
    jj, ii = (g.ravel() for g in np.meshgrid(np.arange(m), np.arange(n), indexing="ij"))

    def index(ring: np.ndarray, k: np.ndarray) -> np.ndarray:
        return ring * n + k % n

    lower = np.stack([index(jj, ii), index(jj, ii + 1), index(jj + 1, ii)], axis=1)
    upper = np.stack([index(jj, ii + 1), index(jj + 1, ii + 1), index(jj + 1, ii)], axis=1)
    return points, np.concatenate([lower, upper])


def _capsule_corners(radius: float, half: float, n: int, m: int,
                     k: int) -> tuple[np.ndarray, np.ndarray]:
    """Corner points and (unoriented) triangles of the capsule with axis z.

    The cylinder's end rings are the rims of two copies of one relaxed cap:
    the top copy turned by ``m pi / n`` to meet ring m, the bottom one
    mirrored in z to meet ring 0.
    """
    rings, side = _cylinder(radius, half, n, m)
    cap_points, cap_triangles = _cap(n, k, np.random.default_rng(_SEED))
    turn = np.pi * m / n
    top = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
    points, triangles = [rings], [side]
    offset = rings.shape[0]
    for rim_ring, placed in ((m, radius * cap_points @ top.T + [0, 0, half]),
                             (0, radius * cap_points * [1, 1, -1] - [0, 0, half])):
        index = np.concatenate([rim_ring * n + np.arange(n), offset + np.arange(k)])
        points.append(placed[n:])
        triangles.append(index[cap_triangles])
        offset += k
    return np.concatenate(points), np.concatenate(triangles)


def capsule(radius: float = 1.0, length: float = 4.0, elements: int = 2000,
            curved: bool = True, center: Sequence[float] = (0.0, 0.0, 0.0),
            axis: Sequence[float] = (0.0, 0.0, 1.0)) -> Surface:
    """Cylinder with hemispherical caps; ``length`` is tip to tip.

    The cylinder part has length ``length - 2 radius`` (zero gives a
    sphere); this is the body length ``L`` of the slender-body law (paper sec.
    3.3, bem/DESIGN.md section 7 ``scallop``).  The cylinder is a structured grid of rings,
    each turned half a step from the last (near-equilateral triangles); the
    caps are spring-relaxed point sets that share the end rings, so every
    element lies on one smooth piece (cylinder or sphere) and curved edge
    nodes are exact closest-point projections (:func:`capsule_projection`).

    Parameters
    ----------
    radius : float > 0
    length : float >= 2 radius
        Tip-to-tip length along the axis.
    elements : int
        Exact element count (odd values rounded up to even).
    curved : bool
    center : (3,) float
        Midpoint of the axis.
    axis : (3,) float
        Direction of the axis (normalised here).
    """
    r = positive("radius", radius)
    total = positive("length", length)
    cylinder = total - 2 * r
    if cylinder < -1e-12 * r:
        raise ValueError(f"capsule length {total} (tip to tip) must be >= 2 * radius = {2 * r}")
    cylinder = max(cylinder, 0.0)
    rotation = rotation_from_z(np.asarray(axis, float))
    c = point3("center", center)
    m_elements = even_element_count(elements, 24)
    n, m, k = _capsule_counts(r, cylinder, m_elements)
    half = cylinder / 2

    points, triangles = _capsule_corners(r, half, n, m, k)
    project = capsule_projection(r, half)
    x = points[triangles].mean(axis=1)
    axis_point = np.zeros_like(x)
    axis_point[:, 2] = np.clip(x[:, 2], -half, half)
    triangles = orient_outward(points, triangles, x - axis_point)
    surface = six_node_surface(points, triangles, lambda x0, x1: project(0.5 * (x0 + x1)), curved)
    return rigidly_moved(surface, rotation, c)
