"""The compiled dynamics (bem/dynamics.py: ``_trig_sum``, ``_inertial_rate``, ``_Radau``) against the
equations evaluated directly, and against the numbers of the numpy implementation it replaced.

The right-hand side is checked against the equations of motion written out here in numpy from the
module's docstring, on the samples' own trigonometric interpolant built from ``numpy.fft.rfft``
(a real Fourier series: another path than the complex sum over every wavenumber); the whole
integrations (Stokes limit, first-order slope, finite-Re_p periodic state, an initial-value
problem with gravity and four free directions) against the values the numpy evaluation gave.
"""
from dataclasses import replace

import numpy as np
import pytest

from bem.dynamics import _Model, finite_inertia, first_order, integrate, stokes_limit
from bem.failures import NotConvergedWarning
from tests.test_dynamics import T, generic_samples, skew


def real_series(values: np.ndarray, period: float, t: float, derivative: int) -> np.ndarray:
    """``derivative``-th time derivative at ``t`` of the real trigonometric interpolant of ``values``
    (K, ...) sampled at ``k T / K``: ``a_0 + sum_n (a_n cos + b_n sin)(n w t)``, the Nyquist term of an
    even K a cosine."""
    k = values.shape[0]
    c = np.fft.rfft(values, axis=0) / k
    w = 2 * np.pi / period
    out = np.zeros(values.shape[1:])
    for n in range(c.shape[0]):
        weight = 1.0 if n == 0 or 2 * n == k else 2.0
        a, b = weight * c[n].real, -weight * c[n].imag  # a cos(n w t) + b sin(n w t)
        if 2 * n == k:
            b = 0 * b
        phase = n * w * t + derivative * np.pi / 2  # d/dt cos(x) = cos(x + pi/2) n w, same for sin
        out += (n * w) ** derivative * (a * np.cos(phase) + b * np.sin(phase))
    return out


def rate_of_the_equations(samples, E: np.ndarray, t: float, y: np.ndarray) -> np.ndarray:
    """``d/dt (v, r, Qb)`` from bem/dynamics.py's docstring: ``E^T M E v' = E^T (-R V + F_d + W_g -
    M_P[V, 0])``, ``dr/dt = Qb U``, ``dQb/dt = Qb [Omega]x``, every body-frame rate ``d/dt a + Omega x a``."""
    f = lambda values, d=0: real_series(values, samples.period, t, d)  # noqa: E731
    R, Fd, xi, dxi, d2xi = f(samples.resistance), f(samples.thrust), *(f(samples.centroid, d) for d in range(3))
    inertia, d_inertia = f(samples.inertia), f(samples.inertia, 1)
    h, dh = f(samples.internal_momentum), f(samples.internal_momentum, 1)
    nf = E.shape[1]
    v, Q = y[:nf], y[nf + 3:].reshape(3, 3)
    V = E @ v
    U, W = V[:3], V[3:]
    m, mb = samples.mass, samples.buoyant_mass
    g = Q.T @ samples.gravity
    x = skew(xi)
    M = np.block([[m * np.eye(3), -m * x], [m * x, inertia - m * x @ x]])
    u_G = U + np.cross(W, xi) + dxi
    a_G = np.cross(W, dxi) + d2xi + np.cross(W, u_G)  # without U' and W'
    dH_G = d_inertia @ W + dh + np.cross(W, inertia @ W + h)
    momentum_rate = np.concatenate([m * a_G, np.cross(xi, m * a_G) + dH_G])
    weight = np.concatenate([mb * g, np.cross(xi, mb * g)])
    force = -R @ V + Fd + weight - momentum_rate
    dv = np.linalg.solve(E.T @ M @ E, E.T @ force)
    return np.concatenate([dv, Q @ U, (Q @ skew(W)).ravel()])


@pytest.mark.parametrize("K", [12, 11])
def test_compiled_rate_equals_the_equations_of_motion(K):
    """At random times, velocities and orientations, with gravity and four free directions:
    agreement to 1e-13 of the largest rate (measured: 1.1e-15)."""
    rng = np.random.default_rng(7)
    samples = generic_samples(rng, mass=0.3, K=K, gravity=(0.2, -0.1, -1.0))
    samples = replace(samples, free=np.eye(6)[:, [0, 2, 3, 5]], buoyant_mass=0.17)
    model = _Model(samples)
    for t in rng.uniform(-T, 2 * T, 5):
        Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        y = np.concatenate([rng.normal(size=model.nf), rng.normal(size=3), Q.ravel()])
        expected = rate_of_the_equations(model.samples, model.E, t, y)
        assert np.abs(model.inertial_rhs(t, y) - expected).max() < 1e-13 * np.abs(expected).max()


# The numbers of the numpy evaluation (commit ffe8ace, bem/dynamics.py's TrigSeries.jet as a complex
# exponential and a matrix product, the right-hand side in numpy around a compiled acceleration,
# scipy's Radau with its own LU calls), printed by running the code of
# test_the_integrations_give_the_numbers_of_the_numpy_evaluation at that commit.
STOKES = [0.2756397554264853, 0.006708081772766167, 0.21082877052634663, 0.17266815051110343,
          -0.1251840537148542, -0.029520667733688877]
SLOPE = [0.006513736876088438, 0.04247172445982274, 0.04392583100284261, -0.011885173157628187,
         0.008055707054566277, -0.034608113981916454]
FINITE = [0.10813859508318957, -0.23031671438865225, 0.2383161471349527, 0.17208310688600278,
          -0.12466480078691386, -0.03197749971859543]
STOKES_GRAVITY = [0.06104133216443365, 0.10205394379617537, -0.2645507132495344, 0.12097564739027536,
                  0.15163894615791843, 0.2646194354270399]
TRAJECTORY_END = [0.2027911433545765, -1.36394680611571, -0.7097218182011942, -0.6561597837581761,
                  0.37613006757224654, 0.6542021938562845, 0.38003931555539305, -0.5842534793644711,
                  0.7170899458801551, 0.6519389977677217, 0.7191481378120289, 0.2404194232398229,
                  -0.23602858023283524, 3.0934470801206265e-17, -0.15312128507427442, 0.11014676752803601,
                  0.0, 0.096132101535597]
SAME = 1e-13
"""Round-off of a whole integration, relative to the largest value: measured 6e-15 (the order of
the sums changed, amplified by the integrators' step control)."""


def test_the_integrations_give_the_numbers_of_the_numpy_evaluation():
    free = generic_samples(np.random.default_rng(5), mass=0.05)
    heavy = replace(generic_samples(np.random.default_rng(6), mass=0.5, gravity=(0.2, -0.1, -1.0)),
                    free=np.eye(6)[:, [0, 2, 3, 5]])
    stokes, slope, finite = stokes_limit(free), first_order(free, 0.05), finite_inertia(free, 0.05)
    with pytest.warns(NotConvergedWarning):  # three periods do not reach the periodic state: no matter here
        stokes_gravity = stokes_limit(heavy, periods=3)
    trajectory = integrate(heavy, np.linspace(0, 2 * T, 9))
    got = {"stokes": np.concatenate([stokes.net_velocity, stokes.net_angular_velocity]),
           "slope": np.concatenate([slope.net_velocity_per_re_p, slope.net_angular_velocity_per_re_p]),
           "finite": np.concatenate([finite.net_velocity, finite.net_angular_velocity]),
           "stokes_gravity": np.concatenate([stokes_gravity.net_velocity, stokes_gravity.net_angular_velocity]),
           "trajectory_end": np.concatenate([trajectory.positions[-1], trajectory.orientations[-1].ravel(),
                                             trajectory.v[-1]])}
    expected = {"stokes": STOKES, "slope": SLOPE, "finite": FINITE, "stokes_gravity": STOKES_GRAVITY,
                "trajectory_end": TRAJECTORY_END}
    assert finite.periods == 2
    for name, values in expected.items():
        values = np.array(values)
        assert np.abs(got[name] - values).max() < SAME * np.abs(values).max(), name
