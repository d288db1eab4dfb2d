"""The solver interface shared by every contact solver.

A solver solves the linear complementarity problem LCP(M, q):

.. math::

    z \\ge 0, \\qquad w = M z + q \\ge 0, \\qquad z^\\top w = 0 .

Every solver is a small object with

- a class attribute ``name`` (the registry name) and ``Options`` (a frozen
  dataclass of its documented options, with their defaults);
- ``solve(M, q, z0=None) -> LCPResult``, the standard-form entry point;
- ``solve_contact(problem, impulse0=None) -> ContactSolution``, the entry point of the
  time-stepper. The default assembles the standard-form LCP of the contact
  problem (Glocker & Studer 2005) and maps its solution back; a solver that
  works in the contact form directly (projected Gauss-Seidel, the QP
  reformulation) overrides it.

A solver checks its own answer (:func:`lcp_residual`) before it reports
:attr:`Status.SOLVED`, and a NaN or an infinity anywhere is never a solution.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from nsdyn.checks import real_array
from nsdyn.errors import ParameterError

from . import kernels
from .kernels import Code

if TYPE_CHECKING:  # pragma: no cover
    from nsdyn.contact_problem import ContactProblem, ContactSolution

__all__ = [
    "Status",
    "LCPResult",
    "LCPBatchResult",
    "alternatives",
    "LCPSolver",
    "lcp_residual",
    "lcp_scales",
    "scale_lcp",
    "rescale",
    "check_lcp",
    "finalize",
    "finalize_contact",
    "refine_on_support",
    "refine_contact",
    "warm_impulses",
]


class Status(enum.Enum):
    """Outcome of one solve. Each member carries the message shown to users."""

    SOLVED = "solved"
    MAX_ITERATIONS = "iteration cap reached before the tolerance was met"
    RAY_TERMINATION = "terminated on a secondary ray: no solution found"
    INFEASIBLE = "the problem has no solution (infeasible)"
    NUMERICAL_FAILURE = "numerical failure (NaN, inf or singular pivot)"
    NOT_CONVERGED = "the method stopped without meeting the tolerance"
    TOO_LARGE = "the problem is too large for this solver"
    BACKEND_ERROR = "the backend raised an error"
    UNSUPPORTED = "the problem is outside the class this solver handles"

    @property
    def ok(self) -> bool:
        """True only for :attr:`SOLVED`."""
        return self is Status.SOLVED

    @property
    def code(self) -> int:
        """The integer code of the compiled functions (:class:`~nsdyn.solvers.kernels.Code`)."""
        return int(Code[self.name])

    @classmethod
    def from_code(cls, code: int) -> Status:
        """The member of a compiled function's status code."""
        return _STATUS_OF_CODE[int(code)]


_STATUS_OF_CODE = {int(c): Status[c.name] for c in Code if c.name in Status.__members__}
#: The empty warm start. Writable like every array handed to the compiled solvers: numba compiles
#: a function again for a read-only argument, and a later call with a writable one may then run
#: either version, whichever this process loaded first, and they can round differently.
_EMPTY = np.empty(0)


@dataclasses.dataclass(frozen=True)
class LCPResult:
    """The result of one LCP solve, the same type for every solver.

    Attributes
    ----------
    z : ndarray, shape (n,)
        The solution candidate (the last iterate when not solved; zero, and
        ``w = q``, where that iterate is not finite, as the message says: a
        result never holds a NaN or an infinity).
    w : ndarray, shape (n,)
        ``M z + q``.
    status : Status
        Solved or why not.
    iterations : int
        Pivots, sweeps or Newton steps, as the solver counts them.
    residual : float
        :func:`lcp_residual` of ``z``: ``||min(z', w')||_inf`` of the problem
        scaled to order one (dimensionless, the same for LCP(a M, b q) at
        ``z b / a``); ``inf`` if ``z`` is not finite.
    time_s : float
        Wall time of the call [s]; the first call of a solver in a process
        includes the compilation of its kernel (numba) or the import of its
        backend (``nsdyn lcp`` times a second call).
    solver : str
        Registry name of the solver.
    message : str
        Extra detail from the solver or its backend.
    """

    z: np.ndarray
    w: np.ndarray
    status: Status
    iterations: int
    residual: float
    time_s: float
    solver: str
    message: str = ""

    @property
    def ok(self) -> bool:
        """True when the status is :attr:`Status.SOLVED`."""
        return self.status.ok

    def describe(self) -> str:
        """One line for error messages: status, iterations, residual."""
        extra = f" ({self.message})" if self.message else ""
        return (
            f"solver {self.solver!r}: {self.status.value}{extra}; "
            f"{self.iterations} iterations, residual {self.residual:.3g}"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary with the keys of ``nsdyn lcp --json``."""
        return {
            "solver": self.solver,
            "status": self.status.name.lower(),
            "z": [float(v) for v in self.z],
            "w": [float(v) for v in self.w],
            "residual": float(self.residual),
            "iterations": int(self.iterations),
            "time_s": float(self.time_s),
        }


@dataclasses.dataclass(frozen=True)
class LCPBatchResult:
    """The results of ``k`` LCPs of one size solved in one call (:meth:`LCPSolver.solve_batch`).

    Attributes
    ----------
    z : ndarray, shape (k, n)
        The solution candidates, one row per problem.
    w : ndarray, shape (k, n)
        ``M[i] z[i] + q[i]``.
    codes : ndarray of int, shape (k,)
        The status codes (:class:`~nsdyn.solvers.kernels.Code`); :attr:`statuses` as members.
    iterations : ndarray of int, shape (k,)
    residuals : ndarray, shape (k,)
        :func:`lcp_residual` of each row of ``z`` (dimensionless).
    messages : tuple of str, length k
    time_s : float
        Wall time of the whole batch [s].
    solver : str
        Registry name of the solver.
    """

    z: np.ndarray
    w: np.ndarray
    codes: np.ndarray
    iterations: np.ndarray
    residuals: np.ndarray
    messages: tuple[str, ...]
    time_s: float
    solver: str

    def __len__(self) -> int:
        return int(self.codes.shape[0])

    @property
    def statuses(self) -> tuple[Status, ...]:
        """The :class:`Status` of each problem."""
        return tuple(_STATUS_OF_CODE[int(c)] for c in self.codes)

    @property
    def ok(self) -> np.ndarray:
        """Boolean array, shape (k,): which problems are solved."""
        return self.codes == int(Code.SOLVED)

    def result(self, i: int) -> LCPResult:
        """The :class:`LCPResult` of problem ``i`` (``time_s`` is the batch's average per problem)."""
        return LCPResult(
            z=self.z[i],
            w=self.w[i],
            status=_STATUS_OF_CODE[int(self.codes[i])],
            iterations=int(self.iterations[i]),
            residual=float(self.residuals[i]),
            time_s=self.time_s / max(len(self), 1),
            solver=self.solver,
            message=self.messages[i],
        )


def alternatives(name: str) -> str:
    """A sentence naming the available solvers other than ``name``, for a refusal's message."""
    from . import available

    others = [n for n in available() if n != name]
    hint = "; 'auto' picks by size" if "auto" in others else ""
    return f"other solvers: {', '.join(others)}{hint}"


def lcp_scale(M: np.ndarray, q: np.ndarray) -> float:
    """``max(1, ||q||_inf)``: the scale of an absolute-or-relative check on ``z`` and ``w``.

    Not the scale of :func:`lcp_residual` (which is relative to the data in
    both ``M`` and ``q``); kept for checks that want an absolute tolerance on
    order-one data, as the tests do.
    """
    return max(1.0, float(np.max(np.abs(q))) if q.size else 1.0)


def lcp_scales(M: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    """The scales of LCP(M, q): the powers of two nearest to :math:`\\max_{ij} |M_{ij}|` and
    :math:`\\|q\\|_\\infty` (1 where ``M`` or ``q`` is zero).

    Powers of two, as in :meth:`ContactProblem.scales`, so that scaling by them
    adds no rounding error: the scaled problem is the problem in other units,
    and mapping an answer back and forth gives the same digits.
    """
    M, q = _arrays(M, q)
    return kernels.lcp_scales(M, q)


def rescale(x: np.ndarray, num: float, den: float) -> np.ndarray:
    """``x * num / den`` without intermediate overflow or underflow.

    The ratio of two scales can leave the double range (1e-300 / 1e300) while
    ``x * num / den`` does not: the mantissas are divided, the binary exponents
    are applied last and exactly; for powers of two (the scales of
    :func:`lcp_scales`) the result is exact. A result beyond the double range
    is an infinity (or a zero, or a subnormal), not an error.
    """
    x = np.ascontiguousarray(x, dtype=float)
    return kernels.rescale(x.ravel(), float(num), float(den), np.empty(x.size)).reshape(x.shape)


def scale_lcp(M: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """LCP(M, q) scaled to order one: ``(M / s_M, q / s_q, s_M, s_q)`` (:func:`lcp_scales`).

    ``z`` solves LCP(M, q) exactly when ``z' = z s_M / s_q`` solves
    LCP(M / s_M, q / s_q), and then ``w = s_q w'``. The largest entries of the
    scaled data are in :math:`[2^{-1/2}, 2^{1/2})` (or zero), so a solver's
    tolerances and pivot thresholds, applied to them, are relative:
    LCP(a M, b q) becomes the very same scaled problem as LCP(M, q) when ``a``
    and ``b`` are powers of two, and the same up to the rounding of ``a M``,
    ``b q`` and a factor in [1/2, 2] on each otherwise.
    """
    M, q = _arrays(M, q)
    return kernels.scale_lcp(M, q)


def _arrays(M, q, z=None):
    M = np.ascontiguousarray(M, dtype=float)
    q = np.ascontiguousarray(q, dtype=float)
    if z is None:
        return M, q
    return M, q, np.ascontiguousarray(z, dtype=float)


def lcp_residual(M: np.ndarray, q: np.ndarray, z: np.ndarray) -> float:
    """Complementarity residual of a candidate ``z`` of LCP(M, q), relative to the data.

    The natural-map residual of the problem scaled to order one
    (:func:`scale_lcp`):

    .. math::

        r = \\| \\min(z', M' z' + q') \\|_\\infty, \\qquad
        M' = M / s_M,\\; q' = q / s_q,\\; z' = z\\, s_M / s_q ,

    with :math:`s_M` and :math:`s_q` the powers of two nearest to
    :math:`\\max_{ij} |M_{ij}|` and :math:`\\|q\\|_\\infty` (1 where ``M`` or
    ``q`` is zero), and at least the same measure with each row in its own
    units (:func:`nsdyn.solvers.kernels.row_residual`: a row scaled by 1e-300
    next to rows of order one is still checked). It is zero exactly at solutions and measures, in one
    dimensionless number, the violation of :math:`z \\ge 0`, :math:`w \\ge 0`
    and :math:`z^\\top w = 0`. It is scale-invariant: LCP(a M, b q) at
    ``z b / a`` has the residual of LCP(M, q) at ``z``, exactly when ``a`` and
    ``b`` are powers of two and within a factor 4 otherwise, so a tolerance
    means the same on a problem of any magnitude, and a tiny problem is not
    "solved" by ``z = 0`` because its ``q`` is below the tolerance.

    Parameters
    ----------
    M : ndarray, shape (n, n)
    q : ndarray, shape (n,)
    z : ndarray, shape (n,)

    Returns
    -------
    float
        The residual; ``inf`` if ``z`` or ``w`` (scaled) has a NaN or an infinity.
    """
    M, q, z = _arrays(M, q, z)
    return float(kernels.lcp_residual(M, q, z))


def refine_on_support(M: np.ndarray, q: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Re-solve LCP(M, q) exactly on the support that a candidate ``z`` suggests.

    With :math:`S = \\{i : z'_i > w'_i\\}` (``z`` and ``w`` in the units of
    :func:`scale_lcp`), solve :math:`M_{SS} z_S = -q_S` and set the rest of
    ``z`` to zero (a singular block, as redundant contacts give, is solved in
    the least-squares sense, by the solution nearest to ``z_S``). The refined
    point replaces the candidate if its :func:`lcp_residual` is not larger;
    then the support it suggests is solved again, up to 8 more times, while
    it changes and the residual strictly decreases (the primal-dual
    active-set iteration: a candidate far from converged on a degenerate row,
    as an interior-point answer can be, has its support corrected by the
    signs of the first solve). It removes the round-off of a long pivot
    sequence and the interior-point blur of a QP backend.
    (:func:`nsdyn.solvers.kernels.refine`.)

    Parameters
    ----------
    M : ndarray, shape (n, n)
    q : ndarray, shape (n,)
    z : ndarray, shape (n,)

    Returns
    -------
    ndarray, shape (n,)
        The best point, ``z`` itself if no support solve improved on it.
    """
    Ma, qa, za = _arrays(M, q, z)
    out, improved = kernels.refine(Ma, qa, za)
    return out if improved else z


def refine_contact(problem: ContactProblem, impulse: np.ndarray) -> np.ndarray:
    """:func:`refine_on_support` for a contact problem, through its standard form.

    Maps the impulses [N s] to the unknowns of :meth:`ContactProblem.to_lcp`,
    refines them there, maps them back (which also recomputes the eliminated
    bilateral impulses), and returns the refined impulses if their
    :meth:`ContactProblem.residual` is not larger (else ``impulse``).
    (:func:`nsdyn.solvers.kernels.refine_contact`.)

    Parameters
    ----------
    problem : ContactProblem
    impulse : ndarray, shape (m,)

    Returns
    -------
    ndarray, shape (m,)
    """
    impulse = np.ascontiguousarray(impulse, dtype=float)
    return kernels.refine_contact(*problem.arrays(), impulse)


def check_lcp(M: Any, q: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert the data of an LCP.

    Raises
    ------
    ParameterError
        If ``M`` is not square, ``q`` does not match it, or either holds a
        NaN or an infinity.
    """
    M, q = _lcp_shapes(M, q)
    if not np.all(np.isfinite(M)):
        raise ParameterError("`M` holds a NaN or an infinity")
    if not np.all(np.isfinite(q)):
        raise ParameterError("`q` holds a NaN or an infinity")
    return M, q


def _real_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a C-contiguous, writable float array (a copy only where it is neither: see
    :data:`_EMPTY`); a ParameterError naming ``name`` if it holds anything but real numbers (a
    string, an object, a complex number)."""
    array = real_array(value, copy=False)
    if array is None:
        raise ParameterError(f"`{name}` must be an array of real numbers, got {value!r}")
    return np.require(array, requirements=("C", "W"))


def warm_impulses(impulse0: Any, problem: ContactProblem) -> np.ndarray | None:
    """A contact warm start checked: None, or ``impulse0`` as a float array of shape
    ``(problem.size,)`` [N s] with finite entries.

    Raises
    ------
    ParameterError
        Naming ``impulse0``, for anything else (a wrong length, a NaN, a string).
    """
    if impulse0 is None:
        return None
    warm = _real_array("impulse0", impulse0)
    if warm.shape != (problem.size,):
        raise ParameterError(
            f"`impulse0` must have shape ({problem.size},), one impulse [N s] per row of the contact "
            f"problem, got shape {warm.shape}"
        )
    if not np.all(np.isfinite(warm)):
        raise ParameterError(f"`impulse0` holds a non-finite value: {warm}")
    return warm


def _lcp_shapes(M: Any, q: Any) -> tuple[np.ndarray, np.ndarray]:
    """``M``, ``q`` as C-contiguous float arrays of shapes (n, n) and (n,) (ParameterError if not)."""
    M = _real_array("M", M)
    q = _real_array("q", q)
    if q.ndim != 1:
        raise ParameterError(f"`q` must be a vector, got an array of shape {q.shape}")
    n = q.shape[0]
    if M.shape != (n, n):
        raise ParameterError(f"`M` has shape {M.shape}; `q` has length {n}, so M must be ({n}, {n})")
    return M, q


def _warm_start(z0: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``z0`` as a float array of ``shape``, or an empty one for None (ParameterError if misshapen)."""
    if z0 is None:
        return _EMPTY
    z0 = _real_array("z0", z0)
    if z0.shape != shape:
        raise ParameterError(f"`z0` has shape {z0.shape}; it must be {shape} (or None)")
    return z0


def _bad_data_error(aux: int) -> ParameterError:
    from nsdyn.contact_step import BAD_M

    return ParameterError(f"`{'M' if aux == BAD_M else 'q'}` holds a NaN or an infinity")


def finalize(
    name: str,
    M: np.ndarray,
    q: np.ndarray,
    z: np.ndarray,
    status: Status,
    iterations: int,
    t_start: float,
    tol: float,
    message: str = "",
) -> LCPResult:
    """Build the :class:`LCPResult` after checking the answer.

    A solver hands in what it believes (``status``); this function computes the
    residual itself (:func:`lcp_residual`, relative to the data) and downgrades a
    claimed :attr:`Status.SOLVED` when the residual is not finite or exceeds
    ``tol`` (:func:`nsdyn.solvers.kernels.finalize_lcp`). So no solver can report
    a NaN or an unchecked answer as solved, nor an answer that overflows the
    double range.
    """
    M, q, z = _arrays(M, q, z)
    code, residual, w, flag = kernels.finalize_lcp(M, q, z, status.code, float(tol))
    return _result(name, z, w, q, code, iterations, residual, flag, tol, t_start, message)


def _flag_message(message: str, flag: int, residual: float, tol: float) -> str:
    """``message`` with the reason :func:`~nsdyn.solvers.kernels.finalize_lcp` refused a claim."""
    if flag == kernels.FLAG_OVERFLOW:
        return (message + "; " if message else "") + "the solution overflows float64"
    if flag == kernels.FLAG_RESIDUAL:
        return (message + "; " if message else "") + (
            f"claimed solution has residual {residual:.3g} > tol {tol:.3g}"
        )
    return message


def _compiled():
    """:mod:`nsdyn.contact_step` (imported on first use: it imports the solvers' kernels)."""
    global _CONTACT_STEP
    if _CONTACT_STEP is None:
        from nsdyn import contact_step

        _CONTACT_STEP = contact_step
    return _CONTACT_STEP


_CONTACT_STEP = None
_BAD_DATA = int(Code.BAD_DATA)


def _finite_answer(z, w, q, message: str) -> tuple[np.ndarray, np.ndarray, str]:
    """``(z, w, message)``, with a last iterate that is not finite reported as ``z = 0``,
    ``w = q`` (and said in the message). Only a failure has one (``finalize_lcp`` refuses a
    claim that is not finite): no NaN or infinity is handed on; the residual stays the
    iterate's (inf)."""
    if np.isfinite(z).all() and np.isfinite(w).all():
        return z, w, message
    message = (message + "; " if message else "") + kernels.NOT_FINITE
    return np.zeros(z.shape), np.array(q, dtype=float), message


def _result(name, z, w, q, code, iterations, residual, flag, tol, t_start, message) -> LCPResult:
    if flag != kernels.FLAG_NONE:
        message = _flag_message(message, flag, residual, tol)
    z, w, message = _finite_answer(z, w, q, message)
    # the fields set directly: a frozen dataclass's __init__ costs one object.__setattr__ per
    # field, a third of a small solve's time from Python
    result = object.__new__(LCPResult)
    object.__setattr__(
        result,
        "__dict__",
        {
            "z": z,
            "w": w,
            "status": _STATUS_OF_CODE[int(code)],
            "iterations": int(iterations),
            "residual": float(residual),
            "time_s": time.perf_counter() - t_start,
            "solver": name,
            "message": message,
        },
    )
    return result


def finalize_contact(
    name: str,
    problem: ContactProblem,
    impulse: np.ndarray,
    status: Status,
    iterations: int,
    tol: float,
    message: str = "",
    residual: float | None = None,
) -> ContactSolution:
    """Build the :class:`~nsdyn.contact_problem.ContactSolution` after checking the answer.

    The contact-form counterpart of :func:`finalize`: the residual is
    :meth:`ContactProblem.residual` of ``impulse`` (dimensionless), computed
    here, and a claimed :attr:`Status.SOLVED` is downgraded when it is not
    finite (:attr:`Status.NUMERICAL_FAILURE`) or exceeds ``tol``
    (:attr:`Status.NOT_CONVERGED`).

    Parameters
    ----------
    name : str
        Registry name of the solver.
    problem : ContactProblem
    impulse : ndarray, shape (m,)
        Candidate impulses [N s].
    status : Status
        What the solver believes.
    iterations : int
    tol : float
        Accepted residual (dimensionless).
    message : str
    residual : float, optional
        :meth:`ContactProblem.residual` of ``impulse`` if the caller has it
        already (it is computed here otherwise).
    """
    from nsdyn.contact_problem import ContactSolution

    impulse = np.ascontiguousarray(impulse, dtype=float)
    if residual is None:
        residual = problem.residual(impulse)
    if status is Status.SOLVED:
        if not np.isfinite(residual):
            status = Status.NUMERICAL_FAILURE
        elif residual > tol:
            status = Status.NOT_CONVERGED
            message = (message + "; " if message else "") + (
                f"claimed solution has contact residual {residual:.3g} > tol {tol:.3g}"
            )
    return ContactSolution.made(impulse, status, int(iterations), float(residual), name, message)


class LCPSolver:
    """Base class of the contact solvers.

    Subclasses set ``name``, ``Options`` (a frozen dataclass whose fields are
    the solver's options, each with its documented default) and implement
    ``_solve(M, q, z0)``, returning ``(z, status, iterations, message)``.
    The public :meth:`solve` does the bookkeeping (validation, scaling,
    timing, residual check) so that every solver reports in the same way:
    ``_solve`` receives the problem scaled to order one (:func:`scale_lcp`:
    the largest entries of ``M`` and of ``q`` in :math:`[2^{-1/2}, 2^{1/2})`,
    or zero), and its ``z`` is mapped back, exactly.

    Parameters
    ----------
    **options
        Values for fields of ``Options``. An unknown name is an error.
    """

    name: ClassVar[str] = "base"
    #: What the solver needs to be usable (shown by ``nsdyn solvers``).
    requires: ClassVar[str] = ""
    #: The matrix classes on which the method is exact, i.e. provably returns a
    #: solution of every solvable LCP(M, q) of the class (within its iteration
    #: cap). Tests check each solver against what it declares. Names:
    #: ``"any"`` (every solvable LCP, size limits aside), ``"P"`` (P-matrices),
    #: ``"symmetric-pd"``, ``"symmetric-psd"``, ``"monotone"`` (positive
    #: semidefinite symmetric part), ``"copositive-plus"``.
    exact_for: ClassVar[frozenset[str]] = frozenset()

    @dataclasses.dataclass(frozen=True)
    class Options:
        """No options."""

        tol: float = 1e-10

    def __init__(self, **options: Any):
        fields = {f.name for f in dataclasses.fields(self.Options)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise ParameterError(
                f"unknown option(s) {unknown} for solver {self.name!r}; its options are {sorted(fields)}"
            )
        self.options = self.Options(**options)
        self._validate_options()

    def _validate_options(self) -> None:
        # each option's declared type (the Options field's annotation: float, int, bool, str,
        # with "| None" where None is allowed); an option of another annotation is the solver's
        for f in dataclasses.fields(self.options):
            value = getattr(self.options, f.name)
            declared = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
            kinds = {k.strip() for k in declared.split("|")}
            if value is None and "None" in kinds:
                continue
            if "bool" in kinds:
                ok, expected = isinstance(value, (bool, np.bool_)), "true or false"
            elif "int" in kinds:
                ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                expected = "an integer"
            elif "float" in kinds:
                ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
                ok = ok and bool(np.isfinite(value))
                expected = "a finite number"
            elif "str" in kinds:
                ok, expected = isinstance(value, str), "a name"
            else:
                continue
            if not ok:
                expected += " or None" if "None" in kinds else ""
                raise ParameterError(
                    f"option `{f.name}` of solver {self.name!r} must be {expected}, got {value!r}"
                )
        tol = getattr(self.options, "tol", None)
        if tol is not None and not tol > 0:
            raise ParameterError(f"option `tol` of solver {self.name!r} must be > 0, got {tol}")
        max_iter = getattr(self.options, "max_iter", None)
        if max_iter is not None and not max_iter >= 1:
            raise ParameterError(f"option `max_iter` of solver {self.name!r} must be >= 1, got {max_iter}")

    @classmethod
    def available(cls) -> bool:
        """True if the solver's backend is installed."""
        return True

    def with_options(self, **options: Any) -> LCPSolver:
        """A copy of this solver with some options changed."""
        merged = dataclasses.asdict(self.options)
        merged.update(options)
        return type(self)(**merged)

    def solve(self, M: Any, q: Any, z0: np.ndarray | None = None) -> LCPResult:
        """Solve LCP(M, q).

        Parameters
        ----------
        M : array_like, shape (n, n)
            The LCP matrix (need not be symmetric).
        q : array_like, shape (n,)
            The LCP vector.
        z0 : ndarray, shape (n,), optional
            Warm start, for the solvers that use one.

        Returns
        -------
        LCPResult
        """
        t0 = time.perf_counter()
        form = self._lcp_form()
        if form is not None:
            # the checks of the data are the compiled function's (finiteness) and two shape tests
            M, q = _lcp_shapes(M, q)
            kind, opt = form
            code, it, aux, residual, z, w, flag = _compiled().solve_lcp_checked(
                kind, opt, M, q, _warm_start(z0, q.shape)
            )
            if code == _BAD_DATA:
                raise _bad_data_error(aux)
            message = self._message(_STATUS_OF_CODE[code], it, aux, M)
            return _result(self.name, z, w, q, code, it, residual, flag, opt[0], t0, message)
        M, q = check_lcp(M, q)
        if q.size == 0:
            return finalize(self.name, M, q, np.zeros(0), Status.SOLVED, 0, t0, self.options.tol)
        # every method sees the problem scaled to order one, so its tolerances and pivot
        # thresholds are relative and LCP(a M, b q) is solved as LCP(M, q); the solution
        # is mapped back, and checked, in the caller's units
        Ms, qs, s_m, s_q = scale_lcp(M, q)
        z0s = None if z0 is None else rescale(_warm_start(z0, q.shape), s_m, s_q)
        try:
            zs, status, iterations, message = self._solve(Ms, qs, z0s)
        except np.linalg.LinAlgError as exc:
            zs, status, iterations, message = np.full(q.shape, np.nan), Status.NUMERICAL_FAILURE, 0, str(exc)
        z = rescale(zs, s_q, s_m)
        return finalize(self.name, M, q, z, status, iterations, t0, self.options.tol, message)

    def solve_batch(self, M: Any, q: Any, z0: Any = None) -> LCPBatchResult:
        """Solve ``k`` LCPs of one size in one call.

        The solvers with a compiled form solve the whole batch in compiled code
        (:func:`nsdyn.contact_step.solve_lcp_batch`: no Python between the
        problems); the others call :meth:`solve` on each. Each answer is the
        one :meth:`solve` gives on that problem, checked in the same way.

        Parameters
        ----------
        M : array_like, shape (k, n, n)
            The LCP matrices.
        q : array_like, shape (k, n)
            The LCP vectors.
        z0 : array_like, shape (k, n), optional
            Warm starts, for the solvers that use one.

        Returns
        -------
        LCPBatchResult

        Raises
        ------
        ParameterError
            If the shapes do not match, or a problem's data hold a NaN or an
            infinity (the message names the problem); nothing is solved then.
        """
        t0 = time.perf_counter()
        M = _real_array("M", M)
        q = _real_array("q", q)
        if q.ndim != 2:
            raise ParameterError(f"`q` must have shape (k, n), got an array of shape {q.shape}")
        k, n = q.shape
        if M.shape != (k, n, n):
            raise ParameterError(
                f"`M` has shape {M.shape}; `q` has shape {q.shape}, so M must be ({k}, {n}, {n})"
            )
        starts = None if z0 is None else _warm_start(z0, q.shape)
        form = self._lcp_form()
        if form is None:
            results = []
            for i in range(k):
                try:
                    results.append(self.solve(M[i], q[i], None if starts is None else starts[i]))
                except ParameterError as exc:
                    raise ParameterError(f"problem {i} of the batch: {exc}") from None
            return LCPBatchResult(
                z=np.array([r.z for r in results]).reshape(k, n),
                w=np.array([r.w for r in results]).reshape(k, n),
                codes=np.array([r.status.code for r in results], dtype=np.int64),
                iterations=np.array([r.iterations for r in results], dtype=np.int64),
                residuals=np.array([r.residual for r in results], dtype=float),
                messages=tuple(r.message for r in results),
                time_s=time.perf_counter() - t0,
                solver=self.name,
            )
        kind, opt = form
        Z = np.zeros((k, n))
        W = np.zeros((k, n))
        codes = np.zeros(k, dtype=np.int64)
        its = np.zeros(k, dtype=np.int64)
        auxs = np.zeros(k, dtype=np.int64)
        res = np.zeros(k)
        flags = np.zeros(k, dtype=np.int64)
        if starts is None:
            starts = np.empty((0, n))
        bad = _compiled().solve_lcp_batch(kind, opt, M, q, starts, Z, W, codes, its, auxs, res, flags)
        if bad >= 0:
            raise ParameterError(f"problem {bad} of the batch: {_bad_data_error(auxs[bad])}")
        messages = []
        for i in range(k):
            message = self._message(_STATUS_OF_CODE[int(codes[i])], int(its[i]), int(auxs[i]), M[i])
            message = _flag_message(message, int(flags[i]), float(res[i]), opt[0])
            Z[i], W[i], message = _finite_answer(Z[i], W[i], q[i], message)
            messages.append(message)
        return LCPBatchResult(
            z=Z, w=W, codes=codes, iterations=its, residuals=res, messages=tuple(messages),
            time_s=time.perf_counter() - t0, solver=self.name,
        )  # fmt: skip

    def _lcp_form(self) -> tuple[int, np.ndarray] | None:
        """The compiled form :meth:`solve` runs (cached: the options of a solver are frozen)."""
        try:
            return self.__dict__["_cached_lcp_form"]
        except KeyError:
            form = self._form_unless("_solve")
            if form is not None:
                form = (int(form[0]), np.ascontiguousarray(form[1], dtype=float))
            self.__dict__["_cached_lcp_form"] = form
            return form

    def _contact_form(self) -> tuple[int, np.ndarray] | None:
        """The compiled form :meth:`solve_contact` runs (cached as :meth:`_lcp_form`)."""
        try:
            return self.__dict__["_cached_contact_form"]
        except KeyError:
            form = self._form_unless("solve", "_solve")
            if form is not None:
                form = (int(form[0]), np.ascontiguousarray(form[1], dtype=float))
            self.__dict__["_cached_contact_form"] = form
            return form

    def kernel(self) -> tuple[int, np.ndarray] | None:
        """The compiled form of the method: ``(Kind, option vector)``, or None (the default).

        A solver with a compiled form runs its arithmetic in the compiled
        functions of :mod:`nsdyn.contact_step`, from Python as in the
        generated stepping kernels; the option vector's layout is the
        solver's own (its kernel function's docstring says it), with the
        tolerance first.
        """
        return None

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """:meth:`kernel`, unless a subclass changed the method without declaring its own kernel.

        A subclass that overrides ``solve``, ``_solve`` or ``solve_contact``
        below the class that declared :meth:`kernel` runs on its own Python code.
        """
        return self._form_unless("solve", "_solve", "solve_contact")

    def _form_unless(self, *methods: str) -> tuple[int, np.ndarray] | None:
        """:meth:`kernel`, or None if a class below the one that declared it overrides ``methods``."""
        form = self.kernel()
        if form is None:
            return None
        mro = type(self).__mro__
        owner = next(k for k in mro if "kernel" in vars(k))
        for k in mro[: mro.index(owner)]:
            if any(name in vars(k) for name in methods):
                return None
        return form

    def _message(self, status: Status, iterations: int, aux: int, data) -> str:
        """The message of a compiled solve: ``aux`` is the kernel's own report, ``data`` the LCP
        matrix (standard form) or the :class:`ContactProblem` (contact form)."""
        return ""

    def _solve(
        self, M: np.ndarray, q: np.ndarray, z0: np.ndarray | None
    ) -> tuple[np.ndarray, Status, int, str]:  # pragma: no cover - abstract
        raise NotImplementedError

    def solve_contact(self, problem: ContactProblem, impulse0: np.ndarray | None = None) -> ContactSolution:
        """Solve one step's contact problem.

        ``impulse0`` (shape (m,), [N s], finite) is a warm start, such as the previous
        step's impulses; the stepper passes it to every solver (:func:`warm_impulses`
        refuses any other, naming it). The methods
        that iterate from a starting point start there (``pgs``, the Newton
        methods, mapped to the LCP unknowns), and ``auto``'s enumeration tries
        its support first, which makes a resting or steadily sliding contact
        one support solve. ``enum`` enumerates by support size here, in the
        order of the kernels' unrolled enumeration, so that the Python and the
        compiled path of a scene try the same supports. Lemke's path starts from the
        almost-complementary basis and ignores it. On a problem with several
        solutions (redundant contacts) the warm start can decide which one is
        returned; each is a solution within ``tol``.

        The default writes the problem as a standard-form LCP
        (:meth:`ContactProblem.to_lcp`), solves it with :meth:`solve` and maps
        the solution back to impulses, which :func:`finalize_contact` checks
        against the contact laws: the LCP residual and the contact residual
        measure the same laws in different units (the friction law is split
        into two rows), and an answer within ``tol`` in one can be just beyond
        it in the other.
        """
        impulse0 = warm_impulses(impulse0, problem)
        form = self._contact_form()
        if form is not None:
            return self._solve_contact_compiled(form, problem, impulse0)
        lcp = problem.to_lcp()
        start = None if impulse0 is None else lcp.unknowns(impulse0)
        result = self.solve(lcp.M, lcp.q, start)
        sol = lcp.solution(result)
        return finalize_contact(
            self.name,
            problem,
            sol.impulse,
            sol.status,
            sol.iterations,
            self.options.tol,
            sol.message,
            residual=sol.residual,
        )

    def _solve_contact_compiled(self, form, problem: ContactProblem, impulse0) -> ContactSolution:
        step = _compiled()
        kind, opt = form
        warm = _EMPTY if impulse0 is None else impulse0
        imp = np.zeros(problem.size)
        code, it, aux, residual = step.solve_contact(kind, opt, *problem.arrays(), warm, imp)
        if code >= _BAD_DATA:
            problem.raise_for(code)
        status = _STATUS_OF_CODE[code]
        message = self._message(status, it, aux, problem)
        if status is Status.NOT_CONVERGED and np.isfinite(residual) and residual > opt[0]:
            message = (message + "; " if message else "") + (
                f"contact residual {residual:.3g} > tol {opt[0]:.3g}"
            )
        return step.ContactSolution.made(imp, status, it, residual, self.name, message)

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in dataclasses.asdict(self.options).items())
        return f"{type(self).__name__}({opts})"
