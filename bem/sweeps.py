"""Parameter sweeps: many swimmers, one period each, on a Dask cluster.

:func:`run_points` takes a builder (a callable ``parameters -> Swimmer``)
and a grid (name -> values; the points are the product of the value lists,
the first name varying slowest) and runs :func:`bem.swimming.swim` on every
point on the workers of a ``distributed.Client``: the given one, or a
``LocalCluster`` of one single-threaded worker process per core, started
for the sweep and closed at its end.  :func:`sweep` returns the same as a
table of flat records (or a pandas DataFrame).

Unit of distribution: one parameter point, with all its K samples solved
inside one Dask worker (``workers=1``: in the worker's own process, single
threaded); points whose swimmers differ in their density alone (a sweep over
Re_p) are one task, their period sampled once and the dynamics run for each
(:func:`density_groups`, :func:`bem.swimming.swim_densities`): the towed
solves do not depend on the density.  A point is tens of towed solves of
seconds each, so scheduling costs a small fraction of it (``benchmarks/sweep.py`` measures it), only a
swimmer and its result cross the network (no traction arrays), no towed solve of a point is ever repeated on two workers, and a worker
loads the numba kernels once and stays warm for all the points it takes.
Splitting a point's shapes over workers instead would ship each shape's
traction array (N x 3 x 6) back and pay a round trip per solve, for nothing
when the grid has more points than the cluster has workers.

Faults are Dask's: the scheduler holds each point's task, and a point whose
worker dies is run again on another worker (a nanny restarts the dead one).
With ``cache_dir`` (a folder every worker can write) each point's result is
stored there when it finishes (:mod:`bem.swim_cache`, keyed by the built
swimmer as sampled), and the towed solves of every point as they finish
(:mod:`bem.batch`): a sweep started again after an interruption reads its
finished points in the calling process and sends no work for them, and the
points it does send read their finished towed solves.  A point read from
the cache is the result of the run that computed it (its ``seconds`` and
per-sample records included), with the address of the worker that computed
it and ``cached`` True.

Factors shared across points.  The rigid parts' self-block factors
(:mod:`bem.stroke_solver`) of the points to run are built in the calling
process before any point is sent, each once (:func:`shared_factors`): a
factor is keyed by its reference surface, with the scale of a similar part
factored out (:func:`bem.symmetry.similarity_match`), so every beta of a
two-sphere sweep uses the one factor of sphere a, where each worker would
have built it again.  With a writable ``cache_dir`` they are stored there
for the workers to read; without one they are sent to every worker by
Dask's own transfer (``Client.scatter``, broadcast: one copy a worker, its
memory checked first) with their checksum, which the worker checks before
it uses the factor from memory (:func:`bem.stroke_solver.handed_factors`).
Each :class:`SweepPoint` counts the factorizations made for it in this run.

Swimmers are built in the calling process, before any work is sent, so a
point the builder refuses stops the sweep before it starts.
"""
from __future__ import annotations

import itertools
import logging
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import closing, contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from bem import results
from bem.atomic import writable
from bem.batch import compile_kernels, free_cores, put_back_environment
from bem.linalg import check_fits
from bem.sampling import rigid_stroke
from bem.stroke_solver import SentFactor, ensure_factor, handed_factors, read_factor
from bem.swim_cache import read_swim, swim_key, write_swim
from bem.swimming import PERIODS, SOLVER, SwimResult, swim_densities
from bem.swimmer import Swimmer


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: its parameters, its swimmer, its result and who computed it.

    workers : addresses of the Dask workers that ran it (one: a point is not split); for a point
        read from the cache, the worker of the run that computed it.
    cached : the result was read from the cache folder, not computed in this run.
    factorizations : LU factorizations made for this point in this run: by its worker
        (``result.sampled.factorizations``) and, for the factors it shares, in the calling process
        before the sweep (:func:`shared_factors`: a factor counts at the first point that needs it);
        0 for a point read from the cache.
    """

    parameters: dict
    swimmer: Swimmer
    result: SwimResult
    workers: tuple[str, ...]
    cached: bool = False
    factorizations: int = 0


def grid_points(grid: Mapping[str, Sequence]) -> list[dict]:
    """The points of a grid (name -> values): the product of the value lists, first name slowest."""
    if not grid:
        raise ValueError("the grid names no parameter: give at least one name -> values")
    for name, values in grid.items():
        if len(values) == 0:
            raise ValueError(f"grid parameter {name!r} has no values")
    names = list(grid)
    return [dict(zip(names, combination)) for combination in itertools.product(*grid.values())]


# The local cluster runs one point at a time in each worker's one task thread.  Dask's defaults cost that
# thread time: its statistical profiler samples the thread's stack every 10 ms (a point is mostly Python,
# the time integration: 5.8 s against 4.4 s a point with it on), and its event loop wakes 50 times a
# second to watch itself (``admin.tick``) besides the system and memory monitors, each wake taking the GIL
# from the point (1200 voluntary context switches of the task thread in a 5 s point, against 130 with
# these settings: ``getrusage`` in the worker); monitoring every second still detects a blocked loop, and
# the nannies (in this process) watch the workers' memory limit once a second too.  The scheduler hands a
# worker its next point only when it is free (``worker-saturation`` 1, not Dask's 1.1, which queues a
# second point on a busy worker while another may fall idle at the end of the sweep: points take seconds,
# a hand-over milliseconds; Dask queues only a group of more than 2 tasks per worker thread submitted at
# once, hence ``client.map`` in :func:`_run_missing`).  Numba's thread pool has one thread in each worker,
# as BLAS has.  glibc's malloc keeps its own adaptive trim threshold: Dask's MALLOC_TRIM_THRESHOLD_=65536
# hands freed memory back to the kernel at once, and a point re-faults it (270 000 page faults, 0.65 s of
# kernel time in an 11 s point of 640 elements and 32 samples, against 0.2 s without).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.nanny.pre-spawn-environ.NUMBA_NUM_THREADS": 1,  # beside Dask's OMP_NUM_THREADS=1 etc.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.preload": ["bem.sweeps"],  # dask_setup: the solver loaded as the worker starts
    "bem.local-worker": True,  # read by dask_setup in the worker (a nanny hands its workers its config)
}
"""The Dask settings of the local cluster (:func:`local_client`): no profiler, monitors once a second,
one numba thread per worker, a point handed only to a free worker, the solver preloaded."""


def dask_setup(worker: object) -> None:
    """Dask's preload hook (``dask worker --preload bem.sweeps``; the local cluster sets it): the
    worker imports the solver and loads its numba kernels as it starts (:func:`bem.batch.compile_kernels`,
    from the cache), so that this start-up is paid once per worker, and not inside its first point.

    A worker of :func:`local_client` also ignores SIGINT: a Ctrl-C reaches every process of the
    terminal's process group, and stopping the sweep is the calling process's job (it closes or
    kills its cluster); a worker of a cluster of your own keeps Ctrl-C.
    """
    import dask
    if dask.config.get("bem.local-worker", False) and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    compile_kernels()


@contextmanager
def local_client(workers: int | None = None) -> Iterator:
    """A ``distributed.Client`` on a LocalCluster of this machine, closed on exit.

    workers : worker processes (default: one per core this process may use),
        each with one thread and single-threaded numerics; the cluster
        listens on 127.0.0.1 only, runs no dashboard and has the settings of
        ``LOCAL_CLUSTER_CONFIG`` (no profiler, monitors once a second, a point
        handed only to a free worker, the solver loaded as a worker starts:
        :func:`dask_setup`; on a cluster of your own, docs/guide/sweeps.md says which go
        to the workers and which to the scheduler).  Variables
        this process already sets (``OMP_NUM_THREADS``, ...) pass on to the
        workers as they are.
    """
    import dask
    from distributed import Client, LocalCluster
    n = free_cores() if workers is None else workers
    if n < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    # A nanny writes variables into this process's environment before it spawns a worker (its
    # ``pre-spawn-environ``, e.g. OMP_NUM_THREADS=1, PYTHONHASHSEED and the ``__DASK_PARENT_PID`` of
    # its process titles), which would pass on to every process started here later: put back
    # after the start, and at the end (a nanny restarting a dead worker writes them again first).
    with dask.config.set(LOCAL_CLUSTER_CONFIG):  # the scheduler and each nanny keep what they read here
        written = {*dask.config.get("distributed.nanny.pre-spawn-environ"), "PYTHONHASHSEED", "__DASK_PARENT_PID"}
        saved = {name: os.environ.get(name) for name in written}
        try:
            # no dashboard; the scheduler's own HTTP routes (health, metrics) on a free port, not on
            # 8787, where another cluster's would make Dask warn "Port 8787 is already in use"
            # the workers log at CRITICAL only: a point's failure reaches the client as its exception, and
            # a cluster closed under a worker (Ctrl-C) made one log "Exception while handling op gather"
            # with a traceback on a busy machine
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                   silence_logs=logging.CRITICAL)
        finally:
            put_back_environment(saved)
    levels: dict[str, int] = {}
    try:
        with cluster, Client(cluster) as client:
            try:
                yield client
            except BaseException:
                levels = _quiet_teardown()
                raise
    finally:
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)
        put_back_environment(saved)


def _quiet_teardown() -> dict[str, int]:
    """Silence the scheduler's and the event loop's logs for the teardown of a local cluster left by an
    exception (Ctrl-C, a failure), and return their levels to put back after it: the scheduler, in
    this process, would log the work the closing cluster cuts short (a broadcast of the factors to a
    worker already gone) as errors with their tracebacks, after the exception has its own line."""
    levels = {}
    for name in ("distributed", "asyncio"):
        levels[name] = logging.getLogger(name).level
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    return levels


def _swim_point(swimmers: tuple[Swimmer, ...], samples: int, cache_dir: str | None,
                factors: Sequence[SentFactor] = ()) -> tuple[list[SwimResult], str]:
    """Run on a Dask worker: the points of one :func:`density_groups` group, swimmers that differ in
    their density alone; one period sampled (:func:`bem.swimming.swim_densities`), all its solves in
    this worker's process, then the dynamics of each.

    Single threaded: numba here, BLAS through the nanny's default environment
    (``OMP_NUM_THREADS=1`` etc., Dask's ``distributed.nanny.pre-spawn-environ``).  ``factors``:
    the rigid parts' factors the client built and Dask brought here (checked on arrival), used from
    memory (:func:`bem.stroke_solver.handed_factors`).
    """
    import numba
    from distributed import get_worker
    numba.set_num_threads(1)
    with handed_factors(factors):
        swum = swim_densities(swimmers[0], [s.density for s in swimmers], samples, workers=1,
                              cache_dir=cache_dir, periods=PERIODS, solver=SOLVER)
    return swum, get_worker().address


def density_groups(swimmers: Sequence[Swimmer], samples: int) -> list[list[int]]:
    """The indices of ``swimmers`` grouped into swimmers that differ in their density alone (so in Re_p,
    or the density that sets it), which share their sampled period: equal :func:`bem.swim_cache.swim_key`
    with the density set to 1, that of K = 1 sample (t = 0) first and that of all ``samples`` only
    between swimmers equal at t = 0.  Groups in the order of their first index."""
    def key(i: int, k: int) -> str:
        return swim_key(replace(swimmers[i], density=1.0), k, SOLVER, PERIODS)

    at_start: dict[str, list[int]] = {}
    for i in range(len(swimmers)):
        at_start.setdefault(key(i, 1), []).append(i)
    groups = []
    for members in at_start.values():
        whole: dict[str, list[int]] = {}
        for i in members:
            whole.setdefault(key(i, samples) if len(members) > 1 else "", []).append(i)
        groups.extend(whole.values())
    return sorted(groups)


def shared_factors(swimmers: Sequence[Swimmer], folder: str | Path, copies: int = 0) -> list[int]:
    """Build in this process, once each, the rigid parts' factors of ``swimmers`` that the recycled
    solver reads (:func:`bem.sampling.rigid_stroke`, :func:`bem.stroke_solver.ensure_factor`) into
    ``folder``, unless they are there already.  Before any is built, each swimmer's memory is
    checked (:meth:`bem.stroke_solver.RigidStroke.check_memory`; a stroke with hierarchical self blocks,
    which are not shared, is refused: :meth:`bem.stroke_solver.RigidStroke.check_shared`), and with ``copies`` > 0 that of
    the factors held once here and, as they arrive, twice in each of ``copies`` processes they are
    sent to (the message and the aligned copy, :class:`bem.stroke_solver.SentFactor`;
    :func:`bem.linalg.check_fits`).  Returns per swimmer the factorizations made here for it (a
    factor counts at the first swimmer that needs it)."""
    strokes = [rigid_stroke(swimmer) if SOLVER == "recycled" else None for swimmer in swimmers]
    distinct: dict[str, int] = {}  # key -> elements of its reference surface
    for swimmer, stroke in zip(swimmers, strokes):
        if stroke is not None:
            stroke.check_memory(swimmer.parts)
            stroke.check_shared()
            distinct.update((key, r.n_elements) for key, r in zip(stroke.keys, stroke.references))
    if copies > 0 and distinct:
        largest = max(distinct.values())
        check_fits(f"{len(distinct)} rigid-part factor(s) of up to {largest} elements, sent to {copies} "
                   "Dask worker(s)", (2 * copies + 1) * sum(8 * (3 * n) ** 2 for n in distinct.values()),
                   lambda fraction: "give a cache folder (bem sweep --cache DIR) for the workers to read "
                   "the factors from, or use coarser part meshes")
    made, seen = [], set()
    for stroke in strokes:
        count = 0
        if stroke is not None:
            for key, reference in zip(stroke.keys, stroke.references):
                if key not in seen:
                    seen.add(key)
                    count += ensure_factor(reference, folder)
        made.append(count)
    return made


def run_points(builder: Callable[[dict], Swimmer], grid: Mapping[str, Sequence], samples: int = 32,
               client=None, workers: int | None = None, cache_dir: str | Path | None = None,
               progress: bool = False) -> list[SweepPoint]:
    """Swim every point of ``grid`` on a Dask cluster; the points in grid order.

    builder : ``parameters -> Swimmer``, called here for every point first
        (a ValueError it raises stops the sweep before any work).
    samples : K samples per period of each point.
    client : an existing ``distributed.Client``; default a local cluster of
        ``workers`` processes (see :func:`local_client`) for this call.
    workers : local worker processes (only without ``client``).
    cache_dir : cache of finished points (:mod:`bem.swim_cache`, read and
        written here), of the rigid parts' factors and of towed solutions
        (:func:`bem.batch.solve_shapes`, on the workers); on a cluster of
        several machines a folder all of them and this process share.  Points
        found there are not run.  The rigid parts' factors of the points to run
        are built here first, each once (:func:`shared_factors`): into the cache
        when it is writable, where the workers read them; else into a
        temporary folder, from which they are sent to every worker by Dask
        (``Client.scatter``, broadcast) and used there from memory.
    progress : a progress bar over points on stderr.
    """
    if client is not None and workers is not None:
        raise ValueError("give either client (an existing cluster) or workers (a local one), not both")
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if samples < 4:
        raise ValueError(f"samples must be at least 4, got {samples}")
    points = grid_points(grid)
    swimmers = [builder(point) for point in points]
    cache = None if cache_dir is None else os.fspath(Path(cache_dir).absolute())
    keys = [None if cache is None else swim_key(swimmer, samples, SOLVER, PERIODS) for swimmer in swimmers]
    done = [None if key is None else read_swim(cache, key) for key in keys]
    cached = [d is not None for d in done]
    missing = [i for i, d in enumerate(done) if d is None]
    groups = {missing[g[0]]: [missing[j] for j in g] for g in density_groups([swimmers[i] for i in missing], samples)}
    todo = {first: tuple(swimmers[i] for i in group) for first, group in groups.items()}  # run as one task each
    made = [0] * len(points)
    keep = cache is not None and writable(cache)  # a read-only cache is read, not written
    sent = None if keep or not todo else tempfile.mkdtemp(prefix="bem-sweep-factors-")  # to send by Dask
    copies = 0 if sent is None else (len(client.scheduler_info()["workers"]) if client is not None
                                     else workers or free_cores())
    bar = None
    try:
        for i, count in zip(todo, shared_factors([group[0] for group in todo.values()], cache if keep else sent,
                                                 copies)):
            made[i] = count
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=len(points), initial=len(points) - len(missing), desc="sweep", unit="point")
        with closing(_run_missing(client, workers, todo, samples, cache, sent)) as finished:
            for first, group_results, address in finished:
                for i, result in zip(groups[first], group_results):
                    if keep:
                        write_swim(cache, keys[i], result, address)
                    done[i] = (result, address)
                    if bar is not None:
                        bar.update()
    finally:
        if bar is not None:
            bar.close()
        if sent is not None:
            shutil.rmtree(sent)
    return [SweepPoint(point, swimmer, result, (address,), from_cache,
                       0 if from_cache else result.sampled.factorizations + before)
            for point, swimmer, (result, address), from_cache, before in zip(points, swimmers, done, cached, made)]


def _factors_in(folder: str) -> list[SentFactor]:
    """The factors stored in ``folder``, read into memory, to send."""
    return [SentFactor.of(key, read_factor(folder, key))
            for key in sorted(path.name.removeprefix("factor-") for path in Path(folder).glob("factor-*"))]


def _run_missing(client, workers: int | None, todo: dict[int, tuple[Swimmer, ...]], samples: int,
                 cache: str | None, factors: str | None) -> Iterator[tuple[int, list[SwimResult], str]]:
    """Run the groups of ``todo`` (index of a group's first point -> its swimmers, :func:`density_groups`)
    on ``client``, one task each, or on a local cluster of ``workers`` started only if there is anything
    to run; yield (first index, the group's results, worker) as each finishes.  The factors stored in the folder ``factors`` (if given) are sent to every worker first,
    once, and handed to each point.  Points not yet finished are cancelled when the caller stops early."""
    if not todo:
        return
    if client is None:
        with local_client(workers) as local:
            yield from _run_missing(local, None, todo, samples, cache, factors)
        return
    from distributed import as_completed
    # Dask's own transfer: one copy on every worker, which the tasks take as arguments (no copy there);
    # none is kept here
    read = _factors_in(factors) if factors is not None else []
    sent = client.scatter(read, broadcast=True, hash=False) if read else []
    del read
    # one graph: a group of tasks Dask queues on the scheduler and hands to workers as they free up.  Each
    # task carries its swimmer (0.25 MB at the default two-sphere mesh), which the scheduler holds until a
    # worker takes it: Dask's warning of a graph above 10 MB (a 40-point study: "Sending large graph ...
    # Consider loading the data with Dask directly", shown by `bem sweep` as a warning line) is raised to
    # a size the scheduler's memory does not notice
    import dask
    with dask.config.set({"distributed.admin.large-graph-warning-threshold": "1GB"}):
        futures = client.map(_swim_point, list(todo.values()), samples=samples, cache_dir=cache, factors=sent,
                             pure=False)
    index = {future.key: i for i, future in zip(todo, futures)}
    try:
        for future in as_completed(futures):
            yield (index[future.key], *future.result())
    finally:
        client.cancel([f for f in futures if not f.done()])


POINT_FIELDS = {
    "parameters": results.Field("", "the point's parameters, first, each a column under its own name in the "
                                    "flat form (a varied Re_p is the field Re_p)"),
    "workers": results.Field("", "addresses of the Dask workers that computed the point (space-separated "
                                 "in the flat form)"),
    "cached": results.Field("", "read from the cache folder, computed by those workers in an earlier run "
                                "(its seconds that run's)"),
}
"""The fields a sweep adds to each point's swimmer record (:data:`bem.results.SWIM_FIELDS`)."""


def summary(result: SwimResult) -> dict:
    """The record of one swim in its flat form (:func:`bem.results.flatten` of ``result.to_dict()``):
    ``net_velocity.x`` .. ``.z``, ``first_order.net_velocity_per_Re_p.z``, ...; ``Re_p`` None without a
    stroke; the fields and their units are :data:`bem.results.SWIM_FIELDS`."""
    return results.flatten(result.to_dict())


def point_record(point: SweepPoint) -> dict:
    """The flat record of a sweep point: its parameters, :func:`summary`'s fields, ``workers`` and
    ``cached`` (:data:`POINT_FIELDS`), the row of ``bem sweep --out`` less the command's own fields."""
    return results.flatten({"parameters": point.parameters, **point.result.to_dict(),
                            "workers": list(point.workers), "cached": point.cached})


def sweep(builder: Callable[[dict], Swimmer], grid: Mapping[str, Sequence], samples: int = 32, client=None,
          workers: int | None = None, cache_dir: str | Path | None = None, progress: bool = False,
          frame: bool = False):
    """The net motion over a parameter grid, as a table: one record per point, in grid order.

    Each record is :func:`point_record`: the point's parameters (one column each), the flat fields of
    its swim (:func:`summary`: ``net_velocity.z``, ``first_order.net_velocity_per_Re_p.z``, ...; the
    names of ``bem sweep --out``), ``workers`` (the Dask worker that ran it) and ``cached`` (read from
    ``cache_dir``, not run in this call: see :class:`SweepPoint`).  ``frame=True`` returns a
    ``pandas.DataFrame`` (pandas must be installed; :func:`bem.results.records_frame`: NaN for null
    in its numeric columns, the units and the shared Re_p, length and viscosity in ``attrs``),
    otherwise a list of dicts.  The other arguments are those of :func:`run_points`.

    Example: ``sweep(lambda p: two_spheres(**p).swimmer, {"beta": [1.5, 2, 3]})``.
    """
    if frame:
        results.optional("pandas", "frame=True")  # before the work: fails at once if pandas is missing
    points = run_points(builder, grid, samples, client, workers, cache_dir, progress)
    records = [point_record(p) for p in points]
    return results.records_frame(records, POINT_FIELDS) if frame else records
