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
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bem import dynamics, results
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
        (None with gravity, unless neutrally buoyant: the weight tilts the body at the same order).
    sampled : the sampled period; stokes, first_order, finite : the dynamics results.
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
    stroke: bool = True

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


PERIODS = 200
"""Default of the most periods the finite-Re_p integration of :func:`swim` may take."""

SOLVER = "recycled"
"""Default towed-solve strategy of :func:`swim` (:data:`bem.sampling.SOLVERS`)."""


def swim(swimmer: Swimmer, samples: int = 32, workers: int | None = None,
         cache_dir: str | Path | None = None, progress: bool = False, periods: int = PERIODS,
         solver: str = SOLVER, executor: Executor | None = None) -> SwimResult:
    """Sample one period of ``swimmer`` and solve its motion three ways.

    samples : K equispaced shapes per period (each distinct one a towed solve).
    workers, cache_dir, progress, solver, executor : see :func:`bem.sampling.sample_period`.
    periods : most periods the finite-Re_p integration may take to reach the periodic state.
    """
    start = time.perf_counter()
    re_p = swimmer.re_p
    # The inertial data (mass, inertia, H') are proportional to the density: sample at Re_p = 1
    # when the swimmer has none, so that the first-order slope exists, and scale back.
    reference = swimmer if re_p > 0 else swimmer.with_re_p(1.0)
    sampled = sample_period(reference, samples, workers=workers, cache_dir=cache_dir, progress=progress,
                            solver=solver, executor=executor)
    data = sampled.samples
    if re_p == 0:  # no inertia; the weight less the buoyancy is the swimmer's own, -rho_f V g
        volume = data.mass / reference.density
        data = replace(data, mass=0.0, inertia=0 * data.inertia, internal_momentum=0 * data.internal_momentum,
                       buoyant_mass=-swimmer.fluid_density * volume)
    if progress:  # the phase after the towed solves' bar, which can be long at larger Re_p
        parts = ["the Stokes limit", *(() if data.weighs else ("the first order in Re_p",)),
                 *((f"finite Re_p = {re_p:.4g} to its periodic state (at most {periods} periods)",) if re_p > 0
                   else ())]
        print(f"dynamics: {', '.join(parts)} ...", file=sys.stderr, flush=True)
    stokes = dynamics.stokes_limit(data)
    first = None if data.weighs else dynamics.first_order(replace(sampled.samples, buoyant_mass=data.buoyant_mass),
                                                          reference.re_p)
    finite = dynamics.finite_inertia(data, re_p, periods=periods) if re_p > 0 else None
    final = finite if finite is not None else stokes
    failed = [r for r in sampled.records if not r.success]
    problems = [f"{len(failed)} towed solve(s) failed their checks (first at t = {failed[0].time:.4g}: "
                f"{failed[0].message})"] if failed else []
    problems += [m.message for m in (stokes, finite) if m is not None and not m.success]
    return SwimResult(
        re_p=re_p, period=swimmer.period,
        net_velocity=final.net_velocity, net_angular_velocity=final.net_angular_velocity,
        stokes_net_velocity=stokes.net_velocity, stokes_net_angular_velocity=stokes.net_angular_velocity,
        net_velocity_per_re_p=None if first is None else first.net_velocity_per_re_p,
        net_angular_velocity_per_re_p=None if first is None else first.net_angular_velocity_per_re_p,
        sampled=sampled, stokes=stokes, first_order=first, finite=finite,
        seconds=time.perf_counter() - start, success=not problems,
        message="; ".join(problems) if problems else "all solves converged", stroke=swimmer.has_stroke)
