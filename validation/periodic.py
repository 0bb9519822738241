"""Periodic state of a scalar linear ODE with 2 pi-periodic coefficients.

Every reduced model of the paper (sec 2 and 3) is one scalar equation

    Re_p m(tau) W'(tau) + d(tau) W(tau) = s(tau) + Re_p q(tau),      (*)

with ``tau = omega t``, primes ``d/dtau``, ``m > 0`` the inertia, ``d > 0`` the
drag, ``s`` the Stokes thrust and ``q`` the inertial forcing (the momentum
rate of the prescribed deformation), all 2 pi-periodic.  This module finds

* the periodic solution at finite ``Re_p`` by two independent methods:
  Fourier collocation (``method="collocation"``) and one stiff integration
  over a period plus the monodromy / variation-of-constants formula
  (``method="monodromy"``);
* the formal expansion ``W = W0 + Re_p W1 + O(Re_p^2)``:
  ``W0 = s / d`` and ``W1 = (q - m W0') / d``, with ``W0'`` by spectral
  differentiation, so ``<W1>`` is the O(Re_p) slope computed numerically
  from the model, never from a closed form.

It also holds the row type with which the case modules
(``validation/two_spheres.py`` and siblings) set a closed form against the
reduced model; the verdicts of ``bem validate`` are
:func:`validation.report.form_verdict`'s alone.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from validation.report import relative_difference

Coefficient = Callable[[np.ndarray], np.ndarray]


def _zero(tau: np.ndarray) -> np.ndarray:
    return np.zeros_like(tau)


@dataclass(frozen=True)
class LinearPeriodicModel:
    """The coefficients of equation (*) as vectorised functions of tau.

    Attributes
    ----------
    mass, drag, thrust, inertial : callable, (n,) float -> (n,) float
        ``m, d, s, q`` of (*); each must be 2 pi-periodic and smooth.
        ``mass`` and ``drag`` must be positive.
    """

    mass: Coefficient
    drag: Coefficient
    thrust: Coefficient
    inertial: Coefficient = _zero

    def _samples(self, n: int) -> tuple[np.ndarray, ...]:
        if n < 8 or n % 2:
            raise ValueError(f"n must be an even number >= 8 of samples per period, got {n}")
        tau = 2.0 * np.pi * np.arange(n) / n
        m, d, s, q = (np.broadcast_to(np.asarray(f(tau), float), tau.shape)
                      for f in (self.mass, self.drag, self.thrust, self.inertial))
        if np.any(m <= 0.0) or np.any(d <= 0.0):
            raise ValueError("mass and drag coefficients must be positive over the period; "
                             "check the geometry parameters (eps too large?)")
        return tau, m, d, s, q

    def stokes(self, n: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Re_p = 0 solution ``W0 = s / d`` on ``n`` equispaced samples.

        Returns
        -------
        tau, w0 : (n,) float
        """
        tau, _, d, s, _ = self._samples(n)
        return tau, s / d

    def first_order(self, n: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """O(Re_p) correction ``W1 = (q - m W0') / d`` on ``n`` samples.

        Returns
        -------
        tau, w1 : (n,) float
        """
        tau, m, d, s, q = self._samples(n)
        w0 = s / d
        return tau, (q - m * spectral_derivative(w0)) / d

    def slope(self, n: int = 256) -> float:
        """``<W1>``: the net velocity per unit Re_p as Re_p -> 0."""
        return float(np.mean(self.first_order(n)[1]))

    def periodic(self, re_p: float, n: int = 256, method: str = "collocation"
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Periodic solution of (*) at ``re_p > 0`` on ``n`` equispaced samples.

        Parameters
        ----------
        re_p : float
            Particle Reynolds number, > 0.
        n : int
            Samples per period (collocation points, or output points).
        method : {"collocation", "monodromy"}
            Fourier collocation (dense n x n solve, spectral accuracy), or a
            Radau integration of one period from W(0) = 0 and of the
            homogeneous equation from h(0) = 1, combined as
            ``W(0) = W_p(2 pi) / (1 - h(2 pi))`` (variation of constants).

        Returns
        -------
        tau, w : (n,) float
        """
        if not re_p > 0.0:
            raise ValueError(f"re_p must be > 0 for the periodic solve, got {re_p}; "
                             "use stokes() for Re_p = 0")
        tau, m, d, s, q = self._samples(n)
        if method == "collocation":
            operator = re_p * m[:, None] * fourier_differentiation_matrix(n) + np.diag(d)
            return tau, np.linalg.solve(operator, s + re_p * q)
        if method == "monodromy":
            return tau, self._monodromy(re_p, tau)
        raise ValueError(f"method must be 'collocation' or 'monodromy', got {method!r}")

    def _monodromy(self, re_p: float, tau: np.ndarray) -> np.ndarray:
        from scipy.integrate import solve_ivp  # on first use: the built-ins load with `bem --help`

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            tt = np.array([t])
            c = re_p * self.mass(tt)[0]
            d = self.drag(tt)[0]
            r = self.thrust(tt)[0] + re_p * self.inertial(tt)[0]
            return np.array([(r - d * y[0]) / c, -d * y[1] / c])

        def jac(t: float, y: np.ndarray) -> np.ndarray:
            tt = np.array([t])
            k = self.drag(tt)[0] / (re_p * self.mass(tt)[0])
            return np.diag([-k, -k])

        period = 2.0 * np.pi
        sol = solve_ivp(rhs, (0.0, period), [0.0, 1.0], method="Radau", jac=jac,
                        rtol=1e-11, atol=1e-14, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"monodromy integration failed: {sol.message}")
        w_p_end, h_end = sol.y[:, -1]
        w_start = w_p_end / (1.0 - h_end)
        w_p, h = sol.sol(tau)
        return w_p + w_start * h

    def mean(self, re_p: float, n: int = 256, method: str = "collocation") -> float:
        """``<W>`` over the periodic state at ``re_p`` (trapezoidal = spectral)."""
        return float(np.mean(self.periodic(re_p, n, method)[1]))


def fourier_differentiation_matrix(n: int) -> np.ndarray:
    """Spectral d/dtau on ``n`` (even) equispaced points of [0, 2 pi).

    ``D[i, j] = (1/2) (-1)^(i-j) cot((i-j) h / 2)``, ``h = 2 pi / n``, zero
    diagonal (Trefethen, Spectral Methods in MATLAB, 2000, ch. 3).

    Returns
    -------
    (n, n) float
    """
    h = 2.0 * np.pi / n
    k = np.arange(n)[:, None] - np.arange(n)[None, :]
    off = k != 0
    out = np.zeros((n, n))
    out[off] = 0.5 * (-1.0) ** k[off] / np.tan(k[off] * h / 2.0)
    return out


def spectral_derivative(samples: np.ndarray) -> np.ndarray:
    """d/dtau of 2 pi-periodic samples (n,) by FFT; the Nyquist mode is dropped."""
    n = samples.shape[0]
    wavenumber = np.fft.fftfreq(n, d=1.0 / n)
    if n % 2 == 0:
        wavenumber[n // 2] = 0.0
    return np.real(np.fft.ifft(1j * wavenumber * np.fft.fft(samples)))


# --- settling a closed form -------------------------------------------------

@dataclass(frozen=True)
class SettleRow:
    """One parameter point: the paper's closed form, ERRATA's, the model's.

    Attributes
    ----------
    parameter : str
        The parameter point, e.g. ``"beta=2, eps=0.01"``.
    printed, corrected : float
        Closed forms (paper, ERRATA), same nondimensionalisation as ``reduced``.
    reduced : float
        The reduced model's formal O(Re_p) slope ``<W1>``.
    reduced_finite : float
        ``<W>/Re_p`` of the reduced model's periodic state at ``re_p``.
    re_p : float
        Reynolds number of ``reduced_finite``.
    tolerance : float
        Relative remainder allowed to a closed form at this point (the
        neglected order with its measured coefficient, see the case module).
    scale : float or None
        Divide differences by this instead of ``|reduced|``; for closed forms
        that are 0 (the squirmer), pass the amplitude of the oscillation.
    """

    parameter: str
    printed: float
    corrected: float
    reduced: float
    reduced_finite: float
    re_p: float
    tolerance: float
    scale: float | None = None

    def _difference(self, value: float) -> float:
        if self.scale is None:
            return abs(relative_difference(value, self.reduced))
        return abs(value - self.reduced) / self.scale

    @property
    def rel_printed(self) -> float:
        """``|printed - reduced| / |reduced|`` (or ``/ scale``)."""
        return self._difference(self.printed)

    @property
    def rel_corrected(self) -> float:
        """``|corrected - reduced| / |reduced|`` (or ``/ scale``)."""
        return self._difference(self.corrected)

