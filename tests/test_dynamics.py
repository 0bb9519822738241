"""Equations of motion of a dense swimmer (bem/dynamics.py) against analytic resistances.

Every test compares with an independent number: a closed-form solution, a
separately integrated reduced model, or an exact symmetry of the equations.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from bem.dynamics import (PeriodSamples, TrigSeries, finite_inertia, first_order, integrate,
                          stokes_limit)
from bem.dynamics import _History, _mass_matrix, _momentum_rate

MU, A, OMEGA = 0.7, 0.8, 1.3          # generic units, so that a dimensional slip shows
T = 2 * np.pi / OMEGA


def skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def sphere_resistance_about(center, radius):
    """Rigid-body transfer of a sphere's resistance to the origin: F = -6 pi mu a (U + Omega x r), ..."""
    x, kt, kr = skew(center), 6 * np.pi * MU * radius, 8 * np.pi * MU * radius**3
    return np.block([[kt * np.eye(3), -kt * x], [kt * x, -kt * x @ x + kr * np.eye(3)]])


def sphere_samples(rho, thrust=None, gravity=(0, 0, 0), K=8, period=T):
    """A rigid sphere of radius A about its centre, optional deformation thrust (K, 6)."""
    m = 4 / 3 * np.pi * A**3 * rho
    return PeriodSamples(period, np.repeat(sphere_resistance_about(np.zeros(3), A)[None], K, 0),
                         np.zeros((K, 6)) if thrust is None else thrust, m, np.zeros((K, 3)),
                         np.repeat((0.4 * m * A**2 * np.eye(3))[None], K, 0), np.zeros((K, 3)),
                         np.eye(6), np.asarray(gravity, float))


# --------------------------------------------------------------------------- time sampling

def test_trig_series_exact_for_band_limited_data():
    """Trigonometric interpolation and its derivatives are exact below the Nyquist degree (round-off)."""
    K, w = 8, OMEGA
    f = lambda t: np.stack([np.cos(w * t) + 0.3 * np.sin(3 * w * t), 1 + np.sin(2 * w * t)], -1)
    d2f = lambda t: np.stack([-w**2 * np.cos(w * t) - 2.7 * w**2 * np.sin(3 * w * t),
                              -4 * w**2 * np.sin(2 * w * t)], -1)
    series = TrigSeries.from_samples(f(T * np.arange(K) / K), T)
    t = np.linspace(-1.0, 7.0, 13)
    assert np.abs(series(t) - f(t)).max() < 1e-13
    assert np.abs(series(t, 2) - d2f(t)).max() < 1e-12


def test_mass_matrix_is_the_acceleration_part_of_the_momentum_rate():
    """M dV = M_P[V, dV] - M_P[V, 0] for arbitrary data (the ODE uses both forms)."""
    rng = np.random.default_rng(0)
    s = generic_samples(rng, mass=1.7)
    shape = _History(s).at(0.37)
    V, dV = rng.normal(size=6), rng.normal(size=6)
    lhs = _mass_matrix(s.mass, shape.xi, shape.I) @ dV
    rhs = _momentum_rate(s.mass, shape, V, dV) - _momentum_rate(s.mass, shape, V, np.zeros(6))
    assert np.abs(lhs - rhs).max() < 1e-12 * np.abs(lhs).max()


# --------------------------------------------------------------------------- sphere


@pytest.mark.parametrize("rho", [0.5, 3.0])
def test_sedimenting_sphere_terminal_velocity(rho):
    """Stokes settling 2 rho a^2 g / (9 mu) from rest (finite inertia) and in the Stokes limit.

    Tolerance: Radau rtol 1e-10 and the converged periodic state (tol 1e-9).
    """
    g = 9.81
    s = sphere_samples(rho, gravity=(0, 0, -g))
    terminal = np.array([0, 0, -2 * rho * A**2 * g / (9 * MU)])
    inertial = finite_inertia(s, re_p=rho * A**2 * OMEGA / MU, tol=1e-9)
    assert inertial.success
    assert np.abs(inertial.net_velocity - terminal).max() < 1e-8 * abs(terminal[2])
    assert inertial.relaxation_time == pytest.approx(s.mass / (6 * np.pi * MU * A), rel=1e-12)
    stokes = stokes_limit(s)
    assert np.abs(stokes.net_velocity - terminal).max() < 1e-9 * abs(terminal[2])
    assert np.abs(stokes.v[:, :3] - terminal).max() < 1e-12 * abs(terminal[2])


@pytest.mark.parametrize("rho_f", [0.0, 1.0, 3.0, 5.0])
def test_buoyancy_settles_a_sphere_with_its_excess_density_and_keeps_its_inertia(rho_f):
    """Weight less buoyancy, inertia of the body alone: a sphere of density 3 in a fluid of density
    rho_f settles at 2 (rho_p - rho_f) g a^2 / (9 mu) (rises for rho_f > rho_p, rests at rho_f = rho_p)
    with the relaxation time m / (6 pi mu a) of its own mass m = rho_p V.  Tolerances as in
    test_sedimenting_sphere_terminal_velocity."""
    rho, g = 3.0, 9.81
    s = sphere_samples(rho, gravity=(0, 0, -g))
    s = PeriodSamples(**{**{f: getattr(s, f) for f in s.__dataclass_fields__},
                         "buoyant_mass": (rho - rho_f) * 4 / 3 * np.pi * A**3})
    terminal = np.array([0, 0, -2 * (rho - rho_f) * A**2 * g / (9 * MU)])
    scale = 2 * rho * A**2 * g / (9 * MU)
    assert s.weighs == (rho_f != rho)
    inertial = finite_inertia(s, re_p=rho * A**2 * OMEGA / MU, tol=1e-9)
    assert inertial.success
    assert np.abs(inertial.net_velocity - terminal).max() < 1e-8 * scale
    assert inertial.relaxation_time == pytest.approx(s.mass / (6 * np.pi * MU * A), rel=1e-12)
    stokes = stokes_limit(s)
    assert np.abs(stokes.v[:, :3] - terminal).max() < 1e-12 * scale
    if rho_f == rho:  # neutrally buoyant: gravity does nothing, and the first order exists
        assert np.abs(first_order(s, 1.0).net_velocity_per_re_p).max() < 1e-14 * scale


def test_a_body_nothing_drives_rests_without_resolving_rounding_noise() -> None:
    """Thrust of rounding size only (1e-17: a deforming sphere sampled at K = 4 has zero shape
    velocity at every sample).  The velocity scale's floor (VELOCITY_FLOOR body sizes per period)
    keeps the integrator off the noise: before it, the finite-Re_p run resolved the noise and
    took hours; now it reaches the periodic state at once, at rest to the noise."""
    from bem.dynamics import VELOCITY_FLOOR, stokes_limit
    noise = 1e-17 * np.random.default_rng(3).standard_normal((8, 6))
    s = sphere_samples(rho=2.0, thrust=noise)
    size_per_period = A / T
    for run in (stokes_limit(s), finite_inertia(s, 1.0)):
        assert run.success and run.periods <= 4, run.message
        assert np.abs(run.net_velocity).max() < VELOCITY_FLOOR * size_per_period


def test_sphere_released_with_velocity_decays_exponentially():
    """Free decay: lab U(t) = U(0) exp(-t m^-1 6 pi mu a), Omega(t) = Omega(0) exp(-t I^-1 8 pi mu a^3).

    U and Omega are not parallel, so the body-frame U rotates (the Omega x U
    term): the LAB velocity Qb U must keep its direction.  Tolerance: Radau rtol 1e-10.
    """
    s = sphere_samples(rho=2.0)
    tau_u = s.mass / (6 * np.pi * MU * A)
    tau_w = 0.4 * s.mass * A**2 / (8 * np.pi * MU * A**3)
    V0 = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 3.0])
    t = np.linspace(0, 3 * tau_u, 25)
    run = integrate(s, t, initial_velocity=V0)
    lab_u = np.einsum("nij,nj->ni", run.orientations, run.v[:, :3])
    assert np.abs(lab_u - V0[:3] * np.exp(-t / tau_u)[:, None]).max() < 1e-8
    assert np.abs(run.v[:, 3:] - V0[3:] * np.exp(-t / tau_w)[:, None]).max() < 1e-8 * 3
    angle = 3.0 * tau_w * (1 - np.exp(-t[-1] / tau_w))
    assert Rotation.from_matrix(run.orientations[-1]).as_rotvec() == pytest.approx([0, 0, angle], abs=1e-9)


def squirmer_thrust(b1, c1, n_theta=24, n_phi=24):
    """F_d = -int Q^T u' dS for slip u' = B1 sin(theta) e_theta + C1 sin(theta) e_phi on a sphere.

    Towed sphere (bem/DESIGN.md sections 1-2): force density on the fluid q = (3 mu / 2a) U
    for translation and 3 mu Omega x n for rotation, i.e. Q = [3 mu/(2a) I,
    -3 mu [n]x].  Integrated by Gauss-Legendre in cos(theta) x trapezoid in
    phi (exact for these polynomial integrands).  Closed form:
    F_d = (0, 0, 4 pi mu a B1, 0, 0, -8 pi mu a^2 C1).
    """
    x, w = np.polynomial.legendre.leggauss(n_theta)
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    ct, ph = np.meshgrid(x, phi, indexing="ij")
    st = np.sqrt(1 - ct**2)
    n = np.stack([st * np.cos(ph), st * np.sin(ph), ct], -1)
    e_theta = np.stack([ct * np.cos(ph), ct * np.sin(ph), -st], -1)
    e_phi = np.stack([-np.sin(ph), np.cos(ph), np.zeros_like(ph)], -1)
    dS = (A**2 * w[:, None] * 2 * np.pi / n_phi) * np.ones_like(ph)
    thrust = []
    for b, c in zip(b1, c1):
        slip = (b * st)[..., None] * e_theta + (c * st)[..., None] * e_phi
        force = -(3 * MU / (2 * A)) * np.einsum("ij,ijk->k", dS, slip)
        torque = -3 * MU * np.einsum("ij,ijk->k", dS, np.cross(n, slip))   # -(-3mu[n]x)^T u' = -3 mu n x u'
        thrust.append(np.concatenate([force, torque]))
    return np.array(thrust)


def test_squirmer_thrust_matches_closed_form():
    """Quadrature of -int Q^T u' dS against (0, 0, 4 pi mu a B1, 0, 0, -8 pi mu a^2 C1) (round-off)."""
    thrust = squirmer_thrust([1.3], [0.4])[0]
    assert thrust == pytest.approx([0, 0, 4 * np.pi * MU * A * 1.3, 0, 0, -8 * np.pi * MU * A**2 * 0.4],
                                   abs=1e-12)


def test_reciprocal_squirmer_follows_eq_2_4_and_2_5_with_zero_mean():
    """Dense squirmer, B1 = B cos(wt), C1 = C sin(wt): U and Omega against eq 2.4-2.5 solved exactly.

    Eq 2.4: tau_u U' + U = (2/3) B1 with tau_u = 2 a^2 rho / (9 mu);
    eq 2.5: tau_w W' + W = -C1 / a with tau_w = a^2 rho / (15 mu); periodic
    solutions of these linear ODEs in closed form; <U> = <W> = 0 (paper sec 2).
    Tolerance: Radau rtol 1e-10 relative to the velocity scale.
    """
    K, B, C, rho = 16, 0.9, 0.6, 4.0
    t = T * np.arange(K) / K
    s = sphere_samples(rho, squirmer_thrust(B * np.cos(OMEGA * t), C * np.sin(OMEGA * t)), K=K)
    run = finite_inertia(s, re_p=rho * A**2 * OMEGA / MU)
    tau_u, tau_w = 2 * A**2 * rho / (9 * MU), A**2 * rho / (15 * MU)
    u = (2 / 3) * B * np.real(np.exp(1j * OMEGA * t) / (1 + 1j * OMEGA * tau_u))
    w = -(C / A) * np.real(-1j * np.exp(1j * OMEGA * t) / (1 + 1j * OMEGA * tau_w))
    assert run.success
    assert np.abs(run.v[:, 2] - u).max() < 1e-8 * B
    assert np.abs(run.v[:, 5] - w).max() < 1e-8 * C / A
    assert np.abs(run.v[:, [0, 1, 3, 4]]).max() < 1e-12
    assert np.abs(run.net_velocity).max() < 1e-9 * B
    assert np.abs(run.net_angular_velocity).max() < 1e-9 * C / A
    first = first_order(s, re_p=1.0)      # V1 = -tau dV0/dt for a sphere: zero mean
    assert np.abs(first.v1[:, 2] - (2 / 3) * B * OMEGA * tau_u * np.sin(OMEGA * t)).max() < 1e-12
    assert np.abs(first.net_velocity_per_re_p).max() < 1e-10 * B


def test_constant_thrust_sphere_rotates_and_moves_on_a_helix():
    """Constant F_d = (F, L), F perpendicular to L: steady Omega = L / (8 pi mu a^3) and
    (6 pi mu a + m [Omega]x) U = F (centripetal force of the helix); lab rotation per
    period = Omega T (0.80 rad here); lab displacement = Qb(t0) int_0^T exp(s [Omega]x) ds U
    (closed form).  Tolerances: Radau / DOP853 rtol 1e-10.
    """
    force, torque = np.array([0.3, 0.0, 0.0]), np.array([0.0, 0.0, 1.5])
    s = sphere_samples(rho=3.0, thrust=np.tile(np.concatenate([force, torque]), (4, 1)), K=4)
    omega = torque / (8 * np.pi * MU * A**3)
    rate, X = np.linalg.norm(omega), skew(omega)
    flow = (T * np.eye(3) + (1 - np.cos(rate * T)) / rate**2 * X
            + (T - np.sin(rate * T) / rate) / rate**2 * X @ X)

    def helix(U, Q0):
        """Net lab velocity Q0 int_0^T exp(s [Omega]x) ds U / T."""
        return Q0 @ flow @ U / T

    run = finite_inertia(s, re_p=1.0)
    U = np.linalg.solve(6 * np.pi * MU * A * np.eye(3) + s.mass * skew(omega), force)
    start = run.orientations[-s.n_samples - 1]
    assert run.success
    assert np.abs(run.v - np.concatenate([U, omega])).max() < 1e-8 * np.abs(U).max()
    assert run.net_angular_velocity == pytest.approx(omega, abs=1e-10 * omega[2])
    assert run.net_velocity == pytest.approx(helix(U, start), abs=1e-8 * np.abs(U).max())
    stokes = stokes_limit(s)
    assert stokes.net_velocity == pytest.approx(helix(force / (6 * np.pi * MU * A), np.eye(3)), abs=1e-10)
    assert stokes.net_angular_velocity == pytest.approx(omega, abs=1e-10 * omega[2])   # DOP853 rtol 1e-10


# --------------------------------------------------------------------------- two spheres (paper sec 3.1)

BETA, AT = 2.0, 1.0


def two_spheres(eps, re_p, K=16):
    """Point-force two-sphere swimmer: sphere a at z = +L/2, b = beta a at -L/2, P the midpoint.

    R: the two spheres' rigid-body resistances about P plus the eq 3.1-3.2
    (corrected) interaction -18 pi mu a b / L on R_zz, so that
    R_zz = 6 pi mu (a + b - 3 a b / L); F_d,z = (F^_a - F^_b) w' / W^ = 6 pi mu (b - a) w'
    (eq 3.3 right-hand side), w' = L'/2; xi_G = (a^3 - b^3)/(a^3 + b^3) L/2 e_z; H' = 0.
    """
    rho, b = re_p * MU / (A**2 * OMEGA), BETA * A
    t = T * np.arange(K) / K
    L = (A / eps) * (1 + eps * AT * np.sin(OMEGA * t))
    w_prime = 0.5 * A * AT * OMEGA * np.cos(OMEGA * t)
    masses = 4 / 3 * np.pi * rho * np.array([A**3, b**3])
    ez = np.array([0.0, 0.0, 1.0])
    R, thrust = np.zeros((K, 6, 6)), np.zeros((K, 6))
    xi, inertia = np.zeros((K, 3)), np.zeros((K, 3, 3))
    for k in range(K):
        z = np.array([L[k] / 2, -L[k] / 2])
        R[k] = sphere_resistance_about(z[0] * ez, A) + sphere_resistance_about(z[1] * ez, b)
        R[k, 2, 2] -= 18 * np.pi * MU * A * b / L[k]
        thrust[k, 2] = 6 * np.pi * MU * (b - A) * w_prime[k]
        xi[k, 2] = masses @ z / masses.sum()
        for m_i, r_i, z_i in zip(masses, (A, b), z):
            d = z_i - xi[k, 2]
            inertia[k] += 0.4 * m_i * r_i**2 * np.eye(3) + m_i * d**2 * (np.eye(3) - np.outer(ez, ez))
    return PeriodSamples(T, R, thrust, masses.sum(), xi, inertia, np.zeros((K, 3)), np.eye(6), np.zeros(3))


def two_spheres_first_order_reference(eps, n=4096):
    """<W1> / Re_p of the scalar eq 3.3 (corrected) with analytic derivatives, trapezoid mean (spectral).

    W0 = (b - a) w' / D, D = a + b - 3ab/L;
    W1 = -(4/3) pi rho [(a^3 + b^3) W0' + (a^3 - b^3) w''] / (6 pi mu D).
    """
    rho, b = MU / (A**2 * OMEGA), BETA * A         # Re_p = 1
    t = T * np.arange(n) / n
    L = (A / eps) * (1 + eps * AT * np.sin(OMEGA * t))
    dL = A * AT * OMEGA * np.cos(OMEGA * t)
    w1, w2 = dL / 2, -0.5 * A * AT * OMEGA**2 * np.sin(OMEGA * t)
    D, dD = A + b - 3 * A * b / L, 3 * A * b * dL / L**2
    dW0 = (b - A) * (w2 / D - w1 * dD / D**2)
    return np.mean(-(4 / 3) * np.pi * rho * ((A**3 + b**3) * dW0 + (A**3 - b**3) * w2) / (6 * np.pi * MU * D))


def errata_two_spheres(eps):
    """ERRATA one-term form <W>/Re_p = a omega eps^2 beta^2 (beta - 1) At^2 / (3 (1 + beta)^2)."""
    return A * OMEGA * eps**2 * BETA**2 * (BETA - 1) * AT**2 / (3 * (1 + BETA)**2)


# The point-force model's own eps expansion (sympy series of the scalar eq 3.3 model,
# mean over tau): <W1> = errata * (1 + C1 eps + C2 eps^2 + O(eps^3)) with
C1 = 1.5 * (-BETA**2 + 5 * BETA - 1) / (1 + BETA)                                       # 5/2 at beta = 2
C2 = (3 * AT**2 * (1 + BETA)**2 - 54 * BETA * (BETA**2 - 3 * BETA + 1)) / (4 * (1 + BETA)**2)  # 15/4


def test_two_spheres_stokes_limit_is_reciprocal():
    """Scallop theorem: <W0> = 0 for the reciprocal stroke (to round-off / DOP853 rtol 1e-10),
    and W0 = (b - a) w' / (a + b - 3ab/L) (eq 3.5, dimensional) at the samples."""
    s = two_spheres(eps=0.04, re_p=0.01)
    run = stokes_limit(s)
    t = s.times
    L = (A / 0.04) * (1 + 0.04 * AT * np.sin(OMEGA * t))
    w0 = (BETA * A - A) * 0.5 * A * AT * OMEGA * np.cos(OMEGA * t) / (A + BETA * A - 3 * BETA * A**2 / L)
    assert np.abs(run.v[:, 2] - w0).max() < 1e-13
    assert abs(run.v[:, 2].mean()) < 1e-15 and abs(run.net_velocity[2]) < 1e-10 * np.abs(w0).max()


@pytest.mark.parametrize("eps", [0.04, 0.02, 0.01])
def test_two_spheres_first_order(eps):
    """first_order <W1>/Re_p against (i) the scalar model with analytic derivatives (rel 1e-8:
    spectral on K = 16 samples of data with harmonics ~ (eps At / 2)^n, DOP853 rtol 1e-11), and
    (ii) the ERRATA one-term closed form: its relative error is the model's C1 eps + C2 eps^2."""
    result = first_order(two_spheres(eps, re_p=0.01), re_p=0.01)
    reference = two_spheres_first_order_reference(eps)
    assert result.net_velocity_per_re_p[2] == pytest.approx(reference, rel=1e-8)
    assert result.mean_v1_per_re_p[2] == pytest.approx(reference, rel=1e-11)
    assert np.abs(result.net_velocity_per_re_p[:2]).max() < 1e-15
    relative = result.net_velocity_per_re_p[2] / errata_two_spheres(eps) - 1
    assert abs(relative - C1 * eps) < 1.1 * C2 * eps**2


def test_two_spheres_finite_inertia_tends_to_first_order():
    """finite_inertia <W>/Re_p -> first-order slope as Re_p -> 0 at eps = 0.02.

    Measured: the relative difference is -0.48 Re_p^2 (it halves four-fold per
    halving of Re_p: the O(Re_p^2) term of <W> vanishes at leading order in eps);
    asserted: the difference ratio 4 +- 0.3 and the finite-Re_p result within the
    ERRATA one-term error C1 eps + C2 eps^2 (+ that Re_p^2 difference).
    """
    eps = 0.02
    slope = first_order(two_spheres(eps, re_p=0.01), re_p=0.01).net_velocity_per_re_p[2]
    differences = []
    for re_p in (0.02, 0.01):
        run = finite_inertia(two_spheres(eps, re_p), re_p)
        assert run.success
        differences.append(run.net_velocity[2] / re_p / slope - 1)
    assert abs(differences[0]) < 1e-3
    assert differences[0] / differences[1] == pytest.approx(4.0, abs=0.3)
    relative = run.net_velocity[2] / re_p / errata_two_spheres(eps) - 1
    assert abs(relative - C1 * eps) < 1.1 * C2 * eps**2 + abs(differences[1])


# --------------------------------------------------------------------------- invariances


def generic_samples(rng, mass, K=12, gravity=(0.0, 0.0, 0.0)):
    """Arbitrary smooth periodic data: SPD R(t), thrust, centroid, SPD inertia, H' (one harmonic each)."""
    t = T * np.arange(K) / K
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)

    def harmonic(shape, size):
        a0, a1, a2 = (size * rng.normal(size=shape) for _ in range(3))
        return a0 + np.multiply.outer(c, a1) + np.multiply.outer(s, a2)

    half = harmonic((6, 6), 0.3)
    R = np.eye(6) * 2.0 + np.einsum("kij,klj->kil", half, half)
    root = harmonic((3, 3), 0.2) + np.eye(3)
    inertia = mass * (0.1 * np.eye(3) + 0.2 * np.einsum("kij,klj->kil", root, root))
    return PeriodSamples(T, R, harmonic(6, 0.5), mass, harmonic(3, 0.3), inertia, mass * harmonic(3, 0.1),
                         np.eye(6), np.asarray(gravity, float))


def shifted(s, c):
    """Same swimmer about P' = P + c (body frame): V' = A V, R' = A^-T R A^-1, F_d' = A^-T F_d."""
    transfer = np.block([[np.eye(3), -skew(c)], [np.zeros((3, 3)), np.eye(3)]])    # U' = U + Omega x c
    dual = np.linalg.inv(transfer).T                                               # L' = L - c x F
    return PeriodSamples(s.period, dual @ s.resistance @ dual.T, s.thrust @ dual.T, s.mass, s.centroid - c,
                         s.inertia, s.internal_momentum, transfer @ s.free, s.gravity), transfer


def rotated(s, S):
    """Same swimmer in a body frame rotated by the constant S (components x' = S x)."""
    S6 = np.kron(np.eye(2), S)
    return PeriodSamples(s.period, S6 @ s.resistance @ S6.T, s.thrust @ S6.T, s.mass, s.centroid @ S.T,
                         S @ s.inertia @ S.T, s.internal_momentum @ S.T, S6 @ s.free, s.gravity)


def test_trajectory_does_not_depend_on_reference_point():
    """Shifting P by c: r_P'(t) = r_P(t) + Qb(t) c - c and V' = A V along a rotating, translating
    trajectory (both from rest at the origin).  Tolerance: Radau rtol 1e-10 on both runs."""
    rng = np.random.default_rng(1)
    s = generic_samples(rng, mass=0.5)
    c = np.array([0.4, -0.7, 0.3])
    s2, transfer = shifted(s, c)
    t = np.linspace(0, 2 * T, 17)
    one, two = integrate(s, t), integrate(s2, t)
    scale = np.abs(one.positions).max()
    assert np.abs(one.orientations - two.orientations).max() < 1e-8
    assert np.abs(two.positions - (one.positions + one.orientations @ c - c)).max() < 1e-8 * scale
    assert np.abs(two.v - one.v @ transfer.T).max() < 1e-8 * np.abs(one.v).max()
    assert np.linalg.norm(Rotation.from_matrix(one.orientations[-1]).as_rotvec()) > 0.1   # it does rotate


def test_trajectory_does_not_depend_on_body_frame_orientation():
    """Body frame rotated by S (with gravity): Qb' = Qb S^T, r' = r, V' = diag(S, S) V from
    Qb'(0) = S^T.  Also the Stokes limit and the first-order slope (no gravity): lab results
    rotate by S.  Tolerance: integrator rtol 1e-10."""
    rng = np.random.default_rng(2)
    S = Rotation.from_rotvec([0.3, -1.1, 0.6]).as_matrix()
    s = generic_samples(rng, mass=0.5, gravity=(0.2, -0.1, -1.0))
    t = np.linspace(0, 2 * T, 17)
    one, two = integrate(s, t), integrate(rotated(s, S), t, initial_orientation=S.T)
    assert np.abs(two.positions - one.positions).max() < 1e-8 * np.abs(one.positions).max()
    assert np.abs(two.orientations - one.orientations @ S.T).max() < 1e-8
    assert np.abs(two.v - one.v @ np.kron(np.eye(2), S).T).max() < 1e-8 * np.abs(one.v).max()
    free = generic_samples(rng, mass=0.5)
    a, b = first_order(free, 1.0), first_order(rotated(free, S), 1.0)
    for name in ("net_velocity_per_re_p", "net_angular_velocity_per_re_p"):
        lab, rotated_lab = getattr(a, name), getattr(b, name)
        assert np.abs(rotated_lab - S @ lab).max() < 1e-8 * np.abs(lab).max()
    st_a, st_b = stokes_limit(free), stokes_limit(rotated(free, S))
    assert np.abs(st_b.net_velocity - S @ st_a.net_velocity).max() < 1e-8 * np.abs(st_a.net_velocity).max()


def test_newton_euler_in_the_lab_frame():
    """The body-frame equations obey d p/dt = F and dL_P/dt + v_P x p = L_P in LAB components.

    Independent of the body-frame derivative rules (``d/dt a + Omega x a``):
    p = m Qb u_G and L_P = Qb (xi_G x m u_G + I_G Omega + H') are built from
    the trajectory and the interpolated data, differentiated by a 4th-order
    central difference (h = T/500: truncation ~ h^4 ~ 1e-10, integration
    noise rtol / h ~ 1e-8) and compared with the hydrodynamic force and
    weight, F = Qb (-R V + F_d) + m g; tolerance 1e-6 of the force scale.
    """
    s = generic_samples(np.random.default_rng(4), mass=0.7, gravity=(0.3, 0.1, -1.0))
    h, centres = T / 500, np.array([0.3, 1.1, 2.9, 4.4])
    offsets = np.array([-2, -1, 0, 1, 2]) * h
    run = integrate(s, np.concatenate([[0.0], (centres[:, None] + offsets).ravel()]), rtol=1e-11)
    t, V, Q = run.times[1:], run.v[1:], run.orientations[1:]
    data = {name: TrigSeries.from_samples(getattr(s, name), T) for name in
            ("resistance", "thrust", "centroid", "inertia", "internal_momentum")}
    xi, dxi = data["centroid"](t), data["centroid"](t, 1)
    u_G = V[:, :3] + np.cross(V[:, 3:], xi) + dxi
    p = s.mass * np.einsum("nij,nj->ni", Q, u_G)
    H = np.einsum("nij,nj->ni", data["inertia"](t), V[:, 3:]) + data["internal_momentum"](t)
    L = np.einsum("nij,nj->ni", Q, np.cross(xi, s.mass * u_G) + H)
    hydro = -np.einsum("nij,nj->ni", data["resistance"](t), V) + data["thrust"](t)
    weight = s.mass * s.gravity
    force = np.einsum("nij,nj->ni", Q, hydro[:, :3]) + weight
    torque = np.einsum("nij,nj->ni", Q, hydro[:, 3:]) + np.cross(np.einsum("nij,nj->ni", Q, xi), weight)
    v_P = np.einsum("nij,nj->ni", Q, V[:, :3])

    def rate(x):
        x = x.reshape(len(centres), 5, 3)
        return (x[:, 0] - 8 * x[:, 1] + 8 * x[:, 3] - x[:, 4]) / (12 * h)

    centre = slice(2, None, 5)
    scale = np.abs(force[centre]).max() + np.abs(torque[centre]).max()
    assert np.abs(rate(p) - force[centre]).max() < 1e-6 * scale
    assert np.abs(rate(L) + np.cross(v_P[centre], p[centre]) - torque[centre]).max() < 1e-6 * scale


# --------------------------------------------------------------------------- first order, rotating


def lab_net_motion(v_of_t):
    """Net lab displacement / T and rotation vector / T of V(t) over one period from Qb = I (DOP853)."""
    def rhs(t, y):
        v, Q = v_of_t(t), y[3:].reshape(3, 3)
        return np.concatenate([Q @ v[:3], (Q @ skew(v[3:])).ravel()])
    y = solve_ivp(rhs, (0, T), np.concatenate([np.zeros(3), np.eye(3).ravel()]), method="DOP853",
                  rtol=1e-12, atol=1e-13).y[:, -1]
    return y[:3] / T, Rotation.from_matrix(y[3:].reshape(3, 3)).as_rotvec() / T


def test_first_order_slope_of_rotating_swimmer():
    """Tangent-linear slope of the lab net motion against (i) a central difference in s of the
    nonlinear kinematics of V0 + s V1 (h = 1e-3: truncation ~h^2, measured < 1e-6 relative) and
    (ii) finite inertia at two small masses in the body-at-period-start frame: the difference
    shrinks linearly in Re_p (measured 0.99 % and 0.49 %, ratio 2.005; asserted 2 +- 0.2).
    K = 32 samples: at K = 12 the two interpolants (of R, F_d in finite_inertia, of V0 = R^-1 F_d
    in first_order) differ by ~2e-5, which swamps the O(m) difference at m = 0.01; Radau rtol 1e-8
    keeps the integration error (~1e-8 / m relative) far below the measured difference."""
    s = generic_samples(np.random.default_rng(3), mass=0.02, K=32)
    first = first_order(s, re_p=0.02)
    series0, series1 = TrigSeries.from_samples(first.v0, T), TrigSeries.from_samples(first.v1, T)
    h = 1e-3
    plus = lab_net_motion(lambda t: series0(t) + h * series1(t))
    minus = lab_net_motion(lambda t: series0(t) - h * series1(t))
    slope_u, slope_w = ((p - m) / (2 * h) / first.re_p for p, m in zip(plus, minus))
    assert np.abs(first.net_velocity_per_re_p - slope_u).max() < 1e-6 * np.abs(slope_u).max()
    assert np.abs(first.net_angular_velocity_per_re_p - slope_w).max() < 1e-6 * np.abs(slope_w).max()
    differences = []
    for factor in (1.0, 0.5):
        mass = 0.02 * factor
        run = finite_inertia(generic_samples(np.random.default_rng(3), mass=mass, K=32), re_p=mass, rtol=1e-8)
        start = run.orientations[-s.n_samples - 1]
        body_net = np.concatenate([start.T @ run.net_velocity, start.T @ run.net_angular_velocity])
        net0 = np.concatenate([first.net_velocity0, first.net_angular_velocity0])
        slope = np.concatenate([first.net_velocity_per_re_p, first.net_angular_velocity_per_re_p])
        differences.append(np.abs((body_net - net0) / mass - slope).max() / np.abs(slope).max())
    assert differences[0] < 0.05
    assert differences[0] / differences[1] == pytest.approx(2.0, abs=0.2)


def _spinning_sphere_with_varying_inertia(periods_per_tau=1.0, K=8):
    """A sphere free only to spin about z, driven by a constant torque, its Izz varying tenfold
    over the period (``I0 (1 + 0.9 cos omega t)``), the largest relaxation time Izz_max / k
    = T / ``periods_per_tau``: at tau ~ T, Omega = L / Izz can grow within a period while the
    angular momentum L relaxes."""
    t = T * np.arange(K) / K
    kr = 8 * np.pi * MU * A**3
    i0 = T / periods_per_tau * kr / 1.9
    inertia = np.zeros((K, 3, 3))
    inertia[:, 0, 0] = inertia[:, 1, 1] = i0
    inertia[:, 2, 2] = i0 * (1 + 0.9 * np.cos(OMEGA * t))
    thrust = np.zeros((K, 6))
    thrust[:, 5] = 0.1 * kr
    return PeriodSamples(T, np.repeat(sphere_resistance_about(np.zeros(3), A)[None], K, 0), thrust, 1.0,
                         np.zeros((K, 3)), inertia, np.zeros((K, 3)), np.eye(6)[:, 5:], np.zeros(3))


@pytest.mark.parametrize("case, tol, rtol, periods, more", [
    ("stiffest", 1e-8, 1e-10, 2, 1), ("varying inertia, stiff", 1e-8, 1e-10, 2, 1),
    ("slow", 1e-5, 1e-8, 5, 4), ("varying inertia", 1e-4, 1e-8, 4, 6)])
def test_reported_distance_bounds_the_distance_to_the_periodic_state(case, tol, rtol, periods, more):
    """``MotionResult.change`` bounds how far the returned period is from the periodic state.

    Reference: the same ODE integrated from rest for ``more`` periods more, its last period (the
    distance shrinks by exp(-more T / tau) more: by 2.6e-3 or more).  A stiff run without
    gravity judges a period by its own return of V and stops after its second period (three with
    the period-to-period test): the stiffest (tau / T = 5e-5, its contraction exp(-T / tau)
    underflows to 0, as the deforming sphere's does) and the tenfold varying inertia at
    tau / T = 0.14 (just inside the fast relaxation); their error is then the integrations' own,
    measured 5e-11 of the velocity scale at Radau rtol 1e-10 (allowed 10 rtol).  The slower ones
    (tau / T = 0.3, and tau about T with the inertia varying tenfold) keep the period-to-period
    test, at a tolerance loose enough for the error to stand far above that floor (rtol 1e-8):
    there the own-return estimate with a spread factor of U alone, as first written, fell 1.7
    times short of the true error of the varying-inertia run (8.98e-5 against 1.49e-4, stopping a
    period early; with the rotation rates counted it stops at period 4 with 2.7e-6 against
    1.9e-6).
    """
    from bem.dynamics import _Model
    s = {"stiffest": lambda: generic_samples(np.random.default_rng(5), mass=3e-4, K=8),
         "slow": lambda: generic_samples(np.random.default_rng(5), mass=2.0, K=8),
         "varying inertia": _spinning_sphere_with_varying_inertia,
         "varying inertia, stiff": lambda: _spinning_sphere_with_varying_inertia(7.0)}[case]()
    run = finite_inertia(s, re_p=1.0, tol=tol, rtol=rtol)
    assert run.success and run.periods == periods, run.message
    n = run.periods + more
    reference = integrate(s, np.linspace(0, n * T, 8 * n + 1), rtol=rtol)
    start, end = reference.orientations[-9], reference.orientations[-1]
    net = start.T @ (reference.positions[-1] - reference.positions[-9]) / T
    spin = start.T @ Rotation.from_matrix(end @ start.T).as_rotvec() / T
    scale = _Model(s).velocity_scale()
    run_start = run.orientations[-9]
    run_net = np.concatenate([run_start.T @ run.net_velocity, run_start.T @ run.net_angular_velocity])
    assert np.abs(run_net - np.concatenate([net, spin])).max() / scale < run.change + 10 * rtol
    assert np.abs(run.v - reference.v[-9:-1]).max() / scale < run.change + 10 * rtol


# --------------------------------------------------------------------------- bad input


def test_bad_input_is_rejected_with_a_reason():
    s = sphere_samples(rho=1.0, gravity=(0, 0, -1.0))
    with pytest.raises(ValueError, match="thrust must be"):
        PeriodSamples(T, s.resistance, np.zeros((3, 6)), 1.0, s.centroid, s.inertia, s.internal_momentum,
                      s.free, s.gravity)
    with pytest.raises(ValueError, match="positive definite"):
        PeriodSamples(T, -s.resistance, s.thrust, 1.0, s.centroid, s.inertia, s.internal_momentum,
                      s.free, s.gravity)
    with pytest.raises(ValueError, match="gravity = 0"):
        first_order(s, re_p=1.0)
    with pytest.raises(ValueError, match="periods must be >= 1"):
        stokes_limit(s, periods=0)  # with gravity: it integrates period by period
    with pytest.raises(ValueError, match="outside the free directions"):
        rotator = PeriodSamples(T, s.resistance, s.thrust, s.mass, s.centroid, s.inertia,
                                s.internal_momentum, np.eye(6)[:, 5:], s.gravity)
        finite_inertia(rotator, re_p=1.0, initial_velocity=np.ones(6))


def test_the_dynamics_runs_its_small_products_on_one_blas_thread(monkeypatch):
    """Issue 23 point 8: on a threaded BLAS the interpolant's tiny products stalled whenever another
    process held a core (10 to 45 s for a 0.8 s dynamics); every solution runs on one BLAS thread,
    and the limit is put back after it (benchmarks/dynamics.py times the phase quiet and busy)."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads():
        return max([p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"], default=1)

    seen, calls = [], [0]
    jet = TrigSeries.jet

    def watched(self, t, order):
        calls[0] += 1
        if calls[0] % 20 == 1:  # threadpool_info takes milliseconds: every 20th of the thousands of calls
            seen.append(blas_threads())
        return jet(self, t, order)

    samples = sphere_samples(2.0, gravity=(0.0, 0.0, -1.0))
    monkeypatch.setattr(TrigSeries, "jet", watched)
    with threadpool_limits(limits=2, user_api="blas"):  # a threaded BLAS outside, as on a 2-core machine
        outside = blas_threads()
        if outside == 1:
            pytest.skip("this BLAS has one thread only: the limit cannot be seen lifted")
        stokes_limit(samples)
        first_order(sphere_samples(2.0), 0.1)
        finite_inertia(samples, 0.1)
        integrate(samples, np.linspace(0.0, T, 5))
        assert blas_threads() == outside
    assert seen and set(seen) == {1}
