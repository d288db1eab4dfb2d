"""Stick-slip: a mass on a spring, dragged by a moving belt.

A mass ``m`` on a belt moving at ``v_belt`` is held by a spring of stiffness
``k`` anchored at ``x = 0``; the belt drags it by Coulomb friction ``mu``
(static and kinetic alike). Coordinates ``x`` and ``y`` (height above the
belt); the belt is a unilateral contact whose surface moves at ``v_belt``.

Exact solution, from rest at ``x = 0``, with :math:`\\omega = \\sqrt{k/m}` and
:math:`x_s = \\mu m g / k`, when :math:`\\omega x_s > v_b`:

1. slip, :math:`0 \\le t \\le t_1`: :math:`x = x_s (1 - \\cos \\omega t)`, until
   the mass reaches the belt speed, :math:`\\sin \\omega t_1 = v_b / (\\omega x_s)`;
2. stick, :math:`t_1 \\le t \\le t_2`: :math:`x = x(t_1) + v_b (t - t_1)` until the
   spring force reaches the friction limit, :math:`x(t_2) = x_s`;
3. slip again, :math:`t \\ge t_2`: :math:`x = x_s + (v_b / \\omega) \\sin \\omega (t - t_2)`.

Parameters (SI units)
---------------------
v_belt : float
    Belt velocity [m/s].
mu : float
    Friction coefficient [-].
k : float
    Spring stiffness [N/m].
m : float
    Mass [kg].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def build(
    v_belt: float = 0.1, mu: float = 0.3, k: float = 100.0, m: float = 1.0, g: float = 9.81
) -> nsdyn.Scene:
    """The mass at rest at x = 0 on the moving belt."""
    b = nsdyn.SceneBuilder("stick_slip")
    b.parameters = dict(v_belt=v_belt, mu=mu, k=k, m=m, g=g)
    mass = b.point_mass("mass", mass=m, x="x", y="y")
    belt = b.gap("belt", b.fixed_point(), mass.point(), normal=(0.0, 1.0))
    anchor = b.gap("spring", b.fixed_point(), mass.point(), normal=(1.0, 0.0))
    b.constant_force("gravity", {"y": -m * g})
    b.spring("spring", anchor, stiffness=k, rest=0.0)
    b.unilateral("belt", belt, friction=mu, surface_velocity=v_belt)
    return b.build()
