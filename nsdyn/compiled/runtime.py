"""Helpers of the generated kernels that no Python path needs.

- :func:`pow2_bits`, :func:`pow2_pair`: the nearest power of two (and its
  reciprocal) from the bits of a float (the closed-form contact and the
  unrolled enumeration scale by them every step);
- :func:`sin_positive`: the sign of a square wave without calling ``sin``
  where it is certain, and :func:`sin_positive_steps`: for how many steps after
  this one the sign is certainly the same (a kernel evaluates a square wave
  only where it may switch);
- :func:`active_contacts` and :func:`contact_velocity`: the run-time active
  set of a kernel with many contacts (which contacts are active, the rows of
  the Delassus matrix they select, the contact problem of those rows solved by
  :func:`nsdyn.contact_step.solve_step`, and the velocity jump), as
  :meth:`MoreauMidpoint.step <nsdyn.stepping.MoreauMidpoint.step>` takes it;
  a kernel calls :func:`contact_velocity` through :func:`contact_step_c`, a
  C callback passed to it as an argument;
- :func:`solve_step_c` and :func:`step_views`: the callback of the kernels
  with turning contacts, which form each step's problem themselves (their
  gaps held as data, evaluated by loops over the contacts,
  :meth:`nsdyn.compiled.codegen._Gen._turning_contacts`) and solve it with
  :func:`nsdyn.contact_step.solve_step` through it.

Why a callback: numba links the code of every compiled function a new
function calls into that function's module and optimizes the whole again, so
a kernel that called :func:`nsdyn.contact_step.solve_step` directly would
recompile the solvers (tens of seconds per kernel). A call through an address
passed as an argument links nothing: a kernel compiles in about a second,
and numba's disk cache keeps both the kernel and the callback (the address is
an argument, not a constant of the machine code).

Everything else a kernel calls is shared with the Python path
(:mod:`nsdyn.contact_step`, :mod:`nsdyn.solvers.kernels`).
"""

from __future__ import annotations

import enum
import functools
import math

import numpy as np
from llvmlite import ir
from numba import carray, types
from numba.core.types import FunctionType, WrapperAddressProtocol
from numba.extending import intrinsic, typeof_impl

from nsdyn.contact_step import Slot, solve_step, sticking
from nsdyn.numba_cache import cached_cfunc
from nsdyn.solvers.kernels import copy_into, jit, pow2, refine_scaled

__all__ = [
    "pow2_bits",
    "pow2_pair",
    "sin_positive",
    "sin_positive_steps",
    "active_contacts",
    "contact_velocity",
    "contact_step_c",
    "layout",
    "work_sizes",
    "problem_size",
    "problem_views",
    "StepHeader",
    "step_blocks",
    "step_views",
    "solve_step_c",
    "refine_views",
    "refine_c",
    "NEGATIVE_NORMAL_FORCE",
    "Header",
]

#: Code of :func:`contact_velocity` for a given normal force below zero (the solver codes are >= 0).
NEGATIVE_NORMAL_FORCE = -1

_PI = math.pi
_INV_PI = 1.0 / math.pi


@intrinsic
def _bits(typingctx, x):
    """The IEEE bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 with the IEEE bits ``b``."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_MANT = (1 << 52) - 1
# mantissa bits of 0.7071067811865476 (1/sqrt(2)), the threshold of nsdyn.solvers.kernels.pow2
_F_SQRT2 = 0x6A09E667F3BCD


@jit
def pow2_bits(x):
    """:func:`nsdyn.solvers.kernels.pow2` read off the bits where ``x`` > 0 is normal (no library call)."""
    b = _bits(x)
    E = ((b >> 52) & 0x7FF) - 1023
    if not (x > 0.0) or E <= -1000 or E >= 1000:
        return pow2(x)
    return _from_bits((E + ((b & _MANT) >= _F_SQRT2) + 1023) << 52)


@jit
def pow2_pair(x):
    """``(pow2(x), 1 / pow2(x))`` for a finite ``x`` > 0, from the binary exponent.

    With ``x = 1.f * 2**E``, the nearest power of two is ``2**E`` or
    ``2**(E + 1)`` as the mantissa bits ``f`` are below or at least those of
    ``1/sqrt(2)``: the rule of :func:`nsdyn.solvers.kernels.pow2`, read off the
    bits (no library call); subnormal and huge ``x`` go through that function.
    """
    b = _bits(x)
    E = ((b >> 52) & 0x7FF) - 1023
    if E <= -1000 or E >= 1000:
        p = pow2(x)
        return p, 1.0 / p
    k = E + ((b & _MANT) >= _F_SQRT2)  # no branch: the mantissa is as good as random
    return _from_bits((k + 1023) << 52), _from_bits((1023 - k) << 52)


@jit
def sin_positive(x):
    """``math.sin(x) > 0.0``, without calling ``sin`` where the sign is certain.

    The argument is reduced by ``pi``; when the remainder is more than 1e-7
    from a zero crossing (the reduction error is below 1e-9 for
    ``|x| < 1e6``), the sign of ``sin`` follows from the parity of the
    quotient. Otherwise ``sin`` decides, so the answer is always that of
    ``math.sin(x) > 0.0``.
    """
    if -1e6 < x < 1e6:
        k = math.floor(x * _INV_PI)
        r = x - k * _PI
        if 1e-7 < r < _PI - 1e-7:
            return (int(k) & 1) == 0
    return math.sin(x) > 0.0


#: How far from the edges of :func:`sin_positive`'s certain zone a square wave's argument must
#: stay for :func:`sin_positive_steps` to count a step [rad]: ten times the rounding error of
#: the argument where it counts steps at all (see that function).
_STEPS_MARGIN = 1e-8


@jit
def sin_positive_steps(x, phase, step, t0):
    """How many steps after this one :func:`sin_positive` certainly gives the answer it gives
    for ``x`` (0 where that is not certain).

    ``x = w tM + phase`` is a square wave's argument at this step's midpoint ``tM`` (as
    the kernel computes it), ``step = w dt > 0`` its growth per step [rad], and the steps
    are those of one run from ``t0 >= 0`` (``t = t0 + i dt``), so that later arguments are
    larger. Where ``x`` lies in the certain zone of :func:`sin_positive` (its remainder ``r``
    more than 1e-7 from a zero crossing, and here by :data:`_STEPS_MARGIN` more), the
    arguments of the next ``floor(((pi - 1e-7 - margin) - r) / step) - 1`` steps stay in that
    zone with the same quotient, so the answer is the same bit: each is computed from
    ``t0 + i dt`` (not by adding up steps), with a rounding error below 1e-9 rad where
    ``|x|``, ``|phase|`` < 1e5 (four roundings of numbers below 3e5) and ``t0`` >= 0. Outside
    those bounds, 0: the kernel then calls :func:`sin_positive` every step, as it would anyway.
    """
    if not (t0 >= 0.0 and -1e5 < x < 1e5 and -1e5 < phase < 1e5 and step > 0.0):
        return 0
    k = math.floor(x * _INV_PI)
    r = x - k * _PI
    room = (_PI - 1e-7 - _STEPS_MARGIN) - r
    if not (r > 1e-7 + _STEPS_MARGIN and room > 0.0):
        return 0
    steps = min(room / step, 1e18)  # (an integer of int64 for a tiny step)
    return max(int(math.floor(steps)) - 1, 0)


# -- the run-time active set ------------------------------------------------------------------
# The rows of a scene's contacts are numbered as in MoreauMidpoint: row i < nc is the normal
# row of contact i, row nc + i its tangent row. A matrix whose columns are rows' vectors (the
# gap gradients w_N, w_T, or M^-1 w) is held in compressed form, one segment per row: the
# entries ptr[r] .. ptr[r + 1] - 1 of idx (coordinates) and val (coefficients).


@jit
def _row_dot(ptr, idx, val, r, x):
    """The sum of ``val[k] * x[idx[k]]`` over row ``r``'s entries, in their order."""
    s = 0.0
    for k in range(ptr[r], ptr[r + 1]):
        s += val[k] * x[idx[k]]
    return s


@jit
def active_contacts(ptr, idx, val, b, tol, bilateral, qm, act):
    """Which contacts are active at the midpoint ``qm`` [m, rad]: their number; the flags in ``act``.

    A contact is active when it is bilateral or its gap :math:`g = w_N^T q_M + b`
    [m] (normal rows of ``ptr, idx, val``; ``b``, shape (nc,)) is at most its
    activation tolerance ``tol`` [m], shape (nc,).
    """
    count = 0
    for i in range(act.shape[0]):
        a = bilateral[i] != 0 or _row_dot(ptr, idx, val, i, qm) + b[i] <= tol[i]
        act[i] = a
        count += a
    return count


@jit
def contact_velocity(
    kind, opt, kind2, opt2, act, frictional, given, bilateral,
    ptr, idx, val, mptr, midx, mval, G_all, eps, surface, mu, normal_force, dt,
    sign, pn, pt, u, uf, ue, stats, fwork, iwork, static, mu_s, stuck,
):  # fmt: skip
    """The contact part of a step with the active set ``act``: ``(code, contact)``.

    The active contacts ``a`` and the frictional ones among them ``f`` select
    the rows ``(a, nc + f)``; their Delassus block is read from ``G_all``
    (the matrix of all rows, shape (2 nc, 2 nc), flattened by rows; constant
    for gaps linear in ``q``), their right-hand
    side is :math:`c = W^T u_F + \\varepsilon\\, W^T u - (1 + \\varepsilon_T) v_s`
    (``eps``, ``surface``: shape (2 nc,), per row), and the problem is solved
    by :func:`nsdyn.contact_step.solve_step` with the last step's impulses
    ``pn``, ``pt`` [N s] as warm start. The tangent bound of a contact with a
    given normal force is ``mu * normal_force * dt`` [N s]; of the others,
    ``mu`` times the normal impulse. On success ``ue = uf + M^-1 W Lambda``
    [m/s] (columns of ``M^-1 W`` in ``mptr, midx, mval``), ``pn``, ``pt``
    hold this step's impulses (0 where inactive), ``sign`` the expected signs
    of the normal impulses (bilateral friction), and the code is 0. Otherwise
    the code is the solver's (:class:`~nsdyn.solvers.kernels.Code`), or
    :data:`NEGATIVE_NORMAL_FORCE` with the contact's index.

    Static friction (``static`` nonzero): a frictional contact that stuck in
    the last step (``stuck``, shape (nc,), 0 or 1) has the coefficient
    ``mu_s`` (shape (nc,)) in this step's bound, the others ``mu``; on success
    ``stuck`` holds the contacts that stuck in this step
    (:func:`nsdyn.contact_step.sticking`, as the Python stepper tests them), 0
    for the others.

    ``fwork`` (at least :func:`work_sizes` ``[0]`` floats) and ``iwork`` (``[1]``
    integers) hold the step's problem (the rows, their Delassus block, right-hand side,
    warm start, impulses, friction data): allocated once per run, not per step. The
    kernels pass views of their own blocks, which carry no reference count, so that
    handing them down the solver's calls costs no atomic operation either.
    """
    nc = act.shape[0]
    na = 0
    nf = 0
    for i in range(nc):
        if act[i]:
            na += 1
            if frictional[i] != 0:
                nf += 1
    m = na + nf
    # the arrays of the problem are views of the workspaces (a dozen allocations and their
    # reference counts per step cost more than a small solve)
    ints = iwork[: m + nc + nf]
    rows = ints[:m]
    pos = ints[m : m + nc]
    nof = ints[m + nc :]
    G, c, warm, imp, mu_f, bound, sign_f = problem_views(fwork, 0, m, nf)
    bil = np.empty(na, dtype=np.bool_)
    k = 0
    for i in range(nc):
        pos[i] = -1
        if act[i]:
            pos[i] = k
            rows[k] = i
            k += 1
    for i in range(nc):
        if act[i] and frictional[i] != 0:
            rows[k] = nc + i
            k += 1
    for r in range(m):
        row = rows[r]
        x = _row_dot(ptr, idx, val, row, uf)
        if eps[row] != 0.0:
            x += eps[row] * _row_dot(ptr, idx, val, row, u)
        c[r] = x - surface[row]
        imp[r] = 0.0
    for r in range(na):
        bil[r] = bilateral[rows[r]] != 0
        warm[r] = pn[rows[r]]
    for t in range(nf):
        i = rows[na + t] - nc
        mu_f[t] = mu_s[i] if static != 0 and stuck[i] != 0 else mu[i]
        sign_f[t] = sign[i]
        warm[na + t] = pt[i]
        bound[t] = 0.0
        if given[i] != 0:
            nof[t] = -1
            bound[t] = mu_f[t] * normal_force[i] * dt
            if bound[t] < 0.0:
                return NEGATIVE_NORMAL_FORCE, i
        else:
            nof[t] = pos[i]
    ng = 2 * nc
    for r in range(m):
        for s in range(m):
            G[r, s] = G_all[rows[r] * ng + rows[s]]
    code, _, _, _ = solve_step(
        kind, opt, kind2, opt2, G, c, na, bil, mu_f, nof, bound, sign_f, warm, imp, stats
    )
    if code != 0:
        return code, -1
    if static != 0:
        flags = sticking(na, mu_f, nof, bound, sign_f, imp, np.empty(nf), np.empty(nf, dtype=np.bool_))
        stuck[:] = 0
        for t in range(nf):
            stuck[rows[na + t] - nc] = flags[t]
    pn[:] = 0.0
    pt[:] = 0.0
    copy_into(ue, uf)
    for r in range(m):
        row = rows[r]
        if r < na:
            pn[row] = imp[r]
        else:
            pt[row - nc] = imp[r]
            sign[row - nc] = sign_f[r - na]
        for k in range(mptr[row], mptr[row + 1]):
            ue[midx[k]] += mval[k] * imp[r]
    return 0, -1


# -- the callback of the kernels ----------------------------------------------------------------
class Header(enum.IntEnum):
    """Slots of the head of the integer block ``I`` of :func:`contact_step_c`."""

    N_CONTACTS = 0
    N_COORDINATES = 1
    KIND = 2
    KIND2 = 3
    N_OPT = 4
    N_OPT2 = 5
    NNZ_W = 6
    NNZ_MINV_W = 7
    #: out: the contact of a negative given normal force
    WHICH = 8
    #: 1 if a contact has static friction (the stick state is kept), else 0
    STATIC = 9
    SIZE = 10


_N_STATS = len(Slot)
_HEADER_SIZE = int(Header.SIZE)


@jit
def problem_size(m, nt):
    """Floats of one step's problem of ``m`` rows, ``nt`` of them tangent rows, in the layout of
    :func:`problem_views`."""
    return m * m + 3 * m + 3 * nt


@jit
def problem_views(F, a, m, nt):
    """``(G, c, warm, imp, mu, bound, sign)``: one step's problem as views of ``F`` from offset
    ``a``: ``G`` (m x m, by rows), ``c``, ``warm``, ``imp`` (m each), ``mu``, ``bound``, ``sign``
    (``nt`` each), the arguments of :func:`nsdyn.contact_step.solve_step`. The one statement of
    this layout, for the workspace of :func:`contact_velocity` and the blocks of :func:`step_views`."""
    b = a + m * m
    e = b + 3 * m
    return (
        F[a:b].reshape((m, m)), F[b : b + m], F[b + m : b + 2 * m], F[b + 2 * m : e],
        F[e : e + nt], F[e + nt : e + 2 * nt], F[e + 2 * nt : e + 3 * nt],
    )  # fmt: skip


@jit
def work_sizes(nc):
    """``(floats, integers)``: the sizes of the workspaces of :func:`contact_velocity` for ``nc``
    contacts (every contact active and frictional: ``2 nc`` rows)."""
    return problem_size(2 * nc, nc), 4 * nc


@jit
def layout(nc, n, n_opt, n_opt2, nnz_w, nnz_m):
    """Where each array of the run-time active set starts in the blocks ``F`` (floats) and ``I``.

    ``F``: ``opt, opt2, W values, M^-1 W values, G_all (2 nc x 2 nc), eps (2 nc), surface (2 nc),
    mu, b, tol, mu_s, normal_force, pn, pt (nc each), u, uf, ue (n each)``; ``I``: the
    :class:`Header`, ``W ptr (2 nc + 1), W idx, M^-1 W ptr, M^-1 W idx, act, frictional, given,
    bilateral, stuck (nc each)``, and at the end of each the workspace of :func:`contact_velocity`
    (:func:`work_sizes`). Returns ``(F offsets, I offsets)``, tuples of 19 and 12 integers, the
    last of each the block's size.
    """
    # tuples, not arrays: the callback reads them every step, without allocating
    f1 = n_opt
    f2 = f1 + n_opt2
    f3 = f2 + nnz_w
    f4 = f3 + nnz_m
    f5 = f4 + 4 * nc * nc
    f6 = f5 + 2 * nc
    f7 = f6 + 2 * nc
    f8 = f7 + nc
    f9 = f8 + nc
    f10 = f9 + nc
    f11 = f10 + nc
    f12 = f11 + nc
    f13 = f12 + nc
    f14 = f13 + nc
    f15 = f14 + n
    f16 = f15 + n
    f17 = f16 + n
    g1 = _HEADER_SIZE
    g2 = g1 + 2 * nc + 1
    g3 = g2 + nnz_w
    g4 = g3 + 2 * nc + 1
    g5 = g4 + nnz_m
    g6 = g5 + nc
    g7 = g6 + nc
    g8 = g7 + nc
    g9 = g8 + nc
    g10 = g9 + nc
    work_f, work_i = work_sizes(nc)
    f18 = f17 + work_f
    g11 = g10 + work_i
    f = (0, f1, f2, f3, f4, f5, f6, f7, f8, f9, f10, f11, f12, f13, f14, f15, f16, f17, f18)
    g = (0, g1, g2, g3, g4, g5, g6, g7, g8, g9, g10, g11)
    return f, g


#: ``int64(F*, nF, I*, nI, stats*, sign*, dt)``: the signature of :func:`contact_step_c`.
CONTACT_STEP_SIGNATURE = types.int64(
    types.CPointer(types.float64),
    types.int64,
    types.CPointer(types.int64),
    types.int64,
    types.CPointer(types.float64),
    types.CPointer(types.float64),
    types.float64,
)


def _contact_step(Fp, nF, Ip, nI, sp, gp, dt):  # pragma: no cover - compiled
    """The body of :func:`contact_step_c`."""
    F = carray(Fp, (nF,))
    Iv = carray(Ip, (nI,))
    nc = Iv[Header.N_CONTACTS]
    n = Iv[Header.N_COORDINATES]
    stats = carray(sp, (_N_STATS,))
    sign = carray(gp, (nc,))
    f, g = layout(nc, n, Iv[Header.N_OPT], Iv[Header.N_OPT2], Iv[Header.NNZ_W], Iv[Header.NNZ_MINV_W])
    code, which = contact_velocity(
        Iv[Header.KIND], F[f[0]:f[1]], Iv[Header.KIND2], F[f[1]:f[2]],
        Iv[g[5]:g[6]], Iv[g[6]:g[7]], Iv[g[7]:g[8]], Iv[g[8]:g[9]],
        Iv[g[1]:g[2]], Iv[g[2]:g[3]], F[f[2]:f[3]], Iv[g[3]:g[4]], Iv[g[4]:g[5]], F[f[3]:f[4]],
        F[f[4]:f[5]], F[f[5]:f[6]], F[f[6]:f[7]], F[f[7]:f[8]], F[f[11]:f[12]], dt,
        sign, F[f[12]:f[13]], F[f[13]:f[14]], F[f[14]:f[15]], F[f[15]:f[16]], F[f[16]:f[17]], stats,
        F[f[17]:f[18]], Iv[g[10]:g[11]], Iv[Header.STATIC], F[f[10]:f[11]], Iv[g[9]:g[10]],
    )  # fmt: skip
    Iv[Header.WHICH] = which
    return code


@functools.lru_cache(maxsize=1)
def contact_step_c():
    """The C callback of the kernels with a run-time active set (compiled, or loaded from numba's
    cache, at the first call; ``import`` stays cheap): :func:`contact_velocity` on the blocks
    ``F``, ``I`` (see :func:`layout`), the statistics vector and the expected signs (shape (nc,));
    its code, and the contact of a negative given normal force in ``I[Header.WHICH]``."""
    return cached_cfunc(CONTACT_STEP_SIGNATURE, _contact_step)


# -- the callback of the kernels with turning contacts -------------------------------------------
class StepHeader(enum.IntEnum):
    """Slots of the head of the integer block ``I`` of :func:`solve_step_c`."""

    KIND = 0
    KIND2 = 1
    N_OPT = 2
    N_OPT2 = 3
    #: rows of this step's problem, ``m``
    ROWS = 4
    #: normal rows among them, ``nn``
    NORMAL_ROWS = 5
    #: tangent rows, ``m - nn``
    TANGENT_ROWS = 6
    SIZE = 7


def step_blocks(n_opt: int, n_opt2: int, rows: int, tangent_rows: int) -> tuple[int, int]:
    """Sizes of the blocks ``F`` (floats) and ``I`` of :func:`solve_step_c` for problems of at
    most ``rows`` rows, ``tangent_rows`` of them tangent rows (see :func:`step_views`)."""
    return n_opt + n_opt2 + problem_size(rows, tangent_rows), int(StepHeader.SIZE) + rows + tangent_rows


@jit
def step_views(F, I):
    """The arguments of :func:`nsdyn.contact_step.solve_step` as views into the blocks ``F``, ``I``.

    ``I`` starts with the :class:`StepHeader`; with ``m`` rows, ``nn`` of them
    normal and ``nt`` tangent, ``F`` holds ``opt, opt2, G (m x m, by rows), c,
    warm, imp (m each), mu, bound, sign (nt each)`` and ``I`` after its head
    ``bilateral (nn, 0 or 1), normal_of (nt)``. Returns ``(opt, opt2, G, c, warm,
    imp, mu, bound, sign, bilateral, normal_of)``: a kernel writes its problem
    into them, the callback reads it from them, so the layout is written once.
    """
    n1 = I[StepHeader.N_OPT]
    a = n1 + I[StepHeader.N_OPT2]
    nn = I[StepHeader.NORMAL_ROWS]
    nt = I[StepHeader.TANGENT_ROWS]
    G, c, warm, imp, mu, bound, sign = problem_views(F, a, I[StepHeader.ROWS], nt)
    h = _STEP_HEADER_SIZE
    return F[:n1], F[n1:a], G, c, warm, imp, mu, bound, sign, I[h : h + nn], I[h + nn : h + nn + nt]


_STEP_HEADER_SIZE = int(StepHeader.SIZE)

#: ``int64(F*, nF, I*, nI, stats*)``: the signature of :func:`solve_step_c`.
SOLVE_STEP_SIGNATURE = types.int64(
    types.CPointer(types.float64),
    types.int64,
    types.CPointer(types.int64),
    types.int64,
    types.CPointer(types.float64),
)


def _solve_step(Fp, nF, Ip, nI, sp):  # pragma: no cover - compiled
    """The body of :func:`solve_step_c`."""
    F = carray(Fp, (nF,))
    Iv = carray(Ip, (nI,))
    stats = carray(sp, (_N_STATS,))
    opt, opt2, G, c, warm, imp, mu, bound, sign, bil, nof = step_views(F, Iv)
    code, _, _, _ = solve_step(
        Iv[StepHeader.KIND], opt, Iv[StepHeader.KIND2], opt2, G, c, Iv[StepHeader.NORMAL_ROWS], bil != 0,
        mu, nof, bound, sign, warm, imp, stats,
    )  # fmt: skip
    return code


@functools.lru_cache(maxsize=1)
def solve_step_c():
    """The C callback of the kernels with turning contacts: :func:`nsdyn.contact_step.solve_step`
    on the problem in the blocks ``F``, ``I`` (:func:`step_views`) with the statistics vector;
    the impulses in ``imp`` and the expected signs in ``sign`` (views of ``F``), and its code
    returned. A kernel calls the step solver through it, as the run-time active set calls
    :func:`contact_step_c`, so that compiling the kernel does not compile the solvers again."""
    return cached_cfunc(SOLVE_STEP_SIGNATURE, _solve_step)


# -- the callback of the unrolled enumeration's refinement -----------------------------------------
@jit
def refine_views(B, n):
    """``(M, q, z)``: the LCP of order one (``M`` shape (n, n) by rows, ``q``, ``z`` shape (n,))
    in the block ``B`` of :func:`refine_c`, as views."""
    return B[: n * n].reshape((n, n)), B[n * n : n * n + n], B[n * n + n : n * n + 2 * n]


#: ``int64(B*, n)``: the signature of :func:`refine_c`.
REFINE_SIGNATURE = types.int64(types.CPointer(types.float64), types.int64)


def _refine(Bp, n):  # pragma: no cover - compiled
    """The body of :func:`refine_c`."""
    M, q, z = refine_views(carray(Bp, (n * n + 2 * n,)), n)
    return 1 if refine_scaled(M, q, z) else 0


@functools.lru_cache(maxsize=1)
def refine_c():
    """The C callback of the unrolled enumeration: :func:`nsdyn.solvers.kernels.refine_scaled` on
    the block ``B`` (:func:`refine_views`) in place, 1 if a support solve replaced ``z``.

    The enumeration polishes a degenerate row (rare) with the shared refinement;
    through the callback the kernel does not compile it again (with its
    least-squares solve, about a third of an unrolled kernel's compile time).
    """
    return cached_cfunc(REFINE_SIGNATURE, _refine)


# -- callbacks as kernel arguments ---------------------------------------------------------------
class Callback(WrapperAddressProtocol):
    """A C callback (:func:`contact_step_c`, :func:`solve_step_c`, :func:`refine_c`) as a
    kernel's argument, with its numba type made once.

    numba types a ``cfunc`` argument on every call by building its function type again
    (about 50 us, as much as a short run's loop); this wrapper carries the type, so a
    sweep's many short kernel calls do not pay it. It is called through the same address.
    """

    def __init__(self, function):
        self.function = function
        self.numba_type = FunctionType(function._sig)

    def __wrapper_address__(self):
        return self.function.address

    def signature(self):
        return self.function._sig


@typeof_impl.register(Callback)
def _typeof_callback(val, c):
    return val.numba_type


@functools.cache
def callback(name: str) -> Callback:
    """The callback ``name`` (``"contact_step"``, ``"solve_step"`` or ``"refine"``) as a kernel's
    argument (:class:`Callback`), made once per process."""
    from .cache import compile_lock

    make = {"contact_step": contact_step_c, "solve_step": solve_step_c, "refine": refine_c}[name]
    with compile_lock(f"callback-{name}"):  # compiled by one process at a time, loaded by the rest
        return Callback(make())
