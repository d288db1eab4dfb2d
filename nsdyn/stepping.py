"""Moreau's midpoint time-stepping (the reference Python path).

One step from :math:`(t_A, q_A, u_A)` to :math:`t_E = t_A + \\Delta t`:

.. math::

    q_M &= q_A + \\tfrac{\\Delta t}{2} u_A, \\qquad t_M = t_A + \\tfrac{\\Delta t}{2} \\\\
    h_M &= h(q_M, u_A, t_M) \\\\
    I &= \\{ i \\text{ unilateral} : g_i(q_M) \\le \\tau_i \\} \\cup \\{ \\text{bilateral} \\} \\\\
    u_E &= u_A + M^{-1} \\big( h_M \\Delta t + W_I \\Lambda_I \\big) \\\\
    q_E &= q_M + \\tfrac{\\Delta t}{2} u_E

with the impulses :math:`\\Lambda_I` from the contact problem
(:mod:`nsdyn.contact_problem`). A step whose contact problem the solver does
not solve raises :class:`~nsdyn.errors.StepFailure` (naming the time, the active
contacts and the solver's report), unless a ``fallback`` solver is given and
succeeds.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from typing import Any

import numpy as np

from nsdyn.checks import machine_memory
from nsdyn.contact_problem import ContactProblem, ContactSolution
from nsdyn.contact_step import Slot, n_sign_candidates, sign_candidate, solve_step, sticking
from nsdyn.errors import NsdynError, ParameterError, StepFailure
from nsdyn.forces import ConstantForce
from nsdyn.results import Stats, Trajectory
from nsdyn.scene import ContactKind, Scene
from nsdyn.solvers import LCPSolver, Status, get_solver
from nsdyn.solvers.kernels import Code
from nsdyn.stability import ThetaSprings, check_step, initially_stuck, unchecked_forces

__all__ = ["MoreauMidpoint", "simulate", "DEFAULT_SOLVER", "check_stuck"]

#: The solver used when none is named.
DEFAULT_SOLVER = "enum"


def check_scene(scene: Any) -> None:
    """Refuse anything but a built :class:`~nsdyn.Scene` (``SceneBuilder.build()``)."""
    if not isinstance(scene, Scene):
        raise ParameterError(
            f"`scene` must be an nsdyn.Scene (from SceneBuilder.build() or a model's build()), got {scene!r}"
        )


def check_dt(dt: Any) -> float:
    """Validate a time step [s]."""
    number = isinstance(dt, (int, float, np.floating)) and not isinstance(dt, bool)
    if not number or not math.isfinite(dt) or dt <= 0:
        raise ParameterError(f"`dt` must be a finite number > 0 [s], got {dt!r}")
    return float(dt)


#: The largest count of steps, periods or rows: what the compiled kernels' 64-bit integers hold.
MAX_COUNT = 2**63 - 1


def check_count(name: str, value: Any, minimum: int) -> int:
    """Validate a count (an integer, not a bool, ``>= minimum`` and at most :data:`MAX_COUNT`);
    the error names ``name`` and the value."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < minimum:
        raise ParameterError(f"`{name}` must be an integer >= {minimum}, got {value!r}")
    if value > MAX_COUNT:
        raise ParameterError(f"`{name}` must be at most 2**63 - 1, got {value!r}")
    return int(value)


def check_recording(
    n_steps: Any, t0: Any, record_every: Any, record_impulses: bool
) -> tuple[int, float, int]:
    """Validate what a run records: ``(n_steps, t0 [s], record_every)``.

    Shared by :meth:`MoreauMidpoint.run`, :func:`simulate` and the compiled path.
    """
    n_steps = check_count("n_steps", n_steps, 0)
    record_every = check_count("record_every", record_every, 1)
    if not isinstance(record_impulses, (bool, np.bool_)):
        raise ParameterError(f"`record_impulses` must be True or False, got {record_impulses!r}")
    if record_impulses and record_every != 1:
        raise ParameterError("`record_impulses` needs `record_every` = 1")
    if not isinstance(t0, (int, float, np.floating)) or not math.isfinite(t0):
        raise ParameterError(f"`t0` must be finite, got {t0!r}")
    return n_steps, float(t0), record_every


def check_record_size(
    n_steps: int, record_every: int, n: int, n_contacts: int, record_impulses: bool
) -> None:
    """Refuse a run whose recording would take more than half of this machine's memory (before
    anything is allocated: the allocation would fail, or swap, only after the setup)."""
    rows = n_steps // record_every + 2
    need = 8 * rows * (2 * n + 1)
    if record_impulses:
        need += n_steps * n_contacts * 18  # two float impulses, the active and stuck flags
    memory = machine_memory()
    if memory and need > memory // 2:
        raise ParameterError(
            f"recording `steps` = {n_steps} with `record_every` = {record_every} needs "
            f"{need / 2**30:.3g} GiB, more than half of this machine's {memory / 2**30:.1f} GiB: "
            "give fewer steps or a larger `record_every`"
        )


def check_duration(dt: Any, t_end: Any, steps: Any, t0: Any) -> tuple[float, int]:
    """``(dt [s], number of steps)`` from ``dt`` and exactly one of ``t_end`` [s] and ``steps``.

    The number of steps for ``t_end`` is ``round((t_end - t0) / dt)``.
    """
    dt = check_dt(dt)
    if (t_end is None) == (steps is None):
        raise ParameterError("give exactly one of `t_end` and `steps`")
    if not isinstance(t0, (int, float, np.floating)) or not math.isfinite(t0):
        raise ParameterError(f"`t0` must be finite, got {t0!r}")
    if t_end is not None:
        if not isinstance(t_end, (int, float, np.floating)) or not math.isfinite(t_end) or t_end < t0:
            raise ParameterError(f"`t_end` must be a finite number >= t0 = {t0} [s], got {t_end!r}")
        ratio = (t_end - t0) / dt
        if not ratio <= MAX_COUNT:
            raise ParameterError(
                f"(`t_end` - t0) / `dt` = {ratio:.6g} steps is more than 2**63 - 1: "
                f"give a larger `dt` = {dt!r} or an earlier `t_end` = {t_end!r}"
            )
        steps = int(round(ratio))
        if steps == 0 and t_end > t0:
            raise ParameterError(
                f"`t_end` - t0 = {t_end - t0:.6g} s is less than half a step of `dt` = {dt:.6g} s: "
                "no step would run; give a smaller `dt` or a later `t_end`"
            )
    return dt, check_count("steps", steps, 0)


@dataclasses.dataclass
class StepInfo:
    """What one step did: the active contacts and their impulses (scratch, reused)."""

    active: np.ndarray
    impulse_normal: np.ndarray
    impulse_tangent: np.ndarray


@dataclasses.dataclass
class _ActiveSet:
    """The rows of one active set: contacts ``a``, frictional ``f``, and their constant data."""

    a: np.ndarray
    f: np.ndarray
    eps: np.ndarray
    surface: np.ndarray | None
    normal_of: np.ndarray
    given: list
    bilateral: np.ndarray
    mu: np.ndarray
    names: tuple
    Wt: np.ndarray | None = None
    MinvW: np.ndarray | None = None
    G: np.ndarray | None = None


@functools.lru_cache(maxsize=64)
def _takes_warm_start_type(cls: type) -> bool:
    try:
        return "impulse0" in inspect.signature(cls.solve_contact).parameters
    except (TypeError, ValueError):  # pragma: no cover - no signature
        return False


def _takes_warm_start(solver: LCPSolver) -> bool:
    """Whether ``solver.solve_contact`` accepts ``impulse0`` (every nsdyn solver does)."""
    return _takes_warm_start_type(type(solver))


class MoreauMidpoint:
    """Moreau's midpoint time-stepper for a :class:`~nsdyn.scene.Scene`.

    Parameters
    ----------
    scene : Scene
    dt : float
        Time step [s].
    solver : str or LCPSolver
        The contact solver (a registry name or an object).
    fallback : str or LCPSolver, optional
        A second solver tried when the first fails.
    theta : float, optional
        In [0, 1]: treat the linear springs and dampers on affine gaps with
        Moreau-Jean's theta method (:mod:`nsdyn.stability`; 1/2 keeps their
        energy, stable for any step). None: every force at the midpoint
        (explicit), after a check that the step is stable
        (:func:`nsdyn.stability.check_step`).
    """

    def __init__(
        self,
        scene: Scene,
        dt: float,
        solver: str | LCPSolver = DEFAULT_SOLVER,
        fallback: str | LCPSolver | None = None,
        theta: float | None = None,
    ):
        check_scene(scene)
        self.scene = scene
        self.dt = check_dt(dt)
        self.solver = get_solver(solver)
        self.fallback = None if fallback is None else get_solver(fallback)
        # the compiled contact step (nsdyn.contact_step.solve_step) where both solvers have one
        form = self.solver.compiled_form()
        form2 = None if self.fallback is None else self.fallback.compiled_form()
        self._compiled = form is not None and (self.fallback is None or form2 is not None)
        if self._compiled:
            self._kind, self._opt = int(form[0]), form[1]
            self._kind2, self._opt2 = (-1, form[1]) if form2 is None else (int(form2[0]), form2[1])
        self._kstats = np.zeros(len(Slot))
        self._sets: dict[bytes, _ActiveSet] = {}
        n, nc = scene.n, len(scene.contacts)
        self._Minv = scene.inverse_mass
        self._h_const = np.zeros(n)
        self._dynamic = []
        # the linear springs and dampers of the theta method, and the iteration matrix's inverse
        self._theta = check_step(scene, self.dt, theta)
        implicit = ThetaSprings(scene, self.dt, self._theta) if self._theta is not None else None
        self._implicit = implicit
        if implicit is not None:
            self._Minv = implicit.inverse_iteration_matrix
        for element in scene.forces:
            if implicit is not None and implicit.treats(element):
                continue
            if isinstance(element, ConstantForce):
                self._h_const += element.force
            else:
                self._dynamic.append(element)
        contacts = scene.contacts
        self._names = tuple(c.name for c in contacts)
        self._bilateral = np.array([c.kind is ContactKind.BILATERAL for c in contacts], dtype=bool)
        self._frictional = np.array([c.frictional for c in contacts], dtype=bool)
        self._eps = np.array([c.restitution for c in contacts])
        self._eps_t = np.array([c.tangent_restitution for c in contacts])
        self._mu = np.array([c.friction for c in contacts])
        self._normal_force = [c.normal_force for c in contacts]
        self._surface_velocity = np.array([c.surface_velocity for c in contacts])
        self._activation = np.array([c.activation_tolerance for c in contacts])
        # static friction: mu_s in a step after one in which the contact stuck
        self._mu_s = np.array([c.static_coefficient for c in contacts])
        self._has_static = scene.has_static_friction
        # carried from step to step and run to run (as the warm start); None until the first step,
        # which sets it from its own state (initially_stuck), or a run's `stuck0`
        self._stuck: np.ndarray | None = None
        # expected sign of the normal impulse of bilateral frictional contacts
        self._sign = np.ones(nc)
        self._linear = scene.is_linear
        if self._linear:
            self._WN = np.column_stack([c.gap.w0 for c in contacts]) if nc else np.zeros((n, 0))
            self._WT = np.column_stack([c.gap.tangent_w0 for c in contacts]) if nc else np.zeros((n, 0))
            self._b = np.array([c.gap.b0 for c in contacts])
            W = np.hstack([self._WN, self._WT])
            self._MinvW = self._Minv @ W
            self._G_all = W.T @ self._MinvW
        self.stats = Stats()
        self.info = StepInfo(np.zeros(nc, dtype=bool), np.zeros(nc), np.zeros(nc))
        # impulses of the last step [N s] (0 where a contact was not active): the warm start
        self._last_normal = np.zeros(nc)
        self._last_tangent = np.zeros(nc)

    # -- one step ---------------------------------------------------------------------
    def forces(self, q: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """``h(q, u, t)`` [N], shape (n,)."""
        h = self._h_const.copy()
        for element in self._dynamic:
            try:
                element.add_to(h, q, u, t)
            except NsdynError:
                raise
            except Exception as exc:  # a researcher's law raised: name it and the step
                start = t - 0.5 * self.dt  # t is the step's midpoint
                raise StepFailure(
                    f"force element {element.name!r} failed in the step at t = {start:.9g} s: "
                    f"{type(exc).__name__}: {exc}",
                    start,
                    (),
                ) from exc
        return h

    def gaps(self, q: np.ndarray) -> np.ndarray:
        """Gap of every contact at ``q`` [m], shape (n_contacts,)."""
        if self._linear:
            return self._WN.T @ q + self._b
        return np.array([c.gap.value(q) for c in self.scene.contacts])

    def step(self, t: float, q: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step from ``(t, q, u)``; returns ``(q_E, u_E)``. ``self.info`` tells what happened."""
        dt = self.dt
        qM = q + 0.5 * dt * u
        tM = t + 0.5 * dt
        h = self.forces(qM, u, tM)
        if self._implicit is not None:
            h = h + self._implicit.force(q, u)
        u_free = u + self._Minv @ (h * dt)
        info = self.info
        # the warm start of iterative solvers: this step's impulses start from the last step's
        self._last_normal[:] = info.impulse_normal
        self._last_tangent[:] = info.impulse_tangent
        info.impulse_normal[:] = 0.0
        info.impulse_tangent[:] = 0.0
        nc = len(self._names)
        if nc:
            active = self._bilateral | (self.gaps(qM) <= self._activation)
        else:
            active = np.zeros(0, dtype=bool)
        info.active[:] = active
        if self._has_static:
            if self._stuck is None:  # the first step: a contact at rest starts stuck
                self._stuck = initially_stuck(self.scene, q, u)
            self._stuck &= active  # an open contact has nothing to stick to
        if active.any():
            u_free = u_free + self._contact_velocity(t, tM, qM, u, u_free, active)
        self.stats.steps += 1
        if not np.all(np.isfinite(u_free)):
            hint = unchecked_forces(self.scene)
            raise StepFailure(
                f"non-finite velocity after the step at t = {t:.9g} s: {u_free}{hint}",
                t,
                tuple(n for n, a in zip(self._names, active, strict=True) if a),
            )
        return qM + 0.5 * dt * u_free, u_free

    def _stuck_state(self, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The stick state the next step starts from (a copy; from ``q``, ``u`` before any step)."""
        return (initially_stuck(self.scene, q, u) if self._stuck is None else self._stuck).copy()

    def _active_set(self, active: np.ndarray) -> _ActiveSet:
        """What a step with this active set needs, computed once per set (linear gaps: everything
        but the free velocities; nonlinear gaps: the row bookkeeping)."""
        key = active.tobytes()
        s = self._sets.get(key)
        if s is not None:
            return s
        a = np.nonzero(active)[0]
        f = a[self._frictional[a]]
        nc = len(self._names)
        pos = {int(i): k for k, i in enumerate(a)}
        normal_of = np.array([-1 if self._normal_force[i] is not None else pos[int(i)] for i in f], np.int64)
        vs = (1.0 + self._eps_t[f]) * self._surface_velocity[f]
        s = _ActiveSet(
            a=a,
            f=f,
            eps=np.concatenate([self._eps[a], self._eps_t[f]]),
            surface=vs if np.any(vs) else None,
            normal_of=normal_of,
            given=[(j, int(i)) for j, i in enumerate(f) if self._normal_force[i] is not None],
            bilateral=np.ascontiguousarray(self._bilateral[a]),
            mu=np.ascontiguousarray(self._mu[f]),
            names=tuple(self._names[i] for i in a) + tuple(self._names[i] for i in f),
        )
        if self._linear:
            rows = np.concatenate([a, nc + f])
            s.MinvW = np.ascontiguousarray(self._MinvW[:, rows])
            s.Wt = np.ascontiguousarray(np.hstack([self._WN[:, a], self._WT[:, f]]).T)
            s.G = np.ascontiguousarray(self._G_all[np.ix_(rows, rows)])
        if len(self._sets) >= 4096:
            self._sets.clear()
        self._sets[key] = s
        return s

    def _contact_velocity(self, t, tM, qM, u, u_free, active) -> np.ndarray:
        s = self._active_set(active)
        a, f = s.a, s.f
        if self._linear:
            Wt, MinvW, G = s.Wt, s.MinvW, s.G
        else:
            contacts = self.scene.contacts
            W = np.column_stack(
                [contacts[i].gap.jacobian(qM) for i in a] + [contacts[i].gap.tangent_jacobian(qM) for i in f]
            )
            MinvW = self._Minv @ W
            Wt = np.ascontiguousarray(W.T)
            G = np.ascontiguousarray(Wt @ MinvW)
        c = Wt @ u_free + s.eps * (Wt @ u)
        if not np.isfinite(c).all():
            raise StepFailure.non_finite_contact_data(t, s.names[: a.size], unchecked_forces(self.scene))
        if s.surface is not None:
            # moving counter-surface: gamma_T = w_T^T u - v_s, at both ends of the step
            c[a.size :] -= s.surface
        normal_of = s.normal_of
        bound = np.zeros(f.size)
        # static friction: mu_s in a step after one in which the contact stuck
        mu = np.where(self._stuck, self._mu_s, self._mu) if self._has_static else self._mu
        mu_f = np.ascontiguousarray(mu[f]) if self._has_static else s.mu
        for j, i in s.given:
            value = self._normal_force[i].value(tM)
            bound[j] = mu[i] * value * self.dt
            if bound[j] < 0:
                raise StepFailure(
                    f"the given normal force of contact {self._names[i]!r} is negative "
                    f"({value:.6g} N) at t = {tM:.9g} s",
                    t,
                    s.names[: a.size],
                )
        warm = np.concatenate([self._last_normal[a], self._last_tangent[f]])
        if self._compiled:
            impulse = self._solve_compiled(G, c, s, mu_f, bound, t, warm)
        else:
            problem = ContactProblem(
                G=G,
                c=c,
                n_normal=a.size,
                bilateral=s.bilateral,
                mu=mu_f,
                normal_of=normal_of,
                bound=bound,
                sign=self._sign[f].copy(),
                names=s.names,
            )
            impulse = self._solve(problem, t, a, f, warm).impulse
        self.info.impulse_normal[a] = impulse[: a.size]
        self.info.impulse_tangent[f] = impulse[a.size :]
        if self._has_static:
            # stuck: the tangential impulse strictly inside its bound (slip sits on it)
            self._stuck[:] = False
            self._stuck[f] = sticking(
                a.size, mu_f, normal_of, bound, self._sign[f], impulse, np.empty(f.size),
                np.empty(f.size, dtype=np.bool_),
            )  # fmt: skip
        return MinvW @ impulse

    def _solve_compiled(self, G, c, s: _ActiveSet, mu, bound, t, warm) -> np.ndarray:
        """The contact solve in the compiled step (:func:`nsdyn.contact_step.solve_step`)."""
        a, f = s.a, s.f
        sign = self._sign[f]
        imp = np.zeros(c.size)
        ks = self._kstats
        ks[:] = 0.0
        bilateral, normal_of = s.bilateral, s.normal_of
        code, last, last_it, last_r = solve_step(
            self._kind, self._opt, self._kind2, self._opt2,
            G, c, a.size, bilateral, mu, normal_of, bound, sign, warm, imp, ks,
        )  # fmt: skip
        stats = self.stats
        stats.contact_solves += int(ks[Slot.CONTACT_SOLVES])
        stats.solver_iterations += int(ks[Slot.ITERATIONS])
        stats.failures += int(ks[Slot.FAILURES])
        stats.fallbacks += int(ks[Slot.FALLBACKS])
        if code == Code.SOLVED:
            self._sign[f] = sign
            stats.max_residual = max(stats.max_residual, float(ks[Slot.MAX_RESIDUAL]))
            return imp
        names = s.names
        problem = ContactProblem(G, c, a.size, bilateral, mu, normal_of, bound, sign, names)
        problem.raise_for(code)
        solver = self.solver if self._kind2 < 0 else self.fallback
        status = Status.from_code(last)
        # a refusal names the alternatives (the solver's own message; the other messages need
        # the kernel's report, which solve_step does not return)
        message = solver._message(status, int(last_it), 0, problem) if status is Status.TOO_LARGE else ""
        last_sol = ContactSolution.made(imp, status, int(last_it), float(last_r), solver.name, message)
        raise StepFailure(
            f"the contact problem of the step at t = {t:.9g} s was not solved "
            f"(active contacts: {', '.join(names[: a.size])}): {last_sol.describe()}",
            t,
            names[: a.size],
            last_sol,
        )

    def _solve(
        self, problem: ContactProblem, t: float, a: np.ndarray, f: np.ndarray, warm: np.ndarray
    ) -> ContactSolution:
        stats = self.stats
        stats.contact_solves += 1
        attempts: list[ContactSolution] = []
        for solver in (self.solver, self.fallback):
            if solver is None:
                continue
            for signs in self._sign_candidates(problem):
                trial = problem if signs is None else dataclasses.replace(problem, sign=signs)
                if _takes_warm_start(solver):
                    sol = solver.solve_contact(trial, impulse0=warm)
                else:  # a solver of another package written without the argument
                    sol = solver.solve_contact(trial)
                stats.solver_iterations += sol.iterations
                if sol.ok:
                    if signs is not None:
                        self._sign[f] = signs
                    if solver is self.fallback:
                        stats.fallbacks += 1
                    stats.max_residual = max(stats.max_residual, sol.residual)
                    return sol
                stats.failures += 1
                attempts.append(sol)
        active = tuple(self._names[i] for i in a)
        report = "; ".join(s.describe() for s in attempts[-2:])
        raise StepFailure(
            f"the contact problem of the step at t = {t:.9g} s was not solved "
            f"(active contacts: {', '.join(active)}): {report}",
            t,
            active,
            attempts[-1] if attempts else None,
        )

    @staticmethod
    def _sign_candidates(problem: ContactProblem):
        """The problem's expected signs as they are, then the other guesses of
        :func:`nsdyn.contact_step.sign_candidate` (None stands for the problem as it is)."""
        yield None
        args = (problem.n_normal, problem.bilateral, problem.normal_of)
        for index in range(1, n_sign_candidates(*args)):
            yield sign_candidate(index, *args, problem.sign, np.empty(problem.n_tangent))

    # -- many steps -------------------------------------------------------------------
    def run(
        self,
        n_steps: int,
        t0: float = 0.0,
        q0: Any = None,
        u0: Any = None,
        record_every: int = 1,
        record_impulses: bool = False,
        stuck0: Any = None,
    ) -> Trajectory:
        """Take ``n_steps`` steps and return the :class:`~nsdyn.results.Trajectory`.

        Parameters
        ----------
        n_steps : int
            Number of steps, >= 0.
        t0 : float
            Initial time [s].
        q0, u0 : array_like, shape (n,), or dict by coordinate name, optional
            Initial coordinates [m, rad] and velocities [m/s, rad/s] (default: the scene's).
        record_every : int
            Keep every k-th state (the last state is always kept).
        record_impulses : bool
            Also keep per-step impulses and active sets (``record_every`` must be 1).
        stuck0 : array_like of bool, shape (n_contacts,), optional
            Static friction: the contacts that stuck in the step before the run
            (a run's ``Trajectory.stuck_end``, to continue it). Default: what this
            stepper's last run left, or for its first run the contacts at rest
            (:func:`nsdyn.stability.initially_stuck` at ``q0``, ``u0``).
        """
        n_steps, t0, record_every = check_recording(n_steps, t0, record_every, record_impulses)
        scene = self.scene
        check_record_size(n_steps, record_every, scene.n, len(scene.contacts), record_impulses)
        q = scene._state(q0, scene.q0, "q0")
        u = scene._state(u0, scene.u0, "u0")
        if stuck0 is not None:
            self._stuck = check_stuck(stuck0, len(scene.contacts))
        self.stats = Stats()
        keep = list(range(0, n_steps + 1, record_every))
        if keep[-1] != n_steps:
            keep.append(n_steps)
        K = len(keep)
        T = np.empty(K)
        Q = np.empty((K, scene.n))
        U = np.empty((K, scene.n))
        nc = len(scene.contacts)
        PN = np.zeros((n_steps, nc)) if record_impulses else None
        PT = np.zeros((n_steps, nc)) if record_impulses else None
        ACT = np.zeros((n_steps, nc), dtype=bool) if record_impulses else None
        static = self._has_static
        STK = np.zeros((n_steps, nc), dtype=bool) if record_impulses and static else None
        T[0], Q[0], U[0] = t0, q, u
        k = 1
        dt = self.dt
        # a force or state that overflows is found by the step's finiteness checks, which name the
        # step (a StepFailure), as on the kernels: numpy's warnings about it would only precede that
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for i in range(n_steps):
                t = t0 + i * dt
                q, u = self.step(t, q, u)
                if record_impulses:
                    PN[i] = self.info.impulse_normal
                    PT[i] = self.info.impulse_tangent
                    ACT[i] = self.info.active
                    if static:
                        STK[i] = self._stuck
                if k < K and keep[k] == i + 1:
                    T[k], Q[k], U[k] = t0 + (i + 1) * dt, q, u
                    k += 1
        return Trajectory(
            t=T,
            q=Q,
            u=U,
            coordinates=scene.coordinates,
            contacts=self._names,
            impulse_normal=PN,
            impulse_tangent=PT,
            active=ACT,
            stats=self.stats,
            stuck=STK,
            stuck_end=None if not static else self._stuck_state(q, u),
            settings={
                "dt": dt,
                "solver": self.solver.name,
                "fallback": None if self.fallback is None else self.fallback.name,
                "scene": scene.name,
                "parameters": dict(scene.parameters),
                "path": "python",
                **({} if self._theta is None else {"theta": self._theta}),
            },
        )


def check_stuck(stuck0: Any, n_contacts: int) -> np.ndarray:
    """Validate a stick state (``stuck0``: bool, shape (n_contacts,)); returns a copy.

    Shared by :meth:`MoreauMidpoint.run`, :func:`simulate` and the compiled path.
    """
    arr = np.asarray(stuck0)
    if arr.shape != (n_contacts,) or arr.dtype != np.bool_:
        raise ParameterError(
            f"`stuck0` must be an array of bool of shape ({n_contacts},), got "
            f"{getattr(arr, 'dtype', type(stuck0))} of shape {arr.shape}"
        )
    return arr.copy()


def simulate(
    scene: Scene,
    *,
    dt: float,
    t_end: float | None = None,
    steps: int | None = None,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    fallback: str | LCPSolver | None = None,
    t0: float = 0.0,
    q0: Any = None,
    u0: Any = None,
    record_every: int = 1,
    record_impulses: bool = False,
    theta: float | None = None,
    stuck0: Any = None,
) -> Trajectory:
    """Integrate a scene with Moreau's midpoint scheme.

    Parameters
    ----------
    scene : Scene
    dt : float
        Time step [s].
    t_end : float, optional
        End time [s]; the number of steps is ``round((t_end - t0) / dt)``.
    steps : int, optional
        Number of steps (give this or ``t_end``).
    solver, fallback : str or LCPSolver
        Contact solver and an optional second one.
    t0 : float
        Initial time [s].
    q0, u0 : array_like, shape (n,), or dict by coordinate name, optional
        Initial coordinates [m, rad] and velocities [m/s, rad/s] (default: the scene's own).
    record_every : int
        Keep every k-th state.
    record_impulses : bool
        Keep per-step impulses and active sets.
    theta : float, optional
        Moreau-Jean's theta method for the linear springs and dampers (see
        :class:`MoreauMidpoint`); None: explicit, checked for stability first.
    stuck0 : array_like of bool, shape (n_contacts,), optional
        Static friction: the contacts that stuck in the step before the run (a
        run's ``Trajectory.stuck_end``: with its end state as ``q0``, ``u0``, the
        run continues that one exactly). Default: the contacts at rest at
        ``q0``, ``u0`` (:func:`nsdyn.stability.initially_stuck`).

    Returns
    -------
    Trajectory

    Raises
    ------
    UnstableStep
        If the explicit step is unstable for the scene's linear springs and
        dampers (:func:`nsdyn.stability.check_step`), before any step is taken.
    """
    check_scene(scene)
    dt, steps = check_duration(dt, t_end, steps, t0)
    stepper = MoreauMidpoint(scene, dt, solver=solver, fallback=fallback, theta=theta)
    return stepper.run(
        steps, t0=t0, q0=q0, u0=u0, record_every=record_every, record_impulses=record_impulses, stuck0=stuck0
    )
