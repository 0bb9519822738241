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
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import time

import numpy as np
from speedup import check_speedup


def _betas(points: int) -> list[float]:
    """``points`` equispaced beta from 1.5 to 3, the grid of the benchmark."""
    return np.linspace(1.5, 3.0, points).tolist()


def _build(subdivisions: int):
    """The sweep's builder: parameters -> the two-sphere swimmer at ``subdivisions``."""
    from validation.paper_swimmers import two_spheres
    return lambda parameters: two_spheres(subdivisions=subdivisions, **parameters).swimmer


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

    from bem.sweeps import local_client, run_points
    build = _build(args.subdivisions)
    swimmers = {beta: build({"beta": beta}) for beta in _betas(args.points)}  # first, as `bem sweep` does
    start = time.time()
    with local_client(args.workers) as client:
        started = time.time()
        with get_task_stream(client) as stream:
            points = run_points(lambda point: swimmers[point["beta"]], {"beta": list(swimmers)}, args.samples,
                                client=client)
        finished = time.time()
    tasks = [{"worker": task["worker"], "start": part["start"] - started, "stop": part["stop"] - started}
             for task in stream.data for part in task["startstops"] if part["action"] == "compute"]
    return {**_numbers([p.result for p in points]), "startup": started - start, "wall": finished - started,
            "worker": [p.workers[0] for p in points], "tasks": tasks}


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
    command = [sys.executable, __file__, "--phase", phase, "--subdivisions", str(args.subdivisions),
               "--samples", str(args.samples), "--points", str(args.points)]
    if args.workers is not None:
        command += ["--workers", str(args.workers)]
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
    parser.add_argument("--subdivisions", type=int, default=2)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=2, help="sweeps, each between two serial runs")
    parser.add_argument("--phase", choices=("serial", "sweep"), help=argparse.SUPPRESS)  # one way, in a child
    args = parser.parse_args()
    for name in ("rounds", "points", "samples"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    if args.phase is not None:
        print(json.dumps((_serial if args.phase == "serial" else _sweep)(args)))
        return
    measure(args)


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
