"""Long runs written as they go: a trajectory streamed to a CSV file in chunks.

:func:`simulate_to_csv` integrates a scene as :func:`nsdyn.simulate` does, but
in chunks of at most ``chunk_rows`` recorded rows: each chunk's rows are
appended to the file (and flushed) before the next chunk runs, and the next
chunk continues from the last one's end state. The memory a run needs is then
that of one chunk, whatever its length, and a run that fails, or is stopped,
leaves every row computed before in the file. A file that cannot be written
(a full disk) stops the run: the file keeps its last whole chunk and the rows
of the chunk it could not take are kept in another file, which the error
names. ``nsdyn simulate`` writes its CSV this way.

The chunks continue one run: the state, the stick state of static friction
(``stuck0``) and, on the reference path, everything the stepper carries from
step to step (one :class:`~nsdyn.stepping.MoreauMidpoint` takes every chunk).
On the compiled path each chunk is a call of the kernel, which restarts an
iterative solver's warm start and the expected sign of a bilateral contact's
friction impulse at the chunk's first step; the states agree with one long
run to the solver's tolerance (exactly, for ``enum`` on scenes without
sign-dependent friction bounds). The times of a chunk are ``t0 + k dt`` from
the chunk's start, which can differ from one long run's in the last bit.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from nsdyn.backends import compiled_backend
from nsdyn.checkpoints import atomic_write, write_elsewhere
from nsdyn.checks import file_path
from nsdyn.errors import OutputError, StepFailure
from nsdyn.floattext import write_rows
from nsdyn.results import Stats
from nsdyn.scene import Scene
from nsdyn.solvers import LCPSolver
from nsdyn.stepping import DEFAULT_SOLVER, MoreauMidpoint, check_count, check_duration, simulate

__all__ = ["CHUNK_ROWS", "StreamedRun", "simulator", "simulate_to_csv"]

#: Recorded rows per chunk by default (a chunk holds them in memory: 64k rows of a 3-coordinate
#: scene are 3.6 MB).
CHUNK_ROWS = 65536


@dataclasses.dataclass(frozen=True)
class StreamedRun:
    """What :func:`simulate_to_csv` wrote.

    Attributes
    ----------
    path : Path
        The CSV file.
    rows : int
        Data rows written (the header not counted).
    chunks : int
        Runs the steps were taken in.
    stats : Stats
        Of all the steps.
    settings : dict
        The last chunk's ``Trajectory.settings`` (``dt`` [s], ``solver``, ``path``: ``"compiled"``
        or ``"python"``, ...).
    """

    path: Path
    rows: int
    chunks: int
    stats: Stats
    settings: dict[str, Any]


def simulator(
    scene: Scene,
    solver: str | LCPSolver,
    backend: str,
    theta: float | None = None,
    fallback: str | LCPSolver | None = None,
):
    """The run function ``backend`` asks for: :func:`nsdyn.compiled.simulate` (``"compiled"``, or
    ``"auto"`` where the kernels run the scene with ``solver`` and ``fallback``), else
    :func:`nsdyn.stepping.simulate`.

    Raises
    ------
    ParameterError
        For an unknown ``backend``, or ``"compiled"`` with a scene or solver the kernels do not
        run (the message says why).
    """
    compiled = compiled_backend(scene, solver, backend, theta, fallback)
    return simulate if compiled is None else compiled.simulate


def simulate_to_csv(
    scene: Scene,
    path: str | Path,
    *,
    dt: float,
    t_end: float | None = None,
    steps: int | None = None,
    solver: str | LCPSolver = DEFAULT_SOLVER,
    fallback: str | LCPSolver | None = None,
    backend: str = "auto",
    theta: float | None = None,
    t0: float = 0.0,
    q0: Any = None,
    u0: Any = None,
    record_every: int = 1,
    chunk_rows: int = CHUNK_ROWS,
) -> StreamedRun:
    """Integrate ``scene`` and write its trajectory to ``path`` as it goes (module docstring).

    The CSV is that of :meth:`nsdyn.results.Trajectory.to_csv`: a header row (``t``, each
    coordinate, ``u_`` and each coordinate), then one row per recorded state [SI units].

    Parameters
    ----------
    scene : Scene
    path : str or Path
        The CSV file (written over; its directory is made).
    dt, t_end, steps, solver, fallback, theta, t0, q0, u0, record_every
        As for :func:`nsdyn.simulate`: the time step [s], the end time [s] or the number of
        steps, the solvers, the theta method (reference path), the initial time [s] and state,
        and every how many steps a state is written (the last one always is).
    backend : {"auto", "python", "compiled"}
        As for ``nsdyn simulate`` (:func:`simulator`).
    chunk_rows : int
        Recorded rows per chunk, >= 1: the rows held in memory at once.

    Returns
    -------
    StreamedRun

    Raises
    ------
    ParameterError
        For bad arguments (naming them), before any step.
    StepFailure
        As :func:`nsdyn.simulate` does; the rows of every step before the failing one are in
        the file (a note on the exception says how many, to which time).
    OutputError
        If ``path`` cannot be written (a full disk): the run stops, the file is cut back to its
        last chunk written whole, and the rows of the chunk it could not take are written to
        ``nsdyn-rescued-<stem>-<pid>.csv`` in the temporary directory, else in the current one
        (:func:`nsdyn.checkpoints.write_elsewhere`, as :func:`nsdyn.sweep.save_result` does); the
        message says what the file holds and where the other rows are, and ``rescued`` is that
        file (None where no place took them).
    """
    dt, steps = check_duration(dt, t_end, steps, t0)
    record_every = check_count("record_every", record_every, 1)
    chunk_rows = check_count("chunk_rows", chunk_rows, 1)
    run = simulator(scene, solver, backend, theta, fallback)
    if run is not simulate:  # the compiled kernel: a call per chunk

        def chunk(n, t, q, u, stuck):
            return run(
                scene, dt=dt, steps=n, solver=solver, fallback=fallback, t0=t, q0=q, u0=u,
                record_every=record_every, stuck0=stuck,
            )  # fmt: skip

    else:  # one stepper for every chunk: it carries its state from one to the next
        stepper = MoreauMidpoint(scene, dt, solver=solver, fallback=fallback, theta=theta)

        def chunk(n, t, q, u, stuck):
            return stepper.run(n, t0=t, q0=q, u0=u, record_every=record_every, stuck0=stuck)

    per_chunk = record_every * chunk_rows
    path = file_path(path)
    if path.is_dir():  # refused before a step is computed, as the other writers refuse it
        raise OutputError(f"cannot write {str(path)!r} (Is a directory); no step was computed")
    q, u, stuck = q0, u0, None
    done = rows = chunks = 0
    t_last = t0
    stats = Stats()
    settings: dict[str, Any] = {}
    fh = writer = None  # the file is made once the first chunk is computed: a refused run leaves none
    whole = 0  # the file's length after the last chunk written whole [bytes]

    def write(traj) -> None:
        nonlocal fh, writer, rows, t_last, whole
        # a chunk's first row is the last one's end state, written already
        data = np.column_stack([traj.t, traj.q, traj.u])[0 if chunks == 0 else 1 :]
        if not len(data):
            return
        try:
            if fh is None:
                path.parent.mkdir(parents=True, exist_ok=True)
                fh = path.open("w", newline="")
                writer = csv.writer(fh)
                writer.writerow(traj.header)
            write_rows(fh, data)
            fh.flush()
        except OSError as exc:  # a full disk, a file system gone: stop, and keep the chunk elsewhere
            if fh is not None:
                with contextlib.suppress(OSError):
                    fh.close()
                with contextlib.suppress(OSError):
                    os.truncate(path, whole)  # no row cut in the middle
            raise _unwritten(path, exc, traj.header, data, rows, t_last) from None
        whole = fh.tell()
        rows += len(data)
        t_last = float(traj.t[-1])

    try:
        while chunks == 0 or done < steps:
            n = min(per_chunk, steps - done)
            start = t0 + done * dt
            try:
                traj = chunk(n, start, q, u, stuck)
            except StepFailure as exc:
                # the chunk's steps before the failing one are run again and written, so that the
                # file holds every step computed (and not an earlier run's rows)
                ok = int(round((exc.t - start) / dt))
                note = None
                if 0 <= ok < n:
                    try:
                        write(chunk(ok, start, q, u, stuck))
                    except OutputError as unwritten:  # it says where those rows went
                        note = str(unwritten)
                    except Exception:
                        pass
                if note is None and fh is not None:
                    note = _kept(rows, t_last, path)
                if note is not None:
                    exc.add_note(note)
                raise
            except Exception as exc:
                if rows:
                    exc.add_note(_kept(rows, t_last, path))
                raise
            write(traj)
            chunks += 1
            done += n
            q, u, stuck = traj.q[-1], traj.u[-1], traj.stuck_end
            stats = stats.merge(traj.stats)
            settings = traj.settings
    finally:
        if fh is not None and not fh.closed:
            fh.close()
    return StreamedRun(path=path, rows=rows, chunks=chunks, stats=stats, settings=settings)


def _rows(n: int) -> str:
    return "1 row" if n == 1 else f"{n} rows"


def _unwritten(
    path: Path, exc: OSError, header: list[str], data: np.ndarray, rows: int, t_last: float
) -> OutputError:
    """The error of a chunk that ``path`` could not take (``exc``), whose rows ``data`` are written
    elsewhere (:func:`nsdyn.checkpoints.write_elsewhere`, with ``header``), as a sweep's results
    are; ``path`` holds ``rows`` rows to ``t_last`` [s]."""

    def fill(fh) -> None:
        writer = csv.writer(fh)
        writer.writerow(header)
        write_rows(fh, data)

    rescue, failed = write_elsewhere(path, lambda place: atomic_write(place, fill))
    t0, t1 = float(data[0, 0]), float(data[-1, 0])
    lost = f"the {_rows(len(data))} from t = {t0:.9g} to {t1:.9g} s"
    if rescue is not None:
        lost += f" were written to {str(rescue)!r} instead"
    else:
        lost += f" could not be written elsewhere either ({'; '.join(failed)})"
    return OutputError(
        f"cannot write {str(path)!r} ({exc.strerror or exc}); the run stopped at t = {t1:.9g} s: "
        f"{_kept(rows, t_last, path)}, and {lost}",
        rescue,
    )


def _kept(rows: int, t_last: float, path: Path) -> str:
    """The note on a failed run's exception: what its file holds."""
    if not rows:
        return f"{str(path)!r} holds no rows"
    return f"{str(path)!r} holds the {_rows(rows)} to t = {t_last:.9g} s"
