"""``bem resistance`` end to end: default job, JSON fields, VTU output, bad input."""
from __future__ import annotations

import json

import meshio
import numpy as np
import pytest
import trimesh

import meshes
from bem import linalg
from bem.mesh_io import write
from cli.main import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_default_job_prints_error_against_stokes(capsys) -> None:
    code, out, _ = run(capsys, "resistance", "--json")
    assert code == 0
    record = json.loads(out)
    # built-in curved unit sphere, 1280 elements: measured 4e-6 / 5.3e-5 against 6 pi, 8 pi
    assert record["elements"] == 1280
    assert max(abs(e) for e in record["relative_error"]) < 1e-4
    for key in ("resistance", "center", "viscosity", "elements", "bodies", "diagnostics", "seconds"):
        assert key in record
    r = np.array(record["resistance"])
    assert r.shape == (6, 6) and abs(r[0, 0] / (6 * np.pi) - 1) < 1e-4
    assert record["diagnostics"]["asymmetry"] < 1e-10


def test_table_and_traction_file(capsys, tmp_path) -> None:
    mesh = tmp_path / "two.msh"
    write(meshes.two_spheres_line(1.0, 1.5, distance=6.0, subdivisions=1), str(mesh))
    out_file = tmp_path / "t.vtu"
    code, out, _ = run(capsys, "resistance", str(mesh), "--viscosity", "2", "--out", str(out_file))
    assert code == 0
    assert "grand resistance" in out and "mobility" in out and "Stokes radius" in out
    written = meshio.read(out_file)
    assert written.cells[0].type == "triangle6"
    fields = {k: v[0] for k, v in written.cell_data.items()}
    assert {f"traction_{lab}" for lab in ("Ux", "Uy", "Uz", "Ox", "Oy", "Oz")} <= set(fields)
    # the force per unit Uz integrates to -R_zz (two-sphere drag, viscosity 2)
    code, out, _ = run(capsys, "resistance", str(mesh), "--viscosity", "2", "--json")
    record = json.loads(out)
    assert np.array(record["grand_resistance"]).shape == (12, 12)
    assert record["bodies"] == 2 and record["viscosity"] == 2.0
    # the file says what its tractions are per: the viscosity, the reference point and R of the solve
    given = {name: value.ravel() for name, value in written.field_data.items()}
    assert set(given) == {"viscosity", "center", "resistance"} and given["viscosity"] == [2.0]
    np.testing.assert_allclose(given["center"], record["center"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(given["resistance"], np.ravel(record["resistance"]), rtol=1e-13, atol=0)


def test_center_option_moves_the_torque_reference(capsys, tmp_path) -> None:
    mesh = tmp_path / "s.vtu"
    write(meshes.sphere(1.0, 1), str(mesh))
    _, out, _ = run(capsys, "resistance", str(mesh), "--json", "--center", "0", "0", "2")
    r = np.array(json.loads(out)["resistance"])
    # sphere at the origin, torque about P = (0, 0, 2): L_P = (x_c - x_P) x F gives R[Lx, Uy] =
    # -(z_c - z_P) R_FU = +2 * 6 pi mu a (exact rigid-body transfer)
    assert abs(r[3, 1] - 2 * r[0, 0]) < 1e-8 * r[0, 0]


@pytest.mark.parametrize("make, phrase", [
    (lambda p: p.write_text("solid nothing\nendsolid nothing\n"), "empty or unreadable"),
    (lambda p: trimesh.Trimesh(*_open_box()).export(p), "not closed"),
])
def test_bad_mesh_one_line_error_exit_2_no_output(capsys, tmp_path, make, phrase) -> None:
    path = tmp_path / "bad.stl"
    make(path)
    out_file = tmp_path / "never.vtu"
    code, out, err = run(capsys, "resistance", str(path), "--out", str(out_file))
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and phrase in lines[0]
    assert "Traceback" not in err
    assert not out_file.exists()


def _open_box() -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box()
    return box.vertices, box.faces[:-1]


def test_missing_file(capsys, tmp_path) -> None:
    code, _, err = run(capsys, "resistance", str(tmp_path / "nope.obj"))
    assert code == 2 and "nope.obj" in err and len(err.strip().splitlines()) == 1


def test_problem_too_large_for_memory(capsys, monkeypatch) -> None:
    monkeypatch.setattr(linalg, "available_memory", lambda: 10 * 2 ** 20)  # 10 MiB free
    code, _, err = run(capsys, "resistance")
    assert code == 2
    assert "GiB" in err and "coarser mesh" in err and len(err.strip().splitlines()) == 1


def test_wrong_output_suffix(capsys) -> None:
    code, _, err = run(capsys, "resistance", "--out", "t.txt")
    assert code == 2 and ".vtu" in err


# --------------------------------------------------------------------------- far reference points (issue 23)

def test_far_center_bound_from_the_digits_the_transfer_keeps() -> None:
    """Moving R by d body sizes and back loses the body's own terms to rounding, about d^2 x 1e-16 of them:
    at the bound (bem.arguments.FARTHEST_CENTER) three digits are left, 100 times farther none."""
    from bem.arguments import FARTHEST_CENTER
    from bem.rotations import transfer
    from bem.towed import solve_towed
    surface = meshes.sphere(1.0, 1)
    r = solve_towed(surface).resistance
    size = 0.5 * np.linalg.norm(surface.nodes.max(axis=0) - surface.nodes.min(axis=0))

    def round_trip(distance: float) -> float:
        d = distance * size * np.array([0.6, -0.7, 0.4]) / np.linalg.norm([0.6, -0.7, 0.4])
        back = transfer(-d).T @ (transfer(d).T @ r @ transfer(d)) @ transfer(-d)
        return float(np.abs(back - r).max() / np.abs(r).max())
    assert round_trip(FARTHEST_CENTER) < 1e-3  # measured 3.4e-4
    assert round_trip(100 * FARTHEST_CENTER) > 0.1  # measured 2.6


def test_far_center_refused_before_the_solve(capsys, monkeypatch) -> None:
    """``--center 1e10 0 0`` used to end in a LinAlgError traceback (only centres beyond 1e12 were refused)."""
    from bem.towed import solve_towed
    monkeypatch.setattr("bem.towed.solve_towed", lambda *a, **k: pytest.fail("solved despite a far centre"))
    code, out, err = run(capsys, "resistance", "--center", "1e10", "0", "0")
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        "bem resistance: error: --center 1e+10 0 0: 5.77e+09 body sizes from the bodies, beyond 1e+06, where the "
        "lever arms leave fewer than three digits of the body's own resistance: give a point near the bodies and "
        "move the result (bem.rotations.transfer) if you need it elsewhere"]
    monkeypatch.undo()
    with pytest.raises(ValueError, match="center 1e\\+07 0 0: 5.77e\\+06 body sizes"):
        solve_towed(meshes.sphere(1.0, 0), center=[1e7, 0, 0])
    assert solve_towed(meshes.sphere(1.0, 0), center=[1e5, 0, 0]).diagnostics.success
def test_flat_stl_says_the_facets_bound_the_error_and_curve_fits_them(capsys, tmp_path) -> None:
    """A 320-facet STL sphere: drag 1.3e-2 off while the solver's indicators read 2.5e-3 or less;
    the output says the facets bound the error (facet error 3.3e-2, of which the drag error is
    0.39).  With --curve the drag is 2.9e-4 off and no facet error is left to report."""
    mesh = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=2).export(mesh)
    code, out, err = run(capsys, "resistance", str(mesh), "--quiet")
    assert code == 0, err
    assert "geometry: flat facets, volume 3.31e-02 off a smooth fit" in out
    assert "the facets, not the solver, bound the error; --curve solves on the fit" in out
    code, out, err = run(capsys, "resistance", str(mesh), "--json", "--quiet")
    diagnostics = json.loads(out)["diagnostics"]
    assert diagnostics["geometry_bound"] and diagnostics["facet_error"] == pytest.approx(0.0331, rel=1e-2)
    code, out, err = run(capsys, "resistance", str(mesh), "--json", "--quiet", "--curve")
    assert code == 0, err
    record = json.loads(out)
    assert record["diagnostics"]["facet_error"] is None and not record["diagnostics"]["geometry_bound"]
    assert abs(record["resistance"][0][0] / (6 * np.pi) - 1) < 5e-4
    assert any("--curve: 320 flat elements raised" in note for note in record["notes"])


@pytest.mark.parametrize("curved", [True, False])
def test_curve_of_curved_input_is_refused(capsys, tmp_path, curved) -> None:
    argv = ["resistance", "--curve", "--quiet"]
    if curved:
        mesh = tmp_path / "s.vtu"
        write(meshes.sphere(1.0, 1), str(mesh))
        argv.append(str(mesh))
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert ("has curved 6-node elements already" if curved else "the built-in sphere is curved already") in err
