"""Time signals: scalar functions of time that scale forces or give normal forces.

A signal is data (frozen dataclass) with a :meth:`Signal.value` method, so that
a compiled kernel can generate the same expression from its fields. Signals add
up: ``Constant(a) + SquareWave(...)`` is a :class:`SignalSum`.

.. math::

    \\text{SquareWave}(t) = a_0 + a \\, [\\sin(2\\pi f t + \\varphi) > 0], \\qquad
    \\text{Sine}(t) = a_0 + a \\sin(2\\pi f t + \\varphi)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from nsdyn.errors import ParameterError

__all__ = ["Signal", "Constant", "SquareWave", "Sine", "SignalSum", "FunctionSignal", "as_signal"]


def _finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"`{name}` of {owner} must be a finite number, got {value!r}")


class Signal:
    """Base class of time signals (unit of the value: that of the quantity scaled)."""

    def value(self, t: float) -> float:  # pragma: no cover - abstract
        """The signal at time ``t`` [s]."""
        raise NotImplementedError

    def __call__(self, t: float) -> float:
        return self.value(t)

    def terms(self) -> tuple[Signal, ...]:
        """The additive terms of the signal (itself, for a single signal)."""
        return (self,)

    def __add__(self, other: Signal | float) -> SignalSum:
        return SignalSum(self.terms() + as_signal(other).terms())

    __radd__ = __add__

    @property
    def is_constant(self) -> bool:
        """True if the signal does not depend on time."""
        return False

    def bounds(self) -> tuple[float, float] | None:
        """``(least, largest)``: the extreme values the signal takes over all times, where its
        fields give them (the unit of the value); None (the default) where they are not known
        without evaluating the signal (a :class:`FunctionSignal`, a sum of several signals that
        vary). A model's checks read them (a given normal force must be >= 0)."""
        return None

    def compiled_form(self) -> tuple[Callable[..., float], tuple[float, ...]] | None:
        """``(func, params)`` with ``value(t) == func(t, *params)``, ``func`` a plain function of
        floats that numba compiles; None (the default) if the signal has no compiled form of
        its own (the signals of nsdyn have emitters in :mod:`nsdyn.compiled.emitters`)."""
        return None


@dataclasses.dataclass(frozen=True)
class Constant(Signal):
    """A constant value: ``level`` at every time (in the unit of the quantity it scales)."""

    level: float

    def __post_init__(self) -> None:
        _finite("Constant", level=self.level)

    def value(self, t: float) -> float:
        return self.level

    @property
    def is_constant(self) -> bool:
        return True

    def bounds(self) -> tuple[float, float]:
        return (self.level, self.level)


@dataclasses.dataclass(frozen=True)
class SquareWave(Signal):
    """On/off square wave: ``amplitude`` while ``sin(2 pi f t + phase) > 0``, else 0.

    Parameters
    ----------
    amplitude : float
        Value while on (unit of the scaled quantity).
    frequency : float
        f [Hz], > 0.
    phase : float
        Phase lead [rad].
    """

    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        _finite("SquareWave", amplitude=self.amplitude, frequency=self.frequency, phase=self.phase)
        if self.frequency <= 0:
            raise ParameterError(f"`frequency` of SquareWave must be > 0, got {self.frequency}")

    def value(self, t: float) -> float:
        return self.amplitude if math.sin(2.0 * math.pi * self.frequency * t + self.phase) > 0.0 else 0.0

    @property
    def is_constant(self) -> bool:
        return self.amplitude == 0.0

    def bounds(self) -> tuple[float, float]:
        return (min(0.0, self.amplitude), max(0.0, self.amplitude))  # on half of each period, off the other


@dataclasses.dataclass(frozen=True)
class Sine(Signal):
    """``amplitude * sin(2 pi f t + phase)``.

    Parameters
    ----------
    amplitude : float
        Peak value (unit of the scaled quantity).
    frequency : float
        f [Hz], > 0.
    phase : float
        Phase lead [rad].
    """

    amplitude: float
    frequency: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        _finite("Sine", amplitude=self.amplitude, frequency=self.frequency, phase=self.phase)
        if self.frequency <= 0:
            raise ParameterError(f"`frequency` of Sine must be > 0, got {self.frequency}")

    def value(self, t: float) -> float:
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)

    @property
    def is_constant(self) -> bool:
        return self.amplitude == 0.0

    def bounds(self) -> tuple[float, float]:
        return (-abs(self.amplitude), abs(self.amplitude))


@dataclasses.dataclass(frozen=True)
class SignalSum(Signal):
    """A sum of signals."""

    parts: tuple[Signal, ...]

    def value(self, t: float) -> float:
        return sum(p.value(t) for p in self.parts)

    def terms(self) -> tuple[Signal, ...]:
        return self.parts

    @property
    def is_constant(self) -> bool:
        return all(p.is_constant for p in self.parts)

    def bounds(self) -> tuple[float, float] | None:
        """The sum of the terms' bounds when at most one term varies; None otherwise (the
        extremes of several varying terms need not come at the same time)."""
        if sum(not p.is_constant for p in self.parts) > 1:
            return None
        least = largest = 0.0
        for p in self.parts:
            b = p.bounds()
            if b is None:
                return None
            least, largest = least + b[0], largest + b[1]
        return (least, largest)


@dataclasses.dataclass(frozen=True)
class FunctionSignal(Signal):
    """A signal given as a plain function: ``func(t, *params)`` at time ``t`` [s].

    ``func`` is written with floats and ``math`` so that numba compiles it (then it runs in
    the kernels); ``params`` are numbers in the units it expects.
    """

    func: Callable[..., float]
    params: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        from nsdyn.forces import check_function

        object.__setattr__(self, "params", check_function("FunctionSignal", self.func, self.params))

    def value(self, t: float) -> float:
        return float(self.func(t, *self.params))

    def compiled_form(self):
        return self.func, self.params


def as_signal(value: Signal | float) -> Signal:
    """Wrap a number as a :class:`Constant`; pass a signal through."""
    if isinstance(value, Signal):
        return value
    if isinstance(value, (int, float)):
        return Constant(float(value))
    raise ParameterError(f"expected a Signal or a number, got {value!r}")
