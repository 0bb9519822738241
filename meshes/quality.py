"""Shape and size quality of a mesh's corner triangles."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bem.geometry import Surface


@dataclass(frozen=True)
class MeshQuality:
    """Quality of the corner triangles (nodes 0, 1, 2 of every element).

    Attributes
    ----------
    min_angle : float
        Smallest interior angle of any triangle, degrees (60 for equilateral).
    max_angle : float
        Largest interior angle of any triangle, degrees.
    edge_ratio : float
        Longest over shortest corner-to-corner edge in the whole mesh
        (size uniformity; 1 for a perfectly uniform mesh).
    worst_aspect : float
        Largest longest-over-shortest edge ratio within one triangle (shape).
    """

    min_angle: float
    max_angle: float
    edge_ratio: float
    worst_aspect: float


def mesh_quality(surface: Surface) -> MeshQuality:
    """Angles and edge-length ratios of the corner triangles of ``surface``."""
    x = surface.element_nodes()[:, :3]
    edge = x[:, [1, 2, 0]] - x                      # edge k runs from corner k to k+1
    length = np.linalg.norm(edge, axis=-1)          # (m, 3)
    # angle at corner k between the edges to corners k+1 and k-1
    a, b = edge, -edge[:, [2, 0, 1]]
    cos = np.einsum("mkd,mkd->mk", a, b) / (length * length[:, [2, 0, 1]])
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return MeshQuality(min_angle=float(angle.min()), max_angle=float(angle.max()),
                       edge_ratio=float(length.max() / length.min()),
                       worst_aspect=float((length.max(axis=1) / length.min(axis=1)).max()))
