"""A rigid block rocking on a rigid floor (Housner 1963).

A rectangular block of half width ``b`` and half height ``h`` [m], mass ``m``
[kg] (inertia :math:`m (b^2 + h^2) / 3`), coordinates ``x``, ``y`` (centre)
and ``theta`` [rad]; its two bottom corners are unilateral contacts with the
floor, with Newton restitution ``e`` and Coulomb friction ``mu`` (the default
is enough to prevent sliding). It starts at rest, tilted by ``theta0`` onto its
right corner (``theta = -theta0``). The contact points turn with the block:
the gaps and their directions depend on ``theta``.

Released at rest, the block rocks back when ``theta0`` is below the critical
angle :math:`\alpha = \arctan(b / h)` (its centre of mass above the corner
at :math:`\theta_0 = \alpha`, :func:`critical_angle`) and falls over beyond it.

Reference (Housner): with ``e = 0``, at each impact the block turns from one
corner to the other without bouncing or sliding, keeping its angular momentum
about the new corner, so the angular velocity drops by the factor

.. math::

    r = \\frac{\\omega^+}{\\omega^-} = 1 - \\frac{3}{2} \\sin^2\\alpha,
    \\qquad \\alpha = \\arctan(b / h) .

With friction, Newton's restitution law is kinematic: with ``e = 1`` and
sticking corners the block can gain energy at an impact (a known property of
Newton's law with Coulomb friction, of the model and not of the step: the gain,
about 1e-4 of the energy for the defaults, does not shrink with ``dt``); for
``e < 1`` or without friction the energy does not grow
(``tests/test_compiled_turning.py``).

Parameters (SI units)
---------------------
b, h : float
    Half width and half height [m].
m : float
    Mass [kg].
theta0 : float
    Initial tilt [rad], in [0, pi/2) (rocking below atan(b/h), falling above).
mu : float
    Friction coefficient [-].
e : float
    Newton restitution coefficient of the corners, in [0, 1] [-].
g : float
    Gravitational acceleration [m/s^2].
"""

from __future__ import annotations

import math

import nsdyn

#: Default time step [s] for ``nsdyn simulate`` without ``--dt``.
DEFAULT_DT = 1e-4


def housner_ratio(b: float, h: float) -> float:
    """Housner's angular velocity ratio per impact, :math:`1 - 1.5 \\sin^2\\alpha` [-]."""
    return 1.0 - 1.5 * math.sin(math.atan2(b, h)) ** 2


def critical_angle(b: float, h: float) -> float:
    """The tilt [rad] beyond which the block released at rest falls over: :math:`\arctan(b/h)`."""
    return math.atan2(b, h)


def build(
    b: float = 0.1,
    h: float = 0.3,
    m: float = 1.0,
    theta0: float = 0.1,
    mu: float = 1.0,
    g: float = 9.81,
    e: float = 0.0,
) -> nsdyn.Scene:
    """The block at rest on its right corner (at the origin), tilted by ``theta0``.

    Raises
    ------
    ParameterError
        For ``theta0`` outside [0, pi/2) [rad] (the other parameters are checked by the scene).
    """
    if not isinstance(theta0, (int, float)) or not 0.0 <= theta0 < math.pi / 2:
        raise nsdyn.ParameterError(f"`theta0` must be in [0, pi/2) [rad], got {theta0!r}")
    for name, value in (("b", b), ("h", h)):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise nsdyn.ParameterError(f"`{name}` must be a finite number > 0 [m], got {value!r}")
    sb = nsdyn.SceneBuilder("rocking_block")
    sb.parameters = dict(b=b, h=h, m=m, theta0=theta0, mu=mu, g=g, e=e)
    block = sb.rigid_body("block", mass=m, inertia=m * (b**2 + h**2) / 3.0, x="x", y="y", angle="theta")
    for name, dx in (("left", -b), ("right", b)):
        gap = sb.gap(name, sb.fixed_point(), block.point(dx, -h), normal=(0.0, 1.0))
        sb.unilateral(name, gap, restitution=e, friction=mu)
    sb.constant_force("gravity", {"y": -m * g})
    # turned clockwise (theta = -theta0) onto the right corner (b, -h), put at the origin:
    # centre = -R(-theta0) (b, -h)
    c, s = math.cos(theta0), -math.sin(theta0)
    sb.initial(q={"x": -(c * b + s * h), "y": -(s * b - c * h), "theta": -theta0})
    return sb.build()
