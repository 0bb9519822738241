"""Towed solves over a stroke: rigid parts' self blocks factored (or made hierarchical) once, GMRES per sample.

Block structure.  With the elements grouped by part, the deflated
single-layer matrix of a configuration (:mod:`bem.towed`) is

    A = [ A_11  C_12  ... ]        A_pp : part p on itself (with its bodies' deflation terms),
        [ C_21  A_22  ... ]        C_pq : targets of part p, sources of part q (no deflation:
        [  ...        ... ]               the deflation acts within a body only).

Rotation identity.  A rigid part is at ``x = Q X + d`` with ``X`` its
reference surface.  The Stokeslet obeys ``G(Q r) = Q G(r) Q^T`` for any
orthogonal Q (a rotation, or a mirror such as ``M = diag(-1, 1, 1)``, for
which ``G(M x - M y) = M G(x - y) M``), the normals and the element normal
integrals of the deflation turn with Q too, and translations change
nothing, so

    A_pp(t) = (I (x) Q) A_ref (I (x) Q)^T

with ``A_ref`` the matrix of the reference surface.

Similarity.  A part whose surface is the reference scaled by s > 0 (and
turned and moved) has ``A_pp = s (I (x) Q) A_ref (I (x) Q)^T``: the
Stokeslet falls as 1/r and an element's area grows as s^2, and the
deflation term ``n_i (N_j . q_j) / l_k`` of :func:`bem.single_layer.deflation`
scales alike (the normals n_i stay, the element normal integrals N_j grow
as s^2, the body's equal-area radius l_k as s).  The quadrature is the same
rule on the scaled elements and every regime test compares a distance with
``eta`` times an element's size, a ratio that scaling keeps, so the scaled
block is s times the reference's to rounding (a test compares them entry by
entry).  ``A_ref`` is assembled and LU-factored in double precision
(:func:`bem.linalg.factor_lu`) once per distinct reference surface, block by
block where coordinate-plane mirrors map it onto itself (:class:`PartFactor`,
:func:`bem.symmetry.mirrored_blocks`: an icosphere's eight blocks of about 3N/8
unknowns, a solve with them about 1/8 of the whole LU's): parts
whose surfaces differ only by a translation, an orthogonal map and a
uniform scale, element by element (both arms of the scallop, the two
spheres of any radii), share it (:func:`similarity_match`).  At each
sample only the cross blocks ``C_pq`` are assembled: between large parts
far apart (the default two spheres) as a low-rank product by adaptive cross
approximation, to 1e-12 of the block's norm and checked against exact rows
(:func:`bem.low_rank.cross_block`), else dense.

Split ``A = M + U`` with ``M`` the block lower triangle (self blocks and
``C_pq``, q < p) and ``U`` the strict block upper triangle.  ``A x = b`` is
solved as ``A M^-1 y = (I + U M^-1) y = b``, ``x = M^-1 y``, by GMRES
(:func:`bem.linalg.gmres`) to the same 1e-10 relative residual as the
direct solve; ``M^-1`` is forward block Gauss-Seidel with the self-block
inverses ``A_pp^-1 = (I (x) Q) A_ref^-1 (I (x) Q)^T / s`` (the right-hand side
turned into the reference frame, solved with the factors, turned back and
divided by the part's scale).
Because the factors are exact to double-precision rounding, ``M M^-1 y = y``
to rounding and the residual ``b - A x = b - y - U x`` needs neither the
self blocks nor their products: an iteration costs one solve with each
part's factors and one product with each cross block.  (With a low-rank
block the residual is that of its approximation, which differs from ``C_pq``
by about 1e-12 of its norm: R changed by 1e-15 at 2 x 5120 elements.)  (Before: a
single-precision factor as a left preconditioner, with the float64 self
blocks applied as products, 50 % more memory traffic an iteration for the
two spheres; a test checks the reported residual against the whole
assembled matrix.)  Block Jacobi was measured too and lost: 10 against 7
iterations for the two spheres (2 x 320 elements), 18 against 11 for the
scallop (2 x 300 elements, lambda 10), while a Gauss-Seidel step costs the
same products.

Hierarchical parts.  Above :data:`STROKE_CROSSOVER_ELEMENTS` elements in a reference
surface (or with ``method="hmatrix"``, :meth:`RigidStroke.of`) no LU is made: every part's self
block is its reference's hierarchical matrix ``H_ref`` (:class:`HierarchicalPart`,
:func:`bem.hmatrix.assemble` with the deflation), turned and scaled by the same identity,
``A_pp = s (I (x) Q) H_ref (I (x) Q)^T``, built once per reference in the process that solves and
kept for every sample (:func:`hierarchical_part`; not stored in a folder nor sent: each process
that solves builds its own, so a stroke with such parts is solved in one process and a sweep
refuses it, :meth:`RigidStroke.check_shared`).  With it is kept its preconditioner, block Jacobi
on clusters of :attr:`bem.hmatrix.HMatrixOptions.preconditioner_size` elements plus the coarse
correction on leaf-constant densities (:func:`bem.hmatrix.block_jacobi`,
:func:`bem.hmatrix.coarse_correction`), applied as ``(I (x) Q) P_ref^-1 (I (x) Q)^T / s``.  At each
sample only the blocks between parts are assembled, as one hierarchical matrix over a cluster tree
per part joined at the root whose partition skips the blocks within a part
(:func:`bem.hmatrix.assemble` ``parts``, :func:`bem.hmatrix.joined_tree`): near blocks dense,
far ones by the checked ACA at the hierarchical tolerance (two spheres far apart: one far block
each way).  One GMRES runs on the whole configuration, ``A = diag(A_pp) + C``, left-preconditioned
by the fixed block diagonal of the parts' preconditioners, so the residual it reports is that of
this operator (:class:`_HierarchicalSystem`; the parts of one reference are multiplied by its
matrix in one product, their columns side by side).  Its answers agree with the LU path's to
the hierarchical tolerance, 1e-7 of ``||R||`` (tests/test_stroke_hierarchical.py).

Mirror pairs.  Two parts, one body each, that are each other's image under
an orthogonal involution element by element (the scallop's arms at every
sample) decouple exactly into the pair's sum and difference
(:class:`_MirrorPair`): one cross block is assembled instead of two, only
body 0's six motions are solved (body 1's are their mirror), and an
iteration is one solve with the shared factor and one product with the cross
block for both halves, against two of each for Gauss-Seidel.  It takes more
iterations (10 to 13 against 7 to 9 at 2 x 1200 elements) for fewer memory
reads in all; the conditions are checked on the configuration, its
right-hand sides and a few block columns, and any other pair takes the
Gauss-Seidel path.

A deforming part changes every block, but little from one sample to the
next: its swimmer's shapes are assembled whole and solved by GMRES
preconditioned with one sample's factorization (:class:`PreconditionedShape`),
unless coordinate-plane mirrors map a shape onto itself: it is then solved
directly in the mirror group's blocks, for less than one GMRES solve costs
(:class:`MirroredShape`, :mod:`bem.symmetry`).

Far from the origin.  Translations change no block, so each factor is
assembled about its reference surface's mean node and each sample is solved
about its own (:func:`bem.towed.solved_near_origin`), R and the tractions
about the sample's volume centroid: the digits that moment arms and
quadrature points of a far body would round away are kept.

The factors live in a folder (:func:`ensure_factor`), keyed by the
reference surface and the quadrature settings only: the operator does not
involve the viscosity, so a sweep over viscosities, over a parameter that
moves but does not reshape the parts (the scallop's theta0 at a fixed gap),
or over one that only scales a part that is not the first of its kind (the
two spheres' beta: sphere a is the reference), factors each part once.
"""
from __future__ import annotations

import collections
import functools
import hashlib
import os
import shutil
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from bem import hmatrix, linalg
from bem.atomic import writable
from bem.batch import ShapeSolution, shape_key, shape_solution
from bem.failures import NotConvergedWarning
from bem.geometry import Surface
from bem.low_rank import LowRankBlock, cross_block
from bem.operator import Discretisation, QuadratureOptions, assemble, assemble_block, discretise, placed
from bem.single_layer import DenseOperator, deflation
from bem.swimmer import RigidPart
from bem.symmetry import (MATCH_TOLERANCE, MirrorBasis, MirrorGroup, mirror_group, mirrored_blocks, mirrored_solve,
                          similarity_match, trivial_group)
from bem.towed import TowedSolution, local_origin, solved_near_origin, towed_solution

STROKE_METHODS = ("auto", "dense", "hmatrix")
"""Self blocks of a rigid stroke (:meth:`RigidStroke.of`): LU factors ("dense"), hierarchical
matrices ("hmatrix"), or "auto" (hierarchical above :data:`STROKE_CROSSOVER_ELEMENTS`)."""

STROKE_CROSSOVER_ELEMENTS = 6000
"""Elements of a rigid stroke's largest reference surface above which "auto" makes the self blocks
hierarchical (:meth:`RigidStroke.of`).  Higher than the towed solve's
:data:`bem.hmatrix.CROSSOVER_ELEMENTS`: a stroke factors each reference once and reuses the factor at
every sample (a sphere's in mirror blocks, :class:`PartFactor`), while the hierarchical GMRES pays its
iterations at every sample.  Measured, one process: a scallop of two 3200-element arms (lambda 40,
32 samples) 68 s by the LU path against 178 s hierarchical (9 to 10 iterations a sample against 80);
two spheres of 5120 elements (16 samples) 17 and 18 s against 133 s, the slopes 4e-9 apart.  Above
about 6000 elements the LU path's memory is the limit (a factor and each cross block ``8 (3n)^2``
bytes, 2.6 GB at 6000 elements; two spheres of 20480 elements need the hierarchical path)."""

FORMAT = "stroke-factor-6"
"""Version of the factor files; part of their key (4: the kernels' tie margin, :data:`bem.kernels.TIE`,
changes the matrix of a flat regular mesh, and a factor must be the current matrix's to rounding;
5: each factor folder holds the sha256 of its arrays, :func:`factor_defect`; 6: the factors of a
mirror group's blocks, :class:`PartFactor`)."""

def factor_key(surface: Surface, quadrature: QuadratureOptions | None = None, dtype: type = np.float64) -> str:
    """Key of a surface's factors: its geometry (:func:`bem.batch.shape_key`: absolute nodes to 11
    significant digits, elements), bodies, the quadrature settings, the factors' precision and
    :data:`FORMAT`."""
    h = hashlib.sha1(FORMAT.encode())
    h.update(np.dtype(dtype).name.encode())
    h.update(shape_key(surface).encode())
    h.update(np.ascontiguousarray(surface.body, dtype=np.int64).tobytes())
    h.update((quadrature or QuadratureOptions()).fingerprint().encode())
    return h.hexdigest()


@dataclass(frozen=True)
class PartFactor:
    """The LU of a surface's deflated single-layer matrix ``A`` (:mod:`bem.towed`), block by block in
    the basis of its mirror group (:func:`bem.symmetry.mirror_group`, :func:`bem.symmetry.mirrored_blocks`;
    a surface that no coordinate-plane mirror maps onto itself has one block, ``A`` itself).

    lu, piv : (m, n, n) and (m, n): ``lu[c].T`` (Fortran order) and ``piv[c]`` are
        :func:`bem.linalg.factor_lu` of block c (float64 for a rigid part's self block,
        :data:`DEFORMING_PRECISION` for the preconditioner of a deforming swimmer).
    condition : the largest of the blocks' 1-norm condition estimates (the blocks are ``A`` in an
        orthonormal basis, scaled by :attr:`bem.symmetry.MirrorBasis.norms`).
    axes, images : the group (:class:`bem.symmetry.MirrorGroup`; no axes: the identity alone).
    """

    lu: np.ndarray
    piv: np.ndarray
    condition: float
    axes: np.ndarray
    images: np.ndarray

    @functools.cached_property
    def basis(self) -> MirrorBasis:
        """The group's basis, made once per factor in memory."""
        return MirrorBasis.of(MirrorGroup(tuple(int(a) for a in self.axes), self.images))

    def solve(self, r: np.ndarray) -> np.ndarray:
        """``A^-1 r`` for r (3N, k), float64: ``sum_c U_c C_c^-1 D U_c^T r``, each block by LAPACK."""
        if self.lu.shape[0] == 1:  # no mirror: the whole matrix's factors
            return linalg.solve_lu(self.lu[0].T, self.piv[0], r)
        basis = self.basis
        sides = basis.split(r) * basis.norms[:, None]
        with linalg.one_blas_thread():  # small blocks (1280 elements, 12 columns: 7 against 12 ms on two threads)
            solved = np.stack([linalg.solve_lu(self.lu[c].T, self.piv[c], sides[c]) for c in range(self.lu.shape[0])])
        return basis.join(solved)


def factor_blocks(surface: Surface, quadrature: QuadratureOptions | None = None, dtype: type = np.float64
                  ) -> PartFactor:
    """:class:`PartFactor` of ``surface`` (about its mean node, :func:`bem.towed.local_origin`) in
    precision ``dtype``: by its mirror group's blocks where the assembled rows commute with the
    group (:func:`bem.symmetry.mirrored_blocks`), else by the LU of the whole matrix."""
    reference = surface.translated(-local_origin(surface))  # the same matrix, rounded less
    group = mirror_group(reference, quadrature)
    if group is not None:
        disc = discretise(reference, quadrature, singular=False)  # the rows assembled compute their own
        built = mirrored_blocks(disc, group, deflation(disc))
        if built is not None:
            _, blocks, _ = built
            lu = blocks.astype(dtype, copy=False)  # each block factored in place (lu[c].T is Fortran-ordered)
            piv = np.empty(blocks.shape[:2], dtype=np.int32)
            conditions = []
            for c in range(lu.shape[0]):
                factored, piv[c], condition = linalg.factor_lu(lu[c].T, dtype, overwrite=True)
                if not np.shares_memory(factored, lu[c]):  # a copy: a layout LAPACK could not overwrite
                    lu[c] = factored.T
                conditions.append(condition)
            return PartFactor(lu, piv, max(conditions), np.array(group.axes, dtype=np.int64), group.images)
    disc = discretise(reference, quadrature)
    matrix = assemble(disc, deflation=deflation(disc))
    lu, piv, condition = linalg.factor_lu(matrix, dtype, overwrite=True)
    del matrix
    trivial = trivial_group(surface.n_elements)
    return PartFactor(lu.T[None], piv[None].astype(np.int32), condition, np.zeros(0, dtype=np.int64), trivial.images)


FACTOR_FILES = ("lu.npy", "piv.npy", "condition.npy", "axes.npy", "images.npy")
"""The arrays of a factor folder ``factor-<key>``; its file ``checksum`` holds the sha256 of their bytes."""

_WHOLE: dict[tuple, bool] = {}
"""Factor folders found whole in this process, by path and the size and modification time of each
file (a factor is hashed once per process, however many runs read it)."""


def _files_checksum(path: Path) -> str:
    """sha256 (hex) of the bytes of the :data:`FACTOR_FILES` in ``path``, read in 1 MiB pieces."""
    h = hashlib.sha256()
    for name in FACTOR_FILES:
        h.update(name.encode())
        with open(path / name, "rb") as f:
            for piece in iter(lambda: f.read(1 << 20), b""):
                h.update(piece)
    return h.hexdigest()


def factor_defect(folder: str | Path, key: str) -> str | None:
    """What is wrong with the stored factor ``key`` in ``folder``, or None if it is whole: its files
    are there and their sha256 is the one written with them (so a file altered, truncated or lost
    after it was stored is found before its numbers are used)."""
    path = Path(folder) / f"factor-{key}"
    try:
        stamp = (str(path),) + tuple((s.st_size, s.st_mtime_ns) for s in
                                     (os.stat(path / name) for name in FACTOR_FILES + ("checksum",)))
    except OSError:
        return "files missing"
    if stamp in _WHOLE:
        return None
    try:
        whole = (path / "checksum").read_text().strip() == _files_checksum(path)
    except OSError as failure:
        return f"unreadable ({type(failure).__name__})"
    if not whole:
        return "checksum mismatch"
    _WHOLE[stamp] = True
    return None


def factor_folder(cache_dir: str | Path | None, scratch: str, keys: Sequence[str]) -> str:
    """Where a run reads and stores the factors ``keys``: the cache folder when it is writable, or,
    read-only, when it holds every one of them whole (:func:`factor_defect`); else ``scratch``."""
    if cache_dir is None:
        return scratch
    if writable(cache_dir) or all(factor_defect(cache_dir, key) is None for key in keys):
        return str(cache_dir)
    return scratch


def ensure_factor(surface: Surface, folder: str | Path, quadrature: QuadratureOptions | None = None,
                  dtype: type = np.float64) -> bool:
    """Assemble ``surface``'s matrix and store its LU in precision ``dtype`` into ``folder`` unless
    it is already there, whole, or handed to this process (:func:`handed_factors`).

    Written to a temporary folder and renamed, so an interrupted run leaves
    no half-written factor.  A stored factor that is not whole
    (:func:`factor_defect`: altered, truncated, a file missing) is named in a
    warning, rebuilt and replaced.  Returns True if a factorization was made.
    """
    key = factor_key(surface, quadrature, dtype)
    with _HANDED_LOCK:
        if key in _HANDED:  # built elsewhere and handed to this process
            return False
    final = Path(folder) / f"factor-{key}"
    if final.is_dir():
        defect = factor_defect(folder, key)
        if defect is None:
            return False
        warnings.warn(f"factor {final} is corrupt ({defect}): rebuilding and replacing it", stacklevel=2)
    Path(folder).mkdir(parents=True, exist_ok=True)
    factor = factor_blocks(surface, quadrature, dtype)
    tmp = Path(tempfile.mkdtemp(dir=folder, prefix=".factor-"))
    try:
        np.save(tmp / "lu.npy", factor.lu)
        np.save(tmp / "piv.npy", factor.piv)
        np.save(tmp / "condition.npy", np.array(factor.condition))
        np.save(tmp / "axes.npy", factor.axes)
        np.save(tmp / "images.npy", factor.images)
        (tmp / "checksum").write_text(_files_checksum(tmp) + "\n")
        if final.is_dir():  # the corrupt one: out of the way first (a rename cannot replace a folder)
            shutil.rmtree(final)
            _stored_factor.cache_clear()
        try:
            os.rename(tmp, final)
        except OSError:  # another process stored the same factor meanwhile
            if not final.is_dir():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return True


def read_factor(folder: str | Path, key: str, mmap_mode: str | None = None) -> PartFactor:
    """The factor ``key`` stored in ``folder`` (by :func:`ensure_factor`, which checked it whole), its LU
    read into memory, or memory-mapped with ``mmap_mode="r"``."""
    path = Path(folder) / f"factor-{key}"
    return PartFactor(np.load(path / "lu.npy", mmap_mode=mmap_mode), np.load(path / "piv.npy"),
                      float(np.load(path / "condition.npy")), np.load(path / "axes.npy"), np.load(path / "images.npy"))


@functools.lru_cache(maxsize=8)
def _stored_factor(folder: str, key: str) -> PartFactor:
    return read_factor(folder, key, mmap_mode="r")


def load_factor(folder: str, key: str) -> PartFactor:
    """The factor ``key``: the one handed to this process (:func:`handed_factors`), else the one
    stored in ``folder`` (memory-mapped, kept per process; :func:`ensure_factor` checked it whole)."""
    with _HANDED_LOCK:
        handed = _HANDED.get(key)
    return handed if handed is not None else _stored_factor(folder, key)


def factor_checksum(factor: PartFactor) -> str:
    """sha256 (hex) of a factor in memory: the dtype, shape and bytes (in memory order) of its arrays
    and ``condition``; a copy of the factor sent to another process has the same."""
    h = hashlib.sha256()
    for array in (factor.lu, factor.piv, np.array(factor.condition), factor.axes, factor.images):
        h.update(f"{array.dtype.str}{array.shape}".encode())
        # a Fortran-ordered LU (LAPACK's) hashed through its C-ordered transpose: the same bytes, no copy
        h.update(np.ascontiguousarray(array.T if array.flags.f_contiguous else array).data)
    return h.hexdigest()


@dataclass(frozen=True)
class SentFactor:
    """A factor on its way to another process (a sweep's Dask transfer, :func:`bem.sweeps.run_points`).

    key : its :func:`factor_key`.
    factor : the factor.
    checksum : :func:`factor_checksum` of it where it was built.
    intact : the factor's own checksum equals ``checksum``: computed again when the receiving process
        unpickles it, once there; True where it was built.

    Unpickled, the arrays are copied into this process's own memory first: Dask hands a received
    array over at whatever byte offset its message put it (an odd address; LAPACK's solves with such
    an LU took 1.6 to 1.8 times as long as with an aligned copy, measured at 3840 unknowns), and a
    copy made once per process costs less than one point's solves lose.
    """

    key: str
    factor: PartFactor
    checksum: str
    intact: bool = True

    @classmethod
    def of(cls, key: str, factor: PartFactor) -> "SentFactor":
        """``factor`` of the part ``key`` to send, with the checksum its receiver checks."""
        return cls(key, factor, factor_checksum(factor))

    def __reduce__(self):
        f = self.factor
        return _received_factor, (self.key, f.lu, f.piv, f.condition, f.axes, f.images, self.checksum)


def _received_factor(key: str, lu: np.ndarray, piv: np.ndarray, condition: float, axes: np.ndarray,
                     images: np.ndarray, checksum: str) -> SentFactor:
    """A :class:`SentFactor` unpickled: its arrays copied (aligned, their memory order kept) and its
    checksum checked."""
    factor = PartFactor(np.array(lu, order="K"), np.array(piv, order="K"), condition, np.array(axes),
                        np.array(images))
    return SentFactor(key, factor, checksum, factor_checksum(factor) == checksum)


_HANDED: dict[str, PartFactor] = {}
"""Factors handed to this process (:func:`handed_factors`), by :func:`factor_key`."""

_HANDED_HOLDERS: collections.Counter = collections.Counter()
"""How many :func:`handed_factors` blocks open in this process hold each key of ``_HANDED``."""

_HANDED_LOCK = threading.Lock()  # a worker with several threads runs points side by side


@contextmanager
def handed_factors(factors: Sequence[SentFactor]) -> Iterator[list[str]]:
    """Within the block, the ``factors`` that another process built and sent here (a sweep's Dask
    transfer, :func:`bem.sweeps.run_points`) serve the recycled solves made in this process:
    :func:`ensure_factor` makes none for their keys and :func:`load_factor` returns them from
    memory, whatever folder it is given.  (Solves sent to other processes read the folder:
    :func:`bem.sampling.sample_period` with ``workers=1`` solves here.)

    A factor whose checksum failed on arrival (:attr:`SentFactor.intact` False: a damaged transfer)
    is named in a warning and not used, so that the solve factors that surface itself.  Yields the
    keys refused.
    """
    refused = [sent.key for sent in factors if not sent.intact]
    for key in refused:
        warnings.warn(f"factor {key} handed to this process fails its checksum: factoring it here instead",
                      stacklevel=3)
    taken = [sent for sent in factors if sent.intact]
    with _HANDED_LOCK:
        for sent in taken:
            _HANDED.setdefault(sent.key, sent.factor)
            _HANDED_HOLDERS[sent.key] += 1
    try:
        yield refused
    finally:
        with _HANDED_LOCK:
            for sent in taken:
                _HANDED_HOLDERS[sent.key] -= 1
                if _HANDED_HOLDERS[sent.key] == 0:
                    del _HANDED_HOLDERS[sent.key], _HANDED[sent.key]


@dataclass(frozen=True)
class RigidBlock:
    """One rigid part in a configuration.

    rows : its elements (contiguous) in the configuration's surface.
    key : its reference factor (:func:`factor_key`).
    rotation : (3, 3) orthogonal Q with ``A_pp = s (I (x) Q) A_ref (I (x) Q)^T``.
    surface, pose : the part's own surface (body frame, :class:`bem.swimmer.RigidPart`) and its
        pose ``(Rot, d)`` at this configuration, ``x = Rot X + d``: its discretisation is that of
        ``surface``, moved (:func:`bem.operator.placed`).
    scale : s > 0, the part's size over its reference surface's (module doc, Similarity).
    reference : the reference surface when the self block is the hierarchical matrix of it
        (:class:`HierarchicalPart`, built in the process that solves, ``key`` its
        :func:`hierarchical_key`), None for a stored LU factor.
    """

    rows: slice
    key: str
    rotation: np.ndarray
    surface: Surface
    pose: tuple[np.ndarray, np.ndarray]
    scale: float = 1.0
    reference: Surface | None = None


def _turn(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``(I (x) Q) v`` for v (3m, c), by a broadcast matmul (three times as fast as the einsum it
    replaced: 0.09 against 0.28 ms, 1200 elements, 12 columns)."""
    m = v.shape[0] // 3
    return np.matmul(q, v.reshape(m, 3, -1)).reshape(v.shape)


def _self_solve(q: np.ndarray, scale: float, factor: PartFactor, r: np.ndarray) -> np.ndarray:
    """``A_pp^-1 r = (I (x) Q) A_ref^-1 (I (x) Q)^T r / s``: r turned into the reference frame, solved
    with the reference's factors, turned back, divided by the part's scale s (module doc)."""
    return _turn(q, factor.solve(_turn(q.T, r))) / scale


class _BlockSystem:
    """The configuration's matrix as self factors plus assembled cross blocks (module doc)."""

    def __init__(self, blocks: list[RigidBlock], factors: list[PartFactor], cross: dict[tuple[int, int], np.ndarray]):
        self.blocks = blocks
        self.factors = factors
        self.cross = cross
        self.dofs = [slice(3 * b.rows.start, 3 * b.rows.stop) for b in blocks]
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # (y, M^-1 y) of the last product

    def forward(self, y: np.ndarray) -> np.ndarray:
        """``M^-1 y``, forward block Gauss-Seidel: ``x_p = A_pp^-1 (y_p - sum_{s<p} C_ps x_s)``."""
        x = np.empty_like(y)
        for p, dofs in enumerate(self.dofs):
            rp = y[dofs].copy()
            for s in range(p):
                rp -= _product(self.cross[p, s], x[self.dofs[s]])
            x[dofs] = _self_solve(self.blocks[p].rotation, self.blocks[p].scale, self.factors[p], rp)
        return x

    def upper(self, x: np.ndarray) -> np.ndarray:
        """``U x``: ``(U x)_p = sum_{s>p} C_ps x_s``."""
        out = np.zeros_like(x)
        for p, dofs in enumerate(self.dofs):
            for s in range(p + 1, len(self.dofs)):
                out[dofs] += _product(self.cross[p, s], x[self.dofs[s]])
        return out

    def preconditioned(self, y: np.ndarray) -> np.ndarray:
        """``A M^-1 y = y + U M^-1 y``; keeps the last ``(y, M^-1 y)`` for :meth:`solve`."""
        x = self.forward(y)
        self._last = (y.copy(), x)
        return y + self.upper(x)

    def solve(self, rhs: np.ndarray, tol: float) -> tuple[np.ndarray, linalg.SolveInfo]:
        """``A^-1 rhs`` (3N, c) by GMRES on ``A M^-1 y = rhs``, ``x = M^-1 y``; the residual reported
        is ``max_k ||rhs_k - A x_k|| / ||rhs_k||``.  GMRES's last product is its residual check
        of the y it returns: its ``M^-1 y`` is that x (one sweep of factor solves fewer)."""
        y, info = _gmres(self.preconditioned, lambda v: v, rhs, tol)
        if self._last is not None and np.array_equal(self._last[0], y):
            return self._last[1], info
        return self.forward(y), info  # no product was of this y (GMRES made none: a zero right-hand side)


PAIR_CHECK_COLUMNS = 3
"""Block columns of a mirror pair's upper cross block compared with the mirrored lower one
(:class:`_MirrorPair`) before only the lower one is assembled."""


@dataclass(frozen=True)
class _MirrorPair:
    """Two parts, one body each, that are each other's image under an orthogonal involution
    ``x -> S (x - p) + p`` element by element (the scallop's arms, in every configuration of its
    stroke), solved in the pair's symmetric and antisymmetric parts.

    With ``S~ = I (x) S``, the blocks obey ``A_11 = S~ A_00 S~`` and ``C_01 = S~ C_10 S~``
    (the rotation identity of the module doc), so in ``(x_0, z_1 = S~ x_1)`` the system is
    ``[[A_00, B], [B, A_00]]`` with ``B = S~ C_10``: its sum ``s = x_0 + z_1`` and difference
    ``d = x_0 - z_1`` solve ``(A_00 +- B) (s, d) = b_0 +- S~ b_1``, each by GMRES on
    ``(I +- B A_00^-1) w = b_0 +- S~ b_1``, ``(s, d) = A_00^-1 w``, both side by side in one
    GMRES: an iteration is one solve with the part's factor and one product with ``C_10`` for
    both.  Body 1's unit motions are body 0's mirrored, ``T = diag(S, det(S) S)``, so only body
    0's six columns are solved and body 1's follow as ``x' = P x T`` with ``P`` the swap of the
    parts and ``S~`` (checked on the right-hand sides, not assumed).  Against the forward block
    Gauss-Seidel of :class:`_BlockSystem` (2 x 1200 scallop arms, lambda 20, one thread): 10
    iterations of one solve and one product on 12 columns instead of 7 of two solves and two
    products on 12, 0.41 to 0.52 s against 0.74 to 0.77 s a sample, the answers the same to
    1e-10.  The residual reported is that of each of the original columns, from GMRES's last
    product (the factor is exact to rounding, so ``A_00 A_00^-1 w = w``); the inner tolerance is
    tightened where T mixes body 0's columns into one of body 1's (a mirror plane not along the
    axes), so that every original column meets ``tol``.
    """

    s: np.ndarray
    rotation: np.ndarray  # Q_0 of part 0 (A_00 = s_0 (I (x) Q_0) A_ref (I (x) Q_0)^T)
    scale: float  # s_0, both parts' (they are each other's images)
    rows: tuple[slice, slice]
    columns: tuple[slice, slice]

    @classmethod
    def of(cls, blocks: Sequence[RigidBlock], disc: Discretisation, rhs: np.ndarray) -> "_MirrorPair | None":
        """The pair of ``blocks`` if they are mirror images as the class needs, else None."""
        if len(blocks) != 2 or blocks[0].key != blocks[1].key or blocks[0].scale != blocks[1].scale:
            return None
        r0, r1 = blocks[0].rows, blocks[1].rows
        if r1.stop - r1.start != r0.stop - r0.start:
            return None
        body = disc.surface.body
        k0, k1 = int(body[r0.start]), int(body[r1.start])
        if (k0 == k1 or np.any(body[r0] != k0) or np.any(body[r1] != k1)
                or rhs.shape[1] != 6 * disc.surface.n_bodies):
            return None
        s = blocks[1].rotation @ blocks[0].rotation.T
        if np.abs(s @ s - np.eye(3)).max() > 1e-12:
            return None
        c0, c1 = disc.collocation[r0], disc.collocation[r1]  # each element's corners may be relabelled
        p = 0.5 * (c0.mean(axis=0) + c1.mean(axis=0))
        size = max(float(np.abs(c0 - p).max()), np.finfo(float).tiny)
        if max(np.abs((c0 - p) @ s.T + p - c1).max(), np.abs((c1 - p) @ s.T + p - c0).max()) > MATCH_TOLERANCE * size:
            return None
        pair = cls(s, blocks[0].rotation, blocks[0].scale, (r0, r1), (slice(6 * k0, 6 * k0 + 6), slice(6 * k1, 6 * k1 + 6)))
        b = rhs[:, pair.columns[0]]
        mirrored = pair._swap(b) @ pair._motions()
        if np.abs(mirrored - rhs[:, pair.columns[1]]).max() > 1e-12 * max(np.abs(rhs).max(), 1.0):
            return None
        # C_01 = S~ C_10 S~ rests on the rules being the same on an element whatever its corners'
        # order: checked on a few block columns, C_01 (. , j) = S~ C_10 (. , j) S
        for j in np.linspace(0, r0.stop - r0.start - 1, PAIR_CHECK_COLUMNS).round().astype(int):
            upper = assemble_block(disc, r0, slice(r1.start + j, r1.start + j + 1))
            lower = assemble_block(disc, r1, slice(r0.start + j, r0.start + j + 1))
            if np.abs(upper - pair._mirror(lower @ s)).max() > 1e-12 * np.abs(upper).max():
                return None
        return pair

    def _mirror(self, v: np.ndarray) -> np.ndarray:
        """``S~ v`` for v (3m, c)."""
        return _turn(self.s, v)

    def _swap(self, v: np.ndarray) -> np.ndarray:
        """``P v``: part 0's rows of v mirrored into part 1's, and part 1's into part 0's."""
        d0, d1 = (slice(3 * r.start, 3 * r.stop) for r in self.rows)
        out = np.empty_like(v)
        out[d0], out[d1] = self._mirror(v[d1]), self._mirror(v[d0])
        return out

    def _motions(self) -> np.ndarray:
        """T = diag(S, det(S) S): body 0's unit motions mirrored are body 1's (T is its own inverse)."""
        t = np.zeros((6, 6))
        t[:3, :3] = self.s
        t[3:, 3:] = np.linalg.det(self.s) * self.s
        return t

    def solve(self, factor: PartFactor, lower: np.ndarray | LowRankBlock, rhs: np.ndarray,
              tol: float) -> tuple[np.ndarray, linalg.SolveInfo]:
        """``A^-1 rhs`` with ``lower`` = ``C_10``; the residual reported is
        ``max_k ||rhs_k - A x_k|| / ||rhs_k||`` over all of rhs's columns."""
        d0, d1 = (slice(3 * r.start, 3 * r.stop) for r in self.rows)
        b = rhs[:, self.columns[0]]
        b0, b1 = b[d0], self._mirror(b[d1])
        sides = np.concatenate([b0 + b1, b0 - b1], axis=1)  # (3m, 12): sum, difference
        sign = np.repeat([1.0, -1.0], b.shape[1])
        last: dict[str, np.ndarray] = {}

        def inverse(w: np.ndarray) -> np.ndarray:  # A_00^-1
            return _self_solve(self.rotation, self.scale, factor, w)

        def apply(w: np.ndarray) -> np.ndarray:
            y = inverse(w)
            out = w + sign * self._mirror(_product(lower, y))
            last.update(w=w.copy(), y=y, out=out)
            return out

        # body 1's column k is body 0's residuals mixed by T's column k: tight enough for all of them
        t = self._motions()
        norms = np.linalg.norm(b, axis=0)
        mixed = np.abs(t).T @ norms
        inner = tol * min(1.0, float(np.min(np.linalg.norm(rhs[:, self.columns[1]], axis=0)
                                            / np.maximum(mixed, np.finfo(float).tiny))))
        w, info = _gmres(apply, lambda v: v, sides, inner)
        if "w" in last and np.array_equal(last["w"], w):
            y, residual = last["y"], sides - last["out"]
        else:  # no product was of this w (a zero right-hand side)
            y, residual = inverse(w), sides - apply(w)
        c = b.shape[1]
        x = np.zeros_like(rhs)
        x[d0, self.columns[0]] = 0.5 * (y[:, :c] + y[:, c:])
        x[d1, self.columns[0]] = self._mirror(0.5 * (y[:, :c] - y[:, c:]))
        r = np.zeros_like(b)
        r[d0], r[d1] = 0.5 * (residual[:, :c] + residual[:, c:]), self._mirror(0.5 * (residual[:, :c] - residual[:, c:]))
        x[:, self.columns[1]] = self._swap(x[:, self.columns[0]]) @ t
        r_all = np.concatenate([r, self._swap(r) @ t], axis=1)
        b_all = np.concatenate([b, rhs[:, self.columns[1]]], axis=1)
        rel = float((np.linalg.norm(r_all, axis=0) / np.maximum(np.linalg.norm(b_all, axis=0),
                                                                   np.finfo(float).tiny)).max())
        success = rel <= tol
        message = (f"GMRES on the mirror pair's sum and difference: relative residual {rel:.1e} after "
                   f"{info.iterations} iteration(s)" + ("" if success else f", above the tolerance {tol:.0e}"))
        return x, replace(info, residual=rel, success=success, message=message)


def _product(block: np.ndarray | LowRankBlock, x: np.ndarray) -> np.ndarray:
    """``block @ x`` for a cross block, dense (:func:`bem.linalg.product`) or low-rank."""
    return linalg.product(block, x) if isinstance(block, np.ndarray) else block @ x


def _gmres(*args, **kwargs) -> tuple[np.ndarray, linalg.SolveInfo]:
    """:func:`bem.linalg.gmres` on one BLAS thread.  The iteration is triangular solves and
    products, memory-bound: one thread is as fast (measured up to 7680 unknowns), and spares the
    threads' contention with the numba kernels' (one 240-unknown solve took 6 ms instead of 0.1 ms
    in one process)."""
    with linalg.one_blas_thread():
        return linalg.gmres(*args, **kwargs)


def hierarchical_key(surface: Surface, quadrature: QuadratureOptions | None = None,
                     options: hmatrix.HMatrixOptions | None = None) -> str:
    """Key of a surface's hierarchical self block (:class:`HierarchicalPart`): its
    :func:`factor_key` and the hierarchical matrix's options."""
    h = hashlib.sha1(b"hmatrix")
    h.update(factor_key(surface, quadrature).encode())
    h.update(repr(options or hmatrix.HMatrixOptions()).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class HierarchicalPart:
    """A reference surface's deflated single-layer matrix as a hierarchical matrix, with its
    preconditioner: the self block of every part similar to it (module doc, Similarity), for
    surfaces above :data:`STROKE_CROSSOVER_ELEMENTS` elements, where no LU is made.

    matrix : :func:`bem.hmatrix.assemble` of the reference surface (about its mean node) with its
        bodies' deflation, (3n, 3n) unknowns in the reference's element order.
    preconditioner : :func:`bem.hmatrix.preconditioner` of it (block Jacobi and coarse correction,
        the tree's order).
    index : (3n,) the unknowns in the tree's order (:func:`bem.hmatrix.tree_unknowns`).
    """

    matrix: hmatrix.HMatrix
    preconditioner: hmatrix.Preconditioner
    index: np.ndarray

    @classmethod
    def of(cls, surface: Surface, quadrature: QuadratureOptions | None = None,
           options: hmatrix.HMatrixOptions | None = None) -> "HierarchicalPart":
        """Assemble ``surface``'s hierarchical matrix and its preconditioner."""
        options = options or hmatrix.HMatrixOptions()
        disc = discretise(surface.translated(-local_origin(surface)), quadrature)  # the same matrix, rounded less
        matrix = hmatrix.assemble(disc, options, deflation(disc))
        return cls(matrix, hmatrix.preconditioner(matrix, options), hmatrix.tree_unknowns(matrix.tree.order))

    def precondition(self, r: np.ndarray) -> np.ndarray:
        """Block Jacobi plus the coarse correction of ``r`` (3n, c), reference element order."""
        z = self.preconditioner(np.ascontiguousarray(r[self.index]))
        out = np.empty_like(z)
        out[self.index] = z
        return out


_HIERARCHICAL: collections.OrderedDict[str, HierarchicalPart] = collections.OrderedDict()
"""The :data:`HIERARCHICAL_KEPT` hierarchical self blocks used last in this process, by
:func:`hierarchical_key` (:func:`hierarchical_part`)."""

_HIERARCHICAL_LOCK = threading.Lock()

HIERARCHICAL_KEPT = 4
"""Hierarchical self blocks kept per process: the distinct large parts of a swimmer (about 4 GB
each at 20480 elements, :func:`bem.hmatrix.required_memory`)."""


def hierarchical_part(reference: Surface, key: str, quadrature: QuadratureOptions | None = None) -> HierarchicalPart:
    """The :class:`HierarchicalPart` of ``reference`` (``key`` its :func:`hierarchical_key`): built on
    first use in this process and kept for every sample that follows, until
    :func:`release_hierarchical` (a process that solves builds its own: the matrix is not stored in
    a folder nor sent).  Threads that ask for it meanwhile
    wait for the one build."""
    with _HIERARCHICAL_LOCK:
        if key not in _HIERARCHICAL:
            _HIERARCHICAL[key] = HierarchicalPart.of(reference, quadrature)
            while len(_HIERARCHICAL) > HIERARCHICAL_KEPT:
                _HIERARCHICAL.popitem(last=False)
        _HIERARCHICAL.move_to_end(key)
        return _HIERARCHICAL[key]


def release_hierarchical(keys: Sequence[str]) -> None:
    """Drop the :class:`HierarchicalPart` of ``keys`` from this process (a period's sampling does, once
    its samples are solved: a matrix of 20480 elements holds about 4 GB that a later solve, such as
    ``bem flow``'s of the whole surface, needs)."""
    with _HIERARCHICAL_LOCK:
        for key in keys:
            _HIERARCHICAL.pop(key, None)


class _HierarchicalSystem:
    """A configuration's matrix with hierarchical self blocks (module doc, Hierarchical parts).

    ``A x = sum_p s_p (I (x) Q_p) H_ref(p) (I (x) Q_p)^T x_p + C x``: each part's self block its
    reference's :class:`HierarchicalPart` turned and scaled, ``C`` the blocks between parts as one
    hierarchical matrix (:func:`bem.hmatrix.assemble` with ``parts``: a tree per part joined at the
    root, near blocks dense, far blocks by the checked ACA), assembled per sample.  Solved by
    GMRES preconditioned with the block diagonal of the parts' block Jacobi and coarse correction
    (turned and scaled alike): a fixed preconditioner, so the residual GMRES reports is the true
    one of this operator.
    """

    def __init__(self, blocks: Sequence[RigidBlock], parts: Sequence[HierarchicalPart], cross: hmatrix.HMatrix):
        self.blocks = list(blocks)
        self.parts = list(parts)
        self.cross = cross
        self.dofs = [slice(3 * b.rows.start, 3 * b.rows.stop) for b in blocks]
        self.groups: dict[str, list[int]] = {}  # parts by reference: one product with its matrix for all of them
        for p, b in enumerate(blocks):
            self.groups.setdefault(b.key, []).append(p)

    @classmethod
    def of(cls, blocks: Sequence[RigidBlock], disc: Discretisation,
           quadrature: QuadratureOptions | None = None) -> "_HierarchicalSystem":
        """The system of the configuration ``disc`` (its rigid parts ``blocks`` in element order)."""
        parts = [hierarchical_part(b.reference, b.key, quadrature) for b in blocks]
        cross = hmatrix.assemble(disc, parts=[b.rows for b in blocks])
        return cls(blocks, parts, cross)

    def _by_reference(self, x: np.ndarray, step) -> np.ndarray:
        """``out_p = Q_p step_ref(Q_p^T x_p)`` for every part p, the parts of one reference side by
        side in one call of ``step(part, v)`` on their stacked columns."""
        out = np.empty_like(x)
        c = x.shape[1]
        for members in self.groups.values():
            turned = np.concatenate([_turn(self.blocks[p].rotation.T, x[self.dofs[p]]) for p in members], axis=1)
            done = step(self.parts[members[0]], turned)
            for i, p in enumerate(members):
                out[self.dofs[p]] = _turn(self.blocks[p].rotation, done[:, i * c:(i + 1) * c])
        return out

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``A x`` for x (3N, c)."""
        own = self._by_reference(x, lambda part, v: part.matrix @ v)
        for b, dofs in zip(self.blocks, self.dofs):
            own[dofs] *= b.scale
        return own + self.cross @ x

    def precondition(self, r: np.ndarray) -> np.ndarray:
        """The parts' preconditioners on ``r`` (3N, c): ``(I (x) Q_p) P_ref^-1 (I (x) Q_p)^T r_p / s_p``."""
        z = self._by_reference(r, lambda part, v: part.precondition(v))
        for b, dofs in zip(self.blocks, self.dofs):
            z[dofs] /= b.scale
        return z

    def solve(self, rhs: np.ndarray, tol: float) -> tuple[np.ndarray, linalg.SolveInfo]:
        """``A^-1 rhs`` (3N, c) by GMRES; the residual reported is ``max_k ||rhs_k - A x_k|| / ||rhs_k||``."""
        x, info = _gmres(self.apply, self.precondition, rhs, tol)
        distinct = {b.key: part for b, part in zip(self.blocks, self.parts)}
        stored = self.cross.stored_entries + sum(part.matrix.stored_entries for part in distinct.values())
        nbytes = self.cross.nbytes + sum(part.matrix.nbytes for part in distinct.values())
        message = (f"recycled hierarchical solve ({len(self.blocks)} part(s), {len(distinct)} self block(s), "
                   f"{stored / rhs.shape[0] ** 2:.3g} of the dense entries), {info.message}")
        return x, linalg.SolveInfo("hmatrix", info.iterations, info.residual, float("nan"), info.success, message,
                                   stored / rhs.shape[0] ** 2, nbytes)


def solve_sample(surface: Surface, blocks: list[RigidBlock], folder: str | Path, viscosity: float,
                 center: np.ndarray | None = None, quadrature: QuadratureOptions | None = None,
                 tol: float = 1e-10) -> TowedSolution:
    """The towed problem of a configuration of rigid parts from their stored factors.

    surface : the configuration, elements grouped by part and by body
        (``blocks`` in element order, covering all elements).
    blocks : this configuration's (:meth:`RigidStroke.blocks` at its time): each part's
        discretisation is its own surface's, moved to the block's pose, and a configuration
        whose nodes are not there is refused (ValueError).
    folder : where :func:`ensure_factor` stored each block's factor (unused for hierarchical
        blocks, ``RigidBlock.reference`` given: :class:`_HierarchicalSystem`).
    Returns the :class:`bem.towed.TowedSolution` of :func:`bem.towed.solve_towed`
    (same matrix, same tolerance), its diagnostics saying "gmres" ("hmatrix" for hierarchical
    blocks: the same matrix to the hierarchical tolerance) and the iteration count;
    ``assembly_seconds`` covers the cross blocks only (and a hierarchical self block built for
    this sample, the first of its period in this process).  Like
    :func:`bem.towed.solve_towed` it works about the configuration's mean node
    (:func:`bem.towed.solved_near_origin`): a translation changes no block.
    """
    origin = local_origin(surface)  # where solved_near_origin moves the configuration

    def local_solve(local: Surface, local_center: np.ndarray | None) -> TowedSolution:
        start = time.perf_counter()
        hierarchical = blocks[0].reference is not None
        factors = [] if hierarchical else [load_factor(str(folder), b.key) for b in blocks]
        pieces = []
        for b in blocks:
            part, center = _discretised(b.surface, quadrature)  # about the part's own mean node
            rotation, shift = b.pose
            pieces.append((part, rotation, rotation @ center + shift - origin))
        disc = placed(pieces, local, singular=False)  # only blocks between parts and fields off the surface
        mismatch = np.abs(disc.nodes - local.element_nodes()).max()
        if mismatch > MATCH_TOLERANCE * max(np.abs(local.nodes).max(), 1.0):
            raise ValueError(f"the blocks' part surfaces at their poses are {mismatch:.1e} from the configuration's "
                             "nodes: pass the blocks of this configuration (RigidStroke.blocks at its time)")

        def recycled(rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo, float]:
            begin = time.perf_counter()
            pair = None if hierarchical else _MirrorPair.of(blocks, disc, rhs)
            if hierarchical:  # the parts' hierarchical self blocks, the blocks between them assembled here
                system = _HierarchicalSystem.of(blocks, disc, quadrature)
                assembled = time.perf_counter()
                x, info = system.solve(rhs, tol)
            elif pair is not None:  # one cross block, half the columns, one factor solve an iteration
                lower = cross_block(disc, blocks[1].rows, blocks[0].rows)
                assembled = time.perf_counter()
                x, info = pair.solve(factors[0], lower, rhs, tol)
            else:
                cross = {(p, s): cross_block(disc, bp.rows, bs.rows)
                         for p, bp in enumerate(blocks) for s, bs in enumerate(blocks) if p != s}
                assembled = time.perf_counter()
                x, info = _BlockSystem(blocks, factors, cross).solve(rhs, tol)
            if not info.success:
                warnings.warn(info.message, NotConvergedWarning, stacklevel=4)
            return x, info, assembled - begin

        return towed_solution(disc, viscosity, local_center, recycled, start)

    return solved_near_origin(surface, center, local_solve)


_DISCRETISED: collections.OrderedDict[str, tuple[Discretisation, np.ndarray]] = collections.OrderedDict()
"""The :data:`DISCRETISED_KEPT` rigid parts' discretisations used last in this process (:func:`_discretised`)."""

_DISCRETISED_LOCK = threading.Lock()  # a threaded executor may solve samples side by side

DISCRETISED_KEPT = 8
"""Part discretisations kept per process: a swimmer's parts, and those of the last few swimmers of
a sweep (without their singular rule, :func:`bem.operator.discretise` ``singular=False``: 0.8 MB
each at 1280 elements)."""


def _discretised(surface: Surface, quadrature: QuadratureOptions | None) -> tuple[Discretisation, np.ndarray]:
    """The discretisation of ``surface`` moved by ``-c``, and ``c`` (its mean node,
    :func:`bem.towed.local_origin`: the digits of a part far from its frame's origin are kept),
    kept per process for the samples that follow.  A rigid part's discretisation at every sample is
    this one, moved (:func:`bem.operator.placed`): computing the singular rule alone was 16 % of a
    two-sphere sample.  Kept without that rule, which no block between parts and no field off the
    surface uses (:func:`bem.operator.discretise` ``singular=False``).  Keyed by the exact nodes, elements,
    bodies and settings."""
    h = hashlib.sha1((quadrature or QuadratureOptions()).fingerprint().encode())
    for a in (surface.nodes, surface.elements, surface.body):
        h.update(np.ascontiguousarray(a).tobytes())
    key = h.hexdigest()
    with _DISCRETISED_LOCK:
        if key in _DISCRETISED:
            _DISCRETISED.move_to_end(key)
            return _DISCRETISED[key]
    center = local_origin(surface)
    found = (discretise(surface.translated(-center), quadrature, singular=False), center)
    with _DISCRETISED_LOCK:
        _DISCRETISED[key] = found
        while len(_DISCRETISED) > DISCRETISED_KEPT:
            _DISCRETISED.popitem(last=False)  # the least recently used
    return found


@dataclass(frozen=True)
class RigidStroke:
    """How the rigid parts of a swimmer share factors.

    references : the distinct reference surfaces (one factor each).
    part_reference : per part, the index of its reference surface.
    part_map : per part, the orthogonal map M with ``X_part - c_part = s M (X_ref - c_ref)``.
    keys : :func:`factor_key` of each reference surface (:func:`hierarchical_key` when hierarchical).
    part_scale : per part, the scale s > 0 of that map (1 for the reference itself).
    hierarchical : the self blocks are the references' hierarchical matrices
        (:class:`HierarchicalPart`, built in each process that solves) instead of stored LU factors.
    """

    references: tuple[Surface, ...]
    part_reference: tuple[int, ...]
    part_map: tuple[np.ndarray, ...]
    keys: tuple[str, ...]
    part_scale: tuple[float, ...]
    hierarchical: bool = False

    @classmethod
    def of(cls, parts: Sequence[RigidPart], quadrature: QuadratureOptions | None = None,
           method: str = "auto") -> "RigidStroke":
        """Group ``parts`` by :func:`similarity_match` of their reference surfaces; the first part of
        each group is the group's reference surface.

        method : "dense" (LU factors of the self blocks), "hmatrix" (hierarchical self blocks and
            blocks between parts, module doc), or "auto": hierarchical when a reference surface
            has more than :data:`STROKE_CROSSOVER_ELEMENTS` elements (then all of them are,
            a small part's hierarchical matrix its dense blocks), else dense.
        """
        if method not in STROKE_METHODS:
            raise ValueError(f"method must be one of {', '.join(STROKE_METHODS)}, not {method!r}")
        references: list[Surface] = []
        owner, maps, scales = [], [], []
        for part in parts:
            for i, ref in enumerate(references):
                match = similarity_match(ref, part.surface, quadrature)
                if match is not None:
                    owner.append(i)
                    maps.append(match[0])
                    scales.append(match[1])
                    break
            else:
                references.append(part.surface)
                owner.append(len(references) - 1)
                maps.append(np.eye(3))
                scales.append(1.0)
        hierarchical = method == "hmatrix" or (method == "auto" and max(r.n_elements for r in references)
                                                > STROKE_CROSSOVER_ELEMENTS)
        key = hierarchical_key if hierarchical else factor_key
        return cls(tuple(references), tuple(owner), tuple(maps), tuple(key(r, quadrature) for r in references),
                   tuple(scales), hierarchical)

    def check_memory(self, parts: Sequence[RigidPart]) -> None:
        """Refuse a stroke whose factors (float64 LU of each reference surface) and one sample's
        cross blocks (float64) cannot fit in the available memory:
        :class:`bem.failures.ProblemTooLarge` with a one-line reason and the fix.  Hierarchical
        (``hierarchical``): :func:`bem.hmatrix.required_memory` of the whole configuration (its
        self and cross blocks, GMRES's basis for all bodies' right-hand sides, the discretisation, the
        process), less the self blocks of the parts that share another's reference (the two spheres
        store one): the cross blocks are the model's far blocks at the levels above the parts."""
        if self.hierarchical:
            elements = sum(len(p.elements) for p in parts)
            n_rhs = 6 * sum(int(np.unique(p.body).size) for p in parts)

            def own(n: int) -> int:  # a self block's matrix, preconditioner and discretisation
                return hmatrix.required_memory(n, n_rhs=0) - hmatrix.PROCESS_BYTES - 8 * hmatrix.ACA_WORKSPACE

            need = (hmatrix.required_memory(elements, n_rhs=n_rhs) + sum(own(r.n_elements) for r in self.references)
                    - sum(own(len(p.elements)) for p in parts))
            largest = max(r.n_elements for r in self.references)
            linalg.check_fits(f"{elements} elements in {len(parts)} rigid parts for the hierarchical recycled solve",
                              need, lambda fraction: f"use coarser part meshes (at most about "
                                                     f"{int(largest * fraction)} elements a part)", memory_share=0.9)
            return
        sizes = [3 * len(p.elements) for p in parts]
        need = (8 * sum((3 * r.n_elements) ** 2 for r in self.references)
                + 8 * (sum(sizes) ** 2 - sum(m * m for m in sizes)))
        linalg.check_fits(f"{sum(sizes) // 3} elements in {len(parts)} rigid parts", need,
                          lambda fraction: "use coarser part meshes (for the recycled solve)", memory_share=0.9)

    def check_shared(self) -> None:
        """Refuse (ValueError, one line with the fix) a hierarchical stroke whose self blocks a sweep
        would share between its processes (:func:`bem.sweeps.shared_factors`): they are built in the
        process that solves (:func:`hierarchical_part`), neither stored in a folder nor sent."""
        if self.hierarchical:
            largest = max(r.n_elements for r in self.references)
            raise ValueError(f"rigid parts of up to {largest} elements are solved through hierarchical self blocks, "
                             "which a sweep does not share between its workers: run bem swim at each point, or use "
                             f"part meshes of at most {STROKE_CROSSOVER_ELEMENTS} elements")

    def blocks(self, parts: Sequence[RigidPart], t: float) -> tuple[RigidBlock, ...]:
        """The parts' blocks at time t: the pose rotation after the map onto the reference, and the
        part's scale."""
        out, start = [], 0
        for part, ref, q, scale in zip(parts, self.part_reference, self.part_map, self.part_scale):
            rotation, shift = part.pose(t)
            m = len(part.elements)
            out.append(RigidBlock(slice(start, start + m), self.keys[ref], rotation @ q, part.surface,
                                  (rotation, shift), scale, self.references[ref] if self.hierarchical else None))
            start += m
        return tuple(out)


@dataclass(frozen=True)
class RecycledShape:
    """One configuration as a picklable task for :func:`bem.batch.solve_shapes`: R and the tractions
    about the configuration's volume centroid (:func:`bem.batch.solve_shape`), the factors read from
    ``folder``."""

    surface: Surface
    blocks: tuple[RigidBlock, ...]
    folder: str

    def __call__(self, viscosity: float) -> ShapeSolution:
        return shape_solution(solve_sample(self.surface, list(self.blocks), self.folder, viscosity))


class HierarchicalShape(RecycledShape):
    """A :class:`RecycledShape` whose blocks are hierarchical (``RigidBlock.reference`` given): the
    same solve, under its own name, so that a cache folder keeps its answers apart from the LU
    path's (:func:`bem.batch.entry_name`: they agree to the hierarchical matrix's tolerance, not to
    rounding)."""


def central_shape(surfaces: Sequence[Surface]) -> int:
    """Index of the surface whose largest node distance to the others is least, each taken about the
    mean of its element nodes (:func:`bem.towed.local_origin`: a translation changes no block): the
    shape whose factorization preconditions a deforming swimmer's others (:class:`PreconditionedShape`).
    GMRES iterations grow with the distance from the preconditioning shape, if slowly past the
    first step (the deforming sphere, eps 0.1, 1280 elements, double-precision factor: 1 at the
    shape itself, 6 at the next sample, 7 or 8 up to a quarter period away; 56 in all against 67
    with the t = 0 shape's factor), so the middle of the stroke serves the farthest shape best.  Distances
    within 1e-9 of the least count as equal and the first such surface is taken, so that swimmers
    equal to rounding choose the same one.  ValueError if the surfaces' elements differ."""
    if any(s.elements.shape != surfaces[0].elements.shape or np.any(s.elements != surfaces[0].elements)
           for s in surfaces[1:]):
        raise ValueError("a deforming swimmer's shapes must all have the same elements (node count and "
                         "connectivity) to share a preconditioner")
    nodes = np.array([s.nodes - local_origin(s) for s in surfaces])  # (S, n, 3)
    farthest = np.array([np.linalg.norm(nodes - nodes[i], axis=-1).max() for i in range(len(surfaces))])
    size = max(float(np.abs(nodes).max()), np.finfo(float).tiny)
    return int(np.flatnonzero(farthest <= farthest.min() + 1e-9 * size)[0])


DEFORMING_PRECISION = np.float64
"""Precision of a deforming swimmer's preconditioner (:class:`PreconditionedShape`).  Double: the
deforming sphere (eps 0.1, 1280 elements) takes 1 to 8 iterations a shape with it against 3 to 13
with a single-precision factor, whose rounding GMRES has to remove too, for a factorization twice
as dear, made once (``python benchmarks/swim.py --cases deforming-sphere``, the two alternated:
periods 6.9 and 6.3 s against 7.3 and 6.8 s).  Which one solves faster depends on the machine's
BLAS: on this 2-core machine one thread solved six right-hand sides at 3840 unknowns in 15.6 ms
with the float64 factors and 18.5 ms with float32 ones in one state, 31 against 22 ms in an
earlier one."""


def check_deforming_memory(n_elements: int, processes: int, preconditioner: bool = True) -> None:
    """Refuse a deforming swimmer's recycled solve that cannot fit in the available memory, before
    any work: the preconditioning factor (:data:`DEFORMING_PRECISION`, memory-mapped, so the
    processes share one copy), unless every shape is solved in mirror blocks (``preconditioner``
    False), and, in each of ``processes`` solving shapes side by side, a shape's float64 matrix
    and its single-precision copy.  A mirrored shape (:class:`MirroredShape`) needs less, its
    representatives' rows and blocks (``16 / m`` bytes a matrix entry, and the blocks' copies in
    the threads that factor them: 155 MB at most for 1280 elements, m = 2), but falls back to the
    whole matrix where they do not commute, and that is what is counted.  Raises
    :class:`bem.failures.ProblemTooLarge` with a one-line reason and the fix."""
    n = 3 * n_elements
    need = (np.dtype(DEFORMING_PRECISION).itemsize * n * n if preconditioner else 0) + processes * 12 * n * n
    linalg.check_fits(f"{n_elements} elements of a deforming swimmer", need,
                      lambda fraction: f"use a coarser mesh or fewer workers (the recycled solve on {processes} "
                                       "process(es) side by side)", memory_share=0.9)


DEFORMING_ITERATIONS = 40
"""Most GMRES iterations a deforming shape may take with the central shape's factor as
preconditioner (:func:`central_shape`) before it is factored itself (:class:`PreconditionedShape`)."""


@dataclass(frozen=True)
class PreconditionedShape:
    """One shape of a swimmer with deforming parts, as a picklable task for
    :func:`bem.batch.solve_shapes` (R and the tractions about the shape's volume centroid,
    :func:`bem.batch.solve_shape`).

    The whole matrix is assembled (a deformation changes every block), and
    solved by GMRES left-preconditioned with the LU (:data:`DEFORMING_PRECISION`) of another
    sample's matrix (``key`` in ``folder``, same elements: :func:`central_shape`'s); if
    GMRES has not converged within ``threshold`` iterations, this shape's own
    matrix is factored (the direct solve, a new factorization, reported as
    method "lu").
    """

    surface: Surface
    key: str
    folder: str
    threshold: int = DEFORMING_ITERATIONS

    def __call__(self, viscosity: float) -> ShapeSolution:
        def local_solve(local: Surface, local_center: np.ndarray | None) -> TowedSolution:
            start = time.perf_counter()
            factor = load_factor(self.folder, self.key)
            disc = discretise(local)

            def preconditioned(rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo, float]:
                operator = DenseOperator(disc, deflation(disc), "lu")
                x, info = _gmres(operator.apply, factor.solve, rhs,
                                 max_iterations=self.threshold)
                if not info.success:
                    x, info = operator.solve(rhs)
                return x, info, operator.assembly_seconds

            return towed_solution(disc, viscosity, local_center, preconditioned, start)

        return shape_solution(solved_near_origin(self.surface, None, local_solve))


@dataclass(frozen=True)
class MirroredShape:
    """One shape of a swimmer with deforming parts that coordinate-plane mirrors map onto itself
    (``group``, :func:`bem.symmetry.mirror_group`), as a picklable task for
    :func:`bem.batch.solve_shapes`: solved directly in the group's blocks
    (:func:`bem.symmetry.mirrored_solve`: the rows of one element per orbit assembled, m LUs of
    about 3N/m unknowns), without a preconditioner.  Should the assembled rows not commute with
    the group, the whole matrix is assembled and LU-solved (method "lu").  The deforming sphere
    (1280 elements; four blocks of about 1000 unknowns, eight of about 520 at t = 0) solves its
    nine shapes in one process in about 0.12 to 0.15 s a shape, against 0.32 to 0.57 s a shape
    preconditioned by the central shape's factor, after 0.85 s for that factor's assembly and LU."""

    surface: Surface
    group: MirrorGroup

    def __call__(self, viscosity: float) -> ShapeSolution:
        def local_solve(local: Surface, local_center: np.ndarray | None) -> TowedSolution:
            start = time.perf_counter()
            disc = discretise(local, singular=False)  # the representatives' rows compute their own

            def solve(rhs: np.ndarray) -> tuple[np.ndarray, linalg.SolveInfo, float]:
                terms = deflation(disc)
                out = mirrored_solve(disc, self.group, terms, rhs)
                if out is not None:
                    return out
                operator = DenseOperator(discretise(local), terms, "lu")
                return (*operator.solve(rhs), operator.assembly_seconds)

            return towed_solution(disc, viscosity, local_center, solve, start)

        return shape_solution(solved_near_origin(self.surface, None, local_solve))
