"""Figures a physicist can put in a paper: what bem/plots.py and the sweep plot draw."""
from __future__ import annotations

import numpy as np
import pytest

import bem.plots as plots
import meshes
from bem import resistance, towed_flow
from bem.flow import plane_grid
from bem.swimming import swim
from validation.paper_swimmers import rotator, two_spheres

LABELS = ("Ux", "Uy", "Uz", "Ox", "Oy", "Oz")


@pytest.fixture
def drawn(monkeypatch) -> list:
    """The figures the plot functions would save, in order."""
    figures = []
    monkeypatch.setattr(plots, "_save_atomically", lambda fig, path: figures.append(fig))
    return figures


@pytest.fixture(scope="module")
def coarse_two_spheres():
    return swim(two_spheres(subdivisions=1).swimmer, samples=8, workers=1)


def test_motion_figure_is_one_column_without_empty_panels_or_round_off(drawn, coarse_two_spheres) -> None:
    plots.plot_motion(coarse_two_spheres, LABELS, "motion.png")
    fig = drawn[0]
    assert fig.get_size_inches()[0] == pytest.approx(plots.COLUMN)
    # the two spheres neither turn nor leave the z axis: U(t) and the stroboscopic drift, nothing else
    assert len(fig.axes) == 2
    title = fig._suptitle.get_text()
    assert r"\langle U_z \rangle" in title and "Omega" not in title and "U_x" not in title
    assert "e-" not in title  # exponents in mathtext, not 1.05e-05
    for ax in fig.axes:
        assert "(length" in ax.get_ylabel() or "(rad" in ax.get_ylabel()
        assert "$" in ax.get_xlabel()  # mathtext


def test_stroboscopic_panel_holds_the_positions_at_whole_periods(drawn, coarse_two_spheres) -> None:
    plots.plot_motion(coarse_two_spheres, LABELS, "motion.png")
    motion = coarse_two_spheres.finite
    line, points = drawn[0].axes[-1].get_lines()
    k = len(motion.times)
    assert np.array_equal(points.get_xdata(), np.arange(motion.periods + 1))
    assert np.allclose(points.get_ydata(), motion.positions[::k, 2])
    slope = np.diff(line.get_ydata())
    assert np.allclose(slope, motion.net_velocity[2] * coarse_two_spheres.period)
    assert line.get_ydata()[-1] == pytest.approx(motion.positions[-1, 2])


def test_a_swimmer_held_fixed_shows_its_rotation_not_an_empty_translation_panel(drawn) -> None:
    result = swim(rotator(subdivisions=1).swimmer, samples=8, workers=1)
    plots.plot_motion(result, LABELS, "motion.png")
    fig = drawn[0]
    assert len(fig.axes) == 2  # Omega(t) and the stroboscopic rotation: no empty U panel
    assert "rad" in fig.axes[0].get_ylabel() and "rotation" in fig.axes[1].get_ylabel()
    assert r"\Omega_z" in fig._suptitle.get_text()


def test_nearest_defined_fills_only_the_undefined_points() -> None:
    values = np.arange(20.0).reshape(4, 5)
    holed = values.copy()
    holed[1:3, 1:3] = np.nan
    filled = plots.nearest_defined(holed)
    assert np.isfinite(filled).all()
    assert np.array_equal(filled[np.isfinite(holed)], values[np.isfinite(holed)])
    assert set(filled[1:3, 1:3].ravel()) <= set(holed[np.isfinite(holed)].ravel())
    with pytest.raises(ValueError, match="no grid point"):
        plots.nearest_defined(np.full((3, 3), np.nan))


def test_flow_figure_colours_up_to_the_surface_with_units(drawn) -> None:
    surface = meshes.sphere(1.0, 1)
    grid = plane_grid(1, 0.0, (-2, 0, -2), (2, 0, 2), 21)
    field = towed_flow(resistance(surface), [1, 0, 0, 0, 0, 0], grid.points)
    assert field.inside.any()
    plots.plot_flow_plane(grid, field, surface, "flow.png", "sphere")
    fig = drawn[0]
    ax = fig.axes[0]
    assert fig.get_size_inches()[0] == pytest.approx(plots.COLUMN)
    assert ax.get_xlabel() == "$x$ (length)" and ax.get_ylabel() == "$z$ (length)"
    from matplotlib.contour import QuadContourSet
    filled = [c for c in ax.collections if isinstance(c, QuadContourSet)]
    assert len(filled) == 2  # the speed (NaN inside filled by plots.nearest_defined), then the bodies
    assert ax.get_facecolor()[:3] == (1.0, 1.0, 1.0)  # no grey background showing between the two
    assert "length/time" in fig.axes[1].get_ylabel()


def _record(beta: float, eps: float, slope: float) -> dict:
    return {"parameters": {"beta": beta, "eps": eps}, "net_component": "Uz", "Re_p": 0.01,
            "first_order": {"net_velocity_per_Re_p": [0.0, 0.0, slope]}}


def test_sweep_plot_states_what_is_fixed_and_draws_log_axes(tmp_path, monkeypatch) -> None:
    import matplotlib.figure

    from cli import sweep
    from cli.main import build_parser
    args = build_parser().parse_args(["sweep", "--vary", "beta=1.5,3", "--vary", "eps=0.1,0.05",
                                      "--amplitude", "0.8", "--samples", "8"])
    records = [_record(b, e, -e * b) for b in (1.5, 3.0) for e in (0.1, 0.05)]
    fixed = sweep._fixed(records[0], ["beta", "eps"], args)
    assert fixed == "$A_t$ = 0.8, $a$ = 1, subdivisions = 3, $Re_p = 0.01$, 8 samples"
    saved = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", lambda fig, *a, **k: saved.append(fig))
    sweep._plot(records, ["beta", "eps"], str(tmp_path / "sweep.png"), fixed, "xy")
    ax = saved[0].axes[0]
    assert saved[0].get_size_inches()[0] == pytest.approx(plots.COLUMN)
    assert ax.get_xscale() == ax.get_yscale() == "log" and ax.get_title() == fixed
    assert ax.get_ylabel() == r"$|$$d\langle U_z \rangle / dRe_p$$|$ (length/time)"
    assert all((line.get_ydata() > 0).all() for line in ax.get_lines())  # magnitudes on the log axis


@pytest.mark.parametrize("argv, phrase", [
    (["--vary", "beta=1.5,2", "--log", "y"], "--log y: it sets the axes of --plot; give --plot FILE.png too"),
    (["--vary", "slip=-0.5,0.5", "--example", "squirmer", "--log", "x", "--plot", "s.png"],
     "--log x: slip takes the value -0.5 <= 0"),
])
def test_sweep_log_option_is_checked_before_any_work(capsys, tmp_path, monkeypatch, argv, phrase) -> None:
    from cli.main import main
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", *argv]) == 2
    err = capsys.readouterr().err
    assert phrase in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.png").exists()


def test_validation_figures_render_their_mathtext_one_column_wide(tmp_path) -> None:
    from types import SimpleNamespace

    from validation import figures
    rows = [SimpleNamespace(bem=0.1 * (1 + i), corrected=0.1, eps=0.1 / 2**i, value=lambda form: 0.05)
            for i in range(3)]
    table = SimpleNamespace(title="Two spheres on a line, eps sweep", rows=rows, forms=lambda: ["corrected"])
    drawn = [figures.scallop_angle([(10.0, rows, None), (20.0, rows, 22.0)], (20.0, 30.0, 40.0),
                                   "Scallop against theta0, lambda = 10, 20", tmp_path / "angles.png"),
             figures.slope_against_eps(table, 2.0, tmp_path / "slope.png"),
             figures.net_against_re_p(np.array([0.01, 0.1, 1.0]), np.array([1e-5, 1e-4, 8e-4]), 1e-3,
                                      tmp_path / "re_p.png")]
    import matplotlib.image
    for path in drawn:  # saved whole: every label parsed by mathtext
        height, width = matplotlib.image.imread(path).shape[:2]
        assert width == pytest.approx(figures.COLUMN * 200, abs=2)
    assert figures._math("theta0 at lambda = 10, eps = 0.1") == r"$\theta_0$ at $\lambda$ = 10, $\epsilon$ = 0.1"
