"""A researcher's own functions in compiled kernels.

A :class:`~nsdyn.forces.UserForce` is compiled when its function is a
``numba.njit`` dispatcher, or a plain function that numba can compile in
nopython mode, for the signature ``(float64[::1], float64[::1], float64)``
returning a 1-D float64 array (:func:`prepare`). A law written as a plain
function of numbers (:class:`~nsdyn.forces.FunctionLaw`,
:class:`~nsdyn.forces.FunctionForce`, :class:`~nsdyn.signals.FunctionSignal`, a
``compiled_form``) is compiled for float64 arguments returning a float
(:func:`prepare_function`). The generated kernel reaches each function
through :func:`lookup` under a key that hashes the function's code, so an
edited function gets a new kernel instead of a stale cached one.
"""

from __future__ import annotations

import hashlib
from typing import Any

from nsdyn.forces import UserForce

__all__ = ["prepare", "prepare_function", "lookup"]

_REGISTRY: dict[str, Any] = {}
_PREPARED: dict[int, tuple[Any, str, int | None]] = {}


def lookup(key: str):
    """The compiled function registered under ``key`` (used by generated modules)."""
    return _REGISTRY[key]


def _fingerprint(func) -> str:
    h = hashlib.sha256()
    h.update(f"{getattr(func, '__module__', '')}.{getattr(func, '__qualname__', repr(func))}".encode())
    code = getattr(func, "__code__", None)
    if code is not None:
        h.update(code.co_code)
        h.update(repr(code.co_consts).encode())
        h.update(repr(code.co_names).encode())
        glb = getattr(func, "__globals__", {})
        for name in code.co_names:
            value = glb.get(name)
            if isinstance(value, (int, float, bool, str, tuple)):
                h.update(f"{name}={value!r}".encode())
        for cell in getattr(func, "__closure__", None) or ():
            try:
                value = cell.cell_contents
            except ValueError:  # pragma: no cover - empty cell
                continue
            if isinstance(value, (int, float, bool, str, tuple)):
                h.update(repr(value).encode())
    return h.hexdigest()[:16]


def _dispatcher(func, owner: str, signature: tuple):
    """``func`` compiled by numba for ``signature``: ``(dispatcher, python function, name)``.

    Raises
    ------
    Unsupported
        Naming ``owner`` and the function, when numba cannot compile it.
    """
    import numba
    from numba.core.registry import CPUDispatcher

    from .codegen import Unsupported

    name = getattr(func, "__qualname__", repr(func))
    if isinstance(func, CPUDispatcher):
        disp, py = func, func.py_func
    else:
        py = func
        try:
            # numpy's arithmetic, as on the reference path: 1/0 is inf (then the step's
            # non-finite check names the step), not a ZeroDivisionError without a time
            disp = numba.njit(func, error_model="numpy")
        except Exception as exc:  # pragma: no cover - njit itself rarely fails
            raise Unsupported(f"{owner}: numba cannot wrap {name}: {exc}") from None
    try:
        disp.compile(signature)
    except Exception as exc:
        first = str(exc).strip().splitlines()
        detail = first[0] if first else type(exc).__name__
        raise Unsupported(
            f"{owner}: numba cannot compile its function {name} in nopython mode "
            f"({type(exc).__name__}: {detail})"
        ) from None
    return disp, py, name


def _return_type(disp, signature: tuple):
    for s in disp.nopython_signatures:
        if tuple(s.args) == signature:
            return s.return_type
    return None  # pragma: no cover - compiled just before


def prepare_function(func, n_args: int, owner: str) -> str:
    """Compile a plain function of ``n_args`` floats returning a float, register it; returns its key.

    ``owner`` names the part in messages (``"gap law of force 'magnet'"``).

    Raises
    ------
    Unsupported
        Naming ``owner``, when numba cannot compile the function or it does not return a float.
    """
    from numba import types

    from .codegen import Unsupported

    cached = _PREPARED.get(id(func))
    if cached is not None and cached[0] is func and cached[2] == n_args:
        return cached[1]
    signature = (types.float64,) * n_args
    disp, py, name = _dispatcher(func, owner, signature)
    ret = _return_type(disp, signature)
    if not isinstance(ret, (types.Float, types.Integer)):
        raise Unsupported(f"{owner}: its function {name} returns {ret}, expected a float")
    key = f"user_{_fingerprint(py)}"
    _REGISTRY[key] = disp
    _PREPARED[id(func)] = (func, key, n_args)
    return key


def prepare(force: UserForce) -> str:
    """Compile ``force.func`` with numba and register it; returns its key.

    Raises
    ------
    Unsupported
        Naming the force, when numba cannot compile its function or it does
        not return a 1-D float array.
    """
    from numba import types

    from .codegen import Unsupported

    func = force.func
    cached = _PREPARED.get(id(func))
    if cached is not None and cached[0] is func and cached[2] is None:
        return cached[1]
    sig = (types.float64[::1], types.float64[::1], types.float64)
    disp, py, name = _dispatcher(func, f"user force {force.name!r}", sig)
    ret = _return_type(disp, sig)
    if not (isinstance(ret, types.Array) and ret.ndim == 1 and isinstance(ret.dtype, types.Float)):
        raise Unsupported(
            f"user force {force.name!r}: its function {name} returns {ret}, expected a 1-D float64 array"
        )
    key = f"user_{_fingerprint(py)}"
    _REGISTRY[key] = disp
    _PREPARED[id(func)] = (func, key, None)
    return key
