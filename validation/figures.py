"""PNG figures of the validation report (matplotlib, Agg backend).

Each function draws one figure from a :class:`validation.report.Table` (or
the Re_p sweep of :func:`validation.bem_cases.linear_range`), writes it to
``path`` and returns the path.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from validation import scallop as ref_scallop  # noqa: E402
from validation.report import FORM_LABELS, Table  # noqa: E402

_STYLE = {"printed": dict(ls=":", color="tab:red"), "corrected": dict(ls="-", color="tab:blue"),
          "reduced": dict(ls="--", color="tab:green")}


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def slope_against_eps(table: Table, power: float, path: str | Path) -> Path:
    """Log-log ``|d<net>/dRe_p|`` against eps: the forms as lines, the BEM as points, and
    a line of the expected slope ``power`` through the smallest-eps BEM point."""
    rows = sorted(table.rows, key=lambda r: r.eps)
    eps = np.array([r.eps for r in rows])
    fig, ax = plt.subplots(figsize=(5, 4))
    for form in table.forms():
        ax.plot(eps, [abs(r.value(form)) for r in rows], marker=".", label=FORM_LABELS[form], **_STYLE[form])
    bem = np.abs([r.bem for r in rows])
    ax.plot(eps, bem, "ko", label="BEM")
    ax.plot(eps, bem[0] * (eps / eps[0]) ** power, color="0.6", lw=0.8, label=f"slope {power:g}")
    ax.set(xscale="log", yscale="log", xlabel="eps", ylabel="|<net>| / Re_p", title=table.title)
    ax.title.set_fontsize(8)
    ax.legend(fontsize=8)
    return _save(fig, path)


def net_against_re_p(re_ps: np.ndarray, nets: np.ndarray, slope: float, path: str | Path,
                     title: str = "Two spheres: <W> against Re_p") -> Path:
    """``|<U>|`` of the finite-Re_p periodic state against Re_p, with the linear law
    ``slope * Re_p``: the Re_p range where the first-order result holds."""
    fig, ax = plt.subplots(figsize=(5, 4))
    grid = np.geomspace(re_ps.min(), re_ps.max(), 50)
    ax.plot(grid, abs(slope) * grid, color="tab:blue", label="first order: slope x Re_p")
    ax.plot(re_ps, np.abs(nets), "ko", label="BEM, finite Re_p")
    ax.set(xscale="log", yscale="log", xlabel="Re_p", ylabel="|<U>|", title=title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def scallop_angle(table: Table, theta0s_deg, path: str | Path) -> Path:
    """``f(theta0)`` (eq 5.6) with the BEM points ``f(theta0) BEM / corrected`` (ERRATA eq 5.5
    is proportional to f, so this is the BEM's f), at the angles ``theta0s_deg`` of the rows."""
    fig, ax = plt.subplots(figsize=(5, 4))
    grid = np.linspace(1.0, 89.0, 300)
    ax.plot(grid, ref_scallop.f(np.radians(grid)), color="tab:blue", label="f(theta0), eq 5.6")
    theta = np.radians(np.asarray(theta0s_deg, float))
    bem = [ref_scallop.f(t) * r.bem / r.corrected for t, r in zip(theta, table.rows)]
    ax.plot(theta0s_deg, bem, "ko", label="BEM")
    ax.axvline(np.degrees(ref_scallop.theta_max_printed()), color="0.6", lw=0.8, label="28.52 deg")
    ax.set(xlabel="theta0 (deg)", ylabel="f", title=table.title)
    ax.title.set_fontsize(8)
    ax.legend(fontsize=8)
    return _save(fig, path)


def drag_against_eps(table: Table, path: str | Path) -> Path:
    """``(K - 1)/eps^2`` of the deformed sphere against eps: printed, ERRATA, Lamb, BEM."""
    rows = sorted(table.rows, key=lambda r: r.eps)
    eps = np.array([r.eps for r in rows])
    fig, ax = plt.subplots(figsize=(5, 4))
    for form in table.forms():
        ax.plot(eps, [r.value(form) for r in rows], marker=".", label=FORM_LABELS[form], **_STYLE[form])
    ax.plot(eps, [r.bem for r in rows], "ko", label="BEM")
    ax.set(xlabel="eps", ylabel="(K - 1) / eps^2", title="Deformed sphere drag (eq 6.13)")
    ax.legend(fontsize=8)
    return _save(fig, path)
