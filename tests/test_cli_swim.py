"""``bem swim`` end to end on coarse meshes: JSON, table, CSV and plot, spec files, bad input.

Coarse settings throughout (``--subdivisions 1``: 80 elements per sphere, K = 8
samples, one worker): the tests check what the command reports and how it
fails, not the BEM's accuracy (tests/test_swimmer.py and validation/ do that).
"""
from __future__ import annotations

import argparse
import json
import math
import re

import numpy as np
import pytest

from cli import swim as swim_command

COARSE = ("--subdivisions", "1", "--samples", "8", "--workers", "1", "--quiet")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser(prog="bem")
    swim_command.add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["swim", *argv])
    code = args.handler(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One towed-solution cache for the default-example runs (same shapes, solved once)."""
    return str(tmp_path_factory.mktemp("cache"))


def test_default_example_json_csv_and_plot(capsys, tmp_path, cache) -> None:
    csv, png = tmp_path / "motion.csv", tmp_path / "motion.png"
    code, out, err = run(capsys, *COARSE, "--json", "--cache", cache, "--out", str(csv), "--plot", str(png))
    assert code == 0, err
    record = json.loads(out)
    for key in ("Re_p", "period", "net_velocity", "net_angular_velocity", "stokes_net_velocity",
                "first_order", "samples", "elements", "seconds"):
        assert key in record
    for key in ("net_velocity", "net_angular_velocity", "stokes_net_velocity", "stokes_net_angular_velocity"):
        assert np.shape(record[key]) == (3,)
    first = record["first_order"]
    assert np.shape(first["net_velocity_per_Re_p"]) == (3,) and np.shape(first["net_angular_velocity_per_Re_p"]) == (3,)
    # the default: two-spheres, beta 2, eps 0.1, At 1, Re_p 0.01, omega = 1; two 80-element spheres; K = 8
    # visits sin(2 pi k / 8) in 5 distinct values
    assert record["Re_p"] == pytest.approx(0.01, rel=1e-12)
    assert record["period"] == pytest.approx(2 * math.pi, rel=1e-12)
    assert (record["samples"], record["elements"], record["distinct_shapes"]) == (8, 160, 5)
    assert record["net_component"] == "Uz"
    assert (record["asymptotic"]["eps"], record["asymptotic"]["truncation_order"]) == (0.1, 2)
    u, slope = record["net_velocity"][2], first["net_velocity_per_Re_p"][2]
    # ERRATA: the smaller sphere leads for every beta > 1, i.e. <Uz> > 0
    assert u > 0 and slope > 0
    # finite Re_p against the linear term: the next term is O(Re_p) = 1e-2 relative (measured -6.3e-5)
    assert abs(u / (slope * record["Re_p"]) - 1) < 1e-2
    # scallop theorem: the Stokes-limit mean of a reciprocal stroke is zero; measured 3e-12 against the
    # 0.2 velocity amplitude (fourth-order finite-difference kinematics, round-off 1e-12 relative)
    assert abs(record["stokes_net_velocity"][2]) < 1e-9 * 0.2

    rows = np.loadtxt(csv, delimiter=",", skiprows=2)
    note, header = csv.read_text().splitlines()[:2]
    assert note.startswith("# Re_p = rho_p a^2 omega / mu = 0.01") and "length a = 1;" in note
    header = header.split(",")
    assert header[:7] == ["t", "Ux", "Uy", "Uz", "Ox", "Oy", "Oz"] and len(header) == 19
    assert rows.shape == (8, 19)
    assert np.allclose(rows[:, 0], 2 * math.pi * np.arange(8) / 8, rtol=0, atol=1e-12)
    # no rotation: the net velocity is the period mean of the body-frame velocity, which the mean of the
    # K samples gives exactly for the trigonometric interpolant; difference = the ODE integration error
    # (rtol 1e-10 on a 0.2 velocity scale: 2e-11 absolute; measured 3e-12)
    assert abs(rows[:, 3].mean() - u) < 1e-9
    # v1_Uz, the first-order correction: its slope comes from DOP853 at rtol 1e-11 (measured 2e-15)
    assert abs(rows[:, 15].mean() - slope * record["Re_p"]) < 1e-12
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    assert not list(tmp_path.glob("tmp*"))  # atomic writes leave no temporary file


def test_default_example_table(capsys, cache) -> None:
    code, out, err = run(capsys, *COARSE, "--cache", cache)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0] == "swimmer: two-spheres (beta = 2, eps = 0.1, amplitude = 1, radius = 1, subdivisions = 1)"
    assert lines[1].startswith("Re_p = rho_p a^2 omega / mu: 0.01 with length a = 1   period: 6.28319   "
                               "samples: 8   elements: 160   distinct shapes solved: 5")
    text = "\n".join(lines)
    for phrase in ("Stokes limit, Re_p = 0:", "first-order slope d<Uz>/dRe_p:", "finite Re_p = 0.01",
                   "slope x Re_p =", "ERRATA two-term <W> (exact hydrodynamics): slope", "volume change",
                   "centroid rate", "periodic state reached", "timing: total"):
        assert phrase in text, phrase
    # the asymptotic printed is ERRATA's two-term form for beta 2, eps 0.1, At 1 (a = omega = 1):
    # eps^2 beta^2 (beta-1) At^2 / (3 (1+beta)^2) - eps^3 beta^2 (beta-1) (2 beta^2-3 beta+2) At^2 / (2 (1+beta)^3)
    # per unit Re_p in units of a omega (W = a omega W~ / eps)
    expected = 0.1 ** 2 * 4 / 27 - 0.1 ** 3 * 4 * 4 / (2 * 27)
    line = next(l for l in lines if "ERRATA" in l)
    assert float(line.split("slope ")[1].split(";")[0]) == pytest.approx(expected, rel=1e-5)
    # the comparison says the form's own truncation: relative O(eps^2) (ERRATA, two-term form) at eps 0.1
    assert ("(the closed form's own error is relative O(eps^2): eps^2 = 0.01 at eps = 0.1, times a "
            "coefficient the form does not give (a difference that shrinks so as eps -> 0))") in text


def test_reciprocal_squirmer_does_not_move(capsys) -> None:
    code, out, err = run(capsys, "--example", "squirmer", "--slip", "0.1", "--Re-p", "0.5", *COARSE, "--json")
    assert code == 0, err
    record = json.loads(out)
    # eq 2.4, 2.5 (ERRATA: right): reciprocal slip B1 = B cos(omega t) gives zero net motion at any Re_p;
    # measured 7e-16 against the slip speed 0.1 (round-off)
    speed = 0.1
    for key in ("net_velocity", "stokes_net_velocity", "net_angular_velocity"):
        assert np.abs(record[key]).max() < 1e-10 * speed, key  # a = 1: rates times a are speeds
    assert np.abs(record["first_order"]["net_velocity_per_Re_p"]).max() * 0.5 < 1e-10 * speed
    assert record["Re_p"] == pytest.approx(0.5, rel=1e-12) and record["distinct_shapes"] == 1


def test_example_spec_file_with_density_and_units(capsys, tmp_path) -> None:
    spec = tmp_path / "squirmer.toml"
    spec.write_text('example = "squirmer"\ndensity = 0.3\nviscosity = 2.0\nfrequency = 3.0\nsamples = 8\n'
                    "[parameters]\nsubdivisions = 1\nslip = 0.2\nradius = 1.5\n")
    code, out, err = run(capsys, str(spec), "--workers", "1", "--quiet", "--json")
    assert code == 0, err
    record = json.loads(out)
    # Re_p = rho_p a^2 omega / mu = 0.3 * 1.5^2 * 3 / 2, T = 2 pi / omega
    assert record["Re_p"] == pytest.approx(0.3 * 1.5 ** 2 * 3 / 2, rel=1e-12)
    assert record["period"] == pytest.approx(2 * math.pi / 3, rel=1e-12)
    assert (record["density"], record["viscosity"], record["samples"]) == (0.3, 2.0, 8)
    assert np.abs(record["net_velocity"]).max() < 1e-10 * 0.2  # reciprocal squirming, as above


def test_time_series_spec_matches_the_builtin(capsys, tmp_path, cache) -> None:
    timeseries = pytest.importorskip("bem.timeseries")
    from validation.paper_swimmers import two_spheres
    (tmp_path / "frames").mkdir()
    timeseries.write_frames(two_spheres(subdivisions=1).swimmer, 8, str(tmp_path / "frames" / "f_{k:02d}.vtu"))
    spec = tmp_path / "pair.toml"
    spec.write_text('time_series = "frames"\nre_p = 0.01\nlength = 1.0\nperiod = 6.283185307179586\nsamples = 8\n')
    code, out, err = run(capsys, str(spec), "--workers", "1", "--quiet", "--json")
    assert code == 0, err
    series = json.loads(out)
    code, out, err = run(capsys, *COARSE, "--json", "--cache", cache)
    builtin = json.loads(out)
    # the same 8 shapes solved; the motion between them is the trigonometric interpolant, exact for
    # L(t) ~ sin(omega t), against the builtin's fourth-order differences (1e-12); the finite-Re_p mean
    # also carries the Radau tolerance (rtol 1e-10 on the 0.2 velocity scale). Measured: 5e-14 absolute
    # (5e-9 of <Uz>) and 1e-12 relative on the slope
    for key in ("net_velocity", "stokes_net_velocity"):
        assert np.allclose(series[key], builtin[key], rtol=0, atol=1e-6 * abs(builtin["net_velocity"][2]))
    assert series["first_order"]["net_velocity_per_Re_p"][2] == pytest.approx(
        builtin["first_order"]["net_velocity_per_Re_p"][2], rel=1e-9)
    assert "asymptotic" not in series


@pytest.mark.parametrize("text, key", [
    ('example = "squirmer"\ndensty = 0.1\n', "'densty'"),
    ('time_series = "frames"\ndensity = 1.0\n', "'period'"),
    ('example = "squirmer"\ndensity = 0.1\nre_p = 0.1\n', "'re_p'"),
    ('example = "squirmer"\nsamples = "many"\n', "'samples'"),
    ('example = "squirmer"\nre_p = 0.0\n', "'re_p'"),
    ('example = "squirmer"\n[parameters]\nbeta = 2.0\n', "'parameters.beta'"),
    ('example = "squirmer"\nfree = ["Uz"]\n', "'free'"),
    ('density = 0.1\n', "'time_series'"),
    ('example = "two-spheres\n', "not valid TOML"),
])
def test_bad_spec_one_line_error_exit_2_no_output(capsys, tmp_path, text, key) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    csv, png = tmp_path / "never.csv", tmp_path / "never.png"
    code, out, err = run(capsys, str(spec), "--out", str(csv), "--plot", str(png))
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bem swim: error: ") and key in lines[0] and str(spec) in lines[0]
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.parametrize("argv, phrase", [
    (("--example", "squirmer", "--beta", "2"), "--beta does not apply to squirmer; it takes --radius --slip"),
    (("--example", "scallop", "--subdivisions", "1"), "--subdivisions does not apply to scallop"),
    (("--example", "scallop", "--gap", "3"), "gap 3 a lets the arms touch at theta0 - eps = 22.79 deg: give a "
                                             "gap above 3.163 (a clearance of a/2 needs 4.454"),
    (("--example", "scallop", "--gap", "0"), "--gap must be positive"),
    (("--gap", "6"), "--gap does not apply to two-spheres"),
    (("--fluid-density", "-1"), "--fluid-density -1: must be a finite number >= 0"),
    (("--density", "0.1", "--Re-p", "0.1"), "--density and --Re-p are alternatives"),
    (("--Re-p", "0"), "--Re-p 0: must be positive"),
    (("--eps", "-0.1"), "--eps must be positive"),
    (("--theta0", "95", "--example", "rotator"), "--theta0 (degrees) must lie in (0, 90)"),
    (("--plot", "motion.xyz"), "--plot motion.xyz: unsupported extension '.xyz'"),
])
def test_bad_options_one_line_error_exit_2(capsys, tmp_path, argv, phrase) -> None:
    csv = tmp_path / "never.csv"
    code, out, err = run(capsys, *argv, "--out", str(csv))
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and phrase in lines[0], err
    assert not csv.exists()


def test_mesh_spec_sediments_at_stokes_velocity(tmp_path, capsys):
    """A spec naming one mesh: rigid bodies without a stroke; under gravity a sphere must fall at
    2 rho a^2 g / (9 mu) (320 curved elements: drag 6.6e-5 and volume 1.4e-4 off, measured 7.8e-5)."""
    import meshes
    from bem.mesh_io import write
    write(meshes.sphere(1.0, 2), str(tmp_path / "ball.vtu"))
    spec = tmp_path / "fall.toml"
    spec.write_text('mesh = "ball.vtu"\ndensity = 2.0\nviscosity = 1.0\ngravity = [0.0, 0.0, -0.5]\n'
                    'samples = 4\n')
    code, out, err = run(capsys, str(spec), "--json", "--quiet", "--workers", "1")
    assert code == 0, err
    record = json.loads(out)
    terminal = 2 * 2.0 * 0.5 / 9
    assert abs(-record["net_velocity"][2] / terminal - 1) < 1e-3


def test_mesh_spec_with_fluid_density_settles_with_the_excess_density_and_prints_no_re_p(tmp_path, capsys):
    """``fluid_density`` in the spec and ``--fluid-density`` / ``--gravity`` on the command line: the
    weight is (rho_p - rho_f) V g, so the sphere falls at 2 (rho_p - rho_f) a^2 g / (9 mu) (tolerance
    as above).  A mesh has no stroke: no Re_p is printed (it was "Re_p 49.98", built on the sampling's
    omega), and a spec or option that sets one is refused."""
    import meshes
    from bem.mesh_io import write
    write(meshes.sphere(1.0, 2), str(tmp_path / "ball.vtu"))
    spec = tmp_path / "fall.toml"
    spec.write_text('mesh = "ball.vtu"\ndensity = 3.0\nfluid_density = 1.0\ngravity = [0.0, 0.0, -0.5]\n'
                    'samples = 4\n')
    code, out, err = run(capsys, str(spec), "--workers", "1", "--quiet")
    assert code == 0, err
    assert not re.search(r"Re_p\S* = [0-9]", out) and "mu: " not in out
    assert "no stroke: Re_p = rho_p a^2 omega / mu is not defined" in out
    assert "fluid density: 1" in out and "finite inertia" in out
    code, out, err = run(capsys, str(spec), "--json", "--quiet", "--workers", "1", "--fluid-density", "2.5",
                         "--gravity", "0", "0", "-1")
    assert code == 0, err
    record = json.loads(out)
    assert record["Re_p"] is None and record["stroke"] is False
    assert abs(-record["net_velocity"][2] / (2 * 0.5 * 1.0 / 9) - 1) < 1e-3
    code, out, err = run(capsys, str(spec), "--Re-p", "1", "--quiet")
    assert code == 2 and out == "" and "no stroke" in err and "--density" in err
    spec.write_text('mesh = "ball.vtu"\nre_p = 1.0\n')
    code, out, err = run(capsys, str(spec), "--quiet")
    assert code == 2 and "key 're_p'" in err and "no stroke" in err
    spec.write_text('mesh = "ball.vtu"\ndensity = 1.0\nfluid_density = -1.0\n')
    code, out, err = run(capsys, str(spec), "--quiet")
    assert code == 2 and "key 'fluid_density'" in err


def test_solver_choice_reports_factorizations_iterations_and_residual(capsys) -> None:
    """Recycled (default) and direct: the same net motion, and what the linear solves did."""
    records = {}
    for solver in ("recycled", "direct"):
        code, out, err = run(capsys, *COARSE, "--json", "--solver", solver)
        assert code == 0, err
        records[solver] = json.loads(out)
    recycled, direct = records["recycled"]["linear_solver"], records["direct"]["linear_solver"]
    # two spheres of radii 1 and 2: one factorization for both (the same mesh scaled), reused at the
    # 5 distinct shapes
    assert (recycled["solver"], recycled["factorizations"]) == ("recycled", 1)
    assert (direct["solver"], direct["factorizations"]) == ("direct", 5)
    assert 1 <= recycled["iterations"][0] <= recycled["iterations"][1] < 50
    assert recycled["worst_residual"] <= 1e-10 and direct["worst_residual"] <= 1e-10
    slope = [r["first_order"]["net_velocity_per_Re_p"][2] for r in records.values()]
    assert slope[0] == pytest.approx(slope[1], rel=1e-8)
    code, out, err = run(capsys, *COARSE[:-1])
    assert code == 0, err
    assert "linear solves: recycled, 1 factorization(s), iterations per sample" in out
