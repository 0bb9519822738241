"""Deforming swimmers: kinematics, per-sample towed solves and mass properties.

A swimmer (DESIGN section 3) is a set of closed components in a body frame
whose origin is the reference point P.  Each part is

* a :class:`RigidPart`: a reference surface moved rigidly relative to the
  body frame, ``x = Rot(t) X + d(t)``; or
* a :class:`DeformingPart`: fixed connectivity, prescribed node positions
  ``xi(t)``;

and either may carry a tangential slip velocity (squirming) that moves no
mass.  The deformational velocity ``u'`` is the body-frame velocity of the
surface points (shape motion plus slip).

For each of K equispaced times over one period, :meth:`Swimmer.sample`
solves the towed problem on the instantaneous shape (resistance ``R`` about
P and the physical tractions), and evaluates the deformation thrust
(DESIGN section 4, from the reciprocal theorem)

    F_d = -int_S Q^T u' dS = int_S T^T u' dS,

with ``Q`` the force density on the fluid and ``T = -Q`` the traction on the
body per unit generalised velocity, plus the mass properties (volume,
centroid, inertia about the centroid) and the internal angular momentum
``H'`` about the centroid: exact for rigid parts; for a deforming part from
the affine interior model (least-squares fit ``u' ~ a + B (x - x_c)`` over
its surface, exact for rigid and affine deformations).  Every distinct
shape is solved once: a reciprocal stroke visits each shape twice.

Time derivatives of the prescribed motion are taken by a fourth-order
central difference of the callables with step ``1e-4 T`` (truncation about
1e-15 and round-off about 1e-12 relative for smooth strokes).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from bem.dynamics import PeriodSamples, TrigSeries
from bem.geometry import Surface, SurfaceSamples, concatenate, sample as sample_surface, shape_functions
from bem.mass import mass_properties
from bem.quadrature import gauss_triangle
from bem.towed import solve_towed

Motion = Callable[[float], tuple[np.ndarray, np.ndarray]]
"""``t -> (rotation (3, 3), offset (3,))``: body-frame pose ``x = Rot X + d``."""

Slip = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""``(t, points (P, 3), normals (P, 3)) -> (P, 3)`` tangential slip velocity, body frame."""

_STEP = 1e-4
VOLUME_WARNING = 1e-3


@dataclass(frozen=True)
class RigidPart:
    """Closed component(s) moving rigidly in the body frame.

    surface : reference shape (body frame, at ``motion``'s reference pose).
    motion : pose ``t -> (Rot, d)``; None for a part fixed in the body frame.
    slip : optional tangential slip velocity.
    """

    surface: Surface
    motion: Motion | None = None
    slip: Slip | None = None

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.motion is None:
            return np.eye(3), np.zeros(3)
        rot, d = self.motion(t)
        return np.asarray(rot, float), np.asarray(d, float)

    def nodes(self, t: float) -> np.ndarray:
        rot, d = self.pose(t)
        return self.surface.nodes @ rot.T + d

    @property
    def elements(self) -> np.ndarray:
        return self.surface.elements

    @property
    def body(self) -> np.ndarray:
        return self.surface.body


@dataclass(frozen=True)
class DeformingPart:
    """Closed component(s) with prescribed node positions and fixed connectivity.

    elements : (m, 6) ``triangle6`` connectivity; nodes : ``t -> (n, 3)``
    body-frame positions; bodies : optional (m,) component index per element
    (default: one component).
    """

    elements: np.ndarray
    nodes: Callable[[float], np.ndarray]
    slip: Slip | None = None
    bodies: np.ndarray | None = None

    @property
    def body(self) -> np.ndarray:
        if self.bodies is None:
            return np.zeros(len(self.elements), dtype=np.int64)
        return np.asarray(self.bodies, dtype=np.int64)


Part = RigidPart | DeformingPart


def _derivative(f: Callable[[float], np.ndarray], t: float, h: float) -> np.ndarray:
    """Fourth-order central difference ``f'(t)``."""
    return (8.0 * (f(t + h) - f(t - h)) - (f(t + 2 * h) - f(t - 2 * h))) / (12.0 * h)


@dataclass(frozen=True)
class Shape:
    """The swimmer at one instant, in the body frame.

    surface: all parts together (body index per closed component).
    node_velocity : (n_nodes, 3) shape velocity of the nodes (no slip).
    part_of_body : (K,) which part each body belongs to.
    rigid_velocity : per part ``(omega, d_dot, d)`` for rigid parts, else None.
    """

    surface: Surface
    node_velocity: np.ndarray
    part_of_body: np.ndarray
    rigid_velocity: tuple


@dataclass(frozen=True)
class SampleRecord:
    """Per-sample diagnostics: elements, wall time of its solve (0 if reused) and the solve's asymmetry."""

    time: float
    elements: int
    solved: bool
    seconds: float
    assembly_seconds: float
    solve_seconds: float
    asymmetry: float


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
    seconds : wall time of the whole sampling.
    """

    samples: PeriodSamples
    records: tuple[SampleRecord, ...]
    distinct_shapes: int
    volume_change: float
    centroid_rate_mismatch: float
    seconds: float


@dataclass(frozen=True)
class Swimmer:
    """A swimmer in a fluid of viscosity ``viscosity``, uniform body density ``density``.

    parts : the rigid and deforming parts (each one or more closed components).
    period : T of the stroke (``omega = 2 pi / T``).
    free : (6,) bool, which of ``(Ux, Uy, Uz, Ox, Oy, Oz)`` of P are free
        (the others are held at zero by reactions that do no work).
    gravity : (3,) lab-frame acceleration of gravity (default none).
    length : the length a in ``Re_p = density a^2 omega / viscosity``;
        default the equal-volume radius at t = 0.
    """

    parts: Sequence[Part]
    period: float
    density: float
    viscosity: float = 1.0
    free: np.ndarray = field(default_factory=lambda: np.ones(6, dtype=bool))
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float | None = None

    def __post_init__(self) -> None:
        for name in ("period", "viscosity"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if not (np.isfinite(self.density) and self.density >= 0):
            raise ValueError(f"density must be >= 0 and finite, got {self.density}")
        free = np.asarray(self.free, dtype=bool).reshape(-1)
        if free.shape != (6,) or not free.any():
            raise ValueError("free must be six booleans (Ux Uy Uz Ox Oy Oz) with at least one True")
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "gravity", np.asarray(self.gravity, float).reshape(3))
        if not self.parts:
            raise ValueError("a swimmer needs at least one part")

    @property
    def omega(self) -> float:
        return 2.0 * np.pi / self.period

    @property
    def reference_length(self) -> float:
        if self.length is not None:
            return float(self.length)
        return float((3.0 * mass_properties(self.shape(0.0).surface).volume / (4.0 * np.pi)) ** (1 / 3))

    @property
    def re_p(self) -> float:
        """Particle Reynolds number ``rho_p a^2 omega / mu``."""
        return self.density * self.reference_length ** 2 * self.omega / self.viscosity

    def with_re_p(self, re_p: float) -> "Swimmer":
        """The same swimmer with the density that gives ``re_p``."""
        return replace(self, density=re_p * self.viscosity / (self.reference_length ** 2 * self.omega))

    def net_velocity(self, samples: int = 32, **options) -> "SwimResult":
        """Sample the stroke and solve its motion (:func:`bem.swim.swim`)."""
        from bem.swim import swim
        return swim(self, samples, **options)

    def shape(self, t: float) -> Shape:
        """Surface and node velocities at time t."""
        h = _STEP * self.period
        surfaces, velocities, owner, rigid = [], [], [], []
        for k, part in enumerate(self.parts):
            nodes = part.nodes(t)
            body = part.body
            surfaces.append(Surface(nodes, part.elements, body))
            if isinstance(part, RigidPart):
                rot, d = part.pose(t)
                rot_dot = _derivative(lambda s: part.pose(s)[0], t, h)
                d_dot = _derivative(lambda s: part.pose(s)[1], t, h)
                w = rot_dot @ rot.T
                omega = 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
                velocities.append(np.cross(omega, nodes - d) + d_dot)
                rigid.append((omega, d_dot, d))
            else:
                velocities.append(_derivative(part.nodes, t, h))
                rigid.append(None)
            owner += [k] * (int(body.max()) + 1)
        return Shape(concatenate(surfaces), np.concatenate(velocities), np.array(owner), tuple(rigid))

    def sample(self, samples: int = 32, workers: int | None = None, cache_dir: str | Path | None = None,
               progress: bool = False) -> SampledSwimmer:
        """Solve the towed problem on K = ``samples`` equispaced shapes of one period.

        workers : processes for the towed solves (default: one per core
            this process may use, each single-threaded; measured 1.25x
            faster than one process with two threads on two cores; 1 solves
            in this process with all threads).
        cache_dir : if given, each distinct shape's resistance and tractions
            are stored there (``<hash>.npz``) and reused by later runs: an
            interrupted run resumes without recomputing.
        progress : print a progress bar to stderr.
        """
        if samples < 4:
            raise ValueError(f"samples must be at least 4, got {samples}")
        start = time.perf_counter()
        times = self.period * np.arange(samples) / samples
        shapes = [self.shape(float(t)) for t in times]
        keys = [_geometry_key(s.surface) for s in shapes]
        distinct = list(dict.fromkeys(keys))
        first_of = {k: keys.index(k) for k in distinct}
        solutions = _solve_shapes({k: shapes[first_of[k]].surface for k in distinct}, self.viscosity,
                                  workers, cache_dir, progress)
        mass = [mass_properties(s.surface, self.density) for s in shapes]
        motion = [_surface_motion(s) for s in shapes]
        thrust = np.array([_thrust(self, m, float(t), solutions[k][1]) for m, t, k in zip(motion, times, keys)])
        resistance = np.array([solutions[k][0] for k in keys])
        centroid = np.array([m.centroid for m in mass])
        inertia = np.array([m.inertia for m in mass])
        internal = np.array([_internal_momentum(self, s, mo, m) for s, mo, m in zip(shapes, motion, mass)])
        e = np.eye(6)[:, self.free]
        total_mass = mass[0].mass
        period_samples = PeriodSamples(self.period, resistance, thrust, total_mass, centroid, inertia,
                                       internal, e, self.gravity)
        volumes = np.array([m.volume for m in mass])
        volume_change = float(np.abs(volumes / volumes[0] - 1).max())
        if volume_change > VOLUME_WARNING:
            warnings.warn(f"the swimmer's volume changes by {volume_change:.2e} over the period: the mass "
                          "is taken constant (that of t = 0), so the momentum balance is off by this "
                          "fraction", stacklevel=2)
        records = []
        for i, (t, k) in enumerate(zip(times, keys)):
            info = solutions[k][2]
            solved = first_of[k] == i and info["seconds"] > 0  # False when reused or read from the cache
            records.append(SampleRecord(float(t), shapes[i].surface.n_elements, solved,
                                        info["seconds"] if solved else 0.0,
                                        info["assembly"] if solved else 0.0,
                                        info["solve"] if solved else 0.0, info["asymmetry"]))
        mismatch = _centroid_rate_mismatch(motion, mass, self.period)
        return SampledSwimmer(period_samples, tuple(records), len(distinct), volume_change, mismatch,
                              time.perf_counter() - start)


def _geometry_key(surface: Surface) -> str:
    scale = np.abs(surface.nodes).max() or 1.0
    rounded = np.round(surface.nodes / scale, 11) + 0.0  # + 0.0 folds -0.0 into 0.0
    h = hashlib.sha1(rounded.tobytes())
    h.update(surface.elements.tobytes())
    return h.hexdigest()


def _solve_one(surface: Surface, viscosity: float) -> tuple[np.ndarray, np.ndarray, dict]:
    sol = solve_towed(surface, viscosity=viscosity, center=np.zeros(3))
    d = sol.diagnostics
    return sol.resistance, sol.traction, {"seconds": sol.seconds, "assembly": d.assembly_seconds,
                                          "solve": d.solve_seconds, "asymmetry": d.asymmetry}


def _single_thread_worker() -> None:
    import numba
    numba.set_num_threads(1)


def free_cores() -> int:
    """Cores this process may run on (its CPU affinity)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _solve_shapes(surfaces: dict, viscosity: float, workers: int | None, cache_dir, progress: bool) -> dict:
    out = {}
    todo = {}
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    for key, surface in surfaces.items():
        path = cache / f"{key}-{viscosity:.12g}.npz" if cache is not None else None
        if path is not None and path.exists():
            data = np.load(path)
            out[key] = (data["resistance"], data["traction"],
                        {"seconds": 0.0, "assembly": 0.0, "solve": 0.0, "asymmetry": float(data["asymmetry"])})
        else:
            todo[key] = surface
    workers = free_cores() if workers is None else max(1, int(workers))
    workers = min(workers, len(todo)) if todo else 1
    bar = None
    if progress and todo:
        from tqdm import tqdm
        bar = tqdm(total=len(todo), desc="towed solves", unit="shape", leave=False)

    def store(key, result):
        out[key] = result
        if cache is not None:
            _save(cache / f"{key}-{viscosity:.12g}.npz", result)
        if bar is not None:
            bar.update()

    if workers > 1:
        try:
            _solve_in_processes(todo, viscosity, workers, store)
        except BrokenProcessPool:
            warnings.warn("parallel towed solves failed (a script that starts processes must guard its "
                          "main code with `if __name__ == '__main__':`); solving in this process instead",
                          stacklevel=3)
            workers = 1
    if workers == 1:
        for key, surface in todo.items():
            if key not in out:
                store(key, _solve_one(surface, viscosity))
    if bar is not None:
        bar.close()
    return out


def _solve_in_processes(todo: dict, viscosity: float, workers: int, store) -> None:
    """One single-threaded process per worker (spawned: no inherited thread pools)."""
    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn"),
                                 initializer=_single_thread_worker) as pool:
            futures = {key: pool.submit(_solve_one, surface, viscosity) for key, surface in todo.items()}
            for key, fut in futures.items():
                store(key, fut.result())
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _save(path: Path, result: tuple) -> None:
    """Write atomically, so an interrupted run never leaves a half-written cache entry."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, resistance=result[0], traction=result[1], asymmetry=result[2]["asymmetry"])
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


_RULE = gauss_triangle(8)
_RULE_SHAPE = shape_functions(_RULE.s, _RULE.t)  # (q, 6)


@dataclass(frozen=True)
class _SurfaceMotion:
    """A shape's degree-8 rule samples and its shape velocity (no slip) there, (m, q, 3)."""

    samples: SurfaceSamples
    velocity: np.ndarray


def _surface_motion(shape: Shape) -> _SurfaceMotion:
    velocity = np.einsum("qk,mkd->mqd", _RULE_SHAPE, shape.node_velocity[shape.surface.elements])
    return _SurfaceMotion(sample_surface(shape.surface, _RULE), velocity)


def _thrust(swimmer: Swimmer, motion: _SurfaceMotion, t: float, traction: np.ndarray) -> np.ndarray:
    """``F_d = int T^T u' dS`` with the element-constant tractions ``T`` (N, 3, 6).

    u' is the shape velocity plus each part's tangential slip.
    """
    smp = motion.samples
    u = motion.velocity.copy()
    offset = 0
    for part in swimmer.parts:
        m = len(part.elements)
        if part.slip is not None:
            pts = smp.points[offset:offset + m].reshape(-1, 3)
            nrm = smp.normals[offset:offset + m].reshape(-1, 3)
            slip = np.asarray(part.slip(t, pts, nrm), float)
            slip -= np.einsum("pd,pd->p", slip, nrm)[:, None] * nrm  # tangential by definition
            u[offset:offset + m] += slip.reshape(m, -1, 3)
        offset += m
    integral = np.einsum("mq,mqd->md", smp.weights, u)  # int_E u' dS per element
    return np.einsum("mdc,md->c", traction, integral)


_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0


def _internal_momentum(swimmer: Swimmer, shape: Shape, motion: _SurfaceMotion, mass) -> np.ndarray:
    """H' about the centre of mass: exact for rigid parts, affine interior model for deforming ones.

    Slip moves no mass and is left out.  For a deforming body b the fit
    ``u' ~ a + B (x - x_b)`` (area-weighted least squares over its surface)
    gives ``H'_b = m_b (x_b - x_G) x a + eps_ijk B_kl J_jl``, J its second
    moment about its centroid.
    """
    surface = shape.surface
    h = np.zeros(3)
    for b in range(surface.n_bodies):
        part = shape.part_of_body[b]
        mb = swimmer.density * mass.body_volume[b]
        arm = mass.body_centroid[b] - mass.centroid
        j = mass.body_second_moment[b]
        if shape.rigid_velocity[part] is not None:
            omega, d_dot, d = shape.rigid_velocity[part]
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
        h += mb * np.cross(arm, a) + np.einsum("ijk,kl,jl->i", _LEVI_CIVITA, b_mat, j)
    return h


def _centroid_rate_mismatch(motion: list[_SurfaceMotion], mass: list, period: float) -> float:
    """Spectral derivative of the centroid against Reynolds transport ``(1/V) int x (u'.n) dS``."""
    centroid = np.array([m.centroid for m in mass])
    times = period * np.arange(len(motion)) / len(motion)
    spectral = TrigSeries.from_samples(centroid, period)(times, derivative=1)
    transport = []
    for mo, m in zip(motion, mass):
        smp = mo.samples
        flux = np.einsum("mqd,mqd->mq", mo.velocity, smp.normals) * smp.weights
        transport.append(np.einsum("mq,mqd->d", flux, smp.points) / m.volume)
    transport = np.array(transport)
    scale = np.abs(transport).max()
    return float(np.abs(spectral - transport).max() / scale) if scale > 0 else 0.0
