"""Dense squirming sphere (paper sec 2, eq 2.4 and 2.5).

A rigid sphere of radius a with tangential slip
``u' = B1(tau) sin theta e_theta + C1(tau) sin theta e_phi`` (``tau = omega t``).
With ``P = G`` at the centre, eq 2.3 gives eq 2.4 and 2.5; the surface
integrals are ``int u' dS = -(8 pi a^2 / 3) B1 e_z`` (since
``e_theta . e_z = -sin theta``) and ``int n x u' dS = -(8 pi a^2 / 3) C1 e_z``
(``n x e_phi = -e_theta``), so in units of ``a omega`` (velocities, slips)
and ``omega`` (rates), with ``Re_p = rho_p a^2 omega / mu``:

    (2/9)  Re_p U'     + U     =  (2/3) B1(tau)          (eq 2.4)
    (1/15) Re_p Omega' + Omega = -C1(tau)                (eq 2.5)

The coefficients are ``m / (6 pi mu a)`` and ``I_G / (8 pi mu a^3)``
with ``m = (4/3) pi rho_p a^3``, ``I_G = (2/5) m a^2``.  Reciprocal squirming
(material points return: ``<B1> = <C1> = 0``) gives zero mean U and Omega
at every Re_p: the paper's claim, and ERRATA's "right".
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from validation.periodic import LinearPeriodicModel, SettleRow

Slip = Callable[[np.ndarray], np.ndarray]


def printed() -> tuple[float, float]:
    """The paper's closed form for reciprocal squirming (sec 2): ``<U> = <Omega> = 0``."""
    return 0.0, 0.0


def corrected() -> tuple[float, float]:
    """ERRATA: eq 2.4, 2.5 are right, zero net motion at every Re_p."""
    return printed()


def dimensional(value: float, a: float = 1.0, omega: float = 1.0) -> float:
    """A velocity in units of ``a omega`` to lab units (multiply by ``a omega``)."""
    return value * a * omega


def translation_model(b1: Slip) -> LinearPeriodicModel:
    """Eq 2.4 for the slip mode ``B1(tau)`` (units ``a omega``)."""
    return LinearPeriodicModel(mass=lambda tau: np.full_like(tau, 2.0 / 9.0), drag=np.ones_like,
                               thrust=lambda tau: 2.0 / 3.0 * b1(tau))


def rotation_model(c1: Slip) -> LinearPeriodicModel:
    """Eq 2.5 for the swirl mode ``C1(tau)`` (units ``a omega``)."""
    return LinearPeriodicModel(mass=lambda tau: np.full_like(tau, 1.0 / 15.0), drag=np.ones_like,
                               thrust=lambda tau: -c1(tau))


def harmonic_response(amplitude: float, re_p: float, tau: np.ndarray) -> np.ndarray:
    """Exact periodic solution of eq 2.4 for ``B1 = amplitude cos tau``:
    ``U = (2/3) amplitude (cos tau + k sin tau) / (1 + k^2)``, ``k = (2/9) Re_p``."""
    k = 2.0 / 9.0 * re_p
    return 2.0 / 3.0 * amplitude * (np.cos(tau) + k * np.sin(tau)) / (1.0 + k**2)


def reduced_model(b1: Slip, c1: Slip | None, re_p: float, n: int = 256,
                  method: str = "collocation") -> tuple[float, float]:
    """``(<U>, <Omega>)`` of the periodic state of eq 2.4, 2.5 at ``re_p``.

    Parameters
    ----------
    b1, c1 : callable, (n,) tau -> (n,) slip in units of ``a omega``
        ``c1=None`` means no swirl.  Any periodic slip is accepted; a
        non-reciprocal one (``<B1> != 0``) gives ``<U> = (2/3) <B1>``.
    """
    u = translation_model(b1).mean(re_p, n, method)
    omega = 0.0 if c1 is None else rotation_model(c1).mean(re_p, n, method)
    return u, omega


def reciprocal_stroke(tau: np.ndarray) -> np.ndarray:
    """A reciprocal slip history with two harmonics: ``cos tau + 0.5 sin 2 tau``."""
    return np.cos(tau) + 0.5 * np.sin(2.0 * tau)


def settle_case(re_ps=(1e-3, 1e-1, 1.0, 10.0), b1: Slip = reciprocal_stroke) -> list[SettleRow]:
    """Rows: ``<U>`` in units ``a omega``; printed and corrected are 0, so
    differences are divided by the velocity amplitude 2/3 of the stroke's
    first harmonic; tolerance 1e-12 (round-off of a mean of O(1) samples)."""
    m = translation_model(b1)
    slope = m.slope()
    return [SettleRow(parameter=f"Re_p={re:g}, B1=cos tau + 0.5 sin 2tau",
                      printed=printed()[0], corrected=corrected()[0], reduced=slope,
                      reduced_finite=m.mean(re) / re, re_p=re, tolerance=1e-12,
                      scale=2.0 / 3.0)
            for re in re_ps]
