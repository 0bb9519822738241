"""Writing surfaces to mesh files with meshio, atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import meshio
import numpy as np

from bem.geometry import Surface

# extension -> meshio format; these keep the 6-node ``triangle6`` cells and a
# "body" cell-data array
CURVED_FORMATS = {".msh": "gmsh", ".vtu": "vtu", ".vtk": "vtk"}
# extension -> meshio format; flat triangles only, no cell data
FLAT_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off"}
SUPPORTED = tuple(CURVED_FORMATS) + tuple(FLAT_FORMATS)


def format_for(path: str | os.PathLike) -> str:
    """The meshio format name for ``path``'s extension; ValueError if unsupported.

    Single meshes only: an ``.xdmf`` time series of a moving swimmer is
    read by :func:`bem.timeseries.read_frames` (node displacements per
    step), not written here.
    """
    ext = Path(path).suffix.lower()
    fmt = CURVED_FORMATS.get(ext) or FLAT_FORMATS.get(ext)
    if fmt is None:
        raise ValueError(f"cannot write '{path}': extension '{ext}' is not one of "
                         f"{', '.join(SUPPORTED)}")
    return fmt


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


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write(surface: Surface, path: str | os.PathLike) -> None:
    """Write ``surface`` to ``path``, the format chosen by the extension.

    * ``.msh`` (Gmsh 4.1, meshio's default), ``.vtu``, ``.vtk``: the 6-node
      ``triangle6`` elements with every node, and the body index as the cell
      data array ``"body"``.
    * ``.stl``, ``.obj``, ``.ply``, ``.off``: these hold flat triangles
      only, so each element is written as its three corners: the curvature
      (edge nodes) and the body index are lost.

    The file is written to a temporary file in the same folder and moved
    into place with ``os.replace``, so a failed write leaves no partial file
    and an existing file is either kept or replaced whole.

    Raises
    ------
    ValueError
        For an extension not in :data:`SUPPORTED`.
    OSError
        If the folder does not exist or is not writable.
    """
    path = Path(path)
    fmt = format_for(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write '{path}': folder '{path.parent}' does not exist")
    mesh = to_meshio(surface, flat=path.suffix.lower() in FLAT_FORMATS)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        meshio.write(tmp, mesh, file_format=fmt)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
