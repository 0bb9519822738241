"""Scallop-like swimmer: two hinged slender cylinders (paper sec 3.3).

Two cylinders of radius a and length ``L = lambda a`` hinged at P, axes along
``(+-sin theta, 0, -cos theta)``, half-opening ``theta(tau)``; the swimmer
translates with W along z (positive: the hinge leads).  Resistive-force
theory without interactions, ``R_perp = 2 R_par = 4 pi mu L / ln(lambda)``
(Wegener 2004, as in the paper).  Scalings: ``tau = omega t``,
``W~ = W / (omega L)``, ``Re_p = rho_p a^2 omega / mu``.

Reduced model: eq 2.3 in z per cylinder is eq 5.2; divided by
``pi mu L^2 omega`` it is eq 5.3, exact within resistive-force theory for any
amplitude (no expansion in the amplitude):

    Re_p W~' + (2/ln lambda)(1 + sin^2 theta) W~
        = -(2/ln lambda) sin theta theta' - (Re_p/2) (sin theta theta')'.

Default stroke ``theta = theta0 + eps sin tau``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from validation.periodic import LinearPeriodicModel, SettleRow

Stroke = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def sinusoidal_stroke(theta0: float, eps: float) -> Stroke:
    """``theta = theta0 + eps sin tau``: returns tau -> (theta, theta', theta'')."""
    return lambda tau: (theta0 + eps * np.sin(tau), eps * np.cos(tau), -eps * np.sin(tau))


def f(theta0: float | np.ndarray) -> float | np.ndarray:
    """Eq 5.6: ``f = sin^2 cos^3 / (1 + sin^2)^3``."""
    s2 = np.sin(theta0) ** 2
    return s2 * np.cos(theta0) ** 3 / (1.0 + s2) ** 3


def theta_max_printed() -> float:
    """The paper's maximiser of f (sec 3.3): ``arccos([-7/2 + sqrt(73)/2]^(1/2))``, radians."""
    return float(np.arccos(np.sqrt(-3.5 + np.sqrt(73.0) / 2.0)))


def _check(theta0: float, eps: float, slenderness: float) -> None:
    if not slenderness > 1.0:
        raise ValueError(f"lambda = L/a must be > 1 (slender cylinders), got {slenderness}")
    if not (0.0 < theta0 - abs(eps) and theta0 + abs(eps) < np.pi / 2):
        raise ValueError(f"theta0 +- eps = {theta0} +- {eps} must stay in (0, pi/2)")


def printed(theta0: float, eps: float, slenderness: float) -> float:
    """``<W1~>`` as printed, eq 5.5: ``(1/2) eps^2 ln(lambda) f(theta0)``."""
    return 0.5 * eps**2 * np.log(slenderness) * f(theta0)


def corrected(theta0: float, eps: float, slenderness: float) -> float:
    """``<W1~>`` from ERRATA: ``(1/4) eps^2 ln(lambda) f(theta0) + O(eps^4)``."""
    return 0.25 * eps**2 * np.log(slenderness) * f(theta0)


def corrected_any_amplitude(stroke: Stroke, slenderness: float, n: int = 256) -> float:
    """ERRATA's any-amplitude ``<W1~> = (ln lambda / 2) < theta'^2 sin^2 cos^3 / (1+sin^2)^3 >``
    (a quadrature of a closed-form integrand, not the model)."""
    theta, dtheta, _ = stroke(2.0 * np.pi * np.arange(n) / n)
    return float(0.5 * np.log(slenderness) * np.mean(dtheta**2 * f(theta)))


def dimensional(w1: float, re_p: float, slenderness: float, a: float = 1.0,
                omega: float = 1.0) -> float:
    """``<W> = Re_p omega L <W1~>``, ``L = lambda a`` (sec 3.3): lab velocity units."""
    return re_p * omega * slenderness * a * w1


def model(stroke: Stroke, slenderness: float) -> LinearPeriodicModel:
    """Eq 5.3 for a general stroke as a periodic model."""
    if not slenderness > 1.0:
        raise ValueError(f"lambda = L/a must be > 1 (slender cylinders), got {slenderness}")
    k = 2.0 / np.log(slenderness)

    def drag(tau):
        return k * (1.0 + np.sin(stroke(tau)[0]) ** 2)

    def thrust(tau):
        theta, dtheta, _ = stroke(tau)
        return -k * np.sin(theta) * dtheta

    def inertial(tau):
        theta, dtheta, ddtheta = stroke(tau)
        return -0.5 * (np.cos(theta) * dtheta**2 + np.sin(theta) * ddtheta)

    return LinearPeriodicModel(mass=np.ones_like, drag=drag, thrust=thrust, inertial=inertial)


def reduced_model(theta0: float, eps: float, slenderness: float, re_p: float,
                  n: int = 256, method: str = "collocation") -> float:
    """``<W~>`` of eq 5.3's periodic state at finite ``re_p``, sinusoidal stroke."""
    _check(theta0, eps, slenderness)
    return model(sinusoidal_stroke(theta0, eps), slenderness).mean(re_p, n, method)


def first_order_slope(theta0: float, eps: float, slenderness: float, n: int = 256) -> float:
    """``<W1~>`` of eq 5.3 by the formal expansion, integrated numerically."""
    _check(theta0, eps, slenderness)
    return model(sinusoidal_stroke(theta0, eps), slenderness).slope(n)


# Relative remainder of the eps^2 form: measured |corrected/slope - 1| / eps^2
# <= 2.73 for theta0 in [10, 60] deg, eps <= 0.08 (tests; 10.8 at 75 deg); the
# bound allows about 2x that.
EPS2_REMAINDER = 6.0


def settle_case(theta0s_deg=(10.0, 28.52, 45.0, 60.0), eps: float = 0.05,
                slenderness: float = 20.0, re_p: float = 1e-3) -> list[SettleRow]:
    """Rows: eq 5.5 printed vs ERRATA vs eq 5.3 integrated."""
    rows = []
    for deg in theta0s_deg:
        theta0 = np.radians(deg)
        _check(theta0, eps, slenderness)
        m = model(sinusoidal_stroke(theta0, eps), slenderness)
        rows.append(SettleRow(
            parameter=f"theta0={deg:g} deg, eps={eps:g}, lambda={slenderness:g}",
            printed=printed(theta0, eps, slenderness),
            corrected=corrected(theta0, eps, slenderness),
            reduced=m.slope(), reduced_finite=m.mean(re_p) / re_p, re_p=re_p,
            tolerance=EPS2_REMAINDER * eps**2))
    return rows
