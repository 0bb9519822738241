"""Mesh generators: exact-surface nodes, closed outward surfaces, volume convergence,
element counts and quality, file round trips and the ``bem mesh`` command."""
from __future__ import annotations

import argparse
import os
from functools import lru_cache

import meshio
import numpy as np
import pytest

import meshes
from bem.geometry import body_volumes, centroids
from cli import mesh as mesh_cli
from bem.formats import CURVED_FORMATS, FLAT_FORMATS
from bem.mesh_io import write

# ---------------------------------------------------------------------------
# cached meshes (ellipsoid relaxation takes about a second at 2000 elements)


@lru_cache(maxsize=None)
def ellipsoid(axes: tuple, elements: int, curved: bool = True):
    return meshes.ellipsoid(axes, elements, curved=curved)


@lru_cache(maxsize=None)
def capsule(length: float, elements: int, curved: bool = True):
    return meshes.capsule(1.0, length, elements, curved=curved)


def capsule_distance(x, radius, half, center=np.zeros(3), axis=np.array([0.0, 0.0, 1.0])):
    """Signed distance to a capsule: distance to its axis segment minus the radius."""
    axis = axis / np.linalg.norm(axis)
    y = x - center
    s = np.clip(y @ axis, -half, half)
    return np.linalg.norm(y - s[:, None] * axis, axis=1) - radius


def legendre_r(mu, coeffs):
    """R(theta)/a = 1 + sum c_n P_n(mu) by numpy's Legendre series (independent of scipy)."""
    series = np.zeros(max(coeffs) + 1)
    for n, c in coeffs.items():
        series[n] = c
    series[0] += 1.0
    return np.polynomial.legendre.legval(mu, series)


COEFFS = {1: 0.1, 2: 0.05, 3: 0.1}


def legendre_volume(coeffs):
    """V = (2 pi / 3) int_{-1}^{1} R(mu)^3 dmu, a polynomial: Gauss-Legendre is exact."""
    mu, w = np.polynomial.legendre.leggauss(3 * max(coeffs) + 2)
    return 2 * np.pi / 3 * np.sum(w * legendre_r(mu, coeffs) ** 3)


# ---------------------------------------------------------------------------
# every node on the exact surface


def test_curved_nodes_lie_on_the_exact_surfaces():
    """All six nodes of every curved element satisfy the exact surface equation to ~1e-12."""
    tol = 1e-12
    s = meshes.sphere(2.0, 3, center=(1.0, -2.0, 0.5))
    assert np.abs(np.linalg.norm(s.nodes - [1.0, -2.0, 0.5], axis=1) / 2.0 - 1).max() < tol

    lg = meshes.legendre_sphere(1.5, COEFFS, 3)
    r = np.linalg.norm(lg.nodes, axis=1)
    assert np.abs(r / (1.5 * legendre_r(lg.nodes[:, 2] / r, COEFFS)) - 1).max() < tol

    for axes in [(5.0, 1.0, 1.0), (1.0, 2.0, 3.0)]:
        e = ellipsoid(axes, 2000)
        assert np.abs(np.sum((e.nodes / axes) ** 2, axis=1) - 1).max() < tol

    axis, center = np.array([1.0, 2.0, -0.5]), np.array([0.3, 0.0, -1.0])
    c = meshes.capsule(0.7, 5.0, 800, center=center, axis=axis)
    assert np.abs(capsule_distance(c.nodes, 0.7, 2.5 - 0.7, center, axis)).max() < tol * 5.0

    two = meshes.two_spheres_line(1.0, 2.0, 10.0, 2)
    for body, (radius, z) in enumerate([(1.0, 5.0), (2.0, -5.0)]):
        x = two.nodes[np.unique(two.elements[two.body == body])]
        assert np.abs(np.linalg.norm(x - [0, 0, z], axis=1) / radius - 1).max() < tol

    theta, gap = np.radians(30.0), 3.0
    sc = meshes.scallop(1.0, 8.0, theta, gap, 600)
    for body, side in enumerate([1.0, -1.0]):
        d = np.array([side * np.sin(theta), 0.0, -np.cos(theta)])
        x = sc.nodes[np.unique(sc.elements[sc.body == body])]
        assert np.abs(capsule_distance(x, 1.0, 3.0, (gap / 2 + 4.0) * d, d)).max() < tol * 10


def test_flat_meshes_have_corners_on_the_surface_and_straight_edges():
    """curved=False: corners exact, edge nodes at chord midpoints (flat triangles)."""
    e = ellipsoid((1.0, 2.0, 3.0), 500, curved=False)
    corners = e.nodes[np.unique(e.elements[:, :3])]
    assert np.abs(np.sum((corners / [1, 2, 3]) ** 2, axis=1) - 1).max() < 1e-12
    x = e.element_nodes()
    mid = 0.5 * (x[:, [0, 1, 2]] + x[:, [1, 2, 0]])
    assert np.abs(x[:, 3:] - mid).max() < 1e-15 * 3


# ---------------------------------------------------------------------------
# closed, outward


def all_generated():
    theta = np.radians(35.0)
    return {
        "sphere": meshes.sphere(1.0, 2),
        "legendre": meshes.legendre_sphere(1.0, COEFFS, 2),
        "ellipsoid511": ellipsoid((5.0, 1.0, 1.0), 2000),
        "ellipsoid123": ellipsoid((1.0, 2.0, 3.0), 2000),
        "capsule": capsule(5.0, 1000),
        "capsule_sphere": capsule(2.0, 500),
        "two_spheres": meshes.two_spheres_line(1.0, 2.0, 10.0, 2),
        "rotator": meshes.two_spheres_circle(1.0, 2.0, 5.0, theta, 2),
        "scallop": meshes.scallop(1.0, 8.0, theta, None, 500),
        "flat_ellipsoid": ellipsoid((1.0, 2.0, 3.0), 500, curved=False),
    }


@pytest.mark.parametrize("name", list(all_generated()))
def test_every_body_is_closed_and_outward(name):
    """Each directed edge appears once and its reverse once per body (closed, consistently
    oriented); divergence-theorem volume positive (outward); no element faces inward."""
    surface = all_generated()[name]
    for k in range(surface.n_bodies):
        tri = surface.elements[surface.body == k, :3]
        directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        key = directed[:, 0] * surface.nodes.shape[0] + directed[:, 1]
        reverse = directed[:, 1] * surface.nodes.shape[0] + directed[:, 0]
        assert np.unique(key).size == key.size
        assert np.array_equal(np.sort(key), np.sort(reverse))
    vol = body_volumes(surface)
    assert (vol.volume > 0).all()
    # every element's normal points away from its own body's centroid (bodies are star-shaped)
    x, n = centroids(surface)
    assert (np.einsum("md,md->m", n, x - vol.centroid[surface.body]) > 0).all()


# ---------------------------------------------------------------------------
# volume convergence


def observed_order(sizes, errors):
    """Least-squares slope of log(error) against log(h)."""
    return np.polyfit(np.log(sizes), np.log(errors), 1)[0]


def test_icosphere_volume_converges_h4_curved_h2_flat():
    """Sphere volume 4/3 pi a^3: curved quadratic elements converge as h^4 (fitted slope
    3.99), flat triangles as h^2 (chord sag, 1.98); h halves per subdivision.  Margins
    +-0.3 on the fitted slope: wide enough for the pre-asymptotic coarsest level."""
    exact = 4 / 3 * np.pi
    h = 0.5 ** np.arange(2, 5)
    curved = [abs(body_volumes(meshes.sphere(1.0, s)).volume[0] / exact - 1) for s in (2, 3, 4)]
    flat = [abs(body_volumes(meshes.sphere(1.0, s, curved=False)).volume[0] / exact - 1)
            for s in (2, 3, 4)]
    assert abs(observed_order(h, curved) - 4.0) < 0.3
    assert abs(observed_order(h, flat) - 2.0) < 0.3
    assert curved[-1] < 1e-6 and flat[-1] > 1e-3


def test_legendre_sphere_volume_converges_h4():
    """Legendre body volume (2 pi/3) int R^3 dmu (Gauss-Legendre, exact): curved h^4
    (fitted slope 3.99), flat h^2 (1.98); margins +-0.3 as for the sphere."""
    exact = legendre_volume(COEFFS)
    h = 0.5 ** np.arange(2, 5)
    curved = [abs(body_volumes(meshes.legendre_sphere(1.0, COEFFS, s)).volume[0] / exact - 1)
              for s in (2, 3, 4)]
    flat = [abs(body_volumes(meshes.legendre_sphere(1.0, COEFFS, s, curved=False)).volume[0]
                / exact - 1) for s in (2, 3, 4)]
    assert abs(observed_order(h, curved) - 4.0) < 0.3
    assert abs(observed_order(h, flat) - 2.0) < 0.3


def test_ellipsoid_volume_converges_h4():
    """Ellipsoid (1,2,3) volume 4/3 pi abc on the unstructured relaxed meshes, h ~ N^-1/2:
    curved fitted slope 4.06 (3.95-4.15 per doubling), flat 1.97.  The meshes are
    unstructured, so the slope is noisier: curved > 3.6, flat within 0.25 of 2;
    curved error at 2000 elements measured 1.5e-5, bound 5e-5."""
    exact = 4 / 3 * np.pi * 6.0
    counts = np.array([250, 500, 1000, 2000])
    h = counts ** -0.5
    curved = [abs(body_volumes(ellipsoid((1.0, 2.0, 3.0), int(m))).volume[0] / exact - 1)
              for m in counts]
    flat = [abs(body_volumes(ellipsoid((1.0, 2.0, 3.0), int(m), False)).volume[0] / exact - 1)
            for m in counts]
    assert observed_order(h, curved) > 3.6
    assert abs(observed_order(h, flat) - 2.0) < 0.25
    assert curved[-1] < 5e-5


def test_capsule_volume_converges_h4():
    """Capsule volume pi a^2 (L - 2a) + 4/3 pi a^3 (L tip to tip): curved fitted slope 4.10,
    flat 2.02.  Ring and rim counts are rounded per resolution, so local slopes scatter:
    curved > 3.6, flat within 0.3 of 2."""
    exact = np.pi * 3.0 + 4 / 3 * np.pi
    counts = np.array([500, 1000, 2000, 4000])
    h = counts ** -0.5
    curved = [abs(body_volumes(capsule(5.0, int(m))).volume[0] / exact - 1) for m in counts]
    flat = [abs(body_volumes(capsule(5.0, int(m), False)).volume[0] / exact - 1) for m in counts]
    assert observed_order(h, curved) > 3.6
    assert abs(observed_order(h, flat) - 2.0) < 0.3


# ---------------------------------------------------------------------------
# element counts and quality


def test_element_counts_are_as_documented():
    """Icosphere 20*4^s; ellipsoid and capsule exactly the (even-rounded) request;
    two-body shapes twice one body."""
    assert [meshes.sphere(1.0, s).n_elements for s in (2, 3, 4)] == [320, 1280, 5120]
    assert meshes.legendre_sphere(1.0, COEFFS, 2).n_elements == 320
    assert ellipsoid((1.0, 2.0, 3.0), 2000).n_elements == 2000
    assert meshes.ellipsoid((1.0, 2.0, 3.0), 301).n_elements == 302
    assert capsule(5.0, 1000).n_elements == 1000
    assert meshes.capsule(1.0, 3.0, 777).n_elements == 778
    assert meshes.two_spheres_line(subdivisions=2).n_elements == 640
    assert meshes.two_spheres_circle(orbit_radius=5.0, subdivisions=2).n_elements == 640
    sc = meshes.scallop(elements_per_arm=500)
    assert sc.n_elements == 1000 and sc.n_bodies == 2


def test_quality_of_an_equilateral_and_a_right_triangle():
    """mesh_quality on hand-checked triangles: equilateral 60/60/1, right isosceles 45/90."""
    from bem.geometry import from_triangles
    eq = from_triangles(np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]]), [[0, 1, 2]])
    q = meshes.mesh_quality(eq)
    assert np.isclose(q.min_angle, 60) and np.isclose(q.max_angle, 60) and np.isclose(q.edge_ratio, 1)
    right = from_triangles(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), [[0, 1, 2]])
    q = meshes.mesh_quality(right)
    assert np.isclose(q.min_angle, 45) and np.isclose(q.max_angle, 90)
    assert np.isclose(q.worst_aspect, np.sqrt(2))


@pytest.mark.parametrize("axes", [(5.0, 1.0, 1.0), (1.0, 2.0, 3.0)])
def test_uniform_ellipsoid_elements_are_near_uniform(axes):
    """At 2000 elements (measured, deterministic seed): min angle 38.8 / 38.0 deg, max angle
    94 / 98 deg, size ratio max/min edge 1.78 / 1.77.  Bounds 30 deg, 120 deg, 2.5 keep
    distmesh-typical quality and reject a scaled icosphere (5:1: 11.9 deg, ratio 6.0)."""
    q = meshes.mesh_quality(meshes.ellipsoid(axes, 2000, anisotropy=0.0))
    assert q.min_angle > 30.0
    assert q.max_angle < 120.0
    assert q.edge_ratio < 2.5


def test_capsule_elements_are_near_uniform():
    """Capsule of length 10 at 1000 elements and a sphere-capsule (length 2a) at 500: min angle
    45.2 / 41.7 deg, size ratio 1.45 / 1.56 (34-46 deg over lengths 2-20, 150-3000
    elements); bounds 30 deg and 2.5."""
    for q in (meshes.mesh_quality(capsule(10.0, 1000)), meshes.mesh_quality(capsule(2.0, 500))):
        assert q.min_angle > 30.0 and q.edge_ratio < 2.5


# ---------------------------------------------------------------------------
# swimmer geometry


def test_two_sphere_configurations_place_the_bodies_as_design_7():
    """Body centroids and volumes (divergence theorem) match bem/DESIGN.md section 7: two-spheres at
    z = +-L/2, rotator at R(cos theta, +-sin theta, 0); volume error of a 1280-element
    curved sphere is 9e-6 (measured above), bound 2e-5."""
    line = meshes.two_spheres_line(1.0, 2.0, 10.0, 3)
    vol = body_volumes(line)
    np.testing.assert_allclose(vol.centroid, [[0, 0, 5.0], [0, 0, -5.0]], atol=1e-10)
    np.testing.assert_allclose(vol.volume / (4 / 3 * np.pi * np.array([1.0, 8.0])), 1, atol=2e-5)
    theta = np.radians(40.0)
    circle = meshes.two_spheres_circle(1.0, 1.5, 6.0, theta, 3)
    expected = 6.0 * np.array([[np.cos(theta), np.sin(theta), 0], [np.cos(theta), -np.sin(theta), 0]])
    np.testing.assert_allclose(body_volumes(circle).centroid, expected, atol=1e-10)


def test_scallop_arms_sit_on_their_axes_with_the_documented_clearance():
    """Arm centroids at (gap/2 + L/2) d+-, d = (+-sin theta, 0, -cos theta), arms mirror
    images; no two nodes of different arms are nearer than the analytic clearance
    2 (gap/2 + a) sin theta - 2a (nodes are on the exact surfaces)."""
    theta, gap, length = np.radians(28.5), 3.0, 8.0
    sc = meshes.scallop(1.0, length, theta, gap, 500)
    d = np.array([[np.sin(theta), 0, -np.cos(theta)], [-np.sin(theta), 0, -np.cos(theta)]])
    # relaxed caps are not exactly symmetric: centroid off the axis by 4e-8 (measured)
    np.testing.assert_allclose(body_volumes(sc).centroid, (gap / 2 + length / 2) * d, atol=1e-6)
    # arm 1 is the exact mirror image of arm 0 in x = 0
    e0, e1 = sc.elements[sc.body == 0], sc.elements[sc.body == 1]
    np.testing.assert_array_equal(sc.nodes[e1[:, [0, 2, 1, 5, 4, 3]]], sc.nodes[e0] * [-1, 1, 1])
    clearance = meshes.scallop_clearance(1.0, theta, gap)
    x0 = sc.nodes[np.unique(sc.elements[sc.body == 0])]
    x1 = sc.nodes[np.unique(sc.elements[sc.body == 1])]
    closest = np.min(np.linalg.norm(x0[:, None] - x1[None], axis=-1))
    assert clearance > 0 and closest >= clearance - 1e-12
    assert closest < clearance + 0.2          # nodes near the closest points (h ~ 0.3)
    # default gap: one radius of clearance
    assert np.isclose(meshes.scallop_clearance(1.0, theta, 2 * (1.5 / np.sin(theta) - 1)), 1.0)


@pytest.mark.parametrize("call, message", [
    (lambda: meshes.scallop(1.0, 8.0, np.radians(10), 1.0), "overlap"),
    (lambda: meshes.scallop(1.0, 8.0, np.radians(95)), "theta"),
    (lambda: meshes.legendre_sphere(1.0, {1: 1.5}), "R\\(theta\\)"),
    (lambda: meshes.capsule(1.0, 1.5), "length"),
    (lambda: meshes.two_spheres_line(1.0, 2.0, 2.5), "overlap"),
    (lambda: meshes.two_spheres_circle(1.0, 2.0, 1.0, 0.3), "overlap"),
    (lambda: meshes.sphere(-1.0), "radius"),
    (lambda: meshes.ellipsoid((1.0, 0.0, 1.0)), "semi-axis"),
])
def test_bad_parameters_raise_value_error(call, message):
    """Geometrically impossible input is refused with a one-line ValueError naming it."""
    with pytest.raises(ValueError, match=message):
        call()


# ---------------------------------------------------------------------------
# files


@pytest.mark.parametrize("ext", list(CURVED_FORMATS))
def test_curved_formats_round_trip_exactly(tmp_path, ext):
    """meshio reads back the same nodes, triangle6 cells and body index."""
    surface = meshes.two_spheres_line(subdivisions=1)
    path = tmp_path / f"m{ext}"
    write(surface, path)
    back = meshio.read(path)
    assert np.array_equal(back.points, surface.nodes)
    assert len(back.cells) == 1 and back.cells[0].type == "triangle6"
    assert np.array_equal(back.cells[0].data, surface.elements)
    assert np.array_equal(np.asarray(back.cell_data["body"][0]).astype(int), surface.body)


# meshio's STL reader sniffs for binary STL with a uint32 product that overflows on
# ASCII headers; harmless (it then parses ASCII)
@pytest.mark.filterwarnings("ignore:overflow encountered in scalar multiply")
@pytest.mark.parametrize("ext", list(FLAT_FORMATS))
def test_flat_formats_keep_the_corner_triangles(tmp_path, ext):
    """meshio reads back the corner triangles in order, same vertices, same orientation."""
    surface = meshes.sphere(1.0, 1)
    path = tmp_path / f"m{ext}"
    write(surface, path)
    back = meshio.read(path)
    assert back.cells[0].type == "triangle"
    np.testing.assert_array_equal(back.points[back.cells[0].data],
                                  surface.nodes[surface.elements[:, :3]])


def test_write_refuses_unknown_extensions_and_leaves_nothing_on_failure(tmp_path, monkeypatch):
    """Unknown extension: ValueError naming the supported ones; a writer that fails midway
    leaves neither the target nor a temporary file, and an existing file untouched."""
    surface = meshes.sphere(1.0, 0)
    with pytest.raises(ValueError, match=r"\.msh, \.vtu"):
        write(surface, tmp_path / "m.xyz")
    target = tmp_path / "m.vtu"
    target.write_text("old")

    def broken(path, mesh, file_format):
        with open(path, "w") as f:
            f.write("partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(meshio, "write", broken)
    with pytest.raises(RuntimeError):
        write(surface, target)
    with pytest.raises(RuntimeError):
        write(surface, tmp_path / "new.msh")
    assert sorted(os.listdir(tmp_path)) == ["m.vtu"]
    assert target.read_text() == "old"


# ---------------------------------------------------------------------------
# bem mesh


def run_cli(argv):
    parser = argparse.ArgumentParser(prog="bem")
    mesh_cli.add_parser(parser.add_subparsers(dest="command"))
    return mesh_cli.run(parser.parse_args(["mesh", *argv]))


def test_cli_writes_each_shape(tmp_path, capsys):
    """Every shape writes a readable file and reports its element and body counts."""
    cases = {
        "sphere": ["--subdivisions", "1"],
        "ellipsoid": ["--semi-axes", "2", "1", "1", "--elements", "200"],
        "capsule": ["--length", "4", "--elements", "200"],
        "two-spheres": ["--beta", "1.5", "--distance", "6", "--subdivisions", "1"],
        "two-spheres-circle": ["--orbit-radius", "5", "--theta", "40", "--subdivisions", "1"],
        "scallop": ["--theta", "30", "--length", "6", "--gap", "3", "--elements", "200"],
        "legendre-sphere": ["--coefficients", "1:0.1", "2:0.05", "--subdivisions", "1"],
    }
    for shape, options in cases.items():
        path = tmp_path / f"{shape}.vtu"
        assert run_cli([shape, *options, "-o", str(path)]) == 0
        line = capsys.readouterr().out.strip()
        back = meshio.read(path)
        bodies = len(np.unique(back.cell_data["body"][0]))
        assert line == (f"{shape}: {back.cells[0].data.shape[0]} curved 6-node elements, "
                        f"{bodies} {'body' if bodies == 1 else 'bodies'} -> {path}")
    # theta is in degrees and the flat option writes flat triangles
    assert run_cli(["two-spheres-circle", "--orbit-radius", "5", "--theta", "90", "--flat",
                    "--subdivisions", "0", "-o", str(tmp_path / "r.msh")]) == 0
    back = meshio.read(tmp_path / "r.msh")
    x = back.points[back.cells[0].data]
    assert np.allclose(x[:, 3:], 0.5 * (x[:, [0, 1, 2]] + x[:, [1, 2, 0]]))
    body = np.asarray(back.cell_data["body"][0]).astype(int)
    centers = [back.points[np.unique(back.cells[0].data[body == k])].mean(axis=0) for k in (0, 1)]
    np.testing.assert_allclose(centers, [[0, 5, 0], [0, -5, 0]], atol=1e-12)  # R(cos, +-sin, 0)


@pytest.mark.parametrize("argv", [
    ["sphere", "--semi-axes", "1", "2", "3"],                 # option of another shape
    ["scallop", "--theta", "10", "--gap", "1"],               # arms overlap
    ["legendre-sphere", "--coefficients", "1:2"],             # R <= 0
    ["ellipsoid", "--semi-axes", "1", "-2", "1"],             # negative axis
    ["two-spheres", "--distance", "2"],                       # spheres overlap
    ["capsule", "--length", "1"],                             # shorter than its caps
])
def test_cli_rejects_bad_parameters_with_exit_2_and_no_file(tmp_path, capsys, argv):
    """Bad input: exit code 2, one line on stderr, nothing written."""
    path = tmp_path / "bad.msh"
    assert run_cli([*argv, "-o", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bem mesh: error:") and err.count("\n") == 1
    assert os.listdir(tmp_path) == []


def test_cli_rejects_an_unknown_extension(tmp_path, capsys):
    """Unsupported format: exit 2 before any mesh is built."""
    assert run_cli(["sphere", "-o", str(tmp_path / "m.xdmf")]) == 2
    assert ".msh" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []
