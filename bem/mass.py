"""Mass properties of a uniform-density body from its surface alone.

Divergence theorem on the same quadratic elements the flow is solved on
(bem/DESIGN.md section 3): for a closed surface with outward normal n,

    int_V x_i x_j dV = (1/5) int_S x_i x_j (x . n) dS

since div(x_i x_j x) = 5 x_i x_j (volume and centroid by the same theorem in
:func:`bem.geometry.body_volumes`).  With ``n dS = x_s x x_t ds dt`` the
integrands are polynomials in (s, t) of degree 8 at most, so the degree-8
rule makes every moment exact to round-off (cf. Eberly, "Polyhedral mass
properties", 2002, for the flat case).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bem.geometry import Surface, body_samples, frame_volumes


@dataclass(frozen=True)
class MassProperties:
    """Uniform density ``rho`` over all bodies of a surface.

    volume : total volume; body_volume : (K,) per body.
    mass : ``rho * volume``.
    centroid : (3,) centre of mass; body_centroid : (K, 3).
    inertia : (3, 3) inertia tensor about the centre of mass,
        ``rho int (|r|^2 I - r r^T) dV``, r from the centre of mass.
    body_second_moment : (K, 3, 3) ``rho int (x - x_k)(x - x_k)^T dV`` of
        each body about its own centroid ``x_k``.
    """

    volume: float
    body_volume: np.ndarray
    mass: float
    centroid: np.ndarray
    body_centroid: np.ndarray
    inertia: np.ndarray
    body_second_moment: np.ndarray


def mass_properties(surface: Surface, density: float = 1.0) -> MassProperties:
    """Volume and centroid per body as :func:`bem.geometry.body_volumes` gives them, second moments
    here, all from one sampling (:func:`bem.geometry.body_samples`).

    Each body's moments are integrated about its own node mean
    (:func:`bem.geometry.body_frames`) and moved to the centroids by the
    parallel-axis theorem, so nothing depends on where the bodies sit.
    """
    smp, offset = body_samples(surface)
    vol, arm = frame_volumes(smp, surface.body, surface.n_bodies)  # arm: centroid from the body's node mean
    x = smp.points
    xn = np.einsum("mqd,mqd->mq", x, smp.normals) * smp.weights  # (x . n) dS
    second = np.zeros((surface.n_bodies, 3, 3))
    for k in range(surface.n_bodies):  # a (3, P) (P, 3) product per body
        on = surface.body == k
        points = x[on].reshape(-1, 3)
        second[k] = (points * xn[on].reshape(-1, 1)).T @ points / 5.0
    body_second = density * (second - vol[:, None, None] * np.einsum("ki,kj->kij", arm, arm))
    body_centroid = offset + arm
    total = float(vol.sum())
    centroid = (vol[:, None] * body_centroid).sum(axis=0) / total
    r = body_centroid - centroid
    about_g = body_second.sum(axis=0) + density * np.einsum("k,ki,kj->ij", vol, r, r)
    inertia = np.trace(about_g) * np.eye(3) - about_g
    return MassProperties(total, vol, density * total, centroid, body_centroid, inertia, body_second)
