"""Bodies, points on bodies and gap functions.

A body contributes named generalized coordinates and a block of the constant
mass matrix. A point fixed to a body has a position ``p(q)`` in the plane. A
gap measures the distance between two points along a fixed unit normal:

.. math::

    g(q) = n^\\top \\big(p_b(q) - p_a(q)\\big) - d .

Every gap of nsdyn has the form

.. math::

    g(q) = w_0^\\top q + b_0 + \\sum_k s_k \\, n^\\top R(q_{\\theta_k}) r_k ,

an affine part plus one rotation term per rigid-body point, with Jacobian
:math:`w(q) = \\partial g / \\partial q`. Gaps between point masses, fixed points
and gaps written directly on coordinates are affine (``w`` is constant). The
fields are plain arrays, so a compiled kernel can evaluate them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from nsdyn.checks import real_array
from nsdyn.errors import ParameterError
from nsdyn.kinematics import centre_line, rotation_slope, rotation_term

__all__ = [
    "Body",
    "PointMass",
    "RigidBody",
    "Ground",
    "Point",
    "Gap",
    "DiskDiskGap",
    "disk_line_gap",
    "disk_disk_gap",
]


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _real(value) -> bool:
    """True for a finite real number (not a bool's cousin a string, not None)."""
    if type(value) is float:
        return math.isfinite(value)
    return isinstance(value, (int, float, np.floating, np.integer)) and bool(np.isfinite(value))


def _coordinate(what: str, value) -> float:
    """``value`` as a float; a ParameterError naming ``what`` if it is not a number (one that is
    not finite is reported where the gap is built)."""
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{what} must be a number [m], got {value!r}")
    return float(value)


def _vector2(name: str, what: str, value, kind: str = "a nonzero 2-vector") -> np.ndarray:
    """``value`` as a float array (not checked for shape); a ParameterError with the usual message
    if it holds anything but numbers."""
    array = real_array(value)
    if array is None:
        raise ParameterError(f"`{what}` of gap {name!r} must be {kind}, got {value!r}")
    return array


def _check_body(name: str, what: str, value, point: bool = False) -> None:
    cls = Point if point else Body
    if not isinstance(value, cls):
        kind = "a Point (`body.point(dx, dy)` or `fixed_point(x, y)`)" if point else "a body (or the ground)"
        raise ParameterError(f"`{what}` of gap {name!r} must be {kind}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class Body:
    """A body: its name, and the coordinate names of its x, y, angle (or None).

    ``fixed`` gives the value used for an axis that is not a coordinate [m or rad].
    """

    name: str
    x: str | None
    y: str | None
    angle: str | None
    fixed: tuple[float, float, float]

    def point(self, dx: float = 0.0, dy: float = 0.0) -> Point:
        """A point fixed to the body at body-frame offset (dx, dy) [m]."""
        return Point(self, (_coordinate("`dx`", dx), _coordinate("`dy`", dy)))

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The generalized coordinates this body contributes, in order x, y, angle."""
        return tuple(c for c in (self.x, self.y, self.angle) if c is not None)


@dataclasses.dataclass(frozen=True)
class PointMass(Body):
    """A point mass of mass ``mass`` [kg]; translation only."""

    mass: float = 0.0


@dataclasses.dataclass(frozen=True)
class RigidBody(Body):
    """A planar rigid body: mass [kg], moment of inertia about its centre of mass [kg m^2]."""

    mass: float = 0.0
    inertia: float = 0.0


@dataclasses.dataclass(frozen=True)
class Ground(Body):
    """The fixed frame (no coordinates)."""


@dataclasses.dataclass(frozen=True)
class Point:
    """A point fixed to ``body`` at the body-frame offset ``offset`` [m]."""

    body: Body
    offset: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class Gap:
    """A gap function of the generalized coordinates (see the module docstring).

    Attributes
    ----------
    name : str
    w0 : ndarray, shape (n,)
        Affine Jacobian part [m per coordinate unit].
    b0 : float
        Constant part [m].
    rot_index : ndarray of int, shape (k,)
        Coordinate index of the angle of each rotation term.
    rot_vec : ndarray, shape (k, 2)
        ``s_k R(0)^T``-free data: the body offset ``r_k`` times the sign ``s_k``.
    normal : ndarray, shape (2,)
        Unit normal ``n`` of the rotation terms (the gap's direction in the plane).
    tangent_w0, tangent_rot_vec, tangent : the same for the tangent direction
        ``t`` (the tangential velocity is ``w_T(q)^T u``).
    """

    name: str
    w0: np.ndarray
    b0: float
    rot_index: np.ndarray
    rot_vec: np.ndarray
    normal: np.ndarray
    tangent_w0: np.ndarray
    tangent: np.ndarray

    @property
    def is_linear(self) -> bool:
        """True if ``g`` is affine in ``q`` (constant Jacobian)."""
        return self.rot_index.size == 0

    def value(self, q: np.ndarray) -> float:
        """``g(q)`` [m]."""
        g = float(self.w0 @ q) + self.b0
        nx, ny = self.normal
        for idx, r in zip(self.rot_index, self.rot_vec, strict=True):
            g += rotation_term(q[idx], r[0], r[1], nx, ny)
        return g

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Normal direction ``w_N(q) = dg/dq``, shape (n,)."""
        if self.is_linear:
            return self.w0
        return self._turning(q, self.w0, self.normal)

    def tangent_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tangent direction ``w_T(q)``, shape (n,): relative velocity along ``t``."""
        if self.is_linear:
            return self.tangent_w0
        return self._turning(q, self.tangent_w0, self.tangent)

    def _turning(self, q: np.ndarray, w0: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """``w0`` plus the rotation terms' slopes along ``direction``
        (:func:`nsdyn.kinematics.rotation_slope`)."""
        w = w0.copy()
        dx, dy = direction
        for idx, r in zip(self.rot_index, self.rot_vec, strict=True):
            w[idx] += rotation_slope(q[idx], r[0], r[1], dx, dy)
        return w

    def length_scale(self, q: np.ndarray) -> float:
        """The magnitude of the terms summed when ``g(q)`` is evaluated [m].

        :math:`|b_0| + \\sum_j |w_{0,j} q_j| + \\sum_k |r_k|`: the rounding error
        of ``g`` is a few units in the last place of this length (used for the
        contacts' activation tolerance, :mod:`nsdyn.scene`).
        """
        lever = float(np.hypot(self.rot_vec[:, 0], self.rot_vec[:, 1]).sum()) if self.rot_vec.size else 0.0
        return abs(self.b0) + float(np.abs(self.w0 * q).sum()) + lever


@dataclasses.dataclass(frozen=True)
class DiskDiskGap(Gap):
    """The gap between two disks (circles) of radii ``radius_a``, ``radius_b`` [m].

    .. math::

        g(q) = \\lVert c_b - c_a \\rVert - R_a - R_b, \\qquad
        n = \\frac{c_b - c_a}{\\lVert c_b - c_a \\rVert}, \\qquad
        t = (n_y, -n_x),

    with the centres :math:`c_a, c_b` (a disk's centre is its body's origin).
    Normal and tangent follow the configuration, and the tangential relative
    velocity is that of the two material points in contact,

    .. math::

        \\gamma_T = t^\\top (v_b - v_a) + R_a \\omega_a + R_b \\omega_b ,

    so two gears of equal radii rolling on each other have
    :math:`\\omega_a = -\\omega_b` at :math:`\\gamma_T = 0`. The inherited
    affine fields ``w0``, ``b0`` are zero; the gap is not affine
    (``is_linear`` is False) and runs on the Python path.

    Attributes
    ----------
    centre_index : ndarray of int, shape (2, 2)
        Coordinate index of x and y of each disk's centre (-1 for a fixed axis).
    centre_fixed : ndarray, shape (2, 2)
        The fixed value of an axis without a coordinate [m].
    angle_index : ndarray of int, shape (2,)
        Coordinate index of each disk's angle (-1 if it does not turn).
    radii : ndarray, shape (2,)
        ``(R_a, R_b)`` [m].
    """

    centre_index: np.ndarray = dataclasses.field(default_factory=lambda: np.full((2, 2), -1))
    centre_fixed: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 2)))
    angle_index: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, -1))
    radii: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))

    @property
    def is_linear(self) -> bool:
        """Always False: the normal turns with the line of centres."""
        return False

    def _centres(self, q: np.ndarray) -> np.ndarray:
        c = self.centre_fixed.copy()
        for k in range(2):
            for axis in range(2):
                i = self.centre_index[k, axis]
                if i >= 0:
                    c[k, axis] = q[i]
        return c

    def _normal(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        c = self._centres(q)
        nx, ny, dist = centre_line(c[0, 0], c[0, 1], c[1, 0], c[1, 1])
        if dist == 0.0:
            raise ParameterError(f"gap {self.name!r}: the two disk centres coincide, the normal is undefined")
        return np.array([nx, ny]), dist

    def value(self, q: np.ndarray) -> float:
        """``g(q)`` [m]."""
        _, dist = self._normal(q)
        return dist - float(self.radii[0] + self.radii[1])

    def _direction(self, q: np.ndarray, vec: np.ndarray, spin: tuple[float, float]) -> np.ndarray:
        w = np.zeros(q.shape[0])
        for k, sign in ((0, -1.0), (1, 1.0)):
            for axis in range(2):
                i = self.centre_index[k, axis]
                if i >= 0:
                    w[i] += sign * vec[axis]
            j = self.angle_index[k]
            if j >= 0:
                w[j] += spin[k]
        return w

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """``w_N(q) = dg/dq``, shape (n,): the line of centres (rotations do not open the gap)."""
        n, _ = self._normal(q)
        return self._direction(q, n, (0.0, 0.0))

    def tangent_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``w_T(q)``, shape (n,): the relative velocity of the contact points along ``t``."""
        n, _ = self._normal(q)
        t = np.array([n[1], -n[0]])
        return self._direction(q, t, (float(self.radii[0]), float(self.radii[1])))

    def length_scale(self, q: np.ndarray) -> float:
        """``|c_a| + |c_b| + R_a + R_b`` [m] (see :meth:`Gap.length_scale`)."""
        c = self._centres(q)
        return float(np.sum(np.abs(c)) + np.sum(self.radii))


def _check_radius(name: str, radius: float, what: str = "radius") -> float:
    number = isinstance(radius, (int, float, np.floating, np.integer))
    if not number or not np.isfinite(radius) or radius <= 0:
        raise ParameterError(f"`{what}` of gap {name!r} must be a finite number > 0 [m], got {radius!r}")
    return float(radius)


def disk_line_gap(
    name: str,
    disk: Body,
    radius: float,
    point: Sequence[float],
    normal: Sequence[float],
    index: Mapping[str, int],
) -> Gap:
    """The gap between a disk and a fixed line (a floor, a wall, an incline).

    The line passes through ``point`` [m] with unit normal ``normal`` pointing
    to the side of the disk; the disk's centre is its body's origin:

    .. math::

        g(q) = n^\\top (c - p_0) - R, \\qquad t = (n_y, -n_x), \\qquad
        \\gamma_T = t^\\top v_c + R\\,\\omega .

    The contact point :math:`c - R n` is the material point of the rim that
    touches the line at each instant (not a point fixed to the disk), so the
    gap is affine in ``q`` and a disk rolls without slip when
    :math:`t^\\top v_c = -R\\omega`. For a floor (``normal = (0, 1)``,
    ``t = (1, 0)``) that is :math:`v_x = -R\\omega`: rolling to the right
    turns the disk clockwise.
    """
    _check_body(name, "disk", disk)
    radius = _check_radius(name, radius)
    nvec = _vector2(name, "normal", normal)
    if nvec.shape != (2,) or not np.all(np.isfinite(nvec)) or np.linalg.norm(nvec) == 0:
        raise ParameterError(f"`normal` of gap {name!r} must be a nonzero 2-vector, got {normal!r}")
    nvec = nvec / np.linalg.norm(nvec)
    tvec = np.array([nvec[1], -nvec[0]])
    p0 = _vector2(name, "point", point, "a finite 2-vector [m]")
    if p0.shape != (2,) or not np.all(np.isfinite(p0)):
        raise ParameterError(f"`point` of gap {name!r} must be a finite 2-vector [m], got {point!r}")
    n = len(index)
    w0 = np.zeros(n)
    t0 = np.zeros(n)
    b0 = -float(nvec @ p0) - radius
    for axis, coord in enumerate((disk.x, disk.y)):
        if coord is None:
            b0 += nvec[axis] * disk.fixed[axis]
        else:
            w0[index[coord]] += nvec[axis]
            t0[index[coord]] += tvec[axis]
    if disk.angle is not None:
        # omega x (-R n), along t: R omega (the rim point moves against the centre's turn)
        t0[index[disk.angle]] += radius
    return Gap(
        name=name,
        w0=w0,
        b0=b0,
        rot_index=np.zeros(0, dtype=np.int64),
        rot_vec=np.zeros((0, 2)),
        normal=nvec,
        tangent_w0=t0,
        tangent=tvec,
    )


def disk_disk_gap(
    name: str, a: Body, radius_a: float, b: Body, radius_b: float, index: Mapping[str, int]
) -> DiskDiskGap:
    """The gap between two disks (see :class:`DiskDiskGap`); ``a`` or ``b`` may be the ground."""
    _check_body(name, "a", a)
    _check_body(name, "b", b)
    radii = np.array([_check_radius(name, radius_a, "radius_a"), _check_radius(name, radius_b, "radius_b")])
    centre_index = np.full((2, 2), -1, dtype=np.int64)
    centre_fixed = np.zeros((2, 2))
    angle_index = np.full(2, -1, dtype=np.int64)
    for k, body in enumerate((a, b)):
        for axis, coord in enumerate((body.x, body.y)):
            if coord is None:
                centre_fixed[k, axis] = body.fixed[axis]
            else:
                centre_index[k, axis] = index[coord]
        if body.angle is not None:
            angle_index[k] = index[body.angle]
    if a is b:
        raise ParameterError(f"gap {name!r}: a disk cannot touch itself")
    n = len(index)
    return DiskDiskGap(
        name=name,
        w0=np.zeros(n),
        b0=0.0,
        rot_index=np.zeros(0, dtype=np.int64),
        rot_vec=np.zeros((0, 2)),
        normal=np.array([1.0, 0.0]),
        tangent_w0=np.zeros(n),
        tangent=np.array([0.0, 1.0]),
        centre_index=centre_index,
        centre_fixed=centre_fixed,
        angle_index=angle_index,
        radii=radii,
    )


def point_gap(
    name: str,
    a: Point,
    b: Point,
    normal: Sequence[float],
    offset: float,
    tangent: Sequence[float] | None,
    index: Mapping[str, int],
) -> Gap:
    """Build the gap ``n . (p_b - p_a) - offset`` between two points."""
    _check_body(name, "a", a, point=True)
    _check_body(name, "b", b, point=True)
    nvec = _vector2(name, "normal", normal)
    if nvec.shape != (2,) or not np.all(np.isfinite(nvec)) or np.linalg.norm(nvec) == 0:
        raise ParameterError(f"`normal` of gap {name!r} must be a nonzero 2-vector, got {normal!r}")
    nvec = nvec / np.linalg.norm(nvec)
    if tangent is None:
        tvec = np.array([nvec[1], -nvec[0]])  # n turned clockwise by 90 degrees
    else:
        tvec = _vector2(name, "tangent", tangent)
        if tvec.shape != (2,) or not np.all(np.isfinite(tvec)) or np.linalg.norm(tvec) == 0:
            raise ParameterError(f"`tangent` of gap {name!r} must be a nonzero 2-vector, got {tangent!r}")
        tvec = tvec / np.linalg.norm(tvec)
        if abs(tvec @ nvec) > 1e-12:
            raise ParameterError(f"`tangent` {tangent!r} of gap {name!r} is not orthogonal to the normal")
    if not _real(offset):
        raise ParameterError(f"`offset` of gap {name!r} must be finite, got {offset!r}")
    for which, point in (("a", a), ("b", b)):
        if not np.all(np.isfinite(point.offset)):
            raise ParameterError(
                f"point `{which}` of gap {name!r} (on {point.body.name!r}) must have finite coordinates "
                f"[m], got {point.offset!r}"
            )
    n = len(index)
    w0 = np.zeros(n)
    t0 = np.zeros(n)
    b0 = -float(offset)
    rot_index: list[int] = []
    rot_vec: list[np.ndarray] = []
    for sign, point in ((-1.0, a), (1.0, b)):
        body = point.body
        r = np.asarray(point.offset, dtype=float)
        for axis, coord in enumerate((body.x, body.y)):
            if coord is None:
                b0 += sign * nvec[axis] * body.fixed[axis]
            else:
                w0[index[coord]] += sign * nvec[axis]
                t0[index[coord]] += sign * tvec[axis]
        if body.angle is None:
            rr = _rot(body.fixed[2]) @ r
            b0 += sign * float(nvec @ rr)
        elif np.any(r != 0):
            rot_index.append(index[body.angle])
            rot_vec.append(sign * r)
    return Gap(
        name=name,
        w0=w0,
        b0=b0,
        rot_index=np.asarray(rot_index, dtype=np.int64),
        rot_vec=np.asarray(rot_vec, dtype=float).reshape(-1, 2),
        normal=nvec,
        tangent_w0=t0,
        tangent=tvec,
    )


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The rotation terms and directions every affine gap has (none; the plane's axes): shared by
#: the gaps of every scene, so read-only.
_NO_ROT_INDEX = _frozen(np.zeros(0, dtype=np.int64))
_NO_ROT_VEC = _frozen(np.zeros((0, 2)))
_X_AXIS = _frozen(np.array([1.0, 0.0]))
_Y_AXIS = _frozen(np.array([0.0, 1.0]))


def linear_gap(
    name: str,
    weights: Mapping[str, float],
    constant: float,
    tangent: Mapping[str, float] | None,
    index: Mapping[str, int],
) -> Gap:
    """Build the affine gap ``sum_i weights[i] q_i + constant`` written on coordinates."""
    n = len(index)

    def vec(spec: Mapping[str, float], what: str) -> np.ndarray:
        if not isinstance(spec, Mapping):
            raise ParameterError(
                f"{what} of gap {name!r} must be a mapping from coordinate names to numbers, got {spec!r}"
            )
        v = [0.0] * n  # (a few numbers: a list, then one array)
        for coord, value in spec.items():
            if coord not in index:
                raise ParameterError(
                    f"{what} of gap {name!r} names an unknown coordinate {coord!r}; "
                    f"coordinates are {list(index)}"
                )
            if not _real(value):
                raise ParameterError(
                    f"{what}[{coord!r}] of gap {name!r} must be a finite number, got {value!r}"
                )
            v[index[coord]] = float(value)
        return np.array(v)

    if not _real(constant):
        raise ParameterError(f"`constant` of gap {name!r} must be finite, got {constant!r}")
    return Gap(
        name=name,
        w0=vec(weights, "`weights`"),
        b0=float(constant),
        rot_index=_NO_ROT_INDEX,
        rot_vec=_NO_ROT_VEC,
        normal=_X_AXIS,
        tangent_w0=vec(tangent or {}, "`tangent`"),
        tangent=_Y_AXIS,
    )
