"""What `bem validate --quick` and `--full` run: resolutions, sweeps, the scallop's gap and the
expected powers of eps.

``capsule_elements`` is per arm at lambda = 10 and scales with lambda (arm
area).  --full uses 800: lambda = 40 then has 6400 elements (19200
unknowns, LU, measured 27 s per shape); 1200 would pass the LU limit and one
GMRES shape took over 4 min.
"""
from __future__ import annotations

import numpy as np

import meshes

SCALLOP_EPS = 0.1
"""Stroke amplitude of every scallop run (radians)."""
SCALLOP_SMALLEST_THETA0_DEG = 20.0
"""Smallest theta0 of the angle sweep: below it one fixed gap would exceed the arm length
(the arms need ``gap > 2a (1/sin(theta0 - eps) - 1)``, 10.4 a at 15 deg)."""
SCALLOP_GAP = meshes.scallop_gap(np.radians(SCALLOP_SMALLEST_THETA0_DEG) - SCALLOP_EPS, clearance=0.5)
"""The one hinge gap (units of a) of the lambda and theta0 sweeps, and the default of the
built-in scallop (:func:`validation.paper_swimmers.scallop`, ``bem swim --example scallop``):
clearance a/2 between the arms at the smallest half-angle of the theta0 sweep, 20 deg - eps
(8.14 a)."""

PRESETS = {
    "quick": dict(settings=dict(subdivisions=2, samples=16, capsule_elements=600),
                  sweeps={"rigid": {}, "squirmer": dict(re_ps=(0.01, 1.0)),
                          "two-spheres": dict(epss=(0.1, 0.05, 0.025)), "rotator": dict(epss=(0.1, 0.05)),
                          "deforming-sphere": dict(epss=(0.2, 0.1)), "deformed-drag": dict(epss=(0.3, 0.2, 0.1)),
                          "scallop": dict(lams=(10.0, 20.0, 40.0)),
                          "scallop-gap": dict(gaps=(4.0, 6.0, SCALLOP_GAP)),
                          "scallop-angles": dict(theta0s_deg=(20.0, 25.0, 28.52, 32.0, 36.0, 40.0, 45.0, 60.0),
                                                 lams=(10.0, 20.0)),
                          "cylinders": dict(lams=(10.0, 20.0, 40.0))},
                  re_ps=(0.01, 0.1, 1.0, 10.0)),
    "full": dict(settings=dict(subdivisions=3, samples=32, capsule_elements=800),
                 sweeps={"rigid": {}, "squirmer": dict(re_ps=(0.01, 1.0, 10.0)),
                         "two-spheres": dict(epss=(0.2, 0.1, 0.05, 0.025)),
                         "rotator": dict(epss=(0.2, 0.1, 0.05)), "deforming-sphere": dict(epss=(0.3, 0.2, 0.1)),
                         "deformed-drag": dict(epss=(0.3, 0.2, 0.1, 0.05)),
                         "scallop": dict(lams=(10.0, 20.0, 40.0)),
                         "scallop-gap": dict(gaps=(4.0, 5.0, 6.0, 7.0, SCALLOP_GAP)),
                         "scallop-angles": dict(theta0s_deg=(20.0, 22.5, 25.0, 27.0, 28.52, 30.0, 32.0,
                                                             36.0, 40.0, 45.0, 60.0), lams=(10.0, 20.0, 40.0)),
                         "cylinders": dict(lams=(10.0, 20.0, 40.0, 80.0))},
                 re_ps=(0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)),
}
"""Resolutions (:class:`validation.bem_cases.Settings`) and each case's sweep, per level; the
sweeps name every case of :data:`validation.bem_cases.CASES`, in its order (the report's)."""

CASE_NAMES = tuple(PRESETS["quick"]["sweeps"])
"""The validation cases, in report order (read without loading the solver: ``bem validate --help``)."""

EXPECTED_POWER = {"two-spheres": 2.0, "rotator": 3.0, "deforming-sphere": 3.0}
"""Power of eps in d<net>/dRe_p: eq 3.8 (eps^2), eq 4.9 (eps^3), eq 6.18 (eps^3)."""
