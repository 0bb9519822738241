"""``bem swim [SPEC.toml] [--example NAME --param value ...] [--Re-p X] [--json] [--plot FILE.png] [--out FILE.csv]``.

How a dense swimmer moves: one period of its stroke is sampled at K times
(one towed BEM solve per distinct shape) and its motion solved three ways
(bem/DESIGN.md section 4): the Stokes limit, the first order in Re_p (the slope
``d<U>/dRe_p``) and finite Re_p integrated to the periodic state.

Without SPEC it runs a built-in of the paper (``--example``, default
``two-spheres`` with beta = 2, eps = 0.1, At = 1, Re_p = 0.01).  Built-in
parameters go by the paper's names: ``--beta`` (b/a), ``--eps``,
``--amplitude`` (At = A/a), ``--theta0`` (degrees), ``--lambda`` (L/a),
``--gap`` (the scallop's hinge gap g/a, default 8.14 whatever theta0),
``--slip`` (squirmer B), ``--subdivisions`` / ``--elements-per-arm``
(resolution); a = omega = mu = 1 unless ``--radius``, ``--frequency``
(radian), ``--viscosity`` are given; ``--density`` or ``--Re-p`` (not both)
set the inertia (positive: the Stokes limit is reported with every run);
``--gravity GX GY GZ`` pulls with the weight less the buoyancy,
``(rho_p - rho_f) V g`` with ``--fluid-density`` rho_f (default 0; the
inertia stays rho_p: in Stokes flow the fluid has none).
SPEC is a TOML file (see :mod:`cli.spec`); with it, ``--Re-p``,
``--density``, ``--gravity``, ``--fluid-density`` and ``--samples``
override the file.  The towed solves run in
one single-threaded process per core (``--workers N``), or on the workers
of the Dask cluster at ``--scheduler tcp://HOST:PORT``.  A rigid part above
the measured crossover (``bem.stroke_solver.STROKE_CROSSOVER_ELEMENTS``) is solved through
its hierarchical matrix in this process; ``--method dense|hmatrix`` forces
the LU factors or the hierarchical matrices of the parts.

Net velocities are lab-frame means over one period, starting with the body
frame aligned with the lab frame, in the units of the input (length/time,
rad/time).  ``--out`` writes the time series of one period (CSV, body-frame
components): ``t``, ``Ux..Oz`` (finite Re_p),
``v0_Ux..v0_Oz`` (Stokes limit) and ``v1_Ux..v1_Oz`` (first-order correction
at the run's Re_p; absent with gravity).  ``--plot`` draws U(t), Omega(t)
and the trajectory of P.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings
from concurrent.futures import CancelledError
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bem.arguments import SOLVERS
from bem.atomic import atomic_path
from bem.failures import NotConvergedWarning, NumericalFailure, ProblemTooLarge
from bem.results import Field
from bem.swimmer import Swimmer
from cli import checks
from cli.spec import (DEFAULT_SAMPLES, DOF_NAMES, NO_STROKE, PARAMETERS, SpecError, SwimSpec, build_swimmer,
                      check_parameter, example_parameters, load_spec)
from validation.paper_swimmers import BUILTINS, Builtin
from validation.report import relative_difference
from cli.records import json_text

if TYPE_CHECKING:
    from bem.swimming import SwimResult

DEFAULT_EXAMPLE = "two-spheres"
_FLUID_OPTIONS = {"frequency": "--frequency", "viscosity": "--viscosity"}


def add_swimmer_options(p: argparse.ArgumentParser, spec: bool = True) -> None:
    """The options that choose the swimmer and its fluid (``bem swim``, ``bem sweep``, ``bem frames``):
    SPEC and ``--samples`` (if ``spec``), ``--example``, its parameters, the fluid and the inertia;
    read back by :func:`swim_spec`."""
    if spec:
        p.add_argument("spec", nargs="?", metavar="SPEC.toml", help="swim spec (default: a built-in example)")
        p.add_argument("--samples", type=int, metavar="K",
                       help=f"time samples per period (default {DEFAULT_SAMPLES})")
    p.add_argument("--example", choices=tuple(BUILTINS), help=f"built-in swimmer (default {DEFAULT_EXAMPLE})")
    shape = p.add_argument_group("built-in shape (the paper's names; unset: the built-in's default)")
    for name, parameter in PARAMETERS.items():
        shape.add_argument(parameter.option, dest=name, type=int if parameter.integer else float,
                           help=parameter.help)
    p.add_argument("--frequency", type=float, metavar="OMEGA", help="radian frequency omega (default 1)")
    p.add_argument("--viscosity", type=float, metavar="MU", help="dynamic viscosity (default 1)")
    p.add_argument("--gravity", type=float, nargs=3, metavar=("GX", "GY", "GZ"),
                   help="lab-frame acceleration of gravity (default none)")
    p.add_argument("--fluid-density", type=float, metavar="RHO_F",
                   help="fluid density rho_f (default 0): the weight is (rho_p - rho_f) V g, the inertia rho_p")
    inertia = p.add_argument_group("inertia (one of)")
    inertia.add_argument("--density", type=float, metavar="RHO", help="body density rho_p")
    inertia.add_argument("--Re-p", dest="re_p", type=float, metavar="X",
                         help="Re_p = rho_p a^2 omega / mu, a the built-in's radius (default 0.01)")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("swim", help="net motion of a dense swimmer (Stokes, first order, finite Re_p)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_swimmer_options(p)
    p.add_argument("--workers", type=int, metavar="N", help="processes for the towed solves (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the towed solves on the Dask cluster at tcp://HOST:PORT instead of local processes")
    p.add_argument("--cache", metavar="DIR", help="store and reuse each shape's towed solution, and the rigid "
                   "parts' factorizations, in DIR")
    p.add_argument("--solver", choices=SOLVERS, default="recycled",
                   help="recycled (default): each rigid part factored once, GMRES per sample; direct: every "
                   "distinct shape assembled and LU-solved whole (deforming parts always are)")
    p.add_argument("--method", choices=("auto", "dense", "hmatrix"), default="auto",
                   help="the rigid parts' self blocks in the recycled solver (bem.stroke_solver.STROKE_METHODS, "
                   "written out here: the solver is not loaded for the options): dense (LU factors), hmatrix "
                   "(hierarchical matrices, one GMRES on the whole configuration); default auto: hmatrix for a "
                   "part above the measured crossover")
    p.add_argument("--quiet", action="store_true", help="no progress bar or status on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="plot U(t), Omega(t) and the trajectory of P")
    p.add_argument("--out", metavar="FILE.csv", help="write the time series of one period")
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    # the solver loads here, not with the options: `bem swim --help` answers at once
    from bem.batch import compile_kernels
    from bem.swimming import swim

    try:
        _check_outputs(args)
        spec = swim_spec(args)
        if args.method != "auto" and args.solver != "recycled":
            raise ValueError(f"--method {args.method}: only the recycled solver's rigid parts take a method "
                             "(--solver direct picks its own); drop --method or use --solver recycled")
        client = None if args.scheduler is None else connect(args.scheduler)
        swimmer, builtin = build_swimmer(spec)
        if not args.quiet:
            print(f"bem swim: {spec.name}: {swimmer.configuration(0.0).surface.n_elements} elements, "
                  f"{spec.samples} samples, "
                  f"{f'Re_p = {swimmer.re_p:.4g}' if swimmer.has_stroke else 'no stroke'} ...",
                  file=sys.stderr, flush=True)
        compiled = compile_kernels()
        if compiled is not None and not args.quiet:
            print(f"bem swim: compiled the numba kernels, once per install: {compiled:.0f} s", file=sys.stderr,
                  flush=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                result = swim(swimmer, spec.samples, workers=args.workers, cache_dir=args.cache,
                              progress=not args.quiet, solver=args.solver,
                              executor=None if client is None else client.get_executor(), method=args.method)
            finally:
                if client is not None:
                    client.close()
        for warning in caught:  # shortfalls of the numerics are reported once, as the failure below
            if not issubclass(warning.category, NotConvergedWarning):
                print(f"bem swim: warning: {warning.message}", file=sys.stderr)
        _write_outputs(result, swimmer, args)
    except NumericalFailure as failure:
        print(f"bem swim: failed: {failure}", file=sys.stderr)
        return 1
    except CancelledError:  # a Dask cluster's futures, cancelled as its scheduler went away
        if args.scheduler is None:
            raise
        print(f"bem swim: failed: {scheduler_lost(args.scheduler, args.cache)}", file=sys.stderr)
        return 1
    except (ProblemTooLarge, ValueError) as error:
        print(f"bem swim: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json_text(swim_record(result, spec, swimmer, builtin, args)))
    else:
        print(_table(result, spec, swimmer, builtin))
        for path, what in ((args.out, "time series"), (args.plot, "plot")):
            if path is not None:
                print(f"{what} -> {path}")
    if not result.success:
        print(f"bem swim: failed: {result.message}", file=sys.stderr)
        return 1
    return 0


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse unusable output paths and run options before any work is done."""
    checks.output_file("--plot", args.plot, checks.plot_suffixes() if args.plot is not None else ())
    checks.output_file("--out", args.out, (".csv",))
    check_run_options(args)


def check_run_options(args: argparse.Namespace) -> None:
    """Refuse a bad ``--cache``, ``--workers``, ``--scheduler`` with ``--workers``, a ``--scheduler``
    where no Dask scheduler answers (:func:`check_scheduler`), and a bad ``--samples``."""
    checks.cache_folder("--cache", args.cache)
    if args.scheduler is not None and args.workers is not None:
        raise SpecError(f"--scheduler {args.scheduler} and --workers {args.workers} are alternatives: the "
                        "workers of an existing cluster are its own")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
    if args.workers is not None and args.workers < 1:
        raise SpecError(f"--workers {args.workers}: must be at least 1")
    if args.samples is not None and args.samples < 4:
        raise SpecError(f"--samples {args.samples}: must be at least 4")


CONNECT_SECONDS = 5
"""How long to wait for a Dask scheduler to answer, and then for its first worker."""

HANDSHAKE_SECONDS = 3
"""How long :func:`check_scheduler` waits for a connection and Dask's handshake (a scheduler sends
its handshake as it accepts a connection, in milliseconds)."""


def connect(address: str):
    """A ``distributed.Client`` of the Dask cluster at ``address`` that has at least one worker.

    Dask's log lines are silenced in this process from here on: the command reports a lost
    scheduler once (:func:`scheduler_lost`), not with Dask's log lines and tracebacks.

    Raises
    ------
    SpecError
        no scheduler answers within CONNECT_SECONDS, or it has no worker (with how to start them).
    """
    import logging

    from distributed import Client
    for name in [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]:
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)  # those Dask's config gives a level of their own
    logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)  # and the rest, which inherit it
    how = _how_to_start(address)
    try:
        client = Client(address, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        raise SpecError(f"--scheduler {address}: no Dask scheduler answers there within {CONNECT_SECONDS} s "
                        f"({type(error).__name__}); {how}") from None
    try:
        client.wait_for_workers(1, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError):
        client.close()
        raise SpecError(f"--scheduler {address}: the scheduler has no workers; {how}") from None
    return client


def _how_to_start(address: str) -> str:
    return f"start one with `dask scheduler` and workers with `dask worker {address} --nthreads 1`"


def check_scheduler(address: str) -> None:
    """Refuse ``address`` unless a Dask scheduler there completes Dask's handshake within
    HANDSHAKE_SECONDS.  Dask's own connection waits for the handshake without a limit, so a port that
    answers another protocol (an HTTP server, a dashboard) would hang the client, or make it
    allocate whatever size the first bytes of a reply spell.

    Raises
    ------
    SpecError
        nothing listens there, what answers is not a Dask scheduler, or the address is malformed.
    """
    import asyncio

    from distributed.comm import connect as dask_connect
    how = _how_to_start(address)

    async def shake() -> None:
        comm = await dask_connect(address, timeout=HANDSHAKE_SECONDS)  # the connection, retried until then
        await comm.close()

    where = f"--scheduler {address}"
    try:
        asyncio.run(asyncio.wait_for(shake(), HANDSHAKE_SECONDS + 0.5))  # and the handshake, never limited
    except (asyncio.TimeoutError, TimeoutError):
        raise SpecError(f"{where}: something answers there but not as a Dask scheduler (no Dask handshake "
                        f"within {HANDSHAKE_SECONDS} s; a scheduler's dashboard is HTTP, its address is "
                        f"tcp://HOST:8786 by default); {how}") from None
    except OSError as error:
        raise SpecError(f"{where}: no Dask scheduler answers there within {HANDSHAKE_SECONDS} s "
                        f"({type(error).__name__}); {how}") from None
    except (ValueError, TypeError) as error:
        raise SpecError(f"{where}: not a scheduler address ({error}); give tcp://HOST:PORT") from None
    except Exception as error:  # a reply Dask cannot read: a length of exabytes (MemoryError), bad frames
        raise SpecError(f"{where}: something answers there but not as a Dask scheduler (its reply is not "
                        f"a Dask message: {type(error).__name__}); {how}") from None


def scheduler_lost(address: str, cache: str | None) -> str:
    """The failure line of a run whose Dask scheduler stopped answering (Dask cancels the run's
    futures once its client fails to reconnect, within CONNECT_SECONDS)."""
    kept = (f"the finished solves are kept in {cache}: run again to resume" if cache
            else "give --cache DIR to keep finished solves across such a failure")
    return f"the Dask scheduler at {address} stopped answering and the work it held is lost; {kept}"


def swim_spec(args: argparse.Namespace) -> SwimSpec:
    """The job the command line asks for: SPEC with its overrides, or a built-in."""
    if args.density is not None and args.re_p is not None:
        raise SpecError("--density and --Re-p are alternatives: give one")
    for value, option in ((args.density, "--density"), (args.re_p, "--Re-p")):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise SpecError(f"{option} {value:g}: must be positive and finite (the Stokes limit, Re_p = 0, "
                            "and the first-order slope are reported with every run)")
    if args.fluid_density is not None and not (np.isfinite(args.fluid_density) and args.fluid_density >= 0):
        raise SpecError(f"--fluid-density {args.fluid_density:g}: must be a finite number >= 0")
    if args.gravity is not None and not np.all(np.isfinite(args.gravity)):
        raise SpecError(f"--gravity {' '.join(f'{g:g}' for g in args.gravity)}: must be three finite numbers")
    if getattr(args, "spec", None) is not None:
        if args.example is not None:
            raise SpecError(f"give either SPEC ({args.spec}) or --example {args.example}, not both")
        options = {**{name: p.option for name, p in PARAMETERS.items()}, **_FLUID_OPTIONS}
        given = [opt for name, opt in options.items() if getattr(args, name) is not None]
        if given:
            raise SpecError(f"{given[0]} does not combine with SPEC: set it in {args.spec}")
        spec = load_spec(args.spec)
    else:
        example = args.example or DEFAULT_EXAMPLE
        accepted = example_parameters(example)
        wrong = [p.option for name, p in PARAMETERS.items()
                 if getattr(args, name) is not None and name not in accepted]
        if wrong:
            takes = " ".join(PARAMETERS[name].option for name in accepted)
            raise SpecError(f"{' '.join(wrong)} {'does' if len(wrong) == 1 else 'do'} not apply to {example}; "
                            f"it takes {takes}, and --frequency --viscosity --density/--Re-p --samples")
        parameters = {name: check_parameter(name, getattr(args, name), PARAMETERS[name].option)
                      for name in accepted if getattr(args, name) is not None}
        checks.positive("--viscosity", args.viscosity)
        checks.positive("--frequency", args.frequency)
        spec = SwimSpec(source="command line", example=example, parameters=parameters,
                        viscosity=1.0 if args.viscosity is None else args.viscosity, frequency=args.frequency)
    if spec.mesh is not None and args.re_p is not None:
        raise SpecError(f"--Re-p {args.re_p:g}: {NO_STROKE}; give --density")
    if args.density is not None or args.re_p is not None:
        spec = replace(spec, density=args.density, re_p=args.re_p)
    if args.gravity is not None:
        spec = replace(spec, gravity=tuple(float(g) for g in args.gravity))
    if args.fluid_density is not None:
        spec = replace(spec, fluid_density=float(args.fluid_density))
    if getattr(args, "samples", None) is not None:
        spec = replace(spec, samples=args.samples)
    return spec


# --------------------------------------------------------------------------
# output files


def _write_outputs(result: SwimResult, swimmer: Swimmer, args: argparse.Namespace) -> None:
    """CSV then plot, each atomic; if the plot fails the CSV of this run is removed too."""
    from bem.plots import plot_motion
    if args.out is not None:
        _write_csv(result, Path(args.out), swimmer.reference_length)
    if args.plot is not None:
        try:
            plot_motion(result, DOF_NAMES, args.plot)
        except BaseException:
            if args.out is not None:
                os.remove(args.out)
            raise


def _write_csv(result: SwimResult, path: Path, length: float) -> None:
    header, table = result.time_series()
    regime = (f"Re_p = rho_p a^2 omega / mu = {result.re_p:.17g}" if result.stroke
              else "no stroke (Re_p not defined; the period sets the time sampling)")
    note = (f"# {regime} with length a = {length:.17g}; "
            f"period {result.period:.17g}; body-frame velocities (read with pandas.read_csv(path, comment='#'))")
    with atomic_path(path) as temporary:
        np.savetxt(temporary, table, delimiter=",", header=note + "\n" + ",".join(header), comments="", fmt="%.17g")


# --------------------------------------------------------------------------
# report


def _towed_seconds(result: SwimResult) -> float:
    return float(sum(r.seconds for r in result.sampled.records))


RECORD_FIELDS = {
    "swimmer": Field("", "the built-in with its parameters, or the spec file"),
    "linear_solver": Field("", "the towed solves: solver (recycled or direct), factorizations (LU "
                               "factorizations made in this run), method (of the solves: gmres with LU self blocks, "
                               "hmatrix with hierarchical ones, lu for direct solves), iterations (fewest and "
                               "most per sample, null when every shape came from the cache), worst_residual "
                               "(relative)"),
    "round_off": Field("length/time, rad/time", "(Ux .. Oz) size below which a net-motion component is "
                                                "noise: 1e-8 of the run's velocity scale"),
    "outputs": Field("", "the files written: csv (--out) and plot (--plot), null when not asked for"),
    "net_component": Field("", "a built-in's net-motion component (Uz, Oz, ...), the one its table shows"),
    "asymptotic": Field("", "a built-in's closed form: name, slope (unit of the component), eps, "
                            "truncation_order, truncation (its own error), relative_difference (BEM slope "
                            "over it, less 1; null without a slope or for a closed form of 0)"),
}
"""The fields ``bem swim --json`` adds to the library's (:data:`bem.results.SWIM_FIELDS`)."""


def swim_record(result: SwimResult, spec: SwimSpec, swimmer: Swimmer, builtin: Builtin | None,
                args: argparse.Namespace) -> dict:
    """The ``--json`` record: ``swimmer``, the library's fields (``result.to_dict()``,
    :data:`bem.results.SWIM_FIELDS`), then the command's own (:data:`RECORD_FIELDS`)."""
    out = {
        "swimmer": spec.name,
        **result.to_dict(),  # the library's summary (bem.results.swim_dict): one definition of its keys
        "linear_solver": result.sampled.solver_summary,
        "round_off": round_off(result, swimmer.reference_length).tolist(),
        "outputs": {"csv": args.out, "plot": args.plot},
    }
    if builtin is not None:
        c = builtin.net_component
        slope = None if result.first_order is None else _slope(result)[c]
        out["net_component"] = DOF_NAMES[c]
        out["asymptotic"] = {"name": builtin.asymptotic_name, "slope": builtin.asymptotic_slope,
                             "eps": builtin.eps, "truncation_order": builtin.truncation_order,
                             "truncation": builtin.truncation(),
                             "relative_difference": None if slope is None or not builtin.asymptotic_slope
                             else relative_difference(slope, builtin.asymptotic_slope)}
    return out


def _slope(result: SwimResult) -> np.ndarray:
    """(6,) first-order slope of the lab net motion, ``d<(U, Omega)>/dRe_p``."""
    return np.concatenate([result.net_velocity_per_re_p, result.net_angular_velocity_per_re_p])


def _units(component: int) -> str:
    return "length/time" if component < 3 else "rad/time"


ROUND_OFF = 1e-8
"""Relative round-off of the reported motion: the finite-Re_p run stops within 1e-8 of the
velocity scale of its periodic state (bem.dynamics.finite_inertia's tol); smaller values are noise."""


def round_off(result: SwimResult, length: float) -> np.ndarray:
    """(6,) size below which a net-motion component is noise: ``ROUND_OFF`` times the velocity scale
    ``max_t |U| + a max_t |Omega|`` of the run (divided by a for the angular components)."""
    motion = result.finite if result.finite is not None else result.stokes
    v = motion.v
    scale = float(np.abs(v[:, :3]).max() + length * np.abs(v[:, 3:]).max())
    return ROUND_OFF * scale * np.array([1.0] * 3 + [1.0 / length] * 3)


def _shown(value: float, noise: float, width: int, digits: int) -> str:
    """``value`` in ``width`` columns, or 0 when it is below the run's round-off ``noise``."""
    return f"{'0':>{width}s}" if abs(value) < noise else f"{value:{width}.{digits}g}"


def _table(result: SwimResult, spec: SwimSpec, swimmer: Swimmer, builtin: Builtin | None) -> str:
    from bem import results
    sampled = result.sampled
    stokes = np.concatenate([result.stokes_net_velocity, result.stokes_net_angular_velocity])
    finite = np.concatenate([result.net_velocity, result.net_angular_velocity])
    slope = None if result.first_order is None else _slope(result)
    noise = round_off(result, swimmer.reference_length)
    regime = (f"Re_p = rho_p a^2 omega / mu: {result.re_p:.6g} with length a = {swimmer.reference_length:.6g}   "
              f"period: {result.period:.6g}" if result.stroke else
              f"no stroke: Re_p = rho_p a^2 omega / mu is not defined (the period {result.period:.6g} only sets "
              "the time sampling);")
    lines = [f"swimmer: {spec.name}",
             f"{regime}   samples: {len(sampled.records)}   "
             f"elements: {sampled.records[0].elements}   distinct shapes solved: {sampled.distinct_shapes}",
             f"density: {swimmer.density:.6g}   fluid density: {swimmer.fluid_density:.6g}   "
             f"viscosity: {swimmer.viscosity:.6g}   gravity: ({', '.join(f'{g:g}' for g in swimmer.gravity)})"]
    if builtin is not None:
        c, lab = builtin.net_component, DOF_NAMES[builtin.net_component]
        lines += ["", f"net motion <{lab}> ({_units(c)}, lab frame, mean over one period; values below the "
                      f"run's round-off {noise[c]:.1e} print as 0)",
                  f"  Stokes limit, Re_p = 0:       {_shown(stokes[c], noise[c], 13, 6)}"]
        if slope is not None:
            lines.append(f"  first-order slope d<{lab}>/dRe_p: {_shown(slope[c], noise[c], 13, 6)}")
        row = f"  finite Re_p = {result.re_p:<10.4g}      {_shown(finite[c], noise[c], 13, 6)}"
        if slope is not None:
            linear = slope[c] * result.re_p
            rel = (f" (finite / linear - 1 = {finite[c] / linear - 1:.3g})"
                   if abs(linear) >= noise[c] and abs(finite[c]) >= noise[c] else "")
            row += f"    slope x Re_p = {_shown(linear, noise[c], 1, 6).strip()}{rel}"
        lines.append(row)
        if builtin.asymptotic_slope is not None and slope is not None:
            rel_text = ("n/a (the asymptotic slope is 0)" if builtin.asymptotic_slope == 0
                        else f"{relative_difference(slope[c], builtin.asymptotic_slope):+.3g}")
            lines.append(f"  {builtin.asymptotic_name}: slope {builtin.asymptotic_slope:.6g}; "
                         f"BEM slope / asymptotic - 1 = {rel_text}")
            if builtin.asymptotic_slope != 0:
                lines.append(f"    (the closed form's own error is {builtin.truncation()})")
    head = "                   " + "".join(f"{lab:>13s}" for lab in DOF_NAMES)
    lines += ["", "net motion vectors (lab frame; U in length/time, Omega in rad/time)", head,
              "  Stokes limit     " + "".join(_shown(v, n, 13, 4) for v, n in zip(stokes, noise))]
    if slope is not None:
        lines.append("  d/dRe_p          " + "".join(_shown(v, n, 13, 4) for v, n in zip(slope, noise)))
    lines.append(f"  {results.inertia_label(result):<17s}"
                 + "".join(_shown(v, n, 13, 4) for v, n in zip(finite, noise)))
    if result.first_order is None:
        lines.append("  (no first-order slope with gravity: the weight tilts the body at the same order)")
    if not result.stroke and result.finite is not None:
        lines.append("  (no stroke: the finite-inertia row is the terminal motion, reached from rest)")
    lines += ["", f"checks: volume change over the period {sampled.volume_change:.2e}; centroid rate "
                  f"(spectral vs Reynolds transport) mismatch {sampled.centroid_rate_mismatch:.2e}; shape "
                  f"velocity between samples vs interpolant {sampled.stroke_interpolation_error:.2e}"]
    if result.slope_sampling_error is not None:
        from bem.swimming import SLOPE_SAMPLING
        lines.append(f"slope sampling: without the two highest harmonics of the {len(sampled.records)} samples "
                     f"the slope moves by {result.slope_sampling_error:.2e} of itself (at most {SLOPE_SAMPLING:g} passes)")
    if result.finite is not None:
        f = result.finite
        state = "reached" if f.success else "NOT reached"
        lines.append(f"{'finite Re_p' if result.stroke else 'finite inertia'}: periodic state {state} after "
                     f"{f.periods} periods (distance {f.change:.2e}), "
                     f"slowest relaxation time {f.relaxation_time:.3g}")
    summary = sampled.solver_summary
    its = summary["iterations"]
    lines.append(f"linear solves: {summary['solver']}, {summary['factorizations']} factorization(s)"
                 + ("" if its is None else f", iterations per sample {its[0]} to {its[1]}, worst relative "
                    f"residual {summary['worst_residual']:.1e} ({summary['method']})"))
    towed = _towed_seconds(result)
    solved = sum(r.solved for r in sampled.records)
    overlap = "; parallel solves overlap" if towed > result.seconds else ""
    lines.append(f"timing: total {result.seconds:.2f} s: sampling {sampled.seconds:.2f} s (towed solves "
                 f"{towed:.2f} s summed over {solved} solves{overlap}), dynamics and the rest "
                 f"{result.seconds - sampled.seconds:.2f} s")
    lines.append(f"status: {'success' if result.success else 'FAILED'}: {result.message}")
    return "\n".join(lines)
