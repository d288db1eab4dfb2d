"""The on-disk cache of generated kernels.

A generated module is written to ``<cache>/kernels/nsdyn_k_<hash>.py``, where
``<hash>`` is the SHA-256 of its source, and imported from there, so numba's
own cache (``cache=True``, in the ``__pycache__`` next to the file) finds the
compiled machine code again in the next run and in every worker process of a
sweep: the first process compiles, the others load. The source carries a hash
of the compiled library it calls (:mod:`.runtime`, :mod:`nsdyn.contact_step` and the solver
kernels), because numba does not notice when a function called by a cached
function changes.

The cache directory is ``$NSDYN_CACHE_DIR`` if set, else ``~/.cache/nsdyn``.
Deleting it is always safe.

The cache never stops a run. A directory that cannot be written (read-only,
on a full disk, not a directory: the check writes real bytes, which a full
disk refuses) is replaced by a private temporary cache. A sweep settles this
in its own process before it starts workers (:func:`nsdyn.sweep.check_kernel_cache`),
and the workers inherit the private cache through ``NSDYN_CACHE_DIR``, so
that it is one warning and one compilation per kernel; the private caches of
a process, and of the workers forked from it, are removed when it exits; where
the temporary directory cannot take a kernel's file either, the kernel is
compiled in memory, without numba's cache (one warning). A
kernel file that is damaged is written again; and numba's own cache files (``*.nbi``,
``*.nbc``) that cannot be read are treated as missing (the function is
compiled again and the entry rewritten) or, where they cannot be written,
skipped (the machine code stays in memory). Each of these gives one
:class:`KernelCacheWarning` per process.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import hashlib
import importlib.util
import os
import shutil
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType

from nsdyn.checkpoints import probe_writable
from nsdyn.numba_cache import KernelCacheWarning, report_settled, warn_once

__all__ = ["KernelCacheWarning", "cache_dir", "load_source", "library_hash", "counters", "compile_lock"]


_warn_once = warn_once


_LOCK = threading.Lock()
_MODULES: dict[tuple[str, str], ModuleType] = {}

#: Counters of this process: sources ``written`` to disk, modules ``imported``,
#: and ``reused`` (a source already imported in this process).
counters = {"written": 0, "imported": 0, "reused": 0}


def cache_dir() -> Path:
    """The directory holding generated kernels (created on first use).

    ``$NSDYN_CACHE_DIR/kernels`` (default ``~/.cache/nsdyn/kernels``), or, if
    that cannot be written (read-only, full), a private temporary cache (one warning); the
    private cache is also set as ``NSDYN_CACHE_DIR`` so that the worker
    processes started afterwards use it too.
    """
    base = os.environ.get("NSDYN_CACHE_DIR")
    return _made(Path(base) if base else Path.home() / ".cache" / "nsdyn")


@contextlib.contextmanager
def compile_lock(name: str):
    """Hold an exclusive lock shared by all processes, around a compilation: ``fcntl.flock`` on
    the file ``.<name>.lock`` in :func:`cache_dir`.

    Processes that start at once (a sweep's workers) and need the same compiled code would each
    compile it; with the lock the first compiles and writes numba's cache, the others wait and
    then load it (milliseconds). Where ``fcntl`` is missing, nothing is locked.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(cache_dir() / f".{name}.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@functools.lru_cache(maxsize=16)
def _made(root: Path) -> Path:
    report_settled()  # numba's cache directory, settled at import
    path = root / "kernels"
    try:
        probe_writable(path)  # real bytes: a full disk fails it
    except OSError as exc:
        return _private(f"the kernel cache {str(path)!r} cannot be written ({exc.strerror or exc})")
    return path


#: The process whose exit removes the private caches: this one, or in a worker forked from it
#: (which runs no exit handlers), the parent.
_OWNER = os.getpid()


def _private(reason: str, warn: bool = True) -> Path:
    """A private temporary kernel cache for this process and its workers (removed at exit); with
    ``warn``, the one warning that says so (else the caller gives it)."""
    root = Path(tempfile.mkdtemp(prefix=f"nsdyn-cache-{_OWNER}-"))
    (root / "kernels").mkdir()
    os.environ["NSDYN_CACHE_DIR"] = str(root)
    if warn:
        _warn_private(reason)
    _made.cache_clear()
    return root / "kernels"


def _warn_private(reason: str) -> None:
    _warn_once("dir", f"{reason}; kernels are compiled into a private temporary cache for this run")


def _remove_private(owner: int) -> None:
    """Remove the private caches of ``owner`` and of its forked workers (at its exit)."""
    if os.getpid() == owner:
        for root in Path(tempfile.gettempdir()).glob(f"nsdyn-cache-{owner}-*"):
            shutil.rmtree(root, ignore_errors=True)


atexit.register(_remove_private, _OWNER)


@functools.lru_cache(maxsize=1)
def library_hash() -> str:
    """Hash of the compiled code that generated kernels call."""
    from nsdyn import contact_step, kinematics
    from nsdyn.solvers import enumeration, kernels, lemke, pgs

    from . import codegen, protocol, runtime, user

    h = hashlib.sha256()
    # the shared compiled functions too: numba does not notice when a function called by a
    # cached function changes (and how a researcher's functions are compiled, user.py)
    modules = (runtime, codegen, protocol, user, contact_step, kinematics, kernels, enumeration, lemke, pgs)
    for module in modules:
        h.update(Path(module.__file__).read_bytes())
    try:
        import numba

        h.update(numba.__version__.encode())
    except ImportError:  # pragma: no cover
        pass
    return h.hexdigest()[:16]


def source_key(source: str) -> str:
    """The cache key of a generated source."""
    return hashlib.sha256(source.encode()).hexdigest()[:24]


def load_source(source: str) -> tuple[ModuleType, str]:
    """Import a generated source through the cache; returns ``(module, key)``."""
    key = source_key(source)
    with _LOCK:
        directory = cache_dir()
        module = _MODULES.get((str(directory), key))
        if module is not None:
            counters["reused"] += 1
            return module, key
        try:
            path = _written(directory, key, source)
        except OSError as exc:
            # the cache went bad since it was checked (a full disk, a kernel path that is a
            # directory): this process goes on in a private one
            reason = f"the kernel cache {str(directory)!r} failed ({exc.strerror or exc})"
            try:
                directory = _private(reason, warn=False)
                path = _written(directory, key, source)
            except OSError as again:  # the temporary directory too: no file at all
                return _in_memory(key, source, f"{reason}, and so did the temporary directory", again), key
            _warn_private(reason)
        module = _imported(f"nsdyn_kernel_{key}", path, source)
        counters["imported"] += 1
        _MODULES[(str(directory), key)] = module
        return module, key


def _in_memory(key: str, source: str, reason: str, exc: OSError) -> ModuleType:
    """The kernel compiled without a file (nowhere to write one, the temporary directory
    included): numba's cache is off for it, so each process compiles it again; one warning."""
    _warn_once(
        "memory",
        f"{reason} ({exc.strerror or exc}); kernels are compiled in memory for this run, without a cache",
    )
    module = _MODULES.get(("", key))
    if module is None:
        module = ModuleType(f"nsdyn_kernel_{key}")
        code = compile(source.replace("cache=True", "cache=False"), f"<nsdyn kernel {key}>", "exec")
        exec(code, module.__dict__)
        _MODULES[("", key)] = module
    return module


def _written(directory: Path, key: str, source: str) -> Path:
    """The kernel file of ``source`` in ``directory``, written (again) unless it holds ``source``."""
    path = directory / f"nsdyn_k_{key}.py"
    try:
        current = path.read_bytes()
    except FileNotFoundError:
        current = None
    if current != source.encode():  # missing, or damaged
        # write atomically: parallel workers may race for the same kernel
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{key}.", suffix=".py")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(source)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        counters["written"] += 1
    return path


def _imported(name: str, path: Path, source: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        # a damaged byte-code file in __pycache__: run the source itself (numba finds its own
        # cache through the file name, which stays the same)
        _warn_once("pyc", f"the compiled module of {str(path)!r} is unreadable ({exc}); it is ignored")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        exec(compile(source, str(path), "exec"), module.__dict__)
    return module


