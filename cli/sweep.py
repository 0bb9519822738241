"""``bem sweep [SPEC.toml] [--example NAME] --vary NAME=V1,V2,... | NAME=START:STOP:N ... [--scheduler ADDRESS]``.

The net motion of a swimmer over a grid of parameters: each ``--vary`` gives
one parameter's values (a list, or N equispaced values from START to STOP
inclusive), and the grid is the product of them all, the first one varying
slowest.  A built-in varies its shape parameters by the paper's names
(``beta``, ``eps``, ``amplitude``, ``theta0`` in degrees, ``lambda``,
``gap``, ``radius``, ``slip``, ``subdivisions``, ``elements_per_arm``: those
it takes) and ``Re_p``; a time-series spec varies ``Re_p``.  The other
options fix the rest as in ``bem swim``: the scallop's hinge ``gap`` stays at
its value (default 8.14 a) while theta0 varies, unless it is varied too.

Every point gives what ``bem swim`` of it gives (K samples, one towed solve
per distinct shape; points that differ in Re_p alone share one sampled
period, run as one task), computed on a Dask cluster: by default a local one of one
single-threaded worker process per core (``--workers N`` to choose), started
for the sweep and closed at its end; with ``--scheduler tcp://HOST:PORT`` an
existing cluster (``dask scheduler``; ``dask worker tcp://HOST:PORT
--nthreads 1`` once per core, on any machine that has this package).  A
point whose worker dies is run again elsewhere; with ``--cache DIR`` (a
folder every worker and this process can write) each finished point and
each towed solve is kept in DIR, and a sweep started again reads its
finished points from DIR without sending them to a worker (the others read
their finished towed solves).

``--json`` prints ``{"points": [...], "scheduler", "workers", "seconds",
"factorizations"}``, each point the ``bem swim --json`` record with its
``parameters``, the ``workers`` that computed it and ``cached`` (true: read
from ``--cache``, computed by those workers in an earlier run, its
``seconds`` that run's); ``factorizations`` counts the LU factorizations the
whole sweep made in this run, summed over points (the rigid parts' factors
are built once for all points, :func:`bem.sweeps.shared_factors`, and read
from ``--cache`` by the workers or, without it, sent to them by Dask);
``--out`` writes one CSV row per point, the same fields flat (parameter columns
first, then ``net_velocity.x`` .. ``.z``, ``first_order.net_velocity_per_Re_p.z``,
...; docs/guide/outputs.md lists them); ``--plot`` draws
the first-order slope of the net motion against the first varied parameter,
one curve per value of the others (any file type matplotlib writes), the
parameters held fixed beneath the title; ``--log x``, ``y`` or ``xy`` draws
those axes on a log scale (``y``: the magnitude of the slope).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import CancelledError
from dataclasses import replace
from pathlib import Path

import numpy as np

from bem.atomic import atomic_path
from cli.spec import NO_STROKE, PARAMETERS, SpecError, SwimSpec, check_parameter, example_parameters
from cli import checks
from cli.swim import add_swimmer_options, check_run_options, connect, scheduler_lost, swim_spec
from cli.records import json_text

RE_P = "Re_p"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("sweep", help="net motion over a grid of parameters, on a Dask cluster",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_swimmer_options(p)
    p.add_argument("--vary", action="append", default=[], metavar="NAME=VALUES",
                   help="NAME=V1,V2,... or NAME=START:STOP:N (repeatable: the grid is the product)")
    cluster = p.add_argument_group("cluster (one of)")
    cluster.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at tcp://HOST:PORT")
    cluster.add_argument("--workers", type=int, metavar="N",
                         help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--cache", metavar="DIR", help="store and reuse each finished point and each shape's towed "
                   "solution in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar or status on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", metavar="FILE.csv", help="write one row per point")
    p.add_argument("--plot", metavar="FILE.png", help="plot the net motion's slope against the first varied parameter")
    p.add_argument("--log", choices=("x", "y", "xy"), help="log scale on these axes of --plot (y: |slope|)")
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    from distributed import KilledWorker
    from distributed.comm import CommClosedError

    from bem.failures import NumericalFailure
    from bem.sampling import check_stroke, rigid_stroke
    from bem.sweeps import grid_points, run_points
    from cli.spec import build_swimmer

    start = time.perf_counter()
    try:
        _check_options(args)
        base = swim_spec(args)
        fixed = (*(name for name in PARAMETERS if getattr(args, name) is not None),
                 *((RE_P,) if args.re_p is not None else ()))
        grid = parse_grid(args.vary, base, fixed, args.out)
        _check_log(args, grid)
        built = {}
        for point in grid_points(grid):
            spec = spec_at(base, point)
            built[_key(point)] = (spec, *build_swimmer(spec))
            try:  # each point's stroke checked here, before any is sent (a worker's refusal was a traceback)
                check_stroke(built[_key(point)][1], base.samples)
                stroke = rigid_stroke(built[_key(point)][1])
                if stroke is not None:
                    stroke.check_shared()
            except ValueError as error:
                where = ", ".join(f"{name} = {value:g}" for name, value in point.items())
                raise SpecError(f"the point {where}: {error}") from None
    except (SpecError, ValueError) as error:
        print(f"bem sweep: error: {error}", file=sys.stderr)
        return 2
    scheduler = args.scheduler or "the local cluster"
    try:
        with _client(args) as client:
            scheduler = client.scheduler.address
            workers = sorted(client.scheduler_info()["workers"])
            if not args.quiet:
                print(f"bem sweep: {base.example or base.time_series or base.mesh}: {len(built)} points x "
                      f"{base.samples} samples on {scheduler} ({len(workers)} workers) ...", file=sys.stderr,
                      flush=True)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", UserWarning)
                points = run_points(lambda point: built[_key(point)][1], grid, base.samples, client=client,
                                    cache_dir=args.cache, progress=not args.quiet)
            for warning in caught:  # a corrupt cache entry, recomputed and replaced
                print(f"bem sweep: warning: {warning.message}", file=sys.stderr)
    except SpecError as error:
        print(f"bem sweep: error: {error}", file=sys.stderr)
        return 2
    except (NumericalFailure, KilledWorker) as failure:
        print(f"bem sweep: failed: {failure}", file=sys.stderr)
        return 1
    except (CancelledError, CommClosedError):  # the scheduler stopped answering: its futures are cancelled,
        # or the factors' broadcast to the workers (bem.sweeps._run_missing) lost its connection
        print(f"bem sweep: failed: {scheduler_lost(scheduler, args.cache)}", file=sys.stderr)
        return 1
    records = [_point_record(point, *built[_key(point.parameters)], args) for point in points]
    _write_outputs(records, list(grid), args)
    seconds = time.perf_counter() - start
    factorizations = sum(point.factorizations for point in points)
    if args.json:
        print(json_text({"points": records, "scheduler": scheduler, "workers": workers, "seconds": seconds,
                         "factorizations": factorizations}))
    else:
        print(_table(records, list(grid), scheduler, workers, seconds, factorizations))
    failed = [r for r in records if not r["success"]]
    if failed:
        print(f"bem sweep: failed: {len(failed)} of {len(records)} points fell short, first "
              f"{failed[0]['parameters']}: {failed[0]['message']}", file=sys.stderr)
        return 1
    return 0


def _check_options(args: argparse.Namespace) -> None:
    """Refuse bad run options and output paths before any work."""
    if not args.vary:
        raise SpecError("nothing to sweep: give --vary NAME=V1,V2,... or --vary NAME=START:STOP:N")
    check_run_options(args)
    checks.output_file("--out", args.out, (".csv",))
    checks.output_file("--plot", args.plot, checks.plot_suffixes() if args.plot is not None else ())


SWEEP_BYTES_PER_ELEMENT = 500
"""Memory the sweep's own process holds per point and element: the point's swimmer, built before
any point runs (measured 0.39, 0.36 and 0.61 kB an element for the scallop, the two spheres and
the deforming sphere at their default meshes)."""

SWEEP_BYTES_PER_POINT = 200_000
"""Memory per point besides its swimmer: its result and record, an upper bound (a result of 8 samples
pickles to 12 kB, and grows with the samples)."""

CSV_BYTES_PER_POINT = 4000
"""Bytes of a point's ``--out`` row, an upper bound (about 60 columns of 17 significant digits)."""


def _check_log(args: argparse.Namespace, grid: dict[str, list]) -> None:
    """``--log`` needs ``--plot``, and a log x axis positive values of the first varied parameter."""
    if args.log is None:
        return
    if args.plot is None:
        raise SpecError(f"--log {args.log}: it sets the axes of --plot; give --plot FILE.png too")
    name, values = next(iter(grid.items()))
    if "x" in args.log and min(values) <= 0:
        raise SpecError(f"--log {args.log}: {name} takes the value {min(values):g} <= 0, which a log axis "
                        f"cannot show; use --log y or positive values")


def parse_grid(options: list[str], base: SwimSpec, fixed: tuple[str, ...] = (), out: str | None = None
               ) -> dict[str, list]:
    """The grid of the ``--vary`` options (name -> checked values), for the swimmer of ``base``;
    ``fixed`` names the parameters other options fix (they may not vary).  Before any value is made,
    the grid's points are checked to fit in memory, and their ``out`` CSV rows on its disk
    (:func:`bem.linalg.check_fits`).

    Raises
    ------
    SpecError
        malformed option, unknown or repeated name, empty or bad range, a value outside the
        parameter's domain (:data:`cli.spec.PARAMETERS`), a name also fixed by another option.
    ProblemTooLarge
        the grid does not fit in memory or its CSV on the disk.
    """
    from bem.linalg import check_fits

    names = (*example_parameters(base.example), RE_P) if base.example is not None else (RE_P,)
    parsed: dict[str, tuple[int, float, Callable[[], list], str]] = {}
    for option in options:
        name, sep, text = option.partition("=")
        where = f"--vary {option}"
        if not sep or not name:
            raise SpecError(f"{where}: expected NAME=V1,V2,... or NAME=START:STOP:N")
        if name not in names:
            raise SpecError(f"{where}: unknown parameter {name!r}; {base.example or 'this spec'} varies "
                            f"{', '.join(names)}")
        if name in parsed:
            raise SpecError(f"{where}: {name} is varied twice; give all its values in one --vary")
        if name == RE_P and base.mesh is not None:
            raise SpecError(f"{where}: {NO_STROKE}, and a mesh spec has no other parameter to vary")
        if name == RE_P and base.density is not None:
            raise SpecError(f"{where}: the density is fixed by --density or the spec; vary one of the two")
        if name in fixed:
            option = "--Re-p" if name == RE_P else PARAMETERS[name].option
            raise SpecError(f"{where}: {option} fixes {name} too; give one of the two")
        integer = name != RE_P and PARAMETERS[name].integer
        parsed[name] = (*_values(text, integer, where), where)
    points = math.prod(count for count, _, _, _ in parsed.values())
    elements = _largest_elements(base, parsed)
    check_fits(f"{' '.join(where for *_, where in parsed.values())}: {points} points of {elements} elements",
               points * (SWEEP_BYTES_PER_ELEMENT * elements + SWEEP_BYTES_PER_POINT),
               lambda fraction: (f"vary fewer values (at most about {int(fraction * points)} points)" if fraction * points >= 1
                                 else "one point alone does not fit: use a coarser mesh"),
               disk=0 if out is None else points * CSV_BYTES_PER_POINT,
               folder=None if out is None else Path(out).parent)
    grid: dict[str, list] = {}
    for name, (_, _, make, where) in parsed.items():
        values = make()
        for value in values:
            if name == RE_P:
                if not (math.isfinite(value) and value > 0):
                    raise SpecError(f"{where}: Re_p = {value:g} must be positive and finite (the Stokes limit "
                                    "and the first-order slope are reported at every point)")
            else:
                try:
                    check_parameter(name, value, name)
                except SpecError:
                    raise SpecError(f"{where}: {name} = {value:g} is outside its domain, "
                                    f"{PARAMETERS[name].domain}") from None
        grid[name] = values
    return grid


def _largest_elements(base: SwimSpec, parsed: dict) -> int:
    """Elements of the base's built-in at the finest resolution the grid asks for (0 for a mesh or
    time-series spec, whose files are read only when its points are built)."""
    if base.example is None:
        return 0
    from validation.paper_swimmers import element_count
    shape = {}
    for name in ("subdivisions", "elements_per_arm"):
        largest = parsed[name][1] if name in parsed else base.parameters.get(name)
        if largest is not None:
            shape[PARAMETERS[name].keyword] = int(largest)
    return element_count(base.example, **shape)


def _values(text: str, integer: bool, where: str) -> tuple[int, float, Callable[[], list]]:
    """``V1,V2,...`` or ``START:STOP:N`` (N equispaced, both ends included): the number of values,
    the largest, and a function that makes them (numbers), so that a range's size is known before
    it is made."""
    kind = "whole number" if integer else "number"

    def number(word: str):
        try:
            return int(word) if integer else float(word)
        except ValueError:
            raise SpecError(f"{where}: {word!r} is not a {kind}") from None

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise SpecError(f"{where}: a range is START:STOP:N")
        first, last = number(parts[0]), number(parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise SpecError(f"{where}: N = {parts[2]!r} must be a whole number >= 1") from None
        if count < 1 or (count == 1 and first != last):
            raise SpecError(f"{where}: N = {count} must be >= 2 (or 1 with START = STOP)")

        def make() -> list:
            values = np.linspace(first, last, count).tolist()
            if integer:
                if any(v != round(v) for v in values):
                    raise SpecError(f"{where}: the range does not fall on whole numbers")
                values = [int(round(v)) for v in values]
            return values
        return count, max(first, last), make
    words = [w for w in text.split(",")]
    if not text or any(not w.strip() for w in words):
        raise SpecError(f"{where}: an empty value; give NAME=V1,V2,...")
    values = [number(w) for w in words]
    return len(values), max(values), lambda: values


def spec_at(base: SwimSpec, point: dict) -> SwimSpec:
    """The swim spec of one grid point: ``base`` with the point's parameters and Re_p."""
    shape = {name: value for name, value in point.items() if name != RE_P}
    spec = replace(base, parameters={**base.parameters, **shape}) if shape else base
    return replace(spec, re_p=point[RE_P], density=None) if RE_P in point else spec


def _key(point: dict) -> tuple:
    return tuple(point.items())


def _client(args: argparse.Namespace):
    """The ``distributed.Client`` of the run: a new local cluster, or the one at ``--scheduler``."""
    from bem.sweeps import local_client
    return local_client(args.workers) if args.scheduler is None else connect(args.scheduler)


def _point_record(point, spec: SwimSpec, swimmer, builtin, args: argparse.Namespace) -> dict:
    from cli.swim import swim_record
    return {"parameters": point.parameters, **swim_record(point.result, spec, swimmer, builtin, args),
            "workers": list(point.workers), "cached": point.cached}


# --------------------------------------------------------------------------
# outputs


def _write_outputs(records: list[dict], varied: list[str], args: argparse.Namespace) -> None:
    """CSV then plot, each written atomically; if the plot fails the CSV of this run is removed too."""
    from bem.results import flatten
    if args.out is not None:
        rows = [flatten(r) for r in records]  # the names of bem.sweep and its DataFrame
        columns = list(dict.fromkeys(k for row in rows for k in row))
        with atomic_path(args.out) as temporary, open(temporary, "w", newline="") as f:
            writer = csv.DictWriter(f, columns, restval="")
            writer.writeheader()
            writer.writerows(rows)
    if args.plot is not None:
        try:
            _plot(records, varied, args.plot, _fixed(records[0], varied, args), args.log or "")
        except BaseException:
            if args.out is not None:
                os.remove(args.out)
            raise


def _shown(record: dict) -> tuple[str, float]:
    """The result a sweep plots and tabulates: (label, value) of the net-motion component
    (the built-in's, else Uz), its first-order slope, or the finite-Re_p mean with gravity."""
    from cli.spec import DOF_NAMES
    component = DOF_NAMES.index(record.get("net_component", "Uz"))
    kind = "velocity" if component < 3 else "angular_velocity"
    first = record["first_order"]
    if first is not None:
        return f"d<{DOF_NAMES[component]}>/dRe_p", first[f"net_{kind}_per_Re_p"][component % 3]
    return f"<{DOF_NAMES[component]}>", record[f"net_{kind}"][component % 3]


_SYMBOLS = {"beta": r"$\beta$", "eps": r"$\epsilon$", "amplitude": r"$A_t$", "theta0": r"$\theta_0$",
            "lambda": r"$\lambda$", "radius": r"$a$", "slip": r"$B$", RE_P: r"$Re_p$"}


def _fixed(record: dict, varied: list[str], args: argparse.Namespace) -> str:
    """The parameters a sweep holds fixed, as the plot states them: the built-in's other shape
    parameters, Re_p when not varied, and the samples per period."""
    from cli.spec import example_values
    spec = swim_spec(args)
    parts = []
    if spec.example is not None:
        values = example_values(spec.example, spec.parameters)
        parts += [f"{_SYMBOLS.get(k, k.replace('_', ' '))} = {v:.4g}" + ("$^\\circ$" if k == "theta0" else "")
                  for k, v in values.items() if k not in varied]
    else:
        parts.append(Path(spec.time_series or spec.mesh).name)
    if RE_P not in varied:
        parts.append(f"$Re_p = {record['Re_p']:.4g}$")
    parts.append(f"{spec.samples} samples")
    return ", ".join(parts)


def _plot(records: list[dict], varied: list[str], path: str, fixed: str, log: str) -> None:
    """The slope (or mean) of :func:`_shown` against the first varied parameter, one curve per value of
    the others, one journal column wide; ``fixed`` beneath the title, ``log`` the axes on a log scale."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    x_name, others = varied[0], varied[1:]
    label = _shown(records[0])[0]
    component = label[label.index("<") + 1:label.index(">")]
    unit = "length/time" if component.startswith("U") else "rad/time"
    symbol = f"{component[0].replace('O', chr(92) + 'Omega')}_{component[1]}"
    ylabel = (rf"$d\langle {symbol} \rangle / dRe_p$" if label.startswith("d") else rf"$\langle {symbol} \rangle$")
    if "y" in log:
        ylabel = f"$|${ylabel}$|$"
    with plt.rc_context({"font.size": 8, "legend.fontsize": 6.5, "xtick.labelsize": 7, "ytick.labelsize": 7}):
        fig, ax = plt.subplots(figsize=(3.4, 2.7), layout="constrained")
        curves: dict[tuple, list] = {}
        for record in records:
            p = record["parameters"]
            curves.setdefault(tuple(p[n] for n in others), []).append((p[x_name], _shown(record)[1]))
        for values, xy in curves.items():
            xs, ys = zip(*sorted(xy))
            name = ", ".join(f"{_SYMBOLS.get(n, n)} = {v:g}" for n, v in zip(others, values)) or None
            ax.plot(xs, np.abs(ys) if "y" in log else ys, "o-", markersize=3, linewidth=1.0, label=name)
        ax.set_xscale("log" if "x" in log else "linear")
        if "x" in log:  # ticks at the swept values, as plain numbers
            ax.set_xticks(sorted({r["parameters"][x_name] for r in records}))
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_yscale("log" if "y" in log else "linear")
        ax.set_xlabel(_SYMBOLS.get(x_name, x_name.replace("_", " ")) + (" (degrees)" if x_name == "theta0" else ""))
        ax.set_ylabel(f"{ylabel} ({unit})")
        ax.set_title(fixed, fontsize=6.5)
        ax.grid(True, alpha=0.3)
        if others:
            ax.legend()
        try:
            with atomic_path(path) as temporary:
                fig.savefig(temporary, format=Path(path).suffix[1:].lower(), dpi=200)
        finally:
            plt.close(fig)


def _table(records: list[dict], varied: list[str], scheduler: str, workers: list[str], seconds: float,
           factorizations: int) -> str:
    label = _shown(records[0])[0]
    head = [*varied, label, "Re_p", "seconds", "worker", "status"]
    rows = [[*(f"{r['parameters'][n]:.6g}" for n in varied), f"{_shown(r)[1]:.6e}", f"{r['Re_p']:.4g}",
             f"{r['seconds']:.1f}", " ".join(r["workers"]) + (" (cached)" if r["cached"] else ""),
             "ok" if r["success"] else "FAILED"] for r in records]
    widths = [max(len(c) for c in column) for column in zip(head, *rows)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in (head, *rows)]
    lines.append(f"{len(records)} points on {scheduler} ({len(workers)} workers) in {seconds:.1f} s, "
                 f"{factorizations} factorization(s)")
    return "\n".join(lines)
