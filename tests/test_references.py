"""Exact Stokes resistances in validation/references.py, each against an independent route."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import zeta

from validation.references import (
    _axial_rotation,
    ellipsoid_integrals,
    ellipsoid_resistance,
    jeffrey_onishi_functions,
    sphere_resistance,
    spheroid_resistance,
    stimson_jeffery_drag_factor,
    two_sphere_resistance,
)

RATIOS = [(2.0, 1.0), (10.0, 1.0), (1.5, 1.0), (1.0, 2.0), (1.0, 10.0), (1.05, 1.0), (100.0, 1.0)]


# ---------------------------------------------------------------- single bodies

def test_sphere_is_stokes_drag_and_rotlet_torque():
    # Stokes: F = 6 pi mu a U, L = 8 pi mu a^3 Omega; exact arithmetic, round-off tolerance.
    R = sphere_resistance(0.7, viscosity=2.5)
    expected = np.diag([6 * np.pi * 2.5 * 0.7] * 3 + [8 * np.pi * 2.5 * 0.7**3] * 3)
    np.testing.assert_allclose(R, expected, rtol=1e-15, atol=0)


@pytest.mark.parametrize("axes", [(1.0, 2.0, 3.5), (0.3, 1.0, 1.0), (2.0, 0.1, 0.7)])
def test_ellipsoid_integrals_carlson_match_quadrature(axes):
    # Carlson R_F, R_D forms of chi and alpha_i vs direct adaptive quadrature of the
    # defining integrals (quad at epsrel 1e-13; measured agreement ~1e-15).
    a2 = np.asarray(axes) ** 2
    delta = lambda l: np.sqrt(np.prod(a2 + l))
    chi_q = quad(lambda l: 1 / delta(l), 0, np.inf, epsabs=0, epsrel=1e-13, limit=200)[0]
    alpha_q = [quad(lambda l, i=i: 1 / ((a2[i] + l) * delta(l)), 0, np.inf,
                    epsabs=0, epsrel=1e-13, limit=200)[0] for i in range(3)]
    chi, alpha = ellipsoid_integrals(axes)
    assert chi == pytest.approx(chi_q, rel=1e-11)
    np.testing.assert_allclose(alpha, alpha_q, rtol=1e-11)


def test_ellipsoid_with_equal_axes_is_the_sphere():
    # Sphere limit of Oberbeck/Edwardes: chi = 2/a, alpha = 2/(3a^3) -> Stokes; round-off.
    np.testing.assert_allclose(ellipsoid_resistance([1.3] * 3, viscosity=0.4),
                               sphere_resistance(1.3, viscosity=0.4), rtol=1e-14)


@pytest.mark.parametrize("c, b", RATIOS)
def test_spheroid_closed_forms_match_triaxial_ellipsoid(c, b):
    # Chwang-Wu / K&K Table 3.4 elementary forms vs Carlson-form ellipsoid (independent
    # routes, both exact): measured <= 1.1e-13 (cancellation at aspect 100), 1e-12 bound.
    np.testing.assert_allclose(np.diag(spheroid_resistance(c, b, viscosity=1.7)),
                               np.diag(ellipsoid_resistance([b, b, c], viscosity=1.7)),
                               rtol=1e-12)


@pytest.mark.parametrize("eps", [1e-2, 1e-3, 1e-4])
def test_long_prolate_spheroid_tends_to_slender_body_theory(eps):
    # Slender-body theory (Batchelor 1970; K&K ch. 3), L = ln(2c/b): across 8 pi c/(L + 1/2),
    # along 4 pi c/(L - 1/2), rotation across (8/3) pi c^3/(L - 1/2), about the axis
    # (16/3) pi b^2 c; all exact in 1/L, remainder O(eps^2 L): measured <= 1.06 eps^2 L.
    c, b = 1.0, eps
    L = np.log(2 * c / b)
    d = np.diag(spheroid_resistance(c, b))
    slender = [8 * np.pi * c / (L + 0.5), 4 * np.pi * c / (L - 0.5),
               8 * np.pi * c**3 / 3 / (L - 0.5), 16 * np.pi * b**2 * c / 3]
    error = np.abs(np.array([d[0], d[2], d[3], d[5]]) / slender - 1)
    assert np.all(error < 2 * eps**2 * L)


@pytest.mark.parametrize("eps", [1e-3, 1e-4])
def test_flat_oblate_spheroid_tends_to_the_disk(eps):
    # Circular disk of radius b (K&K Table 3.4 at e -> 1; Happel & Brenner ch. 4): edgewise 32/3 mu b,
    # broadside 16 mu b, rotation about diameter and axis 32/3 mu b^3; corrections
    # O(c/b): measured <= 1.27 eps, bound 2 eps.
    d = np.diag(spheroid_resistance(eps, 1.0))
    disk = np.array([32 / 3, 16.0, 32 / 3, 32 / 3])
    assert np.all(np.abs(np.array([d[0], d[2], d[3], d[5]]) / disk - 1) < 2 * eps)


def test_single_body_bad_input_is_refused():
    with pytest.raises(ValueError, match="radius"):
        sphere_resistance(-1.0)
    with pytest.raises(ValueError, match="semi_axes"):
        ellipsoid_resistance([1.0, 2.0])
    with pytest.raises(ValueError, match="nearly spherical"):
        spheroid_resistance(1.0, 1.0)


# ---------------------------------------------------- two equal spheres, axial

def test_stimson_jeffery_touching_spheres():
    # Stimson & Jeffery (1926) tabulate lambda = 0.645 for touching spheres (quoted to
    # 3 figures, so +-5e-4); d = 2a(1 + 1e-9) is contact to O(1e-9).
    assert stimson_jeffery_drag_factor(2.0 * (1 + 1e-9), 1.0) == pytest.approx(0.645, abs=5e-4)


def test_stimson_jeffery_far_field_is_method_of_reflections():
    # Reflections (Happel & Brenner 1965, ch. 6; JO 1984 f_k at lambda = 1):
    # lambda = 1 - 3/(2s) + 9/(4s^2) - 19/(8s^3) + 93/(16s^4) + O(s^-5), s = d/a.
    # The remainder times s^5 must tend to the next coefficient -f_5/32 = -387/32:
    # measured -11.87 at s = 80, -11.98 at s = 160 (an O(1/s) approach).
    def remainder(s):
        partial = 1 - 3 / (2 * s) + 9 / (4 * s**2) - 19 / (8 * s**3) + 93 / (16 * s**4)
        return (stimson_jeffery_drag_factor(s, 1.0) - partial) * s**5
    assert remainder(160.0) == pytest.approx(-387 / 32, rel=0.02)
    assert abs(remainder(160.0) + 387 / 32) < abs(remainder(80.0) + 387 / 32)


@pytest.mark.parametrize("s", [2.3, 2.5, 3.0, 5.0])
def test_jeffrey_onishi_equal_spheres_reproduce_stimson_jeffery(s):
    # Two exact routes (bispherical series vs twin-multipole recurrence):
    # lambda = X11A + X12A; measured <= 9e-14 (JO tail estimate 3e-12 at s = 2.3).
    f = jeffrey_onishi_functions(1.0, 1.0, s)
    assert f.x11a + f.x12a == pytest.approx(stimson_jeffery_drag_factor(s, 1.0), abs=1e-12)


# ------------------------------------------------------ two unequal spheres, JO

def test_xa_coefficients_are_those_printed_by_jeffrey_onishi():
    # JO (1984) section 3 print f_k(lambda) = 2^k sum_q P_{1,k-q,q} lambda^q:
    # f_1 = 3l, f_2 = 9l, f_3 = -4l + 27l^2 - 4l^3, f_4 = -24l + 81l^2 + 36l^3,
    # f_5 = 72l^2 + 243l^3 + 72l^4 (small rationals: round-off tolerance).
    from validation.references import _jo_coefficients
    c = _jo_coefficients(200)["XA"]
    printed = {1: [0, 3], 2: [0, 9, 0], 3: [0, -4, 27, -4],
               4: [0, -24, 81, 36, 0], 5: [0, 0, 72, 243, 72, 0]}
    for k, f in printed.items():
        np.testing.assert_allclose(2.0**k * c[k, :k + 1], f, atol=1e-12)


# Wilson (2013, J. Comput. Phys. 245, 302) Lamb's-method values, tabulated by Townsend in
# github.com/Pecnut/stokesian-dynamics, find_resistance_scalars/
# scalars_pairs_resistance_text_midfield.txt (rows s' = 2r/(a+b), lambda = b/a), every
# entry scaled by 6 pi a^n with a the radius of sphere 1.  Columns: X11A X12A X21A X22A,
# Y11A..Y22A, Y11B..Y22B, X11C..X22C, Y11C..Y22C.
WILSON = {
    (3.0, 1.0): [1.36847902, -0.670174540, -0.670174540, 1.36847902, 1.09210175, -0.297175857,
                 -0.297175857, 1.09210175, -3.78309879e-02, 0.123592085, -0.123592085,
                 3.78309879e-02, 1.33594554, -4.95271369e-02, -4.95271369e-02, 1.33594554,
                 1.35731422, 2.88862269e-02, 2.88862269e-02, 1.35731422],
    (2.5, 1.0): [1.72266492, -1.04974951, -1.04974951, 1.72266492, 1.16486474, -0.401078941,
                 -0.401078941, 1.16486474, -8.27660438e-02, 0.198020641, -0.198020641,
                 8.27660438e-02, 1.34268751, -8.64623805e-02, -8.64623805e-02, 1.34268751,
                 1.40365025, 5.56205916e-02, 5.56205916e-02, 1.40365025],
    (3.0, 0.1): [1.07325253, -9.16116578e-02, -9.16116578e-02, 0.114889423, 1.02744645,
                 -5.34778312e-02, -5.34778312e-02, 0.104674336, -1.97737597e-02,
                 3.84745040e-02, -3.81834807e-04, 2.80627968e-05, 1.33340015,
                 -2.96874836e-04, -2.96874836e-04, 1.33359427e-03, 1.34774223,
                 1.58548058e-04, 1.58548058e-04, 1.33433118e-03],
}


@pytest.mark.parametrize("s, lam", list(WILSON))
def test_jeffrey_onishi_functions_match_wilson_lambs_method_table(s, lam):
    # Independent method (Lamb's solution, Wilson 2013).  The table's own error, measured
    # against the exact Stimson-Jeffery lambda at s' = 2.5 and 3, is ~1e-7; its entries
    # agree with JO here to <= 2e-6 relative or 7e-10 absolute (tiny Y22B at lambda 0.1).
    a, b = 1.0, lam
    f = jeffrey_onishi_functions(a, b, s * (a + b) / 2)
    g = jeffrey_onishi_functions(b, a, s * (a + b) / 2)   # sphere 2 seen as "sphere 1"
    p = 1 + lam                                           # (a + b)/a, JO scale / table scale
    ours = [f.x11a, p / 2 * f.x12a, p / 2 * g.x12a, lam * g.x11a,
            f.y11a, p / 2 * f.y12a, p / 2 * g.y12a, lam * g.y11a,
            4 / 6 * f.y11b, p**2 / 6 * f.y12b, -p**2 / 6 * g.y12b, -4 * lam**2 / 6 * g.y11b,
            8 / 6 * f.x11c, p**3 / 6 * f.x12c, p**3 / 6 * g.x12c, 8 * lam**3 / 6 * g.x11c,
            8 / 6 * f.y11c, p**3 / 6 * f.y12c, p**3 / 6 * g.y12c, 8 * lam**3 / 6 * g.y11c]
    np.testing.assert_allclose(ours, WILSON[(s, lam)], rtol=3e-6, atol=2e-9)


def _reflection_leading_terms(a, b, r):
    # Method of reflections, first reflection of each problem (derived for these tests from
    # the Stokeslet/rotlet fields and Faxen's laws; K&K ch. 11 list the same leading terms):
    # the correction to the isolated sphere (or the coupling) at its lowest order in 1/r.
    return {"x11a": 9 / 4 * a * b / r**2, "x12a": -3 * a * b / ((a + b) * r),
            "y11a": 9 / 16 * a * b / r**2, "y12a": -1.5 * a * b / ((a + b) * r),
            "y11b": -9 / 8 * a**2 * b / r**3, "y12b": 6 * a**3 * b / ((a + b) ** 2 * r**2),
            "x11c": a**3 * b**3 / r**6, "x12c": -8 * a**3 * b**3 / ((a + b) ** 3 * r**3),
            "y11c": 0.75 * a**3 * b / r**4, "y12c": 4 * a**3 * b**3 / ((a + b) ** 3 * r**3)}


def test_jeffrey_onishi_far_field_is_the_first_reflection():
    # Next reflection is O(r^-2) relative for every function: the relative error times r^2
    # must settle to a constant (measured 0.28..1.63 at r = 20 and 40, changes < 1%).
    a, b = 1.0, 0.5
    scaled = []
    for r in (20.0, 40.0):
        f = jeffrey_onishi_functions(a, b, r)
        lead = _reflection_leading_terms(a, b, r)
        self_terms = {"x11a", "y11a", "x11c", "y11c"}
        scaled.append({k: ((getattr(f, k) - (k in self_terms)) / v - 1) * r**2
                       for k, v in lead.items()})
    for k in scaled[0]:
        assert abs(scaled[0][k]) < 2.0
        assert scaled[1][k] == pytest.approx(scaled[0][k], rel=0.02, abs=1e-6)


def test_coupling_functions_are_reciprocal():
    # Reciprocal theorem: X12A, Y12A, X12C, Y12C are symmetric under a <-> b (JO section 1),
    # computed from different series terms; measured <= 1e-16.
    r = 2.6 * 1.3 / 2
    f, g = jeffrey_onishi_functions(0.3, 1.0, r), jeffrey_onishi_functions(1.0, 0.3, r)
    for k in ("x12a", "y12a", "x12c", "y12c"):
        assert getattr(f, k) == pytest.approx(getattr(g, k), rel=1e-13)


@pytest.mark.parametrize("lam", [1.0, 0.5, 0.2])
def test_axial_rotation_images_reach_the_contact_limit(lam):
    # Contact values (Townsend 2018, eqs 26-27, whose 12-function is scaled by 8 pi a^3):
    # X11C -> lam^3/(1+lam)^3 zeta(3, lam/(1+lam)), X12C -> -8 lam^3/(1+lam)^6 zeta(3).
    # Gap xi = s - 2 = 1e-8: the xi ln(1/xi) correction is <= 5e-8.
    a, b, xi = 1.0, lam, 1e-8
    x11c, x12c = _axial_rotation(a, b, (a + b) / 2 * (2 + xi))
    assert x11c == pytest.approx(lam**3 / (1 + lam) ** 3 * zeta(3, lam / (1 + lam)), abs=1e-7)
    assert x12c == pytest.approx(-8 * lam**3 / (1 + lam) ** 6 * zeta(3), abs=1e-7)


def test_series_truncation_is_converged_and_guarded():
    # At s = 8/3 the (2/s)^k tail at K = 120 is ~1e-15: K = 120 and K = 200 agree to round-off.
    f200 = jeffrey_onishi_functions(1.0, 0.5, 2.0)
    f120 = jeffrey_onishi_functions(1.0, 0.5, 2.0, max_terms=120)
    for k in _reflection_leading_terms(1, 1, 1):
        assert getattr(f200, k) == pytest.approx(getattr(f120, k), abs=1e-14)
    with pytest.raises(ValueError, match="not converged"):
        jeffrey_onishi_functions(1.0, 1.0, 2.05)
    with pytest.raises(ValueError, match="overlap"):
        jeffrey_onishi_functions(1.0, 1.0, 1.9)


# ------------------------------------------------------------ 12 x 12 matrix

def test_grand_resistance_is_symmetric_positive_definite():
    # Reciprocal theorem and dissipation: R = R^T > 0 (A12 vs A21 and C12 vs C21 come from
    # separate series); measured asymmetry ~1e-16.
    R = two_sphere_resistance(1.0, 0.5, 2.0)
    assert np.abs(R - R.T).max() <= 1e-13 * np.abs(R).max()
    assert np.linalg.eigvalsh(R).min() > 0


def test_grand_resistance_equal_spheres_axial_is_stimson_jeffery():
    # Both spheres moving with U e_z: each feels -6 pi mu a U lambda_SJ e_z, nothing else.
    mu, d = 2.0, 3.0
    V = np.zeros(12)
    V[2] = V[8] = 1.0
    expected = np.zeros(12)
    expected[2] = expected[8] = 6 * np.pi * mu * stimson_jeffery_drag_factor(d, 1.0)
    np.testing.assert_allclose(two_sphere_resistance(1.0, 1.0, d, viscosity=mu) @ V,
                               expected, rtol=1e-12, atol=1e-12)


def test_grand_resistance_signs_and_layout_from_stokeslet_vorticity():
    # Sphere 2 (at -d/2 e_z) moving with U e_x pushes a Stokeslet 6 pi mu b U e_x whose
    # vorticity at sphere 1 is -(3 b U / 2 d^2) e_y: torque on sphere 1 = 4 pi mu a^3 omega,
    # i.e. R[L1_y, U2_x] = +6 pi mu a^3 b / d^2, R[L1_x, U2_y] = -6 pi mu a^3 b / d^2;
    # next reflection O(d^-2): measured 1.8e-4 at d = 40.
    a, b, d = 1.0, 0.5, 40.0
    R = two_sphere_resistance(a, b, d)
    scale = 6 * np.pi * a**3 * b / d**2
    assert R[4, 6] == pytest.approx(scale, rel=1e-3)
    assert R[3, 7] == pytest.approx(-scale, rel=1e-3)
    # isolated-sphere blocks: the self terms tend to Stokes' values
    far = two_sphere_resistance(a, b, 1e4)
    np.testing.assert_allclose(np.diag(far), np.concatenate(
        [np.diag(sphere_resistance(a)), np.diag(sphere_resistance(b))]), rtol=1e-7)
