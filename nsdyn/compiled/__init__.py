"""Compiled stepping kernels, generated per scene (the fast path).

The reference path (:class:`~nsdyn.stepping.MoreauMidpoint`) takes a step in
Python. This package generates, from a scene's parts, the source of a
``numba.njit`` kernel that takes the same steps (see
:mod:`nsdyn.compiled.codegen` for what is generated) and caches it on disk
(:mod:`nsdyn.compiled.cache`). The contact step's arithmetic is not copied:
the kernel calls the compiled functions that the Python stepper calls
(:mod:`nsdyn.contact_step`, :mod:`nsdyn.solvers.kernels`), so the two paths
agree to rounding (the scene's own sums are written out, in their own order).

>>> import nsdyn.compiled as compiled
>>> compiled.supports(scene, "enum")                                # doctest: +SKIP
True
>>> result = compiled.run_periodic(scene, steps_per_period=1000)     # doctest: +SKIP
>>> traj = compiled.simulate(scene, dt=1e-6, steps=10_000)           # doctest: +SKIP

:func:`nsdyn.periodic.run_periodic` dispatches here with ``backend="auto"``
(the default) or ``"compiled"``.

Solvers
-------
A solver runs in the kernel when it declares a compiled form
(``LCPSolver.kernel``): ``enum``, ``lemke``, ``pgs``, ``auto``, ``newton-fb`` and
``newton-min``, with their options.
``enum`` on one frictionless unilateral contact uses the closed form
``Lambda = max(0, -c/G)``; active sets with a fixed LCP matrix (LCP size <= 4)
are unrolled with precomputed LU factors. A kernel whose active sets cannot
all be written out that way (more unilateral contacts than
:data:`~nsdyn.compiled.codegen.MAX_ENUMERATED`, another solver, larger
problems) finds its active set at run time, selects the rows of the Delassus
matrix and solves through :func:`nsdyn.contact_step.solve_step`, so any
number of contacts compiles; so do the contacts of turning bodies, whose
Delassus block is formed in each step. Other solvers (the ``qp:*`` family,
third-party solvers) run on the Python path only.

Static friction
---------------
A contact with ``static_friction`` (mu_s) has mu_s in the bound of a step
after one in which it stuck, on every kind of kernel (the unrolled blocks, one
per coefficient; the run-time active set and the turning contacts, where the
coefficient is data). Which contacts stuck is carried from step to step and,
like the state, from run to run: :func:`simulate` and :func:`run_periodic`
take ``stuck0`` and return it (``Trajectory.stuck_end``,
``PeriodicResult.stuck``), so that a continued run is the one long run, as on
the Python path; without ``stuck0`` a run starts from the contacts at rest
(:func:`nsdyn.stability.initially_stuck`).

Size
----
A small scene's kernel holds each coordinate in a scalar of its own (the
fastest code); a scene with more than
:data:`~nsdyn.compiled.codegen.ARRAY_COORDINATES` coordinates gets a kernel
that holds them in arrays and loops over them, so that its source and its
compile time (a few seconds) do not grow with the number of coordinates.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from nsdyn.contact_step import Slot
from nsdyn.errors import ModelError, NsdynError, ParameterError, SolverNotFound, StepFailure
from nsdyn.forces import UserForce
from nsdyn.geometry import DiskDiskGap
from nsdyn.results import Stats, Trajectory
from nsdyn.scene import ContactKind, Scene
from nsdyn.solvers import LCPSolver, available, get_solver, solver_class
from nsdyn.solvers.kernels import Code, jit
from nsdyn.stability import check_step, initially_stuck, unchecked_forces
from nsdyn.stepping import (
    DEFAULT_SOLVER,
    check_duration,
    check_record_size,
    check_recording,
    check_scene,
    check_stuck,
)

from . import emitters, replay
from .cache import cache_dir, compile_lock, counters, library_hash, load_source
from .codegen import SolverSpec, Unsupported
from .protocol import FAIL_SIZE, Fail, FailSlot

__all__ = [
    "CompiledFallbackWarning",
    "Kernel",
    "Unsupported",
    "build",
    "cache_dir",
    "counters",
    "explain",
    "periodic_kernel",
    "replayed_kernel",
    "run_periodic",
    "run_periodic_values",
    "simulate",
    "solver_spec",
    "supports",
]

#: solver_spec of a name, by (name, registered class): a sweep asks for it at every value.
_SPECS: dict[tuple[str, type], SolverSpec] = {}


def solver_spec(solver: str | LCPSolver) -> SolverSpec:
    """The compiled counterpart of a solver name or object (its ``compiled_form``).

    Raises
    ------
    Unsupported
        For a solver that runs only on the Python path.
    """
    if isinstance(solver, str):
        key = (solver, solver_class(solver))
        spec = _SPECS.get(key)
        if spec is None:
            spec = _SPECS[key] = _solver_spec(solver)
        return spec
    return _solver_spec(solver)


def _solver_spec(solver: str | LCPSolver) -> SolverSpec:
    obj = get_solver(solver)
    form = obj.compiled_form()
    if form is None:
        declared = [name for name in available() if get_solver(name).compiled_form() is not None]
        raise Unsupported(
            f"solver {obj.name!r} has no compiled form and runs on the Python path only "
            f"(the kernels run the solvers that declare one: {', '.join(declared)})"
        )
    kind, options = form
    return SolverSpec(obj.name, int(kind), tuple(float(v) for v in options), float(options[0]))


def explain(
    scene: Scene,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    fallback=None,
    theta: float | None = None,
    warn: bool = False,
) -> list[str]:
    """Why the kernels cannot run ``scene`` with ``solver``: one line per reason (empty if they can).

    Parameters
    ----------
    scene : Scene
    solver, fallback : str or LCPSolver
        The solver of the steps, and the one tried where it fails (optional).
    theta : float, optional
        The stepper's theta method for springs and dampers (:mod:`nsdyn.stability`),
        which the kernels do not implement.
    warn : bool
        For a run that falls back to the Python path (``backend="auto"``): a
        :class:`CompiledFallbackWarning` names the parts of the scene that have no
        compiled form (a force element, gap law, signal, gap or observable), if any.
        A query (the default, and :func:`supports`) warns nothing.

    Returns
    -------
    list of str
    """
    check_scene(scene)
    reasons = []
    if theta is not None:
        reasons.append(f"the theta method for springs and dampers (theta = {theta!r}) has no compiled form")
    for s in (solver, fallback):
        if s is None:
            continue
        try:
            solver_spec(s)
        except Unsupported as exc:
            reasons.append(str(exc))
    parts = emitters.reasons(scene)
    if warn and parts:
        # the (about a thousand times slower) Python path, because of a part of the scene
        message = "running on the Python path: " + "; ".join(parts)
        warnings.warn(message, CompiledFallbackWarning, stacklevel=2)
    return reasons + parts


class CompiledFallbackWarning(UserWarning):
    """A scene runs on the Python path because one of its parts (a force element, gap law, signal,
    gap or observable, typically a researcher's own class or function) has no compiled form."""


def supports(
    scene: Scene, solver: str | LCPSolver = DEFAULT_SOLVER, theta: float | None = None, fallback=None
) -> bool:
    """True if a compiled kernel runs ``scene`` with ``solver`` and ``fallback`` (see :func:`explain`).

    A query: it warns nothing. The run that then takes the Python path
    (``backend="auto"``) warns, with a :class:`CompiledFallbackWarning` naming
    the part of the scene that has no compiled form (``explain(..., warn=True)``).

    Raises
    ------
    SolverNotFound
        For a solver name that is not registered (as the run would).
    """
    return not explain(scene, solver, fallback=fallback, theta=theta)


class Kernel:
    """A compiled kernel for one scene structure and solver.

    Attributes
    ----------
    module : module
        The generated module (functions ``periodic`` and ``trajectory``).
    params : ndarray
        The scene's values, in the order the kernel reads them.
    key : str
        Cache key (hash of the source).
    """

    def __init__(self, scene, spec, fallback, module, key, generated):
        self.scene = scene
        self.spec = spec
        self.fallback = fallback
        self.module = module
        self.key = key
        self.params = generated.params
        self.contact_params = generated.contact_params
        self.source = generated.source
        self.callbacks: tuple = ()
        if generated.callback:
            from . import runtime

            self.callbacks = (runtime.callback(generated.callback),)

    @property
    def path(self):
        """The generated file."""
        return cache_dir() / f"nsdyn_k_{self.key}.py"

    def run_periodic(
        self,
        *,
        steps_per_period: int = 1000,
        transient_periods: int = 30,
        record_periods: int = 20,
        q0: Any = None,
        u0: Any = None,
        active0: np.ndarray | None = None,
        stuck0: np.ndarray | None = None,
    ):
        """Run the scene this kernel was built for (see :func:`nsdyn.periodic.run_periodic`).

        Parameters
        ----------
        steps_per_period : int
            Time steps per forcing period; ``dt = period / steps_per_period`` [s].
        transient_periods, record_periods : int
            Periods run before recording, and periods recorded.
        q0, u0 : array_like or dict, optional
            Initial coordinates [m, rad] and velocities, shape (n,) (default: the scene's).
        active0 : ndarray of bool, shape (n_contacts,), optional
            Active set of the step before the run (default: none active).
        stuck0 : ndarray of bool, shape (n_contacts,), optional
            Static friction: the contacts that stuck in the step before the run
            (default: the contacts at rest, :func:`nsdyn.stability.initially_stuck`).

        Returns
        -------
        PeriodicResult
            With ``settings["backend"] == "compiled"``.
        """
        ((result, _),) = run_periodic_values(
            [self],
            steps_per_period=steps_per_period,
            transient_periods=transient_periods,
            record_periods=record_periods,
            q0=q0,
            u0=u0,
            active0=active0,
            stuck0=stuck0,
        )
        return result

    def _periods(self, steps_per_period: Any, transient_periods: Any, record_periods: Any) -> tuple[int, ...]:
        """The checked steps per period, transient and recorded periods of a periodic run."""
        from nsdyn.periodic import check_periods

        if self.scene.period is None:
            raise ParameterError(f"scene {self.scene.name!r} declares no forcing `period`")
        if not hasattr(self.module, "periodic"):
            raise ParameterError("this kernel was built without the periodic function (kind='trajectory')")
        return check_periods(steps_per_period, transient_periods, record_periods)

    def _start(self, spp: int, q0: Any, u0: Any, active0: Any, stuck0: Any) -> tuple[np.ndarray, ...]:
        """The checked start of a periodic run at ``spp`` steps per period: the kernel's
        ``q``, ``u``, ``act`` and ``stk`` (new arrays)."""
        scene = self.scene
        check_step(scene, scene.period / spp)
        q = scene._state(q0, scene.q0, "q0")
        u = scene._state(u0, scene.u0, "u0")
        nc = len(scene.contacts)
        act = np.zeros(nc, dtype=np.bool_) if active0 is None else np.asarray(active0, dtype=np.bool_).copy()
        if act.shape != (nc,):
            raise ParameterError(f"`active0` has shape {act.shape}, expected ({nc},)")
        return q, u, act, _stuck0(scene, q, u, stuck0)

    def _result(self, spp, transient, record, values, q, u, act, stk, stats):
        """The :class:`~nsdyn.periodic.PeriodicResult` of a run of this kernel."""
        from nsdyn.periodic import PeriodicResult

        observables = self.scene.observables
        return PeriodicResult(
            names=tuple([o.name for o in observables]),
            units=tuple([o.unit for o in observables]),
            values=values,
            q=q,
            u=u,
            active=act,
            stats=_stats(stats),
            stuck=stk if self.scene.has_static_friction else None,
            settings={
                "dt": float(self.scene.period) / spp,
                "steps_per_period": spp,
                "transient_periods": transient,
                "record_periods": record,
                "solver": self.spec.name,
                "backend": "compiled",
                "kernel": self.key,
            },
        )

    def call(self, function, args: tuple, fail: np.ndarray, n_contacts: int, active: np.ndarray) -> None:
        """Call the kernel function ``function`` (``module.trajectory``)
        with ``args``, compiled or loaded first (:func:`_first_call`); a failure it reports is
        raised (:meth:`raise_failure`).

        Raises
        ------
        ModelError
            If a researcher's compiled function raised (numba's own exceptions, such as
            ``ZeroDivisionError``, carry no time: the reference path names the step).
        """
        code = self.invoke(function, args)
        if code:
            self.raise_failure(int(code), fail, n_contacts, active)

    def invoke(self, function, args: tuple) -> Any:
        """``function(*args)``, compiled or loaded first (:func:`_first_call`): what it returns.

        Raises
        ------
        ModelError
            As :meth:`call` does.
        """
        _first_call(self.key, function, args)
        try:
            return function(*args)
        except MemoryError:
            raise
        except Exception as exc:  # nsdyn's compiled code returns codes: this came from a user's
            raise ModelError(
                f"a compiled function of scene {self.scene.name!r} raised {type(exc).__name__}: {exc} "
                "(the reference path, --backend python, names the part and the step)"
            ) from exc

    def raise_failure(
        self, code: int, fail: np.ndarray, n_contacts: int, active_flags: np.ndarray | None = None
    ) -> None:
        """Turn a kernel's failure report (:mod:`nsdyn.compiled.protocol`) into the exception the
        Python path raises.

        ``active_flags`` is the kernel's ``act`` argument, where a kernel with a run-time
        active set (reported as -1) leaves the active set of the failed step.
        """
        scene = self.scene
        t = float(fail[FailSlot.TIME])
        aset = int(fail[FailSlot.ACTIVE_SET])
        status = int(fail[FailSlot.STATUS])
        uni = [i for i, c in enumerate(scene.contacts) if c.kind is ContactKind.UNILATERAL]
        if aset < 0 and active_flags is not None:
            active = tuple(c.name for c, a in zip(scene.contacts, active_flags, strict=True) if a)
        else:
            active = tuple(
                c.name
                for i, c in enumerate(scene.contacts)
                if c.kind is ContactKind.BILATERAL or (i in uni and aset >> uni.index(i) & 1)
            )
        code = Fail(code)
        if code is Fail.NONFINITE_VELOCITY:
            raise StepFailure(
                f"non-finite velocity after the step at t = {t:.9g} s{unchecked_forces(scene)}", t, active
            )
        if code is Fail.BAD_DATA or (code is Fail.CONTACT and status == Code.BAD_DATA):
            raise StepFailure.non_finite_contact_data(t, active, unchecked_forces(scene))
        if code is Fail.CONTACT and status == Code.SINGULAR_BILATERAL:
            raise ModelError(
                "the bilateral constraints are redundant or inconsistent (their Delassus block is singular)"
            )
        if code is Fail.CONTACT:
            from nsdyn.solvers.base import Status

            detail = "compiled kernel"
            if status == Code.TOO_LARGE:
                # the refusal's message, as on the Python path: the size of the standard form
                # (the unilateral normals and two rows per tangent; bilateral normals eliminated)
                rows = [c for c in scene.contacts if c.name in active]
                n = sum(c.kind is ContactKind.UNILATERAL for c in rows) + 2 * sum(c.frictional for c in rows)
                try:
                    solver = get_solver(self.spec.name)
                except SolverNotFound:  # a solver object of a class outside the registry
                    solver = None
                if solver is not None:
                    detail = f"{solver._message(Status.TOO_LARGE, 0, 0, np.empty((n, n)))}; {detail}"
            raise StepFailure(
                f"the contact problem of the step at t = {t:.9g} s was not solved "
                f"(active contacts: {', '.join(active)}): solver {self.spec.name!r}: "
                f"{Status.from_code(status).value} ({detail})",
                t,
                active,
            )
        if code is Fail.COINCIDENT_CENTRES:
            names = [g.name for g in scene.gaps.values() if isinstance(g, DiskDiskGap)]
            raise ParameterError(
                f"the two disk centres of a gap of {names} coincide at t = {t:.9g} s, the normal is undefined"
            )
        if code is Fail.NEGATIVE_NORMAL_FORCE:
            c = scene.contacts[int(fail[FailSlot.WHICH])]
            raise StepFailure(
                f"the given normal force of contact {c.name!r} is negative ({fail[FailSlot.VALUE]:.6g} N) "
                f"at t = {fail[FailSlot.TIME_MID]:.9g} s",
                t,
                active,
            )
        force = scene.forces[int(fail[FailSlot.WHICH])]
        if code is Fail.USER_SHAPE:
            what = f"returned shape ({int(fail[FailSlot.VALUE])},), expected ({scene.n},)"
        else:
            what = "returned a non-finite value"
        raise StepFailure(
            f"force element {force.name!r} failed in the step at t = {t:.9g} s: ValueError: "
            f"user force {force.name!r} {what}",
            t,
            active,
        )


def _stuck0(scene: Scene, q: np.ndarray, u: np.ndarray, stuck0: Any) -> np.ndarray:
    """The kernel's argument ``stk``: the stick state a run starts from, shape (n_contacts,).

    As :class:`~nsdyn.stepping.MoreauMidpoint` sets it: ``stuck0`` if given, else the contacts
    at rest at ``(q, u)`` (scenes without static friction: none, and the kernel ignores it).
    """
    nc = len(scene.contacts)
    if stuck0 is not None:
        return check_stuck(stuck0, nc)
    if scene.has_static_friction:
        return np.ascontiguousarray(initially_stuck(scene, q, u), dtype=np.bool_)
    return np.zeros(nc, dtype=np.bool_)


def _user_keys(scene: Scene) -> dict[str, str]:
    from .user import prepare

    return {e.name: prepare(e) for e in scene.forces if isinstance(e, UserForce)}


def build(
    scene: Scene,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    fallback: str | LCPSolver | None = None,
    kind: str | None = None,
) -> Kernel:
    """Generate (or find in the cache) the kernel of ``scene`` for ``solver``.

    ``kind`` is ``"periodic"`` (the module's function ``periodic``, used by
    :func:`run_periodic`), ``"trajectory"`` (``trajectory``, used by
    :func:`simulate`) or ``"both"``; by default ``"periodic"`` for a scene
    with a forcing period, else ``"trajectory"``.

    Raises
    ------
    Unsupported
        If the scene or the solver has a part without a compiled form (the
        message names it).
    """
    check_scene(scene)
    reasons = explain(scene, solver, fallback)
    if reasons:
        raise Unsupported("; ".join(reasons))
    return _build(scene, solver, fallback, kind)


#: Kernel modules already imported in this process, by (cache directory setting, source):
#: a sweep value whose scene has the structure of an earlier one finds its module here
#: without hashing the source again (the values of a sweep differ in ``P`` only).
_LOADED: dict[tuple[str | None, str | None, str], tuple[Any, str]] = {}


def _load(source: str) -> tuple[Any, str]:
    import os

    slot = (os.environ.get("NSDYN_CACHE_DIR"), os.environ.get("HOME"), source)
    hit = _LOADED.get(slot)
    if hit is None:
        hit = load_source(source)
        if len(_LOADED) > 256:
            _LOADED.clear()
        _LOADED[slot] = hit
    else:
        counters["reused"] += 1  # as load_source counts a source imported before
    return hit


#: Python's recursion limit while numba compiles a kernel (see :func:`_first_call`).
COMPILE_RECURSION_LIMIT = 20000

#: Kernel functions made ready in this process (their machine code loaded or compiled),
#: by (cache key, id of the dispatcher).
_CALLED: set[tuple[str, int]] = set()


@jit
def _touch(x):  # pragma: no cover - compiled
    return x + 1.0


def _first_call(key: str, function, args: tuple) -> None:
    """Compile (or load) kernel ``key`` for ``args`` under a lock shared by all processes.

    The first call of a kernel in a process compiles it (1-12 s) or loads its
    machine code from numba's cache (milliseconds). Workers of a sweep that
    need the same kernel at the same time would each compile it; with the
    lock (:func:`~nsdyn.compiled.cache.compile_lock` named by the key) the
    first compiles and the others wait for it, then load. Only the
    compilation is locked, not the run; numba's own set-up is done before the
    lock is taken. Later calls in the process do nothing.

    Parameters
    ----------
    key : str
        The kernel's cache key (:attr:`Kernel.key`).
    function : numba dispatcher
        The kernel function (``periodic`` or ``trajectory`` of the module).
    args : tuple
        The arguments it is about to be called with (their numba types are its signature).
    """
    if (key, id(function)) in _CALLED:
        return
    import numba

    _touch(0.0)  # numba's typing and target set-up, outside the lock
    signature = tuple(numba.typeof(a) for a in args)
    try:
        with _deep_recursion(), compile_lock(key):
            function.compile(signature)
    except RecursionError as exc:
        raise ModelError(
            f"numba could not compile kernel {key}: its code is nested too deeply for numba's "
            f"compiler (recursion beyond {COMPILE_RECURSION_LIMIT}); run the scene with "
            "backend='python' (--backend python)"
        ) from exc
    _CALLED.add((key, id(function)))


#: Compilations under way in this process (threads) and the recursion limit before the first.
_RECURSION = {"compiling": 0, "limit": 0}
_RECURSION_LOCK = threading.Lock()


@contextlib.contextmanager
def _deep_recursion():
    """Python's recursion limit raised to :data:`COMPILE_RECURSION_LIMIT` while numba compiles.

    numba's SSA pass recurses along the blocks of a function: a kernel with a few thousand
    blocks (as the turning contacts had, an if-block per row, before their step became loops over
    their data; a scene with very many branching force elements or observables) goes deeper than
    Python's default limit.
    The limit is the process's: threads that compile at the same time share one raise, and
    the last to finish restores it.
    """
    with _RECURSION_LOCK:
        if _RECURSION["compiling"] == 0:
            _RECURSION["limit"] = sys.getrecursionlimit()
            sys.setrecursionlimit(max(_RECURSION["limit"], COMPILE_RECURSION_LIMIT))
        _RECURSION["compiling"] += 1
    try:
        yield
    finally:
        with _RECURSION_LOCK:
            _RECURSION["compiling"] -= 1
            if _RECURSION["compiling"] == 0:
                sys.setrecursionlimit(_RECURSION["limit"])


#: Whether this process has generated a kernel (see :func:`_build`).
_GENERATED = False
#: The last generated source and its text with the library's hash (a sweep's replayed values
#: share their template's source).
_HEADED: tuple[str | None, str] = (None, "")


def _build(scene, solver, fallback, kind) -> Kernel:
    """:func:`build` after :func:`explain` found nothing against it."""
    spec = solver_spec(solver)
    fb = None if fallback is None else solver_spec(fallback)
    keys = _user_keys(scene)
    if kind is None:
        kind = "periodic" if scene.period is not None else "trajectory"
    if kind not in ("periodic", "trajectory", "both"):
        raise ParameterError(f"`kind` must be 'periodic', 'trajectory' or 'both', got {kind!r}")
    global _GENERATED
    if _GENERATED:
        generated = replay.generate(scene, spec, fb, dict(keys), kind=kind)
    else:
        # the first generation in a process compiles (or loads) the shared functions the
        # generator calls (the standard form, the LU factors: seconds from an empty cache), the
        # same in every process: one process at a time, the others load what it compiled
        with compile_lock("generator"):
            generated = replay.generate(scene, spec, fb, dict(keys), kind=kind)
        _GENERATED = True
    return _kernel(scene, spec, fb, generated)


def _kernel(scene, spec, fb, generated) -> Kernel:
    """The :class:`Kernel` of a generation (its module loaded or found)."""
    global _HEADED
    headed = _HEADED  # (one read: another thread may replace it)
    if generated.source is headed[0]:  # a replayed source: its text (and its hash) made once
        source = headed[1]
    else:
        source = f"# nsdyn library {library_hash()}\n" + generated.source
        _HEADED = (generated.source, source)
    generated.source = source
    module, key = _load(source)
    return Kernel(scene, spec, fb, module, key, generated)


def _stats(arr: np.ndarray) -> Stats:
    slots = arr.tolist()  # (Python floats: one conversion, not one numpy scalar per slot)
    return Stats(
        steps=int(slots[_STEPS]),
        contact_solves=int(slots[_SOLVES]),
        solver_iterations=int(slots[_ITERATIONS]),
        failures=int(slots[_FAILURES]),
        fallbacks=int(slots[_FALLBACKS]),
        max_residual=slots[_MAX_RESIDUAL],
    )


_STEPS, _SOLVES, _ITERATIONS = int(Slot.STEPS), int(Slot.CONTACT_SOLVES), int(Slot.ITERATIONS)
_FAILURES, _FALLBACKS, _MAX_RESIDUAL = int(Slot.FAILURES), int(Slot.FALLBACKS), int(Slot.MAX_RESIDUAL)


def run_periodic(
    scene: Scene,
    *,
    steps_per_period: int = 1000,
    transient_periods: int = 30,
    record_periods: int = 20,
    q0: Any = None,
    u0: Any = None,
    active0: np.ndarray | None = None,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    stuck0: np.ndarray | None = None,
):
    """:func:`nsdyn.periodic.run_periodic` on the compiled kernel (same arguments, same result).

    Returns
    -------
    PeriodicResult
        With ``settings["backend"] == "compiled"``.
    """
    check_scene(scene)
    if scene.period is None:
        raise ParameterError(f"scene {scene.name!r} declares no forcing `period`")
    from nsdyn.periodic import check_periods

    spp, _, _ = check_periods(steps_per_period, transient_periods, record_periods)  # before building
    check_step(scene, scene.period / spp)
    kernel = build(scene, solver, kind="periodic")
    return kernel.run_periodic(
        steps_per_period=steps_per_period,
        transient_periods=transient_periods,
        record_periods=record_periods,
        q0=q0,
        u0=u0,
        active0=active0,
        stuck0=stuck0,
    )


def run_periodic_values(
    kernels: Sequence[Kernel],
    *,
    steps_per_period: int = 1000,
    transient_periods: int = 30,
    record_periods: int = 20,
    q0: Any = None,
    u0: Any = None,
    active0: np.ndarray | None = None,
    stuck0: np.ndarray | None = None,
) -> Iterator[tuple[Any, float]]:
    """Periodic runs of kernels of one structure (the values of a sweep), each from the state
    the one before it ended in.

    The results are those of ``kernels[k].run_periodic(...)`` called in turn, each run
    started from the end state of the one before it (a continuation), to the bit; the runs
    share their set-up (the start's checks, the kernel's arrays), and each value adds only
    its stable-step check and the call of the kernel.

    Parameters
    ----------
    kernels : sequence of Kernel
        Kernels of one module (:attr:`Kernel.module`): the same structure, each with its values.
    steps_per_period, transient_periods, record_periods : int
        As for :meth:`Kernel.run_periodic`, the same for every run.
    q0, u0, active0, stuck0 : optional
        The start of the first run, as for :meth:`Kernel.run_periodic`.

    Yields
    ------
    (PeriodicResult, float)
        Each run's result and its run time [s], in the order of ``kernels``.

    Raises
    ------
    ParameterError
        If the kernels do not share a module, before any run.
    NsdynError
        A run's failure, or a value's unstable step (:func:`~nsdyn.stability.check_step`), as
        :meth:`Kernel.run_periodic` raises it: after the results of the runs before it.
    """
    kernels = list(kernels)
    if not kernels:
        return
    first = kernels[0]
    if any(k.module is not first.module for k in kernels):
        raise ParameterError("run_periodic_values: the kernels must share one module (one scene structure)")
    spp, transient, record = first._periods(steps_per_period, transient_periods, record_periods)
    yield from _periodic_runs(kernels, spp, transient, record, *first._start(spp, q0, u0, active0, stuck0))


def _periodic_runs(kernels: list[Kernel], spp: int, transient: int, record: int, q, u, act, stk):
    """The runs of :func:`run_periodic_values` from the kernel's arrays ``q``, ``u``, ``act``,
    ``stk`` (the checked start, carried from run to run): (result, seconds) each."""
    first = kernels[0]
    nv, n, nc = len(kernels), first.scene.n, len(first.scene.contacts)
    function = first.module.periodic
    values = np.empty((nv, record, len(first.scene.observables)))
    stats = np.zeros((nv, len(Slot)))
    fail = np.zeros(FAIL_SIZE)
    Q, U = np.empty((nv, n)), np.empty((nv, n))
    ACT, STK = np.empty((nv, nc), np.bool_), np.empty((nv, nc), np.bool_)
    sgn = np.empty(max(nc, 1))
    for i, k in enumerate(kernels):
        period = float(k.scene.period)
        if i:  # (the first's, with its start)
            check_step(k.scene, period / spp)
        sgn[:] = 1.0
        args = (k.params, k.contact_params, q, u, act, sgn, stk, transient, record, spp, period, period / spp)
        start = time.perf_counter()
        code = first.invoke(function, (*args, values[i], stats[i], fail, *first.callbacks))
        seconds = time.perf_counter() - start
        if code:
            k.raise_failure(int(code), fail, nc, act)
        Q[i], U[i], ACT[i], STK[i] = q, u, act, stk
        yield k._result(spp, transient, record, values[i], Q[i], U[i], ACT[i], STK[i], stats[i]), seconds


def replayed_kernel(scene: Scene, solver: str | LCPSolver = DEFAULT_SOLVER) -> Kernel | None:
    """The periodic kernel of ``scene`` from a template of its structure, or None.

    A sweep's later values have the structure of its first: their kernels come from its
    template (:func:`nsdyn.compiled.replay.replayed`) without :func:`explain`'s checks, which a
    template's scene passed, and whose answer then depends only on what the template's matcher
    compares (the classes of the parts, their exact fields, the solver and the emitters). Not
    so for a kernel that calls a researcher's compiled functions (a user force, a part's
    ``compiled_form``): numba's verdict on such a function can depend on the part's numbers,
    so those scenes are checked at every value. None where no template matches, for those,
    or for a scene without a period: :func:`explain`, then :func:`periodic_kernel`, as for
    any scene.
    """
    if not _GENERATED or not isinstance(scene, Scene) or scene.period is None:
        return None
    try:
        spec = solver_spec(solver)
        keys = _user_keys(scene)
    except NsdynError:  # (explain says why)
        return None
    generated = replay.replayed(scene, spec, None, keys, kind="periodic")
    if generated is None or generated.user_functions:
        return None
    return _kernel(scene, spec, None, generated)


def periodic_kernel(scene: Scene, solver: str | LCPSolver = DEFAULT_SOLVER) -> Kernel:
    """The periodic kernel of a scene that :func:`supports` accepted (no second check).

    This is what :func:`nsdyn.periodic.run_periodic` calls after
    :func:`supports`: the checks are made once per value, not twice.

    Raises
    ------
    ParameterError
        If the scene declares no forcing period.
    """
    check_scene(scene)
    if scene.period is None:
        raise ParameterError(f"scene {scene.name!r} declares no forcing `period`")
    return _build(scene, solver, None, "periodic")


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
    stuck0: np.ndarray | None = None,
) -> Trajectory:
    """:func:`nsdyn.stepping.simulate` on the compiled kernel (same arguments, same :class:`Trajectory`).

    ``settings["path"]`` is ``"compiled"``.
    """
    check_scene(scene)
    dt, steps = check_duration(dt, t_end, steps, t0)
    n_steps, t0, record_every = check_recording(steps, t0, record_every, record_impulses)
    check_record_size(n_steps, record_every, scene.n, len(scene.contacts), record_impulses)
    check_step(scene, dt)
    kernel = build(scene, solver, fallback, kind="trajectory")
    q = scene._state(q0, scene.q0, "q0")
    u = scene._state(u0, scene.u0, "u0")
    n, nc = scene.n, len(scene.contacts)
    K = len(range(0, n_steps + 1, record_every)) + (0 if n_steps % record_every == 0 else 1)
    T = np.empty(K)
    Q = np.empty((K, n))
    U = np.empty((K, n))
    T[0], Q[0], U[0] = t0, q, u
    rows = n_steps if record_impulses else 0
    PN = np.zeros((rows, nc))
    PT = np.zeros((rows, nc))
    ACT = np.zeros((rows, nc), dtype=np.bool_)
    static = scene.has_static_friction
    STK = np.zeros((rows if static else 0, nc), dtype=np.bool_)
    act = np.zeros(nc, dtype=np.bool_)
    sgn = np.ones(max(nc, 1))
    stk = _stuck0(scene, q, u, stuck0)
    stats = np.zeros(len(Slot))
    fail = np.zeros(FAIL_SIZE)
    args = (
        kernel.params,
        kernel.contact_params,
        q,
        u,
        act,
        sgn,
        stk,
        n_steps,
        float(t0),
        dt,
        record_every,
        T,
        Q,
        U,
        PN,
        PT,
        ACT,
        STK,
        bool(record_impulses),
        stats,
        fail,
        *kernel.callbacks,
    )
    kernel.call(kernel.module.trajectory, args, fail, nc, act)
    return Trajectory(
        t=T,
        q=Q,
        u=U,
        coordinates=scene.coordinates,
        contacts=tuple(c.name for c in scene.contacts),
        impulse_normal=PN if record_impulses else None,
        impulse_tangent=PT if record_impulses else None,
        active=ACT if record_impulses else None,
        stats=_stats(stats),
        stuck=STK if record_impulses and static else None,
        stuck_end=stk if static else None,
        settings={
            "dt": dt,
            "solver": kernel.spec.name,
            "fallback": None if kernel.fallback is None else kernel.fallback.name,
            "scene": scene.name,
            "parameters": dict(scene.parameters),
            "path": "compiled",
            "kernel": kernel.key,
        },
    )
