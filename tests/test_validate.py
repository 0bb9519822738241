"""`bem validate`: table structure, verdicts, rates, report and figure files.

BEM runs here are tiny (80 elements per sphere, 8 samples per period); the
physics checks use tolerances measured at that resolution.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import meshes
from bem.swimming import swim
from cli import validate
from validation import bem_cases, figures, paper_swimmers, presets, slender
from validation.report import Row, Table, form_verdict, markdown, observed_rates, write_report

TINY = bem_cases.Settings(subdivisions=1, samples=8)


@pytest.fixture(scope="module")
def two_spheres_table() -> Table:
    return bem_cases.two_spheres(TINY, epss=(0.1, 0.05))


def test_observed_rate_of_a_power_law_is_its_power() -> None:
    """d = 3 eps^2 exactly: every two-point rate is 2 to round-off."""
    sweep = [(e, 3.0 * e**2) for e in (0.2, 0.1, 0.05)]
    assert np.allclose(observed_rates(sweep), [2.0, 2.0], rtol=0, atol=1e-12)


def test_two_spheres_table_structure_and_convergence(two_spheres_table: Table) -> None:
    """Two spheres, beta = 2: BEM -> ERRATA two-term form at O(eps^2) relative (ERRATA);
    at 80 elements and 8 samples the measured differences are 0.133 and 0.028 (rate 2.26,
    bound: expected 2 minus RATE_SLACK); the printed eq 3.7 stays 65-71 % off (rate < 0)."""
    t = two_spheres_table
    assert [r.eps for r in t.rows] == [0.1, 0.05]
    assert t.forms() == ("printed", "corrected", "reduced")
    for r in t.rows:
        assert r.bem > 0  # the smaller sphere leads (ERRATA: for every beta > 1)
    d = [t.difference(r, "corrected") for r in t.rows]
    assert d[1] < d[0] < 0.2
    rate = t.rates("corrected")[0]
    assert rate > 2.0 - 0.5
    ok, sentence = form_verdict(t, "corrected")
    assert ok and "approaches" in sentence
    ok, sentence = form_verdict(t, "printed")
    assert not ok and "DISAGREES" in sentence
    # mesh-error tolerance = change from 20 to 80 elements per sphere, measured 0.020
    assert 0 < t.tolerance < 0.05
    # the report says what the form's own truncation is at the sweep's ends
    assert "own relative error is O(eps^2) = 0.01 at eps = 0.1 to 0.0025 at eps = 0.05" in markdown(t)
    assert t.truncation() in markdown(t)


def test_verdict_flags_a_deliberately_wrong_formula(two_spheres_table: Table) -> None:
    """A corrected form 1.5x too large is off by ~50 % at every eps (rate ~0): it must be refuted."""
    wrong = replace(two_spheres_table, rows=tuple(replace(r, corrected=1.5 * r.corrected)
                                                  for r in two_spheres_table.rows))
    ok, sentence = form_verdict(wrong, "corrected")
    assert not ok and "DISAGREES" in sentence
    assert "**DISAGREEMENT**" in markdown(wrong)


def test_single_point_verdict_uses_the_tolerance() -> None:
    """Without an eps sweep a form agrees only within the tolerance."""
    t = Table("x", "x", "q", (Row("p", None, 1.0, corrected=1.0005, printed=1.1),), tolerance=1e-3)
    assert form_verdict(t, "corrected")[0]
    assert not form_verdict(t, "printed")[0]
    assert math.isclose(t.difference(t.rows[0], "printed"), 0.1)


def test_bad_tables_are_refused() -> None:
    with pytest.raises(ValueError, match="eps > 0"):
        Table("x", "x", "q", (Row("p", None, 1.0, corrected=1.0),), tolerance=0.0, expected_order=2.0)
    with pytest.raises(ValueError, match="no rows"):
        Table("x", "x", "q", (), tolerance=0.0)


def test_squirmer_has_no_net_motion() -> None:
    """Eq 2.4: reciprocal slip gives <U> = 0 at every Re_p; BEM mean below 1e-6 of the amplitude."""
    t = bem_cases.squirmer(TINY, re_ps=(1.0,))
    assert t.difference(t.rows[0], "corrected") < 1e-6
    assert all(ok for ok, _ in (form_verdict(t, f) for f in t.forms()))


def test_report_and_figures_are_written(tmp_path: Path, two_spheres_table: Table) -> None:
    """report.md holds the table and links the PNGs, which exist and are PNG files."""
    png = figures.slope_against_eps(two_spheres_table, 2.0, tmp_path / "slope.png")
    re_png = figures.net_against_re_p(np.array([0.01, 1.0]), np.array([1e-5, 1e-3]), 1e-3, tmp_path / "re.png")
    path = write_report(tmp_path, [two_spheres_table], [png, re_png], "test header")
    text = path.read_text()
    assert "Two spheres on a line" in text and "| eps=0.05 |" in text and "](slope.png)" in text
    drag = Table("deformed-drag", "d", "q", tuple(Row(f"eps={e}", e, 0.066, printed=-0.8, corrected=1 / 15,
                                                      reduced=0.065) for e in (0.3, 0.1)),
                 tolerance=0.05, expected_order=2.0)
    scallop = Table("scallop-angles", "s", "q", tuple(Row(f"lambda={lam} theta0={d}", None, 0.9 * d * lam,
                                                          corrected=d * lam)
                                                      for lam in (10.0, 20.0) for d in (20.0, 28.52, 45.0)),
                    tolerance=0.4)
    sweeps = bem_cases.angle_sweeps(scallop, (10.0, 20.0), (20.0, 28.52, 45.0))
    assert [(lam, [r.parameter for r in rows], peak) for lam, rows, peak in sweeps] == [
        (lam, [f"lambda={lam} theta0={d}" for d in (20.0, 28.52, 45.0)], None) for lam in (10.0, 20.0)]
    more = [figures.drag_against_eps(drag, tmp_path / "drag.png"),
            figures.scallop_angle(sweeps, (20.0, 28.52, 45.0), "s", tmp_path / "f.png")]
    for p in (png, re_png, *more):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rerun_with_the_same_cache_solves_nothing(tmp_path: Path) -> None:
    """Issue point 5: a second run with the same cache dir reads every towed solve from disk
    (no SampleRecord solved, no cache file added or rewritten) and gives identical numbers."""
    cached = replace(TINY, cache_dir=tmp_path)
    first = bem_cases.two_spheres(cached, epss=(0.1,))
    files = {f.name: f.stat().st_mtime_ns for f in tmp_path.iterdir()}
    assert files  # the first run stored its solves
    second = bem_cases.two_spheres(cached, epss=(0.1,))
    assert {f.name: f.stat().st_mtime_ns for f in tmp_path.iterdir()} == files
    assert second.rows[0].bem == first.rows[0].bem and second.tolerance == first.tolerance
    case = paper_swimmers.two_spheres(2.0, 0.1, 1.0, bem_cases.RE_P, subdivisions=TINY.subdivisions)
    again = swim(case.swimmer, TINY.samples, workers=1, cache_dir=tmp_path)
    assert not any(r.solved for r in again.sampled.records)
    assert again.net_velocity_per_re_p[2] == first.rows[0].bem


def test_presets_name_every_case_in_report_order() -> None:
    """`bem validate --help` lists the cases from the presets (without loading the solver)."""
    for level, preset in presets.PRESETS.items():
        assert tuple(preset["sweeps"]) == tuple(bem_cases.CASES) == presets.CASE_NAMES, level


def test_presets_full_shows_progress_quick_does_not(tmp_path: Path) -> None:
    """Issue point 5: --full prints progress bars; both presets cache under the given dir."""
    full, quick = bem_cases.preset_settings("full", tmp_path), bem_cases.preset_settings("quick", tmp_path)
    assert full.progress and not quick.progress
    assert full.cache_dir == quick.cache_dir == tmp_path


def test_parabola_vertex_of_the_largest_points() -> None:
    """A parabola through its own samples has its exact vertex (27.3 deg to round-off); a
    maximum at the end of the sweep has no interior vertex."""
    angles = (20.0, 25.0, 28.52, 32.0, 45.0)
    values = [-(x - 27.3) ** 2 for x in angles]
    assert math.isclose(bem_cases.angle_of_maximum(angles, values), 27.3, abs_tol=1e-9)
    assert bem_cases.angle_of_maximum(angles, [-x for x in angles]) is None


def test_scallop_sweep_gap_and_element_scaling() -> None:
    """One gap for every scallop run: clearance a/2 (meshes.scallop_clearance) at the smallest
    half-angle of the theta0 sweep, 20 deg - eps; elements per arm follow the arm area 2 pi a L."""
    smallest = np.radians(presets.SCALLOP_SMALLEST_THETA0_DEG) - presets.SCALLOP_EPS
    assert math.isclose(meshes.scallop_clearance(1.0, smallest, presets.SCALLOP_GAP), 0.5, rel_tol=1e-12)
    assert [bem_cases.capsule_elements(TINY, lam) for lam in (10.0, 20.0, 40.0)] == [600, 1200, 2400]
    with pytest.raises(ValueError, match="touch"):
        paper_swimmers.scallop(0.1, np.radians(15.0), 10.0, gap=presets.SCALLOP_GAP, elements_per_arm=100)


def test_cli_smoke(tmp_path: Path, capsys) -> None:
    """`bem validate squirmer --out DIR` (quick preset) writes report.md and exits 0;
    an unknown case exits 2 with a one-line error."""
    parser = argparse.ArgumentParser()
    validate.add_parser(parser.add_subparsers())
    args = parser.parse_args(["validate", "squirmer", "--out", str(tmp_path)])
    assert args.handler(args) == 0
    assert (tmp_path / "report.md").exists()
    bad = parser.parse_args(["validate", "nonesuch"])
    assert bad.handler(bad) == 2
    assert "unknown case nonesuch" in capsys.readouterr().err


def test_cylinders_table_tiny(tmp_path: Path) -> None:
    """One scallop arm at 120 and 240 elements (lambda = 10, 20): within 1 % of the 600/1200
    element values of `bem validate cylinders --quick` (axial 38.43, 56.97; transverse 49.47,
    79.27; rotation 783.6, 4426; measured 0.85 % at most); slender-body theory to O(1/ln^2)
    is closer than the paper's RFT on every row; the tolerance is the largest third SBT
    term; the arm is far less anisotropic than RFT's R_perp = 2 R_par; its figure is a PNG."""
    t = bem_cases.cylinders(replace(TINY, capsule_elements=120), lams=(10.0, 20.0))
    assert [r.parameter for r in t.rows] == [f"lambda={lam} {m}" for lam in (10, 20)
                                             for m in ("axial", "transverse", "rotation")]
    quick = [38.43, 49.47, 783.6, 56.97, 79.27, 4426.0]
    assert [r.bem for r in t.rows] == pytest.approx(quick, rel=0.01)
    for r in t.rows:
        assert t.difference(r, "corrected") < t.difference(r, "printed")
    c1, c2 = slender.CYLINDER.rotation
    third = c2 / np.log(10.0) ** 2 / (1 + c1 / np.log(10.0))
    assert math.isclose(t.tolerance, third, rel_tol=1e-12)
    for lam_rows in (t.rows[:3], t.rows[3:]):
        assert 1.0 < lam_rows[1].bem / lam_rows[0].bem < 2.0
    assert any("lever 1.814" in n for n in t.notes) and t.notes[-1].startswith("mesh check")
    png = figures.cylinder_ratios(t, (10.0, 20.0), tmp_path / "cylinders.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_linear_range_samples_the_period_once(monkeypatch) -> None:
    """The Re_p sweep of the two-spheres figure is a Re_p group (issue 26 point 7): one sampled
    period for every Re_p (:func:`bem.swimming.swim_densities`), not one per Re_p, and each net
    velocity and the slope those of `swim` at that Re_p (the dynamics on mass properties scaled
    to each density: round-off; 1e-9 as a sweep point against `bem swim`, tests/test_sweep.py)."""
    import bem.swimming
    calls = []
    sample_period = bem.swimming.sample_period
    monkeypatch.setattr(bem.swimming, "sample_period", lambda *a, **k: calls.append(1) or sample_period(*a, **k))
    re_ps, nets, slope = bem_cases.linear_range(TINY, re_ps=(0.01, 1.0))
    assert len(calls) == 1
    monkeypatch.setattr(bem.swimming, "sample_period", sample_period)
    alone = [swim(paper_swimmers.two_spheres(2.0, 0.1, 1.0, r, subdivisions=TINY.subdivisions).swimmer,
                  TINY.samples, workers=1) for r in re_ps]
    assert np.allclose(nets, [a.net_velocity[2] for a in alone], rtol=1e-9, atol=0)
    assert slope == alone[0].net_velocity_per_re_p[2]
