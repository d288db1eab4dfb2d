"""The wireless resonant magnetic microactuator (WRMMA) of Nagy et al. (ICRA 2010).

Two nickel blocks of mass ``m`` joined by a gold spring: the **body** sits on
the substrate (a closed floor contact with Coulomb friction ``mu``), the
**hammer** moves above it without friction and can hit the body (Newton
restitution ``eps``). A square-wave magnetic field pulls the blocks together;
an electrostatic clamping square wave, leading by ``phi``, presses the body
onto the floor. The specification, with its decisions, is
``shared/docs/wrmma-model.md``; the documentation page is ``docs/wrmma.md``.

Coordinates ``q = (x1, y1, x2)`` [m], ``M = diag(m, m, m)``. Gaps:

.. math::

    g_{N1} = y_1 - H/2 = 0 \\ (\\text{bilateral}), \\qquad
    g_{N2} = x_2 - x_1 - L \\ge 0 .

Forces ``h = F_n + F_s + F_d + F_m + F_c`` with :math:`\\Delta g = g_{N2} - g_0`,
:math:`\\Delta v = v_2 - v_1`:

.. math::

    F_n &= (0, -\\beta m g, 0), \\qquad
    F_s = (+k \\Delta g, 0, -k \\Delta g) \\ \\text{(restoring)}, \\qquad
    F_d = (+c \\Delta v, 0, -c \\Delta v), \\\\
    F_m &= (+f_m, 0, -f_m), \\quad
    f_m = \\frac{p B^2}{\\hat g^2 + q_1 \\hat g + q_2} [\\sin 2\\pi f t > 0],
    \\quad \\hat g = \\max(g_{N2}, 0), \\\\
    F_c &= (0, -f_c, 0), \\quad f_c = F_c [\\sin(2\\pi f t + \\varphi) > 0] .

The friction bound of the floor is :math:`\\mu N(t)` with the given normal force
:math:`N(t) = \\beta m g + f_c(t)`.

**Several hammers** (``n_hammers = n > 1``; the paper calls its model
"easily extendable" to them): hammer ``i = 1..n`` has its own coordinate
``x_{i+1}``, mass, spring, damper, magnet and body contact, and sits on the
side ``s_i`` of the body (+1: the paper's side, larger ``x``; -1: the other
end). Its gap is

.. math::

    g_i = s_i (x_{i+1} - x_1) - L \\ge 0 ,

so ``L`` is the distance between the body's and a hammer's positions at
contact (the block length, for equal blocks), and every force of the hammer
acts along this gap as above. Hammers on the same side sit next to each other
across the body's width and do not touch each other. Hammer ``i``'s magnet is
on while :math:`\\sin(2\\pi f t + \\psi_i) > 0` with the phase lead
:math:`\\psi_i = \\text{phase}_i + (i - 1)\\,\\text{phase\\_step}`; the
field amplitude ``B`` is shared. With the defaults (one hammer on side +1 at
phase 0) the scene is the paper's device, exactly as above; with several
hammers, the parts of hammer ``i`` carry the suffix ``_i`` (``hammer_2``,
``spring_2``, ...).

Per-hammer parameters (marked *per hammer* below) take one value, shared by
every hammer, or a sequence of ``n_hammers`` values (on the command line, a
comma-separated list: ``--set k=2,1.5``).

**Tethered** (``tethered=True``): the body is fixed at ``x1 = 0`` and the only
coordinates are the hammers': impact oscillators (no floor, no weight, no
clamping). Its observables leave out ``v_robot``, which would be identically
zero.

The specification's block width ``W`` = 130 um enters no equation (the motion
is along ``x`` and the blocks do not rotate) and is not a parameter.

Parameters (SI units)
---------------------
n_hammers : int
    Number of hammers, >= 1 (1: the paper's device).
B : float
    Magnetic field amplitude [T] (5e-3 = 5 mT), >= 0.
beta : float
    Normal load on the floor in units of the body's weight ``m g`` [-], >= 0.
Fc : float
    Clamping force while the clamping signal is on [N], >= 0; 0 = unclamped.
phi : float
    Phase lead of the clamping signal over the magnetic one of phase 0 [rad].
mu : float
    Body-floor Coulomb friction coefficient [-], >= 0.
eps : float, per hammer
    Body-hammer Newton restitution coefficient [-], in [0, 1].
p : float, per hammer
    Numerator constant of the magnetic force fit [N m^2 / T^2], >= 0.
k : float, per hammer
    Spring stiffness [N/m], > 0.
c : float, per hammer
    Damper coefficient [N s/m], >= 0.
m : float
    Mass of the body and, unless ``m_hammer`` is given, of each hammer [kg], > 0.
m_hammer : float, per hammer, or None
    Hammer mass [kg], > 0; None: ``m``.
g0 : float, per hammer
    Equilibrium (spring rest) gap [m], > 0.
side : int, per hammer
    +1 (the paper's side, larger ``x``) or -1 (the other end of the body).
phase : float, per hammer
    Phase lead of the hammer's magnetic signal [rad].
phase_step : float
    Further phase lead of each hammer over the one before [rad]:
    hammer ``i`` leads by ``phase_i + (i - 1) phase_step``.
L : float
    Body length [m]; the gap is measured from the body's end, > 0.
H : float
    Body height [m], > 0.
q1 : float, per hammer
    Linear coefficient of the magnetic force fit [m], >= 0.
q2 : float, per hammer
    Constant coefficient of the magnetic force fit [m^2], > 0.
g : float
    Gravitational acceleration [m/s^2], >= 0.
tethered : bool
    Fix the body (only the hammers move).
per_hammer_observables : bool
    Record each hammer's observables (``gap_min_i``, ...) next to the totals;
    False: the totals only, the columns of the one-hammer device (so that a
    sweep over ``n_hammers`` gives one table).
f_ratio : float
    Excitation frequency over the tethered natural frequency of hammer 1,
    ``f~ = f / f_n``, ``f_n = sqrt(k_1 / m_1) / (2 pi)`` [-], > 0.

Observables (per forcing period ``T = 1/f``)
--------------------------------------------
v_robot : m/s
    Mean body velocity ``(x1(t + T) - x1(t)) / T`` (untethered only).
gap_min, gap_max : m
    Extremes of the hammer gap ``g_N2``; with several hammers, the smallest
    and the largest over all hammers.
impacts : 1
    Number of hammer-body impacts; with several hammers, of all of them.
v_hammer_max : m/s
    Largest hammer speed ``|v2|``; with several hammers, the largest of all.
gap_min_i, gap_max_i, impacts_i, v_hammer_max_i : m, m, 1, m/s
    The same for hammer ``i`` alone (``n_hammers > 1`` and
    ``per_hammer_observables`` only).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

import nsdyn
from nsdyn.errors import ParameterError
from nsdyn.forces import RationalAttraction
from nsdyn.observables import (
    Aggregate,
    Aggregation,
    Extremum,
    GapExtremum,
    ImpactCount,
    MeanVelocity,
    VelocityExtremum,
)
from nsdyn.signals import Constant, SquareWave

__all__ = ["build", "natural_frequency", "magnetic_force", "PER_HAMMER"]

#: The parameters given per hammer (one shared value or one value per hammer).
#: The most hammers a scene may have.
MAX_HAMMERS = 1000

PER_HAMMER = ("eps", "p", "k", "c", "m_hammer", "g0", "side", "phase", "q1", "q2")


def natural_frequency(k: float = 2.0, m: float = 8.6775e-9) -> float:
    """Tethered natural frequency ``f_n = sqrt(k/m) / (2 pi)`` [Hz] (2416 Hz by default)."""
    return math.sqrt(k / m) / (2.0 * math.pi)


def magnetic_force(
    gap: float, B: float = 5e-3, p: float = 5e-11, q1: float = 43.1e-6, q2: float = 201e-12
) -> float:
    """Magnitude of the magnetic attraction ``p B^2 / (x^2 + q1 x + q2)`` at ``x = max(gap, 0)`` [N]."""
    x = max(gap, 0.0)
    return p * B * B / (x * x + q1 * x + q2)


_RULES = {
    "B": (">= 0", lambda v: v >= 0),
    "beta": (">= 0", lambda v: v >= 0),
    "Fc": (">= 0", lambda v: v >= 0),
    "phi": ("finite", lambda v: True),
    "mu": (">= 0", lambda v: v >= 0),
    "eps": ("in [0, 1]", lambda v: 0 <= v <= 1),
    "p": (">= 0", lambda v: v >= 0),
    "k": ("> 0", lambda v: v > 0),
    "c": (">= 0", lambda v: v >= 0),
    "m": ("> 0", lambda v: v > 0),
    "m_hammer": ("> 0", lambda v: v > 0),
    "g0": ("> 0", lambda v: v > 0),
    "side": ("+1 or -1", lambda v: v in (1, -1)),
    "phase": ("finite", lambda v: True),
    "phase_step": ("finite", lambda v: True),
    "L": ("> 0", lambda v: v > 0),
    "H": ("> 0", lambda v: v > 0),
    "q1": (">= 0", lambda v: v >= 0),
    "q2": ("> 0", lambda v: v > 0),
    "g": (">= 0", lambda v: v >= 0),
    "f_ratio": ("> 0", lambda v: v > 0),
}


def _problem(name: str, value: Any) -> str | None:
    """What is wrong with one value of parameter ``name`` (None if nothing)."""
    expected, ok = _RULES[name]
    if type(value) is float:  # the common case first
        if math.isfinite(value) and ok(value):
            return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return f"`{name}` must be a finite number {expected}, got {value!r}"
    if not ok(value):
        return f"`{name}` must be {expected}, got {value!r}"
    return None


def _per_hammer(name: str, value: Any, n: int, problems: list[str]) -> tuple[Any, ...]:
    """``value`` as one value per hammer: a shared scalar repeated, or a sequence of ``n``."""
    scalar = type(value) in (float, int) or isinstance(value, (str, bytes))
    if scalar or not isinstance(value, (Sequence, np.ndarray)):
        problem = _problem(name, value)  # (one value for every hammer: checked once)
        if problem is not None:
            problems.append(problem)
        return (value,) * n
    values = tuple(v.item() if isinstance(v, np.generic) else v for v in value)
    if len(values) != n:
        problems.append(
            f"`{name}` must be one value or {n} values (one per hammer), got {len(values)}: {value!r}"
        )
        return (value,) * n
    for i, v in enumerate(values):
        problem = _problem(name, v)
        if problem is not None:
            problems.append(problem if len(set(values)) == 1 else f"{problem} (hammer {i + 1} of {value!r})")
            break
    return values


def _hammer_names(n: int) -> list[tuple[str, str]]:
    """(the suffix of its parts' names, its coordinate) of each of ``n`` hammers: hammer i
    (1-based) has the coordinate x{i+1}; one hammer keeps the paper's names."""
    return [("" if n == 1 else f"_{i}", f"x{i + 1}") for i in range(1, n + 1)]


@functools.lru_cache(maxsize=64)
def _observables(n: int, tethered: bool, per_hammer_observables: bool) -> tuple:
    """The observables of a scene of ``n`` hammers (per forcing period). They depend on no
    number of the scene, so one tuple serves every build of a sweep (observables are frozen)."""
    out = []
    if not tethered:
        out.append(MeanVelocity("v_robot", "x1", description="mean body velocity over the period"))
    names = _hammer_names(n)
    for suffix, x in names:
        which = "" if n == 1 else f" of hammer {suffix[1:]}"
        gap = "hammer" + suffix
        out += [
            GapExtremum("gap_min" + suffix, gap, Extremum.MIN, description="smallest hammer gap" + which),
            GapExtremum("gap_max" + suffix, gap, Extremum.MAX, description="largest hammer gap" + which),
            ImpactCount("impacts" + suffix, gap, description="hammer-body impacts" + which),
            VelocityExtremum(
                "v_hammer_max" + suffix, x, Extremum.MAX_ABS, description="largest hammer speed" + which
            ),
        ]
    if n > 1:
        for name, how, unit, what in (
            ("gap_min", Aggregation.MIN, "m", "smallest gap of all hammers"),
            ("gap_max", Aggregation.MAX, "m", "largest gap of all hammers"),
            ("impacts", Aggregation.SUM, "1", "hammer-body impacts of all hammers"),
            ("v_hammer_max", Aggregation.MAX, "m/s", "largest speed of all hammers"),
        ):
            parts = tuple(name + suffix for suffix, _ in names)
            out.append(
                Aggregate(name, parts, how, unit=unit, description=what, keep_parts=per_hammer_observables)
            )
    return tuple(out)


def build(
    B: float = 5e-3,
    beta: float = 10.0,
    Fc: float = 1e-4,
    phi: float = 0.0,
    mu: float = 0.5,
    eps: float | Sequence[float] = 0.5,
    p: float | Sequence[float] = 5e-11,
    k: float | Sequence[float] = 2.0,
    c: float | Sequence[float] = 1e-6,
    m: float = 8.6775e-9,
    g0: float | Sequence[float] = 15e-6,
    L: float = 150e-6,
    H: float = 50e-6,
    q1: float | Sequence[float] = 43.1e-6,
    q2: float | Sequence[float] = 201e-12,
    g: float = 9.81,
    tethered: bool = False,
    f_ratio: float = 1.0,
    n_hammers: int = 1,
    m_hammer: float | Sequence[float] | None = None,
    side: int | Sequence[int] = 1,
    phase: float | Sequence[float] = 0.0,
    phase_step: float = 0.0,
    per_hammer_observables: bool = True,
) -> nsdyn.Scene:
    """The WRMMA scene at rest (every gap at its ``g0``), forced at ``f = f_ratio * f_n``.

    Parameters are those of the module docstring (SI units); per-hammer ones
    take one value or a sequence of ``n_hammers``.

    Raises
    ------
    ParameterError
        Naming every parameter whose value is out of range or, for a per-hammer
        parameter, a sequence of the wrong length.
    """
    if isinstance(n_hammers, bool) or not isinstance(n_hammers, (int, np.integer)) or n_hammers < 1:
        raise ParameterError(f"wrmma: `n_hammers` must be an integer >= 1, got {n_hammers!r}")
    if n_hammers > MAX_HAMMERS:
        # each hammer adds coordinates, contacts and dense matrix rows: far beyond any device,
        # and a typo's size would exhaust the memory before any other check
        raise ParameterError(f"wrmma: `n_hammers` must be at most {MAX_HAMMERS}, got {n_hammers!r}")
    for name, flag in (("tethered", tethered), ("per_hammer_observables", per_hammer_observables)):
        if not isinstance(flag, bool):
            raise ParameterError(f"wrmma: `{name}` must be True or False, got {flag!r}")
    n = int(n_hammers)
    shared = dict(B=B, beta=beta, Fc=Fc, phi=phi, mu=mu, m=m, L=L, H=H, g=g, f_ratio=f_ratio)
    shared["phase_step"] = phase_step
    problems = [msg for name, value in shared.items() if (msg := _problem(name, value)) is not None]
    given = dict(eps=eps, p=p, k=k, c=c, m_hammer=m if m_hammer is None else m_hammer, g0=g0, side=side)
    given.update(phase=phase, q1=q1, q2=q2)
    hammers = {name: _per_hammer(name, value, n, problems) for name, value in given.items()}
    if problems:
        raise ParameterError("wrmma: " + "; ".join(problems))
    f_n = natural_frequency(hammers["k"][0], hammers["m_hammer"][0])
    f = f_ratio * f_n
    clamping_on = SquareWave(1.0, f, phi)

    b = nsdyn.SceneBuilder("wrmma-tethered" if tethered else "wrmma")
    # provenance: the values as the paper's single hammer has them, or one per hammer
    per = {name: (v[0] if n == 1 else v) for name, v in hammers.items()}
    b.parameters = dict(shared, **{k_: per[k_] for k_ in ("eps", "p", "k", "c", "g0", "q1", "q2")})
    b.parameters.update(tethered=tethered, f_n=f_n, f=f)
    b.parameters.update(n_hammers=n, m_hammer=per["m_hammer"], side=per["side"], phase=per["phase"])
    b.parameters.update(per_hammer_observables=per_hammer_observables)
    b.period = 1.0 / f

    # -- the parts ----------------------------------------------------------------
    names = _hammer_names(n)
    if tethered:
        # the body is fixed at x1 = 0, so the gap is measured from its end at L
        gaps = []
        for i, (suffix, x) in enumerate(names):
            b.point_mass("hammer" + suffix, mass=hammers["m_hammer"][i], x=x)
        for i, (suffix, x) in enumerate(names):
            gaps.append(b.linear_gap("hammer" + suffix, {x: float(hammers["side"][i])}, constant=-L))
    else:
        b.point_mass("body", mass=m, x="x1", y="y1")
        for i, (suffix, x) in enumerate(names):
            b.point_mass("hammer" + suffix, mass=hammers["m_hammer"][i], x=x)
        floor = b.linear_gap("floor", {"y1": 1.0}, constant=-H / 2, tangent={"x1": 1.0})
        gaps = []
        for i, (suffix, x) in enumerate(names):
            s_i = float(hammers["side"][i])
            gaps.append(b.linear_gap("hammer" + suffix, {x: s_i, "x1": -s_i}, constant=-L))
        normal_force = Constant(beta * m * g)
        if Fc > 0:
            normal_force = normal_force + SquareWave(Fc, f, phi)
        b.bilateral("floor", floor, friction=mu, normal_force=normal_force)
        b.constant_force("weight", {"y1": -beta * m * g})
        if Fc > 0:
            b.signal_force("clamping", {"y1": -Fc}, clamping_on)
    for i, (suffix, _) in enumerate(names):
        b.unilateral("hammer" + suffix, gaps[i], restitution=hammers["eps"][i])
    for i, (suffix, _) in enumerate(names):
        # Spring and Damper act as -k (g - g0) w and -c (w.u) w with w the gap's gradient
        # ((-1, 0, 1) for the paper's hammer): the restoring force of the Decision, (+k dg, 0, -k dg).
        b.spring("spring" + suffix, gaps[i], stiffness=hammers["k"][i], rest=hammers["g0"][i])
        b.damper("damper" + suffix, gaps[i], damping=hammers["c"][i])
        # RationalAttraction is negative (closing the gap): (+fm, 0, -fm)
        attraction = RationalAttraction(hammers["p"][i] * B * B, hammers["q1"][i], hammers["q2"][i])
        magnet_on = SquareWave(1.0, f, hammers["phase"][i] + i * phase_step)
        b.gap_force("magnet" + suffix, gaps[i], attraction, magnet_on)

    rest = {x: hammers["side"][i] * (L + hammers["g0"][i]) for i, (_, x) in enumerate(names)}
    if tethered:
        b.initial(q=rest)
    else:
        b.initial(q={"x1": 0.0, "y1": H / 2, **rest})

    # -- the observables (per forcing period) ------------------------------------------
    for observable in _observables(n, tethered, per_hammer_observables):
        b.observable(observable)
    return b.build()
