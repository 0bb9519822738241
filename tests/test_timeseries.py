"""Swimmers read from a time series of meshes against the swimmers that wrote them.

Reference: the built-in swimmers of :mod:`validation.paper_swimmers` (analytic strokes).
Exported with ``write_frames`` at K = 8 and read back, a rigid stroke whose
Fourier content is below K/2 harmonics (the two spheres: ``sin(omega t)``) is
reproduced to round-off, so the sampled resistance, thrust and first-order
slope must agree to round-off; a deforming stroke is reproduced to the
trigonometric interpolation error of its node positions (measured below).
Kinematics checks use strokes whose pose is an exact trigonometric polynomial.
"""
from __future__ import annotations

import meshio
import numpy as np
import pytest

import meshes
from bem.mesh_io import MeshError, write
from bem import dynamics
from bem.rotations import transfer
from bem.sampling import sample_period
from bem.swimming import swim
from bem.swimmer import DeformingPart, RigidPart, Swimmer
from bem.timeseries import read_frames, swimmer_from_frames, write_frames
from validation.paper_swimmers import deforming_sphere, two_spheres

K = 8


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _read_back(swimmer: Swimmer, pattern: str, samples: int = K, **options) -> Swimmer:
    frames = read_frames(write_frames(swimmer, samples, pattern))
    return swimmer_from_frames(frames, swimmer.period, swimmer.density, swimmer.viscosity,
                               length=swimmer.length, **options)


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def pair():
    """The built-in two-sphere swimmer (2 x 80 elements) and its swim at K = 8."""
    builtin = two_spheres(subdivisions=1, re_p=0.01).swimmer
    return builtin, swim(builtin, K, workers=1)


@pytest.mark.parametrize("ext", ["vtu", "msh"])
def test_two_spheres_read_back_swims_like_the_builtin(pair, tmp_path, ext: str) -> None:
    builtin, expected = pair
    swimmer = _read_back(builtin, str(tmp_path / f"frame_{{k:03d}}.{ext}"))
    assert [type(p) for p in swimmer.parts] == [RigidPart, RigidPart]
    got = swim(swimmer, K, workers=1)
    e, g = expected.sampled.samples, got.sampled.samples
    # measured (vtu and msh alike): R 2.4e-15, thrust 3.2e-12 (round-off of the 4th-order difference
    # of the poses, ~1e-16 |d| / (1e-4 T)), slope 6.3e-13
    assert _relative(g.resistance, e.resistance) < 1e-10
    assert _relative(g.thrust, e.thrust) < 1e-10
    assert _relative(got.net_velocity_per_re_p, expected.net_velocity_per_re_p) < 1e-8


def test_deforming_sphere_read_back_gives_the_same_slope(tmp_path) -> None:
    builtin = deforming_sphere(subdivisions=1).swimmer
    swimmer = _read_back(builtin, str(tmp_path / "f{k}.vtu"))
    assert [type(p) for p in swimmer.parts] == [DeformingPart]
    expected, got = swim(builtin, K, workers=1), swim(swimmer, K, workers=1)
    e, g = expected.sampled.samples, got.sampled.samples
    # Same shapes at the samples: R to round-off (measured 6e-15).  The node velocities come from the
    # interpolant of 8 samples instead of the analytic stroke (alpha0 has harmonics beyond K/2): thrust
    # measured 9.3e-9, slope 4.7e-9 (2.1e-10 at K = 16, 2.7e-12 at K = 32); bound 10x the K = 8 values.
    assert _relative(g.resistance, e.resistance) < 1e-12
    assert _relative(g.thrust, e.thrust) < 1e-7
    assert abs(got.net_velocity_per_re_p[2] / expected.net_velocity_per_re_p[2] - 1) < 5e-8


def test_reference_point_shifts_the_body_frame(pair, tmp_path) -> None:
    builtin, expected = pair
    c = np.array([0.3, -0.2, 0.5])
    swimmer = _read_back(builtin, str(tmp_path / "frame_{k}.vtu"), reference_point=c)
    got = sample_period(swimmer, K, workers=1).samples
    e = expected.sampled.samples
    # R and F_d are about each shape's volume centroid, one body point whose coordinates differ
    # by c in the two frames: equal to round-off
    assert np.abs(got.reference - (e.reference - c)).max() < 1e-12
    assert _relative(got.resistance, e.resistance) < 1e-10
    assert _relative(got.thrust, e.thrust) < 1e-10
    # about each frame's origin P: V_0 = transfer(-c) V_c, exact kinematics, so the two agree to
    # round-off (measured 1.4e-14 and 5.6e-12)
    t = transfer(-c)
    e0, got0 = e.about(np.zeros(3)), got.about(np.zeros(3))
    r = np.einsum("ji,kjl,lm->kim", t, e0.resistance, t)
    assert _relative(got0.resistance, r) < 1e-10
    assert _relative(got0.thrust, e0.thrust @ t) < 1e-10


def _at_point(v: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(K, 6) generalised velocities of P moved to the body-frame ``point`` (3,)."""
    return v @ transfer(point).T


@pytest.fixture(scope="module")
def deforming_frames():
    """The deforming sphere (80 elements) as K = 8 frames near the origin, and their swim."""
    builtin = deforming_sphere(subdivisions=1).swimmer
    frames = [(f"frame {k}", builtin.configuration(builtin.period * k / K).surface) for k in range(K)]
    return builtin, frames, _far_run(builtin, frames, 0.0)


def _far_run(builtin: Swimmer, frames: list, shift: float, reference_point: tuple = (0.0, 0.0, 0.0)):
    """Frames moved by ``shift`` along x, P at ``reference_point``: samples, Stokes limit, first order."""
    moved = [(name, surface.translated(np.array([shift, 0.0, 0.0]))) for name, surface in frames]
    swimmer = swimmer_from_frames(moved, builtin.period, builtin.density, reference_point=reference_point)
    data = sample_period(swimmer, K, workers=1).samples
    return data, dynamics.stokes_limit(data), dynamics.first_order(data, swimmer.re_p)


@pytest.mark.parametrize("shift", [1e3, 1e6])
def test_time_series_far_from_p_swims_like_the_near_one(deforming_frames, shift: float) -> None:
    # The frames' velocities are the spectral derivatives of their displacements from frame 0, so
    # a body far from P keeps them (before, the differences of the far positions kept 1e-16 |x| of
    # them: the Stokes-limit velocity of the body 1e-6 off at 1e6, its mean above round-off).
    # Reference: the same far frames with P at the body, (s, 0, 0), whose body-frame coordinates are
    # exact and near.  Required as for the built-ins (tests/test_invariance.py): the body's motion
    # (velocities of its mean centroid W) the same to max(1e-9, 10 s 1e-16); measured 1.1e-11 (v0)
    # and 1e-10 (the slope at W) at 1e6.  P, a point of the body s away, also moves with the body's
    # net rotation (8.4e-13 per unit Re_p, the 80-element mesh is not axisymmetric) times s.
    builtin, frames, (data0, stokes0, first0) = deforming_frames
    data, stokes, first = _far_run(builtin, frames, shift)
    near_p = _far_run(builtin, frames, shift, reference_point=(shift, 0.0, 0.0))
    re_p = builtin.re_p
    speed = np.abs(stokes0.v[:, :3]).max()
    scale = abs(first0.net_velocity_per_re_p[2])
    w = data.centroid.mean(axis=0)
    slope = _at_point(first.v1, w).mean(axis=0)[:3] / re_p
    for (ref_data, ref_stokes, ref_first), tol in ((near_p, max(1e-9, 10 * shift * 1e-16)), ((data0, stokes0, first0), 1e-7)):
        # against the near frames the far frames' own rounding (5.8e-11 of a node at 1e6) shows:
        # the slope at W 2.1e-8 off at 1e6 whatever P (measured with P at the body too); bound 1e-7
        w0 = ref_data.centroid.mean(axis=0)
        assert np.abs(_at_point(stokes.v, w) - _at_point(ref_stokes.v, w0)).max() < tol * speed
        slope0 = _at_point(ref_first.v1, w0).mean(axis=0)[:3] / re_p
        assert np.abs(slope - slope0).max() < tol * scale
    spin = np.abs(first0.net_angular_velocity_per_re_p).max()
    tol = max(1e-9, 10 * shift * 1e-16)
    assert np.abs(first.net_velocity_per_re_p - near_p[2].net_velocity_per_re_p
                  - np.cross(near_p[2].net_angular_velocity_per_re_p, [-shift, 0.0, 0.0])).max() < tol * scale + 1e-3 * spin * shift
    assert np.abs(first.net_velocity_per_re_p - first0.net_velocity_per_re_p).max() < 1e-7 * scale + 2 * spin * shift
    # the reciprocal stroke's Stokes-limit net motion stays at the solve's noise
    assert np.abs(stokes.net_velocity).max() < 1e-9 * speed + 2 * np.abs(stokes.v[:, 3:]).max() * shift


def test_rigid_and_deforming_bodies_are_split(tmp_path) -> None:
    """A sphere spinning once per period about an offset axis (pose entries of degree 1, so exact at
    K = 8) next to a radially pulsing sphere: one rigid part with the analytic pose, one deforming part."""
    period = 2.0
    spin = RigidPart(meshes.sphere(1.0, 1, center=(4.0, 0.0, 0.0)),
                     lambda t: (_rot_z(2 * np.pi * t / period), np.array([0.0, 0.0, 0.3 * np.cos(np.pi * t)])))
    ball = meshes.sphere(1.0, 1)
    pulse = DeformingPart(ball.elements, lambda t: ball.nodes * (1 + 0.1 * np.sin(np.pi * t) ** 2))
    swimmer = Swimmer((pulse, spin), period, 1.0)
    read = _read_back(swimmer, str(tmp_path / "s{k:02d}.msh"))
    assert [type(p) for p in read.parts] == [RigidPart, DeformingPart]
    for t in np.linspace(0, period, 13):
        rot, _ = read.parts[0].pose(t)
        assert np.abs(rot.T @ rot - np.eye(3)).max() < 1e-14
        # degree-1 and degree-2 trigonometric strokes: exact interpolation, round-off only
        assert np.abs(read.parts[0].nodes(t) - spin.nodes(t)).max() < 1e-12
        assert np.abs(read.parts[1].nodes(t) - pulse.nodes(t)).max() < 1e-12


def test_interpolated_rotation_is_exact_rotation_through_the_samples(tmp_path) -> None:
    """The rotator's arm angle theta0 + 0.3 sin(omega t) is not band-limited: between samples the
    interpolated rotation is still orthonormal with det +1, and it passes through the sampled poses."""
    arm = RigidPart(meshes.sphere(1.0, 1, center=(5.0, 0.0, 0.0)),
                    lambda t: (_rot_z(0.7 + 0.3 * np.sin(t)), np.zeros(3)))
    swimmer = Swimmer((arm,), 2 * np.pi, 1.0)
    read = _read_back(swimmer, str(tmp_path / "r{k}.vtu"))
    part = read.parts[0]
    assert isinstance(part, RigidPart)
    for t in np.linspace(0, 2 * np.pi, 41):
        rot, _ = part.pose(t)
        assert np.abs(rot.T @ rot - np.eye(3)).max() < 1e-14 and np.linalg.det(rot) > 0
    for k in range(K):
        t = 2 * np.pi * k / K
        assert np.abs(part.nodes(t) - arm.nodes(t)).max() < 1e-12


def test_natural_order_directory_glob_and_xdmf(pair, tmp_path, monkeypatch) -> None:
    builtin, _ = pair
    monkeypatch.chdir(tmp_path)  # meshio 5.3's TimeSeriesWriter puts the .h5 file in the working folder
    shapes = [builtin.configuration(builtin.period * k / 12).surface for k in range(12)]
    (tmp_path / "run").mkdir()
    write_frames(builtin, 12, str(tmp_path / "run" / "frame_{k}.vtu"))  # frame_2 must come before frame_10
    with meshio.xdmf.TimeSeriesWriter(tmp_path / "run.xdmf") as writer:
        writer.write_points_cells(shapes[0].nodes, [("triangle6", shapes[0].elements)])
        for k, shape in enumerate(shapes):
            writer.write_data(builtin.period * k / 12, point_data={"displacement": shape.nodes - shapes[0].nodes})
    for source in (tmp_path / "run", str(tmp_path / "run" / "frame_*.vtu"), tmp_path / "run.xdmf"):
        frames = read_frames(source)
        assert len(frames) == 12
        for (_, surface), shape in zip(frames, shapes):
            assert np.array_equal(surface.elements, shape.elements)
            assert np.abs(surface.nodes - shape.nodes).max() < 1e-14


def test_inward_frames_are_turned_outward_alike(pair, tmp_path) -> None:
    """Frames 1.. written inward with another reversal (corners 1, 0, 2) than load_surface's (0, 2, 1):
    turned outward, their elements are a cyclic rotation of frame 0's, which is the same element."""
    builtin, _ = pair
    paths = write_frames(builtin, K, str(tmp_path / "f{k}.vtu"))
    outward = read_frames(paths)
    for path in paths[1:]:
        mesh = meshio.read(path)
        meshio.write(path, meshio.Mesh(mesh.points, [("triangle6", mesh.cells[0].data[:, [1, 0, 2, 3, 5, 4]])]))
    inward = read_frames(paths)
    for (_, a), (_, b) in zip(inward, outward):
        assert np.array_equal(a.elements, b.elements) and np.array_equal(a.nodes, b.nodes)


def test_bad_time_series_name_the_file(pair, tmp_path) -> None:
    builtin, _ = pair
    paths = write_frames(builtin, K, str(tmp_path / "frame_{k:03d}.vtu"))
    frame = meshio.read(paths[5])
    fields = {name: value.ravel().tolist() for name, value in frame.field_data.items()}  # what the frame is of
    assert fields == {"time": [builtin.period * 5 / K], "period": [builtin.period], "center": [0.0, 0.0, 0.0],
                      "viscosity": [builtin.viscosity]}
    cells = frame.cells[0].data
    meshio.write(paths[5], meshio.Mesh(frame.points, [("triangle6", np.roll(cells, 1, axis=0))]))
    with pytest.raises(MeshError, match=r"^\S*frame_005\.vtu: connectivity differs from \S*frame_000\.vtu "
                                        r"\(element 0 changed.*re-export with fixed connectivity$"):
        read_frames(paths)
    write(meshes.sphere(1.0, 2), paths[5])
    with pytest.raises(MeshError, match=r"frame_005\.vtu: connectivity differs .*\(320 elements vs 160\)"):
        read_frames(paths)
    meshio.write(paths[5], meshio.Mesh(frame.points, [("triangle6", cells[1:])]))  # a hole
    with pytest.raises(MeshError, match=r"frame_005\.vtu: surface not closed"):
        read_frames(paths)
    with pytest.raises(MeshError, match=r"3 frame\(s\), need at least 4"):
        read_frames(paths[:3])
    with pytest.raises(MeshError, match=r"the pattern matches no file"):
        read_frames(str(tmp_path / "nothing_*.vtu"))
    with pytest.raises(ValueError, match=r"\{k\}"):
        write_frames(builtin, K, str(tmp_path / "same.vtu"))


def test_bad_xdmf_series_name_the_file(pair, tmp_path, monkeypatch) -> None:
    builtin, _ = pair
    monkeypatch.chdir(tmp_path)
    shape = builtin.configuration(0.0).surface
    for name, times, field in (("uneven.xdmf", [0.0, 1.0, 2.0, 4.0], "displacement"),
                               ("nofield.xdmf", [0.0, 1.0, 2.0, 3.0], "u")):
        with meshio.xdmf.TimeSeriesWriter(name) as writer:
            writer.write_points_cells(shape.nodes, [("triangle6", shape.elements)])
            for t in times:
                writer.write_data(t, point_data={field: np.zeros_like(shape.nodes)})
    with pytest.raises(MeshError, match=r"^uneven\.xdmf: step times are not equispaced"):
        read_frames("uneven.xdmf")
    with pytest.raises(MeshError, match=r"^nofield\.xdmf \(step 0, t = 0\): no point data 'displacement'"):
        read_frames("nofield.xdmf")


@pytest.mark.parametrize("frames, drift", [(8, 1e-2), (16, 1e-3)])
def test_frames_that_drift_are_refused(pair, frames: int, drift: float) -> None:
    """Issue 23 point 3: a stroke drifting by ``drift`` body sizes a frame, less than the closing-step
    rule sees, was solved (the interpolant folds the drift into a sawtooth: Stokes-limit velocity
    -5.4e-8 where the clean stroke gives 1e-18, no warning); its kink at the closing step is refused
    (measured 5.8 to 11 x the others' at K = 8, d = 1e-2; 5.2 to 16 x at K = 16, d = 1e-3)."""
    from bem import timeseries
    builtin, _ = pair
    clean = [(f"frame {k}", builtin.configuration(builtin.period * k / frames).surface) for k in range(frames)]
    size = np.linalg.norm(np.ptp(clean[0][1].nodes, axis=0))
    swimmer_from_frames(clean, builtin.period, builtin.density)  # the clean stroke passes
    drifting = [(name, s.translated(np.array([drift * size * k, 0.0, 0.0]))) for k, (name, s) in enumerate(clean)]
    steps = [np.abs(b[1].nodes - a[1].nodes).max() for a, b in zip(drifting, drifting[1:])]
    closing = np.abs(drifting[0][1].nodes - drifting[-1][1].nodes).max()
    assert closing < timeseries.CLOSING_STEP_RATIO * max(steps)  # below the closing-step rule
    with pytest.raises(MeshError, match=f"frame {frames - 1}: the step back to the first frame frame 0 bends"):
        swimmer_from_frames(drifting, builtin.period, builtin.density)


def test_a_swimmer_whose_stroke_does_not_close_over_its_period_is_refused(pair) -> None:
    """Issue 23 point 3: the two-sphere stroke (period 2 pi) given the period 6.28 gave the net
    velocity -9.4e-5 instead of +1.05e-5, reported as success; refused before any solve."""
    from dataclasses import replace
    from bem import sampling
    builtin, _ = pair
    with pytest.raises(ValueError, match="does not close over the period T = 6.28: .* 0.003"):
        sample_period(replace(builtin, period=6.28), K, workers=1)
    with pytest.raises(ValueError, match="does not close"):  # 2 pi to seven digits: 6e-7 of the stroke
        sample_period(replace(builtin, period=6.283185), K, workers=1)
    configurations = [builtin.configuration(float(t)) for t in sampling.sample_times(builtin.period, K)]
    assert sampling.stroke_closing_error(builtin, configurations) < 1e-12


@pytest.mark.parametrize("name, samples", [("deforming-sphere", 5), ("deforming-sphere", 6), ("scallop", 5)])
def test_k_frames_with_their_velocities_give_the_builtin_at_k_samples(tmp_path, name: str, samples: int) -> None:
    """Issue 23 point 3: the deforming sphere as 5 frames was 3.4e-4 off the built-in at 5 samples
    (1.8e-3 at 6; 1e-6 only from 9 on): the frames' velocities came from the K-point interpolant,
    which aliases the stroke's content above K/2 harmonics (the volume-conserving radius's 4th
    harmonic).  Written with the frames and read back, the node velocities make the swimmer's
    configurations at the samples the built-in's: measured 0 to 4e-12 (deforming sphere), 1e-14
    (scallop, rigid arms fitted by least squares)."""
    from bem import timeseries
    from validation import paper_swimmers
    builtin = (deforming_sphere(subdivisions=1) if name == "deforming-sphere"
               else paper_swimmers.scallop(lam=6.0, elements_per_arm=150)).swimmer
    frames = read_frames(write_frames(builtin, samples, str(tmp_path / "frame_{k}.vtu")))
    velocities = timeseries.read_velocities(frames)
    assert velocities.shape == (samples, builtin.configuration(0.0).surface.nodes.shape[0], 3)
    swimmer = swimmer_from_frames(frames, builtin.period, builtin.density, builtin.viscosity, free=builtin.free,
                                  length=builtin.length, velocities=velocities)
    expected, got = (sample_period(s, samples, workers=1).samples for s in (builtin, swimmer))
    assert _relative(got.thrust, expected.thrust) < 1e-10
    slope, slope0 = (dynamics.first_order(d, builtin.re_p).net_velocity_per_re_p for d in (got, expected))
    assert _relative(slope, slope0) < 1e-10


def test_velocities_in_some_frames_only_are_refused(pair, tmp_path) -> None:
    from bem import timeseries
    builtin, _ = pair
    paths = write_frames(builtin, 4, str(tmp_path / "frame_{k}.vtu"))
    write(builtin.configuration(builtin.period / 4).surface, paths[1])  # frame 1 without velocities
    with pytest.raises(MeshError, match=r"frame_1.vtu: no point data 'velocity' while other frames have it"):
        timeseries.read_velocities(read_frames(paths))
    for k, path in enumerate(paths):  # none with velocities: the interpolant's
        write(builtin.configuration(builtin.period * k / 4).surface, path)
    assert timeseries.read_velocities(read_frames(paths)) is None


@pytest.mark.parametrize("builtin, samples", [("deforming-sphere", 6), ("two-spheres", 8)])
def test_frame_velocities_written_for_another_period_are_refused(tmp_path, builtin: str, samples: int) -> None:
    """Frames of ``bem frames`` carry their node velocities at the period they were written for; read
    at another (a spec's edited ``frequency``) they used to drive the stroke 2 times too fast with no
    word.  Read at their own period the least-squares factor is 1 to 1.9e-3 (bem.timeseries.VELOCITY_SCALE)."""
    from bem.timeseries import read_velocities
    swimmer = (deforming_sphere(subdivisions=1) if builtin == "deforming-sphere" else two_spheres(subdivisions=0)).swimmer
    frames = read_frames(write_frames(swimmer, samples, str(tmp_path / "frame_{k:03d}.vtu")))
    velocities = read_velocities(frames)
    swimmer_from_frames(frames, swimmer.period, 1.0, velocities=velocities)
    for factor in (2.0, 1.02):
        with pytest.raises(MeshError, match=f"velocities .* are {factor:.3g}.* times the rate of change"):
            swimmer_from_frames(frames, factor * swimmer.period, 1.0, velocities=velocities)
    swimmer_from_frames(frames, 2.0 * swimmer.period, 1.0)  # without velocities: the positions' own rates
