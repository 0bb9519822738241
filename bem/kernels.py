"""Numba loops for the Stokeslet single layer on 6-node triangles.

The free-space Stokeslet (Oseen tensor) and its pressure vector, for
``r = x - y`` (Pozrikidis, *Boundary Integral and Singularity Methods*,
1992, eq 2.2.8-2.2.9)::

    G_ij(r) = delta_ij / |r| + r_i r_j / |r|^3,      p_j(r) = 2 r_j / |r|^3

so that ``u(x) = 1/(8 pi mu) int G(x - y) q(y) dS_y`` and
``p(x) = 1/(8 pi) int p(x - y) . q(y) dS_y`` for a force density ``q`` that
the surface exerts on the fluid.  The ``1/(8 pi mu)`` factor is applied by
the caller; these loops integrate ``G`` and ``p`` only.  Off the surface
they also integrate the solid-angle kernel ``r . n(y) / |r|^3`` with the
exact normal of the curved element: over a closed outward surface it is
``-4 pi`` inside and 0 outside (Gauss), the winding number of the point.

Three regimes (bem/DESIGN.md section 2): the singular element with a precomputed
Duffy rule, near elements by adaptive subdivision in the parametric plane,
far elements with a fixed rule.  A sub-triangle is accepted as a leaf once
the target point is farther than ``eta`` times its radius (largest distance
from its mapped centroid to its mapped corners).

Each of these distance tests compares squares with a margin of
:data:`TIE`: a pair at the threshold to rounding takes the nearer (finer)
regime whatever the rounding of its coordinates.  On a flat regular mesh
such ties are exact (a point exactly ``eta`` radii from an element), and a
mirror image's coordinates, summed in another corner order, round the other
way: without the margin the matrix of a mirror-symmetric box was not
mirror-symmetric, by 4e-7 of its largest entry (:mod:`bem.symmetry` rests on
that symmetry).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

_MAX_STACK = 256

TIE = 1e-10
"""Relative margin of the regime tests: far (or resolved) only when the squared distance exceeds
``(1 + TIE)`` times the squared threshold."""


@njit(cache=True, inline="always")
def _map(nodes, s, t):
    """Isoparametric point and ``x_s x x_t`` (normal times Jacobian), as six scalars."""
    u = 1.0 - s - t
    n0 = u * (2.0 * u - 1.0)
    n1 = s * (2.0 * s - 1.0)
    n2 = t * (2.0 * t - 1.0)
    n3 = 4.0 * u * s
    n4 = 4.0 * s * t
    n5 = 4.0 * t * u
    ds0 = 1.0 - 4.0 * u
    ds1 = 4.0 * s - 1.0
    ds3 = 4.0 * (u - s)
    ds4 = 4.0 * t
    dt2 = 4.0 * t - 1.0
    dt3 = -4.0 * s
    dt4 = 4.0 * s
    dt5 = 4.0 * (u - t)
    x0 = n0 * nodes[0, 0] + n1 * nodes[1, 0] + n2 * nodes[2, 0] + n3 * nodes[3, 0] + n4 * nodes[4, 0] + n5 * nodes[5, 0]
    x1 = n0 * nodes[0, 1] + n1 * nodes[1, 1] + n2 * nodes[2, 1] + n3 * nodes[3, 1] + n4 * nodes[4, 1] + n5 * nodes[5, 1]
    x2 = n0 * nodes[0, 2] + n1 * nodes[1, 2] + n2 * nodes[2, 2] + n3 * nodes[3, 2] + n4 * nodes[4, 2] + n5 * nodes[5, 2]
    a0 = ds0 * nodes[0, 0] + ds1 * nodes[1, 0] + ds3 * nodes[3, 0] + ds4 * nodes[4, 0] - ds4 * nodes[5, 0]
    a1 = ds0 * nodes[0, 1] + ds1 * nodes[1, 1] + ds3 * nodes[3, 1] + ds4 * nodes[4, 1] - ds4 * nodes[5, 1]
    a2 = ds0 * nodes[0, 2] + ds1 * nodes[1, 2] + ds3 * nodes[3, 2] + ds4 * nodes[4, 2] - ds4 * nodes[5, 2]
    b0 = ds0 * nodes[0, 0] + dt2 * nodes[2, 0] + dt3 * nodes[3, 0] + dt4 * nodes[4, 0] + dt5 * nodes[5, 0]
    b1 = ds0 * nodes[0, 1] + dt2 * nodes[2, 1] + dt3 * nodes[3, 1] + dt4 * nodes[4, 1] + dt5 * nodes[5, 1]
    b2 = ds0 * nodes[0, 2] + dt2 * nodes[2, 2] + dt3 * nodes[3, 2] + dt4 * nodes[4, 2] + dt5 * nodes[5, 2]
    return x0, x1, x2, a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _add_stokeslet(out, x, y0, y1, y2, w):
    """Accumulate ``w G(x - y)`` into the 6 independent entries of ``out``."""
    r0 = x[0] - y0
    r1 = x[1] - y1
    r2 = x[2] - y2
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    w1 = w * inv
    w3 = w1 * inv * inv
    out[0] += w1 + w3 * r0 * r0
    out[1] += w1 + w3 * r1 * r1
    out[2] += w1 + w3 * r2 * r2
    out[3] += w3 * r0 * r1
    out[4] += w3 * r1 * r2
    out[5] += w3 * r0 * r2


@njit(cache=True)
def new_stack():
    """Work space of :func:`adaptive_element` (one per thread)."""
    return np.empty((_MAX_STACK, 7))


@njit(cache=True)
def adaptive_element(x, nodes, leaf_s, leaf_t, leaf_w, eta, max_depth, stack, out_g, out_p, out_solid,
                     with_pressure):
    """Integrate ``G(x - y)`` (and, if ``with_pressure``, ``p(x - y)`` and
    ``r . n(y) / |r|^3``) over one curved element.

    Recursive four-way subdivision of the parametric triangle until ``x`` is
    farther than ``eta`` sub-triangle radii from the sub-triangle (or
    ``max_depth`` is reached); each leaf uses the rule ``leaf_*`` (weights
    summing to 1/2).  Adds to ``out_g`` (6: xx, yy, zz, xy, yz, xz),
    ``out_p`` (3) and ``out_solid`` (1).  ``stack`` is work space from
    :func:`new_stack`.  Returns the number of unresolved leaves: those taken
    at the depth limit with ``x`` still within ``eta`` of their radius, where
    the ``1/r^2`` kernels (pressure, solid angle) are not integrated
    accurately (the ``1/r`` Stokeslet still is, to about the leaf's size).
    """
    stack[0, 0] = 0.0
    stack[0, 1] = 0.0
    stack[0, 2] = 1.0
    stack[0, 3] = 0.0
    stack[0, 4] = 0.0
    stack[0, 5] = 1.0
    stack[0, 6] = 0.0
    top = 1
    unresolved = 0
    while top > 0:
        top -= 1
        a_s = stack[top, 0]
        a_t = stack[top, 1]
        b_s = stack[top, 2]
        b_t = stack[top, 3]
        c_s = stack[top, 4]
        c_t = stack[top, 5]
        depth = stack[top, 6]
        xc0, xc1, xc2, _, _, _ = _map(nodes, (a_s + b_s + c_s) / 3.0, (a_t + b_t + c_t) / 3.0)
        dist2 = (x[0] - xc0) ** 2 + (x[1] - xc1) ** 2 + (x[2] - xc2) ** 2
        rad2 = 0.0
        for k in range(3):
            cs = stack[top, 2 * k]
            ct = stack[top, 2 * k + 1]
            y0, y1, y2, _, _, _ = _map(nodes, cs, ct)
            rad2 = max(rad2, (y0 - xc0) ** 2 + (y1 - xc1) ** 2 + (y2 - xc2) ** 2)
        resolved = dist2 > (1.0 + TIE) * eta * eta * rad2
        if resolved or depth >= max_depth or top + 4 > _MAX_STACK:
            if not resolved:
                unresolved += 1
            det = abs((b_s - a_s) * (c_t - a_t) - (c_s - a_s) * (b_t - a_t))
            for q in range(leaf_w.size):
                s = a_s + leaf_s[q] * (b_s - a_s) + leaf_t[q] * (c_s - a_s)
                t = a_t + leaf_s[q] * (b_t - a_t) + leaf_t[q] * (c_t - a_t)
                y0, y1, y2, j0, j1, j2 = _map(nodes, s, t)
                w = leaf_w[q] * det * np.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
                _add_stokeslet(out_g, x, y0, y1, y2, w)
                if with_pressure:
                    r0 = x[0] - y0
                    r1 = x[1] - y1
                    r2 = x[2] - y2
                    inv3 = (r0 * r0 + r1 * r1 + r2 * r2) ** -1.5
                    w3 = 2.0 * w * inv3
                    out_p[0] += w3 * r0
                    out_p[1] += w3 * r1
                    out_p[2] += w3 * r2
                    out_solid[0] += leaf_w[q] * det * (r0 * j0 + r1 * j1 + r2 * j2) * inv3
            continue
        ab_s = 0.5 * (a_s + b_s)
        ab_t = 0.5 * (a_t + b_t)
        bc_s = 0.5 * (b_s + c_s)
        bc_t = 0.5 * (b_t + c_t)
        ca_s = 0.5 * (c_s + a_s)
        ca_t = 0.5 * (c_t + a_t)
        children = ((a_s, a_t, ab_s, ab_t, ca_s, ca_t),
                    (ab_s, ab_t, b_s, b_t, bc_s, bc_t),
                    (ca_s, ca_t, bc_s, bc_t, c_s, c_t),
                    (bc_s, bc_t, ca_s, ca_t, ab_s, ab_t))
        for child in children:
            for k in range(6):
                stack[top, k] = child[k]
            stack[top, 6] = depth + 1.0
            top += 1
    return unresolved


@njit(cache=True, fastmath=True)
def _source_column(j, self_target, cx, cy, cz, coll, elem_nodes, far_pts, far_w, self_pts, self_w, centers,
                   radii, leaf_s, leaf_t, leaf_w, eta, max_depth, acc):
    """``int_{E_j} G(x_i - y) dS_y`` at every target ``x_i = coll[i]`` into ``acc`` (6, n_targets).

    The far rule first, vectorised over the targets; then the targets
    within ``eta`` radii of element j redone by adaptive subdivision, and
    target ``self_target`` (the collocation point of E_j itself, or -1 if
    none is a target) with the singular rule ``self_pts``, ``self_w``.
    Entries in the order xx, yy, zz, xy, yz, xz.
    """
    n = cx.shape[0]
    for q in range(far_w.shape[1]):
        y0 = far_pts[j, q, 0]
        y1 = far_pts[j, q, 1]
        y2 = far_pts[j, q, 2]
        w = far_w[j, q]
        for i in range(n):
            r0 = cx[i] - y0
            r1 = cy[i] - y1
            r2 = cz[i] - y2
            inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + 1e-300)
            w1 = w * inv
            w3 = w1 * inv * inv
            acc[0, i] += w1 + w3 * r0 * r0
            acc[1, i] += w1 + w3 * r1 * r1
            acc[2, i] += w1 + w3 * r2 * r2
            acc[3, i] += w3 * r0 * r1
            acc[4, i] += w3 * r1 * r2
            acc[5, i] += w3 * r0 * r2
    g = np.zeros(6)
    p = np.zeros(3)
    solid = np.zeros(1)
    stack = new_stack()
    lim2 = (1.0 + TIE) * (eta * radii[j]) ** 2
    for i in range(n):
        d2 = (cx[i] - centers[j, 0]) ** 2 + (cy[i] - centers[j, 1]) ** 2 + (cz[i] - centers[j, 2]) ** 2
        if i != self_target and d2 > lim2:
            continue
        for k in range(6):
            g[k] = 0.0
        x = coll[i]
        if i == self_target:
            for q in range(self_w.shape[1]):
                _add_stokeslet(g, x, self_pts[j, q, 0], self_pts[j, q, 1], self_pts[j, q, 2], self_w[j, q])
        else:
            adaptive_element(x, elem_nodes[j], leaf_s, leaf_t, leaf_w, eta, max_depth, stack, g, p, solid, False)
        for k in range(6):
            acc[k, i] = g[k]


@njit(cache=True, inline="always")
def _store_column(acc, r, out_t):
    """Write the symmetric 3x3 blocks of ``acc`` (6, n) into rows ``r..r+2`` of ``out_t``."""
    for i in range(acc.shape[1]):
        c = 3 * i
        out_t[r, c] = acc[0, i]
        out_t[r + 1, c + 1] = acc[1, i]
        out_t[r + 2, c + 2] = acc[2, i]
        out_t[r, c + 1] = acc[3, i]
        out_t[r + 1, c] = acc[3, i]
        out_t[r + 1, c + 2] = acc[4, i]
        out_t[r + 2, c + 1] = acc[4, i]
        out_t[r, c + 2] = acc[5, i]
        out_t[r + 2, c] = acc[5, i]


@njit(cache=True, parallel=True, fastmath=True)
def assemble_transpose(coll, elem_nodes, far_pts, far_w, self_pts, self_w, centers, radii,
                       leaf_s, leaf_t, leaf_w, eta, max_depth, body, defl_row, defl_col, out_t):
    """Fill ``out_t`` (3N x 3N, C order) with the transpose of the matrix

        A[3i+a, 3j+b] = int_{E_j} G_ab(x_i - y) dS_y + [body_i = body_j] defl_row[i, a] defl_col[j, b]

    (the second term is the rank-one null-space deflation per body, see
    :mod:`bem.towed`).  coll : (N, 3) collocation points; elem_nodes :
    (N, 6, 3); far_pts, far_w : (N, nf, 3), (N, nf) far rule points and area
    weights; self_pts, self_w : (N, ns, 3), (N, ns) singular rule on each
    element for its own collocation point; centers, radii : (N, 3), (N,)
    bounding spheres.  Element j is far from x_i when ``|x_i - c_j| > eta
    r_j``.  Parallel over elements j: each thread owns whole rows of ``out_t``
    (the matrix's columns in Fortran order).
    """
    n = coll.shape[0]
    cx = np.ascontiguousarray(coll[:, 0])
    cy = np.ascontiguousarray(coll[:, 1])
    cz = np.ascontiguousarray(coll[:, 2])
    for j in prange(n):
        acc = np.zeros((6, n))
        _source_column(j, j, cx, cy, cz, coll, elem_nodes, far_pts, far_w, self_pts, self_w, centers, radii,
                       leaf_s, leaf_t, leaf_w, eta, max_depth, acc)
        r = 3 * j
        _store_column(acc, r, out_t)
        for i in range(n):
            if body[i] == body[j]:
                c = 3 * i
                for b in range(3):
                    for a in range(3):
                        out_t[r + b, c + a] += defl_row[i, a] * defl_col[j, b]


@njit(cache=True, parallel=True, fastmath=True)
def assemble_block_transpose(targets, self_index, elem_nodes, far_pts, far_w, self_pts, self_w, centers, radii,
                             leaf_s, leaf_t, leaf_w, eta, max_depth, out_t):
    """Fill ``out_t`` (3M x 3P, C order) with the transpose of the block

        B[3i+a, 3j+b] = int_{E_j} G_ab(x_i - y) dS_y

    between P targets ``targets`` (P, 3) and M source elements (arrays as in
    :func:`assemble_transpose`, restricted to the sources); ``self_index``
    (M,) int: the target that is source j's own collocation point, integrated
    with its singular rule, or -1 for none (the blocks between two bodies
    have none).  No deflation term.  Same regimes and the same arithmetic as
    :func:`assemble_transpose`, so a block equals the corresponding part of
    the whole matrix.
    """
    cx = np.ascontiguousarray(targets[:, 0])
    cy = np.ascontiguousarray(targets[:, 1])
    cz = np.ascontiguousarray(targets[:, 2])
    for j in prange(elem_nodes.shape[0]):
        acc = np.zeros((6, targets.shape[0]))
        _source_column(j, self_index[j], cx, cy, cz, targets, elem_nodes, far_pts, far_w, self_pts, self_w,
                       centers, radii, leaf_s, leaf_t, leaf_w, eta, max_depth, acc)
        _store_column(acc, 3 * j, out_t)


@njit(cache=True, parallel=True, fastmath={"nsz", "contract", "reassoc"})
def single_layer_at(points, density, elem_nodes, far_pts, far_w, far_n, centers, radii,
                    leaf_s, leaf_t, leaf_w, eta, max_depth, velocity, pressure, winding):
    """Velocity ``8 pi mu u``, pressure ``8 pi p`` and winding number of the
    single layer at off-surface ``points`` (P, 3) for element-constant
    ``density`` (N, 3, C), C right-hand sides.

    far_pts, far_w, far_n : (N, nf, 3), (N, nf), (N, nf, 3) points, area
    weights and unit normals of the far rule.  Writes ``velocity`` (P, 3, C),
    ``pressure`` (P, C) and ``winding`` (P,), the number of times the surface
    encloses the point, ``-(1/4 pi) int r . n / |r|^3 dS`` (1 inside a closed
    outward surface, 0 outside).  Near elements are refined adaptively down
    to ``max_depth``; where that does not resolve the distance to the
    surface (the point is on it, to within about ``2**-max_depth`` element
    sizes) ``winding`` is NaN, and the pressure there is not accurate either.
    """
    n = elem_nodes.shape[0]
    ncol = density.shape[2]
    for m in prange(points.shape[0]):
        x = points[m]
        x0, x1, x2 = x[0], x[1], x[2]
        g = np.zeros(6)
        p = np.zeros(3)
        solid = np.zeros(1)
        stack = new_stack()
        unresolved = 0
        for j in range(n):
            d2 = (x0 - centers[j, 0]) ** 2 + (x1 - centers[j, 1]) ** 2 + (x2 - centers[j, 2]) ** 2
            if d2 > (1.0 + TIE) * (eta * radii[j]) ** 2:
                # far rule, in scalars: this loop is most of the work
                g0 = g1 = g2 = g3 = g4 = g5 = 0.0
                p0 = p1 = p2 = s0 = 0.0
                for q in range(far_w.shape[1]):
                    r0 = x0 - far_pts[j, q, 0]
                    r1 = x1 - far_pts[j, q, 1]
                    r2 = x2 - far_pts[j, q, 2]
                    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                    w1 = far_w[j, q] * inv
                    w3 = w1 * inv * inv
                    g0 += w1 + w3 * r0 * r0
                    g1 += w1 + w3 * r1 * r1
                    g2 += w1 + w3 * r2 * r2
                    g3 += w3 * r0 * r1
                    g4 += w3 * r1 * r2
                    g5 += w3 * r0 * r2
                    p0 += 2.0 * w3 * r0
                    p1 += 2.0 * w3 * r1
                    p2 += 2.0 * w3 * r2
                    s0 += w3 * (r0 * far_n[j, q, 0] + r1 * far_n[j, q, 1] + r2 * far_n[j, q, 2])
                solid[0] += s0
            else:
                for k in range(6):
                    g[k] = 0.0
                for k in range(3):
                    p[k] = 0.0
                unresolved += adaptive_element(x, elem_nodes[j], leaf_s, leaf_t, leaf_w, eta, max_depth, stack,
                                               g, p, solid, True)
                g0, g1, g2, g3, g4, g5 = g[0], g[1], g[2], g[3], g[4], g[5]
                p0, p1, p2 = p[0], p[1], p[2]
            for c in range(ncol):
                q0 = density[j, 0, c]
                q1 = density[j, 1, c]
                q2 = density[j, 2, c]
                velocity[m, 0, c] += g0 * q0 + g3 * q1 + g5 * q2
                velocity[m, 1, c] += g3 * q0 + g1 * q1 + g4 * q2
                velocity[m, 2, c] += g5 * q0 + g4 * q1 + g2 * q2
                pressure[m, c] += p0 * q0 + p1 * q1 + p2 * q2
        winding[m] = np.nan if unresolved > 0 else -solid[0] / (4.0 * np.pi)


@njit(cache=True, parallel=True)
def map_points(elem_nodes, s, t, w, points, weights, normals):
    """Isoparametric map at per-element parametric points.

    elem_nodes : (m, 6, 3); s, t, w : (m, q) points and weights on the
    reference triangle.  Writes ``points`` (m, q, 3), ``weights`` (m, q)
    ``= w |x_s x x_t|`` and unit ``normals`` (m, q, 3).
    """
    for e in prange(elem_nodes.shape[0]):
        nodes = elem_nodes[e]
        for q in range(s.shape[1]):
            x0, x1, x2, j0, j1, j2 = _map(nodes, s[e, q], t[e, q])
            jac = np.sqrt(j0 * j0 + j1 * j1 + j2 * j2)
            points[e, q, 0] = x0
            points[e, q, 1] = x1
            points[e, q, 2] = x2
            weights[e, q] = w[e, q] * jac
            normals[e, q, 0] = j0 / jac
            normals[e, q, 1] = j1 / jac
            normals[e, q, 2] = j2 / jac


@njit(cache=True)
def _target_row(x, s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta, max_depth,
                stack, g, row):
    """``int_{E_j} G(x - y) dS_y`` for one target point ``x`` and the source elements ``s0 <= j < s1``
    (none of them the element of ``x``) into ``row`` (3, 3 (s1 - s0)): the far rule where ``x`` is
    farther than ``eta`` radii from ``E_j``, else adaptive subdivision, as :func:`_source_column`
    decides."""
    p = np.zeros(3)
    solid = np.zeros(1)
    for j in range(s0, s1):
        for k in range(6):
            g[k] = 0.0
        d2 = (x[0] - centers[j, 0]) ** 2 + (x[1] - centers[j, 1]) ** 2 + (x[2] - centers[j, 2]) ** 2
        if d2 > (1.0 + TIE) * (eta * radii[j]) ** 2:
            for q in range(far_w.shape[1]):
                _add_stokeslet(g, x, far_pts[j, q, 0], far_pts[j, q, 1], far_pts[j, q, 2], far_w[j, q])
        else:
            adaptive_element(x, elem_nodes[j], leaf_s, leaf_t, leaf_w, eta, max_depth, stack, g, p, solid, False)
        c = 3 * (j - s0)
        row[0, c] = g[0]
        row[1, c + 1] = g[1]
        row[2, c + 2] = g[2]
        row[0, c + 1] = g[3]
        row[1, c] = g[3]
        row[1, c + 2] = g[4]
        row[2, c + 1] = g[4]
        row[0, c + 2] = g[5]
        row[2, c] = g[5]


@njit(cache=True)
def _block_column(j, targets, cx, cy, cz, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta,
                  max_depth, acc, col):
    """``int_{E_j} G(x_i - y) dS_y`` at every target point (none in ``E_j``) into ``col`` (3m, 3)."""
    acc[:] = 0.0
    _source_column(j, -1, cx, cy, cz, targets, elem_nodes, far_pts, far_w, far_pts, far_w, centers, radii,
                   leaf_s, leaf_t, leaf_w, eta, max_depth, acc)
    for i in range(targets.shape[0]):
        r = 3 * i
        col[r, 0] = acc[0, i]
        col[r + 1, 1] = acc[1, i]
        col[r + 2, 2] = acc[2, i]
        col[r, 1] = acc[3, i]
        col[r + 1, 0] = acc[3, i]
        col[r + 1, 2] = acc[4, i]
        col[r + 2, 1] = acc[4, i]
        col[r, 2] = acc[5, i]
        col[r + 2, 0] = acc[5, i]


@njit(cache=True)
def _pseudo_inverse3(p):
    """(3, 3) pseudo-inverse of a pivot block, singular values below 1e-13 of the largest dropped."""
    u, s, vt = np.linalg.svd(p)
    out = np.zeros((3, 3))
    for k in range(3):
        if s[k] > 1e-13 * s[0]:
            for a in range(3):
                for b in range(3):
                    out[a, b] += vt[k, a] * u[b, k] / s[k]
    return out


@njit(cache=True)
def _block_workspace(targets, n):
    """Work space of one block's rows and columns (:func:`aca_block`, :func:`sampled_error`) for
    ``targets`` (m, 3) against ``n`` source elements: the targets' coordinates as contiguous
    columns, the adaptive rule's stack and accumulators, one block row (3, 3n) and one block
    column (3m, 3)."""
    m = targets.shape[0]
    return (np.ascontiguousarray(targets[:, 0]), np.ascontiguousarray(targets[:, 1]),
            np.ascontiguousarray(targets[:, 2]), new_stack(), np.zeros(6), np.zeros((6, m)),
            np.zeros((3, 3 * n)), np.zeros((3 * m, 3)))


@njit(cache=True)
def _subtract_rank(out, coeff, at, factors, rank, length):
    """``out[c, :length] -= sum_k coeff[k, at + c] factors[k, :length]`` for c = 0, 1, 2 and k < rank: a row
    triple's (or a column triple's, transposed) residual against the first ``rank`` ACA terms,
    each ``factors`` row read once in memory order."""
    for k in range(rank):
        f0 = coeff[k, at]
        f1 = coeff[k, at + 1]
        f2 = coeff[k, at + 2]
        for b in range(length):
            w = factors[k, b]
            out[0, b] -= f0 * w
            out[1, b] -= f1 * w
            out[2, b] -= f2 * w


@njit(cache=True)
def aca_block(targets, s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta, max_depth,
              tol, max_rank, checks, check_factor, u, v):
    """Adaptive cross approximation with partial pivoting of the single-layer block between the
    points ``targets`` (m, 3) and the source elements ``s0 <= j < s1`` (n = s1 - s0; none of them
    holds a target), in the block form of :mod:`bem.low_rank`: each step adds the rank-3 cross
    ``C[:, J] C[I, J]^+ C[I, :]`` of the target element ``I`` with the largest residual column entry
    and the source element ``J`` with the largest residual in its rows.

    u (3m, >= max_rank + 3), v (>= max_rank + 3, 3n) : work space; on success ``u[:, :rank]``,
    ``v[:rank]`` hold the factors (C ~ u v).  Stops when a step's Frobenius norm is at most ``tol``
    times the approximation's (the root of the sum of the steps' squares).  Then ``checks`` exact
    block rows of targets never pivoted on and as many block columns of sources never pivoted on,
    spread evenly, are compared with the factors: the relative Frobenius error over them must be
    at most ``check_factor * tol``.  Returns the rank, or -1 where the rank reached ``max_rank``
    first, -2 where the check failed.
    """
    m = targets.shape[0]
    n = s1 - s0
    cx, cy, cz, stack, g, acc, row, col = _block_workspace(targets, n)
    # U is built transposed (ut: a column of U a contiguous row) and the residual column with it
    # (colt, 3 x 3m): each step reads all of U and of V once, in memory order (U (3m, rank) in C
    # order read column by column cost 85 % of a 1280 x 1280 block's ACA); the arithmetic is the
    # same, term by term in the same order
    ut = np.empty((u.shape[1], 3 * m))
    colt = np.empty((3, 3 * m))
    visited = np.zeros(m, dtype=np.bool_)
    pivoted = np.zeros(n, dtype=np.bool_)
    norm2 = 0.0
    rank = 0
    i = 0
    n_visited = 0
    while True:
        visited[i] = True
        n_visited += 1
        row[:] = 0.0
        _target_row(targets[i], s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta,
                    max_depth, stack, g, row)
        _subtract_rank(row, ut, 3 * i, v, rank, 3 * n)  # the row's residual: less U[i] V
        j = 0
        best = -1.0
        for jj in range(n):
            size = 0.0
            for a in range(3):
                for b in range(3):
                    size += row[a, 3 * jj + b] ** 2
            if size > best:
                best = size
                j = jj
        pivoted[j] = True
        _block_column(s0 + j, targets, cx, cy, cz, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t,
                      leaf_w, eta, max_depth, acc, col)
        for b in range(3):
            for a in range(3 * m):
                colt[b, a] = col[a, b]
        _subtract_rank(colt, v, 3 * j, ut, rank, 3 * m)  # the column's residual: less (U V[:, j])^T
        pinv = _pseudo_inverse3(colt[:, 3 * i:3 * i + 3].T.copy())
        for b in range(3):
            for a in range(3 * m):
                ut[rank + b, a] = colt[0, a] * pinv[0, b] + colt[1, a] * pinv[1, b] + colt[2, a] * pinv[2, b]
        for a in range(3):
            for b in range(3 * n):
                v[rank + a, b] = row[a, b]
        # ||u_new row||_F^2 = sum (u_new^T u_new) * (row row^T)
        step2 = 0.0
        for a in range(3):
            for b in range(3):
                uu = 0.0
                for r in range(3 * m):
                    uu += ut[rank + a, r] * ut[rank + b, r]
                rr = 0.0
                for c in range(3 * n):
                    rr += row[a, c] * row[b, c]
                step2 += uu * rr
        norm2 += step2
        rank += 3
        if step2 <= tol * tol * norm2:
            break
        if rank >= max_rank or n_visited == m:
            return -1
        best = -1.0
        for ii in range(m):
            if visited[ii]:
                continue
            size = 0.0
            for a in range(3):
                for b in range(3):
                    size += colt[b, 3 * ii + a] ** 2
            if size > best:
                best = size
                i = ii
    for k in range(rank):
        for a in range(3 * m):
            u[a, k] = ut[k, a]
    error2, exact2 = sampled_error(targets, s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t,
                                   leaf_w, eta, max_depth, u, v, rank, visited, pivoted, checks)
    if error2 > (check_factor * tol) ** 2 * exact2:
        return -2
    return rank


@njit(cache=True)
def _spread(free, count):
    """``count`` indices of the True entries of ``free``, evenly spread (all of them if fewer)."""
    idx = np.flatnonzero(free)
    k = min(count, idx.size)
    out = np.empty(k, dtype=np.int64)
    for c in range(k):
        out[c] = idx[int(np.round(c * (idx.size - 1) / max(k - 1, 1)))]
    return out


@njit(cache=True)
def sampled_error(targets, s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta,
                  max_depth, u, v, rank, visited, pivoted, checks):
    """Squared Frobenius error of ``u[:, :rank] v[:rank]`` against the exact block on ``checks``
    block rows of targets not ``visited`` and ``checks`` block columns of sources not ``pivoted``
    (spread evenly), and the squared norm of those exact entries: ``(error2, exact2)``."""
    m = targets.shape[0]
    n = s1 - s0
    cx, cy, cz, stack, g, acc, row, col = _block_workspace(targets, n)
    error2 = 0.0
    exact2 = 0.0
    approx = np.empty((3, 3 * n))  # each entry of u v summed over k in order, V read in memory order
    for i in _spread(~visited, checks):
        row[:] = 0.0
        _target_row(targets[i], s0, s1, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w, eta,
                    max_depth, stack, g, row)
        approx[:] = 0.0
        for k in range(rank):
            f0 = u[3 * i, k]
            f1 = u[3 * i + 1, k]
            f2 = u[3 * i + 2, k]
            for b in range(3 * n):
                vb = v[k, b]
                approx[0, b] += f0 * vb
                approx[1, b] += f1 * vb
                approx[2, b] += f2 * vb
        for a in range(3):
            for b in range(3 * n):
                error2 += (row[a, b] - approx[a, b]) ** 2
                exact2 += row[a, b] ** 2
    vj = np.empty((3, rank))
    for j in _spread(~pivoted, checks):
        _block_column(s0 + j, targets, cx, cy, cz, elem_nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t,
                      leaf_w, eta, max_depth, acc, col)
        for b in range(3):
            for k in range(rank):
                vj[b, k] = v[k, 3 * j + b]
        for a in range(3 * m):
            for b in range(3):
                approx_ab = 0.0
                for k in range(rank):
                    approx_ab += u[a, k] * vj[b, k]
                error2 += (col[a, b] - approx_ab) ** 2
                exact2 += col[a, b] ** 2
    return error2, exact2
