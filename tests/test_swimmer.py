"""Swimmers on BEM meshes against independent results (issue "Dense swimmers", point 5).

References: the dense squirmer's equations 2.4 and 2.5 of the paper (analytic
coefficients, solved in closed form for harmonic slip); Stokes sedimentation
``2 rho a^2 g / (9 mu)``; the decay time ``m / (6 pi mu a)``; the scallop theorem
(zero Stokes-limit mean of a reciprocal stroke); and exact invariances (choice of P
and of the body-frame axes).  BEM tolerances follow from the sphere's measured
resistance error: 5.2e-4 at 320 elements (tests/test_towed.py), 2e-3 at 80.
"""
from __future__ import annotations

import numpy as np
import pytest

import meshes
from bem import dynamics
from bem.sampling import sample_period
from bem.swimming import swim
from bem.swimmer import RigidPart, Swimmer
from validation import paper_swimmers

A = 1.0
MU = 1.0


def squirmer(b: float, c: float, re_p: float, subdivisions: int = 2) -> Swimmer:
    """Rigid sphere with slip u' = B cos(t) sin(theta) e_theta + C sin(t) sin(theta) e_phi."""
    ez = np.array([0.0, 0.0, 1.0])

    def slip(t: float, x: np.ndarray, n: np.ndarray) -> np.ndarray:
        e_theta_sin = -(ez[None, :] - n[:, 2:3] * n)       # sin(theta) e_theta
        e_phi_sin = np.cross(ez[None, :], n)                 # sin(theta) e_phi
        return b * np.cos(t) * e_theta_sin + c * np.sin(t) * e_phi_sin

    part = RigidPart(meshes.sphere(A, subdivisions), None, slip)
    return Swimmer((part,), 2 * np.pi, density=re_p * MU / A ** 2, viscosity=MU, length=A)


def test_squirmer_follows_eq_2_4_and_2_5() -> None:
    b, c, re_p = 0.3, 0.2, 0.8
    result = swim(squirmer(b, c, re_p), samples=16, workers=1)
    v = result.finite.v
    t = result.finite.times
    # eq 2.4: (2 a^2 rho / 9 mu) U' + U = (2/3) B cos t  ->  U = (2/3) B Re[e^{it} / (1 + i tau_u)]
    tau_u = 2 * A ** 2 * re_p / 9
    u_exact = (2 / 3) * b * np.real(np.exp(1j * t) / (1 + 1j * tau_u))
    # eq 2.5: (a^2 rho / 15 mu) Omega' + Omega = -(3/(8 pi a^3)) int n x u' dS = -(C / a) sin t
    tau_w = A ** 2 * re_p / 15
    w_exact = -(c / A) * np.imag(np.exp(1j * t) / (1 + 1j * tau_w))
    # 320 elements: the drag and torque are 7e-5 / 5e-4 off (tests/test_towed.py); measured 9e-5 (U), 1.2e-4 (Omega)
    assert np.abs(v[:, 2] - u_exact).max() < 1e-3 * (2 / 3) * b
    assert np.abs(v[:, 5] - w_exact).max() < 1e-3 * c / A
    assert np.abs(v[:, [0, 1, 3, 4]]).max() < 1e-10
    # reciprocal slip: no net motion at any Re_p (ERRATA: eq 2.4, 2.5 right)
    assert np.abs(result.net_velocity).max() < 1e-10 * b
    assert np.abs(result.net_angular_velocity).max() < 1e-10 * c
    assert np.abs(result.net_velocity_per_re_p).max() < 1e-10 * b


def test_sphere_sediments_at_stokes_velocity() -> None:
    rho, g = 2.0, 0.5
    part = RigidPart(meshes.sphere(A, 2))
    swimmer = Swimmer((part,), 2 * np.pi, density=rho, viscosity=MU, gravity=np.array([0, 0, -g]), length=A)
    result = swim(swimmer, samples=4, workers=1)
    terminal = 2 * rho * A ** 2 * g / (9 * MU)
    # 320 elements: measured -7.8e-5 (drag 6.6e-5 low, volume 1.4e-4 low)
    assert abs(-result.net_velocity[2] / terminal - 1) < 1e-3
    assert abs(-result.stokes_net_velocity[2] / terminal - 1) < 1e-3
    assert result.net_velocity_per_re_p is None  # first order is refused with gravity


@pytest.mark.parametrize("rho", [3.0, 0.0, 1.0])
def test_sphere_in_a_dense_fluid_settles_with_its_excess_density(rho) -> None:
    """Buoyancy: U = 2 (rho_p - rho_f) g a^2 / (9 mu) in a fluid of density rho_f = 1 (rho_p = 0: the
    Stokes-limit path of swim, rising; rho_p = rho_f: at rest).  With gravity there is no slope,
    neutrally buoyant or not: a change of Re_p changes rho_p and the weight with it (a neutral
    sphere reported the slope 0, where its settling speed grows with rho_p at the first order).
    320 elements: drag 6.6e-5 and volume 1.4e-4 off (measured 7.8e-5 of the rho_f = 0 speed)."""
    rho_f, g = 1.0, 0.5
    swimmer = Swimmer((RigidPart(meshes.sphere(A, 2)),), 2 * np.pi, density=rho, viscosity=MU,
                      gravity=np.array([0, 0, -g]), length=A, fluid_density=rho_f)
    assert not swimmer.has_stroke
    result = swim(swimmer, samples=4, workers=1)
    assert result.success and not result.stroke
    terminal = -2 * (rho - rho_f) * A ** 2 * g / (9 * MU)
    scale = 2 * max(rho, rho_f) * A ** 2 * g / (9 * MU)
    for velocity in (result.net_velocity, result.stokes_net_velocity):
        assert abs(velocity[2] - terminal) < 1e-3 * scale and np.abs(velocity[:2]).max() < 1e-10 * scale
    assert result.net_velocity_per_re_p is None
    assert result.to_dict()["Re_p"] is None and "no stroke" in repr(result)


def test_sphere_velocity_decays_with_time_constant_m_over_6_pi_mu_a() -> None:
    rho = 3.0
    swimmer = Swimmer((RigidPart(meshes.sphere(A, 2)),), 2 * np.pi, density=rho, viscosity=MU, length=A)
    data = sample_period(swimmer, 4, workers=1).samples
    tau = (4 / 3) * np.pi * A ** 3 * rho / (6 * np.pi * MU * A)
    times = np.linspace(0, 3 * tau, 7)
    traj = dynamics.integrate(data, times, initial_velocity=np.array([1.0, 0, 0, 0, 0, 0]))
    speed = traj.v[:, 0]
    fitted = -times[1:] / np.log(speed[1:] / speed[0])
    # decay rate 6 pi mu a / m with the BEM drag (6.6e-5 off) and BEM volume (1e-4 off)
    assert np.abs(fitted / tau - 1).max() < 1e-3


@pytest.fixture(scope="module")
def two_spheres_coarse() -> paper_swimmers.Builtin:
    return paper_swimmers.two_spheres(beta=2.0, eps=0.1, amplitude=1.0, re_p=0.01, subdivisions=1)


def test_reciprocal_strokes_do_not_swim_without_inertia(two_spheres_coarse) -> None:
    for b in (two_spheres_coarse, paper_swimmers.deforming_sphere(eps=0.2, subdivisions=1)):
        data = sample_period(b.swimmer, 16, workers=1).samples
        stokes = dynamics.stokes_limit(data)
        scale = np.abs(stokes.v[:, :3]).max()
        # scallop theorem: the period mean vanishes to round-off (measured ~1e-12 of the stroke speed)
        assert np.abs(stokes.net_velocity).max() < 1e-9 * scale


def test_finite_re_p_tends_to_first_order_slope(two_spheres_coarse) -> None:
    data = sample_period(two_spheres_coarse.swimmer, 16, workers=1).samples
    slope = dynamics.first_order(data, two_spheres_coarse.swimmer.re_p).net_velocity_per_re_p[2]
    differences = []
    for re_p in (0.04, 0.02):
        scaled = dynamics.PeriodSamples(data.period, data.resistance, data.thrust,
                                        data.mass * re_p / two_spheres_coarse.swimmer.re_p,
                                        data.centroid, data.inertia * re_p / two_spheres_coarse.swimmer.re_p,
                                        data.internal_momentum * re_p / two_spheres_coarse.swimmer.re_p,
                                        data.free, data.gravity, data.reference)
        mean = dynamics.finite_inertia(scaled, re_p).net_velocity[2]
        differences.append(mean / re_p / slope - 1)
    # measured -1.0e-3 at 0.04 and -2.5e-4 at 0.02: the difference falls as Re_p^2 for two spheres
    assert abs(differences[1]) < 5e-4
    assert 3.0 < differences[0] / differences[1] < 5.0


def shifted_two_spheres(shift: np.ndarray, rotation: np.ndarray) -> Swimmer:
    """The built-in two-sphere stroke in a body frame moved by ``shift`` and turned by ``rotation``."""
    base = paper_swimmers.two_spheres(beta=2.0, eps=0.1, amplitude=1.0, re_p=0.05, subdivisions=1).swimmer
    parts = []
    for part in base.parts:
        surface = part.surface
        turned = type(surface)(surface.nodes @ rotation.T, surface.elements, surface.body)
        parts.append(RigidPart(turned, lambda t, p=part: (np.eye(3), rotation @ p.pose(t)[1] + shift)))
    return Swimmer(tuple(parts), base.period, base.density, base.viscosity, length=base.length)


def test_net_velocity_independent_of_reference_point_and_frame() -> None:
    angle = 0.7
    rot = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    plain = swim(shifted_two_spheres(np.zeros(3), np.eye(3)), samples=8, workers=1)
    moved = swim(shifted_two_spheres(np.array([0.3, -0.2, 0.5]), np.eye(3)), samples=8, workers=1)
    turned = swim(shifted_two_spheres(np.zeros(3), rot), samples=8, workers=1)
    ref = plain.net_velocity
    scale = np.abs(ref).max()
    # same discrete problem up to a rigid change of coordinates: measured 2e-12 (shift), 2e-10 (turn)
    assert np.abs(moved.net_velocity - ref).max() < 1e-7 * scale
    assert np.abs(turned.net_velocity - rot @ ref).max() < 1e-7 * scale
    assert np.abs(moved.net_velocity_per_re_p - plain.net_velocity_per_re_p).max() < 1e-7 * scale / 0.05


def test_centroid_rate_check_converges_when_the_volume_changes() -> None:
    """Reynolds transport ``d x_G/dt = (1/V) int (x - x_G) u'.n dS`` against the spectral derivative of
    the sampled centroid, for the deforming sphere whose volume changes by 6e-5 over the stroke: no
    towed solve, only the geometry (bem/sampling.py).  Measured 4.1e-7 at K = 16 and 6.9e-13 at 32
    (spectral); ``(1/V) int x u'.n dS`` alone, exact only at constant volume, stalls at 6.4e-5."""
    from bem.mass import mass_properties
    from bem.sampling import _centroid_rate_mismatch, _surface_motion
    swimmer = paper_swimmers.deforming_sphere(subdivisions=1).swimmer
    configurations = [swimmer.configuration(swimmer.period * k / 32) for k in range(32)]
    mismatch = _centroid_rate_mismatch([_surface_motion(c) for c in configurations],
                                       [mass_properties(c.surface) for c in configurations], swimmer.period)
    assert mismatch < 1e-10


def test_a_sample_count_that_does_not_resolve_the_slope_is_not_a_success() -> None:
    """Issue 23 point 3: the deforming sphere at 6 samples gave a slope 24 % off the converged one
    while the stroke's check read 3 % and passed it.  The slope check drops the sampled data's two
    highest harmonics: 1.0 at K = 6 (the stroke's own harmonic 2 is one of them), a failure; at
    K = 12 it passes, and the slope is within SLOPE_SAMPLING of K = 16's (measured 1.4e-5)."""
    from bem.swimming import SLOPE_SAMPLING
    sphere = paper_swimmers.deforming_sphere(subdivisions=1).swimmer
    coarse, fine, finer = (swim(sphere, samples=k, workers=1) for k in (6, 12, 16))
    assert not coarse.success and coarse.slope_sampling_error > SLOPE_SAMPLING
    assert "6 samples do not resolve the slope" in coarse.message and "at least 12" in coarse.message
    assert fine.success and finer.success and fine.slope_sampling_error < SLOPE_SAMPLING
    assert abs(fine.net_velocity_per_re_p[2] / finer.net_velocity_per_re_p[2] - 1) < SLOPE_SAMPLING
    assert abs(coarse.net_velocity_per_re_p[2] / finer.net_velocity_per_re_p[2] - 1) > 0.2  # what it caught
