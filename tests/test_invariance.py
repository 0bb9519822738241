"""Translation invariance (issue 10, point 1): a body far from the origin of its coordinates.

Moving a body by ``s`` (in body sizes) changes nothing physical; what the computer sees is the
rounding of the moved coordinates, ``~1e-16 s`` of the body size.  Before the solver moved every
integral to a local origin, the cancellation about the global origin cost far more (measured on
the sphere below): centroid off by 6e-3 sizes at s = 1e5 and by 4 at 1e6, inertia wrong by x1e3
at 1e5, rotation resistance 1e-2 off at 1e8, R not positive definite at 1e9, and the tractions
1e-4 off at any s (rounding switched the interior pressure point between equal elements).  Required here: the near result to 1e-9 up to s = 1e6, and beyond
that ``C s 1e-16`` with C measured by the sweeps below (sphere and ellipsoid of 320 elements,
direction (1, 0.7, 0.3)/|.|, s = 1e0 .. 1e8; also 1e9 when measuring):

* tractions: largest C = 3.3 (the node rounding moves each element by 1e-16 s / h of its size
  and the pointwise traction follows it): C = 10 asserted;
* R blocks, volume, centroid, inertia: largest C = 0.3 (centroid in radii of gyration): C = 1.

The swimmer's towed solves work about each shape's volume centroid (bem/sampling.py hands it to
the dynamics as ``PeriodSamples.reference``; before, R about P kept only ``1e-16 s^2`` of the
rotation block and R was not positive definite at s = 1e6).  Swept over s = 1e0 .. 1e8 (1e9 when
measuring), the largest C beyond s = 1e6:

* sedimenting sphere (320 elements, 4 samples): R 0.04 (0.22 at 1e9), mass, centroid, inertia
  0.07, velocity of G (Stokes and finite Re_p) 0.03;
* two-sphere stroke (2 x 80 elements, recycled solver, 4 samples): R 0.07, centroid and the solve's
  centre 0.93 of a (0.2 of the radius of gyration), thrust 0.5, Stokes-limit velocity of the mean
  centroid W 0.5, slope d<U>/dRe_p at W 1.3 (1.9 at 1e5): C = 10 asserted for the swimmer results.

P itself, a point of the body ``s`` away, also moves with the rotation noise of the solve times
``s``: 5e-15 U / a for the sphere that does not turn, 1.3e-11 of the slope per unit a for the
two spheres (the GMRES tolerance); measured at most 1.3 x (noise x s) for the sphere's P and 0.09
x for the two spheres' slope, asserted 10 x and 2 x.  The far sedimentation runs as fast as the
near one (measured 0.5 to 1 x).
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

import meshes
from bem import dynamics
from bem.mass import mass_properties
from bem.rotations import transfer
from bem.sampling import sample_period
from bem.swimming import swim
from bem.swimmer import RigidPart, Swimmer
from bem.towed import solve_towed
from validation import paper_swimmers

DIRECTION = np.array([1.0, 0.7, 0.3]) / np.linalg.norm([1.0, 0.7, 0.3])
SHIFTS = [10.0 ** k for k in range(9)]
C_TRACTION, C_INTEGRAL, C_SWIMMER = 10.0, 1.0, 10.0


def tolerance(shift: float, c: float) -> float:
    return max(1e-9 if shift <= 1e6 else 0.0, c * shift * 1e-16)


BODIES = {"sphere": lambda: meshes.sphere(1.0, 2), "ellipsoid": lambda: meshes.ellipsoid((1.0, 2.0, 3.0), 320)}


@pytest.fixture(scope="module", params=sorted(BODIES))
def near(request):
    surface = BODIES[request.param]()
    return surface, solve_towed(surface), mass_properties(surface, 2.0)


def relative(a: np.ndarray, b: np.ndarray, scale: float | None = None) -> float:
    return float(np.linalg.norm(a - b) / (np.linalg.norm(b) if scale is None else scale))


@pytest.mark.parametrize("shift", SHIFTS)
def test_resistance_and_tractions_do_not_depend_on_position(near, shift: float) -> None:
    surface, ref, _ = near
    offset = shift * DIRECTION
    far = solve_towed(surface.translated(offset), center=ref.center + offset)
    r, r0 = far.resistance, ref.resistance
    coupling_scale = np.sqrt(np.linalg.norm(r0[:3, :3]) * np.linalg.norm(r0[3:, 3:]))
    errors = {"translation": relative(r[:3, :3], r0[:3, :3]), "rotation": relative(r[3:, 3:], r0[3:, 3:]),
              "coupling": max(relative(r[:3, 3:], r0[:3, 3:], coupling_scale),
                              relative(r[3:, :3], r0[3:, :3], coupling_scale)),
              "grand": relative(far.grand_resistance, ref.grand_resistance),
              "centre": float(np.abs(far.body_centers - offset - ref.body_centers).max())}
    for name, error in errors.items():
        assert error < tolerance(shift, C_INTEGRAL), name
    assert np.all(far.center == ref.center + offset)  # the user's point, unchanged
    for columns in (slice(0, 3), slice(3, 6)):
        assert relative(far.traction[:, :, columns], ref.traction[:, :, columns]) < tolerance(shift, C_TRACTION)
    assert np.linalg.eigvalsh(0.5 * (r + r.T))[0] > 0.99 * np.linalg.eigvalsh(0.5 * (r0 + r0.T))[0]


@pytest.mark.parametrize("shift", SHIFTS)
def test_mass_properties_do_not_depend_on_position(near, shift: float) -> None:
    surface, _, ref = near
    offset = shift * DIRECTION
    far = mass_properties(surface.translated(offset), 2.0)
    size = np.sqrt(np.trace(ref.body_second_moment[0]) / ref.mass)  # radius of gyration
    tol = tolerance(shift, C_INTEGRAL)
    assert abs(far.volume / ref.volume - 1) < tol
    assert np.abs(far.centroid - offset - ref.centroid).max() < tol * size
    assert np.abs(far.body_centroid - offset - ref.body_centroid).max() < tol * size
    assert relative(far.inertia, ref.inertia) < tol
    assert relative(far.body_second_moment, ref.body_second_moment) < tol


def test_two_far_bodies_mass_properties() -> None:
    # spheres of radii 1 and 2, 10 apart: inertia about G = sum (2/5) m_k a_k^2 + reduced-mass term,
    # compared with the same pair near the origin (parallel axes through each body's own centroid)
    pair = meshes.two_spheres_line(1.0, 2.0, distance=10.0, subdivisions=2)
    ref = mass_properties(pair)
    for shift in (1e3, 1e6):
        far = mass_properties(pair.translated(shift * DIRECTION))
        assert relative(far.inertia, ref.inertia) < 1e-9
        assert relative(far.body_second_moment, ref.body_second_moment) < 1e-9
        assert np.abs(far.body_centroid - shift * DIRECTION - ref.body_centroid).max() < 1e-9


def sedimenting(offset: np.ndarray) -> Swimmer:
    """Rigid sphere of density 2 under g = 0.5 (-z), its body frame's origin P ``offset`` away."""
    return Swimmer((RigidPart(meshes.sphere(1.0, 2).translated(offset)),), 2 * np.pi, density=2.0,
                   gravity=np.array([0.0, 0.0, -0.5]), length=1.0)


@pytest.fixture(scope="module")
def sedimenting_near():
    solve_towed(meshes.sphere(1.0, 1))  # load the compiled kernels before timing anything
    start = time.perf_counter()
    result = swim(sedimenting(np.zeros(3)), samples=4, workers=1)
    return result, time.perf_counter() - start


@pytest.mark.parametrize("shift", SHIFTS)
def test_sedimenting_swimmer_far_from_p(sedimenting_near, shift: float) -> None:
    # The towed solves work about each shape's volume centroid c_k, handed to the dynamics as
    # PeriodSamples.reference: R and the sampled data are the near ones to rounding.
    ref, seconds_near = sedimenting_near
    offset = shift * DIRECTION
    start = time.perf_counter()
    far = swim(sedimenting(offset), samples=4, workers=1)
    seconds_far = time.perf_counter() - start
    data, data0 = far.sampled.samples, ref.sampled.samples
    tol = tolerance(shift, C_INTEGRAL)
    assert relative(data.resistance, data0.resistance) < tol
    assert np.abs(data.reference - offset - data0.reference).max() < tol
    assert abs(data.mass / data0.mass - 1) < tol
    assert np.abs(data.centroid - offset - data0.centroid).max() < tol
    assert relative(data.inertia, data0.inertia) < tol
    speed = np.linalg.norm(ref.net_velocity)
    tol = tolerance(shift, C_SWIMMER)
    for a, b in ((far.finite, ref.finite), (far.stokes, ref.stokes)):
        assert np.abs(at_point(a.v, data.centroid) - at_point(b.v, data0.centroid)).max() < tol * speed
        spin = np.abs(a.v[:, 3:]).max()  # per unit a = 1
        assert spin < tol * speed
        # P, a point of the body s away, also moves with the rotation noise of the solve times s
        assert np.abs(a.net_velocity - b.net_velocity).max() < tol * speed + 10 * spin * shift
        assert np.abs(a.net_angular_velocity).max() < tol * speed
    assert far.finite.success and far.finite.periods == ref.finite.periods
    # before the dynamics worked about a point near the body this took > 40x longer at s = 1e3
    assert seconds_far < 3 * seconds_near


def at_point(v: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K, 6) generalised velocities of P moved to body-frame ``points`` (K, 3) or (3,)."""
    points = np.broadcast_to(points, (v.shape[0], 3))
    return np.einsum("kab,kb->ka", np.array([transfer(c) for c in points]), v)


RE_P = 0.05
TWO_SPHERES = paper_swimmers.two_spheres(re_p=RE_P, subdivisions=1).swimmer


def two_spheres_far(offset: np.ndarray) -> Swimmer:
    """The built-in two-sphere stroke (2 x 80 elements) with its spheres moved by ``offset`` in the
    body frame: reference surfaces at the offset, the small prescribed offsets d(t) unchanged, so
    the pose derivatives carry no rounding of the offset."""
    parts = tuple(RigidPart(p.surface.translated(offset), p.motion) for p in TWO_SPHERES.parts)
    return replace(TWO_SPHERES, parts=parts)


def two_spheres_run(offset: np.ndarray):
    """Four samples (recycled solver), the Stokes limit and the first-order slope."""
    sampled = sample_period(two_spheres_far(offset), 4, workers=1)
    return sampled.samples, dynamics.stokes_limit(sampled.samples), dynamics.first_order(sampled.samples, RE_P)


@pytest.fixture(scope="module")
def two_spheres_near():
    return two_spheres_run(np.zeros(3))


@pytest.mark.parametrize("shift", SHIFTS)
def test_two_sphere_swimmer_far_from_p(two_spheres_near, shift: float) -> None:
    """Two rigid parts in relative motion: the slope d<U>/dRe_p and the stroke's velocities of a
    point near the body are the near ones; P, s away, moves with the rotation noise times s."""
    data0, stokes0, first0 = two_spheres_near
    offset = shift * DIRECTION
    data, stokes, first = two_spheres_run(offset)
    tol = tolerance(shift, C_INTEGRAL)
    size = np.sqrt(np.trace(data0.inertia[0]) / data0.mass)  # radius of gyration
    assert relative(data.resistance, data0.resistance) < tol
    assert np.abs(data.reference - offset - data0.reference).max() < tol * size
    assert np.abs(data.centroid - offset - data0.centroid).max() < tol * size
    tol = tolerance(shift, C_SWIMMER)
    assert relative(data.thrust, data0.thrust) < tol
    w, w0 = data.centroid.mean(axis=0), data0.centroid.mean(axis=0)  # the body's mean centroid
    speed = np.abs(stokes0.v[:, :3]).max()
    assert np.abs(at_point(stokes.v, w) - at_point(stokes0.v, w0)).max() < tol * speed
    # no net rotation: the slope is the period mean of V1 at any body point near the body
    slope, slope0 = (at_point(f.v1, c).mean(axis=0)[:3] / RE_P for f, c in ((first, w), (first0, w0)))
    scale = abs(first0.net_velocity_per_re_p[2])
    assert np.abs(slope - slope0).max() < tol * scale
    assert abs(slope0[2] / first0.net_velocity_per_re_p[2] - 1) < 1e-9
    spin = np.abs(first.v1[:, 3:]).max() / RE_P  # rad/time per unit Re_p, the spheres' radius is 1
    assert np.abs(first.net_velocity_per_re_p - first0.net_velocity_per_re_p).max() < tol * scale + 2 * spin * shift
    # the scallop theorem holds far too (Stokes-limit net motion zero to the solve's noise)
    assert np.abs(stokes.net_velocity).max() < 1e-9 * speed + 2 * np.abs(stokes.v[:, 3:]).max() * shift


def settling_samples(offset: np.ndarray, samples: int = 4) -> dynamics.PeriodSamples:
    """The sedimenting sphere's period with R and F_d about its centroid (``reference``), P at the origin."""
    surface = meshes.sphere(1.0, 2).translated(offset)
    sol, mass = solve_towed(surface), mass_properties(surface, 2.0)
    ones = np.ones((samples, 1, 1))
    return dynamics.PeriodSamples(2 * np.pi, ones * sol.resistance, np.zeros((samples, 6)), mass.mass,
                                  ones[:, 0] * mass.centroid, ones * mass.inertia, np.zeros((samples, 3)),
                                  np.eye(6), np.array([0.0, 0.0, -0.5]), reference=ones[:, 0] * sol.center)


def test_far_reference_point_dynamics() -> None:
    ref = settling_samples(np.zeros(3))
    start = time.perf_counter()
    near = (dynamics.stokes_limit(ref), dynamics.finite_inertia(ref, 2.0))
    seconds_near = time.perf_counter() - start
    speed = np.linalg.norm(near[0].net_velocity)
    # 2 rho a^2 g / (9 mu) with the 320-element drag and volume (tests/test_swimmer.py): 1e-3
    assert abs(speed / (2 * 2.0 * 0.5 / 9) - 1) < 1e-3
    for shift in (1e4, 1e8):
        offset = shift * DIRECTION
        far_samples = settling_samples(offset)
        start = time.perf_counter()
        far = (dynamics.stokes_limit(far_samples), dynamics.finite_inertia(far_samples, 2.0))
        assert time.perf_counter() - start < 3 * seconds_near
        arm = far_samples.centroid[0]  # xi_G: P is the origin, the body is ``offset`` away
        for a, b in zip(far, near):
            # the body's motion (velocity of G, V_G = T(xi_G) V_P) is the near one to rounding
            v_g = a.v @ transfer(arm).T
            assert np.abs(v_g - b.v).max() < tolerance(shift, C_INTEGRAL) * speed
            spin = np.abs(a.v[:, 3:]).max()
            assert spin < tolerance(shift, C_INTEGRAL) * speed
            # P follows as a point of the body: its extra motion is the rotation noise of the solve
            # (3e-15 of speed / a, also near) times the arm, measured 2.2e-7 of U at s = 1e8
            slack = tolerance(shift, C_INTEGRAL) * speed + 10 * spin * shift
            assert np.abs(a.net_velocity - b.net_velocity).max() < slack
            assert np.abs(a.net_angular_velocity).max() < tolerance(shift, C_INTEGRAL) * speed
