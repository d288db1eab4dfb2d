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
- :class:`FunctionForce`: :math:`h \\mathrel{+}= F(g(q), w(q)^\\top u, t)\\, w(q)`, a force
  law along a gap written as a plain function of numbers.

A researcher's own law compiles into the kernels (:mod:`nsdyn.compiled`) when it
is a plain function of floats that numba compiles: :class:`FunctionLaw`
(``F(g, *params)``), :class:`FunctionForce` (``F(g, v, t, *params)``),
:class:`nsdyn.signals.FunctionSignal` (``s(t, *params)``), or any
:class:`GapLaw` subclass whose :meth:`GapLaw.compiled_form` returns such a
function with its parameters. The parameters are numbers [their own units]
passed after the state, so a sweep over them changes the kernel's parameter
vector, not the kernel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from nsdyn.checks import is_number
from nsdyn.errors import ParameterError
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
    "FunctionLaw",
    "FunctionForce",
    "check_function",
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
    """A constant generalized force ``force``, shape (n,) (gravity, a preload).

    ``acts_on`` (bool, shape (n,), optional) marks the coordinates the force is given
    on, whatever its value there (the scene builder sets it from the coordinates
    named): a compiled kernel keeps those entries as parameters, so that a value
    swept through 0 keeps the kernel. None: the nonzero entries.
    """

    name: str
    force: np.ndarray
    acts_on: np.ndarray | None = None

    def add_to(self, h, q, u, t):
        h += self.force

    @property
    def coordinates_acted_on(self):
        return self.force != 0 if self.acts_on is None else self.acts_on


@dataclasses.dataclass(frozen=True)
class SignalForce(ForceElement):
    """A fixed generalized direction ``force``, shape (n,), scaled by a time signal.

    ``acts_on`` as for :class:`ConstantForce`.
    """

    name: str
    force: np.ndarray
    signal: Signal
    acts_on: np.ndarray | None = None

    def add_to(self, h, q, u, t):
        s = self.signal.value(t)
        if s != 0.0:
            h += s * self.force

    @property
    def coordinates_acted_on(self):
        return self.force != 0 if self.acts_on is None else self.acts_on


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


def check_function(owner: str, func, params) -> tuple[float, ...]:
    """Validate a user function and its parameters; returns the parameters as floats.

    Raises
    ------
    ParameterError
        Naming ``owner``, for a ``func`` that is not callable or a parameter that is not a
        finite number.
    """
    if not callable(func):
        raise ParameterError(f"{owner}: `func` must be callable, got {func!r}")
    try:
        values = tuple(params)
    except TypeError:
        raise ParameterError(f"{owner}: `params` must be a sequence of numbers, got {params!r}") from None
    for k, v in enumerate(values):
        number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        if not number or not math.isfinite(v):
            raise ParameterError(f"{owner}: `params[{k}]` must be a finite number, got {v!r}")
    return tuple(float(v) for v in values)


class GapLaw:
    """A force magnitude as a function of a gap [N], positive pushing it open."""

    def value(self, g: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def compiled_form(self) -> tuple[Callable[..., float], tuple[float, ...]] | None:
        """``(func, params)`` with ``value(g) == func(g, *params)``, ``func`` a plain function of
        floats that numba compiles; None (the default) if the law has no compiled form.

        A subclass that returns one runs in the compiled kernels; one that does not runs on
        the Python path (``nsdyn.compiled.explain`` names it).
        """
        return None


@dataclasses.dataclass(frozen=True)
class FunctionLaw(GapLaw):
    """A gap law given as a plain function: :math:`F(g) = ` ``func(g, *params)`` [N].

    Parameters
    ----------
    func : callable
        ``func(g, *params) -> float``: the force [N] at the gap ``g`` [m] (positive opens the
        gap), written with floats and ``math`` so that numba compiles it.
    params : tuple of float
        Its parameters, in the units ``func`` expects.
    """

    func: Callable[..., float]
    params: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", check_function("FunctionLaw", self.func, self.params))

    def value(self, g: float) -> float:
        return float(self.func(g, *self.params))

    def compiled_form(self):
        return self.func, self.params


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

    def __post_init__(self) -> None:
        for name in ("a", "q1", "q2"):
            v = getattr(self, name)
            if not is_number(v) or not math.isfinite(v):
                raise ParameterError(f"`{name}` of RationalAttraction must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        # the denominator g^2 + q1 g + q2 must stay > 0 for every g >= 0
        if self.q2 <= 0 or (self.q1 < 0 and self.q1 * self.q1 >= 4.0 * self.q2):
            raise ParameterError(
                "RationalAttraction: the denominator g^2 + q1 g + q2 vanishes for some gap g >= 0; "
                f"give `q2` > 0 and `q1` > -2 sqrt(q2), got q1 = {self.q1!r}, q2 = {self.q2!r}"
            )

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


@dataclasses.dataclass(frozen=True)
class FunctionForce(ForceElement):
    """A force law along a gap given as a plain function of numbers:

    .. math::

        h \\mathrel{+}= F\\big(g(q),\\; w(q)^\\top u,\\; t\\big)\\, w(q), \\qquad
        F = \\texttt{func}(g, v, t, *\\texttt{params}),

    with the gap ``g`` [m], its rate ``v`` [m/s] and the time ``t`` [s]; ``F`` [N] positive
    pushes the gap open (a nonlinear spring-damper, a contact law with damping, a field that
    switches in time).
    """

    name: str
    gap: Gap
    func: Callable[..., float]
    params: tuple[float, ...] = ()

    def add_to(self, h, q, u, t):
        w = self.gap.jacobian(q)
        h += float(self.func(self.gap.value(q), float(w @ u), t, *self.params)) * w

    @property
    def coordinates_acted_on(self):
        return _gap_mask(self.gap)


def _gap_mask(gap: Gap) -> np.ndarray:
    mask = gap.w0 != 0
    mask[gap.rot_index] = True
    return mask


def _is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
