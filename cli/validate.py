"""``bem validate [CASE ...] [--quick | --full] [--out DIR]``.

Runs the paper's cases with the BEM and sets each against the printed closed
form, ERRATA's corrected form and the reduced model (validation/<case>.py):
one table per case with the relative differences, the observed convergence
rate in eps and a verdict that states every disagreement.  Without CASE all
cases run.  ``--quick`` (default) is coarse (320 elements per sphere, 16
samples per period, 600 elements per scallop arm at lambda = 10).  ``--full``
is finer (1280 elements per sphere, 32 samples, 800 elements per arm at
lambda = 10, longer sweeps) and shows progress.  The report's header gives
the wall time of the run.  Every towed
solve is cached under ``DIR/cache`` (a temporary
directory without --out): rerunning after an interruption reuses them.
``--out DIR`` writes ``DIR/report.md`` and PNG figures.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from cli import checks
from validation.presets import CASE_NAMES, EXPECTED_POWER, PRESETS
from validation.report import Table, markdown, verdicts, write_report
from cli.records import json_text

if TYPE_CHECKING:
    from validation import bem_cases

def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("validate", help="BEM against the paper's closed forms",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("cases", nargs="*", metavar="CASE",
                   help=f"cases to run (default all): {', '.join(CASE_NAMES)}")
    level = p.add_mutually_exclusive_group()
    level.add_argument("--quick", action="store_true", help="coarse run (default)")
    level.add_argument("--full", action="store_true", help="fine run with progress, cached and resumable")
    p.add_argument("--out", metavar="DIR", help="write DIR/report.md, figures and the solve cache")
    p.add_argument("--json", action="store_true", help="print one JSON object: every case's verdicts")
    p.add_argument("--quiet", action="store_true", help="no status lines on stderr")
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    unknown = [c for c in args.cases if c not in CASE_NAMES]
    if unknown:
        print(f"bem validate: error: unknown case {', '.join(unknown)}; choose from "
              f"{', '.join(CASE_NAMES)}", file=sys.stderr)
        return 2
    try:
        checks.output_folder("--out", args.out)
    except checks.OptionError as error:
        print(f"bem validate: error: {error}", file=sys.stderr)
        return 2
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    level = "full" if args.full else "quick"
    preset = PRESETS[level]
    names = args.cases or list(CASE_NAMES)
    from bem import batch  # the solver loads here, not with the options (`bem validate --help`)
    from bem.atomic import unfinished
    from validation import bem_cases

    out = Path(args.out) if args.out is not None else None
    with tempfile.TemporaryDirectory(prefix="bem-validate-") as scratch, unfinished(scratch), \
            ExitStack() as workers:
        cache = (out / "cache") if out is not None else Path(scratch)
        start = time.perf_counter()
        run_settings = bem_cases.preset_settings(level, cache)
        if batch.free_cores() > 1:  # one pool for every case: its workers start once, not once per swimmer
            batch.compile_kernels()
            pool = workers.enter_context(batch.worker_pool(batch.free_cores()))
            run_settings = replace(run_settings, executor=pool)
        tables, pictures = [], []
        for name in names:
            say(f"bem validate: {name} ...")
            table = bem_cases.CASES[name](run_settings, **preset["sweeps"][name])
            tables.append(table)
            if not args.json:
                print(markdown(table), flush=True)
            if out is not None:
                pictures += _figures(table, run_settings, preset, out)
        seconds = time.perf_counter() - start
    header = (f"`bem validate --{level}`: {run_settings.subdivisions} icosphere subdivisions "
              f"({20 * 4**run_settings.subdivisions} elements per sphere), {run_settings.samples} samples "
              f"per period, {run_settings.capsule_elements} elements per scallop arm at lambda = 10 "
              f"(proportional to lambda); wall time {seconds:.0f} s.")
    path = write_report(out, tables, pictures, header) if out is not None else None
    bad = sum(not ok for t in tables for ok, _ in verdicts(t))
    if args.json:
        print(json_text({"level": level, "seconds": seconds, "disagreements": bad,
                          "report": None if path is None else str(path),
                          "cases": [{"name": t.name, "title": t.title, "quantity": t.quantity,
                                     "truncation": t.truncation(),
                                     "verdicts": [{"agrees": ok, "verdict": text} for ok, text in verdicts(t)]}
                                    for t in tables]}))
    elif path is not None:
        print(f"report -> {path}")
    say(f"bem validate: {len(tables)} cases in {seconds:.0f} s, {bad} disagreement(s) reported above")
    return 0


def _figures(table: Table, settings: bem_cases.Settings, preset: dict, out: Path) -> list[Path]:
    """The PNGs of one case (none for cases without a figure)."""
    from validation import bem_cases, figures  # matplotlib on first use
    name = table.name
    if name in EXPECTED_POWER:
        paths = [figures.slope_against_eps(table, EXPECTED_POWER[name], out / f"{name}-slope.png")]
        if name == "two-spheres":
            re_ps, nets, slope = bem_cases.linear_range(settings, preset["re_ps"])
            paths.append(figures.net_against_re_p(re_ps, nets, slope, out / "two-spheres-re_p.png"))
        return paths
    if name == "scallop-angles":
        sweep = preset["sweeps"][name]
        sweeps = bem_cases.angle_sweeps(table, sweep["lams"], sweep["theta0s_deg"])
        return [figures.scallop_angle(sweeps, sweep["theta0s_deg"], table.title, out / "scallop-angles.png")]
    if name == "deformed-drag":
        return [figures.drag_against_eps(table, out / "deformed-drag.png")]
    if name == "cylinders":
        return [figures.cylinder_ratios(table, preset["sweeps"][name]["lams"], out / "cylinders.png")]
    return []
