"""Cost of ``bem swim``'s dynamics phase with and without a busy process beside it, in one run.

    python benchmarks/dynamics.py [--subdivisions 1] [--samples 32] [--rounds 3]

The two-sphere stroke (Re_p 0.01) is sampled once, as ``bem swim`` samples
it (one process per core), and timed; then its dynamics phase alone, what
:func:`bem.swimming.swim` runs after the towed solves (the Stokes limit, the
first order and its sampling check, and the finite-Re_p periodic state,
:mod:`bem.dynamics`), is timed ``rounds`` times quiet and ``rounds`` times
with a second process beside it that keeps one core busy with numpy
products (another user's job), alternating quiet, busy, quiet, ...  Both
as the package runs it (the dynamics on one BLAS thread,
:func:`bem.linalg.one_blas_thread`) and, for comparison, with that limit
lifted (BLAS threaded over every core).  Printed: each time, the medians,
the ratio busy / quiet of each, and the quiet median's share of the point
(the sampling plus the dynamics; the sampling timed once, in this run).

The dynamics evaluates the sampled data's interpolant (tiny matrix products)
some ten thousand times a period; on a threaded BLAS each such product waits
for its thread on the core the other process holds, so a threaded dynamics
slows down far more than the core it loses; on one BLAS thread, with a core
left free, the ratio should stay near 1.  The 1-minute load average is
printed with the figures (on a machine already loaded by others the quiet
time is not quiet).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

SPIN = """
import numpy as np
a = np.random.default_rng(0).random((400, 400))
while True:
    a = (a @ a) / np.abs(a).sum(axis=1).max()   # kept finite
"""
"""What the busy process runs until it is stopped (on one BLAS thread: it holds one core)."""

ONE_THREAD = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


def dynamics_phase(data, re_p: float, length: float) -> float:
    """Seconds of the three solutions of :func:`bem.swimming.swim` and the check of its slope
    (:func:`bem.swimming.slope_sampling_error`, Re_p's length a = ``length``) on the sampled period ``data``."""
    from bem import dynamics
    from bem.swimming import slope_sampling_error
    start = time.perf_counter()
    dynamics.stokes_limit(data)
    slope_sampling_error(data, dynamics.first_order(data, re_p), length)
    result = dynamics.finite_inertia(data, re_p)
    seconds = time.perf_counter() - start
    if not result.success:
        sys.exit(f"benchmarks/dynamics.py: the finite-Re_p run failed ({result.message})")
    return seconds


def busy_process() -> subprocess.Popen:
    """Start the spinning process and give it a second to load numpy and fill the cores."""
    spinner = subprocess.Popen([sys.executable, "-c", SPIN], env={**os.environ, **ONE_THREAD})
    time.sleep(1.0)
    if spinner.poll() is not None:
        sys.exit(f"benchmarks/dynamics.py: the busy process exited at once (status {spinner.returncode})")
    return spinner


def main() -> None:
    """Sample the two spheres' period once, then time the dynamics phase with one BLAS thread and with
    threaded BLAS, each alone and beside a busy process, ``--rounds`` times; print each time and the medians."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subdivisions", type=int, default=1)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.rounds < 1 or args.samples < 4 or args.subdivisions < 0:
        parser.error("--rounds must be at least 1, --samples at least 4, --subdivisions at least 0")
    from bem.sampling import sample_period
    from validation.paper_swimmers import two_spheres
    swimmer = two_spheres(subdivisions=args.subdivisions, re_p=0.01).swimmer
    start = time.perf_counter()
    data = sample_period(swimmer, args.samples).samples
    sampling = time.perf_counter() - start
    length = swimmer.reference_length
    dynamics_phase(data, swimmer.re_p, length)  # untimed: the compiled mechanics loaded once
    print(f"two spheres, {args.samples} samples, Re_p {swimmer.re_p:g}; {os.cpu_count()} cores; load "
          f"{os.getloadavg()[0]:.2f}")
    from bem import linalg
    limited = (linalg._OneBlasThread.__enter__, linalg._OneBlasThread.__exit__)
    for threaded in (False, True):
        if threaded:  # the limit lifted: the dynamics as it ran on the threaded BLAS
            linalg._OneBlasThread.__enter__ = lambda self: None
            linalg._OneBlasThread.__exit__ = lambda self, *exc: None
        name = "BLAS threaded" if threaded else "one BLAS thread"
        quiet, busy = [], []
        for _ in range(args.rounds):
            quiet.append(dynamics_phase(data, swimmer.re_p, length))
            spinner = busy_process()
            try:
                busy.append(dynamics_phase(data, swimmer.re_p, length))
            finally:
                spinner.kill()
                spinner.wait()
            print(f"{name}: dynamics phase quiet {quiet[-1]:.2f} s, beside a busy process {busy[-1]:.2f} s "
                  f"(load {os.getloadavg()[0]:.2f})", flush=True)
        print(f"{name}: median quiet {statistics.median(quiet):.2f} s, busy {statistics.median(busy):.2f} s: "
              f"ratio busy / quiet {statistics.median(busy) / statistics.median(quiet):.2f}", flush=True)
        if not threaded:
            share = statistics.median(quiet) / (sampling + statistics.median(quiet))
            print(f"{name}: the dynamics phase is {share:.1%} of the point (sampling {sampling:.2f} s)", flush=True)
    linalg._OneBlasThread.__enter__, linalg._OneBlasThread.__exit__ = limited

if __name__ == "__main__":
    main()
