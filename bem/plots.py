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
from scipy.spatial.transform import Rotation

from bem import results
from bem.atomic import atomic_path
from bem.dynamics import MotionResult, TrigSeries
from bem.flow import FlowField, Grid
from bem.geometry import Surface, shape_functions
from bem.swimming import SwimResult

_CURVE_POINTS = 241
_NEGLIGIBLE = 1e-9  # components below this fraction of the velocity scale are round-off: not drawn


def plot_motion(result: SwimResult, component_labels: Sequence[str], path: str | Path) -> None:
    """Three panels: U(t) and Omega(t) over one period, and the trajectory of P.

    The velocities are those of the finite-Re_p periodic state (the Stokes
    limit when there is none), body-frame components, drawn as their
    trigonometric interpolant (the model's own, bem/DESIGN.md section 4) with the
    K samples marked; components below 1e-9 of the velocity scale
    ``max(|U|, l |Omega|)`` are round-off and left out, with
    ``l = sqrt(tr R_OO / tr R_UU)`` the body's hydrodynamic length (``2a/sqrt3``
    for a sphere).  The trajectory is the lab path of P over all
    integrated periods: in the plane of its two largest ranges, or against
    time when P moves along one axis only; when P does not move (held
    fixed), the accumulated lab rotation angle against time instead.

    Parameters
    ----------
    result : SwimResult
    component_labels : six legend names of ``(Ux, Uy, Uz, Ox, Oy, Oz)``.
    path : PNG file to write (replaced atomically).
    """
    if len(component_labels) != 6:
        raise ValueError(f"component_labels must name the six components, got {len(component_labels)}")
    motion = result.finite if result.finite is not None else result.stokes
    regime = results.inertia_label(result) if result.finite is not None else "Stokes limit"
    fig = Figure(figsize=(15.0, 4.6), layout="constrained")
    ax_u, ax_o, ax_p = fig.subplots(1, 3)
    arm = _body_length(result.sampled.samples.resistance[0])
    scale = max(np.abs(motion.v[:, :3]).max(), arm * np.abs(motion.v[:, 3:]).max())
    _velocity_panel(ax_u, motion, result.period, slice(0, 3), component_labels[:3], _NEGLIGIBLE * scale,
                    f"translational velocity of P, {regime}", "velocity (length/time)")
    _velocity_panel(ax_o, motion, result.period, slice(3, 6), component_labels[3:], _NEGLIGIBLE * scale / arm,
                    f"angular velocity, {regime}", "angular velocity (rad/time)")
    _trajectory_panel(ax_p, motion, result.period, _NEGLIGIBLE * scale * result.period)
    net = ", ".join(f"{v:.3g}" for v in result.net_velocity)
    spin = ", ".join(f"{v:.3g}" for v in result.net_angular_velocity)
    fig.suptitle(f"{regime}: net velocity <U> = ({net}) length/time, <Omega> = ({spin}) rad/time (lab)")
    _save_atomically(fig, Path(path))


def _body_length(resistance: np.ndarray) -> float:
    """``sqrt(tr R_OO / tr R_UU)``: the length that turns a rotation rate into a velocity."""
    return float(np.sqrt(np.trace(resistance[3:, 3:]) / np.trace(resistance[:3, :3])))


def _velocity_panel(ax, motion: MotionResult, period: float, block: slice, labels: Sequence[str],
                    negligible: float, title: str, ylabel: str) -> None:
    values = motion.v[:, block]
    t = np.linspace(0.0, period, _CURVE_POINTS)
    curve = TrigSeries.from_samples(values, period)(t)
    drawn = 0
    for c, label in enumerate(labels):
        if not np.abs(values[:, c]).max() > negligible:
            continue
        line, = ax.plot(t / period, curve[:, c], label=label)
        ax.plot(motion.times / period, values[:, c], "o", color=line.get_color(), markersize=4)
        drawn += 1
    if drawn == 0:
        ax.text(0.5, 0.5, "zero (below 1e-9 of the velocity scale)", ha="center", va="center",
                transform=ax.transAxes)
    else:
        ax.legend(title="body frame (dots: samples)", fontsize="small")
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("t / T")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    ax.grid(alpha=0.3)


def _trajectory_panel(ax, motion: MotionResult, period: float, negligible: float) -> None:
    """Path of P (a cubic spline through the samples, for display), or the rotation when P stays put."""
    positions, times = motion.positions, motion.trajectory_times / period
    fine = np.linspace(times[0], times[-1], _CURVE_POINTS * motion.periods)
    ranges = np.ptp(positions, axis=0)
    order = np.argsort(ranges)[::-1]
    names = "xyz"
    if not ranges[order[0]] > negligible:
        steps = np.einsum("nij,nkj->nik", motion.orientations[1:], motion.orientations[:-1])
        angle = np.vstack([np.zeros(3), np.cumsum(Rotation.from_matrix(steps).as_rotvec(), axis=0)])
        axis = int(np.argmax(np.ptp(angle, axis=0)))
        ax.plot(fine, CubicSpline(times, angle[:, axis])(fine))
        ax.plot(times, angle[:, axis], "o", markersize=3)
        ax.set_ylabel(f"accumulated rotation about lab {names[axis]} (rad)")
        net = motion.net_angular_velocity[axis] * period
        ax.plot(times, net * times, "--", label=f"net rotation {net:.4g} rad per period")
        ax.legend(fontsize="small")
        ax.set_title(f"P does not move: orientation of the body\nnet rotation per period {net:.4g} rad",
                     fontsize="medium")
        ax.set_xlabel("t / T")
    elif not ranges[order[1]] > 1e-6 * ranges[order[0]]:
        axis = order[0]
        ax.plot(fine, CubicSpline(times, positions[:, axis])(fine))
        ax.plot(times, positions[:, axis], "o", markersize=3)
        ax.set_ylabel(f"{names[axis]}_P (length)")
        net = motion.net_velocity[axis] * period
        ax.plot(times, positions[-1, axis] - net * (times[-1] - times), "--",
                label=f"net drift {net:.4g} per period")
        ax.legend(fontsize="small")
        ax.set_title(f"trajectory of P (lab): along {names[axis]} only\nnet displacement per period "
                     f"{net:.4g} length", fontsize="medium")
        ax.set_xlabel("t / T")
    else:
        i, j = sorted(order[:2])
        path = CubicSpline(times, positions[:, [i, j]])(fine)
        ax.plot(path[:, 0], path[:, 1])
        ax.plot(positions[0, i], positions[0, j], "o", label="start")
        ax.plot(positions[-1, i], positions[-1, j], "s", label=f"after {motion.periods} periods")
        drift = motion.net_velocity[[i, j]] * period
        ax.annotate("", xy=positions[-1, [i, j]], xytext=positions[-1, [i, j]] - drift,
                    arrowprops=dict(arrowstyle="->", linestyle="--"))
        ax.plot([], [], "--", color="k", label=f"net drift per period ({drift[0]:.3g}, {drift[1]:.3g})")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{names[i]}_P (length)")
        ax.set_ylabel(f"{names[j]}_P (length)")
        ax.set_title("trajectory of P (lab)", fontsize="medium")
        ax.legend(fontsize="small")
    ax.grid(alpha=0.3)


def plot_flow_plane(grid: Grid, field: FlowField, surface: Surface, path: str | Path, title: str) -> None:
    """Speed ``|u|`` as colour, streamlines of the in-plane velocity, the bodies' cross-section.

    grid : a plane (:func:`bem.flow.plane_grid`); field : the flow on it.
    The horizontal axis is the lower-numbered in-plane axis (x on y = c).
    Inside points are masked (grey); the cross-section is the curved
    surface cut by the plane (each element drawn as 8 x 8 flat pieces).
    Any format matplotlib writes, from the suffix of ``path``.
    """
    if grid.normal is None:
        raise ValueError("plot_flow_plane draws a plane grid, not a box")
    a, b = (d for d in range(3) if d != grid.normal)
    names = "xyz"

    def on_plane(values: np.ndarray) -> np.ndarray:  # (P,) -> (n_b, n_a), rows along b
        return np.squeeze(values.reshape(grid.shape), axis=grid.normal).T

    fig = Figure(figsize=(7.5, 6.0), layout="constrained")
    ax = fig.subplots()
    ax.set_facecolor("0.85")
    x, y = grid.axes[a], grid.axes[b]
    filled = ax.contourf(x, y, np.ma.masked_invalid(on_plane(field.speed)), levels=32, cmap="viridis")
    fig.colorbar(filled, ax=ax, label="speed |u| (length/time)")
    ax.streamplot(x, y, on_plane(field.velocity[:, a]), on_plane(field.velocity[:, b]), color="white",
                  linewidth=0.7, density=1.2, arrowsize=0.8)
    for segment in _cross_section(surface, grid.normal, float(grid.axes[grid.normal][0])):
        ax.plot(segment[:, a], segment[:, b], color="black", linewidth=1.2)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set_aspect("equal")
    ax.set_xlabel(names[a])
    ax.set_ylabel(names[b])
    ax.set_title(title, fontsize="medium")
    _save_atomically(fig, Path(path))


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
        fig.savefig(temporary, format=path.suffix[1:].lower(), dpi=110)
