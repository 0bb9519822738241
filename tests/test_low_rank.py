"""Low-rank cross blocks (bem/low_rank.py): the approximation against the dense block, where it is
refused, and the towed solve's R and thrust with it against the dense direct path."""
from __future__ import annotations

import numpy as np

import meshes
from bem import low_rank
from bem.geometry import concatenate
from bem.kernels import sampled_error
from bem.low_rank import CHECK_ROWS, TOLERANCE, LowRankBlock, aca, cross_block, well_separated
from bem.operator import assemble_block, discretise
from bem.sampling import sample_period
from validation import paper_swimmers


def _two_spheres(distance: float, subdivisions: int = 2):
    """Radii 1 and 2 with centres ``distance`` apart, as the default swimmer's at rest; targets, sources."""
    surface = concatenate([meshes.sphere(1.0, subdivisions, center=(0, 0, distance / 2)),
                           meshes.sphere(2.0, subdivisions, center=(0, 0, -distance / 2))])
    m = surface.n_elements // 2
    return discretise(surface), slice(0, m), slice(m, 2 * m)


def test_aca_of_the_default_swimmers_cross_block_is_the_dense_block_at_low_rank() -> None:
    disc, first, second = _two_spheres(10.0)
    for targets, sources in ((first, second), (second, first)):
        exact = assemble_block(disc, targets, sources)
        block = aca(disc, targets, sources)
        assert isinstance(block, LowRankBlock) and block.shape == exact.shape
        # measured: rank 192 of 960 here, 195 of 3840 at 1280 elements a sphere (the rank does not grow
        # with the mesh); at 1e-12 a quarter of the unknowns is the bound that still catches a failure
        assert block.rank < 0.25 * exact.shape[0]
        error = np.linalg.norm(block.dense() - exact) / np.linalg.norm(exact)
        assert error < 10 * TOLERANCE, error
        x = np.random.default_rng(0).standard_normal((exact.shape[1], 6))
        assert np.abs(block @ x - exact @ x).max() < 10 * TOLERANCE * np.abs(exact @ x).max()


def test_parts_that_are_not_well_separated_get_the_dense_block(monkeypatch) -> None:
    monkeypatch.setattr(low_rank, "MIN_PAIRS", 0)
    scallop = paper_swimmers.scallop(lam=6.0, elements_per_arm=150).swimmer
    surface = scallop.configuration(0.0).surface
    disc = discretise(surface)
    arm, other = slice(0, 150), slice(150, 300)
    assert not well_separated(disc, arm, other)  # the arms meet at the hinge
    assert np.array_equal(cross_block(disc, arm, other), assemble_block(disc, arm, other))
    near, first, second = _two_spheres(4.0)  # gap 1, less than the larger radius 2
    assert not well_separated(near, first, second)
    assert well_separated(*_two_spheres(10.0))


def test_an_approximation_that_does_not_pay_or_does_not_hold_is_refused() -> None:
    disc, first, second = _two_spheres(10.0, subdivisions=0)  # 20 elements each: rank 30 is the break-even
    assert aca(disc, first, second, tol=1e-15) is None  # would need more than half the break-even rank
    disc, first, second = _two_spheres(10.0)
    block = aca(disc, first, second)
    o = disc.options

    def check_error(b: LowRankBlock) -> float:  # the ACA's own check of unvisited rows and columns
        m, n = first.stop - first.start, second.stop - second.start
        error2, exact2 = sampled_error(disc.collocation[first], second.start, second.stop, disc.nodes,
                                       disc.far.points, disc.far.weights, disc.centers, disc.radii, o.leaf.s,
                                       o.leaf.t, o.leaf.w, o.eta, o.max_depth, b.u, b.v, b.rank,
                                       np.zeros(m, dtype=bool), np.zeros(n, dtype=bool), CHECK_ROWS)
        return float(np.sqrt(error2 / exact2))

    assert check_error(block) <= low_rank.CHECK_FACTOR * TOLERANCE
    spoiled = LowRankBlock(block.u * (1 + 1e-8), block.v)
    assert check_error(spoiled) > low_rank.CHECK_FACTOR * TOLERANCE


def test_recycled_solve_with_low_rank_blocks_gives_the_direct_resistance_and_thrust(monkeypatch) -> None:
    swimmer = paper_swimmers.two_spheres(subdivisions=2).swimmer
    disc = discretise(swimmer.configuration(0.0).surface)
    first, second = slice(0, 320), slice(320, 640)
    assert isinstance(cross_block(disc, first, second), np.ndarray)  # 320 x 320 elements: below MIN_PAIRS
    monkeypatch.setattr(low_rank, "MIN_PAIRS", 0)  # the solves run in this process (workers=1)
    assert isinstance(cross_block(disc, first, second), LowRankBlock)
    recycled = sample_period(swimmer, 4, workers=1, solver="recycled")
    direct = sample_period(swimmer, 4, workers=1, solver="direct")
    a, d = recycled.samples, direct.samples
    difference_r = np.abs(a.resistance - d.resistance).max() / np.abs(d.resistance).max()
    difference_f = np.abs(a.thrust - d.thrust).max() / max(np.abs(d.thrust).max(), np.abs(d.resistance).max())
    assert difference_r < 1e-8 and difference_f < 1e-8, (difference_r, difference_f)
    assert recycled.solver_summary["worst_residual"] <= 1e-10
