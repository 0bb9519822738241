"""``bem flow [MESH] --velocity UX UY UZ OX OY OZ (--plane z=0 | --box X0 X1 Y0 Y1 Z0 Z1) [--resolution N]``.

The flow around the rigid bodies of MESH towed with the velocity V =
(Ux, Uy, Uz, Ox, Oy, Oz) of the reference point (--center, default the
volume centroid) and their common angular velocity: the fluid velocity in
the lab frame (fluid at rest at infinity) and the pressure relative to
infinity, on N x N points of an axis plane or N x N x N points of a box.
Without MESH it uses the built-in curved unit sphere of 1280 elements.

A plane x=C, y=C or z=C spans the bodies' bounding box widened on every
side by half its longest side.  Points inside a body are masked (NaN
velocity and pressure, inside = 1); the single layer's velocity there is
compared with the rigid motion, the "interior rigid-motion error" printed
(per the largest surface speed).  ``--out`` writes the grid as a VTK
unstructured grid (point data velocity, pressure, inside) for ParaView;
``--plot`` (plane only) draws the speed, the streamlines of the in-plane
velocity and the bodies' cross-section, in any format matplotlib writes
(.png, .pdf, .svg, ...).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path

DEFAULT_RESOLUTION = 41
_PLANE = re.compile(r"\s*([xyzXYZ])\s*=\s*(\S+)\s*$")


class OptionError(ValueError):
    """A bad command-line option: one line naming it, exit 2."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("flow", help="velocity and pressure around towed rigid bodies on a plane or box",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mesh", nargs="?", help="surface mesh file (default: built-in curved unit sphere)")
    p.add_argument("--velocity", type=float, nargs=6, required=True, metavar=("UX", "UY", "UZ", "OX", "OY", "OZ"),
                   help="rigid velocity of the bodies: translation of the center and angular velocity (rad/time)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--plane", metavar="AXIS=C", help="axis plane, e.g. z=0 or x=1.5")
    where.add_argument("--box", type=float, nargs=6, metavar=("X0", "X1", "Y0", "Y1", "Z0", "Z1"),
                       help="box of field points")
    p.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION, metavar="N",
                   help=f"points per side, at least 2 (default {DEFAULT_RESOLUTION})")
    p.add_argument("--viscosity", type=float, default=1.0, metavar="MU", help="dynamic viscosity (default 1)")
    p.add_argument("--center", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="reference point of the velocity (default: volume centroid)")
    p.add_argument("--out", metavar="FILE.vtu", help="write the grid with velocity, pressure, inside")
    p.add_argument("--plot", metavar="FILE.png", help="plot speed and streamlines (plane only; .png .pdf .svg ...)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar or status on stderr")
    p.set_defaults(handler=run)
    return p


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import meshes
    from bem.flow import body_bounds, box_grid, plane_grid, towed_flow, write_vtu
    from bem.linalg import ProblemTooLarge, check_memory
    from bem.mesh_io import MeshError, load_surface
    from bem.towed import solve_towed
    from cli.resistance import DEFAULT_SUBDIVISIONS

    try:
        plane = _check_options(args)
        if args.mesh is None:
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
        method = check_memory(surface.n_elements)
    except (OptionError, MeshError, ProblemTooLarge) as error:
        print(f"bem flow: error: {error}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"bem flow: {name}: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"bem flow: {name}: towed solve ({method}), then {grid.size} field points ...",
              file=sys.stderr, flush=True)
    center = None if args.center is None else np.array(args.center)
    solution = solve_towed(surface, viscosity=args.viscosity, center=center, method=method)
    field = towed_flow(solution, args.velocity, grid.points, progress=not args.quiet)
    try:
        if args.out is not None:
            write_vtu(args.out, grid, field)
        if args.plot is not None:
            from bem.plots import plot_flow_plane
            v = " ".join(f"{c:g}" for c in args.velocity)
            plot_flow_plane(grid, field, surface, args.plot, f"{name}\ntowed with V = ({v}), plane {args.plane}")
    except OSError as error:
        print(f"bem flow: error: {error}", file=sys.stderr)
        return 2
    record = _record(name, solution, grid, field, args)
    if args.json:
        print(json.dumps(record))
    else:
        print(_table(record))
    return 0


def _check_options(args: argparse.Namespace) -> tuple[int, float] | None:
    """Judge every option before any work; returns the parsed ``--plane`` (axis index, offset).

    Raises :class:`OptionError` naming the option, or
    :class:`bem.failures.ProblemTooLarge` for a grid too large for memory.
    """
    import numpy as np

    from bem.flow import check_memory

    if not all(np.isfinite(args.velocity)):
        raise OptionError(f"--velocity {' '.join(map(str, args.velocity))}: the six components must be finite")
    if not any(args.velocity):
        raise OptionError("--velocity 0 0 0 0 0 0: the bodies do not move, so the fluid is at rest: give a "
                          "non-zero velocity")
    if not (args.viscosity > 0 and np.isfinite(args.viscosity)):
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
    for option, path, formats in (("--out", args.out, _vtu_format), ("--plot", args.plot, _plot_formats)):
        if path is None:
            continue
        if Path(path).suffix.lower() not in formats():
            raise OptionError(f"{option} {path}: the file must end in {' '.join(formats())}")
        if not Path(path).parent.is_dir():
            raise OptionError(f"{option} {path}: folder {Path(path).parent} does not exist")
        if not os.access(Path(path).parent, os.W_OK):
            raise OptionError(f"{option} {path}: folder {Path(path).parent} is not writable")
    check_memory(args.resolution ** (2 if args.plane is not None else 3))
    return plane


def _vtu_format() -> tuple[str, ...]:
    return (".vtu",)


def _plot_formats() -> tuple[str, ...]:
    from matplotlib.figure import Figure

    return tuple(sorted(f".{ext}" for ext in Figure().canvas.get_supported_filetypes()))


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


def _record(name: str, solution, grid, field, args: argparse.Namespace) -> dict:
    import numpy as np

    fluid = ~field.inside & np.all(np.isfinite(field.velocity), axis=1)
    speed = field.speed[fluid]
    return {
        "mesh": name,
        "elements": solution.surface.n_elements,
        "bodies": solution.surface.n_bodies,
        "viscosity": solution.viscosity,
        "velocity": list(args.velocity),
        "center": solution.center.tolist(),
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
    lines = [f"mesh: {record['mesh']}   bodies: {record['bodies']}   viscosity: {record['viscosity']:g}",
             f"velocity V = ({', '.join(f'{v:g}' for v in record['velocity'])}) about "
             f"({', '.join(f'{c:.6g}' for c in record['center'])})",
             f"grid: {where}, {' x '.join(map(str, g['shape']))} = {g['points']} points over ({span}); "
             f"{record['fluid_points']} in the fluid, {record['inside_points']} inside (masked)"]
    if record["speed_max"] is not None:
        lines.append(f"fluid speed |u|: min {record['speed_min']:.6g}, max {record['speed_max']:.6g} (lab frame)")
    error = record["interior_velocity_error"]
    lines.append("interior rigid-motion error (per largest surface speed): "
                 + ("n/a (no point inside)" if error is None else f"{error:.2e}"))
    for key, what in (("out", "grid with velocity, pressure, inside"), ("plot", "plot")):
        if record[key] is not None:
            lines.append(f"{what} -> {record[key]}")
    return "\n".join(lines)
