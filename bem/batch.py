"""Many towed solves: a process pool, a disk cache and a progress bar.

:func:`solve_shapes` takes the distinct shapes of a stroke (or of a whole
study), solves the towed problem (:func:`bem.towed.solve_towed`, R and the
tractions about the shape's volume centroid, a point near the shape however
far it is from the origin of its coordinates) on each, in parallel
single-threaded processes, and stores each result in a cache folder so that
an interrupted run resumes without recomputing.  Shapes are identified by
:func:`shape_key`; a cache entry's name also holds the viscosity, the
quadrature and solver settings and :data:`CACHE_FORMAT`, and its content a
checksum, so an entry is only ever reused for the problem it solved.

Ctrl-C (or SIGTERM turned into ``KeyboardInterrupt`` by the caller) stops
the pool at once: running workers are terminated, finished solves stay in
the cache.  Workers also exit by themselves when the process that started
them dies (they watch their parent).

Written by hand because no library pairs a process pool with a keyed,
atomically written and verified result cache of numpy arrays.
"""
from __future__ import annotations

import hashlib
import os
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from bem import linalg
from bem.atomic import atomic_path, writable
from bem.geometry import Surface
from bem.operator import QuadratureOptions, assemble_block, discretise
from bem.towed import TowedSolution, solve_towed

ShapeTask = Callable[[float], "ShapeSolution"]
"""A picklable ``viscosity -> ShapeSolution`` that solves one shape its own way; it carries the
shape it solves as its ``surface`` attribute."""

CACHE_FORMAT = 4
"""Version of the cache entries' layout and naming, and of the numbers in them; entries of other
versions are never read (4: the kernels' regime tests decide ties by a margin, :data:`bem.kernels.TIE`,
which changes the matrix of a flat regular mesh)."""

KEY_DIGITS = 11
"""Significant digits of the node coordinates that identify a shape (:func:`shape_key`)."""


@dataclass(frozen=True)
class ShapeSolution:
    """The towed solution of one shape, as the swimmer needs it.

    resistance : (6, 6) about ``center``, hydrodynamic (F, L_center) = -R V with
        ``V = (U_center, Omega)``.
    traction : (N, 3, 6) traction on each element per unit component of V.
    center : (3,) the reference point of ``resistance`` and ``traction``: the
        shape's volume centroid, in the shape's coordinates.
    seconds, assembly_seconds, solve_seconds : wall time of the solve and
        its two stages (all 0 when read from the cache).
    asymmetry : ``||R - R^T|| / ||R||`` of the solve.
    success, message : whether the linear solve reached its tolerance, and how it ended.
        Only successful solves are cached.
    method, iterations, residual : what the linear solve did (:class:`bem.linalg.SolveInfo`;
        "cache", 0 and nan when read from the cache).
    """

    resistance: np.ndarray
    traction: np.ndarray
    center: np.ndarray
    seconds: float
    assembly_seconds: float
    solve_seconds: float
    asymmetry: float
    success: bool = True
    message: str = "read from the cache"
    method: str = "cache"
    iterations: int = 0
    residual: float = float("nan")


def shape_key(surface: Surface) -> str:
    """Hash of a shape: its elements and its absolute node coordinates to :data:`KEY_DIGITS` digits.

    Coordinates are rounded on the decimal grid ``10^(e - KEY_DIGITS)`` with
    ``10^e`` the power of ten at or below the largest coordinate, so shapes
    that differ only in size or position get different keys, while the two
    visits of one shape in a reciprocal stroke (equal to rounding) share one.
    """
    largest = float(np.abs(surface.nodes).max())
    unit = 10.0 ** (np.floor(np.log10(largest)) - KEY_DIGITS) if largest > 0 else 1.0
    grid = np.round(surface.nodes / unit) + 0.0  # + 0.0 folds -0.0 into 0.0
    h = hashlib.sha1(np.float64(unit).tobytes())
    h.update(grid.tobytes())
    h.update(np.ascontiguousarray(surface.elements, dtype=np.int64).tobytes())
    return h.hexdigest()


def entry_name(key: str, viscosity: float, solver: str = "direct") -> str:
    """File name of the cache entry of shape ``key`` at ``viscosity`` under today's settings.

    solver : how the shape is solved ("direct", or the name of its :data:`ShapeTask` class).
    """
    settings = f"format {CACHE_FORMAT}; viscosity {float(viscosity)!r}; {solver_settings(solver)}"
    return hashlib.sha1(f"{key}; {settings}".encode()).hexdigest() + ".npz"


def solver_settings(solver: str) -> str:
    """Today's quadrature and linear-solver settings of a towed solve by ``solver``, as cache keys hold them."""
    return (f"{QuadratureOptions()!r}; solver {solver}, auto: LU up to {linalg.LU_MAX_UNKNOWNS} unknowns, "
            f"tolerance {linalg.TOLERANCE!r}")


def free_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def compile_kernels() -> float | None:
    """Compile every numba kernel a towed solve runs, here, before any worker starts.

    A towed solve of an octahedron (8 flat elements) and the block between
    two of them (the recycled solver's cross blocks) run each kernel once;
    numba writes the machine code to its cache, so the workers load it
    instead of each compiling it again.  Returns the seconds taken if
    anything was compiled (the first run after an install), None if every
    kernel came from the cache.
    """
    from bem import kernels
    from bem.geometry import concatenate, from_triangles
    dispatchers = [kernels.assemble_transpose, kernels.assemble_block_transpose, kernels.single_layer_at,
                   kernels.map_points, kernels.adaptive_element, kernels.new_stack]
    misses = sum(sum(d.stats.cache_misses.values()) for d in dispatchers)
    if all(d.signatures for d in dispatchers):
        return None  # already in this process
    start = time.perf_counter()
    points = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float)
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    octahedron = from_triangles(points, faces)
    solve_towed(octahedron)
    assemble_block(discretise(concatenate([octahedron, octahedron.translated(np.array([4.0, 0, 0]))])),
                   slice(0, 8), slice(8, 16))
    compiled = sum(sum(d.stats.cache_misses.values()) for d in dispatchers) > misses
    return time.perf_counter() - start if compiled else None


def process_count(workers: int | None, shapes: int) -> int:
    """How many processes :func:`solve_shapes` solves ``shapes`` shapes on: ``workers`` (default one
    per core this process may use, :func:`free_cores`), at least 1 and at most one per shape."""
    n = free_cores() if workers is None else max(1, int(workers))
    return min(n, max(shapes, 1))


def shape_solution(sol: TowedSolution) -> ShapeSolution:
    """What the swimmer keeps of a towed solution."""
    d = sol.diagnostics
    return ShapeSolution(sol.resistance, sol.traction, sol.center, sol.seconds, d.assembly_seconds, d.solve_seconds,
                         d.asymmetry, d.success, d.message, d.method, d.iterations, d.residual)


def solve_shape(shape: Surface | ShapeTask, viscosity: float) -> ShapeSolution:
    """The towed problem of one shape, R and the tractions about its volume centroid.

    shape : a surface (solved directly, :func:`bem.towed.solve_towed`) or a
        task that solves its own shape (for example
        :class:`bem.stroke_solver.RecycledShape`).
    """
    if callable(shape):
        return shape(viscosity)
    return shape_solution(solve_towed(shape, viscosity=viscosity))


def solve_shapes(surfaces: Mapping[str, Surface | ShapeTask], viscosity: float, workers: int | None = None,
                 cache_dir: str | Path | None = None, progress: bool = False,
                 executor: Executor | None = None) -> dict[str, ShapeSolution]:
    """Solve the towed problem on every shape of ``surfaces`` (key -> surface, or a
    :data:`ShapeTask` of that shape, see :func:`solve_shape`).

    workers : processes (default: one per core this process may use, each
        single-threaded; measured 1.25x faster than one process with two
        threads on two cores; 1 solves in this process with all threads).
    cache_dir : if given, each result is stored there (:func:`entry_name`)
        and reused by later runs: an interrupted run resumes without
        recomputing.  An entry that fails its checks (unreadable, wrong
        shapes, not finite, checksum) is named in a warning, recomputed and
        replaced.  A read-only folder is read: what it holds is used, the rest
        solved and not stored (a warning says how many).
    progress : print a progress bar to stderr.
    executor : run the solves there instead (any ``concurrent.futures.Executor``,
        e.g. a Dask ``Client.get_executor()`` for a cluster; its workers should
        be single-threaded); ``workers`` is then unused.
    """
    out: dict[str, ShapeSolution] = {}
    todo = {}
    cache = Path(cache_dir) if cache_dir is not None else None
    keep = cache is not None and writable(cache)
    if keep:
        cache.mkdir(parents=True, exist_ok=True)
    names = {key: entry_name(key, viscosity, _solver(shape)) for key, shape in surfaces.items()}
    for key, surface in surfaces.items():
        path = cache / names[key] if cache is not None else None
        if path is not None and path.exists():
            try:
                out[key] = _read_entry(path, _surface(surface).n_elements)
                continue
            except ValueError as corrupt:
                warnings.warn(f"cache entry {path} is corrupt ({corrupt}): recomputing and replacing it",
                              stacklevel=2)
        todo[key] = surface
    if cache is not None and not keep and todo:
        warnings.warn(f"cache folder {cache} is read-only: {len(todo)} shape(s) not in it are solved but not "
                      "stored", stacklevel=2)
    workers = process_count(workers, len(todo))
    bar = None
    if progress and todo:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="towed solves", unit="shape", leave=False)

    def store(key: str, result: ShapeSolution) -> None:
        out[key] = result
        if keep and result.success:
            _write_entry(cache / names[key], result)
        if bar is not None:
            bar.update()

    try:
        if executor is not None:
            _solve_on(executor, todo, viscosity, store)
        elif workers > 1:
            compile_kernels()  # once here, not once per worker
            try:
                _solve_in_processes(todo, viscosity, workers, store)
            except BrokenProcessPool:
                warnings.warn("parallel towed solves failed (a script that starts processes must guard its "
                              "main code with `if __name__ == '__main__':`); solving in this process instead",
                              stacklevel=3)
                workers = 1
        if executor is None and workers == 1:
            for key, surface in todo.items():
                if key not in out:
                    store(key, solve_shape(surface, viscosity))
    finally:
        if bar is not None:
            bar.close()
    return out


def _surface(shape: Surface | ShapeTask) -> Surface:
    """The surface a shape or a shape task solves (tasks carry theirs as ``surface``)."""
    return shape if isinstance(shape, Surface) else shape.surface


def _solver(shape: Surface | ShapeTask) -> str:
    return "direct" if isinstance(shape, Surface) else type(shape).__name__


def _checksum(resistance: np.ndarray, traction: np.ndarray, center: np.ndarray) -> str:
    h = hashlib.sha1(np.ascontiguousarray(resistance, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(traction, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(center, dtype=np.float64).tobytes())
    return h.hexdigest()


def _read_entry(path: Path, n_elements: int) -> ShapeSolution:
    """A cache entry, checked: ValueError naming the defect if it is not a whole, finite, matching entry."""
    try:
        with np.load(path, allow_pickle=False) as data:
            resistance, traction = np.array(data["resistance"]), np.array(data["traction"])
            center = np.array(data["center"])
            asymmetry, checksum = float(data["asymmetry"]), str(data["checksum"])
    except Exception as failure:  # any unreadable file: truncated zip, missing array, wrong dtype, ...
        raise ValueError(f"unreadable: {type(failure).__name__}") from None
    if resistance.shape != (6, 6) or traction.shape != (n_elements, 3, 6) or center.shape != (3,):
        raise ValueError(f"arrays of shape {resistance.shape}, {traction.shape} and {center.shape}, expected "
                         f"(6, 6), ({n_elements}, 3, 6) and (3,)")
    if not (np.isfinite(resistance).all() and np.isfinite(traction).all() and np.isfinite(center).all()):
        raise ValueError("values that are not finite")
    if checksum != _checksum(resistance, traction, center):
        raise ValueError("checksum mismatch")
    return ShapeSolution(resistance, traction, center, 0.0, 0.0, 0.0, asymmetry)


def _write_entry(path: Path, result: ShapeSolution) -> None:
    """Write atomically, so an interrupted run never leaves a half-written cache entry."""
    with atomic_path(path) as temporary:
        np.savez(temporary, resistance=result.resistance, traction=result.traction, center=result.center,
                 asymmetry=result.asymmetry, checksum=_checksum(result.resistance, result.traction, result.center))


def _watch_parent(parent: int) -> None:
    """Exit this worker as soon as the process that started it is gone (SIGKILL leaves no orphans)."""
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.2)


def _die_with_parent() -> None:
    """On Linux, have the kernel kill this process the moment its parent dies (``PR_SET_PDEATHSIG``):
    a worker busy in a numba loop holds the interpreter lock and cannot run :func:`_watch_parent`."""
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:  # not Linux: the watch thread alone
        return
    libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1


def _single_thread_worker(parent: int) -> None:
    """Worker set-up: one numba thread and one BLAS/OpenMP thread (set here, in the worker: the
    parent's environment is not touched, for numba refuses a changed ``NUMBA_NUM_THREADS`` in a
    process that compiles after its threads started); Ctrl-C is the parent's to handle (it terminates
    the workers); the worker ends with its parent (the kernel's death signal where there is one, else
    a watch thread)."""
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before the death signal was set
        os._exit(1)
    import numba
    import threadpoolctl
    numba.set_num_threads(1)  # the thread of the worker's tasks (ProcessPoolExecutor runs them here)
    threadpoolctl.threadpool_limits(1)  # every BLAS and OpenMP library loaded: bem.linalg loaded scipy's
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """``workers`` single-threaded processes (spawned: no inherited thread pools; their threads set
    by :func:`_single_thread_worker`, not through this process's environment) for
    :func:`solve_shapes`'s ``executor``, kept as long as the block runs: a caller with many small
    swimmers (``bem validate``) starts them once.  On any exception in the block (Ctrl-C
    included) the workers are terminated before it propagates.
    """
    pool = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_single_thread_worker,
                               initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        processes = list(getattr(pool, "_processes", {}).values())  # the executor has no public kill
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=1.0)
        raise
    else:
        pool.shutdown(wait=True)


def put_back_environment(saved: Mapping[str, str | None]) -> None:
    """Set each variable of ``saved`` in ``os.environ`` back to its value (None: not set)."""
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


def _solve_in_processes(todo: Mapping[str, Surface | ShapeTask], viscosity: float, workers: int,
                        store: Callable[[str, ShapeSolution], None]) -> None:
    """The shapes on a :func:`worker_pool` of their own; results stored as they finish."""
    with worker_pool(workers) as pool:
        _solve_on(pool, todo, viscosity, store)


def _solve_on(executor: Executor, todo: Mapping[str, Surface | ShapeTask], viscosity: float,
              store: Callable[[str, ShapeSolution], None]) -> None:
    """Submit every shape to ``executor``; store each result as it finishes."""
    futures = {executor.submit(solve_shape, surface, viscosity): key for key, surface in todo.items()}
    pending = set(futures)
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                store(futures[future], future.result())
    except BaseException:
        for future in pending:
            future.cancel()
        raise
