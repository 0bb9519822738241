"""The hierarchical-matrix towed solve: time, memory and iterations against N, and the crossover.

    python benchmarks/hmatrix.py [--quick] [--levels 4 5 6] [--ellipsoid 20480]
                                 [--crossover 2560 5120 8000 10240]

(the curved sphere of 81920 elements, level 6, needs about 14 GiB: run it alone on the machine.)

Each solve runs in its own process (``solve_towed``, the work of ``bem resistance`` after the mesh
is read, six right-hand sides): its wall time, its peak resident memory (the child's
``ru_maxrss``, the figure ``/usr/bin/time -v`` reports as its maximum resident set size), the
memory model's estimate (:func:`bem.hmatrix.required_memory`), the bytes of the stored operator
(``stored``, GiB), the GMRES iterations, the
compression (stored entries / (3N)^2) and the relative error ``||R - R_exact|| / ||R_exact||``
against the exact resistance (Stokes for the curved unit spheres of ``20 * 4**level`` elements,
Oberbeck and Edwardes for the curved (1, 0.7, 0.4) ellipsoids).  The crossover sizes are solved
both dense and hierarchical in the same run; the crossover is where the ratio of their times
passes 1 (log-linear between the bracketing sizes).  Last, the growth exponent of the
hierarchical time, a least-squares fit of log time against log N over the hierarchical rows of
each body.  ``--quick``: spheres of 1280 and 5120, crossover sizes 2560 and 5120, no ellipsoid.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

QUICK = {"levels": [3, 4], "ellipsoid": [], "crossover": [2560, 5120]}
FULL = {"levels": [4, 5, 6], "ellipsoid": [20480], "crossover": [2560, 5120, 8000, 10240]}
SEMI_AXES = (1.0, 0.7, 0.4)


def one(kind: str, size: int, method: str) -> dict:
    """One towed solve in this process: ``kind`` "sphere" (``size`` the subdivision level) or
    "ellipsoid" (``size`` elements); its figures as a dict."""
    import meshes
    from bem import hmatrix
    from bem.towed import solve_towed
    from validation.references import ellipsoid_resistance

    if kind == "sphere":
        surface, exact = meshes.sphere(1.0, size), ellipsoid_resistance((1.0, 1.0, 1.0))
    else:
        surface, exact = meshes.ellipsoid(SEMI_AXES, elements=size), ellipsoid_resistance(SEMI_AXES)
    start = time.perf_counter()
    sol = solve_towed(surface, method=method)
    seconds = time.perf_counter() - start
    d = sol.diagnostics
    return {"kind": kind, "elements": surface.n_elements, "method": d.method, "seconds": seconds,
            "iterations": d.iterations, "residual": d.residual, "compression": d.compression,
            "model_gib": hmatrix.required_memory(surface.n_elements) / 2**30,
            "stored_gib": d.operator_bytes / 2**30,
            "peak_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 2**30,
            "error": float(np.linalg.norm(sol.resistance - exact) / np.linalg.norm(exact)),
            "load": os.getloadavg()[0]}


def child(kind: str, size: int, method: str) -> dict:
    """:func:`one` in a fresh process (its peak memory is its own)."""
    out = subprocess.run([sys.executable, __file__, "--one", kind, str(size), method], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"benchmarks/hmatrix.py: {kind} {size} {method} failed: {out.stderr.strip()[-400:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def growth_exponent(rows: list[dict]) -> float:
    """Least-squares slope of log seconds against log elements."""
    return float(np.polyfit(np.log([r["elements"] for r in rows]), np.log([r["seconds"] for r in rows]), 1)[0])


def crossover(rows: list[dict]) -> str:
    """Where the hierarchical solve's time falls below the dense one's, from the sizes solved both ways."""
    pairs = []
    for h in rows:
        d = next((r for r in rows if r["method"] != "hmatrix" and r["kind"] == h["kind"]
                  and r["elements"] == h["elements"]), None)
        if h["method"] == "hmatrix" and d is not None:
            pairs.append((h["elements"], h["seconds"] / d["seconds"]))
    if not pairs:
        return "not measured"
    pairs.sort()
    ratios = ", ".join(f"{n}: {q:.2f}" for n, q in pairs)
    for (n0, q0), (n1, q1) in zip(pairs, pairs[1:]):
        if q0 >= 1 > q1:
            at = np.exp(np.log(n0) + np.log(q0) / (np.log(q0) - np.log(q1)) * (np.log(n1) - np.log(n0)))
            return f"about {at:.0f} elements (hierarchical / dense time at {ratios})"
    side = "below" if pairs[0][1] < 1 else "above"
    return f"{side} the sizes measured (hierarchical / dense time at {ratios})"


def measure(levels: list[int], ellipsoid: list[int], crossover_sizes: list[int]) -> list[dict]:
    """The rows: the spheres hierarchical, the crossover sizes dense and hierarchical, then the ellipsoids
    hierarchical."""
    child("sphere", 2, "dense")  # compile (or load) the numba kernels once, untimed
    child("sphere", 3, "hmatrix")
    cases = [("sphere", level, "hmatrix") for level in levels]
    cases += [("ellipsoid", n, m) for n in crossover_sizes for m in ("dense", "hmatrix")]
    cases += [("ellipsoid", n, "hmatrix") for n in ellipsoid if n not in crossover_sizes]
    rows = []
    for kind, size, method in cases:
        rows.append(child(kind, size, method))
        print(row_text(rows[-1]), flush=True)
    return rows


HEAD = (f"{'body':>9} {'N':>6} {'method':>7} {'seconds':>8} {'peak GiB':>8} {'model GiB':>9} {'stored':>6} {'iter':>5} "
        f"{'compr':>6} {'R error':>8} {'load':>5}")


def row_text(r: dict) -> str:
    """One line of the table."""
    model = f"{r['model_gib']:9.2f}" if r["method"] == "hmatrix" else f"{'':>9}"
    return (f"{r['kind']:>9} {r['elements']:>6} {r['method']:>7} {r['seconds']:8.1f} {r['peak_gib']:8.2f} {model} "
            f"{r['stored_gib']:6.2f} "
            f"{r['iterations']:>5} {r['compression']:6.3f} {r['error']:8.1e} {r['load']:5.1f}")


def summary(rows: list[dict]) -> list[str]:
    """The fitted growth exponents and the crossover."""
    lines = []
    for kind in ("sphere", "ellipsoid"):
        fast = [r for r in rows if r["kind"] == kind and r["method"] == "hmatrix"]
        if len(fast) >= 2:
            smallest = min(r["elements"] for r in fast)
            lines.append(f"hierarchical time ~ N^{growth_exponent(fast):.2f} over {kind}s of {smallest} "
                         f"to {max(r['elements'] for r in fast)} elements (least squares, log-log)")
    lines.append(f"crossover with the dense solve: {crossover(rows)}")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small meshes only")
    p.add_argument("--levels", type=int, nargs="*", help="sphere subdivision levels solved hierarchical")
    p.add_argument("--ellipsoid", type=int, nargs="*", help="ellipsoid element counts solved hierarchical")
    p.add_argument("--crossover", type=int, nargs="*", help="ellipsoid element counts solved both ways")
    p.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], int(args.one[1]), args.one[2])))
        return
    chosen = QUICK if args.quick else FULL
    levels = chosen["levels"] if args.levels is None else args.levels
    ellipsoid = chosen["ellipsoid"] if args.ellipsoid is None else args.ellipsoid
    sizes = chosen["crossover"] if args.crossover is None else args.crossover
    print(f"load at start {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(HEAD)
    rows = measure(levels, ellipsoid, sizes)
    print("\n".join(summary(rows)))


if __name__ == "__main__":
    main()
