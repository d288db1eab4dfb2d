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
from collections.abc import Mapping, Sequence

import numpy as np

from nsdyn.errors import ParameterError

__all__ = ["Body", "PointMass", "RigidBody", "Ground", "Point", "Gap"]


def _rot(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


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
        return Point(self, (float(dx), float(dy)))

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
        for idx, r in zip(self.rot_index, self.rot_vec, strict=True):
            g += float(self.normal @ (_rot(q[idx]) @ r))
        return g

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Normal direction ``w_N(q) = dg/dq``, shape (n,)."""
        if self.is_linear:
            return self.w0
        w = self.w0.copy()
        for idx, r in zip(self.rot_index, self.rot_vec, strict=True):
            dR = _rot(q[idx] + np.pi / 2)  # dR/dtheta
            w[idx] += float(self.normal @ (dR @ r))
        return w

    def tangent_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Tangent direction ``w_T(q)``, shape (n,): relative velocity along ``t``."""
        if self.is_linear:
            return self.tangent_w0
        w = self.tangent_w0.copy()
        for idx, r in zip(self.rot_index, self.rot_vec, strict=True):
            dR = _rot(q[idx] + np.pi / 2)
            w[idx] += float(self.tangent @ (dR @ r))
        return w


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
    nvec = np.asarray(normal, dtype=float)
    if nvec.shape != (2,) or not np.all(np.isfinite(nvec)) or np.linalg.norm(nvec) == 0:
        raise ParameterError(f"`normal` of gap {name!r} must be a nonzero 2-vector, got {normal!r}")
    nvec = nvec / np.linalg.norm(nvec)
    if tangent is None:
        tvec = np.array([nvec[1], -nvec[0]])  # n turned clockwise by 90 degrees
    else:
        tvec = np.asarray(tangent, dtype=float)
        if tvec.shape != (2,) or not np.all(np.isfinite(tvec)) or np.linalg.norm(tvec) == 0:
            raise ParameterError(f"`tangent` of gap {name!r} must be a nonzero 2-vector, got {tangent!r}")
        tvec = tvec / np.linalg.norm(tvec)
        if abs(tvec @ nvec) > 1e-12:
            raise ParameterError(f"`tangent` {tangent!r} of gap {name!r} is not orthogonal to the normal")
    if not np.isfinite(offset):
        raise ParameterError(f"`offset` of gap {name!r} must be finite, got {offset!r}")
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
        v = np.zeros(n)
        for coord, value in spec.items():
            if coord not in index:
                raise ParameterError(
                    f"{what} of gap {name!r} names an unknown coordinate {coord!r}; "
                    f"coordinates are {list(index)}"
                )
            if not np.isfinite(value):
                raise ParameterError(f"{what}[{coord!r}] of gap {name!r} is {value}")
            v[index[coord]] = float(value)
        return v

    if not np.isfinite(constant):
        raise ParameterError(f"`constant` of gap {name!r} must be finite, got {constant!r}")
    return Gap(
        name=name,
        w0=vec(weights, "`weights`"),
        b0=float(constant),
        rot_index=np.zeros(0, dtype=np.int64),
        rot_vec=np.zeros((0, 2)),
        normal=np.array([1.0, 0.0]),
        tangent_w0=vec(tangent or {}, "`tangent`"),
        tangent=np.array([0.0, 1.0]),
    )
