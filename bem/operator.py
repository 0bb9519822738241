"""Discretised single-layer operator: collocation data, quadrature and dense assembly.

Constant force density per element, collocation at each element's
parametric centroid (bem/DESIGN.md section 2).  The dense matrix ``A`` assembled
here is the integral of the Stokeslet alone,
``A[3i:3i+3, 3j:3j+3] = int_{E_j} G(x_i - y) dS_y``; the velocity is
``u = A q / (8 pi mu)``.  The solves take it, or the hierarchical matrix of the same
entries, through :mod:`bem.single_layer`.
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from bem import kernels
from bem.geometry import (ElementMoments, Surface, SurfaceSamples, centroids, element_moments,
                          metric_factors, sample)
from bem.quadrature import TriangleRule, radon7, singular_rule


@dataclass(frozen=True)
class QuadratureOptions:
    """Accuracy knobs of the three integration regimes.

    eta : an element (or, inside the adaptive near-field integration, a
        sub-triangle) is integrated with the fixed rule once the target point
        is farther than ``eta`` times its bounding radius.
    max_depth : deepest subdivision level of the adaptive near-field rule.
    self_radial, self_angular : Gauss points in the radial direction and
        per angular panel of the singular rule
        (:func:`bem.quadrature.singular_rule`); 6 and 6 give about 1e-10 on
        flat triangles up to aspect ratio 60 (tests/test_quadrature.py).
    """

    eta: float = 3.0
    max_depth: int = 12
    self_radial: int = 6
    self_angular: int = 6
    leaf: TriangleRule = field(default_factory=radon7)

    def fingerprint(self) -> str:
        """An exact digest of the settings, for cache keys (``repr`` prints the leaf rule's arrays to
        8 digits only)."""
        h = hashlib.sha1(repr((self.eta, self.max_depth, self.self_radial, self.self_angular)).encode())
        for a in (self.leaf.s, self.leaf.t, self.leaf.w):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()


@dataclass(frozen=True)
class Discretisation:
    """Everything the numba loops need, computed once per surface.

    collocation, normals : (N, 3) point and unit outward normal at each
        element's parametric centroid.
    nodes : (N, 6, 3) element node coordinates.
    far, singular : samples of the far-field rule and of the singular rule.
    centers, radii : (N, 3), (N,) mapped centroid and largest distance from
        it to the element's nodes.
    moments : exact area, first moment and normal integral per element.
    """

    surface: Surface
    options: QuadratureOptions
    collocation: np.ndarray
    normals: np.ndarray
    nodes: np.ndarray
    far: SurfaceSamples
    singular: SurfaceSamples
    centers: np.ndarray
    radii: np.ndarray
    moments: ElementMoments

    @property
    def size(self) -> int:
        """Number of unknowns, 3 N."""
        return 3 * self.surface.n_elements


def discretise(surface: Surface, options: QuadratureOptions | None = None, singular: bool = True) -> Discretisation:
    """The collocation data and rules of ``surface``.

    singular : False leaves out the singular rule (each element's integral over itself, most of
    the cost and of the memory: 22 of 23 MB at 1280 elements): the result gives the blocks between
    bodies (:func:`assemble_block`), the rows it is asked for (:func:`assemble_rows`, which then
    computes the rule for those rows alone) and the fields off the surface, while :func:`assemble`
    refuses it.
    """
    options = options or QuadratureOptions()
    coll, normals = centroids(surface)
    nodes = np.ascontiguousarray(surface.element_nodes())
    radii = np.linalg.norm(nodes - coll[:, None, :], axis=-1).max(axis=1)
    rule = _singular_samples(surface, options) if singular else _no_rule(surface.n_elements)
    return Discretisation(surface, options, coll, normals, nodes, sample(surface, options.leaf), rule,
                          coll.copy(), radii, element_moments(surface))


def _singular_samples(surface: Surface, options: QuadratureOptions) -> SurfaceSamples:
    """The singular rule of every element of ``surface`` about its collocation point (its
    parametric centroid)."""
    third = 1.0 / 3.0
    s, t, w = singular_rule(metric_factors(surface, third, third), (third, third),
                            options.self_radial, options.self_angular)
    return sample(surface, TriangleRule(s, t, w))


def placed(pieces: Sequence[tuple[Discretisation, np.ndarray, np.ndarray]], surface: Surface,
           singular: bool = True) -> Discretisation:
    """The discretisation of ``surface`` from those of its pieces moved rigidly, no rule recomputed.

    pieces : ``(disc, Q, s)`` in ``surface``'s element order: piece k's
        elements are ``disc.surface``'s with its nodes at ``Q x + s`` (Q
        orthogonal, the same node order), as a rigid part of a swimmer is.
        All with the same quadrature options.

    Every rule lives in its element's parametric coordinates, and its
    weights are area elements: both intrinsic to the element's shape, which a
    rigid motion keeps.  So points, nodes, centres and first moments move,
    normals and normal integrals turn (times ``det Q``: with the node order
    kept a mirror reverses the parametrisation's orientation, as
    :func:`discretise` of the moved surface finds too), and weights, radii and
    areas stay.  The result equals :func:`discretise` of ``surface`` to
    rounding, for a fraction of its cost (the singular rule is most of it).
    Pieces whose singular rules have different point counts (panels per
    element: :func:`bem.quadrature.singular_rule`) are padded to the largest
    with repeats of an element's own points at zero weight, as that rule pads
    its own unused panels.  The result equals :func:`discretise` of
    ``surface`` to rounding.

    singular : False leaves the singular rule out (as :func:`discretise` can;
    the pieces may lack it too): the result still gives the blocks between
    bodies and the fields off the surface, while :func:`assemble` refuses it.
    Moving that rule's points was most of placing two 1200-element parts
    (of 42 ms a configuration with it).
    """
    options = pieces[0][0].options
    if any(d.options.fingerprint() != options.fingerprint() for d, _, _ in pieces):
        raise ValueError("the pieces were discretised with different quadrature options")
    if sum(d.surface.n_elements for d, _, _ in pieces) != surface.n_elements:
        raise ValueError("the pieces' elements are not the surface's")
    if singular and any(d.singular.weights.shape[1] == 0 for d, _, _ in pieces):
        raise ValueError("a piece has no singular rule (discretise(..., singular=False)): place the pieces with "
                         "singular=False, or discretise them whole")
    q_singular = max(d.singular.weights.shape[1] for d, _, _ in pieces)

    def moved(d: Discretisation, q: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
        q, s = np.asarray(q, dtype=float), np.asarray(s, dtype=float)
        turn = np.linalg.det(q) * q  # normals: the parametrisation's orientation flips under a mirror
        extra = q_singular - d.singular.weights.shape[1]

        def padded(a: np.ndarray) -> np.ndarray:  # repeats of the element's own rule points
            return np.concatenate([a, np.take(a, np.arange(extra), axis=1, mode="wrap")], axis=1)

        out = {"collocation": d.collocation @ q.T + s, "normals": d.normals @ turn.T,
               "nodes": d.nodes @ q.T + s, "far_points": d.far.points @ q.T + s,
               "far_weights": d.far.weights, "far_normals": d.far.normals @ turn.T,
               "centers": d.centers @ q.T + s, "radii": d.radii, "area": d.moments.area,
               "first": d.moments.first @ q.T + d.moments.area[:, None] * s,
               "normal": d.moments.normal @ turn.T}
        if singular:
            out.update(singular_points=padded(d.singular.points @ q.T + s),
                       singular_weights=np.pad(d.singular.weights, ((0, 0), (0, extra))),
                       singular_normals=padded(d.singular.normals @ turn.T))
        return out

    each = [moved(*piece) for piece in pieces]
    f = {name: np.ascontiguousarray(np.concatenate([m[name] for m in each], axis=0)) for name in each[0]}
    rule = (SurfaceSamples(f["singular_points"], f["singular_weights"], f["singular_normals"]) if singular
            else _no_rule(surface.n_elements))
    return Discretisation(surface, options, f["collocation"], f["normals"], f["nodes"],
                          SurfaceSamples(f["far_points"], f["far_weights"], f["far_normals"]), rule,
                          f["centers"], f["radii"], ElementMoments(f["area"], f["first"], f["normal"]))


def _no_rule(m: int) -> SurfaceSamples:
    """A rule with no points on each of m elements."""
    return SurfaceSamples(np.empty((m, 0, 3)), np.empty((m, 0)), np.empty((m, 0, 3)))


def assemble(disc: Discretisation, deflation: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Dense single-layer matrix ``A`` (3N x 3N, Fortran order, float64).

    deflation : optional ``(row, col)``, each (N, 3): adds the rank-one
        term ``row[i] col[j]^T`` to block (i, j) whenever elements i and j
        belong to the same body (the null-space deflation of
        :mod:`bem.towed`).

    Filled by the parallel numba loop in its transpose's C order, which is
    the matrix itself in Fortran order: LAPACK takes it without a copy.
    """
    n = disc.surface.n_elements
    if disc.singular.weights.shape[1] == 0 and n > 0:
        raise ValueError("this discretisation has no singular rule (discretise or placed with singular=False): it "
                         "cannot give an element's integral over itself; discretise the surface with the rule, or "
                         "place it with the rule")
    row, col = deflation if deflation is not None else (np.zeros((n, 3)), np.zeros((n, 3)))
    out_t = np.empty((3 * n, 3 * n))
    o = disc.options
    kernels.assemble_transpose(disc.collocation, disc.nodes, disc.far.points, disc.far.weights,
                               disc.singular.points, disc.singular.weights, disc.centers, disc.radii,
                               o.leaf.s, o.leaf.t, o.leaf.w, o.eta, o.max_depth, disc.surface.body,
                               np.ascontiguousarray(row, dtype=float), np.ascontiguousarray(col, dtype=float),
                               out_t)
    return out_t.T


def assemble_block(disc: Discretisation, targets: slice, sources: slice) -> np.ndarray:
    """The block ``A[targets, sources]`` of :func:`assemble`'s matrix between two bodies (Fortran order).

    targets, sources : element ranges that share no body (no singular
    element, no deflation term).  Shape (3 len(targets), 3 len(sources)),
    equal to the same rows and columns of the whole matrix.
    """
    body, k = disc.surface.body, disc.surface.n_bodies
    if np.any(np.bincount(body[targets], minlength=k) * np.bincount(body[sources], minlength=k)):  # 5 us, no sort
        raise ValueError("the targets and sources of a block share a body: its self and deflation terms are "
                         "only in the whole matrix (assemble)")
    n_s = sources.stop - sources.start
    return _block(disc, disc.collocation[targets], sources, np.full(n_s, -1, dtype=np.int64))


def assemble_rows(disc: Discretisation, rows: np.ndarray) -> np.ndarray:
    """The rows of elements ``rows`` (R,) of :func:`assemble`'s matrix without deflation, all its
    columns: shape (3R, 3N), Fortran order, equal to those rows of the whole matrix.  Each row's
    own element is integrated with the singular rule: ``disc``'s, or, for a discretisation
    without it (:func:`discretise` ``singular=False``), one computed for those elements alone."""
    n = disc.surface.n_elements
    rows = np.asarray(rows, dtype=np.int64)
    if np.unique(rows).size != rows.size:
        raise ValueError("assemble_rows needs distinct rows: a repeated element's own integral would be lost")
    self_index = np.full(n, -1, dtype=np.int64)
    self_index[rows] = np.arange(rows.size)
    rule = disc.singular
    if rule.weights.shape[1] == 0 and rows.size > 0:  # the rows' own rules, in place (the others unused)
        surface = disc.surface
        mine = _singular_samples(Surface(surface.nodes, surface.elements[rows], surface.body[rows]), disc.options)
        q = mine.weights.shape[1]
        rule = SurfaceSamples(np.zeros((n, q, 3)), np.zeros((n, q)), np.zeros((n, q, 3)))
        rule.points[rows], rule.weights[rows] = mine.points, mine.weights
    return _block(disc, disc.collocation[rows], slice(0, n), self_index, rule)


def _block(disc: Discretisation, targets: np.ndarray, sources: slice, self_index: np.ndarray,
           rule: SurfaceSamples | None = None) -> np.ndarray:
    """The single-layer integrals of elements ``sources`` at points ``targets`` (P, 3), with the
    singular rule ``rule`` (default ``disc``'s) where ``self_index`` (one per source) names a
    target: (3P, 3M), Fortran order."""
    rule = disc.singular if rule is None else rule
    n_s = sources.stop - sources.start
    out_t = np.empty((3 * n_s, 3 * targets.shape[0]))
    o = disc.options

    def src(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[sources])

    kernels.assemble_block_transpose(np.ascontiguousarray(targets), self_index, src(disc.nodes),
                                     src(disc.far.points), src(disc.far.weights), src(rule.points),
                                     src(rule.weights), src(disc.centers), src(disc.radii),
                                     o.leaf.s, o.leaf.t, o.leaf.w, o.eta, o.max_depth, out_t)
    return out_t.T


def single_layer_field(disc: Discretisation, density: np.ndarray,
                       points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``int G q dS`` and ``int p . q dS`` at off-surface points.

    density : (N, 3, C) element-constant force density on the fluid.
    points : (P, 3), none of them on the surface.
    Returns ``(8 pi mu u, 8 pi p)`` of shapes (P, 3, C) and (P, C).
    """
    velocity, pressure, _ = single_layer_field_and_winding(disc, density, points)
    return velocity, pressure


def single_layer_field_and_winding(disc: Discretisation, density: np.ndarray,
                                   points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`single_layer_field` and, in the same pass, the winding number at ``points``.

    The winding number (P,) is the solid angle the curved surface subtends
    at each point over 4 pi, integrated with the exact normal of every
    element: the number of bodies that contain the point (0 or 1 for
    bodies apart), 1/2 on the surface.
    """
    density = np.ascontiguousarray(density, dtype=np.float64)
    points = np.ascontiguousarray(points, dtype=np.float64)
    vel = np.zeros((points.shape[0], 3, density.shape[2]))
    pre = np.zeros((points.shape[0], density.shape[2]))
    winding = np.zeros(points.shape[0])
    o = disc.options
    kernels.single_layer_at(points, density, disc.nodes, disc.far.points, disc.far.weights, disc.far.normals,
                            disc.centers, disc.radii, o.leaf.s, o.leaf.t, o.leaf.w, o.eta, o.max_depth, vel, pre,
                            winding)
    return vel, pre, winding
