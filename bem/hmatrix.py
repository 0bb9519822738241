"""Hierarchical matrix of the single layer: a cluster tree, dense near blocks, low-rank far blocks.

The dense path (:func:`bem.operator.assemble`) stores all ``(3N)^2`` entries; here the matrix
is stored as a block partition of a cluster tree over the elements (W. Hackbusch,
*Hierarchical matrices*, Springer 2015, ch. 5; M. Bebendorf, *Hierarchical matrices*,
Springer 2008):

* **Cluster tree** (:func:`cluster_tree`): the elements' collocation points are bisected at the
  middle of their bounding box's longest side until a cluster holds at most
  :attr:`HMatrixOptions.leaf_size` elements.  Each cluster is a contiguous range of the tree's
  element order.
* **Admissibility** (:func:`block_partition`): a pair of clusters ``(t, s)`` is stored in low rank
  when ``min(diam t, diam s) <= eta dist(t, s)`` on bounding boxes grown by the elements' bounding
  radii (:attr:`HMatrixOptions.admissibility` ``= eta``, default 2), and, so that every entry of
  the block is the dense matrix's fixed 7-point rule entry, the point boxes are farther apart than
  the quadrature's far threshold, ``QuadratureOptions.eta`` times the largest element radius of
  either cluster.  Pairs that are not admissible are split (both clusters, or the one that is not
  a leaf); pairs of leaves that are not admissible are near blocks.
* **Near blocks**: dense, from the same quadrature as the dense matrix (singular, near-singular
  adaptive and far rules, :func:`bem.kernels._source_column`): equal to the dense matrix's entries.
  Each leaf's own block (its elements' singular entries) is stored in float64, the blocks between
  two leaves in float32 (:attr:`HMatrixOptions.near_dtype`; float64 on request), read in float64
  arithmetic: tests/test_hmatrix.py shows R and the tractions unchanged by it to the tolerance.
* **Far blocks**: adaptive cross approximation with partial pivoting
  (:func:`bem.kernels.aca_block`, the one ACA of the code base, also behind
  :func:`bem.low_rank.cross_block`) to the relative tolerance
  :attr:`HMatrixOptions.tolerance`, checked against exact sampled rows and columns it never
  pivoted on; a block whose check fails, or whose rank would not save memory, is stored dense.
  The factors are stored in float32 (:attr:`HMatrixOptions.factor_dtype`; float64 on request):
  their rounding, 6e-8, is below the tolerance, and tests/test_hmatrix.py shows R and the
  tractions unchanged to it.  Products read them in float64 arithmetic.

The null-space deflation (:func:`bem.single_layer.deflation`, rank one per body) is added in the
product, not stored.  The solves reach it through :class:`bem.single_layer.HMatrixOperator`, which
:func:`bem.single_layer.single_layer_operator` picks above :data:`CROSSOVER_ELEMENTS`.  :func:`solve`
runs :func:`bem.linalg.gmres` on all right-hand sides at once, preconditioned by the inverses of the
diagonal blocks of the clusters of at most :attr:`HMatrixOptions.preconditioner_size` elements (block
Jacobi) plus a coarse correction on the densities constant on each leaf (:func:`coarse_correction`).
:func:`required_memory` is
the memory model, from the number of elements and the options before any work, fitted to measured
partitions and peaks; bem/DESIGN.md gives the measured ranks, iterations and errors behind the
defaults.

Assembly and product are numba loops, parallel over blocks: the ACAs and the near blocks in
``prange`` over blocks (each writes its own storage), the product in two passes, ``V x`` per far
block, then the rows of each leaf cluster (``prange`` over leaves: no two threads write a row),
both on the transposed right-hand sides (C, 3N) so that every inner loop runs over contiguous
memory in both operands: the product is bound by reading the stored entries once.

Written by hand: there is no maintained hierarchical-matrix library on PyPI (H2Lib, HLIBpro and
htool are C/C++ and need source builds; htool's Python bindings are not published), and none
would take this project's quadrature as its entry oracle.
"""
from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numba import njit, prange

from bem import kernels, linalg
from bem.failures import NotConvergedWarning
from bem.low_rank import CHECK_ROWS
from bem.operator import Discretisation


@dataclass(frozen=True)
class HMatrixOptions:
    """Knobs of the hierarchical matrix (bem/DESIGN.md gives the measurements behind each default).

    tolerance : relative Frobenius tolerance of each far block's ACA.
    leaf_size : most elements in a leaf cluster.
    admissibility : ``eta`` of ``min(diam) <= eta dist`` (larger: more, larger far blocks of higher rank).
    factor_dtype : "float64" or "float32", the storage of the far blocks' factors.
    near_dtype : "float64" or "float32", the storage of the dense blocks between two different leaves
        (and of far blocks stored dense); each leaf's own block is always float64.
    preconditioner_size : most elements in a diagonal block of the block-Jacobi preconditioner.
    coarse : add the coarse correction (:func:`coarse_correction`) to the block Jacobi.
    check_factor : the sampled rows and columns may differ from a far block by this times ``tolerance``.
    max_rank : largest rank (columns of U) an ACA may reach before its block is stored dense.
    """

    tolerance: float = 1e-7
    leaf_size: int = 64
    admissibility: float = 2.0
    factor_dtype: str = "float32"
    near_dtype: str = "float32"
    preconditioner_size: int = 512
    coarse: bool = True
    check_factor: float = 10.0
    max_rank: int = 300

    def __post_init__(self) -> None:
        if not 0 < self.tolerance < 1:
            raise ValueError(f"the ACA tolerance must lie in (0, 1), got {self.tolerance}")
        if self.leaf_size < 1 or self.preconditioner_size < self.leaf_size:
            raise ValueError(f"need 1 <= leaf_size <= preconditioner_size, got {self.leaf_size} and "
                             f"{self.preconditioner_size}")
        for name in ("factor_dtype", "near_dtype"):
            if getattr(self, name) not in ("float64", "float32"):
                raise ValueError(f"{name} must be 'float64' or 'float32', not {getattr(self, name)!r}")
        if not MODEL_ADMISSIBILITY[0] <= self.admissibility <= MODEL_ADMISSIBILITY[-1]:
            raise ValueError(f"admissibility must lie in [{MODEL_ADMISSIBILITY[0]:g}, {MODEL_ADMISSIBILITY[-1]:g}] "
                             f"(the range the memory model is measured on), got {self.admissibility}")
        if self.check_factor < 1 or self.max_rank < 3:
            raise ValueError("check_factor must be >= 1 and max_rank >= 3")


@dataclass(frozen=True)
class ClusterTree:
    """Binary cluster tree over N elements; node 0 is the root.

    order : (N,) element indices in tree order: node k holds ``order[start[k]:stop[k]]``.
    start, stop : (K,) element ranges of the nodes in tree order.
    left, right : (K,) children, -1 at leaves.
    lower, upper : (K, 3) bounding box of the collocation points of the node's elements.
    radius : (K,) largest bounding radius of its elements.
    """

    order: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    left: np.ndarray
    right: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    radius: np.ndarray

    def is_leaf(self, k: int) -> bool:
        """Whether node ``k`` has no children."""
        return self.left[k] < 0

    @property
    def leaves(self) -> np.ndarray:
        """Leaf nodes in element order."""
        leaves = np.flatnonzero(self.left < 0)
        return leaves[np.argsort(self.start[leaves])]


def cluster_tree(points: np.ndarray, radii: np.ndarray, leaf_size: int) -> ClusterTree:
    """Bisect ``points`` (N, 3) at the middle of the bounding box's longest side until a cluster
    holds at most ``leaf_size`` of them (at the median where all points fall on one side: repeated
    points).  ``radii`` (N,) are the elements' bounding radii."""
    order = np.arange(points.shape[0])
    nodes: list[list] = []  # start, stop, left, right

    def build(lo: int, hi: int) -> int:
        k = len(nodes)
        nodes.append([lo, hi, -1, -1])
        if hi - lo <= leaf_size:
            return k
        idx = order[lo:hi]
        p = points[idx]
        low, high = p.min(axis=0), p.max(axis=0)
        axis = int(np.argmax(high - low))
        below = p[:, axis] <= 0.5 * (low[axis] + high[axis])
        if below.all() or not below.any():
            below = np.zeros(idx.size, dtype=bool)
            below[np.argsort(p[:, axis], kind="stable")[: idx.size // 2]] = True
        order[lo:hi] = np.concatenate([idx[below], idx[~below]])
        mid = lo + int(below.sum())
        nodes[k][2] = build(lo, mid)
        nodes[k][3] = build(mid, hi)
        return k

    build(0, points.shape[0])
    table = np.array(nodes, dtype=np.int64).reshape(-1, 4)
    sorted_points, sorted_radii = points[order], radii[order]
    lower = np.array([sorted_points[a:b].min(axis=0) for a, b in table[:, :2]])
    upper = np.array([sorted_points[a:b].max(axis=0) for a, b in table[:, :2]])
    radius = np.array([sorted_radii[a:b].max() for a, b in table[:, :2]])
    return ClusterTree(order, table[:, 0].copy(), table[:, 1].copy(), table[:, 2].copy(), table[:, 3].copy(),
                       lower, upper, radius)


def joined_tree(points: np.ndarray, radii: np.ndarray, leaf_size: int,
                parts: Sequence[slice]) -> tuple[ClusterTree, list[int]]:
    """A cluster tree whose top levels split the elements into ``parts`` (contiguous slices covering
    them in order), each part's subtree its own :func:`cluster_tree`; node 0 is the root.  Returns the
    tree and each part's root node (for :func:`block_partition` ``roots``: the blocks between parts).

    points (N, 3), radii (N,) : as :func:`cluster_tree`.
    """
    start: list[int] = []
    stop: list[int] = []
    left: list[int] = []
    right: list[int] = []
    lower: list[np.ndarray] = []
    upper: list[np.ndarray] = []
    radius: list[float] = []
    order: list[np.ndarray] = []
    roots = [0] * len(parts)

    def node(a: int, b: int) -> int:
        start.append(a), stop.append(b), left.append(-1), right.append(-1)
        lower.append(np.zeros(3)), upper.append(np.zeros(3)), radius.append(0.0)
        return len(start) - 1

    def join(first: int, last: int) -> int:
        """Node over parts first..last - 1."""
        k = node(parts[first].start, parts[last - 1].stop)
        if last - first > 1:
            mid = (first + last) // 2
            a, b = join(first, mid), join(mid, last)
            left[k], right[k] = a, b
            lower[k], upper[k] = np.minimum(lower[a], lower[b]), np.maximum(upper[a], upper[b])
            radius[k] = max(radius[a], radius[b])
            return k
        part = parts[first]
        sub = cluster_tree(points[part], radii[part], leaf_size)
        order.append(sub.order + part.start)
        start[k], stop[k] = int(sub.start[0]) + part.start, int(sub.stop[0]) + part.start
        lower[k], upper[k], radius[k] = sub.lower[0], sub.upper[0], float(sub.radius[0])
        base = len(start) - 1  # the part's root is node k; node i > 0 of its subtree becomes base + i
        for i in range(1, sub.start.size):
            node(int(sub.start[i]) + part.start, int(sub.stop[i]) + part.start)
            lower[-1], upper[-1], radius[-1] = sub.lower[i], sub.upper[i], float(sub.radius[i])
        for i in range(sub.start.size):
            j = k if i == 0 else base + i
            if sub.left[i] >= 0:  # a child is never the subtree's root
                left[j], right[j] = base + int(sub.left[i]), base + int(sub.right[i])
        roots[first] = k
        return k

    join(0, len(parts))
    tree = ClusterTree(np.concatenate(order), np.array(start, dtype=np.int64), np.array(stop, dtype=np.int64),
                       np.array(left, dtype=np.int64), np.array(right, dtype=np.int64), np.array(lower),
                       np.array(upper), np.array(radius))
    return tree, roots


def _box_distance(lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray, hi2: np.ndarray) -> float:
    gap = np.maximum(0.0, np.maximum(lo1 - hi2, lo2 - hi1))
    return float(np.sqrt(gap @ gap))


def admissible(tree: ClusterTree, t: int, s: int, eta: float, quadrature_eta: float) -> bool:
    """Whether the block of clusters ``t`` and ``s`` is stored in low rank (module doc): the standard
    ``min(diam) <= eta dist`` on the boxes grown by the element radii, and every element pair in the
    quadrature's far regime (point boxes farther apart than ``quadrature_eta`` largest radii)."""
    far = _box_distance(tree.lower[t], tree.upper[t], tree.lower[s], tree.upper[s])
    if not far > (1.0 + 1e-6) * quadrature_eta * max(tree.radius[t], tree.radius[s]):
        return False
    rt, rs = tree.radius[t], tree.radius[s]
    dist = _box_distance(tree.lower[t] - rt, tree.upper[t] + rt, tree.lower[s] - rs, tree.upper[s] + rs)
    diam = min(np.linalg.norm(tree.upper[t] - tree.lower[t]) + 2 * rt,
               np.linalg.norm(tree.upper[s] - tree.lower[s]) + 2 * rs)
    return bool(diam <= eta * dist)


def block_partition(tree: ClusterTree, eta: float, quadrature_eta: float,
                    roots: Sequence[tuple[int, int]] = ((0, 0),)) -> tuple[np.ndarray, np.ndarray]:
    """The blocks of the matrix: ``(near, far)``, each (B, 2) of (target node, source node); the
    near blocks are pairs of leaves, the far blocks :func:`admissible`.  Together they cover every
    (target element, source element) pair of the node pairs ``roots`` once (default the root with
    itself: the whole matrix; the pairs of distinct parts of a :func:`joined_tree`: the blocks
    between parts)."""
    near: list[tuple[int, int]] = []
    far: list[tuple[int, int]] = []
    stack = [(int(t), int(s)) for t, s in roots]
    while stack:
        t, s = stack.pop()
        if admissible(tree, t, s, eta, quadrature_eta):
            far.append((t, s))
            continue
        leaf_t, leaf_s = tree.is_leaf(t), tree.is_leaf(s)
        if leaf_t and leaf_s:
            near.append((t, s))
        elif leaf_t:
            stack += [(t, int(tree.left[s])), (t, int(tree.right[s]))]
        elif leaf_s:
            stack += [(int(tree.left[t]), s), (int(tree.right[t]), s)]
        else:
            stack += [(int(a), int(b)) for a in (tree.left[t], tree.right[t]) for b in (tree.left[s], tree.right[s])]
    return np.array(near, dtype=np.int64).reshape(-1, 2), np.array(far, dtype=np.int64).reshape(-1, 2)


def _max_rank(m: np.ndarray, n: np.ndarray, cap: int) -> np.ndarray:
    """Largest rank an ACA of an (m x n element) block may reach: the break-even rank (U and V as
    large as the block), and at most ``cap``."""
    return np.minimum((9 * m * n / (3 * m + 3 * n)).astype(np.int64), cap)


NEAR_BATCH = 256
"""Near blocks per parallel call (a fraction of a second each)."""

ACA_WORKSPACE = 16_000_000
"""Float64 entries of ACA work space per parallel batch of far blocks (128 MB)."""


@dataclass
class HMatrix:
    """The single-layer matrix (plus the deflation, where given) as a hierarchical matrix.

    ``hmatrix @ x`` for x (3N,) or (3N, C) in the element order of the discretisation.
    Attributes are in the tree's order; ``far_rank`` (F,) the far blocks' ranks.  The dense blocks
    are each leaf's own block (``diagonal_data``, float64: the singular entries) and the near blocks
    between two leaves (``near_data``, :attr:`HMatrixOptions.near_dtype`).
    """

    tree: ClusterTree
    near: np.ndarray          # (D, 4) element ranges t0, t1, s0, s1 of the dense blocks between two leaves
    near_offset: np.ndarray   # (D,) start of each in near_data (Fortran order, 3m x 3n)
    near_data: np.ndarray     # HMatrixOptions.near_dtype
    diagonal_offset: np.ndarray  # (L,) start of each leaf's own block (3m x 3m, Fortran order) in diagonal_data; (0,) between parts
    diagonal_data: np.ndarray    # float64
    far: np.ndarray           # (F, 4) element ranges of the low-rank blocks
    far_rank: np.ndarray      # (F,)
    u_offset: np.ndarray      # (F,) start of U (3m x r, Fortran order) in u_data
    v_offset: np.ndarray      # (F,) start of V (r x 3n, C order) in v_data
    u_data: np.ndarray
    v_data: np.ndarray
    leaf_ranges: np.ndarray   # (L, 2) element ranges of the leaves
    pair_start: np.ndarray    # (L + 1,) CSR over leaves of the blocks whose targets hold the leaf
    pair_block: np.ndarray    # block index: < D dense, else D + far index
    deflation: tuple[np.ndarray, np.ndarray, np.ndarray] | None  # row, col (N, 3) and body (N,), tree order
    area: np.ndarray          # (N,) element areas, tree order (the coarse correction's weights)
    rejected: int             # admissible blocks stored dense (ACA did not converge, pay or hold)
    assembly_seconds: float

    @property
    def size(self) -> int:
        """Number of unknowns, 3 N."""
        return 3 * self.tree.order.size

    @property
    def stored_entries(self) -> int:
        """Numbers stored: the dense blocks' entries and the far factors' (the deflation's 6N not counted)."""
        return int(self.diagonal_data.size + self.near_data.size + self.u_data.size + self.v_data.size)

    @property
    def compression(self) -> float:
        """Stored entries / (3N)^2."""
        return self.stored_entries / self.size ** 2

    @property
    def nbytes(self) -> int:
        """Bytes of the stored blocks: the dense blocks and the far blocks' factors."""
        return int(self.diagonal_data.nbytes + self.near_data.nbytes + self.u_data.nbytes + self.v_data.nbytes)

    @property
    def dense_ranges(self) -> np.ndarray:
        """(L + D, 4) element ranges t0, t1, s0, s1 of every dense block: the leaves' own blocks, then
        the near blocks (the index of :meth:`dense_block`)."""
        own = self.leaf_ranges[:self.diagonal_offset.shape[0]]  # none in the blocks between parts
        return np.concatenate([np.column_stack([own, own]), self.near])

    def dense_block(self, k: int) -> np.ndarray:
        """Dense block ``k`` of :attr:`dense_ranges` as a float64 (3m, 3n) array (a view where stored
        in float64)."""
        leaves = self.diagonal_offset.shape[0]
        if k < leaves:
            (t0, t1), (s0, s1) = self.leaf_ranges[k], self.leaf_ranges[k]
            data, at = self.diagonal_data, self.diagonal_offset[k]
        else:
            t0, t1, s0, s1 = self.near[k - leaves]
            data, at = self.near_data, self.near_offset[k - leaves]
        block = data[at:at + 9 * (t1 - t0) * (s1 - s0)].reshape(3 * (s1 - s0), 3 * (t1 - t0)).T
        return block.astype(np.float64, copy=False)

    def factors(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Far block ``k``'s factors ``U`` (3m, r) and ``V`` (r, 3n), views of the storage (its dtype)."""
        t0, t1, s0, s1 = self.far[k]
        r = self.far_rank[k]
        u = self.u_data[self.u_offset[k]:self.u_offset[k] + 3 * (t1 - t0) * r].reshape(r, -1).T
        return u, self.v_data[self.v_offset[k]:self.v_offset[k] + 3 * (s1 - s0) * r].reshape(r, -1)

    def product_in_tree_order(self, x: np.ndarray) -> np.ndarray:
        """``A x`` for x (3N, C) in the tree's order (the GMRES of :func:`solve` works there)."""
        x_t = np.ascontiguousarray(np.asarray(x, dtype=np.float64).T)
        y_t = np.zeros_like(x_t)
        t_offset = np.concatenate([[0], np.cumsum(self.far_rank * x_t.shape[0])]).astype(np.int64)
        t = np.empty(int(t_offset[-1]))
        _far_right(self.far, self.far_rank, t_offset, self.v_offset, self.v_data, x_t, t)
        _leaf_rows(self.leaf_ranges, self.diagonal_offset, self.diagonal_data, self.pair_start, self.pair_block,
                   self.near, self.near_offset, self.near_data,
                   self.far, self.far_rank, t_offset, self.u_offset, self.u_data, x_t, t, y_t)
        y = np.ascontiguousarray(y_t.T)
        if self.deflation is not None:
            row, col, body = self.deflation
            c = x.shape[1]
            flux = np.zeros((int(body.max()) + 1, c))  # per body sum_j col_j . x_j
            np.add.at(flux, body, np.einsum("na,nac->nc", col, x.reshape(-1, 3, c)))
            y += (row[:, :, None] * flux[body][:, None, :]).reshape(-1, c)
        return y

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        vector = x.ndim == 1
        xs = x.reshape(self.size, -1)
        index = tree_unknowns(self.tree.order)
        y = np.empty_like(xs, dtype=np.float64)
        y[index] = self.product_in_tree_order(xs[index])
        return y[:, 0] if vector else y

    def dense(self) -> np.ndarray:
        """The whole (3N, 3N) matrix this represents, in the discretisation's order (for checks)."""
        return self @ np.eye(self.size)


def tree_unknowns(order: np.ndarray) -> np.ndarray:
    """(3N,) unknown indices of the elements ``order``."""
    return (3 * order[:, None] + np.arange(3)).ravel()


def assemble(disc: Discretisation, options: HMatrixOptions | None = None,
             deflation: tuple[np.ndarray, np.ndarray] | None = None,
             parts: Sequence[slice] | None = None) -> HMatrix:
    """The hierarchical matrix of :func:`bem.operator.assemble`'s matrix (module doc).

    deflation : optional ``(row, col)``, each (N, 3): the rank-one term per body of
        :func:`bem.operator.assemble`, added in the product.
    parts : optional contiguous element slices covering the surface in order: then only the blocks
        between different parts are stored (:func:`joined_tree`; the blocks within a part are zero
        in the product), which need no singular rule, and ``deflation`` (within a body, so within a
        part) must be None.  The cross blocks of the recycled stroke solver (:mod:`bem.stroke_solver`).
    """
    options = options or HMatrixOptions()
    if parts is None and disc.singular.weights.shape[1] == 0 and disc.surface.n_elements > 0:
        raise ValueError("this discretisation has no singular rule (discretise with singular=True)")
    if parts is not None and deflation is not None:
        raise ValueError("the blocks between parts carry no deflation (it acts within a body)")
    # the truncations' QR and SVD call LAPACK from numba's threads: a threaded BLAS under them made the
    # assembly of a 5120-element sphere more than eight times slower
    with linalg.one_blas_thread():
        return _assemble(disc, options, deflation, parts)


def _assemble(disc: Discretisation, options: HMatrixOptions,
              deflation: tuple[np.ndarray, np.ndarray] | None, parts: Sequence[slice] | None = None) -> HMatrix:
    begin = time.perf_counter()
    if parts is None:
        tree = cluster_tree(disc.collocation, disc.radii, options.leaf_size)
        near_nodes, far_nodes = block_partition(tree, options.admissibility, disc.options.eta)
    else:
        tree, roots = joined_tree(disc.collocation, disc.radii, options.leaf_size, parts)
        near_nodes, far_nodes = block_partition(tree, options.admissibility, disc.options.eta,
                                                [(t, s) for t in roots for s in roots if t != s])
    o = disc.options
    order = tree.order

    def perm(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[order])

    coll, nodes, centers, radii = perm(disc.collocation), perm(disc.nodes), perm(disc.centers), perm(disc.radii)
    far_pts, far_w = perm(disc.far.points), perm(disc.far.weights)
    rule = (o.leaf.s, o.leaf.t, o.leaf.w, o.eta, o.max_depth)

    ranges = np.column_stack([tree.start, tree.stop])
    far = np.column_stack([ranges[far_nodes[:, 0]], ranges[far_nodes[:, 1]]]).reshape(-1, 4)
    m, n = far[:, 1] - far[:, 0], far[:, 3] - far[:, 2]
    cap = _max_rank(m, n, options.max_rank) + 3
    rank = np.full(far.shape[0], -1, dtype=np.int64)
    factor = np.float32 if options.factor_dtype == "float32" else np.float64
    us: list[list] = []  # chunks [array, entries used] of the far factors
    vs: list[list] = []
    work = 3 * (m + n) * cap
    first = 0
    while first < far.shape[0]:  # batches of blocks whose work space fits ACA_WORKSPACE
        last = first + max(1, int(np.searchsorted(np.cumsum(work[first:]), ACA_WORKSPACE)))
        batch = np.arange(first, last)
        u_off = np.concatenate([[0], np.cumsum(3 * m[batch] * cap[batch])])
        v_off = np.concatenate([[0], np.cumsum(3 * n[batch] * cap[batch])])
        u_work, v_work = np.empty(u_off[-1]), np.empty(v_off[-1])
        _aca_batch(far[first:last], cap[first:last] - 3, u_off, v_off, coll, nodes, far_pts, far_w, centers, radii,
                   *rule, options.tolerance, CHECK_ROWS, options.check_factor, u_work, v_work, rank[first:last])
        for k, b in enumerate(batch):
            r = rank[b]
            if r >= 0:
                _append(us, u_work[u_off[k]:u_off[k + 1]].reshape(3 * m[b], cap[b])[:, :r].T, factor)
                _append(vs, v_work[v_off[k]:v_off[k + 1]][:3 * n[b] * r].reshape(r, 3 * n[b]), factor)
        del u_work, v_work
        first = last
    low = rank >= 0
    near_pairs = near_nodes[near_nodes[:, 0] != near_nodes[:, 1]]  # a leaf's own block: diagonal_data
    near = np.concatenate([np.column_stack([ranges[near_pairs[:, 0]], ranges[near_pairs[:, 1]]]).reshape(-1, 4),
                           far[~low]])
    leaf_ranges = ranges[tree.leaves]
    # a leaf's own block lies within one part: the blocks between parts have none (``diagonal_data`` empty)
    diagonal = np.column_stack([leaf_ranges, leaf_ranges])[:leaf_ranges.shape[0] if parts is None else 0]
    self_pts, self_w = perm(disc.singular.points), perm(disc.singular.weights)

    quadrature = (coll, nodes, far_pts, far_w, self_pts, self_w, centers, radii, *rule)
    diagonal_offset, diagonal_data = _dense_blocks(diagonal, np.float64, quadrature)
    near_offset, near_data = _dense_blocks(near, np.float32 if options.near_dtype == "float32" else np.float64,
                                           quadrature)
    del quadrature
    del self_pts, self_w, nodes, far_pts, far_w  # the tree-order copies of the discretisation, done with
    far, rank = far[low], rank[low]
    u_data, v_data = _packed(_filled(us), factor), _packed(_filled(vs), factor)
    u_offset = np.concatenate([[0], np.cumsum(3 * (far[:, 1] - far[:, 0]) * rank)[:-1]]).astype(np.int64)
    v_offset = np.concatenate([[0], np.cumsum(3 * (far[:, 3] - far[:, 2]) * rank)[:-1]]).astype(np.int64)
    pair_start, pair_block = _leaf_pairs(leaf_ranges, np.concatenate([near[:, :2], far[:, :2]]))
    defl = None
    if deflation is not None:
        defl = (perm(deflation[0]), perm(deflation[1]), perm(disc.surface.body))
    return HMatrix(tree, near, near_offset, near_data, diagonal_offset, diagonal_data, far, rank, u_offset, v_offset,
                   u_data, v_data, leaf_ranges, pair_start, pair_block, defl, perm(disc.moments.area),
                   int((~low).sum()), time.perf_counter() - begin)


def _dense_blocks(blocks: np.ndarray, dtype: type, quadrature: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The dense blocks (B, 4) by :func:`_near_blocks` with the tree-order ``quadrature`` arrays and
    rule, stored in ``dtype``: their offsets (B,) and the storage."""
    size = 9 * (blocks[:, 1] - blocks[:, 0]) * (blocks[:, 3] - blocks[:, 2])
    offset = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    data = np.empty(int(size.sum()), dtype=dtype)
    for a in range(0, blocks.shape[0], NEAR_BATCH):  # batches: Ctrl-C is seen between them
        _near_blocks(blocks[a:a + NEAR_BATCH], offset[a:a + NEAR_BATCH], *quadrature, data)
    return offset, data


FACTOR_CHUNK = 1 << 24
"""Entries of each chunk the far factors are gathered in (64 MB in float32): above glibc's largest
mmap threshold (32 MB), so the chunks are mapped memory that freeing them returns to the system
(factors gathered in smaller arrays stayed resident after packing: 1 GiB at 20480 elements)."""


def _append(chunks: list[list], values: np.ndarray, dtype: type) -> None:
    """Copy the 2-D ``values`` (C order) into the last chunk with room, or a new one."""
    size = values.size
    if not chunks or chunks[-1][1] + size > chunks[-1][0].size:
        chunks.append([np.empty(max(FACTOR_CHUNK, size), dtype=dtype), 0])
    array, used = chunks[-1]
    array[used:used + size].reshape(values.shape)[...] = values
    chunks[-1][1] = used + size


def _filled(chunks: list[list]) -> list[np.ndarray]:
    """The used parts of ``chunks`` (the list emptied: the parts hold the only references)."""
    parts = [array[:used] for array, used in chunks]
    chunks.clear()
    return parts


def _packed(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    """The arrays ``parts`` end to end in one array, each dropped from the list once copied (the
    memory holds the pieces and the whole once only at the piece being copied)."""
    out = np.empty(sum(p.size for p in parts), dtype=dtype)
    at = 0
    for k in range(len(parts)):
        out[at:at + parts[k].size] = parts[k]
        at += parts[k].size
        parts[k] = None
    return out


def _leaf_pairs(leaf_ranges: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR over the leaves of the blocks whose target range (B, 2) holds each leaf."""
    first = np.searchsorted(leaf_ranges[:, 0], targets[:, 0])
    last = np.searchsorted(leaf_ranges[:, 1], targets[:, 1], side="right")
    count = last - first
    blocks = np.repeat(np.arange(targets.shape[0]), count)
    leaves = np.repeat(first - np.concatenate([[0], np.cumsum(count)[:-1]]), count) + np.arange(count.sum())
    sort = np.argsort(leaves, kind="stable")
    start = np.concatenate([[0], np.cumsum(np.bincount(leaves, minlength=leaf_ranges.shape[0]))])
    return start.astype(np.int64), blocks[sort].astype(np.int64)


@njit(cache=True, parallel=True)
def _aca_batch(blocks, max_rank, u_off, v_off, coll, nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t, leaf_w,
               eta, max_depth, tol, checks, check_factor, u_work, v_work, rank):
    """:func:`bem.kernels.aca_block` of each block (t0, t1, s0, s1) into its own work space."""
    for b in prange(blocks.shape[0]):
        t0, t1, s0, s1 = blocks[b, 0], blocks[b, 1], blocks[b, 2], blocks[b, 3]
        cap = max_rank[b] + 3
        u = u_work[u_off[b]:u_off[b + 1]].reshape((3 * (t1 - t0), cap))
        v = v_work[v_off[b]:v_off[b + 1]].reshape((cap, 3 * (s1 - s0)))
        r = kernels.aca_block(coll[t0:t1], s0, s1, nodes, far_pts, far_w, centers, radii, leaf_s, leaf_t,
                              leaf_w, eta, max_depth, tol, max_rank[b], checks, check_factor, u, v)
        rank[b] = _recompressed(u, v, r, tol) if r > 0 else r


@njit(cache=True)
def _recompressed(u, v, rank, tol):
    """Truncate ``u[:, :rank] v[:rank]`` to its smallest rank within ``tol`` of it (relative,
    Frobenius; the SVD through QRs of both factors), in place; returns the new rank.  ACA's rank-3
    steps and partial pivoting overshoot the numerical rank; the truncation error is the exact
    tail of singular values, so the block's error grows by at most ``tol``."""
    qu, ru = np.linalg.qr(np.ascontiguousarray(u[:, :rank]))
    qv, rv = np.linalg.qr(np.ascontiguousarray(v[:rank].T))
    qu, qv = np.ascontiguousarray(qu), np.ascontiguousarray(qv)
    w, sigma, zt = np.linalg.svd(np.ascontiguousarray(ru) @ np.ascontiguousarray(rv.T))
    total = 0.0
    for k in range(rank):
        total += sigma[k] ** 2
    keep = rank
    tail = 0.0
    while keep > 1 and tail + sigma[keep - 1] ** 2 <= tol * tol * total:
        tail += sigma[keep - 1] ** 2
        keep -= 1
    left = qu @ np.ascontiguousarray(w[:, :keep] * sigma[:keep])
    right = qv @ np.ascontiguousarray(zt[:keep].T)
    u[:, :keep] = left
    v[:keep] = right.T
    return keep


@njit(cache=True, parallel=True, fastmath=True)
def _near_blocks(blocks, offset, coll, nodes, far_pts, far_w, self_pts, self_w, centers, radii, leaf_s, leaf_t,
                 leaf_w, eta, max_depth, out):
    """The dense blocks (t0, t1, s0, s1), each in Fortran order at ``out[offset[b]:]``, with the
    quadrature of :func:`bem.kernels.assemble_transpose` (a source's own collocation point by its
    singular rule)."""
    for b in prange(blocks.shape[0]):
        t0, t1, s0, s1 = blocks[b, 0], blocks[b, 1], blocks[b, 2], blocks[b, 3]
        m = t1 - t0
        targets = coll[t0:t1]
        cx = np.ascontiguousarray(targets[:, 0])
        cy = np.ascontiguousarray(targets[:, 1])
        cz = np.ascontiguousarray(targets[:, 2])
        out_t = out[offset[b]:offset[b] + 9 * m * (s1 - s0)].reshape((3 * (s1 - s0), 3 * m))
        acc = np.zeros((6, m))
        for j in range(s0, s1):
            acc[:] = 0.0
            own = j - t0 if t0 <= j < t1 else -1
            kernels._source_column(j, own, cx, cy, cz, targets, nodes, far_pts, far_w, self_pts, self_w, centers,
                                   radii, leaf_s, leaf_t, leaf_w, eta, max_depth, acc)
            kernels._store_column(acc, 3 * (j - s0), out_t)


@njit(cache=True, parallel=True, fastmath=True)
def _far_right(far, rank, t_offset, v_offset, v_data, x_t, t):
    """``t_b = V_b x[sources of b]`` for every far block, each (C, r_b) at ``t[t_offset[b]:]``;
    ``x_t`` (C, 3N) is ``x`` transposed, so that each entry is a contiguous dot product."""
    c = x_t.shape[0]
    for b in prange(far.shape[0]):
        n3 = 3 * (far[b, 3] - far[b, 2])
        x0 = 3 * far[b, 2]
        r = rank[b]
        for k in range(r):
            v = v_data[v_offset[b] + k * n3:v_offset[b] + (k + 1) * n3]
            for cc in range(c):
                x = x_t[cc, x0:x0 + n3]
                total = 0.0
                for j in range(n3):
                    total += np.float64(v[j]) * x[j]
                t[t_offset[b] + cc * r + k] = total


@njit(cache=True, inline="always")
def _dense_rows(data, base, m3, a0, rows, x0, n3, x_t, y_t, y0):
    """``y_t[:, y0:y0 + rows] +=`` rows ``a0..a0 + rows`` of the dense (m3 x n3, Fortran order) block
    at ``data[base:]`` times ``x_t[:, x0:x0 + n3]``: each column's part contiguous."""
    for j in range(n3):
        d = data[base + j * m3 + a0:base + j * m3 + a0 + rows]
        for cc in range(x_t.shape[0]):
            xv = x_t[cc, x0 + j]
            y = y_t[cc, y0:y0 + rows]
            for a in range(rows):
                y[a] += np.float64(d[a]) * xv


@njit(cache=True, parallel=True, fastmath=True)
def _leaf_rows(leaf_ranges, diagonal_offset, diagonal_data, pair_start, pair_block, near, near_offset, near_data,
               far, rank, t_offset, u_offset, u_data, x_t, t, y_t):
    """``y[rows of each leaf] += `` the leaf's own block and the leaf's rows of every block whose
    targets hold it, on the transposes ``x_t``, ``y_t`` (C, 3N): the innermost loops run along a
    dense block's column (Fortran order) and a far block's row of ``U^T`` (its storage), contiguous
    in both operands."""
    c = x_t.shape[0]
    n_near = near.shape[0]
    for leaf in prange(leaf_ranges.shape[0]):
        l0, l1 = leaf_ranges[leaf, 0], leaf_ranges[leaf, 1]
        rows = 3 * (l1 - l0)
        y0 = 3 * l0
        if diagonal_data.size > 0:  # none in the blocks between parts
            _dense_rows(diagonal_data, diagonal_offset[leaf], rows, 0, rows, y0, rows, x_t, y_t, y0)
        for p in range(pair_start[leaf], pair_start[leaf + 1]):
            b = pair_block[p]
            if b < n_near:
                t0, s0, s1 = near[b, 0], near[b, 2], near[b, 3]
                _dense_rows(near_data, near_offset[b], 3 * (near[b, 1] - t0), 3 * (l0 - t0), rows, 3 * s0,
                            3 * (s1 - s0), x_t, y_t, y0)
            else:
                f = b - n_near
                r = rank[f]
                m3 = 3 * (far[f, 1] - far[f, 0])
                a0 = 3 * (l0 - far[f, 0])
                for k in range(r):
                    base = u_offset[f] + k * m3 + a0
                    u = u_data[base:base + rows]
                    for cc in range(c):
                        tv = t[t_offset[f] + cc * r + k]
                        y = y_t[cc, y0:y0 + rows]
                        for a in range(rows):
                            y[a] += np.float64(u[a]) * tv


@dataclass(frozen=True)
class BlockJacobi:
    """The inverses of the diagonal blocks of a partition of the tree's element order into clusters.

    ranges : (P, 2) element ranges (tree order) of the clusters.
    offset : (P,) start of each cluster's inverse (3n x 3n, C order) in ``inverse``.
    inverse : the inverses of the clusters' diagonal blocks of the matrix (with the deflation),
        rounded to float32 and applied in float64: the rounding makes it the exact inverse of a
        slightly different matrix, a preconditioner as good, while the solution is held to the
        true residual (half the bytes a product reads, which bound its time).
    """

    ranges: np.ndarray
    offset: np.ndarray
    inverse: np.ndarray

    def __call__(self, r: np.ndarray) -> np.ndarray:
        r_t = np.ascontiguousarray(r.T)
        out = np.empty_like(r_t)
        _diagonal_products(self.ranges, self.offset, self.inverse, r_t, out)
        return np.ascontiguousarray(out.T)


@njit(cache=True, parallel=True, fastmath=True)
def _diagonal_products(ranges, offset, inverse, r_t, out):
    """``out[:, cluster] = inverse_cluster r[:, cluster]`` on the transposes (C, 3N), each row of an
    inverse a contiguous dot product."""
    for p in prange(ranges.shape[0]):
        a0, n3 = 3 * ranges[p, 0], 3 * (ranges[p, 1] - ranges[p, 0])
        for a in range(n3):
            row = inverse[offset[p] + a * n3:offset[p] + (a + 1) * n3]
            for cc in range(r_t.shape[0]):
                x = r_t[cc, a0:a0 + n3]
                total = 0.0
                for j in range(n3):
                    total += np.float64(row[j]) * x[j]
                out[cc, a0 + a] = total


def _preconditioner_clusters(tree: ClusterTree, size: int) -> np.ndarray:
    """The largest clusters of at most ``size`` elements: a partition of the elements (P, 2)."""
    out = []
    stack = [0]
    while stack:
        k = stack.pop()
        if tree.stop[k] - tree.start[k] <= size or tree.is_leaf(k):
            out.append((tree.start[k], tree.stop[k]))
        else:
            stack += [int(tree.right[k]), int(tree.left[k])]
    return np.array(sorted(out), dtype=np.int64).reshape(-1, 2)


def block_jacobi(hmatrix: HMatrix, size: int) -> BlockJacobi:
    """:class:`BlockJacobi` on the clusters of at most ``size`` elements: each diagonal block summed
    from the dense and low-rank blocks inside it (and the deflation within it), then inverted."""
    ranges = _preconditioner_clusters(hmatrix.tree, size)
    owner = np.repeat(np.arange(ranges.shape[0]), ranges[:, 1] - ranges[:, 0])  # element -> cluster

    def inside(blocks: np.ndarray) -> np.ndarray:
        c = owner[blocks[:, 0]]
        return (c == owner[blocks[:, 1] - 1]) & (c == owner[blocks[:, 2]]) & (c == owner[blocks[:, 3] - 1])

    dense = hmatrix.dense_ranges
    dense_in = np.flatnonzero(inside(dense))
    far_in = np.flatnonzero(inside(hmatrix.far)) if hmatrix.far.size else np.empty(0, dtype=np.int64)
    def by_cluster(found: np.ndarray, blocks: np.ndarray) -> list[np.ndarray]:
        c = owner[blocks[found, 0]]
        found = found[np.argsort(c, kind="stable")]
        return np.split(found, np.searchsorted(np.sort(c), np.arange(1, ranges.shape[0])))

    dense_of, far_of = by_cluster(dense_in, dense), by_cluster(far_in, hmatrix.far)
    size3 = 9 * (ranges[:, 1] - ranges[:, 0]) ** 2
    offset = np.concatenate([[0], np.cumsum(size3)[:-1]]).astype(np.int64)
    inverse = np.empty(int(size3.sum()), dtype=np.float32)
    for c, (p0, p1) in enumerate(ranges):  # one cluster's float64 block at a time
        diagonal = np.zeros((3 * (p1 - p0), 3 * (p1 - p0)))
        for k in dense_of[c]:
            t0, t1, s0, s1 = dense[k]
            diagonal[3 * (t0 - p0):3 * (t1 - p0), 3 * (s0 - p0):3 * (s1 - p0)] += hmatrix.dense_block(k)
        for k in far_of[c]:
            t0, t1, s0, s1 = hmatrix.far[k]
            u, v = hmatrix.factors(k)
            diagonal[3 * (t0 - p0):3 * (t1 - p0), 3 * (s0 - p0):3 * (s1 - p0)] += u.astype(float) @ v.astype(float)
        if hmatrix.deflation is not None:
            row, col, body = hmatrix.deflation
            same = body[p0:p1, None] == body[None, p0:p1]
            diagonal += (row[p0:p1, :, None, None] * col[None, None, p0:p1, :]
                         * same[:, None, :, None]).reshape(3 * (p1 - p0), 3 * (p1 - p0))
        # LU, then its solves of the identity: BLAS-3, 2.4x faster than LAPACK's getri (scipy's inv)
        lu = sla.lu_factor(diagonal, overwrite_a=True, check_finite=False)
        inverse[offset[c]:offset[c] + size3[c]] = sla.lu_solve(lu, np.eye(diagonal.shape[0]), check_finite=False).ravel()
    return BlockJacobi(ranges, offset, inverse)


@dataclass(frozen=True)
class CoarseCorrection:
    """``E A0^-1 W r``: the solve on the space of densities constant on each leaf cluster.

    ``E`` (3N, 3L) copies a leaf's three values to its elements, ``W = E^T diag(area)`` integrates
    over a leaf, and ``A0 = W A E`` (3L, 3L) is the Galerkin matrix of the leaf-constant densities
    (with the deflation).  Added to the block Jacobi it carries the smooth, long-range part of the
    density that the diagonal blocks do not see: the two-level additive Schwarz method for the
    single layer (T. Tran and E. P. Stephan, Appl. Anal. 60, 1996), its coarse space the
    piecewise constants on the leaves.

    starts : (L,) first element (tree order) of each leaf; sizes : (L,) their element counts.
    area : (N,) element areas, tree order.  factor : scipy LU of ``A0``.
    """

    starts: np.ndarray
    sizes: np.ndarray
    area: np.ndarray
    factor: tuple

    def __call__(self, r: np.ndarray) -> np.ndarray:
        c = r.shape[1]
        coarse = np.add.reduceat(r.reshape(-1, 3, c) * self.area[:, None, None], self.starts, axis=0)
        z = sla.lu_solve(self.factor, coarse.reshape(-1, c), check_finite=False)
        return np.repeat(z.reshape(-1, 3, c), self.sizes, axis=0).reshape(-1, c)


def coarse_correction(hmatrix: HMatrix) -> CoarseCorrection:
    """:class:`CoarseCorrection` of ``hmatrix``: ``A0 = W A E`` summed block by block from the stored
    blocks (a far block through its factors, ``(W U)(V E)``) and the deflation."""
    leaves = hmatrix.leaf_ranges
    starts, sizes = leaves[:, 0], leaves[:, 1] - leaves[:, 0]
    area = hmatrix.area
    n_leaves = starts.size
    coarse = np.zeros((n_leaves, 3, n_leaves, 3))

    def span(a: int, b: int) -> tuple[int, int, np.ndarray]:
        """The leaves of elements a..b (a union of leaves) and their starts relative to a."""
        first, last = np.searchsorted(starts, a), np.searchsorted(starts, b)
        return first, last, starts[first:last] - a

    for k, (t0, t1, s0, s1) in enumerate(hmatrix.dense_ranges):
        ta, tb, tr = span(t0, t1)
        sa, sb, sr = span(s0, s1)
        m, n = t1 - t0, s1 - s0
        block = hmatrix.dense_block(k)
        rows = np.add.reduceat(block.reshape(m, 3, 3 * n) * area[t0:t1, None, None], tr, axis=0)
        coarse[ta:tb, :, sa:sb, :] += np.add.reduceat(rows.reshape(tb - ta, 3, n, 3), sr, axis=2)
    for k, (t0, t1, s0, s1) in enumerate(hmatrix.far):
        ta, tb, tr = span(t0, t1)
        sa, sb, sr = span(s0, s1)
        u, v = hmatrix.factors(k)
        wu = np.add.reduceat(u.astype(float).reshape(t1 - t0, 3, -1) * area[t0:t1, None, None], tr, axis=0)
        ve = np.add.reduceat(v.astype(float).reshape(-1, s1 - s0, 3), sr, axis=1)
        coarse[ta:tb, :, sa:sb, :] += np.einsum("iak,kjb->iajb", wu, ve)
    if hmatrix.deflation is not None:
        row, col, body = hmatrix.deflation
        for k in np.unique(body):
            on = (body == k)[:, None]
            w_row = np.add.reduceat(np.where(on, row * area[:, None], 0.0), starts, axis=0)
            e_col = np.add.reduceat(np.where(on, col, 0.0), starts, axis=0)
            coarse += w_row[:, :, None, None] * e_col[None, None, :, :]
    factor = sla.lu_factor(coarse.reshape(3 * n_leaves, 3 * n_leaves), overwrite_a=True, check_finite=False)
    return CoarseCorrection(starts, sizes, area, factor)


@dataclass(frozen=True)
class Preconditioner:
    """The block Jacobi plus, where given, the coarse correction, on residuals (3N, C) in the
    tree's order (:func:`preconditioner`)."""

    jacobi: BlockJacobi
    coarse: CoarseCorrection | None

    def __call__(self, r: np.ndarray) -> np.ndarray:
        z = self.jacobi(r)
        return z if self.coarse is None else z + self.coarse(r)


def preconditioner(hmatrix: HMatrix, options: HMatrixOptions | None = None) -> Preconditioner:
    """:func:`block_jacobi` on clusters of ``options.preconditioner_size`` elements, plus the
    :func:`coarse_correction` where ``options.coarse``."""
    options = options or HMatrixOptions()
    return Preconditioner(block_jacobi(hmatrix, options.preconditioner_size),
                          coarse_correction(hmatrix) if options.coarse else None)


def solve(hmatrix: HMatrix, rhs: np.ndarray, options: HMatrixOptions | None = None, tol: float = linalg.TOLERANCE,
          max_iterations: int = 500) -> tuple[np.ndarray, linalg.SolveInfo]:
    """``hmatrix @ x = rhs`` for all columns of rhs (3N, C) by :func:`bem.linalg.gmres` with the
    :func:`block_jacobi` preconditioner on clusters of ``options.preconditioner_size`` elements,
    plus the :func:`coarse_correction` where ``options.coarse``."""
    index = tree_unknowns(hmatrix.tree.order)
    x_tree, info = linalg.gmres(hmatrix.product_in_tree_order, preconditioner(hmatrix, options),
                                np.ascontiguousarray(rhs[index]), tol, max_iterations)
    x = np.empty_like(x_tree)
    x[index] = x_tree
    info = linalg.SolveInfo("hmatrix", info.iterations, info.residual, float("nan"), info.success,
                            f"hierarchical matrix ({hmatrix.compression:.3g} of the dense entries, {hmatrix.rejected} far "
                            f"block(s) stored dense), {info.message}", hmatrix.compression, hmatrix.nbytes)
    if not info.success:
        warnings.warn(info.message, NotConvergedWarning, stacklevel=2)
    return x, info


CROSSOVER_ELEMENTS = 2900
"""``method="auto"`` solves with the dense matrix up to this many elements, the hierarchical matrix
above: where ``benchmarks/hmatrix.py`` times the two equal.  Measured on curved (1, 0.7, 0.4)
ellipsoids, six right-hand sides, both solves in one run: hierarchical / dense time 1.25 at 2560
elements and 0.42 at 5120 (dense LU), crossing at about 2960 (log-linear between them; timings
under load drift more than the difference from 2900)."""

MODEL_ADMISSIBILITY = (1.0, 2.0, 3.0)
"""The admissibilities ``eta`` the memory model is measured at (leaf size 64); between them it is
interpolated linearly, and :class:`HMatrixOptions` takes ``eta`` in this range only."""

DIAGONAL_ENTRIES_PER_ELEMENT = 7.0
"""Entries of the leaves' own blocks per element per element of leaf size (9 m^2 summed over the
leaves: 429 to 451 per element at leaf size 64, 215 to 222 at 32, on spheres of 5120 to 81920 elements)."""

NEAR_ENTRIES_PER_ELEMENT = (14_500.0, 8_600.0, 6_200.0)
"""Entries of the dense blocks between two leaves (and of far blocks stored dense) per element per
64 elements of leaf size, at each :data:`MODEL_ADMISSIBILITY`: the near field grows as N times the
leaf size (a leaf on a surface has a fixed number of near neighbours).  Counted from the block
partitions of spheres of 5120 to 81920 elements (eta 1, 2, 3: 13 900, 6 640 to 6 850, 5 650 to 5 980)
and the assembled (1, 0.7, 0.4) ellipsoid of 20480 elements, the largest (14 380, 8 480, 6 120:
more admissible blocks stored dense)."""

FAR_SPAN = ((160.0, -1690.0), (77.5, -717.0), (55.0, -488.0))
"""Sum over far blocks of 3 (m + n) (rows plus columns) per element, ``a log2 N + b`` at each
:data:`MODEL_ADMISSIBILITY`, from the same partitions (spheres of 5120, 20480, 81920 elements:
283, 599, 923 at eta 1; 238, 392, 548 at eta 2; 190, 322, 410 at eta 3), times :data:`FAR_MARGIN`."""

FAR_MARGIN = 1.15
"""The far span of the ellipsoid of 20480 elements against the sphere's: 1.12 at eta 1, 1.02 at 2."""

FAR_RANK_GROWTH = (1.0, 1.33, 1.62)
"""Mean rank after truncation at each :data:`MODEL_ADMISSIBILITY` over that at eta 1 (the ellipsoid
of 20480 elements: stored entries per unit of far span 28.4, 37.5, 45.9; the sphere of 5120: 28.1,
36.1, 41.4): larger eta admits blocks closer together, of higher rank."""


def far_rank(tolerance: float, admissibility: float = 1.0) -> float:
    """Stored far-factor entries per unit of far span (the mean rank after the truncation) at an ACA
    ``tolerance``: 22.0, 28.3 and 34.9 at 1e-6, 1e-7 and 1e-8 on a sphere of 5120 elements at eta 1,
    log-linear between and beyond (mean ranks 21.8, 27.8, 34.4; an ellipsoid of 20480: 27.2), times
    :data:`FAR_RANK_GROWTH` at ``admissibility``."""
    return (28.3 + 6.45 * np.log10(1e-7 / tolerance)) * float(np.interp(admissibility, MODEL_ADMISSIBILITY,
                                                                         FAR_RANK_GROWTH))


PROCESS_BYTES = 2**28
"""Resident bytes of the process before the matrix: the interpreter with numpy, scipy, numba and
the compiled kernels (0.25 GiB measured after a 320-element hierarchical solve)."""

DISCRETISATION_BYTES = 18_816
"""Bytes per element of the discretisation (the singular rule's points and weights 10.4 kB, the far
rule and the element data the rest; counted on a sphere of 5120 elements).  The assembly holds a
copy of it in the tree's order, freed before the blocks are packed."""


def required_memory(n_elements: int, options: HMatrixOptions | None = None, n_rhs: int = 6) -> int:
    """Bytes a hierarchical solve of ``n_elements`` needs (the memory model of bem/DESIGN.md),
    from N and the options alone, before any work: the process itself, the stored operator (the
    leaves' own blocks in float64, the near blocks between leaves and the far factors in their
    dtypes) and the larger of the two phases around it, the assembly (the discretisation, its copy
    in the tree's order and the ACA work space) and the solve (the discretisation, the
    preconditioner's inverse diagonal blocks and coarse matrix, and GMRES's Krylov basis for
    ``n_rhs`` right-hand sides)."""
    options = options or HMatrixOptions()
    n = float(n_elements)
    eta = options.admissibility
    near_per_element = float(np.interp(eta, MODEL_ADMISSIBILITY, NEAR_ENTRIES_PER_ELEMENT))
    diagonal = min(DIAGONAL_ENTRIES_PER_ELEMENT * options.leaf_size * n, 9 * n * n)
    near = min(near_per_element * options.leaf_size / 64 * n, 9 * n * n - diagonal)
    a = float(np.interp(eta, MODEL_ADMISSIBILITY, [c[0] for c in FAR_SPAN]))
    b = float(np.interp(eta, MODEL_ADMISSIBILITY, [c[1] for c in FAR_SPAN]))
    span = max(a * np.log2(max(n, 2.0)) + b, 0.0) * FAR_MARGIN * n
    far = min(far_rank(options.tolerance, eta) * span, 9 * n * n - near - diagonal)
    stored = (8 * diagonal + (4 if options.near_dtype == "float32" else 8) * near
              + (4 if options.factor_dtype == "float32" else 8) * far)
    size = min(options.preconditioner_size, n)
    # float32 inverses, one cluster's float64 block, identity and inverse at a time, and the coarse
    # matrix of 3 unknowns per leaf (leaves hold 44 to 49 elements of 64 on the meshes measured: half
    # the leaf size bounds it)
    preconditioner = 4 * 9 * size * n + 3 * 8 * 9 * size ** 2 + 8 * (3 * n / (0.5 * options.leaf_size)) ** 2
    krylov = 8 * 3 * n * n_rhs * (80 + 1 + 6)  # linalg.gmres's restart 80, plus its work vectors
    assembly = 2 * DISCRETISATION_BYTES * n + 8 * ACA_WORKSPACE
    solve = DISCRETISATION_BYTES * n + preconditioner + krylov
    return int(PROCESS_BYTES + stored + max(assembly, solve))
