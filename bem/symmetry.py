"""Orthogonal maps between surfaces and within one, and the towed solve reduced by mirror symmetry.

Between surfaces (:func:`similarity_match`): two parts whose surfaces differ
by a translation, an orthogonal map and a uniform scale s element by element
have matrices that differ by that map and the factor s (``G(Q r) = Q G(r) Q^T``,
``G(s r) = G(r) / s`` on an area ``s^2`` times larger), so they share one
factorization (:mod:`bem.stroke_solver`).

Within a surface (:func:`mirror_group`): a reflection ``x_a -> 2 p_a - x_a``
in a coordinate plane that maps every element onto an element (nodes onto
nodes, in an order the quadrature does not see) commutes with the deflated
single-layer matrix ``A`` of :mod:`bem.towed`.  With ``rho(g)`` the map of
unknowns (element i's traction ``q_i`` to element ``g i``, turned by the
diagonal ``S_g``), ``rho(g) A rho(g)^T = A`` because ``G(S r) = S G(r) S``,
the rules of an element and of its image sample mirrored points with the
same weights, and the deflation's normals turn with ``S``.  The k
reflections found (k <= 3) generate an abelian group of order ``m = 2^k``
whose characters ``chi_c(g) = (-1)^popcount(c & g)`` are +-1; its projectors
``P_c = (1/m) sum_g chi_c(g) rho(g)`` split the unknowns into m orthogonal
subspaces that ``A`` maps into themselves (the group-theoretic block
diagonalisation of symmetric boundary element methods, e.g. M. Bonnet,
Int. J. Numer. Meth. Eng. 57, 1053, 2003).  With ``U_c`` an orthonormal basis of
``P_c``'s range (the projections of one element per orbit, each traction
component separately: ``S_g`` is diagonal),

    A = sum_c U_c B_c U_c^T,    B_c = U_c^T A U_c,    A^-1 b = sum_c U_c B_c^-1 U_c^T b,

and ``B_c``'s row for representative element r and component a is
``A[3r + a, :] U_c / |P_c e_(r,a)|`` (``P_c`` is symmetric and commutes with
``A``), so only the rows of one element per orbit are assembled: about 1/m of
the matrix, m LUs of about 3N/m unknowns (1/m^2 of the whole LU's work) and
the same answer to rounding.  Written here because no library block-diagonalises
a dense operator by a permutation symmetry.  The commutation rests on the
rules being the same on an element and its image; it is checked on a few
assembled rows of non-representative elements before it is used.
"""
from __future__ import annotations

import itertools
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from scipy.linalg import blas
from scipy.spatial import cKDTree

from bem import linalg
from bem.failures import NotConvergedWarning
from bem.geometry import Surface, centroids
from bem.operator import Discretisation, QuadratureOptions, assemble_rows
from bem.quadrature import TriangleRule

MATCH_TOLERANCE = 1e-9
"""Largest node mismatch, relative to the surface's size, for a similarity (an orthogonal map and a
uniform scale) between two parts to be accepted (:func:`similarity_match`)."""

MIRROR_TOLERANCE = 1e-12
"""Largest node mismatch, relative to the surface's size, for a reflection of a surface onto itself
(:func:`mirror_group`).  The reduced solve is that of the mirror-symmetric matrix, so a surface's
asymmetry enters its answer: an edge node slid by 1e-9 along a flat edge (which changes neither
normals nor areas, where the deflation check looks) was accepted at 1e-9 and gave a residual of
3.9e-10 against the whole matrix while its blocks reported 1e-13.  The built-in meshes are
symmetric to 3e-16."""

_EDGE = {frozenset((0, 1)): 3, frozenset((1, 2)): 4, frozenset((0, 2)): 5}


def _node_permutations() -> list[np.ndarray]:
    """The six relabellings of a 6-node triangle's corners, edge nodes following their edges."""
    out = []
    for corners in itertools.permutations(range(3)):
        edges = [_EDGE[frozenset((corners[i], corners[(i + 1) % 3]))] for i in range(3)]
        out.append(np.array([*corners, *edges]))
    return out


RELABELLINGS = _node_permutations()
"""The six relabellings of a 6-node triangle (corners, then edge nodes), identity first."""


def rule_invariant(rule: TriangleRule, corners: np.ndarray) -> bool:
    """Whether ``rule`` has the same points and weights after an element's corners are relabelled
    (new corner i is old corner ``corners[i]``), to 1e-12.  The default leaf rule (Radon's 7
    points) is fully symmetric; a collapsed Gauss rule is not, and a part relabelled so would get
    another part's factor wrong at the rule's error (6.6e-9 in R, measured with
    ``gauss_triangle(5)``).  The singular rule and the adaptive subdivision do not depend on the
    corners' order."""
    lam = np.stack([1.0 - rule.s - rule.t, rule.s, rule.t], axis=1)
    mu = np.empty_like(lam)
    mu[:, corners] = lam
    scale = max(float(np.abs(rule.w).max()), np.finfo(float).tiny)
    gap = np.abs(mu[:, None, :] - lam[None, :, :]).max(axis=2) + np.abs(rule.w[:, None] - rule.w[None, :]) / scale
    match = gap.argmin(axis=1)  # the relabelled points must be the rule's points one to one
    return bool(np.all(gap[np.arange(len(match)), match] < 1e-12) and np.unique(match).size == match.size)


def similarity_match(reference: Surface, other: Surface,
                     quadrature: QuadratureOptions | None = None) -> tuple[np.ndarray, float] | None:
    """Orthogonal Q and scale s > 0 with ``other = s Q (reference - c_ref) + c_other`` element by
    element, or None.

    Element e of ``other`` must be the image of element e of ``reference``
    (a relabelling of its corners that the quadrature's leaf rule does not
    see, :func:`rule_invariant`: the rules then sample the same points of
    each element, and the matrices are equal to rounding); ``c`` are the
    mean element nodes.  s is the ratio of the root-mean-square distances
    of the two surfaces' element nodes to ``c``; a ratio within
    :data:`MATCH_TOLERANCE` of 1 is taken as 1 (the nodes match to that
    tolerance either way).  Q comes from the orthogonal Procrustes problem
    (SVD) for each corner relabelling, and is accepted when every node
    matches to :data:`MATCH_TOLERANCE` times the size of ``other`` and the
    outward normals at the collocation points map onto each other
    (``n_other = Q n_ref``).
    """
    if reference.elements.shape != other.elements.shape or np.any(reference.body != other.body):
        return None
    ref = reference.element_nodes()
    oth = other.element_nodes()
    ref = ref - ref.reshape(-1, 3).mean(axis=0)
    oth = oth - oth.reshape(-1, 3).mean(axis=0)
    rms_ref, rms_oth = np.sqrt(np.mean(ref ** 2)), np.sqrt(np.mean(oth ** 2))
    if not rms_ref > 0.0 or not rms_oth > 0.0:
        return None
    scale = float(rms_oth / rms_ref)
    if abs(scale - 1.0) <= MATCH_TOLERANCE:
        scale = 1.0
    size = np.linalg.norm(oth, axis=-1).max()
    if abs(scale * np.linalg.norm(ref, axis=-1).max() - size) > MATCH_TOLERANCE * size:
        return None
    target = oth.reshape(-1, 3)
    leaf = (quadrature or QuadratureOptions()).leaf
    for perm in RELABELLINGS:
        if not rule_invariant(leaf, perm[:3]):
            continue
        source = scale * ref[:, perm].reshape(-1, 3)
        u, _, vt = np.linalg.svd(target.T @ source)
        q = u @ vt
        if np.abs(source @ q.T - target).max() > MATCH_TOLERANCE * size:
            continue
        _, n_ref = centroids(reference)
        _, n_oth = centroids(other)
        if np.abs(n_ref @ q.T - n_oth).max() < 1e-6:
            return q, scale
    return None


def orthogonal_match(reference: Surface, other: Surface,
                     quadrature: QuadratureOptions | None = None) -> np.ndarray | None:
    """Orthogonal Q with ``other = Q (reference - c_ref) + c_other`` element by element, or None:
    :func:`similarity_match` at scale 1."""
    match = similarity_match(reference, other, quadrature)
    return match[0] if match is not None and match[1] == 1.0 else None


@dataclass(frozen=True)
class MirrorGroup:
    """The reflections in coordinate planes through one point that map a surface's elements onto
    its elements, and the group they generate (order ``m = 2^k``).

    axes : the k reflected coordinates (the generators), increasing; the planes pass through the
        surface's mean collocation point.
    images : (m, N) int; group element g takes element i to element ``images[g, i]``.  g is a
        bitmask over ``axes`` (bit b: the reflection in ``axes[b]``; g = 0 the identity).
    """

    axes: tuple[int, ...]
    images: np.ndarray

    @property
    def order(self) -> int:
        """The group's order m = 2^k, the identity included."""
        return self.images.shape[0]

    @property
    def signs(self) -> np.ndarray:
        """(m, 3) the diagonal of g's matrix ``S_g``: -1 on the axes whose bits g sets."""
        g = np.arange(self.order)
        out = np.ones((self.order, 3))
        for b, a in enumerate(self.axes):
            out[(g >> b) & 1 == 1, a] = -1.0
        return out

    def characters(self) -> np.ndarray:
        """(m, m) ``chi[c, g] = (-1)^popcount(c & g)``: the group's characters, all +-1."""
        g = np.arange(self.order)
        bits = np.array([bin(int(v)).count("1") for v in (g[:, None] & g[None, :]).ravel()])
        return (1 - 2 * (bits % 2)).reshape(self.order, self.order).astype(float)


def mirror_group(surface: Surface, quadrature: QuadratureOptions | None = None) -> MirrorGroup | None:
    """The coordinate-plane reflections that map ``surface`` onto itself element by element, or None.

    A reflection in axis a about the mean collocation point is accepted when
    every element's nodes go onto another element's (or its own) nodes to
    :data:`MIRROR_TOLERANCE` times the surface's size, in a relabelling of
    corners the leaf rule does not see (:func:`rule_invariant`), with the
    outward normals mapped onto each other and the bodies kept.  Only
    coordinate planes are tried: a surface symmetric about other planes is
    solved without the reduction, not wrongly.
    """
    n = surface.n_elements
    if n == 0:
        return None
    leaf = (quadrature or QuadratureOptions()).leaf
    relabellings = [p for p in RELABELLINGS if rule_invariant(leaf, p[:3])]
    coll, normals = centroids(surface)
    nodes = surface.element_nodes()
    origin = coll.mean(axis=0)
    size = max(float(np.abs(nodes - origin).max()), np.finfo(float).tiny)
    tree = cKDTree(coll)
    axes, perms = [], []
    for a in range(3):
        sign = np.ones(3)
        sign[a] = -1.0
        distance, image = tree.query((coll - origin) * sign + origin)
        if distance.max() > MIRROR_TOLERANCE * size or np.unique(image).size != n:
            continue
        if np.any(surface.body[image] != surface.body) or np.abs(normals * sign - normals[image]).max() > 1e-6:
            continue
        mirrored = (nodes - origin) * sign + origin
        gap = np.min([np.abs(mirrored - nodes[image][:, p]).max(axis=(1, 2)) for p in relabellings], axis=0)
        if gap.max() > MIRROR_TOLERANCE * size:
            continue
        axes.append(a)
        perms.append(image)
    if not axes:
        return None
    m = 2 ** len(axes)
    images = np.empty((m, n), dtype=np.int64)
    for g in range(m):
        image = np.arange(n)
        for b in range(len(axes)):
            if g >> b & 1:
                image = perms[b][image]
        images[g] = image
    return MirrorGroup(tuple(axes), images)


REFLECTION_CHECK_ROWS = 3
"""Rows of non-representative elements assembled per reflection to check that the matrix commutes
with it (:func:`mirrored_blocks`) before only the representatives' rows are used."""


def trivial_group(n_elements: int) -> MirrorGroup:
    """The group of the identity alone (no reflection): its one block is the whole matrix."""
    return MirrorGroup((), np.arange(n_elements, dtype=np.int64)[None, :])


@dataclass(frozen=True)
class MirrorBasis:
    """The orthonormal bases ``U_c`` of a :class:`MirrorGroup`'s characters (module doc), as the
    rows and weights that move unknowns (3N, ...) into the m blocks (m, 3R, ...) and back.

    columns : (m, 3R) the row ``3 images[g, r] + a`` that group element g gives the block
        unknown (r, a) of representative element r (one element per orbit) and component a.
    weights : (m, 3R) ``(S_g)_aa / m / |P_c e_(r,a)|``; ``U_c``'s entry in row ``columns[g, j]``
        of its column j is ``chi[c, g] weights[g, j]``.
    norms : (3R,) ``|P_c e_(r,a)|`` where it is not 0 (the same for every character c).
    characters : (m, m) :meth:`MirrorGroup.characters`.
    allowed : (m, 3R) bool; False where ``P_c e_(r,a) = 0`` (an orbit with fewer images than m
        carries no unknown of character c there: the block's row and column are the identity's
        and the unknown is 0).
    size : 3N, the unknowns.
    """

    columns: np.ndarray
    weights: np.ndarray
    norms: np.ndarray
    characters: np.ndarray
    allowed: np.ndarray
    size: int

    @classmethod
    def of(cls, group: MirrorGroup) -> "MirrorBasis":
        """The basis of ``group``."""
        images, signs, m = group.images, group.signs, group.order
        representatives = np.unique(images.min(axis=0))
        count = representatives.size
        columns = (3 * images[:, representatives][:, :, None] + np.arange(3)).reshape(m, -1)
        fixed = images[:, representatives] == representatives  # (m, R): g fixes r
        norms = np.repeat(np.sqrt(fixed.sum(axis=0) / m), 3)
        component_signs = np.tile(signs, count)  # (m, 3R): (S_g)_aa at (r, a)
        weights = component_signs / m / norms
        chi = group.characters()
        fixed3 = np.repeat(fixed, 3, axis=1)  # (m, 3R)
        allowed = np.stack([np.all(~fixed3 | (chi[c][:, None] * component_signs == 1.0), axis=0) for c in range(m)])
        return cls(columns, weights, norms, chi, allowed, 3 * images.shape[1])

    @property
    def representatives(self) -> np.ndarray:
        """(R,) the element of each orbit whose rows are assembled."""
        return self.columns[0, ::3] // 3

    def split(self, v: np.ndarray) -> np.ndarray:
        """``U_c^T v`` for every character: v (3N, k) to (m, 3R, k), 0 where not allowed."""
        gathered = v[self.columns] * self.weights[:, :, None]  # (m, 3R, k)
        out = np.tensordot(self.characters, gathered, axes=(1, 0))
        out[~self.allowed] = 0.0
        return out

    def join(self, blocks: np.ndarray) -> np.ndarray:
        """``sum_c U_c x_c``: blocks (m, 3R, k) to (3N, k)."""
        mixed = np.tensordot(self.characters.T, blocks, axes=(1, 0)) * self.weights[:, :, None]  # (m, 3R, k)
        out = np.zeros((self.size, blocks.shape[2]))
        for g in range(self.columns.shape[0]):  # one g's rows are distinct
            out[self.columns[g]] += mixed[g]
        return out


def _commutes(rows: np.ndarray, moved: int, own: int, image: np.ndarray, sign: np.ndarray) -> bool:
    """Whether the assembled row block ``moved`` (of element g k) is row block ``own`` (of k) mirrored,
    ``A[g k, g j] = S_g A[k, j] S_g``, to 1e-12 of its largest entry (``image``, ``sign``: g's
    element map and diagonal)."""
    n = image.size
    got = rows[3 * moved:3 * moved + 3].reshape(3, n, 3)
    mine = rows[3 * own:3 * own + 3].reshape(3, n, 3)
    want = np.empty_like(mine)
    want[:, image] = sign[:, None, None] * mine * sign
    return bool(np.abs(got - want).max() <= 1e-12 * np.abs(got).max())


def mirrored_blocks(disc: Discretisation, group: MirrorGroup, deflation: tuple[np.ndarray, np.ndarray]
                    ) -> tuple[MirrorBasis, np.ndarray, float] | None:
    """The deflated matrix ``A`` block by block in ``group``'s basis, from the rows of one element
    per orbit, or None where the assembled rows or the deflation show that ``A`` does not commute
    with ``group`` (to 1e-12 of a row's largest entry).

    disc, deflation : the surface's discretisation (the singular rule may be left out:
        :func:`bem.operator.assemble_rows` computes it for the rows it assembles) and its
        deflation vectors ``(row, col)`` (:func:`bem.single_layer.deflation`: ``row[i] col[j]^T``
        within each body), added to each block as its rank-one image ``(U_c^T row) (U_c^T col)^T``
        body by body.
    Returns ``(basis, blocks, assembly_seconds)``: ``blocks[c].T`` (Fortran order, as LAPACK takes
    it) is ``C_c = D B_c`` with ``D = diag(basis.norms)``, so ``B_c x = b_c`` is solved as
    ``C_c x = D b_c``; a row and column not allowed (:attr:`MirrorBasis.allowed`) are the
    identity's.  The commutation rests on the mesh being symmetric to :data:`MIRROR_TOLERANCE`, on
    rules the relabelling does not change (:func:`rule_invariant`) and on the kernels' regime
    tests deciding ties alike on both sides (:data:`bem.kernels.TIE`); the check rows sample it,
    they do not prove it.
    """
    begin = time.perf_counter()
    images, signs, m = group.images, group.signs, group.order
    n = images.shape[1]
    row, col = deflation
    for g in range(1, m):  # the deflation's vectors turn with the elements
        for v in (row, col):
            if np.abs(v[images[g]] - v * signs[g]).max() > 1e-12 * np.abs(v).max():
                return None
    basis = MirrorBasis.of(group)
    representatives = basis.representatives
    checks = []  # (reflection g, representative k): the row of g k is assembled too
    for b in range(len(group.axes)):
        g = 1 << b
        moved = representatives[images[g, representatives] != representatives]
        for k in moved[np.linspace(0, moved.size - 1, min(REFLECTION_CHECK_ROWS, moved.size)).round().astype(int)]:
            checks.append((g, int(k)))
    extra = np.array([images[g, k] for g, k in checks], dtype=np.int64)
    rows = assemble_rows(disc, np.concatenate([representatives, extra]))
    assembled = time.perf_counter() - begin
    count = representatives.size
    position = np.full(n, -1, dtype=np.int64)
    position[representatives] = np.arange(count)
    if not all(_commutes(rows, count + i, position[k], images[g], signs[g]) for i, (g, k) in enumerate(checks)):
        return None
    # the blocks of every character at once: V_g = A[reps, g reps] diag(u_g), then
    # C_c = sum_g chi_c(g) V_g by a Walsh-Hadamard transform over g (m log2 m additions).  Held
    # transposed: the kernel's C-ordered output gives each C_c in Fortran order, as LAPACK takes it.
    columns, u = basis.columns, basis.weights
    transposed = rows.T  # (3N, 3R + checks), C order
    blocks = np.empty((m, 3 * count, 3 * count))  # blocks[c] = C_c^T
    for g in range(m):
        np.multiply(transposed[columns[g], :3 * count], u[g][:, None], out=blocks[g])
    del rows, transposed  # the assembled rows freed: only the blocks are kept
    for b in range(len(group.axes)):
        bit = 1 << b
        for g in range(m):
            if not g & bit:
                blocks[g] += blocks[g | bit]
                blocks[g | bit] *= -2.0
                blocks[g | bit] += blocks[g]
    body = disc.surface.body
    bodies = [body[columns[0] // 3] == k for k in np.unique(body)]  # a column's elements share a body
    turned_row = basis.split(row.reshape(-1, 1))[:, :, 0] * basis.norms  # D U_c^T row
    turned_col = basis.split(col.reshape(-1, 1))[:, :, 0]  # U_c^T col
    for c in range(m):
        block = blocks[c].T  # Fortran-ordered float64: BLAS updates it in place
        for mine in bodies:  # the deflation, D U_c^T row_k col_k^T U_c
            updated = blas.dger(1.0, turned_row[c] * mine, turned_col[c] * mine, a=block, overwrite_a=True)
            if not np.shares_memory(updated, block):  # a copy: a layout BLAS could not update
                block[...] = updated
        out = np.flatnonzero(~basis.allowed[c])
        block[out, :] = 0.0
        block[:, out] = 0.0
        block[out, out] = 1.0
    return basis, blocks, assembled


def mirrored_solve(disc: Discretisation, group: MirrorGroup, deflation: tuple[np.ndarray, np.ndarray],
                   rhs: np.ndarray, tol: float = linalg.TOLERANCE
                   ) -> tuple[np.ndarray, linalg.SolveInfo, float] | None:
    """``A^-1 rhs`` by the block diagonalisation of the module doc (:func:`mirrored_blocks`), or
    None where ``A`` does not commute with ``group``.

    rhs : (3N, c).
    Returns ``(x, info, assembly_seconds)``.  Each block is solved as the direct path solves the
    whole matrix (:func:`bem.linalg.solve` "lu": a single-precision LU, refined in double);
    ``info.residual`` is ``max_k ||rhs_k - A x_k|| / ||rhs_k||``, exact from the blocks' residuals
    because the ``U_c`` are orthonormal and complete, for the matrix the blocks are built from:
    ``A`` itself as far as it commutes with the group (:func:`mirrored_blocks`);
    ``info.condition`` is nan (the blocks' estimates do not give the whole matrix's);
    ``info.iterations`` is the most refinement steps a block took.  A residual above ``tol`` warns
    (:class:`bem.failures.NotConvergedWarning`) and returns ``info.success`` False.  The blocks are
    solved side by side on numba's threads (one in a worker process, one per core in the main one).
    """
    rhs = np.asarray(rhs, dtype=np.float64)
    built = mirrored_blocks(disc, group, deflation)
    if built is None:
        return None
    basis, blocks, assembled = built
    m = group.order
    norms = basis.norms[:, None]
    sides = basis.split(rhs)  # (m, 3R, c): b_c = U_c^T rhs
    # C_c x = D b_c to tol relative to |D b_c| leaves |b_c - B_c x| within tol |b_c| once the
    # tolerance is scaled by D's smallest over its largest entry
    inner = tol * float(basis.norms.min() / basis.norms.max())

    def solved(c: int) -> tuple[np.ndarray, np.ndarray, linalg.SolveInfo]:
        """Character c's block solved: ``(x_c, |b_c - B_c x_c|^2 per column, the block's solve)``."""
        block = blocks[c].T
        x_c, info = linalg.solve(block, sides[c] * norms, method="lu", tol=inner, estimate_condition=False)
        r2 = np.linalg.norm(sides[c] - linalg.product(block, x_c) / norms, axis=0) ** 2
        return x_c, r2, info

    solutions = np.empty_like(sides)
    squared = np.zeros(rhs.shape[1])
    steps, methods = 0, set()
    # side by side on one BLAS thread each: LAPACK and numpy's array loops leave the interpreter
    # lock, and small LUs gain little from BLAS's own threads (which contend with the kernels' idle
    # ones); on an interruption the blocks not yet started are dropped
    threads = ThreadPoolExecutor(min(m, numba.get_num_threads()))
    try:
        with linalg.one_blas_thread():
            for c, (x_c, r2, info) in enumerate(threads.map(solved, range(m))):
                solutions[c] = x_c
                squared += r2
                steps = max(steps, info.iterations)
                methods.add(info.method)
    finally:
        threads.shutdown(wait=True, cancel_futures=True)
    x = basis.join(solutions)
    residual = float((np.sqrt(squared) / np.maximum(np.linalg.norm(rhs, axis=0), np.finfo(float).tiny)).max())
    success = residual <= tol
    how = ("single-precision LU with refinement" if methods == {"lu"} else
           "single- or double-precision LU (a block's refinement stalled)")
    message = (f"{how} of {m} mirror-symmetry blocks: relative residual {residual:.1e} after at most {steps} "
               "refinement step(s)" + ("" if success else f", above the tolerance {tol:.0e}"))
    if not success:
        warnings.warn(message, NotConvergedWarning, stacklevel=2)
    return x, linalg.SolveInfo("mirror-lu", steps, residual, float("nan"), success, message), assembled
