"""Quadrature rules on the reference triangle ``s, t >= 0, s + t <= 1``.

All rules integrate over the reference triangle, whose area is 1/2: the
weights of every rule sum to 1/2.  Three families serve the three regimes of
the boundary integral (DESIGN section 2):

* :func:`radon7` - the symmetric 7-point rule of degree 5 (Radon 1948;
  Stroud, *Approximate Calculation of Multiple Integrals*, 1971, rule T2 5-1)
  for far elements and for the leaves of the adaptive near-field subdivision.
* :func:`gauss_triangle` - collapsed (Duffy) tensor Gauss-Legendre rule of a
  requested polynomial degree, for smooth integrands such as areas, moments
  and volumes.
* :func:`duffy_self_rule` - the singular rule for the element that holds the
  collocation point: the triangle is split at that point into three
  sub-triangles, each mapped from the unit square by ``xi = p + u (a - p) +
  u v (b - a)``.  The map's Jacobian is proportional to ``u`` and cancels the
  ``1/r`` singularity of the Stokeslet, so tensor Gauss-Legendre converges
  exponentially (Duffy, SIAM J. Numer. Anal. 19, 1982).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TriangleRule:
    """Points ``(s, t)`` and weights ``w`` of a rule on the reference triangle."""

    s: np.ndarray
    t: np.ndarray
    w: np.ndarray

    @property
    def size(self) -> int:
        return int(self.w.size)


def radon7() -> TriangleRule:
    """Symmetric 7-point rule, exact for polynomials of degree 5."""
    r15 = np.sqrt(15.0)
    a = (6.0 - r15) / 21.0
    b = (6.0 + r15) / 21.0
    wa = (155.0 - r15) / 1200.0
    wb = (155.0 + r15) / 1200.0
    s = np.array([1 / 3, a, 1 - 2 * a, a, b, 1 - 2 * b, b])
    t = np.array([1 / 3, a, a, 1 - 2 * a, b, b, 1 - 2 * b])
    w = np.array([9 / 40, wa, wa, wa, wb, wb, wb]) * 0.5
    return TriangleRule(s, t, w)


def _gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def gauss_triangle(degree: int) -> TriangleRule:
    """Collapsed Gauss-Legendre rule exact for polynomials of ``degree``.

    ``s = u (1 - v)``, ``t = u v`` with Jacobian ``u``; the integrand in
    ``(u, v)`` has degree ``degree + 1`` in u and ``degree`` in v, so
    ``n = ceil((degree + 2) / 2)`` points per direction suffice.
    """
    n = (degree + 3) // 2
    x, wx = _gauss01(n)
    u, v = np.meshgrid(x, x, indexing="ij")
    wu, wv = np.meshgrid(wx, wx, indexing="ij")
    return TriangleRule((u * (1 - v)).ravel(), (u * v).ravel(), (wu * wv * u).ravel())


def duffy_self_rule(point: tuple[float, float], n_radial: int, n_angular: int) -> TriangleRule:
    """Rule for an integrand with a ``1/r`` singularity at parametric ``point``.

    The reference triangle is split at ``point`` into three sub-triangles;
    each is the image of the unit square under the Duffy map, radial
    coordinate ``u`` (``n_radial`` Gauss points) and angular coordinate ``v``
    (``n_angular`` points).  The returned weights include the map's Jacobian,
    so ``sum(w * g(s, t))`` approximates the integral of ``g`` over the
    reference triangle; for ``g ~ 1/r`` the summand is smooth.
    """
    p = np.asarray(point, dtype=float)
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    xu, wu = _gauss01(n_radial)
    xv, wv = _gauss01(n_angular)
    u, v = np.meshgrid(xu, xv, indexing="ij")
    w = np.outer(wu, wv)
    s_all, t_all, w_all = [], [], []
    for k in range(3):
        a, b = corners[k], corners[(k + 1) % 3]
        area2 = abs((a - p)[0] * (b - p)[1] - (a - p)[1] * (b - p)[0])
        xi = p[None, None, :] + u[..., None] * ((a - p)[None, None, :] + v[..., None] * (b - a)[None, None, :])
        s_all.append(xi[..., 0].ravel())
        t_all.append(xi[..., 1].ravel())
        w_all.append((w * u * area2).ravel())
    return TriangleRule(np.concatenate(s_all), np.concatenate(t_all), np.concatenate(w_all))
