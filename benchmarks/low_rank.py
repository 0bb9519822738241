"""One recycled sample of the two-sphere swimmer with low-rank cross blocks and with dense ones.

    python benchmarks/low_rank.py [--subdivisions 3] [--repeats 2]

Factors the two spheres once (:func:`bem.stroke_solver.ensure_factor`,
untimed), then solves the same samples (``t`` = 0.1, 0.7, 1.3) by
:func:`bem.stroke_solver.solve_sample` in this process, alternately with the
cross blocks of :func:`bem.low_rank.cross_block` (adaptive cross
approximation, ``MIN_PAIRS`` lifted to 0 so that it is used at any mesh) and
with dense ones (``MIN_PAIRS`` above any block), ``repeats`` times each way;
prints each way's best time per sample, its cross-block assembly time, the
ratio of the two ways in this run, and the largest difference in R.  The
1-minute load average is printed beside the figures.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from bem import low_rank
from bem.stroke_solver import RigidStroke, ensure_factor, solve_sample
from validation.paper_swimmers import two_spheres

TIMES = (0.1, 0.7, 1.3)


def main() -> None:
    """Solve the same recycled samples of the two spheres with low-rank and with dense cross blocks,
    ``--repeats`` times each way; print each way's best seconds a sample, their ratio and the largest
    difference in R."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--subdivisions", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    swimmer = two_spheres(subdivisions=args.subdivisions).swimmer
    stroke = RigidStroke.of(swimmer.parts)
    ways = {"low-rank": 0, "dense": 10**18}
    best = {name: np.inf for name in ways}
    assembly = {name: np.inf for name in ways}
    resistance = {}
    with tempfile.TemporaryDirectory(prefix="bem-low-rank-") as folder:
        for reference in stroke.references:
            ensure_factor(reference, folder)
        for _ in range(args.repeats):
            for name, pairs in ways.items():
                low_rank.MIN_PAIRS = pairs
                seconds, built = [], []
                for t in TIMES:
                    start = time.perf_counter()
                    sol = solve_sample(swimmer.configuration(t).surface, list(stroke.blocks(swimmer.parts, t)),
                                       folder, swimmer.viscosity)
                    seconds.append(time.perf_counter() - start)
                    built.append(sol.diagnostics.assembly_seconds)
                    resistance.setdefault(name, []).append(sol.resistance)
                best[name] = min(best[name], float(np.mean(seconds)))
                assembly[name] = min(assembly[name], float(np.mean(built)))
    elements = swimmer.configuration(0.0).surface.n_elements
    print(f"two spheres, {elements} elements, one recycled sample in one process "
          f"(load {os.getloadavg()[0]:.1f})")
    for name in ways:
        print(f"  {name}: {best[name]:.2f} s a sample (cross blocks {assembly[name]:.2f} s), best of {args.repeats}")
    print(f"  low-rank / dense: {best['low-rank'] / best['dense']:.2f}")
    a, d = np.array(resistance["low-rank"]), np.array(resistance["dense"])
    print(f"  largest difference in R: {np.abs(a - d).max() / np.abs(d).max():.1e} of its largest entry")


if __name__ == "__main__":
    main()
