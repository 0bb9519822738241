"""``bem resistance [MESH] [--viscosity MU] [--center X Y Z] [--curve] [--json] [--out FILE.vtu]``.

The resistance of the rigid bodies in MESH (any format meshio or trimesh
reads; several closed components are several bodies).  Without MESH it
solves the built-in default, a curved unit sphere of 1280 elements, and
prints the error against Stokes' exact 6 pi mu a and 8 pi mu a^3.

Flat facets (STL, OBJ, ... 3-node triangles) are an error of the geometry
that the solver's diagnostics do not see: the output gives the facets'
volume difference from a smooth fit through their vertices (the resistance
is off by about 0.4 to 1.2 times it on a sphere) and says when it, not the
solver, bounds the error.  ``--curve`` solves on that fit instead: curved
6-node elements whose edge nodes lie on the curved PN triangles of the
vertex normals (bem.geometry.curved_fit; a 1280-facet sphere's drag goes
from 3.3e-3 to 1.9e-5 off, tests/test_mesh_io.py).

Sign convention: the hydrodynamic force and torque (about the center) on the
body moving with V = (Ux, Uy, Uz, Ox, Oy, Oz) are -R V.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from typing import TYPE_CHECKING

import numpy as np

import meshes
from bem.failures import NotConvergedWarning, ProblemTooLarge
from bem.geometry import MeshError
from cli import checks
from cli.records import json_text

if TYPE_CHECKING:
    from bem.towed import TowedSolution

DEFAULT_SUBDIVISIONS = 3
_LABELS = ("Ux", "Uy", "Uz", "Ox", "Oy", "Oz")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("resistance", help="resistance matrix and tractions of rigid bodies",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mesh", nargs="?", help="surface mesh file (default: built-in curved unit sphere)")
    p.add_argument("--viscosity", type=float, default=1.0, metavar="MU", help="dynamic viscosity (default 1)")
    p.add_argument("--center", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="reference point for torques (default: volume centroid)")
    add_method_option(p)
    p.add_argument("--curve", action="store_true",
                   help="raise flat (3-node) input to curved 6-node elements by a smooth fit to the vertex normals")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no status line on stderr")
    p.add_argument("--out", metavar="FILE.vtu", help="write the six traction fields per unit velocity")
    p.set_defaults(handler=run)
    return p


def add_method_option(p: argparse.ArgumentParser) -> None:
    """``--method``, the single-layer operator and its solve (bem.single_layer.METHODS, written out here:
    the solver is not loaded for the options)."""
    p.add_argument("--method", choices=("auto", "dense", "hmatrix", "lu", "gmres"), default="auto",
                   help="operator and solver: dense (LU, or GMRES on the dense matrix above 7000 elements), "
                        "hmatrix (hierarchical matrix, GMRES), lu or gmres (dense, forced); default auto: dense "
                        "up to the measured crossover, hmatrix above")


def run(args: argparse.Namespace) -> int:
    # the solver loads here, not with the options: `bem resistance --help` answers at once
    from bem.arguments import reference_point
    from bem.single_layer import check_memory
    from bem.geometry import curved_fit
    from bem.mesh_io import check_file_fits, load_surface, write_vtu
    from bem.towed import solve_towed

    try:
        checks.output_file("--out", args.out, (".vtu",))
        checks.positive("--viscosity", args.viscosity)
        checks.finite_point("--center", args.center)
        if args.mesh is None:
            if args.curve:
                raise ValueError("--curve: the built-in sphere is curved already; give a flat MESH to fit")
            surface = meshes.sphere(radius=1.0, subdivisions=DEFAULT_SUBDIVISIONS)
            name, notes = f"built-in curved unit sphere ({surface.n_elements} elements)", ()
        else:
            loaded = load_surface(args.mesh)
            surface, name, notes = loaded.surface, loaded.name, loaded.notes
            if args.curve:
                surface = curved_fit(surface, f"--curve: {name}")
                notes = (*notes, f"--curve: {surface.n_elements} flat elements raised to curved 6-node "
                                 "elements (edge nodes on the PN triangles of the vertex normals)")
        if args.center is not None:
            reference_point("--center", args.center, surface.nodes)
        if args.out is not None:
            check_file_fits(surface.n_elements, args.out, 3 * len(_LABELS))
        method = check_memory(surface.n_elements, args.method, n_rhs=6 * surface.n_bodies)
        for note in notes:
            print(f"bem resistance: {name}: {note}", file=sys.stderr)
        if not args.quiet:
            print(f"bem resistance: {surface.n_elements} elements, {surface.n_bodies} "
                  f"bod{'y' if surface.n_bodies == 1 else 'ies'}, {3 * surface.n_elements} unknowns, "
                  f"{method} solve ...", file=sys.stderr, flush=True)
        center = None if args.center is None else np.array(args.center)
        with warnings.catch_warnings():  # a shortfall is reported once, as the failure line below
            warnings.simplefilter("ignore", NotConvergedWarning)
            sol = solve_towed(surface, viscosity=args.viscosity, center=center, method=method)
        if args.out is not None:
            fields = {f"traction_{lab}": sol.traction[:, :, c] for c, lab in enumerate(_LABELS)}
            write_vtu(args.out, surface, fields, {"viscosity": sol.viscosity, "center": sol.center,
                                                  "resistance": sol.resistance})
    except (MeshError, ProblemTooLarge, ValueError) as error:
        print(f"bem resistance: error: {error}", file=sys.stderr)
        return 2
    exact = _exact_sphere(args.viscosity) if args.mesh is None else None
    if args.json:
        print(json_text(_record(sol, name, notes, exact)))
    else:
        print(_table(sol, name, exact))
        if args.out is not None:
            print(f"tractions per unit velocity -> {args.out}")
    if not sol.diagnostics.success:
        print(f"bem resistance: failed: {sol.diagnostics.message}", file=sys.stderr)
        return 1
    return 0


def _exact_sphere(viscosity: float) -> np.ndarray:
    """Stokes' law for the unit sphere: diag(6 pi mu a x3, 8 pi mu a^3 x3)."""
    return np.diag([6 * np.pi * viscosity] * 3 + [8 * np.pi * viscosity] * 3)


def _record(sol: TowedSolution, name: str, notes: tuple[str, ...], exact: np.ndarray | None) -> dict:
    """The ``--json`` record: ``mesh``, the library's fields (:func:`bem.results.towed_dict`), ``notes``,
    and for the built-in sphere Stokes' law and the relative error of diag R."""
    out = {"mesh": name, **sol.to_dict(), "notes": list(notes)}
    if exact is not None:
        out["exact_resistance"] = exact.tolist()
        out["relative_error"] = (np.diag(sol.resistance) / np.diag(exact) - 1).tolist()
    return out


def _matrix(m: np.ndarray, labels: tuple[str, ...]) -> str:
    """Rows of ``m``; an entry below 1e-12 of ``sqrt(|m_ii m_jj|)`` prints as 0 (round-off).

    The scale is per entry, so the rotation block (~ mu a^3) of a small body
    is not blanked against the translation block (~ mu a) in any units.
    """
    d = np.sqrt(np.abs(np.diag(m)))
    m = np.where(np.abs(m) < 1e-12 * np.outer(d, d), 0.0, m)
    head = "      " + "".join(f"{lab:>13s}" for lab in labels)
    rows = [f"  {labels[i]:>4s}" + "".join(f"{v:13.6g}" for v in m[i]) for i in range(m.shape[0])]
    return "\n".join([head] + rows)


def _table(sol: TowedSolution, name: str, exact: np.ndarray | None) -> str:
    d = sol.diagnostics
    c = ", ".join(f"{v:.6g}" for v in sol.center)
    lines = [f"mesh: {name}",
             f"elements: {sol.surface.n_elements}   bodies: {sol.surface.n_bodies}   "
             f"viscosity: {sol.viscosity:g}   center: ({c})",
             "",
             "resistance R   (hydrodynamic force and torque about the center = -R V)",
             _matrix(sol.resistance, _LABELS),
             "",
             "mobility R^-1",
             _matrix(sol.mobility, _LABELS),
             "",
             f"Stokes radius tr(R_FU) / (18 pi mu): {sol.stokes_radius:.6g}"]
    if sol.surface.n_bodies > 1:
        labels = tuple(f"{lab}{k}" for k in range(sol.surface.n_bodies) for lab in _LABELS)
        lines += ["", "grand resistance (each body about its own volume centroid)",
                  _matrix(sol.grand_resistance, labels)]
    cond = f"{d.condition:.3g}" if np.isfinite(d.condition) else "n/a"
    lines += ["",
              f"diagnostics: asymmetry |R-R^T|/|R| = {d.asymmetry:.2e}, residual = {d.residual:.2e}, "
              f"condition = {cond}, interior velocity error = {d.interior_velocity_error:.2e}",
              f"solver: {d.method} ({d.iterations} iterations; operator {d.operator_bytes / 2**20:.0f} MiB, "
              f"{d.compression:.3g} of the dense entries); assembly {d.assembly_seconds:.2f} s, "
              f"solve {d.solve_seconds:.2f} s, total {sol.seconds:.2f} s"]
    if d.facet_error is not None:
        bound = ("the facets, not the solver, bound the error; --curve solves on the fit" if d.geometry_bound
                 else "below the solver's own indicators")
        lines.append(f"geometry: flat facets, volume {d.facet_error:.2e} off a smooth fit through the vertices "
                     f"(a sphere's R is off by 0.4 to 1.2 times that): {bound}")
    if exact is not None:
        err = np.diag(sol.resistance) / np.diag(exact) - 1
        lines += [f"exact (Stokes): 6 pi mu a = {exact[0, 0]:.6g}, 8 pi mu a^3 = {exact[3, 3]:.6g}; "
                  f"relative error: translation {np.abs(err[:3]).max():.2e}, "
                  f"rotation {np.abs(err[3:]).max():.2e}"]
    return "\n".join(lines)
