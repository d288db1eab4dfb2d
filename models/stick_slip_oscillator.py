"""The stick-slip oscillator with static and kinetic friction.

A mass ``m`` [kg] held by a spring of stiffness ``k`` [N/m] to ``x = 0`` rests
on a belt moving at ``v_belt`` [m/s]; the belt drags it with friction
coefficients ``mu_s`` (static) > ``mu_k`` (kinetic). Coordinates ``x`` and
``y`` (height above the belt).

Exact limit cycle, with :math:`x_s = \\mu_s m g / k`, :math:`x_k = \\mu_k m g / k`,
:math:`\\Delta = x_s - x_k` and :math:`\\omega = \\sqrt{k/m}`: the mass sticks to
the belt until the spring reaches the static limit at :math:`x = x_s`, then
slips harmonically about :math:`x_k`, starting at :math:`x_k + \\Delta` with the
belt's velocity, so with the amplitude :math:`A = \\sqrt{\\Delta^2 + (v_b/\\omega)^2}`,
until its velocity is the belt's again, at :math:`x = x_k - \\Delta`, and sticks
again. So

.. math::

    x_{\\max} = x_k + A, \\qquad x_{\\min} = x_k - A, \\qquad
    t_\\text{stick} = 2 \\Delta / v_b .

Parameters (SI units)
---------------------
v_belt : float
    Belt velocity [m/s].
mu_s, mu_k : float
    Static and kinetic friction coefficients [-].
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
    v_belt: float = 0.1,
    mu_s: float = 0.4,
    mu_k: float = 0.3,
    k: float = 100.0,
    m: float = 1.0,
    g: float = 9.81,
) -> nsdyn.Scene:
    """The mass at rest at x = 0 on the moving belt (slipping at first)."""
    b = nsdyn.SceneBuilder("stick_slip_oscillator")
    b.parameters = dict(v_belt=v_belt, mu_s=mu_s, mu_k=mu_k, k=k, m=m, g=g)
    mass = b.point_mass("mass", mass=m, x="x", y="y")
    belt = b.gap("belt", b.fixed_point(), mass.point(), normal=(0.0, 1.0))
    anchor = b.gap("spring", b.fixed_point(), mass.point(), normal=(1.0, 0.0))
    b.constant_force("gravity", {"y": -m * g})
    b.spring("spring", anchor, stiffness=k, rest=0.0)
    b.unilateral("belt", belt, friction=mu_k, static_friction=mu_s, surface_velocity=v_belt)
    return b.build()
