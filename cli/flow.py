"""``bem flow ([MESH] --velocity UX UY UZ OX OY OZ | --example NAME [--phase T]) (--plane z=0 | --box ...)``.

The fluid velocity and the pressure relative to infinity on N x N points of
an axis plane or N x N x N points of a box, around

* the rigid bodies of MESH towed with the velocity V = (Ux, Uy, Uz, Ox, Oy,
  Oz) of the reference point (--center, default the volume centroid) and
  their common angular velocity; without MESH the built-in curved unit
  sphere of 1280 elements; or
* a built-in swimmer (--example, with the shape, fluid and inertia options
  of ``bem swim`` and --samples) at the phase T of its stroke (--phase, a
  fraction of the period in [0, 1), default 0).  Its period is solved as
  ``bem swim`` solves it; the rigid velocity of its body frame at T is the
  finite-Re_p periodic state (the Ux..Oz of ``bem swim --out``; --motion
  stokes: the Stokes limit), and the surface moves with it plus the parts'
  own motion and slip.  Points and components are in the body frame's axes,
  the reference point P at the origin.

--frame lab (default): the fluid at rest at infinity; --frame body: the
velocity relative to the body frame (the towed bodies, or the swimmer's
body frame), the pressure unchanged.  A plane x=C, y=C or z=C spans the
bodies' bounding box widened on every side by half its longest side.
Points inside a body are masked (NaN velocity and pressure, inside = 1);
the single layer's velocity there is compared with the rigid motion, the
"interior rigid-motion error" printed (per the largest surface speed); for
a swimmer only inside its rigid parts without slip, where that is the
exact interior flow (inside a squirming or deforming part it is not rigid).
``--out`` writes the grid as a VTK unstructured grid (point data velocity,
pressure, inside; field data body_velocity, the V of the bodies or of the
swimmer's body frame about center, viscosity, and a swimmer's time, period and
Re_p) for ParaView; ``--plot`` (plane only) draws the speed,
the streamlines of the in-plane velocity and the bodies' cross-section, in
any format matplotlib writes (.png, .pdf, .svg, ...).

--method picks the single-layer operator of the solve as ``bem resistance``
does: auto (default; the dense matrix up to the measured crossover, the
hierarchical matrix above, so a large body needs no dense matrix), dense,
hmatrix, lu or gmres; the memory of the chosen one is checked before any
work.
"""
from __future__ import annotations

import argparse
import re
import sys

from bem.arguments import FRAMES
from cli import checks
from cli.spec import DEFAULT_SAMPLES
from cli.records import json_text

DEFAULT_RESOLUTION = 41
_PLANE = re.compile(r"\s*([xyzXYZ])\s*=\s*(\S+)\s*$")


class OptionError(ValueError):
    """A bad command-line option: one line naming it, exit 2."""


MOTIONS = ("finite", "stokes")
_SWIMMER_ONLY = (("phase", "--phase"), ("samples", "--samples"), ("workers", "--workers"), ("motion", "--motion"),
                 ("frequency", "--frequency"), ("density", "--density"), ("re_p", "--Re-p"))


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from cli.resistance import add_method_option
    from cli.swim import add_swimmer_options

    p = subparsers.add_parser("flow", help="velocity and pressure around towed bodies or a swimmer on a plane or box",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mesh", nargs="?", help="surface mesh file of towed bodies (default: built-in curved unit sphere)")
    p.add_argument("--velocity", type=float, nargs=6, metavar=("UX", "UY", "UZ", "OX", "OY", "OZ"),
                   help="towed bodies: translation of the center and angular velocity (rad/time)")
    add_swimmer_options(p, spec=False)
    swimmer = p.add_argument_group("swimmer (with --example)")
    swimmer.add_argument("--phase", type=float, metavar="T",
                         help="time of the stroke as a fraction of the period, in [0, 1) (default 0)")
    swimmer.add_argument("--samples", type=int, metavar="K",
                         help=f"time samples of the period solved (default {DEFAULT_SAMPLES}, at least 4)")
    swimmer.add_argument("--motion", choices=MOTIONS,
                         help="rigid velocity of the body frame: finite (default; the finite-Re_p periodic state) "
                         "or stokes (the Stokes limit, solved without the finite-Re_p integration)")
    swimmer.add_argument("--workers", type=int, metavar="N",
                         help="processes for the towed solves of the period (default: one per core)")
    p.add_argument("--frame", choices=FRAMES, default="lab",
                   help="lab (default; fluid at rest at infinity) or body (relative to the moving body frame)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--plane", metavar="AXIS=C", help="axis plane, e.g. z=0 or x=1.5")
    where.add_argument("--box", type=float, nargs=6, metavar=("X0", "X1", "Y0", "Y1", "Z0", "Z1"),
                       help="box of field points")
    p.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION, metavar="N",
                   help=f"points per side, at least 2 (default {DEFAULT_RESOLUTION})")
    p.add_argument("--center", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="towed bodies: reference point of the velocity (default: volume centroid)")
    add_method_option(p)
    p.add_argument("--out", metavar="FILE.vtu", help="write the grid with velocity, pressure, inside")
    p.add_argument("--plot", metavar="FILE.png", help="plot speed and streamlines (plane only; .png .pdf .svg ...)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar or status on stderr")
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import meshes
    from bem.arguments import reference_point
    from bem.flow import body_bounds, box_grid, check_points, check_velocity, plane_grid
    from bem.failures import ProblemTooLarge
    from bem.mesh_io import MeshError, load_surface
    from bem.single_layer import check_memory
    from cli.resistance import DEFAULT_SUBDIVISIONS
    from cli.spec import SpecError, build_swimmer
    from cli.swim import swim_spec

    spec = swimmer = None
    try:
        plane = _check_options(args)
        if args.example is not None:
            spec = swim_spec(args)
            swimmer, _ = build_swimmer(spec)
            time = (args.phase or 0.0) * swimmer.period
            surface = swimmer.configuration(time).surface
            name, notes = spec.name, ()
        elif args.mesh is None:
            surface = meshes.sphere(radius=1.0, subdivisions=DEFAULT_SUBDIVISIONS)
            name, notes = f"built-in curved unit sphere ({surface.n_elements} elements)", ()
        else:
            loaded = load_surface(args.mesh)
            surface, name, notes = loaded.surface, loaded.name, loaded.notes
        if plane is not None:
            lower, upper = body_bounds(surface)
            grid = plane_grid(*plane, lower, upper, args.resolution)
        else:
            box = np.array(args.box).reshape(3, 2)
            grid = box_grid(box[:, 0], box[:, 1], args.resolution)
        check_points(grid.points, "--box" if args.box is not None else f"--plane {args.plane}: the grid's points")
        if swimmer is None:  # the rigid speeds at the grid and the nodes stay far from overflow, before the solve
            center = (surface.nodes.mean(axis=0) if args.center is None
                      else reference_point("--center", args.center, surface.nodes))
            check_velocity(args.velocity, center, np.concatenate([grid.points, surface.nodes]), "--velocity")
        # the solve of the flow: the towed bodies' six motions each, or the swimmer's one surface velocity
        method = check_memory(surface.n_elements, args.method, n_rhs=6 * surface.n_bodies if swimmer is None else 1)
    except (ValueError, SpecError, MeshError, ProblemTooLarge) as error:
        print(f"bem flow: error: {error}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"bem flow: {name}: {note}", file=sys.stderr)
    if swimmer is not None:
        return _run_swimmer(args, spec, swimmer, time, grid, method)
    if not args.quiet:
        print(f"bem flow: {name}: towed solve ({method}), then {grid.size} field points ...",
              file=sys.stderr, flush=True)
    from bem.flow import towed_flow
    from bem.towed import solve_towed

    center = None if args.center is None else np.array(args.center)
    viscosity = 1.0 if args.viscosity is None else args.viscosity
    solution = solve_towed(surface, viscosity=viscosity, center=center, method=method)
    field = towed_flow(solution, args.velocity, grid.points, progress=not args.quiet, frame=args.frame)
    v = " ".join(f"{c:g}" for c in args.velocity)
    _write_outputs(args, grid, field, surface, f"{name}\ntowed with V = ({v}), {args.frame} frame, plane {args.plane}",
                   {"body_velocity": args.velocity, "center": solution.center, "viscosity": solution.viscosity})
    record = {"mesh": name, "elements": surface.n_elements, "bodies": surface.n_bodies,
              "viscosity": solution.viscosity, "velocity": list(args.velocity), "center": solution.center.tolist(),
              "frame": args.frame, **_field_record(grid, field, args)}
    print(json_text(record) if args.json else _table(record))
    return 0


def _run_swimmer(args: argparse.Namespace, spec, swimmer, time: float, grid, method: str) -> int:
    """Solve the swimmer's period as ``bem swim`` does, then the flow at ``time``; print and write."""
    import warnings
    from dataclasses import replace

    import numpy as np

    from bem.failures import NotConvergedWarning, NumericalFailure
    from bem.flow import swimmer_flow
    from bem.swimming import swim

    motion = args.motion or "finite"
    if not args.quiet:
        print(f"bem flow: {spec.name}: the period in {spec.samples} samples (as bem swim), then one solve at "
              f"t = {args.phase or 0.0:g} T and {grid.size} field points ...", file=sys.stderr, flush=True)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # the Stokes limit without gravity does not depend on the density: no finite-Re_p integration
            stokes_only = motion == "stokes" and not np.any(swimmer.gravity)
            solved = replace(swimmer, density=0.0) if stokes_only else swimmer
            result = swim(solved, spec.samples, workers=args.workers, progress=not args.quiet)
            velocity = result.velocity_at(time, stokes=motion == "stokes")
            flow = swimmer_flow(swimmer, velocity, time, grid.points, frame=args.frame, method=method,
                                progress=not args.quiet)
    except NumericalFailure as failure:
        print(f"bem flow: failed: {failure}", file=sys.stderr)
        return 1
    for warning in caught:  # shortfalls of the numerics are reported once, as the failure below
        if not issubclass(warning.category, NotConvergedWarning):
            print(f"bem flow: warning: {warning.message}", file=sys.stderr)
    noise = 1e-9 * float(np.abs(velocity).max())  # the solve's rounding: components below it print as 0
    v = ", ".join("0" if abs(c) <= noise else f"{c:.3g}" for c in velocity)
    title = f"{spec.name}\nt = {args.phase or 0.0:g} T, {args.frame} frame, plane {args.plane}\nV = ({v})"
    _write_outputs(args, grid, flow.field, flow.surface, title,
                   {"body_velocity": velocity, "center": [0.0, 0.0, 0.0], "viscosity": swimmer.viscosity,
                    "time": time, "period": swimmer.period, "Re_p": swimmer.re_p})
    problems = [] if result.success else [result.message]
    problems += [] if flow.solve.success else [f"the flow's solve: {flow.solve.message}"]
    record = {"swimmer": spec.name, "phase": args.phase or 0.0, "time": time, "period": swimmer.period,
              "Re_p": swimmer.re_p, "motion": motion, "frame": args.frame, "rigid_velocity": velocity.tolist(),
              "reference_point": [0.0, 0.0, 0.0], "elements": flow.surface.n_elements,
              "bodies": flow.surface.n_bodies, "viscosity": swimmer.viscosity,
              "interior_bodies": list(flow.rigid_bodies), **_field_record(grid, flow.field, args),
              "success": not problems, "message": "; ".join(problems) if problems else "all solves converged"}
    print(json_text(record) if args.json else _table(record))
    if problems:
        print(f"bem flow: failed: {record['message']}", file=sys.stderr)
        return 1
    return 0


def _write_outputs(args: argparse.Namespace, grid, field, surface, title: str, field_data: dict) -> None:
    """``--out`` (with ``field_data``) and ``--plot`` (a file that cannot be written: :func:`cli.main.main`,
    exit 1)."""
    from bem.flow import write_vtu

    if args.out is not None:
        write_vtu(args.out, grid, field, field_data)
    if args.plot is not None:
        from bem.plots import plot_flow_plane
        plot_flow_plane(grid, field, surface, args.plot, title)


def _check_options(args: argparse.Namespace) -> tuple[int, float] | None:
    """Judge every option before any work; returns the parsed ``--plane`` (axis index, offset).

    Raises :class:`OptionError` naming the option, or
    :class:`bem.failures.ProblemTooLarge` for a grid too large for memory.
    """
    import numpy as np

    from bem.flow import check_memory
    from cli.spec import PARAMETERS

    if args.example is not None:
        if args.mesh is not None:
            raise OptionError(f"MESH ({args.mesh}) and --example {args.example} are alternatives: towed bodies or a "
                              "swimmer, give one")
        if args.velocity is not None:
            raise OptionError(f"--velocity and --example {args.example} are alternatives: a swimmer's velocity "
                              "comes from its solved stroke (--phase, --motion)")
        if args.center is not None:
            raise OptionError(f"--center applies to towed bodies: the velocity of --example {args.example} is "
                              "that of its reference point P, the origin of its body frame")
        if args.phase is not None and not (np.isfinite(args.phase) and 0 <= args.phase < 1):
            raise OptionError(f"--phase {args.phase:g}: must lie in [0, 1), a fraction of the period "
                              "(e.g. 0.25 for t = T/4)")
        if args.samples is not None and args.samples < 4:
            raise OptionError(f"--samples {args.samples}: must be at least 4")
        if args.workers is not None and args.workers < 1:
            raise OptionError(f"--workers {args.workers}: must be at least 1")
    else:
        options = (*_SWIMMER_ONLY, *((name, p.option) for name, p in PARAMETERS.items()))
        given = [option for name, option in options if getattr(args, name) is not None]
        if given:
            raise OptionError(f"{given[0]} applies to a swimmer: give --example NAME with it, or leave it out "
                              "for towed bodies")
        if args.velocity is None:
            raise OptionError("give --velocity UX UY UZ OX OY OZ (towed bodies) or --example NAME (a swimmer)")
        if not all(np.isfinite(args.velocity)):
            raise OptionError(f"--velocity {' '.join(map(str, args.velocity))}: the six components must be finite")
        if not any(args.velocity):
            raise OptionError("--velocity 0 0 0 0 0 0: the bodies do not move, so the fluid is at rest: give a "
                              "non-zero velocity")
        if args.viscosity is not None and not (args.viscosity > 0 and np.isfinite(args.viscosity)):
            raise OptionError(f"--viscosity {args.viscosity:g}: must be positive and finite")
        if args.center is not None and not all(np.isfinite(args.center)):
            raise OptionError(f"--center {' '.join(map(str, args.center))}: must be finite")
    plane = None
    if args.plane is not None:
        plane = _parse_plane(args.plane)
    else:
        for axis, (lo, hi) in zip("XYZ", np.array(args.box).reshape(3, 2)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise OptionError(f"--box: {axis}0 = {lo:g} and {axis}1 = {hi:g}: need finite {axis}0 < {axis}1")
    if args.resolution < 2:
        raise OptionError(f"--resolution {args.resolution}: need at least 2 points per side")
    if args.plot is not None and args.plane is None:
        raise OptionError("--plot draws a plane: use it with --plane, not --box")
    checks.output_file("--out", args.out, (".vtu",))
    checks.output_file("--plot", args.plot, checks.plot_suffixes() if args.plot is not None else ())
    check_memory(args.resolution ** (2 if args.plane is not None else 3), args.out)
    return plane


def _parse_plane(spec: str) -> tuple[int, float]:
    """``"z=0"`` -> ``(2, 0.0)``; only axis planes."""
    import numpy as np

    match = _PLANE.match(spec)
    if match is None:
        if "=" in spec:
            raise OptionError(f"--plane {spec}: only axis planes are supported: x=C, y=C or z=C")
        raise OptionError(f"--plane {spec}: expected AXIS=C with AXIS x, y or z, e.g. z=0")
    try:
        offset = float(match.group(2))
    except ValueError:
        raise OptionError(f"--plane {spec}: {match.group(2)!r} is not a number; expected e.g. z=0") from None
    if not np.isfinite(offset):
        raise OptionError(f"--plane {spec}: the offset must be finite")
    return "xyz".index(match.group(1).lower()), offset


def _field_record(grid, field, args: argparse.Namespace) -> dict:
    """The keys of the grid and the field that the towed and the swimmer records share."""
    import numpy as np

    fluid = ~field.inside & np.all(np.isfinite(field.velocity), axis=1)
    speed = field.speed[fluid]
    return {
        "grid": {"kind": "box" if grid.normal is None else "plane", "plane": args.plane,
                 "shape": list(grid.shape), "points": grid.size,
                 "lower": [float(a[0]) for a in grid.axes], "upper": [float(a[-1]) for a in grid.axes]},
        "fluid_points": int(fluid.sum()),
        "inside_points": int(field.inside.sum()),
        "surface_points": int(field.on_surface.sum()),
        "speed_min": float(speed.min()) if speed.size else None,
        "speed_max": float(speed.max()) if speed.size else None,
        "interior_velocity_error": field.interior_error,
        "out": args.out,
        "plot": args.plot,
    }


def _table(record: dict) -> str:
    g = record["grid"]
    where = f"plane {g['plane']}" if g["kind"] == "plane" else "box"
    span = ", ".join(f"{a:.4g}..{b:.4g}" for a, b in zip(g["lower"], g["upper"]))
    if "swimmer" in record:
        v = ", ".join(f"{c:.6g}" for c in record["rigid_velocity"])
        motion = "finite-Re_p periodic state" if record["motion"] == "finite" else "Stokes limit"
        lines = [f"swimmer: {record['swimmer']}   bodies: {record['bodies']}   elements: {record['elements']}",
                 f"phase: {record['phase']:g} of the period {record['period']:.6g} (t = {record['time']:.6g})   "
                 f"Re_p: {record['Re_p']:.6g}   viscosity: {record['viscosity']:g}",
                 f"rigid velocity of the body frame ({motion}; body components, about P at the origin): V = ({v})"]
    else:
        lines = [f"mesh: {record['mesh']}   bodies: {record['bodies']}   viscosity: {record['viscosity']:g}",
                 f"velocity V = ({', '.join(f'{v:g}' for v in record['velocity'])}) about "
                 f"({', '.join(f'{c:.6g}' for c in record['center'])})"]
    lines.append(f"grid: {where}, {' x '.join(map(str, g['shape']))} = {g['points']} points over ({span}); "
                 f"{record['fluid_points']} in the fluid, {record['inside_points']} inside (masked)")
    if record["speed_max"] is not None:
        lines.append(f"fluid speed |u|: min {record['speed_min']:.6g}, max {record['speed_max']:.6g} "
                     f"({record['frame']} frame)")
    error = record["interior_velocity_error"]
    if error is not None:
        text = f"{error:.2e}"
    elif "swimmer" in record and not record["interior_bodies"]:
        text = "n/a (no rigid part without slip: inside a slip or deforming surface the flow is not rigid)"
    else:
        text = "n/a (no point inside)"
    lines.append("interior rigid-motion error (per largest surface speed): " + text)
    for key, what in (("out", "grid with velocity, pressure, inside"), ("plot", "plot")):
        if record[key] is not None:
            lines.append(f"{what} -> {record[key]}")
    if "swimmer" in record:
        lines.append(f"status: {'success' if record['success'] else 'FAILED'}: {record['message']}")
    return "\n".join(lines)
