"""PNG figures of the validation report (matplotlib, Agg backend).

Each function draws one figure from a :class:`validation.report.Table` (or
the Re_p sweep of :func:`validation.bem_cases.linear_range`), writes it to
``path`` and returns the path.  The figures are one journal column wide
(:data:`COLUMN` inches; two columns where panels sit side by side), their
labels in mathtext with the units of every axis: velocities in units of
``a omega``, the built-ins' ``a = omega = 1``.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import functools  # noqa: E402
import re  # noqa: E402
import textwrap  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from bem.atomic import atomic_path  # noqa: E402
from validation import scallop as ref_scallop  # noqa: E402
from validation.report import FORM_LABELS, Table  # noqa: E402

_STYLE = {"printed": dict(ls=":", color="tab:red"), "corrected": dict(ls="-", color="tab:blue"),
          "reduced": dict(ls="--", color="tab:green")}
COLUMN = 3.4
"""Width of one journal column, inches (8.6 cm)."""
_RC = {"font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 6.5, "xtick.labelsize": 7,
       "ytick.labelsize": 7, "lines.markersize": 3, "lines.linewidth": 1.0}
_SYMBOLS = {"theta0": r"\theta_0", "lambda": r"\lambda", "eps": r"\epsilon", "Re_p": r"Re_p", "beta": r"\beta",
            "At": r"A_t", "alpha1": r"\alpha_1", "omega": r"\omega"}
_TITLE = 56  # characters of a title line in one column at 8 points
_WORD = re.compile(r"\b(" + "|".join(_SYMBOLS) + r")\b")


def _math(text: str, width: int | None = None) -> str:
    """The paper's names in ``text`` (theta0, lambda, eps, Re_p, ...) as mathtext symbols; with
    ``width``, the text wrapped to lines of about that many characters first (a title in one column)."""
    if width is not None:
        text = textwrap.fill(text, width)
    return _WORD.sub(lambda m: f"${_SYMBOLS[m[1]]}$", text)


def _figure(width: float = COLUMN, height: float = 2.6, **kwargs):
    return plt.subplots(figsize=(width, height), layout="constrained", **kwargs)


def _styled(draw):
    """Draw and save the figure with the report's font sizes (:data:`_RC`)."""
    @functools.wraps(draw)
    def styled(*args, **kwargs):
        with plt.rc_context(_RC):
            return draw(*args, **kwargs)
    return styled


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with atomic_path(path) as temporary:  # whole or not at all; a full device's error names the figure
            fig.savefig(temporary, dpi=200)
    finally:
        plt.close(fig)
    return path


@_styled
def slope_against_eps(table: Table, power: float, path: str | Path) -> Path:
    """Log-log ``|d<net>/dRe_p|`` against eps: the forms as lines, the BEM as points, and
    a line of the expected slope ``power`` through the smallest-eps BEM point."""
    rows = sorted(table.rows, key=lambda r: r.eps)
    eps = np.array([r.eps for r in rows])
    fig, ax = _figure()
    for form in table.forms():
        ax.plot(eps, [abs(r.value(form)) for r in rows], marker=".", label=_math(FORM_LABELS[form]), **_STYLE[form])
    bem = np.abs([r.bem for r in rows])
    ax.plot(eps, bem, "ko", label="BEM")
    ax.plot(eps, bem[0] * (eps / eps[0]) ** power, color="0.5", lw=2, alpha=0.5,
            label=rf"expected slope $\epsilon^{{{power:g}}}$")
    ax.set(xscale="log", yscale="log", xlabel=r"$\epsilon$",
           ylabel=r"$|d\langle U\rangle/dRe_p|$ ($a\omega$)", title=_math(table.title, _TITLE))
    ax.legend()
    return _save(fig, path)


@_styled
def net_against_re_p(re_ps: np.ndarray, nets: np.ndarray, slope: float, path: str | Path,
                     title: str = r"Two spheres: $\langle W\rangle$ against $Re_p$") -> Path:
    """Top: ``|<W>|`` of the finite-Re_p periodic state against Re_p, with the linear law
    ``slope * Re_p``.  Bottom: ``<W> / (slope Re_p)``, which is 1 where the first-order
    result holds (the band marks 5 %)."""
    fig, (top, bottom) = _figure(height=3.6, nrows=2, sharex=True, gridspec_kw=dict(height_ratios=(2, 1)))
    grid = np.geomspace(re_ps.min(), re_ps.max(), 50)
    top.plot(grid, abs(slope) * grid, color="tab:blue",
             label=r"first order: $(d\langle W\rangle/dRe_p)\,Re_p$")
    top.plot(re_ps, np.abs(nets), "ko", label=r"BEM, finite $Re_p$")
    top.set(xscale="log", yscale="log", ylabel=r"$|\langle W\rangle|$ ($a\omega$)", title=title)
    top.legend()
    bottom.axhspan(0.95, 1.05, color="tab:blue", alpha=0.15, lw=0)
    bottom.axhline(1.0, color="tab:blue", lw=1)
    bottom.plot(re_ps, nets / (slope * re_ps), "ko-")
    bottom.set(xscale="log", xlabel=r"$Re_p$", ylabel=r"$\langle W\rangle$ / first order")
    return _save(fig, path)


@_styled
def scallop_angle(sweeps: list[tuple[float, tuple, float | None]], theta0s_deg: tuple[float, ...], title: str,
                  path: str | Path) -> Path:
    """The scallop's slope against theta0, one curve per lambda, in RFT's units: each BEM value
    is shown as ``f(theta0) BEM / RFT`` (ERRATA eq 5.5 is ``(1/4) eps^2 lambda ln(lambda) f``, so
    this divides out RFT's lambda dependence), against RFT's ``f(theta0)`` (eq 5.6, dashed, the
    same at every lambda); a dotted line at RFT's maximiser (28.52 deg), a dash-dotted one at
    each lambda's BEM maximum.  ``sweeps``: :func:`validation.bem_cases.angle_sweeps`."""
    fig, ax = _figure(height=2.8)
    grid = np.linspace(1.0, 89.0, 300)
    ax.plot(grid, ref_scallop.f(np.radians(grid)), color="0.3", ls="--", label=r"RFT: $f(\theta_0)$, eq 5.6")
    theta = np.radians(np.asarray(theta0s_deg, float))
    colors = plt.cm.viridis(np.linspace(0.0, 0.8, len(sweeps)))
    for (lam, rows, peak), color in zip(sweeps, colors):
        bem = [ref_scallop.f(t) * r.bem / r.corrected for t, r in zip(theta, rows)]
        label = rf"BEM, $\lambda = {lam:g}$" + ("" if peak is None else rf" (maximum {peak:.1f}$^\circ$)")
        ax.plot(theta0s_deg, bem, "o-", color=color, label=label)
        if peak is not None:
            ax.axvline(peak, color=color, lw=0.8, ls="-.")
    paper = np.degrees(ref_scallop.theta_max_printed())
    ax.axvline(paper, color="0.3", lw=0.8, ls=":", label=rf"RFT maximum {paper:.2f}$^\circ$")
    ax.set(xlabel=r"$\theta_0$ (degrees)",
           ylabel=r"$\frac{d\langle U_z\rangle}{dRe_p} \,/\, \frac{\epsilon^2 \lambda \ln\lambda}{4}$",
           title=_math(title, _TITLE), xlim=(0.0, 90.0))
    ax.legend()
    return _save(fig, path)


@_styled
def drag_against_eps(table: Table, path: str | Path) -> Path:
    """Deformed-sphere drag factor ``K = 1 + c eps^2`` against eps (left: K of every form;
    right: ``c = (K - 1)/eps^2`` without the printed form, which is off the scale)."""
    rows = sorted(table.rows, key=lambda r: r.eps)
    eps = np.array([r.eps for r in rows])
    fig, (left, right) = _figure(width=2 * COLUMN, height=2.6, ncols=2)
    fine = np.linspace(0.0, eps.max(), 50)
    for form in table.forms():
        c = np.array([r.value(form) for r in rows])
        left.plot(eps, 1 + c * eps**2, marker=".", label=_math(FORM_LABELS[form]), **_STYLE[form])
        if form != "printed":
            right.plot(eps, c, marker=".", label=_math(FORM_LABELS[form]), **_STYLE[form])
    bem = np.array([r.bem for r in rows])
    left.plot(eps, 1 + bem * eps**2, "ko", label="BEM")
    left.plot(fine, np.ones_like(fine), color="0.6", lw=0.8, label="sphere, $K = 1$")
    right.plot(eps, bem, "ko", label="BEM")
    printed = [r.printed for r in rows if r.printed is not None]
    if printed:
        right.text(0.03, 0.05, rf"printed eq 6.13: $(K - 1)/\epsilon^2 = {printed[0]:.3g}$ (off scale)",
                   transform=right.transAxes, color=_STYLE["printed"]["color"])
    left.set(xlabel=r"$\epsilon$", ylabel=r"$K = F / (6 \pi \mu a U)$ (dimensionless)",
             title=r"Deformed sphere drag, $\alpha_1 = 1$ (eq 6.13)")
    right.set(xlabel=r"$\epsilon$", ylabel=r"$(K - 1) / \epsilon^2$", title=r"its $\epsilon^2$ coefficient")
    for ax in (left, right):
        ax.legend()
    return _save(fig, path)


@_styled
def cylinder_ratios(table: Table, lams, path: str | Path) -> Path:
    """One panel per motion of the ``cylinders`` table (rows lambda by lambda, three motions
    each): every form over the BEM against ``1 / ln(lambda)``, which is 1 where the form is
    right; RFT's error is O(1/ln lambda), slender-body theory's O(1/ln^2 lambda)."""
    motions = ("axial", "transverse", "rotation")
    labels = {"printed": "RFT (paper)", "corrected": r"slender-body theory, $O(1/\ln^2\lambda)$",
              "reduced": "spheroid, same $L$ and $a$"}
    x = 1.0 / np.log(np.asarray(lams, float))
    fig, axes = _figure(width=2 * COLUMN, height=2.4, ncols=3, sharey=True)
    for k, (ax, motion) in enumerate(zip(axes, motions)):
        rows = table.rows[k::3]
        for form in table.forms():
            ax.plot(x, [r.value(form) / r.bem for r in rows], marker="o", label=labels[form], **_STYLE[form])
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set(xlim=(0.0, 1.05 * x.max()), xlabel=r"$1 / \ln\lambda$", title=motion)
    axes[0].set_ylabel("form / BEM (dimensionless)")
    axes[0].legend()
    fig.suptitle(_math(table.title, 2 * _TITLE), fontsize=8)
    return _save(fig, path)
