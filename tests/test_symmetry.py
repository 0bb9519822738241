"""Mirror symmetry (bem/symmetry.py): the groups found, and the reduced solve against the whole matrix.

The reduction is exact: solved in the group's blocks, the answer is the direct
solve's to rounding (condition numbers here are ~1e2 to 1e3: agreement to 1e-12
of the largest unknown), and the residual reported from the blocks is the whole
matrix's.
"""
from __future__ import annotations

import itertools
import threading
from dataclasses import replace

import numpy as np
import pytest

import meshes
from bem.geometry import Surface, SurfaceSamples, concatenate, from_triangles
from bem import linalg
from bem.operator import QuadratureOptions, assemble, assemble_rows, discretise
from bem.quadrature import gauss_triangle
from bem.rotations import about_axis
from bem.single_layer import deflation
from bem.symmetry import mirror_group, mirrored_solve
from meshes.elements import orient_outward


def _deformed(factor) -> Surface:
    """The 80-element sphere with its nodes scaled by ``factor(nodes)`` (N,)."""
    ball = meshes.sphere(1.0, 1)
    return Surface(ball.nodes * factor(ball.nodes)[:, None], ball.elements, ball.body)


def _box(half: float, center: tuple[float, float, float]) -> Surface:
    """A flat cube, each face cut into four triangles through its centre: mirror-symmetric in x, y
    and z, with collocation points exactly ``eta`` element radii from other elements (ties)."""
    corners = np.array(list(itertools.product((-1, 1), repeat=3)), float)
    points, triangles = list(corners), []
    for axis, side in itertools.product(range(3), (-1, 1)):
        face = [i for i, c in enumerate(corners) if c[axis] == side]
        middle = np.zeros(3)
        middle[axis] = side
        points.append(middle)
        u, v = [a for a in range(3) if a != axis]
        ring = sorted(face, key=lambda i: np.arctan2(corners[i][v], corners[i][u]))
        triangles += [[ring[k], ring[(k + 1) % 4], len(points) - 1] for k in range(4)]
    points, triangles = np.array(points), np.array(triangles)
    triangles = orient_outward(points, triangles, points[triangles].mean(axis=1))
    return from_triangles(half * points + np.asarray(center), triangles)


SURFACES = {
    "sphere": (meshes.sphere(1.0, 1), (0, 1, 2)),
    "egg along x": (_deformed(lambda x: 1 + 0.1 * x[:, 0]), (1, 2)),
    "lopsided in x and y": (_deformed(lambda x: 1 + 0.1 * x[:, 0] + 0.2 * x[:, 1] ** 3), (2,)),
    "two spheres on z": (concatenate([meshes.sphere(1.0, 1, center=(0, 0, 1.5)),
                                      meshes.sphere(1.0, 1, center=(0, 0, -1.5))]), (0, 1)),
    # the box's ties in the quadrature's regime tests broke its matrix's symmetry (4e-7) in rows
    # the checks did not sample: 1e-7 off the direct answer while the blocks reported 1e-13
    "flat box between two spheres": (concatenate([meshes.sphere(1.0, 2, center=(0, 0, 2.0)), _box(0.3, (0, 0, 5.0)),
                                                  meshes.sphere(1.0, 2, center=(0, 0, -2.0))]), (0, 1)),
}


@pytest.mark.parametrize("name", list(SURFACES))
def test_the_mirror_blocks_give_the_direct_answer(name: str) -> None:
    surface, axes = SURFACES[name]
    group = mirror_group(surface)
    assert group is not None and group.axes == axes  # z swaps the two spheres' bodies: not kept
    disc = discretise(surface)
    terms = deflation(disc)
    whole = assemble(disc, deflation=terms)
    rhs = np.random.default_rng(3).normal(size=(whole.shape[0], 7))
    x, info, _ = mirrored_solve(disc, group, terms, rhs)
    direct = np.linalg.solve(whole, rhs)
    assert np.abs(x - direct).max() < 1e-12 * np.abs(direct).max()
    true = (np.linalg.norm(rhs - whole @ x, axis=0) / np.linalg.norm(rhs, axis=0)).max()
    assert info.success and info.method == "mirror-lu" and true <= 1e-10
    assert abs(true - info.residual) < 1e-13


@pytest.mark.parametrize("name", list(SURFACES))
def test_a_rigid_part_s_factor_by_mirror_blocks_solves_as_the_whole_lu(name: str) -> None:
    """bem.stroke_solver.factor_blocks: the self block's factor of a mirror-symmetric reference, block
    by block, solves as the LU of the whole matrix (about the mean node) to rounding.  Measured:
    7.6e-15 of the answer (the 1280-element sphere, 8 blocks of 516 unknowns)."""
    from bem.stroke_solver import factor_blocks
    from bem.towed import local_origin

    surface, axes = SURFACES[name]
    factor = factor_blocks(surface)
    reference = surface.translated(-local_origin(surface))
    disc = discretise(reference)
    whole = assemble(disc, deflation=deflation(disc))
    rhs = np.random.default_rng(5).normal(size=(whole.shape[0], 12))
    direct = np.linalg.solve(whole, rhs)
    assert np.abs(factor.solve(rhs) - direct).max() < 1e-12 * np.abs(direct).max()
    assert factor.lu.shape[0] == 2 ** len(axes) and tuple(factor.axes) == axes
    assert np.isfinite(factor.condition) and factor.condition >= 1.0


def test_a_rigid_part_s_factor_without_its_mirror_blocks_is_the_whole_lu(monkeypatch) -> None:
    """Where the assembled rows do not commute with the group (mirrored_blocks None), or no mirror
    maps the surface onto itself, the factor is the LU of the whole matrix: one block."""
    from bem import stroke_solver

    surface = SURFACES["sphere"][0]
    monkeypatch.setattr(stroke_solver, "mirrored_blocks", lambda *args: None)
    refused = stroke_solver.factor_blocks(surface)
    turned = stroke_solver.factor_blocks(Surface(surface.nodes @ about_axis(2, 0.3).T, surface.elements, surface.body))
    for factor in (refused, turned):
        assert factor.lu.shape[0] == 1 and factor.axes.size == 0
    rhs = np.random.default_rng(6).normal(size=(3 * surface.n_elements, 6))
    disc = discretise(surface)
    direct = np.linalg.solve(assemble(disc, deflation=deflation(disc)), rhs)
    assert np.abs(refused.solve(rhs) - direct).max() < 1e-12 * np.abs(direct).max()


def test_a_turned_mesh_has_no_coordinate_mirror_and_a_non_invariant_rule_is_not_trusted() -> None:
    ball = meshes.sphere(1.0, 1)
    turned = Surface(ball.nodes @ (about_axis(0, 0.3) @ about_axis(1, 0.5)).T, ball.elements, ball.body)
    assert mirror_group(turned) is None
    # a collapsed Gauss rule is not the same under the corner relabelling a mirror makes (it
    # reverses an element's orientation): no mirror is accepted with it, and the rows assembled
    # with it do not commute with the mirrors the default rule allows
    options = QuadratureOptions(leaf=gauss_triangle(5))
    assert mirror_group(ball, options) is None
    disc = discretise(ball, options)
    assert mirrored_solve(disc, mirror_group(ball), deflation(disc), np.ones((disc.size, 1))) is None


def test_rows_or_a_deflation_that_break_the_symmetry_are_refused() -> None:
    surface = _deformed(lambda x: 1 + 0.1 * x[:, 0])
    group = mirror_group(surface)
    disc = discretise(surface)
    terms = deflation(disc)
    rhs = np.ones((disc.size, 1))
    weights = disc.far.weights.copy()
    weights[5] *= 1 + 1e-6  # one element's rule no longer its mirror image's
    tampered = replace(disc, far=SurfaceSamples(disc.far.points, weights, disc.far.normals))
    assert mirrored_solve(tampered, group, terms, rhs) is None
    row, col = terms
    lopsided = row.copy()
    lopsided[7] *= 1 + 1e-6
    assert mirrored_solve(disc, group, (lopsided, col), rhs) is None
    assert mirrored_solve(disc, group, terms, rhs) is not None


def test_a_flat_box_s_matrix_is_as_symmetric_as_its_mesh() -> None:
    """Its collocation points lie exactly eta radii from other elements: the regime tests' margin
    (:data:`bem.kernels.TIE`) decides those ties the same way on a point and on its mirror image."""
    box = _box(0.3, (0.0, 0.0, 0.0))
    group = mirror_group(box)
    assert group is not None and group.axes == (0, 1, 2)
    whole = assemble(discretise(box))
    n = box.n_elements
    for g in range(1, group.order):
        turn = np.zeros((3 * n, 3 * n))  # rho(g): element i's traction to element g i, times S_g
        for i in range(n):
            turn[3 * group.images[g, i]:3 * group.images[g, i] + 3, 3 * i:3 * i + 3] = np.diag(group.signs[g])
        assert np.abs(turn @ whole @ turn.T - whole).max() < 1e-14 * np.abs(whole).max()


def test_a_surface_symmetric_only_to_1e_9_has_no_mirror() -> None:
    """An edge node slid along its straight edge keeps the normals and areas; the reduction would
    solve the symmetric matrix instead (3.9e-10 off at 1e-9): refused."""
    flat = meshes.sphere(1.0, 1, curved=False)
    assert mirror_group(flat) is not None
    a, b, middle = flat.elements[17, [0, 1, 3]]
    nodes = flat.nodes.copy()
    edge = nodes[b] - nodes[a]
    nodes[middle] += 1e-9 * edge / np.linalg.norm(edge)
    assert mirror_group(Surface(nodes, flat.elements, flat.body)) is None


def test_the_rows_are_the_whole_matrix_s_with_or_without_a_singular_rule_given() -> None:
    """To rounding: bit for bit in a fresh process, but not always after other tests in the same
    process (a CI run in two test processes); the mirror blocks' checks allow 1e-12."""
    surface = _deformed(lambda x: 1 + 0.1 * x[:, 0])
    whole = assemble(discretise(surface))
    rows = np.array([0, 5, 41, 79])
    dofs = (3 * rows[:, None] + np.arange(3)).ravel()
    scale = np.abs(whole[dofs]).max()
    assert np.abs(assemble_rows(discretise(surface), rows) - whole[dofs]).max() <= 1e-14 * scale
    assert np.abs(assemble_rows(discretise(surface, singular=False), rows) - whole[dofs]).max() <= 1e-14 * scale
    with pytest.raises(ValueError, match="distinct rows"):
        assemble_rows(discretise(surface), np.array([3, 3]))


def test_one_blas_thread_entered_from_threads_at_once_puts_back_the_limit() -> None:
    """Each thread saving and restoring the limit itself (threadpoolctl's own context) left BLAS
    on one thread for good when two overlapped."""
    from threadpoolctl import threadpool_info

    def counts() -> list[int]:
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    before = counts()
    barrier = threading.Barrier(4)
    seen = []

    def inside() -> None:
        with linalg.one_blas_thread():
            barrier.wait()  # all four inside at once
            seen.append(counts())
            barrier.wait()

    threads = [threading.Thread(target=inside) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(seen) == 4 and all(set(c) == {1} for c in seen)
    assert counts() == before
