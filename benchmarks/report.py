"""Run the speed benchmarks once and write their figures as one Markdown table.

    python benchmarks/report.py [--out docs/speed.md] [--quick]

Each figure is a ratio to a baseline timed in the same run, so that it carries
over between machines and loads: the towed solve of a curved sphere against one
LAPACK LU of a random matrix of its size (``benchmarks/towed.py``), one period
of ``bem swim`` against the LU of the swimmer's whole matrix timed before and
after it (``benchmarks/swim.py``), a sweep on the local Dask cluster against
the same points run one after another in one process before and after it
(``benchmarks/sweep.py``), the hierarchical-matrix towed solve of a curved
ellipsoid against the dense solve of the same mesh (``benchmarks/hmatrix.py``,
its crossover sizes), and ``bem COMMAND --help`` against a bare interpreter's
start (``benchmarks/cli_help.py``).  The page states the date,
the machine (CPU count, model, memory), its load when the run started and the
commit measured.  Re-running replaces the page.  ``--quick`` leaves out the
sweep and the scallop.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
from pathlib import Path

import psutil

import cli_help
import hmatrix as hmatrix_benchmark
import sweep as sweep_benchmark
import swim as swim_benchmark
import towed as towed_benchmark

ROOT = Path(__file__).resolve().parents[1]
SWIM_CASES = ("two-spheres", "scallop", "deforming-sphere")
SPHERE_LEVELS = (2, 3)  # 320 and 1280 elements


def cpu_model() -> str:
    """The processor's name from /proc/cpuinfo, else what the platform module says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def commit() -> str:
    """The measured commit, ``+ local changes`` when the work tree differs from it."""
    def git(*argv: str) -> str:
        """The output of ``git ARGV`` in the repository, stripped; empty if git fails."""
        done = subprocess.run(["git", "-C", str(ROOT), *argv], capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""
    head = git("rev-parse", "--short=10", "HEAD") or "unknown"
    return head + (" + local changes" if git("status", "--porcelain", "--untracked-files=no") else "")


def towed_rows() -> list[tuple]:
    """The towed solves of the curved spheres of SPHERE_LEVELS against an LU of their size."""
    rows = []
    for level in SPHERE_LEVELS:
        r = towed_benchmark.sphere_row(level)
        rows.append(("towed solve", f"curved unit sphere, {r['elements']} elements, six right-hand sides",
                     r["total"], f"LAPACK float64 LU of a random {3 * r['elements']}-square matrix", r["lu"],
                     os.getloadavg()[0]))
    return rows


def swim_rows(cases: tuple[str, ...]) -> list[tuple]:
    """One period of each built-in of ``cases`` between two LUs of its whole matrix."""
    rows = []
    for name in cases:
        builtin = swim_benchmark.CASES[name]()
        elements = builtin.swimmer.configuration(0.0).surface.n_elements
        before = swim_benchmark.lu_seconds(builtin)
        timed = swim_benchmark.bracketed_period(builtin, 32, None, "recycled", before)
        if not timed["result"].success:
            sys.exit(f"benchmarks/report.py: the {name} period did not succeed: {timed['result'].message}")
        lu = 0.5 * (timed["lu_before"] + timed["lu_after"])
        rows.append(("bem swim", f"{name}, {elements} elements: one period of 32 samples", timed["seconds"],
                     f"float64 LU of its {3 * elements}-unknown matrix (mean of before and after)", lu,
                     timed["load"]))
    return rows


def sweep_rows() -> list[tuple]:
    """One round of benchmarks/sweep.py: the sweep against the same points in one process."""
    args = argparse.Namespace(subdivisions=2, samples=32, points=8, workers=None, rounds=1, phase=None)
    measured = sweep_benchmark.measure(args)
    serial = 0.5 * (measured["serial"][0] + measured["serial"][1])
    return [("bem sweep", f"{args.points} two-sphere points of {measured['elements']} elements, {args.samples} "
                          f"samples, local cluster of {measured['workers']} workers, start-up included",
             measured["sweeps"][0], "the same points one after another in one process (mean of before and after)",
             serial, os.getloadavg()[0])]


CROSSOVER_SIZES = (2560, 5120)
"""The ellipsoids that bracket the crossover (``benchmarks/hmatrix.py`` measures the larger ones,
whose dense solves take minutes)."""


def hmatrix_rows() -> list[tuple]:
    """The hierarchical towed solve of the crossover ellipsoids against their dense solve, each in
    its own process (benchmarks/hmatrix.py)."""
    rows = []
    for n in CROSSOVER_SIZES:
        dense = hmatrix_benchmark.child("ellipsoid", n, "dense")
        fast = hmatrix_benchmark.child("ellipsoid", n, "hmatrix")
        rows.append(("hierarchical matrix", f"towed solve of a curved {hmatrix_benchmark.SEMI_AXES} ellipsoid, {n} "
                     f"elements, {fast['iterations']} GMRES iterations, peak {fast['peak_gib']:.2f} GiB",
                     fast["seconds"], f"the dense solve ({dense['method']}) of the same mesh, peak "
                     f"{dense['peak_gib']:.2f} GiB", dense["seconds"], fast["load"]))
    return rows


def help_rows(repeat: int = 5) -> list[tuple]:
    """``bem --help`` and each ``bem COMMAND --help`` against a bare interpreter start."""
    bare = cli_help.best_of([sys.executable, "-c", "pass"], repeat)
    rows = []
    for command in cli_help.COMMANDS:
        seconds = cli_help.best_of([sys.executable, "-m", "cli.main", *command, "--help"], repeat)
        rows.append(("start-up", f"`bem {' '.join(command + ['--help'])}`, best of {repeat}", seconds,
                     "`python -c pass`, best of the same number", bare, os.getloadavg()[0]))
    return rows


def page(rows: list[tuple], started: dict) -> str:
    """The Markdown page: the run's date, machine, load at start and commit, then one table row per
    figure ``(benchmark, what, seconds, baseline, baseline seconds, load after)`` with its ratio."""
    memory = psutil.virtual_memory().total / 2**30
    lines = [
        "# Speed",
        "",
        "Written by `python benchmarks/report.py`, which runs the project's speed benchmarks once",
        "and replaces this page; every figure below comes from that one run.  Each is a ratio to a",
        "baseline timed in the same run, on the same machine, minutes apart at most: seconds change",
        "with the machine and its load, the ratios far less.",
        "",
        "| date | machine | load at start (1, 5, 15 min) | commit |",
        "|---|---|---|---|",
        f"| {started['date']} | {os.cpu_count()} CPUs, {cpu_model()}, {memory:.1f} GiB | "
        f"{', '.join(f'{x:.2f}' for x in started['load'])} | `{started['commit']}` |",
        "",
        "| benchmark | what is timed | seconds | baseline | baseline seconds | ratio | load after |",
        "|---|---|---|---|---|---|---|",
    ]
    for kind, what, seconds, baseline, base, load in rows:
        lines.append(f"| {kind} | {what} | {seconds:.3g} | {baseline} | {base:.3g} | {seconds / base:.2f} "
                     f"| {load:.1f} |")
    lines += ["", "A ratio below 1 is faster than its baseline.  *Load after* is the 1-minute load average",
              f"when the figure was taken, on {os.cpu_count()} CPUs: where it is well above the CPU count, other",
              "work shared the machine and a figure and its baseline may have met different loads.  Each",
              "benchmark's own script prints more detail: `python benchmarks/towed.py`, `swim.py`, `sweep.py`,",
              "`hmatrix.py` (time and memory against N, the growth exponent, the crossover), `cli_help.py`.", ""]
    return "\n".join(lines)


def main() -> None:
    """Run every benchmark of the report in this process (``--quick``: without the sweep and the scallop)
    and write the Markdown page ``--out`` (default docs/speed.md) whole, then print it."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "speed.md", help="the page written")
    parser.add_argument("--quick", action="store_true", help="leave out the sweep and the scallop")
    args = parser.parse_args()
    if not args.out.parent.is_dir():
        parser.error(f"--out {args.out}: the folder {args.out.parent} does not exist: create it or name another")
    started = {"date": datetime.date.today().isoformat(), "load": os.getloadavg(), "commit": commit()}
    from bem.batch import compile_kernels
    compile_kernels()  # a fresh install's compilation is not a benchmark
    rows = towed_rows()
    rows += swim_rows(tuple(c for c in SWIM_CASES if not (args.quick and c == "scallop")))
    if not args.quick:
        rows += sweep_rows()
    rows += hmatrix_rows()
    rows += help_rows()
    text = page(rows, started)
    temporary = args.out.with_suffix(".tmp")
    temporary.write_text(text)
    temporary.replace(args.out)  # whole or not at all
    print(text)


if __name__ == "__main__":
    main()
