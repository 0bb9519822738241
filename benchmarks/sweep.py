"""Cost of a parameter sweep on the local Dask cluster, measured against the same points in one process.

    python benchmarks/sweep.py [--subdivisions 2] [--samples 8] [--points 8] [--workers N]

Two-spheres at ``points`` values of beta from 1.5 to 3 (each one period of
K samples, one towed solve per distinct shape).  In one run it measures

* the same points one after another in this process (``swim``, workers=1)
  before and again after the sweep on a fresh LocalCluster
  (``bem.sweeps.run_points``, cluster start-up included), and prints the
  speed-up over the mean of the two (this machine's speed drifts over
  minutes: bracketing cancels a steady drift);
* the scheduling overhead per point: the workers' wall time during the
  sweep not spent computing a point, ``(workers x wall - sum of the points'
  own seconds) / points``, as a share of a point's mean compute time;
* the start-up, paid once per worker: the cluster's start (processes
  spawned, packages imported) and how many points each worker process then
  ran (the workers stay warm: no start-up per point).

The machine's load (``os.getloadavg()``) is printed beside the figures.
"""
from __future__ import annotations

import argparse
import collections
import os
import time

import numpy as np

from bem.batch import free_cores
from bem.sweeps import local_client, run_points
from bem.swimming import swim
from validation.paper_swimmers import two_spheres


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subdivisions", type=int, default=2)
    parser.add_argument("--samples", type=int, default=8)
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    workers = args.workers or free_cores()
    betas = np.linspace(1.5, 3.0, args.points).tolist()

    def build(parameters: dict):
        return two_spheres(subdivisions=args.subdivisions, **parameters).swimmer

    print(f"load before: {', '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {free_cores()} cores")
    swim(build({"beta": betas[0]}), args.samples, workers=1)  # warm this process's kernels, as a worker's are
    start = time.perf_counter()
    serial = [swim(build({"beta": b}), args.samples, workers=1) for b in betas]
    before = time.perf_counter() - start

    start = time.perf_counter()
    with local_client(workers) as client:
        started = time.perf_counter()
        points = run_points(build, {"beta": betas}, args.samples, client=client)
        finished = time.perf_counter()
    sweep_seconds = time.perf_counter() - start
    again = time.perf_counter()
    for b in betas:
        swim(build({"beta": b}), args.samples, workers=1)
    after = time.perf_counter() - again
    serial_seconds = 0.5 * (before + after)  # bracketing the sweep: the machine's drift cancels to first order
    startup = started - start
    compute = sum(p.result.seconds for p in points)
    overhead = (workers * (finished - started) - compute) / len(points)
    per_worker = collections.Counter(p.workers[0] for p in points)
    for s, p in zip(serial, points):  # round-off only, as tests/test_sweep.py asserts: the workers'
        # single-threaded BLAS moves the slope by ~1e-12 of the stroke's speed (0.5) over Re_p
        a, b = s.net_velocity_per_re_p[2], p.result.net_velocity_per_re_p[2]
        assert abs(a - b) <= 1e-12 * max(abs(a), 0.5 / s.re_p), (a, b)

    elements = points[0].result.sampled.records[0].elements
    print(f"two spheres, {elements} elements, {args.samples} samples, {len(points)} points, {workers} workers")
    print(f"one process, one point after another: {before:.1f} s before the sweep, {after:.1f} s after, "
          f"mean {serial_seconds:.1f} s; sweep on the local cluster "
          f"{sweep_seconds:.1f} s (start-up included): speed-up {serial_seconds / sweep_seconds:.2f}x")
    print(f"scheduling overhead per point {overhead:.2f} s = {overhead / (compute / len(points)):.1%} of a "
          f"point's mean compute time {compute / len(points):.2f} s")
    print(f"start-up {startup:.1f} s, once per worker: {len(per_worker)} worker processes ran "
          f"{', '.join(str(n) for n in per_worker.values())} points")
    print(f"load after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
