"""Similar rigid parts share one factorization (bem/symmetry.py ``similarity_match``, the
Similarity section of bem/stroke_solver.py): a part whose surface is the reference scaled by s
has s times its deflated single-layer matrix, and the recycled solve applies s as it applies the
rotation.

Coarse meshes (80-element spheres, a 120-element ellipsoid, K = 4 samples, one worker): the
identity is exact up to round-off, so the recycled and direct answers agree to the solves' 1e-10
residual (condition numbers ~1e3) whatever the resolution.
"""
from __future__ import annotations

import numpy as np
import pytest

import meshes
from bem import dynamics
from bem.geometry import Surface
from bem.operator import assemble, discretise
from bem.rotations import about_axis
from bem.sampling import sample_period
from bem.single_layer import deflation
from bem.stroke_solver import RigidStroke
from bem.swimmer import RigidPart, Swimmer
from bem.symmetry import orthogonal_match, similarity_match
from validation import paper_swimmers


def _ellipsoid() -> Surface:
    return meshes.ellipsoid((1.0, 0.6, 0.4), 120)


def _scaled(surface: Surface, s: float, q: np.ndarray = np.eye(3), shift=(0.0, 0.0, 0.0)) -> Surface:
    return Surface(s * surface.nodes @ q.T + np.asarray(shift), surface.elements, surface.body)


def _deflated(surface: Surface) -> np.ndarray:
    disc = discretise(surface)
    return assemble(disc, deflation=deflation(disc))


@pytest.mark.parametrize("surface, s", [(_ellipsoid(), 0.37), (meshes.sphere(1.0, 1), 1.5),
                                        (meshes.sphere(1.0, 1), 2.0), (meshes.sphere(1.0, 1), 3.0)])
def test_a_scaled_surface_has_s_times_the_deflated_matrix_to_rounding(surface: Surface, s: float) -> None:
    """Singular, adaptive near-field and far regimes and the deflation all scale: the blocks agree
    entry by entry to rounding (measured 2e-15 to 4e-15 of the largest entry); a regime chosen
    otherwise on one pair would differ by the quadrature's error, 1e-10 or more."""
    reference, scaled = _deflated(surface), _deflated(_scaled(surface, s, shift=(0.3, -1.0, 2.0)))
    assert np.abs(scaled - s * reference).max() < 5e-14 * np.abs(scaled).max()


def test_similarity_match_finds_scale_map_and_shift_and_rejects_other_shapes() -> None:
    ell = _ellipsoid()
    q = about_axis(0, 0.7) @ about_axis(2, -1.1) @ np.diag([-1.0, 1.0, 1.0])
    other = _scaled(ell, 0.37, q, (4.0, 0.5, -2.0))
    other = Surface(other.nodes, other.elements[:, [0, 2, 1, 5, 4, 3]], other.body)  # outward again
    found, s = similarity_match(ell, other)
    assert np.allclose(found, q, atol=1e-12) and s == pytest.approx(0.37, rel=1e-14)
    assert similarity_match(ell, _scaled(ell, 1.0, about_axis(1, 0.4), (1.0, 2.0, 3.0)))[1] == 1.0
    assert orthogonal_match(ell, other) is None  # not at scale 1
    stretched = Surface(ell.nodes * [0.37, 0.37, 0.370001], ell.elements, ell.body)
    assert similarity_match(ell, stretched) is None  # not a uniform scale
    assert similarity_match(ell, meshes.ellipsoid((1.0, 0.6, 0.5), 120)) is None


def test_unequal_spheres_and_rotator_spheres_share_one_reference() -> None:
    for build in (paper_swimmers.two_spheres, paper_swimmers.rotator):
        stroke = RigidStroke.of(build(beta=3.0, subdivisions=1).swimmer.parts)
        assert len(stroke.references) == 1 and stroke.part_scale[0] == 1.0
        assert stroke.part_scale[1] == pytest.approx(3.0, rel=1e-14)


@pytest.mark.parametrize("beta", [1.5, 2.0, 3.0])
def test_unequal_spheres_one_factorization_and_the_direct_answer(beta: float) -> None:
    """Issue 26 point 1: one factorization for the two spheres of any beta, and the grand resistance,
    the thrust and the first-order slope of the direct path to 1e-8 (measured 1e-14 to 6e-14)."""
    swimmer = paper_swimmers.two_spheres(beta=beta, subdivisions=1).swimmer
    recycled = sample_period(swimmer, 4, workers=1, solver="recycled")
    direct = sample_period(swimmer, 4, workers=1, solver="direct")
    assert recycled.factorizations == 1 and direct.factorizations == direct.distinct_shapes
    a, d = recycled.samples, direct.samples
    assert np.abs(a.resistance - d.resistance).max() < 1e-8 * np.abs(d.resistance).max()
    assert np.abs(a.thrust - d.thrust).max() < 1e-8 * np.abs(d.thrust).max()
    slope = [dynamics.first_order(s.samples, 0.01).net_velocity_per_re_p for s in (recycled, direct)]
    assert abs(slope[0][2] - slope[1][2]) < 1e-8 * abs(slope[1][2])
    assert all(r.method == "gmres" for r in recycled.records if r.solved)
    assert recycled.solver_summary["worst_residual"] <= 1e-10


def test_an_ellipsoid_and_its_turned_copy_scaled_by_037_share_one_factor() -> None:
    """A rigid swimmer of an ellipsoid and the ellipsoid scaled by 0.37, turned, its pose turning
    over the stroke: one factor, the direct path's grand resistance to 1e-8."""
    ell = _ellipsoid()
    small = _scaled(ell, 0.37, about_axis(1, 0.9), (0.0, 0.0, -3.0))

    def pose(t: float) -> tuple[np.ndarray, np.ndarray]:
        return about_axis(0, 0.3 * np.sin(t)), np.array([0.0, 0.0, -0.5 * np.sin(t)])

    parts = (RigidPart(ell, lambda t: (np.eye(3), np.zeros(3))), RigidPart(small, pose))
    swimmer = Swimmer(parts, 2 * np.pi, 1.0)
    stroke = RigidStroke.of(parts)
    assert len(stroke.references) == 1 and stroke.part_scale[1] == pytest.approx(0.37, rel=1e-14)
    recycled = sample_period(swimmer, 4, workers=1, solver="recycled")
    direct = sample_period(swimmer, 4, workers=1, solver="direct")
    assert recycled.factorizations == 1
    a, d = recycled.samples, direct.samples
    assert np.abs(a.resistance - d.resistance).max() < 1e-8 * np.abs(d.resistance).max()
    assert np.abs(a.thrust - d.thrust).max() < 1e-8 * np.abs(d.thrust).max()
