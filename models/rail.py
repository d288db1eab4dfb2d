"""A mass on a straight frictional rail: a bilateral constraint with friction.

Coordinates ``x`` (along the rail) and ``y`` (across it); the rail is the
bilateral constraint ``y = 0``, whose normal impulse comes from the constraint
itself and bounds the friction, :math:`|\\Lambda_T| \\le \\mu |\\Lambda_N|`.
The mass is pushed along the rail by ``push`` and across it by ``lift``
(upwards, against gravity); with ``lift > m g`` the rail must pull the mass
down, and the normal force changes sign.

Exact solution: the normal force is :math:`N = m g - F_{lift}`; while sliding,
:math:`m \\ddot x = F_{push} - \\mu |N| \\operatorname{sign}(\\dot x)`; the mass
sticks once :math:`\\dot x = 0` if :math:`|F_{push}| \\le \\mu |N|`.

Parameters (SI units)
---------------------
v0 : float
    Initial velocity along the rail [m/s].
mu : float
    Friction coefficient [-].
push : float
    Force along the rail [N].
lift : float
    Force across the rail, upwards [N].
m : float
    Mass [kg].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-3


def build(
    v0: float = 3.0, mu: float = 0.4, push: float = 1.0, lift: float = 0.0, m: float = 1.0, g: float = 9.81
) -> nsdyn.Scene:
    """The mass on the rail at x = 0, moving at ``v0`` [m/s]."""
    b = nsdyn.SceneBuilder("rail")
    b.parameters = dict(v0=v0, mu=mu, push=push, lift=lift, m=m, g=g)
    mass = b.point_mass("mass", mass=m, x="x", y="y")
    rail = b.gap("rail", b.fixed_point(), mass.point(), normal=(0.0, 1.0))
    b.constant_force("gravity and loads", {"x": push, "y": lift - m * g})
    b.bilateral("rail", rail, friction=mu)
    b.initial(u={"x": v0})
    return b.build()
