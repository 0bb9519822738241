"""Speed of the towed-body solve, as ratios measured in the same run.

    python benchmarks/towed.py [--quick]

For curved unit spheres of 320, 1280 and 5120 elements: assembly, solve and
total time, the resistance error against Stokes, and the total divided by the
time LAPACK (numpy/scipy's OpenBLAS, float64 ``getrf``) takes to LU-factor a
random matrix of the same size.  Then a 2000-element (5, 1, 1) ellipsoid (all
six solves), LU against GMRES at 5120 elements, and the numba Stokeslet fill
rate against the same arithmetic in a plain Python loop.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg as sla

import meshes
from bem import kernels
from bem.operator import assemble, discretise
from bem.towed import solve_towed
from validation.references import ellipsoid_resistance

EXACT = np.array([6 * np.pi] * 3 + [8 * np.pi] * 3)


def lu_seconds(n: int) -> float:
    """Wall time of LAPACK's float64 LU of a random n x n Fortran-ordered matrix."""
    a = np.asfortranarray(np.random.default_rng(0).random((n, n)) + n * np.eye(n))
    start = time.perf_counter()
    sla.lu_factor(a, overwrite_a=True, check_finite=False)
    return time.perf_counter() - start


def sphere_row(level: int) -> dict:
    """One curved unit sphere: its elements, the solve's assembly, solve and total seconds, the
    largest relative error of diag R against Stokes, and the LU of a random 3N matrix timed after it."""
    surface = meshes.sphere(1.0, level)
    sol = solve_towed(surface)
    d = sol.diagnostics
    lu = lu_seconds(3 * surface.n_elements)
    err = float(np.abs(np.diag(sol.resistance) / EXACT - 1).max())
    return {"elements": surface.n_elements, "assembly": d.assembly_seconds, "solve": d.solve_seconds,
            "total": sol.seconds, "error": err, "lu": lu, "method": d.method}


def spheres(levels: list[int]) -> None:
    """Print the resistance of the curved unit sphere at each subdivision level in ``levels``: the
    assembly, solve and total seconds, the error against Stokes' law and the total over an LU of 3N."""
    print("curved unit sphere: resistance and its cost")
    print(f"{'elements':>9} {'assembly s':>11} {'solve s':>8} {'total s':>8} {'max rel err':>12} "
          f"{'LU(3N) s':>9} {'total/LU':>9} {'method':>7}")
    for level in levels:
        r = sphere_row(level)
        print(f"{r['elements']:9d} {r['assembly']:11.2f} {r['solve']:8.2f} {r['total']:8.2f} "
              f"{r['error']:12.2e} {r['lu']:9.2f} {r['total'] / r['lu']:9.2f} {r['method']:>7}", flush=True)


def ellipsoid() -> None:
    """Print the six solves of a (5, 1, 1) ellipsoid of 2000 elements: seconds, error and total over an LU."""
    axes = (5.0, 1.0, 1.0)
    surface = meshes.ellipsoid(axes, elements=2000)
    sol = solve_towed(surface)
    err = np.abs(np.diag(sol.resistance) / np.diag(ellipsoid_resistance(axes)) - 1).max()
    d = sol.diagnostics
    lu = lu_seconds(3 * surface.n_elements)
    print(f"\n(5,1,1) ellipsoid, 2000 elements, six solves: total {sol.seconds:.2f} s "
          f"(assembly {d.assembly_seconds:.2f}, solve {d.solve_seconds:.2f}); max rel err {err:.1e}; "
          f"LU(6000) {lu:.2f} s; total/LU {sol.seconds / lu:.2f}", flush=True)


def lu_against_gmres(level: int) -> None:
    """Print LU against GMRES on the sphere of subdivision ``level``: solve seconds, iterations, error."""
    surface = meshes.sphere(1.0, level)
    print(f"\nsolver choice at {surface.n_elements} elements:")
    for method in ("lu", "gmres"):
        sol = solve_towed(surface, method=method)
        d = sol.diagnostics
        err = np.abs(np.diag(sol.resistance) / EXACT - 1).max()
        print(f"  {method:>5}: solve {d.solve_seconds:6.2f} s ({d.iterations} iterations, residual "
              f"{d.residual:.1e}), total {sol.seconds:6.2f} s, max rel err {err:.2e}", flush=True)


def plain_far_fill(coll: np.ndarray, pts: np.ndarray, w: np.ndarray, rows: int) -> float:
    """Seconds per kernel evaluation of the far-rule fill in a plain Python loop (first ``rows`` rows)."""
    start = time.perf_counter()
    count = 0
    for i in range(rows):
        x = coll[i]
        for j in range(coll.shape[0]):
            for q in range(w.shape[1]):
                r0, r1, r2 = x[0] - pts[j, q, 0], x[1] - pts[j, q, 1], x[2] - pts[j, q, 2]
                inv = 1.0 / (r0 * r0 + r1 * r1 + r2 * r2) ** 0.5
                w1 = w[j, q] * inv
                w3 = w1 * inv * inv
                _ = (w1 + w3 * r0 * r0, w1 + w3 * r1 * r1, w1 + w3 * r2 * r2, w3 * r0 * r1, w3 * r1 * r2, w3 * r0 * r2)
                count += 1
    return (time.perf_counter() - start) / count


def kernel_rate(level: int) -> None:
    """Print the far-rule Stokeslet evaluations per second of the numba assembly at subdivision
    ``level`` against a plain Python loop, and their ratio."""
    surface = meshes.sphere(1.0, level)
    disc = discretise(surface)
    n = surface.n_elements
    assemble(disc)  # compile / load the cache outside the timing
    start = time.perf_counter()
    assemble(disc)
    seconds = time.perf_counter() - start
    far_evals = n * n * disc.far.weights.shape[1]
    numba_rate = far_evals / seconds
    plain = plain_far_fill(disc.collocation, disc.far.points, disc.far.weights, rows=4)
    print(f"\nStokeslet fill at {n} elements: numba assembly {seconds:.2f} s, "
          f"{numba_rate:.2e} far-rule kernel evaluations/s (all regimes included); plain Python loop "
          f"{1 / plain:.2e}/s; ratio {numba_rate * plain:.0f}x", flush=True)


def main() -> None:
    """Run the towed benchmarks (``--quick``: without the 5120-element cases) and print their rows."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="skip the 5120-element cases")
    args = parser.parse_args()
    spheres([2, 3] if args.quick else [2, 3, 4])
    ellipsoid()
    lu_against_gmres(3 if args.quick else 4)
    kernel_rate(3)


if __name__ == "__main__":
    main()
