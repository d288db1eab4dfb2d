"""A ball bouncing on a rigid floor: one coordinate, one unilateral contact.

Exact solution: with :math:`t_1 = \\sqrt{2 h_0 / g}` the first impact, the apex
heights are :math:`h_0 e^{2n}` and the impacts accumulate (Zeno) at
:math:`t_\\infty = t_1 (1 + e) / (1 - e)`; the ball then rests on the floor.

Parameters (SI units)
---------------------
h0 : float
    Initial height of the ball's lowest point above the floor [m].
e : float
    Newton restitution coefficient [-], in [0, 1].
m : float
    Mass [kg].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn


def build(h0: float = 1.0, e: float = 0.5, m: float = 1.0, g: float = 9.81) -> nsdyn.Scene:
    """The bouncing ball, dropped from rest at height ``h0`` [m]."""
    b = nsdyn.SceneBuilder("bouncing_ball")
    b.parameters = dict(h0=h0, e=e, m=m, g=g)
    ball = b.point_mass("ball", mass=m, y="y")
    floor = b.gap("floor", b.fixed_point(), ball.point())
    b.constant_force("gravity", {"y": -m * g})
    b.unilateral("floor", floor, restitution=e)
    b.initial(q={"y": h0})
    return b.build()


#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-3
