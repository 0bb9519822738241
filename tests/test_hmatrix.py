"""The hierarchical matrix (bem/hmatrix.py): the tree and its block partition, each far block and
the whole product against the dense matrix, and the towed solve through it against the dense
solve (R to 1e-7 of ||R||, tractions to 1e-6 of their largest) on four bodies."""
from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

import meshes
from bem import hmatrix, linalg
from bem.failures import ProblemTooLarge
from bem.geometry import Surface, concatenate, from_triangles
from bem.hmatrix import HMatrixOptions
from bem.operator import assemble, discretise
from bem.single_layer import HMatrixOperator, check_memory, deflation
from bem.towed import solve_towed, towed_solution
from meshes.elements import orient_outward


@pytest.fixture(scope="module")
def sphere_1280():
    disc = discretise(meshes.sphere(1.0, 3))
    return disc, assemble(disc, deflation=deflation(disc))


def test_the_tree_partitions_the_elements_and_the_blocks_cover_each_pair_once(sphere_1280) -> None:
    disc, _ = sphere_1280
    n = disc.surface.n_elements
    tree = hmatrix.cluster_tree(disc.collocation, disc.radii, 64)
    assert np.array_equal(np.sort(tree.order), np.arange(n))
    inner = np.flatnonzero(tree.left >= 0)
    assert np.array_equal(tree.start[tree.left[inner]], tree.start[inner])
    assert np.array_equal(tree.stop[tree.left[inner]], tree.start[tree.right[inner]])
    assert np.array_equal(tree.stop[tree.right[inner]], tree.stop[inner])
    leaves = tree.leaves
    assert np.all(tree.stop[leaves] - tree.start[leaves] <= 64) and tree.start[leaves][0] == 0
    points = disc.collocation[tree.order]
    for k in range(tree.start.size):
        p = points[tree.start[k]:tree.stop[k]]
        assert np.all(p >= tree.lower[k]) and np.all(p <= tree.upper[k])
    near, far = hmatrix.block_partition(tree, 1.0, disc.options.eta)
    assert far.shape[0] > 0
    cover = np.zeros((n, n), dtype=np.int64)
    for t, s in np.concatenate([near, far]):
        cover[tree.start[t]:tree.stop[t], tree.start[s]:tree.stop[s]] += 1
    assert np.all(cover == 1)
    radii, centers = disc.radii[tree.order], disc.centers[tree.order]
    for t, s in far:  # every pair of a far block is in the quadrature's 7-point regime, both ways
        x, y = points[tree.start[t]:tree.stop[t]], centers[tree.start[s]:tree.stop[s]]
        distance = np.linalg.norm(x[:, None] - y[None], axis=-1)
        assert distance.min() > disc.options.eta * max(radii[tree.start[t]:tree.stop[t]].max(),
                                                       radii[tree.start[s]:tree.stop[s]].max())
        assert hmatrix.admissible(tree, t, s, 1.0, disc.options.eta)


def test_each_far_block_and_the_product_agree_with_the_dense_matrix_to_the_tolerance(sphere_1280) -> None:
    disc, dense = sphere_1280
    tol = 1e-7
    options = HMatrixOptions(tolerance=tol, leaf_size=32)  # small leaves: many far blocks at 1280 elements
    h = hmatrix.assemble(disc, options, deflation(disc))
    assert h.far.shape[0] > 100
    order = h.tree.order
    errors = []
    for k, (t0, t1, s0, s1) in enumerate(h.far):
        u, v = h.factors(k)
        rows = (3 * order[t0:t1, None] + np.arange(3)).ravel()
        cols = (3 * order[s0:s1, None] + np.arange(3)).ravel()
        # the deflation is in the product, not in the blocks
        exact = dense[np.ix_(rows, cols)] - deflation_block(disc, order[t0:t1], order[s0:s1])
        errors.append(np.linalg.norm(u @ v - exact) / np.linalg.norm(exact))
    # the sampled rows and columns hold each ACA to check_factor * tol, the truncation adds at most
    # tol; measured on the whole blocks (389 here): median 9e-8, at most 4.5e-7 at tol 1e-7
    assert max(errors) <= (options.check_factor + 1) * tol, max(errors)
    x = np.random.default_rng(1).standard_normal((dense.shape[0], 6))
    error = np.linalg.norm(h @ x - dense @ x) / np.linalg.norm(dense @ x)
    assert error < tol, error  # measured 1.4e-8 (the near blocks are exact; the far ones are small)
    assert np.allclose(h @ x[:, 0], (h @ x)[:, 0], rtol=0, atol=1e-12 * np.abs(h @ x).max())


def test_the_preconditioner_inverts_the_diagonal_blocks_and_the_coarse_matrix(sphere_1280) -> None:
    disc, dense = sphere_1280
    h = hmatrix.assemble(disc, HMatrixOptions(leaf_size=32), deflation(disc))
    index = hmatrix.tree_unknowns(h.tree.order)
    a = dense[np.ix_(index, index)]  # tree order
    jacobi = hmatrix.block_jacobi(h, 256)
    assert jacobi.ranges.shape[0] > 4
    r = np.random.default_rng(2).standard_normal((h.size, 3))
    z = jacobi(r)
    for p0, p1 in jacobi.ranges:
        rows = slice(3 * p0, 3 * p1)
        # float32 inverses: measured 6e-8 of the largest residual entry
        assert np.abs(a[rows, rows] @ z[rows] - r[rows]).max() < 1e-6 * np.abs(r).max()
    # the coarse correction E A0^-1 W, A0 = W A E from the stored blocks, maps A E back to E (A the
    # hierarchical matrix: the dense one differs by the compression, 7e-9 here)
    coarse = hmatrix.coarse_correction(h)
    e = np.zeros((h.size, 3 * coarse.starts.size))
    for leaf, (start, size) in enumerate(zip(coarse.starts, coarse.sizes)):
        for c in range(3):
            e[3 * start + c:3 * (start + size):3, 3 * leaf + c] = 1.0
    assert np.abs(coarse(h.product_in_tree_order(e)) - e).max() < 1e-12  # measured 1.3e-15
    rhs = np.random.default_rng(3).standard_normal((h.size, 2))
    plain = hmatrix.solve(h, rhs, HMatrixOptions(leaf_size=32, preconditioner_size=256, coarse=False))[1]
    two_level = hmatrix.solve(h, rhs, HMatrixOptions(leaf_size=32, preconditioner_size=256))[1]
    assert two_level.iterations < plain.iterations, (two_level.iterations, plain.iterations)  # 33 and 41


def deflation_block(disc, targets: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """The deflation term of the dense matrix between ``targets`` and ``sources`` (3m, 3n)."""
    row, col = deflation(disc)
    same = disc.surface.body[targets][:, None] == disc.surface.body[sources][None, :]
    return (row[targets][:, :, None, None] * col[sources][None, None, :, :]
            * same[:, None, :, None]).reshape(3 * targets.size, 3 * sources.size)


def _flat_cube(per_side: int) -> Surface:
    """A flat-element cube of side 2, each face an even grid of squares cut into two triangles."""
    u = np.linspace(-1.0, 1.0, per_side + 1)
    points, triangles = [], []
    for axis, side in itertools.product(range(3), (-1.0, 1.0)):
        a, b = [k for k in range(3) if k != axis]
        base = len(points)
        for i, j in itertools.product(range(per_side + 1), repeat=2):
            p = np.zeros(3)
            p[axis], p[a], p[b] = side, u[i], u[j]
            points.append(p)
        index = lambda i, j: base + i * (per_side + 1) + j  # noqa: E731
        for i, j in itertools.product(range(per_side), repeat=2):
            triangles += [[index(i, j), index(i + 1, j), index(i + 1, j + 1)],
                          [index(i, j), index(i + 1, j + 1), index(i, j + 1)]]
    points, triangles = np.array(points), np.array(triangles)
    unique, inverse = np.unique(points.round(12), axis=0, return_inverse=True)
    triangles = inverse.reshape(-1)[triangles]
    triangles = orient_outward(unique, triangles, unique[triangles].mean(axis=1))
    return from_triangles(unique, triangles)


BODIES = {
    "sphere": lambda: meshes.ellipsoid((1.0, 1.0, 1.0), elements=2560),
    "ellipsoid": lambda: meshes.ellipsoid((1.0, 0.7, 0.4), elements=2560),
    "two spheres, gap 0.1 a": lambda: concatenate([meshes.sphere(1.0, 3, center=(0, 0, 1.05)),
                                                    meshes.sphere(1.0, 3, center=(0, 0, -1.05))]),
    "flat cube": lambda: _flat_cube(14),
}


@pytest.mark.parametrize("name", list(BODIES))
def test_the_hierarchical_solve_gives_the_dense_resistance_and_tractions(name: str) -> None:
    surface = BODIES[name]()
    assert 2300 <= surface.n_elements <= 2600
    disc = discretise(surface)

    def dense(rhs):
        x, info = linalg.solve(assemble(disc, deflation=deflation(disc)), rhs)
        return x, info, 0.0

    reference = towed_solution(disc, 1.0, None, dense)
    operator = HMatrixOperator(disc, deflation(disc))
    solution = towed_solution(disc, 1.0, None, lambda rhs: (*operator.solve(rhs), operator.assembly_seconds))
    d = solution.diagnostics
    assert d.method == "hmatrix" and d.success and d.compression < 1.0 and d.residual <= linalg.TOLERANCE
    error_r = np.linalg.norm(solution.resistance - reference.resistance) / np.linalg.norm(reference.resistance)
    scale = np.abs(reference.grand_traction).max()
    error_f = np.abs(solution.grand_traction - reference.grand_traction).max() / scale
    # measured at the defaults (tolerance 1e-7, eta 2, float32 far factors and near blocks between leaves):
    # R to 1.7e-10, 2.9e-10, 1.9e-10, 1.1e-9 and the tractions to 5.3e-7, 2.4e-7, 8.1e-8, 2.6e-7 (sphere,
    # ellipsoid, two spheres, flat cube); the sphere's 4e-7 is there with float64 factors, at eta 1 and
    # at tolerance 5e-8 alike (sphere of 1280 elements, eta 1: 7e-10 and 1.2e-6 at tolerance 1e-6)
    assert error_r < 1e-7 and error_f < 1e-6, (error_r, error_f)


def test_a_sphere_of_20480_elements_meets_the_stokes_drag_and_torque() -> None:
    """The hierarchical solve above the dense path's comfort (issue's 2e4 elements): the curved unit
    sphere's translational and rotational resistance against 6 pi mu a and 8 pi mu a^3 to 2e-6,
    the off-diagonal couplings zero to the same (measured: ||R - R_exact|| / ||R_exact|| 5.1e-7 in
    benchmarks/hmatrix.py, the discretisation's error at this size, the compression's below 1e-9)."""
    solution = solve_towed(meshes.sphere(1.0, 5), viscosity=1.0, center=np.zeros(3), method="hmatrix")
    assert solution.diagnostics.method == "hmatrix" and solution.diagnostics.success
    exact = np.diag([6 * np.pi] * 3 + [8 * np.pi] * 3)
    error = np.abs(solution.resistance - exact) / np.diag(exact)[:, None]
    assert error.max() <= 2e-6, error.max()


def test_float32_far_factors_and_near_blocks_leave_the_resistance_and_tractions_unchanged_to_the_tolerance() -> None:
    disc = discretise(meshes.ellipsoid((1.0, 0.7, 0.4), elements=2560))
    defl = deflation(disc)
    r = {}
    for name, options in (("float64", HMatrixOptions(factor_dtype="float64", near_dtype="float64")),
                          ("float32", HMatrixOptions())):
        operator = HMatrixOperator(disc, defl, options)
        if name == "float32":  # the defaults this test admits: a leaf's own block stays float64
            h = operator.matrix
            assert h.u_data.dtype == h.near_data.dtype == np.float32 and h.diagonal_data.dtype == np.float64
        r[name] = towed_solution(disc, 1.0, None, lambda rhs: (*operator.solve(rhs), operator.assembly_seconds))
    assert r["float32"].diagnostics.operator_bytes < 0.7 * r["float64"].diagnostics.operator_bytes
    a, b = r["float64"].resistance, r["float32"].resistance
    error_r = np.linalg.norm(a - b) / np.linalg.norm(a)
    f64, f32 = r["float64"].grand_traction, r["float32"].grand_traction
    error_f = np.abs(f32 - f64).max() / np.abs(f64).max()
    # measured: R to 1.4e-10 and the tractions to 2.2e-7 (float32 near blocks alone: 2.8e-11 and 8.1e-8);
    # float32 rounding, 6e-8, is below the ACA tolerance 1e-7; stored 144 MB against 280 MB
    assert error_r < 1e-7 and error_f < 1e-6, (error_r, error_f)


def test_the_memory_model_bounds_the_operator_and_a_problem_too_large_is_refused(monkeypatch) -> None:
    disc = discretise(meshes.sphere(1.0, 3))
    h = hmatrix.assemble(disc, HMatrixOptions(), deflation(disc))
    assert h.nbytes < hmatrix.required_memory(disc.surface.n_elements)
    assert check_memory(20480, "auto") == "hmatrix"
    assert check_memory(1280, "auto") == linalg.check_memory(1280)
    monkeypatch.setattr(linalg, "available_memory", lambda: 2 * 2**30)
    with pytest.raises(ProblemTooLarge, match="20480 elements for the hierarchical-matrix solve need about"):
        check_memory(20480, "hmatrix")
    # float64 near blocks between leaves cost 4 bytes an entry more; the model is measured at eta 1 to 3 only
    assert hmatrix.required_memory(20480, HMatrixOptions(near_dtype="float64")) - hmatrix.required_memory(20480) \
        == pytest.approx(4 * hmatrix.NEAR_ENTRIES_PER_ELEMENT[1] * 20480, rel=1e-6)
    with pytest.raises(ValueError, match="admissibility must lie in"):
        HMatrixOptions(admissibility=0.5)
    one_body = hmatrix.required_memory(20480)  # GMRES keeps a Krylov basis for each of the 6K columns
    assert hmatrix.required_memory(20480, n_rhs=12) - one_body == pytest.approx(8 * 3 * 20480 * 6 * 87, abs=2)
    with pytest.raises(ValueError, match="method must be one of"):
        check_memory(1280, "fast")


def test_solve_towed_and_bem_resistance_take_the_hierarchical_method() -> None:
    surface = meshes.sphere(1.0, 3)
    dense = solve_towed(surface, method="dense")
    fast = solve_towed(surface, method="hmatrix")
    assert fast.diagnostics.method == "hmatrix" and dense.diagnostics.method == "lu"
    assert np.linalg.norm(fast.resistance - dense.resistance) < 1e-7 * np.linalg.norm(dense.resistance)
    out = subprocess.run([sys.executable, "-m", "cli.main", "resistance", "--method", "hmatrix", "--json",
                          "--quiet"], capture_output=True, text=True, check=True)
    record = json.loads(out.stdout)["diagnostics"]
    assert record["method"] == "hmatrix" and 0 < record["compression"] <= 1 and record["operator_bytes"] > 0
