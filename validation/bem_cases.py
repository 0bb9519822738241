"""The BEM side of the validation: each case run over a sweep, as :class:`report.Table`.

The compared quantity of a swimmer case is the first-order slope
``d<net>/dRe_p`` at Re_p = 0 (``SwimResult.net_velocity_per_re_p`` or
``net_angular_velocity_per_re_p``, component ``Builtin.net_component``), in
dimensional units with ``a = omega = mu = 1``; the closed forms are put in
the same units by each case module's ``dimensional``.  Every towed solve is
cached in ``Settings.cache_dir`` (a rerun resumes without recomputing).
"""
from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

import meshes
from bem.swimming import SwimResult, swim, swim_densities
from bem.towed import solve_towed
from validation import deforming_sphere as ref_deforming
from validation import paper_swimmers, references
from validation import slender as ref_slender
from validation import rotator as ref_rotator
from validation import scallop as ref_scallop
from validation import squirmer as ref_squirmer
from validation import two_spheres as ref_two_spheres
from validation.presets import PRESETS, SCALLOP_EPS, SCALLOP_GAP
from validation.report import Row, Table, truncation_sentence

RE_P = 0.01
"""Re_p of every swimmer run: the slope is computed at Re_p = 0 by the first-order
solution, so this only sets the finite-Re_p integration shown alongside."""


@dataclass(frozen=True)
class Settings:
    """Resolution and bookkeeping of the BEM runs.

    subdivisions : icosphere level of each sphere (``20 * 4**s`` elements).
    samples : shapes per period.
    capsule_elements : elements per scallop arm at lambda = 10 (:func:`capsule_elements`
        scales it with the arm area for other lambda).
    cache_dir : where towed solves are stored (None: not stored).
    progress : progress bars on stderr.
    workers : processes for the towed solves (1: this process), unless ``executor`` is given.
    executor : where the towed solves run (:func:`bem.batch.solve_shapes`), e.g. a
        :func:`bem.batch.worker_pool` kept for a whole validation run (its workers start once).
    """

    subdivisions: int = 2
    samples: int = 16
    capsule_elements: int = 600
    cache_dir: Path | None = None
    progress: bool = False
    workers: int = 1
    executor: Executor | None = None

    def __post_init__(self) -> None:
        if self.subdivisions < 0:
            raise ValueError(f"subdivisions must be >= 0, got {self.subdivisions}")
        if self.samples < 8 or self.samples % 2:
            raise ValueError(f"samples must be an even number >= 8, got {self.samples}")


def preset_settings(level: str, cache_dir: Path) -> Settings:
    """The :class:`Settings` of a preset of :data:`validation.presets.PRESETS` (``"quick"`` or
    ``"full"``); --full shows progress."""
    return Settings(**PRESETS[level]["settings"], cache_dir=cache_dir, progress=level == "full")


def _run(builtin: paper_swimmers.Builtin, settings: Settings) -> tuple[float, SwimResult, str]:
    """Slope ``d<net>/dRe_p`` of a built-in swimmer, the run and a one-line description."""
    result = swim(builtin.swimmer, settings.samples, workers=settings.workers,
                  cache_dir=settings.cache_dir, progress=settings.progress, executor=settings.executor)
    slope = np.concatenate([result.net_velocity_per_re_p, result.net_angular_velocity_per_re_p])
    elements = result.sampled.records[0].elements
    detail = (f"{elements} el, {settings.samples} samples, {result.sampled.distinct_shapes} shapes, "
              f"{result.seconds:.1f} s")
    return float(slope[builtin.net_component]), result, detail


def mesh_error(slope_at: Callable[[int], float], settings: Settings, fine: float) -> float:
    """BEM discretisation error estimate ``|v(s) - v(s-1)| / |v(s)|``: the change from one
    icosphere level coarser (an overestimate for a convergent method of order > 1).
    ``slope_at(subdivisions)`` recomputes the value; ``fine`` is the value at ``settings``."""
    return abs(fine - slope_at(max(settings.subdivisions - 1, 0))) / abs(fine)


def _sweep_note(epss) -> str:
    return "eps = " + ", ".join(f"{e:g}" for e in epss)


def _sweep_mesh_error(case, epss, rows, settings: Settings) -> float:
    """:func:`mesh_error` of the slope at the largest eps of a sweep."""
    coarse = replace(settings, progress=False)
    return mesh_error(lambda sub: _run(case(epss[0], sub), coarse)[0], settings, rows[0].bem)


def two_spheres(settings: Settings, epss=(0.1, 0.05), beta: float = 2.0,
                amplitude: float = 1.0) -> Table:
    """Eq 3.7/3.8: ``d<W>/dRe_p`` of two spheres on a line, BEM vs ERRATA's two-term form.

    printed: eq 3.7; corrected: ERRATA's two-term form for exact hydrodynamics
    (relative remainder O(eps^2)); reduced: the all-orders reflections model
    (exact through the eps^4 term of ``<W1~>``).
    """
    def case(eps, sub):
        return paper_swimmers.two_spheres(beta, eps, amplitude, RE_P, subdivisions=sub)

    rows = []
    for eps in epss:
        bem, _, detail = _run(case(eps, settings.subdivisions), settings)

        def dim(w1, eps=eps):
            return ref_two_spheres.dimensional(w1, eps, 1.0)

        rows.append(Row(f"eps={eps:g}", eps, bem,
                        printed=dim(ref_two_spheres.printed(beta, eps, amplitude)),
                        corrected=dim(ref_two_spheres.corrected_two_term(beta, eps, amplitude)),
                        reduced=dim(ref_two_spheres.first_order_slope(beta, eps, amplitude, "reflections")),
                        detail=detail))
    return Table("two-spheres", f"Two spheres on a line (eq 3.7, 3.8), beta = {beta:g}, At = {amplitude:g}",
                 "d<W>/dRe_p, a = omega = 1 (positive: the smaller sphere leads)", tuple(rows),
                 tolerance=_sweep_mesh_error(case, epss, rows, settings), expected_order=2.0,
                 notes=(f"{_sweep_note(epss)}; corrected = ERRATA two-term form (exact hydrodynamics, "
                        "remainder O(eps^5) in <W1~>, i.e. relative O(eps^2)); reduced = point-force "
                        "reflections model of validation/two_spheres.py.",
                        f"one-term ERRATA form at the smallest eps: "
                        f"{ref_two_spheres.dimensional(ref_two_spheres.corrected(beta, epss[-1], amplitude), epss[-1], 1.0):.6g}."))


def rotator(settings: Settings, epss=(0.1, 0.05), beta: float = 2.0, theta0_deg: float = 45.0,
            amplitude: float = 1.0) -> Table:
    """Eq 4.8/4.9: ``d<Omega>/dRe_p`` of two spheres on a circle, BEM vs ERRATA's one-term
    form (relative remainder O(eps)) and the point-force reduced model."""
    theta0 = np.radians(theta0_deg)
    def case(eps, sub):
        return paper_swimmers.rotator(beta, eps, amplitude, theta0, RE_P, subdivisions=sub)

    rows = []
    for eps in epss:
        bem, _, detail = _run(case(eps, settings.subdivisions), settings)

        def dim(w1, eps=eps):
            return ref_rotator.dimensional(w1, eps, 1.0)

        rows.append(Row(f"eps={eps:g}", eps, bem,
                        printed=dim(ref_rotator.printed(beta, eps, theta0, amplitude)),
                        corrected=dim(ref_rotator.corrected(beta, eps, theta0, amplitude)),
                        reduced=dim(ref_rotator.first_order_slope(beta, eps, theta0, amplitude)),
                        detail=detail))
    return Table("rotator", f"Two spheres on a circle (eq 4.8, 4.9), beta = {beta:g}, "
                 f"theta0 = {theta0_deg:g} deg, At = {amplitude:g}",
                 "d<Omega_z>/dRe_p, omega = 1 (positive: sphere a leads)", tuple(rows),
                 tolerance=_sweep_mesh_error(case, epss, rows, settings), expected_order=1.0,
                 notes=(f"{_sweep_note(epss)}; corrected = ERRATA eq 4.8 (leading order, relative "
                        "remainder O(eps)); the BEM spheres turn with their arms, an O(eps^2) effect "
                        "the paper leaves out.",))


def deforming_sphere(settings: Settings, epss=(0.2, 0.1)) -> Table:
    """Eq 6.17/6.18: ``d<U>/dRe_p = -(2/405) eps^3`` for ``alpha1 = sin^2 tau``; printed and
    ERRATA agree, next term relative O(eps^2); reduced: the all-order Lamb model."""
    def case(eps, sub):
        return paper_swimmers.deforming_sphere(eps, RE_P, subdivisions=sub)

    rows = []
    for eps in epss:
        bem, _, detail = _run(case(eps, settings.subdivisions), settings)

        def dim(u1, eps=eps):
            return ref_deforming.dimensional(u1, eps, 1.0)

        rows.append(Row(f"eps={eps:g}", eps, bem, printed=dim(ref_deforming.printed(eps)),
                        corrected=dim(ref_deforming.corrected(eps)),
                        reduced=dim(ref_deforming.first_order_slope(eps, forms="lamb")), detail=detail))
    return Table("deforming-sphere", "Deforming sphere, alpha1 = sin^2 tau (eq 6.17, 6.18)",
                 "d<U_z>/dRe_p, a = omega = 1", tuple(rows),
                 tolerance=_sweep_mesh_error(case, epss, rows, settings),
                 expected_order=2.0,
                 notes=(f"{_sweep_note(epss)}; printed = corrected = -(2/405) eps^3 (ERRATA: right, "
                        "next term O(eps^5)); reduced = Lamb-series model of validation/deforming_sphere.py.",))


def deformed_drag(settings: Settings, epss=(0.3, 0.2, 0.1)) -> Table:
    """Eq 6.13: drag factor ``K = F / (6 pi mu U a)`` of the shape at ``alpha1 = 1``, as
    ``(K - 1) / eps^2``; printed ``-1/3 - 7/15``, ERRATA ``1/15`` (constant volume).

    The BEM value is ``K(eps) / K(0)`` on the same mesh moved radially (the sphere's
    own discretisation error cancels); ``K`` is even in eps (mirror symmetry), so the
    relative remainder of ERRATA's form is O(eps^2)."""
    def shape(eps, sub):
        case = paper_swimmers.deforming_sphere(eps, RE_P, subdivisions=sub)
        return case.swimmer.configuration(case.swimmer.period / 4).surface  # alpha1 = sin^2(pi/2) = 1

    def drag_correction(eps, sub):
        sphere = solve_towed(shape(1e-12, sub)).resistance[2, 2]
        sol = solve_towed(shape(eps, sub))
        return (sol.resistance[2, 2] / sphere - 1.0) / eps**2, sol

    rows = []
    for eps in epss:
        bem, sol = drag_correction(eps, settings.subdivisions)
        p = float(ref_deforming.volume_radius_shift(np.array(eps)))
        lamb = ref_deforming.LambSolver().drag_factor(lambda e, p=p, x=eps: p + x * e)
        rows.append(Row(f"eps={eps:g}", eps, bem, printed=-1.0 / 3.0 - 7.0 / 15.0, corrected=1.0 / 15.0,
                        reduced=(lamb - 1.0) / eps**2,
                        detail=f"{sol.surface.n_elements} el, {sol.seconds:.1f} s"))
    return Table("deformed-drag", "Drag of the deformed sphere at alpha1 = 1 (eq 6.13)",
                 "(K - 1) / eps^2, K = F_z / (-6 pi mu a U)", tuple(rows),
                 tolerance=mesh_error(lambda sub: drag_correction(epss[0], sub)[0], settings, rows[0].bem),
                 expected_order=2.0,
                 notes=("printed: eq 6.13 with alpha0 = -alpha1/3; corrected: ERRATA "
                        "1 + eps^2 alpha1^2/15; reduced: Lamb-series collocation on the exact shape.",))


def squirmer(settings: Settings, re_ps=(0.01, 1.0), slip: float = 0.1) -> Table:
    """Eq 2.4/2.5: reciprocal squirming, ``<U> = 0`` at every Re_p (here the finite-Re_p
    mean itself, not the slope).  Differences are divided by the stroke's velocity
    amplitude ``(2/3) slip``."""
    rows = []
    for re_p in re_ps:
        case = paper_swimmers.squirmer(slip, re_p, subdivisions=settings.subdivisions)
        _, result, detail = _run(case, settings)
        reduced, _ = ref_squirmer.reduced_model(lambda tau: slip * np.cos(tau), None, re_p)
        rows.append(Row(f"Re_p={re_p:g}", None, float(result.net_velocity[2]),
                        printed=ref_squirmer.printed()[0], corrected=ref_squirmer.corrected()[0],
                        reduced=ref_squirmer.dimensional(reduced), detail=detail))
    return Table("squirmer", f"Reciprocal squirmer B1 = {slip:g} cos tau (eq 2.4, 2.5)",
                 "<U_z>, a = omega = 1", tuple(rows), tolerance=_ZERO_TOLERANCE, scale=2.0 / 3.0 * slip,
                 notes=("the BEM mean is an equispaced-sample average of a periodic state; its "
                        "error is the transient left by the finite-Re_p integration.",))




def capsule_elements(settings: Settings, lam: float) -> int:
    """Elements per arm: ``settings.capsule_elements`` at lambda = 10, scaled with the arm
    area ``2 pi a L`` (proportional to lambda) so that the element size stays the same."""
    return int(round(settings.capsule_elements * lam / 10.0))


def _scallop_row(settings: Settings, label: str, theta0: float, lam: float, eps: float,
                 gap: float) -> Row:
    """One scallop run as a row: BEM against eq 5.5 (printed), ERRATA, eq 5.3 (reduced)."""
    case = paper_swimmers.scallop(eps, theta0, lam, RE_P, gap=gap, elements_per_arm=capsule_elements(settings, lam))
    bem, _, detail = _run(case, settings)

    def dim(w1):
        return ref_scallop.dimensional(w1, 1.0, lam)

    corrected = dim(ref_scallop.corrected(theta0, eps, lam))
    return Row(label, None, bem, printed=dim(ref_scallop.printed(theta0, eps, lam)), corrected=corrected,
               reduced=dim(ref_scallop.first_order_slope(theta0, eps, lam)),
               detail=f"{detail}, gap {gap:.3g} a, ratio BEM/RFT {bem / corrected:.3f}")


def _ratios(rows) -> np.ndarray:
    """BEM / ERRATA eq 5.5 of each row."""
    return np.array([r.bem / r.corrected for r in rows])


def scallop(settings: Settings, lams=(10.0, 20.0, 40.0), theta0_deg: float = 28.52,
            eps: float = SCALLOP_EPS, gap: float = SCALLOP_GAP) -> Table:
    """Eq 5.5/5.6: ``d<W>/dRe_p`` of the two-capsule scallop against resistive-force
    theory (printed: eq 5.5, factor 2 off; corrected: ERRATA; reduced: eq 5.3) for
    several lambda at one hinge gap.

    RFT neglects the arm interaction and the hinge and is good to O(1/ln lambda): the
    table states the ratio BEM/RFT, the least-squares ``c`` of ``ratio = 1 + c / ln(lambda)``
    and ``(ratio - 1) ln(lambda)`` per point (constant if that law holds), rather than a
    pass at a tolerance.  Mesh check: lambda[0] again with half the elements per arm."""
    theta0 = np.radians(theta0_deg)
    rows = [_scallop_row(settings, f"lambda={lam:g}", theta0, lam, eps, gap) for lam in lams]
    ratios = _ratios(rows)
    x = 1.0 / np.log(np.asarray(lams, float))
    c = float(np.sum(x * (ratios - 1)) / np.sum(x * x))
    misfit = float(np.max(np.abs(1 + c * x - ratios)))
    coarse = replace(settings, capsule_elements=settings.capsule_elements // 2, progress=False)
    half = _scallop_row(coarse, "", theta0, lams[0], eps, gap).bem
    return Table("scallop", f"Scallop, theta0 = {theta0_deg:g} deg, eps = {eps:g}, gap = {gap:.3g} a "
                 "(eq 5.5, 5.6)", "d<W>/dRe_p, a = omega = 1 (positive: the hinge leads)", tuple(rows),
                 tolerance=_RFT_TOLERANCE,
                 notes=("ratio BEM/RFT (ERRATA eq 5.5): " + ", ".join(
                            f"{r:.3f} at lambda = {lam:g} (gap/L = {gap / lam:.2f})" for lam, r in zip(lams, ratios)),
                        f"fit ratio = 1 + c / ln(lambda): c = {c:.3f} (largest misfit {misfit:.3f}); "
                        "(ratio - 1) ln(lambda) per lambda: "
                        + ", ".join(f"{(r - 1) / xi:.3f}" for r, xi in zip(ratios, x))
                        + " (a constant would confirm the 1/ln(lambda) law; the fixed gap also "
                          "shrinks relative to L as lambda grows, see the scallop-gap table).",
                        f"mesh check: lambda = {lams[0]:g} with {capsule_elements(coarse, lams[0])} instead of "
                        f"{capsule_elements(settings, lams[0])} elements per arm changes the BEM value by "
                        f"{abs(half / rows[0].bem - 1):.2g} (relative).",
                        "RFT is an O(1/ln lambda) approximation: the tolerance is "
                        f"{_RFT_TOLERANCE:g}, the size of 1/ln(10); a disagreement here measures RFT, "
                        "the hinge gap and the arm interaction together; "
                        f"{truncation_sentence(2, [eps])} (eq 5.5 is the eps^2 term, next O(eps^4))."))


def scallop_gaps(settings: Settings, gaps=(4.0, 6.0, SCALLOP_GAP), theta0_deg: float = 28.52,
                 lam: float = 10.0, eps: float = SCALLOP_EPS) -> Table:
    """The hinge gap's effect: ``d<W>/dRe_p`` at fixed theta0 and lambda for several gaps,
    with the least-squares line ``ratio = r0 + s gap/L`` (RFT has no gap: r0 is the ratio
    extrapolated to a closed hinge, outside the range the arms allow)."""
    theta0 = np.radians(theta0_deg)
    rows = [_scallop_row(settings, f"gap={g:.3g}a", theta0, lam, eps, g) for g in gaps]
    ratios = _ratios(rows)
    slope, r0 = np.polyfit(np.asarray(gaps, float) / lam, ratios, 1)
    touching = 2.0 * (1.0 / np.sin(theta0 - eps) - 1.0)
    return Table("scallop-gap", f"Scallop against the hinge gap, theta0 = {theta0_deg:g} deg, "
                 f"lambda = {lam:g}, eps = {eps:g}", "d<W>/dRe_p, a = omega = 1", tuple(rows),
                 tolerance=_RFT_TOLERANCE,
                 notes=("ratio BEM/RFT: " + ", ".join(f"{r:.3f} at gap/L = {g / lam:.3f}"
                                                      for g, r in zip(gaps, ratios)),
                        f"least-squares line: ratio = {r0:.3f} {slope:+.3f} gap/L; the arms touch below "
                        f"gap = {touching:.3g} a (gap/L = {touching / lam:.2f}) at theta0 - eps, so "
                        f"{r0:.3f} is an extrapolation.",
                        "RFT with each arm starting gap/2 from the hinge scales thrust and inertial "
                        "forcing of eq 5.3 alike by 1 + gap/L, so it would make the ratio grow with "
                        "the gap; a falling ratio is the arm interaction (it changes how R_zz varies "
                        "with theta, which sets the first-order mean).",
                        "tolerance as in the scallop table (RFT is O(1/ln lambda)); "
                        f"{truncation_sentence(2, [eps])}."))


def angle_of_maximum(theta0s_deg, values) -> float | None:
    """Vertex (deg) of the parabola through the largest value and its two neighbours;
    None when the largest value is at an end of the sweep (sorted by angle)."""
    x = np.asarray(theta0s_deg, float)
    order = np.argsort(x)
    x, y = x[order], np.asarray(values, float)[order]
    best = int(np.argmax(y))
    if not 0 < best < len(x) - 1:
        return None
    c2, c1, _ = np.polyfit(x[best - 1:best + 2], y[best - 1:best + 2], 2)
    return float(-c1 / (2 * c2))


def angle_sweeps(table: Table, lams, theta0s_deg) -> list[tuple[float, tuple[Row, ...], float | None]]:
    """The scallop-angles table split per lambda (rows lambda-major, in ``theta0s_deg`` order):
    ``(lambda, rows, angle of the BEM maximum or None)`` (:func:`angle_of_maximum`)."""
    k = len(theta0s_deg)
    out = []
    for i, lam in enumerate(lams):
        rows = table.rows[i * k:(i + 1) * k]
        out.append((lam, rows, angle_of_maximum(theta0s_deg, [r.bem for r in rows])))
    return out


def scallop_angles(settings: Settings, theta0s_deg=(20.0, 25.0, 28.52, 32.0, 36.0, 40.0, 45.0, 60.0),
                   lams=(10.0, 20.0), eps: float = SCALLOP_EPS, gap: float = SCALLOP_GAP) -> Table:
    """``d<W>/dRe_p`` against theta0 at each lambda and ONE hinge gap (eq 5.6: f, hence the RFT
    slope, peaks at 28.52 deg at every lambda); per lambda the BEM maximiser
    (:func:`angle_of_maximum`) and a mesh check at the sweep's angle nearest 28.52 deg (half the
    elements per arm).  The angles start at 20 deg: below it the one gap exceeds what the arms
    allow at lambda = 10 (:data:`validation.presets.SCALLOP_SMALLEST_THETA0_DEG`)."""
    paper = float(np.degrees(ref_scallop.theta_max_printed()))
    check = min(theta0s_deg, key=lambda d: abs(d - paper))
    coarse = replace(settings, capsule_elements=settings.capsule_elements // 2, progress=False)
    rows, checks = [], []
    for lam in lams:
        lam_rows = [_scallop_row(settings, f"lambda={lam:g} theta0={deg:g} deg", np.radians(deg), lam, eps, gap)
                    for deg in theta0s_deg]
        half = _scallop_row(coarse, "", np.radians(check), lam, eps, gap).bem
        checks.append(abs(half / lam_rows[list(theta0s_deg).index(check)].bem - 1))
        rows += lam_rows
    table = Table("scallop-angles", f"Scallop against theta0, lambda = {', '.join(f'{x:g}' for x in lams)}, "
                  f"eps = {eps:g}, gap = {gap:.3g} a (eq 5.6)", "d<W>/dRe_p, a = omega = 1", tuple(rows),
                  tolerance=_RFT_TOLERANCE)
    notes = []
    for (lam, lam_rows, peak), change in zip(angle_sweeps(table, lams, theta0s_deg), checks):
        values = [r.bem for r in lam_rows]
        best = int(np.argmax(values))
        if peak is None:
            where = (f"**the BEM maximum over {theta0s_deg[0]:g}-{theta0s_deg[-1]:g} deg is at the edge, "
                     f"theta0 = {theta0s_deg[best]:g} deg**: no interior maximum to compare with RFT's "
                     f"{paper:.2f} deg")
        else:
            drops = ", ".join(f"{1 - values[j] / values[best]:.3f} at {theta0s_deg[j]:g} deg"
                              for j in (best - 1, best + 1))
            where = (f"BEM maximum at {peak:.2f} deg (parabola through the largest value, "
                     f"{theta0s_deg[best]:g} deg, and its neighbours, which lie below it by {drops}); "
                     f"RFT (the maximum of f, eq 5.6): {paper:.2f} deg")
        notes.append(f"lambda = {lam:g}: {where}; BEM/RFT "
                     + ", ".join(f"{r:.3f}" for r in _ratios(lam_rows))
                     + f"; mesh check at {check:g} deg: {capsule_elements(coarse, lam)} instead of "
                       f"{capsule_elements(settings, lam)} elements per arm changes the BEM value by {change:.2g}")
    notes.append(f"tolerance as in the scallop table (RFT is O(1/ln lambda)); {truncation_sentence(2, [eps])}.")
    return replace(table, notes=tuple(notes))


def _arm_resistance(settings: Settings, lam: float) -> tuple[ref_slender.Resistance, str]:
    """BEM resistance of one scallop arm (capsule, radius 1, axis z, midpoint at the origin)
    with the scallop's elements per arm, and a description of the run."""
    sol = solve_towed(meshes.capsule(1.0, lam, capsule_elements(settings, lam)), center=np.zeros(3))
    r = sol.resistance
    return (ref_slender.Resistance(r[2, 2], r[0, 0], r[3, 3]),
            f"{sol.surface.n_elements} el, {sol.seconds:.1f} s")


def cylinders(settings: Settings, lams=(10.0, 20.0, 40.0), theta0_deg: float = 28.52,
              eps: float = SCALLOP_EPS, gap: float = SCALLOP_GAP) -> Table:
    """One rigid scallop arm (capsule, ``L = lambda a``): axial and transverse force and the
    torque for rotation about a transverse axis through its midpoint, BEM against the
    paper's RFT (printed), slender-body theory to O(1/ln^2 lambda) for a capsule
    (corrected, :data:`validation.slender.CYLINDER`) and the exact resistance of the prolate
    spheroid of the same length and radius (reduced, a different body: its constants differ).

    The notes split the scallop's BEM/RFT ratio at the scallop case's theta0, eps and gap
    into exact factors of eq 5.2 with these BEM arm coefficients
    (:func:`validation.slender.isolated_arm_factors`); what is left of the scallop table's
    ratio after them is the hydrodynamic interaction of the two arms.  The tolerance is the
    largest first neglected SBT term (``c2 / ln^2 lambda`` relative) over the sweep.
    Mesh check: lambda[0] again with half the elements."""
    theta0 = np.radians(theta0_deg)
    rows, arms, factors, third = [], [], [], []
    for lam in lams:
        bem, detail = _arm_resistance(settings, lam)
        arms.append(bem)
        rft = ref_slender.rft_resistance(lam)
        sbt = ref_slender.sbt_resistance(lam)
        sbt3 = ref_slender.sbt_resistance(lam, terms=3)
        exact = references.spheroid_resistance(lam / 2.0, 1.0)
        spheroid = ref_slender.Resistance(exact[2, 2], exact[0, 0], exact[3, 3])
        for m in ref_slender.MOTIONS:
            b, p, c = bem.value(m), rft.value(m), sbt.value(m)
            rows.append(Row(f"lambda={lam:g} {m}", None, b, printed=p, corrected=c, reduced=spheroid.value(m),
                            detail=f"{detail}, BEM/RFT {b / p:.3f}, BEM/SBT {b / c:.3f}, "
                                   f"BEM/SBT3 {b / sbt3.value(m):.3f}"))
            third.append(abs(sbt3.value(m) / c - 1.0))
        factors.append(ref_slender.isolated_arm_factors(bem, lam, theta0, eps, gap,
                                                        ref_slender.capsule_volume(lam)))
    coarse = replace(settings, capsule_elements=settings.capsule_elements // 2)
    half, _ = _arm_resistance(coarse, lams[0])
    change = max(abs(half.value(m) / arms[0].value(m) - 1.0) for m in ref_slender.MOTIONS)
    series = ref_slender.CYLINDER
    arm_notes = tuple(
        f"scallop at lambda = {lam:g} (theta0 = {theta0_deg:g} deg, eps = {eps:g}, gap = {gap:.3g} a) "
        "with isolated arms of these BEM coefficients, over ERRATA eq 5.5: "
        + " x ".join(f"{k} {v:.3f}" for k, v in f.items()) + f" = {np.prod(list(f.values())):.3f} "
        f"(single-arm drag alone, axial drag x anisotropy: {f['axial drag'] * f['anisotropy']:.3f}; "
        f"BEM R_perp/R_par = {arm.transverse / arm.axial:.3f}, RFT 2)"
        for lam, f, arm in zip(lams, factors, arms))
    return Table("cylinders", "One scallop arm (capsule L = lambda a): resistance against RFT and "
                 "slender-body theory", "R_par, R_perp (force / velocity) and R_rot (torque / angular "
                 "velocity about the midpoint), a = mu = 1", tuple(rows), tolerance=max(third),
                 notes=("printed = the paper's RFT (R_perp = 2 R_par = 4 pi mu L / ln lambda, R_rot = "
                        "R_perp L^2 / 12 from the same local drag); corrected = slender-body theory "
                        "R = R_RFT (1 + c1 / ln lambda) for a body of constant radius (from the Keller & "
                        "Rubinow 1976 equation, validation/slender.py): c1 = " + ", ".join(
                            f"{getattr(series, m)[0]:.4f} ({m})" for m in ref_slender.MOTIONS)
                        + "; the caps enter only at O(a/L).",
                        "reduced = exact prolate spheroid of the same length and radius (Chwang & Wu): "
                        "its c1 is 1/2, -1/2, 1/2, not the capsule's, so it is another body, shown "
                        "for scale.",
                        "tolerance = largest next SBT term, c2 / ln^2 lambda relative (c2 = " + ", ".join(
                            f"{getattr(series, m)[1]:.4f}" for m in ref_slender.MOTIONS)
                        + f"), largest at lambda = {lams[0]:g}; end effects O(a/L) come on top.  BEM/SBT3: the "
                        "same with c2 (three terms); it is closer to 1 than BEM/SBT at the larger "
                        "lambda if the expansion is right.",
                        *arm_notes,
                        "factors: amplitude = ERRATA's any-amplitude average over its eps^2 form; mass = "
                        "capsule volume / (pi a^2 L); lever = 1 + gap/L (arm centre from the hinge); "
                        "axial drag = RFT R_par / BEM R_par; anisotropy = effect of BEM R_perp/R_par "
                        "instead of 2 (the slope goes with (R_perp - R_par)^2). The rotation does not "
                        "enter (no force on a symmetric arm turning about its midpoint). The scallop "
                        "table's ratio divided by this product is the arm-arm interaction.",
                        f"mesh check: lambda = {lams[0]:g} with {capsule_elements(coarse, lams[0])} instead of "
                        f"{capsule_elements(settings, lams[0])} elements changes the BEM values by at "
                        f"most {change:.2g} (relative)."))


def rigid_references(settings: Settings) -> Table:
    """Towed rigid bodies against exact resistance: sphere (Stokes), prolate spheroid
    2:1 (Chwang & Wu), triaxial ellipsoid 1:2:3 (Oberbeck/Jeffery), two spheres b = 2a at
    centre distance 5a (Jeffrey & Onishi)."""
    rows = []
    sphere = solve_towed(meshes.sphere(1.0, settings.subdivisions), center=np.zeros(3))
    exact = references.sphere_resistance(1.0)
    rows += [Row(f"sphere {lab}", None, sphere.resistance[i, i], corrected=exact[i, i],
                 detail=f"{sphere.surface.n_elements} el") for i, lab in ((0, "R_UU"), (3, "R_OO"))]
    elements = 20 * 4**settings.subdivisions * 2
    for axes, ref, name in (((1.0, 1.0, 2.0), references.spheroid_resistance(2.0, 1.0), "prolate 1:1:2"),
                            ((1.0, 2.0, 3.0), references.ellipsoid_resistance((1.0, 2.0, 3.0)), "ellipsoid 1:2:3")):
        sol = solve_towed(meshes.ellipsoid(axes, elements=elements), center=np.zeros(3))
        rows += [Row(f"{name} R[{i},{i}]", None, sol.resistance[i, i], corrected=ref[i, i],
                     detail=f"{sol.surface.n_elements} el") for i in (0, 2, 3, 5)]
    pair = solve_towed(meshes.two_spheres_line(1.0, 2.0, 5.0, settings.subdivisions))
    jo = references.two_sphere_resistance(1.0, 2.0, 5.0)
    rows += [Row(f"two spheres b=2a, d=5a, grand R[{i},{j}]", None, pair.grand_resistance[i, j],
                 corrected=jo[i, j], detail=f"{pair.surface.n_elements} el")
             for i, j in ((2, 2), (2, 8), (0, 0), (5, 5))]
    return Table("rigid", "Rigid bodies against exact resistance", "resistance entries, mu = 1",
                 tuple(rows), tolerance=_RIGID_TOLERANCE,
                 notes=("corrected = the exact reference (validation/references.py); tolerance "
                        f"{_RIGID_TOLERANCE:g}: tests/test_towed.py measures 5.2e-4 for two spheres at "
                        "320 elements each and order ~3 convergence.",))


def linear_range(settings: Settings, re_ps=(0.01, 0.1, 1.0, 10.0), eps: float = 0.1,
                 beta: float = 2.0) -> tuple[np.ndarray, np.ndarray, float]:
    """``<W>`` of two spheres against Re_p (finite-Re_p periodic state) and the first-order
    slope: (re_ps (k,), net velocities (k,), slope).  The Re_p values differ in the density
    alone, so the period is sampled once for all of them (:func:`bem.swimming.swim_densities`, as
    a sweep over Re_p alone does), the slope that of the first."""
    cases = [paper_swimmers.two_spheres(beta, eps, 1.0, re_p, subdivisions=settings.subdivisions) for re_p in re_ps]
    results = swim_densities(cases[0].swimmer, [c.swimmer.density for c in cases], settings.samples,
                             workers=settings.workers, cache_dir=settings.cache_dir, progress=settings.progress,
                             executor=settings.executor)
    first = results[0]
    slope = np.concatenate([first.net_velocity_per_re_p, first.net_angular_velocity_per_re_p])[cases[0].net_component]
    return np.asarray(re_ps, float), np.array([float(r.net_velocity[2]) for r in results]), float(slope)


_RIGID_TOLERANCE = 1e-3
_RFT_TOLERANCE = 0.4
# Zero net motion: the residual transient of the finite-Re_p integration, relative to
# the stroke amplitude; dynamics integrates to the periodic state to ~1e-8.
_ZERO_TOLERANCE = 1e-6

CASES = {"rigid": rigid_references, "squirmer": squirmer, "two-spheres": two_spheres,
         "rotator": rotator, "deforming-sphere": deforming_sphere, "deformed-drag": deformed_drag,
         "scallop": scallop, "scallop-gap": scallop_gaps, "scallop-angles": scallop_angles,
         "cylinders": cylinders}
