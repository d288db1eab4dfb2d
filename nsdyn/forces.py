"""Force elements: where a force acts (a gap or a direction) and how much (a law).

Each element adds its generalized force to ``h(q, u, t)`` [N for translational,
N m for rotational coordinates]. Elements are frozen dataclasses holding arrays,
so a compiled kernel can be generated from exactly the elements a scene has.

- :class:`ConstantForce`: :math:`h \\mathrel{+}= f`.
- :class:`SignalForce`: :math:`h \\mathrel{+}= s(t)\\, f`.
- :class:`Spring`: :math:`h \\mathrel{+}= -k\\,(g(q) - g_0)\\, w(q)`.
- :class:`Damper`: :math:`h \\mathrel{+}= -c\\,(w(q)^\\top u)\\, w(q)`.
- :class:`GapForce`: :math:`h \\mathrel{+}= F(g(q))\\, s(t)\\, w(q)`, with a law
  ``F`` that pushes the gap open when positive.
- :class:`UserForce`: :math:`h \\mathrel{+}= f(q, u, t)`, any Python function.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from nsdyn.geometry import Gap
from nsdyn.signals import Signal

__all__ = [
    "ForceElement",
    "ConstantForce",
    "SignalForce",
    "Spring",
    "Damper",
    "GapLaw",
    "RationalAttraction",
    "GapForce",
    "UserForce",
]


class ForceElement:
    """Base class of force elements."""

    name: str

    def add_to(self, h: np.ndarray, q: np.ndarray, u: np.ndarray, t: float) -> None:
        """Add the element's generalized force at ``(q, u, t)`` to ``h`` in place."""
        raise NotImplementedError  # pragma: no cover

    @property
    def coordinates_acted_on(self) -> np.ndarray:
        """Boolean mask, shape (n,): the coordinates the element can act on."""
        raise NotImplementedError  # pragma: no cover


@dataclasses.dataclass(frozen=True)
class ConstantForce(ForceElement):
    """A constant generalized force ``force``, shape (n,) (gravity, a preload)."""

    name: str
    force: np.ndarray

    def add_to(self, h, q, u, t):
        h += self.force

    @property
    def coordinates_acted_on(self):
        return self.force != 0


@dataclasses.dataclass(frozen=True)
class SignalForce(ForceElement):
    """A fixed generalized direction ``force``, shape (n,), scaled by a time signal."""

    name: str
    force: np.ndarray
    signal: Signal

    def add_to(self, h, q, u, t):
        s = self.signal.value(t)
        if s != 0.0:
            h += s * self.force

    @property
    def coordinates_acted_on(self):
        return self.force != 0


@dataclasses.dataclass(frozen=True)
class Spring(ForceElement):
    """A linear spring along a gap: stiffness ``k`` [N/m], rest gap ``rest`` [m]."""

    name: str
    gap: Gap
    k: float
    rest: float

    def add_to(self, h, q, u, t):
        h -= self.k * (self.gap.value(q) - self.rest) * self.gap.jacobian(q)

    @property
    def coordinates_acted_on(self):
        return _gap_mask(self.gap)


@dataclasses.dataclass(frozen=True)
class Damper(ForceElement):
    """A linear damper along a gap: coefficient ``c`` [N s/m]."""

    name: str
    gap: Gap
    c: float

    def add_to(self, h, q, u, t):
        w = self.gap.jacobian(q)
        h -= self.c * float(w @ u) * w

    @property
    def coordinates_acted_on(self):
        return _gap_mask(self.gap)


class GapLaw:
    """A force magnitude as a function of a gap [N], positive pushing it open."""

    def value(self, g: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class RationalAttraction(GapLaw):
    """Attraction that decays with the gap, evaluated at ``max(g, 0)``:

    .. math::

        F(g) = -\\frac{a}{\\hat g^2 + q_1 \\hat g + q_2}, \\qquad \\hat g = \\max(g, 0)

    Parameters
    ----------
    a : float
        Numerator [N m^2] (for the WRMMA magnet, ``p B^2``).
    q1 : float
        [m].
    q2 : float
        [m^2], > 0 so the denominator never vanishes.
    """

    a: float
    q1: float
    q2: float

    def value(self, g: float) -> float:
        x = g if g > 0.0 else 0.0
        return -self.a / (x * x + self.q1 * x + self.q2)


@dataclasses.dataclass(frozen=True)
class GapForce(ForceElement):
    """A force along a gap with magnitude ``law(g) * signal(t)`` (positive opens the gap)."""

    name: str
    gap: Gap
    law: GapLaw
    signal: Signal

    def add_to(self, h, q, u, t):
        s = self.signal.value(t)
        if s != 0.0:
            h += self.law.value(self.gap.value(q)) * s * self.gap.jacobian(q)

    @property
    def coordinates_acted_on(self):
        return _gap_mask(self.gap)


@dataclasses.dataclass(frozen=True)
class UserForce(ForceElement):
    """A user-supplied generalized force ``func(q, u, t) -> ndarray (n,)``.

    ``acts_on`` is the mask of coordinates it may act on; its result is checked
    for shape and finiteness at every call.
    """

    name: str
    func: Callable[[np.ndarray, np.ndarray, float], np.ndarray]
    acts_on: np.ndarray

    def add_to(self, h, q, u, t):
        f = np.asarray(self.func(q, u, t), dtype=float)
        if f.shape != h.shape:
            raise ValueError(f"user force {self.name!r} returned shape {f.shape}, expected {h.shape}")
        if not np.all(np.isfinite(f)):
            raise ValueError(f"user force {self.name!r} returned a non-finite value {f} at t={t}")
        h += f

    @property
    def coordinates_acted_on(self):
        return self.acts_on


def _gap_mask(gap: Gap) -> np.ndarray:
    mask = gap.w0 != 0
    mask[gap.rot_index] = True
    return mask


def _is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
