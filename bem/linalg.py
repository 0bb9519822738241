"""Dense linear solves with several right-hand sides, and their memory limits.

Two methods (bem/DESIGN.md section 5):

* ``"lu"``: LAPACK LU of a single-precision copy (``sgetrf``), then
  iterative refinement in double precision (residuals with the float64
  matrix), the scheme of LAPACK's ``dsgesv`` (Langou et al., "Exploiting
  the performance of 32 bit floating point arithmetic...", SC 2006).  It
  converges while ``cond(A) * 6e-8 < 1``; otherwise it falls back to a
  double-precision LU, and says so in the diagnostics.
* ``"gmres"``: restarted GMRES on all right-hand sides at once (one dense
  matrix-matrix product per iteration), left-preconditioned by the inverse
  3x3 diagonal blocks.

The threaded LU in the OpenBLAS that numpy and scipy ship crashes from
about n = 21500 on this machine (bem/DESIGN.md section 5), so ``"auto"`` keeps LU
below :data:`LU_MAX_UNKNOWNS` and uses GMRES above it.
"""
from __future__ import annotations

import os
import shutil
import threading
import warnings
from collections.abc import Callable
from contextlib import AbstractContextManager, ContextDecorator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import psutil
import scipy.linalg as sla
from scipy.linalg import lapack
import threadpoolctl
from threadpoolctl import ThreadpoolController

from bem.failures import NotConvergedWarning, ProblemTooLarge

LU_MAX_UNKNOWNS = 21000
"""Largest system (3 x elements) solved by LU; GMRES above it."""

TOLERANCE = 1e-10
"""Relative residual at which refinement and GMRES stop, unless a caller asks otherwise."""


@dataclass(frozen=True)
class SolveInfo:
    """What a solve did and how well.

    method : "lu", "lu64" (double-precision fallback), "gmres", "mirror-lu" (LUs of the
        mirror-symmetry blocks, :func:`bem.symmetry.mirrored_solve`), or "hmatrix"
        (:func:`bem.hmatrix.solve`).
    iterations : refinement steps (LU; mirror-lu: the most of any block) or GMRES iterations.
    residual : ``max_k ||A x_k - b_k|| / ||b_k||`` over right-hand sides.
    condition : LAPACK 1-norm condition estimate (LU of the whole matrix with the estimate asked
        for, else ``nan``).
    success : the residual reached the requested tolerance.
    message : one sentence on how the solve ended.
    compression : entries the operator stores / (3N)^2 (1 for a dense matrix).
    operator_bytes : bytes of the stored operator (the dense matrix, or the hierarchical
        matrix's blocks; 0 where the solver did not say).
    """

    method: str
    iterations: int
    residual: float
    condition: float
    success: bool
    message: str
    compression: float = 1.0
    operator_bytes: int = 0


class _OneBlasThread(AbstractContextManager, ContextDecorator):
    """BLAS on one thread while any thread of this process is inside (:func:`one_blas_thread`):
    the first to enter limits it, the last to leave puts back what was there.  (Each thread
    saving and restoring the limit itself left BLAS on one thread for good when two overlapped.)
    threadpoolctl lets only one thread at a time set OpenBLAS's process-wide limit (from 3.6,
    ``OpenBLASController``'s controlling thread, which its own contexts release on leaving): it
    is released here before and after each change, so whichever thread enters first or leaves
    last can make it."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inside = 0
        self._controller: ThreadpoolController | None = None
        self._limit = None

    def __enter__(self) -> None:
        with self._lock:
            if self._inside == 0:
                if self._controller is None:  # made once: threadpoolctl's lookup of the libraries takes 1.7 to 3.5 ms
                    self._controller = ThreadpoolController()
                _release_blas_control()
                self._limit = self._controller.limit(limits=1, user_api="blas")
                _release_blas_control()
            self._inside += 1

    def __exit__(self, *exc) -> None:
        with self._lock:
            self._inside -= 1
            if self._inside == 0:
                _release_blas_control()
                self._limit.restore_original_limits()
                _release_blas_control()
                self._limit = None


def _release_blas_control() -> None:
    """Let any thread set OpenBLAS's limit next, whichever thread holds it now (called under
    :class:`_OneBlasThread`'s lock; a no-op where threadpoolctl has no controlling thread)."""
    openblas = getattr(threadpoolctl, "OpenBLASController", None)
    if hasattr(openblas, "clear_controlling_thread"):
        openblas.clear_controlling_thread(force=True)


_ONE_BLAS_THREAD = _OneBlasThread()


def one_blas_thread() -> _OneBlasThread:
    """A context in which BLAS and LAPACK run on one thread (threadpoolctl), safe to enter from
    several threads at once and nested; entering costs 0.03 ms, against 1.7 to 3.5 ms for
    ``threadpoolctl.threadpool_limits``, and the solvers enter it once a sample or a cross block.
    Also a decorator (``@one_blas_thread()``): the loops of small products (the dynamics, a
    period's sampled data) run in it, since a threaded BLAS stalls such products whenever another
    process holds a core (``benchmarks/dynamics.py``)."""
    return _ONE_BLAS_THREAD


def available_memory() -> int:
    """Bytes of memory available now without swapping (``psutil.virtual_memory().available``)."""
    return int(psutil.virtual_memory().available)


def available_disk(folder: str | os.PathLike) -> int:
    """Bytes free to an ordinary user on the file system of ``folder`` (``shutil.disk_usage``); for a
    folder not made yet, that of its nearest existing parent."""
    folder = Path(folder).absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return int(shutil.disk_usage(folder).free)


MEMORY_SHARE = 0.5
"""Share of the available memory a job's estimate may take (:func:`check_fits`): the estimates
count the arrays a job holds, not the interpreter's and the libraries' own copies around them."""

DISK_SHARE = 0.9
"""Share of the free disk space a job's output may take (:func:`check_fits`)."""


def check_fits(job: str, memory: float, fix: Callable[[float], str], disk: float = 0.0,
               folder: str | os.PathLike | None = None, memory_share: float = MEMORY_SHARE) -> None:
    """Refuse, before any work, a job whose estimate does not fit this machine: the one place the
    estimates of the solver, the samples, the grids, the meshes, the frames and the sweeps are
    compared with the memory (:func:`available_memory`) and the disk (:func:`available_disk`).

    Parameters
    ----------
    job : what the estimate is of, in the plural, as the user asked for it, e.g. ``"1000000 frames of
        640 elements"``; the message starts with it (``"<job> need about ..."``).
    memory : bytes of memory the job holds at its peak.
    fix : ``fraction -> sentence``: the fix, given the fraction of the job that fits (< 1), e.g.
        ``lambda f: f"use at most about {int(f * frames)} frames"``.
    disk : bytes the job writes into ``folder`` (0: it writes nothing there).
    folder : where the job writes (needed when ``disk`` > 0).
    memory_share : share of the available memory the job may take (default :data:`MEMORY_SHARE`).

    Raises
    ------
    ProblemTooLarge
        One line: the job, the estimate, what is available, the fix.
    """
    have = available_memory()
    if memory > memory_share * have:
        raise ProblemTooLarge(f"{job} need about {_gib(memory)} of memory but "
                              f"{_gib(have)} are available: {fix(memory_share * have / memory)}")
    if disk > 0:
        if folder is None:
            raise ValueError("check_fits: a job that writes (disk > 0) needs its folder")
        free = available_disk(folder)
        if disk > DISK_SHARE * free:
            raise ProblemTooLarge(f"{job} would write about {_gib(disk)} but {_gib(free)} are free on the file "
                                  f"system of '{folder}': {fix(DISK_SHARE * free / disk)}, or write elsewhere")


def _gib(size: float) -> str:
    return f"{size / 2**30:.3g} GiB"


def choose_method(n_unknowns: int, method: str = "auto") -> str:
    """The solver for ``n_unknowns``: ``method`` itself, or for "auto" "lu" up to
    :data:`LU_MAX_UNKNOWNS` unknowns and "gmres" above."""
    if method not in ("auto", "lu", "gmres"):
        raise ValueError(f"method must be 'auto', 'lu' or 'gmres', not {method!r}")
    if method == "auto":
        return "lu" if n_unknowns <= LU_MAX_UNKNOWNS else "gmres"
    return method


def required_memory(n_unknowns: int, method: str) -> int:
    """Bytes the dense path needs: the float64 matrix, plus its float32 LU copy."""
    bytes_per_entry = 12 if method == "lu" else 8
    return bytes_per_entry * n_unknowns ** 2


def check_memory(n_elements: int, method: str = "auto") -> str:
    """Pick the method for ``n_elements`` and refuse a problem that cannot fit.

    Returns the method; raises :class:`ProblemTooLarge` with a one-line
    reason and the fix (:func:`check_fits`, 90 % of the available memory:
    the matrices are the whole of the solve's memory).
    """
    n = 3 * n_elements
    method = choose_method(n, method)
    check_fits(f"{n_elements} elements for the dense {method} solve", required_memory(n, method),
               lambda fraction: f"use a coarser mesh (at most about {int(n_elements * np.sqrt(fraction))} elements)",
               memory_share=0.9)
    return method


def solve(matrix: np.ndarray, rhs: np.ndarray, method: str = "auto",
          tol: float = TOLERANCE, max_iterations: int = 500,
          estimate_condition: bool = True) -> tuple[np.ndarray, SolveInfo]:
    """Solve ``matrix @ x = rhs`` for all columns of ``rhs``.

    matrix : (n, n) float64, Fortran order preferred (not modified).
    rhs : (n, c) float64.
    tol : relative residual at which refinement / GMRES stops.
    estimate_condition : False leaves out the LU's condition estimate (``SolveInfo.condition``
        nan): 3.4 of a 26 ms solve at 1000 unknowns.

    A solve that ends above ``tol`` (GMRES at ``max_iterations``, or a
    double-precision LU of a nearly singular matrix) warns with
    :class:`bem.failures.NotConvergedWarning` and returns
    ``SolveInfo.success = False``.
    """
    method = choose_method(matrix.shape[0], method)
    if method == "lu":
        x, info = _solve_lu(matrix, rhs, tol, estimate_condition)
    else:
        x, info = _solve_gmres(matrix, rhs, tol, max_iterations)
    if not info.success:
        warnings.warn(info.message, NotConvergedWarning, stacklevel=2)
    return x, replace(info, operator_bytes=int(matrix.nbytes))


def _info(method: str, iterations: int, residual: float, condition: float, tol: float) -> SolveInfo:
    success = residual <= tol
    what = {"lu": "single-precision LU with refinement", "lu64": "double-precision LU",
            "gmres": "GMRES"}[method]
    message = (f"{what}: relative residual {residual:.1e} after {iterations} iteration(s)"
               + ("" if success else f", above the tolerance {tol:.0e}"))
    return SolveInfo(method, iterations, residual, condition, success, message)


def product(matrix: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``matrix @ x`` for a dense (n, m) matrix and x (m,) or (m, c) with a few columns.

    Computed as ``(x^T matrix^T)^T``: for a few columns OpenBLAS's kernel for
    that orientation reads the matrix about twice as fast (3840 unknowns, six
    columns, one thread: 15 against 29 ms, for either memory order of the
    matrix; two threads: 10 against 23 ms), and an iterative solve is mostly
    these products.  The same numbers to rounding (the sums are ordered
    differently).
    """
    if x.ndim == 1:
        return matrix @ x
    return (np.ascontiguousarray(x.T) @ matrix.T).T


def _residual(matrix: np.ndarray, x: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    r = rhs - product(matrix, x)
    rel = np.linalg.norm(r, axis=0) / np.maximum(np.linalg.norm(rhs, axis=0), np.finfo(float).tiny)
    return r, float(rel.max())


def factor_lu(matrix: np.ndarray, dtype: type = np.float32, overwrite: bool = False,
              estimate_condition: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """LAPACK LU of ``matrix`` rounded to ``dtype`` (float32 or float64): ``(lu, piv, condition)``.

    lu, piv : as :func:`scipy.linalg.lu_factor` (``dtype``, Fortran order).
    condition : 1-norm condition estimate of the rounded matrix (``?gecon``; nan without
        ``estimate_condition``).
    overwrite : a Fortran-ordered ``matrix`` already in ``dtype`` becomes ``lu`` (no copy).
    """
    rounded = np.asarray(matrix, dtype=dtype, order="F") if overwrite else np.array(matrix, dtype=dtype, order="F")
    prefix = "s" if rounded.dtype == np.float32 else "d"
    anorm = float(getattr(lapack, prefix + "lange")("1", rounded)) if estimate_condition else 0.0
    lu, piv = sla.lu_factor(rounded, overwrite_a=True, check_finite=False)
    if not estimate_condition:
        return lu, piv, float("nan")
    rcond, _ = getattr(lapack, prefix + "gecon")(lu, anorm, norm="1")
    return lu, piv, 1.0 / rcond if rcond > 0 else np.inf


def solve_lu(lu: np.ndarray, piv: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``A^-1 rhs`` from :func:`factor_lu`'s factors, in their precision, returned as float64."""
    return sla.lu_solve((lu, piv), rhs.astype(lu.dtype, copy=False), check_finite=False).astype(np.float64,
                                                                                                copy=False)


def _solve_lu(matrix: np.ndarray, rhs: np.ndarray, tol: float,
              estimate_condition: bool = True) -> tuple[np.ndarray, SolveInfo]:
    lu, piv, condition = factor_lu(matrix, estimate_condition=estimate_condition)
    x = solve_lu(lu, piv, rhs)
    r, rel = _residual(matrix, x, rhs)
    steps = 0
    while rel > tol and steps < 30:
        previous = rel
        x += solve_lu(lu, piv, r)
        r, rel = _residual(matrix, x, rhs)
        steps += 1
        if rel > 0.5 * previous:
            break
    if rel <= tol:
        return x, _info("lu", steps, rel, condition, tol)
    del lu
    x = sla.solve(matrix, rhs, check_finite=False)
    _, rel = _residual(matrix, x, rhs)
    return x, _info("lu64", 0, rel, condition, tol)


def _block_jacobi(matrix: np.ndarray) -> np.ndarray:
    n = matrix.shape[0] // 3
    idx = np.arange(n)[:, None] * 3 + np.arange(3)[None, :]
    blocks = matrix[idx[:, :, None], idx[:, None, :]]
    return np.linalg.inv(blocks)


def _precondition(inv_blocks: np.ndarray, v: np.ndarray) -> np.ndarray:
    n = inv_blocks.shape[0]
    return np.einsum("iab,ibc->iac", inv_blocks, v.reshape(n, 3, -1)).reshape(v.shape)


def _solve_gmres(matrix: np.ndarray, rhs: np.ndarray, tol: float,
                 max_iterations: int) -> tuple[np.ndarray, SolveInfo]:
    """GMRES left-preconditioned by the inverse 3x3 diagonal blocks of ``matrix``."""
    inv_blocks = _block_jacobi(matrix)
    return gmres(lambda v: product(matrix, v), lambda v: _precondition(inv_blocks, v), rhs, tol, max_iterations)


def gmres(apply: Callable[[np.ndarray], np.ndarray], precondition: Callable[[np.ndarray], np.ndarray],
          rhs: np.ndarray, tol: float = 1e-10, max_iterations: int = 500,
          restart: int = 80) -> tuple[np.ndarray, SolveInfo]:
    """Left-preconditioned restarted GMRES for ``apply(x) = rhs``, all columns advanced together.

    apply, precondition : linear maps of (n, c) arrays (the matrix and an
    approximate inverse).  Each column has its own Krylov space and Givens
    rotations (Saad, *Iterative Methods for Sparse Linear Systems*, 2003,
    alg. 6.9); the columns share the products, so a dense matrix is read
    once per iteration for all of them.  Convergence is judged on the true,
    unpreconditioned residual ``max_k ||apply(x)_k - rhs_k|| / ||rhs_k||``
    at every restart.  Written by hand because scipy's GMRES takes one
    right-hand side at a time.
    """
    if restart < 1 or max_iterations < 0:
        raise ValueError(f"GMRES needs restart >= 1 and max_iterations >= 0, got {restart} and {max_iterations}")
    n, c = rhs.shape
    x = np.zeros((n, c))
    total = 0
    r_true = rhs.copy()
    rhs_norm = np.maximum(np.linalg.norm(rhs, axis=0), np.finfo(float).tiny)
    rel = float((np.linalg.norm(r_true, axis=0) / rhs_norm).max())
    r = precondition(rhs)  # the first cycle's residual, x = 0
    target = 0.1 * tol * np.linalg.norm(r, axis=0)
    while total < max_iterations and rel > tol:
        if total > 0:  # a restart: the residual of the x so far
            r = precondition(r_true)
        beta = np.linalg.norm(r, axis=0)
        basis = np.zeros((restart + 1, n, c))
        hess = np.zeros((restart + 1, restart, c))
        cos = np.zeros((restart, c))
        sin = np.zeros((restart, c))
        g = np.zeros((restart + 1, c))
        g[0] = beta
        basis[0] = r / np.where(beta > 0, beta, 1.0)
        k = 0
        while k < restart and total < max_iterations:
            w = precondition(apply(basis[k]))
            for i in range(k + 1):  # modified Gram-Schmidt, per column
                hess[i, k] = np.einsum("nc,nc->c", basis[i], w)
                w -= basis[i] * hess[i, k]
            hess[k + 1, k] = np.linalg.norm(w, axis=0)
            basis[k + 1] = w / np.where(hess[k + 1, k] > 0, hess[k + 1, k], 1.0)
            for i in range(k):  # apply the earlier rotations to the new column
                hi, hj = hess[i, k].copy(), hess[i + 1, k].copy()
                hess[i, k] = cos[i] * hi + sin[i] * hj
                hess[i + 1, k] = -sin[i] * hi + cos[i] * hj
            rho = np.hypot(hess[k, k], hess[k + 1, k])
            rho = np.where(rho > 0, rho, 1.0)
            cos[k], sin[k] = hess[k, k] / rho, hess[k + 1, k] / rho
            hess[k, k], hess[k + 1, k] = rho, 0.0
            g[k + 1] = -sin[k] * g[k]
            g[k] = cos[k] * g[k]
            k += 1
            total += 1
            if np.all(np.abs(g[k]) <= target):
                break
        y = np.zeros((k, c))
        for j in range(c):
            y[:, j] = sla.solve_triangular(hess[:k, :k, j], g[:k, j])
        x += np.einsum("knc,kc->nc", basis[:k], y)
        r_true = rhs - apply(x)
        rel = float((np.linalg.norm(r_true, axis=0) / rhs_norm).max())
    return x, _info("gmres", total, rel, float("nan"), tol)
