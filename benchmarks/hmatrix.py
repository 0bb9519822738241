"""The hierarchical-matrix towed solve against the dense one, each case in its own process.

    python benchmarks/hmatrix.py [--levels 3 4 5] [--ellipsoid 20480] [--dense-max 5120]

For curved unit spheres of ``20 * 4**level`` elements, and a curved (1, 0.7, 0.4) ellipsoid:
assembly and solve time, peak resident memory (the child process's ``ru_maxrss``), GMRES
iterations, compression (stored entries / (3N)^2), the memory model's estimate
(:func:`bem.hmatrix.required_memory`), and for spheres the largest error of diag R against
6 pi mu a and 8 pi mu a^3.  The dense path (LU) is timed in the same run up to ``--dense-max``
elements, and each hierarchical time is also given as a ratio to a float64 LU of a random matrix
of 3N = 3 x 1280 unknowns timed in the same run (the machine's speed drifts: compare ratios).
Last, the growth exponent of the hierarchical total time fitted over the spheres.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np
import scipy.linalg as sla

EXACT = np.array([6 * np.pi] * 3 + [8 * np.pi] * 3)


def one(kind: str, n: int, method: str) -> dict:
    """One solve in this process: its figures as a dict."""
    import meshes
    from bem import hmatrix
    from bem.towed import solve_towed

    surface = meshes.sphere(1.0, n) if kind == "sphere" else meshes.ellipsoid((1.0, 0.7, 0.4), elements=n)
    start = time.perf_counter()
    sol = solve_towed(surface, method=method)
    d = sol.diagnostics
    out = {"kind": kind, "elements": surface.n_elements, "method": d.method, "assembly": d.assembly_seconds,
           "solve": d.solve_seconds, "total": time.perf_counter() - start, "iterations": d.iterations,
           "residual": d.residual, "compression": d.compression, "operator_gib": d.operator_bytes / 2**30,
           "model_gib": hmatrix.required_memory(surface.n_elements) / 2**30,
           "peak_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 2**30}
    if kind == "sphere":
        out["error"] = float(np.abs(np.diag(sol.resistance) / EXACT - 1).max())
    return out


def child(kind: str, n: int, method: str) -> dict:
    out = subprocess.run([sys.executable, __file__, "--one", kind, str(n), method], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"benchmarks/hmatrix.py: {kind} {n} {method} failed: {out.stderr.strip()[-400:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def lu_seconds(n: int) -> float:
    a = np.asfortranarray(np.random.default_rng(0).random((n, n)) + n * np.eye(n))
    start = time.perf_counter()
    sla.lu_factor(a, overwrite_a=True, check_finite=False)
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", type=int, nargs="*", default=[3, 4, 5], help="sphere subdivision levels")
    p.add_argument("--ellipsoid", type=int, nargs="*", default=[20480], help="ellipsoid element counts")
    p.add_argument("--dense-max", type=int, default=5120, help="largest mesh also solved dense")
    p.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.one[2])))
        return
    # compile (or load) the numba kernels once, untimed: 1280 elements is the smallest sphere with far blocks
    child("sphere", 1, "dense")
    child("sphere", 3, "hmatrix")
    unit = lu_seconds(3 * 1280)
    print(f"float64 LU of 3840 unknowns: {unit:.3f} s (the unit of the ratios)")
    head = (f"{'body':>9} {'N':>6} {'method':>7} {'assembly s':>10} {'solve s':>8} {'total/LU':>9} {'iter':>5} "
            f"{'residual':>9} {'compr':>6} {'op GiB':>7} {'model GiB':>9} {'peak GiB':>8} {'R error':>9}")
    print(head)
    rows = []
    cases = [("sphere", level) for level in args.levels] + [("ellipsoid", n) for n in args.ellipsoid]
    for kind, n in cases:
        elements = 20 * 4 ** n if kind == "sphere" else n
        for method in (["dense"] if elements <= args.dense_max else []) + ["hmatrix"]:
            r = child(kind, n, method)
            rows.append(r)
            error = f"{r['error']:9.1e}" if "error" in r else f"{'':>9}"
            print(f"{kind:>9} {r['elements']:>6} {r['method']:>7} {r['assembly']:10.1f} {r['solve']:8.1f} "
                  f"{r['total'] / unit:9.0f} {r['iterations']:>5} {r['residual']:9.1e} {r['compression']:6.3f} "
                  f"{r['operator_gib']:7.2f} {r['model_gib']:9.2f} {r['peak_gib']:8.2f} {error}", flush=True)
    fast = [r for r in rows if r["kind"] == "sphere" and r["method"] == "hmatrix"]
    if len(fast) >= 2:
        slope = np.polyfit(np.log([r["elements"] for r in fast]), np.log([r["total"] for r in fast]), 1)[0]
        print(f"hierarchical total time ~ N^{slope:.2f} over spheres of {fast[0]['elements']} to "
              f"{fast[-1]['elements']} elements")
    for r in rows:
        if r["method"] != "hmatrix" and r["kind"] == "sphere":
            h = next(f for f in fast if f["elements"] == r["elements"])
            print(f"sphere {r['elements']}: hierarchical / dense total time {h['total'] / r['total']:.2f}, "
                  f"peak memory {h['peak_gib'] / r['peak_gib']:.2f}")


if __name__ == "__main__":
    main()
