"""Continuation sweeps of periodically forced models.

A sweep walks one model parameter through a list of values. Each value is a
:func:`~nsdyn.periodic.run_periodic` run (transient periods, then recorded
periods) that starts at ``t = 0`` from the state in which the previous value's
run ended (coordinates, velocities and active set); the first value starts from
the scene's own (resting) state. Because every run lasts a whole number of
periods and starts at phase 0 of its forcing, the forcing phase is continuous
along the sweep. Walking the values upwards and downwards may end on different
branches of the response (hysteresis), so both directions belong to a result.

The unit of work is a :class:`Branch`: one direction of one combination of
the ``grid`` parameters. Branches are independent of each other, so they can
run in parallel (``executor``); the values within a branch cannot (each needs
the end state of the one before). With ``checkpoint_dir`` each branch saves
its continuation state after every value, and a sweep started again with the
same definition resumes where it stopped.

>>> from nsdyn.sweep import sweep
>>> result = sweep("wrmma", "f_ratio", [0.95, 1.0, 1.05], direction="both",
...                fixed={"tethered": True}, steps_per_period=200,
...                transient_periods=2, record_periods=2)        # doctest: +SKIP
>>> result.to_csv("response.csv")                                  # doctest: +SKIP

Executors
---------
``executor`` is ``None`` (run in this process, one branch after the other),
an integer ``n`` (a :class:`concurrent.futures.ProcessPoolExecutor` with ``n``
workers, 0 for one per core), ``"processes"`` (one worker per core), or any
object with ``submit(fn, *args)`` returning a future with ``result()`` -- a
``ProcessPoolExecutor`` of your own or a ``dask.distributed.Client``.
Workers of a pool made here end with this process, and leave Ctrl-C to it.

Several processes may share a checkpoint directory: each branch is computed by
the process holding its claim, the others load its checkpoint
(:mod:`nsdyn.checkpoints`). Results are written with :meth:`SweepResult.write`
(CSV, or NetCDF for ``.nc``), atomically; :func:`check_output` checks an output
path before a run, and :func:`save_result` keeps the results elsewhere when the
path cannot be written after all.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import dataclasses
import enum
import functools
import gc
import hashlib
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from nsdyn import checkpoints
from nsdyn.backends import check_backend
from nsdyn.checkpoints import BranchState, CheckpointWarning
from nsdyn.checks import file_path
from nsdyn.errors import NsdynError, OutputError, ParameterError
from nsdyn.floattext import reprs, write_table
from nsdyn.modelfile import Model, is_model_file, load_model, source_file
from nsdyn.periodic import prepare, recorded_names, run_in_turn
from nsdyn.results import Stats
from nsdyn.solvers import LCPSolver, get_solver
from nsdyn.stability import check_step, check_theta
from nsdyn.stepping import DEFAULT_SOLVER, check_count

__all__ = [
    "Direction",
    "SweepSettings",
    "Branch",
    "BranchResult",
    "SweepResult",
    "Task",
    "Deferred",
    "CheckpointWarning",
    "sweep",
    "make_branches",
    "run_branch",
    "run_branch_group",
    "run_branches",
    "execute",
    "read_csv",
    "check_output",
    "save_result",
    "check_kernel_cache",
    "parse_values",
    "heap_frozen",
]


class Direction(enum.Enum):
    """The order in which a branch walks its values."""

    UP = "up"
    DOWN = "down"


def _directions(direction: str | Direction) -> tuple[Direction, ...]:
    if isinstance(direction, Direction):
        return (direction,)
    if direction == "both":
        return (Direction.UP, Direction.DOWN)
    try:
        return (Direction(direction),)
    except ValueError:
        raise ParameterError(f"`direction` must be 'up', 'down' or 'both', got {direction!r}") from None


@dataclasses.dataclass(frozen=True)
class SweepSettings:
    """How each value of a sweep is run (see :func:`~nsdyn.periodic.run_periodic`).

    Attributes
    ----------
    transient_periods : int
        Periods run, at each value, before recording.
    record_periods : int
        Periods recorded at each value (rows per value in the result).
    steps_per_period : int
        Time steps per forcing period; ``dt = T / steps_per_period`` [s].
    solver : str or LCPSolver
        The contact solver.
    backend : str
        ``"auto"``, ``"python"`` or ``"compiled"``.
    theta : float, optional
        Moreau-Jean's theta method for the linear springs and dampers
        (:mod:`nsdyn.stability`; the reference path only), None for the
        explicit midpoint step.
    """

    transient_periods: int = 30
    record_periods: int = 20
    steps_per_period: int = 1000
    solver: str | LCPSolver = DEFAULT_SOLVER
    backend: str = "auto"
    theta: float | None = None

    def __post_init__(self) -> None:
        for name, minimum in (("transient_periods", 0), ("record_periods", 1), ("steps_per_period", 1)):
            check_count(name, getattr(self, name), minimum)
        check_backend(self.backend)
        check_theta(self.theta)
        get_solver(self.solver)  # an unknown solver is an error now, not in a worker later

    @property
    def solver_label(self) -> str:
        """The solver's name, with its options when an object was given."""
        if isinstance(self.solver, str):
            return self.solver
        options = dataclasses.asdict(self.solver.options)
        return f"{self.solver.name}{json.dumps(options, sort_keys=True, default=repr)}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "transient_periods": int(self.transient_periods),
            "record_periods": int(self.record_periods),
            "steps_per_period": int(self.steps_per_period),
            "solver": self.solver_label,
            "backend": self.backend,
            # only where given: the branches (and checkpoints) of explicit steps keep their identity
            **({} if self.theta is None else {"theta": float(self.theta)}),
        }


def _plain(value: Any) -> Any:
    """A JSON- and CSV-friendly Python scalar."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value


def model_digest(model: str) -> str:
    """SHA-256 (16 hex digits) of the source file of ``model`` (a model file's path or a bundled
    model's name); ``""`` where it has none that can be read."""
    path = source_file(model)
    try:
        return "" if path is None else hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    except OSError:
        return ""


#: The longest readable part of a checkpoint's file name (before its hash) [characters].
CHECKPOINT_STEM = 160


@dataclasses.dataclass(frozen=True)
class Branch:
    """One direction of one grid combination of a sweep: the unit of (parallel) work.

    Attributes
    ----------
    model : str
        A bundled model's name or a model file's absolute path.
    param : str
        The swept parameter.
    values : tuple of float
        Its values, in the order walked (ascending for ``UP``).
    direction : Direction
    fixed : tuple of (str, value)
        Every other parameter given to the model, grid values included.
    grid : tuple of (str, value)
        The grid parameters of this branch and their values (also in ``fixed``).
    settings : SweepSettings
    """

    model: str
    param: str
    values: tuple[float, ...]
    direction: Direction
    fixed: tuple[tuple[str, Any], ...]
    grid: tuple[tuple[str, Any], ...]
    settings: SweepSettings

    def parameters(self, value: float) -> dict[str, Any]:
        """The model parameters for one value of the swept parameter."""
        return {**dict(self.fixed), self.param: value}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (what a checkpoint is checked against)."""
        return {
            "model": self.model,
            "param": self.param,
            "values": [float(v) for v in self.values],
            "direction": self.direction.value,
            "fixed": [[k, _plain(v)] for k, v in self.fixed],
            "grid": [[k, _plain(v)] for k, v in self.grid],
            "settings": self.settings.to_dict(),
        }

    def identity(self) -> dict[str, Any]:
        """What determines the branch's results: :meth:`to_dict` without the backend, with the
        hash of the model's source file (:func:`model_digest`).

        The backend (Python or compiled) computes the same values up to
        rounding, so a checkpoint written by one can be resumed by the other.
        An edit of the model file (its defaults, its physics) gives another
        identity: its checkpoints are not resumed with the edited model.
        """
        spec = self.to_dict()
        del spec["settings"]["backend"]
        spec["model_source"] = model_digest(self.model)
        return spec

    @property
    def key(self) -> str:
        """A short stable identifier (hash of :meth:`identity`)."""
        text = json.dumps(self.identity(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @property
    def label(self) -> str:
        """Human-readable name, e.g. ``wrmma f_ratio up B=0.005``."""
        grid = " ".join(f"{k}={_plain(v)}" for k, v in self.grid)
        return f"{Path(self.model).stem} {self.param} {self.direction.value}" + (f" {grid}" if grid else "")

    def checkpoint_path(self, directory: str | Path) -> Path:
        """Where this branch keeps its continuation state in ``directory``."""
        stem = "-".join([Path(self.model).stem, self.param, self.direction.value])
        for k, v in self.grid:
            stem += f"-{k}={_plain(v)}"
        safe = "".join(ch if ch.isalnum() or ch in "-_=." else "_" for ch in stem)
        # the name, with its hash, ".lock", a temporary's or a set-aside file's suffix, within the
        # 255 bytes of a file name (many grid parameters); the hash alone tells the branches apart
        return Path(directory) / f"{safe[:CHECKPOINT_STEM]}-{self.key}.npz"


@dataclasses.dataclass(frozen=True, eq=False)
class BranchResult:
    """What running a :class:`Branch` gives.

    Attributes
    ----------
    branch : Branch
    names, units : tuple of str
        Observable names and units.
    values : ndarray, shape (n_values, record_periods, n_observables)
        Observables per value (in the branch's order) and recorded period.
    q, u : ndarray, shape (n,)
        The continuation state after the last value.
    active : ndarray of bool, shape (n_contacts,)
    elapsed : ndarray, shape (n_values,)
        Wall time of each value's run [s] (as measured when it ran, also
        across a resume).
    stats : Stats
        Counters of the runs of this call (values restored from a checkpoint
        add nothing).
    backend : str
        The backend that ran the values of this call (``"checkpoint"`` if all
        were restored).
    resumed : int
        Number of values restored from a checkpoint.
    """

    branch: Branch
    names: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray
    q: np.ndarray
    u: np.ndarray
    active: np.ndarray
    elapsed: np.ndarray
    stats: Stats
    backend: str
    resumed: int = 0

    def observable(self, name: str) -> np.ndarray:
        """The values of one observable, shape (n_values, record_periods)."""
        if name not in self.names:
            raise ParameterError(f"unknown observable {name!r}; observables are {list(self.names)}")
        return self.values[:, :, self.names.index(name)]


# -- running branches ---------------------------------------------------------------------------


#: What a branch does when another process holds its claim (see :mod:`nsdyn.checkpoints`):
#: ``"wait"`` for it (then load its checkpoint, or take the branch over if that process died),
#: or ``"defer"`` (return a :class:`Deferred` and let the caller come back later).
CLAIMED = ("wait", "defer")


@dataclasses.dataclass(frozen=True)
class Deferred:
    """A task's answer when some of its branches are being computed by another process.

    :func:`execute` runs ``retry`` (which waits for those branches) after
    the other tasks, and :meth:`complete` joins its result to ``done``.

    Attributes
    ----------
    done : tuple of BranchResult or None
        The task's results so far, None where a branch was deferred.
    retry : Task
        Runs the deferred branches, waiting for their claims.
    single : bool
        The task returns one result (:func:`run_branch`), not a list.
    """

    done: tuple[Any, ...]
    retry: Task
    single: bool = False

    def complete(self, retried: Any) -> Any:
        """The task's full result, given what ``retry`` returned."""
        if self.single:
            return retried
        rest = iter(retried)
        return [next(rest) if r is None else r for r in self.done]


#: How many :func:`heap_frozen` contexts are open in this process (its threads share one heap),
#: and whether the outermost froze the heap (and so unfreezes it at its exit).
_FROZEN_DEPTH = 0
_FROZEN_OWNED = False
_FROZEN_LOCK = threading.Lock()


@contextlib.contextmanager
def heap_frozen():
    """Leave the objects that exist on entry out of the garbage collector's passes until exit.

    A sweep makes some hundreds of objects a value (scenes, results) and keeps some of them,
    and what it keeps sets off the collector's passes; a full pass traverses every object of the
    process (numpy's, scipy's and numba's are some 120,000: about 25 ms). Inside this context a
    pass traverses only what was made since its entry, or since the sweep last added what it
    keeps to the frozen objects (:func:`gc.freeze`). Objects are freed by their reference
    counts as before, and cycles of garbage among the new ones by the collector; a cycle among
    the frozen ones waits for the exit, where the heap is unfrozen. Nested and concurrent
    contexts share one freeze. A process that froze its heap itself (``gc.get_freeze_count()``
    nonzero on entry, as the ``nsdyn`` command does after its imports) keeps it frozen: what the
    context froze stays frozen with it.

    Used by :func:`make_branches` and :func:`run_branch_group`; around a loop of one's own
    that keeps many results it does the same.
    """
    global _FROZEN_DEPTH, _FROZEN_OWNED
    with _FROZEN_LOCK:
        if _FROZEN_DEPTH == 0:
            _FROZEN_OWNED = gc.get_freeze_count() == 0
            gc.freeze()
        _FROZEN_DEPTH += 1
    try:
        yield
    finally:
        with _FROZEN_LOCK:
            _FROZEN_DEPTH -= 1
            if _FROZEN_DEPTH == 0 and _FROZEN_OWNED:
                gc.unfreeze()


def _heap_settled() -> None:
    """Inside :func:`heap_frozen`: the objects made so far join the frozen ones. A sweep keeps
    what it makes (the scenes built to check the values, the results of the values run), and
    each kept object would otherwise be traversed by a young pass or two before it is old; cycles
    of garbage made since the last young pass wait for the exit."""
    if _FROZEN_DEPTH:
        gc.freeze()


def run_branch(
    branch: Branch,
    checkpoint_dir: str | Path | None = None,
    on_progress: Callable[[int], Any] | None = None,
    *,
    claimed: str = "wait",
) -> BranchResult | Deferred:
    """Walk the values of a branch (continuation), resuming from a checkpoint if there is one.

    Parameters
    ----------
    branch : Branch
    checkpoint_dir : path, optional
        Keep the continuation state after every value in
        :meth:`Branch.checkpoint_path` of this directory, and compute the
        branch only while holding its claim (:mod:`nsdyn.checkpoints`), so
        that processes sharing the directory never compute a branch twice.
    on_progress : callable, optional
        Called with 1 after each value (and with the number restored).
    claimed : {"wait", "defer"}
        If another process holds the branch's claim: wait for it, then load
        its checkpoint (or continue from it, if that process died); or return
        a :class:`Deferred` at once.

    Returns
    -------
    BranchResult, or Deferred (only with ``claimed="defer"``)
    """
    out = run_branch_group([branch], checkpoint_dir, on_progress, claimed=claimed)
    if isinstance(out, Deferred):
        return Deferred((None,), Task(run_branch, (branch, out.retry.args[1]), len(branch.values)), True)
    return out[0]


@heap_frozen()
def run_branch_group(
    branches: Sequence[Branch],
    checkpoint_dir: str | Path | None = None,
    on_progress: Callable[[int], Any] | None = None,
    *,
    claimed: str = "wait",
) -> list[BranchResult] | Deferred:
    """Run several branches one after the other in this process, preparing each value once.

    The branches of one grid combination (its ``up`` and ``down`` directions)
    walk the same values. Each value's scene is built, and its kernel (or its
    parameter vector) generated, by the first branch that needs it; the
    others reuse it. Each branch continues from its own states, exactly as
    :func:`run_branch` would run it, and keeps its own checkpoint. Branches
    claimed by another process come last (``claimed="wait"``) or are left
    to a :class:`Deferred` (``"defer"``).

    Parameters
    ----------
    branches : sequence of Branch
    checkpoint_dir : path, optional
        As for :func:`run_branch`.
    on_progress : callable, optional
        As for :func:`run_branch`.
    claimed : {"wait", "defer"}
        As for :func:`run_branch`.

    Returns
    -------
    list of BranchResult
        In the order of ``branches`` (or a Deferred, only with ``claimed="defer"``).
    """
    if claimed not in CLAIMED:
        raise ParameterError(f"`claimed` must be one of {CLAIMED}, got {claimed!r}")
    prepared: dict[Any, Any] = {}
    results: list[BranchResult | None] = [None] * len(branches)
    if checkpoint_dir is None:
        return [_run_branch(b, None, on_progress, prepared) for b in branches]
    directory = Path(checkpoint_dir)
    directory.mkdir(parents=True, exist_ok=True)
    busy = []
    for i, b in enumerate(branches):
        with checkpoints.claimed(b.checkpoint_path(directory), block=False) as claim:
            if claim is None:
                busy.append(i)
            else:
                results[i] = _run_branch(b, directory, on_progress, prepared)
    if busy and claimed == "defer":
        rest = tuple(branches[i] for i in busy)
        retry = Task(run_branch_group, (rest, str(checkpoint_dir)), sum(len(b.values) for b in rest))
        return Deferred(tuple(results), retry)
    for i in busy:
        # another process computes it: wait for its claim, then resume from (or load) its checkpoint
        with checkpoints.claimed(branches[i].checkpoint_path(directory), block=True):
            results[i] = _run_branch(branches[i], directory, on_progress, prepared)
    return results


def _base_key(model: str, params: Mapping[str, Any]) -> Any:
    """What the keys of a branch's scenes share: its model and the parameters other than the
    swept one, each float by its bits (``-0.0`` is not ``0.0``), each other value by its type
    and value (a value that is not hashable, a list of values per part, by its text)."""
    try:
        items = tuple(sorted((k, v.hex() if type(v) is float else (type(v), v)) for k, v in params.items()))
        hash(items)
    except TypeError:
        return repr((model, sorted((k, _plain(v)) for k, v in params.items())))
    return (model, items)


def _scene_key(base: Any, param: str, value: Any) -> tuple:
    """The key of the scene at ``param = value`` in :data:`_CHECKED` (``base``: :func:`_base_key`
    of the other parameters)."""
    return (base, param, value.hex() if type(value) is float else repr(value))


#: Scenes that :func:`make_branches` built to check the values, taken (once) by the branch runs
#: of this process, and of the worker processes forked after it, instead of building them again.
_CHECKED: dict[tuple, Any] = {}
#: At most this many are kept (a scene takes a few kB).
CHECKED_SCENES = 4096


def _keep_checked(key: tuple, scene: Any) -> None:
    if len(_CHECKED) >= CHECKED_SCENES:
        _CHECKED.pop(next(iter(_CHECKED)))  # the oldest
    _CHECKED[key] = scene


#: Least time [s] between two saves of a branch's checkpoint. The first value and the last are
#: always saved, and so are the values since the last save when the walk stops on an error (an
#: interrupt included): each save writes the whole branch, so a save after every value would
#: cost a sweep of fast values more than its runs (4 ms per save for 400 values of 20 periods).
CHECKPOINT_INTERVAL = 1.0


class _Saver:
    """Saves a branch's :class:`BranchState` to its checkpoint at most every
    :data:`CHECKPOINT_INTERVAL` seconds (nothing without a checkpoint path)."""

    def __init__(self, path: Path | None, identity: dict[str, Any], state: BranchState):
        self.path, self.identity, self.state = path, identity, state
        self.saved_done = state.done
        self.last = -math.inf
        self.warned = False

    def value_done(self, last: bool) -> None:
        """A value was added to the state: save if it is the last or the interval has passed."""
        if self.path is not None and (last or time.perf_counter() - self.last >= CHECKPOINT_INTERVAL):
            self.save()

    def flush(self) -> None:
        """Save the values added since the last save, if any."""
        if self.path is not None and self.state.done > self.saved_done:
            self.save()

    def save(self) -> None:
        try:
            self.state.save(self.path, self.identity)
        except OSError as exc:
            # the values are still here, and reach the result; only a resume loses them
            if not self.warned:
                warnings.warn(
                    f"checkpoint {str(self.path)!r} could not be saved ({exc.strerror or exc}); "
                    "the branch goes on without it",
                    CheckpointWarning,
                    stacklevel=4,
                )
            self.warned = True
        else:
            self.saved_done = self.state.done
        self.last = time.perf_counter()


def _run_branch(
    branch: Branch,
    checkpoint_dir: Path | None,
    on_progress: Callable[[int], Any] | None,
    prepared: dict[Any, Any] | None,
) -> BranchResult:
    """Run one branch (its claim already held, with a checkpoint directory)."""
    model = load_model(branch.model)
    s = branch.settings
    path = None if checkpoint_dir is None else branch.checkpoint_path(checkpoint_dir)
    state = None
    if path is not None:
        state = BranchState.load(path, branch.identity(), s.record_periods, len(branch.values))
    resumed = 0 if state is None else state.done
    if state is None:
        state = BranchState.empty()
    elif on_progress is not None and resumed:
        on_progress(resumed)
    stats = Stats()
    backends: set[str] = set()
    saver = _Saver(path, branch.identity(), state)
    todo = branch.values[state.done :]
    try:
        for first in range(0, len(todo), PREPARE_AHEAD):
            readies, failure = _prepare_values(branch, todo[first : first + PREPARE_AHEAD], model, prepared)
            _heap_settled()
            for result, seconds in run_in_turn(readies, **_continued(branch, state)):
                _add_value(state, result, seconds, backends)
                stats = stats.merge(result.stats)
                saver.value_done(last=state.done == len(branch.values))
                if on_progress is not None:
                    on_progress(1)
            if failure is not None:
                raise failure
    except BaseException as exc:
        if isinstance(exc, NsdynError):
            # the failure says when in the run; this says which run of the sweep (the first not done)
            value = branch.values[state.done] if state.done < len(branch.values) else math.nan
            exc.add_note(f"branch {branch.label!r} at {branch.param} = {value:g}")
        # the values walked before the error go with it (an exception's attributes pickle with it,
        # from a worker process too), for the caller to keep (:data:`PARTIAL`)
        if state.done:
            setattr(exc, PARTIAL, _branch_result(branch, state, stats, backends, resumed))
        raise
    finally:
        saver.flush()  # the values since the last save, also when the walk stops on an error
    return _branch_result(branch, state, stats, backends, resumed)


#: Values of a branch whose kernels (or parameter vectors) are made together before they are run:
#: a value's preparation costs less right after another's than after a run, which has pushed
#: its code and data out of the processor's caches (about 67 instead of 80 us a value of the
#: WRMMA on a shared 2-core machine, against 41 us for preparations alone).
PREPARE_AHEAD = 32


def _prepare_values(
    branch: Branch, values: Sequence[float], model: Model, prepared: dict[Any, Any] | None
) -> tuple[list[Any], Exception | None]:
    """The prepared scenes of ``values`` (:func:`~nsdyn.periodic.prepare`), and the error that
    stopped their preparation, if one did (the values before it still run first)."""
    s = branch.settings
    readies: list[Any] = []
    base = _base_key(branch.model, dict(branch.fixed))
    for value in values:
        try:
            key = _scene_key(base, branch.param, value)
            # (what a value's prepared scene is made from: the model, its parameters, the settings)
            made = (key, s.solver_label, s.backend, s.theta)
            ready = None if prepared is None else prepared.get(made)
            if ready is None:
                scene = _CHECKED.pop(key, None) or model.build(**branch.parameters(value))
                ready = prepare(scene, s.solver, s.backend, s.theta)
                if prepared is not None:
                    prepared[made] = ready  # for the other branches of the group
        except Exception as exc:
            return readies, exc
        readies.append(ready)
    return readies, None


def _continued(branch: Branch, state: BranchState) -> dict[str, Any]:
    """The arguments of :func:`~nsdyn.periodic.run_in_turn` that continue ``branch`` from ``state``."""
    s = branch.settings
    return dict(
        steps_per_period=s.steps_per_period,
        transient_periods=s.transient_periods,
        record_periods=s.record_periods,
        q0=state.q,
        u0=state.u,
        active0=state.active,
        stuck0=state.stuck,
    )


def _add_value(state: BranchState, result: Any, seconds: float, backends: set[str]) -> None:
    """Add the run of a value (its :class:`~nsdyn.periodic.PeriodicResult`, its run time [s]) to ``state``."""
    state.elapsed.append(seconds)
    backends.add(str(result.settings.get("backend", "python")))
    state.names, state.units = result.names, result.units
    state.values.append(result.values)
    state.q, state.u, state.active = result.q, result.u, result.active
    state.stuck = result.stuck  # static friction: the stick state goes on too
    state.done += 1


#: The attribute of an error raised while a branch was walked that holds the
#: :class:`BranchResult` of the values done before it (where there were any).
PARTIAL = "nsdyn_partial_branch"


def _branch_result(branch: Branch, state: BranchState, stats: Stats, backends: set[str], resumed: int):
    """The :class:`BranchResult` of the values of ``branch`` walked so far (``state``)."""
    n_obs = len(state.names)
    if state.values:
        values = np.array(state.values, dtype=float)
    else:
        values = np.zeros((0, branch.settings.record_periods, n_obs))
    return BranchResult(
        branch=branch,
        names=tuple(state.names),
        units=tuple(state.units),
        values=values,
        q=np.asarray(state.q),
        u=np.asarray(state.u),
        active=np.asarray(state.active, dtype=bool),
        elapsed=np.asarray(state.elapsed, dtype=float),
        stats=stats,
        backend="+".join(sorted(backends)) or "checkpoint",
        resumed=resumed,
    )


# -- executing many independent tasks ------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Task:
    """An independent unit of work: ``fn(*args)``, with a weight for progress and scheduling.

    ``fn`` must be a module-level function (so that it pickles) and accept the
    keyword ``on_progress`` (a callable taking a count), which it calls as it
    goes when it runs in this process.

    Attributes
    ----------
    fn : callable
    args : tuple
    weight : int
        Units of progress (values, for a branch).
    label : str
    cost : float, optional
        Estimated run time [s] (any unit common to the tasks of one run), for
        scheduling: executors get the costliest tasks first. Default: ``weight``.
    """

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    weight: int = 1
    label: str = ""
    cost: float | None = None

    @property
    def priority(self) -> float:
        """What tasks are ordered by (``cost``, else ``weight``), larger first."""
        return float(self.weight if self.cost is None else self.cost)


def _progress_bar(total: int, enabled: bool, desc: str):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="value", dynamic_ncols=True)


def execute(
    tasks: Sequence[Task],
    executor: Any = None,
    progress: bool = False,
    desc: str = "sweep",
    on_result: Callable[[int, Any], Any] | None = None,
    order: Sequence[int] | None = None,
) -> list[Any]:
    """Run independent tasks, serially or through an executor; results in the order of ``tasks``.

    Parameters
    ----------
    tasks : sequence of Task
    executor : None, int, "processes", or an object with ``submit``
        See the module docstring. An executor created here is shut down here,
        and its workers end with this process: they exit when it dies
        (killed, even with SIGKILL), and are stopped when the run stops (an
        error, or Ctrl-C, which they leave to this process). Tasks are
        submitted costliest first (:attr:`Task.priority`), so that a long task
        does not start last.
    progress : bool
        Show a tqdm progress bar (by value when serial, by task otherwise).
    desc : str
        The progress bar's label.
    on_result : callable, optional
        Called in this process as ``on_result(index, result)`` as soon as
        each task's result is here (in the order they finish, with
        ``concurrent.futures`` executors and dask clients), e.g. to write a
        study's outputs while other tasks still run. An exception it raises
        stops the run.
    order : sequence of int, optional
        The order in which to submit the tasks (a permutation of their
        indices); default: costliest first.

    Returns
    -------
    list
        The tasks' results, in the order of ``tasks``. A task that returns a
        :class:`Deferred` (its branches are computed by another process) is
        completed by running its ``retry`` after it.
    """
    tasks = list(tasks)
    if order is None:
        # costliest first, so that a long branch does not start last (stable: equal costs keep
        # their order)
        order = sorted(range(len(tasks)), key=lambda i: -tasks[i].priority)
    elif sorted(order) != list(range(len(tasks))):
        raise ParameterError(f"`order` must hold each task index 0..{len(tasks) - 1} once, got {list(order)}")
    own = None
    if executor is None or executor == "serial":
        pass
    elif executor == "processes" or (
        isinstance(executor, (int, np.integer)) and not isinstance(executor, bool)
    ):
        workers = (os.cpu_count() or 1) if executor in ("processes", 0) else int(executor)
        if workers < 1:
            raise ParameterError(f"`executor` as a number of workers must be >= 0, got {executor!r}")
        own = executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(workers, len(tasks) or 1), initializer=_worker_init, initargs=(os.getpid(),)
        )
    elif not callable(getattr(executor, "submit", None)):
        raise ParameterError(
            "`executor` must be None, 'serial', 'processes', a number of workers, or an object "
            f"with submit() (a ProcessPoolExecutor, a dask Client), got {executor!r}"
        )
    bar = _progress_bar(sum(t.weight for t in tasks), progress, desc)
    try:
        if executor is None or executor == "serial":
            return _execute_serial(tasks, bar, on_result)
        return _execute_submitted(tasks, order, executor, bar, on_result)
    except BrokenProcessPool:
        if own is None:
            raise  # the caller's pool: its own business
        _stop_pool(own)
        own = None
        raise NsdynError(
            "a worker process died abruptly (killed by a signal, e.g. by the out-of-memory killer); "
            "the values its tasks computed are kept only in their checkpoints, if any"
        ) from None
    except BaseException:
        if own is not None:
            _stop_pool(own)
            own = None
        raise
    finally:
        if own is not None:
            own.shutdown(wait=True)
        if bar is not None:
            bar.close()


def _execute_serial(tasks, bar, on_result) -> list[Any]:
    update = bar.update if bar is not None else None
    out: list[Any] = [None] * len(tasks)
    deferred: dict[int, Deferred] = {}
    for i in range(len(tasks)):
        out[i] = tasks[i].fn(*tasks[i].args, on_progress=update)
        if isinstance(out[i], Deferred):
            deferred[i] = out[i]
        elif on_result is not None:
            on_result(i, out[i])
    for i, d in deferred.items():  # branches other processes compute: wait for them now
        out[i] = d.complete(d.retry.fn(*d.retry.args, on_progress=update))
        if on_result is not None:
            on_result(i, out[i])
    return out


def _is_dask(executor: Any) -> bool:
    return type(executor).__module__.split(".")[0] == "distributed"


def _execute_submitted(tasks, order, executor, bar, on_result) -> list[Any]:
    dask = _is_dask(executor)

    def submit(task: Task):
        if dask:  # pure=False: equal arguments are not one task (a retry is run again)
            return executor.submit(task.fn, *task.args, pure=False)
        return executor.submit(task.fn, *task.args)

    futures = {}
    for i in order:
        futures[submit(tasks[i])] = i
    waiting = _Waiting(list(futures), dask)
    results: dict[int, Any] = {}
    deferred: dict[int, Deferred] = {}
    try:
        for f in waiting:
            i = futures.pop(f)
            r = f.result()
            if isinstance(r, Deferred):
                # its branches are claimed by another process: come back to them after the rest
                # (submitted now, the retry queues behind every task already submitted)
                deferred[i] = r
                g = submit(r.retry)
                futures[g] = i
                waiting.add(g)
                continue
            if i in deferred:
                r = deferred.pop(i).complete(r)
            results[i] = r
            if bar is not None:
                bar.update(tasks[i].weight)
            if on_result is not None:
                on_result(i, r)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    return [results[i] for i in range(len(tasks))]


class _Waiting:
    """Futures in the order they finish (``concurrent.futures`` and dask), else in submission order;
    more can be added while iterating."""

    def __init__(self, futures: list[Any], dask: bool):
        self.pending = list(futures)
        self.dask = dask
        self._dask_iter = None
        if dask:
            from distributed import as_completed

            self._dask_iter = as_completed(self.pending)
        self.ordered = all(isinstance(f, concurrent.futures.Future) for f in futures)

    def add(self, future: Any) -> None:
        if self._dask_iter is not None:
            self._dask_iter.add(future)
        else:
            self.pending.append(future)
            self.ordered = self.ordered and isinstance(future, concurrent.futures.Future)

    def __iter__(self):
        if self._dask_iter is not None:
            yield from self._dask_iter
            return
        while self.pending:
            if self.ordered:
                done, _ = concurrent.futures.wait(
                    self.pending, return_when=concurrent.futures.FIRST_COMPLETED
                )
                # the earliest submitted of those done, so that the order is reproducible
                f = next(f for f in self.pending if f in done)
            else:
                f = self.pending[0]  # e.g. an executor of your own: wait in submission order
            self.pending.remove(f)
            yield f


def _stop_pool(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what is queued and end its workers (their checkpoints stay)."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(5)


def _worker_init(parent: int) -> None:
    """Set up a worker process of a pool made by :func:`execute`.

    Ctrl-C goes to the whole process group; the parent stops the workers, so
    they ignore it (one message, from the parent, instead of a traceback per
    worker). A worker ends when its parent dies, however it dies: on Linux the
    kernel kills it (``PR_SET_PDEATHSIG``), and everywhere a thread checks the
    parent twice a second.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    ppid = os.getppid()
    if not _alive(parent):
        os._exit(1)
    watch = threading.Thread(target=_watch_parent, args=(parent, ppid), name="nsdyn-parent", daemon=True)
    watch.start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _watch_parent(parent: int, ppid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid or not _alive(parent):
            os._exit(1)  # the parent is gone: nobody waits for this result, and its claims drop


def check_kernel_cache(backends: Iterable[str]) -> None:
    """Settle the kernel cache directory in this process, before it starts workers, unless every
    run is on the ``"python"`` backend.

    If the cache cannot be used (read-only, full), the one warning comes from
    here, and the private cache that replaces it is inherited by the workers
    through ``NSDYN_CACHE_DIR`` and removed when this process exits
    (:mod:`nsdyn.compiled.cache`). So does the warning of a ``NUMBA_CACHE_DIR``
    that cannot be used, which this process dropped on import, for its workers
    too (:mod:`nsdyn.numba_cache`).
    """
    if any(b != "python" for b in backends):
        from nsdyn.compiled.cache import cache_dir

        cache_dir()


def run_branches(
    branches: Sequence[Branch],
    *,
    executor: Any = None,
    checkpoint_dir: str | Path | None = None,
    progress: bool = False,
    on_branch: Callable[[BranchResult], Any] | None = None,
) -> list[BranchResult]:
    """Run branches (in parallel if the executor allows); results in the order given.

    With ``checkpoint_dir``, branches that another process is computing (it
    holds their claims) are left to the end and then loaded from its
    checkpoints, so that several processes on one directory split the work.
    ``on_branch`` is called with each branch's result as soon as it is here.
    """
    if on_branch is not None and not callable(on_branch):
        raise ParameterError(f"`on_branch` must be callable (or None), got {on_branch!r}")
    if checkpoint_dir is not None and not isinstance(checkpoint_dir, (str, os.PathLike)):
        raise ParameterError(f"`checkpoint_dir` must be a path (or None), got {checkpoint_dir!r}")
    ckpt = None
    if checkpoint_dir is not None:
        ckpt = str(checkpoints.check_writable_dir(checkpoint_dir, "`checkpoint_dir`").resolve())
    check_kernel_cache(b.settings.backend for b in branches)
    run = functools.partial(run_branch, claimed="defer")
    tasks = [Task(run, (b, ckpt), weight=len(b.values), label=b.label) for b in branches]
    on_result = None if on_branch is None else lambda i, result: on_branch(result)
    return execute(tasks, executor=executor, progress=progress, on_result=on_result)


# -- building branches -----------------------------------------------------------------------


def _model_ref(model: str | Path | Model) -> tuple[str, Model]:
    """A picklable reference to the model (bundled name or absolute path), and the model."""
    loaded = load_model(model)
    if not isinstance(model, (Model, ModuleType)) and not is_model_file(str(model)):
        return str(model), loaded  # a bundled model's name
    module_name = loaded.module.__name__
    if module_name.startswith("nsdyn.models."):
        return module_name.rsplit(".", 1)[-1], loaded
    source = getattr(loaded.module, "__file__", None)
    if source is None:
        raise ParameterError(f"model {loaded.name!r} has no file to load it from in another process")
    return str(Path(source).resolve()), loaded


def _numeric_default(model: Model, name: str, role: str) -> None:
    if name not in model.defaults:
        raise ParameterError(
            f"unknown {role} parameter {name!r} for model {model.name!r}; "
            f"its parameters are {sorted(model.defaults)}"
        )
    default = model.defaults[name]
    if isinstance(default, bool) or not isinstance(default, (int, float)):
        raise ParameterError(
            f"the {role} parameter {name!r} of model {model.name!r} must be numeric "
            f"(its default is {default!r})"
        )


def _check_values(name: str, values: Iterable[Any]) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ParameterError(f"the values of {name!r} must be numbers, got {values!r}") from None
    if not out:
        raise ParameterError(f"the values of {name!r} are empty")
    bad = [v for v in out if not math.isfinite(v)]
    if bad:
        raise ParameterError(f"the values of {name!r} must be finite, got {bad[0]}")
    ordered = sorted(out)
    for a, b in itertools.pairwise(ordered):
        if a == b:
            raise ParameterError(f"the values of {name!r} hold {a} twice")
    return tuple(ordered)


@heap_frozen()  # (the scenes it builds to check the values are kept for the runs)
def make_branches(
    model: str | Path | Model,
    param: str,
    values: Iterable[float],
    *,
    direction: str | Direction = "up",
    grid: Mapping[str, Sequence[Any]] | None = None,
    fixed: Mapping[str, Any] | None = None,
    settings: SweepSettings | None = None,
    check_values: bool = True,
) -> list[Branch]:
    """The branches of a sweep, after checking every name and value.

    Branches come grid combination by grid combination (the last grid
    parameter varying fastest), each with its directions in the order asked.

    Parameters
    ----------
    model : str, path or Model
    param : str
        The swept (numeric) parameter.
    values : iterable of float
        Its values.
    direction : {"up", "down", "both"} or Direction
    grid : dict of str to sequence, optional
    fixed : dict, optional
    settings : SweepSettings, optional
    check_values : bool
        Build the model at every value of the first grid combination (and at
        the first value of the others), so that a bad value fails now, naming
        itself, rather than mid-sweep. False builds it at the first value of
        each combination only, for value sets known to be good (the paper's
        studies, :mod:`nsdyn.reproduce`).

    Returns
    -------
    list of Branch
    """
    ref, loaded = _model_ref(model)
    settings = settings or SweepSettings()
    for what, given in (("fixed", fixed), ("grid", grid)):
        if given is not None and not isinstance(given, Mapping):
            raise ParameterError(f"`{what}` must be a dict by parameter name, got {given!r}")
    fixed = dict(fixed or {})
    for k, v in (grid or {}).items():
        if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
            raise ParameterError(f"the grid parameter {k!r} must be given a sequence of values, got {v!r}")
    grid = {k: list(v) for k, v in (grid or {}).items()}
    _numeric_default(loaded, param, "swept")
    ordered = _check_values(param, values)
    if isinstance(loaded.defaults[param], int):  # as --set takes it: whole numbers, given as integers
        if not all(v.is_integer() for v in ordered):
            raise ParameterError(
                f"the swept parameter {param!r} of model {loaded.name!r} takes integers (its default is "
                f"{loaded.defaults[param]!r}), got {[v for v in ordered if not v.is_integer()][0]!r}"
            )
        ordered = tuple(int(v) for v in ordered)
    directions = _directions(direction)
    for name in fixed:
        if name not in loaded.defaults:
            raise ParameterError(
                f"unknown fixed parameter {name!r} for model {loaded.name!r}; "
                f"its parameters are {sorted(loaded.defaults)}"
            )
    if param in fixed:
        raise ParameterError(f"the swept parameter {param!r} is also given as fixed (= {fixed[param]!r})")
    for name, gvalues in grid.items():
        if name not in loaded.defaults:
            raise ParameterError(
                f"unknown grid parameter {name!r} for model {loaded.name!r}; "
                f"its parameters are {sorted(loaded.defaults)}"
            )
        if name == param:
            raise ParameterError(f"the swept parameter {param!r} cannot also be a grid parameter")
        if name in fixed:
            raise ParameterError(f"the grid parameter {name!r} is also given as fixed (= {fixed[name]!r})")
        if not gvalues:
            raise ParameterError(f"the grid parameter {name!r} has no values")
        if len(set(map(repr, gvalues))) != len(gvalues):
            raise ParameterError(f"the grid parameter {name!r} holds a value twice: {gvalues}")
    names = list(grid)
    combos = list(itertools.product(*(grid[n] for n in names)))
    # build once at every value of the first combination and at the first value of every
    # combination, so that a bad value fails now, naming itself, rather than mid-sweep
    first = ordered if check_values else ordered[:1]
    checks = [(combos[0], v) for v in first] + [(c, ordered[0]) for c in combos[1:]]
    recorded = walked = None
    base = last = others = None
    for k, (combo, value) in enumerate(checks):
        if k % 64 == 63:
            _heap_settled()
        if combo is not last:  # (the checks come combination by combination)
            others, last = {**fixed, **dict(zip(names, combo, strict=True))}, combo
            base = _base_key(ref, others)
        params = {**others, param: value}
        try:
            scene = loaded.build(**params)
            if scene.period is not None:  # an unstable step is found now, not at its value mid-sweep
                check_step(scene, scene.period / settings.steps_per_period, settings.theta)
        except NsdynError as exc:
            # the model's message may name only what it derived from the value; this names the value
            at = f"at {param} = {value:g}"
            exc.add_note(at + "".join(f", {n} = {_plain(v)!r}" for n, v in zip(names, combo, strict=True)))
            raise
        _keep_checked(_scene_key(base, param, value), scene)
        if scene.period is None:
            raise ParameterError(f"model {loaded.name!r} declares no forcing period, so it cannot be swept")
        if not scene.observables:
            raise ParameterError(f"model {loaded.name!r} declares no observables to record")
        if combo == combos[0]:  # each value continues from the state of the one before
            if walked is None:
                walked = (value, scene.coordinates)
            elif scene.coordinates != walked[1]:
                raise ParameterError(
                    f"the scene has the coordinates {list(walked[1])} at {param} = {walked[0]:g} but "
                    f"{list(scene.coordinates)} at {param} = {value:g}: a continuation needs the same "
                    "at every value (sweep them separately, or give the values as a grid)"
                )
        columns = recorded_names(scene)
        if recorded is None:
            recorded = (combo, columns)
        elif columns != recorded[1]:  # the rows of one table: found now, not when they are assembled
            first_at, here = (", ".join(f"{n}={_plain(v)!r}" for n, v in zip(names, c, strict=True))
                              for c in (recorded[0], combo))  # fmt: skip
            raise ParameterError(
                f"the grid combinations record different observables: {first_at} records "
                f"{list(recorded[1])}, {here} records {list(columns)}; sweep them separately"
            )
    branches = []
    for combo in combos:
        gitems = tuple((n, _plain(v)) for n, v in zip(names, combo, strict=True))
        fitems = tuple(sorted({**{k: _plain(v) for k, v in fixed.items()}, **dict(gitems)}.items()))
        for d in directions:
            vals = ordered if d is Direction.UP else tuple(reversed(ordered))
            branches.append(Branch(ref, param, vals, d, fitems, gitems, settings))
    return branches


# -- results -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class SweepResult:
    """The long-form table of a sweep, one row per (branch, value, recorded period).

    Attributes
    ----------
    param : str
        The swept parameter.
    grid_names : tuple of str
    names : tuple of str
        Observables.
    units : dict of str to str
        Unit of each observable.
    columns : dict of str to ndarray, each shape (rows,)
        ``direction`` (str), the swept parameter, each grid parameter,
        ``period`` (int, 0..record_periods-1), then every observable (SI units).
    branches : tuple of BranchResult
    """

    param: str
    grid_names: tuple[str, ...]
    names: tuple[str, ...]
    units: dict[str, str]
    columns: dict[str, np.ndarray]
    branches: tuple[BranchResult, ...]

    @classmethod
    def from_branches(cls, results: Sequence[BranchResult]) -> SweepResult:
        """Assemble the table from branch results (all of one sweep)."""
        if not results:
            raise ParameterError("no branch results to assemble")
        first = results[0]
        param = first.branch.param
        grid_names = tuple(k for k, _ in first.branch.grid)
        names = first.names
        cols: dict[str, list[np.ndarray]] = {
            "direction": [],
            param: [],
            **{g: [] for g in grid_names},
            "period": [],
            **{n: [] for n in names},
        }
        for r in results:
            if r.branch.param != param or tuple(k for k, _ in r.branch.grid) != grid_names:
                raise ParameterError("branch results of different sweeps cannot be assembled into one table")
            if r.names != names:
                raise ParameterError(f"branches record different observables: {r.names} and {names}")
            nv, nr = r.values.shape[:2]
            rows = nv * nr
            cols["direction"].append(np.full(rows, r.branch.direction.value, dtype=object))
            cols[param].append(np.repeat(np.asarray(r.branch.values[:nv], dtype=float), nr))
            for g, v in r.branch.grid:
                cols[g].append(np.full(rows, v))
            cols["period"].append(np.tile(np.arange(nr), nv))
            for j, n in enumerate(names):
                cols[n].append(r.values[:, :, j].reshape(-1))
        columns = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
        columns["direction"] = columns["direction"].astype(str)
        return cls(
            param=param,
            grid_names=grid_names,
            names=names,
            units=dict(zip(names, first.units, strict=True)),
            columns=columns,
            branches=tuple(results),
        )

    @property
    def header(self) -> list[str]:
        """The column names, in CSV order."""
        return list(self.columns)

    def __len__(self) -> int:
        return len(self.columns["period"])

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.columns:
            raise ParameterError(f"unknown column {name!r}; columns are {self.header}")
        return self.columns[name]

    def _mask(self, direction: str | None, grid: Mapping[str, Any]) -> np.ndarray:
        mask = np.ones(len(self), dtype=bool)
        if direction is not None:
            _directions(direction)
            mask &= self.columns["direction"] == direction
        for name, value in grid.items():
            if name not in self.grid_names:
                raise ParameterError(
                    f"{name!r} is not a grid parameter; grid parameters are {self.grid_names}"
                )
            col = self.columns[name]
            if col.dtype.kind == "f":
                match = np.isclose(col, float(value), rtol=1e-12, atol=0.0)
            else:
                match = col == value
            if not np.any(match):  # a value off the grid selects nothing: say so, not an empty table
                raise ParameterError(
                    f"the grid parameter {name!r} has no value {value!r}; its values are "
                    f"{sorted(set(col.tolist()))}"
                )
            mask &= match
        return mask

    def select(self, direction: str | None = None, **grid: Any) -> dict[str, np.ndarray]:
        """The rows of one direction and/or grid combination, as a dict of columns.

        Raises
        ------
        ParameterError
            For a name that is not a grid parameter, or a value that is not on the grid.
        """
        mask = self._mask(direction, grid)
        return {k: v[mask] for k, v in self.columns.items()}

    def branch(self, direction: str, **grid: Any) -> BranchResult:
        """The one branch of ``direction`` at the given grid values."""
        found = []
        for r in self.branches:
            g = dict(r.branch.grid)
            if r.branch.direction.value != direction:
                continue
            if all(name in g and _same(g[name], value) for name, value in grid.items()):
                found.append(r)
        if len(found) != 1:
            raise ParameterError(
                f"{len(found)} branches match direction={direction!r} {grid}; "
                f"branches are {[r.branch.label for r in self.branches]}"
            )
        return found[0]

    @property
    def elapsed(self) -> float:
        """Total compute time of the values run [s] (the sum over branches, not wall time)."""
        return float(sum(r.elapsed.sum() for r in self.branches))

    def to_csv(self, path: str | Path) -> Path:
        """Write the long-form table with a header row; returns the path.

        Cells are ``repr`` of floats (the shortest text that reads back as the
        same double) and ``str`` of the rest, as :mod:`csv` writes them. The
        file is written under a temporary name and renamed (a failure leaves
        the old file, if any, as it was).
        """
        path = file_path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        # the rows in compiled code (nsdyn.floattext: a row-by-row csv.writer is several times
        # slower on the 10^5-row tables of the studies), unless a text cell needs quotes
        columns = [np.asarray(v) for v in self.columns.values()]
        # the texts of the columns that are not numbers (an array of strings is its texts)
        cells = {j: v if v.dtype.kind == "U" else _column_cells(v) for j, v in enumerate(columns)
                 if v.dtype.kind not in "fiu"}  # fmt: skip
        quoted = any(_needs_quotes(c) for c in cells.values())

        def fill(fh) -> None:
            writer = csv.writer(fh)
            writer.writerow(self.header)
            if quoted:
                texts = [cells[j] if j in cells else _column_cells(v) for j, v in enumerate(columns)]
                writer.writerows(zip(*texts, strict=True))
            elif columns and len(columns[0]):
                write_table(fh, [cells.get(j, v) for j, v in enumerate(columns)])

        return checkpoints.atomic_write(path, fill)

    def to_xarray(self):
        """The result as an :class:`xarray.Dataset` (needs the ``xarray`` extra).

        One data variable per observable, with dimensions ``direction``, each
        grid parameter, the swept parameter and ``period`` (shape
        ``(n_directions, *grid_sizes, n_values, record_periods)``), and
        ``elapsed`` (run time of each value [s], without ``period``). Each
        variable's ``units`` attribute gives its SI unit; the dataset's
        attributes give the model, the swept parameter, the fixed parameters
        and the settings (as JSON). Cells a branch did not reach (only for
        results assembled from unfinished branches) are NaN.

        Returns
        -------
        xarray.Dataset
        """
        xr = _xarray("SweepResult.to_xarray")
        first = self.branches[0].branch
        dims = ("direction", *self.grid_names, self.param, "period")
        clash = sorted(set(dims[1:-1]) & {"direction", "period", "elapsed", *self.names})
        clash += [n for n in self.names if n in ("direction", "period", "elapsed")]
        if clash:
            raise ParameterError(f"names {sorted(set(clash))} are both a dimension and a variable")
        directions = [d.value for d in Direction if any(r.branch.direction is d for r in self.branches)]
        grid_values: dict[str, list[Any]] = {g: [] for g in self.grid_names}
        for r in self.branches:
            for g, v in r.branch.grid:
                if not any(_same(v, w) for w in grid_values[g]):
                    grid_values[g].append(v)
        values = sorted({float(v) for r in self.branches for v in r.branch.values})
        periods = int(self.branches[0].values.shape[1])
        shape = (len(directions), *(len(grid_values[g]) for g in self.grid_names), len(values), periods)
        data = np.full((len(self.names), *shape), np.nan)
        elapsed = np.full(shape[:-1], np.nan)
        position = {v: k for k, v in enumerate(values)}
        for r in self.branches:
            where = [directions.index(r.branch.direction.value)]
            for g, v in r.branch.grid:
                where.append(next(k for k, w in enumerate(grid_values[g]) if _same(v, w)))
            for j, v in enumerate(r.branch.values[: r.values.shape[0]]):
                cell = (*where, position[float(v)])
                data[(slice(None), *cell)] = np.moveaxis(r.values[j], -1, 0)
                elapsed[cell] = r.elapsed[j]
        coords = {
            "direction": directions,
            **{g: np.asarray(grid_values[g]) for g in self.grid_names},
            self.param: np.asarray(values, dtype=float),
            "period": np.arange(periods),
        }
        variables = {n: (dims, data[k], {"units": self.units[n]}) for k, n in enumerate(self.names)}
        variables["elapsed"] = (dims[:-1], elapsed, {"units": "s", "long_name": "run time of each value"})
        fixed = {k: _plain(v) for k, v in first.fixed if k not in self.grid_names}
        attrs = {
            "title": f"nsdyn continuation sweep of {first.model}: {self.param}",
            "model": first.model,
            "swept_parameter": self.param,
            "fixed_parameters": json.dumps(fixed, sort_keys=True),
            "settings": json.dumps(first.settings.to_dict(), sort_keys=True),
        }
        return xr.Dataset(variables, coords=coords, attrs=attrs)

    def to_netcdf(self, path: str | Path) -> Path:
        """Write :meth:`to_xarray` as a NetCDF (version 3) file; returns the path.

        Written with xarray's ``scipy`` engine (no NetCDF C library needed),
        under a temporary name and renamed. Read it back with
        ``xarray.open_dataset(path)``.
        """
        path = file_path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        content = self.to_xarray().to_netcdf(engine="scipy")
        return checkpoints.atomic_write(path, lambda fh: fh.write(bytes(content)), binary=True)

    def write(self, path: str | Path) -> Path:
        """Write the result as NetCDF if ``path`` ends with ``.nc``, else as CSV; returns the path."""
        if file_path(path).suffix.lower() == ".nc":
            return self.to_netcdf(path)
        return self.to_csv(path)


def _xarray(what: str):
    try:
        import xarray
    except ImportError:
        raise ParameterError(
            f"{what} needs xarray, which is not installed: pip install 'nsdyn[xarray]'"
        ) from None
    return xarray


#: Suffixes of files an output must never replace (model files and their sources).
_INPUT_SUFFIXES = (".py", ".pyc", ".npz", ".lock")


def check_output(path: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out") -> Path:
    """Check, before a run, that its results can be written to ``path``.

    The path must not be a directory or a special file (a device, a pipe),
    must not be one of ``inputs`` (a model file) or look like one (``.py``),
    its directory must be writable (it is created if missing), and a ``.nc``
    output needs xarray.

    Parameters
    ----------
    path : path
        The output file.
    inputs : iterable of path
        Files the run reads.
    what : str
        What to call the path in messages.

    Returns
    -------
    Path

    Raises
    ------
    ParameterError
        Naming ``what``, the path and what is wrong with it.
    """
    path = Path(path)
    if path.is_dir():
        raise ParameterError(f"{what} {str(path)!r} is a directory; give a file name")
    if path.exists() and not path.is_file():
        raise ParameterError(f"{what} {str(path)!r} is not a regular file")
    for source in inputs:
        source = Path(source)
        if source.exists() and path.exists() and os.path.samefile(source, path):
            raise ParameterError(f"{what} {str(path)!r} is an input of the run; it would be overwritten")
    if path.suffix.lower() in _INPUT_SUFFIXES:
        raise ParameterError(
            f"{what} {str(path)!r} looks like a model or checkpoint file ({path.suffix}); "
            "write the results to .csv or .nc"
        )
    if path.suffix.lower() == ".nc":
        _xarray(f"{what} {str(path)!r} (NetCDF)")
    checkpoints.check_writable_dir(path.parent, f"{what} {str(path)!r}: its directory")
    return path


def save_result(result: SweepResult, path: str | Path) -> Path:
    """Write ``result`` to ``path`` (:meth:`SweepResult.write`); if that fails, somewhere else.

    Returns
    -------
    Path
        Where it was written.

    Raises
    ------
    OutputError
        If ``path`` could not be written; the message says why and where the
        results were written instead (the temporary directory, else the
        current one), or that no place could take them.
    """
    path = Path(path)
    try:
        return result.write(path)
    except OSError as exc:
        reason = exc.strerror or str(exc)
    rescue, tried = checkpoints.write_elsewhere(path, result.write)
    if rescue is not None:
        raise OutputError(
            f"cannot write {str(path)!r} ({reason}); the results were written to {str(rescue)!r} instead",
            rescue,
        )
    raise OutputError(f"cannot write {str(path)!r} ({reason}), nor {'; nor '.join(tried)}", None)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    return a == b


def _column_cells(values: Any) -> list[str]:
    """The CSV cells of one column: ``repr`` of floats, ``str`` of the rest."""
    arr = np.asarray(values)
    kind = arr.dtype.kind
    if kind == "f":
        return reprs(arr)
    if kind in "iub" or kind == "U":
        # tolist() gives Python ints, bools and strs, whose str() is that of _cell
        return [str(v) for v in arr.reshape(-1).tolist()]
    return [_cell(v) for v in values]


def _needs_quotes(cells: list[str] | np.ndarray) -> bool:
    """True if csv.writer would quote some cell (a comma, a quote or a line break in it)."""
    for text in np.unique(cells).tolist() if isinstance(cells, np.ndarray) else set(cells):
        if any(ch in text for ch in ',"\r\n') or text == "":
            return True
    return False


def _cell(value: Any) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(_plain(value))


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a sweep CSV back as a dict of columns (numbers as float, ``period`` as int)."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise ParameterError(f"{str(path)!r} is empty")
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        col = [r[j] for r in body]
        if name == "direction":
            out[name] = np.array(col, dtype=str)
        elif name == "period":
            out[name] = np.array(col, dtype=int)
        else:
            try:
                out[name] = np.array(col, dtype=float)
            except ValueError:
                out[name] = np.array(col, dtype=str)
    return out


# -- the front door ------------------------------------------------------------------------------


def sweep(
    model: str | Path | Model,
    param: str,
    values: Iterable[float],
    *,
    direction: str = "up",
    grid: Mapping[str, Sequence[Any]] | None = None,
    fixed: Mapping[str, Any] | None = None,
    transient_periods: int = 30,
    record_periods: int = 20,
    steps_per_period: int = 1000,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    backend: str = "auto",
    executor: Any = None,
    checkpoint_dir: str | Path | None = None,
    progress: bool = False,
    theta: float | None = None,
    on_branch: Callable[[BranchResult], Any] | None = None,
) -> SweepResult:
    """Continuation sweep of one model parameter (see the module docstring).

    Parameters
    ----------
    model : str, path or Model
        A bundled model's name, a model file, or a loaded model; it must
        declare a forcing period and observables.
    param : str
        The swept (numeric) parameter.
    values : iterable of float
        Its values (walked ascending for ``up``, descending for ``down``).
    direction : {"up", "down", "both"}
    grid : dict of str to sequence, optional
        Further parameters; every combination of their values is swept separately.
    fixed : dict, optional
        Other model parameters.
    transient_periods, record_periods, steps_per_period : int
        Periods before recording, periods recorded, and time steps per period, at each value.
    solver : str or LCPSolver
    backend : {"auto", "python", "compiled"}
    executor : None, int, "processes", or an object with ``submit``
        How branches are run (see the module docstring).
    checkpoint_dir : path, optional
        Save each branch's continuation state after every value there, and resume from it.
    progress : bool
        Show a progress bar.
    theta : float, optional
        Moreau-Jean's theta method for the linear springs and dampers (as for
        :func:`~nsdyn.periodic.run_periodic`; the reference path only).
    on_branch : callable, optional
        Called in this process with each branch's :class:`BranchResult` as soon
        as it is done, so that what is done can be kept if a later branch fails
        (an error raised while a branch was walked holds the result of its
        values done before it in its attribute :data:`PARTIAL`).

    Returns
    -------
    SweepResult
    """
    settings = SweepSettings(transient_periods, record_periods, steps_per_period, solver, backend, theta)
    branches = make_branches(
        model, param, values, direction=direction, grid=grid, fixed=fixed, settings=settings
    )
    results = run_branches(
        branches, executor=executor, checkpoint_dir=checkpoint_dir, progress=progress, on_branch=on_branch
    )
    return SweepResult.from_branches(results)


# -- values from text ----------------------------------------------------------------------------


def _range(name: str, text: str) -> list[float]:
    from decimal import Decimal, InvalidOperation

    parts = text.split(":")
    if len(parts) != 3:
        raise ParameterError(f"{name}: a range is START:STOP:STEP, got {text!r}")
    try:
        start, stop, step = (Decimal(p.strip()) for p in parts)
    except InvalidOperation:
        raise ParameterError(f"{name}: START, STOP and STEP must be numbers, got {text!r}") from None
    if not all(d.is_finite() for d in (start, stop, step)):
        raise ParameterError(f"{name}: START, STOP and STEP must be finite, got {text!r}")
    if step == 0:
        raise ParameterError(f"{name}: STEP must not be 0 (in {text!r})")
    if stop != start and (stop - start) * step < 0:
        raise ParameterError(
            f"{name}: STEP {step} has the wrong sign to go from {start} to {stop} (in {text!r})"
        )
    # decimal arithmetic: 0.8:1.3:0.01 ends exactly on 1.3 (STOP is inclusive)
    count = int((stop - start) / step) + 1
    if count > 1_000_000:
        raise ParameterError(f"{name}: {text!r} gives {count} values (more than 1e6)")
    return [float(start + i * step) for i in range(count)]


def parse_values(name: str, text: str) -> list[float]:
    """Parse ``START:STOP:STEP`` (STOP inclusive) and/or numbers, comma-separated, e.g.
    ``0.8:2:0.01,1.0:1.2:0.0025``, into sorted distinct values.

    Raises
    ------
    ParameterError
        Naming the parameter and the text, for a bad range, a step of the
        wrong sign or zero, or a value that is not a number.
    """
    values: list[float] = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise ParameterError(f"{name}: empty item in {text!r}")
        if ":" in item:
            values.extend(_range(name, item))
        else:
            try:
                value = float(item)
            except ValueError:
                raise ParameterError(f"{name}: {item!r} is not a number (in {text!r})") from None
            if not math.isfinite(value):
                raise ParameterError(f"{name}: values must be finite, got {item!r}")
            values.append(value)
    # ranges that overlap share values up to rounding: keep one of each
    out: list[float] = []
    for v in sorted(values):
        if not out or not math.isclose(v, out[-1], rel_tol=1e-12, abs_tol=1e-15):
            out.append(v)
    return out
