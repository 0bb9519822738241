"""Swimmers from a time series of meshes over one period, and back (bem/DESIGN.md section 3).

A stroke given as files is K shapes at the equispaced times ``t_k = k T / K``
of one period (the first shape is not repeated at the end), all with the same
elements in the same order.  :func:`read_frames` reads and checks them (a
numbered sequence of mesh files, or an XDMF time series);
:func:`swimmer_from_frames` turns them into a :class:`bem.swimmer.Swimmer`:
every closed component whose nodes move rigidly (best-fit rigid transform,
residual at round-off) becomes a :class:`bem.swimmer.RigidPart`, the others
one :class:`bem.swimmer.DeformingPart`.  :func:`write_frames` exports any
swimmer's stroke (e.g. a built-in) in the same form.

Every motion between the samples is the trigonometric interpolant of the K
samples (:class:`bem.dynamics.TrigSeries`): exact for strokes whose Fourier
content stays below K/2 harmonics, spectrally accurate for smooth ones.
"""
from __future__ import annotations

import glob
import os
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import meshio
import numpy as np
from scipy.spatial.transform import Rotation

from bem.dynamics import TrigSeries
from bem.geometry import Surface
from bem.formats import SUPPORTED
from bem.linalg import check_fits
from bem.mesh_io import MeshError, file_size, load_surface, write
from bem.rotations import nearest_rotation, skew
from bem.swimmer import DeformingPart, RigidPart, Swimmer, pose_rates

MIN_FRAMES = 4
"""Fewest frames of a period (as :func:`bem.sampling.sample_period` needs K >= 4)."""

XDMF_DISPLACEMENT = "displacement"
"""Point-data name of an XDMF time series' node displacement: frame positions are ``points + displacement``."""

FRAME_VELOCITY = "velocity"
"""Point-data name of a frame's node velocities (body frame, length/time), written by
:func:`write_frames` and read by :func:`read_velocities`: with them a time series of K frames gives
what its swimmer gives at K samples, however much of the stroke lies above K/2 harmonics."""

Frames = list[tuple[str, Surface]]
"""A time series read from files: ``(name, surface)`` of each frame, in time order."""


# ---------------------------------------------------------------------------
# Reading

def _natural_key(path: str) -> list:
    """Sort key that orders ``frame_2`` before ``frame_10`` (numbers compared as integers)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path)]


def _files_in(directory: str) -> list[str]:
    """The mesh files (extensions of :data:`bem.formats.SUPPORTED`) of one folder, one extension only."""
    files = [os.path.join(directory, f) for f in os.listdir(directory)
             if not f.startswith(".") and Path(f).suffix.lower() in SUPPORTED
             and os.path.isfile(os.path.join(directory, f))]
    extensions = sorted({Path(f).suffix.lower() for f in files})
    if len(extensions) > 1:
        raise MeshError(f"{directory}: mixes {', '.join(extensions)} files: keep one time series per "
                        "folder, or give a glob pattern such as 'frame_*.vtu'")
    return sorted(files, key=_natural_key)


def _xdmf_frames(path: str) -> Frames:
    """Frames of an XDMF temporal collection: fixed cells, positions ``points + displacement``."""
    try:
        import h5py  # noqa: F401  (meshio reads the HDF5 heavy data with it)
    except ImportError:
        raise MeshError(f"{path}: reading XDMF needs h5py, which is not installed: "
                        "pip install 'stokes-bem[xdmf]' (or pip install h5py)") from None
    try:
        with meshio.xdmf.TimeSeriesReader(path) as reader:
            points, cells = reader.read_points_cells()
            steps = [reader.read_data(k) for k in range(reader.num_steps)]
    except MeshError:
        raise
    except Exception as failure:  # any reader failure becomes one line naming the file
        reason = " ".join(str(failure).split()) or type(failure).__name__
        raise MeshError(f"{path}: unreadable XDMF time series ({reason[:120]}): write it with "
                        "meshio.xdmf.TimeSeriesWriter (one mesh, a temporal collection of steps)") from None
    times = np.array([t for t, _, _ in steps])
    if len(times) >= 2:
        spacing = np.diff(times)
        if np.abs(spacing - spacing.mean()).max() > 1e-6 * abs(spacing.mean()) or spacing.mean() <= 0:
            raise MeshError(f"{path}: step times are not equispaced and increasing ({times[:5]}...): a period "
                            "must be sampled at t_k = t_0 + k T / K")
    frames = []
    for k, (t, point_data, _) in enumerate(steps):
        name = f"{path} (step {k}, t = {t:.6g})"
        if XDMF_DISPLACEMENT not in point_data:
            raise MeshError(f"{name}: no point data '{XDMF_DISPLACEMENT}': write each frame's node positions "
                            f"as point data '{XDMF_DISPLACEMENT}' (x = points + {XDMF_DISPLACEMENT})")
        positions = np.asarray(points, float) + np.asarray(point_data[XDMF_DISPLACEMENT], float)
        frames.append((name, load_surface(meshio.Mesh(positions, cells), name=name).surface))
    return frames


_ROTATIONS = np.array([[0, 1, 2, 3, 4, 5], [1, 2, 0, 4, 5, 3], [2, 0, 1, 5, 3, 4]])
"""The three ``triangle6`` node orders of one element with the same orientation (cyclic corners)."""


def _check_frames(frames: Sequence[tuple[str, Surface]], source: str) -> Frames:
    """At least :data:`MIN_FRAMES` frames, all with the elements and body split of the first.

    An element whose corners are a cyclic rotation of frame 0's (what
    :func:`bem.mesh_io.load_surface` makes of an inward frame written with
    another reversed node order) is the same element: the frames come back
    with frame 0's elements.
    """
    if len(frames) < MIN_FRAMES:
        raise MeshError(f"{source}: {len(frames)} frame(s), need at least {MIN_FRAMES}: give the shapes at "
                        "K >= 4 equispaced times of one period")
    first_name, first = frames[0]
    same = [(first_name, first)]
    for name, surface in frames[1:]:
        if surface.n_elements != first.n_elements:
            what = f"{surface.n_elements} elements vs {first.n_elements}"
        else:
            equal = (surface.elements[:, None, :] == first.elements[:, _ROTATIONS]).all(axis=2).any(axis=1)
            changed = np.flatnonzero(~equal | (surface.body != first.body))
            if not changed.size:
                same.append((name, Surface(surface.nodes, first.elements, first.body)))
                continue
            what = f"element {changed[0]} changed" + (f", {changed.size} in all" if changed.size > 1 else "")
        raise MeshError(f"{name}: connectivity differs from {first_name} ({what}): every frame of a time "
                        "series must have the same elements in the same order; re-export with fixed "
                        "connectivity")
    return same


def read_frames(source: str | os.PathLike | Sequence[str | os.PathLike]) -> Frames:
    """Read and check the K shapes of one period.

    Parameters
    ----------
    source : str, os.PathLike or sequence of them
        * a folder: all its mesh files (one extension among
          :data:`bem.formats.SUPPORTED`), ordered naturally by the numbers in
          their names (``frame_2`` before ``frame_10``);
        * a glob pattern, e.g. ``"run/frame_*.vtu"``, ordered the same way;
        * a list of paths, in the order given;
        * an ``.xdmf`` temporal collection (``meshio.xdmf.TimeSeriesReader``,
          needs h5py for HDF5 data): one mesh, and per step the point data
          ``"displacement"`` (:data:`XDMF_DISPLACEMENT`), frame positions
          ``points + displacement``; steps must be equispaced in time.

    Returns
    -------
    list of (name, Surface)
        One entry per frame, in time order: the file name (for XDMF,
        ``"<file> (step k, t = ...)"``) and the checked surface.

    Raises
    ------
    MeshError
        One line naming the file: any defect :func:`bem.mesh_io.load_surface`
        finds in a frame (open, overlapping, ...); a frame whose elements or
        body split differ from the first frame's (corners may differ by a
        cyclic rotation, as after :func:`bem.mesh_io.load_surface` turned an
        inward frame outward); fewer than four frames.

    Notes
    -----
    Flat formats (STL, OBJ, PLY, OFF) store no edge nodes; STL stores
    single-precision coordinates, which makes rigid motion look like a
    deformation at ``rigid_tolerance = 1e-9`` (see :func:`swimmer_from_frames`).
    """
    if isinstance(source, (str, os.PathLike)):
        text = os.fspath(source)
        if text.lower().endswith(".xdmf"):
            if not os.path.isfile(text):
                raise MeshError(f"{text}: no such file: check the path")
            frames = _xdmf_frames(text)
        else:
            if os.path.isdir(text):
                paths = _files_in(text)
            elif glob.has_magic(text):
                paths = sorted(glob.glob(text), key=_natural_key)
                if not paths:
                    raise MeshError(f"{text}: the pattern matches no file: check the folder and the pattern")
            else:
                raise MeshError(f"{text}: no such folder or file: give a folder of frames, a glob pattern "
                                "such as 'frames/frame_*.vtu', or an .xdmf file")
            frames = [(p, load_surface(p).surface) for p in paths]
        name = text
    else:
        paths = [os.fspath(p) for p in source]
        frames = [(p, load_surface(p).surface) for p in paths]
        name = paths[0] if paths else "<empty list>"
    return _check_frames(frames, name)


def read_velocities(frames: Sequence[tuple[str, Surface]]) -> np.ndarray | None:
    """(K, n, 3) the node velocities stored with the frames of :func:`read_frames` (point data
    :data:`FRAME_VELOCITY`, matched to each frame's nodes by their coordinates), or None when no
    frame file holds them (or the frames are an XDMF series).

    Raises
    ------
    MeshError
        One line naming the frame: some frames hold velocities and this one does not, or they are
        not finite three-vectors on its nodes.
    """
    found = []
    for name, surface in frames:
        if not os.path.isfile(name):
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = meshio.read(name)
        velocity = mesh.point_data.get(FRAME_VELOCITY)
        if velocity is not None:
            velocity = np.asarray(velocity, float)
            row = {p.tobytes(): i for i, p in enumerate(np.asarray(mesh.points, float))}
            index = [row.get(x.tobytes()) for x in surface.nodes]
            if (velocity.shape != (len(mesh.points), 3) or None in index
                    or not np.isfinite(velocity[[i for i in index if i is not None]]).all()):
                raise MeshError(f"{name}: point data '{FRAME_VELOCITY}' is not a finite (nodes, 3) array on the "
                                f"frame's nodes: write each node's velocity, or leave '{FRAME_VELOCITY}' out")
            velocity = velocity[index]
        found.append(velocity)
    missing = [name for (name, _), v in zip(frames, found) if v is None]
    if len(missing) == len(frames):
        return None
    if missing:
        raise MeshError(f"{missing[0]}: no point data '{FRAME_VELOCITY}' while other frames have it: give every "
                        "frame its node velocities, or none")
    return np.array(found)


# ---------------------------------------------------------------------------
# Rigid-motion detection and interpolation

def _best_fit(reference: np.ndarray, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rigid transform ``moved ~ reference Rot^T + d`` of least squares (Kabsch 1976).

    reference, moved : (n, 3).  Returns ``Rot`` (3, 3), ``d`` (3,) and the
    largest node residual ``max |moved - (Rot X + d)|``.  The rotation is
    the orthogonal Procrustes solution of the centred sets
    (``scipy.spatial.transform.Rotation.align_vectors``, an SVD with the
    determinant fixed to +1).
    """
    c0, c1 = reference.mean(axis=0), moved.mean(axis=0)
    rotation, _ = Rotation.align_vectors(moved - c1, reference - c0)
    rot = rotation.as_matrix()
    d = c1 - rot @ c0
    residual = np.linalg.norm(moved - (reference @ rot.T + d), axis=1).max()
    return rot, d, float(residual)


class _InterpolatedMotion:
    """Pose ``t -> (Rot(t), d(t))`` through K sampled poses of one period, and its exact rates.

    The rotation entries and the path of the body's node centroid
    ``c(t) = Rot c_0 + d`` are interpolated trigonometrically (so the
    interpolant does not depend on where the coordinate origin is), the
    rotation is projected on the nearest rotation, and
    ``d(t) = c(t) - Rot(t) c_0``.  At the samples it returns the sampled poses.
    The path is interpolated as its displacement from ``c(0)``, whose
    derivative is exact however far the body is from P (:meth:`rates`).
    """

    def __init__(self, rotations: np.ndarray, offsets: np.ndarray, centroid: np.ndarray, period: float,
                 rates: np.ndarray | None = None) -> None:
        self.centroid = centroid
        self.period = period
        paths = np.einsum("kij,j->ki", rotations, centroid) + offsets
        self.start = paths[0]
        self.series = TrigSeries.from_samples(np.concatenate([rotations.reshape(-1, 9), paths - paths[0]], axis=1),
                                              period)
        self.correction = None
        if rates is not None:  # (K, 6): omega and the path's velocity at the samples, from the frames
            times = period * np.arange(len(rates)) / len(rates)
            derived = np.array([self._interpolated_rates(t) for t in times])
            self.correction = TrigSeries.from_samples(rates - derived, period)

    def _rotation(self, t: float) -> np.ndarray:
        return nearest_rotation(self.series(float(t))[:9].reshape(3, 3))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        values = self.series(float(t))
        rot = nearest_rotation(values[:9].reshape(3, 3))
        return rot, (self.start + values[9:]) - rot @ self.centroid

    def _interpolated_rates(self, t: float) -> np.ndarray:
        """(6,) ``omega`` (differences of the rotation, entries of order 1) and ``c_dot`` (the path's
        spectral derivative) of the interpolated pose."""
        omega, _ = pose_rates(lambda s: (self._rotation(s), np.zeros(3)), float(t), self.period)
        return np.concatenate([omega, self.series(float(t), derivative=1)[9:]])

    def rates(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(omega, d_dot)`` with ``d_dot = c_dot - omega x Rot c_0``: those of the interpolated pose,
        or, with the frames' velocities, those plus the interpolant of the difference at the samples
        (so at the samples they are the frames')."""
        rates = self._interpolated_rates(t)
        if self.correction is not None:
            rates = rates + self.correction(float(t))
        omega, path_rate = rates[:3], rates[3:]
        return omega, path_rate - np.cross(omega, self._rotation(t) @ self.centroid)


def _body_surface(surface: Surface, nodes: np.ndarray, bodies: np.ndarray) -> tuple[Surface, np.ndarray]:
    """The elements of ``bodies`` with their nodes renumbered and bodies numbered 0, 1, ...;
    also the original index of each kept node."""
    keep = np.isin(surface.body, bodies)
    used, inverse = np.unique(surface.elements[keep], return_inverse=True)
    body = np.searchsorted(bodies, surface.body[keep])
    return Surface(nodes[used], inverse.reshape(-1, 6), body), used


CLOSING_STEP_RATIO = 3.0
"""Largest ratio of the closing step (last frame back to the first) to the largest frame-to-frame
step of a periodic series: a smooth stroke sampled at K >= 4 equispaced times has a closing step
like any other (ratio <= 1 for a sinusoid); frames that drift have one about K - 1 times larger."""


DRIFT_RATIO = 3.0
"""Largest ratio of the closing step's kink to the largest kink of the steps away from it (a step's
kink: its difference from the mean of its two neighbours, the largest over the nodes; the steps
next to the closing one are left out, as they share its kink).  A smooth periodic stroke has no
preferred step: measured at most 1.61 on the built-ins' frames (two spheres, rotator, scallop,
deforming sphere at K = 4, 5, 6, 8, 16, 32; 1.0 for most).  A drift of d per frame (d in body
sizes, added to every node) makes the closing step ``(K - 1) d`` shorter and its kink ``K d``:
measured 1.2 to 1.7 at d = 1e-3 and 5.8 to 11 at d = 1e-2 for K = 8, 5.2 to 16 at d = 1e-3 for
K = 16, 72 to 242 at K = 32 (below about K = 6 a drift of 1e-2 hides in the stroke's own steps:
1.3 to 4)."""


def _check_closes_the_period(frames: Frames, positions: np.ndarray) -> None:
    """The frames are one period: the last frame leads back to the first as the others lead on.

    Refuses a series whose closing step (largest node displacement from the
    last frame to the first) exceeds :data:`CLOSING_STEP_RATIO` times its
    largest frame-to-frame step (the stroke drifts, or the frames span more
    or less than one period), one whose closing step breaks the smoothness
    of the steps (:data:`DRIFT_RATIO`: a drift smaller than the stroke's
    steps, which the periodic interpolant would fold into a sawtooth), and
    one whose last frame repeats the first.
    """
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=2).max(axis=1)  # (K - 1,)
    closing = float(np.linalg.norm(positions[0] - positions[-1], axis=1).max())
    size = float(np.linalg.norm(np.ptp(positions[0], axis=0)))
    if steps.max() <= 1e-12 * size:
        return  # no stroke: rigid bodies at rest in the body frame
    if closing <= 1e-9 * size:
        raise MeshError(f"{frames[-1][0]}: repeats the first frame {frames[0][0]}: the frames are t = k T / K, "
                        "k = 0 .. K-1; leave out the frame at t = T")
    if closing > CLOSING_STEP_RATIO * steps.max():
        raise MeshError(f"{frames[-1][0]}: does not lead back to the first frame {frames[0][0]} (step "
                        f"{closing:.3g} against at most {steps.max():.3g} between the other frames): the frames "
                        "must cover exactly one period of a periodic stroke; remove any drift of the whole body")
    cyclic = np.roll(positions, -1, axis=0) - positions  # step k: frame k to k + 1; the last one closes
    kink = np.linalg.norm(cyclic - 0.5 * (np.roll(cyclic, 1, axis=0) + np.roll(cyclic, -1, axis=0)), axis=2).max(axis=1)
    k = len(frames)
    away = kink[1:k - 2].max()  # not the closing step's neighbours, which share its kink
    if kink[-1] > DRIFT_RATIO * away and kink[-1] > 1e-9 * size:
        raise MeshError(f"{frames[-1][0]}: the step back to the first frame {frames[0][0]} bends the stroke "
                        f"{kink[-1] / away:.3g} times more than any step away from it (a drift of about "
                        f"{kink[-1] / k:.2g} per frame): the frames must cover exactly one period of a periodic "
                        "stroke; remove any drift of the whole body")


def _rigid_rates(nodes: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """(6,) ``omega`` and the node centroid's velocity of the rigid motion closest (least squares)
    to the node velocities ``velocity`` (n, 3) at ``nodes`` (n, 3): ``v_i ~ u + omega x (x_i - c)``."""
    arm = nodes - nodes.mean(axis=0)
    design = np.zeros((len(nodes), 3, 6))
    design[:, :, :3] = np.eye(3)
    design[:, :, 3:] = -skew(arm)  # omega x r = -[r]x omega
    u_omega, *_ = np.linalg.lstsq(design.reshape(-1, 6), velocity.reshape(-1), rcond=None)
    return np.concatenate([u_omega[3:], u_omega[:3]])


VELOCITY_SCALE = 1e-2
"""Largest ``|s - 1|`` of the least-squares factor s from the rate of change of the frames'
positions to their node velocities (:func:`swimmer_from_frames`): velocities written for another
period are off by the ratio of the periods (1/2 for frames written at omega = 1 read at omega = 2),
while the frames of ``bem frames`` read at their own period measure at most 1.9e-3 (the deforming
sphere at K = 6; 2.6e-4 at K = 5, 1e-8 at K = 8; the scallop 1.7e-3 at K = 4, 2e-6 at K = 5 and 6,
4e-10 at K = 8; the two spheres 1e-12)."""


def _check_velocity_scale(positions: np.ndarray, velocities: np.ndarray, period: float, name: str) -> None:
    """Refuse node velocities (K, n, 3) that are not the rate of change of the positions (K, n, 3)
    at ``period`` to :data:`VELOCITY_SCALE` (MeshError naming the first frame ``name``)."""
    times = period * np.arange(len(positions)) / len(positions)
    derived = TrigSeries.from_samples(positions - positions[0], period)(times, derivative=1)
    floor = 1e-9 * float(np.ptp(positions, axis=(0, 1)).max()) / period  # a stroke at rest at every frame
    if max(np.abs(derived).max(), np.abs(velocities).max()) <= floor:
        return
    scale = float(np.sum(velocities * derived) / np.sum(derived * derived)) if np.abs(derived).max() > floor else 0.0
    if not abs(scale - 1) <= VELOCITY_SCALE:
        raise MeshError(f"{name}: the frames' node velocities ('{FRAME_VELOCITY}' point data) are {scale:.4g} times "
                        f"the rate of change of their positions over the period {period:.6g}: give the period "
                        f"(or frequency) they were written for, or leave '{FRAME_VELOCITY}' out of the frames")


def swimmer_from_frames(frames: Sequence[tuple[str, Surface]], period: float, density: float,
                        viscosity: float = 1.0, free: np.ndarray | None = None,
                        gravity: np.ndarray | None = None, length: float | None = None,
                        reference_point: Sequence[float] = (0.0, 0.0, 0.0),
                        rigid_tolerance: float = 1e-9, velocities: np.ndarray | None = None) -> Swimmer:
    """A swimmer whose stroke passes through the K given shapes.

    Parameters
    ----------
    frames : sequence of (name, Surface)
        The shapes at ``t_k = k T / K``, k = 0 .. K-1, over exactly one
        period: frame 0 is at t = 0 and is **not** repeated at the end
        (as :func:`read_frames` returns them).  K >= 4, identical elements.
    period : float
        T of the stroke.
    density, viscosity, free, gravity, length
        As :class:`bem.swimmer.Swimmer` (None: its defaults: all six DOF
        free, no gravity, equal-volume radius).
    reference_point : (3,)
        P in file coordinates; body-frame coordinates are the file
        coordinates minus P, so V and the net velocity are those of P (R
        and the thrust are about each shape's volume centroid, whatever P).
    rigid_tolerance : float
        A closed component is rigid if the largest node residual of its
        best-fit rigid transform from frame 0 to every frame is below this
        times its size (the diagonal of its bounding box at t = 0).  The
        default suits double-precision files; single-precision ones (STL)
        need about 1e-6.
    velocities : (K, n, 3), optional
        The node velocities at the frames (body frame; :func:`read_velocities`).  Given, the
        swimmer's velocities at the frame times are these (a rigid part's the least-squares
        rigid motion of its nodes'), and between them the interpolated motion's plus the
        interpolant of the difference: K frames then give what the swimmer that wrote them gives
        at K samples.  Without them the velocities are the interpolant's, whose K points alias
        any stroke content above K/2 harmonics (the deforming sphere's slope 3.4e-4 off at K = 5,
        1.8e-3 at K = 6, against 1e-12 with velocities).

    Returns
    -------
    Swimmer
        One :class:`bem.swimmer.RigidPart` per rigid component, in body
        order (reference surface: the component at t = 0; pose: the
        trigonometric interpolant of the K best-fit poses, re-orthonormalised
        to an exact rotation), then one :class:`bem.swimmer.DeformingPart`
        holding every deforming component (node positions: the
        trigonometric interpolant of the K sampled positions).
    """
    frames = _check_frames(frames, frames[0][0] if frames else "<no frames>")
    origin = np.asarray(reference_point, float).reshape(3)
    first = frames[0][1]
    positions = np.array([surface.nodes for _, surface in frames]) - origin  # (K, n, 3)
    _check_closes_the_period(frames, positions)
    if velocities is not None:
        velocities = np.asarray(velocities, float)
        if velocities.shape != positions.shape or not np.isfinite(velocities).all():
            raise ValueError(f"velocities must be finite, {positions.shape} (frames, nodes, 3), got shape "
                             f"{velocities.shape}")
    times = period * np.arange(len(frames)) / len(frames)
    if velocities is not None:
        _check_velocity_scale(positions, velocities, period, frames[0][0])
    parts, deforming = [], []
    for b in range(first.n_bodies):
        reference, used = _body_surface(first, positions[0], np.array([b]))
        size = np.linalg.norm(np.ptp(reference.nodes, axis=0))
        poses = [_best_fit(reference.nodes, x[used]) for x in positions]
        if max(residual for _, _, residual in poses) > rigid_tolerance * size:
            deforming.append(b)
            continue
        rotations = np.array([rot for rot, _, _ in poses])
        offsets = np.array([d for _, d, _ in poses])
        rates = None if velocities is None else np.array([_rigid_rates(x[used], v[used])
                                                          for x, v in zip(positions, velocities)])
        motion = _InterpolatedMotion(rotations, offsets, reference.nodes.mean(axis=0), period, rates)
        parts.append(RigidPart(reference, motion, rates=motion.rates))
    if deforming:
        surface, used = _body_surface(first, positions[0], np.array(deforming))
        start = positions[0, used]
        # the displacement from frame 0, so that the velocities are exact however far the body is from P
        trajectory = TrigSeries.from_samples(positions[:, used] - start, period)
        correction = None if velocities is None else \
            TrigSeries.from_samples(velocities[:, used] - trajectory(times, derivative=1), period)

        def velocity(t: float) -> np.ndarray:
            rate = trajectory(float(t), derivative=1)
            return rate if correction is None else rate + correction(float(t))

        parts.append(DeformingPart(surface.elements, lambda t: start + trajectory(float(t)), bodies=surface.body,
                                   velocity=velocity))
    defaults_replaced = {}
    if free is not None:
        defaults_replaced["free"] = free
    if gravity is not None:
        defaults_replaced["gravity"] = gravity
    return Swimmer(tuple(parts), period, density, viscosity, length=length, **defaults_replaced)


# ---------------------------------------------------------------------------
# Writing

def frame_paths(swimmer: Swimmer, samples: int, pattern: str) -> list[str]:
    """The K file names of :func:`write_frames` (``pattern`` with k = 0 .. K-1), once the frames are
    known to fit on the disk of the folder of ``pattern`` (:func:`bem.linalg.check_fits`).

    Raises
    ------
    ValueError
        If ``pattern`` is not a format string with one field ``{k}``.
    ProblemTooLarge
        If the frames would not fit on the disk (:func:`bem.mesh_io.file_size`).
    """
    def name(k: int) -> str:
        try:
            return pattern.format(k=k)
        except (KeyError, IndexError, ValueError) as failure:
            raise ValueError(f"pattern {pattern!r} is not a format string with one field {{k}} ({failure}): "
                             "write e.g. 'out/frame_{k:03d}.vtu'") from None

    surface = swimmer.configuration(0.0).surface
    check_fits(f"{samples} frames of {surface.n_elements} elements", 0.0,
               lambda fraction: (f"write at most about {int(fraction * samples)} frames" if fraction * samples >= 1
                                 else "one frame alone does not fit: use a coarser mesh or write elsewhere"),
               disk=samples * file_size(surface.n_elements, name(0)), folder=Path(name(0)).parent)
    return [name(k) for k in range(samples)]


def write_frames(swimmer: Swimmer, samples: int, pattern: str) -> list[str]:
    """Write the shapes ``swimmer.configuration(t_k).surface`` at ``t_k = k T / K``, k = 0 .. K-1.

    Parameters
    ----------
    swimmer : Swimmer
    samples : int
        K >= 4 frames over one period (t = T is not written: it is frame 0).
    pattern : str
        File name with a ``{k}`` field, e.g. ``"out/frame_{k:03d}.vtu"``; the
        extension picks the format (:func:`bem.mesh_io.write`, atomic; ``.vtu``,
        ``.msh``, ``.vtk`` keep the curved elements and the node velocities, point data
        :data:`FRAME_VELOCITY`; a ``.vtu`` also the field data ``time``, ``period``, ``center``
        (P) and ``viscosity``).  Body-frame coordinates (P at the origin).

    Returns
    -------
    list of str
        The paths written, in time order.

    Raises
    ------
    ProblemTooLarge
        If the frames would not fit on the disk (:func:`frame_paths`), before any is written.
    """
    if samples < MIN_FRAMES:
        raise ValueError(f"samples must be at least {MIN_FRAMES}, got {samples}")
    paths = frame_paths(swimmer, samples, pattern)
    if len(set(paths)) != samples:
        raise ValueError(f"pattern {pattern!r} gives the same name to different frames: put a {{k}} field in "
                         "it, e.g. 'out/frame_{k:03d}.vtu'")
    for k, path in enumerate(paths):
        t = swimmer.period * k / samples
        configuration = swimmer.configuration(t)
        write(configuration.surface, path, point_data={FRAME_VELOCITY: configuration.node_velocity},
              field_data={"time": t, "period": swimmer.period, "center": [0.0, 0.0, 0.0],
                          "viscosity": swimmer.viscosity})
    return paths
