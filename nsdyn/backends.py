"""The choice between the compiled kernels and the reference path, made in one place.

:func:`nsdyn.periodic.prepare` (periodic runs, sweeps, reproductions) and
:func:`nsdyn.streaming.simulator` (plain runs, ``nsdyn simulate``) both ask
:func:`compiled_backend`, so that ``backend="auto"`` means the same for every
kind of run: the kernel where :func:`nsdyn.compiled.explain` finds nothing that
stops it from running the scene and the solver, the reference path otherwise
(and where numba is missing). A run that falls back because a part of the scene
has no compiled form warns (:class:`~nsdyn.compiled.CompiledFallbackWarning`,
naming the part); asking :func:`nsdyn.compiled.supports` warns nothing.
"""

from __future__ import annotations

from types import ModuleType

from nsdyn.errors import ParameterError
from nsdyn.scene import Scene
from nsdyn.solvers import LCPSolver

#: The values of every ``backend`` argument.
BACKENDS = ("auto", "python", "compiled")


def check_backend(backend: str) -> str:
    """``backend``, checked to be one of :data:`BACKENDS`.

    Raises
    ------
    ParameterError
        Naming the value.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"`backend` must be 'auto', 'python' or 'compiled', got {backend!r}")
    return backend


def compiled_backend(
    scene: Scene,
    solver: str | LCPSolver,
    backend: str,
    theta: float | None = None,
    fallback: str | LCPSolver | None = None,
) -> ModuleType | None:
    """The :mod:`nsdyn.compiled` package if ``backend`` runs ``scene`` with ``solver`` (and its
    ``fallback``) on the kernels, ``None`` for the reference path.

    Parameters
    ----------
    scene : Scene
    solver : str or LCPSolver
    backend : {"auto", "python", "compiled"}
        ``"auto"``: the kernels where they run the scene (what they do not do,
        :func:`nsdyn.compiled.explain` names), else the reference path, with a
        :class:`~nsdyn.compiled.CompiledFallbackWarning` where a part of the scene
        has no compiled form;
        ``"compiled"``: the kernels or an error; ``"python"``: the reference path.
    theta : float, optional
        The midpoint rule's ``theta`` (the kernels run only the midpoint, 0.5).
    fallback : str or LCPSolver, optional
        The solver of a step the first one fails (a plain run's ``fallback``): the
        kernels run only where both solvers have a compiled form.

    Raises
    ------
    ParameterError
        For an unknown ``backend``, or ``"compiled"`` where the kernels do not run
        the scene with the solver or numba is missing (naming why).
    """
    check_backend(backend)
    if backend == "python":
        return None
    try:
        from nsdyn import compiled
    except ImportError:  # numba missing: the reference path only
        compiled = None
    # a run that falls back (auto) warns, naming the parts of the scene without a compiled form
    reasons = (
        ["numba is missing"]
        if compiled is None
        else compiled.explain(scene, solver, fallback=fallback, theta=theta, warn=backend == "auto")
    )
    if not reasons:
        return compiled
    if backend == "compiled":
        with_fallback = "" if fallback is None else f" and fallback {fallback!r}"
        raise ParameterError(
            f"the compiled backend (--backend compiled) does not support scene {scene.name!r} "
            f"with solver {solver!r}{with_fallback}: {'; '.join(reasons)}"
        )
    return None
