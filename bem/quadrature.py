"""Quadrature rules on the reference triangle ``s, t >= 0, s + t <= 1``.

All rules integrate over the reference triangle, whose area is 1/2: the
weights of every rule sum to 1/2.  Three families serve the three regimes of
the boundary integral (bem/DESIGN.md section 2):

* :func:`radon7` - the symmetric 7-point rule of degree 5 (Radon 1948;
  Stroud, *Approximate Calculation of Multiple Integrals*, 1971, rule T2 5-1)
  for far elements and for the leaves of the adaptive near-field subdivision.
* :func:`gauss_triangle` - collapsed (Duffy) tensor Gauss-Legendre rule of a
  requested polynomial degree, for smooth integrands such as areas, moments
  and volumes.
* :func:`singular_rule` - per-element rules for the element that holds the
  collocation point: polar coordinates about that point in the element's
  own metric, with a sinh map along each edge, so that the ``1/r``
  singularity of the Stokeslet cancels and the remaining integrand is smooth
  even on skewed triangles.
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
        """Number of points of the rule."""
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


PANEL_LENGTH = 1.25
"""Longest stretch of the sinh coordinate z covered by one Gauss panel."""


def singular_rule(metric_factor: np.ndarray, point: tuple[float, float],
                  n_radial: int, n_angular: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-element rules for an integrand with a ``1/r`` singularity at ``point``.

    Polar coordinates about the singular point, taken in the element's own
    metric: with ``L`` (2x2 upper triangular, ``L^T L = J^T J``, ``J`` the
    3x2 Jacobian at the point) the map ``xi' = L (xi - p)`` makes parametric
    distances physical near the point.  The triangle is split at the point
    into three sub-triangles ``(p, a, b)``; each is swept by rays from p to
    its edge ``ab``, with the radial fraction ``u`` and the edge position
    ``t = sinh(z)`` in units of the distance ``d`` from p to the edge's line,
    measured from the foot of the perpendicular.  Then
    ``dA' = u d^2 cosh(z) du dz`` and ``r = u d cosh(z)`` on a flat element,
    so ``dA / r = d du dz``: the integrand is constant for flat elements and
    smooth for curved ones, however skewed the triangle (the sinh transform
    of Johnston & Elliott, Int. J. Numer. Meth. Eng. 62, 2005, applied on
    top of the polar split of Duffy, SIAM J. Numer. Anal. 19, 1982).

    Parameters
    ----------
    metric_factor : (m, 2, 2) the factors ``L`` of each element.
    point : parametric singular point, e.g. (1/3, 1/3).
    n_radial, n_angular : Gauss points in u, and in z per panel; z is cut
        into panels of at most :data:`PANEL_LENGTH` (one to three on
        well-shaped elements, more on slivers; every element gets the
        largest count, the unused panels with zero weight).

    Returns
    -------
    s, t, w : (m, q) parametric points and weights (including the map's
        Jacobian) per element.
    """
    lmat = np.asarray(metric_factor, dtype=float)
    m = lmat.shape[0]
    p = np.asarray(point, dtype=float)
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]) - p
    mapped = np.einsum("mij,kj->mki", lmat, corners)  # (m, 3, 2)
    inv = np.linalg.inv(lmat)
    det = lmat[:, 0, 0] * lmat[:, 1, 1]
    xu, wu = _gauss01(n_radial)
    xz, wz = _gauss01(n_angular)
    geometry = []
    for k in range(3):
        a, b = mapped[:, k], mapped[:, (k + 1) % 3]
        tau = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
        along_a = np.einsum("mi,mi->m", a, tau)
        foot = a - along_a[:, None] * tau
        d = np.linalg.norm(foot, axis=1)
        za = np.arcsinh(along_a / d)
        zb = np.arcsinh(np.einsum("mi,mi->m", b, tau) / d)
        geometry.append((tau, foot, d, za, zb))
    # Composite rule in z: panels no longer than PANEL_LENGTH keep the
    # direction-dependent part r r / r^3 (poles at z = +- i pi/2) resolved.
    panels = max(int(np.ceil(((zb - za) / PANEL_LENGTH).max())) for *_, za, zb in geometry)
    s_all, t_all, w_all = [], [], []
    for tau, foot, d, za, zb in geometry:
        count = np.maximum(np.ceil((zb - za) / PANEL_LENGTH), 1.0)
        width = (zb - za) / count
        for j in range(panels):
            active = j < count
            z0 = za + np.minimum(j, count - 1) * width
            z = z0[:, None] + xz[None, :] * width[:, None]  # (m, nz)
            on_edge = foot[:, None, :] + (d[:, None] * np.sinh(z))[..., None] * tau[:, None, :]
            pts = xu[None, :, None, None] * on_edge[:, None, :, :]  # (m, nu, nz, 2)
            xi = (pts.reshape(m, -1, 2) @ inv.transpose(0, 2, 1)).reshape(pts.shape) + p  # inv . pts per point
            scale = np.where(active, width * d ** 2 / det, 0.0)
            w = (wu[:, None] * wz[None, :])[None] * xu[None, :, None] * scale[:, None, None] \
                * np.cosh(z)[:, None, :]
            s_all.append(xi[..., 0].reshape(m, -1))
            t_all.append(xi[..., 1].reshape(m, -1))
            w_all.append(w.reshape(m, -1))
    return np.concatenate(s_all, axis=1), np.concatenate(t_all, axis=1), np.concatenate(w_all, axis=1)
