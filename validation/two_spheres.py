"""Two unequal spheres moving along their line of centres (paper sec 3.1).

Sphere a (radius a) at ``z = +L/2``, sphere b (radius ``b = beta a``) at
``z = -L/2``, P the midpoint; ``L(t) = (a/eps) lambda(tau)`` with
``lambda = 1 + eps At sin tau``.  Paper scalings: ``tau = omega t``,
``W~ = eps W / (a omega)``, ``Re_p = rho_p a^2 omega / mu``; positive W: the
smaller sphere (a, for beta > 1) leads.

Reduced model: eq 2.3 applied to the towed pair gives eq 3.3 (with the factor
pi that ERRATA restores); dividing by ``6 pi mu a^2 omega / eps``:

    (2/9) Re_p (1 + beta^3) W~' + D(lambda) W~
        = E(lambda) lambda' / 2 + (1/9) Re_p (beta^3 - 1) lambda'',

``D = -(F^_a + F^_b) / (6 pi mu a W^)``, ``E = (F^_a - F^_b) / (6 pi mu a W^)``.
Two hydrodynamic models of the towed pair, both point forces:

* ``"paper"``: eq 3.1 and eq 3.2 with ERRATA's sign, truncated at O(a/L):
  ``D = (1 + beta) - 3 beta eps / lambda``, ``E = beta - 1`` (this is eq 3.4).
* ``"reflections"``: each sphere feels the Stokeslet of the other's force,
  summed to all orders: with ``e = 3 eps / (2 lambda)``,
  ``D = (1 + beta - 2 beta e) / (1 - beta e^2)``,
  ``E = (beta - 1) / (1 - beta e^2)``.  Finite-size (Faxen) terms enter at
  O((a/L)^3), so this agrees with exact two-sphere hydrodynamics through
  O((a/L)^2), i.e. through the eps^4 term of ``<W1~>``.  It is NOT exact
  hydrodynamics: beyond eps^4 only a BEM is.
"""
from __future__ import annotations

import numpy as np

from validation.periodic import LinearPeriodicModel, SettleRow

HYDRODYNAMICS = ("paper", "reflections")


def _check(beta: float, eps: float, amplitude: float) -> None:
    if not beta > 0.0:
        raise ValueError(f"beta = b/a must be > 0, got {beta}")
    if not 0.0 < eps < 0.5:
        raise ValueError(f"eps = a/<L> must be in (0, 0.5) for separated spheres, got {eps}")
    if not 0.0 <= eps * amplitude < 1.0:
        raise ValueError(f"eps*At = {eps * amplitude} must be in [0, 1) so that L > 0")


def printed(beta: float, eps: float, amplitude: float = 1.0) -> float:
    """``<W1~>`` as printed, eq 3.7: ``eps^3 beta (beta-1) (-beta^2+3beta-1) At^2 / (6 (1+beta)^2)``."""
    return eps**3 * beta * (beta - 1.0) * (-beta**2 + 3.0 * beta - 1.0) * amplitude**2 / (
        6.0 * (1.0 + beta) ** 2)


def corrected(beta: float, eps: float, amplitude: float = 1.0) -> float:
    """``<W1~>`` from ERRATA (eq 3.7 corrected), leading order of the point-force model:
    ``eps^3 beta^2 (beta-1) At^2 / (3 (1+beta)^2)``."""
    return eps**3 * beta**2 * (beta - 1.0) * amplitude**2 / (3.0 * (1.0 + beta) ** 2)


def corrected_two_term(beta: float, eps: float, amplitude: float = 1.0) -> float:
    """ERRATA's two-term ``<W1~>`` for exact two-sphere hydrodynamics:
    one-term form ``- eps^4 beta^2 (beta-1) (2 beta^2 - 3 beta + 2) At^2 / (2 (1+beta)^3)``.

    Only the ``"reflections"`` model contains the O((a/L)^2) hydrodynamics
    this term needs; the paper's truncated forces do not."""
    return corrected(beta, eps, amplitude) - eps**4 * beta**2 * (beta - 1.0) * (
        2.0 * beta**2 - 3.0 * beta + 2.0) * amplitude**2 / (2.0 * (1.0 + beta) ** 3)


def dimensional(w1: float, eps: float, re_p: float, a: float = 1.0, omega: float = 1.0) -> float:
    """``<W> = Re_p a omega <W1~> / eps`` (eq 3.8 from eq 3.7): lab units of velocity."""
    return re_p * a * omega * w1 / eps


def model(beta: float, eps: float, amplitude: float = 1.0,
          hydrodynamics: str = "paper") -> LinearPeriodicModel:
    """The reduced ODE for ``W~(tau)`` (module docstring) as a periodic model."""
    _check(beta, eps, amplitude)
    if hydrodynamics not in HYDRODYNAMICS:
        raise ValueError(f"hydrodynamics must be one of {HYDRODYNAMICS}, got {hydrodynamics!r}")

    def lam(tau):
        return 1.0 + eps * amplitude * np.sin(tau)

    def coefficients(tau):
        if hydrodynamics == "paper":
            return (1.0 + beta) - 3.0 * beta * eps / lam(tau), np.full_like(tau, beta - 1.0)
        e = 1.5 * eps / lam(tau)
        det = 1.0 - beta * e**2
        return (1.0 + beta - 2.0 * beta * e) / det, (beta - 1.0) / det

    return LinearPeriodicModel(
        mass=lambda tau: np.full_like(tau, 2.0 / 9.0 * (1.0 + beta**3)),
        drag=lambda tau: coefficients(tau)[0],
        thrust=lambda tau: coefficients(tau)[1] * 0.5 * eps * amplitude * np.cos(tau),
        inertial=lambda tau: -(beta**3 - 1.0) / 9.0 * eps * amplitude * np.sin(tau),
    )


def reduced_model(beta: float, eps: float, amplitude: float, re_p: float,
                  hydrodynamics: str = "paper", n: int = 256,
                  method: str = "collocation") -> float:
    """``<W~>`` of the reduced model's periodic state at finite ``re_p``."""
    return model(beta, eps, amplitude, hydrodynamics).mean(re_p, n, method)


def first_order_slope(beta: float, eps: float, amplitude: float = 1.0,
                      hydrodynamics: str = "paper", n: int = 256) -> float:
    """``<W1~>`` of the reduced model by the formal expansion, integrated numerically."""
    return model(beta, eps, amplitude, hydrodynamics).slope(n)


# Measured in tests: |corrected/slope - 1| <= 2.4 eps for beta in [1.2, 4],
# At = 1 ("paper" forces); the bound below allows 2x that.
ONE_TERM_REMAINDER = 5.0


def settle_case(betas=(1.5, 2.0, 2.618, 3.0, 4.0), eps: float = 0.01,
                amplitude: float = 1.0, re_p: float = 1e-3) -> list[SettleRow]:
    """Rows: eq 3.7 printed vs ERRATA vs the point-force reduced model (eq 3.4)."""
    rows = []
    for beta in betas:
        m = model(beta, eps, amplitude)
        rows.append(SettleRow(
            parameter=f"beta={beta:g}, eps={eps:g}, At={amplitude:g}",
            printed=printed(beta, eps, amplitude), corrected=corrected(beta, eps, amplitude),
            reduced=m.slope(), reduced_finite=m.mean(re_p) / re_p, re_p=re_p,
            tolerance=ONE_TERM_REMAINDER * eps))
    return rows
