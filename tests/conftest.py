"""Shared test configuration: hypothesis profiles and the shared-data location."""

from __future__ import annotations

import os
from pathlib import Path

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
