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
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from pathlib import Path
from types import ModuleType

__all__ = ["cache_dir", "load_source", "library_hash", "counters"]

_LOCK = threading.Lock()
_MODULES: dict[tuple[str, str], ModuleType] = {}

#: Counters of this process: sources ``written`` to disk, modules ``imported``,
#: and ``reused`` (a source already imported in this process).
counters = {"written": 0, "imported": 0, "reused": 0}


def cache_dir() -> Path:
    """The directory holding generated kernels (created on first use)."""
    base = os.environ.get("NSDYN_CACHE_DIR")
    return _made(Path(base) if base else Path.home() / ".cache" / "nsdyn")


@functools.lru_cache(maxsize=16)
def _made(root: Path) -> Path:
    path = root / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


@functools.lru_cache(maxsize=1)
def library_hash() -> str:
    """Hash of the compiled code that generated kernels call."""
    from nsdyn import contact_step
    from nsdyn.solvers import enumeration, kernels, lemke, pgs

    from . import codegen, protocol, runtime

    h = hashlib.sha256()
    # the shared compiled functions too: numba does not notice when a function called by a
    # cached function changes
    for module in (runtime, codegen, protocol, contact_step, kernels, enumeration, lemke, pgs):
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
        path = directory / f"nsdyn_k_{key}.py"
        if not path.exists() or path.read_text() != source:
            # write atomically: parallel workers may race for the same kernel
            fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{key}.", suffix=".py")
            with os.fdopen(fd, "w") as fh:
                fh.write(source)
            os.replace(tmp, path)
            counters["written"] += 1
        name = f"nsdyn_kernel_{key}"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        counters["imported"] += 1
        _MODULES[(str(directory), key)] = module
        return module, key
