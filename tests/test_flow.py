"""The flow field (:mod:`bem.flow`, ``bem flow``) against Stokes' exact sphere flows.

Exact references, unit sphere at the origin, mu = 1, fluid at rest at infinity:
translating with U, ``u = (3a/4r)(I + x x^T/r^2) U + (a^3/4r^3)(I - 3 x x^T/r^2) U``,
``p = (3/2) mu a U . x / r^3``; rotating with Omega, ``u = (a/r)^3 Omega x x``, ``p = 0``.

Measured on the curved 1280-element sphere (100 random directions, max error per
unit surface speed; ``d`` the distance from the surface), with the field
quadrature (adaptive near field) and, in brackets, with the far rule everywhere:

    d        translation u      rotation u         translation p   rotation p
    1        2.3e-6 (2.3e-6)    1.3e-5 (1.3e-5)    1.5e-6          7.9e-7
    0.1      5.9e-6 (2.5e-5)    1.1e-4 (1.1e-4)    1.0e-5          1.4e-3
    0.01     8.3e-6 (6.4e-3)    1.0e-3 (9.2e-3)    7.7e-5          5.6e-2
    1e-3     9.1e-6 (3.1e-2)    1.5e-3 (6.3e-2)    2.0e-4          9.0e-2
    1e-6     9.3e-6 (NaN: misclassified) 1.5e-3     2.8e-4          1.1e-1

With the near-field quadrature the velocity error no longer grows near the
surface: what is left is the discretisation of the density, exact for
translation (uniform traction) and O(h^2) for rotation near the surface
(6.7e-3 at 320 elements, 1.5e-3 at 1280: ratio 4.6); the pressure near
the surface converges like O(h) (0.19 -> 0.09).  Without it the far rule's
error grows like 1/d inside one element size.  Tolerances below are about
twice these measurements.
"""
from __future__ import annotations

import json
import os

import meshio
import numpy as np
import pytest

import meshes
from bem import linalg
from bem.flow import box_grid, plane_grid, single_layer_density, single_layer_flow, towed_flow
from bem.geometry import centroids, sample
from bem.mesh_io import write
from bem.operator import QuadratureOptions
from bem.quadrature import TriangleRule
from bem.towed import solve_towed
from cli.main import main

FAR_ONLY = QuadratureOptions(eta=0.0)
TRANSLATE = np.array([1.0, 0, 0, 0, 0, 0])
ROTATE = np.array([0, 0, 0, 0, 0, 1.0])


@pytest.fixture(scope="module")
def sphere():
    return solve_towed(meshes.sphere(1.0, 3))


@pytest.fixture(scope="module")
def coarse_sphere():
    return solve_towed(meshes.sphere(1.0, 2))


def stokes_sphere(x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact velocity and pressure outside the unit sphere at the origin moving with v (mu = 1)."""
    r = np.linalg.norm(x, axis=1)[:, None]
    u_dot_x = (x @ v[:3])[:, None]
    velocity = (0.75 / r * (v[:3] + x * u_dot_x / r ** 2) + 0.25 / r ** 3 * (v[:3] - 3 * x * u_dot_x / r ** 2)
                + np.cross(v[3:], x) / r ** 3)
    return velocity, 1.5 * u_dot_x[:, 0] / r[:, 0] ** 3


def shell(distance: float, count: int = 100) -> np.ndarray:
    directions = np.random.default_rng(7).normal(size=(count, 3))
    return (1.0 + distance) * directions / np.linalg.norm(directions, axis=1)[:, None]


def errors(solution, v: np.ndarray, distance: float, quadrature=None) -> tuple[float, float]:
    x = shell(distance)
    field = towed_flow(solution, v, x, quadrature=quadrature)
    exact_u, exact_p = stokes_sphere(x, v)
    return float(np.abs(field.velocity - exact_u).max()), float(np.abs(field.pressure - exact_p).max())


# distance, velocity tolerance (translation, rotation), pressure tolerance (translation, rotation)
TOLERANCES = [(1.0, 5e-6, 3e-5, 3e-6, 2e-6),
              (0.1, 1.5e-5, 2.5e-4, 2.5e-5, 3e-3),
              (1e-2, 2e-5, 2e-3, 1.5e-4, 0.12),
              (1e-3, 2e-5, 3e-3, 4e-4, 0.18),
              (1e-6, 2e-5, 3e-3, 6e-4, 0.22)]


@pytest.mark.parametrize("distance, u_translate, u_rotate, p_translate, p_rotate", TOLERANCES)
def test_sphere_flow_against_stokes(sphere, distance, u_translate, u_rotate, p_translate, p_rotate) -> None:
    eu, ep = errors(sphere, TRANSLATE, distance)
    assert eu < u_translate and ep < p_translate
    eu, ep = errors(sphere, ROTATE, distance)
    assert eu < u_rotate and ep < p_rotate


def test_near_field_quadrature_is_what_keeps_close_points_accurate(sphere) -> None:
    # one radius away every element is far: both rules agree; inside one element size the far
    # rule's error is 760 and 3300 times the field quadrature's for translation, 9 and 44 times
    # for rotation (whose near-surface error is the density's, table above)
    assert errors(sphere, TRANSLATE, 1.0, FAR_ONLY)[0] == pytest.approx(errors(sphere, TRANSLATE, 1.0)[0], rel=1e-6)
    for distance in (1e-2, 1e-3):
        assert errors(sphere, TRANSLATE, distance, FAR_ONLY)[0] > 300 * errors(sphere, TRANSLATE, distance)[0]
        assert errors(sphere, ROTATE, distance, FAR_ONLY)[0] > 5 * errors(sphere, ROTATE, distance)[0]


def test_near_surface_error_converges_with_the_mesh(sphere, coarse_sphere) -> None:
    # rotation, 1e-3 from the surface: velocity O(h^2) (ratio 4.6), pressure O(h) (ratio 2.1)
    fine_u, fine_p = errors(sphere, ROTATE, 1e-3)
    coarse_u, coarse_p = errors(coarse_sphere, ROTATE, 1e-3)
    assert coarse_u > 3.5 * fine_u
    assert coarse_p > 1.7 * fine_p


def surface_points(surface, count: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Random points exactly on the curved elements, and the unit normals there."""
    rng = np.random.default_rng(3)
    st = rng.uniform(size=(surface.n_elements, 2))
    st = np.where(st.sum(axis=1, keepdims=True) > 1, 1 - st, st)
    smp = sample(surface, TriangleRule(st[:, :1], st[:, 1:], np.full((surface.n_elements, 1), 0.5)))
    rows = rng.choice(surface.n_elements, count, replace=False)
    return smp.points[rows, 0], smp.normals[rows, 0]


@pytest.mark.parametrize("distance", [1e-3, 1e-6, 1e-9])
def test_inside_is_decided_by_the_curved_surface(sphere, distance) -> None:
    # points off the mesh's own curved surface by +-distance along its normal; 1e-9 is far
    # below the 1e-5 between the quadratic elements and the exact sphere, and below any flat
    # triangulation's chord error
    on, normal = surface_points(sphere.surface)
    out = towed_flow(sphere, TRANSLATE, on + distance * normal)
    assert not out.inside.any() and not out.on_surface.any()
    assert np.isfinite(out.velocity).all() and np.isfinite(out.pressure).all()
    inside = towed_flow(sphere, TRANSLATE, on - distance * normal)
    assert inside.inside.all()
    assert np.isnan(inside.velocity).all() and np.isnan(inside.pressure).all()


def test_points_on_the_surface_get_the_surface_velocity(sphere) -> None:
    on, _ = surface_points(sphere.surface)
    points = np.concatenate([on, sphere.surface.nodes[:200]])
    field = towed_flow(sphere, TRANSLATE, points)
    assert field.on_surface.all() and not field.inside.any()
    assert np.isnan(field.pressure).all()
    # no slip: the fluid moves with the body (measured 4.5e-6, the density's discretisation)
    assert np.abs(field.velocity - TRANSLATE[:3]).max() < 1e-5


def test_interior_velocity_is_the_rigid_motion_about_the_center() -> None:
    # a sphere off the origin, velocity about a point outside it: u = U + Omega x (x - c) inside
    center = np.array([0.3, -0.2, 0.5])
    solution = solve_towed(meshes.sphere(1.0, 2, center=(1.0, 2.0, 0.0)), center=center)
    v = np.array([0.5, -1.0, 0.25, 0.3, 0.2, -0.4])
    points = np.array([1.0, 2.0, 0.0]) + 0.9 * shell(0.0, 50) * np.linspace(0.05, 1, 50)[:, None]
    field = towed_flow(solution, v, points)
    assert field.inside.all()
    # per the largest surface speed, 320 elements: measured 1.2e-4 (from the points 0.1 inside
    # the surface), 2.2e-5 at the volume centroid alone (1.7e-5 and 1.4e-6 at 1280 elements)
    assert field.interior_error < 2.5e-4
    only_center = towed_flow(solution, v, np.array([[1.0, 2.0, 0.0]]))
    assert only_center.interior_error < 5e-5


def test_given_density_gives_the_same_flow(coarse_sphere) -> None:
    # a swimmer's combined density goes through single_layer_flow: -f V reproduces towed_flow
    x = np.concatenate([shell(0.5, 20), shell(-0.5, 20)])
    v = np.array([0.2, 0.0, -1.0, 0.0, 0.7, 0.0])
    towed = towed_flow(coarse_sphere, v, x)
    given = single_layer_flow(coarse_sphere.surface, -coarse_sphere.traction @ v, x, coarse_sphere.viscosity)
    assert given.interior_error is None and np.array_equal(given.inside, towed.inside)
    assert np.allclose(given.velocity, towed.velocity, rtol=1e-12, atol=1e-14, equal_nan=True)
    assert np.allclose(given.pressure, towed.pressure, rtol=1e-12, atol=1e-14, equal_nan=True)


def test_the_hierarchical_operator_gives_the_dense_flow() -> None:
    """The flow of a towed ellipsoid of 2560 elements, and that of a given surface velocity
    (single_layer_density, a swimmer's solve), by the hierarchical matrix against the dense matrix.

    Measured with the default float32 far factors: the towed field's velocity 8.9e-10 and pressure
    2.3e-8 of their largest apart (1.6e-9 for the pressure with float64 factors), the given
    velocity's density 7.9e-8.  The density is held to the 1e-6 the hierarchical solve guarantees
    the tractions (tests/test_hmatrix.py); the fields, which average the density's error over the
    surface, to the 1e-7 of ||R|| it guarantees (four times the largest measured)."""
    surface = meshes.ellipsoid((1.0, 0.7, 0.4), elements=2560)
    rng = np.random.default_rng(3)
    directions = rng.normal(size=(100, 3))
    x = directions / np.linalg.norm(directions, axis=1)[:, None] * [1.0, 0.7, 0.4] * rng.uniform(1.05, 3.0, (100, 1))
    v = np.array([0.3, -1.0, 0.5, 0.8, 0.2, -0.6])

    def apart(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.abs(a - b).max() / np.abs(b).max())

    dense, fast = (solve_towed(surface, method=m) for m in ("dense", "hmatrix"))
    assert (dense.diagnostics.method, fast.diagnostics.method) == ("lu", "hmatrix")
    exact, field = (towed_flow(s, v, x) for s in (dense, fast))
    assert not exact.inside.any()
    assert apart(field.velocity, exact.velocity) < 1e-7 and apart(field.pressure, exact.pressure) < 1e-7

    strain = np.array([[0.0, 1.0, 0.3], [1.0, 0.0, -0.2], [0.3, -0.2, 0.0]])  # symmetric, traceless: no flux
    velocity = centroids(surface)[0] @ strain.T
    (q_dense, info_dense), (q_fast, info_fast) = (single_layer_density(surface, velocity, method=m)
                                                  for m in ("dense", "hmatrix"))
    assert info_dense.method == "lu" and info_fast.method == "hmatrix" and info_fast.compression < 1.0
    assert info_fast.success and apart(q_fast, q_dense) < 1e-6
    exact, field = (single_layer_flow(surface, q, x, 1.0) for q in (q_dense, q_fast))
    assert apart(field.velocity, exact.velocity) < 1e-7 and apart(field.pressure, exact.pressure) < 1e-7


def test_body_frame_moves_with_the_towed_body(coarse_sphere) -> None:
    # relative to the body the fluid is at rest on the surface and streams past at -V far away
    v = np.array([0.2, 0.0, -1.0, 0.0, 0.7, 0.0])
    x = np.concatenate([shell(1e-6, 20), shell(200.0, 20), shell(-0.5, 5)])
    lab = towed_flow(coarse_sphere, v, x)
    body = towed_flow(coarse_sphere, v, x, frame="body")
    rigid = v[:3] + np.cross(v[3:], x - coarse_sphere.center)
    assert np.allclose(body.velocity, lab.velocity - rigid, rtol=0, atol=1e-14, equal_nan=True)
    assert np.array_equal(body.pressure, lab.pressure, equal_nan=True) and body.interior_error == lab.interior_error
    assert np.abs(body.velocity[:20]).max() < 6.5e-3 * np.abs(rigid[:20]).max()  # no slip: measured 3.2e-3
    # 200 radii out the lab flow is the Stokeslet's 3 a |U| / (2 r) = 7.5e-3
    assert np.allclose(body.velocity[20:40], -rigid[20:40], rtol=0, atol=1e-2 * np.abs(v[:3]).max())


def test_two_bodies_both_masked_and_rigid() -> None:
    solution = solve_towed(meshes.two_spheres_line(1.0, 1.5, distance=6.0, subdivisions=2))
    v = np.array([0.0, 0.0, 1.0, 0.5, 0.0, 0.0])
    c0, c1 = solution.body_centers
    points = np.array([c0, c0 + [0.5, 0, 0], c1, c1 + [0, 1.0, 0], 0.5 * (c0 + c1), c0 + [0, 0, 1.2]])
    field = towed_flow(solution, v, points)
    assert field.inside.tolist() == [True, True, True, True, False, False]
    # measured 6.1e-5 at 320 elements per sphere (from the point 0.5 inside sphere b)
    assert field.interior_error < 1.2e-4


# --------------------------------------------------------------------------- input checks (issue 23, point 6)

@pytest.mark.parametrize("velocity, phrase", [
    ([np.nan, 0, 0, 0, 0, 0], r"velocity = \[nan, 0.0, 0.0, 0.0, 0.0, 0.0\]: the six components must be finite"),
    ([0, np.inf, 0, 0, 0, 0], "must be finite"),
    ([1e300, 0, 0, 0, 0, 0], "gives rigid speeds of about 1e\\+300"),
    ([0, 0, 0, 0, 0, 1e149], "beyond 1e\\+150"),  # 1e149 rad/time at 200 radii
    ([1, 0, 0], "6 components"),
])
def test_library_flow_refuses_velocities_that_are_not_finite_or_overflow(coarse_sphere, velocity, phrase) -> None:
    """``towed_flow(sol, [nan, ...])`` returned NaN velocities with no error, 1e300 an Infinity speed."""
    with pytest.raises(ValueError, match=phrase):
        towed_flow(coarse_sphere, velocity, np.array([[200.0, 0, 0]]))
    field = towed_flow(coarse_sphere, TRANSLATE, np.array([[200.0, 0, 0]]))
    with pytest.raises(ValueError, match="velocity"):
        from bem.flow import in_frame
        in_frame(field, velocity, coarse_sphere.center, "body")


@pytest.mark.parametrize("point, phrase", [
    ([np.nan, 0, 0], r"points\[1\] = \[nan, 0.0, 0.0\]: coordinates must be finite"),
    ([0, -np.inf, 0], r"points\[1\]"),
    ([0, 0, 1e101], "at most 1e\\+100 in magnitude"),
])
def test_library_flow_refuses_points_that_are_not_finite_or_too_far(coarse_sphere, point, phrase) -> None:
    """One NaN point kept the adaptive quadrature subdividing for over 16 minutes on every core: refused at
    once, by every flow function that takes points."""
    import time
    from validation.paper_swimmers import two_spheres
    from bem.flow import swimmer_flow
    points = np.array([[2.0, 0, 0], point])
    start = time.perf_counter()
    with pytest.raises(ValueError, match=phrase):
        towed_flow(coarse_sphere, TRANSLATE, points)
    with pytest.raises(ValueError, match=phrase):
        single_layer_flow(coarse_sphere.surface, -coarse_sphere.traction @ TRANSLATE, points, 1.0)
    with pytest.raises(ValueError, match=phrase):
        swimmer_flow(two_spheres(subdivisions=1).swimmer, TRANSLATE, 0.0, points)
    assert time.perf_counter() - start < 5.0


def test_library_flow_refuses_a_density_or_time_that_is_not_finite(coarse_sphere) -> None:
    from validation.paper_swimmers import two_spheres
    from bem.flow import swimmer_flow
    density = -coarse_sphere.traction @ TRANSLATE
    density[3, 1] = np.nan
    with pytest.raises(ValueError, match="density must be finite"):
        single_layer_flow(coarse_sphere.surface, density, np.array([[2.0, 0, 0]]), 1.0)
    with pytest.raises(ValueError, match="time must be finite"):
        swimmer_flow(two_spheres(subdivisions=1).swimmer, TRANSLATE, np.nan, np.array([[2.0, 0, 0]]))


def test_the_largest_accepted_speed_gives_finite_numbers(coarse_sphere) -> None:
    """The bounds leave the flow finite: 1e149 rad/time seen from 1 radius out, just inside the bound."""
    field = towed_flow(coarse_sphere, [0, 0, 0, 0, 0, 1e149], np.array([[2.0, 0, 0], [0, 3.0, 0]]))
    assert np.isfinite(field.velocity).all() and np.isfinite(field.speed).all()
    assert np.allclose(field.velocity / 1e149, towed_flow(coarse_sphere, ROTATE, field.points).velocity, rtol=1e-12)


def test_grids() -> None:
    plane = plane_grid(1, 0.25, [-1, 7, -2], [1, 9, 2], 5)
    assert plane.shape == (5, 1, 5) and plane.size == 25 and plane.normal == 1
    assert np.all(plane.points[:, 1] == 0.25)
    assert plane.points[:, 0].min() == -1 and plane.points[:, 2].max() == 2
    kind, cells = plane.cells()
    assert kind == "quad" and cells.shape == (16, 4)
    box = box_grid([0, 0, 0], [1, 2, 3], 3)
    kind, cells = box.cells()
    assert kind == "hexahedron" and cells.shape == (8, 8) and box.points.shape == (27, 3)
    # each hexahedron spans exactly one grid step along every axis
    span = np.ptp(box.points[cells], axis=1)
    assert np.allclose(span, [0.5, 1.0, 1.5])
    with pytest.raises(ValueError, match="resolution"):
        box_grid([0, 0, 0], [1, 1, 1], 1)
    with pytest.raises(ValueError, match="along y"):
        box_grid([0, 1, 0], [1, 1, 1], 4)


# --------------------------------------------------------------------------- CLI


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["flow", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def coarse_mesh(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "sphere80.vtu"
    write(meshes.sphere(1.0, 1), str(path))
    return str(path)


def test_readme_command_against_stokes(capsys, tmp_path) -> None:
    code, out, err = run(capsys, "--velocity", "1", "0", "0", "0", "0", "0", "--plane", "y=0", "--resolution", "21",
                         "--json", "--quiet")
    assert code == 0 and err == ""
    record = json.loads(out)
    assert record["grid"]["shape"] == [21, 1, 21] and record["grid"]["points"] == 441
    assert record["grid"]["lower"] == pytest.approx([-2, 0, -2]) and record["grid"]["upper"] == pytest.approx([2, 0, 2])
    grid = plane_grid(1, 0.0, [-2, 0, -2], [2, 0, 2], 21)
    r = np.linalg.norm(grid.points, axis=1)
    fluid = r > 1 - 1e-12
    exact, _ = stokes_sphere(grid.points[fluid], TRANSLATE)
    speed = np.linalg.norm(exact, axis=1)
    # 12 grid points lie on the unit sphere: four mesh nodes, (+-1, 0, 0) and (0, 0, +-1), "on the
    # surface", and (+-0.6, 0, +-0.8), (+-0.8, 0, +-0.6), just outside the curved elements
    assert np.sum(np.abs(r - 1) < 1e-12) == 12 and record["surface_points"] == 4
    assert record["fluid_points"] == fluid.sum() and record["inside_points"] == 441 - fluid.sum()
    assert record["speed_max"] == pytest.approx(speed.max(), abs=1e-5)  # 1: the fluid moves with the body
    assert record["speed_min"] == pytest.approx(speed.min(), abs=1e-5)
    assert record["interior_velocity_error"] < 4e-6  # measured 1.8e-6
    assert record["out"] is None and record["plot"] is None


def test_vtu_and_plot_outputs(capsys, tmp_path, coarse_mesh) -> None:
    vtu, svg = tmp_path / "plane.vtu", tmp_path / "plane.svg"
    old = os.umask(0o027)
    try:
        code, out, _ = run(capsys, coarse_mesh, "--velocity", "0", "0", "1", "0", "0", "0.5", "--plane", "x=0.2",
                           "--resolution", "9", "--viscosity", "2", "--out", str(vtu), "--plot", str(svg), "--quiet")
    finally:
        os.umask(old)
    assert code == 0 and "interior rigid-motion error" in out and str(vtu) in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plane.svg", "plane.vtu"]  # no temporary left
    assert (vtu.stat().st_mode & 0o777) == 0o640 and (svg.stat().st_mode & 0o777) == 0o640
    mesh = meshio.read(vtu)
    assert mesh.points.shape == (81, 3) and np.all(mesh.points[:, 0] == 0.2)
    assert mesh.cells[0].type == "quad" and mesh.cells[0].data.shape == (64, 4)
    data = mesh.point_data
    assert set(data) == {"velocity", "pressure", "inside"}
    fields = {name: value.ravel() for name, value in mesh.field_data.items()}  # what the grid is of
    assert set(fields) == {"body_velocity", "center", "viscosity"}
    np.testing.assert_array_equal(fields["body_velocity"], [0, 0, 1, 0, 0, 0.5])
    assert fields["viscosity"] == [2.0] and np.abs(fields["center"]).max() < 1e-12  # the sphere's centroid
    assert data["velocity"].shape == (81, 3) and data["pressure"].shape == (81,) and data["inside"].shape == (81,)
    inside = data["inside"].astype(bool)
    assert inside.any() and np.isnan(data["velocity"][inside]).all()
    assert np.isfinite(data["velocity"][~inside]).all()
    # the file holds what the library computes (velocity independent of the viscosity, pressure x mu)
    solution = solve_towed(meshes.sphere(1.0, 1), viscosity=2.0)
    field = towed_flow(solution, [0, 0, 1, 0, 0, 0.5], mesh.points)
    assert np.allclose(data["velocity"][~inside], field.velocity[~inside], rtol=1e-12, atol=1e-14)
    assert np.allclose(data["pressure"][~inside], field.pressure[~inside], rtol=1e-12, atol=1e-14)
    assert svg.read_text().lstrip().startswith("<?xml")


def test_box_output_and_a_plane_that_misses_the_body(capsys, tmp_path, coarse_mesh) -> None:
    vtu = tmp_path / "box.vtu"
    code, out, _ = run(capsys, coarse_mesh, "--velocity", "1", "0", "0", "0", "0", "0", "--box", "-1.5", "1.5",
                       "-1.5", "1.5", "0", "1.5", "--resolution", "4", "--out", str(vtu), "--json", "--quiet")
    record = json.loads(out)
    assert code == 0 and record["grid"]["kind"] == "box" and record["out"] == str(vtu)
    mesh = meshio.read(vtu)
    assert mesh.cells[0].type == "hexahedron" and mesh.cells[0].data.shape == (27, 8)
    assert mesh.point_data["velocity"].shape == (64, 3)
    png = tmp_path / "far.png"
    code, out, _ = run(capsys, coarse_mesh, "--velocity", "1", "0", "0", "0", "0", "0", "--plane", "z=5",
                       "--resolution", "5", "--plot", str(png), "--json", "--quiet")
    record = json.loads(out)
    assert code == 0 and record["inside_points"] == 0 and png.read_bytes()[:4] == b"\x89PNG"
    assert record["interior_velocity_error"] < 1e-3  # at the centroid only, 80 elements: measured 4.0e-4


V = ("--velocity", "1", "0", "0", "0", "0", "0")


@pytest.mark.parametrize("argv, phrase", [
    ((*V, "--plane", "z"), "--plane z: expected AXIS=C"),
    ((*V, "--plane", "x+y=0"), "--plane x+y=0: only axis planes"),
    ((*V, "--plane", "z=abc"), "'abc' is not a number"),
    ((*V, "--plane", "z=inf"), "must be finite"),
    ((*V, "--plane", "z=0", "--resolution", "1"), "--resolution 1: need at least 2"),
    ((*V, "--box", "-1", "1", "-1", "1", "-1", "1", "--resolution", "100000"), "use a lower resolution"),
    ((*V, "--box", "1", "0", "-1", "1", "-1", "1"), "--box: X0 = 1 and X1 = 0"),
    ((*V, "--box", "-1", "1", "-1", "1", "2", "2"), "Z0 = 2 and Z1 = 2"),
    ((*V, "--box", "-1", "1", "-1", "1", "-1", "1", "--plot", "p.png"), "--plot draws a plane"),
    ((*V, "--plane", "z=0", "--out", "f.txt"), "--out f.txt: unsupported extension '.txt': end it in .vtu"),
    ((*V, "--plane", "z=0", "--out", "nofolder/f.vtu"), "folder 'nofolder' does not exist: create it"),
    ((*V, "--plane", "z=0", "--out", "f.VTU"), "--out f.VTU: unsupported extension '.VTU': write it as f.vtu"),
    ((*V, "--plane", "z=0", "--out", "."), "--out .: is a folder"),
    ((*V, "--plane", "z=0", "--plot", "f.xyz"), "--plot f.xyz: unsupported extension '.xyz': end it in"),
    ((*V, "--plane", "z=0", "--plot", "nofolder/f.png"), "folder 'nofolder' does not exist"),
    (("--velocity", "0", "0", "0", "0", "0", "0", "--plane", "z=0"), "the bodies do not move"),
    (("--velocity", "nan", "0", "0", "0", "0", "0", "--plane", "z=0"), "must be finite"),
    ((*V, "--plane", "z=0", "--viscosity", "-1"), "--viscosity -1: must be positive"),
    ((*V, "--plane", "z=0", "--center", "0", "inf", "0"), "--center"),
    (("missing.stl", *V, "--plane", "z=0"), "missing.stl"),
    (("--velocity", "1e300", "0", "0", "0", "0", "0", "--plane", "z=0"),
     "--velocity = [1e+300, 0.0, 0.0, 0.0, 0.0, 0.0]: gives rigid speeds of about 1e+300"),  # was: exit 0, Infinity
    (("--velocity", "0", "0", "0", "0", "0", "1e149", "--box", "-2", "2", "-2", "2", "-2", "1e3"),
     "at points up to 1e+03 from the centre, beyond 1e+150"),
    ((*V, "--box", "-2", "2", "-2", "2", "-2", "1e101", "--resolution", "2"), "--box[1] = "),
    ((*V, "--plane", "z=0", "--center", "1e7", "0", "0"), "--center 1e+07 0 0: 5.77e+06 body sizes"),
])
def test_bad_input_one_line_exit_2_nothing_written(capsys, tmp_path, monkeypatch, argv, phrase) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("bem.towed.solve_towed", lambda *a, **k: pytest.fail("solved despite bad input"))
    extra = () if "--out" in argv else ("--out", "ok.vtu")
    code, out, err = run(capsys, *argv, *extra)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bem flow: error: ") and phrase in lines[0], err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_folder(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr("cli.checks.os.access", lambda path, mode: False)  # as for a read-only folder
    code, _, err = run(capsys, *V, "--plane", "z=0", "--out", str(tmp_path / "f.vtu"))
    assert code == 2 and "is not writable" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, crossover, phrase", [
    ((), None, "1280 elements for the dense lu solve need about"),
    (("--method", "gmres"), None, "1280 elements for the dense gmres solve need about"),
    (("--method", "hmatrix"), None, "1280 elements for the hierarchical-matrix solve need about"),
    ((), 1000, "1280 elements for the hierarchical-matrix solve need about"),  # auto, above the crossover
])
def test_the_memory_check_is_that_of_the_chosen_operator(capsys, monkeypatch, argv, crossover, phrase) -> None:
    if crossover is not None:
        monkeypatch.setattr("bem.hmatrix.CROSSOVER_ELEMENTS", crossover)
    monkeypatch.setattr(linalg, "available_memory", lambda: 64 * 2 ** 20)  # 64 MiB free: the grid fits, no solve
    monkeypatch.setattr("bem.towed.solve_towed", lambda *a, **k: pytest.fail("solved despite too little memory"))
    code, out, err = run(capsys, *V, "--plane", "z=0", *argv)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and phrase in lines[0], err


def test_method_option_forces_the_operator(capsys, coarse_mesh) -> None:
    records = {}
    for method in ("dense", "hmatrix"):
        code, out, err = run(capsys, coarse_mesh, *V, "--plane", "z=0", "--resolution", "9", "--json", "--method", method)
        assert code == 0 and f"towed solve ({'lu' if method == 'dense' else method})" in err, err
        records[method] = json.loads(out)
    assert records["hmatrix"]["speed_max"] == pytest.approx(records["dense"]["speed_max"], rel=1e-8)


def test_grid_too_large_for_memory(capsys, monkeypatch) -> None:
    monkeypatch.setattr(linalg, "available_memory", lambda: 64 * 2 ** 20)  # 64 MiB free
    code, _, err = run(capsys, *V, "--plane", "z=0", "--resolution", "300")
    assert code == 2 and "90000 field points" in err and len(err.strip().splitlines()) == 1
