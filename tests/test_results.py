"""Result objects for notebooks and pipelines: short repr, JSON-safe dicts, tables, pyvista meshes."""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import meshio
import numpy as np
import pytest

import bem
import meshes
from bem.mesh_io import write_vtu
from bem.results import DOF_NAMES, json_safe
from bem.swimming import swim
from bem.towed import solve_towed
from cli import resistance as cli_resistance
from cli import swim as cli_swim
from cli.spec import SwimSpec
from validation.paper_swimmers import two_spheres


@pytest.fixture(scope="module")
def sphere_solution() -> bem.TowedSolution:
    return solve_towed(meshes.sphere(1, 1))


@pytest.fixture(scope="module")
def pair_solution() -> bem.TowedSolution:
    return solve_towed(meshes.two_spheres_line(1.0, 1.0, distance=4.0, subdivisions=1))


@pytest.fixture(scope="module")
def swim_run() -> tuple[bem.SwimResult, object]:
    builtin = two_spheres(subdivisions=1)
    return swim(builtin.swimmer, samples=8, workers=1), builtin


def _no_arrays(text: str) -> None:
    assert len(text.splitlines()) < 15
    assert "[" not in text and "array" not in text.replace("arrays:", "")


def test_towed_repr_is_a_short_summary(sphere_solution) -> None:
    text = repr(sphere_solution)
    _no_arrays(text)
    assert text.startswith("TowedSolution: 80 elements, 1 body")
    assert f"Ux {sphere_solution.resistance[0, 0]:.6g}" in text and "mu x length^3" in text
    assert f"success True: {sphere_solution.diagnostics.message}" in text


def test_towed_to_dict_is_json_and_matches_the_solution(sphere_solution) -> None:
    record = sphere_solution.to_dict()
    assert json.loads(json.dumps(record, allow_nan=False)) == record
    np.testing.assert_array_equal(record["resistance"], sphere_solution.resistance)
    np.testing.assert_array_equal(record["mobility"], sphere_solution.mobility)
    np.testing.assert_array_equal(record["center"], sphere_solution.center)
    np.testing.assert_array_equal(record["grand_resistance"], sphere_solution.grand_resistance)
    assert record["stokes_radius"] == sphere_solution.stokes_radius and record["elements"] == 80
    d = sphere_solution.diagnostics
    assert record["diagnostics"]["asymmetry"] == d.asymmetry and record["diagnostics"]["method"] == d.method
    assert record["seconds"] == sphere_solution.seconds


@pytest.mark.parametrize("which", ["sphere_solution", "pair_solution"])
def test_towed_to_dict_keys_are_those_of_bem_resistance_json(which, request) -> None:
    sol = request.getfixturevalue(which)
    record, cli = sol.to_dict(), cli_resistance._record(sol, "test mesh", (), None)
    assert set(record) <= set(cli) and all(record[key] == cli[key] for key in record)


def test_non_finite_numbers_become_none(sphere_solution) -> None:
    d = sphere_solution.diagnostics
    broken = replace(sphere_solution, diagnostics=replace(d, condition=np.inf, residual=float("nan")))
    record = broken.to_dict()
    assert record["diagnostics"]["condition"] is None and record["diagnostics"]["residual"] is None
    json.dumps(record, allow_nan=False)
    converted = json_safe({"a": (np.float32(1.5), np.int64(3), np.bool_(True)), "b": np.array([1.0, -np.inf])})
    assert converted == {"a": [1.5, 3, True], "b": [1.0, None]}
    assert [type(v) for v in converted["a"]] == [float, int, bool]


def test_towed_dataframe_labels(sphere_solution, pair_solution) -> None:
    pytest.importorskip("pandas")
    frame = sphere_solution.to_dataframe()
    assert frame.shape == (6, 6) and list(frame.columns) == list(DOF_NAMES) == list(frame.index)
    np.testing.assert_array_equal(frame.to_numpy(), sphere_solution.resistance)
    grand = pair_solution.to_dataframe(grand=True)
    assert grand.shape == (12, 12) and list(grand.columns) == [f"{n}{k}" for k in (0, 1) for n in DOF_NAMES]
    assert grand.loc["Uz1", "Uz0"] == pair_solution.grand_resistance[8, 2]
    assert frame.attrs["viscosity"] == 1.0 and frame.attrs["center"] == sphere_solution.center.tolist()
    assert frame.attrs["units"]["rotation"] == "mu x length^3" and frame.attrs["sign"].startswith("hydrodynamic")


def test_missing_pandas_names_the_extra(sphere_solution, swim_run, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    for result in (sphere_solution, swim_run[0]):
        with pytest.raises(ImportError, match=r"pip install 'stokes-bem\[dataframe\]'"):
            result.to_dataframe()


def test_missing_pyvista_names_the_extra(sphere_solution, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyvista", None)
    with pytest.raises(ImportError, match=r"pip install 'stokes-bem\[viz\]'"):
        sphere_solution.to_pyvista()


def test_pyvista_mesh_carries_the_tractions_of_the_vtu(sphere_solution, tmp_path) -> None:
    pytest.importorskip("pyvista")
    sol = sphere_solution
    mesh = sol.to_pyvista()
    assert mesh.n_cells == 4 * 80 and mesh.n_points == sol.surface.nodes.shape[0]
    triangles = mesh.regular_faces
    corners = mesh.points[triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.all(np.einsum("ij,ij->i", normal, corners.mean(axis=1)) > 0)  # outward on the sphere
    # The four sub-triangles follow the curved elements: flat triangles through points of the
    # sphere miss its area as h^2, so halving h divides the error by 4 (measured: -1.88 % for the
    # split, -7.17 % for the corner triangles, a ratio 0.26).
    split_area = 0.5 * np.linalg.norm(normal, axis=1).sum()
    c = sol.surface.nodes[sol.surface.elements[:, :3]]
    corner_area = 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1).sum()
    assert abs(split_area / (4 * np.pi) - 1) < 0.3 * abs(corner_area / (4 * np.pi) - 1)
    path = tmp_path / "traction.vtu"
    write_vtu(path, sol.surface, {f"traction_{n}": sol.traction[:, :, c] for c, n in enumerate(DOF_NAMES)})
    written = meshio.read(path)
    element = np.asarray(mesh.cell_data["element"])
    np.testing.assert_array_equal(element, np.repeat(np.arange(80), 4))
    np.testing.assert_array_equal(mesh.cell_data["body"], written.cell_data["body"][0][element])
    for name in DOF_NAMES:
        np.testing.assert_array_equal(mesh.cell_data[f"traction_{name}"],
                                      written.cell_data[f"traction_{name}"][0][element])
    np.testing.assert_array_equal(mesh.field_data["center"], sol.center)
    np.testing.assert_array_equal(np.ravel(mesh.field_data["resistance"]), sol.resistance.ravel())
    assert mesh.field_data["viscosity"][0] == sol.viscosity


def test_swim_repr_is_a_short_summary(swim_run) -> None:
    result, _ = swim_run
    text = repr(result)
    _no_arrays(text)
    assert text.startswith("SwimResult: Re_p = 0.01, period 6.28319 (time), 8 samples of 160 elements")
    assert f"{result.net_velocity[2]:.4g}" in text and "success True: all solves converged" in text


def test_swim_to_dict_is_json_and_matches_the_result(swim_run) -> None:
    result, builtin = swim_run
    record = result.to_dict()
    assert json.loads(json.dumps(record, allow_nan=False)) == record
    np.testing.assert_array_equal(record["net_velocity"], result.net_velocity)
    np.testing.assert_array_equal(record["stokes_net_angular_velocity"], result.stokes_net_angular_velocity)
    np.testing.assert_array_equal(record["first_order"]["net_velocity_per_Re_p"], result.net_velocity_per_re_p)
    assert record["finite"]["periods"] == result.finite.periods and record["Re_p"] == result.re_p
    assert record["samples"] == 8 and record["seconds"] == result.seconds
    spec = SwimSpec(source="test", example="two-spheres", parameters={"subdivisions": 1}, samples=8)
    cli = cli_swim.swim_record(result, spec, builtin.swimmer, builtin, argparse.Namespace(out=None, plot=None))
    assert set(record) <= set(cli) and all(record[key] == cli[key] for key in record)


def test_swim_dataframe_is_the_csv_of_bem_swim_out(swim_run, tmp_path) -> None:
    pd = pytest.importorskip("pandas")
    result, _ = swim_run
    header, table = result.time_series()
    assert table.shape == (8, 19) and header[:7] == ("t", *DOF_NAMES) and header[-1] == "v1_Oz"
    np.testing.assert_allclose(table[:, 0], result.period * np.arange(8) / 8, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(table[:, 7:13], result.stokes.v)
    frame = result.to_dataframe()
    assert list(frame.columns) == list(header)
    assert frame.attrs["Re_p"] == result.re_p and frame.attrs["length"] == 1.0 and frame.attrs["frame"] == "body"
    assert frame.attrs["period"] == result.period and frame.attrs["viscosity"] == 1.0
    assert [frame.attrs["units"][c] for c in ("t", "Uz", "Ox", "v0_Uy", "v1_Oz")] == [
        "time", "length/time", "rad/time", "length/time", "rad/time"]
    path = tmp_path / "motion.csv"
    cli_swim._write_csv(result, path, 1.0)
    written = pd.read_csv(path, comment="#")  # %.17g round-trips; allow a parser's last-bit rounding
    assert list(written.columns) == list(frame.columns)
    np.testing.assert_allclose(written.to_numpy(), frame.to_numpy(), rtol=1e-15, atol=0)


def test_json_to_dict_csv_and_data_frame_name_the_same_quantity_the_same_way(swim_run, tmp_path) -> None:
    """One schema (docs/guide/outputs.md): ``bem swim --json``, ``SwimResult.to_dict()``, the CSV of
    ``bem sweep --out`` and ``bem.sweep(frame=True)`` hold each field under one name, with one value."""
    import csv

    from bem.results import SWIM_FIELDS, field_of, flatten, records_frame
    from bem.sweeps import POINT_FIELDS, SweepPoint, point_record
    from cli import sweep as cli_sweep
    from cli.records import json_text
    pd = pytest.importorskip("pandas")
    result, builtin = swim_run
    record = result.to_dict()
    assert (record["length"], record["density"], record["viscosity"]) == (
        builtin.swimmer.reference_length, builtin.swimmer.density, builtin.swimmer.viscosity)
    # the JSON of bem swim --json holds to_dict's fields as they are
    spec = SwimSpec(source="test", example="two-spheres", parameters={"subdivisions": 1}, samples=8)
    args = argparse.Namespace(out=str(tmp_path / "sweep.csv"), plot=None, log=None)
    cli = cli_swim.swim_record(result, spec, builtin.swimmer, builtin, args)
    assert {key: value for key, value in json.loads(json_text(cli)).items() if key in record} == record
    # the sweep CSV, from the CLI's point record, and the library's DataFrame, from its own
    parameters = {"beta": 2.0}
    cli_sweep._write_outputs([{"parameters": parameters, **cli, "workers": ["tcp://w:1"], "cached": False}],
                             ["beta"], args)
    with open(args.out, newline="") as f:
        (row,) = list(csv.DictReader(f))
    point = SweepPoint(parameters, builtin.swimmer, result, ("tcp://w:1",))
    frame = records_frame([point_record(point)], POINT_FIELDS)
    flat = flatten(record)
    assert list(row)[0] == list(frame.columns)[0] == "beta"
    for name, value in flat.items():  # each field of to_dict, under one name in both tables
        got = row[name], frame[name].iloc[0]
        if isinstance(value, bool) or isinstance(value, str):
            assert got == (str(value), value), name
        else:
            assert float(got[0]) == got[1] == value, name  # the CSV's text round-trips the float
    assert flat["net_velocity.z"] == record["net_velocity"][2] == result.net_velocity[2]
    assert flat["first_order.net_velocity_per_Re_p.z"] == result.net_velocity_per_re_p[2]
    assert flat["first_order.net_angular_velocity_per_Re_p.x"] == result.net_angular_velocity_per_re_p[0]
    assert row["workers"] == frame["workers"].iloc[0] == "tcp://w:1" and row["cached"] == "False"
    # every column is a documented field with its unit, the frame's in attrs
    fields = {**SWIM_FIELDS, **cli_swim.RECORD_FIELDS, **POINT_FIELDS}
    assert [c for c in row if c != "beta" and field_of(c, fields) is None] == []
    assert frame.attrs["units"]["first_order.net_velocity_per_Re_p.z"] == "length/time"
    assert frame.attrs["units"]["net_angular_velocity.y"] == "rad/time"
    assert (frame.attrs["Re_p"], frame.attrs["length"], frame.attrs["viscosity"]) == (result.re_p, 1.0, 1.0)
    assert isinstance(pd.read_csv(args.out)["net_velocity.z"].iloc[0], float)


def test_re_p_without_a_stroke_is_null_in_the_records_and_nan_in_a_frame(swim_run) -> None:
    pytest.importorskip("pandas")
    from bem.results import flatten, records_frame
    result, _ = swim_run
    still = replace(result, stroke=False)
    assert still.to_dict()["Re_p"] is None and flatten(still.to_dict())["Re_p"] is None
    frame = records_frame([flatten(still.to_dict())], {})
    assert frame["Re_p"].dtype == float and np.isnan(frame["Re_p"].iloc[0]) and frame.attrs["Re_p"] is None
    mixed = records_frame([flatten(still.to_dict()), flatten(result.to_dict())], {})
    assert np.isnan(mixed["Re_p"].iloc[0]) and mixed["Re_p"].iloc[1] == result.re_p and mixed.attrs["Re_p"] is None


def test_a_parameter_named_like_a_field_with_another_value_is_refused(swim_run) -> None:
    from bem.results import flatten
    record = swim_run[0].to_dict()
    assert flatten({"parameters": {"Re_p": record["Re_p"] * (1 + 1e-15)}, **record})["Re_p"] == record["Re_p"]
    with pytest.raises(ValueError, match="the parameter 'density' = 3.0 has the name of a field"):
        flatten({"parameters": {"density": 3.0}, **record})
