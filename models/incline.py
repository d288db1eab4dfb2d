"""A block on an inclined plane with Coulomb friction.

A point mass ``m`` [kg] with coordinates ``x``, ``y`` on a plane through the
origin inclined by ``theta`` [rad] (rising to the right), unilateral contact
with friction ``mu`` (kinetic) and optionally ``mu_s`` (static, >= ``mu``).
It starts at rest at the origin, or sliding down at ``v0`` [m/s].

Exact solution, with ``s`` the displacement down the slope: from rest the
block sticks when :math:`\\tan\\theta \\le \\mu_s` (``mu_s`` = ``mu`` if not given);
otherwise it slides with

.. math::

    \\ddot s = g (\\sin\\theta - \\mu \\cos\\theta) .

Parameters (SI units)
---------------------
theta : float
    Inclination [rad], in [0, pi/2).
mu : float
    Kinetic friction coefficient [-].
mu_s : float or None
    Static friction coefficient [-] (None: equal to ``mu``).
m : float
    Mass [kg].
v0 : float
    Initial velocity down the slope [m/s].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import math

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-3


def down_slope(theta: float) -> tuple[float, float]:
    """The unit vector down the slope, (-cos theta, -sin theta)."""
    return (-math.cos(theta), -math.sin(theta))


def build(
    theta: float = 0.3,
    mu: float = 0.5,
    mu_s: float | None = None,
    m: float = 1.0,
    v0: float = 0.0,
    g: float = 9.81,
) -> nsdyn.Scene:
    """The block at the origin on the plane, at rest or sliding down at ``v0``."""
    b = nsdyn.SceneBuilder("incline")
    b.parameters = dict(theta=theta, mu=mu, mu_s=mu_s, m=m, v0=v0, g=g)
    block = b.point_mass("block", mass=m, x="x", y="y")
    c, s = math.cos(theta), math.sin(theta)
    plane = b.gap("plane", b.fixed_point(), block.point(), normal=(-s, c))
    b.constant_force("gravity", {"y": -m * g})
    b.unilateral("plane", plane, friction=mu, static_friction=mu_s)
    dx, dy = down_slope(theta)
    b.initial(u={"x": v0 * dx, "y": v0 * dy})
    return b.build()
