"""Per-period observables, declared by a model as data.

A periodically forced model declares what to record at the end of each forcing
period. Observables are small frozen dataclasses of a few kinds, so the Python
path evaluates them with numpy on a :class:`PeriodRecord` and a compiled kernel
can evaluate the same definitions inside its loop.

Definitions, over one period of ``S`` steps with states :math:`(q_k, u_k)`,
``k = 0..S`` (``k = 0`` the start of the period):

- :class:`MeanVelocity`: :math:`(q_S - q_0)_i / T` (the robot velocity).
- :class:`GapExtremum`: min or max of :math:`g(q_k)`, ``k = 1..S``.
- :class:`VelocityExtremum`: max of :math:`|u_{k,i}|` (or of :math:`u_{k,i}`), ``k = 1..S``.
- :class:`ImpactCount`: the number of steps in which the contact becomes active
  (it was not active in the step before) and takes a positive normal impulse.

An :class:`Aggregate` combines observables of one unit declared before it
(the smallest gap over several hammers, the total of their impacts, the
largest of their speeds). Per period it is the min, max or sum of its parts'
values of that period, so it is computed from them after the run, on either
path (:meth:`nsdyn.periodic.PreparedScene.run`); a compiled kernel never
sees it. A scene keeps its aggregates apart (``Scene.aggregates``).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from nsdyn.errors import ParameterError

__all__ = [
    "Observable",
    "Extremum",
    "MeanVelocity",
    "GapExtremum",
    "VelocityExtremum",
    "ImpactCount",
    "Aggregation",
    "Aggregate",
    "PeriodRecord",
]


class Extremum(enum.Enum):
    """Which extreme to take."""

    MIN = "min"
    MAX = "max"
    MAX_ABS = "max_abs"


@dataclasses.dataclass(frozen=True)
class PeriodRecord:
    """The states of one period, for evaluating observables on the Python path.

    Attributes
    ----------
    q, u : ndarray, shape (S + 1, n)
        States from the start to the end of the period.
    impulse_normal : ndarray, shape (S, n_contacts)
        Normal impulse of each step [N s].
    active : ndarray of bool, shape (S, n_contacts)
    active_before : ndarray of bool, shape (n_contacts,)
        The active set of the step before the period.
    period : float
        T [s].
    """

    q: np.ndarray
    u: np.ndarray
    impulse_normal: np.ndarray
    active: np.ndarray
    active_before: np.ndarray
    period: float


def _enum(kind: str, field: str, cls: type[enum.Enum], value, name: str) -> enum.Enum:
    """``value`` as a member of ``cls`` (a member, or its value such as ``"min"``), for the
    observable ``name`` of class ``kind``."""
    if type(value) is cls:
        return value
    try:
        return cls(value)
    except ValueError:
        raise ParameterError(
            f"{kind} {name!r}: `{field}` must be one of {[m.value for m in cls]} ({cls.__name__}), "
            f"got {value!r}"
        ) from None


def _names(owner: str, **fields) -> None:
    for field, value in fields.items():
        if not isinstance(value, str) or not value:
            raise ParameterError(f"{owner}: `{field}` must be a non-empty string, got {value!r}")


class Observable:
    """Base class: ``name``, ``unit`` and ``evaluate(scene, record) -> float``."""

    name: str
    unit: str

    def evaluate(self, scene, record: PeriodRecord) -> float:  # pragma: no cover
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class MeanVelocity(Observable):
    """Displacement of a coordinate over the period divided by the period [m/s]."""

    name: str
    coordinate: str
    unit: str = "m/s"
    description: str = ""

    def __post_init__(self) -> None:
        _names("MeanVelocity", name=self.name, coordinate=self.coordinate)

    def evaluate(self, scene, record):
        i = scene.index(self.coordinate)
        return float(record.q[-1, i] - record.q[0, i]) / record.period


@dataclasses.dataclass(frozen=True)
class GapExtremum(Observable):
    """Minimum or maximum of a named gap over the period's step ends [m]."""

    name: str
    gap: str
    which: Extremum = Extremum.MIN
    unit: str = "m"
    description: str = ""

    def __post_init__(self) -> None:
        _names("GapExtremum", name=self.name, gap=self.gap)
        which = _enum("GapExtremum", "which", Extremum, self.which, self.name)
        if which not in (Extremum.MIN, Extremum.MAX):
            raise ParameterError(
                f"GapExtremum {self.name!r}: `which` must be 'min' or 'max', got {self.which!r}"
            )
        object.__setattr__(self, "which", which)

    def evaluate(self, scene, record):
        gap = scene.gaps[self.gap]
        if gap.is_linear:
            values = record.q[1:] @ gap.w0 + gap.b0
        else:
            values = np.array([gap.value(q) for q in record.q[1:]])
        return float(values.min() if self.which is Extremum.MIN else values.max())


@dataclasses.dataclass(frozen=True)
class VelocityExtremum(Observable):
    """Largest velocity (or speed, with ``MAX_ABS``) of a coordinate over the period."""

    name: str
    coordinate: str
    which: Extremum = Extremum.MAX_ABS
    unit: str = "m/s"
    description: str = ""

    def __post_init__(self) -> None:
        _names("VelocityExtremum", name=self.name, coordinate=self.coordinate)
        which = _enum("VelocityExtremum", "which", Extremum, self.which, self.name)
        object.__setattr__(self, "which", which)

    def evaluate(self, scene, record):
        v = record.u[1:, scene.index(self.coordinate)]
        if self.which is Extremum.MAX_ABS:
            return float(np.max(np.abs(v)))
        return float(v.max() if self.which is Extremum.MAX else v.min())


@dataclasses.dataclass(frozen=True)
class ImpactCount(Observable):
    """Number of impacts of a unilateral contact within the period (see the module docstring)."""

    name: str
    contact: str
    unit: str = "1"
    description: str = ""

    def __post_init__(self) -> None:
        _names("ImpactCount", name=self.name, contact=self.contact)

    def evaluate(self, scene, record):
        j = [c.name for c in scene.contacts].index(self.contact)
        act = record.active[:, j]
        before = np.concatenate([[record.active_before[j]], act[:-1]])
        return float(np.count_nonzero(act & ~before & (record.impulse_normal[:, j] > 0)))


class Aggregation(enum.Enum):
    """How an :class:`Aggregate` combines its parts."""

    MIN = "min"
    MAX = "max"
    SUM = "sum"


@dataclasses.dataclass(frozen=True)
class Aggregate(Observable):
    """The min, max or sum, per period, of other observables of the scene (of one unit).

    Attributes
    ----------
    name : str
    parts : tuple of str
        Names of the observables combined, declared before this one.
    how : Aggregation
    unit : str
        The parts' unit (the scene builder checks that they agree).
    description : str
    keep_parts : bool
        False: the parts are evaluated only to be combined, and the results
        of a run leave their columns out (so that scenes with different
        numbers of parts give tables with the same columns).
    """

    name: str
    parts: tuple[str, ...]
    how: Aggregation = Aggregation.MIN
    unit: str = ""
    description: str = ""
    keep_parts: bool = True

    def __post_init__(self) -> None:
        _names("Aggregate", name=self.name)
        owner = f"Aggregate {self.name!r}"
        if isinstance(self.parts, str) or not isinstance(self.parts, (tuple, list)):
            raise ParameterError(f"{owner}: `parts` must be a tuple of observable names, got {self.parts!r}")
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "how", _enum("Aggregate", "how", Aggregation, self.how, self.name))

    def combine(self, columns: tuple[str, ...], values: np.ndarray) -> np.ndarray:
        """This aggregate of the columns ``values[:, columns.index(part)]``.

        Parameters
        ----------
        columns : tuple of str
            The observable in each column of ``values``.
        values : ndarray, shape (rows, len(columns))

        Returns
        -------
        ndarray, shape (rows,)
        """
        cols = values[:, [columns.index(p) for p in self.parts]]
        if self.how is Aggregation.MIN:
            return cols.min(axis=1)
        if self.how is Aggregation.MAX:
            return cols.max(axis=1)
        return cols.sum(axis=1)

    def evaluate(self, scene, record):
        parts = [next(o for o in scene.observables if o.name == p) for p in self.parts]
        row = np.array([[o.evaluate(scene, record) for o in parts]])
        return float(self.combine(self.parts, row)[0])
