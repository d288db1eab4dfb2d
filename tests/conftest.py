"""Shared test configuration: hypothesis profiles and the shared-data location."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# "ci" is deterministic (derandomized, no example database) and used whenever CI is set.
settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile("dev", max_examples=60, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("NSDYN_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def siconos_dir() -> Path:
    """The Siconos LCP collection in ../shared/data, or a skip where it is absent."""
    path = SHARED / "data" / "siconos-lcp"
    if not path.is_dir():
        pytest.skip(f"the Siconos LCP collection is not at {path} (set NSDYN_SHARED)")
    return path


@pytest.fixture(scope="session")
def models_dir() -> Path:
    """The repository's models/ folder."""
    return REPO / "models"


def _assert_stick_slip_cycle(traj, stuck):
    """The stick-slip oscillator's exact limit cycle (its docstring) in ``traj``, a run of the scene
    ``traj.settings["parameters"]`` describes, with ``stuck`` the states in which it sticks."""
    p, dt = traj.settings["parameters"], traj.settings["dt"]
    v_b, mu_s, mu_k, k, m, g = (p[name] for name in ("v_belt", "mu_s", "mu_k", "k", "m", "g"))
    x = traj.q[:, 0]
    x_s, x_k = mu_s * m * g / k, mu_k * m * g / k
    omega = math.sqrt(k / m)
    A = math.hypot(x_s - x_k, v_b / omega)
    tol = (v_b + omega * A) * dt
    late = traj.t > 1.0  # past the first slip from rest
    assert x[late].max() == pytest.approx(x_k + A, abs=tol)
    assert x[late].min() == pytest.approx(x_k - A, abs=tol)
    edges = np.diff(np.concatenate([[0], stuck.astype(int), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    whole = (traj.t[starts] > 1.0) & (ends < len(stuck))  # runs inside the window, not cut by its end
    durations = (ends - starts)[whole] * dt
    assert durations.size >= 1
    np.testing.assert_allclose(durations, 2 * (x_s - x_k) / v_b, rtol=0, atol=3 * dt)


@pytest.fixture(scope="session")
def stick_slip_cycle():
    """The check of the stick-slip oscillator's exact limit cycle: ``stick_slip_cycle(traj, stuck)``."""
    return _assert_stick_slip_cycle
