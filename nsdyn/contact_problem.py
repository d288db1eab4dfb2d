"""The contact problem of one time step, and its standard-form LCP.

With the active contacts' normal directions ``W_N`` and tangent directions
``W_T`` (columns), the post-step contact velocities are affine in the impulses
:math:`\\Lambda = (\\Lambda_N, \\Lambda_T)` [N s]:

.. math::

    \\xi = G \\Lambda + c, \\qquad G = W^\\top M^{-1} W, \\qquad
    c = (1 + \\varepsilon)\\, W^\\top u_A + W^\\top M^{-1} h \\, \\Delta t ,

where :math:`\\xi = \\gamma_E + \\varepsilon \\gamma_A` [m/s]. The laws are, per
normal row, :math:`\\Lambda_N \\ge 0 \\perp \\xi_N \\ge 0` (unilateral) or
:math:`\\xi_N = 0` (bilateral); per tangent row,
:math:`-\\xi_T \\in N_{[-\\beta, \\beta]}(\\Lambda_T)` with the bound
:math:`\\beta = \\mu \\Lambda_N` (or :math:`\\mu |\\Lambda_N|` on a bilateral
contact, or :math:`\\mu N(t) \\Delta t` when the normal force is given).

Standard form (Glocker & Studer 2005)
-------------------------------------
Split the friction law with :math:`\\Lambda_R = \\beta + \\Lambda_T \\ge 0`,
:math:`\\Lambda_L = \\beta - \\Lambda_T \\ge 0`, :math:`\\xi_T = \\xi_R - \\xi_L`.
With :math:`\\beta = E \\Lambda_N + \\beta_0` (``E`` holds :math:`\\mu` or
:math:`s\\mu` for a bilateral contact whose normal impulse has sign ``s``):

.. math::

    \\begin{pmatrix} \\xi_N \\\\ \\xi_R \\\\ \\Lambda_L \\end{pmatrix} =
    \\begin{pmatrix}
      G_{NN} - G_{NT} E & G_{NT} & 0 \\\\
      G_{TN} - G_{TT} E & G_{TT} & I \\\\
      2E & -I & 0
    \\end{pmatrix}
    \\begin{pmatrix} \\Lambda_N \\\\ \\Lambda_R \\\\ \\xi_L \\end{pmatrix} +
    \\begin{pmatrix} c_N - G_{NT}\\beta_0 \\\\ c_T - G_{TT}\\beta_0 \\\\ 2\\beta_0 \\end{pmatrix}

Bilateral rows are equalities with free impulses; they are eliminated by a
Schur complement, which leaves a standard LCP in the remaining unknowns.
Everything is made dimensionless first: velocities by ``v_ref``, impulses by
``v_ref / G_ref``, so solver tolerances mean the same on a micro-robot and on a
car.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from nsdyn.checks import real_array
from nsdyn.errors import ParameterError
from nsdyn.solvers import kernels
from nsdyn.solvers.kernels import Code

if TYPE_CHECKING:  # pragma: no cover
    from nsdyn.solvers.base import LCPResult, Status

__all__ = ["ContactProblem", "ContactLCP", "ContactSolution"]


@dataclasses.dataclass(frozen=True)
class ContactSolution:
    """Impulses of one step's contact problem, with how they were obtained.

    Attributes
    ----------
    impulse : ndarray, shape (m,)
        :math:`(\\Lambda_N, \\Lambda_T)` [N s] in the row order of the problem
        (zero where a failed solver's last impulses are not finite, as the
        message says: never a NaN or an infinity).
    status : Status
    iterations : int
    residual : float
        :meth:`ContactProblem.residual` of ``impulse`` (dimensionless).
    solver : str
    message : str
    """

    impulse: np.ndarray
    status: Status
    iterations: int
    residual: float
    solver: str
    message: str = ""

    @property
    def ok(self) -> bool:
        """True if solved."""
        return self.status.ok

    @classmethod
    def made(
        cls, impulse: np.ndarray, status: Status, iterations: int, residual: float, solver: str, message: str
    ) -> ContactSolution:
        """The solution with these fields, made without the frozen ``__init__`` (one
        ``object.__setattr__`` per field, a sixth of a small solve's time from Python);
        the arguments are taken as they are (the callers' types are the fields'), but
        impulses that are not finite (a failure's: every solver's answer is checked) are
        zeros, and the message says so."""
        if not np.isfinite(impulse).all():
            impulse = np.zeros(impulse.shape)
            message = (message + "; " if message else "") + kernels.NOT_FINITE
        result = object.__new__(cls)
        object.__setattr__(
            result,
            "__dict__",
            {
                "impulse": impulse,
                "status": status,
                "iterations": iterations,
                "residual": residual,
                "solver": solver,
                "message": message,
            },
        )
        return result

    def describe(self) -> str:
        """One line for error messages."""
        extra = f" ({self.message})" if self.message else ""
        return (
            f"solver {self.solver!r}: {self.status.value}{extra}; "
            f"{self.iterations} iterations, residual {self.residual:.3g}"
        )


def _float_array(name: str, value) -> np.ndarray:
    """``value`` as a float array; a ParameterError naming ``name`` if it holds no real numbers."""
    array = real_array(value)
    if array is None:
        raise ParameterError(f"`{name}` must be an array of real numbers, got {value!r}")
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class ContactProblem:
    """One step's contact problem in contact form.

    Rows are the ``n_normal`` normal rows of the active contacts, then the
    ``n_tangent`` tangent rows of the active frictional ones.

    Attributes
    ----------
    G : ndarray, shape (m, m)
        Delassus matrix :math:`W^\\top M^{-1} W` [1/kg].
    c : ndarray, shape (m,)
        Free contact velocities [m/s] (see the module docstring).
    n_normal : int
    bilateral : ndarray of bool, shape (n_normal,)
    mu : ndarray, shape (n_tangent,)
        Friction coefficients.
    normal_of : ndarray of int, shape (n_tangent,)
        The normal row whose impulse bounds each tangent row, or -1 where
        the bound is given (``bound``).
    bound : ndarray, shape (n_tangent,)
        Given friction bound :math:`\\mu N(t) \\Delta t` [N s] where ``normal_of`` is -1.
    sign : ndarray, shape (n_tangent,)
        Expected sign of the normal impulse of a bilateral frictional contact
        (+1 elsewhere); the bound is :math:`\\mu\\, s\\, \\Lambda_N`.
    names : tuple of str
        Contact name of each row (for messages).
    """

    G: np.ndarray
    c: np.ndarray
    n_normal: int
    bilateral: np.ndarray
    mu: np.ndarray
    normal_of: np.ndarray
    bound: np.ndarray
    sign: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self):
        # the dtypes of the compiled functions, once (they are compiled for these types)
        for field, dtype in (
            ("G", np.float64),
            ("c", np.float64),
            ("bilateral", np.bool_),
            ("mu", np.float64),
            ("normal_of", np.int64),
            ("bound", np.float64),
            ("sign", np.float64),
        ):
            value = getattr(self, field)
            if not (isinstance(value, np.ndarray) and value.dtype == dtype and value.flags.c_contiguous):
                object.__setattr__(self, field, np.ascontiguousarray(value, dtype=dtype))
        object.__setattr__(self, "n_normal", int(self.n_normal))

    def arrays(self) -> tuple:
        """``(G, c, n_normal, bilateral, mu, normal_of, bound, sign)``: the arguments of the
        compiled functions of :mod:`nsdyn.solvers.kernels`."""
        return self.G, self.c, self.n_normal, self.bilateral, self.mu, self.normal_of, self.bound, self.sign

    def raise_for(self, code: int) -> None:
        """Raise the error of a compiled function's ``BAD_DATA`` or ``SINGULAR_BILATERAL`` code."""
        if code == Code.BAD_DATA:
            # name the array that holds it (the compiled functions report only that one does)
            for name in ("G", "c", "mu", "bound"):
                if not np.all(np.isfinite(getattr(self, name))):
                    raise ParameterError(f"`{name}` of the contact problem holds a NaN or an infinity")
            raise ParameterError("`q` holds a NaN or an infinity")
        if code == Code.SINGULAR_BILATERAL:
            from nsdyn.errors import ModelError

            names = [self.names[i] for i in range(self.n_normal) if self.bilateral[i]]
            raise ModelError(
                f"the bilateral constraints {names} are redundant or inconsistent "
                "(their Delassus block is singular)"
            )

    @classmethod
    def from_arrays(
        cls,
        G,
        c,
        n_normal: int,
        *,
        bilateral=None,
        mu=None,
        normal_of=None,
        bound=None,
        sign=None,
        names=None,
    ) -> ContactProblem:
        """A contact problem from plain arrays, with defaults for what is not given.

        For tests, benchmarks and problems built by hand. Defaults: every
        normal row unilateral; tangent rows with ``mu`` 0, bounded by the normal
        row of the same index (``normal_of[t] = t``), a zero given ``bound``,
        ``sign`` +1; names ``c0, c1, ...``.

        Parameters
        ----------
        G : array_like, shape (m, m)
            Delassus matrix [1/kg].
        c : array_like, shape (m,)
            Free contact velocities [m/s].
        n_normal : int
            Number of normal rows (the first ``n_normal`` rows).
        bilateral : array_like of bool, shape (n_normal,), optional
        mu, bound, sign : array_like, shape (m - n_normal,), optional
        normal_of : array_like of int, shape (m - n_normal,), optional
        names : sequence of str, shape (m,), optional
        """
        G = _float_array("G", G)
        c = _float_array("c", c)
        if c.ndim != 1:
            raise ParameterError(f"`c` must be a vector, got an array of shape {c.shape}")
        m = c.shape[0]
        if G.shape != (m, m):
            raise ParameterError(f"`G` has shape {G.shape}; `c` has length {m}, so G must be ({m}, {m})")
        integer = isinstance(n_normal, (int, np.integer)) and not isinstance(n_normal, bool)
        if not integer or not 0 <= n_normal <= m:
            raise ParameterError(
                f"`n_normal` must be an integer in [0, {m}] (the length of `c`), got {n_normal!r}"
            )
        nt = m - n_normal
        mu = np.zeros(nt) if mu is None else _float_array("mu", mu)
        bound = np.zeros(nt) if bound is None else _float_array("bound", bound)
        sign = np.ones(nt) if sign is None else _float_array("sign", sign)
        for name, value in (("mu", mu), ("bound", bound)):
            if value.shape != (nt,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise ParameterError(
                    f"`{name}` must be {nt} finite numbers >= 0 (one per tangent row), got {value!r}"
                )
        if sign.shape != (nt,) or not np.all(np.abs(sign) == 1.0):
            raise ParameterError(f"`sign` must be {nt} values +1 or -1 (one per tangent row), got {sign!r}")
        if normal_of is None:
            normal_of = np.arange(nt, dtype=np.int64)
        else:
            raw = np.asarray(normal_of)
            if raw.shape != (nt,) or (raw.size and raw.dtype.kind not in "iu"):
                raise ParameterError(
                    f"`normal_of` must be {nt} integers (one per tangent row), got {normal_of!r}"
                )
            normal_of = raw.astype(np.int64)
            if np.any((normal_of < -1) | (normal_of >= n_normal)):
                raise ParameterError(
                    f"`normal_of` must hold normal-row indices in [0, {n_normal}) or -1, got {normal_of!r}"
                )
        if bilateral is not None:
            bilateral = np.asarray(bilateral)
            if bilateral.shape != (n_normal,) or (bilateral.size and bilateral.dtype != np.bool_):
                raise ParameterError(
                    f"`bilateral` must be {n_normal} bools (one per normal row), got {bilateral!r}"
                )
        if names is not None and len(tuple(names)) != m:
            raise ParameterError(f"`names` must give {m} names (one per row), got {names!r}")
        return cls(
            G=G,
            c=c,
            n_normal=n_normal,
            bilateral=np.zeros(n_normal, dtype=bool) if bilateral is None else np.asarray(bilateral, bool),
            mu=mu,
            normal_of=normal_of,
            bound=bound,
            sign=sign,
            names=tuple(f"c{i}" for i in range(m)) if names is None else tuple(names),
        )

    @property
    def size(self) -> int:
        """Number of rows ``m``."""
        return self.c.shape[0]

    @property
    def n_tangent(self) -> int:
        """Number of tangent rows."""
        return self.size - self.n_normal

    @property
    def frictionless(self) -> bool:
        """True if there is no tangent row."""
        return self.n_tangent == 0

    @property
    def has_bilateral(self) -> bool:
        """True if some normal row is bilateral."""
        return bool(np.any(self.bilateral))

    def scales(self) -> tuple[float, float]:
        """Reference velocity [m/s] and impulse [N s] of the problem.

        ``v_ref = max(|c|_inf, G_ref |bound|_inf)`` and ``P_ref = v_ref / G_ref``
        with ``G_ref`` the largest diagonal entry of ``G``, both rounded to
        powers of two so that scaling adds no rounding error. ``v_ref`` is 0
        only for a problem whose solution is zero.
        (:func:`nsdyn.solvers.kernels.contact_scales`.)
        """
        v_ref, p_ref, _ = kernels.contact_scales(self.G, self.c, self.n_normal, self.bound)
        return v_ref, p_ref

    def friction_bound(self, impulse: np.ndarray) -> np.ndarray:
        """The friction bound :math:`\\beta` of each tangent row for given impulses [N s]."""
        impulse = np.ascontiguousarray(impulse, dtype=float)
        return kernels.friction_bound(
            self.n_normal, self.mu, self.normal_of, self.bound, self.sign, impulse, np.empty(self.n_tangent)
        )

    def velocities(self, impulse: np.ndarray) -> np.ndarray:
        """:math:`\\xi = G \\Lambda + c` [m/s]."""
        return self.G @ impulse + self.c

    def residual(self, impulse: np.ndarray) -> float:
        """Natural-map residual of the contact laws, dimensionless.

        In the units of :meth:`scales`: ``|min(Lambda_N, xi_N)|`` on unilateral
        rows, ``|xi_N|`` on bilateral rows, and
        ``|Lambda_T - proj_[-beta, beta](Lambda_T - xi_T)|`` on tangent rows
        (with a negative bound counted as a violation). ``inf`` if not finite.
        (:func:`nsdyn.solvers.kernels.contact_residual`.)
        """
        impulse = np.ascontiguousarray(impulse, dtype=float)
        return float(kernels.contact_residual(*self.arrays(), impulse))

    def to_lcp(self) -> ContactLCP:
        """The dimensionless standard-form LCP (see the module docstring)."""
        return ContactLCP.from_problem(self)


@dataclasses.dataclass(frozen=True, eq=False)
class ContactLCP:
    """A contact problem written as a standard LCP(M, q), with the way back.

    ``M`` and ``q`` are dimensionless. :meth:`solution` maps an LCP result to
    a :class:`ContactSolution` in physical units.
    """

    M: np.ndarray
    q: np.ndarray
    problem: ContactProblem
    v_ref: float
    p_ref: float
    # map from the LCP unknowns z back to the full unknowns x = (Lambda_N, Lambda_R, xi_L):
    # x = X z + x0 (bilateral impulses come from the eliminated equalities)
    X: np.ndarray
    x0: np.ndarray

    @classmethod
    def from_problem(cls, p: ContactProblem) -> ContactLCP:
        """Assemble the standard form of a contact problem (:func:`nsdyn.solvers.kernels.to_lcp`).

        Raises
        ------
        ModelError
            If the bilateral rows are redundant or inconsistent (a singular Delassus block).
        """
        code, M, q, X, x0, v_ref, p_ref = kernels.to_lcp(*p.arrays())
        p.raise_for(code)
        return cls(M, q, p, v_ref, p_ref, X, x0)

    def warm_start(self) -> np.ndarray | None:
        """A warm start for the LCP unknowns (none yet)."""
        return None

    def unknowns(self, impulse: np.ndarray) -> np.ndarray:
        """The LCP unknowns ``z`` of given impulses [N s] (the inverse of :meth:`impulses`).

        ``z`` collects :math:`\\Lambda_N`, :math:`\\Lambda_R = \\beta + \\Lambda_T`
        and :math:`\\xi_L = \\max(0, -\\xi_T)` (dimensionless), without the rows of
        the eliminated bilateral impulses. Used to polish a solution found in
        contact form, and as a warm start.

        Returns
        -------
        ndarray, shape (len(q),)
        """
        impulse = np.ascontiguousarray(impulse, dtype=float)
        return kernels.lcp_unknowns(*self.problem.arrays(), self.v_ref, self.p_ref, impulse)

    def impulses(self, z: np.ndarray) -> np.ndarray:
        """Physical impulses :math:`(\\Lambda_N, \\Lambda_T)` [N s] from LCP unknowns ``z``."""
        p = self.problem
        z = np.ascontiguousarray(z, dtype=float)
        return kernels.impulses(
            p.n_normal, p.mu, p.normal_of, p.bound, p.sign, self.X, self.x0, self.p_ref, z, np.empty(p.size)
        )

    def solution(self, result: LCPResult) -> ContactSolution:
        """Map a solver's result on this LCP back to a :class:`ContactSolution`."""
        impulse = self.impulses(result.z)
        residual = self.problem.residual(impulse)
        return ContactSolution.made(
            impulse, result.status, result.iterations, residual, result.solver, result.message
        )
