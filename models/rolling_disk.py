"""A disk thrown sliding on a rough floor, which starts to roll.

A uniform disk of radius ``R`` [m] and mass ``m`` [kg] (inertia
:math:`m R^2 / 2`), coordinates ``x``, ``y`` (centre) and ``phi`` [rad], on a
floor with Coulomb friction ``mu``; the gap is the disk-line gap of
:mod:`nsdyn.geometry` (contact point and tangential velocity follow the
rotation). Thrown at ``v0`` [m/s] without spin.

Exact solution: friction :math:`\\mu m g` slows the centre and spins the disk
up until the contact point stops slipping, at

.. math::

    t^* = \\frac{v_0}{3 \\mu g}, \\qquad v(t \\ge t^*) = \\frac{2}{3} v_0,
    \\qquad \\omega = -v / R ,

after which it rolls at constant speed.

Parameters (SI units)
---------------------
R : float
    Radius [m].
m : float
    Mass [kg].
mu : float
    Friction coefficient [-].
v0 : float
    Initial velocity of the centre [m/s].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(R: float = 0.1, m: float = 1.0, mu: float = 0.2, v0: float = 3.0, g: float = 9.81) -> nsdyn.Scene:
    """The disk resting on the floor at x = 0, thrown at ``v0``."""
    b = nsdyn.SceneBuilder("rolling_disk")
    b.parameters = dict(R=R, m=m, mu=mu, v0=v0, g=g)
    disk = b.rigid_body("disk", mass=m, inertia=0.5 * m * R**2, x="x", y="y", angle="phi")
    floor = b.disk_line_gap("floor", disk, radius=R, point=(0.0, 0.0), normal=(0.0, 1.0))
    b.constant_force("gravity", {"y": -m * g})
    b.unilateral("floor", floor, friction=mu)
    b.initial(q={"y": R}, u={"x": v0})
    return b.build()
