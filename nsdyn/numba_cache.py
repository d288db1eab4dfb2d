"""numba's on-disk cache, made a cache: bad surroundings cost speed, never a run.

Every compiled function of nsdyn is made by :func:`cached_njit`, which asks
numba to cache its machine code on disk and, where numba finds no writable
place for that (a read-only installation and a read-only home), compiles it
in memory instead, with one :class:`KernelCacheWarning`. :func:`guard`
(installed on import) turns an unreadable cache entry into a miss and an
unwritable one into a skipped save, each with one warning. numba's check of
a cache location writes real bytes (:func:`unwritable`; an empty file passes
on a full disk), and a ``NUMBA_CACHE_DIR`` that fails it is dropped on import,
from the environment too, so that the worker processes of a sweep neither
try it again nor warn again (:func:`report_settled` gives the one warning).

numba keys a cached function by its own source file only, but nsdyn's compiled
functions call each other across files (``solve_lcp`` in
:mod:`nsdyn.contact_step` calls ``finalize_lcp`` in
:mod:`nsdyn.solvers.kernels`), and a caller's machine code contains what it
called. So the cache entries of nsdyn's own files are keyed by the hash of all
of them (:func:`library_stamp`): an upgrade or an edit of any one recompiles
them all, instead of running stale code.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import sys
import warnings

from numba import njit

__all__ = ["KernelCacheWarning", "cached_cfunc", "cached_njit", "guard", "unliteral_calls", "warn_once"]


class KernelCacheWarning(UserWarning):
    """The kernel cache (or numba's) could not be used as it is; the run goes on without it."""


_WARNED: set[str] = set()


def warn_once(kind: str, message: str) -> None:
    """Warn with ``message`` the first time ``kind`` happens in this process."""
    if kind not in _WARNED:
        _WARNED.add(kind)
        warnings.warn(message, KernelCacheWarning, stacklevel=3)


def _shared_files() -> frozenset[str]:
    """The source files of nsdyn's compiled functions (those that call one another)."""
    here = os.path.dirname(os.path.abspath(__file__))
    files = {os.path.join(here, name) for name in ("contact_step.py", "kinematics.py", "numba_cache.py")}
    files.add(os.path.join(here, "compiled", "runtime.py"))
    solvers = sys.modules.get("nsdyn.solvers")
    for directory in getattr(solvers, "__path__", ()):
        files.update(os.path.join(directory, f) for f in os.listdir(directory) if f.endswith(".py"))
    return frozenset(os.path.realpath(f) for f in files)


@functools.lru_cache(maxsize=1)
def library_stamp() -> str:
    """SHA-256 of the source files of nsdyn's compiled functions (part of their cache key)."""
    h = hashlib.sha256()
    for path in sorted(_shared_files()):
        with contextlib.suppress(OSError), open(path, "rb") as fh:
            h.update(path.encode())
            h.update(fh.read())
    return h.hexdigest()


@functools.cache
def unwritable(directory: str) -> str | None:
    """Why files cannot be written to ``directory`` (None if they can), probed once per process
    with :func:`nsdyn.checkpoints.probe_writable` (real bytes: a full disk fails it)."""
    from nsdyn.checkpoints import probe_writable

    try:
        probe_writable(directory)
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _ensure_cache_path(locator) -> None:
    """numba's check of a cache location, with real bytes: numba's own creates an empty file,
    which a full disk allows, and then every process fails to save (and compiles again)."""
    reason = unwritable(locator.get_cache_path())
    if reason is not None:
        raise OSError(reason)  # numba goes on to its next location


#: ``(directory, reason)`` of a ``NUMBA_CACHE_DIR`` that could not be written, once dropped.
_DROPPED: tuple[str, str] | None = None


def _settle_cache_dir() -> None:
    """Drop a ``NUMBA_CACHE_DIR`` that cannot be written (read-only, full), before anything is
    compiled: numba then caches next to the sources or in its user-wide cache. The variable is
    removed from the environment too, so that worker processes started afterwards do not try it
    again (a forked worker inherits numba's configuration as it is now)."""
    global _DROPPED
    from numba.core import config

    if config.CACHE_DIR and (reason := unwritable(config.CACHE_DIR)) is not None:
        _DROPPED = (config.CACHE_DIR, reason)
        config.CACHE_DIR = ""
        os.environ.pop("NUMBA_CACHE_DIR", None)


def report_settled() -> None:
    """Warn (once) if this process dropped ``NUMBA_CACHE_DIR`` (:func:`_settle_cache_dir`, at
    import, where a warning would not yet reach the command's one-line format)."""
    if _DROPPED is not None:
        warn_once(
            "numba-dir",
            f"NUMBA_CACHE_DIR {_DROPPED[0]!r} cannot be written ({_DROPPED[1]}); numba caches its "
            "compiled code next to the sources or in its user-wide cache instead",
        )


def _install_locators() -> None:
    """Put locators in front of numba's that key nsdyn's files by :func:`library_stamp`."""
    from numba.core import caching

    impl = caching.CacheImpl
    if getattr(impl, "_nsdyn_locators", False):
        return

    class _Library:
        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.realpath(py_file) not in _shared_files():
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return (super().get_source_stamp(), library_stamp())

    bases = [caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator]
    ours = [type(f"NsdynLibrary{b.__name__}", (_Library, b), {}) for b in bases]
    impl._locator_classes = ours + list(impl._locator_classes)
    impl._nsdyn_locators = True
    caching._CacheLocator.ensure_cache_path = _ensure_cache_path


def cached_njit(**options):
    """``numba.njit(cache=True, **options)`` as a decorator; without the disk cache where numba
    finds no writable location for it (one warning). Calls from compiled code are typed without
    literals (:func:`unliteral_calls`)."""

    def decorate(func):
        try:
            dispatcher = njit(cache=True, **options)(func)
        except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
            _no_locator(exc)
            dispatcher = njit(**options)(func)
        return unliteral_calls(dispatcher)

    return decorate


def cached_cfunc(signature, func):
    """``numba.cfunc(signature, cache=True, error_model="numpy")(func)``: a C callback with its
    machine code cached on disk; compiled in memory where numba finds no writable place for
    its cache (one warning, as :func:`cached_njit`)."""
    from numba import cfunc

    try:
        return cfunc(signature, cache=True, error_model="numpy")(func)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
        _no_locator(exc)
        return cfunc(signature, error_model="numpy")(func)


def _no_locator(exc: RuntimeError) -> None:
    warn_once(
        "numba-locator",
        f"numba finds no writable place for its cache ({exc}); nsdyn's compiled functions are "
        "compiled in memory in every process (set NUMBA_CACHE_DIR to a writable directory)",
    )


def unliteral_calls(dispatcher):
    """Type the calls of ``dispatcher`` from compiled code by their arguments' plain types.

    numba types a constant argument (``solve(0, ...)``, or a variable only ever
    assigned a constant) as a literal, ``Literal[int](0)``, and compiles the
    callee again for it, and every function below it that the literal reaches:
    the run-time contact step's callback compiled ``solve_step`` and the solvers
    under it twice, once for ``int64`` and once for ``Literal[int](0)``. nsdyn's
    compiled functions never need a literal, so their calls are typed with
    ``numba.core.types.unliteral`` of each argument: one machine code per
    function and plain argument types. Returns ``dispatcher``.
    """
    from numba.core import types

    typed = dispatcher.get_call_template

    def get_call_template(args, kws):
        return typed(tuple(types.unliteral(a) for a in args), {k: types.unliteral(v) for k, v in kws.items()})

    dispatcher.get_call_template = get_call_template
    return dispatcher


def guard() -> None:
    """Make numba's on-disk cache a cache: an unreadable entry is a miss, an unwritable one is skipped.

    Numba raises when an index (``.nbi``) or data file (``.nbc``) of its
    cache cannot be unpickled, and when it cannot write one; either would end
    a run over a cache file. Both operations are wrapped (once per process):
    a failed load compiles the function again and empties the damaged index
    (so that the fresh machine code is saved over it), a failed save keeps the
    machine code in memory only.
    """
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba is a dependency
        return
    cls = caching.Cache
    if getattr(cls, "_nsdyn_guarded", False):
        return
    load, save = cls.load_overload, cls.save_overload

    def load_overload(self, sig, target_context):
        try:
            return load(self, sig, target_context)
        except Exception as exc:
            warn_once(
                "numba-load",
                f"numba's cache in {self.cache_path!r} is unreadable ({type(exc).__name__}: {exc}); "
                "the functions are compiled again",
            )
            with contextlib.suppress(Exception):
                self._cache_file.flush()  # an empty index: the damaged entries are forgotten
            return None

    def save_overload(self, sig, data):
        try:
            save(self, sig, data)
        except Exception as exc:
            warn_once(
                "numba-save",
                f"numba's cache in {self.cache_path!r} cannot be written ({type(exc).__name__}: {exc}); "
                "compiled code is kept in memory only",
            )

    cls.load_overload = load_overload
    cls.save_overload = save_overload
    cls._nsdyn_guarded = True


guard()
_install_locators()
_settle_cache_dir()
