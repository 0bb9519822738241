"""Cost of a parameter sweep on the local Dask cluster, measured against the same points in one process.

    python benchmarks/sweep.py [--subdivisions 2] [--samples 32] [--points 8] [--workers N] [--rounds 2]

Two-spheres at ``points`` values of beta from 1.5 to 3 (each one period of
K samples; 32 is ``bem sweep``'s default).  Each way of running them is a
fresh Python process started by this script and timed from its start to
its end, as a user meets it: imports, the first call's kernel loading, and
for the sweep the cluster's start-up all counted.  In one run it measures

* the same points one after another in one process (``swim``, workers=1)
  before and again after each sweep (``bem.sweeps.run_points`` on a fresh
  LocalCluster, the swimmers built before it starts, as ``bem sweep`` builds
  every point's swimmer before it starts the cluster), and prints the
  speed-up over the mean of the two (this machine's speed drifts over
  minutes: bracketing cancels a steady drift),
  for each of ``rounds`` sweeps and their median;
* the scheduling overhead per point: from Dask's task stream, a worker's gap
  between the end of one point and the start of its next (the scheduler's
  hand-over), as a share of a point's mean compute time; beside it the wait
  before each worker's first point, the idle time after its last (the last
  points' imbalance), and all the workers' wall time during the sweep not spent
  computing a point, ``(workers x wall - sum of the points' own seconds) /
  points``;
* the start-up, paid once per worker: the cluster's start (processes
  spawned, packages imported) and how many points each worker process then
  ran (the workers stay warm: no start-up per point);
* a point's own time on a worker against the same point in one process:
  the excess of each worker's first point (kernel loading, first-touch
  memory) and the relative excess of the others (two busy processes on
  the machine's cores).

The one process runs as ``bem swim --workers 1`` does: numba's parallel
kernels and BLAS may use every core (measured at 640 elements and 32
samples: 10.2 s a point with two numba threads, 10.5 s with one).

The results of both ways are compared (round-off only), and a speed-up above
the cores the sweep ran on is refused (:mod:`speedup`: the baseline was stalled).  The machine's load
(``os.getloadavg()``) is printed beside the figures.

    python benchmarks/sweep.py --study [--quick] [--subdivisions N] [--samples 32] [--workers N]

The beta x eps study of the default two-sphere point (issue 26): 8 x 5 = 40
points, beta 1.25 to 4 and eps 0.025 to 0.15 (at beta = 4 an eps above
about 0.16 makes the spheres touch, which the builder refuses), or
``--quick`` 4 x 2 = 8 points over the same ranges.  In one run it measures

* the cost of a point in LU-equivalents: the sweep on a fresh local
  cluster (a fresh process, start-up and the one factorization included,
  without a cache: the factor goes to the workers by Dask) over the points,
  against one float64 LAPACK LU of one sample's 3N x 3N matrix in this
  process (all its threads), timed before and after the rest (mean);
* the factorizations the whole sweep made, and the study of 1000 points
  extrapolated from it: its fixed part (the cluster's start-up, the
  factor's build and transfer: the sweep's time outside the points' span,
  from the first point's start to the last point's end) plus 1000 times the
  span per point, beside the measured points;
* the efficiency against the limit of this machine: the same points as two
  independent single-threaded ``bem swim`` processes at a time (the points
  taken from one queue, each lane one ``bem swim`` after another running the
  next point not yet taken, so that the lanes end together; OMP, OpenBLAS,
  MKL and numba at one thread), which read the factor from a fresh cache
  folder that a fresh process built first (the same work as the sweep's
  points; that build counted in their time), timed once before the sweep and
  once after it (the machine's speed drifts within minutes: the bracket
  cancels a steady drift): efficiency = the sweep's throughput over the mean
  of the two baselines' throughputs, beside it against each baseline and the
  same with the processes' start-ups left out (their points' own seconds
  only); the sweep's start-up once per worker, its idle worker time per
  point, and the processes' start-up per ``bem swim``.  The speed-up of the
  sweep over one such process (the two baselines' mean) is checked against
  the cores (:mod:`speedup`).
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import queue
import subprocess
import sys
import time

import numpy as np
from speedup import check_speedup


def _betas(points: int) -> list[float]:
    """``points`` equispaced beta from 1.5 to 3, the grid of the benchmark."""
    return np.linspace(1.5, 3.0, points).tolist()


def _build(subdivisions: int | None):
    """The two-sphere swimmer at a point (``subdivisions`` None: the built-in's default mesh)."""
    from validation.paper_swimmers import two_spheres
    shape = {} if subdivisions is None else {"subdivisions": subdivisions}
    return lambda parameters: two_spheres(**shape, **parameters).swimmer


def _numbers(results: list) -> dict:
    """What both ways report of their points (SwimResults, in grid order)."""
    return {"slopes": [r.net_velocity_per_re_p[2] for r in results], "stokes": [r.stokes_net_velocity[2] for r in results],
            "compute": [r.seconds for r in results]}


def _serial(args: argparse.Namespace) -> dict:
    """The points one after another in this process."""
    from bem.swimming import swim
    build = _build(args.subdivisions)
    results = [swim(build({"beta": b}), args.samples, workers=1) for b in _betas(args.points)]
    return {**_numbers(results), "elements": results[0].sampled.records[0].elements, "re_p": results[0].re_p}


def _sweep(args: argparse.Namespace) -> dict:
    """The points on a fresh local cluster: its start-up, the sweep's wall time, each point's own time,
    and when each task ran on which worker (Dask's task stream, worker clocks: this machine's), from
    the sweep's start."""
    from distributed import get_task_stream

    from bem.sweeps import grid_points, local_client, run_points
    build = _build(args.subdivisions)
    grid = _grid(args)
    swimmers = {_key(point): build(point) for point in grid_points(grid)}  # first, as `bem sweep` does
    start = time.time()
    with local_client(args.workers) as client:
        started = time.time()
        with get_task_stream(client) as stream:
            points = run_points(lambda point: swimmers[_key(point)], grid, args.samples, client=client)
        finished = time.time()
    tasks = [{"worker": task["worker"], "start": part["start"] - started, "stop": part["stop"] - started}
             for task in stream.data for part in task["startstops"] if part["action"] == "compute"]
    return {**_numbers([p.result for p in points]), "startup": started - start, "wall": finished - started,
            "worker": [p.workers[0] for p in points], "tasks": tasks,
            "factorizations": sum(p.factorizations for p in points),
            "elements": points[0].result.sampled.records[0].elements}


def _key(point: dict) -> tuple:
    return tuple(point.items())


def _grid(args: argparse.Namespace) -> dict[str, list[float]]:
    """The points of a run: ``--study``'s beta x eps grid, else ``--points`` values of beta."""
    if not getattr(args, "study", False):
        return {"beta": _betas(args.points)}
    betas, eps = (4, 2) if args.quick else (8, 5)
    return {"beta": np.linspace(1.25, 4.0, betas).tolist(), "eps": np.linspace(0.025, 0.15, eps).tolist()}


def _factor(args: argparse.Namespace) -> dict:
    """The rigid parts' factors of the study's points, built into ``args.folder`` (the cache the
    ``bem swim`` processes read)."""
    from bem.sweeps import grid_points, shared_factors
    build = _build(args.subdivisions)
    return {"factorizations": sum(shared_factors([build(p) for p in grid_points(_grid(args))], args.folder))}


def _idle(tasks: list[dict], wall: float) -> tuple[float, float, float]:
    """From the task stream: the workers' gaps between one point and their next (the scheduler's
    hand-over, summed), the mean wait before a worker's first point (the swimmers sent, and the
    first point's arguments unpickled), and the mean idle time after a worker's last point until the sweep
    ends (the last points' imbalance)."""
    by_worker = collections.defaultdict(list)
    for task in tasks:
        by_worker[task["worker"]].append((task["start"], task["stop"]))
    gaps, leads, tails = 0.0, [], []
    for intervals in by_worker.values():
        intervals.sort()
        gaps += sum(b[0] - a[1] for a, b in zip(intervals, intervals[1:]))
        leads.append(intervals[0][0])
        tails.append(wall - intervals[-1][1])
    return gaps, float(np.mean(leads)), float(np.mean(tails))


def _timed(args: argparse.Namespace, phase: str) -> tuple[float, dict]:
    """Run ``phase`` in a fresh interpreter; its wall time from start to exit, and what it printed."""
    command = [sys.executable, __file__, "--phase", phase, "--samples", str(args.samples), "--points", str(args.points)]
    for name in ("subdivisions", "workers", "folder"):
        if getattr(args, name, None) is not None:
            command += [f"--{name}", str(getattr(args, name))]
    command += [f"--{name}" for name in ("study", "quick") if getattr(args, name, False)]
    start = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.PIPE, text=True)  # its stderr (a traceback) shows
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"benchmarks/sweep.py: the {phase} run failed (exit {done.returncode}), see above")
    return seconds, json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    """Time the points one after another in a fresh process against ``bem.sweeps.run_points`` on a fresh
    local cluster, ``--rounds`` sweeps each between two serial runs; print the speed-ups and the
    scheduling overhead per point (``--phase``: run one way, in the child process)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subdivisions", type=int, default=None,
                        help="sphere mesh (default 2; with --study the built-in's default, 3)")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=2, help="sweeps, each between two serial runs")
    parser.add_argument("--study", action="store_true", help="the beta x eps study of 40 points (issue 26)")
    parser.add_argument("--quick", action="store_true", help="with --study: 8 points instead of 40")
    parser.add_argument("--phase", choices=("serial", "sweep", "factor"), help=argparse.SUPPRESS)  # in a child
    parser.add_argument("--folder", help=argparse.SUPPRESS)  # the factor phase's folder
    args = parser.parse_args()
    for name in ("rounds", "points", "samples"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    if args.quick and not args.study:
        parser.error("--quick shortens --study: give --study too")
    if args.subdivisions is None and not args.study:
        args.subdivisions = 2
    if args.phase is not None:
        print(json.dumps({"serial": _serial, "sweep": _sweep, "factor": _factor}[args.phase](args)))
        return
    (study if args.study else measure)(args)


THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
"""Set to 1 for each ``bem swim`` process of the study's baseline."""


def _swim_command(args: argparse.Namespace, point: dict, samples: int, folder: str) -> list[str]:
    """``bem swim`` of ``point`` with ``samples`` samples, one worker, its factors and solves in
    ``folder``, printing its JSON record."""
    command = [sys.executable, "-m", "cli.main", "swim", "--samples", str(samples), "--workers", "1",
               "--cache", folder, "--json", "--quiet", *(f"--{k}={v!r}" for k, v in point.items())]
    return command + (["--subdivisions", str(args.subdivisions)] if args.subdivisions is not None else [])


def _lane(args: argparse.Namespace, points: list[dict], todo: queue.SimpleQueue, folder: str, out: dict) -> None:
    """Single-threaded ``bem swim`` processes one after another, each running the next point not yet
    taken (indices of ``points`` from the shared ``todo``, so that the lanes end together as a
    user dealing out the points by their cost would have them), each reading the factor from
    ``folder``: puts (wall seconds from start to exit, its JSON record) of each point at its index
    in ``out``, or the failure at -1."""
    env = {**os.environ, **{name: "1" for name in THREADS}}
    while True:
        try:
            j = todo.get_nowait()
        except queue.Empty:
            return
        start = time.perf_counter()
        done = subprocess.run(_swim_command(args, points[j], args.samples, folder), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env)
        seconds = time.perf_counter() - start
        if done.returncode != 0:
            out[-1] = RuntimeError(f"bem swim {points[j]} failed (exit {done.returncode}): {done.stderr.strip()[-300:]}")
            return
        out[j] = (seconds, json.loads(done.stdout))


def _warm_up(args: argparse.Namespace, point: dict) -> None:
    """One ``bem swim`` of ``point`` (8 samples), untimed: in an empty numba cache it compiles the
    kernels a ``bem swim`` process needs beyond :func:`bem.batch.compile_kernels`' (the dynamics'),
    which the first points of the timed baseline would otherwise compile (a speed-up of 2.25 on 2
    cores was refused so)."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix="bem-warm-") as folder:
        done = subprocess.run(_swim_command(args, point, 8, folder), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
        if done.returncode != 0:
            sys.exit(f"benchmarks/sweep.py: the warm-up bem swim {point} failed: {done.stderr.strip()[-300:]}")


def _lu_seconds(unknowns: int) -> float:
    """One float64 LAPACK LU (scipy.linalg.lu_factor) of an ``unknowns``-square matrix, in this process
    with all its threads: its seconds."""
    import scipy.linalg as sla
    matrix = np.random.default_rng(0).standard_normal((unknowns, unknowns)) + unknowns * np.eye(unknowns)
    matrix = np.asfortranarray(matrix)
    start = time.perf_counter()
    sla.lu_factor(matrix, overwrite_a=True, check_finite=False)
    return time.perf_counter() - start


STUDY_POINTS = 1000
"""The study the benchmark extrapolates to."""


def _baseline(args: argparse.Namespace, points: list[dict], workers: int) -> dict:
    """The study's points as ``workers`` independent single-threaded ``bem swim`` processes side by
    side (each lane one process after another, taking the next point not yet taken), after a fresh
    process built the factor into a fresh cache folder that they read (the same work as the sweep's
    points): the wall time of the build and of the lanes, the records in grid order (``alone``),
    and each lane's wall and own seconds."""
    import tempfile
    import threading
    todo: queue.SimpleQueue = queue.SimpleQueue()
    for j in range(len(points)):
        todo.put(j)
    with tempfile.TemporaryDirectory(prefix="bem-study-") as folder:
        factor_seconds, built = _timed(argparse.Namespace(**{**vars(args), "folder": folder}), "factor")
        lanes: list[dict] = [{} for _ in range(workers)]
        threads = [threading.Thread(target=_lane, args=(args, points, todo, folder, lanes[i])) for i in range(workers)]
        start = time.perf_counter()
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        lanes_seconds = time.perf_counter() - start
    for lane in lanes:
        if -1 in lane:
            sys.exit(f"benchmarks/sweep.py: {lane[-1]}")
    merged = {j: record for lane in lanes for j, record in lane.items()}
    alone = [merged[j] for j in range(len(points))]
    return {"factor": factor_seconds, "factorizations": built["factorizations"], "lanes": lanes_seconds,
            "seconds": factor_seconds + lanes_seconds, "alone": alone,
            "lane_own": [sum(record["seconds"] for _, record in lane.values()) for lane in lanes],
            "lane_walls": [sum(wall for wall, _ in lane.values()) for lane in lanes],
            "lane_points": [len(lane) for lane in lanes]}


def study(args: argparse.Namespace) -> dict:
    """The ``--study`` measurement (see the module's docstring), printed; returns its figures."""
    from bem.batch import compile_kernels, free_cores
    from bem.sweeps import grid_points
    workers = free_cores() if args.workers is None else args.workers
    compile_kernels()  # untimed, as in measure()
    points = grid_points(_grid(args))
    _warm_up(args, points[0])
    print(f"load before: {', '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {free_cores()} cores")
    elements = _build(args.subdivisions)(points[0]).configuration(0.0).surface.n_elements
    lu_before = _lu_seconds(3 * elements)
    before = _baseline(args, points, workers)  # the baseline brackets the sweep: the machine drifts
    load_sweep = os.getloadavg()[0]
    sweep_seconds, sweep = _timed(args, "sweep")
    load_sweep = 0.5 * (load_sweep + os.getloadavg()[0])
    after = _baseline(args, points, workers)
    lu_after = _lu_seconds(3 * elements)
    lu = 0.5 * (lu_before + lu_after)
    for baseline in (before, after):
        for j, (_, record) in enumerate(baseline["alone"]):  # the same numbers both ways (issue 26 point 6:
            # 1e-9; the Stokes net velocity is round-off about zero: 1e-12 of the stroke's speed, as in measure())
            slope, stokes = record["first_order"]["net_velocity_per_Re_p"][2], record["stokes_net_velocity"][2]
            if abs(slope - sweep["slopes"][j]) > 1e-9 * abs(slope) or abs(stokes - sweep["stokes"][j]) > 1e-12 * 0.5:
                sys.exit(f"benchmarks/sweep.py: point {points[j]} differs between the sweep and bem swim: "
                         f"{sweep['slopes'][j]} {slope}, {sweep['stokes'][j]} {stokes}")
    n = len(points)
    # the mean of the two baselines' throughputs, n / before and n / after, is n / (their times' harmonic mean)
    harmonic = 2.0 / (1.0 / before["seconds"] + 1.0 / after["seconds"])
    # the speed-up over one such process doing every point's work one after another, each bracket's
    # own seconds averaged: at most the cores
    one = [b["factor"] + sum(b["lane_own"]) for b in (before, after)]
    check_speedup("benchmarks/sweep.py", [0.5 * sum(one) / sweep_seconds], workers)
    efficiency = harmonic / sweep_seconds  # the sweep's throughput n / sweep_seconds over the baselines' mean
    strict = 0.5 * sum(b["factor"] + max(b["lane_own"]) for b in (before, after)) / sweep_seconds
    tasks = sweep["tasks"]
    span = max(t["stop"] for t in tasks) - min(t["start"] for t in tasks)
    fixed = sweep_seconds - span
    extrapolated = fixed + STUDY_POINTS * span / n
    compute = sum(sweep["compute"])
    gaps, lead, tail = _idle(tasks, sweep["wall"])
    idle = (workers * sweep["wall"] - compute) / n
    grid = _grid(args)
    own = [record["seconds"] for b in (before, after) for _, record in b["alone"]]
    print(f"two spheres, {sweep['elements']} elements, {args.samples} samples, {n} points (beta "
          f"{grid['beta'][0]:g}..{grid['beta'][-1]:g} x {len(grid['beta'])}, eps {grid['eps'][0]:g}..{grid['eps'][-1]:g} "
          f"x {len(grid['eps'])}), local cluster of {workers} workers, no cache")
    print(f"  LU-equivalent: float64 LAPACK LU of one sample's {3 * elements} unknowns {lu:.2f} s "
          f"({lu_before:.2f} s before, {lu_after:.2f} s after)")
    print(f"  sweep {sweep_seconds:.1f} s (a fresh process, start-up included; load {load_sweep:.2f}) = "
          f"{sweep_seconds / n:.2f} s a point = {sweep_seconds / n / lu:.2f} LU-equivalents a point; "
          f"{sweep['factorizations']} factorization(s) in the whole sweep")
    print(f"  {n} points measured: {sweep_seconds:.1f} s; {STUDY_POINTS} points extrapolated: {extrapolated:.0f} s "
          f"= {extrapolated / 3600:.2f} h ({fixed:.1f} s fixed: start-up, the factor's build and transfer; then "
          f"{span / n:.2f} s a point, {span / n / lu:.2f} LU-equivalents)")
    print(f"  baseline, timed before and after the sweep: {workers} single-threaded bem swim processes side by "
          f"side, each taking the next point (they ran {'+'.join(map(str, before['lane_points']))} and "
          f"{'+'.join(map(str, after['lane_points']))} points), after a fresh process built the factor "
          f"({before['factor']:.1f} s and {after['factor']:.1f} s, {before['factorizations']} factorization(s)): "
          f"{before['seconds']:.1f} s before, {after['seconds']:.1f} s after (drift {after['seconds'] / before['seconds']:.2f}x)")
    print(f"  efficiency of the sweep {efficiency:.2f} (its throughput over the baselines' mean; against each: "
          f"{before['seconds'] / sweep_seconds:.2f} before, {after['seconds'] / sweep_seconds:.2f} after; their "
          f"points' own seconds only, start-ups left out: {strict:.2f})")
    print(f"  a bem swim process: {np.mean(own):.2f} s a point of its own, start-up "
          f"{np.mean([(sum(b['lane_walls']) - sum(b['lane_own'])) / n for b in (before, after)]):.2f} s a process; "
          f"the lanes took {', '.join(f'{w:.1f}' for w in before['lane_walls'])} s before, "
          f"{', '.join(f'{w:.1f}' for w in after['lane_walls'])} s after")
    print(f"  sweep: start-up {sweep['startup']:.1f} s once per worker ({len(set(sweep['worker']))} workers ran "
          f"{', '.join(str(c) for c in collections.Counter(sweep['worker']).values())} points), a point's own "
          f"{compute / n:.2f} s on a worker; before a worker's first point {lead:.2f} s (the factor built and "
          f"sent), hand-over {1e3 * gaps / max(n - workers, 1):.0f} ms a point, idle after a worker's last "
          f"{tail:.2f} s; all idle worker time {idle:.2f} s a point = {idle / (compute / n):.1%}")
    print(f"load after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return {"points": n, "sweep": sweep_seconds, "lu": lu, "factorizations": sweep["factorizations"],
            "extrapolated": extrapolated, "baseline": [before["seconds"], after["seconds"]],
            "efficiency": efficiency, "strict": strict}


def measure(args: argparse.Namespace) -> dict:
    """The rounds of ``args`` (the options of this script), printed as they finish; returns the
    seconds of each serial run (``serial``, one more than the sweeps), of each sweep (``sweeps``),
    each round's speed-up over the mean of the serial runs either side of it (``speedups``), and
    the points' ``elements``."""
    from bem.batch import compile_kernels, free_cores
    workers = free_cores() if args.workers is None else args.workers
    compile_kernels()  # untimed: a fresh install's first run would otherwise compile inside the first way
    print(f"load before: {', '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {free_cores()} cores")
    serial_runs, sweeps = [], []
    for _ in range(args.rounds):  # serial, sweep, serial, sweep, ..., serial: every sweep bracketed
        if not serial_runs:
            serial_runs.append(_timed(args, "serial"))
        sweeps.append(_timed(args, "sweep"))
        serial_runs.append(_timed(args, "serial"))
    reference = serial_runs[0][1]
    scale = {"slopes": 0.5 / reference["re_p"], "stokes": 0.5}  # the stroke's speed (over Re_p for a slope)
    for _, result in serial_runs[1:] + sweeps:  # round-off only, as tests/test_sweep.py asserts: the
        # workers' single-threaded BLAS moves the slope by ~1e-12 of the stroke's speed over Re_p
        for key in ("slopes", "stokes"):
            if len(result[key]) != args.points or any(abs(a - b) > 1e-12 * max(abs(a), scale[key])
                                                      for a, b in zip(reference[key], result[key])):
                sys.exit(f"benchmarks/sweep.py: the {key} differ between runs: {reference[key]} {result[key]}")
    print(f"two spheres, {reference['elements']} elements, {args.samples} samples, {args.points} points, "
          f"{workers} workers; each way a fresh process, timed from its start to its exit")
    # bracketing each sweep by serial runs: the machine's drift cancels to first order
    speedups = [0.5 * (serial_runs[i][0] + serial_runs[i + 1][0]) / sweeps[i][0] for i in range(len(sweeps))]
    check_speedup("benchmarks/sweep.py", speedups, workers)  # before any figure is printed
    for i, (sweep_seconds, sweep) in enumerate(sweeps):
        before, after = serial_runs[i][0], serial_runs[i + 1][0]
        serial_seconds = 0.5 * (before + after)
        compute = sum(sweep["compute"])
        overhead = (workers * sweep["wall"] - compute) / args.points
        per_worker = collections.Counter(sweep["worker"])
        print(f"round {i + 1}: one process, one point after another: {before:.1f} s before the sweep, "
              f"{after:.1f} s after, mean {serial_seconds:.1f} s; sweep on the local cluster {sweep_seconds:.1f} s "
              f"(start-up included): speed-up {speedups[i]:.2f}x")
        gaps, lead, tail = _idle(sweep["tasks"], sweep["wall"])
        handover = gaps / max(args.points - len(per_worker), 1)
        print(f"  scheduling overhead per point (a worker's gap between one point and its next) "
              f"{1e3 * handover:.0f} ms = {handover / (compute / args.points):.2%} of a point's mean compute "
              f"time {compute / args.points:.2f} s; before a worker's first point {lead:.2f} s (the swimmers "
              f"sent), idle after its last {tail:.2f} s (the last points' imbalance); all "
              f"idle worker time {overhead:.2f} s a point = {overhead / (compute / args.points):.1%}")
        print(f"  start-up {sweep['startup']:.1f} s, once per worker: {len(per_worker)} worker processes ran "
              f"{', '.join(str(n) for n in per_worker.values())} points")
        # a point's own seconds against the same point in the serial runs around it; each worker's first
        # point (its lowest index: points are handed out in order) also loads the kernels
        alone = 0.5 * (np.array(serial_runs[i][1]["compute"]) + np.array(serial_runs[i + 1][1]["compute"]))
        first = {min(j for j, w in enumerate(sweep["worker"]) if w == address) for address in per_worker}
        on_worker = np.array(sweep["compute"])
        rest = [j for j in range(args.points) if j not in first]
        others = f", the others {np.mean(on_worker[rest] / alone[rest]) - 1:+.1%}" if rest else ""
        print(f"  a point's own time on a worker against in one process: first point of each worker "
              f"{np.mean([on_worker[j] - alone[j] for j in first]):+.2f} s{others}")
    print(f"speed-up over {args.rounds} rounds: median {float(np.median(speedups)):.2f}x, "
          f"range {min(speedups):.2f}x to {max(speedups):.2f}x")
    print(f"load after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return {"serial": [s for s, _ in serial_runs], "sweeps": [s for s, _ in sweeps], "speedups": speedups,
            "elements": reference["elements"], "workers": workers}


if __name__ == "__main__":
    main()
