"""Every available contact solver gives the same short WRMMA sweep as the reference pivoting solver.

The set-up has both contact kinds at work: the bilateral floor with friction
bounded by the clamping normal force, and hammer impacts (a strong field,
B = 15 mT, so that the hammer hits from the first period on).

Tolerance: a solver accepts a step's impulses when the contact residual is
below its ``tol`` (dimensionless, relative to the step's velocity scale). Over
the 1200 steps of this sweep such per-step deviations add up, and an impact
detected one step apart would change the impact count; so observables must
agree to ``100 tol`` relative to the largest magnitude among the observables
of the same unit (a penetration ``gap_min`` is measured against the gap's
size, not against itself) and impact counts exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsdyn import solvers
from nsdyn.sweep import sweep

REFERENCE = "lemke" if "lemke" in solvers.available() else "enum"
SETUP = dict(
    fixed={"B": 15e-3, "phi": math.pi, "Fc": 1e-4, "beta": 10.0},
    direction="up",
    steps_per_period=200,
    transient_periods=0,
    record_periods=2,
    backend="python",
)
VALUES = [0.95, 1.0, 1.05]


@pytest.fixture(scope="module")
def reference():
    result = sweep("wrmma", "f_ratio", VALUES, solver=REFERENCE, **SETUP)
    assert result["impacts"].sum() >= 3  # the case exercises impacts
    return result


@pytest.mark.parametrize("name", [s for s in solvers.available() if s != REFERENCE])
def test_solver_agrees_with_the_reference(reference, name):
    solver = solvers.get_solver(name)
    tol = solver.options.tol
    result = sweep("wrmma", "f_ratio", VALUES, solver=name, **SETUP)
    np.testing.assert_array_equal(result["impacts"], reference["impacts"])
    for obs in reference.names:
        same_unit = [o for o in reference.names if reference.units[o] == reference.units[obs]]
        scale = max(np.max(np.abs(reference[o])) for o in same_unit)
        np.testing.assert_allclose(result[obs], reference[obs], rtol=0, atol=100 * tol * scale, err_msg=obs)
