"""Mass properties from the surface against the exact ellipsoid (volume 4/3 pi abc, centroid 0,
inertia (m/5)(b^2 + c^2), ...).  The divergence-theorem integrals are exact on the quadratic
elements, so what remains is the mesh's own geometric error, which converges as h^4
(tests/test_meshes.py); measured 2.8e-5 (volume) and 6.4e-5 (inertia) at 800 elements."""
from __future__ import annotations

import numpy as np

import meshes
from bem.mass import mass_properties


def test_ellipsoid_mass_properties() -> None:
    a, b, c, rho = 1.0, 2.0, 3.0, 2.0
    errors = []
    for elements in (200, 800):
        m = mass_properties(meshes.ellipsoid((a, b, c), elements=elements, center=(0.5, -0.2, 0.1)), rho)
        volume = 4 / 3 * np.pi * a * b * c
        inertia = rho * volume / 5 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        assert np.allclose(m.centroid, [0.5, -0.2, 0.1], rtol=0, atol=1e-4)
        assert np.abs(m.inertia - np.diag(np.diag(m.inertia))).max() < 1e-4 * inertia.max()
        errors.append(max(abs(m.volume / volume - 1), abs(m.mass / (rho * volume) - 1),
                          np.abs(np.diag(m.inertia) / inertia - 1).max()))
    assert errors[1] < 2e-4
    assert np.log2(errors[0] / errors[1]) > 2.5  # h halves: order ~4 expected, at least 2.5 asserted


def test_two_bodies_second_moments_about_their_own_centroids() -> None:
    s = meshes.two_spheres_line(1.0, 2.0, distance=10.0, subdivisions=3)
    m = mass_properties(s, 1.0)
    for k, r in enumerate((1.0, 2.0)):
        vol = 4 / 3 * np.pi * r ** 3
        # int (x - x_k)(x - x_k)^T dV = vol r^2 / 5 I for a sphere; 1280 curved elements: ~1e-5
        assert np.allclose(m.body_second_moment[k], vol * r * r / 5 * np.eye(3), rtol=0,
                           atol=1e-4 * vol * r * r)
