"""One period of a swimmer sampled: the towed solves, the thrust, the mass properties.

For each of K equispaced times over one period, :func:`sample_period`
solves the towed problem on the swimmer's instantaneous configuration
(resistance ``R`` and the physical tractions about the configuration's volume
centroid ``c_k``, a point near the body however far P is, :mod:`bem.batch`),
and evaluates the deformation thrust (bem/DESIGN.md section 4, from the reciprocal
theorem)

    F_d = -int_S Q^T u' dS = int_S T^T u' dS,

with ``Q`` the force density on the fluid and ``T = -Q`` the traction on the
body per unit generalised velocity ``(U_c, Omega)`` (so ``F_d``'s torque is about
``c_k`` too; :class:`bem.dynamics.PeriodSamples` gets the ``c_k`` as its
``reference``), plus the mass properties (volume,
centroid, inertia about the centroid) and the internal angular momentum
``H'`` about the centroid: exact for rigid parts; for a deforming part from
the affine interior model (least-squares fit ``u' ~ a + B (x - x_c)`` over
its surface, exact for rigid and affine deformations).  Every distinct
shape is solved once: a reciprocal stroke visits each shape twice.
"""
from __future__ import annotations

import tempfile
import time
import warnings
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bem.arguments import SOLVERS, one_of
from bem.atomic import unfinished
from bem.batch import process_count, shape_key, solve_shapes
from bem.dynamics import PeriodSamples, TrigSeries
from bem.geometry import SurfaceSamples, sample as sample_surface
from bem.linalg import check_fits, one_blas_thread
from bem.mesh_checks import check_bodies_apart
from bem.mass import MassProperties, mass_properties
from bem.quadrature import gauss_triangle
from bem.rotations import LEVI_CIVITA
from bem.stroke_solver import (DEFORMING_PRECISION, HierarchicalShape, MirroredShape, PreconditionedShape, RecycledShape,
                               RigidStroke, central_shape, check_deforming_memory, ensure_factor, factor_folder,
                               factor_key, release_hierarchical)
from bem.swimmer import Configuration, RigidPart, Swimmer, shape_velocity
from bem.symmetry import mirror_group

VOLUME_WARNING = 1e-3
"""Largest relative volume change over a period that passes without a warning."""

BYTES_PER_ELEMENT_SAMPLE = 2500
"""Memory a sample keeps per element: the degree-8 rule's 25 points with position, normal,
weight and shape velocity (250 doubles), plus the nodes and the traction."""


def check_memory(n_elements: int, samples: int) -> None:
    """Refuse a period whose samples cannot all be held, before any is made.

    Raises :class:`bem.failures.ProblemTooLarge` naming the fix; the dense
    solve's own limit is :func:`bem.linalg.check_memory`.
    """
    check_fits(f"{samples} samples of {n_elements} elements", BYTES_PER_ELEMENT_SAMPLE * n_elements * samples,
               lambda fraction: (f"use at most about {int(fraction * samples)} samples" if fraction * samples >= 4
                                 else "not even 4 samples fit: use a coarser mesh"))


@dataclass(frozen=True)
class SampleRecord:
    """Per-sample diagnostics: elements, wall time of its solve (0 if reused), the solve's asymmetry,
    whether it passed its checks (:class:`bem.towed.Diagnostics` ``success``) and the sentence saying
    how it ended, and what that solve did (method, iterations, relative residual; "cache", 0, nan when
    reused or read from the cache)."""

    time: float
    elements: int
    solved: bool
    seconds: float
    assembly_seconds: float
    solve_seconds: float
    asymmetry: float
    success: bool
    message: str
    method: str
    iterations: int
    residual: float


@dataclass(frozen=True)
class SampledSwimmer:
    """One period sampled: the dynamics input plus what it cost and how good it is.

    samples : :class:`bem.dynamics.PeriodSamples`.
    records : per-sample :class:`SampleRecord`.
    distinct_shapes : how many towed problems were solved.
    volume_change : max over samples of ``|V(t) / V(0) - 1|``.
    centroid_rate_mismatch : max difference between the spectral derivative
        of the sampled centroid and the Reynolds-transport rate
        ``(1/V) int xi (u'.n) dS``, relative to the largest rate (0 when
        the centroid does not move).
    stroke_interpolation_error : how well K samples resolve the stroke
        (:func:`stroke_interpolation_error`).
    seconds : wall time of the whole sampling.
    solver : "recycled" or "direct" (:func:`sample_period`).
    factorizations : LU factorizations made in this run (direct: one per solved shape; recycled:
        one per class of similar rigid parts (:func:`bem.symmetry.similarity_match`: the two
        spheres of any radii are one), or the preconditioning shape, not already in the cache
        folder, plus the shapes that were factored themselves, whole or in mirror-symmetry
        blocks: one each).
    """

    samples: PeriodSamples
    records: tuple[SampleRecord, ...]
    distinct_shapes: int
    volume_change: float
    centroid_rate_mismatch: float
    stroke_interpolation_error: float
    seconds: float
    solver: str
    factorizations: int

    @property
    def solver_summary(self) -> dict:
        """solver, factorizations, the methods of the samples solved in this run (their
        :attr:`bem.linalg.SolveInfo.method`, sorted and joined by commas: "gmres" for the recycled
        solve with LU factors, "hmatrix" with hierarchical self blocks), iterations (min, max) and the
        worst relative residual over them (None for these three when every shape came from the cache)."""
        solved = [r for r in self.records if r.solved]
        its = [r.iterations for r in solved]
        return {"solver": self.solver, "factorizations": self.factorizations,
                "method": ", ".join(sorted({r.method for r in solved})) if solved else None,
                "iterations": [min(its), max(its)] if its else None,
                "worst_residual": max(r.residual for r in solved) if solved else None}


def check_stroke(swimmer: Swimmer, samples: int) -> tuple[np.ndarray, list[Configuration], float]:
    """The K = ``samples`` sample times of one period, the swimmer's configurations at them and
    their :func:`stroke_interpolation_error`, checked before any solve: the stroke closes over the
    period (:func:`stroke_closing_error`), K samples resolve it (the interpolation error at most
    :data:`STROKE_ALIASING`), and no two bodies come together.

    Raises
    ------
    ValueError
        naming the defect and the fix (a sweep runs this for every point before it sends any).
    """
    times = sample_times(swimmer.period, samples)
    with one_blas_thread():  # small products in loops: a threaded BLAS would stall them on a busy machine
        configurations = [swimmer.configuration(float(t)) for t in times]
        resolution = stroke_interpolation_error(swimmer, configurations)
        closing = stroke_closing_error(swimmer, configurations)
    if not closing <= STROKE_CLOSING:
        raise ValueError(f"the stroke does not close over the period T = {swimmer.period:.10g}: from t = 0 to "
                         f"t = T the shape or its velocity changes by {closing:.2g} of its largest change over the "
                         "period (a periodic stroke closes to round-off): give the stroke's own period")
    if resolution > STROKE_ALIASING:
        raise ValueError(f"{samples} samples do not resolve the stroke: between them the shape velocity "
                         f"differs from its interpolant by {resolution:.0%} of its largest value; use more "
                         f"samples (at least {2 * samples})")
    for t, c in zip(times, configurations):  # an interpolated or prescribed stroke may bring bodies together
        if c.surface.n_bodies > 1:
            k = int(round(t / swimmer.period * samples))
            check_bodies_apart(c.surface, f"the swimmer at t = {t:.6g} (sample {k})")
    return times, configurations, resolution


def sample_period(swimmer: Swimmer, samples: int = 32, workers: int | None = None,
                  cache_dir: str | Path | None = None, progress: bool = False,
                  solver: str = "recycled", executor: Executor | None = None, method: str = "auto") -> SampledSwimmer:
    """Solve the towed problem on K = ``samples`` equispaced configurations of one period.

    workers, cache_dir, progress, executor : the towed solves' engine,
        :func:`bem.batch.solve_shapes` (default: one single-threaded process
        per core, except that a deforming swimmer whose every shape is
        solved in mirror blocks is solved in this process, its kernels and
        block solves threaded: such a shape took 0.15 s at 1280 elements,
        starting the two workers 1.0 to 1.2 s and closing them 0.3 s; a cache
        folder makes an interrupted run resume, and keeps the rigid parts'
        factors for later runs; an executor, such as a Dask cluster's, runs
        them there).
    solver : "recycled" (:mod:`bem.stroke_solver`): when every part is
        rigid, the self block of each class of similar parts is factored once and every
        sample solved by GMRES; with a deforming part, a shape that
        coordinate-plane mirrors map onto itself (:func:`bem.symmetry.mirror_group`)
        is solved directly in the mirror group's blocks
        (:class:`bem.stroke_solver.MirroredShape`), and of the others the
        shape in the middle of the stroke
        (:func:`bem.stroke_solver.central_shape`) is factored and
        preconditions GMRES at the rest (a shape that needs more than
        :data:`bem.stroke_solver.DEFORMING_ITERATIONS` is factored itself).
        "direct": every distinct shape is assembled and LU-solved whole
        (:func:`bem.towed.solve_towed`).
    method : the rigid parts' self blocks in the recycled solve
        (:data:`bem.stroke_solver.STROKE_METHODS`, :meth:`bem.stroke_solver.RigidStroke.of`):
        "auto" makes them hierarchical matrices when a part has more than
        :data:`bem.stroke_solver.STROKE_CROSSOVER_ELEMENTS` elements.  A hierarchical stroke is solved in this
        process (its kernels threaded; ``workers`` unused), where its self blocks are built once,
        kept for every sample and released after the last; with an ``executor`` each of its
        processes builds its own.
    """
    if samples < 4:
        raise ValueError(f"samples must be at least 4, got {samples}")
    one_of("solver", solver, SOLVERS)
    check_memory(swimmer.configuration(0.0).surface.n_elements, samples)
    start = time.perf_counter()
    times, configurations, resolution = check_stroke(swimmer, samples)
    keys = _shape_keys([c.surface for c in configurations])
    distinct = list(dict.fromkeys(keys))
    first_of = {k: keys.index(k) for k in distinct}
    recycled = solver == "recycled"
    stroke = rigid_stroke(swimmer, method) if recycled else None
    factorizations = 0
    engine = workers
    with tempfile.TemporaryDirectory(prefix="bem-factors-") as scratch, unfinished(scratch):
        if stroke is not None:
            stroke.check_memory(swimmer.parts)
            if stroke.hierarchical:  # built in the process that solves, kept there: that is this one
                folder = scratch
                engine = 1 if executor is None else engine
            else:
                folder = factor_folder(cache_dir, scratch, stroke.keys)
                factorizations = sum(ensure_factor(ref, folder) for ref in stroke.references)
            task = HierarchicalShape if stroke.hierarchical else RecycledShape
            shapes = {k: task(configurations[first_of[k]].surface,
                              stroke.blocks(swimmer.parts, float(times[first_of[k]])), folder)
                      for k in distinct}
        elif recycled:
            surfaces = {k: configurations[first_of[k]].surface for k in distinct}
            groups = {k: mirror_group(surfaces[k]) for k in distinct}
            plain = [k for k in distinct if groups[k] is None]
            if not plain and executor is None and workers is None:
                engine = 1  # each cheaper than starting a worker: in this process, its threads on the cores
            processes = 1 if executor is not None else process_count(engine, len(distinct))
            check_deforming_memory(configurations[0].surface.n_elements, processes, bool(plain))
            key, folder = None, scratch
            if plain:
                anchor = surfaces[plain[central_shape([surfaces[k] for k in plain])]]
                key = factor_key(anchor, dtype=DEFORMING_PRECISION)
                folder = factor_folder(cache_dir, scratch, [key])
                factorizations = int(ensure_factor(anchor, folder, dtype=DEFORMING_PRECISION))
            shapes = {k: PreconditionedShape(surfaces[k], key, folder) if groups[k] is None
                      else MirroredShape(surfaces[k], groups[k]) for k in distinct}
        else:
            shapes = {k: configurations[first_of[k]].surface for k in distinct}
        try:
            solutions = solve_shapes(shapes, swimmer.viscosity, engine, cache_dir, progress, executor)
        finally:
            if stroke is not None and stroke.hierarchical:
                release_hierarchical(stroke.keys)  # built in this process for its samples: done with
    factorizations += sum(s.method in ("lu", "lu64", "mirror-lu") for s in solutions.values())
    with one_blas_thread():
        mass = [mass_properties(c.surface, swimmer.density) for c in configurations]
        motion = [_surface_motion(c) for c in configurations]
        thrust = np.array([_thrust(swimmer, m, float(t), solutions[k].traction)
                           for m, t, k in zip(motion, times, keys)])
        internal = np.array([_internal_momentum(swimmer, c, mo, m) for c, mo, m in zip(configurations, motion, mass)])
        mismatch = _centroid_rate_mismatch(motion, mass, swimmer.period)
    resistance = np.array([solutions[k].resistance for k in keys])
    centroid = np.array([m.centroid for m in mass])
    inertia = np.array([m.inertia for m in mass])
    e = np.eye(6)[:, swimmer.free]
    reference = np.array([solutions[k].center for k in keys])
    buoyant_mass = (swimmer.density - swimmer.fluid_density) * mass[0].volume  # weight less buoyancy
    period_samples = PeriodSamples(swimmer.period, resistance, thrust, mass[0].mass, centroid, inertia,
                                   internal, e, swimmer.gravity, reference, buoyant_mass)
    volumes = np.array([m.volume for m in mass])
    volume_change = float(np.abs(volumes / volumes[0] - 1).max())
    if volume_change > VOLUME_WARNING:
        warnings.warn(f"the swimmer's volume changes by {volume_change:.2e} over the period: the mass "
                      "is taken constant (that of t = 0), so the momentum balance is off by this "
                      "fraction", stacklevel=2)
    records = []
    for i, (t, k) in enumerate(zip(times, keys)):
        sol = solutions[k]
        solved = first_of[k] == i and sol.seconds > 0  # False when reused or read from the cache
        records.append(SampleRecord(float(t), configurations[i].surface.n_elements, solved,
                                    sol.seconds if solved else 0.0, sol.assembly_seconds if solved else 0.0,
                                    sol.solve_seconds if solved else 0.0, sol.asymmetry, sol.success, sol.message,
                                    sol.method if solved else "cache", sol.iterations if solved else 0,
                                    sol.residual if solved else float("nan")))
    return SampledSwimmer(period_samples, tuple(records), len(distinct), volume_change, mismatch, resolution,
                          time.perf_counter() - start, solver, factorizations)


def rigid_stroke(swimmer: Swimmer, method: str = "auto") -> RigidStroke | None:
    """How the recycled solver shares the factors of ``swimmer``'s rigid parts
    (:meth:`bem.stroke_solver.RigidStroke.of` with ``method``), or None when a part deforms (or
    numbers its bodies out of order): that swimmer's shapes are solved whole (:func:`sample_period`)."""
    if all(isinstance(p, RigidPart) and np.all(np.diff(p.body) >= 0) for p in swimmer.parts):
        return RigidStroke.of(swimmer.parts, method=method)
    return None


def sample_times(period: float, samples: int) -> np.ndarray:
    """(K,) the equispaced sample times ``t_k = k T / K`` of one period, k = 0 .. K - 1."""
    return period * np.arange(samples) / samples


_RULE = gauss_triangle(8)


@dataclass(frozen=True)
class _SurfaceMotion:
    """A shape's degree-8 rule samples and its shape velocity (no slip) there, (m, q, 3)."""

    samples: SurfaceSamples
    velocity: np.ndarray


STROKE_ALIASING = 0.5
"""Largest :func:`stroke_interpolation_error` a period is solved with: above it the samples miss
the stroke (the deforming sphere at K = 4 samples its shape velocity ~ sin 2 omega t at its
zeros: 1.0, and the period would be solved as a body at rest); below it the error is reported."""


def stroke_interpolation_error(swimmer: Swimmer, configurations: list[Configuration]) -> float:
    """How well K equispaced samples resolve the stroke: the largest difference, at the K midpoints
    ``t_k + T / (2K)``, between the node shape velocity the swimmer prescribes there and the
    trigonometric interpolant of the sampled ones, over the largest node speed of the period
    (0 when nothing deforms or moves).  Measured on the built-ins: 2e-12 or less at K = 16
    except the deforming sphere (4.5e-8; 1.6e-2 at K = 8); 3.6e-2 (rotator) and 5.1e-2
    (scallop) at K = 4.  Slip is not included."""
    k = len(configurations)
    midpoints = sample_times(swimmer.period, k) + swimmer.period / (2 * k)
    sampled = np.array([c.node_velocity for c in configurations])
    between = np.array([swimmer.configuration(float(t)).node_velocity for t in midpoints])
    scale = max(np.abs(sampled).max(), np.abs(between).max())
    if scale == 0:
        return 0.0
    return float(np.abs(between - TrigSeries.from_samples(sampled, swimmer.period)(midpoints)).max() / scale)


STROKE_CLOSING = 1e-8
"""Largest :func:`stroke_closing_error` of a stroke that is solved.  A periodic stroke closes to
round-off: measured 0 to 1e-12 on the built-ins (the fourth-order differences of the poses) and
5e-16 to 5e-13 on time series of them (their interpolant is periodic).  A period 5e-4 short of the
stroke's (6.28 for 2 pi) reads 3e-3 to 6e-3 (it turned the two-sphere slope's sign), 1e-7 short
(2 pi to seven digits) 6e-7 to 1.2e-6: a reciprocal stroke that misses closing by that much of its
range drifts by it every period, as much as the slope moves it at Re_p = 0.01."""


def stroke_closing_error(swimmer: Swimmer, configurations: list[Configuration]) -> float:
    """How far the stroke is from closing over ``swimmer.period``: the largest node displacement
    from t = 0 to t = T over the largest one from t = 0 to a sample, and the largest change of the
    deformational velocity (shape velocity plus slip, at the thrust's quadrature points) from t = 0
    to t = T over its largest value at the samples, whichever is larger (0 when nothing moves).
    ``configurations`` are those of :func:`sample_times` (the first at t = 0)."""
    first, last = configurations[0], swimmer.configuration(swimmer.period)
    if last.surface.nodes.shape != first.surface.nodes.shape:
        return float("inf")
    reach = max(np.abs(c.surface.nodes - first.surface.nodes).max() for c in configurations)
    error = np.abs(last.surface.nodes - first.surface.nodes).max() / reach if reach > 0 else 0.0
    if any(part.slip is not None for part in swimmer.parts):
        velocities = [deformation_velocity(swimmer, c, float(t)) for c, t in
                      zip(configurations, sample_times(swimmer.period, len(configurations)))]
        end = deformation_velocity(swimmer, last, swimmer.period)
    else:
        velocities, end = [c.node_velocity for c in configurations], last.node_velocity
    scale = max(np.abs(v).max() for v in velocities)
    if scale > 0:
        error = max(error, np.abs(end - velocities[0]).max() / scale)
    return float(error)


SAME_SHAPE = 1e-10
"""Two configurations are one shape when no node differs by more than this times the shape's size."""


def _shape_keys(surfaces: list) -> list[str]:
    """:func:`bem.batch.shape_key` of each surface, a repeated shape taking the key of its first visit.

    A reciprocal stroke visits each shape twice, equal to rounding; keys of
    rounded coordinates alone can split such a pair when a coordinate sits
    on a rounding boundary, so the shapes are first compared node by node
    (:data:`SAME_SHAPE`).
    """
    keys: list[str] = []
    for i, surface in enumerate(surfaces):
        size = float(np.linalg.norm(np.ptp(surface.nodes, axis=0)))
        same = next((j for j in range(i) if np.array_equal(surfaces[j].elements, surface.elements)
                     and np.abs(surfaces[j].nodes - surface.nodes).max() <= SAME_SHAPE * size), None)
        keys.append(keys[same] if same is not None else shape_key(surface))
    return keys


def _surface_motion(configuration: Configuration) -> _SurfaceMotion:
    samples = sample_surface(configuration.surface, _RULE)
    return _SurfaceMotion(samples, shape_velocity(configuration, _RULE.s, _RULE.t))


def deformation_velocity(swimmer: Swimmer, configuration: Configuration, t: float) -> np.ndarray:
    """(m, q, 3) ``u'`` at the degree-8 rule's points of every element: what the thrust integrates."""
    return _with_slip(swimmer, _surface_motion(configuration), t)


def _with_slip(swimmer: Swimmer, motion: _SurfaceMotion, t: float) -> np.ndarray:
    """(m, q, 3) the shape velocity plus each part's tangential slip at the rule's points, body frame."""
    smp = motion.samples
    return motion.velocity + swimmer.slip(t, smp.points, smp.normals)


def _thrust(swimmer: Swimmer, motion: _SurfaceMotion, t: float, traction: np.ndarray) -> np.ndarray:
    """``F_d = int T^T u' dS`` with the element-constant tractions ``T`` (N, 3, 6).

    u' is the shape velocity plus each part's tangential slip.  The torque is
    about the point the tractions' rotation columns are about (the solve's
    ``center``).
    """
    u = _with_slip(swimmer, motion, t)
    integral = np.einsum("mq,mqd->md", motion.samples.weights, u)  # int_E u' dS per element
    return np.einsum("mdc,md->c", traction, integral)


def _internal_momentum(swimmer: Swimmer, configuration: Configuration, motion: _SurfaceMotion,
                       mass: MassProperties) -> np.ndarray:
    """H' about the centre of mass: exact for rigid parts, affine interior model for deforming ones.

    Slip moves no mass and is left out.  For a deforming body b the fit
    ``u' ~ a + B (x - x_b)`` (area-weighted least squares over its surface)
    gives ``H'_b = m_b (x_b - x_G) x a + eps_ijk B_kl J_jl``, J its second
    moment about its centroid.
    """
    surface = configuration.surface
    h = np.zeros(3)
    for b in range(surface.n_bodies):
        part = configuration.part_of_body[b]
        mb = swimmer.density * mass.body_volume[b]
        arm = mass.body_centroid[b] - mass.centroid
        j = mass.body_second_moment[b]
        if configuration.rigid_velocity[part] is not None:
            omega, d_dot, d = configuration.rigid_velocity[part]
            velocity = np.cross(omega, mass.body_centroid[b] - d) + d_dot
            inertia_b = np.trace(j) * np.eye(3) - j
            h += mb * np.cross(arm, velocity) + inertia_b @ omega
            continue
        on = surface.body == b
        x = motion.samples.points[on].reshape(-1, 3) - mass.body_centroid[b]
        w = np.sqrt(motion.samples.weights[on].reshape(-1))
        design = np.concatenate([np.ones((x.shape[0], 1)), x], axis=1) * w[:, None]
        coef, *_ = np.linalg.lstsq(design, motion.velocity[on].reshape(-1, 3) * w[:, None], rcond=None)
        a, b_mat = coef[0], coef[1:].T  # u' ~ a + B (x - x_b)
        h += mb * np.cross(arm, a) + np.einsum("ijk,kl,jl->i", LEVI_CIVITA, b_mat, j)
    return h


def _centroid_rate_mismatch(motion: list[_SurfaceMotion], mass: list[MassProperties], period: float) -> float:
    """Spectral derivative of the centroid against Reynolds transport ``(1/V) int (x - x_G) (u'.n) dS``.

    ``d(V x_G)/dt = int x (u'.n) dS`` and ``dV/dt = int u'.n dS`` give the rate
    for any volume change; arms from the centroid keep it exact for a body
    far from the origin (where ``x`` alone would carry the rounding of
    ``|x_G| int u'.n dS``), and the spectral derivative acts on the
    centroid's displacement from sample 0, not on its far position.
    """
    centroid = np.array([m.centroid for m in mass])
    times = period * np.arange(len(motion)) / len(motion)
    spectral = TrigSeries.from_samples(centroid - centroid[0], period)(times, derivative=1)
    transport = []
    for mo, m in zip(motion, mass):
        smp = mo.samples
        flux = np.einsum("mqd,mqd->mq", mo.velocity, smp.normals) * smp.weights
        transport.append(np.einsum("mq,mqd->d", flux, smp.points - m.centroid) / m.volume)
    transport = np.array(transport)
    scale = np.abs(transport).max()
    return float(np.abs(spectral - transport).max() / scale) if scale > 0 else 0.0
