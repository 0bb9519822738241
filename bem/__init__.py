"""stokes-bem: boundary element Stokes flow for rigid and deforming bodies.

Library entry points (bem/DESIGN.md section 6):

* :func:`resistance` - resistance matrix and tractions of rigid bodies.
* :func:`bem.flow.towed_flow` - velocity and pressure of the fluid around
  the towed bodies at any points; :func:`bem.flow.swimmer_flow` around a
  swimmer at one instant of its stroke.
* :class:`Swimmer` (with :class:`RigidPart`, :class:`DeformingPart`) and
  :func:`swim` - how a deforming dense body moves (:mod:`bem.swimming`); the
  paper's swimmers are built in :mod:`validation.paper_swimmers`.
* :func:`sweep` - the net motion over a grid of parameters on a Dask
  cluster (:mod:`bem.sweeps`).
"""
from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any, Union

# Nothing heavy is imported with the package (``bem --help`` stays fast): the names of _LAZY are
# imported on first use (PEP 562).  No module is named like a function it exports (``bem.swimming``
# holds ``swim``), so importing a module never replaces the function.
if TYPE_CHECKING:  # for annotations
    import meshio
    import numpy as np
    import trimesh

    from bem.flow import FlowField, SwimmerFlow, swimmer_flow, towed_flow
    from bem.geometry import Surface
    from bem.mesh_io import LoadedSurface, MeshError, load_surface
    from bem.sweeps import sweep
    from bem.swimmer import DeformingPart, RigidPart, Swimmer
    from bem.swimming import SwimResult, swim
    from bem.towed import TowedSolution

    MeshLike = Union[str, os.PathLike, trimesh.Trimesh, meshio.Mesh, tuple, Surface]

_LAZY = {"SwimResult": "bem.swimming", "swim": "bem.swimming", "sweep": "bem.sweeps",
         "FlowField": "bem.flow", "towed_flow": "bem.flow", "SwimmerFlow": "bem.flow", "swimmer_flow": "bem.flow",
         "Surface": "bem.geometry", "curved_fit": "bem.geometry",
         "LoadedSurface": "bem.mesh_io", "MeshError": "bem.mesh_io", "load_surface": "bem.mesh_io",
         "DeformingPart": "bem.swimmer", "RigidPart": "bem.swimmer", "Swimmer": "bem.swimmer",
         "TowedSolution": "bem.towed"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'bem' has no attribute {name!r}")


def resistance(mesh: MeshLike, viscosity: float = 1.0, center: np.ndarray | None = None,
               method: str = "auto", curve: bool = False) -> TowedSolution:
    """Resistance matrix and surface tractions of one or more rigid bodies.

    Parameters
    ----------
    mesh : a path to any surface mesh meshio or trimesh reads, a
        ``trimesh.Trimesh``, a ``meshio.Mesh``, ``(points, triangles)``
        arrays (3- or 6-node), or a :class:`bem.geometry.Surface` (used as
        given: a body with inward normals raises :class:`MeshError`).  Several
        closed components are several bodies.
    viscosity : dynamic viscosity mu (user's units).
    center : (3,) reference point for torques; default the volume centroid.
    method : "auto" (dense up to :data:`bem.hmatrix.CROSSOVER_ELEMENTS` elements, the
        hierarchical matrix above), "dense", "hmatrix", "lu" or "gmres"
        (:func:`bem.towed.solve_towed`).
    curve : raise flat (3-node) input to curved 6-node elements on the smooth surface its vertex
        normals imply first (:func:`bem.geometry.curved_fit`; refused for curved input and for
        bodies with sharp edges).  Without it, ``diagnostics.facet_error`` says how far flat facets
        are from that surface.

    Returns
    -------
    TowedSolution with ``resistance`` (6x6, hydrodynamic (F, L) = -R V,
    order Ux Uy Uz Ox Oy Oz), ``grand_resistance`` (6K x 6K), ``traction``
    (N, 3, 6) and ``diagnostics``.  Fixes made while loading (inward
    normals flipped) are reported as warnings.
    """
    import warnings

    from bem.geometry import Surface, curved_fit
    from bem.mesh_io import load_surface
    from bem.towed import solve_towed

    if isinstance(mesh, Surface):
        surface = mesh
    else:
        loaded = load_surface(mesh)
        for note in loaded.notes:
            warnings.warn(f"{loaded.name}: {note}", stacklevel=2)
        surface = loaded.surface
    if curve:
        surface = curved_fit(surface)
    return solve_towed(surface, viscosity=viscosity, center=center, method=method)


__all__ = ["resistance", "towed_flow", "swimmer_flow", "FlowField", "SwimmerFlow", "Surface", "curved_fit",
           "TowedSolution", "MeshError", "LoadedSurface", "load_surface", "Swimmer", "RigidPart", "DeformingPart",
           "SwimResult", "swim", "sweep"]
