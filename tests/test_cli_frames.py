"""``bem frames`` writes a built-in's stroke as a time series whose spec gives the built-in's answer.

Reference: the built-in itself, run by ``bem swim --example``: the same Re_p, and the same slope
``d<net>/dRe_p`` to 1e-9 relative at K frames = K samples, for any K (measured below 1e-11: the
frames are the built-in's own shapes and carry its node velocities; before they did, the velocities
were the K-point interpolant's, which aliases the stroke above K/2 harmonics: the deforming sphere
3.4e-4 off at K = 5).
"""
from __future__ import annotations

import json

import pytest

from cli import main as cli_main

COARSE = ("--workers", "1", "--quiet", "--json")


def swim_json(capsys, *argv: str, samples: int = 8) -> dict:
    code = cli_main.main(["swim", *argv, "--samples", str(samples), *COARSE])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("example, shape, frames", [("two-spheres", ("--subdivisions", "1"), 8),
                                                    ("deforming-sphere", ("--subdivisions", "1", "--eps", "0.2"), 12),
                                                    ("deforming-sphere", ("--subdivisions", "1"), 5)])
def test_frames_spec_gives_the_builtins_answer(capsys, tmp_path, example, shape, frames) -> None:
    folder = tmp_path / "stroke"
    code = cli_main.main(["frames", "--example", example, *shape, "--frames", str(frames), "-o", str(folder),
                          "--quiet"])
    capsys.readouterr()
    assert code == 0
    assert sorted(p.name for p in folder.iterdir()) == [f"frame_{k:03d}.vtu" for k in range(frames)] + ["swimmer.toml"]
    builtin = swim_json(capsys, "--example", example, *shape, samples=frames)
    series = swim_json(capsys, str(folder / "swimmer.toml"), samples=frames)
    assert series["Re_p"] == pytest.approx(builtin["Re_p"], rel=1e-12)
    c = "xyz".index(builtin["net_component"][1].lower()) if builtin["net_component"][0] == "U" else None
    slope_b = builtin["first_order"]["net_velocity_per_Re_p"][c]
    slope_s = series["first_order"]["net_velocity_per_Re_p"][c]
    assert abs(slope_s / slope_b - 1) < 1e-9


def test_frames_refuses_a_folder_in_use_and_the_squirmer(capsys, tmp_path) -> None:
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "old.vtu").write_text("x")
    assert cli_main.main(["frames", "-o", str(tmp_path / "used")]) == 2
    assert "the folder is not empty" in capsys.readouterr().err
    assert cli_main.main(["frames", "--example", "squirmer", "-o", str(tmp_path / "s")]) == 2
    assert "no frames" in capsys.readouterr().err and not (tmp_path / "s").exists()


def test_frames_spec_keeps_gravity_and_fluid_density(capsys, tmp_path) -> None:
    """The written swimmer.toml carries --gravity and --fluid-density: read back, the same weight
    less buoyancy (no solve: the spec alone)."""
    from cli.spec import load_spec
    folder = tmp_path / "stroke"
    code = cli_main.main(["frames", "--example", "two-spheres", "--subdivisions", "0", "--frames", "4", "-o",
                          str(folder), "--quiet", "--gravity", "0", "0", "-9.81", "--fluid-density", "1.5"])
    assert code == 0, capsys.readouterr().err
    spec = load_spec(folder / "swimmer.toml")
    assert spec.gravity == (0.0, 0.0, -9.81) and spec.fluid_density == 1.5
