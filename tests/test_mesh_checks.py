"""Bad input refused, never silently wrong: the checks of bem.mesh_checks, unreadable files,
hand-built surfaces.

Every refusal is one line ``<name>: <defect> in N element(s) (e.g. ...): <fix>``
(``expect_error`` in tests/test_mesh_io.py checks the format).
"""
from __future__ import annotations

import time
import warnings

import numpy as np
import pytest
import trimesh

import bem
import meshes
from bem.geometry import MeshError, Surface, body_volumes, from_triangles
from bem.mesh_checks import MAX_NORMAL_TURN, normal_turn
from bem.mesh_io import load_surface, write
from bem.towed import solve_towed
from cli.main import main
from test_mesh_io import expect_error


def grid_box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Surface of the box ``[lo, hi]`` (integer corners) as triangles on the unit grid, outward.

    Each unit square is split along the same diagonal, so two boxes on the
    same grid have identical triangles where their faces coincide.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    points, faces = [], []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for value, outward in ((lo[axis], False), (hi[axis], True)):
            for a in range(int(hi[u] - lo[u])):
                for b in range(int(hi[v] - lo[v])):
                    for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.empty(3)
                        p[axis], p[u], p[v] = value, lo[u] + a + da, lo[v] + b + db
                        points.append(p)
                    base = len(points) - 4
                    for tri in ([0, 1, 2], [0, 2, 3]):
                        faces.append([base + k for k in (tri if outward else tri[::-1])])
    return np.array(points), np.array(faces)


def two_boxes(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """The box [0, 2]^3 and the box [lo, hi] in one point set (coincident nodes merge on loading)."""
    pa, fa = grid_box((0, 0, 0), (2, 2, 2))
    pb, fb = grid_box(lo, hi)
    return np.concatenate([pa, pb]), np.concatenate([fa, fb + len(pa)])


# ---------------------------------------------------------------------------
# 1. A body that crosses itself

def pushed_through_sphere() -> trimesh.Trimesh:
    """An icosphere whose cap z > 0.5 is pushed down by 2.3, through the bottom (z = -1).

    Closed and consistently oriented, with no element degenerate; the band
    of triangles joining the moved cap to the rest crosses the lower
    hemisphere.
    """
    mesh = trimesh.creation.icosphere(subdivisions=3)
    vertices = mesh.vertices.copy()
    cap = vertices[:, 2] > 0.5
    vertices[cap, 2] -= 2.3
    return trimesh.Trimesh(vertices, mesh.faces, process=False)


def test_sphere_with_a_pushed_through_dent_intersects_itself():
    """Refused as 'body 0 intersects itself', naming some but not all elements; the same sphere
    without the dent loads."""
    mesh = pushed_through_sphere()
    assert load_surface(trimesh.creation.icosphere(subdivisions=3)).surface.n_bodies == 1
    message = expect_error((mesh.vertices, mesh.faces), "body 0 intersects itself",
                           "does not cross itself")
    count = int(message.split(" in ")[1].split()[0])
    assert 0 < count < len(mesh.faces)


def coiled_capsule(length: float, curved: bool) -> tuple[np.ndarray, np.ndarray]:
    """A capsule of radius 0.6 along x, wound round the z axis: angle x / 2.5, radius 2.5 - y,
    rising 1.0 per turn.

    A smooth map, so the elements stay well shaped (normal turn about 21
    deg, curved); a tube longer than one turn (2 pi 2.5 = 15.7) passes
    through its own start, 1.0 higher with diameter 1.2.  Flat: the corner
    triangles of the wound nodes.
    """
    s = meshes.capsule(0.6, length, 1600, curved=curved, axis=(1.0, 0.0, 0.0))
    x, y, z = s.nodes.T
    angle = (x - x.min()) / 2.5
    nodes = np.stack([(2.5 - y) * np.cos(angle), (2.5 - y) * np.sin(angle), z + angle / (2 * np.pi)], axis=1)
    return nodes, s.elements if curved else s.elements[:, :3]


@pytest.mark.parametrize("curved", [False, True])
def test_tube_wound_past_one_turn_intersects_itself(curved):
    """The coiled capsule of length 18 crosses itself (curved: tested on its curved sub-triangles);
    the same coil of length 12, shorter than one turn, loads."""
    assert load_surface(coiled_capsule(12.0, curved)).surface.n_bodies == 1
    nodes, cells = coiled_capsule(18.0, curved)
    if curved:
        assert normal_turn(nodes, cells).max() < 25.0  # no element is distorted: the crossing is global
    expect_error((nodes, cells), "body 0 intersects itself", "does not cross itself")


@pytest.mark.parametrize("curved", [False, True])
def test_self_intersection_check_is_fast(curved, capsys):
    """A 5120-element sphere (20480 sub-triangles when curved) loads, all checks included, well
    under 5 s; the time is printed."""
    surface = meshes.sphere(1.0, 4, curved=curved)
    load_surface((surface.nodes, surface.elements))  # first call compiles the numba kernels
    start = time.perf_counter()
    load_surface((surface.nodes, surface.elements))
    elapsed = time.perf_counter() - start
    with capsys.disabled():
        print(f"\nload with self-intersection check, 5120 {'curved' if curved else 'flat'} elements: "
              f"{elapsed:.3f} s")
    assert elapsed < 5.0


# ---------------------------------------------------------------------------
# 2. Curved elements that fold or leave the surface

BUILT_IN = {
    "sphere 1280": lambda: meshes.sphere(1.0, 3),
    "sphere 20": lambda: meshes.sphere(1.0, 0),
    "ellipsoid (1, 2, 3) 2000": lambda: meshes.ellipsoid((1.0, 2.0, 3.0), 2000),
    "ellipsoid (10, 1, 1) 2000": lambda: meshes.ellipsoid((10.0, 1.0, 1.0), 2000),
    "ellipsoid (4, 1, 1) 100": lambda: meshes.ellipsoid((4.0, 1.0, 1.0), 100),
    "capsule 1200": lambda: meshes.capsule(1.0, 10.0, 1200),
    "legendre_sphere 1280": lambda: meshes.legendre_sphere(1.0, {2: 0.3, 3: 0.1}, 3),
    "scallop 2 x 1200": lambda: meshes.scallop(elements_per_arm=1200),
}


@pytest.mark.parametrize("name", BUILT_IN)
def test_built_in_meshes_pass_the_jacobian_check_with_margin(name):
    """Every built-in mesh stays 20 deg below MAX_NORMAL_TURN (measured worst: 54.8 deg, the
    100-element 4:1 ellipsoid) and loads unchanged."""
    surface = BUILT_IN[name]()
    assert normal_turn(surface.nodes, surface.elements).max() < MAX_NORMAL_TURN - 20.0
    loaded = load_surface((surface.nodes, surface.elements))
    assert loaded.notes == () and loaded.surface.n_elements == surface.n_elements


def moved_edge_node(fraction: float, direction: str) -> tuple[Surface, list[int]]:
    """The 1280-element sphere with the edge node of element 0's edge 0-1 moved by ``fraction`` of
    that edge's length, along the edge or along the outward normal; and the two elements on that edge."""
    sphere = meshes.sphere(1.0, 3)
    nodes = sphere.nodes.copy()
    a, b, mid = sphere.elements[0, [0, 1, 3]]
    edge = nodes[b] - nodes[a]
    length = np.linalg.norm(edge)
    step = edge / length if direction == "along" else nodes[mid] / np.linalg.norm(nodes[mid])
    nodes[mid] += fraction * length * step
    on_edge = [e for e in range(sphere.n_elements) if mid in sphere.elements[e, 3:]]
    return Surface(nodes, sphere.elements, sphere.body), on_edge


@pytest.mark.parametrize("fraction, direction, turn", [(0.35, "along", 164.1), (1.0, "normal", 77.0)])
def test_moved_edge_node_is_refused(fraction, direction, turn):
    """An edge node moved along its edge past the quarter point (the Jacobian reverses: measured 164
    deg) or a whole edge length off the surface (77 deg) is refused naming the elements on that
    edge."""
    surface, on_edge = moved_edge_node(fraction, direction)
    assert abs(normal_turn(surface.nodes, surface.elements).max() - turn) < 0.1
    expect_error((surface.nodes, surface.elements), "distorted curved elements",
                 "near the middle of its edge", on_edge)


def test_quarter_point_and_unmoved_edge_nodes():
    """The quarter-point (0.25 along the edge) makes the Jacobian vanish at a corner: 88 deg; the
    unmoved sphere reaches 5.4 deg; flat elements (edge nodes at the midpoints) give 0 up to arccos
    of round-off, degrees(sqrt(2 x 1e-15)) = 2.6e-6 deg."""
    quarter, _ = moved_edge_node(0.25, "along")
    assert abs(normal_turn(quarter.nodes, quarter.elements).max() - 88.3) < 0.1
    sphere = meshes.sphere(1.0, 3)
    assert abs(normal_turn(sphere.nodes, sphere.elements).max() - 5.4) < 0.1
    flat = meshes.sphere(1.0, 3, curved=False)
    assert normal_turn(flat.nodes, flat.elements).max() < 2.6e-6


# ---------------------------------------------------------------------------
# 3. Diagnoses that used to mislead

def test_boxes_overlapping_on_a_shared_grid_intersect():
    """[0, 2]^3 and [1, 3]^3 on the unit grid share the nodes where their faces cross, which makes
    edges of four elements: reported as intersecting bodies, not as holes or a non-manifold edge."""
    message = expect_error(two_boxes((1, 1, 1), (3, 3, 3)), "bodies intersect", "move the bodies apart")
    assert "not closed" not in message and "non-manifold" not in message


def test_boxes_overlapping_with_coincident_faces_intersect():
    """[0, 2]^3 and [1, 3] x [0, 2]^2 have identical triangles on their common face planes: reported as
    intersecting bodies, not as duplicate elements."""
    message = expect_error(two_boxes((1, 0, 0), (3, 2, 2)), "bodies intersect", "move the bodies apart")
    assert "duplicate" not in message


def test_boxes_apart_and_touching_face_to_face():
    """Controls: boxes one unit apart load as two bodies of volume 8; boxes touching face to face
    ([0, 2]^3 and [2, 4] x [0, 2]^2: coincident triangles of opposite orientation) overlap nowhere
    and stay 'duplicate elements'."""
    loaded = load_surface(two_boxes((3, 0, 0), (5, 2, 2)))
    np.testing.assert_allclose(body_volumes(loaded.surface).volume, [8.0, 8.0], rtol=1e-14)
    expect_error(two_boxes((2, 0, 0), (4, 2, 2)), "duplicate elements", "delete the repeated copies")


# ---------------------------------------------------------------------------
# 4. Files other libraries cannot read: one line, exit 2, no chatter

def run(capsys, *argv: str) -> tuple[int, str, str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(list(argv))
    out, err = capsys.readouterr()
    assert caught == [], [str(w.message) for w in caught]
    return code, out, err


JUNK = {"junk": b"not a mesh \x00\x01\x02", "empty": b""}


@pytest.mark.parametrize("ext", [".vtu", ".vtk", ".msh"])
@pytest.mark.parametrize("damage", ["junk", "empty", "truncated"])
def test_unreadable_file_is_one_line_and_exit_2(tmp_path, capsys, ext, damage):
    """meshio prints, logs and calls sys.exit on such files: all of it becomes one stderr line
    naming the file, exit code 2, nothing on stdout, no traceback."""
    path = tmp_path / f"bad{ext}"
    if damage == "truncated":
        write(meshes.sphere(1.0, 1), path)
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        path.write_bytes(JUNK[damage])
    code, out, err = run(capsys, "resistance", str(path))
    lines = err.strip().splitlines()
    assert code == 2
    assert out == ""
    assert len(lines) == 1, err
    assert lines[0].startswith(f"bem resistance: error: {path}: empty or unreadable file"), err
    assert "Traceback" not in err


def test_ascii_stl_written_by_bem_mesh_reads_without_library_chatter(tmp_path, capsys):
    """`bem mesh sphere -o s.stl` then `bem resistance s.stl`: meshio's STL sniffing overflowed
    a uint32 on the ASCII header (numpy RuntimeWarning); now no warning and only bem's own lines."""
    stl = tmp_path / "s.stl"
    code, _, _ = run(capsys, "mesh", "sphere", "--subdivisions", "1", "-o", str(stl))
    assert code == 0
    code, out, err = run(capsys, "resistance", str(stl), "--json")
    assert code == 0, err
    assert all(line.startswith("bem resistance: ") for line in err.strip().splitlines()), err


# ---------------------------------------------------------------------------
# 5. Hand-built surfaces

def octahedron() -> Surface:
    points = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                      [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return from_triangles(points, faces)


def bad_surfaces() -> dict[str, tuple[tuple, str]]:
    s = octahedron()
    nan_nodes = s.nodes.copy()
    nan_nodes[0, 1] = np.nan
    inf_nodes = s.nodes.copy()
    inf_nodes[3, 2] = np.inf
    out_of_range = s.elements.copy()
    out_of_range[2, 4] = len(s.nodes)
    negative = s.elements.copy()
    negative[5, 0] = -1
    ragged = [list(row) for row in s.elements]
    ragged[1] = ragged[1][:5]
    return {
        "NaN node": ((nan_nodes, s.elements, s.body), "NaN or infinite node coordinates in 4 element(s)"),
        "inf node": ((inf_nodes, s.elements, s.body), "NaN or infinite node coordinates in 4 element(s)"),
        "nodes (n, 2)": ((s.nodes[:, :2], s.elements, s.body), "nodes have shape"),
        "elements (m, 3)": ((s.nodes, s.elements[:, :3], s.body), "elements have shape"),
        "body too short": ((s.nodes, s.elements, s.body[:-1]), "body has shape"),
        "index too large": ((s.nodes, out_of_range, s.body), "node index out of range 0..17 in 1 element(s) (e.g. 2)"),
        "negative index": ((s.nodes, negative, s.body), "node index out of range 0..17 in 1 element(s) (e.g. 5)"),
        "ragged elements": ((s.nodes, ragged, s.body), "elements is a ragged or non-numeric array"),
        "complex nodes": ((s.nodes + 0j, s.elements, s.body), "nodes has complex dtype complex128"),
        "float elements": ((s.nodes, s.elements + 0.5, s.body), "elements has dtype float64"),
        "negative body": ((s.nodes, s.elements, s.body - 1), "negative body index"),
    }


@pytest.mark.parametrize("case", bad_surfaces())
def test_hand_built_surface_with_bad_arrays_is_refused(case):
    """Surface(...) itself raises MeshError (a ValueError), one line starting 'Surface: ', instead of
    numpy's silent casts (complex -> real, 1.5 -> 1) or a crash deep inside a solve."""
    args, defect = bad_surfaces()[case]
    with pytest.raises(MeshError) as info:
        Surface(*args)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert message.startswith("Surface: ") and "\n" not in message
    assert defect in message, message


def test_hand_built_inward_surface_is_refused_by_the_solvers():
    """An octahedron with reversed elements has volume -4/3: bem.resistance and solve_towed refuse it
    naming body 0 and all 8 elements, rather than flipping it or returning a negative drag."""
    s = octahedron()
    assert abs(body_volumes(s).volume[0] - 4.0 / 3.0) < 1e-14
    inward = Surface(s.nodes, s.elements[:, [0, 2, 1, 5, 4, 3]], s.body)
    for solve in (bem.resistance, solve_towed):
        with pytest.raises(MeshError, match=r"^Surface: body 0 has volume -1.33333 <= 0 \(normals point "
                           r"inward\) in 8 element\(s\) \(e.g. 0, 1, 2, 3, 4, \.\.\.\): reverse the node order"):
            solve(inward)


# --------------------------------------------------------------------------- slivers (issue 23)

def split_with_a_sliver(ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 320-element flat icosphere with its element 0 (a, b, c) split by a node ``ratio`` edge lengths
    off the middle of its edge ab, towards c: (a, p, c), (p, b, c) and the sliver (a, b, p), element 2,
    whose smallest height / longest edge is ``ratio``.  Returns points, cells and the unsplit cells."""
    mesh = trimesh.creation.icosphere(subdivisions=2)
    points, cells = np.array(mesh.vertices), np.array(mesh.faces)
    a, b, c = cells[0]
    edge = points[b] - points[a]
    length = np.linalg.norm(edge)
    towards = points[c] - 0.5 * (points[a] + points[b])
    towards -= towards.dot(edge) / length ** 2 * edge
    p = 0.5 * (points[a] + points[b]) + ratio * length * towards / np.linalg.norm(towards)
    k = len(points)
    return np.vstack([points, p]), np.vstack([[[a, k, c], [k, b, c], [a, b, k]], cells[1:]]), (points, cells)


def test_sliver_is_refused_naming_the_file_element_and_its_shape(tmp_path, capsys) -> None:
    """Apex 1e-10 edge lengths off the opposite edge: it used to end in "Singular matrix" (or "cannot convert
    float NaN to integer"), naming no file, element or fix."""
    import meshio
    from bem.mesh_checks import SLIVER_RATIO
    points, cells, _ = split_with_a_sliver(1e-10)
    path = tmp_path / "sliver.vtu"
    meshio.write(path, meshio.Mesh(points, [("triangle", cells)]))
    message = expect_error(str(path), f"sliver elements, smallest height / longest edge below {SLIVER_RATIO:g} "
                           "(element 2: 1e-10, area", "remesh them", [2])
    assert "for a longest edge of 0.276" in message
    assert main(["resistance", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip().splitlines() == [f"bem resistance: error: {message}"]


def test_sliver_above_the_bound_is_solved_right() -> None:
    """At twice the bound the solve is as good as the unsplit sphere's: measured 8.7e-6 of the largest entry of R
    at ratios 1e-5 and 2e-6 alike (the cost of splitting one element, not of its shape); the solve fails
    only at 1e-8 (:data:`bem.mesh_checks.SLIVER_RATIO`)."""
    from bem.mesh_checks import SLIVER_RATIO
    points, cells, unsplit = split_with_a_sliver(2 * SLIVER_RATIO)
    split = solve_towed(load_surface((points, cells)).surface).resistance
    plain = solve_towed(load_surface(unsplit).surface).resistance
    assert np.abs(split - plain).max() < 2e-5 * np.abs(plain).max()


def test_no_built_in_mesh_is_near_the_sliver_bound() -> None:
    """The worst built-in element, the 10:1 ellipsoid's, has a height / edge ratio of 0.106 (SLIVER_RATIO's doc)."""
    from bem.mesh_checks import SLIVER_RATIO
    surface = meshes.ellipsoid((10, 1, 1), elements=2000)
    x = surface.nodes[surface.elements[:, :3]]
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    longest = np.linalg.norm(x - np.roll(x, 1, axis=1), axis=2).max(axis=1)
    assert 0.1 < (2 * area / longest ** 2).min() and SLIVER_RATIO < 1e-5
