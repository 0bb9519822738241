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

The swimmer hands the dynamics R about P, which keeps only ``1e-16 s^2`` of the rotation block:
its test stops at s = 1e4.  With R about a point near the body (``PeriodSamples.reference``) the
dynamics is invariant to s = 1e8, except that P, a point of the body ``s`` away, also moves with
the rotation noise of the solve (3e-15 U / a for a sphere that does not turn) times ``s``.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

import meshes
from bem import dynamics
from bem.mass import mass_properties
from bem.swimming import swim
from bem.swimmer import RigidPart, Swimmer
from bem.towed import solve_towed, transfer

DIRECTION = np.array([1.0, 0.7, 0.3]) / np.linalg.norm([1.0, 0.7, 0.3])
SHIFTS = [10.0 ** k for k in range(9)]
C_TRACTION, C_INTEGRAL = 10.0, 1.0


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


@pytest.mark.parametrize("shift", [1e2, 1e4])
def test_sedimenting_swimmer_far_from_p(sedimenting_near, shift: float) -> None:
    # The swimmer hands the dynamics R about P (bem/swimmer.py), which rounds the rotation block
    # by 1e-16 s^2 of itself: measured 5e-12 of the settling speed at s = 1e4; at 1e6 R about P
    # is no longer positive definite (see test_far_reference_point_dynamics for the data that
    # fixes this: R about a point near the body).
    ref, seconds_near = sedimenting_near
    offset = shift * DIRECTION
    start = time.perf_counter()
    far = swim(sedimenting(offset), samples=4, workers=1)
    seconds_far = time.perf_counter() - start
    speed = np.linalg.norm(ref.net_velocity)
    for a, b in ((far.net_velocity, ref.net_velocity), (far.stokes_net_velocity, ref.stokes_net_velocity)):
        assert np.abs(a - b).max() < 1e-9 * speed
    assert np.abs(far.net_angular_velocity).max() < 1e-9 * speed
    data, data0 = far.sampled.samples, ref.sampled.samples
    assert abs(data.mass / data0.mass - 1) < 1e-9
    assert np.abs(data.centroid - offset - data0.centroid).max() < 1e-9
    assert relative(data.inertia, data0.inertia) < 1e-9
    assert far.finite.success and far.finite.periods == ref.finite.periods
    # before the dynamics worked about a point near the body this took > 40x longer at s = 1e3
    assert seconds_far < 3 * seconds_near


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
