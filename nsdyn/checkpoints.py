"""Durable files for sweeps: branch checkpoints, per-branch claims, atomic writes.

A sweep's checkpoint directory may be shared by several processes (on one
machine or, through a file system with working locks, on several), and any of
them may be killed at any moment. Three rules keep that safe:

- Every file is written under a unique temporary name in its directory and
  renamed over the target (:func:`atomic_write`): a reader sees the old file
  or the new one, never a part.
- A branch is computed by the process that holds its claim, an exclusive
  ``flock`` on ``<checkpoint>.lock`` (:class:`Claim`). The kernel drops the lock
  when its holder dies, however it dies, so a claim is never stale: the next
  process that asks takes the branch over and continues from its checkpoint.
- A checkpoint is checked when it is loaded (:meth:`BranchState.load`): its
  branch definition, its completed count against the arrays it holds, their
  shapes, and a SHA-256 checksum of its content. A file that fails is set
  aside (renamed ``<name>.bad-<time>``) with one warning and the branch is
  computed again from its start; nothing in it is trusted.

Lock files are left in place when a branch is done (removing them would let
two processes lock two different files of one name); they are empty but for
the holder's host and process id.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import hashlib
import json
import os
import socket
import tempfile
import time
import warnings
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from nsdyn.errors import ParameterError

__all__ = [
    "CheckpointWarning",
    "BranchState",
    "Claim",
    "atomic_write",
    "check_writable_dir",
    "probe_writable",
    "write_elsewhere",
]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _umask()


class CheckpointWarning(UserWarning):
    """A checkpoint was set aside (corrupt or inconsistent) or could not be saved."""


def atomic_write(
    path: str | Path, fill: Callable[[IO[Any]], Any], *, binary: bool = False, sync: bool = True
) -> Path:
    """Write ``path`` through a unique temporary file in its directory, then rename it over ``path``.

    Parameters
    ----------
    path : path
        The target; its directory must exist.
    fill : callable
        ``fill(fh)`` writes the content to the open temporary file.
    binary : bool
        Open the temporary file in binary mode (text mode with ``newline=""`` otherwise).
    sync : bool
        Flush the file to the disk (``fsync``) before the rename, so that the
        new content survives a power cut and a full disk shows here. A
        checkpoint skips it: a torn one fails its checksum and is recomputed,
        and a save costs half as much.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OSError
        If the file cannot be written (the temporary file is removed, and
        ``path`` is left as it was).
    """
    path = Path(path)
    if path.is_dir():  # (named as open() names it, before a temporary file is made beside it)
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        # mkstemp makes the file private; the target gets the mode a plain open() would give it
        try:
            mode = path.stat().st_mode & 0o7777
        except OSError:
            mode = 0o666 & ~_UMASK
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as fh:
            fill(fh)
            fh.flush()
            if sync:
                os.fsync(fh.fileno())  # a full disk may only say so here
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def write_elsewhere(path: str | Path, write: Callable[[Path], Any]) -> tuple[Path | None, list[str]]:
    """Keep what could not be written to ``path``: ``write(place)`` with ``place`` the file
    ``nsdyn-rescued-<stem>-<pid><suffix>`` in the temporary directory, else in the current one.

    Returns
    -------
    place : Path or None
        Where it was written (None: nowhere).
    failed : list of str
        ``"<place>: <reason>"`` for each place that could not take it.
    """
    path = Path(path)
    failed = []
    for directory in (Path(tempfile.gettempdir()), Path.cwd()):
        place = directory / f"nsdyn-rescued-{path.stem}-{os.getpid()}{path.suffix}"
        try:
            write(place)
        except OSError as exc:
            failed.append(f"{place}: {exc.strerror or exc}")
            continue
        return place, failed
    return None, failed


#: Bytes :func:`probe_writable` writes [bytes]: an empty file would not do, it needs no data block,
#: so a full disk makes it.
PROBE_BYTES = 65536


def probe_writable(directory: str | Path) -> None:
    """Create ``directory`` if needed, then write :data:`PROBE_BYTES` to a file in it and sync it
    (the file is removed); raises the OSError if that fails (read-only, full, not a directory)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    fd, probe = tempfile.mkstemp(dir=directory, prefix=".nsdyn-probe-")
    try:
        try:
            data = memoryview(bytes(PROBE_BYTES))
            while data:
                data = data[os.write(fd, data) :]
            os.fsync(fd)  # a full disk may only say so here
        finally:
            os.close(fd)
    finally:
        os.unlink(probe)


def check_writable_dir(directory: str | Path, what: str) -> Path:
    """Create ``directory`` if needed and check that a file can be created in it.

    Raises
    ------
    ParameterError
        Naming ``what`` (e.g. ``"--checkpoint-dir"``), the directory and the reason.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ParameterError(f"{what} {str(directory)!r} is not a directory")
    try:
        probe_writable(directory)
    except OSError as exc:
        raise ParameterError(f"{what} {str(directory)!r} cannot be written: {exc.strerror or exc}") from None
    return directory


# -- claims -----------------------------------------------------------------------------------------


_UNLOCKED: set[str] = set()


class Claim:
    """The exclusive right to compute one branch: a ``flock`` on ``<checkpoint>.lock``.

    Use :meth:`take` (non-blocking or blocking) and :meth:`release`, or the
    claim as a context manager after a successful :meth:`take`. Where ``fcntl``
    is missing (not POSIX) every claim succeeds: processes do not coordinate.
    """

    def __init__(self, checkpoint: Path):
        self.path = checkpoint.with_name(checkpoint.name + ".lock")
        self._fh: IO[str] | None = None

    def take(self, block: bool) -> bool:
        """Take the claim; False if another process holds it and ``block`` is False."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return True
        try:
            fh = open(self.path, "a+")  # noqa: SIM115 - held until release()
        except OSError as exc:  # a full disk or a directory that cannot take the lock file
            self._unlocked(f"the lock file {self.path.name!r} cannot be made ({exc.strerror or exc})")
            return True
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
        except BlockingIOError:
            fh.close()
            return False
        except OSError as exc:  # a file system without locks (ENOLCK, EOPNOTSUPP)
            self._unlocked(f"file locks are not supported ({exc.strerror or exc})")
            self._fh = fh
            return True
        except BaseException:
            fh.close()
            raise
        with contextlib.suppress(OSError):  # the holder's name only informs (a full disk)
            fh.seek(0)
            fh.truncate()
            fh.write(f"{socket.gethostname()} {os.getpid()}\n")
            fh.flush()
        self._fh = fh
        return True

    def _unlocked(self, why: str) -> None:
        """Warn, once per directory, that its claims cannot be taken (``why``)."""
        if str(self.path.parent) not in _UNLOCKED:
            _UNLOCKED.add(str(self.path.parent))
            warnings.warn(
                f"{str(self.path.parent)!r}: {why}; processes sharing it do not coordinate their branches",
                CheckpointWarning,
                stacklevel=3,
            )

    def holder(self) -> str:
        """``host pid`` of the last process that took the claim (empty if unknown)."""
        try:
            return self.path.read_text().strip()
        except OSError:
            return ""

    def release(self) -> None:
        """Give the claim up (closing the lock file drops the lock)."""
        if self._fh is not None:
            with contextlib.suppress(OSError):  # a holder line left unwritten (a full disk)
                self._fh.close()
            self._fh = None

    def __enter__(self) -> Claim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


# -- the continuation state of a branch ------------------------------------------------------------


_ARRAYS = ("spec", "done", "names", "units", "values", "elapsed", "q", "u", "active")
#: Arrays a checkpoint holds only for some scenes (the stick state of static friction).
_OPTIONAL = ("stuck",)


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in (*_ARRAYS, *(k for k in _OPTIONAL if k in arrays)):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class _Corrupt(Exception):
    """A checkpoint that cannot be trusted (the message says why)."""


@dataclasses.dataclass
class BranchState:
    """The continuation state of a branch after ``done`` values.

    Attributes
    ----------
    done : int
        Values completed.
    names, units : tuple of str
        Observable names and units.
    values : list of ndarray, each shape (record_periods, n_observables)
    elapsed : list of float
        Run time of each value [s].
    q, u : ndarray, shape (n,), or None
        Coordinates [m or rad] and velocities after the last value (None before the first).
    active : ndarray of bool, or None
        The active set after the last value.
    stuck : ndarray of bool, or None
        Static friction: the contacts that stuck in the last step (None for
        scenes without static friction, and before the first value).
    """

    done: int
    names: tuple[str, ...]
    units: tuple[str, ...]
    values: list[np.ndarray]
    elapsed: list[float]
    q: np.ndarray | None
    u: np.ndarray | None
    active: np.ndarray | None
    stuck: np.ndarray | None = None

    @classmethod
    def empty(cls) -> BranchState:
        """The state before the first value."""
        return cls(0, (), (), [], [], None, None, None)

    def save(self, path: Path, spec: dict[str, Any]) -> None:
        """Write the state (with ``spec``, the branch's identity, and a checksum) atomically."""
        arrays = {
            "spec": np.array(json.dumps(spec, sort_keys=True)),
            "done": np.array(self.done),
            "names": np.array(self.names, dtype=str),
            "units": np.array(self.units, dtype=str),
            "values": np.array(self.values, dtype=float),
            "elapsed": np.array(self.elapsed, dtype=float),
            "q": np.asarray(self.q, dtype=float),
            "u": np.asarray(self.u, dtype=float),
            "active": np.asarray(self.active, dtype=bool),
        }
        if self.stuck is not None:
            arrays["stuck"] = np.asarray(self.stuck, dtype=bool)
        arrays["checksum"] = np.array(_digest(arrays))
        atomic_write(path, lambda fh: np.savez(fh, **arrays), binary=True, sync=False)

    @classmethod
    def load(cls, path: Path, spec: dict[str, Any], record_periods: int, n_values: int) -> BranchState | None:
        """The state saved in ``path``, None if there is none or it was set aside.

        Parameters
        ----------
        path : Path
        spec : dict
            The branch's identity; a checkpoint of another definition is an error.
        record_periods, n_values : int
            What the arrays must agree with.

        Raises
        ------
        ParameterError
            If the checkpoint is sound but belongs to another branch definition.
        """
        if not path.is_file():
            return None
        try:
            state, saved_spec = cls._read(path, record_periods, n_values)
        except _Corrupt as exc:
            aside = path.with_name(f"{path.name}.bad-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}")
            try:
                os.replace(path, aside)
                where = f"set aside as {aside.name!r}"
            except OSError as err:
                where = f"left in place ({err.strerror or err})"
            warnings.warn(
                f"checkpoint {str(path)!r} is unusable ({exc}); {where}, "
                "the branch is computed again from its start",
                CheckpointWarning,
                stacklevel=2,
            )
            return None
        if saved_spec != json.loads(json.dumps(spec, sort_keys=True)):
            raise ParameterError(
                f"checkpoint {str(path)!r} belongs to another branch definition; remove it to start again"
            )
        return state

    @classmethod
    def _read(cls, path: Path, record_periods: int, n_values: int) -> tuple[BranchState, Any]:
        try:
            # opened here, so that it is closed even when np.load fails on it
            with path.open("rb") as fh, np.load(fh, allow_pickle=False) as data:
                missing = [k for k in (*_ARRAYS, "checksum") if k not in data.files]
                if missing:
                    raise _Corrupt(f"no {', '.join(missing)} in it")
                arrays = {k: data[k] for k in (*_ARRAYS, *(k for k in _OPTIONAL if k in data.files))}
                checksum = str(data["checksum"])
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zipfile.LargeZipFile) as exc:
            if isinstance(exc, OSError) and exc.errno in (errno.EACCES, errno.EPERM):
                raise _Corrupt(f"cannot be read: {exc.strerror}") from None
            raise _Corrupt(f"not a readable checkpoint: {type(exc).__name__}: {exc}") from None
        except Exception as exc:  # zlib.error and the like from a damaged archive
            raise _Corrupt(f"not a readable checkpoint: {type(exc).__name__}: {exc}") from None
        if _digest(arrays) != checksum:
            raise _Corrupt("its checksum does not match its content")
        try:
            spec = json.loads(str(arrays["spec"]))
        except ValueError:
            raise _Corrupt("its branch definition is not JSON") from None
        done = int(arrays["done"])
        values, elapsed = arrays["values"], arrays["elapsed"]
        names, units = tuple(str(s) for s in arrays["names"]), tuple(str(s) for s in arrays["units"])
        q, u, active = arrays["q"], arrays["u"], arrays["active"]
        problems = []
        if not 1 <= done <= n_values:
            problems.append(f"{done} values done, of {n_values}")
        if values.ndim != 3 or values.shape[0] != done:
            problems.append(f"{done} values done but observables of shape {values.shape}")
        elif values.shape[1:] != (record_periods, len(names)):
            problems.append(
                f"observables of shape {values.shape[1:]}, expected ({record_periods}, {len(names)})"
            )
        if elapsed.shape != (done,):
            problems.append(f"{done} values done but {elapsed.size} run times")
        if len(units) != len(names):
            problems.append(f"{len(names)} observables but {len(units)} units")
        if q.ndim != 1 or q.shape != u.shape or active.ndim != 1:
            problems.append(f"states of shapes {q.shape}, {u.shape}, {active.shape}")
        stuck = arrays.get("stuck")
        if stuck is not None and stuck.shape != active.shape:
            problems.append(f"a stick state of shape {stuck.shape}, the active set's {active.shape}")
        if values.size and not np.all(np.isfinite(values)):
            problems.append("non-finite observables")
        if problems:
            raise _Corrupt("; ".join(problems))
        state = cls(
            done=done,
            names=names,
            units=units,
            values=list(values),
            elapsed=[float(e) for e in elapsed],
            q=q.copy(),
            u=u.copy(),
            active=active.astype(bool),
            stuck=None if stuck is None else stuck.astype(bool),
        )
        return state, spec


def remove_stale_temporaries(path: Path) -> None:
    """Remove temporary files of ``path`` left by killed writers (call while holding its claim)."""
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        with contextlib.suppress(OSError):
            tmp.unlink()


@contextlib.contextmanager
def claimed(path: Path, block: bool) -> Iterator[Claim | None]:
    """``with claimed(path, block) as claim:`` -- None if another process holds it (non-blocking)."""
    claim = Claim(path)
    if not claim.take(block):
        yield None
        return
    try:
        remove_stale_temporaries(path)
        yield claim
    finally:
        claim.release()
