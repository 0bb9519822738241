"""Surface meshes in and out: reading (with checks), writing, and the file formats.

:func:`load_surface` turns a mesh file, a ``trimesh.Trimesh``, a
``meshio.Mesh`` or ``(points, cells)`` arrays into a checked
:class:`bem.geometry.Surface` (:func:`bem.mesh_checks.check_surface`):
closed, consistently and outwardly oriented bodies that do not overlap.
3-node triangles become 6-node elements with straight edges
(:func:`bem.geometry.from_triangles`); 6-node (``triangle6``) input keeps its
curved edge nodes.  Every defect raises :class:`MeshError` with a one-line
message ``<name>: <defect> in <count> element(s) (e.g. i, j, ...): <fix>``;
element indices are 0-based positions among the triangle cells of the
input, in input order (point and line cells that Gmsh writes are skipped and
not counted).

:func:`write` writes a surface in any format of :data:`bem.formats.SUPPORTED`;
:func:`write_vtu` writes per-element fields on the surface as a ``.vtu`` file
for ParaView.  Both write atomically (:func:`bem.atomic.atomic_path`), and a
``.vtu`` with its field data (:func:`write_vtu_mesh`: the viscosity, the
centre, a velocity, ..., as ParaView and ``meshio.read(path).field_data`` read them).
"""
from __future__ import annotations

import contextlib
import io
import os
import shutil
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np
import trimesh

from bem.atomic import atomic_path, unfinished
from bem.formats import BYTES_PER_ELEMENT, FLAT_FORMATS, format_for
from bem.geometry import MeshError, Surface, mesh_error, real_array
from bem.linalg import check_fits
from bem.mesh_checks import check_surface

@dataclass(frozen=True)
class LoadedSurface:
    """A checked surface and what loading it changed.

    Attributes
    ----------
    surface : Surface
        Closed, outward-oriented, non-overlapping bodies.
    name : str
        The file path, or ``"<trimesh.Trimesh>"``, ``"<meshio.Mesh>"``,
        ``"<arrays>"`` (or the name the caller gave).
    notes : tuple of str
        One line per repair made, e.g.
        ``"body 1: normals pointed inward; flipped 1280 elements"``.
    """

    surface: Surface
    name: str
    notes: tuple[str, ...]


# ---------------------------------------------------------------------------
# Reading: every source becomes (points (n, 3) float, cells (m, 3|6) int, name)

def _cells_from_meshio(mesh: meshio.Mesh, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Triangle or triangle6 cells of a meshio mesh; point and line cells are skipped."""
    blocks = {"triangle": [], "triangle6": []}
    for block in mesh.cells:
        if block.type in blocks:
            blocks[block.type].append(np.asarray(block.data))
        elif block.dim == 2:
            raise mesh_error(name, f"{len(block.data)} '{block.type}' cell(s), only triangles are supported",
                             "triangulate the surface (3-node or 6-node triangles)")
        elif block.dim == 3:
            raise mesh_error(name, f"{len(block.data)} volume cell(s) of type '{block.type}'",
                             "export only the boundary surface as triangles")
    n3 = sum(len(b) for b in blocks["triangle"])
    n6 = sum(len(b) for b in blocks["triangle6"])
    if n3 and n6:
        raise mesh_error(name, f"mixes {n3} 3-node and {n6} 6-node triangles",
                         "export all elements with one order (all 'triangle' or all 'triangle6')")
    kind = "triangle6" if n6 else "triangle"
    if not blocks[kind]:
        raise mesh_error(name, "empty or unreadable file: no triangle cells",
                         "give a closed surface mesh made of triangles")
    return np.asarray(mesh.points, dtype=np.float64), np.concatenate(blocks[kind])


def _read_file(path: str) -> tuple[np.ndarray, np.ndarray]:
    """meshio first (it reads triangle6 and Gmsh), trimesh for the formats it lacks."""
    if not os.path.isfile(path):
        reason = "not a regular file" if os.path.exists(path) else "no such file"
        raise mesh_error(path, f"empty or unreadable file: {reason}", "check the path")
    with _quiet() as chatter:
        try:
            mesh = meshio.read(path)
        except (Exception, SystemExit) as meshio_failure:  # meshio calls sys.exit on some files
            failure, said = meshio_failure, chatter.getvalue()
        else:
            return _cells_from_meshio(mesh, path)
        try:  # any meshio failure: try the other reader
            return _arrays_from_trimesh(trimesh.load(path, force="mesh", process=False), path)
        except MeshError:
            raise
        except (Exception, SystemExit):
            pass
    said = "; ".join(line.removeprefix("Error:").strip() for line in said.splitlines() if line.strip())
    reason = (" ".join(str(failure).split()) if isinstance(failure, Exception) else "") or said \
        or type(failure).__name__
    raise mesh_error(path, f"empty or unreadable file ({reason[:120]})",
                     "give a surface mesh that meshio or trimesh can read "
                     "(STL, OBJ, PLY, OFF, VTU, VTK, MSH, ...)")


@contextlib.contextmanager
def _quiet() -> Iterator[io.StringIO]:
    """Silence the readers: what meshio prints (stdout, and stderr through ``rich``), trimesh's
    log records, Python warnings and numpy floating-point warnings (meshio's STL sniffing
    overflows a uint32 on ASCII files).  Yields the captured text; every failure becomes
    one :class:`MeshError` line instead."""
    chatter = io.StringIO()
    with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter), \
            warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield chatter


def _arrays_from_trimesh(mesh: trimesh.Trimesh, name: str) -> tuple[np.ndarray, np.ndarray]:
    faces = np.asarray(getattr(mesh, "faces", np.empty((0, 3))))
    if faces.size == 0:
        raise mesh_error(name, "empty or unreadable file: no triangles",
                         "give a closed surface mesh made of triangles")
    return np.asarray(mesh.vertices, dtype=np.float64), faces


def _read(source, name: str | None) -> tuple[np.ndarray, np.ndarray, str]:
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        points, cells = _read_file(path)
        return points, cells, name or path
    if isinstance(source, trimesh.Trimesh):
        name = name or "<trimesh.Trimesh>"
        return (*_arrays_from_trimesh(source, name), name)
    if isinstance(source, meshio.Mesh):
        name = name or "<meshio.Mesh>"
        return (*_cells_from_meshio(source, name), name)
    if isinstance(source, (tuple, list)) and len(source) == 2:
        name = name or "<arrays>"
        points = real_array(source[0], np.float64, "points", name)
        cells = real_array(source[1], np.int64, "cells", name)
        if points.ndim != 2 or points.shape[1] != 3 or cells.ndim != 2 or cells.shape[1] not in (3, 6):
            raise mesh_error(name, f"points {points.shape} and cells {cells.shape} have the wrong shape",
                             "pass points (n, 3) and triangles (m, 3) or (m, 6)")
        if cells.shape[0] == 0:
            raise mesh_error(name, "empty mesh: no triangles", "pass at least one closed surface")
        return points, cells, name
    raise TypeError(f"load_surface takes a path, trimesh.Trimesh, meshio.Mesh or (points, cells), "
                    f"got {type(source).__name__}")


# ---------------------------------------------------------------------------
# Public entry points

def load_surface(source, name: str | None = None) -> LoadedSurface:
    """Read and check a closed surface mesh.

    Parameters
    ----------
    source : str, os.PathLike, trimesh.Trimesh, meshio.Mesh or (points, cells)
        A file meshio or trimesh reads (STL, OBJ, PLY, OFF, VTU, VTK, Gmsh
        MSH, ...), a mesh object, or arrays ``points (n, 3)`` and
        ``cells (m, 3)`` (flat triangles) or ``(m, 6)`` (``triangle6``).
        Corners counter-clockwise seen from outside; inward bodies are flipped.
    name : str, optional
        Name used in messages (default: the path, or the object's type).

    Returns
    -------
    LoadedSurface
        The surface, its name and notes on what was repaired.

    Raises
    ------
    MeshError
        One-line message on: unreadable or empty input, non-triangle cells,
        and every defect :func:`bem.mesh_checks.check_surface` finds (its
        Notes give the order of the checks).  Duplicate nodes are merged silently.
    """
    points, cells, name = _read(source, name)
    surface, notes = check_surface(points, cells, name)
    return LoadedSurface(surface, name, notes)


# ---------------------------------------------------------------------------
# Writing

def to_meshio(surface: Surface, flat: bool) -> meshio.Mesh:
    """The surface as a meshio mesh.

    ``flat=False``: all nodes, ``triangle6`` cells in Gmsh/VTK order, cell
    data ``"body"``.  ``flat=True``: only the corner nodes (renumbered in
    their original order) and ``triangle`` cells from corners 0, 1, 2.
    """
    if not flat:
        return meshio.Mesh(surface.nodes, [("triangle6", surface.elements)],
                           cell_data={"body": [surface.body]})
    corners = surface.elements[:, :3]
    used, renumbered = np.unique(corners, return_inverse=True)
    # int32: PLY has no 64-bit integers, and no surface mesh here needs them
    cells = renumbered.reshape(corners.shape).astype(np.int32)
    return meshio.Mesh(surface.nodes[used], [("triangle", cells)])


def file_size(n_elements: int, path: str | os.PathLike) -> int:
    """Bytes that :func:`write` would write for ``n_elements`` elements at ``path`` at most (by its
    extension, :data:`bem.formats.BYTES_PER_ELEMENT`)."""
    format_for(path)
    return BYTES_PER_ELEMENT[Path(path).suffix.lower()] * n_elements


def check_file_fits(n_elements: int, path: str | os.PathLike, values_per_element: int = 0) -> None:
    """Refuse (:class:`bem.failures.ProblemTooLarge`) a file of :func:`write`, or of :func:`write_vtu`
    with ``values_per_element`` field values an element (8 bytes each), that would not fit on the
    disk of ``path``'s folder (:func:`file_size`, :func:`bem.linalg.check_fits`)."""
    values = f" with {values_per_element} values each" if values_per_element else ""
    check_fits(f"{n_elements} elements{values} for '{os.fspath(path)}'", 0.0,
               lambda fraction: f"use a coarser mesh (at most about {int(fraction * n_elements)} elements)",
               disk=file_size(n_elements, path) + 8 * values_per_element * n_elements, folder=Path(path).parent)


_GRID = b"<UnstructuredGrid>"


def write_vtu_mesh(path: str | os.PathLike, mesh: meshio.Mesh, field_data: dict[str, object] | None = None) -> None:
    """Write ``mesh`` to the ``.vtu`` file ``path`` atomically, with ``field_data`` (name -> a number
    or an array of them, stored flat as float64) as the file's VTK field data.

    meshio's VTU writer drops a mesh's field data (its reader reads it): the ``<FieldData>``
    element, ASCII arrays, goes into the file meshio wrote, streamed into the final temporary
    (a moment with two copies of the file in its folder).
    """
    with atomic_path(path) as temporary:
        if not field_data:
            meshio.write(temporary, mesh, file_format="vtu")
            return
        draft = temporary.with_name(f"{temporary.name}.draft.vtu")
        with unfinished(draft):
            try:
                meshio.write(draft, mesh, file_format="vtu")
                arrays = "".join(
                    f'<DataArray type="Float64" Name="{name}" NumberOfTuples="1" NumberOfComponents="{values.size}" '
                    f'format="ascii">{" ".join(repr(float(v)) for v in values)}</DataArray>'
                    for name, values in ((n, np.ravel(np.asarray(v, dtype=np.float64))) for n, v in field_data.items()))
                with open(draft, "rb") as source, open(temporary, "wb") as target:
                    head = source.read(1 << 16)
                    at = head.find(_GRID)
                    if at < 0:
                        raise ValueError(f"{os.fspath(path)}: no {_GRID.decode()} in the file meshio wrote")
                    at += len(_GRID)
                    target.write(head[:at] + f"<FieldData>{arrays}</FieldData>".encode())
                    source.seek(at)
                    shutil.copyfileobj(source, target)
            finally:
                draft.unlink(missing_ok=True)


def write(surface: Surface, path: str | os.PathLike, point_data: dict[str, np.ndarray] | None = None,
          field_data: dict[str, object] | None = None) -> None:
    """Write ``surface`` to ``path``, the format chosen by the extension.

    * ``.msh`` (Gmsh 4.1, meshio's default), ``.vtu``, ``.vtk``: the 6-node
      ``triangle6`` elements with every node, the body index as the cell
      data array ``"body"``, and ``point_data`` (name -> (n_nodes, ...) per node); a ``.vtu``
      also ``field_data`` (name -> numbers for the whole surface, :func:`write_vtu_mesh`).
    * ``.stl``, ``.obj``, ``.ply``, ``.off``: these hold flat triangles
      only, so each element is written as its three corners: the curvature
      (edge nodes), the body index, ``point_data`` and ``field_data`` are lost.

    Atomic (:func:`bem.atomic.atomic_path`): a failed write leaves no
    partial file and an existing file is either kept or replaced whole.

    Raises
    ------
    ValueError
        For an extension not in :data:`bem.formats.SUPPORTED`.
    ProblemTooLarge
        If the file would not fit on its disk (:func:`check_file_fits`), before anything is written.
    OSError
        If the folder does not exist or is not writable.
    """
    fmt = format_for(path)
    flat = Path(path).suffix.lower() in FLAT_FORMATS
    check_file_fits(surface.n_elements, path, 0 if flat or not point_data else 6 * len(point_data))
    mesh = to_meshio(surface, flat=flat)
    if point_data and not flat:
        mesh.point_data = {name: np.asarray(value, float) for name, value in point_data.items()}
    if fmt == "vtu":
        write_vtu_mesh(path, mesh, field_data)
        return
    with atomic_path(path) as temporary:
        meshio.write(temporary, mesh, file_format=fmt)


def write_vtu(path: str | os.PathLike, surface: Surface, cell_data: dict[str, np.ndarray],
              field_data: dict[str, object] | None = None) -> None:
    """Write ``surface`` with per-element fields as a ``.vtu`` (``triangle6`` cells).

    Parameters
    ----------
    path : str or os.PathLike
        Destination, must end in ``.vtu``; written atomically
        (:func:`bem.atomic.atomic_path`), so a reader never sees a partial file.
    surface : Surface
    cell_data : dict of str to array
        Per-element fields, shape ``(m,)`` or ``(m, 3)``, e.g. the traction
        per unit generalised velocity.  The body index is added as ``"body"``.
    field_data : dict of str to float or array, optional
        Numbers of the whole surface (the viscosity, the centre, ...): :func:`write_vtu_mesh`.

    Raises ProblemTooLarge if the file would not fit on its disk (:func:`check_file_fits`), before
    anything is written.
    """
    if not os.fspath(path).endswith(".vtu"):
        raise ValueError(f"write_vtu writes VTK XML unstructured grids: {os.fspath(path)!r} must end in .vtu")
    m = surface.n_elements
    mesh = to_meshio(surface, flat=False)
    for key, value in cell_data.items():
        value = np.asarray(value, dtype=np.float64)
        if key == "body":
            raise ValueError("cell_data name 'body' is reserved for the body index")
        if value.shape not in ((m,), (m, 3)):
            raise ValueError(f"cell_data[{key!r}] must have shape ({m},) or ({m}, 3), got {value.shape}")
        mesh.cell_data[key] = [value]
    check_file_fits(m, path, sum(np.asarray(value).size for value in cell_data.values()) // max(m, 1))
    write_vtu_mesh(path, mesh, field_data)
