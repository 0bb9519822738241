"""Towed rigid bodies against exact Stokes-flow results.

References: Stokes' law for the sphere (drag 6 pi mu a, torque 8 pi mu a^3,
uniform traction -3 mu U / (2a) and -3 mu Omega x n; Happel & Brenner 1965
sec 4.2-4.3); the rigid-body transfer of R between reference points (exact
kinematics); the equilibrium-charge form of the traction on a translating
ellipsoid (Kim & Karrila, Microhydrodynamics, 1991, sec 3.3).  Tolerances
come from the convergence measured in test_sphere_convergence_order.
"""
from __future__ import annotations

import numpy as np
import pytest

import meshes
from bem.geometry import centroids, element_moments
from bem.rotations import rigid_velocities, transfer
from bem.towed import solve_towed

EXACT = np.array([6 * np.pi] * 3 + [8 * np.pi] * 3)


@pytest.fixture(scope="module")
def spheres() -> dict:
    """Curved unit spheres of 80, 320, 1280 elements (subdivisions 1, 2, 3)."""
    return {n: solve_towed(meshes.sphere(1.0, n)) for n in (1, 2, 3)}


def test_sphere_resistance_at_1280_elements(spheres: dict) -> None:
    err = np.abs(np.diag(spheres[3].resistance) / EXACT - 1)
    # measured: 4e-6 (translation), 5.3e-5 (rotation); the requirement is 1e-4
    assert err.max() < 1e-4
    off = spheres[3].resistance - np.diag(np.diag(spheres[3].resistance))
    assert np.abs(off).max() < 1e-10 * EXACT.max()


def test_sphere_convergence_order(spheres: dict) -> None:
    # Three refinements, h halves each time: measured orders ~4 (translation), ~3.3 (rotation).
    err = np.array([np.abs(np.diag(spheres[n].resistance) / EXACT - 1) for n in (1, 2, 3)])
    orders = np.log2(err[:-1] / err[1:])
    assert orders[:, :3].min() > 3.0
    assert orders[:, 3:].min() > 2.5


def traction_errors(sol) -> tuple[float, float]:
    """Relative RMS error of the translation and rotation tractions against Stokes' sphere."""
    area = element_moments(sol.surface).area
    n = sol.surface.n_elements
    exact_t = np.zeros((n, 3, 3))
    for a in range(3):
        exact_t[:, a, a] = -1.5  # f = -3 mu U / (2 a), uniform
    _, normal = centroids(sol.surface)
    exact_r = -3.0 * rigid_velocities(normal, np.zeros(3))[:, :, 3:]  # f = -3 mu Omega x n

    def rms(diff: np.ndarray) -> np.ndarray:
        return np.sqrt((area[:, None] * (diff ** 2).sum(axis=1)).sum(axis=0) / area.sum())

    return (float(rms(sol.traction[:, :, :3] - exact_t).max() / 1.5),
            float(rms(sol.traction[:, :, 3:] - exact_r).max() / (3.0 * np.sqrt(2.0 / 3.0))))


def test_sphere_tractions(spheres: dict) -> None:
    errors = np.array([traction_errors(spheres[n]) for n in (1, 2, 3)])
    # 1280 elements, measured: 4.6e-5 (translation; the requirement is 1e-3) and 3.1e-3 for the
    # rotation, whose exact traction varies linearly across each constant element
    assert errors[2, 0] < 1e-4
    assert errors[2, 1] < 4e-3
    # measured orders: ~3.8 (translation: the uniform exact traction is representable) and ~1.0
    # (rotation: element-to-element oscillation of piecewise-constant collocation, which averages
    # out in R, whose order is ~3.3 above)
    orders = np.log2(errors[:-1] / errors[1:])
    assert orders[:, 0].min() > 3.0
    assert orders[:, 1].min() > 0.9


def test_viscosity_scales_resistance_and_traction(spheres: dict) -> None:
    sol = solve_towed(meshes.sphere(1.0, 1), viscosity=3.5)
    assert np.allclose(sol.resistance, 3.5 * spheres[1].resistance, rtol=1e-12, atol=1e-12)
    assert np.allclose(sol.traction, 3.5 * spheres[1].traction, rtol=1e-12, atol=1e-12)


def test_reference_point_transfer_is_exact() -> None:
    # A sphere centred at c, torques about the origin: R_0 = T^T R_c T with T the rigid transfer.
    c = np.array([0.3, -0.2, 0.5])
    about_c = solve_towed(meshes.sphere(1.0, 2, center=c))
    about_0 = solve_towed(meshes.sphere(1.0, 2, center=c), center=np.zeros(3))
    t = transfer(c)
    assert np.allclose(about_0.resistance, t.T @ about_c.resistance @ t, rtol=0, atol=1e-10)
    # and the coupling block against the analytic sphere result -6 pi mu [c]x
    assert abs(about_0.resistance[0, 4] - 6 * np.pi * c[2]) < 1e-3 * 6 * np.pi * abs(c[2])


@pytest.mark.parametrize("bodies", ["sphere", "two spheres"])
def test_mobility_does_not_depend_on_the_reference_point(bodies: str) -> None:
    # M about a far centre is the near M moved exactly, M_c = T^-1 M_p T^-T with T = transfer(p - c);
    # inverting R about c itself was 9e-5 off at 1e6 and 1 % at 1e7 (the diagonal 2.6e14, -2.6e14,
    # -2.6e-4 at 1e9, a centre now refused: bem.arguments.FARTHEST_CENTER)
    surface = meshes.sphere(1.0, 2) if bodies == "sphere" else meshes.two_spheres_line(1.0, 0.5, 4.0, 1)
    near = solve_towed(surface)
    m_near = np.linalg.inv(near.resistance)
    assert np.allclose(near.mobility, m_near, rtol=0, atol=1e-14 * np.abs(m_near).max())
    for far in (1e3, 1e5, 1e6):
        center = near.center + far * np.array([1.0, 0.0, 0.0])
        sol = solve_towed(surface, center=center)
        back = transfer(center - near.center)
        expected = back @ m_near @ back.T
        scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))  # each entry's own size
        assert np.all(np.abs(sol.mobility - expected) <= 1e-12 * scale)
        assert np.all(np.diag(sol.mobility) > 0)


def test_resistance_symmetric_on_curved_ellipsoid() -> None:
    sol = solve_towed(meshes.ellipsoid((1.0, 2.0, 3.0), elements=1000), center=np.array([0.1, 0.2, 0.3]))
    # the exact R is symmetric for any reference point; measured asymmetry ~5e-7
    assert sol.diagnostics.asymmetry < 1e-5


def ellipsoid_traction_error(axes: np.ndarray, elements: int) -> float:
    """Relative RMS traction error of a translating ellipsoid against the exact
    f = F / (4 pi a b c) / sqrt(x^2/a^4 + y^2/b^4 + z^2/c^4), uniform in direction."""
    sol = solve_towed(meshes.ellipsoid(tuple(axes), elements=elements))
    x, _ = centroids(sol.surface)
    area = element_moments(sol.surface).area
    h = np.sqrt(((x / axes ** 2) ** 2).sum(axis=1))
    worst = 0.0
    for a in range(3):
        exact = np.zeros((x.shape[0], 3))
        exact[:, a] = -sol.resistance[a, a] / (4 * np.pi * axes.prod()) / h
        rms = np.sqrt((area * ((sol.traction[:, :, a] - exact) ** 2).sum(axis=1)).sum() / area.sum())
        worst = max(worst, rms / np.sqrt((area * (exact ** 2).sum(axis=1)).sum() / area.sum()))
    return worst


def test_ellipsoid_translation_traction_is_the_equilibrium_charge_density() -> None:
    axes = np.array([1.0, 1.5, 2.5])
    coarse, fine = ellipsoid_traction_error(axes, 300), ellipsoid_traction_error(axes, 1200)
    # pointwise traction of constant collocation converges as h (measured order ~1, 5.4e-3 at 1200)
    assert fine < 8e-3
    assert np.log2(coarse / fine) > 0.8


def test_traction_gauge_is_the_physical_one() -> None:
    # Reciprocal theorem with the point-source flow u_s = (x - x0)/|x - x0|^3 (x0 inside; zero
    # pressure; no force or torque on the body): int f . u_s dS = 0 for the physical traction f of a
    # rigid motion, whereas f + c n gives 4 pi c.  On a pear R = 1 + 0.35 P3(cos theta), the
    # deflation gauge (int q . n dS = 0) differs from the physical traction by a pressure of 2e-3
    # of the traction; the interior-pressure correction must remove it.
    rows = []
    for sub in (2, 3):
        surface = meshes.legendre_sphere(1.0, {3: 0.35}, subdivisions=sub)
        sol = solve_towed(surface)
        x, normal = centroids(surface)
        area = element_moments(surface).area
        f = sol.traction[:, :, 2]
        deflation_gauge = f - (np.einsum("j,ja,ja->", area, f, normal) / area.sum()) * normal
        x0 = sol.body_centers[0] + np.array([0.1, -0.1, 0.2])
        us = (x - x0) / (np.linalg.norm(x - x0, axis=1) ** 3)[:, None]
        scale = np.einsum("j,ja,ja->", area, np.abs(f), np.abs(us))
        rows.append([abs(np.einsum("j,ja,ja->", area, g, us)) / scale for g in (f, deflation_gauge)])
    rows = np.array(rows)
    # measured: physical 2.1e-3 -> 1.2e-4 (converging); deflation gauge 4.1e-3 -> 3.4e-3 (a plateau)
    assert rows[1, 0] < 5e-4
    assert rows[0, 0] / rows[1, 0] > 4
    assert rows[1, 1] > 5 * rows[1, 0]


def test_two_unequal_spheres_against_jeffrey_onishi() -> None:
    from validation.references import two_sphere_resistance
    a, b, d = 1.0, 1.5, 5.0
    sol = solve_towed(meshes.two_spheres_line(a, b, distance=d, subdivisions=3))
    g = sol.grand_resistance
    exact = two_sphere_resistance(a, b, d)
    # 12x12 grand resistance, each body about its centre; measured 5.3e-5 of the largest entry
    # at 1280 elements per sphere (5.2e-4 at 320: order 3.3)
    assert np.abs(g - exact).max() / np.abs(exact).max() < 1e-4
    t = np.concatenate([transfer(c - sol.center) for c in sol.body_centers])
    assert np.allclose(sol.resistance, t.T @ g @ t, rtol=0, atol=1e-9 * np.abs(g).max())


@pytest.mark.parametrize("axes", [(5.0, 1.0, 1.0), (1.0, 1.0, 0.2), (1.0, 2.0, 3.0)])
def test_ellipsoids_of_aspect_up_to_5_at_2000_elements(axes: tuple) -> None:
    from validation.references import ellipsoid_resistance, spheroid_resistance
    sol = solve_towed(meshes.ellipsoid(axes, elements=2000))
    exact = ellipsoid_resistance(axes)
    if axes[1] == axes[2]:  # prolate along x: spheroid closed forms (axis along z there) agree
        sph = np.diag(spheroid_resistance(axes[0], axes[1]))
        assert np.allclose(np.diag(exact), sph[[2, 0, 1, 5, 3, 4]], rtol=1e-10)
    elif axes[0] == axes[1]:  # oblate along z
        assert np.allclose(np.diag(exact), np.diag(spheroid_resistance(axes[2], axes[0])), rtol=1e-10)
    err = np.abs(np.diag(sol.resistance) / np.diag(exact) - 1)
    # measured max: 5.1e-5 (5:1 prolate), 8.1e-5 (5:1 oblate), 4.0e-5 (1:2:3); the requirement is 1e-4
    assert err.max() < 1e-4
    off = sol.resistance - np.diag(np.diag(sol.resistance))
    assert np.abs(off).max() < 1e-5 * np.abs(exact).max()
    assert sol.diagnostics.asymmetry < 1e-5


def test_flat_5120_face_sphere_stl(tmp_path) -> None:
    import trimesh

    import bem
    path = tmp_path / "sphere.stl"
    trimesh.creation.icosphere(subdivisions=4, radius=1.0).export(path)
    sol = bem.resistance(str(path))
    assert sol.surface.n_elements == 5120
    diag = np.diag(sol.resistance)
    # Against the unit sphere the facets approximate: measured 8.4e-4 (translation) and 2.5e-3
    # (rotation).  These are the geometry's own O(h^2) deficit: the inscribed polyhedron has 2.2e-3
    # less volume, and the torque scales as a^3.
    err = np.abs(diag / EXACT - 1)
    assert err[:3].max() < 2e-3
    assert err[3:].max() < 3e-3
    # Against the sphere of the polyhedron's own volume: measured 1.2e-4 and 3.5e-4.
    a_vol = (3 * trimesh.load(path).volume / (4 * np.pi)) ** (1 / 3)
    err_vol = np.abs(diag / (EXACT * np.array([a_vol] * 3 + [a_vol ** 3] * 3)) - 1)
    assert err_vol.max() < 5e-4
