"""The compiled form of each kind of scene part, registered in one place.

A kernel is generated from a scene's parts; each kind of part (a force
element class, a gap law, a signal, an observable) has one emitter here,
registered by its class with :func:`register`. The generator
(:mod:`nsdyn.compiled.codegen`) looks the emitter up, and
:func:`nsdyn.compiled.explain` reads the same tables to say which parts have
no compiled form (then the scene runs on the Python path). A new kind of part
gets its compiled form by registering an emitter, nothing else.

An emitter writes source lines through the generator ``gen`` (its ``param``
for a value that goes into the parameter vector, ``fresh`` for a temporary
name, ``dot`` for a sum of products, ``signal`` for a signal's value):

- force element: ``emit(gen, element, L)`` adds to the forces ``h0 .. h{n-1}``
  at the midpoint state ``qm0 ..``, ``u0 ..`` and time ``tM``;
- gap law: ``emit(gen, law, x, L)`` returns the expression of the law at the
  (clipped) gap ``x``;
- signal: ``emit(gen, signal, L)`` returns the expression of its value at ``tM``;
- observable: ``emit(gen, observable, k, init, step, end)`` writes its
  set-up, its per-step update and its value ``values[row, k]`` at the end of a period.

``reasons(element)`` (optional) lists what keeps a registered part from compiling.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from nsdyn.forces import ConstantForce, Damper, GapForce, RationalAttraction, SignalForce, Spring, UserForce
from nsdyn.observables import Extremum, GapExtremum, ImpactCount, MeanVelocity, VelocityExtremum
from nsdyn.signals import Constant, Signal, Sine, SquareWave

__all__ = ["Emitter", "FORCES", "GAP_LAWS", "SIGNALS", "OBSERVABLES", "register", "reasons"]


@dataclasses.dataclass(frozen=True)
class Emitter:
    """The compiled form of one kind of part: the emitter and what keeps an instance from compiling."""

    emit: Callable
    reasons: Callable[[Any], list[str]] | None = None


#: Force element class -> Emitter.
FORCES: dict[type, Emitter] = {}
#: Gap law class -> Emitter.
GAP_LAWS: dict[type, Emitter] = {}
#: Signal class -> Emitter.
SIGNALS: dict[type, Emitter] = {}
#: Observable class -> Emitter.
OBSERVABLES: dict[type, Emitter] = {}


def register(table: dict[type, Emitter], cls: type, reasons: Callable | None = None):
    """Decorator: register the emitter of ``cls`` in ``table`` (one of the tables above)."""

    def deco(emit):
        table[cls] = Emitter(emit, reasons)
        return emit

    return deco


def _lit(value: float) -> str:
    return repr(float(value))


# -- signals ----------------------------------------------------------------------------
def signal_reasons(sig: Signal, owner: str) -> list[str]:
    """Why the terms of ``sig`` do not compile (empty if they do)."""
    return [
        f"{owner}: signal {type(p).__name__} has no compiled form"
        for p in sig.terms()
        if type(p) not in SIGNALS
    ]


#: Earlier signal terms of a step whose result a term takes, at run time, where their arguments
#: are the same number (instead of calling ``sin`` again).
SHARE_LOOKBACK = 8


def _phase_arg(gen, p, L) -> str:
    """``2 pi f tM + phase`` of one signal term, in a new name.

    Frequency and phase are both parameters, whatever their values: a sweep
    through phase 0, or through a phase equal to another signal's, keeps the
    kernel's structure (and so its compiled code).
    """
    x = gen.fresh("x")
    L(f"{x} = {gen.param(2.0 * math.pi * p.frequency)} * tM + {gen.param(p.phase)}")
    return x


def _shared(gen, kind: str, x: str, stem: str, L) -> str:
    """``kind(x)`` (``sin_positive`` or ``math.sin``) in a new name, taken at run time from an
    earlier term of the step where its argument is the same number (the same result, bit for bit)."""
    earlier = gen.signal_cache.setdefault(kind, [])
    expr = f"{kind}({x})"
    for xe, ne in earlier[-SHARE_LOOKBACK:]:
        expr = f"{ne} if {x} == {xe} else ({expr})"
    name = gen.fresh(stem)
    L(f"{name} = {expr}")
    earlier.append((x, name))
    return name


@register(SIGNALS, Constant)
def _constant(gen, p: Constant, L) -> str:
    return "0.0" if p.level == 0.0 else gen.param(p.level)


@register(SIGNALS, SquareWave)
def _square_wave(gen, p: SquareWave, L) -> str:
    if p.amplitude == 0.0:
        return "0.0"
    on = _shared(gen, "sin_positive", _phase_arg(gen, p, L), "on", L)
    amp = _lit(1.0) if p.amplitude == 1.0 else gen.param(p.amplitude)
    return f"({amp} if {on} else 0.0)"


@register(SIGNALS, Sine)
def _sine(gen, p: Sine, L) -> str:
    if p.amplitude == 0.0:
        return "0.0"
    return f"({gen.param(p.amplitude)} * {_shared(gen, 'math.sin', _phase_arg(gen, p, L), 'sn', L)})"


# -- gap laws ---------------------------------------------------------------------------
@register(GAP_LAWS, RationalAttraction)
def _rational(gen, law: RationalAttraction, x: str, L) -> str:
    return f"{gen.param(-law.a)} / ({x} * {x} + {gen.param(law.q1)} * {x} + {gen.param(law.q2)})"


# -- force elements ---------------------------------------------------------------------
def _open_signal(gen, signal, L) -> str | None:
    """Emit a signal's value and open the block of the steps where it is not zero (indented);
    returns its name, or None (and nothing emitted) for a signal that is always zero."""
    s = gen.signal(signal, L)
    if s == "0.0":
        return None
    sv = gen.fresh("s")
    L(f"{sv} = {s}")
    L(f"if {sv} != 0.0:")
    L.indent()
    return sv


def _gap_reasons(element) -> list[str]:
    gap = getattr(element, "gap", None)
    if gap is not None and not gap.is_linear:
        return [f"force {element.name!r} acts on the nonlinear gap {gap.name!r}"]
    return []


@register(FORCES, ConstantForce)
def _constant_force(gen, element, L) -> None:  # summed into the constant part by the generator
    pass


@register(FORCES, SignalForce, reasons=lambda e: signal_reasons(e.signal, f"force {e.name!r}"))
def _signal_force(gen, element: SignalForce, L) -> None:
    if not np.any(element.force):
        return
    sv = _open_signal(gen, element.signal, L)
    if sv is None:
        return
    for j in range(gen.n):
        if element.force[j] != 0.0:
            L(f"h{j} = h{j} + {sv} * {gen.param(element.force[j])}")
    L.dedent()


@register(FORCES, Spring, reasons=_gap_reasons)
def _spring(gen, element: Spring, L) -> None:
    g = gen.gap_value(element.gap, element.name, L)
    sp = gen.fresh("sp")
    rest = "" if element.rest == 0.0 else f" - {gen.param(element.rest)}"
    L(f"{sp} = {gen.param(element.k)} * ({g}{rest})")
    gen.add_along(element.gap.w0, sp, "-", L)


@register(FORCES, Damper, reasons=_gap_reasons)
def _damper(gen, element: Damper, L) -> None:
    if element.c == 0.0:
        return
    d = gen.dot(element.gap.w0, [f"u{j}" for j in range(gen.n)]) or "0.0"
    dc = gen.fresh("dc")
    L(f"{dc} = {gen.param(element.c)} * {d}")
    gen.add_along(element.gap.w0, dc, "-", L)


def _gap_force_reasons(element: GapForce) -> list[str]:
    out = _gap_reasons(element) + signal_reasons(element.signal, f"gap force {element.name!r}")
    if type(element.law) not in GAP_LAWS:
        out.append(f"gap force {element.name!r}: law {type(element.law).__name__} has no compiled form")
    return out


@register(FORCES, GapForce, reasons=_gap_force_reasons)
def _gap_force(gen, element: GapForce, L) -> None:
    law = element.law
    if getattr(law, "a", None) == 0.0:
        return
    sv = _open_signal(gen, element.signal, L)
    if sv is None:
        return
    g = gen.gap_value(element.gap, element.name, L)
    xg = gen.fresh("xg")
    L(f"{xg} = {g} if {g} > 0.0 else 0.0")
    fv = gen.fresh("fm")
    L(f"{fv} = {GAP_LAWS[type(law)].emit(gen, law, xg, L)} * {sv}")
    gen.add_along(element.gap.w0, fv, "+", L)
    L.dedent()


def _user_force_reasons(element: UserForce) -> list[str]:
    from .codegen import Unsupported
    from .user import prepare

    try:
        prepare(element)
    except Unsupported as exc:
        return [str(exc)]
    return []


@register(FORCES, UserForce, reasons=_user_force_reasons)
def _user_force(gen, element: UserForce, L) -> None:
    from .protocol import Fail, fail_lines

    n = gen.n
    key = gen.user_keys[element.name]
    k = gen.scene.forces.index(element)
    for j in range(n):
        L(f"qb[{j}] = qm{j}")
        L(f"ub[{j}] = u{j}")
    fu = gen.fresh("fu")
    L(f"{fu} = {key}(qb, ub, tM)")
    L(f"if {fu}.shape[0] != {n}:")
    L.extend(fail_lines(Fail.USER_SHAPE, time="t", which=str(k), value=f"{fu}.shape[0]"), 1)
    for j in range(n):
        L(f"if not math.isfinite({fu}[{j}]):")
        L.extend(fail_lines(Fail.USER_NONFINITE, time="tM", which=str(k), value=str(j)), 1)
    for j in range(n):
        L(f"h{j} = h{j} + {fu}[{j}]")


# -- observables ------------------------------------------------------------------------
@register(OBSERVABLES, MeanVelocity)
def _mean_velocity(gen, o: MeanVelocity, k, init, step, end) -> None:
    j = gen.scene.coordinates.index(o.coordinate)
    init(f"o{k} = q{j}")
    end(f"values[row, {k}] = (q{j} - o{k}) / period")


@register(OBSERVABLES, GapExtremum)
def _gap_extremum(gen, o: GapExtremum, k, init, step, end) -> None:
    gap = gen.scene.gaps[o.gap]
    mn = o.which is Extremum.MIN
    init(f"o{k} = {'math.inf' if mn else '-math.inf'}")
    d = gen.dot(gap.w0, [f"q{j}" for j in range(gen.n)]) or "0.0"
    if gap.b0 != 0.0:
        d = f"{d} + {gen.param(gap.b0)}"
    step(f"ov = {d}")
    step(f"if ov {'<' if mn else '>'} o{k}:")
    step(f"    o{k} = ov")
    end(f"values[row, {k}] = o{k}")


@register(OBSERVABLES, VelocityExtremum)
def _velocity_extremum(gen, o: VelocityExtremum, k, init, step, end) -> None:
    j = gen.scene.coordinates.index(o.coordinate)
    value, better, start = {
        Extremum.MAX_ABS: (f"abs(u{j})", ">", "-math.inf"),
        Extremum.MAX: (f"u{j}", ">", "-math.inf"),
        Extremum.MIN: (f"u{j}", "<", "math.inf"),
    }[o.which]
    init(f"o{k} = {start}")
    step(f"if {value} {better} o{k}:")
    step(f"    o{k} = {value}")
    end(f"values[row, {k}] = o{k}")


@register(OBSERVABLES, ImpactCount)
def _impact_count(gen, o: ImpactCount, k, init, step, end) -> None:
    j = [c.name for c in gen.scene.contacts].index(o.contact)
    init(f"o{k} = 0")
    step(f"if act{j} and not pa{j} and pn{j} > 0.0:")
    step(f"    o{k} += 1")
    end(f"values[row, {k}] = float(o{k})")


# -- what does not compile --------------------------------------------------------------
def _lookup(table: dict[type, Emitter], part) -> Emitter | None:
    return table.get(type(part))


def reasons(scene) -> list[str]:
    """What of ``scene``'s forces, signals and observables has no compiled form (one line each)."""
    out: list[str] = []
    for c in scene.contacts:
        if c.normal_force is not None:
            out += signal_reasons(c.normal_force, f"normal force of contact {c.name!r}")
    for element in scene.forces:
        emitter = _lookup(FORCES, element)
        if emitter is None:
            out.append(f"force element {element.name!r} ({type(element).__name__}) has no compiled form")
        elif emitter.reasons is not None:
            out += emitter.reasons(element)
    for o in scene.observables:
        if _lookup(OBSERVABLES, o) is None:
            out.append(f"observable {o.name!r} ({type(o).__name__}) has no compiled form")
        elif isinstance(o, GapExtremum) and not scene.gaps[o.gap].is_linear:
            out.append(f"observable {o.name!r} is on a nonlinear gap")
    return out
