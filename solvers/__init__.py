"""The registry of contact solvers.

Each solver lives in a file of its own in this package and is registered here by
one line. Third parties add solvers through the entry-point group
``nsdyn.solvers`` (an entry point names an :class:`~nsdyn.solvers.base.LCPSolver`
subclass, or a callable returning a list of them); nothing in nsdyn needs to be
edited.

>>> from nsdyn.solvers import get_solver, registered
>>> solver = get_solver("enum")
"""

from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any

from nsdyn.errors import SolverNotFound

from .base import LCPResult, LCPSolver, Status, lcp_residual

__all__ = [
    "LCPResult",
    "LCPSolver",
    "Status",
    "lcp_residual",
    "register",
    "registered",
    "available",
    "get_solver",
]

# name -> "module:Class" (imported on first use, so an optional backend costs
# nothing until it is asked for)
_BUILTIN: dict[str, str] = {
    "enum": "nsdyn.solvers.enumeration:Enumeration",
    "lemke": "nsdyn.solvers.lemke:Lemke",
    "pgs": "nsdyn.solvers.pgs:PGS",
    "qp": "nsdyn.solvers.qp:family",
    "newton-fb": "nsdyn.solvers.newton:NewtonFB",
    "newton-min": "nsdyn.solvers.newton:NewtonMin",
    "auto": "nsdyn.solvers.auto:Auto",
}

_REGISTRY: dict[str, Any] = dict(_BUILTIN)
_ENTRY_POINTS_LOADED = False


def register(cls: type[LCPSolver], name: str | None = None) -> type[LCPSolver]:
    """Register a solver class under ``name`` (default ``cls.name``).

    Usable as a decorator. Registering a name twice replaces the first entry.
    """
    _REGISTRY[name or cls.name] = cls
    return cls


def _load_entry_points() -> None:
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    _ENTRY_POINTS_LOADED = True
    for ep in metadata.entry_points(group="nsdyn.solvers"):
        _REGISTRY.setdefault(ep.name, ep.value)


def _resolve(name: str) -> type[LCPSolver]:
    entry = _REGISTRY[name]
    if isinstance(entry, str):
        module, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module), attr)
        _REGISTRY[name] = entry
    return entry


def registered() -> list[str]:
    """Names of every registered solver, available or not, sorted."""
    _load_entry_points()
    _expand_families()
    return sorted(_REGISTRY)


def _expand_families() -> None:
    # A family module (the QP reformulation) registers one name per backend.
    for name in list(_REGISTRY):
        entry = _REGISTRY[name]
        if isinstance(entry, str) and entry.endswith(":family"):
            module = importlib.import_module(entry.partition(":")[0])
            del _REGISTRY[name]
            for cls in module.family():
                _REGISTRY.setdefault(cls.name, cls)


def available() -> list[str]:
    """Names of the registered solvers whose backends are installed, sorted."""
    return [name for name in registered() if _resolve(name).available()]


def solver_class(name: str) -> type[LCPSolver]:
    """The class registered under ``name``.

    Raises
    ------
    SolverNotFound
        If no solver has that name.
    """
    entry = _REGISTRY.get(name) if _ENTRY_POINTS_LOADED else None
    if isinstance(entry, type):  # resolved before (a sweep asks at every value): no reload
        return entry
    names = registered()
    if name not in _REGISTRY:
        raise SolverNotFound(f"no solver named {name!r}; registered solvers: {', '.join(names)}")
    return _resolve(name)


def get_solver(solver: str | LCPSolver | type[LCPSolver], **options: Any) -> LCPSolver:
    """Return a ready solver.

    Parameters
    ----------
    solver : str, LCPSolver instance or LCPSolver subclass
        A registry name (see :func:`registered`), a solver object (returned
        as it is, or with ``options`` applied) or a solver class.
    **options
        Solver options; unknown names are an error.

    Raises
    ------
    SolverNotFound
        If the name is unknown, or its backend is not installed (the message
        lists the available solvers and how to install the rest).
    """
    if isinstance(solver, LCPSolver):
        return solver.with_options(**options) if options else solver
    if isinstance(solver, type) and issubclass(solver, LCPSolver):
        return solver(**options)
    if not isinstance(solver, str):
        raise SolverNotFound(f"`solver` must be a name, an LCPSolver or an LCPSolver class, got {solver!r}")
    cls = solver_class(solver)
    if not cls.available():
        needs = [p.strip() for p in (cls.requires or "").split(",") if p.strip()]
        # the qp extra holds qpsolvers, OSQP and Clarabel; other backends are installed by name
        hint = "nsdyn[qp]" if set(needs) <= {"qpsolvers", "osqp", "clarabel"} else " ".join(needs)
        raise SolverNotFound(
            f"solver {solver!r} is registered but its backend is not installed "
            f"(needs {cls.requires or 'an optional package'}; try `pip install {hint}`); "
            f"available solvers: {', '.join(available())}"
        )
    return cls(**options)
