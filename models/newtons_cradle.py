"""Newton's cradle: ``n`` equal balls on a line, the first one thrown at the others.

Balls of radius ``r`` [m] and mass ``m`` [kg] on the x axis (coordinates
``x0 .. x{n-1}``, their centres), each neighbour pair a unilateral contact
with restitution ``e``; ball 0 moves at ``v0`` [m/s] towards the rest. Ball
``i`` starts at :math:`x_i = i\\,(2r + \\delta)` with ``delta`` the gap
between neighbours (ball 0 at ``x = 0``).

Outcome of Newton's impact law (the documented reference):

- with gaps (``delta > v0 dt``, one impact per step): a chain of binary
  impacts, for ``e = 1`` a clean transfer, :math:`u = (0, \\dots, 0, v_0)`;
- touching (``delta = 0``): one simultaneous impact of all contacts
  (:math:`\\xi_i = \\gamma_{E,i} + e\\,\\gamma_{A,i} = 0` on each); for ``e = 1``
  ball 0 bounces back and the others move together,
  :math:`u_0 = (2 - n) v_0 / n`, :math:`u_{i \\ge 1} = 2 v_0 / n`,
  which keeps momentum and energy but spreads the motion (the activation
  tolerance of :mod:`nsdyn.scene` makes this the answer whatever the
  rounding of the initial positions).

Parameters (SI units)
---------------------
n : int
    Number of balls [-], >= 2.
r : float
    Ball radius [m].
m : float
    Ball mass [kg].
e : float
    Restitution coefficient [-], in [0, 1].
v0 : float
    Initial velocity of ball 0 [m/s].
delta : float
    Gap between neighbouring balls [m], >= 0.
"""

from __future__ import annotations

import nsdyn
from nsdyn.errors import ParameterError

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(
    n: int = 5, r: float = 0.01, m: float = 0.1, e: float = 1.0, v0: float = 1.0, delta: float = 0.0
) -> nsdyn.Scene:
    """The cradle with ball 0 at ``x = 0`` moving at ``v0`` towards the others."""
    if int(n) != n or n < 2:
        raise ParameterError(f"`n` must be an integer >= 2, got {n!r}")
    if not delta >= 0:
        raise ParameterError(f"`delta` must be >= 0 [m], got {delta!r}")
    n = int(n)
    b = nsdyn.SceneBuilder("newtons_cradle")
    b.parameters = dict(n=n, r=r, m=m, e=e, v0=v0, delta=delta)
    balls = [b.point_mass(f"ball{i}", mass=m, x=f"x{i}") for i in range(n)]
    for i in range(n - 1):
        gap = b.gap(f"c{i}", balls[i].point(), balls[i + 1].point(), normal=(1.0, 0.0), offset=2 * r)
        b.unilateral(f"c{i}", gap, restitution=e)
    b.initial(q={f"x{i}": i * (2 * r + delta) for i in range(n)}, u={"x0": v0})
    return b.build()
