"""One failure convention (scipy's): results carry ``success`` and ``message``; a solve that stops
short warns with ``NotConvergedWarning``; a computation with no result raises ``NumericalFailure``;
the command line reports either as one line and exit 1 (bad input is exit 2), never a traceback.

Each test forces the failure (an iteration limit of 1, one period of integration, an integrator
that gives up) and checks the flag, the warning, the message and the exit code.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import meshes
from bem import dynamics, linalg
from bem.failures import NotConvergedWarning, NumericalFailure
from bem.operator import assemble, discretise
from cli import main as cli_main

COARSE_SWIM = ("swim", "--subdivisions", "1", "--samples", "8", "--workers", "1", "--quiet")


def sphere_system() -> tuple[np.ndarray, np.ndarray]:
    """The (undeflated) single-layer matrix of an 80-element sphere and a translation right-hand side."""
    disc = discretise(meshes.sphere(1.0, 1))
    matrix = assemble(disc)
    rhs = np.tile([1.0, 0.0, 0.0], disc.collocation.shape[0])[:, None]
    return matrix, rhs


def test_gmres_at_its_iteration_limit_warns_and_reports_failure() -> None:
    matrix, rhs = sphere_system()
    with pytest.warns(NotConvergedWarning, match="above the tolerance"):
        _, info = linalg.solve(matrix, rhs, method="gmres", tol=1e-12, max_iterations=1)
    assert not info.success and info.residual > 1e-12 and "GMRES" in info.message
    _, info = linalg.solve(matrix, rhs, method="gmres", tol=1e-10)
    assert info.success and info.residual <= 1e-10
    # no iteration at all is a zero solution that says so; a restart length of 0 would never end
    with pytest.warns(NotConvergedWarning, match="after 0 iteration"):
        x, info = linalg.solve(matrix, rhs, method="gmres", max_iterations=0)
    assert not info.success and not np.any(x)
    with pytest.raises(ValueError, match="restart >= 1"):
        linalg.gmres(lambda v: matrix @ v, lambda v: v, rhs, restart=0)


def test_finite_inertia_short_of_the_periodic_state_warns() -> None:
    from tests.test_dynamics import sphere_samples
    thrust = np.zeros((8, 6))
    thrust[:, 2] = np.cos(2 * np.pi * np.arange(8) / 8)
    samples = sphere_samples(rho=3.0, thrust=thrust)
    with pytest.warns(NotConvergedWarning, match="NOT reached"):
        run = dynamics.finite_inertia(samples, 1.0, periods=1)
    assert not run.success and "NOT reached" in run.message
    run = dynamics.finite_inertia(samples, 1.0)
    assert run.success and "reached" in run.message


def failing_solve_ivp(*args, **kwargs):
    """What scipy returns when the integrator gives up."""
    class Failed:
        success = False
        message = "Required step size is less than spacing between numbers."
    return Failed()


def test_integrator_failure_raises_numerical_failure(monkeypatch) -> None:
    from tests.test_dynamics import sphere_samples
    monkeypatch.setattr(dynamics, "solve_ivp", failing_solve_ivp)
    with pytest.raises(NumericalFailure, match="step size"):
        dynamics.finite_inertia(sphere_samples(rho=3.0), 1.0)


def test_cli_swim_integrator_failure_is_one_line_exit_1(monkeypatch, capsys) -> None:
    monkeypatch.setattr(dynamics, "solve_ivp", failing_solve_ivp)
    code = cli_main.main(list(COARSE_SWIM))
    out, err = capsys.readouterr()
    assert code == 1
    assert err.strip().count("\n") == 0 and err.startswith("bem swim: failed: the time integration")
    assert "Traceback" not in err and out == ""


def test_cli_swim_not_converged_is_reported_and_exits_1(monkeypatch, capsys) -> None:
    one_period = dynamics.finite_inertia

    def finite_inertia(samples, re_p, **options):
        return one_period(samples, re_p, **{**options, "periods": 1})

    monkeypatch.setattr(dynamics, "finite_inertia", finite_inertia)
    code = cli_main.main([*COARSE_SWIM, "--json"])
    out, err = capsys.readouterr()
    record = json.loads(out)
    assert code == 1
    assert record["success"] is False and "NOT reached" in record["message"]
    assert record["finite"]["success"] is False
    assert err.strip().splitlines()[-1].startswith("bem swim: failed: periodic state NOT reached")


def test_solve_beyond_its_diagnostic_limits_is_not_a_success(monkeypatch, capsys) -> None:
    """A solve whose interior velocity error exceeds the limit (lowered here to 1e-7, below the 80-element
    sphere's 3.3e-4 and the CLI's default 1280-element sphere's 1.8e-6) warns, reports success = False, and `bem resistance` prints its table and exits 1."""
    from bem import towed
    monkeypatch.setattr(towed, "INTERIOR_VELOCITY_LIMIT", 1e-7)
    with pytest.warns(NotConvergedWarning, match="interior velocity error"):
        sol = towed.solve_towed(meshes.sphere(1.0, 1))
    assert not sol.diagnostics.success and "interior velocity error" in sol.diagnostics.message
    code = cli_main.main(["resistance", "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 1 and json.loads(out)["diagnostics"]["success"] is False
    assert err.strip().startswith("bem resistance: failed: interior velocity error") and err.count("\n") == 1
