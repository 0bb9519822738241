"""Figures: a swimmer's motion (``bem swim --plot``), the flow on a plane (``bem flow --plot``).

Drawn with matplotlib's Agg renderer through :class:`matplotlib.figure.Figure`
(no display, no pyplot state), in the format of the file's extension,
saved atomically (:func:`bem.atomic.atomic_path`), so an interrupted run
leaves no half-written image.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh
from matplotlib.figure import Figure
from scipy.interpolate import CubicSpline
from scipy.ndimage import distance_transform_edt
from scipy.spatial.transform import Rotation

from bem import results
from bem.atomic import atomic_path
from bem.dynamics import MotionResult, TrigSeries
from bem.flow import FlowField, Grid
from bem.geometry import Surface, shape_functions
from bem.swimming import SwimResult

_CURVE_POINTS = 241
_NEGLIGIBLE = 1e-9  # components below this fraction of the velocity scale are round-off: not drawn
_FONT, _SMALL = 8, 6.5  # points: labels, then ticks and legends

COLUMN = 3.4
"""Width of the figures, inches: one journal column (8.6 cm)."""


def plot_motion(result: SwimResult, component_labels: Sequence[str], path: str | Path) -> None:
    """A column of panels: U(t) and Omega(t) over one period, the path of P, and its net drift.

    The velocities are those of the finite-Re_p periodic state (the Stokes
    limit when there is none), body-frame components, drawn as their
    trigonometric interpolant (the model's own, bem/DESIGN.md section 4) with the
    K samples marked; components below 1e-9 of the velocity scale
    ``max(|U|, l |Omega|)`` are round-off and left out, with
    ``l = sqrt(tr R_OO / tr R_UU)`` the body's hydrodynamic length (``2a/sqrt3``
    for a sphere), and a panel with nothing above it is not drawn.  The path
    of P in the lab over all integrated periods is drawn when it spans a
    plane.  The last panel is stroboscopic: P's lab position at ``t = nT``
    along the axis it drifts most (when P is held fixed, the accumulated lab
    rotation angle), with the net drift per period as a line through the
    last period's end (the first periods may still relax towards the
    periodic state).  The title
    gives the net motion per period in the lab, its round-off components
    left out.  One journal column wide (:data:`COLUMN` inches).

    Parameters
    ----------
    result : SwimResult
    component_labels : six names of ``(Ux, Uy, Uz, Ox, Oy, Oz)``, such as ``"Uz"`` (drawn
        as ``U_z``; ``"Oz"`` as ``Omega_z``).
    path : image file to write, in the format of its suffix (replaced atomically).
    """
    if len(component_labels) != 6:
        raise ValueError(f"component_labels must name the six components, got {len(component_labels)}")
    motion = result.finite if result.finite is not None else result.stokes
    regime = ((rf"$Re_p = {_number(result.re_p)}$" if result.stroke else "finite inertia")
              if result.finite is not None else "Stokes limit")
    arm = _body_length(result.sampled.samples.resistance[0])
    scale = max(np.abs(motion.v[:, :3]).max(), arm * np.abs(motion.v[:, 3:]).max())
    floors = (_NEGLIGIBLE * scale, _NEGLIGIBLE * scale / arm)
    blocks = [(slice(0, 3), floors[0], "velocity of P (length/time)"),
              (slice(3, 6), floors[1], r"$\Omega$ (rad/time)")]
    shown = [b for b in blocks if np.abs(motion.v[:, b[0]]).max() > b[1]]
    ranges = np.ptp(motion.positions, axis=0)
    planar = np.sort(ranges)[-2] > 1e-6 * ranges.max() and ranges.max() > floors[0] * result.period
    panels = len(shown) + planar + 1
    fig = Figure(figsize=(COLUMN, 1.75 * panels + 0.35), layout="constrained")
    axes = list(np.atleast_1d(fig.subplots(panels, 1)))
    for ax, (block, negligible, ylabel) in zip(axes, shown):
        _velocity_panel(ax, motion, result.period, block, component_labels[block], negligible, ylabel)
    if planar:
        _trajectory_panel(axes[len(shown)], motion)
    _stroboscopic_panel(axes[-1], motion, result.period, floors)
    fig.suptitle(f"{regime}: {_net_motion(result, component_labels, floors)}", fontsize=_FONT)
    _save_atomically(fig, Path(path))


def _number(value: float) -> str:
    """``value`` to three digits in mathtext: ``1.05 \\times 10^{-5}``."""
    text = f"{value:.3g}"
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return rf"{mantissa} \times 10^{{{int(exponent)}}}"


def _symbol(label: str) -> str:
    """``Uz`` as ``U_z`` and ``Oz`` as ``\\Omega_z`` (mathtext, without the dollars); other labels as given."""
    if len(label) == 2 and label[0] in "UO" and label[1] in "xyz":
        return ("U" if label[0] == "U" else r"\Omega") + "_" + label[1]
    return label


def _net_motion(result: SwimResult, labels: Sequence[str], floors: tuple[float, float]) -> str:
    """The net velocity and angular velocity per period (lab), only their components above round-off."""
    parts = []
    for values, floor, names, unit in ((result.net_velocity, floors[0], labels[:3], "length/time"),
                                       (result.net_angular_velocity, floors[1], labels[3:], "rad/time")):
        parts += [rf"$\langle {_symbol(name)} \rangle = {_number(v)}$ {unit}"
                  for v, name in zip(values, names) if abs(v) > floor]
    return ", ".join(parts) if parts else "no net motion (below round-off)"


def _body_length(resistance: np.ndarray) -> float:
    """``sqrt(tr R_OO / tr R_UU)``: the length that turns a rotation rate into a velocity."""
    return float(np.sqrt(np.trace(resistance[3:, 3:]) / np.trace(resistance[:3, :3])))


def _velocity_panel(ax, motion: MotionResult, period: float, block: slice, labels: Sequence[str],
                    negligible: float, ylabel: str) -> None:
    """The components of ``motion.v[:, block]`` above ``negligible`` over one period, body frame."""
    values = motion.v[:, block]
    t = np.linspace(0.0, period, _CURVE_POINTS)
    curve = TrigSeries.from_samples(values, period)(t)
    for c, label in enumerate(labels):
        if not np.abs(values[:, c]).max() > negligible:
            continue
        line, = ax.plot(t / period, curve[:, c], linewidth=1.0, label=f"${_symbol(label)}$")
        ax.plot(motion.times / period, values[:, c], "o", color=line.get_color(), markersize=2.5)
    ax.legend(title="body frame; dots: samples", fontsize=_SMALL, title_fontsize=_SMALL)
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.set_xlim(0.0, 1.0)
    _label(ax, "$t / T$", ylabel)


def _trajectory_panel(ax, motion: MotionResult) -> None:
    """The lab path of P in the plane of its two largest ranges (a cubic spline through the samples)."""
    positions, times = motion.positions, motion.trajectory_times
    fine = np.linspace(times[0], times[-1], _CURVE_POINTS * motion.periods)
    i, j = sorted(np.argsort(np.ptp(positions, axis=0))[::-1][:2])
    path = CubicSpline(times, positions[:, [i, j]])(fine)
    ax.plot(path[:, 0], path[:, 1], linewidth=0.8)
    ax.plot(positions[0, i], positions[0, j], "o", markersize=3, label="start")
    ax.plot(positions[-1, i], positions[-1, j], "s", markersize=3, label=f"after {motion.periods} periods")
    ax.set_aspect("equal", adjustable="datalim")
    _label(ax, f"${'xyz'[i]}_P$ (length)", f"${'xyz'[j]}_P$ (length)")
    ax.legend(title="path of P (lab)", fontsize=_SMALL, title_fontsize=_SMALL)


def _stroboscopic_panel(ax, motion: MotionResult, period: float, floors: tuple[float, float]) -> None:
    """P's lab position at t = nT along the axis of its largest net drift, and the drift per
    period as a line; when P does not drift, the accumulated lab rotation angle at t = nT."""
    per_period = len(motion.times)
    n = np.arange(motion.periods + 1)
    names = "xyz"
    if np.abs(motion.net_velocity).max() > floors[0] or not np.abs(motion.net_angular_velocity).max() > floors[1]:
        axis = int(np.argmax(np.abs(motion.net_velocity)))
        strobe = motion.positions[::per_period, axis]
        drift = motion.net_velocity[axis] * period
        ylabel, unit = f"${names[axis]}_P(nT)$ (length)", "length"
    else:
        steps = np.einsum("nij,nkj->nik", motion.orientations[1:], motion.orientations[:-1])
        angle = np.vstack([np.zeros(3), np.cumsum(Rotation.from_matrix(steps).as_rotvec(), axis=0)])
        axis = int(np.argmax(np.abs(motion.net_angular_velocity)))
        strobe = angle[::per_period, axis]
        drift = motion.net_angular_velocity[axis] * period
        ylabel, unit = rf"lab rotation about ${names[axis]}$ at $t = nT$ (rad)", "rad"
    ax.plot(n, strobe[-1] + drift * (n - n[-1]), color="0.5", linewidth=0.8,  # through the periodic state
            label=f"net drift ${_number(drift)}$ {unit} per period")
    ax.plot(n, strobe, "o", markersize=2.5, label="at $t = nT$")
    ax.legend(title="stroboscopic (lab)", fontsize=_SMALL, title_fontsize=_SMALL)
    _label(ax, "periods $n$", ylabel)


def _label(ax, xlabel: str, ylabel: str) -> None:
    ax.set_xlabel(xlabel, fontsize=_FONT)
    ax.set_ylabel(ylabel, fontsize=_FONT)
    ax.tick_params(labelsize=_SMALL)
    ax.grid(alpha=0.3)


def plot_flow_plane(grid: Grid, field: FlowField, surface: Surface, path: str | Path, title: str) -> None:
    """Speed ``|u|`` as colour, streamlines of the in-plane velocity, the bodies' cross-section.

    grid : a plane (:func:`bem.flow.plane_grid`); field : the flow on it.
    The horizontal axis is the lower-numbered in-plane axis (x on y = c).
    Inside the bodies the field is undefined: for drawing, each inside grid
    point takes the speed of the nearest point outside, so that the colour
    reaches the surface; the bodies are then filled (light grey) along the
    contour of the inside indicator and outlined by the curved surface cut
    by the plane (each element drawn as 8 x 8 flat pieces).  Lengths in the
    mesh's units, speed in length/time.  One journal column wide; any
    format matplotlib writes, from the suffix of ``path``.
    """
    if grid.normal is None:
        raise ValueError("plot_flow_plane draws a plane grid, not a box")
    a, b = (d for d in range(3) if d != grid.normal)
    names = "xyz"

    def on_plane(values: np.ndarray) -> np.ndarray:  # (P,) -> (n_b, n_a), rows along b
        return np.squeeze(values.reshape(grid.shape), axis=grid.normal).T

    x, y = grid.axes[a], grid.axes[b]
    speed = nearest_defined(on_plane(field.speed))
    fig = Figure(figsize=(COLUMN, 0.85 * COLUMN * (y[-1] - y[0]) / (x[-1] - x[0]) + 0.6), layout="constrained")
    ax = fig.subplots()
    filled = ax.contourf(x, y, speed, levels=32, cmap="viridis")
    for collection in getattr(filled, "collections", ()):  # older matplotlib: no seams between levels
        collection.set_edgecolor("face")
    colorbar = fig.colorbar(filled, ax=ax, shrink=0.9)
    colorbar.set_label(r"speed $|u|$ (length/time)", fontsize=_FONT)
    colorbar.ax.tick_params(labelsize=_SMALL)
    inside = on_plane(field.inside.astype(float))
    if inside.any():
        ax.contourf(x, y, inside, levels=[0.5, 1.5], colors=["0.85"])
    ax.streamplot(x, y, on_plane(field.velocity[:, a]), on_plane(field.velocity[:, b]), color="white",
                  linewidth=0.5, density=1.0, arrowsize=0.6)
    for segment in _cross_section(surface, grid.normal, float(grid.axes[grid.normal][0])):
        ax.plot(segment[:, a], segment[:, b], color="black", linewidth=0.9)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=_SMALL)
    _label(ax, f"${names[a]}$ (length)", f"${names[b]}$ (length)")
    ax.grid(False)
    _save_atomically(fig, Path(path))


def nearest_defined(values: np.ndarray) -> np.ndarray:
    """``values`` (2-D) with every NaN replaced by the nearest finite value (for drawing only: a
    filled contour then reaches the bodies' surface instead of stopping a grid cell short of it).

    Raises
    ------
    ValueError
        no value is finite (the plane misses the fluid).
    """
    undefined = ~np.isfinite(values)
    if undefined.all():
        raise ValueError("no grid point of the plane lies in the fluid")
    if not undefined.any():
        return values
    nearest = distance_transform_edt(undefined, return_distances=False, return_indices=True)
    return values[tuple(nearest)]


def _cross_section(surface: Surface, normal: int, offset: float, pieces: int = 8) -> np.ndarray:
    """(S, 2, 3) segments where the plane ``x[normal] = offset`` cuts the curved surface."""
    i, j = np.meshgrid(np.arange(pieces + 1), np.arange(pieces + 1), indexing="ij")
    keep = i + j <= pieces
    s, t = i[keep] / pieces, j[keep] / pieces
    index = -np.ones((pieces + 1, pieces + 1), dtype=int)
    index[i[keep], j[keep]] = np.arange(keep.sum())
    lower = [(index[p, q], index[p + 1, q], index[p, q + 1]) for p in range(pieces) for q in range(pieces - p)]
    upper = [(index[p + 1, q], index[p + 1, q + 1], index[p, q + 1])
             for p in range(pieces) for q in range(pieces - p - 1)]
    local = np.array(lower + upper)
    points = np.einsum("qk,mkd->mqd", shape_functions(s, t), surface.element_nodes())
    faces = (local[None] + points.shape[1] * np.arange(surface.n_elements)[:, None, None]).reshape(-1, 3)
    flat = trimesh.Trimesh(points.reshape(-1, 3), faces, process=False)
    origin = np.zeros(3)
    origin[normal] = offset
    return trimesh.intersections.mesh_plane(flat, np.eye(3)[normal], origin)


def _save_atomically(fig: Figure, path: Path) -> None:
    """Write the figure in the format of ``path``'s extension (PNG, PDF, SVG, ...), whole or not at all."""
    with atomic_path(path) as temporary:
        fig.savefig(temporary, format=path.suffix[1:].lower(), dpi=200)
