"""Speed of one ``bem swim`` period, as ratios measured within one run.

For each case the script times one LAPACK float64 LU (``scipy.linalg.lu_factor``)
of the whole deflated 3N x 3N matrix of the swimmer's shape at t = 0, then
one period of :func:`bem.swimming.swim` (32 samples, default workers and solver,
no cache), then the LU again, and prints the ratio of the period to the mean
of the LUs either side of it: a figure that carries over between machines and loads far
better than seconds.  Bracketing the period cancels a steady drift of the
machine's speed (on the 2-core machine this was written on, one LU of the
scallop took 2.55 s in one run and 3.82 s in the next, a minute apart).  The
1-minute load average is printed with every figure (the machine may be
shared).

Cases: ``two-spheres`` (default, 2 x 1280 elements), ``scallop`` (lambda 20,
theta0 30 deg, 2 x 1200 elements), ``deforming-sphere`` (eps 0.1, 1280
elements; ``deforming-sphere-5120``, named in ``--cases``, at 5120); ``--large`` adds the scallop at lambda 40 with 2 x 4800 elements,
whose time and peak memory are printed (its LU would not fit: no ratio).
``--direct`` also times the direct path (every distinct shape assembled and
LU-solved) for the ratio of the two.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np
import scipy.linalg as sla

from bem.operator import assemble, discretise
from bem.single_layer import deflation
from bem.swimming import swim
from validation import paper_swimmers

CASES = {
    "two-spheres": lambda: paper_swimmers.two_spheres(),
    "scallop": lambda: paper_swimmers.scallop(theta0=np.radians(30.0), lam=20.0, elements_per_arm=1200),
    "deforming-sphere": lambda: paper_swimmers.deforming_sphere(eps=0.1),
    "deforming-sphere-5120": lambda: paper_swimmers.deforming_sphere(eps=0.1, subdivisions=4),
}
DEFAULT_CASES = ("two-spheres", "scallop", "deforming-sphere")


def _load() -> str:
    """The 1-minute load average, as the rows print it."""
    return f"load {os.getloadavg()[0]:.1f}"


def lu_seconds(builtin: paper_swimmers.Builtin) -> float:
    """Wall time of one float64 LAPACK LU of the swimmer's whole matrix at t = 0."""
    disc = discretise(builtin.swimmer.configuration(0.0).surface)
    matrix = assemble(disc, deflation=deflation(disc))
    start = time.perf_counter()
    sla.lu_factor(matrix, overwrite_a=True, check_finite=False)
    return time.perf_counter() - start


def period_seconds(builtin: paper_swimmers.Builtin, samples: int, workers: int | None, solver: str) -> tuple:
    """Wall seconds of one :func:`bem.swimming.swim` of ``builtin``, and its result."""
    start = time.perf_counter()
    result = swim(builtin.swimmer, samples=samples, workers=workers, solver=solver)
    return time.perf_counter() - start, result


def bracketed_period(builtin: paper_swimmers.Builtin, samples: int, workers: int | None, solver: str,
                     before: float) -> dict:
    """One period, then an LU of the same matrix: the period's seconds, the 1-minute load at its
    end, the LU after it, the ratio of the period to the mean of ``before`` and that LU, and the
    :class:`bem.swimming.SwimResult`."""
    seconds, result = period_seconds(builtin, samples, workers, solver)
    load = os.getloadavg()[0]
    after = lu_seconds(builtin)  # each period between two LUs
    return {"seconds": seconds, "load": load, "lu_before": before, "lu_after": after,
            "ratio": seconds / (0.5 * (before + after)), "result": result}


def main() -> None:
    """Time one period of each ``--cases`` built-in between two LUs of its matrix (``--direct``: also the
    direct path; ``--large``: the scallop at 2 x 4800 elements and its peak memory); print each period
    in LUs."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--cases", nargs="*", choices=tuple(CASES), default=DEFAULT_CASES,
                        help="cases to time (none: only --large); deforming-sphere-5120 (the same stroke at "
                             "5120 elements, where the solves outweigh the period's mesh-independent parts) "
                             "only when named")
    parser.add_argument("--direct", action="store_true", help="also time the direct path")
    parser.add_argument("--large", action="store_true", help="also run the scallop at 2 x 4800 elements")
    args = parser.parse_args()
    for name in args.cases:
        builtin = CASES[name]()
        elements = builtin.swimmer.configuration(0.0).surface.n_elements
        before = lu_seconds(builtin)
        print(f"{name}, {elements} elements: one float64 LU of the {3 * elements}-unknown matrix "
              f"{before:.2f} s ({_load()})", flush=True)
        for solver in ("recycled", "direct") if args.direct else ("recycled",):
            timed = bracketed_period(builtin, args.samples, args.workers, solver, before)
            result, after = timed["result"], timed["lu_after"]
            summary = result.sampled.solver_summary
            print(f"  {solver}: one period ({args.samples} samples, {result.sampled.distinct_shapes} distinct "
                  f"shapes) {timed['seconds']:.1f} s (load {timed['load']:.1f}), then an LU {after:.2f} s "
                  f"({_load()}): {timed['ratio']:.2f} LU (their mean {0.5 * (before + after):.2f} s); "
                  f"{summary['factorizations']} factorization(s), iterations {summary['iterations']}, worst "
                  f"residual {summary['worst_residual']:.1e}", flush=True)
            before = after
    if args.large:
        builtin = paper_swimmers.scallop(theta0=np.radians(30.0), lam=40.0, elements_per_arm=4800)
        elements = builtin.swimmer.configuration(0.0).surface.n_elements
        seconds, result = period_seconds(builtin, args.samples, args.workers, "recycled")
        peak = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        summary = result.sampled.solver_summary
        print(f"scallop lambda 40, {elements} elements: one period {seconds:.1f} s ({_load()}), peak resident "
              f"memory of one process {peak / 2**20:.2f} GiB; {summary['factorizations']} factorization(s), "
              f"iterations {summary['iterations']}, worst residual {summary['worst_residual']:.1e}; "
              f"success: {result.success}", flush=True)


if __name__ == "__main__":
    main()
