"""Low-rank cross blocks between well-separated parts: adaptive cross approximation (ACA).

The block ``C = A[targets, sources]`` of the single-layer matrix between two
parts far apart (bounding spheres with a gap at least the larger radius,
:func:`well_separated`) is smooth in both indices, hence numerically of low
rank: the two spheres of the default swimmer (radii 1 and 2, centres 10
apart) need rank 195 of 3840 at 2 x 1280 elements and rank 192 of 960 at
2 x 320, at :data:`TOLERANCE`.
:func:`cross_block` builds ``C ~ U V`` from a few of its block rows (one
target element against every source) and block columns (every target against
one source element), each computed with the same quadrature as the whole
matrix, so the entries it does use are those of the dense block: ACA with
partial pivoting (M. Bebendorf, Numer. Math. 86 (2000) 565-589; S. Rjasanow
and O. Steinbach, *The fast solution of boundary integral equations*,
Springer 2007, algorithm 3.15), in its block form for the 3 x 3 Stokeslet:
each step takes the three rows of the target element whose residual column
is largest, the source element whose residual is largest in those rows, and
adds the rank-3 cross ``C[:, J] C[I, J]^+ C[I, :]``.  It stops when the
step's Frobenius norm falls below :data:`TOLERANCE` times the
approximation's (estimated as the root of the sum of the steps' squares: the
crosses' inner products would double the work of a step).  The loop is
:func:`bem.kernels.aca_block` (numba), the same ACA as the far blocks of the
hierarchical matrix (:mod:`bem.hmatrix`).

It pays only for large blocks (:data:`MIN_PAIRS`).  Below that, and between parts that are not well separated (the
scallop's arms meet at the hinge), the block is assembled dense.

Partial pivoting sees only the rows and columns it visits, so the result is
checked against :data:`CHECK_ROWS` exact block rows and as many block columns
it never pivoted on (spread over the block); if they differ by more than
:data:`CHECK_FACTOR` times :data:`TOLERANCE`, or the rank would not save
memory, the dense block is assembled instead: an approximation is only ever
used where it was seen to hold.  The towed solve's R and thrust with these
blocks agree with the dense path's to 1e-8 (tests/test_low_rank.py measures
the difference).

Written by hand: no maintained Python package offers ACA on a block oracle
of a vector kernel (the hierarchical-matrix libraries, H2Lib or HLIBpro, are
C and C++ and compress a whole matrix, not one block from our quadrature).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bem import kernels, linalg
from bem.operator import Discretisation, assemble_block

MIN_PAIRS = 1_000_000
"""Smallest block (target elements x source elements) compressed.  Measured on two spheres of
radii 1 and 2 ten apart, one recycled sample (two cross blocks, four GMRES iterations): at
1280 x 1280 elements 1.8-1.9 s with ACA against 2.1-2.5 s dense, in two single-threaded processes
at once (the worker pool) as in one process alone; at 5120 x 5120, 12.8-14.3 s against 26.4 s (one
process).  At 320 x 320 a block's ACA (13 ms on one thread, rank 186) costs over three times its
dense assembly (4 ms) and all its products: the dense block's far-field rule is cheap, and an ACA
step reads all of U and V."""

TOLERANCE = 1e-12
"""ACA stops when a step's Frobenius norm is below this times the approximation's."""

CHECK_ROWS = 4
"""Exact block rows (target elements the ACA never pivoted on), and as many block columns, compared
with the approximation."""

CHECK_FACTOR = 100.0
"""The checked rows may differ from the approximation by this times :data:`TOLERANCE` (relative, Frobenius)."""


@dataclass(frozen=True)
class LowRankBlock:
    """``C ~ U V``: u (3m, r), v (r, 3n); ``block @ x`` is ``u @ (v @ x)``."""

    u: np.ndarray
    v: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(3m, 3n)``, the shape of the block ``u @ v`` stands for."""
        return self.u.shape[0], self.v.shape[1]

    @property
    def rank(self) -> int:
        """The rank r (``u`` is 3m x r, ``v`` r x 3n)."""
        return self.v.shape[0]

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.u @ (self.v @ x)

    def dense(self) -> np.ndarray:
        """The approximation as a full (3m, 3n) array (for checks)."""
        return self.u @ self.v


def well_separated(disc: Discretisation, targets: slice, sources: slice) -> bool:
    """Whether the elements ``targets`` and ``sources`` lie in balls whose gap is at least the larger
    radius (balls about the mean collocation point, through every element's farthest node)."""
    def ball(rows: slice) -> tuple[np.ndarray, float]:
        c = disc.centers[rows].mean(axis=0)
        return c, float((np.linalg.norm(disc.centers[rows] - c, axis=1) + disc.radii[rows]).max())

    (ct, rt), (cs, rs) = ball(targets), ball(sources)
    return float(np.linalg.norm(ct - cs)) - rt - rs >= max(rt, rs)


def aca(disc: Discretisation, targets: slice, sources: slice, tol: float = TOLERANCE) -> LowRankBlock | None:
    """Block ACA of ``assemble_block(disc, targets, sources)`` (module doc), or None where it does
    not pay (the rank reaches half the one at which ``U`` and ``V`` would outweigh the dense block) or
    does not hold (the check rows and columns differ by more than ``CHECK_FACTOR * tol``)."""
    m = targets.stop - targets.start
    n = sources.stop - sources.start
    max_rank = int(0.5 * 9 * m * n / (3 * m + 3 * n))
    u = np.empty((3 * m, max_rank + 3))
    v = np.empty((max_rank + 3, 3 * n))
    o = disc.options
    rank = kernels.aca_block(np.ascontiguousarray(disc.collocation[targets]), sources.start, sources.stop,
                             disc.nodes, disc.far.points, disc.far.weights, disc.centers, disc.radii,
                             o.leaf.s, o.leaf.t, o.leaf.w, o.eta, o.max_depth, tol, max_rank, CHECK_ROWS,
                             CHECK_FACTOR, u, v)
    if rank < 0:
        return None
    return LowRankBlock(np.ascontiguousarray(u[:, :rank]), np.ascontiguousarray(v[:rank]))


def cross_block(disc: Discretisation, targets: slice, sources: slice) -> np.ndarray | LowRankBlock:
    """The block between two parts: its ACA (:func:`aca`, on one thread: its steps are small
    products and single block rows) where the block has at least :data:`MIN_PAIRS` element pairs,
    the parts are :func:`well_separated` and the approximation pays and holds, else the dense
    :func:`bem.operator.assemble_block`."""
    pairs = (targets.stop - targets.start) * (sources.stop - sources.start)
    if pairs >= MIN_PAIRS and well_separated(disc, targets, sources):
        with linalg.one_blas_thread():
            block = aca(disc, targets, sources)
        if block is not None:
            return block
    return assemble_block(disc, targets, sources)
