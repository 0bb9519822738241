"""The recycled stroke solver with hierarchical self blocks (bem/stroke_solver.py, Hierarchical parts)
against its LU path.

The hierarchical path is forced at a small size (``method="hmatrix"``): the two spheres of 320
elements each, whose self blocks hold far blocks as at any size (leaves of at most 64 elements).  The
hierarchical matrix agrees with the dense one to its ACA tolerance (1e-7), so R must agree to 1e-7
of its norm and the tractions to 1e-6 of their largest (issue 25's tolerances for the hierarchical
operator); measured here: R to 1.1e-10 at one sample and 2.0e-10 over a period, the tractions to
8.1e-8, the first-order net velocity to 1.4e-8 of itself.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import meshes
from bem import hmatrix
from bem.failures import NumericalFailure, ProblemTooLarge
from bem.geometry import concatenate
from bem.operator import assemble, discretise
from bem.sampling import sample_period
from bem.stroke_solver import STROKE_CROSSOVER_ELEMENTS, RigidStroke, ensure_factor, factor_key, solve_sample
from bem.swimming import swim
from cli import main as cli_main
from validation.paper_swimmers import two_spheres


def test_the_joined_tree_splits_by_part_and_its_partition_covers_each_pair_between_parts_once() -> None:
    """Three parts (a sphere of 320 elements, two of 80): each part's subtree holds its elements only,
    the tree is a cluster tree (children split their parent), and the blocks from the pairs of
    distinct part roots cover every pair of elements in different parts once and none within one."""
    surface = concatenate([meshes.sphere(1.0, 2, (0.0, 0.0, 0.0)), meshes.sphere(0.5, 1, (2.5, 0.0, 0.0)),
                                  meshes.sphere(0.5, 1, (0.0, 4.0, 0.0))])
    disc = discretise(surface, singular=False)
    parts = [slice(0, 320), slice(320, 400), slice(400, 480)]
    tree, roots = hmatrix.joined_tree(disc.collocation, disc.radii, 64, parts)
    assert np.array_equal(np.sort(tree.order), np.arange(480)) and tree.start[0] == 0 and tree.stop[0] == 480
    for part, root in zip(parts, roots):
        assert (tree.start[root], tree.stop[root]) == (part.start, part.stop)
        assert np.all((tree.order[part] >= part.start) & (tree.order[part] < part.stop))
    inner = np.flatnonzero(tree.left >= 0)
    assert np.array_equal(tree.start[tree.left[inner]], tree.start[inner])
    assert np.array_equal(tree.stop[tree.left[inner]], tree.start[tree.right[inner]])
    assert np.array_equal(tree.stop[tree.right[inner]], tree.stop[inner])
    points = disc.collocation[tree.order]
    for k in range(tree.start.size):
        p = points[tree.start[k]:tree.stop[k]]
        assert np.all(p >= tree.lower[k] - 1e-15) and np.all(p <= tree.upper[k] + 1e-15)
    near, far = hmatrix.block_partition(tree, 1.0, disc.options.eta, [(t, s) for t in roots for s in roots if t != s])
    assert near.shape[0] > 0 and far.shape[0] > 0
    cover = np.zeros((480, 480), dtype=np.int64)
    for t, s in np.concatenate([near, far]):
        cover[tree.start[t]:tree.stop[t], tree.start[s]:tree.stop[s]] += 1
    owner = np.repeat(np.arange(3), [320, 80, 80])
    assert np.all(cover == (owner[:, None] != owner[None, :]))


def test_hierarchical_blocks_between_parts_are_the_dense_ones() -> None:
    """:func:`bem.hmatrix.assemble` with ``parts``: the blocks within each part are zero and those
    between parts the dense matrix's to the ACA tolerance (two spheres 2 a apart: near and far blocks
    between them), from a discretisation without the singular rule."""
    surface = meshes.two_spheres_line(subdivisions=2, distance=4.0)
    n0 = int(np.count_nonzero(surface.body == 0))
    parts = [slice(0, n0), slice(n0, surface.n_elements)]
    cross = hmatrix.assemble(discretise(surface, singular=False), parts=parts)
    dense = assemble(discretise(surface))
    dense[:3 * n0, :3 * n0] = 0.0
    dense[3 * n0:, 3 * n0:] = 0.0
    assert cross.far.shape[0] > 0
    assert np.abs(cross.dense() - dense).max() <= 1e-6 * np.abs(dense).max()  # measured 2.3e-7 (float32 factors)


def test_a_sample_through_hierarchical_self_blocks_matches_the_lu_path(tmp_path) -> None:
    swimmer = two_spheres(subdivisions=2).swimmer
    t = 0.3 * swimmer.period
    surface = swimmer.configuration(t).surface
    dense = RigidStroke.of(swimmer.parts, method="dense")
    for reference in dense.references:
        ensure_factor(reference, tmp_path)
    lu = solve_sample(surface, list(dense.blocks(swimmer.parts, t)), tmp_path, 1.0)
    stroke = RigidStroke.of(swimmer.parts, method="hmatrix")
    assert stroke.hierarchical and len(stroke.references) == 1  # the spheres share one self block
    fast = solve_sample(surface, list(stroke.blocks(swimmer.parts, t)), tmp_path / "unused", 1.0)
    d = fast.diagnostics
    assert d.method == "hmatrix" and d.success and d.residual <= 1e-10 and 0 < d.compression < 1
    scale = np.linalg.norm(lu.resistance)
    assert np.linalg.norm(fast.resistance - lu.resistance) <= 1e-7 * scale  # measured 1.1e-10
    assert np.abs(fast.traction - lu.traction).max() <= 1e-6 * np.abs(lu.traction).max()  # measured 8.1e-8
    assert not (tmp_path / "unused").exists()  # nothing stored: built in this process


def test_period_through_hierarchical_self_blocks_matches_the_lu_path() -> None:
    """One period (K = 8) both ways: every sample's R, and the net velocities of the dynamics."""
    swimmer = two_spheres(subdivisions=2).swimmer
    lu = swim(swimmer, 8, workers=1, method="dense")
    fast = swim(swimmer, 8, workers=1, method="hmatrix")
    summary = fast.sampled.solver_summary
    assert summary["method"] == "hmatrix" and summary["factorizations"] == 0
    assert summary["worst_residual"] <= 1e-10 and summary["iterations"][1] <= 20  # measured 11 to 12
    assert lu.sampled.solver_summary["method"] == "gmres"
    r_lu, r_fast = lu.sampled.samples.resistance, fast.sampled.samples.resistance
    assert np.abs(r_fast - r_lu).max() <= 1e-7 * np.abs(r_lu).max()  # measured 2.0e-10
    slope = lu.first_order.net_velocity_per_re_p
    assert np.abs(fast.first_order.net_velocity_per_re_p - slope).max() <= 1e-6 * np.abs(slope).max()  # 1.4e-8


def test_auto_keeps_the_lu_path_below_the_crossover_and_takes_the_hierarchical_above() -> None:
    small = two_spheres(subdivisions=2).swimmer.parts
    stroke = RigidStroke.of(small)
    assert not stroke.hierarchical and stroke.keys == (factor_key(stroke.references[0]),)
    assert all(b.reference is None for b in stroke.blocks(small, 0.0))
    middle = two_spheres(subdivisions=4).swimmer.parts  # 5120 elements a sphere: above the towed solve's crossover
    assert hmatrix.CROSSOVER_ELEMENTS < len(middle[0].elements) <= STROKE_CROSSOVER_ELEMENTS
    assert not RigidStroke.of(middle).hierarchical  # the stroke reuses its factor at every sample
    large = two_spheres(subdivisions=5).swimmer.parts  # 20480 elements a sphere
    assert len(large[0].elements) > STROKE_CROSSOVER_ELEMENTS and RigidStroke.of(large).hierarchical
    with pytest.raises(ValueError, match="method must be one of"):
        RigidStroke.of(small, method="lu")
    with pytest.raises(ValueError, match="method must be one of"):
        sample_period(two_spheres(subdivisions=1).swimmer, 4, method="fast")


def test_hierarchical_memory_is_checked_before_any_work(monkeypatch) -> None:
    """2 x 20480 elements: the hierarchical model (about 4.6 GiB) fits in 10 GiB where the LU path's
    (84 GiB: a 61440-unknown factor and the cross blocks dense) does not; 2 x 81920 do not."""
    from bem import linalg
    monkeypatch.setattr(linalg, "available_memory", lambda: 10 * 2 ** 30)
    parts = two_spheres(subdivisions=5).swimmer.parts
    RigidStroke.of(parts).check_memory(parts)
    with pytest.raises(ProblemTooLarge, match="need about"):
        RigidStroke.of(parts, method="dense").check_memory(parts)
    parts = two_spheres(subdivisions=6).swimmer.parts
    with pytest.raises(ProblemTooLarge, match=r"hierarchical recycled solve need about .*at most about \d+ elements a part"):
        RigidStroke.of(parts).check_memory(parts)


def _run(capsys, argv) -> tuple[int, str]:
    code = cli_main.main(list(argv))
    return code, capsys.readouterr().err


def test_swim_and_flow_at_subdivisions_5_pass_the_memory_checks(capsys, monkeypatch) -> None:
    """They were refused by the dense check (40960 elements, about 112 GiB).  With 16 GiB available
    they get past every memory check to the period's solves (stopped there: a numerical failure
    raised in place of them, reported as the command's failure, exit 1); with 4 GiB the stroke's hierarchical model
    (about 4.6 GiB) refuses ``bem swim`` in one line before any solve."""
    from bem import linalg, sampling

    def stop(*args, **kwargs):
        raise NumericalFailure("stopped before the solves")

    monkeypatch.setattr(sampling, "solve_shapes", stop)
    monkeypatch.setattr(linalg, "available_memory", lambda: 16 * 2 ** 30)
    for command in (["swim", "--samples", "8"], ["flow", "--samples", "8", "--plane", "y=0", "--resolution", "4"]):
        code, err = _run(capsys, [*command, "--example", "two-spheres", "--subdivisions", "5", "--quiet"])
        assert code == 1 and "stopped before the solves" in err and "GiB" not in err, err
    monkeypatch.setattr(linalg, "available_memory", lambda: 4 * 2 ** 30)
    code, err = _run(capsys, ["swim", "--samples", "8", "--example", "two-spheres", "--subdivisions", "5", "--quiet"])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "for the hierarchical recycled solve need about" in lines[0], err


def test_sweep_with_hierarchical_parts_is_refused_in_one_line(capsys, tmp_path) -> None:
    code, err = _run(capsys, ["sweep", "--example", "two-spheres", "--subdivisions", "5", "--samples", "8",
                              "--vary", "beta=1,2", "--out", str(tmp_path / "sweep.csv"), "--quiet"])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "hierarchical self blocks" in lines[0] and "bem swim" in lines[0], err
    assert "Traceback" not in err and not (tmp_path / "sweep.csv").exists()


def test_cached_hierarchical_period_is_read_back_and_kept_apart_from_the_lu_path(tmp_path) -> None:
    """``cache_dir`` with hierarchical parts: a second run reads every shape (nothing solved), and the
    LU path's run in the same folder solves its own (the answers differ by the tolerance)."""
    swimmer = two_spheres(subdivisions=1).swimmer
    first = sample_period(swimmer, 4, workers=1, cache_dir=tmp_path, method="hmatrix")
    again = sample_period(swimmer, 4, workers=1, cache_dir=tmp_path, method="hmatrix")
    assert sum(r.solved for r in first.records) > 0 and not any(r.solved for r in again.records)
    assert np.array_equal(first.samples.resistance, again.samples.resistance)
    lu = sample_period(swimmer, 4, workers=1, cache_dir=tmp_path, method="dense")
    assert sum(r.solved for r in lu.records) == sum(r.solved for r in first.records)
    assert {r.method for r in lu.records if r.solved} == {"gmres"}


def test_a_period_releases_its_hierarchical_self_blocks(monkeypatch) -> None:
    """Built once for the period's samples (all of them solved in this process), gone after it."""
    from bem import stroke_solver
    swimmer = two_spheres(subdivisions=1).swimmer
    built = []
    original = stroke_solver.HierarchicalPart.of

    def counted(*args, **kwargs):
        built.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(stroke_solver.HierarchicalPart, "of", counted)
    sampled = sample_period(swimmer, 8, workers=1, method="hmatrix")
    assert sum(r.solved for r in sampled.records) > 1 and len(built) == 1
    assert not any(key in stroke_solver._HIERARCHICAL for key in RigidStroke.of(swimmer.parts, method="hmatrix").keys)


def test_swim_method_option_forces_the_self_blocks_and_is_checked(capsys, monkeypatch) -> None:
    """``bem swim --method``: hmatrix forces the hierarchical self blocks below the crossover (the
    JSON's linear_solver says so, and the motion is the LU path's to the hierarchical tolerance:
    the period's slope 1.4e-8 of itself in the library test above); dense at 2 x 20480 elements is
    refused by the LU path's memory check in one line; a method with the direct solver, which
    picks its own, is refused in one line naming --method."""
    common = ["swim", "--example", "two-spheres", "--subdivisions", "2", "--samples", "4", "--quiet", "--json"]
    runs = {}
    for method in ("dense", "hmatrix"):
        assert cli_main.main([*common, "--method", method]) == 0
        runs[method] = json.loads(capsys.readouterr().out)
    assert runs["hmatrix"]["linear_solver"]["method"] == "hmatrix"
    assert runs["dense"]["linear_solver"]["method"] == "gmres"
    slope = [runs[m]["first_order"]["net_velocity_per_Re_p"][2] for m in ("dense", "hmatrix")]
    assert abs(slope[1] - slope[0]) <= 1e-6 * abs(slope[0])
    from bem import linalg
    monkeypatch.setattr(linalg, "available_memory", lambda: 16 * 2 ** 30)
    code, err = _run(capsys, ["swim", "--example", "two-spheres", "--subdivisions", "5", "--method", "dense",
                              "--quiet"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "need about" in err, err
    code, err = _run(capsys, [*common, "--solver", "direct", "--method", "hmatrix"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--method hmatrix" in err, err
