"""Typed results of a simulation: the trajectory, its statistics and settings."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from nsdyn.checks import file_path

__all__ = ["Stats", "Trajectory"]


@dataclasses.dataclass
class Stats:
    """Counters of a run.

    Attributes
    ----------
    steps : int
        Time steps taken.
    contact_solves : int
        Steps in which a contact problem was solved (an LCP call).
    solver_iterations : int
        Sum of the solvers' iteration counts.
    failures : int
        Solves that failed (then recovered by a fallback solver or a sign retry).
    fallbacks : int
        Solves finished by the fallback solver.
    max_residual : float
        Largest contact residual accepted (dimensionless).
    """

    steps: int = 0
    contact_solves: int = 0
    solver_iterations: int = 0
    failures: int = 0
    fallbacks: int = 0
    max_residual: float = 0.0

    def merge(self, other: Stats) -> Stats:
        """The sum of two runs' counters."""
        return Stats(
            self.steps + other.steps,
            self.contact_solves + other.contact_solves,
            self.solver_iterations + other.solver_iterations,
            self.failures + other.failures,
            self.fallbacks + other.fallbacks,
            max(self.max_residual, other.max_residual),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """Time series of one run.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Recorded times [s] (the initial time first).
    q : ndarray, shape (K, n)
        Generalized coordinates (SI units of each coordinate).
    u : ndarray, shape (K, n)
        Generalized velocities (SI units of each coordinate per second).
    coordinates : tuple of str
    contacts : tuple of str
        Contact names, the columns of ``impulse_normal`` and friends.
    impulse_normal : ndarray, shape (K - 1, n_contacts) or None
        Normal impulse of each contact in the step ending at ``t[k + 1]`` [N s]
        (0 where inactive); recorded on request.
    impulse_tangent : ndarray, shape (K - 1, n_contacts) or None
        Tangential (friction) impulse [N s].
    active : ndarray of bool, shape (K - 1, n_contacts) or None
        Active set of each step.
    stats : Stats
    settings : dict
        dt [s], solver, model parameters: what produced the run.
    stuck : ndarray of bool, shape (K - 1, n_contacts) or None
        Static friction: the contacts that stuck in each step (their tangential
        impulse strictly inside its bound; they use their static coefficient in
        the next step); recorded with the impulses, for scenes with static friction.
    stuck_end : ndarray of bool, shape (n_contacts,) or None
        Static friction: the stick state after the last step, which a continued
        run takes as ``stuck0`` (None for scenes without static friction).
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    coordinates: tuple[str, ...]
    contacts: tuple[str, ...]
    impulse_normal: np.ndarray | None
    impulse_tangent: np.ndarray | None
    active: np.ndarray | None
    stats: Stats
    settings: dict[str, Any]
    stuck: np.ndarray | None = None
    stuck_end: np.ndarray | None = None

    def coordinate(self, name: str) -> np.ndarray:
        """The time series of coordinate ``name``, shape (K,)."""
        return self.q[:, self._index(name)]

    def velocity(self, name: str) -> np.ndarray:
        """The time series of the velocity of coordinate ``name``, shape (K,)."""
        return self.u[:, self._index(name)]

    def _index(self, name: str) -> int:
        try:
            return self.coordinates.index(name)
        except ValueError:
            from nsdyn.errors import ParameterError

            raise ParameterError(
                f"unknown coordinate {name!r}; coordinates are {list(self.coordinates)}"
            ) from None

    @property
    def header(self) -> list[str]:
        """CSV header: ``t``, the coordinates, then ``u_<name>`` for each velocity."""
        return ["t", *self.coordinates, *(f"u_{c}" for c in self.coordinates)]

    def to_csv(self, path: str | Path) -> Path:
        """Write ``t, q..., u_...`` with a header row; returns the path."""
        path = file_path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = np.column_stack([self.t, self.q, self.u])
        from nsdyn.floattext import write_rows

        with path.open("w", newline="") as fh:
            csv.writer(fh).writerow(self.header)
            write_rows(fh, data)  # repr of each value (no digit lost), in compiled code
        return path

    @property
    def final_state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(t, q, u)`` at the end of the run."""
        return float(self.t[-1]), self.q[-1].copy(), self.u[-1].copy()
