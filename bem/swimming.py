"""How a swimmer moves: the three solutions of bem/DESIGN.md section 4 from one sampled period.

:func:`swim` samples the stroke (:func:`bem.sampling.sample_period`: one
towed solve per distinct shape) and solves the equations of motion
(:mod:`bem.dynamics`) three ways: the Stokes limit (no inertia), the first
order in Re_p (the slope ``d<U>/dRe_p`` at Re_p = 0), and finite Re_p
integrated to the periodic state.  Net velocities are per period, in lab
components, for a period that starts with the body frame aligned with the
lab frame.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bem import dynamics, results
from bem.failures import NumericalFailure
from bem.sampling import SampledSwimmer, sample_period
from bem.swimmer import Swimmer

if TYPE_CHECKING:
    import pandas


@dataclass(frozen=True)
class SwimResult:
    """Everything :func:`swim` computed.

    re_p : particle Reynolds number of the run.
    net_velocity, net_angular_velocity : (3,) lab net motion per period at ``re_p``
        (finite-Re_p periodic state; the Stokes limit when ``re_p == 0``).
    stokes_net_velocity, stokes_net_angular_velocity : (3,) at Re_p = 0 (zero for a
        reciprocal stroke without gravity).
    net_velocity_per_re_p, net_angular_velocity_per_re_p : (3,) first-order slopes
        (None with gravity, neutrally buoyant or not: a change of Re_p changes rho_p and so the
        weight (rho_p - rho_f) V g at the same order, and the weight tilts the body).
    sampled : the sampled period; stokes, first_order, finite : the dynamics results.
    slope_sampling_error : how far K samples leave the first-order slope from a converged K
        (:func:`slope_sampling_error`); None with gravity (no slope) or below
        :data:`SLOPE_CHECK_SAMPLES` samples.
    length, density, viscosity : the swimmer's reference length a (of Re_p), body density rho_p and
        viscosity mu, in the caller's units.
    seconds : wall time.
    success : every towed solve reached its tolerance and the finite-Re_p run its periodic state.
    message : one sentence: what fell short, or that nothing did.
    stroke : False for a swimmer with no stroke (:attr:`bem.swimmer.Swimmer.has_stroke`): its
        period only sets the time sampling, and ``re_p`` (built on omega) is a label of the density,
        not a Reynolds number; the finite-inertia result is the terminal motion.
    """

    re_p: float
    period: float
    net_velocity: np.ndarray
    net_angular_velocity: np.ndarray
    stokes_net_velocity: np.ndarray
    stokes_net_angular_velocity: np.ndarray
    net_velocity_per_re_p: np.ndarray | None
    net_angular_velocity_per_re_p: np.ndarray | None
    sampled: SampledSwimmer
    stokes: dynamics.MotionResult
    first_order: dynamics.FirstOrderResult | None
    finite: dynamics.MotionResult | None
    seconds: float
    success: bool
    message: str
    length: float
    density: float
    viscosity: float
    stroke: bool = True
    slope_sampling_error: float | None = None

    def __repr__(self) -> str:
        """A few lines: sampling, net motions with units, success, seconds (no arrays)."""
        return results.swim_summary(self)

    def to_dict(self) -> dict:
        """JSON-safe summary, the keys of ``bem swim --json`` (:func:`bem.results.swim_dict`)."""
        return results.swim_dict(self)

    def velocity_at(self, t: float, stokes: bool = False) -> np.ndarray:
        """(6,) ``V = (U_P, Omega)`` of the body frame at time ``t`` (body components; length/time,
        rad/time): the finite-Re_p periodic state, as ``Ux .. Oz`` of :meth:`time_series` (the Stokes
        limit when Re_p = 0), or with ``stokes`` the Stokes limit (``v0``).  Between the samples it is
        their trigonometric interpolant (:class:`bem.dynamics.TrigSeries`), exact at the samples;
        ``t`` in time units, taken modulo the period."""
        motion = self.stokes if stokes or self.finite is None else self.finite
        return dynamics.TrigSeries.from_samples(motion.v, self.period)(float(t) % self.period)

    def time_series(self) -> tuple[tuple[str, ...], np.ndarray]:
        """Column names and table of one period, ``t, Ux .. Oz, v0_Ux .. v0_Oz[, v1_Ux .. v1_Oz]``
        (body frame; :func:`bem.results.swim_time_series`), the columns of ``bem swim --out``."""
        return results.swim_time_series(self)

    def to_dataframe(self) -> pandas.DataFrame:
        """:meth:`time_series` as a pandas table (needs the extra ``dataframe``)."""
        return results.swim_frame(self)


SLOPE_SAMPLING = 1e-2
"""Largest :func:`slope_sampling_error` of a successful swim.  Passing it, every built-in's slope
was within 5.4e-3 of the converged one (K = 48), a K it refuses up to 24 % off (see the function)."""

SLOPE_CHECK_SAMPLES = 6
"""Fewest samples :func:`slope_sampling_error` can judge: below, the two highest harmonics are the
stroke itself."""


def slope_sampling_error(samples: dynamics.PeriodSamples, first: dynamics.FirstOrderResult,
                         length: float) -> float | None:
    """How much the first-order slope depends on the highest harmonics K samples hold: the slope
    again from the sampled data without their two highest harmonics (floor(K/2) and the next;
    R and F_d about the mean of the samples' reference points, then every field low-passed),
    and the largest change of ``(d<U>/dRe_p, a d<Omega>/dRe_p)`` over the largest of them.

    A stroke whose data have content above K/2 harmonics is aliased onto the lower ones; the two
    highest held show how much the slope rests on the edge of the spectrum (one is not enough: a
    stroke of period T/2, as the deforming sphere's, has nothing at odd harmonics).  Measured
    against K = 48 (errors beyond the solver's noise, 1e-10 of the stroke's speed over the slope):
    deforming sphere 1.0 at K = 6 (the slope 24 % off), 4.7e-3 at 8 (5.4e-3 off), 1.5e-3 at 9
    (3.8e-7), 9.1e-4 at 10 (7.4e-4); two spheres 2.2e-4 at 6 (1.6e-6), 2.1e-6 at 8 (2.7e-8);
    scallop 9.5e-3 at 6 (2.7e-5), 2.7e-5 at 8 (1.1e-6).  A slope below 1e-6 of the Stokes-limit
    speed counts as that (a reciprocal stroke's noise is not judged).  None below
    :data:`SLOPE_CHECK_SAMPLES` samples, or if the low-passed data are not a valid period.
    """
    k = samples.n_samples
    if k < SLOPE_CHECK_SAMPLES:
        return None
    centre = np.broadcast_to(samples.reference.mean(axis=0), samples.reference.shape)
    data = samples.about(centre)
    keep = k // 2 - 2
    waves = np.abs(np.fft.fftfreq(k, 1.0 / k))

    def low_passed(values: np.ndarray) -> np.ndarray:
        c = np.fft.fft(values, axis=0)
        c[waves > keep] = 0.0
        return np.fft.ifft(c, axis=0).real

    try:
        data = replace(data, resistance=low_passed(data.resistance), thrust=low_passed(data.thrust),
                       centroid=low_passed(data.centroid), inertia=low_passed(data.inertia),
                       internal_momentum=low_passed(data.internal_momentum))
        coarse = dynamics.first_order(data, first.re_p)
    except (ValueError, NumericalFailure):
        return None
    slope = np.concatenate([first.net_velocity_per_re_p, length * first.net_angular_velocity_per_re_p])
    other = np.concatenate([coarse.net_velocity_per_re_p, length * coarse.net_angular_velocity_per_re_p])
    scale = max(np.abs(slope).max(), 1e-6 * np.abs(first.v0[:, :3]).max())
    if not np.isfinite(scale):
        return float("nan")  # a slope that is not a number is not resolved
    return float(np.abs(other - slope).max() / scale) if scale > 0 else 0.0


PERIODS = 200
"""Default of the most periods the finite-Re_p integration of :func:`swim` may take."""

SOLVER = "recycled"
"""Default towed-solve strategy of :func:`swim` (:data:`bem.sampling.SOLVERS`)."""


def swim(swimmer: Swimmer, samples: int = 32, workers: int | None = None,
         cache_dir: str | Path | None = None, progress: bool = False, periods: int = PERIODS,
         solver: str = SOLVER, executor: Executor | None = None, method: str = "auto") -> SwimResult:
    """Sample one period of ``swimmer`` and solve its motion three ways.

    samples : K equispaced shapes per period (each distinct one a towed solve).
    workers, cache_dir, progress, solver, executor, method : see :func:`bem.sampling.sample_period`.
    periods : most periods the finite-Re_p integration may take to reach the periodic state.
    """
    (result,) = swim_densities(swimmer, [swimmer.density], samples, workers, cache_dir, progress, periods, solver,
                               executor, method)
    return result


def swim_densities(swimmer: Swimmer, densities: Sequence[float], samples: int = 32, workers: int | None = None,
                   cache_dir: str | Path | None = None, progress: bool = False, periods: int = PERIODS,
                   solver: str = SOLVER, executor: Executor | None = None, method: str = "auto") -> list[SwimResult]:
    """:func:`swim` of ``swimmer`` at each of ``densities`` (its ``density`` rho_p, so its Re_p),
    the period sampled once.

    The towed solves do not depend on the density: the period is sampled at the first density
    (at Re_p = 1 if that is 0, as :func:`swim` does), and for each other density the mass, the
    inertia and H' (proportional to rho_p) are scaled to it and the weight less the buoyancy
    is ``(rho_p - rho_f) V``; then the dynamics of each.  The first result is :func:`swim`'s
    own; the others are the same to round-off (the scaled mass properties against those
    integrated at that density), their ``sampled.records`` are marked not solved (0 s, as a
    shape read from the cache) with ``sampled.seconds`` and ``factorizations`` 0, and their
    ``seconds`` are their dynamics alone.  The other arguments are :func:`swim`'s.
    """
    start = time.perf_counter()
    swimmers = [replace(swimmer, density=float(density)) for density in densities]
    if not swimmers:
        raise ValueError("densities is empty: give at least one density")
    first = _inertial_reference(swimmers[0])
    sampled = sample_period(first, samples, workers=workers, cache_dir=cache_dir, progress=progress,
                            solver=solver, executor=executor, method=method)
    results = []
    for i, here in enumerate(swimmers):
        reference = _inertial_reference(here)
        at_density = sampled if i == 0 else _scaled_to(sampled, first, reference)
        results.append(_motion(here, reference, at_density, samples, periods, progress, start))
        start = time.perf_counter()
    return results


def _inertial_reference(swimmer: Swimmer) -> Swimmer:
    """The swimmer :func:`swim` samples: the inertial data (mass, inertia, H') are proportional to the
    density, so a swimmer without any is sampled at Re_p = 1 (the first-order slope exists) and
    scaled back."""
    return swimmer if swimmer.re_p > 0 else swimmer.with_re_p(1.0)


def _scaled_to(sampled: SampledSwimmer, sampled_as: Swimmer, swimmer: Swimmer) -> SampledSwimmer:
    """The period ``sampled`` of ``sampled_as`` with the mass properties of ``swimmer``, which differs from
    it in its density alone (the towed solves marked reused: :func:`swim_densities`)."""
    data = sampled.samples
    scale = swimmer.density / sampled_as.density
    volume = data.mass / sampled_as.density
    data = replace(data, mass=data.mass * scale, inertia=data.inertia * scale,
                   internal_momentum=data.internal_momentum * scale,
                   buoyant_mass=(swimmer.density - swimmer.fluid_density) * volume)
    records = tuple(replace(r, solved=False, seconds=0.0, assembly_seconds=0.0, solve_seconds=0.0, method="cache",
                            iterations=0, residual=float("nan")) for r in sampled.records)
    return replace(sampled, samples=data, records=records, seconds=0.0, factorizations=0)


def _motion(swimmer: Swimmer, reference: Swimmer, sampled: SampledSwimmer, samples: int, periods: int,
            progress: bool, start: float) -> SwimResult:
    """The three solutions of :func:`swim` from the period ``sampled`` of ``reference`` (``swimmer``, or
    it at Re_p = 1: :func:`_inertial_reference`); ``start``: the run's start on the performance counter."""
    re_p = swimmer.re_p
    data = sampled.samples
    if re_p == 0:  # no inertia; the weight less the buoyancy is the swimmer's own, -rho_f V g
        volume = data.mass / reference.density
        data = replace(data, mass=0.0, inertia=0 * data.inertia, internal_momentum=0 * data.internal_momentum,
                       buoyant_mass=-swimmer.fluid_density * volume)
    if progress:  # the phase after the towed solves' bar, which can be long at larger Re_p
        parts = ["the Stokes limit", *(() if np.any(swimmer.gravity) else ("the first order in Re_p",)),
                 *((f"finite Re_p = {re_p:.4g} to its periodic state (at most {periods} periods)",) if re_p > 0
                   else ())]
        print(f"dynamics: {', '.join(parts)} ...", file=sys.stderr, flush=True)
    stokes = dynamics.stokes_limit(data)
    # with gravity there is no slope, neutrally buoyant or not: Re_p moves rho_p, not rho_f, so the
    # weight (rho_p - rho_f) V g changes at the first order too
    first = None if np.any(swimmer.gravity) else dynamics.first_order(sampled.samples, reference.re_p)
    resolution = None if first is None else slope_sampling_error(sampled.samples, first,
                                                                 reference.reference_length)
    finite = dynamics.finite_inertia(data, re_p, periods=periods) if re_p > 0 else None
    final = finite if finite is not None else stokes
    failed = [r for r in sampled.records if not r.success]
    problems = [f"{len(failed)} towed solve(s) failed their checks (first at t = {failed[0].time:.4g}: "
                f"{failed[0].message})"] if failed else []
    problems += [m.message for m in (stokes, finite) if m is not None and not m.success]
    if resolution is not None and not resolution <= SLOPE_SAMPLING:
        problems.append(f"{samples} samples do not resolve the slope: without the sampled data's two highest "
                        f"harmonics it moves by {resolution:.2g} of itself (more than {SLOPE_SAMPLING:g}); use "
                        f"more samples (at least {2 * samples})")
    unchecked = "" if first is None or resolution is not None else (
        "; the slope's sample count not checked (" + (f"fewer than {SLOPE_CHECK_SAMPLES} samples)"
                                                      if samples < SLOPE_CHECK_SAMPLES
                                                      else "its low-passed samples are no valid period)"))
    return SwimResult(
        re_p=re_p, period=swimmer.period,
        net_velocity=final.net_velocity, net_angular_velocity=final.net_angular_velocity,
        stokes_net_velocity=stokes.net_velocity, stokes_net_angular_velocity=stokes.net_angular_velocity,
        net_velocity_per_re_p=None if first is None else first.net_velocity_per_re_p,
        net_angular_velocity_per_re_p=None if first is None else first.net_angular_velocity_per_re_p,
        sampled=sampled, stokes=stokes, first_order=first, finite=finite,
        seconds=time.perf_counter() - start, success=not problems,
        message="; ".join(problems) if problems else "all solves converged" + unchecked,
        length=swimmer.reference_length, density=swimmer.density, viscosity=swimmer.viscosity,
        stroke=swimmer.has_stroke,
        slope_sampling_error=resolution)
