"""A twin-hammer actuator: two hammers on opposite ends of one body, driven out of phase.

A device the WRMMA paper does not have, written as the tutorial
``docs/tutorial-actuator.md`` builds it. A nickel **body** of mass ``m`` sits
on the substrate (a closed floor contact with Coulomb friction ``mu`` under
the load ``beta m g``). A **right** hammer beyond its right end and a **left**
hammer beyond its left end, each of mass ``m``, are tied to it by gold springs
(the left one softer) and hit it with Newton restitution ``eps``. Each hammer
has its own magnet, switched on and off by a square wave of frequency ``f``;
the left one's leads the right one's by ``phase``.

Coordinates ``q = (x_body, y_body, x_right, x_left)`` [m] (positions of the
three blocks; ``L`` is their distance at contact), ``M = diag(m, m, m, m)``.
Gaps, all affine:

.. math::

    g_\\text{floor} = y_\\text{body} - H/2 = 0 \\ (\\text{bilateral}), \\qquad
    g_R = x_R - x_\\text{body} - L \\ge 0, \\qquad
    g_L = x_\\text{body} - x_L - L \\ge 0 .

Forces along each hammer gap ``g`` (``R`` or ``L``): the spring
:math:`-k (g - g_0)`, the damper :math:`-c \\dot g` and the magnetic attraction
:math:`-p B^2 / (\\hat g^2 + q_1 \\hat g + q_2)`, :math:`\\hat g = \\max(g, 0)`, while
its magnet is on: right while :math:`\\sin 2\\pi f t > 0`, left while
:math:`\\sin(2\\pi f t + \\text{phase}) > 0`. The friction bound of the floor is
:math:`\\mu \\beta m g`.

Parameters (SI units)
---------------------
B : float
    Magnetic field amplitude [T], >= 0.
beta : float
    Normal load on the floor in units of the body's weight ``m g`` [-], >= 0.
mu : float
    Body-floor Coulomb friction coefficient [-], >= 0.
eps : float
    Body-hammer Newton restitution coefficient [-], in [0, 1].
m : float
    Mass of each block [kg], > 0.
k_right, k_left : float
    Spring stiffnesses [N/m], > 0 (the left spring is the softer one).
c : float
    Damper coefficient of both springs [N s/m], >= 0.
g0 : float
    Rest gap of both springs [m], > 0.
p, q1, q2 : float
    Magnetic force fit [N m^2/T^2, m, m^2] (that of the WRMMA).
L, H : float
    Block distance at contact and body height [m], > 0.
g : float
    Gravitational acceleration [m/s^2], >= 0.
phase : float
    Phase lead of the left magnet's drive over the right one's [rad].
f_ratio : float
    Drive frequency over the right hammer's tethered natural frequency
    ``sqrt(k_right / m) / (2 pi)`` [-], > 0.

Observables (per forcing period ``T = 1/f``)
--------------------------------------------
v_robot : m/s
    Mean body velocity over the period.
gap_min_right, gap_min_left : m
    Smallest gap of each hammer.
gap_min : m
    The smaller of the two.
impacts_right, impacts_left : 1
    Impacts of each hammer on the body.
impacts : 1
    Their sum.
"""

from __future__ import annotations

import math

import nsdyn
from nsdyn.errors import ParameterError
from nsdyn.forces import RationalAttraction
from nsdyn.observables import Aggregate, Aggregation, Extremum, GapExtremum, ImpactCount, MeanVelocity
from nsdyn.signals import SquareWave

#: The time step ``nsdyn simulate`` uses without --dt or --steps-per-period [s] (T/1000 at f~ = 1).
DEFAULT_DT = 2 * math.pi * math.sqrt(8.6775e-9 / 2.0) / 1000


def build(
    B: float = 5e-3,
    beta: float = 10.0,
    mu: float = 0.5,
    eps: float = 0.5,
    m: float = 8.6775e-9,
    k_right: float = 2.0,
    k_left: float = 1.5,
    c: float = 1e-6,
    g0: float = 15e-6,
    p: float = 5e-11,
    q1: float = 43.1e-6,
    q2: float = 201e-12,
    L: float = 150e-6,
    H: float = 50e-6,
    g: float = 9.81,
    phase: float = math.pi,
    f_ratio: float = 1.0,
) -> nsdyn.Scene:
    """The twin-hammer actuator at rest (both gaps at ``g0``), driven at ``f_ratio``."""
    rules = [
        (">= 0", lambda v: v >= 0, dict(B=B, beta=beta, mu=mu, c=c, p=p, q1=q1, g=g)),
        ("> 0", lambda v: v > 0, dict(m=m, k_right=k_right, k_left=k_left, g0=g0, q2=q2, L=L, H=H)),
        ("> 0", lambda v: v > 0, dict(f_ratio=f_ratio)),
        ("in [0, 1]", lambda v: 0 <= v <= 1, dict(eps=eps)),
        ("", lambda v: True, dict(phase=phase)),
    ]
    problems = [
        f"`{name}` must be a finite number {expected}, got {value!r}"
        for expected, ok, values in rules
        for name, value in values.items()
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
        or not ok(value)
    ]  # fmt: skip
    if problems:
        raise ParameterError("twin_hammer: " + "; ".join(problems))
    f = f_ratio * math.sqrt(k_right / m) / (2 * math.pi)

    b = nsdyn.SceneBuilder("twin_hammer")
    b.parameters = dict(B=B, beta=beta, mu=mu, eps=eps, m=m, k_right=k_right, k_left=k_left, c=c)
    b.parameters.update(g0=g0, p=p, q1=q1, q2=q2, L=L, H=H, g=g, phase=phase, f_ratio=f_ratio, f=f)
    b.period = 1.0 / f

    # -- the blocks -------------------------------------------------------------------
    b.point_mass("body", mass=m, x="x_body", y="y_body")
    b.point_mass("right", mass=m, x="x_right")
    b.point_mass("left", mass=m, x="x_left")

    # -- the gaps: the floor, and each hammer's distance to its end of the body ---------
    floor = b.linear_gap("floor", {"y_body": 1.0}, constant=-H / 2, tangent={"x_body": 1.0})
    right = b.linear_gap("right", {"x_right": 1.0, "x_body": -1.0}, constant=-L)
    left = b.linear_gap("left", {"x_body": 1.0, "x_left": -1.0}, constant=-L)

    # -- contacts ----------------------------------------------------------------------
    b.bilateral("floor", floor, friction=mu, normal_force=beta * m * g)
    b.unilateral("right", right, restitution=eps)
    b.unilateral("left", left, restitution=eps)

    # -- forces: the load, then spring, damper and magnet along each hammer gap ---------
    b.constant_force("weight", {"y_body": -beta * m * g})
    attraction = RationalAttraction(p * B * B, q1, q2)  # negative: it closes the gap
    for gap, k, lead in ((right, k_right, 0.0), (left, k_left, phase)):
        b.spring(f"spring_{gap}", gap, stiffness=k, rest=g0)
        b.damper(f"damper_{gap}", gap, damping=c)
        b.gap_force(f"magnet_{gap}", gap, attraction, SquareWave(1.0, f, lead))

    b.initial(q={"x_body": 0.0, "y_body": H / 2, "x_right": L + g0, "x_left": -(L + g0)})

    # -- observables, per period -----------------------------------------------------------
    b.observable(MeanVelocity("v_robot", "x_body", description="mean body velocity"))
    for gap in (right, left):
        b.observable(GapExtremum(f"gap_min_{gap}", gap, Extremum.MIN, description=f"smallest {gap} gap"))
        b.observable(ImpactCount(f"impacts_{gap}", gap, description=f"impacts of the {gap} hammer"))
    b.observable(Aggregate("gap_min", ("gap_min_right", "gap_min_left"), Aggregation.MIN, unit="m"))
    b.observable(Aggregate("impacts", ("impacts_right", "impacts_left"), Aggregation.SUM, unit="1"))
    return b.build()
