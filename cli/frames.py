"""``bem frames [--example NAME --param value ...] [--frames K] -o DIR``: a built-in's stroke as files.

Writes the built-in swimmer's shapes at ``t_k = k T / K``, k = 0 .. K-1, as
``DIR/frame_000.vtu`` ... (curved 6-node elements, body-frame coordinates:
P at the origin) and ``DIR/swimmer.toml``, the spec that ``bem swim
DIR/swimmer.toml`` reads: the same period, density, viscosity, free
components and the length ``a`` of Re_p as the built-in, so the time series
gives the built-in's Re_p and its answer.  The folder is written whole or
not at all; it must be new or empty.  The squirmer's slip moves no surface
node, so it has no frames.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from bem.atomic import current_umask, unfinished
from cli import checks
from cli.spec import DEFAULT_SAMPLES, DOF_NAMES, SpecError
from cli.swim import add_swimmer_options, swim_spec
from cli.records import json_text

SPEC_NAME = "swimmer.toml"
FRAME_PATTERN = "frame_{k:03d}.vtu"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("frames", help="write a built-in's stroke as a time series of meshes and a spec",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_swimmer_options(p, spec=False)
    p.add_argument("--frames", type=int, default=DEFAULT_SAMPLES, metavar="K",
                   help=f"frames per period (default {DEFAULT_SAMPLES}, at least 4)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="new or empty folder to write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no status line on stderr")
    p.set_defaults(handler=run)
    return p


def _toml(spec_lines: dict) -> str:
    return "".join(f"{key} = {value}\n" for key, value in spec_lines.items())


def run(args: argparse.Namespace) -> int:
    from bem.timeseries import frame_paths, write_frames
    from cli.spec import build_swimmer
    try:
        checks.output_folder("-o", args.output)
        out = Path(args.output)
        if out.is_dir() and any(out.iterdir()):
            raise SpecError(f"-o {args.output}: the folder is not empty: give a new or empty folder")
        if args.frames < 4:
            raise SpecError(f"--frames {args.frames}: must be at least 4")
        spec = swim_spec(args)
        if spec.example == "squirmer":
            raise SpecError("--example squirmer: its slip velocity moves no surface node, so the stroke has "
                            "no frames; choose a swimmer that changes shape")
        swimmer, builtin = build_swimmer(spec)
        frame_paths(swimmer, args.frames, str(out / FRAME_PATTERN))  # fits on the disk, before any is made
        if not args.quiet:
            print(f"bem frames: {spec.name}: {args.frames} frames -> {args.output}", file=sys.stderr, flush=True)
        free = [name for name, f in zip(DOF_NAMES, swimmer.free) if f]
        lines = {
            "time_series": '"frame_*.vtu"',
            "frequency": repr(swimmer.omega),
            "density": repr(swimmer.density),
            "viscosity": repr(swimmer.viscosity),
            "length": f"{swimmer.reference_length!r}     # a in Re_p = rho_p a^2 omega / mu: the built-in's",
            "free": "[" + ", ".join(f'"{name}"' for name in free) + "]",
            "reference_point": "[0.0, 0.0, 0.0]",
            "samples": str(args.frames),
        }
        if any(swimmer.gravity):
            lines["gravity"] = "[" + ", ".join(repr(float(g)) for g in swimmer.gravity) + "]"
        if swimmer.fluid_density:
            lines["fluid_density"] = repr(swimmer.fluid_density)
        parent = out.parent if str(out.parent) else Path(".")
        staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}."))
        try:
            with unfinished(staging):
                paths = write_frames(swimmer, args.frames, str(staging / FRAME_PATTERN))
                header = (f"# {spec.name}, written by bem frames: one period in {args.frames} frames, "
                          f"Re_p = {swimmer.re_p:.6g}\n")
                (staging / SPEC_NAME).write_text(header + _toml(lines))
                os.chmod(staging, 0o777 & ~current_umask())  # mkdtemp makes it 0700
                if out.is_dir():
                    out.rmdir()
                os.replace(staging, out)
        except BaseException as error:
            shutil.rmtree(staging, ignore_errors=True)
            written = Path(os.fsdecode(error.filename)) if isinstance(error, OSError) and error.filename else None
            if written is not None and written.is_relative_to(staging):  # the file as the user will see it
                error.filename = os.fspath(out / written.relative_to(staging))
            raise
    except ValueError as error:
        print(f"bem frames: error: {error}", file=sys.stderr)
        return 2
    record = {"swimmer": spec.name, "frames": len(paths), "folder": str(out), "spec": str(out / SPEC_NAME),
              "Re_p": swimmer.re_p, "length": swimmer.reference_length}
    if args.json:
        print(json_text(record))
    else:
        print(f"{len(paths)} frames and {SPEC_NAME} -> {out}/  (run: bem swim {out / SPEC_NAME})")
    return 0

