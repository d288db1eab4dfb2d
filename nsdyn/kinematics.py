"""The arithmetic of gaps that depend on the configuration, written once for both paths.

A gap of :mod:`nsdyn.geometry` is an affine part plus terms that turn with a
body's angle (a point on a rigid body, :class:`~nsdyn.geometry.Gap`) or a
normal that follows the line of two centres
(:class:`~nsdyn.geometry.DiskDiskGap`). The scalar functions here are that
arithmetic: the Python path (the gaps' ``value`` and ``jacobian`` methods) calls
them, and the generated kernels (:mod:`nsdyn.compiled.codegen`) call the same
compiled functions with the kernel's scalars, so the two paths evaluate one
formula.

.. math::

    n^\\top R(\\theta)\\, r, \\qquad
    \\frac{d}{d\\theta}\\, n^\\top R(\\theta)\\, r
    = n^\\top R(\\theta) \\begin{pmatrix} -r_y \\\\ r_x \\end{pmatrix}

with :math:`R(\\theta)` the rotation by :math:`\\theta` [rad], :math:`r` a
body-frame offset [m] and :math:`n` a unit direction.
"""

from __future__ import annotations

import math

from nsdyn.solvers.kernels import jit

__all__ = ["rotation_term", "rotation_slope", "centre_line"]


@jit
def rotation_term(theta, rx, ry, nx, ny):
    """:math:`n^\\top R(\\theta) r` [m]: the offset ``(rx, ry)`` [m] turned by ``theta`` [rad],
    along ``(nx, ny)``."""
    c = math.cos(theta)
    s = math.sin(theta)
    return nx * (c * rx - s * ry) + ny * (s * rx + c * ry)


@jit
def rotation_slope(theta, rx, ry, nx, ny):
    """:math:`d/d\\theta\\; n^\\top R(\\theta) r` [m/rad]: the entry of a gap's direction for the angle.

    ``R'(theta) r = R(theta) (-ry, rx)``: the quarter turn is exact, not a
    rotation by ``theta + pi/2`` (whose cosine and sine round).
    """
    return rotation_term(theta, -ry, rx, nx, ny)


@jit
def centre_line(xa, ya, xb, yb):
    """``(nx, ny, d)``: the unit vector from centre ``a`` to centre ``b`` and their distance [m].

    ``d`` is 0 (and the direction NaN) when the centres coincide: the caller
    reports it (the normal is undefined).
    """
    dx = xb - xa
    dy = yb - ya
    d = math.hypot(dx, dy)
    if d == 0.0:
        return math.nan, math.nan, 0.0
    return dx / d, dy / d, d
