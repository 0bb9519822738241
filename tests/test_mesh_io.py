"""Mesh input (formats, checks, repairs) and VTU output of bem.mesh_io; atomic writes (bem.atomic).

Reference volumes come from ``bem.geometry.body_volumes`` on the source
arrays (divergence theorem, exact to round-off for these elements).  A file
format that stores coordinates to an absolute precision ``dx`` changes the
volume of a unit-radius closed surface by at most ``|dV| / V <= 3 dx / R``
(first variation ``dV = int dx.n dS`` and ``A / V = 3 / R`` for a sphere),
which sets the round-trip tolerances below.
"""
from __future__ import annotations

import os
import time

import meshio
import numpy as np
import pytest
import trimesh

from bem.atomic import atomic_path
from bem.geometry import Surface, body_volumes, concatenate, from_triangles
from bem.mesh_io import MeshError, load_surface, write_vtu

FLOAT32 = 2.0 ** -24        # relative rounding of a float32 coordinate, |x| <= 1
ROUND_OFF = 1e-13           # float64 sums over ~1e3 elements


def sphere(subdivisions: int = 3, radius: float = 1.0, center=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return mesh


def volumes(points, faces, body=None) -> np.ndarray:
    return body_volumes(from_triangles(points, faces, body)).volume


def curved_sphere6(subdivisions: int = 1) -> Surface:
    """Unit sphere of 6-node elements with every node (corner and edge) on the sphere."""
    mesh = sphere(subdivisions)
    flat = from_triangles(mesh.vertices, mesh.faces)
    nodes = flat.nodes / np.linalg.norm(flat.nodes, axis=1, keepdims=True)
    return Surface(nodes, flat.elements, flat.body)


def soup(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Every triangle with its own three vertices (what STL stores)."""
    points = mesh.vertices[mesh.faces].reshape(-1, 3)
    return points, np.arange(len(points)).reshape(-1, 3)


def write_meshio(path, points, cells, cell_type="triangle", file_format=None) -> str:
    meshio.write(str(path), meshio.Mesh(points, [(cell_type, cells)]), file_format=file_format)
    return str(path)


def write_trimesh(path, points, faces) -> str:
    trimesh.Trimesh(points, faces, process=False).export(str(path))
    return str(path)


def expect_error(source, defect: str, fix: str, elements=None) -> str:
    """The MeshError is one line: name, defect, count and indices of the elements, fix."""
    with pytest.raises(MeshError) as info:
        load_surface(source)
    message = str(info.value)
    name = os.fspath(source) if isinstance(source, (str, os.PathLike)) else "<arrays>"
    assert "\n" not in message
    assert message.startswith(f"{name}: ")
    assert defect in message and fix in message, message
    if elements is not None:
        elements = np.unique(elements)
        listed = ", ".join(str(e) for e in elements[:5]) + (", ..." if elements.size > 5 else "")
        assert f"in {elements.size} element(s) (e.g. {listed}): " in message, message
    return message


# ---------------------------------------------------------------------------
# Formats

# (writer, absolute coordinate precision of the stored file for |x| <= 1)
FORMATS = {
    "stl": (write_trimesh, FLOAT32),
    "ply": (write_trimesh, FLOAT32),                 # trimesh stores float32
    "obj": (write_trimesh, 0.5e-8),                  # 8 decimals
    "off": (write_trimesh, 0.5e-10),                 # 10 decimals
    "glb": (write_trimesh, FLOAT32),                 # meshio cannot read it: trimesh fallback
    "vtu": (write_meshio, ROUND_OFF),
    "vtk": (write_meshio, ROUND_OFF),
    "msh": (lambda p, x, f: write_meshio(p, x, f, file_format="gmsh22"), ROUND_OFF),
    "msh4": (lambda p, x, f: write_meshio(str(p)[:-1], x, f, file_format="gmsh"), ROUND_OFF),
}


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_reproduces_the_surface(tmp_path, fmt):
    """Same elements in the same order, corners within the file's precision, |dV|/V <= 3 dx."""
    writer, precision = FORMATS[fmt]
    mesh = sphere(3)
    path = writer(tmp_path / f"sphere.{fmt}", mesh.vertices, mesh.faces)
    loaded = load_surface(path)
    surface = loaded.surface
    assert loaded.name == path and loaded.notes == ()
    assert surface.n_elements == len(mesh.faces) and surface.n_bodies == 1
    corner_error = np.abs(surface.nodes[surface.elements[:, :3]] - mesh.vertices[mesh.faces]).max()
    assert corner_error <= precision
    reference = volumes(mesh.vertices, mesh.faces)[0]
    assert abs(body_volumes(surface).volume[0] / reference - 1) <= 3 * precision


def test_objects_and_arrays_are_accepted():
    """trimesh.Trimesh, meshio.Mesh and (points, triangles) give the same surface."""
    mesh = sphere(2)
    reference = volumes(mesh.vertices, mesh.faces)[0]
    sources = {"<trimesh.Trimesh>": mesh,
               "<meshio.Mesh>": meshio.Mesh(mesh.vertices, [("triangle", mesh.faces)]),
               "<arrays>": (mesh.vertices, mesh.faces)}
    for name, source in sources.items():
        loaded = load_surface(source)
        assert loaded.name == name
        assert abs(body_volumes(loaded.surface).volume[0] / reference - 1) <= ROUND_OFF
    assert load_surface(mesh, name="ball").name == "ball"


def test_gmsh_triangle6_keeps_curved_edge_nodes(tmp_path):
    """Edge nodes stay on the sphere; the volume is the curved one, not the flat one."""
    curved = curved_sphere6(1)
    path = write_meshio(tmp_path / "ball.msh", curved.nodes, curved.elements, "triangle6", "gmsh22")
    surface = load_surface(path).surface
    edge_nodes = surface.nodes[surface.elements[:, 3:]]
    assert np.abs(np.linalg.norm(edge_nodes, axis=-1) - 1).max() <= ROUND_OFF
    curved_volume = body_volumes(curved).volume[0]
    corners = surface.nodes[surface.elements[:, :3]].reshape(-1, 3)
    flat_volume = volumes(corners, np.arange(len(corners)).reshape(-1, 3))[0]
    volume = body_volumes(surface).volume[0]
    assert abs(volume / curved_volume - 1) <= ROUND_OFF
    assert abs(volume / flat_volume - 1) > 1e-2  # 80 elements: curvature is a visible effect
    np.testing.assert_array_equal(surface.elements, curved.elements)


def test_two_spheres_in_one_file_are_two_bodies_in_order_of_appearance(tmp_path):
    small, big = sphere(2, 0.5, (3.0, 0.0, 0.0)), sphere(3)
    points = np.concatenate([small.vertices, big.vertices])
    faces = np.concatenate([small.faces, big.faces + len(small.vertices)])
    surface = load_surface(write_trimesh(tmp_path / "two.stl", points, faces)).surface
    np.testing.assert_array_equal(surface.body, np.repeat([0, 1], [len(small.faces), len(big.faces)]))
    reference = [volumes(m.vertices, m.faces)[0] for m in (small, big)]
    # float32 coordinates up to |x| = 3.5 < 4, smallest radius 0.5: |dV|/V <= 3 * 4 * 2^-24 / 0.5
    np.testing.assert_allclose(body_volumes(surface).volume, reference, rtol=3 * 4 * FLOAT32 / 0.5)


# ---------------------------------------------------------------------------
# Repairs that are made silently or with a note

def test_inward_body_is_flipped_with_a_note(tmp_path):
    """Only the inward body is reversed; its volume becomes the positive reference."""
    a, b = sphere(2), sphere(3, center=(3.0, 0.0, 0.0))
    points = np.concatenate([a.vertices, b.vertices])
    faces = np.concatenate([a.faces, b.faces[:, ::-1] + len(a.vertices)])
    loaded = load_surface(write_meshio(tmp_path / "inward.vtu", points, faces))
    assert loaded.notes == (f"body 1: normals pointed inward; flipped {len(b.faces)} elements",)
    reference = [volumes(m.vertices, m.faces)[0] for m in (a, b)]
    np.testing.assert_allclose(body_volumes(loaded.surface).volume, reference, rtol=ROUND_OFF)


def test_inward_triangle6_is_flipped_keeping_its_curvature():
    curved = curved_sphere6(1)
    inward = curved.elements[:, [0, 2, 1, 5, 4, 3]]
    loaded = load_surface((curved.nodes, inward))
    assert len(loaded.notes) == 1
    assert abs(body_volumes(loaded.surface).volume[0] / body_volumes(curved).volume[0] - 1) <= ROUND_OFF


def test_duplicate_vertices_are_merged_silently(tmp_path):
    """A triangle soup (STL, or arrays jittered by 1e-12 < 1e-10 x diagonal) is one closed body."""
    mesh = sphere(3)
    stl = load_surface(write_trimesh(tmp_path / "soup.stl", *soup(mesh)))
    points, cells = soup(mesh)
    jitter = np.random.default_rng(0).uniform(-1e-12, 1e-12, points.shape)
    arrays = load_surface((points + jitter, cells))
    for loaded in (stl, arrays):
        assert loaded.notes == ()
        assert np.unique(loaded.surface.elements[:, :3]).size == len(mesh.vertices)
    # a gap of 1e-6 x diagonal is a real gap, not a duplicate: the soup stays open
    coarse = np.random.default_rng(1).uniform(-1e-6, 1e-6, points.shape)
    expect_error((points + coarse, cells), "surface not closed", "close the holes",
                 np.arange(len(cells)))


# ---------------------------------------------------------------------------
# Defects: one-line errors naming file, defect, elements and fix

def test_open_surface(tmp_path):
    """The reported elements are the neighbours of the removed face (trimesh adjacency)."""
    mesh = sphere(3)
    neighbours = mesh.face_adjacency[(mesh.face_adjacency == 0).any(axis=1)].max(axis=1)
    path = write_trimesh(tmp_path / "open.stl", mesh.vertices, mesh.faces[1:])
    message = expect_error(path, "surface not closed (3 boundary edge(s)", "close the holes",
                           neighbours - 1)
    assert "shared by more than two" not in message and "non-manifold" not in message


def test_edge_shared_by_four_elements(tmp_path):
    """Two closed tetrahedra glued along one edge: that edge has four elements.

    Reported as non-manifold, not as holes (no edge is open), and not as
    intersecting bodies (the tetrahedra lie in y, z >= 0 and y, z <= 0).
    """
    tet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                          [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    points = np.concatenate([tet.vertices, [[0, -1, 0], [0, 0, -1]]])
    second = np.array([[0, 4, 1], [0, 1, 5], [0, 5, 4], [1, 4, 5]])  # shares edge 0-1
    faces = np.concatenate([tet.faces, second])
    assert (volumes(points, faces[:4]) > 0).all() and (volumes(points, faces[4:]) > 0).all()
    path = write_trimesh(tmp_path / "glued.obj", points, faces)
    message = expect_error(path, "non-manifold surface (1 edge(s) shared by more than two elements)",
                           "separate the surfaces so that every edge belongs to exactly two elements",
                           [0, 1, 4, 5])
    assert "not closed" not in message and "holes" not in message


def test_spheres_touching_at_one_node():
    """Two closed spheres sharing one vertex are one vertex-connected but two edge-connected sheets."""
    a = sphere(1)  # b: a reflected through a's vertex 0 (determinant -1, so faces reversed)
    b = trimesh.Trimesh(2 * a.vertices[0] - a.vertices, a.faces[:, ::-1], process=False)
    points = np.concatenate([a.vertices, b.vertices[1:]])
    remap = np.r_[0, np.arange(1, len(b.vertices)) + len(a.vertices) - 1]
    faces = np.concatenate([a.faces, remap[b.faces]])
    at_node = np.flatnonzero((faces == 0).any(axis=1))
    expect_error((points, faces), "touching at a single node", "share no node", at_node)


def test_inconsistent_orientation(tmp_path):
    mesh = sphere(3)
    faces = mesh.faces.copy()
    faces[[17, 400]] = faces[[17, 400], ::-1]
    path = write_trimesh(tmp_path / "mixed.off", mesh.vertices, faces)
    expect_error(path, "inconsistent orientation", "reverse the node order", [17, 400])


def test_non_orientable_surface():
    """The 6-vertex real projective plane: closed, manifold, and no consistent orientation."""
    faces = np.array([[1, 2, 3], [1, 3, 4], [1, 4, 5], [1, 5, 6], [1, 6, 2],
                      [2, 3, 5], [3, 4, 6], [4, 5, 2], [5, 6, 3], [6, 2, 4]]) - 1
    points = np.random.default_rng(2).normal(size=(6, 3))
    expect_error((points, faces), "non-orientable", "orientable", np.arange(10))


def test_zero_area_element(tmp_path):
    """A sliver through an edge midpoint has exactly zero area."""
    mesh = sphere(2)
    a, b, _ = mesh.faces[0]
    points = np.concatenate([mesh.vertices, [0.5 * (mesh.vertices[a] + mesh.vertices[b])]])
    faces = np.concatenate([mesh.faces, [[a, len(points) - 1, b]]])
    path = write_meshio(tmp_path / "sliver.ply", points, faces)
    expect_error(path, "degenerate elements", "remove or repair", [len(faces) - 1])


def test_repeated_node_after_merging():
    """Two corners 1e-13 apart merge into one node and the element degenerates."""
    mesh = sphere(2)
    points = np.concatenate([mesh.vertices, mesh.vertices[:1] + 1e-13])
    faces = mesh.faces.copy()
    victim = np.flatnonzero((faces != 0).all(axis=1))[0]
    faces[victim, 0] = 0
    faces[victim, 1] = len(points) - 1
    expect_error((points, faces), "degenerate elements", "remove or repair", [victim])


def test_duplicate_elements(tmp_path):
    """A repeated face, even with reversed order, is a duplicate; both copies are named."""
    mesh = sphere(2)
    faces = np.concatenate([mesh.faces, mesh.faces[7:8, ::-1]])
    path = write_trimesh(tmp_path / "twice.obj", mesh.vertices, faces)
    expect_error(path, "duplicate elements", "delete the repeated copies", [7, len(faces) - 1])


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_coordinates(tmp_path, bad):
    mesh = sphere(2)
    points = mesh.vertices.copy()
    points[5, 1] = bad
    path = write_meshio(tmp_path / "nan.vtu", points, mesh.faces)
    expect_error(path, "NaN or infinite", "fix or remove",
                 np.flatnonzero((mesh.faces == 5).any(axis=1)))


def test_unused_non_finite_node_is_ignored():
    mesh = sphere(2)
    loaded = load_surface((np.concatenate([mesh.vertices, [[np.nan] * 3]]), mesh.faces))
    assert np.isfinite(loaded.surface.nodes).all()


def test_non_conforming_edge_nodes():
    """Two 6-node neighbours with their own copies of one mid-edge node, 1e-3 apart."""
    curved = curved_sphere6(1)
    elements = curved.elements.copy()
    nodes = np.concatenate([curved.nodes, curved.nodes[elements[0, 3]][None] * 1.001])
    elements[0, 3] = len(nodes) - 1
    a, b = elements[0, :2]
    neighbour = [e for e in range(1, len(elements)) if {a, b} <= set(elements[e, :3])]
    expect_error((nodes, elements), "different edge nodes", "share their mid-edge node",
                 [0] + neighbour)


@pytest.mark.parametrize("content", ["", "solid nothing\nendsolid nothing\n", "not a mesh \x00\x01"])
def test_empty_or_garbage_file(tmp_path, content):
    path = tmp_path / "bad.stl"
    path.write_text(content)
    expect_error(str(path), "empty or unreadable file", "give a ")


def test_missing_file_and_unknown_format(tmp_path):
    expect_error(str(tmp_path / "nowhere.stl"), "empty or unreadable file: no such file", "check the path")
    path = tmp_path / "points.unknownformat"
    path.write_text("1 2 3\n")
    expect_error(str(path), "empty or unreadable file", "meshio or trimesh can read")


def test_cells_other_than_triangles(tmp_path):
    box = trimesh.creation.box()
    lines_only = write_meshio(tmp_path / "lines.msh", box.vertices, box.edges_unique, "line", "gmsh22")
    expect_error(lines_only, "no triangle cells", "triangles")
    quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    expect_error(write_meshio(tmp_path / "quads.vtu", box.vertices, quads, "quad"),
                 "6 'quad' cell(s)", "triangulate the surface")
    tets = np.array([[0, 1, 2, 4]])
    expect_error(write_meshio(tmp_path / "tet.vtk", box.vertices, tets, "tetra"),
                 "volume cell(s)", "boundary surface")
    curved = curved_sphere6(1)
    mixed = meshio.Mesh(curved.nodes, [("triangle", curved.elements[:2, :3]),
                                       ("triangle6", curved.elements[2:])])
    meshio.write(str(tmp_path / "mixed.vtu"), mixed)
    expect_error(str(tmp_path / "mixed.vtu"), "mixes 2 3-node and 78 6-node triangles", "one order")


def test_gmsh_point_and_line_cells_are_ignored(tmp_path):
    mesh = sphere(2)
    both = meshio.Mesh(mesh.vertices, [("vertex", np.array([[0]])), ("line", mesh.edges_unique[:5]),
                                       ("triangle", mesh.faces)])
    meshio.write(str(tmp_path / "tagged.msh"), both, file_format="gmsh22")
    assert load_surface(str(tmp_path / "tagged.msh")).surface.n_elements == len(mesh.faces)


def test_bad_arrays():
    mesh = sphere(1)
    expect_error((mesh.vertices[:, :2], mesh.faces), "wrong shape", "points (n, 3)")
    expect_error((mesh.vertices, mesh.faces.astype(float)), "cells has dtype float64", "pass cells as integers")
    expect_error((mesh.vertices + 1j, mesh.faces), "points has complex dtype", "pass real points")
    expect_error(([[0.0, 0.0, 0.0], [1.0, 0.0]], mesh.faces), "points is a ragged", "rectangular array")
    faces = mesh.faces.copy()
    faces[3, 1] = len(mesh.vertices)
    expect_error((mesh.vertices, faces), "node index out of range", "existing node", [3])
    with pytest.raises(TypeError, match="load_surface takes"):
        load_surface(42)
    assert issubclass(MeshError, ValueError)


# ---------------------------------------------------------------------------
# Bodies that overlap

def two_body_source(a: trimesh.Trimesh, b: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    return (np.concatenate([a.vertices, b.vertices]),
            np.concatenate([a.faces, b.faces + len(a.vertices)]))


def test_overlapping_spheres():
    """Unit spheres 1.5 apart cross along a circle; only elements near it are named."""
    a, b = sphere(3), sphere(3, center=(1.5, 0.1, 0.05))
    message = expect_error(two_body_source(a, b), "bodies 0 and 1 intersect", "move the bodies apart")
    count = int(message.split(" in ")[1].split()[0])
    assert 0 < count < 0.2 * 2 * len(a.faces)


def test_sphere_inside_sphere():
    small, big = sphere(2, 0.3, (0.1, 0.2, 0.0)), sphere(3)
    expect_error(two_body_source(big, small), "body 1 lies inside body 0", "remove the inner body",
                 len(big.faces) + np.arange(len(small.faces)))
    expect_error(two_body_source(small, big), "body 0 lies inside body 1", "remove the inner body",
                 np.arange(len(small.faces)))


def test_crossing_boxes_without_a_vertex_inside():
    """A '+' of two boxes: no vertex or element centroid of one lies in the other, yet they cross."""
    long_x = trimesh.creation.box(extents=(4.0, 1.0, 1.0))
    long_y = trimesh.creation.box(extents=(1.0, 4.0, 1.2))
    for inner, outer in ((long_x, long_y), (long_y, long_x)):
        inside = outer.contains(np.concatenate([inner.vertices, inner.triangles_center]))
        assert not inside.any()
    expect_error(two_body_source(long_x, long_y), "bodies 0 and 1 intersect", "move the bodies apart")


def test_separate_bodies_with_overlapping_bounding_boxes():
    """Spheres 2.02 apart along the diagonal: bounding boxes overlap, surfaces do not."""
    a, b = sphere(3), sphere(3, center=np.full(3, 2.02 / np.sqrt(3)))
    assert load_surface(two_body_source(a, b)).surface.n_bodies == 2


def test_curved_elements_are_tested_as_curved():
    """Icosahedra 1.8 apart along a face normal: flat corners are apart, curved surfaces overlap.

    Flat: a plane separates them (each reaches its inradius 0.795 < 0.9).  Curved
    6-node (edge nodes on the unit sphere): the middle sub-triangle of each
    face reaches 0.934 > 0.9, and the spheres themselves overlap (1.8 < 2).
    """
    ico = trimesh.creation.icosahedron()
    normal = ico.face_normals[0]
    assert (ico.vertices @ normal).max() < 0.9 < 1.8 - (ico.vertices @ normal).max()
    assert load_surface(two_body_source(ico, trimesh.Trimesh(ico.vertices + 1.8 * normal, ico.faces))
                        ).surface.n_bodies == 2
    curved = curved_sphere6(0)
    both = concatenate([curved, curved.translated(1.8 * normal)])
    expect_error((both.nodes, both.elements), "bodies 0 and 1 intersect", "move the bodies apart")


@pytest.mark.parametrize("shift, intersect", [(1.5, True), (2.02, False)])
def test_intersection_check_is_fast(shift, intersect, capsys):
    """Two 5120-element spheres with overlapping bounding boxes load in well under 5 s."""
    a, b = sphere(4), sphere(4, center=np.full(3, shift / np.sqrt(3)))
    source = two_body_source(a, b)
    start = time.perf_counter()
    try:
        load_surface(source)
        crossed = False
    except MeshError:
        crossed = True
    elapsed = time.perf_counter() - start
    with capsys.disabled():
        print(f"\nload + intersection check, 2 x 5120 elements, shift {shift}: {elapsed:.3f} s")
    assert crossed == intersect
    assert elapsed < 5.0


# ---------------------------------------------------------------------------
# Output

def test_write_vtu_round_trip(tmp_path):
    """triangle6 cells, the fields and 'body' read back exactly; nothing else left in the folder."""
    curved = curved_sphere6(1)
    two = concatenate([curved, curved.translated([3.0, 0.0, 0.0])])
    rng = np.random.default_rng(3)
    fields = {"traction_Ux": rng.normal(size=(two.n_elements, 3)),
              "pressure": rng.normal(size=two.n_elements)}
    path = tmp_path / "traction.vtu"
    write_vtu(path, two, fields)
    assert os.listdir(tmp_path) == ["traction.vtu"]
    back = meshio.read(path)
    assert [c.type for c in back.cells] == ["triangle6"]
    np.testing.assert_array_equal(back.cells[0].data, two.elements)
    np.testing.assert_array_equal(back.points, two.nodes)
    for key, value in fields.items():
        np.testing.assert_array_equal(back.cell_data[key][0], value)
    np.testing.assert_array_equal(back.cell_data["body"][0], two.body)
    loaded = load_surface(str(path)).surface
    np.testing.assert_allclose(body_volumes(loaded).volume, body_volumes(two).volume, rtol=ROUND_OFF)


def test_write_vtu_is_atomic(tmp_path, monkeypatch):
    """A failed write leaves the previous file untouched and no temporary file behind."""
    surface = from_triangles(sphere(1).vertices, sphere(1).faces)
    path = tmp_path / "out.vtu"
    write_vtu(path, surface, {"a": np.zeros(surface.n_elements)})
    before = path.read_bytes()

    def broken_write(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(meshio, "write", broken_write)
    with pytest.raises(OSError, match="disk full"):
        write_vtu(path, surface, {"a": np.ones(surface.n_elements)})
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["out.vtu"]


def test_write_vtu_rejects_bad_fields(tmp_path):
    surface = from_triangles(sphere(1).vertices, sphere(1).faces)
    m = surface.n_elements
    with pytest.raises(ValueError, match=r"must have shape \(80,\) or \(80, 3\)"):
        write_vtu(tmp_path / "x.vtu", surface, {"a": np.zeros((m, 2))})
    with pytest.raises(ValueError, match="reserved"):
        write_vtu(tmp_path / "x.vtu", surface, {"body": np.zeros(m)})
    with pytest.raises(ValueError, match="must end in .vtu"):
        write_vtu(tmp_path / "x.vtk", surface, {})
    assert os.listdir(tmp_path) == []


def test_atomic_path_permissions_and_cleanup(tmp_path):
    """The file gets 0o666 & ~umask like open(); a failing writer leaves neither the target nor the
    temporary file; a missing folder is refused before anything is written."""
    target = tmp_path / "out.txt"
    previous = os.umask(0o027)
    try:
        with atomic_path(target) as temporary:
            assert temporary.parent == tmp_path and temporary.suffix == ".txt"
            temporary.write_text("whole")
    finally:
        os.umask(previous)
    assert target.read_text() == "whole"
    assert target.stat().st_mode & 0o777 == 0o640
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as temporary:
            temporary.write_text("partial")
            raise KeyboardInterrupt
    assert target.read_text() == "whole" and os.listdir(tmp_path) == ["out.txt"]
    with pytest.raises(FileNotFoundError, match="folder .* does not exist"):
        with atomic_path(tmp_path / "missing" / "out.txt"):
            pass


# ---------------------------------------------------------------------------
# flat input: the facets' own error, and the curved fit (bem.geometry.curved_fit)

def _resistance_error(path, exact: np.ndarray, curve: bool) -> tuple[np.ndarray, object]:
    import bem
    sol = bem.resistance(str(path), curve=curve)
    return np.diag(sol.resistance) / np.diag(exact) - 1, sol.diagnostics


def test_curved_fit_of_flat_spheres_and_spheroids(tmp_path):
    """STL spheres (trimesh icospheres, 320 and 1280 facets) and a 1:1:2 spheroid (meshes.ellipsoid,
    flat, 300 and 1200 elements) against the exact resistance.  Measured, flat -> fit: sphere drag
    1.30e-2 -> 2.9e-4 and 3.32e-3 -> 1.9e-5 (the fit's order 4.0 in h against 2 for the facets),
    rotation 9.98e-3 -> 9.7e-5 at 1280; spheroid (worst translation entry) 1.48e-2 -> 8.0e-4 and
    3.79e-3 -> 5.9e-5 (order 3.8)."""
    import meshes
    from bem.mesh_io import write
    from validation.references import ellipsoid_resistance
    drag = {}
    for subdivisions in (2, 3):
        path = tmp_path / f"sphere{subdivisions}.stl"
        sphere(subdivisions).export(path)
        flat, _ = _resistance_error(path, ellipsoid_resistance((1, 1, 1)), False)
        fit, diagnostics = _resistance_error(path, ellipsoid_resistance((1, 1, 1)), True)
        assert diagnostics.success and diagnostics.facet_error is None  # the fit is curved
        drag[subdivisions] = (abs(flat[0]), abs(fit[0]), abs(fit[3]))
    assert drag[3][0] > 3e-3  # what the facets alone give
    assert drag[3][1] < 1e-4 and drag[3][2] < 2e-4  # the aim: the 1280-facet sphere's drag to 1e-4
    assert np.log2(drag[2][1] / drag[3][1]) > 3.5 and np.log2(drag[2][0] / drag[3][0]) < 2.1
    axes = (1.0, 1.0, 2.0)
    worst = {}
    for n in (300, 1200):
        path = tmp_path / f"spheroid{n}.stl"
        write(meshes.ellipsoid(axes, n, curved=False), str(path))
        flat, _ = _resistance_error(path, ellipsoid_resistance(axes), False)
        fit, _ = _resistance_error(path, ellipsoid_resistance(axes), True)
        worst[n] = (np.abs(flat[:3]).max(), np.abs(fit[:3]).max())
    assert worst[1200][1] < 1e-4 < 3e-3 < worst[1200][0]
    assert worst[300][1] / worst[1200][1] > 10.0  # h halved at order 3.8: measured 13.6


def test_facet_error_says_the_geometry_bounds_a_flat_mesh(tmp_path):
    """On flat icospheres the drag error is 0.39-0.42 of the facet error and the rotation's
    1.17-1.23 (80, 320 and 1280 facets; the spheroid above 0.40-0.41 and 1.22-1.24): the facet
    error is the error's size, 13 times the solver's own largest indicator (the interior velocity
    error) at 80 and 320 facets, and the diagnostics say so."""
    from validation.references import ellipsoid_resistance
    for subdivisions in (1, 2):
        path = tmp_path / f"sphere{subdivisions}.stl"
        sphere(subdivisions).export(path)
        error, diagnostics = _resistance_error(path, ellipsoid_resistance((1, 1, 1)), False)
        assert diagnostics.geometry_bound
        assert 0.35 < abs(error[0]) / diagnostics.facet_error < 0.45
        assert 1.1 < abs(error[3]) / diagnostics.facet_error < 1.3
        assert diagnostics.facet_error > 5 * diagnostics.interior_velocity_error
    import bem
    assert "the facets, not the solver, bound the error" in repr(bem.resistance(str(path)))


def test_curved_fit_refuses_curved_input_and_sharp_edges():
    """A fit of curved elements or of a box (facets at 90 deg) would change the body: refused, and
    the facet error is not defined there."""
    from bem.geometry import curved_fit, facet_error
    with pytest.raises(MeshError, match="curved 6-node elements already"):
        curved_fit(curved_sphere6(1))
    box = trimesh.creation.box()
    flat_box = from_triangles(box.vertices, box.faces)
    with pytest.raises(MeshError, match="sharp edges: facets meet at up to 90 deg"):
        curved_fit(flat_box)
    assert facet_error(flat_box) is None and facet_error(curved_sphere6(1)) is None
    # on a sphere the fitted edge nodes lie (3/8) alpha^4 inside, alpha half the edge's angle
    flat = from_triangles(sphere(3).vertices, sphere(3).faces)
    fit = curved_fit(flat)
    edge = fit.elements[:, 3:].ravel()
    a, b = flat.nodes[fit.elements[:, [0, 1, 2]]], flat.nodes[fit.elements[:, [1, 2, 0]]]
    alpha = 0.5 * np.arccos(np.clip(np.einsum("mkd,mkd->mk", a, b), -1, 1)).ravel()
    depth = 1 - np.linalg.norm(fit.nodes[edge], axis=1)
    assert np.abs(depth / (3 / 8 * alpha ** 4) - 1).max() < 1e-2  # measured 2.3e-3: the next order, alpha^2
