"""Scenes: bodies, force elements and contacts, built by small builders.

A :class:`SceneBuilder` collects parts; :meth:`SceneBuilder.build` validates
them all at once (one :class:`~nsdyn.errors.ModelError` lists every problem)
and returns a frozen :class:`Scene`. The scene is data: coordinate names, the
constant mass matrix and its inverse, gaps, force elements and contacts as
arrays. The time-stepper consumes it; nothing is global, so several scenes
can live in one process.

Example
-------
>>> import nsdyn
>>> b = nsdyn.SceneBuilder("ball")
>>> ball = b.point_mass("ball", mass=1.0, y="y")
>>> floor = b.ground()
>>> gap = b.gap("floor", floor.point(), ball.point())
>>> b.constant_force("gravity", {"y": -9.81})
>>> b.unilateral("floor", gap, restitution=0.5)
>>> scene = b.build()
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from nsdyn.checks import real_array
from nsdyn.errors import ModelError, ParameterError
from nsdyn.forces import (
    ConstantForce,
    Damper,
    ForceElement,
    FunctionForce,
    GapForce,
    GapLaw,
    SignalForce,
    Spring,
    UserForce,
    check_function,
)
from nsdyn.geometry import (
    Body,
    Gap,
    Ground,
    Point,
    PointMass,
    RigidBody,
    disk_disk_gap,
    disk_line_gap,
    linear_gap,
    point_gap,
)
from nsdyn.observables import (
    Aggregate,
    GapExtremum,
    ImpactCount,
    MeanVelocity,
    Observable,
    VelocityExtremum,
)
from nsdyn.signals import Constant, Signal, as_signal

__all__ = ["ContactKind", "Contact", "Scene", "SceneBuilder", "ACTIVATION_RTOL", "ACTIVATION_ATOL"]

#: Relative part of the default activation tolerance: ``2**-40`` (about 9e-13) of the gap's length scale.
ACTIVATION_RTOL = 2.0**-40
#: The default activation tolerance [m] (a femtometre) of a scene whose gaps all have length scale 0.
ACTIVATION_ATOL = 1e-15


class ContactKind(enum.Enum):
    """Unilateral contacts may open (``g >= 0``); bilateral ones are always closed."""

    UNILATERAL = "unilateral"
    BILATERAL = "bilateral"


@dataclasses.dataclass(frozen=True)
class Contact:
    r"""A contact on a gap.

    Attributes
    ----------
    name : str
    gap : Gap
        Its gap function; the normal direction is ``gap.jacobian(q)``.
    kind : ContactKind
    restitution : float
        Newton's normal restitution coefficient, in [0, 1] (0 for bilateral).
    friction : float
        Coulomb coefficient ``mu >= 0``; 0 means frictionless.
    tangent_restitution : float
        In [0, 1]; 0 by default.
    normal_force : Signal or None
        If given, the friction bound is ``mu * normal_force(t)`` [N] instead of
        ``mu`` times the contact's own normal impulse.
    surface_velocity : float
        Velocity [m/s] of the counter-surface along the tangent (a conveyor
        belt); the tangential relative velocity is
        :math:`\gamma_T = w_T^\top u - v_s`.
    activation_tolerance : float
        A unilateral contact takes part in a step when :math:`g(q_M) \\le`
        this [m] (see :meth:`SceneBuilder.unilateral` for the default).
    static_friction : float or None
        Static coefficient :math:`\\mu_s \\ge \\mu` used in a step after one in
        which the contact stuck; None: :math:`\\mu_s = \\mu` (one coefficient).
    """

    name: str
    gap: Gap
    kind: ContactKind
    restitution: float = 0.0
    friction: float = 0.0
    tangent_restitution: float = 0.0
    normal_force: Signal | None = None
    surface_velocity: float = 0.0
    activation_tolerance: float = 0.0
    static_friction: float | None = None

    @property
    def frictional(self) -> bool:
        """True if the contact has a tangential (friction) part."""
        return self.friction > 0.0 or bool(self.static_friction)

    @property
    def static_coefficient(self) -> float:
        """The friction coefficient of a step after one in which the contact stuck: ``static_friction``,
        or ``friction`` where none is given [-]."""
        return self.friction if self.static_friction is None else self.static_friction


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """A validated, immutable scene (build it with :class:`SceneBuilder`).

    Attributes
    ----------
    name : str
    coordinates : tuple of str
        Names of the generalized coordinates, in the order of ``q``.
    mass_matrix : ndarray, shape (n, n)
        Constant, symmetric positive definite [kg, kg m, kg m^2 by coordinate].
    inverse_mass : ndarray, shape (n, n)
    q0, u0 : ndarray, shape (n,)
        Initial coordinates and velocities.
    forces : tuple of ForceElement
    contacts : tuple of Contact
    gaps : dict of str to Gap
        Named gaps (used by contacts, force elements and observables).
    parameters : dict
        The model parameters the scene was built from (for provenance).
    period : float or None
        The forcing period [s], if the model declares one.
    observables : tuple of Observable
        Per-period observables, if the model declares any (those a stepper or
        kernel evaluates on the states of a period).
    aggregates : tuple of Aggregate
        Per-period combinations of ``observables`` (computed from their values
        after a run, see :mod:`nsdyn.observables`).
    """

    name: str
    coordinates: tuple[str, ...]
    mass_matrix: np.ndarray
    inverse_mass: np.ndarray
    q0: np.ndarray
    u0: np.ndarray
    forces: tuple[ForceElement, ...]
    contacts: tuple[Contact, ...]
    gaps: dict[str, Gap]
    bodies: dict[str, Body]
    parameters: dict[str, Any]
    period: float | None = None
    observables: tuple[Observable, ...] = ()
    aggregates: tuple[Aggregate, ...] = ()

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return len(self.coordinates)

    def index(self, coordinate: str) -> int:
        """Position of a coordinate in ``q``."""
        try:
            return self.coordinates.index(coordinate)
        except ValueError:
            raise ParameterError(
                f"unknown coordinate {coordinate!r}; coordinates are {list(self.coordinates)}"
            ) from None

    def h(self, q: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """The non-contact generalized forces ``h(q, u, t)``, shape (n,)."""
        out = np.zeros(self.n)
        for element in self.forces:
            element.add_to(out, q, u, t)
        return out

    def contact(self, name: str) -> Contact:
        """The contact called ``name``."""
        for c in self.contacts:
            if c.name == name:
                return c
        raise ParameterError(f"unknown contact {name!r}; contacts are {[c.name for c in self.contacts]}")

    def with_initial_state(self, q0: Any = None, u0: Any = None) -> Scene:
        """A copy with another initial state (each given as an array or a name->value dict)."""
        return dataclasses.replace(
            self,
            q0=self._state(q0, self.q0, "q0"),
            u0=self._state(u0, self.u0, "u0"),
        )

    def _state(self, value: Any, default: np.ndarray, what: str) -> np.ndarray:
        if value is None:
            return default.copy()
        if isinstance(value, Mapping):
            out = default.copy()
            for k, v in value.items():
                i = self.index(k)
                if not isinstance(v, (int, float, np.integer, np.floating)):
                    raise ParameterError(f"`{what}`[{k!r}] must be a number, got {v!r}")
                out[i] = float(v)
        else:
            out = real_array(value)
            if out is None:
                raise ParameterError(
                    f"`{what}` must be an array of {self.n} numbers or a dict by coordinate, got {value!r}"
                )
        if out.shape != (self.n,):
            raise ParameterError(f"`{what}` has shape {out.shape}, expected ({self.n},)")
        if not all(map(math.isfinite, out.tolist())):  # (a few numbers: numpy's reduction costs more)
            raise ParameterError(f"`{what}` holds a non-finite value: {out}")
        return out

    @property
    def is_linear(self) -> bool:
        """True if every contact gap is affine (constant contact directions)."""
        return all(c.gap.is_linear for c in self.contacts)

    @property
    def has_static_friction(self) -> bool:
        """True if a contact's static coefficient differs from its kinetic one (the steppers keep
        which contacts stuck)."""
        return any(c.static_coefficient != c.friction for c in self.contacts)

    def kinetic_energy(self, u: np.ndarray) -> float:
        """``u^T M u / 2`` [J]."""
        return 0.5 * float(u @ self.mass_matrix @ u)


def _default_activation(gaps: dict[str, Gap], q0: np.ndarray) -> float:
    """The default activation tolerance [m] of unilateral contacts.

    :math:`2^{-40} L`, ``L`` the largest :meth:`~nsdyn.geometry.Gap.length_scale`
    of the scene's gaps at ``q0``: one length for the whole scene, so that gaps
    between bodies far from the origin (Newton's cradle) and a block at the
    origin on a plane through it are both judged by the rounding of the scene's
    largest coordinates, whatever its units (a nanometre scene as a metre one).
    Where every gap's length scale is 0 (every term of every gap zero at
    ``q0``), :data:`ACTIVATION_ATOL`.
    """
    length = max((g.length_scale(q0) for g in gaps.values()), default=0.0)
    return ACTIVATION_RTOL * length if length > 0 else ACTIVATION_ATOL


def _as_float(value: Any) -> float:
    """``float(value)`` for a number, NaN for anything else (the check that reports it is elsewhere)."""
    return float(value) if isinstance(value, (int, float, np.floating, np.integer)) else math.nan


def _any(a: np.ndarray) -> bool:
    """``a.any()``; for a few numbers, Python's ``any`` (which costs less than numpy's reduction)."""
    return any(a.tolist()) if a.size <= 16 else bool(a.any())


def _finite_number(value: Any) -> bool:
    if type(value) is float:  # the common case, without numpy's scalar machinery
        return math.isfinite(value)
    return isinstance(value, (int, float, np.floating, np.integer)) and bool(np.isfinite(value))


def _force_vector(spec: Mapping[str, float], index: Mapping[str, int], owner: str) -> np.ndarray:
    """A generalized force given by coordinate (``spec``), as a vector in the scene's order, shape (n,)."""
    if not isinstance(spec, Mapping):
        raise ParameterError(
            f"{owner}: `force` must be a mapping from coordinate names to numbers, got {spec!r}"
        )
    v = np.zeros(len(index))
    for c, value in spec.items():
        if c not in index:
            raise ParameterError(f"{owner} names an unknown coordinate {c!r}; coordinates are {list(index)}")
        if not _finite_number(value):
            raise ParameterError(f"{owner}: the value for {c!r} must be finite, got {value!r}")
        v[index[c]] = float(value)
    return v


def _named(spec: Mapping[str, float], index: Mapping[str, int]) -> np.ndarray:
    """The coordinates ``spec`` gives a value for, whatever the value, as a mask, shape (n,)."""
    mask = np.zeros(len(index), dtype=bool)
    mask[[index[c] for c in spec]] = True
    return mask


def _named_gap(gaps: dict[str, Gap], name: str, owner: str) -> Gap:
    if not isinstance(name, str) or name not in gaps:
        raise ParameterError(f"{owner!r} refers to an unknown gap {name!r}; gaps are {list(gaps)}")
    return gaps[name]


# (The parts' makers below are closures over the values given, never over the builder: a
# builder and its scene are then freed as soon as they are dropped, without a garbage collection.)


class SceneBuilder:
    """Collects the parts of a scene; :meth:`build` validates and freezes them.

    Coordinates come from bodies (:meth:`point_mass`, :meth:`rigid_body`) or
    directly, with a full mass matrix (:meth:`coordinates`). Problems are
    collected and reported together by :meth:`build`.
    """

    def __init__(self, name: str = "scene"):
        self.name = name
        self._coords: list[str] = []
        #: (coordinates, block): a block of the mass matrix, shape (k, k), or its diagonal, shape (k,)
        self._mass_blocks: list[tuple[list[str], np.ndarray]] = []
        self._bodies: dict[str, Body] = {}
        self._gap_specs: dict[str, Callable[[Mapping[str, int]], Gap]] = {}
        self._forces: list[tuple[str, Callable[[dict[str, Gap], Mapping[str, int]], ForceElement]]] = []
        self._contacts: list[tuple[str, dict[str, Any]]] = []
        self._q0: dict[str, float] = {}
        self._u0: dict[str, float] = {}
        self._problems: list[str] = []
        self._ground = Ground("ground", None, None, None, (0.0, 0.0, 0.0))
        self.period: float | None = None
        self.parameters: dict[str, Any] = {}
        self._observables: list[Observable] = []

    # -- coordinates and bodies -------------------------------------------------
    def _add_coords(self, names: Sequence[str], owner: str) -> None:
        for c in names:
            if not isinstance(c, str) or not c:
                self._problems.append(f"{owner}: coordinate names must be non-empty strings, got {c!r}")
            elif c in self._coords:
                self._problems.append(f"{owner}: coordinate {c!r} is defined twice")
            else:
                self._coords.append(c)

    def _check_positive(self, owner: str, **values: Any) -> None:
        for k, v in values.items():
            if not _finite_number(v) or v <= 0:
                self._problems.append(f"{owner}: `{k}` must be a finite number > 0, got {v!r}")

    def ground(self) -> Ground:
        """The fixed frame, to attach fixed points to."""
        return self._ground

    def fixed_point(self, x: float = 0.0, y: float = 0.0) -> Point:
        """A fixed point at (x, y) [m]."""
        for k, v in (("x", x), ("y", y)):  # a number that is not finite is reported by build()
            if not isinstance(v, (int, float, np.integer, np.floating)):
                raise ParameterError(f"fixed point: `{k}` must be a number [m], got {v!r}")
        return Point(self._ground, (float(x), float(y)))

    def _position(self, owner: str, position, size: int) -> tuple[float, ...]:
        """``position`` ([m], [m], and [rad] for a body's angle) if it is ``size`` finite numbers;
        else a problem noted and zeros."""
        if type(position) is tuple and len(position) == size and all(type(v) is float for v in position):
            if all(map(math.isfinite, position)):
                return position  # (the common case: finite floats already)
        try:
            ok = len(position) == size and all(map(_finite_number, position))
        except TypeError:  # not a sequence
            ok = False
        if ok:
            return tuple(float(v) for v in position)
        self._problems.append(f"{owner}: `position` must be {size} finite numbers, got {position!r}")
        return (0.0,) * size

    def point_mass(
        self,
        name: str,
        mass: float,
        x: str | None = None,
        y: str | None = None,
        position: tuple[float, float] = (0.0, 0.0),
    ) -> PointMass:
        """A point mass [kg] with coordinates named ``x`` and/or ``y``.

        An axis without a coordinate stays at ``position`` [m].
        """
        owner = f"point mass {name!r}"
        self._check_positive(owner, mass=mass)
        position = self._position(owner, position, 2)
        if x is None and y is None:
            self._problems.append(f"{owner}: give at least one of `x`, `y`")
        coords = [c for c in (x, y) if c is not None]
        self._add_coords(coords, owner)
        if _finite_number(mass):
            self._mass_blocks.append((coords, np.array([float(mass)] * len(coords))))
        body = PointMass(name, x, y, None, (position[0], position[1], 0.0), _as_float(mass))
        self._add_body(body)
        return body

    def rigid_body(
        self,
        name: str,
        mass: float,
        inertia: float,
        x: str | None = None,
        y: str | None = None,
        angle: str | None = None,
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> RigidBody:
        """A planar rigid body: mass [kg], inertia about its centre [kg m^2].

        Coordinates ``x``, ``y`` (centre of mass, m) and ``angle`` (rad); an axis
        without a coordinate stays at ``position``.
        """
        self._check_positive(f"rigid body {name!r}", mass=mass, inertia=inertia)
        position = self._position(f"rigid body {name!r}", position, 3)
        coords = [c for c in (x, y) if c is not None]
        diag = [mass] * len(coords)
        if angle is not None:
            coords.append(angle)
            diag.append(inertia)
        if not coords:
            self._problems.append(f"rigid body {name!r}: give at least one of `x`, `y`, `angle`")
        self._add_coords(coords, f"rigid body {name!r}")
        if all(_finite_number(v) for v in diag):
            self._mass_blocks.append((coords, np.asarray(diag, dtype=float)))
        body = RigidBody(
            name, x, y, angle, tuple(float(p) for p in position), _as_float(mass), _as_float(inertia)
        )
        self._add_body(body)
        return body

    def coordinates(self, names: Sequence[str], mass_matrix: Any) -> None:
        """Coordinates given directly, with their (possibly coupled) mass-matrix block.

        ``mass_matrix`` has shape ``(len(names), len(names))``, symmetric positive definite, in
        kg (kg m, kg m^2 for rotations) by coordinate.
        """
        if isinstance(names, str) or not isinstance(names, Iterable):
            self._problems.append(
                f"coordinates: `names` must be a sequence of coordinate names, got {names!r}"
            )
            return
        names = list(names)
        M = real_array(mass_matrix)
        if M is None:
            self._problems.append(
                f"coordinates {names}: `mass_matrix` must be an array of real numbers, got {mass_matrix!r}"
            )
            return
        if M.shape != (len(names), len(names)):
            self._problems.append(
                f"`mass_matrix` has shape {M.shape} but {len(names)} coordinates {names} were given"
            )
            return
        self._add_coords(names, "coordinates")
        self._mass_blocks.append((names, M))

    def _add_body(self, body: Body) -> None:
        if body.name in self._bodies:
            self._problems.append(f"body {body.name!r} is defined twice")
        self._bodies[body.name] = body

    # -- gaps ---------------------------------------------------------------------
    def _add_gap(self, name: str, spec: Callable[[Mapping[str, int]], Gap]) -> str:
        if name in self._gap_specs:
            self._problems.append(f"gap {name!r} is defined twice")
        self._gap_specs[name] = spec
        return name

    def gap(
        self,
        name: str,
        a: Point,
        b: Point,
        normal: Sequence[float] = (0.0, 1.0),
        offset: float = 0.0,
        tangent: Sequence[float] | None = None,
    ) -> str:
        """The gap ``normal . (p_b - p_a) - offset`` [m] from point ``a`` to point ``b``.

        ``tangent`` defaults to the normal turned clockwise by 90 degrees (the
        floor normal (0, 1) gets the tangent (1, 0)). Returns the gap's name.
        """
        return self._add_gap(name, lambda index: point_gap(name, a, b, normal, offset, tangent, index))

    def linear_gap(
        self,
        name: str,
        weights: Mapping[str, float],
        constant: float = 0.0,
        tangent: Mapping[str, float] | None = None,
    ) -> str:
        """An affine gap written on coordinates: ``sum weights[c] * q[c] + constant`` [m].

        ``tangent`` gives the tangent direction ``w_T`` by coordinate, if a
        contact on this gap has friction. Returns the gap's name.
        """
        return self._add_gap(name, lambda index: linear_gap(name, weights, constant, tangent, index))

    def disk_line_gap(
        self,
        name: str,
        disk: Body,
        radius: float,
        point: Sequence[float] = (0.0, 0.0),
        normal: Sequence[float] = (0.0, 1.0),
    ) -> str:
        """The gap between a disk of ``radius`` [m] centred on ``disk``'s origin and a fixed line.

        The line passes through ``point`` [m] with unit ``normal`` towards the
        disk; the contact point and the tangential velocity follow the disk's
        rotation (see :func:`nsdyn.geometry.disk_line_gap`), so a rolling disk
        needs no gap derived by hand. Returns the gap's name.
        """
        return self._add_gap(name, lambda index: disk_line_gap(name, disk, radius, point, normal, index))

    def disk_gap(self, name: str, a: Body, radius_a: float, b: Body, radius_b: float) -> str:
        """The gap ``|c_b - c_a| - R_a - R_b`` [m] between two disks centred on their bodies' origins.

        Normal and tangent follow the line of centres and the tangential
        velocity includes both spins (:class:`nsdyn.geometry.DiskDiskGap`).
        Either body may be the ground (a fixed disk). Returns the gap's name.
        """
        return self._add_gap(name, lambda index: disk_disk_gap(name, a, radius_a, b, radius_b, index))

    # -- force elements -----------------------------------------------------------
    def constant_force(self, name: str, force: Mapping[str, float]) -> None:
        """A constant generalized force by coordinate [N or N m] (gravity, a preload)."""

        def make(gaps, index):
            vector = _force_vector(force, index, f"force {name!r}")
            return ConstantForce(name, vector, _named(force, index))

        self._forces.append((name, make))

    def signal_force(self, name: str, force: Mapping[str, float], signal: Signal | float) -> None:
        """A generalized force by coordinate [N or N m] scaled by a time signal."""
        sig = as_signal(signal)

        def make(gaps, index):
            vector = _force_vector(force, index, f"force {name!r}")
            return SignalForce(name, vector, sig, _named(force, index))

        self._forces.append((name, make))

    def spring(self, name: str, gap: str, stiffness: float, rest: float = 0.0) -> None:
        """A linear spring on a gap: stiffness [N/m], rest gap [m]."""
        self._check_positive(f"spring {name!r}", stiffness=stiffness)
        if not _finite_number(rest):
            self._problems.append(f"spring {name!r}: `rest` must be finite, got {rest!r}")
        self._forces.append(
            (
                name,
                lambda gaps, index: Spring(
                    name, _named_gap(gaps, gap, name), _as_float(stiffness), _as_float(rest)
                ),
            )
        )

    def damper(self, name: str, gap: str, damping: float) -> None:
        """A linear damper on a gap: damping [N s/m], >= 0."""
        if not _finite_number(damping) or damping < 0:
            self._problems.append(f"damper {name!r}: `damping` must be finite and >= 0, got {damping!r}")
        self._forces.append(
            (name, lambda gaps, index: Damper(name, _named_gap(gaps, gap, name), _as_float(damping)))
        )

    def gap_force(self, name: str, gap: str, law: GapLaw, signal: Signal | float = 1.0) -> None:
        """A force along a gap, ``law(g) * signal(t)`` [N], positive pushing the gap open."""
        sig = as_signal(signal)
        if not isinstance(law, GapLaw):
            self._problems.append(
                f"gap force {name!r}: `law` must be a GapLaw (RationalAttraction, FunctionLaw), got {law!r}"
            )
            return
        self._forces.append((name, lambda gaps, index: GapForce(name, _named_gap(gaps, gap, name), law, sig)))

    def function_force(self, name: str, gap: str, func, params=()) -> None:
        """A force law along a gap, ``func(g, v, t, *params)`` [N] (see :class:`~nsdyn.forces.FunctionForce`).

        ``func`` is a plain function of floats (gap [m], gap rate [m/s], time [s], then the
        parameters); written so that numba compiles it, it runs in the compiled kernels.
        """
        try:
            values = check_function(f"function force {name!r}", func, params)
        except ParameterError as exc:
            self._problems.append(str(exc))
            return
        self._forces.append(
            (name, lambda gaps, index: FunctionForce(name, _named_gap(gaps, gap, name), func, values))
        )

    def user_force(
        self,
        name: str,
        func: Callable[[np.ndarray, np.ndarray, float], np.ndarray],
        acts_on: Sequence[str],
    ) -> None:
        """A user force ``func(q, u, t) -> (n,)`` acting on the coordinates ``acts_on``.

        ``q``, ``u`` and the result have shape ``(n,)``, in the scene's coordinate order; the
        result is a generalized force [N, or N m on a rotation], nonzero only on ``acts_on``.
        """
        if not callable(func):
            self._problems.append(f"user force {name!r}: `func` must be callable, got {func!r}")
        if isinstance(acts_on, str) or not isinstance(acts_on, Iterable):
            self._problems.append(
                f"user force {name!r}: `acts_on` must be a sequence of coordinate names, got {acts_on!r}"
            )
            acts_on = ()

        def make(gaps, index):
            mask = np.zeros(len(index), dtype=bool)
            for c in acts_on:
                if c not in index:
                    raise ParameterError(f"user force {name!r} acts on unknown coordinate {c!r}")
                mask[index[c]] = True
            return UserForce(name, func, mask)

        self._forces.append((name, make))

    # -- contacts -----------------------------------------------------------------
    def unilateral(
        self,
        name: str,
        gap: str,
        restitution: float = 0.0,
        friction: float = 0.0,
        tangent_restitution: float = 0.0,
        normal_force: Signal | float | None = None,
        surface_velocity: float = 0.0,
        static_friction: float | None = None,
        activation_tolerance: float | None = None,
    ) -> None:
        """A unilateral contact ``g >= 0`` with Newton restitution and optional Coulomb friction.

        Parameters
        ----------
        restitution : float
            Normal restitution in [0, 1].
        friction : float
            Coulomb coefficient mu >= 0 (the kinetic one when ``static_friction`` is given).
        tangent_restitution : float
            In [0, 1].
        normal_force : Signal or float, optional
            A given normal force [N] for the friction bound, >= 0: :meth:`build`
            rejects a signal whose least value (:meth:`nsdyn.signals.Signal.bounds`)
            is negative; any other signal is checked where a step uses it (a
            negative value stops the run with a :class:`~nsdyn.StepFailure`).
        surface_velocity : float
            Velocity of the counter-surface along the tangent [m/s].
        static_friction : float, optional
            Static coefficient :math:`\\mu_s \\ge \\mu`: the bound of a step that
            follows a step in which the contact stuck (its tangential impulse
            strictly inside the bound), or the first step of a contact at rest.
        activation_tolerance : float, optional
            The contact takes part in a step when :math:`g(q_M) \\le` this [m].
            Default: :math:`2^{-40} L` with ``L`` the largest gap length
            scale of the scene at its initial state (:math:`10^{-15}` m where
            ``L`` = 0)
            (:meth:`nsdyn.geometry.Gap.length_scale`: the magnitude of the terms
            that make up a gap), so that a gap that is zero in exact arithmetic
            is closed whatever the rounding of the positions, and one physical
            scene gives one answer. 0 restores the bare test ``g <= 0``.
        """
        self._contacts.append(
            (
                name,
                dict(
                    gap=gap,
                    kind=ContactKind.UNILATERAL,
                    restitution=restitution,
                    friction=friction,
                    tangent_restitution=tangent_restitution,
                    normal_force=normal_force,
                    surface_velocity=surface_velocity,
                    static_friction=static_friction,
                    activation_tolerance=activation_tolerance,
                ),
            )
        )

    def bilateral(
        self,
        name: str,
        gap: str,
        friction: float = 0.0,
        tangent_restitution: float = 0.0,
        normal_force: Signal | float | None = None,
        surface_velocity: float = 0.0,
    ) -> None:
        """A bilateral contact ``g = 0`` (impulse of either sign), optionally with friction.

        With friction and no ``normal_force``, the bound is ``mu |Lambda_N|``; a
        ``normal_force`` [N] (Signal or float, >= 0, checked as for :meth:`unilateral`)
        gives the bound ``mu N(t) dt`` instead. ``friction`` >= 0,
        ``tangent_restitution`` in [0, 1], ``surface_velocity`` [m/s] as for
        :meth:`unilateral`.
        """
        self._contacts.append(
            (
                name,
                dict(
                    gap=gap,
                    kind=ContactKind.BILATERAL,
                    restitution=0.0,
                    friction=friction,
                    tangent_restitution=tangent_restitution,
                    normal_force=normal_force,
                    surface_velocity=surface_velocity,
                    static_friction=None,
                    activation_tolerance=0.0,
                ),
            )
        )

    # -- initial state, period, observables -------------------------------------
    def initial(self, q: Mapping[str, float] | None = None, u: Mapping[str, float] | None = None) -> None:
        """Initial coordinates [m, rad] and velocities [m/s, rad/s] by name (others start at 0)."""
        for what, values in (("q", q), ("u", u)):
            if values is not None and not isinstance(values, Mapping):
                raise ParameterError(
                    f"initial: `{what}` must be a mapping from coordinate names to numbers, got {values!r}"
                )
        self._q0.update(q or {})
        self._u0.update(u or {})

    def observable(self, observable: Observable) -> None:
        """Declare a per-period observable (see :mod:`nsdyn.observables`).

        An :class:`~nsdyn.observables.Aggregate` goes to the scene's
        ``aggregates``; its parts must be declared before it.
        """
        self._observables.append(observable)

    # -- build ----------------------------------------------------------------------
    def build(self) -> Scene:
        """Validate every part and return the frozen :class:`Scene`.

        Raises
        ------
        ModelError
            Listing every problem found.
        """
        problems = list(self._problems)
        index = {c: i for i, c in enumerate(self._coords)}
        n = len(self._coords)
        if n == 0:
            problems.append("the scene has no coordinates")
        blocks = [(names, block) for names, block in self._mass_blocks if all(c in index for c in names)]
        # the mass matrix is diagonal where every block is (point masses, bodies on principal axes)
        diagonal = all(block.ndim == 1 for _, block in blocks)
        Minv = np.zeros((n, n))
        if n and diagonal:
            # (a few numbers: Python's arithmetic and tests cost less than numpy's calls)
            masses = [0.0] * n
            for names, block in blocks:
                for c, mass in zip(names, block.tolist(), strict=True):
                    masses[index[c]] = mass
            M = np.diag(masses)
            if not all(map(math.isfinite, masses)):
                problems.append(f"the mass matrix holds a non-finite value:\n{M}")
            elif min(masses) > 0:
                Minv = np.diag([1.0 / mass for mass in masses])  # (IEEE division, as numpy's)
            else:
                problems.append(f"the mass matrix is not positive definite (eigenvalues {np.sort(masses)})")
        else:
            M = np.zeros((n, n))
            for names, block in blocks:
                ids = [index[c] for c in names]
                if block.ndim == 1:  # the diagonal of a body's block
                    M[ids, ids] = block
                else:
                    M[np.ix_(ids, ids)] = block
        if n and not diagonal:
            if not np.all(np.isfinite(M)):
                problems.append(f"the mass matrix holds a non-finite value:\n{M}")
            elif not np.all(np.abs(M - M.T) <= 1e-12 * np.abs(M.T)):
                problems.append(f"the mass matrix is not symmetric:\n{M}")
            elif not np.count_nonzero(M - np.diag(d := np.diagonal(M))):
                # point masses and bodies on principal axes: the inverse of a diagonal
                if np.all(d > 0):
                    Minv = np.diag(1.0 / d)
                else:
                    problems.append(f"the mass matrix is not positive definite (eigenvalues {np.sort(d)})")
            else:
                try:
                    L = np.linalg.cholesky(M)
                    Minv = np.linalg.inv(M)
                    Minv = 0.5 * (Minv + Minv.T)
                    del L
                except np.linalg.LinAlgError:
                    eig = np.linalg.eigvalsh(M)
                    problems.append(f"the mass matrix is not positive definite (eigenvalues {eig})")
        gaps: dict[str, Gap] = {}
        for gname, spec in self._gap_specs.items():
            try:
                gaps[gname] = spec(index)
            except (ParameterError, KeyError) as exc:
                problems.append(str(exc))
        forces: list[ForceElement] = []
        seen: set[str] = set()
        for fname, make in self._forces:
            if fname in seen:
                problems.append(f"force element {fname!r} is defined twice")
            seen.add(fname)
            try:
                forces.append(make(gaps, index))
            except ParameterError as exc:
                problems.append(str(exc))
        q0 = np.zeros(n)
        u0 = np.zeros(n)
        for what, values, target in (("initial q", self._q0, q0), ("initial u", self._u0, u0)):
            for c, v in values.items():
                if c not in index:
                    problems.append(
                        f"{what} names an unknown coordinate {c!r}; coordinates are {self._coords}"
                    )
                elif not _finite_number(v):
                    problems.append(f"{what}[{c!r}] must be finite, got {v!r}")
                else:
                    target[index[c]] = float(v)
        default_tol = None  # the default activation tolerance, made where a contact needs it
        contacts: list[Contact] = []
        seen = set()
        for cname, spec in self._contacts:
            owner = f"contact {cname!r}"
            if cname in seen:
                problems.append(f"{owner} is defined twice")
            seen.add(cname)
            eps, mu, eps_t = spec["restitution"], spec["friction"], spec["tangent_restitution"]
            if not _finite_number(eps) or not 0.0 <= eps <= 1.0:
                problems.append(f"{owner}: `restitution` must be in [0, 1], got {eps!r}")
            if not _finite_number(mu) or mu < 0:
                problems.append(f"{owner}: `friction` must be finite and >= 0, got {mu!r}")
            if not _finite_number(eps_t) or not 0.0 <= eps_t <= 1.0:
                problems.append(f"{owner}: `tangent_restitution` must be in [0, 1], got {eps_t!r}")
            vs = spec["surface_velocity"]
            if not _finite_number(vs):
                problems.append(f"{owner}: `surface_velocity` must be finite, got {vs!r}")
                vs = 0.0
            nf = spec["normal_force"]
            try:
                nf = None if nf is None else as_signal(nf)
            except ParameterError as exc:
                problems.append(f"{owner}: `normal_force`: {exc}")
                nf = None
            # a signal whose least value is known is checked here; any other one at each step
            bounds = None if nf is None else nf.bounds()
            if bounds is not None and bounds[0] < 0:
                value = nf.level if isinstance(nf, Constant) else f"{nf!r}, whose least value is {bounds[0]}"
                problems.append(f"{owner}: `normal_force` must be >= 0 [N], got {value}")
            if not isinstance(spec["gap"], str):
                problems.append(f"{owner}: `gap` must be the name of a gap, got {spec['gap']!r}")
                continue
            if spec["gap"] not in gaps:
                if spec["gap"] not in self._gap_specs:
                    problems.append(
                        f"{owner} refers to an unknown gap {spec['gap']!r}; gaps are {list(gaps)}"
                    )
                continue
            mu_s = spec["static_friction"]
            if mu_s is not None and (not _finite_number(mu_s) or (_finite_number(mu) and mu_s < mu)):
                problems.append(
                    f"{owner}: `static_friction` must be finite and >= `friction` = {mu!r}, got {mu_s!r}"
                )
                mu_s = None
            tol = spec["activation_tolerance"]
            if tol is not None and (not _finite_number(tol) or tol < 0):
                problems.append(f"{owner}: `activation_tolerance` must be finite and >= 0 [m], got {tol!r}")
                tol = None
            if tol is None and spec["kind"] is ContactKind.UNILATERAL:
                if default_tol is None:
                    default_tol = _default_activation(gaps, q0)
                tol = default_tol
            gap = gaps[spec["gap"]]
            if _finite_number(mu) and mu > 0 and gap.is_linear and not _any(gap.tangent_w0):
                problems.append(f"{owner} has friction but its gap {gap.name!r} has no tangent direction")
            if gap.is_linear and not _any(gap.w0):
                problems.append(f"{owner}: its gap {gap.name!r} does not depend on any coordinate")
            contacts.append(
                Contact(
                    cname,
                    gap,
                    spec["kind"],
                    float(eps) if _finite_number(eps) else 0.0,
                    float(mu) if _finite_number(mu) else 0.0,
                    float(eps_t) if _finite_number(eps_t) else 0.0,
                    nf,
                    float(vs),
                    -1.0 if tol is None else float(tol),
                    None if mu_s is None or mu_s == mu else float(mu_s),
                )
            )
        if self.period is not None and (not _finite_number(self.period) or self.period <= 0):
            problems.append(f"`period` must be a finite number > 0, got {self.period!r}")
        names = set()
        units: dict[str, str] = {}
        for obs in self._observables:
            if not isinstance(obs, Observable):
                problems.append(f"observable {obs!r} is not an nsdyn.observables.Observable")
                continue
            if obs.name in names:
                problems.append(f"observable {obs.name!r} is declared twice")
            names.add(obs.name)
            if isinstance(obs, Aggregate):
                unknown = [p for p in obs.parts if p not in units]
                if not obs.parts or unknown:
                    problems.append(
                        f"aggregate {obs.name!r} combines {list(obs.parts)}: give observables declared "
                        f"before it (not aggregates), got unknown {unknown}"
                    )
                elif {units[p] for p in obs.parts} != {obs.unit}:
                    problems.append(
                        f"aggregate {obs.name!r} has unit {obs.unit!r} but its parts have units "
                        f"{sorted({units[p] for p in obs.parts})}"
                    )
                continue
            units[obs.name] = obs.unit
            if isinstance(obs, (MeanVelocity, VelocityExtremum)) and obs.coordinate not in index:
                problems.append(f"observable {obs.name!r} names an unknown coordinate {obs.coordinate!r}")
            if isinstance(obs, GapExtremum) and obs.gap not in gaps:
                problems.append(f"observable {obs.name!r} names an unknown gap {obs.gap!r}")
            if isinstance(obs, ImpactCount):
                kind = {c.name: c.kind for c in contacts}.get(obs.contact)
                if kind is None:
                    problems.append(f"observable {obs.name!r} names an unknown contact {obs.contact!r}")
                elif kind is ContactKind.BILATERAL:
                    problems.append(
                        f"observable {obs.name!r} counts the impacts of contact {obs.contact!r}, which is "
                        "bilateral (always closed: it has no impacts); give a unilateral contact"
                    )
        if self._observables and self.period is None:
            problems.append("the scene declares observables per period but no `period`")
        if problems:
            raise ModelError(problems)
        return Scene(
            name=self.name,
            coordinates=tuple(self._coords),
            mass_matrix=M,
            inverse_mass=Minv,
            q0=q0,
            u0=u0,
            forces=tuple(forces),
            contacts=tuple(contacts),
            gaps=gaps,
            bodies=dict(self._bodies),
            parameters=dict(self.parameters),
            period=None if self.period is None else float(self.period),
            observables=tuple(o for o in self._observables if not isinstance(o, Aggregate)),
            aggregates=tuple(o for o in self._observables if isinstance(o, Aggregate)),
        )
