"""``bem mesh SHAPE [params] -o FILE``: write one of the built-in meshes.

Shapes and the options each takes (lengths in the user's units, angles in
degrees):

=====================  =====================================================
sphere                 --radius --subdivisions
ellipsoid              --semi-axes A B C --elements
capsule                --radius --length (tip to tip) --elements
two-spheres            --radius (a) --beta (b = beta a) --distance --subdivisions
two-spheres-circle     --radius --beta --orbit-radius --theta --subdivisions
scallop                --radius --length (each arm, tip to tip) --theta
                       --gap --elements (per arm)
legendre-sphere        --radius --coefficients N:C ... --subdivisions
=====================  =====================================================

Every shape also takes ``--flat`` (flat triangles instead of curved 6-node
elements) and ``--json``.  Unset options take the generator's defaults
(:mod:`meshes`).
"""
from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

import numpy as np

import meshes
from bem.geometry import Surface
from bem.formats import CURVED_FORMATS, SUPPORTED, format_for
from cli import checks
from cli.records import json_text

_OPTIONS = {
    "sphere": ("radius", "subdivisions"),
    "ellipsoid": ("semi_axes", "elements"),
    "capsule": ("radius", "length", "elements"),
    "two-spheres": ("radius", "beta", "distance", "subdivisions"),
    "two-spheres-circle": ("radius", "beta", "orbit_radius", "theta", "subdivisions"),
    "scallop": ("radius", "length", "theta", "gap", "elements"),
    "legendre-sphere": ("radius", "coefficients", "subdivisions"),
}
_DEFAULT_BETA = 2.0   # b = beta a, the generators' default b = 2 for a = 1
_GENERATORS = {"sphere": meshes.sphere, "ellipsoid": meshes.ellipsoid, "capsule": meshes.capsule,
               "two-spheres": meshes.two_spheres_line, "two-spheres-circle": meshes.two_spheres_circle,
               "scallop": meshes.scallop, "legendre-sphere": meshes.legendre_sphere}
_KEYWORDS = {"radius": ("radius", "a"), "length": ("length", "arm_length"), "elements": ("elements", "elements_per_arm"),
             "semi_axes": ("semi_axes",), "subdivisions": ("subdivisions",), "distance": ("distance",),
             "orbit_radius": ("orbit_radius",), "theta": ("theta",), "gap": ("gap",)}


def _defaults(option: str) -> str:
    """``(default ...)`` of a command-line option, read off the generators' signatures."""
    values = {}
    for shape, generator in _GENERATORS.items():
        if option not in _OPTIONS[shape]:
            continue
        parameters = inspect.signature(generator).parameters
        keyword = next(k for k in _KEYWORDS[option] if k in parameters)
        value = parameters[keyword].default
        if option == "theta":
            value = round(float(np.degrees(value)), 6)
        values[shape] = ("one radius of clearance" if value is None
                         else " ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value:g}")
    if len(set(values.values())) == 1:
        return f"(default {next(iter(values.values()))})"
    return "(default " + ", ".join(f"{v} for {k}" for k, v in values.items()) + ")"


def _coefficient(text: str) -> tuple[int, float]:
    """``"N:C"`` -> ``(N, C)``."""
    try:
        degree, value = text.split(":")
        return int(degree), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"coefficient '{text}' must be DEGREE:VALUE, e.g. 2:0.05")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``mesh`` subcommand to ``subparsers``; its handler is ``run`` (``handler`` default)."""
    p = subparsers.add_parser(
        "mesh", help="write a built-in mesh (sphere, ellipsoid, capsule, swimmers)",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("shape", choices=list(_OPTIONS), help="body to mesh")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help=f"output file; format from the extension ({', '.join(SUPPORTED)})")
    p.add_argument("--radius", type=float, help=f"radius a {_defaults('radius')}")
    p.add_argument("--subdivisions", type=int,
                   help=f"icosphere levels: 20 * 4**N elements per sphere {_defaults('subdivisions')}")
    p.add_argument("--semi-axes", type=float, nargs=3, metavar=("A", "B", "C"),
                   help=f"ellipsoid semi-axes along x, y, z {_defaults('semi_axes')}")
    p.add_argument("--elements", type=int, help=f"element count (per arm for the scallop) {_defaults('elements')}")
    p.add_argument("--length", type=float, help=f"capsule / scallop arm length, tip to tip {_defaults('length')}")
    p.add_argument("--beta", type=float, help=f"second sphere radius b = beta a (default {_DEFAULT_BETA:g})")
    p.add_argument("--distance", type=float, help=f"centre distance of the two spheres {_defaults('distance')}")
    p.add_argument("--orbit-radius", type=float,
                   help=f"radius R of the circle the spheres sit on {_defaults('orbit_radius')}")
    p.add_argument("--theta", type=float,
                   help=f"angle in degrees (rotator position / scallop half-opening) {_defaults('theta')}")
    p.add_argument("--gap", type=float,
                   help=f"scallop hinge gap: near tips at gap/2 from the hinge {_defaults('gap')}")
    p.add_argument("--coefficients", type=_coefficient, nargs="+", metavar="N:C",
                   help="Legendre coefficients c_n of R = a (1 + sum c_n P_n(cos theta))")
    p.add_argument("--flat", action="store_true", help="flat triangles instead of curved 6-node elements")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(handler=run)
    return p


def _build(shape: str, o: dict) -> Surface:
    """The generator call for ``shape`` with the set options ``o`` (CLI names, theta in degrees)."""
    curved = not o.pop("flat")
    kw = {k: v for k, v in o.items() if v is not None}
    if "theta" in kw:
        kw["theta"] = np.radians(kw["theta"])
    if shape == "sphere":
        return meshes.sphere(curved=curved, **kw)
    if shape == "ellipsoid":
        return meshes.ellipsoid(curved=curved, **kw)
    if shape == "capsule":
        return meshes.capsule(curved=curved, **kw)
    if shape == "legendre-sphere":
        if "coefficients" in kw:
            kw["coefficients"] = dict(kw["coefficients"])
        return meshes.legendre_sphere(curved=curved, **kw)
    if shape == "scallop":
        rename = {"length": "arm_length", "elements": "elements_per_arm"}
        return meshes.scallop(curved=curved, **{rename.get(k, k): v for k, v in kw.items()})
    a = kw.pop("radius", 1.0)
    b = a * kw.pop("beta", _DEFAULT_BETA)
    if shape == "two-spheres":
        return meshes.two_spheres_line(a, b, curved=curved, **kw)
    return meshes.two_spheres_circle(a, b, curved=curved, **kw)


def _elements(shape: str, o: dict) -> int:
    """The element count ``_build`` gives for ``shape`` with the set options ``o``, known before meshing
    (the generators' defaults for the rest): ``20 * 4**subdivisions`` a sphere, ``elements`` a body
    (per arm of the scallop's two)."""
    parameters = inspect.signature(_GENERATORS[shape]).parameters

    def value(option: str) -> int:
        if o.get(option) is not None:
            return int(o[option])
        return int(parameters[next(k for k in _KEYWORDS[option] if k in parameters)].default)
    if "subdivisions" in _OPTIONS[shape]:
        return (2 if shape.startswith("two-spheres") else 1) * 20 * 4 ** value("subdivisions")
    return (2 if shape == "scallop" else 1) * value("elements")


def run(args: argparse.Namespace) -> int:
    """Generate ``args.shape`` and write it to ``args.output``; 0 on success, 2 on bad input."""
    from bem.mesh_io import check_file_fits, write  # meshio loads here, not with the options (`bem mesh --help`)

    given = {k for k in ("radius", "subdivisions", "semi_axes", "elements", "length", "beta",
                         "distance", "orbit_radius", "theta", "gap", "coefficients")
             if getattr(args, k) is not None}
    allowed = set(_OPTIONS[args.shape])
    extra = sorted(given - allowed)
    if extra:
        names = ", ".join("--" + e.replace("_", "-") for e in extra)
        takes = ", ".join("--" + e.replace("_", "-") for e in _OPTIONS[args.shape])
        print(f"bem mesh: error: {names} does not apply to {args.shape} (it takes {takes})",
              file=sys.stderr)
        return 2
    try:
        checks.output_file("-o", args.output, SUPPORTED)
        format_for(args.output)
        options = {k: getattr(args, k) for k in allowed}
        check_file_fits(_elements(args.shape, options), args.output)  # before meshing
        options["flat"] = args.flat
        surface = _build(args.shape, options)
        write(surface, args.output)
    except ValueError as error:
        print(f"bem mesh: error: {error}", file=sys.stderr)
        return 2
    curved = not args.flat and Path(args.output).suffix in CURVED_FORMATS  # flat formats store corners only
    record = {"shape": args.shape, "elements": surface.n_elements, "bodies": surface.n_bodies,
              "curved": curved, "file": str(args.output)}
    if args.json:
        print(json_text(record))
    elif not args.quiet:
        kind = "curved 6-node" if record["curved"] else "flat"
        body_word = "body" if record["bodies"] == 1 else "bodies"
        print(f"{args.shape}: {record['elements']} {kind} elements, {record['bodies']} "
              f"{body_word} -> {record['file']}")
    return 0
