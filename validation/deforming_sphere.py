"""Quasi-spherical swimmer with a P0 + P1 radial deformation (paper sec 3.4).

``R(theta, tau) = a (1 + eps^2 alpha0 + eps alpha1 cos theta)``, P the centre
of the undeformed sphere, surface velocity ``u' = dR/dt e_r`` (radial, as in
eq 6.14), ``tau = omega t``, ``U = eps omega a U~``,
``Re_p = rho_p a^2 omega / mu``; default stroke ``alpha1 = sin^2 tau``.

Eq 2.3 in z with ``F^_z = -6 pi mu a U^ K``, ``int n.sigma^.u' dS = U^ F'_z``
and ``m = (4/3) pi rho_p a^3``, divided by ``pi mu a^2 eps omega``:

    (4/3) Re_p (U~' + z_G''/(eps a)) + 6 K U~ = T,   T = F'_z / (pi mu a^2 eps omega).

Three sets of ingredients (``forms=``):

* ``"errata"``: ERRATA's 6.1 ``z_G = a [eps alpha1 - (2/5) eps^3 alpha1^3]``,
  6.13 ``K = 1 + eps^2 (alpha0 + (2/5) alpha1^2)``, 6.14
  ``T = -2 alpha1' + eps^2 (-(4/5) alpha1^2 alpha1' - 2 alpha0 alpha1' - 4 alpha1 alpha0')``,
  with ``alpha0 = -alpha1^2/3``.
* ``"printed"``: eq 6.15 exactly as printed (its 6.1 factor 4/5, its 6.13
  and 6.14 with ``alpha0 = -alpha1/3``).
* ``"lamb"``: no expansion in eps.  Exact constant volume
  (``p (p^2 + x^2) = 1``, ``p = 1 + eps^2 alpha0``, ``x = eps alpha1``), the
  exact centroid ``z_G = a x (1 - (2/5) p x^2)``, and K, T from the exterior
  Stokes flow written as the paper's Lamb series (eq 6.6) with boundary
  collocation on the true surface (least squares).  The force on a body is
  ``-4 pi mu a A_1`` (the Stokeslet coefficient); T uses the reciprocal
  theorem ``int (sigma^.n).u' dS = U^ . F'``, F' the force on the fixed
  shape whose surface moves with u'.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.polynomial import chebyshev, legendre

from validation.periodic import LinearPeriodicModel, SettleRow, spectral_derivative

FORMS = ("errata", "printed", "lamb")
Stroke = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def sin2_stroke(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``alpha1 = sin^2 tau``: returns (alpha1, alpha1', alpha1'')."""
    return np.sin(tau) ** 2, np.sin(2.0 * tau), 2.0 * np.cos(2.0 * tau)


def printed(eps: float) -> float:
    """``<U1~>`` as printed, eq 6.17, for ``alpha1 = sin^2 tau``: ``-(2/405) eps^2``."""
    return -2.0 / 405.0 * eps**2


def corrected(eps: float) -> float:
    """ERRATA: eq 6.17 is right, ``-(2/405) eps^2``, next term O(eps^4)."""
    return printed(eps)


def dimensional(u1: float, eps: float, re_p: float, a: float = 1.0, omega: float = 1.0) -> float:
    """``<U> = Re_p eps omega a <U1~>`` (eq 6.18 from 6.17): lab velocity units."""
    return re_p * eps * omega * a * u1


# --- exact geometry ---------------------------------------------------------

def volume_radius_shift(x: np.ndarray) -> np.ndarray:
    """``p = 1 + eps^2 alpha0`` from exact volume conservation ``p (p^2 + x^2) = 1``."""
    x = np.asarray(x, float)
    p = np.ones_like(x)
    for _ in range(60):
        step = (p**3 + x**2 * p - 1.0) / (3.0 * p**2 + x**2)
        p = p - step
        if np.all(np.abs(step) < 1e-16):
            break
    return p


def centroid(x: np.ndarray) -> np.ndarray:
    """Exact ``z_G / a = x (1 - (2/5) p x^2)`` of ``r = a (p + x cos theta)`` at unit volume
    ratio (divergence theorem on ``r(theta)``, see module docstring)."""
    p = volume_radius_shift(x)
    return x * (1.0 - 0.4 * p * x**2)


# --- Lamb-series towed and deformation problems ------------------------------

@dataclass(frozen=True)
class LambSolver:
    """Exterior axisymmetric Stokes flow outside ``r = a rho(theta)`` (a = 1).

    Disturbance ``u_r = sum_n A_n r^-n P_n + B_n r^-(n+2) P_n``,
    ``u_theta = sum_n A_n (n/2 - 1) r^-n V_n + B_n (n/2) r^-(n+2) V_n``
    (eq 6.6 without the uniform stream), n = 1..modes, plus the source
    ``B_0 r^-2``; fitted to boundary data at ``4 modes`` Gauss-Legendre nodes
    in ``cos theta`` by weighted least squares.

    Attributes
    ----------
    modes : int
        Highest Legendre order N.
    """

    modes: int = 32

    def stokeslet_coefficients(self, rho: Callable[[np.ndarray], np.ndarray],
                               boundary_data: list[tuple[Callable, Callable]]) -> np.ndarray:
        """``A_1`` for each flow equal to ``(u_r, u_theta)(eta)`` on the surface.

        All callables take ``eta = cos theta`` (k,) and return (k,); one QR
        factorisation of the collocation matrix serves every data pair.
        The force on the body is ``-4 pi mu a A_1`` along z.

        Returns
        -------
        (len(boundary_data),) float
        """
        eta, w = legendre.leggauss(4 * self.modes)
        r = rho(eta)
        sin_t = np.sqrt(1.0 - eta**2)
        n = np.arange(self.modes + 1)
        eye = np.eye(self.modes + 1)
        p = np.array([legendre.legval(eta, eye[k]) for k in n])
        dp = np.array([legendre.legval(eta, legendre.legder(eye[k])) for k in n])
        v = np.zeros_like(p)
        v[1:] = 2.0 * sin_t * dp[1:] / (n[1:, None] * (n[1:, None] + 1.0))
        ra = r[None, :] ** (-n[:, None].astype(float))
        rb = r[None, :] ** (-(n[:, None] + 2.0))
        cols_r = np.vstack([(ra * p)[1:], rb * p])
        cols_t = np.vstack([((n[:, None] / 2.0 - 1.0) * ra * v)[1:], (n[:, None] / 2.0) * rb * v])
        sw = np.sqrt(w)
        q, upper = np.linalg.qr(np.hstack([cols_r * sw, cols_t * sw]).T)
        data = np.array([np.concatenate([ur(eta) * sw, ut(eta) * sw]) for ur, ut in boundary_data])
        coef = np.linalg.solve(upper, q.T @ data.T)
        return coef[0]

    @staticmethod
    def towed_data() -> tuple[Callable, Callable]:
        """Disturbance on the surface of a rigid body towed at unit speed along +z."""
        return (lambda e: e), (lambda e: -np.sqrt(1.0 - e**2))

    def drag_factor(self, rho: Callable[[np.ndarray], np.ndarray]) -> float:
        """``K = -F^_z / (6 pi mu a U^)`` of the rigid shape towed along +z."""
        return 2.0 / 3.0 * float(self.stokeslet_coefficients(rho, [self.towed_data()])[0])

    def radial_motion_force(self, rho: Callable[[np.ndarray], np.ndarray],
                            radial_speed: Callable[[np.ndarray], np.ndarray]) -> float:
        """``F'_z / (4 pi mu a^2 omega)`` for surface velocity ``a omega radial_speed e_r``."""
        return -float(self.stokeslet_coefficients(rho, [(radial_speed, np.zeros_like)])[0])


def lamb_coefficients(eps: float, alpha1: np.ndarray, solver: LambSolver = LambSolver()
                      ) -> tuple[np.ndarray, np.ndarray]:
    """K and ``T / alpha1'`` at the shapes ``alpha1`` (k,) without expansion in eps.

    Returns
    -------
    drag_factor, thrust_per_rate : (k,) float
        ``K`` and ``T / alpha1'`` (``u' = a omega alpha1' eps (dp/dx + cos theta) e_r``).
    """
    k, t = [], []
    for x in eps * np.atleast_1d(alpha1):
        p = float(volume_radius_shift(x))
        dp_dx = -2.0 * p * x / (3.0 * p**2 + x**2)

        def rho(e, p=p, x=x):
            return p + x * e

        towed, radial = solver.stokeslet_coefficients(
            rho, [solver.towed_data(), (lambda e, d=dp_dx: eps * (d + e), np.zeros_like)])
        k.append(2.0 / 3.0 * towed)
        t.append(-4.0 * radial / eps)
    return np.array(k), np.array(t)


def _lamb_model(eps: float, stroke: Stroke, nodes: int, n_tau: int = 256) -> LinearPeriodicModel:
    """Lamb-series ingredients tabulated at Chebyshev points in alpha1 in [0, 1]
    (a stroke must stay there), interpolated spectrally; z_G'' by FFT."""
    grid = np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)  # Chebyshev points on [-1, 1]
    k, t = lamb_coefficients(eps, 0.5 * (grid + 1.0))
    k_fit = chebyshev.chebfit(grid, k, nodes - 1)
    t_fit = chebyshev.chebfit(grid, t, nodes - 1)
    tau = 2.0 * np.pi * np.arange(n_tau) / n_tau
    zg = centroid(eps * stroke(tau)[0]) / eps
    zg_acc_hat = np.fft.rfft(spectral_derivative(spectral_derivative(zg))) / n_tau

    def zg_acc(tt):
        harm = np.arange(zg_acc_hat.size)
        phase = np.exp(1j * np.outer(tt, harm))
        weight = np.where((harm == 0) | (harm == n_tau // 2), 1.0, 2.0)
        return np.real(phase @ (weight * zg_acc_hat))

    def check(alpha1):
        if np.any(alpha1 < -1e-12) or np.any(alpha1 > 1.0 + 1e-12):
            raise ValueError("the 'lamb' model tabulates alpha1 in [0, 1]; rescale the stroke")
        return 2.0 * alpha1 - 1.0

    return LinearPeriodicModel(
        mass=lambda tt: np.full_like(tt, 4.0 / 3.0),
        drag=lambda tt: 6.0 * chebyshev.chebval(check(stroke(tt)[0]), k_fit),
        thrust=lambda tt: chebyshev.chebval(check(stroke(tt)[0]), t_fit) * stroke(tt)[1],
        inertial=lambda tt: -4.0 / 3.0 * zg_acc(tt),
    )


def model(eps: float, stroke: Stroke = sin2_stroke, forms: str = "errata",
          lamb_nodes: int = 16) -> LinearPeriodicModel:
    """The reduced ODE for ``U~(tau)`` with the chosen ingredients (module docstring)."""
    if not 0.0 < eps <= 0.3:
        raise ValueError(f"eps must be in (0, 0.3] for a quasi-spherical shape, got {eps}")
    if forms not in FORMS:
        raise ValueError(f"forms must be one of {FORMS}, got {forms!r}")
    if forms == "lamb":
        return _lamb_model(eps, stroke, lamb_nodes)
    e2 = eps**2
    if forms == "errata":
        def drag(tt):
            a1 = stroke(tt)[0]
            return 6.0 * (1.0 + e2 * (-a1**2 / 3.0 + 0.4 * a1**2))

        def thrust(tt):
            a1, d1, _ = stroke(tt)
            a0, d0 = -a1**2 / 3.0, -2.0 / 3.0 * a1 * d1
            return -2.0 * d1 + e2 * (-0.8 * a1**2 * d1 - 2.0 * a0 * d1 - 4.0 * a1 * d0)

        def inertial(tt):
            a1, d1, dd1 = stroke(tt)
            cube_acc = 6.0 * a1 * d1**2 + 3.0 * a1**2 * dd1
            return -4.0 / 3.0 * (dd1 - 0.4 * e2 * cube_acc)
    else:
        def drag(tt):
            a1 = stroke(tt)[0]
            return 6.0 * (1.0 + e2 * (-a1 / 3.0 - 7.0 / 15.0 * a1**2))

        def thrust(tt):
            a1, d1, _ = stroke(tt)
            return -2.0 * d1 + e2 * (-2.0 * a1**2 + 2.0 * a1) * d1

        def inertial(tt):
            return -16.0 / 15.0 * stroke(tt)[2]
    return LinearPeriodicModel(mass=lambda tt: np.full_like(tt, 4.0 / 3.0), drag=drag,
                               thrust=thrust, inertial=inertial)


def reduced_model(eps: float, re_p: float, forms: str = "errata", stroke: Stroke = sin2_stroke,
                  n: int = 256, method: str = "collocation") -> float:
    """``<U~>`` of the reduced model's periodic state at finite ``re_p``."""
    return model(eps, stroke, forms).mean(re_p, n, method)


def first_order_slope(eps: float, forms: str = "errata", stroke: Stroke = sin2_stroke,
                      n: int = 256) -> float:
    """``<U1~>`` of the reduced model by the formal expansion, integrated numerically."""
    return model(eps, stroke, forms).slope(n)


# Relative O(eps^2) remainder of -2/405 eps^2 against the "lamb" model:
# measured |corrected/slope - 1| / eps^2 = 1.64, 1.59, 1.58 at eps = 0.2, 0.1,
# 0.05 (tests); the bound allows 2x that.
EPS2_MEASURED = 1.64
EPS2_REMAINDER = 2.0 * EPS2_MEASURED


def settle_case(epss=(0.2, 0.1, 0.05), forms: str = "lamb", re_p: float = 1e-3
                ) -> list[SettleRow]:
    """Rows: eq 6.17 printed (= ERRATA) vs the reduced model (all-order Lamb ingredients)."""
    rows = []
    for eps in epss:
        m = model(eps, forms=forms)
        rows.append(SettleRow(parameter=f"eps={eps:g}, alpha1=sin^2 tau, forms={forms}",
                              printed=printed(eps), corrected=corrected(eps), reduced=m.slope(),
                              reduced_finite=m.mean(re_p) / re_p, re_p=re_p,
                              tolerance=EPS2_REMAINDER * eps**2))
    return rows
