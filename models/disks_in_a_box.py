"""Spinning disks dropped into a box: many contacts whose directions turn.

``n`` rigid disks of radius ``r`` [m] and mass ``m`` [kg] (inertia
:math:`m r^2 / 2`), coordinates ``x<i>``, ``y<i>`` (centre) and ``t<i>``
[rad] each, fall under gravity into a box ``width`` wide: each disk has a
unilateral contact with the floor and with both walls (a disk against a line:
its tangential velocity includes the spin), and every pair of disks has one
(the normal along the line of centres, :class:`nsdyn.geometry.DiskDiskGap`),
``3 n + n (n - 1) / 2`` contacts, each with Newton restitution ``e`` and
Coulomb friction ``mu``. The disks start in a row, ``gap0`` above the floor
and each a little higher than the one before, spinning by ``spin`` [rad/s]
in alternate directions, the first thrown to the right at ``v0`` [m/s]: they
bounce, hit each other and the walls, roll and come to rest on the floor.

The scene of the kernels' turning contacts at scale
(``benchmarks/bench_compile.py --scene disks``, ``tests/test_compiled_turning.py``):
its kernel has the same source for any ``n`` above five disks.

Parameters (SI units)
---------------------
n : int
    Number of disks, 1 to 64 [-].
r : float
    Radius of each disk [m].
m : float
    Mass of each disk [kg].
width : float, optional
    Inner width of the box [m]; by default ``3 n r + 4 r``, room for all on the floor.
mu : float
    Friction coefficient of every contact [-].
e : float
    Newton restitution coefficient of every contact, in [0, 1] [-].
spin : float
    Initial angular velocity of the disks, alternating in sign [rad/s].
v0 : float
    Initial horizontal velocity of the first disk [m/s].
gap0 : float
    Initial height of the lowest disk above the floor [m].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4
#: Default solver of ``nsdyn simulate`` without ``--solver``: the disks on the floor and against
#: each other make LCPs of more rows than ``enum`` tries (``max_size``).
DEFAULT_SOLVER = "lemke"


def build(
    n: int = 4,
    r: float = 0.05,
    m: float = 0.1,
    width: float | None = None,
    mu: float = 0.3,
    e: float = 0.5,
    spin: float = 3.0,
    v0: float = 1.0,
    gap0: float = 0.01,
    g: float = 9.81,
) -> nsdyn.Scene:
    """The ``n`` disks in a row above the floor of the box (centred on x = 0).

    Raises
    ------
    ParameterError
        For ``n`` not a whole number in [1, 64], or a box too narrow for the row of disks
        (the other values are checked by :class:`nsdyn.SceneBuilder`).
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 64:
        raise nsdyn.ParameterError(f"`n` must be a whole number of disks in [1, 64], got {n!r}")
    width = 3 * n * r + 4 * r if width is None else width
    if not width > 2 * n * r:
        raise nsdyn.ParameterError(
            f"`width` must exceed the row of disks, 2 n r = {2 * n * r!r} [m], got {width!r}"
        )
    b = nsdyn.SceneBuilder("disks_in_a_box")
    b.parameters = dict(n=n, r=r, m=m, width=width, mu=mu, e=e, spin=spin, v0=v0, gap0=gap0, g=g)
    disks = [
        b.rigid_body(f"d{i}", mass=m, inertia=0.5 * m * r**2, x=f"x{i}", y=f"y{i}", angle=f"t{i}")
        for i in range(n)
    ]
    walls = {"floor": ((0.0, 0.0), (0.0, 1.0)), "left": ((-width / 2, 0.0), (1.0, 0.0)),
             "right": ((width / 2, 0.0), (-1.0, 0.0))}  # fmt: skip
    for i, disk in enumerate(disks):
        for wall, (point, normal) in walls.items():
            gap = b.disk_line_gap(f"{wall}{i}", disk, r, point=point, normal=normal)
            b.unilateral(f"{wall}{i}", gap, restitution=e, friction=mu)
        for k in range(i):
            pair = b.disk_gap(f"d{k}d{i}", disks[k], r, disk, r)
            b.unilateral(f"d{k}d{i}", pair, restitution=e, friction=mu)
    b.constant_force("gravity", {f"y{i}": -m * g for i in range(n)})
    pitch = (width - 2 * r) / n
    b.initial(
        q={**{f"x{i}": -width / 2 + r + pitch * (i + 0.5) for i in range(n)},
           **{f"y{i}": r + gap0 + 0.6 * r * i for i in range(n)}},
        u={**{f"t{i}": (-1.0) ** i * spin for i in range(n)}, "x0": v0},
    )  # fmt: skip
    return b.build()
