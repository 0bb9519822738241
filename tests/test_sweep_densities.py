"""A sweep over Re_p samples its period once (``bem.sweeps.density_groups``,
``bem.swimming.swim_densities``): the towed solves do not depend on the density.

Coarse settings, as tests/test_sweep.py (two spheres, ``subdivisions = 1``: 160 elements, K = 8).
"""
from __future__ import annotations

import pytest

from bem.sweeps import density_groups, local_client, run_points, summary
from bem.swimming import swim
from validation.paper_swimmers import two_spheres

SAMPLES = 8
SHAPES = 5
"""Distinct shapes of the coarse two-sphere stroke at K = 8 (a reciprocal stroke visits most twice)."""
SPEED = 0.5
"""Largest speed of the stroke, At a omega / 2 (a = omega = At = 1)."""
SAME = 1e-12
"""Round-off: the scaled mass properties of a point against those integrated at its density
(relative 1e-16), through the integrations; measured at most 3e-16 of the larger of the value and
SPEED."""


def build(parameters: dict):
    return two_spheres(subdivisions=1, **parameters).swimmer


def test_swimmers_that_differ_in_density_alone_are_one_group() -> None:
    points = [{"beta": beta, "amplitude": at, "re_p": re_p} for beta in (1.5, 2.0) for at in (1.0, 0.5)
              for re_p in (0.0, 0.01, 0.1)]
    # the amplitudes share the shape at t = 0: told apart by the key of all K samples
    groups = density_groups([build(p) for p in points], SAMPLES)
    assert groups == [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]]


def test_a_re_p_sweep_solves_the_towed_problems_once_and_equals_swim_at_each_point() -> None:
    re_ps = [0.0, 0.01, 0.3]
    with local_client(2) as client:
        points = run_points(build, {"re_p": re_ps}, SAMPLES, client=client)
    assert [p.parameters["re_p"] for p in points] == re_ps
    solved = [sum(r.solved for r in p.result.sampled.records) for p in points]
    towed_seconds = [sum(r.seconds for r in p.result.sampled.records) for p in points]
    assert solved == [SHAPES, 0, 0] and towed_seconds[0] > 0 and towed_seconds[1:] == [0.0, 0.0]
    assert len({p.workers for p in points}) == 1  # one task
    # the one factor of the two equal spheres, built in the client and sent to the worker
    assert [p.factorizations for p in points] == [1, 0, 0]
    for point in points:
        alone = swim(build(point.parameters), SAMPLES, workers=1)
        assert summary(point.result)["Re_p"] == pytest.approx(point.parameters["re_p"], rel=1e-14)
        for key, value in summary(alone).items():
            if isinstance(value, float) and not key.endswith("seconds"):  # wall times differ
                assert summary(point.result)[key] == pytest.approx(value, rel=SAME, abs=SAME * SPEED), key
        assert point.result.success == alone.success and point.result.message == alone.message
