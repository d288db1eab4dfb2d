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
name, ``dot`` for a sum of products, ``signal`` for a signal's value, ``var``
and ``vars`` for the name of a coordinate of the state ``q``, ``u``, the midpoint
``qm`` or the forces ``h``: ``qm3`` in a kernel with scalar coordinates,
``qm[3]`` in one with arrays, see :mod:`nsdyn.compiled.codegen`):

- force element: ``emit(gen, element, L)`` adds to the forces ``gen.var("h", j)``
  at the midpoint state ``gen.var("qm", j)``, ``gen.var("u", j)`` and time ``tM``;
- gap law: ``emit(gen, law, x, L)`` returns the expression of the law at the
  gap ``x``;
- gap class (:data:`GAPS`, a :class:`GapForm`): the value of a gap at the
  coordinates ``q`` (a list of names), its normal and tangent directions (the
  rows of ``W``) there, the coordinates they involve, and the key of what the
  generated code depends on;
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

from nsdyn.forces import (
    ConstantForce,
    Damper,
    FunctionForce,
    GapForce,
    RationalAttraction,
    SignalForce,
    Spring,
    UserForce,
)
from nsdyn.geometry import DiskDiskGap, Gap
from nsdyn.observables import Extremum, GapExtremum, ImpactCount, MeanVelocity, VelocityExtremum
from nsdyn.signals import Constant, Signal, Sine, SquareWave

__all__ = [
    "Emitter", "GapForm", "CONTACT_GAPS", "FORCES", "GAP_LAWS", "GAPS", "SIGNALS", "OBSERVABLES", "register",
    "reasons", "lookup",
]


@dataclasses.dataclass(frozen=True)
class Emitter:
    """The compiled form of one kind of part: the emitter and what keeps an instance from compiling."""

    emit: Callable
    reasons: Callable[[Any], list[str]] | None = None


@dataclasses.dataclass(frozen=True)
class GapForm:
    """The compiled form of a gap class (see the module docstring).

    ``value(gen, gap, q, L) -> str`` emits ``g(q)`` and returns its name;
    ``direction(gen, gap, q, L, tangent) -> list[str | None]`` emits the normal
    (``tangent`` False, ``gap.jacobian``) or tangent (``gap.tangent_jacobian``)
    direction and returns one expression per coordinate (None: exactly zero);
    ``touches(gap) -> set[int]`` are the coordinates those directions can
    involve; ``key(gap) -> tuple`` is what the generated code depends on.
    """

    value: Callable
    direction: Callable
    touches: Callable
    key: Callable


#: Force element class -> Emitter.
FORCES: dict[type, Emitter] = {}
#: Gap law class -> Emitter.
GAP_LAWS: dict[type, Emitter] = {}
#: Signal class -> Emitter.
SIGNALS: dict[type, Emitter] = {}
#: Observable class -> Emitter.
OBSERVABLES: dict[type, Emitter] = {}
#: Gap class -> GapForm (by exact class: a subclass computes its own way).
GAPS: dict[type, GapForm] = {}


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
    out = []
    for p in sig.terms():
        emitter = lookup(SIGNALS, p)
        if emitter is None:
            out.append(f"{owner}: signal {type(p).__name__} has no compiled form")
        elif emitter.reasons is not None:
            out += [f"{owner}: {r}" for r in emitter.reasons(p)]
    return out


# -- a researcher's own laws: plain functions of numbers -----------------------------------
def _user_function(gen, part, n_state: int, owner: str) -> tuple[str, list[str]]:
    """The kernel's name of ``part``'s compiled function and its parameters (in ``P``)."""
    from .user import prepare_function

    func, params = part.compiled_form()
    key = prepare_function(func, n_state + len(params), owner)
    gen.user_functions[key] = owner
    return key, [gen.param(p) for p in params]


def _function_reasons(n_state: int, what: str, owner: Callable[[Any], str] | None = None):
    """The ``reasons`` of a part with a compiled function: what numba says against it.

    ``owner(part)`` names the part (default: ``what`` and its class).
    """

    def reasons(part) -> list[str]:
        from .codegen import Unsupported
        from .user import prepare_function

        func, params = part.compiled_form()
        name = owner(part) if owner is not None else f"{what} {type(part).__name__}"
        try:
            prepare_function(func, n_state + len(params), name)
        except Unsupported as exc:
            return [str(exc)]
        return []

    return reasons


def _function_signal(gen, p: Signal, L) -> str:
    key, params = _user_function(gen, p, 1, f"signal {type(p).__name__}")
    return f"{key}({', '.join(['tM', *params])})"


def _function_law(gen, law, x: str, L) -> str:
    key, params = _user_function(gen, law, 1, f"gap law {type(law).__name__}")
    return f"{key}({', '.join([x, *params])})"


#: The emitters of parts that bring their own compiled function (``compiled_form``), by table.
_FUNCTION_EMITTERS: dict[int, Emitter] = {}


def lookup(table: dict[type, Emitter], part) -> Emitter | None:
    """The emitter of ``part`` in ``table``: by its class, else (a signal or a gap law whose
    ``compiled_form()`` gives a function) the emitter that calls that function; None if neither."""
    emitter = table.get(type(part))
    if emitter is not None:
        return emitter
    form = getattr(part, "compiled_form", None)
    if id(table) in _FUNCTION_EMITTERS and callable(form) and form() is not None:
        return _FUNCTION_EMITTERS[id(table)]
    return None


#: Earlier signal terms of a step whose result a term takes, at run time, where their arguments
#: are the same number (instead of calling ``sin`` again).
SHARE_LOOKBACK = 8


def _phase(gen, p) -> tuple[str, str]:
    """The parameters ``2 pi f`` and ``phase`` of one signal term.

    Frequency and phase are both parameters, whatever their values: a sweep
    through phase 0, or through a phase equal to another signal's, keeps the
    kernel's structure (and so its compiled code).
    """
    return gen.param(2.0 * math.pi * p.frequency), gen.param(p.phase)


def _phase_arg(gen, w: str, phase: str, L) -> str:
    """``2 pi f tM + phase`` of one signal term (its :func:`_phase` parameters), in a new name."""
    x = gen.fresh("x")
    L(f"{x} = {w} * tM + {phase}")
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
    return gen.param(p.level)


@register(SIGNALS, SquareWave)
def _square_wave(gen, p: SquareWave, L) -> str:
    # evaluated at the steps where it may switch: from the step numbered ``until`` on, its
    # argument is computed and the sign taken, and ``until`` moved past the steps that give
    # the same sign for certain (runtime.sin_positive_steps; each period's first step starts
    # afresh); the others keep the last sign, the very bit that ``sin_positive`` would give
    on, until, growth = gen.fresh("on"), gen.fresh("until"), gen.fresh("growth")
    w, phase = _phase(gen, p)
    gen.signal_state.append((on, until, f"{growth} = {w} * dt"))
    L(f"if n_steps >= {until}:")
    L.indent()
    x = _phase_arg(gen, w, phase, L)
    L(f"{on} = sin_positive({x})")
    L(f"{until} = n_steps + 1 + sin_positive_steps({x}, {phase}, {growth}, t0)")
    L.dedent()
    # a unit square wave (a switch, as a magnet's) is 1 or 0: what it scales needs no product;
    # every other amplitude, 0 too, is a parameter
    amp = _lit(1.0) if p.amplitude == 1.0 else gen.param(p.amplitude)
    return f"({amp} if {on} else 0.0)"


@register(SIGNALS, Sine)
def _sine(gen, p: Sine, L) -> str:
    amp = gen.param(p.amplitude)  # (the parameters in the order of the terms' text)
    return f"({amp} * {_shared(gen, 'math.sin', _phase_arg(gen, *_phase(gen, p), L), 'sn', L)})"


# -- gaps -------------------------------------------------------------------------------
def _const(gen, value: float) -> str:
    """A value known when the kernel is generated: a literal for 0 and +-1, else a parameter."""
    value = float(value)
    return _lit(value) if value in (0.0, 1.0, -1.0) else gen.param(value)


def _point_gap_value(gen, gap: Gap, q: list[str], L) -> str:
    # Gap.value: (w0 . q + b0) + the rotation terms, in order
    parts = [gen.dot(gap.w0, q)]
    if gap.b0 != 0.0:
        parts.append(gen.param(gap.b0))
    nx, ny = (_const(gen, v) for v in gap.normal)
    for idx, r in zip(gap.rot_index, gap.rot_vec, strict=True):
        parts.append(f"rotation_term({q[idx]}, {_const(gen, r[0])}, {_const(gen, r[1])}, {nx}, {ny})")
    parts = [p for p in parts if p is not None] or ["0.0"]
    g = gen.fresh("g")
    L(f"{g} = {' + '.join(parts)}")
    return g


def _point_gap_direction(gen, gap: Gap, q: list[str], L, tangent: bool) -> list[str | None]:
    # Gap._turning: w0 plus, at each rotation term's angle, its slope along the direction
    w0 = gap.tangent_w0 if tangent else gap.w0
    d = gap.tangent if tangent else gap.normal
    dx, dy = (_const(gen, v) for v in d)
    out: list[str | None] = [None if v == 0.0 else _const(gen, v) for v in w0]
    for idx, r in zip(gap.rot_index, gap.rot_vec, strict=True):
        slope = f"rotation_slope({q[idx]}, {_const(gen, r[0])}, {_const(gen, r[1])}, {dx}, {dy})"
        out[idx] = slope if out[idx] is None else f"{out[idx]} + {slope}"
    for j, e in enumerate(out):
        if e is not None and "(" in e:
            name = gen.fresh("wt" if tangent else "wn")
            L(f"{name} = {e}")
            out[j] = name
    return out


def _point_gap_touches(gap: Gap) -> set[int]:
    return {int(j) for j in np.nonzero(gap.w0)[0]} | {int(j) for j in np.nonzero(gap.tangent_w0)[0]} | {
        int(j) for j in gap.rot_index
    }


def _point_gap_key(gap: Gap) -> tuple:
    return ("point", gap.rot_index.tobytes(), gap.rot_vec.tobytes(), gap.normal.tobytes(),
            gap.tangent.tobytes())  # fmt: skip


GAPS[Gap] = GapForm(_point_gap_value, _point_gap_direction, _point_gap_touches, _point_gap_key)


def _centre_line(gen, gap: DiskDiskGap, q: list[str], L) -> tuple[str, str, str]:
    """Emit :func:`nsdyn.kinematics.centre_line` of the two centres; ``(nx, ny, d)`` names.

    Coincident centres stop the kernel (the Python path raises there too).
    """
    from .protocol import Fail, fail_lines

    xy = []
    for k in range(2):
        for axis in range(2):
            i = gap.centre_index[k, axis]
            xy.append(q[i] if i >= 0 else _lit(gap.centre_fixed[k, axis]))
    nx, ny, d = gen.fresh("cnx"), gen.fresh("cny"), gen.fresh("cd")
    L(f"{nx}, {ny}, {d} = centre_line({', '.join(xy)})")
    L(f"if {d} == 0.0:")
    L.extend(fail_lines(Fail.COINCIDENT_CENTRES, time="t"), 1)
    return nx, ny, d


def _disk_gap_value(gen, gap: DiskDiskGap, q: list[str], L) -> str:
    _, _, d = _centre_line(gen, gap, q, L)
    g = gen.fresh("g")
    L(f"{g} = {d} - {gen.param(float(gap.radii[0] + gap.radii[1]))}")
    return g


def _disk_gap_direction(gen, gap: DiskDiskGap, q: list[str], L, tangent: bool) -> list[str | None]:
    # DiskDiskGap._direction: -v at centre a, +v at centre b (v = n or t = (ny, -nx)), the radii
    # at the angles along t
    nx, ny, _ = _centre_line(gen, gap, q, L)
    comps = ((ny, False), (nx, True)) if tangent else ((nx, False), (ny, False))  # (name, negated)
    out: list[str | None] = [None] * len(q)
    for k, flip in ((0, True), (1, False)):
        for axis in range(2):
            i = gap.centre_index[k, axis]
            if i >= 0:
                name, neg = comps[axis]
                out[i] = f"(-{name})" if neg != flip else name
        j = gap.angle_index[k]
        if tangent and j >= 0:
            out[j] = _const(gen, gap.radii[k])
    return out


def _disk_gap_touches(gap: DiskDiskGap) -> set[int]:
    return {int(i) for i in gap.centre_index.ravel() if i >= 0} | {int(j) for j in gap.angle_index if j >= 0}


def _disk_gap_key(gap: DiskDiskGap) -> tuple:
    return ("disks", gap.centre_index.tobytes(), gap.centre_fixed.tobytes(), gap.angle_index.tobytes(),
            gap.radii.tobytes())  # fmt: skip


GAPS[DiskDiskGap] = GapForm(_disk_gap_value, _disk_gap_direction, _disk_gap_touches, _disk_gap_key)


#: The gap classes a contact's gap may have beyond the linear ones: the kernels' turning contacts
#: hold such gaps as data and evaluate them in loops (:meth:`nsdyn.compiled.codegen._Gen._turning_contacts`);
#: a class of :data:`GAPS` outside them compiles in forces and observables only.
CONTACT_GAPS = (Gap, DiskDiskGap)


def gap_reasons(gap, owner: str, contact: bool = False) -> list[str]:
    """Why ``gap`` has no compiled form (empty if it has); of a ``contact``'s gap, also a nonlinear
    gap of a class outside :data:`CONTACT_GAPS`."""
    if type(gap) in GAPS and not (contact and not gap.is_linear and type(gap) not in CONTACT_GAPS):
        return []
    return [f"{owner}: gap {gap.name!r} ({type(gap).__name__}) has no compiled form"]


# -- gap laws ---------------------------------------------------------------------------
@register(GAP_LAWS, RationalAttraction)
def _rational(gen, law: RationalAttraction, g: str, L) -> str:
    # RationalAttraction.value: the law at max(g, 0)
    x = gen.fresh("xg")
    L(f"{x} = {g} if {g} > 0.0 else 0.0")
    return f"{gen.param(-law.a)} / ({x} * {x} + {gen.param(law.q1)} * {x} + {gen.param(law.q2)})"


_FUNCTION_EMITTERS[id(SIGNALS)] = Emitter(_function_signal, _function_reasons(1, "signal"))
_FUNCTION_EMITTERS[id(GAP_LAWS)] = Emitter(_function_law, _function_reasons(1, "gap law"))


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
    return [] if gap is None else gap_reasons(gap, f"force {element.name!r}")


@register(FORCES, ConstantForce)
def _constant_force(gen, element, L) -> None:  # summed into the constant part by the generator
    pass


@register(FORCES, SignalForce, reasons=lambda e: signal_reasons(e.signal, f"force {e.name!r}"))
def _signal_force(gen, element: SignalForce, L) -> None:
    # the entries of the coordinates it is given on are parameters, whatever their values
    named = element.coordinates_acted_on
    if not np.any(named):
        return
    sv = _open_signal(gen, element.signal, L)
    if sv is None:
        return
    if gen.dense(named):
        blk = gen.param_block(element.force)
        gen.loop(L, [f"h[j_a] = h[j_a] + {sv} * {blk}[j_a]"])
    else:
        for j in range(gen.n):
            if named[j]:
                h = gen.var("h", j)
                L(f"{h} = {h} + {sv} * {gen.param(element.force[j])}")
    L.dedent()


@register(FORCES, Spring, reasons=_gap_reasons)
def _spring(gen, element: Spring, L) -> None:
    g = gen.gap_value(element.gap, element.name, L)
    sp = gen.fresh("sp")
    L(f"{sp} = {gen.param(element.k)} * ({g} - {gen.param(element.rest)})")
    gen.add_along_gap(element.gap, sp, "-", L)


@register(FORCES, Damper, reasons=_gap_reasons)
def _damper(gen, element: Damper, L) -> None:
    gap = element.gap
    uv = gen.vars("u")
    if gap.is_linear:
        d = gen.dot(gap.w0, uv) or "0.0"
    else:  # Damper.add_to: w(q) . u along w(q)
        w = gen.gap_direction(gap, L)
        d = " + ".join(f"{e} * {uv[j]}" for j, e in enumerate(w) if e is not None) or "0.0"
    dc = gen.fresh("dc")
    L(f"{dc} = {gen.param(element.c)} * {d}" if gap.is_linear else f"{dc} = {gen.param(element.c)} * ({d})")
    gen.add_along_gap(gap, dc, "-", L)


def _gap_force_reasons(element: GapForce) -> list[str]:
    out = _gap_reasons(element) + signal_reasons(element.signal, f"gap force {element.name!r}")
    emitter = lookup(GAP_LAWS, element.law)
    if emitter is None:
        out.append(
            f"gap force {element.name!r}: law {type(element.law).__name__} has no compiled form "
            "(give it a compiled_form(), or write it as a FunctionLaw)"
        )
    elif emitter.reasons is not None:
        out += [f"gap force {element.name!r}: {r}" for r in emitter.reasons(element.law)]
    return out


def _function_force_reasons(element: FunctionForce) -> list[str]:
    numba_says = _function_reasons(3, "function force", lambda f: f"function force {f.element.name!r}")
    return _gap_reasons(element) + numba_says(_FunctionForm(element))


@dataclasses.dataclass(frozen=True)
class _FunctionForm:
    """A function force seen as a part with a compiled form (its function and parameters)."""

    element: FunctionForce

    def compiled_form(self):
        return self.element.func, self.element.params


@register(FORCES, FunctionForce, reasons=_function_force_reasons)
def _function_force(gen, element: FunctionForce, L) -> None:
    # FunctionForce.add_to: F(g, w . u, t) along w
    gap = element.gap
    g = gen.gap_value(gap, element.name, L)
    w = gen.gap_direction(gap, L)
    uv = gen.vars("u")
    v = " + ".join(f"{e} * {uv[j]}" if e != "1.0" else uv[j] for j, e in enumerate(w) if e is not None)
    key, params = _user_function(gen, _FunctionForm(element), 3, f"function force {element.name!r}")
    fv = gen.fresh("ff")
    L(f"{fv} = {key}({', '.join([g, v or '0.0', 'tM', *params])})")
    gen.add_along_gap(gap, fv, "+", L)


@register(FORCES, GapForce, reasons=_gap_force_reasons)
def _gap_force(gen, element: GapForce, L) -> None:
    law = element.law
    sv = _open_signal(gen, element.signal, L)
    if sv is None:
        return
    g = gen.gap_value(element.gap, element.name, L)
    value = lookup(GAP_LAWS, law).emit(gen, law, g, L)
    fv = gen.fresh("fm")
    L(f"{fv} = {value} * {sv}")
    gen.add_along_gap(element.gap, fv, "+", L)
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
    fu = gen.fresh("fu")
    if gen.arrays:  # (copies: the function may write into its arguments)
        gen.loop(L, ["qb[j_a] = qm[j_a]", "ub[j_a] = us[j_a]"])
    for j in () if gen.arrays else range(n):
        L(f"qb[{j}] = qm{j}")
        L(f"ub[{j}] = u{j}")
    L(f"{fu} = {key}(qb, ub, tM)")
    L(f"if {fu}.shape[0] != {n}:")
    L.extend(fail_lines(Fail.USER_SHAPE, time="t", which=str(k), value=f"{fu}.shape[0]"), 1)
    if gen.arrays:
        nonfinite = fail_lines(Fail.USER_NONFINITE, time="t", which=str(k), value="j_a")
        gen.loop(L, [f"if not math.isfinite({fu}[j_a]):", *("    " + line for line in nonfinite)])
        gen.loop(L, [f"h[j_a] = h[j_a] + {fu}[j_a]"])
        return
    for j in range(n):
        L(f"if not math.isfinite({fu}[{j}]):")
        L.extend(fail_lines(Fail.USER_NONFINITE, time="t", which=str(k), value=str(j)), 1)
    for j in range(n):
        L(f"h{j} = h{j} + {fu}[{j}]")


# -- observables ------------------------------------------------------------------------
@register(OBSERVABLES, MeanVelocity)
def _mean_velocity(gen, o: MeanVelocity, k, init, step, end) -> None:
    j = gen.scene.coordinates.index(o.coordinate)
    init(f"o{k} = {gen.var('q', j)}")
    end(f"values[row, {k}] = ({gen.var('q', j)} - o{k}) / period")


@register(OBSERVABLES, GapExtremum)
def _gap_extremum(gen, o: GapExtremum, k, init, step, end) -> None:
    gap = gen.scene.gaps[o.gap]
    mn = o.which is Extremum.MIN
    init(f"o{k} = {'math.inf' if mn else '-math.inf'}")
    q = gen.vars("q")
    if gap.is_linear:
        d = gen.dot(gap.w0, q) or "0.0"
        if gap.b0 != 0.0:
            d = f"{d} + {gen.param(gap.b0)}"
    else:
        d = gen.gap_value(gap, o.name, step, q)
    step(f"ov = {d}")
    step(f"if ov {'<' if mn else '>'} o{k}:")
    step(f"    o{k} = ov")
    end(f"values[row, {k}] = o{k}")


@register(OBSERVABLES, VelocityExtremum)
def _velocity_extremum(gen, o: VelocityExtremum, k, init, step, end) -> None:
    u = gen.var("u", gen.scene.coordinates.index(o.coordinate))
    value, better, start = {
        Extremum.MAX_ABS: (f"abs({u})", ">", "-math.inf"),
        Extremum.MAX: (u, ">", "-math.inf"),
        Extremum.MIN: (u, "<", "math.inf"),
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
def reasons(scene) -> list[str]:
    """What of ``scene``'s forces, signals and observables has no compiled form (one line each)."""
    out: list[str] = []
    for c in scene.contacts:
        out += gap_reasons(c.gap, f"contact {c.name!r}", contact=True)
        if c.normal_force is not None:
            out += signal_reasons(c.normal_force, f"normal force of contact {c.name!r}")
    for element in scene.forces:
        emitter = lookup(FORCES, element)
        if emitter is None:
            out.append(f"force element {element.name!r} ({type(element).__name__}) has no compiled form")
        elif emitter.reasons is not None:
            out += emitter.reasons(element)
    for o in scene.observables:
        if lookup(OBSERVABLES, o) is None:
            out.append(f"observable {o.name!r} ({type(o).__name__}) has no compiled form")
        elif isinstance(o, GapExtremum):
            out += gap_reasons(scene.gaps[o.gap], f"observable {o.name!r}")
    return out
