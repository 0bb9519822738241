"""The flow around a swimmer (:func:`bem.flow.swimmer_flow`, ``bem flow --example``) against exact flows.

The built-in squirmer is a rigid unit sphere with the slip ``u' = B1(t) sin(theta) e_theta``,
``B1 = 0.1 cos(omega t)``.  In the Stokes limit it swims with ``U = (2/3) B1 e_z`` and the fluid
moves, in the lab frame, with the potential dipole (Blake, J. Fluid Mech. 46, 199, 1971)

    u = (B1 a^3 / (3 r^3)) (2 cos(theta) e_r + sin(theta) e_theta),

(at r = a: ``U e_z + B1 sin(theta) e_theta``, the surface velocity); the body frame subtracts
``U e_z``.  Measured at t = T/8 (between the samples of a 4-sample period: the velocity there is
interpolated), 100 random directions, max error per B1 in the body frame, ``r`` from the centre:

    elements   U / (2 B1 / 3) - 1    r = 2      r = 1.1    r = 1.01
    80         -1.4e-3               2.8e-3     8.7e-2     8.4e-2
    320        -9.3e-5               3.0e-4     1.0e-2     1.9e-2
    1280       -5.9e-6               3.6e-5     5.5e-4     3.9e-3

so the field one radius from the surface converges like h^3 (ratio 9 and 8) and the swimming
speed like h^4 (the reciprocal theorem's thrust).  Tolerances are about twice the 80 and
320-element values.

At finite Re_p the body's own inertia makes its velocity lag the Stokes limit by the relaxation
time ``tau = m / R`` of a sphere: ``bem flow``'s default motion is checked against that lag.

Inside a rigid part without slip the single layer is that part's rigid motion (the interior
diagnostic): measured 5.2e-4 for two-spheres (80 elements per sphere, a random V) and 8.7e-4
for the rotator (its arms turning, V = 0), per the largest surface speed.
"""
from __future__ import annotations

import json
import sys

import meshio
import numpy as np
import pytest

from bem.flow import in_frame, swimmer_flow
from bem.swimming import swim
from cli.flow import _table
from cli.main import main
from validation.paper_swimmers import rotator, squirmer, two_spheres

SLIP = 0.1
PHASE = 0.125


def directions(count: int = 100) -> np.ndarray:
    d = np.random.default_rng(1).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1)[:, None]


def blake(x: np.ndarray, b1: float) -> np.ndarray:
    """Lab-frame velocity of the neutral squirmer of slip ``b1 sin(theta) e_theta``, unit sphere at the origin."""
    r = np.linalg.norm(x, axis=1)[:, None]
    e_r, cos = x / r, x[:, 2:3] / r
    # sin(theta) e_theta = cos(theta) e_r - e_z
    return b1 / (3 * r ** 3) * (2 * cos * e_r + cos * e_r - np.array([0.0, 0.0, 1.0]))


def squirmer_errors(subdivisions: int) -> tuple[float, float, object]:
    """Swimming speed's relative error and the body-frame field's error per B1 at r = 2, t = T/8."""
    swimmer = squirmer(slip=SLIP, re_p=0.0, subdivisions=subdivisions).swimmer
    result = swim(swimmer, samples=4, workers=1)
    t = PHASE * swimmer.period
    b1 = SLIP * np.cos(swimmer.omega * t)
    velocity = result.velocity_at(t)
    x = 2.0 * directions()
    flow = swimmer_flow(swimmer, velocity, t, x, frame="body")
    exact = blake(x, b1) - np.array([0.0, 0.0, 2 * b1 / 3])
    assert not flow.field.inside.any() and flow.rigid_bodies == ()
    assert flow.field.interior_error is None  # the slip makes the interior flow non-rigid: no diagnostic
    return velocity[2] / (2 * b1 / 3) - 1, float(np.abs(flow.field.velocity - exact).max() / abs(b1)), flow


def test_squirmer_flow_against_blake() -> None:
    coarse_speed, coarse_field, _ = squirmer_errors(1)
    fine_speed, fine_field, flow = squirmer_errors(2)
    assert abs(coarse_speed) < 3e-3 and abs(fine_speed) < 2e-4
    assert coarse_field < 5.6e-3 and fine_field < 6e-4
    assert coarse_field > 5 * fine_field  # converging (measured ratio 9.3)
    assert np.allclose(flow.rigid_velocity[[0, 1, 3, 4, 5]], 0, atol=1e-12)


def test_body_frame_is_the_lab_frame_minus_the_rigid_velocity() -> None:
    swimmer = squirmer(re_p=0.0, subdivisions=1).swimmer
    velocity = np.array([0.01, -0.02, 0.05, 0.03, 0.0, -0.01])  # any V: the frames differ by it alone
    x = np.concatenate([1.5 * directions(20), 0.5 * directions(5)])
    lab = swimmer_flow(swimmer, velocity, 0.3, x)
    body = swimmer_flow(swimmer, velocity, 0.3, x, frame="body")
    rigid = velocity[:3] + np.cross(velocity[3:], x)
    assert np.array_equal(lab.field.inside, body.field.inside) and lab.field.inside[20:].all()
    assert np.allclose(body.field.velocity, lab.field.velocity - rigid, rtol=0, atol=1e-15, equal_nan=True)
    assert np.array_equal(body.field.pressure, lab.field.pressure, equal_nan=True)
    assert np.allclose(in_frame(lab.field, velocity, np.zeros(3), "body").velocity, body.field.velocity,
                       rtol=0, atol=1e-15, equal_nan=True)
    with pytest.raises(ValueError, match="frame must be one of lab, body"):
        swimmer_flow(swimmer, velocity, 0.3, x, frame="fluid")


def inside_points(swimmer, t: float, radii: tuple[float, float], count: int = 20) -> np.ndarray:
    """Points well inside each sphere of a two-sphere swimmer at time t (up to 0.8 radius from its centre)."""
    rng = np.random.default_rng(2)
    points = []
    for part, radius in zip(swimmer.parts, radii):
        rot, d = part.pose(t)
        center = rot @ part.surface.nodes.mean(axis=0) + d
        offset = rng.normal(size=(count, 3))
        offset *= radius * rng.uniform(0.05, 0.8, (count, 1)) / np.linalg.norm(offset, axis=1)[:, None]
        points.append(center + offset)
    return np.concatenate(points)


@pytest.mark.parametrize("build, velocity, limit", [
    (two_spheres, [0.3, -0.2, 0.5, 0.05, -0.1, 0.08], 1e-3),  # spheres sliding along z (measured 5.2e-4)
    (rotator, [0.0] * 6, 1.7e-3),  # the arms turning about z alone (measured 8.7e-4)
])
def test_inside_each_rigid_part_the_flow_is_its_rigid_motion(build, velocity, limit) -> None:
    swimmer = build(re_p=0.0, subdivisions=1).swimmer
    t = 0.3 * swimmer.period  # the parts move relative to the body frame
    own = [np.linalg.norm(np.cross(omega, part.nodes(t) - d) + d_dot, axis=1).max()
           for part, (omega, d_dot, d) in zip(swimmer.parts, swimmer.configuration(t).rigid_velocity)]
    assert min(own) > 0.1  # each part's own motion is 100 times the tolerance: it is what is tested
    x = np.concatenate([inside_points(swimmer, t, (1.0, 2.0)), [[0.0, 30.0, 0.0]]])
    flow = swimmer_flow(swimmer, velocity, t, x)
    assert flow.rigid_bodies == (0, 1)
    assert flow.field.inside[:-1].all() and not flow.field.inside[-1]
    assert np.isnan(flow.field.velocity[:-1]).all() and np.isfinite(flow.field.velocity[-1]).all()
    assert flow.field.interior_error < limit
    assert flow.solve.success


def test_velocity_at_interpolates_the_period() -> None:
    swimmer = squirmer(re_p=0.0, subdivisions=1).swimmer
    result = swim(swimmer, samples=8, workers=1)
    header, table = result.time_series()
    for row in table:  # exact at the samples
        assert np.allclose(result.velocity_at(row[0]), row[1:7], rtol=0, atol=1e-15)
    # the Stokes-limit velocity of the squirmer is (2/3) B1(t) e_z, B1 = B cos(omega t): interpolated exactly
    uz = result.velocity_at(0.0)[2]
    for t in (0.3, 2.0, 7.5):
        assert result.velocity_at(t)[2] == pytest.approx(uz * np.cos(t), rel=1e-12, abs=1e-15)
    assert np.allclose(result.velocity_at(0.3), result.velocity_at(0.3 + swimmer.period), rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- CLI


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["flow", *argv])
    out, err = capsys.readouterr()
    return code, out, err


TINY = ("--subdivisions", "1", "--samples", "4", "--workers", "1", "--quiet")


def test_cli_squirmer_writes_what_the_library_computes(capsys, tmp_path) -> None:
    vtu = tmp_path / "squirmer.vtu"
    code, out, err = run(capsys, "--example", "squirmer", *TINY, "--phase", str(PHASE), "--motion", "stokes",
                         "--frame", "body", "--plane", "y=0", "--resolution", "9", "--out", str(vtu), "--json")
    assert code == 0 and err == ""
    record = json.loads(out)
    assert record["swimmer"].startswith("squirmer") and record["phase"] == PHASE and record["frame"] == "body"
    assert record["motion"] == "stokes" and record["time"] == pytest.approx(PHASE * 2 * np.pi)
    b1 = SLIP * np.cos(record["time"])
    velocity = np.array(record["rigid_velocity"])
    assert velocity[2] == pytest.approx(2 * b1 / 3, rel=3e-3)  # 80 elements: measured 1.4e-3
    assert record["interior_velocity_error"] is None and record["interior_bodies"] == []
    assert record["success"] and record["out"] == str(vtu)
    mesh = meshio.read(vtu)
    assert mesh.points.shape == (81, 3) and set(mesh.point_data) == {"velocity", "pressure", "inside"}
    fields = {name: value.ravel() for name, value in mesh.field_data.items()}  # the body frame's motion at t
    np.testing.assert_array_equal(fields["body_velocity"], velocity)
    np.testing.assert_array_equal(fields["center"], [0, 0, 0])
    assert fields["viscosity"] == [1.0] and fields["time"] == [record["time"]] and fields["period"] == [2 * np.pi]
    assert fields["Re_p"] == pytest.approx(0.01, rel=1e-12)
    inside = mesh.point_data["inside"].astype(bool)
    assert inside.sum() == record["inside_points"] > 0 and np.isnan(mesh.point_data["velocity"][inside]).all()
    swimmer = squirmer(re_p=0.01, subdivisions=1).swimmer
    flow = swimmer_flow(swimmer, velocity, record["time"], mesh.points, frame="body")
    assert np.allclose(mesh.point_data["velocity"], flow.field.velocity, rtol=1e-10, atol=1e-14, equal_nan=True)
    far = np.linalg.norm(mesh.points, axis=1) > 1.9  # one radius out: Blake's flow to the 80-element error
    exact = blake(mesh.points[far], b1) - [0.0, 0.0, 2 * b1 / 3]
    assert np.abs(mesh.point_data["velocity"][far] - exact).max() < 5.6e-3 * b1
    table = _table(record).splitlines()  # the table prints the same record
    assert table[0].startswith("swimmer: squirmer") and "phase: 0.125 of the period 6.28319" in table[1]
    assert "(Stokes limit; body components, about P at the origin): V = (" in table[2]
    assert f"{velocity[2]:.6g}" in table[2] and "(body frame)" in table[4]
    assert "n/a (no rigid part without slip" in table[5] and table[-1] == "status: success: all solves converged"


def test_cli_default_motion_is_the_finite_re_p_periodic_state(capsys) -> None:
    # The squirmer's body obeys m dU/dt = -R U + F_d (the fluid has no inertia): the periodic state lags
    # the Stokes limit U0 cos(omega t) as Re[U0 exp(i omega t) / (1 + i omega tau)], tau = m / R =
    # (2/9) Re_p / omega for a sphere, so at omega t = pi/4 finite / Stokes = (1 + omega tau) / (1 + (omega tau)^2)
    common = ("--example", "squirmer", *TINY, "--phase", str(PHASE), "--plane", "z=0", "--resolution", "2", "--json")
    code, out, _ = run(capsys, *common)
    finite = json.loads(out)
    code_stokes, out, _ = run(capsys, *common, "--motion", "stokes")
    stokes = json.loads(out)
    assert code == code_stokes == 0 and finite["motion"] == "finite" and finite["Re_p"] == pytest.approx(0.01)
    omega_tau = 2 / 9 * finite["Re_p"]
    ratio = finite["rigid_velocity"][2] / stokes["rigid_velocity"][2]
    assert ratio == pytest.approx((1 + omega_tau) / (1 + omega_tau ** 2), rel=1e-5)  # measured 2.7e-6
    assert abs(ratio - 1) > 2e-3  # the lag is 100 times the tolerance


@pytest.mark.parametrize("argv, phrase", [
    (("mesh.stl", "--example", "squirmer"), "MESH (mesh.stl) and --example squirmer are alternatives"),
    (("--example", "squirmer", "--velocity", "1", "0", "0", "0", "0", "0"), "--velocity and --example squirmer"),
    (("--example", "squirmer", "--center", "0", "0", "0"), "--center applies to towed bodies"),
    (("--example", "squirmer", "--phase", "1"), "--phase 1: must lie in [0, 1)"),
    (("--example", "squirmer", "--phase", "-0.25"), "--phase -0.25: must lie in [0, 1)"),
    (("--example", "squirmer", "--phase", "nan"), "--phase nan: must lie in [0, 1)"),
    (("--example", "squirmer", "--samples", "3"), "--samples 3: must be at least 4"),
    (("--example", "squirmer", "--workers", "0"), "--workers 0: must be at least 1"),
    (("--example", "squirmer", "--beta", "2"), "--beta does not apply to squirmer"),
    (("--example", "squirmer", "--Re-p", "-1"), "--Re-p -1: must be positive"),
    (("--example", "two-spheres", "--subdivisions", "12"), "coarser mesh"),
    (("--velocity", "1", "0", "0", "0", "0", "0", "--phase", "0.5"), "--phase applies to a swimmer"),
    (("--velocity", "1", "0", "0", "0", "0", "0", "--slip", "0.5"), "--slip applies to a swimmer"),
    (("--velocity", "1", "0", "0", "0", "0", "0", "--motion", "stokes"), "--motion applies to a swimmer"),
    ((), "give --velocity UX UY UZ OX OY OZ (towed bodies) or --example NAME (a swimmer)"),
])
def test_bad_combinations_one_line_exit_2_before_any_work(capsys, tmp_path, monkeypatch, argv, phrase) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys.modules["bem.swimming"], "swim", lambda *a, **k: pytest.fail("solved despite bad input"))
    monkeypatch.setattr("bem.towed.solve_towed", lambda *a, **k: pytest.fail("solved despite bad input"))
    code, out, err = run(capsys, *argv, "--plane", "z=0", "--out", "f.vtu")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bem flow: error: ") and phrase in lines[0], err
    assert list(tmp_path.iterdir()) == []
