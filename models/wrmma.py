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

**Tethered** (``tethered=True``): the body is fixed at ``x1 = 0`` and the only
coordinate is ``x2``: a one-degree-of-freedom impact oscillator (no floor, no
weight, no clamping). Its observables leave out ``v_robot``, which would be
identically zero.

Parameters (SI units)
---------------------
B : float
    Magnetic field amplitude [T] (5e-3 = 5 mT), >= 0.
beta : float
    Normal load on the floor in units of the body's weight ``m g`` [-], >= 0.
Fc : float
    Clamping force while the clamping signal is on [N], >= 0; 0 = unclamped.
phi : float
    Phase lead of the clamping signal over the magnetic one [rad].
mu : float
    Body-floor Coulomb friction coefficient [-], >= 0.
eps : float
    Body-hammer Newton restitution coefficient [-], in [0, 1].
p : float
    Numerator constant of the magnetic force fit [N m^2 / T^2], >= 0.
k : float
    Spring stiffness [N/m], > 0.
c : float
    Damper coefficient [N s/m], >= 0.
m : float
    Mass of each block [kg], > 0.
g0 : float
    Equilibrium (spring rest) gap [m], > 0.
L : float
    Body length [m]; the gap is measured from the body's end, > 0.
H : float
    Body height [m], > 0.
q1 : float
    Linear coefficient of the magnetic force fit [m], >= 0.
q2 : float
    Constant coefficient of the magnetic force fit [m^2], > 0.
g : float
    Gravitational acceleration [m/s^2], >= 0.
tethered : bool
    Fix the body (only the hammer moves).
f_ratio : float
    Excitation frequency over the tethered natural frequency, ``f~ = f / f_n`` [-], > 0.

Observables (per forcing period ``T = 1/f``)
--------------------------------------------
v_robot : m/s
    Mean body velocity ``(x1(t + T) - x1(t)) / T`` (untethered only).
gap_min, gap_max : m
    Extremes of the hammer gap ``g_N2``.
impacts : 1
    Number of hammer-body impacts.
v_hammer_max : m/s
    Largest hammer speed ``|v2|``.
"""

from __future__ import annotations

import math

import nsdyn
from nsdyn.errors import ParameterError
from nsdyn.forces import RationalAttraction
from nsdyn.observables import Extremum, GapExtremum, ImpactCount, MeanVelocity, VelocityExtremum
from nsdyn.signals import Constant, SquareWave

__all__ = ["build", "natural_frequency", "magnetic_force"]


def natural_frequency(k: float = 2.0, m: float = 8.6775e-9) -> float:
    """Tethered natural frequency ``f_n = sqrt(k/m) / (2 pi)`` [Hz] (2416 Hz by default)."""
    return math.sqrt(k / m) / (2.0 * math.pi)


def magnetic_force(
    gap: float, B: float = 5e-3, p: float = 5e-11, q1: float = 43.1e-6, q2: float = 201e-12
) -> float:
    """Magnitude of the magnetic attraction ``p B^2 / (x^2 + q1 x + q2)`` at ``x = max(gap, 0)`` [N]."""
    x = max(gap, 0.0)
    return p * B * B / (x * x + q1 * x + q2)


def _validate(**values: float) -> None:
    rules = {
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
        "g0": ("> 0", lambda v: v > 0),
        "L": ("> 0", lambda v: v > 0),
        "H": ("> 0", lambda v: v > 0),
        "q1": (">= 0", lambda v: v >= 0),
        "q2": ("> 0", lambda v: v > 0),
        "g": (">= 0", lambda v: v >= 0),
        "f_ratio": ("> 0", lambda v: v > 0),
    }
    problems = []
    for name, value in values.items():
        expected, ok = rules[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(f"`{name}` must be a finite number {expected}, got {value!r}")
        elif not ok(value):
            problems.append(f"`{name}` must be {expected}, got {value!r}")
    if problems:
        raise ParameterError("wrmma: " + "; ".join(problems))


def build(
    B: float = 5e-3,
    beta: float = 10.0,
    Fc: float = 1e-4,
    phi: float = 0.0,
    mu: float = 0.5,
    eps: float = 0.5,
    p: float = 5e-11,
    k: float = 2.0,
    c: float = 1e-6,
    m: float = 8.6775e-9,
    g0: float = 15e-6,
    L: float = 150e-6,
    H: float = 50e-6,
    q1: float = 43.1e-6,
    q2: float = 201e-12,
    g: float = 9.81,
    tethered: bool = False,
    f_ratio: float = 1.0,
) -> nsdyn.Scene:
    """The WRMMA scene at rest (gap ``g0``), forced at ``f = f_ratio * f_n``."""
    params = dict(B=B, beta=beta, Fc=Fc, phi=phi, mu=mu, eps=eps, p=p, k=k, c=c, m=m)
    params.update(g0=g0, L=L, H=H, q1=q1, q2=q2, g=g, f_ratio=f_ratio)
    _validate(**params)
    if not isinstance(tethered, bool):
        raise ParameterError(f"wrmma: `tethered` must be True or False, got {tethered!r}")
    f_n = natural_frequency(k, m)
    f = f_ratio * f_n
    magnet_on = SquareWave(1.0, f, 0.0)
    clamping_on = SquareWave(1.0, f, phi)

    b = nsdyn.SceneBuilder("wrmma-tethered" if tethered else "wrmma")
    b.parameters = dict(params, tethered=tethered, f_n=f_n, f=f)
    b.period = 1.0 / f

    # -- the parts ----------------------------------------------------------------
    if tethered:
        # the body is fixed at x1 = 0, so the gap is measured from its end at L
        b.point_mass("hammer", mass=m, x="x2")
        hammer = b.linear_gap("hammer", {"x2": 1.0}, constant=-L)
    else:
        b.point_mass("body", mass=m, x="x1", y="y1")
        b.point_mass("hammer", mass=m, x="x2")
        floor = b.linear_gap("floor", {"y1": 1.0}, constant=-H / 2, tangent={"x1": 1.0})
        hammer = b.linear_gap("hammer", {"x2": 1.0, "x1": -1.0}, constant=-L)
        normal_force = Constant(beta * m * g)
        if Fc > 0:
            normal_force = normal_force + SquareWave(Fc, f, phi)
        b.bilateral("floor", floor, friction=mu, normal_force=normal_force)
        b.constant_force("weight", {"y1": -beta * m * g})
        if Fc > 0:
            b.signal_force("clamping", {"y1": -Fc}, clamping_on)
    b.unilateral("hammer", hammer, restitution=eps)
    # Spring and Damper act as -k (g - g0) w and -c (w.u) w with w = (-1, 0, 1):
    # the restoring force of the Decision, (+k dg, 0, -k dg).
    b.spring("spring", hammer, stiffness=k, rest=g0)
    b.damper("damper", hammer, damping=c)
    # RationalAttraction is negative (closing the gap): (+fm, 0, -fm)
    b.gap_force("magnet", hammer, RationalAttraction(p * B * B, q1, q2), magnet_on)

    if tethered:
        b.initial(q={"x2": L + g0})
    else:
        b.initial(q={"x1": 0.0, "y1": H / 2, "x2": L + g0})

    # -- the observables (per forcing period) ------------------------------------------
    if not tethered:
        b.observable(MeanVelocity("v_robot", "x1", description="mean body velocity over the period"))
    b.observable(GapExtremum("gap_min", "hammer", Extremum.MIN, description="smallest hammer gap"))
    b.observable(GapExtremum("gap_max", "hammer", Extremum.MAX, description="largest hammer gap"))
    b.observable(ImpactCount("impacts", "hammer", description="hammer-body impacts"))
    b.observable(VelocityExtremum("v_hammer_max", "x2", Extremum.MAX_ABS, description="largest hammer speed"))
    return b.build()
