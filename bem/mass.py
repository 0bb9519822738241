"""Mass properties of a uniform-density body from its surface alone.

Divergence theorem on the same quadratic elements the flow is solved on
(DESIGN section 3): for a closed surface with outward normal n,

    int_V 1 dV     = (1/3) int_S x . n dS
    int_V x_i dV   = (1/4) int_S x_i (x . n) dS
    int_V x_i x_j dV = (1/5) int_S x_i x_j (x . n) dS

since div(x_i x_j x) = 5 x_i x_j.  With ``n dS = x_s x x_t ds dt`` the
integrands are polynomials in (s, t) of degree 8 at most, so the degree-8
rule makes all three exact to round-off (cf. Eberly, "Polyhedral mass
properties", 2002, for the flat case).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bem.geometry import Surface, sample
from bem.quadrature import gauss_triangle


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
    smp = sample(surface, gauss_triangle(8))
    x = smp.points
    xn = np.einsum("mqd,mqd->mq", x, smp.normals) * smp.weights  # (x . n) dS
    k = surface.n_bodies
    body = surface.body
    vol = np.bincount(body, xn.sum(axis=1) / 3.0, minlength=k)
    first_e = np.einsum("mq,mqd->md", xn, x) / 4.0
    second_e = np.einsum("mq,mqi,mqj->mij", xn, x, x) / 5.0
    first = np.zeros((k, 3))
    second = np.zeros((k, 3, 3))
    np.add.at(first, body, first_e)
    np.add.at(second, body, second_e)
    body_centroid = first / vol[:, None]
    body_second = density * (second - vol[:, None, None] * np.einsum("ki,kj->kij", body_centroid, body_centroid))
    total = float(vol.sum())
    centroid = first.sum(axis=0) / total
    about_g = density * (second.sum(axis=0) - total * np.outer(centroid, centroid))
    inertia = np.trace(about_g) * np.eye(3) - about_g
    return MassProperties(total, vol, density * total, centroid, body_centroid, inertia, body_second)
