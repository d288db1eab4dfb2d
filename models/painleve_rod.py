"""The Painleve rod: a uniform rod whose lower end slides on a rough floor.

A rod of length ``2 l`` [m] and mass ``m`` [kg] (inertia :math:`m l^2 / 3`
about its centre), coordinates ``x``, ``y`` (centre) and ``theta`` (angle to
the floor, the rod rising to the right from its lower end ``A``); the end
``A`` = centre :math:`- l(\\cos\\theta, \\sin\\theta)` is a unilateral contact with
the floor, restitution ``e`` and Coulomb friction ``mu``. Initially ``A`` is
on the floor and the rod translates at ``v0`` [m/s] along x.

Painleve's paradox: while ``A`` slides, its normal acceleration is

.. math::

    \\ddot g_A = a(\\theta, \\dot\\theta) + \\frac{\\lambda_N}{m}
    \\big(1 + 3\\cos^2\\theta - 3 \\mu s \\sin\\theta\\cos\\theta\\big),

with ``s`` = +1 when ``A`` slides towards negative x (``v0 < 0``): the
coefficient is negative for :math:`\\mu > (1 + 3\\cos^2\\theta) / (3 \\sin\\theta\\cos\\theta)`,
whose least value is :math:`4/3` (at :math:`\\tan\\theta = 2`). Then, with the
free motion pressing ``A`` into the floor, sliding has no solution
(inconsistent case). Moreau's scheme works with impulses: its contact problem
then has no sliding solution either, and what it finds is the *tangential
impact* (Genot & Brogliato 1999, Stewart 1998): in one step an impulse of
order :math:`m v_0`, not :math:`O(\\Delta t)`, stops ``A`` (sticking). That is
the documented outcome; a solver that finds no solution reports a
:class:`~nsdyn.StepFailure`.

Parameters (SI units)
---------------------
l : float
    Half length [m].
m : float
    Mass [kg].
theta0 : float
    Initial angle to the floor [rad], in (0, pi/2).
mu : float
    Friction coefficient [-].
e : float
    Restitution [-].
v0 : float
    Initial velocity along x [m/s] (negative: ``A`` leads, the paradoxical direction).
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import math

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(
    l: float = 0.5,
    m: float = 1.0,
    theta0: float = math.atan(2.0),
    mu: float = 2.0,
    e: float = 0.0,
    v0: float = -1.0,
    g: float = 9.81,
) -> nsdyn.Scene:
    """The rod with its lower end on the floor, translating at ``v0``."""
    b = nsdyn.SceneBuilder("painleve_rod")
    b.parameters = dict(l=l, m=m, theta0=theta0, mu=mu, e=e, v0=v0, g=g)
    rod = b.rigid_body("rod", mass=m, inertia=m * l**2 / 3.0, x="x", y="y", angle="theta")
    floor = b.gap("A", b.fixed_point(), rod.point(-l, 0.0), normal=(0.0, 1.0))
    b.constant_force("gravity", {"y": -m * g})
    b.unilateral("A", floor, restitution=e, friction=mu)
    b.initial(q={"x": l * math.cos(theta0), "y": l * math.sin(theta0), "theta": theta0}, u={"x": v0})
    return b.build()
