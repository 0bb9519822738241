"""How the numerics report that they fell short (scipy's convention).

Results carry ``success`` (bool) and ``message`` (one sentence).  A solve
that stops short of its tolerance, or whose own diagnostics exceed their
documented limits (:data:`bem.towed.INTERIOR_VELOCITY_LIMIT`,
:data:`bem.towed.ASYMMETRY_LIMIT`), but still returns numbers warns with
:class:`NotConvergedWarning` and sets ``success = False``; a computation
that cannot return numbers at all raises :class:`NumericalFailure`.  The
command line reports either as one line and exits with status 1 (bad input
is status 2).  A problem too large for this machine's memory raises
:class:`ProblemTooLarge` before any work, with the fix (status 2 too).
"""
from __future__ import annotations


class NotConvergedWarning(RuntimeWarning):
    """A solve fell short of its tolerance or of its own checks; its result has ``success = False``."""


class NumericalFailure(RuntimeError):
    """A computation failed and has no result (for example the time integrator gave up)."""


class ProblemTooLarge(MemoryError):
    """The dense problem does not fit in this machine's memory (raised before any work)."""
