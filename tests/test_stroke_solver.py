"""The recycled stroke solver (bem/stroke_solver.py) against the direct path.

Coarse meshes throughout (80-element spheres, 150-element scallop arms, K = 4
or 8 samples, one worker): the identities are exact up to round-off, so the
recycled and direct answers must agree to the GMRES / LU tolerance (1e-10
residual) whatever the resolution.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import meshes
from bem.geometry import Surface, concatenate, outward_volumes
from bem.operator import assemble, assemble_block, discretise, placed
from bem.rotations import about_axis
from bem.sampling import sample_period
from bem.single_layer import deflation
from bem.stroke_solver import (RigidStroke, _BlockSystem, central_shape, check_deforming_memory, ensure_factor,
                               factor_key, load_factor, solve_sample)
from bem.swimmer import RigidPart, Swimmer
from bem.symmetry import mirror_group, orthogonal_match
from validation import paper_swimmers

MIRROR = np.diag([-1.0, 1.0, 1.0])
COARSE = {"two-spheres": {"subdivisions": 1}, "rotator": {"subdivisions": 1},
          "scallop": {"lam": 6.0, "elements_per_arm": 150}, "deforming-sphere": {"subdivisions": 1},
          "squirmer": {"subdivisions": 1}}


def _arm() -> Surface:
    return meshes.scallop_arm(1.0, 6.0, 0.5, 150)


def test_orthogonal_match_finds_mirror_rotation_and_translation_and_rejects_other_shapes() -> None:
    arm = _arm()
    assert np.allclose(orthogonal_match(arm, meshes.mirrored_x(arm)), MIRROR, atol=1e-12)
    q = about_axis(0, 0.7) @ about_axis(2, -1.1)
    moved = Surface(arm.nodes @ q.T + [3.0, -1.0, 2.0], arm.elements, arm.body)
    assert np.allclose(orthogonal_match(arm, moved), q, atol=1e-12)
    assert orthogonal_match(meshes.sphere(1.0, 1), meshes.sphere(1.0, 1, center=(0, 0, 5))) is not None
    assert orthogonal_match(meshes.sphere(1.0, 1), meshes.sphere(2.0, 1)) is None
    bent = Surface(arm.nodes * [1.0, 1.0, 1.001], arm.elements, arm.body)
    assert orthogonal_match(arm, bent) is None
    # the same nodes turned inside out (orientation reversed) do not share the operator's deflation
    flipped = Surface(arm.nodes, arm.elements[:, [0, 2, 1, 5, 4, 3]], arm.body)
    assert orthogonal_match(arm, flipped) is None
    # a mirror image whose elements list their corners from another one: the same factor under the
    # symmetric default leaf rule, not under a collapsed Gauss rule, which samples other points of
    # a relabelled element (the shared factor was 6.6e-9 off in R)
    from bem.operator import QuadratureOptions
    from bem.quadrature import gauss_triangle
    relabelled = Surface(arm.nodes * [-1.0, 1.0, 1.0], arm.elements[:, [1, 0, 2, 3, 5, 4]], arm.body)
    assert np.allclose(orthogonal_match(arm, relabelled), MIRROR, atol=1e-12)
    assert orthogonal_match(arm, relabelled, QuadratureOptions(leaf=gauss_triangle(5))) is None
    assert orthogonal_match(arm, meshes.mirrored_x(arm), QuadratureOptions(leaf=gauss_triangle(5))) is not None


def test_central_shape_is_the_middle_of_the_stroke_wherever_each_shape_lies() -> None:
    """Spheres of radius 1.0 .. 1.4 in a shuffled order, each elsewhere: the largest node distance
    from radius r to the others is 0.2 + |r - 1.2|, least at r = 1.2."""
    radii = [1.3, 1.0, 1.4, 1.2, 1.1]
    spheres = [meshes.sphere(r, 1, center=(7.0 * i, -3.0 * i, 1.0)) for i, r in enumerate(radii)]
    assert central_shape(spheres) == 3
    assert central_shape(spheres[:3]) == 0  # 1.3 is 0.3 from 1.0 and 0.1 from 1.4
    assert central_shape([spheres[1], spheres[4], spheres[3]]) == 1  # 1.1: 0.1 from both
    assert central_shape([spheres[1], spheres[3]]) == 0  # a tie: the first
    with pytest.raises(ValueError, match="same elements"):
        central_shape([spheres[0], meshes.sphere(1.0, 2)])


def test_self_block_turns_with_the_part_and_cross_blocks_equal_the_whole_matrix() -> None:
    """A_pp(t) = (I (x) Q) A_ref (I (x) Q)^T for a rotation and for the mirror, deflation included,
    and assemble_block reproduces the off-diagonal blocks of assemble."""
    arm = _arm()
    disc = discretise(arm)
    reference = assemble(disc, deflation=deflation(disc))
    m = arm.n_elements
    for q, other in ((MIRROR, meshes.mirrored_x(arm)),
                     (about_axis(1, 0.4), Surface(arm.nodes @ about_axis(1, 0.4).T, arm.elements, arm.body))):
        d = discretise(other)
        big_q = np.kron(np.eye(m), q)
        turned = big_q @ reference @ big_q.T
        assert np.abs(assemble(d, deflation=deflation(d)) - turned).max() < 1e-12 * np.abs(reference).max()
    pair = RigidPart(arm, lambda t: (about_axis(1, -0.5), np.zeros(3))), \
        RigidPart(meshes.mirrored_x(arm), lambda t: (about_axis(1, 0.5), np.zeros(3)))
    both = Surface(np.concatenate([pair[0].nodes(0), pair[1].nodes(0)]),
                   np.concatenate([arm.elements, arm.elements[:, [0, 2, 1, 5, 4, 3]] + arm.nodes.shape[0]]),
                   np.concatenate([arm.body, arm.body + 1]))
    d = discretise(both)
    whole = assemble(d, deflation=deflation(d))
    first, second = slice(0, m), slice(m, 2 * m)
    assert np.abs(assemble_block(d, first, second) - whole[:3 * m, 3 * m:]).max() < 1e-14 * np.abs(whole).max()
    assert np.abs(assemble_block(d, second, first) - whole[3 * m:, :3 * m]).max() < 1e-14 * np.abs(whole).max()


def test_placed_discretisation_is_that_of_the_moved_surface() -> None:
    """bem.operator.placed (a rigid part's rules moved, not recomputed) against discretise of the
    moved surface: a rotated sphere beside a mirrored 6:1 stretched one, whose slivers take more
    panels in the singular rule (the padding), to round-off in every field and in the matrix."""
    sphere = meshes.sphere(1.0, 1)
    stretched = Surface(sphere.nodes * [6.0, 1.0, 1.0], sphere.elements, sphere.body)
    poses = [(about_axis(2, 0.8) @ about_axis(0, -0.3), np.array([0.5, -9.0, 1.0])),
             (MIRROR @ about_axis(1, 1.2), np.array([2.0, 4.0, -3.0]))]
    pieces = [(discretise(s), q, d) for s, (q, d) in zip((sphere, stretched), poses)]
    assert pieces[0][0].singular.weights.shape[1] < pieces[1][0].singular.weights.shape[1]
    moved = concatenate([Surface(s.nodes @ q.T + d, s.elements, s.body)
                         for s, (q, d) in zip((sphere, stretched), poses)])
    direct, placed_disc = discretise(moved), placed(pieces, moved)
    def fields(d) -> dict:  # the singular rules are padded differently (zero weights): their integrals
        w, x = d.singular.weights, d.singular.points
        r = np.linalg.norm(x - d.collocation[:, None], axis=-1)
        integrals = np.concatenate([w.sum(axis=1)[:, None], np.einsum("mq,mqd->md", w, x),
                                    (w / r).sum(axis=1)[:, None]], axis=1)
        return {"collocation": d.collocation, "normals": d.normals, "nodes": d.nodes, "centers": d.centers,
                "radii": d.radii, "far points": d.far.points, "far weights": d.far.weights,
                "far normals": d.far.normals, "areas": d.moments.area, "first moments": d.moments.first,
                "normal integrals": d.moments.normal, "singular rule's integrals of 1, x, 1/r": integrals}

    for (name, a), b in zip(fields(direct).items(), fields(placed_disc).values()):
        assert a.shape == b.shape and np.abs(a - b).max() < 1e-13 * max(np.abs(a).max(), 1.0), name
    reference = assemble(direct, deflation=deflation(direct))
    error = np.abs(assemble(placed_disc, deflation=deflation(placed_disc)) - reference).max()
    assert error < 1e-13 * np.abs(reference).max()
    # without the singular rule (the recycled solver's): the same blocks between the two bodies,
    # and no whole matrix (whose diagonal needs that rule)
    bare = placed(pieces, moved, singular=False)
    assert bare.singular.weights.shape[1] == 0
    n = sphere.n_elements
    for rows, cols in ((slice(0, n), slice(n, 2 * n)), (slice(n, 2 * n), slice(0, n))):
        block = assemble_block(bare, rows, cols)
        assert np.abs(block - reference[3 * rows.start:3 * rows.stop, 3 * cols.start:3 * cols.stop]).max() \
            < 1e-13 * np.abs(reference).max()
    with pytest.raises(ValueError, match="no singular rule"):
        assemble(bare)
    # pieces kept without their rule (the recycled solver's cache) place only without it
    stripped = [(discretise(d.surface, d.options, singular=False), q, s) for d, q, s in pieces]
    again = placed(stripped, moved, singular=False)
    assert np.array_equal(assemble_block(again, slice(0, n), slice(n, 2 * n)),
                          assemble_block(bare, slice(0, n), slice(n, 2 * n)))
    with pytest.raises(ValueError, match="a piece has no singular rule"):
        placed(stripped, moved)
    # a block within one body would lack its self and deflation terms: refused
    with pytest.raises(ValueError, match="share a body"):
        assemble_block(direct, slice(0, n), slice(n - 1, 2 * n))


def test_scallop_arms_share_one_factor_and_unequal_spheres_too() -> None:
    scallop = paper_swimmers.scallop(**COARSE["scallop"]).swimmer
    assert len(RigidStroke.of(scallop.parts).references) == 1
    unequal = RigidStroke.of(paper_swimmers.two_spheres(beta=2.0, subdivisions=1).swimmer.parts)
    assert len(unequal.references) == 1 and unequal.part_scale == (1.0, 2.0)  # sphere b is sphere a scaled
    assert len(RigidStroke.of(paper_swimmers.two_spheres(beta=1.0, subdivisions=1).swimmer.parts).references) == 1


@pytest.mark.parametrize("name", list(paper_swimmers.BUILTINS))
def test_recycled_and_direct_give_the_same_resistance_and_thrust(name: str) -> None:
    swimmer = paper_swimmers.BUILTINS[name](**COARSE[name]).swimmer
    # the deforming sphere's shape velocity (~ sin 2 omega t) is zero at all of 4 samples: 8
    samples = 8 if name == "deforming-sphere" else 4
    recycled = sample_period(swimmer, samples, workers=1, solver="recycled")
    direct = sample_period(swimmer, samples, workers=1, solver="direct")
    a, d = recycled.samples, direct.samples
    # both solve the same matrix to a 1e-10 residual; condition numbers are ~1e3 (measured 3e-13 and
    # 7e-12 on the scallop)
    assert np.abs(a.resistance - d.resistance).max() < 1e-8 * np.abs(d.resistance).max()
    assert np.abs(a.thrust - d.thrust).max() < 1e-8 * max(np.abs(d.thrust).max(), np.abs(d.resistance).max())
    assert all(r.success for r in recycled.records) and all(r.success for r in direct.records)
    assert direct.solver == "direct" and direct.factorizations == direct.distinct_shapes
    summary = recycled.solver_summary
    assert summary["worst_residual"] <= 1e-10
    assert recycled.solver == "recycled"
    rigid = name != "deforming-sphere"
    # rigid: one factor per distinct part, GMRES at every sample; the deforming sphere's shapes
    # are mirror images of themselves in x and y (and z at t = 0): each solved in its mirror blocks
    assert all(r.method == ("gmres" if rigid else "mirror-lu") for r in recycled.records if r.solved)
    assert recycled.factorizations == (len(RigidStroke.of(swimmer.parts).references) if rigid
                                       else recycled.distinct_shapes)


def test_a_mirrored_shape_whose_rows_do_not_commute_is_solved_whole(monkeypatch) -> None:
    """The fallback of :class:`bem.stroke_solver.MirroredShape`: the direct solve of the whole matrix."""
    from bem import stroke_solver
    from bem.batch import shape_solution
    from bem.towed import solve_towed
    surface = paper_swimmers.deforming_sphere(**COARSE["deforming-sphere"]).swimmer.configuration(0.4).surface
    group = mirror_group(surface)
    mirrored = stroke_solver.MirroredShape(surface, group)(1.0)
    monkeypatch.setattr(stroke_solver, "mirrored_solve", lambda *args: None)
    whole = stroke_solver.MirroredShape(surface, group)(1.0)
    direct = shape_solution(solve_towed(surface, viscosity=1.0))
    assert (mirrored.method, whole.method) == ("mirror-lu", "lu") and whole.success
    for solution in (mirrored, whole):
        assert np.abs(solution.resistance - direct.resistance).max() < 1e-10 * np.abs(direct.resistance).max()
        assert np.abs(solution.traction - direct.traction).max() < 1e-10 * np.abs(direct.traction).max()


def _turned_deforming_sphere() -> Swimmer:
    """The coarse deforming sphere with its mesh turned off every coordinate plane (no mirror left)."""
    swimmer = paper_swimmers.deforming_sphere(**COARSE["deforming-sphere"]).swimmer
    part = swimmer.parts[0]
    q = about_axis(0, 0.3) @ about_axis(1, 0.5)
    return replace(swimmer, parts=(replace(part, nodes=lambda t: part.nodes(t) @ q.T),))


def test_a_deforming_swimmer_without_mirrors_is_preconditioned_by_its_central_shape() -> None:
    swimmer = _turned_deforming_sphere()
    assert mirror_group(swimmer.configuration(0.0).surface) is None
    recycled = sample_period(swimmer, 8, workers=1, solver="recycled")
    direct = sample_period(swimmer, 8, workers=1, solver="direct")
    a, d = recycled.samples, direct.samples
    assert np.abs(a.resistance - d.resistance).max() < 1e-8 * np.abs(d.resistance).max()
    assert np.abs(a.thrust - d.thrust).max() < 1e-8 * max(np.abs(d.thrust).max(), np.abs(d.resistance).max())
    assert all(r.method == "gmres" for r in recycled.records if r.solved)
    assert recycled.factorizations == 1 and recycled.solver_summary["worst_residual"] <= 1e-10


def test_a_deforming_shape_past_the_iteration_threshold_is_factored_itself(tmp_path) -> None:
    """Issue 7 point 2: GMRES with another shape's factor stops at ``threshold`` iterations and the
    shape's own matrix is LU-solved instead (a new factorization), with the direct answer."""
    from bem.batch import shape_solution
    from bem.stroke_solver import PreconditionedShape
    from bem.towed import solve_towed
    swimmer = _turned_deforming_sphere()
    anchor, other = (swimmer.configuration(t).surface for t in (0.0, 0.25 * swimmer.period))
    ensure_factor(anchor, tmp_path, dtype=np.float64)
    key = factor_key(anchor, dtype=np.float64)
    direct = shape_solution(solve_towed(other, viscosity=1.0))
    recycled = PreconditionedShape(other, key, str(tmp_path))(1.0)
    factored = PreconditionedShape(other, key, str(tmp_path), threshold=1)(1.0)
    assert recycled.method == "gmres" and recycled.iterations > 1
    assert factored.method in ("lu", "lu64") and factored.success
    for solution in (recycled, factored):
        assert np.abs(solution.resistance - direct.resistance).max() < 1e-8 * np.abs(direct.resistance).max()


def test_reported_residual_is_that_of_the_whole_matrix(tmp_path) -> None:
    """The recycled solve never forms the self blocks: its residual ``b - y - U x`` rests on the
    double-precision factors.  Checked against the whole assembled matrix (scallop: two arms that
    share one factor, one of them mirrored)."""
    swimmer = paper_swimmers.scallop(**COARSE["scallop"]).swimmer
    stroke = RigidStroke.of(swimmer.parts)
    for reference in stroke.references:
        ensure_factor(reference, tmp_path)
    blocks = stroke.blocks(swimmer.parts, 0.3)
    disc = discretise(swimmer.configuration(0.3).surface)
    whole = assemble(disc, deflation=deflation(disc))
    cross = {(p, s): assemble_block(disc, a.rows, b.rows) for p, a in enumerate(blocks)
             for s, b in enumerate(blocks) if p != s}
    system = _BlockSystem(list(blocks), [load_factor(str(tmp_path), b.key) for b in blocks], cross)
    rhs = np.random.default_rng(1).normal(size=(whole.shape[0], 6))
    x, info = system.solve(rhs, 1e-10)
    true = (np.linalg.norm(rhs - whole @ x, axis=0) / np.linalg.norm(rhs, axis=0)).max()
    assert info.success and true <= 1e-10
    # the blocks carry the parts' poses (their discretisation is moved there): blocks of another
    # configuration are refused, not solved on the wrong geometry
    with pytest.raises(ValueError, match="blocks' part surfaces"):
        solve_sample(swimmer.configuration(0.3).surface.translated([3.0, 0.0, 0.0]), list(blocks), tmp_path, 1.0)
    # the two differ by the factors' rounding (~1e-16 times the condition number, ~1e3)
    assert abs(true - info.residual) < 1e-12


def test_the_scallop_s_mirrored_arms_are_solved_as_sum_and_difference(tmp_path) -> None:
    """The scallop's arms are each other's mirror image in every configuration: solved as the
    pair's sum and difference from one cross block and body 0's six motions, the answer is the
    block Gauss-Seidel one and the residual reported is each original column's against the whole
    matrix.  A pair that is not mirrored (one arm moved) takes the general path."""
    from bem.stroke_solver import _MirrorPair
    from bem.rotations import rigid_velocities
    swimmer = paper_swimmers.scallop(**COARSE["scallop"]).swimmer
    stroke = RigidStroke.of(swimmer.parts)
    for reference in stroke.references:
        ensure_factor(reference, tmp_path)
    blocks = stroke.blocks(swimmer.parts, 0.3)
    surface = swimmer.configuration(0.3).surface
    disc = discretise(surface)
    whole = assemble(disc, deflation=deflation(disc))
    vols = outward_volumes(surface)
    rhs = np.zeros((surface.n_elements, 3, 12))
    for k in range(2):
        on = surface.body == k
        rhs[on, :, 6 * k:6 * k + 6] = rigid_velocities(disc.collocation[on], vols.centroid[k])
    rhs = rhs.reshape(whole.shape[0], 12)
    pair = _MirrorPair.of(blocks, disc, rhs)
    assert pair is not None and np.allclose(pair.s, MIRROR, atol=1e-12)
    factor = load_factor(str(tmp_path), blocks[0].key)
    x, info = pair.solve(factor, assemble_block(disc, blocks[1].rows, blocks[0].rows), rhs, 1e-10)
    true = (np.linalg.norm(rhs - whole @ x, axis=0) / np.linalg.norm(rhs, axis=0)).max()
    assert info.success and true <= 1e-10 and abs(true - info.residual) < 1e-12
    assert "mirror pair" in info.message
    cross = {(p, s): assemble_block(disc, a.rows, b.rows) for p, a in enumerate(blocks)
             for s, b in enumerate(blocks) if p != s}
    general, _ = _BlockSystem(list(blocks), [factor, factor], cross).solve(rhs, 1e-10)
    assert np.abs(x - general).max() < 1e-8 * np.abs(general).max()
    # the second arm 0.05 a off its mirror position: not a mirror pair
    moved = Surface(surface.nodes.copy(), surface.elements, surface.body)
    arm = np.unique(surface.elements[blocks[1].rows])
    moved.nodes[arm] += [0.0, 0.05, 0.0]
    moved_disc = discretise(moved)
    assert _MirrorPair.of(blocks, moved_disc, rhs) is None
    # right-hand sides that are not body 0's mirrored for body 1: not either
    assert _MirrorPair.of(blocks, disc, np.random.default_rng(2).normal(size=rhs.shape)) is None


@pytest.mark.parametrize("turn", ["mirror skewed", "rotation by pi"])
def test_a_mirror_pair_in_any_orientation_gives_the_direct_answer(turn, tmp_path) -> None:
    """Two 150-element scallop arms whose involution is a mirror in a plane off the axes (T mixes
    the motions) or a rotation by pi (det S = +1): the pair's path against the direct solve."""
    from bem.towed import solve_towed
    arm = meshes.scallop_arm(1.0, 6.0, meshes.scallop_gap(0.4, 1.0, 1.0), 150)
    if turn == "mirror skewed":
        other, lab = meshes.mirrored_x(arm), about_axis(2, 0.7) @ about_axis(0, 0.4)
        poses = (lab @ about_axis(1, -0.5), lab @ about_axis(1, 0.5))
    else:  # arm 1 is arm 0 turned by pi about z
        other = Surface(arm.nodes, arm.elements, arm.body)
        poses = (about_axis(1, -0.5), about_axis(2, np.pi) @ about_axis(1, -0.5))
    parts = (RigidPart(arm, lambda t, q=poses[0]: (q, np.zeros(3))),
             RigidPart(other, lambda t, q=poses[1]: (q, np.zeros(3))))
    stroke = RigidStroke.of(parts)
    for reference in stroke.references:
        ensure_factor(reference, tmp_path)
    assert len(stroke.references) == 1
    blocks = stroke.blocks(parts, 0.0)
    surface = concatenate([Surface(p.nodes(0.0), p.elements, p.surface.body) for p in parts])
    solution = solve_sample(surface, list(blocks), tmp_path, 1.0)
    assert "mirror pair" in solution.diagnostics.message and solution.diagnostics.success
    direct = solve_towed(surface)
    grand = direct.grand_resistance
    assert np.abs(solution.grand_resistance - grand).max() < 1e-10 * np.abs(grand).max()


def test_factors_are_cached_once_for_every_viscosity_and_opening_angle(tmp_path) -> None:
    """A theta0 sweep at a fixed gap, at two viscosities, factors the arm once."""
    made = []
    for theta0, viscosity in ((0.5, 1.0), (0.7, 1.0), (0.7, 3.0)):
        swimmer = paper_swimmers.scallop(theta0=theta0, viscosity=viscosity, gap=meshes.scallop_gap(0.4, 1.0, 1.0),
                                         **COARSE["scallop"]).swimmer
        made.append(sample_period(swimmer, 4, workers=1, cache_dir=tmp_path).factorizations)
    assert made == [1, 0, 0]
    assert len(list(tmp_path.glob("factor-*"))) == 1


def test_a_stroke_too_large_for_memory_is_refused_before_any_work(monkeypatch) -> None:
    from bem import failures, linalg, sampling
    monkeypatch.setattr(sampling, "check_memory", lambda *a: None)  # the samples' own limit: test_cli_errors.py
    swimmer = paper_swimmers.scallop(**COARSE["scallop"]).swimmer
    stroke = RigidStroke.of(swimmer.parts)
    # one 450-unknown float64 factor and two 450 x 450 float64 cross blocks
    need = 8 * 450 ** 2 + 8 * 2 * 450 ** 2
    monkeypatch.setattr(linalg, "available_memory", lambda: int(need / 0.9) + 1)
    stroke.check_memory(swimmer.parts)
    monkeypatch.setattr(linalg, "available_memory", lambda: int(need / 0.9) - 1)
    with pytest.raises(failures.ProblemTooLarge, match="300 elements in 2 rigid parts need"):
        sample_period(swimmer, 4, workers=1)


def test_a_deforming_stroke_too_large_for_memory_is_refused_before_any_work(monkeypatch, tmp_path) -> None:
    from bem import failures, linalg, sampling
    monkeypatch.setattr(sampling, "check_memory", lambda *a: None)  # the samples' own limit: test_cli_errors.py
    swimmer = _turned_deforming_sphere()
    n = 3 * swimmer.configuration(0.0).surface.n_elements
    need = 8 * n * n + 2 * 12 * n * n  # the shared float64 factor; two processes' matrix and float32 copy
    monkeypatch.setattr(linalg, "available_memory", lambda: int(need / 0.9) - 1)
    with pytest.raises(failures.ProblemTooLarge, match="elements of a deforming swimmer need .* on 2 process"):
        sample_period(swimmer, 8, workers=2, cache_dir=tmp_path)
    assert not list(tmp_path.iterdir())  # nothing factored, nothing stored
    monkeypatch.setattr(linalg, "available_memory", lambda: int(need / 0.9) + 1)
    check_deforming_memory(n // 3, 2)
    # solved in mirror blocks: no factor, and each process may need the whole matrix (the fallback)
    mirrored = paper_swimmers.deforming_sphere(**COARSE["deforming-sphere"]).swimmer
    monkeypatch.setattr(linalg, "available_memory", lambda: int(2 * 12 * n * n / 0.9) - 1)
    with pytest.raises(failures.ProblemTooLarge, match="elements of a deforming swimmer need .* on 2 process"):
        sample_period(mirrored, 8, workers=2, cache_dir=tmp_path)
    assert sample_period(mirrored, 8).solver == "recycled"  # by default in this process alone: it fits
    monkeypatch.setattr(linalg, "available_memory", lambda: int(2 * 12 * n * n / 0.9) + 1)
    check_deforming_memory(n // 3, 2, preconditioner=False)


def _unequal_pair() -> Swimmer:
    return paper_swimmers.two_spheres(**COARSE["two-spheres"]).swimmer


def _slope_and_factor(cache) -> tuple[np.ndarray, object]:
    sampled = sample_period(_unequal_pair(), 4, workers=1, cache_dir=cache)
    return sampled.samples.thrust, sampled


@pytest.mark.parametrize("damage", ["scaled", "truncated", "checksum lost"])
def test_a_damaged_factor_is_named_rebuilt_and_replaced(tmp_path, damage: str) -> None:
    """Issue 23 point 4: a factor file altered after it was stored (scaled by 1.001: before, the
    slope came out 0.3 % off with residual 1.5e-13 and success) is found by its sha256 before use."""
    from bem.stroke_solver import factor_defect
    thrust, first = _slope_and_factor(tmp_path)
    assert first.factorizations == 1  # the unequal spheres: one factor for both (sphere b is sphere a scaled)
    folders = sorted(tmp_path.glob("factor-*"))
    lu_file = folders[0] / "lu.npy"
    if damage == "scaled":
        lu = np.load(lu_file)
        np.save(lu_file, lu * 1.001)
    elif damage == "truncated":
        with open(lu_file, "r+b") as f:
            f.truncate(lu_file.stat().st_size // 2)
    else:
        (folders[0] / "checksum").unlink()
    for entry in tmp_path.glob("*.npz"):  # the towed entries: every shape is solved again, with the factors
        entry.unlink()
    with pytest.warns(UserWarning, match=f"factor {folders[0]} is corrupt"):
        again, second = _slope_and_factor(tmp_path)
    assert second.factorizations == 1  # the damaged one, rebuilt
    assert np.abs(again - thrust).max() < 1e-10 * np.abs(thrust).max()
    assert all(factor_defect(tmp_path, f.name.removeprefix("factor-")) is None for f in folders)
    assert sorted(tmp_path.glob("factor-*")) == folders and not list(tmp_path.glob(".factor-*"))


def _deny_writes(monkeypatch, folder) -> None:
    """``os.access`` as for a folder without write permission (the tests may run as root, who may
    write anywhere)."""
    import os
    real = os.access
    locked = str(folder)

    def access(path, mode, *args, **kwargs):
        if mode & os.W_OK and str(path).startswith(locked):
            return False
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr("bem.atomic.os.access", access)
    monkeypatch.setattr("cli.checks.os.access", access)


def _listing(folder) -> dict:
    return {p.name: p.stat().st_mtime_ns for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("complete", [True, False])
def test_a_read_only_cache_is_read_and_never_written(tmp_path, monkeypatch, complete: bool) -> None:
    """Issue 23 point 4: a complete cache in a read-only folder gives the same answer with no solve;
    one missing an entry solves that shape, says it is not stored, and writes nothing."""
    from cli import checks
    thrust, _ = _slope_and_factor(tmp_path)
    if not complete:
        next(iter(sorted(tmp_path.glob("*.npz")))).unlink()
    before = _listing(tmp_path)
    _deny_writes(monkeypatch, tmp_path)
    checks.cache_folder("--cache", str(tmp_path))  # the CLI accepts it (it refused it before)
    with pytest.raises(checks.OptionError, match="not writable"):
        checks.cache_folder("--cache", str(tmp_path / "new"))  # a folder to be made in it: refused
    if complete:
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            again, sampled = _slope_and_factor(tmp_path)
        assert sampled.factorizations == 0 and not any(r.solved for r in sampled.records)
    else:
        with pytest.warns(UserWarning, match="read-only: 1 shape"):
            again, sampled = _slope_and_factor(tmp_path)
        assert sampled.factorizations == 0 and sum(r.solved for r in sampled.records) == 1
    assert np.abs(again - thrust).max() < 1e-10 * np.abs(thrust).max()
    assert _listing(tmp_path) == before
