"""Views of the result objects for notebooks and pipelines.

:class:`bem.towed.TowedSolution` and :class:`bem.swimming.SwimResult` hold
numpy arrays of every sample and element; their methods ``__repr__``,
``to_dict``, ``to_dataframe`` (and ``time_series``, ``to_pyvista``) call the
functions here:

* a summary of a few lines (what was solved, key numbers with units,
  success and message, wall time) instead of the arrays;
* a JSON-safe dict (Python lists, floats, ints, bools and strings; NaN and
  infinities become None) whose keys are those of ``bem resistance --json``
  and ``bem swim --json`` for the same quantities;
* the flat form of such a record (:func:`flatten`), the one naming of the
  columns of a sweep's CSV (``bem sweep --out``) and of ``bem.sweep`` (its
  records and DataFrame): ``net_velocity.z`` is the ``net_velocity[2]`` of the
  JSON record; :data:`SWIM_FIELDS` names every field with its unit;
* pandas tables and a pyvista mesh, the optional extras ``dataframe`` and
  ``viz``, imported only when asked for; a table carries its units (and the
  viscosity, Re_p, length) in ``DataFrame.attrs``.

Units are the caller's: lengths, times and the viscosity mu as given, so R
is in mu x length (force per velocity), mu x length^2 (coupling) and
mu x length^3 (torque per angular velocity), and a traction per unit
generalised velocity is in mu / length (translation) or mu (rotation).
"""
from __future__ import annotations

import dataclasses
import importlib
import math
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import pandas
    import pyvista

    from bem.swimming import SwimResult
    from bem.towed import TowedSolution

DOF_NAMES = ("Ux", "Uy", "Uz", "Ox", "Oy", "Oz")
"""Components of the generalised velocity ``V = (U, Omega)``, the order of every 6-vector and 6x6 matrix."""

_EXTRAS = {"pandas": "dataframe", "pyvista": "viz"}

# The 6-node element (corners 0 1 2, edge nodes 3 4 5 on edges 0-1, 1-2, 2-0) as four flat
# triangles through its nodes, each ordered like the element (normal into the fluid): the three
# corner triangles, then the middle one.
_SUB_TRIANGLES = np.array([[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]])


def json_safe(value: Any) -> Any:
    """``value`` with arrays as nested lists, numpy scalars as Python ones and NaN / +-inf as None.

    Dicts, lists and tuples are converted recursively (tuples become lists),
    so ``json.dumps(json_safe(x), allow_nan=False)`` succeeds for any mix of
    them with numbers, strings, bools and None.
    """
    if isinstance(value, dict):
        return {str(key): json_safe(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(item) for item in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def optional(module: str, what: str) -> ModuleType:
    """Import the optional dependency ``module`` for ``what``, or say which extra installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"{what} needs {module}: pip install 'stokes-bem[{_EXTRAS[module]}]'") from None


def _vector(values: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def _labelled(names: tuple[str, ...], values: np.ndarray) -> str:
    return " ".join(f"{name} {v:.6g}" for name, v in zip(names, values))


def _shape(array: np.ndarray) -> str:
    return "(" + ", ".join(str(n) for n in array.shape) + ")"


# --------------------------------------------------------------------------
# towed rigid bodies


def grand_labels(bodies: int) -> tuple[str, ...]:
    """Labels of the 6K generalised velocities, ``Ux0 .. Oz0 Ux1 ..`` (body index last)."""
    return tuple(f"{name}{k}" for k in range(bodies) for name in DOF_NAMES)


def towed_summary(sol: TowedSolution) -> str:
    """A few lines on a towed solve: size, diagonal of R, solver quality, status, time."""
    d = sol.diagnostics
    bodies = sol.surface.n_bodies
    diagonal = np.diag(sol.resistance)
    lines = [
        f"TowedSolution: {sol.surface.n_elements} elements, {bodies} bod{'y' if bodies == 1 else 'ies'}, "
        f"viscosity {sol.viscosity:.6g}, center {_vector(sol.center)}",
        f"  diag R, translation (mu x length): {_labelled(DOF_NAMES[:3], diagonal[:3])}",
        f"  diag R, rotation (mu x length^3):  {_labelled(DOF_NAMES[3:], diagonal[3:])}",
        f"  hydrodynamic (F, L about center) = -R V; Stokes radius {sol.stokes_radius:.6g} (length)",
        f"  solver {d.method}: {d.iterations} iterations, residual {d.residual:.2e}, "
        f"asymmetry {d.asymmetry:.2e}, interior velocity error {d.interior_velocity_error:.2e}",
        *([f"  flat facets: volume {d.facet_error:.2e} off a smooth fit through the vertices: the facets, not "
           "the solver, bound the error (bem.resistance(..., curve=True) solves on the fit)"] if d.geometry_bound
          else []),
        f"  success {d.success}: {d.message}",
        f"  seconds {sol.seconds:.3g} (assembly {d.assembly_seconds:.3g}, solve {d.solve_seconds:.3g})",
        f"  arrays: resistance {_shape(sol.resistance)}, grand_resistance {_shape(sol.grand_resistance)}, "
        f"traction {_shape(sol.traction)}; to_dict(), to_dataframe(), to_pyvista()",
    ]
    return "\n".join(lines)


def towed_dict(sol: TowedSolution) -> dict:
    """JSON-safe summary of a towed solve (no per-element arrays: see :func:`towed_polydata`).

    Keys as in ``bem resistance --json``: resistance, mobility, center,
    viscosity, elements, bodies, body_centers, stokes_radius,
    grand_resistance (here for one body too), diagnostics (the fields of
    :class:`bem.towed.Diagnostics` and its ``geometry_bound``), seconds.
    """
    return json_safe({
        "resistance": sol.resistance,
        "mobility": sol.mobility,
        "center": sol.center,
        "viscosity": sol.viscosity,
        "elements": sol.surface.n_elements,
        "bodies": sol.surface.n_bodies,
        "body_centers": sol.body_centers,
        "stokes_radius": sol.stokes_radius,
        "grand_resistance": sol.grand_resistance,
        "diagnostics": {**dataclasses.asdict(sol.diagnostics), "geometry_bound": sol.diagnostics.geometry_bound},
        "seconds": sol.seconds,
    })


def towed_frame(sol: TowedSolution, grand: bool = False) -> pandas.DataFrame:
    """R as a labelled table: columns the velocity components, rows the conjugate force/torque
    components (row ``Ux`` is the x force), hydrodynamic (F, L) = -R V.

    ``grand=True``: the 6K x 6K grand resistance, labels ``Ux0 .. Oz0 Ux1 ..``
    (each body about its own volume centroid).  ``attrs``: ``viscosity``, ``center``
    (the reference point of V, (3,)), ``units`` of the blocks (translation mu x length,
    coupling mu x length^2, rotation mu x length^3) and ``sign``.
    """
    pd = optional("pandas", "to_dataframe")
    matrix = sol.grand_resistance if grand else sol.resistance
    labels = list(grand_labels(sol.surface.n_bodies) if grand else DOF_NAMES)
    frame = pd.DataFrame(matrix, index=pd.Index(labels, name="force/torque"), columns=labels)
    frame.attrs.update(viscosity=sol.viscosity, center=sol.center.tolist(),
                       units={"translation": "mu x length", "coupling": "mu x length^2",
                              "rotation": "mu x length^3"},
                       sign="hydrodynamic (F, L) = -R V" + ("" if grand else " (L about center)"))
    return frame


def towed_polydata(sol: TowedSolution) -> pyvista.PolyData:
    """The surface as a ``pyvista.PolyData`` of flat triangles with the traction fields.

    Each curved 6-node element becomes the 4 flat triangles through its
    six nodes (the corner triangles and the middle one, oriented like the
    element: normals into the fluid), so the mesh keeps the curved shape to
    second order; PolyData holds linear cells only.  Cell data, one value
    per triangle (repeated over an element's four): ``traction_Ux`` ..
    ``traction_Oz`` (3-vectors, the traction on the body per unit component
    of V about ``center``, as ``bem resistance --out`` writes), ``body`` and
    ``element`` (the index of the 6-node element in ``sol.surface``).  Field
    data: ``viscosity``, ``center`` (the reference point of V) and
    ``resistance`` (6 x 6), as ``bem resistance --out`` writes them.
    """
    pv = optional("pyvista", "to_pyvista")
    surface = sol.surface
    triangles = surface.elements[:, _SUB_TRIANGLES].reshape(-1, 3)
    faces = np.hstack([np.full((triangles.shape[0], 1), 3), triangles]).ravel()
    mesh = pv.PolyData(surface.nodes, faces)
    element = np.repeat(np.arange(surface.n_elements), _SUB_TRIANGLES.shape[0])
    mesh.cell_data["body"] = surface.body[element]
    mesh.cell_data["element"] = element
    for c, name in enumerate(DOF_NAMES):
        mesh.cell_data[f"traction_{name}"] = sol.traction[element, :, c]
    mesh.field_data["viscosity"] = [sol.viscosity]
    mesh.field_data["center"] = sol.center
    mesh.field_data["resistance"] = sol.resistance
    return mesh


# --------------------------------------------------------------------------
# swimmers


def inertia_label(result: SwimResult) -> str:
    """``Re_p = x`` for a stroke; ``finite inertia`` for a swimmer with none (Re_p is not defined)."""
    return f"Re_p = {result.re_p:.4g}" if result.stroke else "finite inertia"


def swim_summary(result: SwimResult) -> str:
    """A few lines on a swim: sampling, the net motions of the three solutions, status, time."""
    sampled = result.sampled
    regime = (f"Re_p = {result.re_p:.6g}, period {result.period:.6g} (time)" if result.stroke else
              f"no stroke (Re_p not defined), period {result.period:.6g} (time sampling only)")
    lines = [f"SwimResult: {regime}, {len(sampled.records)} "
             f"samples of {sampled.records[0].elements} elements, {sampled.distinct_shapes} distinct shapes solved"]
    if result.finite is not None:
        f = result.finite
        lines.append(f"  {'finite Re_p' if result.stroke else 'finite inertia'}: periodic state "
                     f"{'reached' if f.success else 'NOT reached'} after "
                     f"{f.periods} periods (distance {f.change:.2e})")
    lines += ["  net motion per period, lab frame: U (length/time), Omega (rad/time)",
              f"    {inertia_label(result):<14s} U {_vector(result.net_velocity)}  "
              f"Omega {_vector(result.net_angular_velocity)}",
              f"    Stokes limit   U {_vector(result.stokes_net_velocity)}  "
              f"Omega {_vector(result.stokes_net_angular_velocity)}"]
    if result.net_velocity_per_re_p is None:
        lines.append("    d/dRe_p: none (with gravity the weight tilts the body at the same order)")
    else:
        lines.append(f"    d/dRe_p        U {_vector(result.net_velocity_per_re_p)}  "
                     f"Omega {_vector(result.net_angular_velocity_per_re_p)}")
    lines += [f"  success {result.success}: {result.message}",
              f"  seconds {result.seconds:.3g} (sampling {sampled.seconds:.3g}); "
              "time_series(), to_dict(), to_dataframe()"]
    return "\n".join(lines)


class Field(NamedTuple):
    """One field of an output record: its unit and what it is, with its sign convention."""

    unit: str
    """``length``, ``time``, ``length/time``, ``rad/time``, ``mass/length^3``, ``mass/(length time)``
    (the caller's units), ``s`` (wall time), ``1`` (a number without unit), or empty (text, a flag, a group)."""
    meaning: str
    """What the field holds: its frame, sign convention and when it is null."""


_VECTOR = "lab-frame (x, y, z), a mean over one period that starts with the body frame aligned with the lab frame"

SWIM_FIELDS: dict[str, Field] = {
    "Re_p": Field("1", "particle Reynolds number rho_p a^2 omega / mu; null without a stroke (not defined), "
                       "NaN in a DataFrame's column"),
    "stroke": Field("", "false for a swimmer with no stroke: its period sets only the time sampling, and the "
                        "finite-inertia motion is its terminal motion"),
    "period": Field("time", "period T = 2 pi / omega of the stroke"),
    "length": Field("length", "reference length a of Re_p (a built-in's radius)"),
    "density": Field("mass/length^3", "body density rho_p (0 in the Stokes limit)"),
    "viscosity": Field("mass/(length time)", "dynamic viscosity mu"),
    "net_velocity": Field("length/time", f"net velocity <U> of P at the run's Re_p, {_VECTOR}: the finite-Re_p "
                                         "periodic state (the Stokes limit at Re_p = 0); positive along +axis"),
    "net_angular_velocity": Field("rad/time", "net angular velocity <Omega> as net_velocity, right-handed"),
    "stokes_net_velocity": Field("length/time", f"<U> in the Stokes limit, Re_p = 0, {_VECTOR} (0 for a "
                                                "reciprocal stroke without gravity)"),
    "stokes_net_angular_velocity": Field("rad/time", "<Omega> in the Stokes limit, as stokes_net_velocity"),
    "first_order": Field("", "null with gravity (the weight tilts the body at the same order: no slope), "
                             "else the two slopes below"),
    "first_order.net_velocity_per_Re_p": Field("length/time", f"first-order slope d<U>/dRe_p at Re_p = 0, {_VECTOR}"),
    "first_order.net_angular_velocity_per_Re_p": Field("rad/time", "slope d<Omega>/dRe_p, as the one above"),
    "samples": Field("1", "K equispaced samples of the period"),
    "elements": Field("1", "elements of the surface at t = 0"),
    "distinct_shapes": Field("1", "towed problems solved (samples of one shape share one)"),
    "volume_change": Field("1", "max over the samples of |V(t) / V(0) - 1|"),
    "centroid_rate_mismatch": Field("1", "spectral centroid rate against the Reynolds-transport rate, relative"),
    "stroke_interpolation_error": Field("1", "shape velocity between the samples against their interpolant, "
                                             "relative to the largest node speed"),
    "slope_sampling_error": Field("1", "how far the slope moves without the samples' two highest harmonics, "
                                       "relative; null with gravity or below 6 samples"),
    "finite": Field("", "null at Re_p = 0, else the finite-Re_p integration:"),
    "finite.periods": Field("1", "periods integrated"),
    "finite.success": Field("", "the periodic state was reached"),
    "finite.change": Field("1", "distance of the last period from the periodic state, relative"),
    "finite.relaxation_time": Field("time", "slowest relaxation time of the motion"),
    "success": Field("", "every towed solve met its tolerance, the periodic state was reached and the slope "
                         "is resolved"),
    "message": Field("", "what fell short, or that nothing did"),
    "seconds": Field("s", "wall time of the run"),
    "towed_seconds": Field("s", "wall time of the towed solves, summed over processes"),
}
"""The fields of a swimmer's record (:func:`swim_dict`, ``SwimResult.to_dict()``, ``bem swim --json``),
by their flat name (:func:`flatten`); docs/guide/outputs.md renders this table."""

_AXES = ("x", "y", "z")


def flatten(record: dict) -> dict:
    """The flat form of a JSON record, one column per number: the CSV row and DataFrame record.

    The ``parameters`` of a sweep point come first, under their own names;
    then every other field by its path of keys joined by ``.``
    (``first_order.net_velocity_per_Re_p``), a list of 3 numbers as its
    components ``.x .y .z`` and of 6 as ``.Ux .. .Oz`` (:data:`DOF_NAMES`),
    any other list as one text of its items joined by spaces; a null
    (a group or value that does not apply) stays one column, None.

    Raises
    ------
    ValueError
        a parameter has the name of a field and another value; ``Re_p`` varied is the run's Re_p (to
        round-off: the column holds the run's).
    """
    row = dict(record.get("parameters", {}))

    def add(name: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                add(f"{name}.{key}", item)
            return
        if isinstance(value, (list, tuple)) and len(value) in (3, 6) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) or v is None for v in value):
            for axis, item in zip(_AXES if len(value) == 3 else DOF_NAMES, value):
                row[f"{name}.{axis}"] = item
            return
        if isinstance(value, (list, tuple)):
            value = " ".join(map(str, value))
        if name in row and not _same(row[name], value):
            raise ValueError(f"the parameter {name!r} = {row[name]!r} has the name of a field of the record, "
                             f"which is {value!r}: rename the parameter")
        row[name] = value

    for key, value in json_safe(record).items():
        if key != "parameters":
            add(key, value)
    return row


def _same(a: Any, b: Any) -> bool:
    """Equal, or numbers equal to round-off (a Re_p given, and the Re_p of the density it set)."""
    numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b))
    return a == b or numbers and math.isclose(a, b, rel_tol=1e-12)


def field_of(column: str, fields: dict[str, Field]) -> Field | None:
    """The field of ``fields`` a flat column belongs to: itself, or the nearest group it is in (the
    components ``.x`` .. ``.Oz`` are their vector's); None for a sweep's parameter."""
    parts = column.split(".")
    for n in range(len(parts), 0, -1):
        if (field := fields.get(".".join(parts[:n]))) is not None:
            return field
    return None


def records_frame(rows: list[dict], fields: dict[str, Field]) -> pandas.DataFrame:
    """Flat records (:func:`flatten`) as a DataFrame, a column per flat name, in the order first met.

    A column of numbers and nulls holds NaN for null (an all-null one too, e.g. ``Re_p`` without a
    stroke).  ``attrs``: ``units`` (column -> unit of :data:`SWIM_FIELDS` or ``fields``, for the columns
    it names), and ``Re_p``, ``length``, ``viscosity``: the value every row shares, or None when the
    rows differ (then read the column).
    """
    pd = optional("pandas", "frame=True")
    columns = list(dict.fromkeys(key for row in rows for key in row))
    frame = pd.DataFrame.from_records(rows, columns=columns)
    for column in columns:
        values = [row.get(column) for row in rows]
        if all(v is None or isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) and \
                any(v is None for v in values):
            frame[column] = np.array([np.nan if v is None else float(v) for v in values])
    known = {**SWIM_FIELDS, **fields}
    units = {column: field.unit for column in columns if (field := field_of(column, known)) is not None}
    frame.attrs["units"] = units
    for name in ("Re_p", "length", "viscosity"):
        shared = {row.get(name) for row in rows}
        frame.attrs[name] = shared.pop() if len(shared) == 1 else None
    return frame


def swim_dict(result: SwimResult) -> dict:
    """JSON-safe summary of a swim (no time series: see :func:`swim_time_series`).

    The fields of :data:`SWIM_FIELDS`, with their units, in that order: the
    record of ``bem swim --json`` (which adds its own), nested as there;
    :func:`flatten` gives the flat names of a sweep's CSV and DataFrame.
    """
    sampled = result.sampled
    return json_safe({
        "Re_p": result.re_p if result.stroke else None,
        "stroke": result.stroke,
        "period": result.period,
        "length": result.length,
        "density": result.density,
        "viscosity": result.viscosity,
        "net_velocity": result.net_velocity,
        "net_angular_velocity": result.net_angular_velocity,
        "stokes_net_velocity": result.stokes_net_velocity,
        "stokes_net_angular_velocity": result.stokes_net_angular_velocity,
        "first_order": None if result.net_velocity_per_re_p is None else {
            "net_velocity_per_Re_p": result.net_velocity_per_re_p,
            "net_angular_velocity_per_Re_p": result.net_angular_velocity_per_re_p},
        "samples": len(sampled.records),
        "elements": sampled.records[0].elements,
        "distinct_shapes": sampled.distinct_shapes,
        "volume_change": sampled.volume_change,
        "centroid_rate_mismatch": sampled.centroid_rate_mismatch,
        "stroke_interpolation_error": sampled.stroke_interpolation_error,
        "slope_sampling_error": result.slope_sampling_error,
        "finite": None if result.finite is None else {
            "periods": result.finite.periods, "success": result.finite.success,
            "change": result.finite.change, "relaxation_time": result.finite.relaxation_time},
        "success": result.success,
        "message": result.message,
        "seconds": result.seconds,
        "towed_seconds": sum(r.seconds for r in sampled.records),
    })


def swim_time_series(result: SwimResult) -> tuple[tuple[str, ...], np.ndarray]:
    """Column names and the (K, 13) or (K, 19) table of one period, body-frame components.

    ``t`` (the sample times from the period's start), ``Ux .. Oz`` (finite
    Re_p periodic state; the Stokes limit when Re_p = 0), ``v0_Ux .. v0_Oz``
    (Stokes limit), ``v1_Ux .. v1_Oz`` (first-order correction at the Re_p
    the samples were taken at: the run's, or 1 when it is 0; absent with
    gravity).  U in length/time, Omega in rad/time.
    """
    motion = result.finite if result.finite is not None else result.stokes
    header = ["t", *DOF_NAMES, *(f"v0_{name}" for name in DOF_NAMES)]
    columns = [motion.times[:, None], motion.v, result.stokes.v]
    if result.first_order is not None:
        header += [f"v1_{name}" for name in DOF_NAMES]
        columns.append(result.first_order.v1)
    return tuple(header), np.hstack(columns)


def swim_frame(result: SwimResult) -> pandas.DataFrame:
    """:func:`swim_time_series` as a table, the columns of ``bem swim --out``.

    ``attrs``: ``Re_p`` (None without a stroke), ``length``, ``period``, ``density``,
    ``viscosity``, ``frame`` ("body": the components' axes) and ``units`` (column -> unit).
    """
    pd = optional("pandas", "to_dataframe")
    header, table = swim_time_series(result)
    frame = pd.DataFrame(table, columns=list(header))
    units = {name: "time" if name == "t" else "length/time" if name.split("_")[-1][0] == "U" else "rad/time"
             for name in header}
    frame.attrs.update(Re_p=result.re_p if result.stroke else None, length=result.length, period=result.period,
                       density=result.density, viscosity=result.viscosity, frame="body", units=units)
    return frame
