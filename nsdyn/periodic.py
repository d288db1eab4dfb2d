"""Runs of periodically forced scenes, recording observables once per period.

:func:`run_periodic` integrates a scene that declares a forcing ``period``
for ``transient_periods`` periods (to let transients die), then records each
declared observable (:mod:`nsdyn.observables`) over each of the next
``record_periods`` periods; the scene's aggregates (``Scene.aggregates``)
follow as further columns, combined from those values on either path. The
run starts at ``t = 0`` (phase 0 of the forcing) from the given state, and
lasts a whole number of periods, so a continuation that feeds the end state
of one run into the next keeps the forcing phase continuous.

This is the unit of work of a parameter sweep (:mod:`nsdyn.sweep`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from nsdyn.backends import check_backend, compiled_backend
from nsdyn.errors import ParameterError
from nsdyn.observables import PeriodRecord
from nsdyn.results import Stats
from nsdyn.scene import Scene
from nsdyn.solvers import LCPSolver
from nsdyn.stability import check_theta
from nsdyn.stepping import DEFAULT_SOLVER, MoreauMidpoint, check_count, check_scene

__all__ = ["PeriodicResult", "PreparedScene", "prepare", "run_in_turn", "run_periodic", "with_aggregates"]


@dataclasses.dataclass(frozen=True, eq=False)
class PeriodicResult:
    """What :func:`run_periodic` returns.

    Attributes
    ----------
    names : tuple of str
        Observable names, the columns of ``values``.
    units : tuple of str
    values : ndarray, shape (record_periods, n_observables)
        Observable values, one row per recorded period.
    q, u : ndarray, shape (n,)
        State at the end of the run (the continuation state).
    active : ndarray of bool, shape (n_contacts,)
        Active set of the last step (carried into the next run, for impact counts).
    stats : Stats
    settings : dict
        dt [s], steps per period, solver, backend.
    stuck : ndarray of bool, shape (n_contacts,) or None
        Static friction: the contacts that stuck in the last step (a continued
        run's ``stuck0``); None for scenes without static friction.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray
    q: np.ndarray
    u: np.ndarray
    active: np.ndarray
    stats: Stats
    settings: dict[str, Any]
    stuck: np.ndarray | None = None


def check_periods(steps_per_period: Any, transient_periods: Any, record_periods: Any) -> tuple[int, int, int]:
    """Validate ``(steps_per_period >= 1, transient_periods >= 0, record_periods >= 0)``.

    Shared by :func:`run_periodic`, :meth:`PreparedScene.run` and the compiled path.
    """
    return (
        check_count("steps_per_period", steps_per_period, 1),
        check_count("transient_periods", transient_periods, 0),
        check_count("record_periods", record_periods, 0),
    )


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
    backend: str = "auto",
    theta: float | None = None,
    stuck0: np.ndarray | None = None,
) -> PeriodicResult:
    """Integrate whole forcing periods and record the scene's observables per period.

    Parameters
    ----------
    scene : Scene
        Must declare a ``period`` [s] and observables.
    steps_per_period : int
        Time steps per period; ``dt = period / steps_per_period`` [s].
    transient_periods, record_periods : int
        Periods run before recording, and periods recorded.
    q0, u0 : array_like or dict, optional
        Initial state (default: the scene's).
    active0 : ndarray of bool, optional
        Active set of the step before the run (default: none active).
    solver : str or LCPSolver
    backend : {"auto", "python", "compiled"}
        ``"compiled"`` uses the compiled kernel of :mod:`nsdyn.compiled`;
        ``"auto"`` uses it when it supports the scene and the solver.
    theta : float, optional
        Moreau-Jean's theta method for the linear springs and dampers
        (:mod:`nsdyn.stability`); Python path only (``"auto"`` takes it).
    stuck0 : ndarray of bool, shape (n_contacts,), optional
        Static friction: the contacts that stuck in the step before the run
        (an earlier run's ``stuck``, to continue it); default: the contacts at
        rest at ``q0``, ``u0`` (:func:`nsdyn.stability.initially_stuck`).

    Returns
    -------
    PeriodicResult

    Raises
    ------
    UnstableStep
        If the explicit step is unstable for the scene's springs and dampers
        (:func:`nsdyn.stability.check_step`), before any step is taken.
    """
    check_scene(scene)
    if scene.period is None:
        raise ParameterError(f"scene {scene.name!r} declares no forcing `period`")
    check_periods(steps_per_period, transient_periods, record_periods)
    return prepare(scene, solver, backend, theta=theta).run(
        steps_per_period=steps_per_period,
        transient_periods=transient_periods,
        record_periods=record_periods,
        q0=q0,
        u0=u0,
        active0=active0,
        stuck0=stuck0,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class PreparedScene:
    """A scene with its backend chosen (and its compiled kernel built), ready to run.

    What :func:`prepare` returns: :func:`run_periodic` is ``prepare(scene,
    solver, backend).run(...)``. Preparing once and running several times
    (the two directions of a sweep walk the same values) builds the kernel's
    parameter vector once.

    Attributes
    ----------
    scene : Scene
    solver : str or LCPSolver
    kernel : nsdyn.compiled.Kernel or None
        The compiled kernel, or None for the Python path.
    """

    scene: Scene
    solver: str | LCPSolver
    kernel: Any
    theta: float | None = None

    @property
    def backend(self) -> str:
        """``"compiled"`` or ``"python"``: the path :meth:`run` takes."""
        return "python" if self.kernel is None else "compiled"

    def run(
        self,
        *,
        steps_per_period: int = 1000,
        transient_periods: int = 30,
        record_periods: int = 20,
        q0: Any = None,
        u0: Any = None,
        active0: np.ndarray | None = None,
        stuck0: np.ndarray | None = None,
    ) -> PeriodicResult:
        """:func:`run_periodic` of the prepared scene (same arguments and result)."""
        ((result, _),) = run_in_turn(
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


def run_in_turn(
    readies: Sequence[PreparedScene],
    *,
    steps_per_period: int = 1000,
    transient_periods: int = 30,
    record_periods: int = 20,
    q0: Any = None,
    u0: Any = None,
    active0: np.ndarray | None = None,
    stuck0: np.ndarray | None = None,
) -> Iterator[tuple[PeriodicResult, float]]:
    """Run prepared scenes one after the other, each from the state the one before it ended in
    (a continuation: the values of a sweep's branch).

    The results are those of each ``ready.run(...)`` in turn with the end state of the one
    before it as ``q0``, ``u0``, ``active0`` and ``stuck0``. Scenes in a row whose kernels
    share a module (one structure, other values) share their runs' set-up
    (:func:`nsdyn.compiled.run_periodic_values`); the others run one by one.

    Parameters
    ----------
    readies : sequence of PreparedScene
    steps_per_period, transient_periods, record_periods : int
        As for :func:`run_periodic`, the same for every run.
    q0, u0, active0, stuck0 : optional
        The start of the first run, as for :func:`run_periodic`.

    Yields
    ------
    (PeriodicResult, float)
        Each run's result and its run time [s], in the order of ``readies``.

    Raises
    ------
    NsdynError
        A run's failure, as its ``run`` raises it, after the results of the runs before it.
    """
    from nsdyn.compiled import run_periodic_values

    spp, transient, record = check_periods(steps_per_period, transient_periods, record_periods)
    periods = dict(steps_per_period=spp, transient_periods=transient, record_periods=record)
    start = dict(q0=q0, u0=u0, active0=active0, stuck0=stuck0)
    i = 0
    while i < len(readies):
        kernel = readies[i].kernel
        j = i + 1
        while kernel is not None and j < len(readies) and _shares_module(readies[j], kernel):
            j += 1
        if kernel is None:
            r = readies[i]
            began = time.perf_counter()
            result = _run_python(r.scene, spp, transient, record, solver=r.solver, theta=r.theta, **start)
            runs: Iterable[tuple[PeriodicResult, float]] = [(result, time.perf_counter() - began)]
        else:
            runs = run_periodic_values([r.kernel for r in readies[i:j]], **periods, **start)
        for ready, (result, seconds) in zip(readies[i:j], runs, strict=False):
            result = with_aggregates(ready.scene, result)
            start = dict(q0=result.q, u0=result.u, active0=result.active, stuck0=result.stuck)
            yield result, seconds
        i = j


def _shares_module(ready: PreparedScene, kernel: Any) -> bool:
    return ready.kernel is not None and ready.kernel.module is kernel.module


def recorded_names(scene: Scene) -> tuple[str, ...]:
    """The names of the columns a periodic run of ``scene`` records: its observables, then its
    aggregates, without the parts of an aggregate with ``keep_parts=False``."""
    names = tuple(o.name for o in scene.observables) + tuple(a.name for a in scene.aggregates)
    hidden = {p for a in scene.aggregates if not a.keep_parts for p in a.parts}
    return tuple(name for name in names if name not in hidden)


def with_aggregates(scene: Scene, result: PeriodicResult) -> PeriodicResult:
    """``result`` with a column appended for each of ``scene.aggregates`` (unchanged if none).

    The columns of the parts of an aggregate with ``keep_parts=False`` are left out.
    """
    if not scene.aggregates:
        return result
    values = result.values
    extra = [a.combine(result.names, values) for a in scene.aggregates]  # shape (record_periods,) each
    names = result.names + tuple(a.name for a in scene.aggregates)
    units = result.units + tuple(a.unit for a in scene.aggregates)
    values = np.column_stack([values, *extra])
    hidden = {p for a in scene.aggregates if not a.keep_parts for p in a.parts}
    keep = [j for j, name in enumerate(names) if name not in hidden]
    return dataclasses.replace(
        result,
        names=tuple(names[j] for j in keep),
        units=tuple(units[j] for j in keep),
        values=values[:, keep],
    )


def prepare(
    scene: Scene, solver: str | LCPSolver = DEFAULT_SOLVER, backend: str = "auto", theta: float | None = None
) -> PreparedScene:
    """Choose the backend for ``scene`` and ``solver`` (and build its kernel) once.

    Parameters
    ----------
    scene : Scene
        Must declare a ``period`` [s].
    solver : str or LCPSolver
    backend : {"auto", "python", "compiled"}
        As for :func:`run_periodic`.
    theta : float, optional
        As for :func:`run_periodic`.

    Returns
    -------
    PreparedScene

    Raises
    ------
    ParameterError
        For a scene without a period, a ``theta`` that is not None or in [0, 1], an
        unknown backend, or ``backend="compiled"`` with a scene or solver the kernels
        do not support (naming why).
    """
    check_scene(scene)
    if scene.period is None:
        raise ParameterError(f"scene {scene.name!r} declares no forcing `period`")
    theta = check_theta(theta)  # (now, not when the prepared scene first runs)
    kernel = _replayed_kernel(scene, solver, backend, theta)
    if kernel is not None:  # a sweep's later value: the kernel of its first's structure
        return PreparedScene(scene, solver, kernel)
    compiled = compiled_backend(scene, solver, backend, theta)
    if compiled is not None:
        # compiled_backend made the checks: build (or find) the kernel without repeating them
        return PreparedScene(scene, solver, compiled.periodic_kernel(scene, solver))
    return PreparedScene(scene, solver, None, theta)


def _replayed_kernel(scene: Scene, solver, backend: str, theta: float | None) -> Any:
    """:func:`nsdyn.compiled.replayed_kernel` where ``backend`` and ``theta`` allow the kernels."""
    check_backend(backend)
    if backend == "python" or theta is not None:
        return None
    try:
        from nsdyn.compiled import replayed_kernel
    except ImportError:  # numba missing
        return None
    return replayed_kernel(scene, solver)


def _run_python(
    scene, steps_per_period, transient_periods, record_periods, q0, u0, active0, solver, theta, stuck0
):
    period = scene.period
    stepper = MoreauMidpoint(scene, period / steps_per_period, solver=solver, theta=theta)
    q = scene._state(q0, scene.q0, "q0")
    u = scene._state(u0, scene.u0, "u0")
    # the stick state: stuck0 into the first run (else its first step sets it from q, u), then carried
    traj = stepper.run(0, 0.0, q, u, stuck0=stuck0)
    nc = len(scene.contacts)
    active = np.zeros(nc, dtype=bool) if active0 is None else np.asarray(active0, dtype=bool).copy()
    stats = Stats()
    # step i of period p starts at t = p T + i dt (the compiled kernel uses the same times)
    for p in range(transient_periods):
        traj = stepper.run(steps_per_period, p * period, q, u, record_every=steps_per_period)
        stats = stats.merge(traj.stats)
        q, u = traj.q[-1], traj.u[-1]
        active = stepper.info.active.copy()
    observables = scene.observables
    values = np.empty((record_periods, len(observables)))
    for k in range(record_periods):
        t0 = (transient_periods + k) * period
        traj = stepper.run(steps_per_period, t0, q, u, record_impulses=True)
        stats = stats.merge(traj.stats)
        record = PeriodRecord(traj.q, traj.u, traj.impulse_normal, traj.active, active, period)
        values[k] = [obs.evaluate(scene, record) for obs in observables]
        q, u = traj.q[-1], traj.u[-1]
        active = traj.active[-1].copy()
    return PeriodicResult(
        names=tuple(o.name for o in observables),
        units=tuple(o.unit for o in observables),
        values=values,
        q=q.copy(),
        u=u.copy(),
        active=active,
        stats=stats,
        stuck=traj.stuck_end,
        settings={
            "dt": period / steps_per_period,
            "steps_per_period": steps_per_period,
            "transient_periods": transient_periods,
            "record_periods": record_periods,
            "solver": stepper.solver.name,
            "backend": "python",
        },
    )
