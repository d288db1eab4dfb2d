r"""Stiff springs: the stability check of the explicit step, and the theta method.

The midpoint step evaluates every force at :math:`(q_M, u_A)`. For the linear
springs (stiffness matrix :math:`K = \sum k\, w w^\top`) and dampers
(:math:`C = \sum c\, w w^\top`) of a scene it is the linear map

.. math::

    q_M = q_A + \tfrac{\Delta t}{2} u_A, \qquad
    u_E = u_A - M^{-1}\Delta t\,(K q_M + C u_A), \qquad
    q_E = q_M + \tfrac{\Delta t}{2} u_E ,

which is stable when its spectral radius is at most one; undamped, that is
:math:`\omega \Delta t < 2` for the stiffest mode :math:`\omega^2` of
:math:`K v = \omega^2 M v` (leapfrog's limit). Beyond it a run grows by
orders of magnitude per step (positions of 1e30 m after a few hundred steps)
and no contact can save it. :func:`check_step` tests this once, before a run,
on the scene's springs and dampers at its initial state (restricted to the
motions its bilateral constraints allow), and raises
:class:`~nsdyn.errors.UnstableStep` naming :math:`\omega\Delta t`, the largest
stable step and the remedy. Every path calls it: :func:`nsdyn.simulate`,
:func:`nsdyn.periodic.run_periodic` (so sweeps), and the compiled kernels.

The theta method (Moreau-Jean)
------------------------------
With ``theta`` given, the springs and dampers on affine gaps are taken at

.. math::

    q_\theta = (1 - \theta) q_A + \theta q_E, \qquad
    u_\theta = (1 - \theta) u_A + \theta u_E ,

with :math:`q_E = q_A + \tfrac{\Delta t}{2}(u_A + u_E)` as in the midpoint
step; everything else stays at the midpoint. The velocity update becomes

.. math::

    \hat M (u_E - u_A) = \Delta t\,\big(h_M + f_0 - K q_A - (\theta\Delta t K + C) u_A\big)
    + W \Lambda, \qquad
    \hat M = M + \theta \Delta t \big(\tfrac{\Delta t}{2} K + C\big),

and the contact problem uses the Delassus matrix :math:`W^\top \hat M^{-1} W`
(Moreau-Jean's iteration matrix). For :math:`\theta \ge 1/2` the linear part
is stable for every step; :math:`\theta = 1/2` keeps the energy of undamped
springs exactly (the implicit midpoint rule on them), :math:`\theta = 1`
damps the unresolved modes. Springs on gaps that turn with a body stay
explicit (and are part of the check).
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from nsdyn.contact_step import STICK_MARGIN  # noqa: F401 - the stick test's margin (defined with the test)
from nsdyn.errors import ParameterError, UnstableStep
from nsdyn.forces import ConstantForce, Damper, ForceElement, GapForce, SignalForce, Spring
from nsdyn.scene import ContactKind, Scene

__all__ = [
    "ThetaSprings",
    "check_step",
    "check_theta",
    "amplification",
    "spring_matrices",
    "initially_stuck",
    "unchecked_forces",
]

#: Spectral radius above one by more than this counts as unstable (rounding of the eigenvalues).
RADIUS_TOL = 1e-6


def check_theta(theta: Any) -> float | None:
    """Validate ``theta`` (None, or a number in [0, 1])."""
    if theta is None:
        return None
    if (
        not isinstance(theta, (int, float, np.floating, np.integer))
        or isinstance(theta, bool)
        or not math.isfinite(theta)
        or not 0.0 <= theta <= 1.0
    ):
        raise ParameterError(f"`theta` must be None or a number in [0, 1], got {theta!r}")
    return float(theta)


def _implicit(element: ForceElement, theta: float | None) -> bool:
    return theta is not None and isinstance(element, (Spring, Damper)) and element.gap.is_linear


def spring_matrices(scene: Scene, q: np.ndarray, theta: float | None = None) -> tuple[np.ndarray, ...]:
    """Stiffness and damping matrices of the scene's linear springs and dampers at ``q``.

    Returns
    -------
    K_implicit, C_implicit, K_explicit, C_explicit : ndarray, shape (n, n)
        [N/m, N s/m by coordinate]. The implicit ones are those the theta
        method treats (affine gaps, when ``theta`` is given); a spring on a
        turning gap is linearized along its normal at ``q``.
    """
    n = scene.n
    mats = [np.zeros((n, n)) for _ in range(4)]
    for element in scene.forces:
        if isinstance(element, Spring):
            value, slot = element.k, 0
        elif isinstance(element, Damper):
            value, slot = element.c, 1
        else:
            continue
        w = element.gap.jacobian(q)
        mats[slot + (0 if _implicit(element, theta) else 2)] += value * np.outer(w, w)
    return tuple(mats)


def _free_motions(scene: Scene, q: np.ndarray) -> np.ndarray:
    """An orthonormal basis (n, r) of the velocities the bilateral constraints allow."""
    rows = [c.gap.jacobian(q) for c in scene.contacts if c.kind is ContactKind.BILATERAL]
    if not rows:
        return np.eye(scene.n)
    B = np.array(rows)
    _, s, vt = np.linalg.svd(B)
    rank = int(np.sum(s > s[0] * 1e-12)) if s.size else 0
    return vt[rank:].T


def amplification(
    scene: Scene, dt: float, theta: float | None = None, q: np.ndarray | None = None
) -> np.ndarray:
    """The linear map of one step on the springs and dampers alone, shape (2r, 2r).

    In the coordinates of the motions the bilateral constraints allow (``r``
    of them), acting on ``(q, u)``; for ``theta`` None the explicit midpoint
    step, else the theta method (module docstring).
    """
    q = scene.q0 if q is None else q
    N = _free_motions(scene, q)
    Ki, Ci, Ke, Ce = (N.T @ X @ N for X in spring_matrices(scene, q, theta))
    M = N.T @ scene.mass_matrix @ N
    th = 0.0 if theta is None else theta
    Mhat_inv = np.linalg.inv(M + th * dt * (0.5 * dt * Ki + Ci))
    r = M.shape[0]
    I = np.eye(r)
    # u_E = u + Mhat^-1 dt (-Ki q - (th dt Ki + Ci) u - Ke (q + dt/2 u) - Ce u)
    Uq = -dt * Mhat_inv @ (Ki + Ke)
    Uu = I - dt * Mhat_inv @ (th * dt * Ki + Ci + 0.5 * dt * Ke + Ce)
    Qq = I + 0.5 * dt * Uq
    Qu = 0.5 * dt * (I + Uu)
    return np.block([[Qq, Qu], [Uq, Uu]])


def _radius(scene: Scene, dt: float, theta: float | None) -> float:
    with np.errstate(over="ignore", invalid="ignore"):
        A = amplification(scene, dt, theta)
    if not np.all(np.isfinite(A)):
        return math.inf  # a step so long that the map overflows (a period of 1e300 s) blows up
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _largest_stable_dt(scene: Scene, dt: float, theta: float | None) -> float:
    lo, hi = 0.0, dt
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _radius(scene, mid, theta) <= 1.0 + RADIUS_TOL:
            lo = mid
        else:
            hi = mid
    return lo


#: The largest stable step of each set of springs, dampers, masses and constraints seen in this
#: process (a sweep over a frequency or a field checks each value's step against it).
_CRITICAL: dict[tuple, float] = {}


def _critical_step(scene: Scene, theta: float | None, matrices: tuple) -> float:
    """The largest stable step [s] of the scene's springs and dampers (inf if every step is stable).

    Found once per set of matrices (a doubling search for an unstable step,
    then a bisection of the spectral radius, :func:`_radius`), then looked up:
    the check of a sweep value's step costs a dictionary lookup. The stable
    steps of the explicit and theta schemes on linear springs and dampers are
    an interval from zero; a step near its end is checked exactly anyway.
    """
    rows = [c.gap.jacobian(scene.q0) for c in scene.contacts if c.kind is ContactKind.BILATERAL]
    key = (theta, scene.mass_matrix.tobytes(), np.asarray(rows).tobytes())
    key += tuple(m.tobytes() for m in matrices)
    hit = _CRITICAL.get(key)
    if hit is not None:
        return hit
    K = matrices[0] + matrices[2]
    M_diag = np.diag(scene.mass_matrix)
    scale = float(np.max(np.diag(K)) / np.min(M_diag[M_diag > 0])) if np.any(M_diag > 0) else 0.0
    hi = 1.0 / math.sqrt(scale) if scale > 0 else 1.0
    for _ in range(80):  # an unstable step, or none up to 2^80 times the stiffest scale
        if _radius(scene, hi, theta) > 1.0 + RADIUS_TOL:
            break
        hi *= 2.0
    else:
        hi = math.inf
    if math.isfinite(hi):
        hi = _largest_stable_dt(scene, hi, theta)
    if len(_CRITICAL) >= 256:
        _CRITICAL.clear()
    _CRITICAL[key] = hi
    return hi


def check_step(scene: Scene, dt: float, theta: Any = None) -> float | None:
    """Check, before a run, that steps of ``dt`` [s] are stable for the scene's linear springs and dampers.

    Parameters
    ----------
    scene : Scene
    dt : float
        Time step [s].
    theta : float, optional
        The theta method's parameter (None: the explicit midpoint step).

    Returns
    -------
    float or None
        ``theta``, validated.

    Raises
    ------
    UnstableStep
        If the step's spectral radius exceeds one (module docstring), naming
        :math:`\\omega \\Delta t` of the stiffest mode, the largest stable step
        and the remedies.
    """
    theta = check_theta(theta)
    limits = _SCENE_LIMITS.get(scene)
    limit = None if limits is None else limits.get(theta)
    if limit is None:
        key = _limit_key(scene, theta)
        limit = None if key is None else _LIMIT.get(key)
        if limit is None:
            limit = _stable_limit(scene, theta)
            if key is not None:
                if len(_LIMIT) >= 1024:
                    _LIMIT.clear()
                _LIMIT[key] = limit
        _SCENE_LIMITS.setdefault(scene, {})[theta] = limit
    if dt <= 0.9 * limit:
        return theta  # well inside the stable steps of these springs, dampers and masses
    if _radius(scene, dt, theta) <= 1.0 + RADIUS_TOL:
        return theta
    _refuse(scene, dt, theta, limit)
    return theta


#: :func:`_stable_limit` by :func:`_limit_key`: the check of a sweep value whose springs,
#: dampers, masses and constraints are those of an earlier value is a lookup.
_LIMIT: dict[tuple, float] = {}
#: The limits found for a scene object, by ``theta``: a sweep checks each value's scene when the
#: values are checked and again when it runs, and the second check is a lookup.
_SCENE_LIMITS: weakref.WeakKeyDictionary[Scene, dict[Any, float]] = weakref.WeakKeyDictionary()


def _limit_key(scene: Scene, theta: float | None) -> tuple | None:
    """All that :func:`_stable_limit` reads of ``scene`` and ``theta``; None where a spring,
    damper or bilateral constraint is on a turning gap (its matrices depend on ``q0``)."""
    parts: list[Any] = [theta, scene.mass_matrix.tobytes()]
    for element in scene.forces:
        if isinstance(element, (Spring, Damper)):
            if not element.gap.is_linear:
                return None
            spring = isinstance(element, Spring)
            parts.append((spring, element.k if spring else element.c, element.gap.w0.tobytes()))
    for c in scene.contacts:
        if c.kind is ContactKind.BILATERAL:
            if not c.gap.is_linear:
                return None
            parts.append(c.gap.w0.tobytes())
    return tuple(parts)


def _stable_limit(scene: Scene, theta: float | None) -> float:
    """The largest stable step [s] of the scene's linear springs and dampers (inf if every step
    is stable: none of them, or all treated by the theta method with ``theta >= 0.5``)."""
    Ki, Ci, Ke, Ce = spring_matrices(scene, scene.q0, theta)
    if not (np.any(Ki) or np.any(Ci) or np.any(Ke) or np.any(Ce)):
        return math.inf
    if theta is not None and theta >= 0.5 and not (np.any(Ke) or np.any(Ce)):
        return math.inf  # unconditionally stable
    return _critical_step(scene, theta, (Ki, Ci, Ke, Ce))


def unchecked_forces(scene: Scene) -> str:
    """What a run that blew up adds to its message: the force elements whose stiffness
    :func:`check_step` does not see (every one but the linear springs and dampers and the
    forces that do not depend on the state), or ``""`` if there are none.

    A stiff force law of the gap (a :class:`~nsdyn.forces.GapForce`'s law, a
    :class:`~nsdyn.forces.FunctionForce`, a user force) makes the explicit step unstable as a
    stiff spring does, but its stiffness changes with the state, so it is not refused before
    the run: the run fails where it blows up, and says which forces to look at.
    """
    names = [
        f"{type(e).__name__} {e.name!r}" + (f" ({type(e.law).__name__})" if isinstance(e, GapForce) else "")
        for e in scene.forces
        if not isinstance(e, (Spring, Damper, ConstantForce, SignalForce))
    ]
    if not names:
        return ""
    return (
        f" (the stable step is checked for linear springs and dampers only, not for {', '.join(names)}: "
        "a stiff force law blows up the explicit step as a stiff spring does; try a smaller dt)"
    )


def _refuse(scene: Scene, dt: float, theta: float | None, limit: float) -> None:
    """Raise :class:`UnstableStep` for an unstable ``dt`` (see :func:`check_step`); ``limit`` is
    :func:`_stable_limit`."""
    rho = _radius(scene, dt, theta)
    Ki, Ci, Ke, Ce = spring_matrices(scene, scene.q0, theta)
    N = _free_motions(scene, scene.q0)
    M = N.T @ scene.mass_matrix @ N
    K = N.T @ (Ki + Ke) @ N
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    omega = math.sqrt(max(float(np.max(np.linalg.eigvalsh(Li @ K @ Li.T))), 0.0)) if K.size else 0.0
    # bisected from near the largest stable step: from a step of, say, 1e295 s sixty halvings end at 0
    dt_max = _largest_stable_dt(scene, min(dt, 2.0 * limit), theta)
    scheme = "the explicit midpoint step" if theta is None else f"the theta method with theta = {theta:g}"
    remedy = [f"a step dt <= {dt_max:.4g} s"]
    if scene.period is not None and dt_max > 0:
        remedy.append(
            f"(steps_per_period >= {math.ceil(scene.period / dt_max)} for the period {scene.period:.6g} s)"
        )
    remedy.append(
        "or the implicit treatment of linear springs and dampers, theta = 0.5 "
        "(`theta=0.5` in nsdyn.simulate / MoreauMidpoint / run_periodic, `--theta 0.5` on the command line)"
    )
    raise UnstableStep(
        f"{scheme} is unstable for the linear springs and dampers of scene {scene.name!r}: "
        f"omega*dt = {omega * dt:.4g} for the stiffest mode (omega = {omega:.4g} rad/s, dt = {dt:.4g} s; "
        f"the explicit limit is omega*dt < 2), the step amplifies by {rho:.4g} per step and the run "
        f"would blow up; use " + " ".join(remedy)
    )


class ThetaSprings:
    """The springs and dampers a stepper treats with the theta method (module docstring).

    Parameters
    ----------
    scene : Scene
    dt : float
        Time step [s].
    theta : float
        In [0, 1].

    Attributes
    ----------
    stiffness, damping : ndarray, shape (n, n)
        ``K`` [N/m] and ``C`` [N s/m] of the treated elements.
    offset : ndarray, shape (n,)
        ``f_0`` [N]: the springs' force at ``q = 0``.
    inverse_iteration_matrix : ndarray, shape (n, n)
        :math:`\\hat M^{-1}`.
    """

    def __init__(self, scene: Scene, dt: float, theta: float):
        self.theta = float(theta)
        self.dt = float(dt)
        n = scene.n
        self.stiffness, self.damping, _, _ = spring_matrices(scene, scene.q0, theta)
        self.offset = np.zeros(n)
        for element in scene.forces:
            if _implicit(element, theta) and isinstance(element, Spring):
                self.offset -= element.k * (element.gap.b0 - element.rest) * element.gap.w0
        Mhat = scene.mass_matrix + theta * dt * (0.5 * dt * self.stiffness + self.damping)
        Minv = np.linalg.inv(Mhat)
        self.inverse_iteration_matrix = 0.5 * (Minv + Minv.T)
        self._velocity_matrix = theta * dt * self.stiffness + self.damping

    def treats(self, element: ForceElement) -> bool:
        """True if ``element`` is taken implicitly (a spring or damper on an affine gap)."""
        return _implicit(element, self.theta)

    def force(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:math:`f_0 - K q_A - (\\theta \\Delta t K + C) u_A` [N], shape (n,)."""
        return self.offset - self.stiffness @ q - self._velocity_matrix @ u


def initially_stuck(scene: Scene, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Which frictional contacts start sticking: tangential relative velocity exactly zero, shape
    (n_contacts,).
    """
    out = np.zeros(len(scene.contacts), dtype=bool)
    for i, c in enumerate(scene.contacts):
        if c.frictional:
            out[i] = float(c.gap.tangent_jacobian(q) @ u) - c.surface_velocity == 0.0
    return out
