"""A chain of balls: a column of ``n`` equal balls dropped onto a rigid floor.

Balls of radius ``r`` [m] and mass ``m`` [kg] on the vertical axis
(coordinates ``y0 .. y{n-1}``, their centres, ball 0 the lowest), under
gravity ``g``. Contacts, all unilateral with Newton restitution ``e``:

.. math::

    g_{\\text{floor}} = y_0 - r \\ge 0, \\qquad
    g_i = y_{i+1} - y_i - 2 r \\ge 0 \\quad (i = 0 \\dots n - 2),

so ``n`` contacts, one with the floor and one between each pair of
neighbours. At ``t = 0`` the balls are at rest, ball 0's lowest point ``h0``
above the floor and the gaps between neighbours ``delta``:
:math:`y_i = r + h_0 + i\\,(2 r + \\delta)`. The column falls, ball 0 bounces
on the floor and hits the ball above it, the impacts travel up and down the
column, and for ``e < 1`` the column comes to rest on the floor, every
contact closed (a contact problem with ``n`` active rows each step).

The scene without friction has a constant Delassus matrix (point masses,
gaps linear in ``q``): the compiled kernel for more than a few balls finds
the active set at run time and selects its rows (see
:mod:`nsdyn.compiled.codegen`).

Invariants: with ``e = 1`` and no contact active the total energy is kept;
once at rest, the floor's normal impulse per step is ``n m g dt``.

Parameters (SI units)
---------------------
n : int
    Number of balls [-], >= 1.
r : float
    Ball radius [m], > 0.
m : float
    Ball mass [kg], > 0.
e : float
    Newton restitution coefficient of every contact [-], in [0, 1].
g : float
    Gravitational acceleration [m/s^2], >= 0.
h0 : float
    Initial height of ball 0's lowest point above the floor [m], >= 0.
delta : float
    Initial gap between neighbouring balls [m], >= 0.
"""

from __future__ import annotations

import nsdyn
from nsdyn.errors import ParameterError

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(
    n: int = 10,
    r: float = 0.01,
    m: float = 0.01,
    e: float = 0.5,
    g: float = 9.81,
    h0: float = 0.02,
    delta: float = 0.005,
) -> nsdyn.Scene:
    """The column of ``n`` balls at rest, ball 0 at height ``h0`` [m], neighbours ``delta`` [m] apart."""
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ParameterError(f"ball_chain: `n` must be an integer >= 1, got {n!r}")
    for name, value in (("r", r), ("m", m)):
        if not value > 0:
            raise ParameterError(f"ball_chain: `{name}` must be > 0, got {value!r}")
    if not 0.0 <= e <= 1.0:
        raise ParameterError(f"ball_chain: `e` must be in [0, 1], got {e!r}")
    for name, value in (("g", g), ("h0", h0), ("delta", delta)):
        if not value >= 0:
            raise ParameterError(f"ball_chain: `{name}` must be >= 0, got {value!r}")
    n = int(n)
    b = nsdyn.SceneBuilder("ball_chain")
    b.parameters = dict(n=n, r=r, m=m, e=e, g=g, h0=h0, delta=delta)
    balls = [b.point_mass(f"ball{i}", mass=m, y=f"y{i}") for i in range(n)]
    b.constant_force("gravity", {f"y{i}": -m * g for i in range(n)})
    floor = b.gap("floor", b.fixed_point(), balls[0].point(), offset=r)
    b.unilateral("floor", floor, restitution=e)
    for i in range(n - 1):
        gap = b.gap(f"c{i}", balls[i].point(), balls[i + 1].point(), offset=2 * r)
        b.unilateral(f"c{i}", gap, restitution=e)
    b.initial(q={f"y{i}": r + h0 + i * (2 * r + delta) for i in range(n)})
    return b.build()
