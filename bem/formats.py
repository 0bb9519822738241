"""The mesh file formats the project writes, by extension (read by ``bem mesh --help`` too).

Kept apart from :mod:`bem.mesh_io` (which reads and writes them through
meshio and trimesh) so that the command-line help can name them without
loading either library.
"""
from __future__ import annotations

import os
from pathlib import Path

CURVED_FORMATS = {".msh": "gmsh", ".vtu": "vtu", ".vtk": "vtk"}
"""meshio's format of each suffix that keeps curved 6-node ``triangle6`` cells and a "body" cell-data array."""
FLAT_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off"}
"""meshio's format of each suffix that holds flat 3-node triangles only, without cell data."""
BYTES_PER_ELEMENT = {".msh": 140, ".vtu": 120, ".vtk": 125, ".stl": 330, ".obj": 55, ".ply": 30, ".off": 55}
"""Upper bounds of a file's bytes per element, by extension (:func:`bem.mesh_io.write`): measured
132, 43, 116, 305, 47, 25 and 46 on a sphere of 20480 elements; the ``.vtu`` bound is its
uncompressed size (two nodes, six node numbers, offset, type and body an element), since meshio's
zlib compresses other coordinates less."""
SUPPORTED = tuple(CURVED_FORMATS) + tuple(FLAT_FORMATS)
"""Extensions :func:`bem.mesh_io.write` writes (and a folder of frames may hold); any format
meshio or trimesh reads is accepted by :func:`bem.mesh_io.load_surface`."""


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
