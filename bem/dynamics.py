"""Equations of motion of a dense swimmer from sampled hydrodynamic data.

The swimmer's shape history is given as K equispaced samples over one period
(:class:`PeriodSamples`): resistance ``R(t)``, deformation thrust ``F_d(t)``
and mass properties, all in body-frame components about the body frame's
origin P (R and F_d about the samples' ``reference`` points when given).  Between samples every quantity is the trigonometric (FFT)
interpolant of its samples, and time derivatives are the exact derivatives of
that interpolant (:class:`TrigSeries`; bem/DESIGN.md section 4, "Time sampling").

Equations (bem/DESIGN.md section 4; paper eq 2.2-2.3 with gravity as stated below
eq 2.3).  With ``V = (U_P, Omega) = E v`` in body components,

    E^T ( M_P - (-R V + F_d) ) = 0,
    M_P = [ m a_G - m_b g ; xi_G x (m a_G - m_b g) + dH_G/dt ],
    u_G = U_P + Omega x xi_G + d xi_G/dt,   a_G = du_G/dt,
    H_G = I_G Omega + H',

with ``m_b = (rho_p - rho_f) V`` the buoyant mass (the weight less the
buoyancy, acting at the centroid; the inertia is the body's ``m``: the fluid
has none in Stokes flow), where every lab-frame time derivative is taken in body components as
``d/dt a + Omega x a`` and ``g`` in body components is ``Qb^T g_lab``.
Lab kinematics: ``dr_P/dt = Qb U_P``, ``dQb/dt = Qb [Omega]x`` with ``Qb``
the body-to-lab rotation matrix.

Three solutions:

* :func:`stokes_limit` -- no inertia, the weight still acts:
  ``E^T R E v = E^T (F_d + W_g)``, ``W_g = [m_b g; xi_G x m_b g]``.
* :func:`first_order` -- first order in the inertia scale (the density):
  ``v = v0 + v1``, ``E^T R E v1 = -E^T M_P[v0]`` with g = 0.
* :func:`finite_inertia` -- the full ODE integrated to the periodic state
  (scipy's implicit Radau; the mass matrix is solved at every evaluation).
  :func:`integrate` is the same ODE as an initial-value problem.

Net motion over a period ``[t0, t0 + T]`` (all results): net velocity
``(r_P(t0 + T) - r_P(t0)) / T`` and net angular velocity
``rotvec(Qb(t0 + T) Qb(t0)^T) / T``, both in LAB components (the rotation
vector is defined modulo ``2 pi``: the per-period rotation must stay below pi).
For a swimmer that also rotates the lab displacement of a period depends on
the orientation ``Qb(t0)`` at its start; the trajectory's orientations give
it, and ``Qb(t0)^T net`` is the period-invariant body-frame form.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Callable, NamedTuple

import numpy as np
from numba import njit
from scipy.integrate import Radau, solve_ivp
from scipy.linalg import eigh
from scipy.linalg.lapack import dgetrf, dgetrs, zgetrf, zgetrs
from scipy.spatial.transform import Rotation

from bem import linalg
from bem.failures import NotConvergedWarning, NumericalFailure
from bem.rotations import nearest_rotation, skew, transfer

# --------------------------------------------------------------------------
# input


@dataclass(frozen=True)
class PeriodSamples:
    """One period of a swimmer's shape, sampled at K equispaced times t_k = k T / K (k = 0..K-1).

    All vectors in BODY-frame components, about the reference point P (the
    body frame's origin; resistance and thrust about ``reference`` if given).

    Attributes
    ----------
    period : float
        ``T = 2 pi / omega``.
    resistance : (K, 6, 6) float
        ``R(t_k)``: hydrodynamic ``(F, L_c) = -R V`` for rigid motion ``V = (U_c, Omega)``, c the
        sample's ``reference`` point (P by default).
    thrust : (K, 6) float
        ``F_d(t_k) = -int Q^T u' dS``: hydrodynamic ``(F, L_c)`` from the deformation alone.
    mass : float
        ``m`` (constant), the body's mass: its inertia.
    centroid : (K, 3) float
        ``xi_G(t_k) = x_G - x_P``, body frame.
    inertia : (K, 3, 3) float
        ``I_G(t_k)``, body frame.
    internal_momentum : (K, 3) float
        ``H'(t_k)``: angular momentum about G of the deformation velocity ``u'`` alone.
    free : (6, nf) float
        ``E``: columns span the free directions of V (identity for a free swimmer).
    gravity : (3,) float
        Lab-frame ``g`` (zeros for none).
    buoyant_mass : float, optional
        ``m_b = (rho_p - rho_f) V``, the mass gravity acts on (the weight less the buoyancy
        of the displaced fluid, both at the centroid); default ``mass`` (no fluid density).
        Negative for a body lighter than the fluid.
    reference : (K, 3) float, optional
        Body-frame points ``c_k`` about which ``resistance`` and ``thrust``
        are given instead of P (torques about ``c_k``, ``V = (U_c, Omega)``);
        default P (zeros).  A point near the body keeps the digits that the
        moment arm to a far P would round away; :func:`bem.sampling.sample_period`
        gives each shape's volume centroid.  :meth:`about` moves R and F_d.
    """

    period: float
    resistance: np.ndarray
    thrust: np.ndarray
    mass: float
    centroid: np.ndarray
    inertia: np.ndarray
    internal_momentum: np.ndarray
    free: np.ndarray
    gravity: np.ndarray
    reference: np.ndarray | None = None
    buoyant_mass: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.period) and self.period > 0):
            raise ValueError(f"period must be a positive number, got {self.period}")
        if not (np.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"mass must be a non-negative number, got {self.mass}")
        if self.buoyant_mass is None:
            object.__setattr__(self, "buoyant_mass", float(self.mass))
        if not np.isfinite(self.buoyant_mass):
            raise ValueError(f"buoyant_mass must be a finite number, got {self.buoyant_mass}")
        resistance = np.asarray(self.resistance, dtype=float)
        if resistance.ndim != 3 or resistance.shape[1:] != (6, 6) or resistance.shape[0] < 1:
            raise ValueError(f"resistance must be (K, 6, 6), got {resistance.shape}")
        k = resistance.shape[0]
        if self.reference is None:
            object.__setattr__(self, "reference", np.zeros((k, 3)))
        shapes = {"thrust": (k, 6), "centroid": (k, 3), "inertia": (k, 3, 3),
                  "internal_momentum": (k, 3), "gravity": (3,), "reference": (k, 3)}
        arrays = {"resistance": resistance}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(f"{name} must be {shape} for K = {k} samples, got {value.shape}")
            arrays[name] = value
        free = np.asarray(self.free, dtype=float)
        if free.ndim != 2 or free.shape[0] != 6 or not 1 <= free.shape[1] <= 6:
            raise ValueError(f"free must be (6, nf) with 1 <= nf <= 6, got {free.shape}")
        if np.linalg.matrix_rank(free) != free.shape[1]:
            raise ValueError("free must have linearly independent columns (one per free direction)")
        arrays["free"] = free
        for name, value in arrays.items():
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} contains NaN or infinity")
            object.__setattr__(self, name, value)
        symmetric = 0.5 * (resistance + resistance.transpose(0, 2, 1))
        restricted = np.array([b.T @ r @ b for b, r in zip(_free_about(arrays["reference"], free), symmetric)])
        bad = np.flatnonzero(np.linalg.eigvalsh(restricted)[:, 0] <= 0)
        if bad.size:
            raise ValueError(f"E^T R E is not positive definite at sample {bad[0]}: "
                             "check the resistance and the free directions")

    @property
    def weighs(self) -> bool:
        """Whether gravity acts: a nonzero ``gravity`` on a nonzero ``buoyant_mass`` (a neutrally
        buoyant body moves as without gravity)."""
        return bool(np.any(self.gravity != 0) and self.buoyant_mass != 0)

    @property
    def n_samples(self) -> int:
        """Number of samples K of the period."""
        return int(self.resistance.shape[0])

    def about(self, points: np.ndarray) -> "PeriodSamples":
        """The same samples with ``resistance`` and ``thrust`` about the body-frame ``points`` (K, 3).

        The exact rigid transfer of :func:`bem.rotations.transfer`: with
        ``B_k = T(c_k - p_k)`` (``V_c = B V_p``), ``R_p = B^T R_c B`` and
        ``F_d,p = B^T F_d,c``.  ``about(zeros)`` gives R and F_d about P; for
        a P far from the body their rotation blocks keep only the digits
        that the moment arm leaves (see ``reference``).
        """
        points = np.broadcast_to(np.asarray(points, dtype=float), self.reference.shape)
        back = np.array([transfer(c - p) for c, p in zip(self.reference, points)])
        return replace(self, resistance=back.transpose(0, 2, 1) @ self.resistance @ back,
                       thrust=np.einsum("ka,kab->kb", self.thrust, back), reference=points.copy())

    @property
    def times(self) -> np.ndarray:
        """(K,) sample times ``t_k = k T / K``."""
        return self.period * np.arange(self.n_samples) / self.n_samples


def _free_about(points: np.ndarray, free: np.ndarray) -> np.ndarray:
    """(K, 6, nf) orthonormal bases of the free directions ``E`` of P moved to ``points`` (K, 3).

    ``V_c = T(c) V_P`` with ``T`` the rigid transfer of :func:`bem.rotations.transfer`, so the free
    directions about c span ``T(c) E``; orthonormalised (QR, positive diagonal) so that a far
    point does not make the basis ill-conditioned.
    """
    out = []
    for c in points:
        q, r = np.linalg.qr(transfer(c) @ free)
        out.append(q * np.sign(np.diag(r)))
    return np.array(out)


# --------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class MotionResult:
    """Motion of a swimmer over whole periods (Stokes limit or finite inertia).

    Attributes
    ----------
    times : (K,) float
        Sample phases ``t_k`` of the last period, measured from its start.
    v : (K, 6) float
        Generalised velocity ``V = (U_P, Omega)`` at those times, body frame.
    net_velocity : (3,) float
        Lab-frame displacement of P over the last period divided by T.
    net_angular_velocity : (3,) float
        Lab-frame rotation vector of ``Qb(end) Qb(start)^T`` over the last period divided by T.
    trajectory_times : (n_periods K + 1,) float
        Times of the trajectory samples, from 0.
    positions : (n_periods K + 1, 3) float
        Lab position of P, starting at the origin.
    orientations : (n_periods K + 1, 3, 3) float
        Body-to-lab rotation ``Qb``.
    periods : int
        Periods integrated.
    change : float
        Estimated distance of the last period from the periodic state,
        relative to the velocity scale, of the body-fixed working point near
        the body (the mean centroid).  With inertia, no gravity and a fast
        relaxation (``exp(-T / tau) <= STIFF_CONTRACTION``, tau =
        ``relaxation_time``), from the second period on: the period's own
        return of V, ``max|V(end) - V(start)|``, times ``max(1, tau / T + tau
        max|V|)`` (V over the period's samples), divided by ``1 - exp(-T /
        tau)``.  Otherwise: the last period-to-period change of (net motion in
        the body frame at period start, V at period start) divided by the same
        ``1 - exp(-T / tau)``.  NaN after one period; 0 when the state is
        exactly periodic (Stokes limit without gravity).  An estimate of the
        distance of the exact solution: it does not see the integration's own
        error, of order ``rtol`` of the velocity scale.
    success : bool
        The periodic state was reached: ``change < tol``.
    message : str
        One sentence on how the integration ended.
    relaxation_time : float
        Slowest inertial relaxation time, max over samples of the largest
        ``tau`` with ``E^T M E x = tau E^T R E x`` (0 in the Stokes limit).
    re_p : float
        The particle Reynolds number the caller labelled this run with (NaN in the Stokes limit).
    """

    times: np.ndarray
    v: np.ndarray
    net_velocity: np.ndarray
    net_angular_velocity: np.ndarray
    trajectory_times: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    periods: int
    change: float
    success: bool
    message: str
    relaxation_time: float
    re_p: float


@dataclass(frozen=True)
class FirstOrderResult:
    """First-order-in-inertia solution ``V = V0 + V1`` on the samples.

    Attributes
    ----------
    times : (K,) float
        Sample times.
    v0 : (K, 6) float
        Stokes-limit velocity (no inertia, no gravity), body frame.
    v1 : (K, 6) float
        First-order inertial correction at the samples' mass (proportional to it).
    re_p : float
        The Re_p the samples' mass corresponds to (caller's label).
    mean_v1_per_re_p : (6,) float
        ``<V1> / Re_p``, body frame.
    net_velocity0, net_angular_velocity0 : (3,) float
        Lab net motion of V0 over one period starting at ``Qb = I`` (zero for a reciprocal motion).
    net_velocity_per_re_p, net_angular_velocity_per_re_p : (3,) float
        ``d/ds`` at ``s = 0`` of the lab net motion of ``V0 + s V1`` (period
        starting at ``Qb = I``, so lab and body-at-start components agree),
        divided by Re_p.  Computed exactly by the tangent linear kinematics.
    """

    times: np.ndarray
    v0: np.ndarray
    v1: np.ndarray
    re_p: float
    mean_v1_per_re_p: np.ndarray
    net_velocity0: np.ndarray
    net_angular_velocity0: np.ndarray
    net_velocity_per_re_p: np.ndarray
    net_angular_velocity_per_re_p: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """Solution of the finite-inertia initial-value problem (:func:`integrate`).

    Attributes
    ----------
    times : (n,) float
    v : (n, 6) float
        ``V = (U_P, Omega)``, body frame.
    positions : (n, 3) float
        Lab position of P.
    orientations : (n, 3, 3) float
        Body-to-lab rotation ``Qb``.
    """

    times: np.ndarray
    v: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray


# --------------------------------------------------------------------------
# time sampling


@dataclass(frozen=True)
class TrigSeries:
    """Trigonometric interpolant of K equispaced samples of a T-periodic quantity.

    ``f(t) = Re sum_n c_n exp(i n omega t)`` with ``c = fft(samples) / K`` and
    ``n`` the FFT wavenumbers; for even K the Nyquist mode becomes
    ``c_{K/2} cos(K omega t / 2)``, whose derivatives vanish at the samples
    (the usual spectral-differentiation rule).  Exact for trigonometric
    polynomials of degree below K/2.

    Attributes
    ----------
    period : float
    coefficients : (K, ...) complex
    """

    period: float
    coefficients: np.ndarray

    @classmethod
    def from_samples(cls, values: np.ndarray, period: float) -> "TrigSeries":
        """Interpolant of ``values`` (K, ...) sampled at ``t_k = k T / K``."""
        values = np.asarray(values, dtype=float)
        return cls(period, np.fft.fft(values, axis=0) / values.shape[0])

    def __call__(self, t: float | np.ndarray, derivative: int = 0) -> np.ndarray:
        """Value (or ``derivative``-th time derivative) at ``t``: shape ``(...)`` or ``(len(t), ...)``."""
        return self.jet(t, derivative)[derivative]

    def __post_init__(self) -> None:
        k = self.coefficients.shape[0]
        object.__setattr__(self, "_wave", 2j * np.pi / self.period * np.fft.fftfreq(k, 1.0 / k))
        object.__setattr__(self, "_stacks", {})

    def stack(self, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What :func:`_trig_sum` evaluates the value and derivatives up to ``order`` from: the angular
        wavenumbers ``n omega`` (K,) and the real and imaginary parts (K, (order + 1) M) of the
        coefficients of each derivative, ``(i n omega)^j c_n``, side by side (M values per sample)."""
        stack = self._stacks.get(order)
        if stack is None:
            c = self.coefficients.reshape(self.coefficients.shape[0], -1)
            both = np.concatenate([self._wave[:, None] ** j * c for j in range(order + 1)], axis=1)
            stack = (np.ascontiguousarray(self._wave.imag), np.ascontiguousarray(both.real),
                     np.ascontiguousarray(both.imag))
            self._stacks[order] = stack
        return stack

    def jet(self, t: float | np.ndarray, order: int) -> list[np.ndarray]:
        """Value and time derivatives up to ``order`` at ``t`` (one compiled sum over the
        wavenumbers of the derivatives' coefficients side by side, :func:`_trig_sum`); contiguous
        arrays."""
        times = np.asarray(t, dtype=float)
        values = _trig_sum(np.ascontiguousarray(times.reshape(-1)), *self.stack(order))
        values = values.reshape(times.shape + (order + 1, -1))
        shape = times.shape + self.coefficients.shape[1:]
        return [np.ascontiguousarray(values[..., j, :]).reshape(shape) for j in range(order + 1)]


@njit(cache=True)
def _trig_sum(times, wavenumbers, real, imaginary):
    """``Re sum_n (real + i imaginary)[n, :] exp(i wavenumbers[n] t)`` (n_times, M) at each of ``times``:
    the evaluation of :meth:`TrigSeries.jet` (its numpy form, a complex exponential and a product,
    took 60 microseconds a time for a period's data, called some ten thousand times a period)."""
    out = np.zeros((times.shape[0], real.shape[1]))
    for a in range(times.shape[0]):
        for n in range(wavenumbers.shape[0]):
            angle = times[a] * wavenumbers[n]
            c, s = math.cos(angle), math.sin(angle)
            for j in range(real.shape[1]):
                out[a, j] += c * real[n, j] - s * imaginary[n, j]
    return out


class _Instant(NamedTuple):
    """Interpolated shape data at one time or a batch of times (leading axes ...)."""

    R: np.ndarray    # (..., 6, 6)
    Fd: np.ndarray   # (..., 6)
    xi: np.ndarray   # (..., 3) and its first and second time derivatives
    dxi: np.ndarray
    d2xi: np.ndarray
    I: np.ndarray    # (..., 3, 3) and its time derivative
    dI: np.ndarray
    H: np.ndarray    # (..., 3) internal momentum H' and its time derivative
    dH: np.ndarray


class _History:
    """Trigonometric interpolation of all sampled shape data (one packed series)."""

    _layout = (("R", (6, 6)), ("Fd", (6,)), ("xi", (3,)), ("I", (3, 3)), ("H", (3,)))
    _ends = np.cumsum([math.prod(shape) for _, shape in _layout]).tolist()
    _fields = {name: (slice(end - math.prod(shape), end), shape) for (name, shape), end in zip(_layout, _ends)}

    def __init__(self, samples: PeriodSamples) -> None:
        fields = (samples.resistance, samples.thrust, samples.centroid, samples.inertia,
                  samples.internal_momentum)
        packed = np.concatenate([f.reshape(samples.n_samples, -1) for f in fields], axis=1)
        self.series = TrigSeries.from_samples(packed, samples.period)

    def _field(self, packed: np.ndarray, name: str) -> np.ndarray:
        where, shape = self._fields[name]
        return packed[..., where].reshape(packed.shape[:-1] + shape)

    def offsets(self) -> np.ndarray:
        """Where each field starts in a packed row of :meth:`at`'s values (R, F_d, xi, I, H) and the row's
        length, for the compiled right-hand side (:func:`_inertial_rate`)."""
        return np.array([self._fields[name][0].start for name, _ in self._layout] + [self._ends[-1]])

    def at(self, t: float | np.ndarray) -> _Instant:
        p0, p1, p2 = self.series.jet(t, 2)
        f = self._field
        return _Instant(f(p0, "R"), f(p0, "Fd"), f(p0, "xi"), f(p1, "xi"), f(p2, "xi"), f(p0, "I"), f(p1, "I"),
                        f(p0, "H"), f(p1, "H"))


# --------------------------------------------------------------------------
# mechanics


# The mechanics of one instant are a few dozen products of 3-vectors and one 6 x 6 solve, evaluated
# some ten thousand times per period by the implicit integrator: as numpy calls on 3-vectors they
# took 0.5 ms an evaluation (about 5 s of a 30 s period), as compiled loops a few microseconds.
# The batched forms (first order, Stokes limit) loop over the same rows.  Plain loops throughout:
# numba's matrix products and np.linalg.solve call LAPACK through bindings that took 30 s to compile
# for these few lines.


@njit(cache=True)
def _cross_into(out, a, b, scale):
    """``out += scale (a x b)`` for 3-vectors."""
    out[0] += scale * (a[1] * b[2] - a[2] * b[1])
    out[1] += scale * (a[2] * b[0] - a[0] * b[2])
    out[2] += scale * (a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _matvec_into(out, a, x):
    """``out += a x`` for a (n, m) and x (m,)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i] += a[i, j] * x[j]


@njit(cache=True)
def _weight_into(out, mass, xi, g_body):
    """``out = W_g = [m_b g; xi_G x m_b g]`` (6,) about P, body frame (``mass``: the buoyant mass m_b)."""
    out[:] = 0.0
    for i in range(3):
        out[i] = mass * g_body[i]
    _cross_into(out[3:], xi, g_body, mass)


@njit(cache=True)
def _rate_into(out, mass, xi, dxi, d2xi, inertia, d_inertia, h, dh, V, dV):
    """``out = M_P`` (6,), the inertial part (g = 0) of the momentum rate about P, body frame.

    ``V``, ``dV``: generalised velocity and its body-component time derivative;
    lab derivatives as ``d/dt a + Omega x a`` (bem/DESIGN.md section 4):
    ``u_G = U + W x xi + xi'``, ``a_G = U' + W' x xi + W x xi' + xi'' + W x u_G``,
    ``H_G = I W + H'``, ``dH_G = I' W + I W' + H'' + W x H_G``,
    ``M_P = [m a_G; xi x m a_G + dH_G]``.
    """
    W, dW = V[3:], dV[3:]
    u_G = np.empty(3)
    a_G = np.empty(3)
    H_G = np.empty(3)
    dH_G = np.empty(3)
    for i in range(3):
        u_G[i] = V[i] + dxi[i]
        a_G[i] = dV[i] + d2xi[i]
        H_G[i] = h[i]
        dH_G[i] = dh[i]
    _cross_into(u_G, W, xi, 1.0)
    _cross_into(a_G, dW, xi, 1.0)
    _cross_into(a_G, W, dxi, 1.0)
    _cross_into(a_G, W, u_G, 1.0)
    _matvec_into(H_G, inertia, W)
    _matvec_into(dH_G, d_inertia, W)
    _matvec_into(dH_G, inertia, dW)
    _cross_into(dH_G, W, H_G, 1.0)
    for i in range(3):
        out[i] = mass * a_G[i]
        out[3 + i] = dH_G[i]
    _cross_into(out[3:], xi, a_G, mass)


@njit(cache=True)
def _weights(mass, xi, g_body):
    """:func:`_weight_into` row by row: ``xi``, ``g_body`` (n, 3) -> (n, 6)."""
    out = np.empty((xi.shape[0], 6))
    for n in range(xi.shape[0]):
        _weight_into(out[n], mass, xi[n], g_body[n])
    return out


@njit(cache=True)
def _momentum_rates(mass, xi, dxi, d2xi, inertia, d_inertia, h, dh, V, dV):
    """:func:`_rate_into` row by row (leading axis n of every argument) -> (n, 6)."""
    out = np.empty((xi.shape[0], 6))
    for n in range(xi.shape[0]):
        _rate_into(out[n], mass, xi[n], dxi[n], d2xi[n], inertia[n], d_inertia[n], h[n], dh[n], V[n], dV[n])
    return out


@njit(cache=True)
def _mass_matrix(mass, xi, inertia):
    """Rigid-body mass matrix about P (6, 6): the ``dV`` coefficient of :func:`_rate_into`.

    ``[[m I, -m [xi]x], [m [xi]x, I_G - m [xi]x^2]]`` (the lower-right block
    is the parallel-axis inertia about P).
    """
    x = np.zeros((3, 3))
    x[0, 1], x[0, 2], x[1, 2] = -xi[2], xi[1], -xi[0]
    x[1, 0], x[2, 0], x[2, 1] = xi[2], -xi[1], xi[0]
    out = np.zeros((6, 6))
    for i in range(3):
        out[i, i] = mass
        for j in range(3):
            out[i, 3 + j] = -mass * x[i, j]
            out[3 + i, j] = mass * x[i, j]
            out[3 + i, 3 + j] = inertia[i, j]
            for k in range(3):
                out[3 + i, 3 + j] -= mass * x[i, k] * x[k, j]
    return out


@njit(cache=True)
def _solve_spd(a, b):
    """``a^-1 b`` for a small symmetric positive definite ``a`` (Cholesky, a and b unchanged)."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        low[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            e = a[i, j]
            for k in range(j):
                e -= low[i, k] * low[j, k]
            low[i, j] = e / low[j, j]
    x = b.copy()
    for i in range(n):
        for k in range(i):
            x[i] -= low[i, k] * x[k]
        x[i] /= low[i, i]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            x[i] -= low[k, i] * x[k]
        x[i] /= low[i, i]
    return x


@njit(cache=True)
def _acceleration(mass, buoyant_mass, R, Fd, xi, dxi, d2xi, inertia, d_inertia, h, dh, E, v, g_body):
    """``dv/dt = (E^T M E)^-1 E^T (-R V + F_d + W_g - M_P[V, 0])`` with ``V = E v`` (one instant);
    ``W_g`` of the buoyant mass, M and M_P of the mass."""
    V = np.zeros(6)
    _matvec_into(V, E, v)
    weight = np.empty(6)
    _weight_into(weight, buoyant_mass, xi, g_body)
    rate = np.empty(6)
    _rate_into(rate, mass, xi, dxi, d2xi, inertia, d_inertia, h, dh, V, np.zeros(6))
    force = np.empty(6)
    for i in range(6):
        force[i] = Fd[i] + weight[i] - rate[i]
        for j in range(6):
            force[i] -= R[i, j] * V[j]
    nf = E.shape[1]
    M = _mass_matrix(mass, xi, inertia)
    reduced = np.zeros((nf, nf))
    rhs = np.zeros(nf)
    for i in range(nf):
        for a in range(6):
            rhs[i] += E[a, i] * force[a]
            for j in range(nf):
                for b in range(6):
                    reduced[i, j] += E[a, i] * M[a, b] * E[b, j]
    return _solve_spd(reduced, rhs)


@njit(cache=True)
def _inertial_rate(t, y, wavenumbers, real, imaginary, offsets, mass, buoyant_mass, E, gravity):
    """``d/dt (v, r, Qb)`` of the finite-inertia ODE at ``t`` (:meth:`_Model.inertial_rhs`), in one call:
    the shape data from the packed trigonometric series (``wavenumbers``, ``real``, ``imaginary``:
    :meth:`TrigSeries.stack` of order 2; fields at ``offsets``, :meth:`_History.offsets`),
    :func:`_acceleration`, and ``dr/dt = Qb U``, ``dQb/dt = Qb [Omega]x``."""
    packed = _trig_sum(np.array([t]), wavenumbers, real, imaginary)[0]
    r, fd, x, i, h, m = offsets

    def field(order, start, size):
        return packed[order * m + start:order * m + start + size].copy()

    nf = E.shape[1]
    v = y[:nf].copy()
    Q = y[nf + 3:nf + 12].copy().reshape(3, 3)
    g_body = np.zeros(3)
    for a in range(3):
        for b in range(3):
            g_body[a] += Q[b, a] * gravity[b]
    out = np.empty(nf + 12)
    out[:nf] = _acceleration(mass, buoyant_mass, field(0, r, 36).reshape(6, 6), field(0, fd, 6), field(0, x, 3),
                             field(1, x, 3), field(2, x, 3), field(0, i, 9).reshape(3, 3),
                             field(1, i, 9).reshape(3, 3), field(0, h, 3), field(1, h, 3), E, v, g_body)
    V = np.zeros(6)
    _matvec_into(V, E, v)
    out[nf:] = 0.0
    _pose_rate_into(out[nf:], Q, V)
    return out


@njit(cache=True)
def _tangent_rate(t, y, wavenumbers, real, imaginary):
    """``d/dt (r, Qb, dr, dQb)`` of :func:`first_order`'s kinematics and their tangent at ``t``:
    ``Qb U0``, ``Qb [Omega0]x``, ``dQb U0 + Qb U1``, ``dQb [Omega0]x + Qb [Omega1]x`` (``Qb``, ``dQb``
    row-major), ``(V0, V1)`` (12,) from their trigonometric series (:meth:`TrigSeries.stack` of order 0)."""
    V = _trig_sum(np.array([t]), wavenumbers, real, imaginary)[0]
    Q = y[3:12].copy().reshape(3, 3)
    dQ = y[15:24].copy().reshape(3, 3)
    out = np.zeros(24)
    _pose_rate_into(out[:12], Q, V[:6])
    _pose_rate_into(out[12:], dQ, V[:6])
    _pose_rate_into(out[12:], Q, V[6:])
    return out


@njit(cache=True)
def _pose_rate_into(out, Q, V):
    """``out[:3] += Q U`` and ``out[3:12] += Q [Omega]x`` (row-major) for ``V = (U, Omega)``: the rate
    of a pose ``(r, Qb)`` moving with body-frame V, or of its tangent."""
    S = np.array([[0.0, -V[5], V[4]], [V[5], 0.0, -V[3]], [-V[4], V[3], 0.0]])  # [Omega]x
    for a in range(3):
        out[a] += Q[a, 0] * V[0] + Q[a, 1] * V[1] + Q[a, 2] * V[2]
        for b in range(3):
            out[3 + 3 * a + b] += Q[a, 0] * S[0, b] + Q[a, 1] * S[1, b] + Q[a, 2] * S[2, b]


def _rows(a: np.ndarray, lead: tuple[int, ...], core: tuple[int, ...]) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(a, lead + core), dtype=float).reshape((-1,) + core)


def _weight(mass: float, xi: np.ndarray, g_body: np.ndarray) -> np.ndarray:
    """Weight less buoyancy about P, ``W_g = [m_b g; xi_G x m_b g]`` (..., 6), body frame
    (broadcasting; ``mass`` the buoyant mass m_b)."""
    lead = np.broadcast_shapes(xi.shape[:-1], np.shape(g_body)[:-1])
    return _weights(float(mass), _rows(xi, lead, (3,)), _rows(g_body, lead, (3,))).reshape(lead + (6,))


def _momentum_rate(mass: float, s: _Instant, V: np.ndarray, dV: np.ndarray) -> np.ndarray:
    """Inertial part (g = 0) of the momentum rate about P, ``M_P`` (..., 6), body frame
    (:func:`_rate_into`, broadcasting over the leading axes)."""
    lead = np.broadcast_shapes(s.xi.shape[:-1], V.shape[:-1], dV.shape[:-1])
    vectors = [_rows(a, lead, (3,)) for a in (s.xi, s.dxi, s.d2xi)]
    return _momentum_rates(float(mass), *vectors, _rows(s.I, lead, (3, 3)), _rows(s.dI, lead, (3, 3)),
                           _rows(s.H, lead, (3,)), _rows(s.dH, lead, (3,)), _rows(V, lead, (6,)),
                           _rows(dV, lead, (6,))).reshape(lead + (6,))


class _Model:
    """Samples plus their interpolants; the right-hand sides of the equations of motion.

    The equations are solved about a working point W fixed in the body frame
    near the body (``point``: the period mean of the centroid), not about P:
    with P far from the body, the velocity of P and the resistance and mass
    matrix about P are dominated by the moment arm, and the integration
    would work on the rounding of those terms.  ``samples`` are the caller's
    data moved from their reference points c_k to W by the exact rigid
    transfer ``T`` of :func:`bem.rotations.transfer` (``V_W = T V_c``,
    ``(F, L_c) = T^T (F, L_W)``), so ``R_W = T^-T R_c T^-1``,
    ``F_d,W = T^-T F_d,c``, ``xi_W = xi_G - W``, and ``E_W`` an orthonormal
    basis of ``T(W) E``; :meth:`velocity_of_p` and :meth:`position_of_p`
    move the results back to P.
    """

    def __init__(self, samples: PeriodSamples) -> None:
        self.point = samples.centroid.mean(axis=0)
        self.samples = replace(samples.about(self.point), centroid=samples.centroid - self.point,
                               free=_free_about(self.point[None], samples.free)[0],
                               reference=np.zeros_like(samples.reference))
        self.E = np.ascontiguousarray(self.samples.free)
        self.nf = self.E.shape[1]
        self.history = _History(self.samples)
        self._rate_data = (*self.history.series.stack(2), self.history.offsets(), float(self.samples.mass),
                           float(self.samples.buoyant_mass), self.E, self.samples.gravity)

    def velocity_of_p(self, V: np.ndarray) -> np.ndarray:
        """``V_P = T^-1 V_W`` (..., 6)."""
        return V @ transfer(-self.point).T

    def position_of_p(self, r: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """Lab position of P (n, 3) from that of W, ``r_P = r_W - (Qb - Qb[0]) W`` (both start at the origin)."""
        return r - (Q - Q[0]) @ self.point

    def restricted_solve(self, R: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """``V = E (E^T R E)^-1 E^T rhs`` (batched over leading axes)."""
        E = self.E
        v = np.linalg.solve(E.T @ R @ E, (rhs @ E)[..., None])[..., 0]
        return v @ E.T

    def stokes_velocity(self, s: _Instant, g_body: np.ndarray) -> np.ndarray:
        """Stokes-limit ``V`` (..., 6) with the weight for body-frame gravity ``g_body``."""
        return self.restricted_solve(s.R, s.Fd + _weight(self.samples.buoyant_mass, s.xi, g_body))

    def velocity_scale(self) -> float:
        """Typical |V| entry: Stokes velocity of the thrust and of the weight, at least
        :data:`VELOCITY_FLOOR` body sizes per period (the size ``sqrt(3/4 tr R_OO / tr R_UU)``
        about W, the radius of a sphere; it needs no mass)."""
        s = self.history.at(self.samples.times)
        g = np.linalg.norm(self.samples.gravity)
        scale = max(np.abs(self.stokes_velocity(s, np.zeros(3))).max(),
                    max(np.abs(self.stokes_velocity(s, g * e)).max() for e in np.eye(3)),
                    np.abs(s.dxi).max())
        r = self.samples.resistance[0]
        size = np.sqrt(0.75 * np.trace(r[3:, 3:]) / np.trace(r[:3, :3]))
        return float(max(scale, VELOCITY_FLOOR * size / self.samples.period))

    def relaxation_time(self) -> float:
        """Largest ``tau`` of ``E^T M E x = tau E^T R E x`` over the samples."""
        E, m = self.E, self.samples.mass
        s = self.samples
        taus = [eigh(E.T @ _mass_matrix(m, xi, inertia) @ E, E.T @ (0.5 * (R + R.T)) @ E, eigvals_only=True)[-1]
                for R, xi, inertia in zip(s.resistance, s.centroid, s.inertia)]
        return float(max(taus))

    def _acceleration(self, s: _Instant, v: np.ndarray, Q: np.ndarray) -> np.ndarray:
        """``dv/dt`` (nf,) at shape ``s`` (one instant), velocity ``v``, orientation ``Q``
        (:func:`_acceleration`)."""
        return _acceleration(float(self.samples.mass), float(self.samples.buoyant_mass), s.R, s.Fd, s.xi, s.dxi,
                             s.d2xi, s.I, s.dI, s.H, s.dH, self.E, np.ascontiguousarray(v),
                             Q.T @ self.samples.gravity)

    def inertial_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """``d/dt (v, r_P, Qb)`` of the finite-inertia ODE; ``y = (v (nf), r_P (3), Qb (9, row-major))``
        (:func:`_inertial_rate`)."""
        return _inertial_rate(float(t), y, *self._rate_data)

    def inertial_jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """Exact Jacobian of :meth:`inertial_rhs` (Radau's finite-difference one stalls on the r_P columns).

        The acceleration is quadratic in v and linear in Qb with no cross
        term, so a central difference of any step is exact column by column;
        the kinematic blocks are written out (``Qb`` flattened row-major).
        """
        s, nf, E = self.history.at(t), self.nf, self.E
        v, Q = y[:nf], y[nf + 3:].reshape(3, 3)
        V = E @ v
        step = max(np.abs(V).max(), 1.0)
        J = np.zeros((nf + 12, nf + 12))
        for j in range(nf):
            dv = np.zeros(nf)
            dv[j] = step
            J[:nf, j] = (self._acceleration(s, v + dv, Q) - self._acceleration(s, v - dv, Q)) / (2 * step)
            J[nf:nf + 3, j] = Q @ E[:3, j]
            J[nf + 3:, j] = (Q @ skew(E[3:, j])).ravel()
        if self.samples.weighs:
            for j in range(9):
                dQ = np.zeros(9)
                dQ[j] = 1.0
                dQ = dQ.reshape(3, 3)
                J[:nf, nf + 3 + j] = (self._acceleration(s, v, Q + dQ) - self._acceleration(s, v, Q - dQ)) / 2
        J[nf:nf + 3, nf + 3:] = np.kron(np.eye(3), V[:3])
        J[nf + 3:, nf + 3:] = np.kron(np.eye(3), skew(V[3:]).T)
        return J

    def stokes_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """``d/dt (r_P, Qb)`` in the Stokes limit; ``y = (r_P (3), Qb (9, row-major))``."""
        Q = y[3:].reshape(3, 3)
        V = self.stokes_velocity(self.history.at(t), Q.T @ self.samples.gravity)
        return np.concatenate([Q @ V[:3], (Q @ skew(V[3:])).ravel()])


# --------------------------------------------------------------------------
# kinematics helpers


def _net_motion(r0: np.ndarray, Q0: np.ndarray, r1: np.ndarray, Q1: np.ndarray, period: float):
    """Lab net velocity and net angular velocity (rotation vector of ``Q1 Q0^T``) over one period."""
    rotation = Rotation.from_matrix(nearest_rotation(Q1 @ Q0.T)).as_rotvec()
    return (r1 - r0) / period, rotation / period


def _inverse_left_jacobian(phi: np.ndarray) -> np.ndarray:
    """Inverse left Jacobian of SO(3) at rotation vector ``phi``: ``d phi = J^-1 w`` for ``dQ Q^T = [w]x``.

    ``J^-1 = I - [phi]/2 + (1/th^2 - (1 + cos th)/(2 th sin th)) [phi]^2``,
    the standard closed form for SO(3) with ``exp([phi + d phi]) ~ exp([J d phi]) exp([phi])``
    (checked in tests/test_dynamics.py against a central difference of the
    nonlinear kinematics).  The coefficient tends to 1/12 as th -> 0; singular at th = pi.
    """
    theta = np.linalg.norm(phi)
    if theta < 1e-4:
        c = 1.0 / 12 + theta**2 / 720
    else:
        c = 1 / theta**2 - (1 + np.cos(theta)) / (2 * theta * np.sin(theta))
    x = skew(phi)
    return np.eye(3) - 0.5 * x + c * x @ x


class _Radau(Radau):
    """scipy's Radau, its (nf + 12)-square LU factorizations and solves by the LAPACK routines
    ``lu_factor`` and ``lu_solve`` call, without their checks of the arguments (finite entries,
    shapes, batches), which took half of the integration's own time here; the same numbers."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.lu, self.solve_lu = self._factor, self._solve_factored

    def _factor(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.nlu += 1
        lu, piv, info = (zgetrf if np.iscomplexobj(a) else dgetrf)(a, overwrite_a=True)
        if info < 0:
            raise NumericalFailure(f"the time integration (Radau) passed LAPACK getrf a bad argument {-info}")
        return lu, piv

    @staticmethod
    def _solve_factored(factor: tuple[np.ndarray, np.ndarray], b: np.ndarray) -> np.ndarray:
        lu, piv = factor
        x, info = (zgetrs if np.iscomplexobj(lu) else dgetrs)(lu, piv, b, overwrite_b=True)
        if info < 0:
            raise NumericalFailure(f"the time integration (Radau) passed LAPACK getrs a bad argument {-info}")
        return x


def _solve(fun: Callable, y0: np.ndarray, t_eval: np.ndarray, method: str | type, rtol: float,
           atol: np.ndarray | float, **options) -> np.ndarray:
    """solve_ivp on ``[t_eval[0], t_eval[-1]]``, states at ``t_eval`` (n, len(y0))."""
    sol = solve_ivp(fun, (t_eval[0], t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                    **options)
    if not sol.success:
        raise NumericalFailure(f"the time integration ({method}) failed: {sol.message}")
    return sol.y.T


def _check_rtol(rtol: float) -> None:
    if not 1e-13 <= rtol < 1:
        raise ValueError(f"rtol must be in [1e-13, 1), got {rtol}")


def _orientation(initial_orientation: np.ndarray | None) -> np.ndarray:
    if initial_orientation is None:
        return np.eye(3)
    Q = np.asarray(initial_orientation, dtype=float)
    if Q.shape != (3, 3) or not np.allclose(Q @ Q.T, np.eye(3), atol=1e-10) or np.linalg.det(Q) <= 0:
        raise ValueError("initial_orientation must be a 3 x 3 rotation matrix (orthogonal, det +1)")
    return Q


# --------------------------------------------------------------------------
# the three solutions


VELOCITY_FLOOR = 1e-6
"""Velocities below this many body sizes per period are round-off: the floor of the velocity
scale that sets the integrators' absolute tolerances and the periodic-state test.  Without it a
stroke that nothing drives at the samples (thrust, weight and shape velocity zero to rounding)
had a scale of 1e-17 and the implicit integrator resolved the rounding noise, for hours."""


STIFF_CONTRACTION = 1e-3
"""Largest contraction ``exp(-T / tau)`` of the period map for which a finite-Re_p period without
gravity is judged by its own return of V (:func:`_run_periods`): relaxation at least 6.9 times
faster than the period.  An error in a rotation rate, ``dOmega = dL / I``, grows within a period
only where the inertia falls faster than ``I_max / tau`` (its angular momentum error dL decays at
rate ``k / I``, k the rotational resistance, ``tau = I_max / k``): here faster than
``6.9 I_max / T``, which an inertia varying by one harmonic cannot do (at most
``pi I_max / T``, for a variation by the whole inertia).  At tau ~ T an inertia varying tenfold
let the error grow so, and the own-return estimate with a spread factor of U alone fell 1.7
times short (``tests/test_dynamics.py``): those runs keep the period-to-period test."""


def _run_periods(model: _Model, step: Callable, state: np.ndarray, periods: int, tol: float,
                 relaxation_time: float, scale: float, re_p: float) -> MotionResult:
    """Integrate whole periods until the estimated distance to the periodic state is below ``tol``.

    ``step(state, t_eval) -> (V (n, 6), r (n, 3), Q (n, 3, 3), end_state)`` of the
    working point W (:class:`_Model`); the convergence test is on W's motion,
    the result is P's.

    The distance is estimated in units of ``scale``, with the contraction
    ``c = exp(-T / relaxation_time)`` of the period map.  With inertia, no
    gravity and a stiff period (``c <= STIFF_CONTRACTION``), from the second
    period on: the ODE's velocity does not depend on position or orientation,
    so the period map acts on V alone, and a period that starts at V_n and
    ends at V_n+1 starts about ``|V_n+1 - V_n| / (1 - c)`` from the periodic
    V; its net motion is as close times ``max(1, tau / T + tau max|V|)`` (a
    start error dV decaying as ``exp(-t / tau)`` moves W by ``tau dU`` and
    turns it by ``tau dOmega``, which turns W's velocity and rotation by
    ``tau dOmega |U|`` and ``tau dOmega |Omega|``).  The period is judged by
    itself, one period earlier than by the period-to-period test: from rest,
    a run with ``c`` below ``tol`` stops after its second period.  Otherwise
    (gravity turns V with the orientation; the Stokes limit's orientation
    does not relax; a slow relaxation, where a time-varying inertia can let
    an error grow within the period before it decays) the estimate is the
    period-to-period change of (body-frame net motion, V at the start) over
    ``1 - c``.
    """
    samples = model.samples
    T = samples.period
    phases = np.append(samples.times, T)
    contraction = np.exp(-T / relaxation_time) if relaxation_time > 0 else 0.0
    stiff = relaxation_time > 0 and contraction <= STIFF_CONTRACTION and not samples.weighs
    times, positions, orientations = [], [], []
    previous, change = None, np.nan
    for n in range(periods):
        V, r, Q, state = step(state, n * T + phases)
        first = 0 if n == 0 else 1
        times.append(n * T + phases[first:])
        positions.append(r[first:])
        orientations.append(Q[first:])
        if stiff:  # the first period has no estimate (change stays NaN), as below
            if n > 0:
                reach = max(1.0, relaxation_time / T + relaxation_time * np.abs(V).max())
                change = float(reach * np.abs(V[-1] - V[0]).max() / scale / (1 - contraction))
        else:
            net, spin = _net_motion(r[0], Q[0], r[-1], Q[-1], T)
            current = np.concatenate([Q[0].T @ net, Q[0].T @ spin, V[0]])
            if previous is not None:
                change = float(np.abs(current - previous).max() / scale / (1 - contraction))
            previous = current
        if change < tol:
            break
    orientations = np.concatenate(orientations)
    positions = model.position_of_p(np.concatenate(positions), orientations)
    start = positions.shape[0] - samples.n_samples - 1
    net, spin = _net_motion(positions[start], orientations[start], positions[-1], orientations[-1], T)
    success = bool(change < tol)
    message = (f"periodic state reached after {n + 1} period(s) (distance {change:.1e} < {tol:.0e})" if success
               else f"periodic state NOT reached in {n + 1} period(s): distance {change:.1e} >= {tol:.0e}")
    if not success:
        warnings.warn(message, NotConvergedWarning, stacklevel=3)
    return MotionResult(samples.times, model.velocity_of_p(V[:-1]), net, spin, np.concatenate(times), positions,
                        orientations, n + 1, change, success, message, relaxation_time, re_p)


@linalg.one_blas_thread()
def stokes_limit(samples: PeriodSamples, periods: int = 50, tol: float = 1e-9,
                 initial_orientation: np.ndarray | None = None, rtol: float = 1e-10) -> MotionResult:
    """Motion without inertia: ``E^T R E v = E^T (F_d + W_g)`` at every t.

    Without gravity V depends on the shape alone and is periodic from the
    first period (``change = 0``, one period integrated).  With gravity the
    weight in body components ``Qb^T g`` makes this an ODE for Qb, integrated
    for up to ``periods`` periods until ``change < tol`` (here the plain
    period-to-period change: there is no inertial relaxation time to correct
    it with, so a slow reorientation can stop early; raise ``tol`` strictness
    or compare runs with more periods).

    Parameters
    ----------
    samples : PeriodSamples
    periods : int
        Maximum number of periods (used only with gravity).
    tol : float
        Stopping tolerance on ``MotionResult.change`` (with gravity).
    initial_orientation : (3, 3) float, optional
        ``Qb(0)``; identity by default.
    rtol : float
        Relative tolerance of the kinematics integration (DOP853).
    """
    _check_rtol(rtol)
    if periods < 1:
        raise ValueError(f"periods must be >= 1, got {periods}")
    model = _Model(samples)
    scale = model.velocity_scale()
    gravity = samples.weighs
    atol = rtol * np.concatenate([np.full(3, scale * samples.period), np.ones(9)])

    def step(y0, t_eval):
        y0 = np.concatenate([y0[:3], nearest_rotation(y0[3:].reshape(3, 3)).ravel()])
        y = _solve(model.stokes_rhs, y0, t_eval, "DOP853", rtol, atol)
        Q = y[:, 3:].reshape(-1, 3, 3)
        V = model.stokes_velocity(model.history.at(t_eval), np.einsum("nji,j->ni", Q, samples.gravity))
        return V, y[:, :3], Q, y[-1]

    y0 = np.concatenate([np.zeros(3), _orientation(initial_orientation).ravel()])
    if not gravity:  # V depends on the shape alone: periodic from the first period
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotConvergedWarning)
            result = _run_periods(model, step, y0, 1, tol, 0.0, scale, np.nan)
        return replace(result, change=0.0, success=True, message="periodic from the first period (no gravity)")
    return _run_periods(model, step, y0, periods, tol, 0.0, scale, np.nan)


@linalg.one_blas_thread()
def first_order(samples: PeriodSamples, re_p: float, rtol: float = 1e-11) -> FirstOrderResult:
    """First order in inertia: ``V = V0 + V1``, ``E^T R E v1 = -E^T M_P[V0]`` (g = 0).

    ``M_P[V0]`` is the inertial momentum rate (:func:`_momentum_rate`)
    evaluated on V0, its spectral time derivative and the prescribed
    deformation at each sample; V1 is proportional to the mass, i.e. to Re_p.
    The lab net motion is nonlinear in (U, Omega) when the swimmer rotates:
    its first-order slope is the derivative at ``s = 0`` of the net motion of
    ``V0 + s V1`` over one period from ``Qb = I``, computed by integrating the
    tangent linear kinematics ``d(dr)/dt = dQ U0 + Q U1``,
    ``d(dQ)/dt = dQ [Omega0]x + Q [Omega1]x`` alongside the pose, and mapping
    ``dQ(T)`` to the rotation vector through the inverse left Jacobian.

    Parameters
    ----------
    samples : PeriodSamples
        Must have zero gravity (the weight's effect on the orientation is not
        an inertial correction; use :func:`finite_inertia`).
    re_p : float
        The Re_p the samples' mass corresponds to; results are reported per unit Re_p.
    rtol : float
        Relative tolerance of the kinematics integration (DOP853).
    """
    if not (np.isfinite(re_p) and re_p > 0):
        raise ValueError(f"re_p must be a positive number, got {re_p}")
    if samples.weighs:
        raise ValueError("first_order needs gravity = 0 (or neutral buoyancy): use finite_inertia (or stokes_limit) "
                         "with gravity")
    _check_rtol(rtol)
    model = _Model(samples)
    T, times = samples.period, samples.times
    s = model.history.at(times)
    V0 = model.stokes_velocity(s, np.zeros(3))
    dV0 = TrigSeries.from_samples(V0, T)(times, 1)
    V1 = model.restricted_solve(s.R, -_momentum_rate(samples.mass, s, V0, dV0))
    velocities = TrigSeries.from_samples(np.concatenate([V0, V1], axis=1), T).stack(0)

    def rhs(t, y):
        return _tangent_rate(float(t), y, *velocities)

    scale0 = model.velocity_scale()
    scale1 = float(np.abs(V1).max()) or scale0
    atol = rtol * np.concatenate([np.full(3, scale0 * T), np.ones(9),
                                  np.full(3, scale1 * T), np.full(9, scale1 / scale0)])
    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), np.zeros(12)])
    y = _solve(rhs, y0, np.array([0.0, T]), "DOP853", rtol, atol)[-1]
    Q, dQ = y[3:12].reshape(3, 3), y[15:].reshape(3, 3)
    r, dr = y[:3] - (Q - np.eye(3)) @ model.point, y[12:15] - dQ @ model.point  # W's motion to P's
    net0, spin0 = _net_motion(np.zeros(3), np.eye(3), r, Q, T)
    w = dQ @ Q.T
    w = 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
    dspin = _inverse_left_jacobian(spin0 * T) @ w / T
    V0, V1 = model.velocity_of_p(V0), model.velocity_of_p(V1)
    return FirstOrderResult(times, V0, V1, float(re_p), V1.mean(axis=0) / re_p, net0, spin0,
                            dr / T / re_p, dspin / re_p)


def _inertial_setup(samples: PeriodSamples, initial_velocity, initial_orientation, rtol):
    """Model, initial state ``(v, r, Qb)`` and absolute tolerances for the finite-inertia ODE."""
    if samples.mass <= 0:
        raise ValueError("finite inertia needs mass > 0: use stokes_limit for a massless swimmer")
    _check_rtol(rtol)
    model = _Model(samples)
    masses = [model.E.T @ _mass_matrix(samples.mass, xi, inertia) @ model.E
              for xi, inertia in zip(model.samples.centroid, samples.inertia)]
    if min(np.linalg.eigvalsh(m)[0] for m in masses) <= 0:
        raise ValueError("E^T M E is singular: free rotations need a positive definite inertia")
    V = np.zeros(6) if initial_velocity is None else np.asarray(initial_velocity, dtype=float)
    if V.shape != (6,):
        raise ValueError(f"initial_velocity must be (6,) = (U_P, Omega) in body frame, got {V.shape}")
    V = transfer(model.point) @ V
    v = np.linalg.lstsq(model.E, V, rcond=None)[0]
    if np.linalg.norm(model.E @ v - V) > 1e-10 * max(np.linalg.norm(V), 1e-300):
        raise ValueError("initial_velocity has components outside the free directions: "
                         "project it onto span(free)")
    scale = max(model.velocity_scale(), np.abs(V).max())
    atol = rtol * np.concatenate([np.full(model.nf, scale), np.full(3, scale * samples.period), np.ones(9)])
    y0 = np.concatenate([v, np.zeros(3), _orientation(initial_orientation).ravel()])
    return model, y0, atol, scale


def _inertial_segment(model: _Model, y0: np.ndarray, t_eval: np.ndarray, rtol: float, atol: np.ndarray):
    nf = model.nf
    y0 = np.concatenate([y0[:nf + 3], nearest_rotation(y0[nf + 3:].reshape(3, 3)).ravel()])
    y = _solve(model.inertial_rhs, y0, t_eval, _Radau, rtol, atol, jac=model.inertial_jacobian)
    return y[:, :nf] @ model.E.T, y[:, nf:nf + 3], y[:, nf + 3:].reshape(-1, 3, 3), y[-1]


@linalg.one_blas_thread()
def integrate(samples: PeriodSamples, times: np.ndarray, initial_velocity: np.ndarray | None = None,
              initial_orientation: np.ndarray | None = None, rtol: float = 1e-10) -> Trajectory:
    """Finite-inertia initial-value problem from ``times[0]`` (P at the origin), output at ``times``.

    Parameters
    ----------
    samples : PeriodSamples
        ``mass > 0``.
    times : (n,) float
        Increasing output times; the initial state is at ``times[0]``.
    initial_velocity : (6,) float, optional
        ``V(times[0])`` in body frame, in the span of ``free``; rest by default.
    initial_orientation : (3, 3) float, optional
        ``Qb(times[0])``; identity by default.
    rtol : float
        Relative tolerance of the implicit Radau integration.
    """
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be an increasing 1-D array with at least two entries")
    model, y0, atol, _ = _inertial_setup(samples, initial_velocity, initial_orientation, rtol)
    V, r, Q, _ = _inertial_segment(model, y0, times, rtol, atol)
    return Trajectory(times, model.velocity_of_p(V), model.position_of_p(r, Q), Q)


@linalg.one_blas_thread()
def finite_inertia(samples: PeriodSamples, re_p: float, periods: int = 200, tol: float = 1e-8,
                   initial_velocity: np.ndarray | None = None,
                   initial_orientation: np.ndarray | None = None, rtol: float = 1e-10) -> MotionResult:
    """Finite inertia: integrate the ODE period by period to the periodic state.

    The ODE ``E^T M E v' = E^T (-R V + F_d + W_g - M_P[V, 0])`` (``M`` the
    mass matrix about P, ``M_P[V, 0]`` the momentum rate without the ``dV``
    term) is stiff when the relaxation time ``~ m / eig(R)`` is small against
    T: implicit Radau, with R, F_d and the mass properties interpolated
    trigonometrically.  Integration stops once ``MotionResult.change < tol``
    (the estimated distance from the periodic state; without gravity and
    with a relaxation much faster than the period, a period is judged by its
    own return of V, one period earlier: from rest such a run usually stops
    after two) or after ``periods`` periods (``success`` then False,
    with a :class:`bem.failures.NotConvergedWarning`).

    Parameters
    ----------
    samples : PeriodSamples
        ``mass > 0``.
    re_p : float
        The Re_p the samples' mass corresponds to (a label: all data are dimensional).
    periods : int
        Maximum number of periods.
    tol : float
        Stopping tolerance on the estimated relative distance to the periodic state.
    initial_velocity : (6,) float, optional
        ``V(0)``, body frame; rest by default.
    initial_orientation : (3, 3) float, optional
        ``Qb(0)``; identity by default.
    rtol : float
        Relative tolerance of the Radau integration.
    """
    if not (np.isfinite(re_p) and re_p > 0):
        raise ValueError(f"re_p must be a positive number, got {re_p}")
    if periods < 1:
        raise ValueError(f"periods must be >= 1, got {periods}")
    model, y0, atol, scale = _inertial_setup(samples, initial_velocity, initial_orientation, rtol)

    def step(y, t_eval):
        return _inertial_segment(model, y, t_eval, rtol, atol)

    return _run_periods(model, step, y0, periods, tol, model.relaxation_time(), scale, float(re_p))
