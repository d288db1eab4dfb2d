"""A block sliding on a rough floor until friction stops it.

Coordinates ``x`` (horizontal position) and ``y`` (height of the block's lowest
point above the floor); one unilateral floor contact with Coulomb friction.

Exact solution: the block decelerates at :math:`\\mu g`, stops at
:math:`t_s = v_0 / (\\mu g)` after the distance :math:`v_0^2 / (2 \\mu g)`,
then stays stuck; it never leaves the floor.

Parameters (SI units)
---------------------
v0 : float
    Initial horizontal velocity [m/s].
mu : float
    Coulomb friction coefficient [-], >= 0.
m : float
    Mass [kg].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-3


def build(v0: float = 2.0, mu: float = 0.5, m: float = 1.0, g: float = 9.81) -> nsdyn.Scene:
    """The block, on the floor at x = 0, moving at ``v0`` [m/s]."""
    b = nsdyn.SceneBuilder("sliding_block")
    b.parameters = dict(v0=v0, mu=mu, m=m, g=g)
    block = b.point_mass("block", mass=m, x="x", y="y")
    floor = b.gap("floor", b.fixed_point(), block.point(), normal=(0.0, 1.0))
    b.constant_force("gravity", {"y": -m * g})
    b.unilateral("floor", floor, restitution=0.0, friction=mu)
    b.initial(u={"x": v0})
    return b.build()
