"""The arithmetic of numpy's small matrix products and solves, reproduced for the kernels.

The Python path computes with numpy, whose ``@`` and ``np.linalg.solve`` call
OpenBLAS. On small operands OpenBLAS sums in a fixed order, partly with fused
multiply-adds, and its LU factorization (``getf2``) divides by pivots through
reciprocals. A compiled loop that summed left to right would differ from the
Python path in the last bit, and on a chaotic orbit such differences grow until
the two paths disagree completely. So the kernels evaluate every product and
solve that the Python path does with numpy in the same order, with FMA where
OpenBLAS uses one. The orders below were established on the OpenBLAS kernels
of the machine this was written on (OpenBLAS 0.3.31, Haswell/SkylakeX kernels,
x86-64 with FMA) and are checked by ``tests/test_compiled_blas.py``; a machine
whose BLAS sums differently fails that test (then the compiled path agrees with
the Python path to rounding, not to the bit).

Evaluation trees
----------------
A sum :math:`\\sum_j a_j x_j` is described by a tree over the indices ``j``:
``("p", j)`` is the rounded product :math:`a_j x_j`, ``("add", e1, e2)`` a
rounded sum and ``("fma", j, e)`` the fused :math:`a_j x_j + e`. The code
generator (:mod:`nsdyn.compiled.expr`) prints such a tree with the scene's
zero and unit coefficients removed (which is exact). The generic routines at the
end of this module evaluate the same trees at run time.

=====================================  =========================================
numpy operation                        order (``k`` terms)
=====================================  =========================================
``a @ x``, 1-D (``ddot``)              forward FMA chain, exact for ``k < 16``
C-ordered ``(r, k) @ (k,)``, r >= 2    see :func:`tree_c`, exact for ``k <= 7``
F-ordered ``(r, k) @ (k,)`` (``W.T``)  see :func:`tree_f`, exact for ``k <= 4``
``solve``, one right-hand side         ``getf2`` + ``trsv``, exact for ``n <= 5``
``solve``, several right-hand sides    ``getf2`` + ``trsm``, exact for ``n`` in 1, 2, 4
=====================================  =========================================
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = [
    "fma",
    "tree_chain",
    "tree_dot",
    "tree_c",
    "tree_f",
    "evaluate_tree",
    "getf2",
    "getrs1",
    "getrs_multi",
    "dot_c",
    "dot_f",
    "dot1",
    "lu_solve",
]


@intrinsic
def fma(typingctx, a, b, c):
    """Fused multiply-add ``a * b + c`` with one rounding (``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


# -- evaluation trees ---------------------------------------------------------------------
def tree_chain(k: int, start: int = 0):
    """Forward FMA chain over ``start .. start + k - 1``: ``fma(a_k-1, x_k-1, ... a_0 x_0)``."""
    e = ("p", start)
    for j in range(start + 1, start + k):
        e = ("fma", j, e)
    return e


def tree_dot(k: int):
    """``ddot`` of two contiguous vectors of length ``k``; returns ``(tree, exact)``."""
    if k == 0:
        return None, True
    return tree_chain(k), k < 16


def _tail_c(k: int, s: int):
    # the scalar tail of the row-major gemv kernel (1 to 3 terms, starting at s)
    if k == 1:
        return ("p", s)
    if k == 2:
        return ("fma", s, ("p", s + 1))
    return ("fma", s + 2, ("fma", s, ("p", s + 1)))


def tree_c(r: int, k: int):
    """``(r, k) @ (k,)`` with a C-ordered (row-major) matrix; returns ``(tree, exact)``.

    One row (``r == 1``) is a ``ddot``. Otherwise (the ``gemv_t`` kernel):
    ``k <= 3`` a scalar tail, ``k = 4`` two lanes ``(p0 + p2) + (p1 + p3)``,
    ``k = 5`` that plus an FMA, ``k = 6, 7`` the lanes plus a tail.
    """
    if k == 0:
        return None, True
    if r == 1:
        return tree_dot(k)
    if k <= 3:
        return _tail_c(k, 0), True
    lanes = ("add", ("add", ("p", 0), ("p", 2)), ("add", ("p", 1), ("p", 3)))
    if k == 4:
        return lanes, True
    if k == 5:
        return ("fma", 4, lanes), True
    if k <= 7:
        return ("add", lanes, _tail_c(k - 4, 4)), True
    return tree_chain(k), False


def tree_f(r: int, k: int, row: int):
    """Row ``row`` of ``(r, k) @ (k,)`` with an F-ordered matrix (a transposed C array).

    Returns ``(tree, exact)``. Rows in the kernel's blocks of four and the
    remaining rows are summed differently (the ``gemv_n`` kernel).
    """
    if k == 0:
        return None, True
    if r == 1:
        return tree_dot(k)
    blocked = row < (r // 4) * 4
    if blocked:
        if k == 1:
            return ("p", 0), True
        if k == 2:
            return ("fma", 0, ("p", 1)), True
        if k == 3:
            return ("add", ("p", 2), ("fma", 0, ("p", 1))), True
        if k == 4:
            return ("fma", 3, ("fma", 2, ("fma", 0, ("p", 1)))), True
        return tree_chain(k), False
    if k <= 3 or (k == 4 and r >= 4):
        return tree_chain(k), True
    if k == 4:
        return ("add", ("fma", 0, ("p", 1)), ("fma", 2, ("p", 3))), True
    return tree_chain(k), False


def evaluate_tree(tree, a, x) -> float:
    """Evaluate a tree in Python (exact FMA through fractions); for tests."""
    from fractions import Fraction

    if tree is None:
        return 0.0
    kind = tree[0]
    if kind == "p":
        return float(a[tree[1]]) * float(x[tree[1]])
    if kind == "add":
        return evaluate_tree(tree[1], a, x) + evaluate_tree(tree[2], a, x)
    j = tree[1]
    rest = evaluate_tree(tree[2], a, x)
    return float(Fraction(float(a[j])) * Fraction(float(x[j])) + Fraction(rest))


# -- run-time versions (the dynamic contact path) ---------------------------------------------
@njit(cache=True, error_model="numpy")
def _tail_row(A, i, x, s, k):
    if k == 1:
        return A[i, s] * x[s]
    if k == 2:
        return fma(A[i, s], x[s], A[i, s + 1] * x[s + 1])
    return fma(A[i, s + 2], x[s + 2], fma(A[i, s], x[s], A[i, s + 1] * x[s + 1]))


@njit(cache=True, error_model="numpy")
def dot1(a, x, k):
    """``a[:k] @ x[:k]`` as ``ddot`` (forward FMA chain)."""
    if k == 0:
        return 0.0
    s = a[0] * x[0]
    for j in range(1, k):
        s = fma(a[j], x[j], s)
    return s


@njit(cache=True, error_model="numpy")
def dot_c(A, i, x, r, k):
    """Row ``i`` of ``A[:r, :k] @ x[:k]`` for a C-ordered ``A`` (see :func:`tree_c`)."""
    if k == 0:
        return 0.0
    if r == 1 or k > 7:
        s = A[i, 0] * x[0]
        for j in range(1, k):
            s = fma(A[i, j], x[j], s)
        return s
    if k <= 3:
        return _tail_row(A, i, x, 0, k)
    lanes = (A[i, 0] * x[0] + A[i, 2] * x[2]) + (A[i, 1] * x[1] + A[i, 3] * x[3])
    if k == 4:
        return lanes
    if k == 5:
        return fma(A[i, 4], x[4], lanes)
    return lanes + _tail_row(A, i, x, 4, k - 4)


@njit(cache=True, error_model="numpy")
def dot_f(A, i, x, r, k):
    """Row ``i`` of ``A[:r, :k] @ x[:k]`` for an F-ordered ``A`` (see :func:`tree_f`)."""
    if k == 0:
        return 0.0
    if r == 1 or k > 4:
        s = A[i, 0] * x[0]
        for j in range(1, k):
            s = fma(A[i, j], x[j], s)
        return s
    if i < (r // 4) * 4:
        if k == 1:
            return A[i, 0] * x[0]
        if k == 2:
            return fma(A[i, 0], x[0], A[i, 1] * x[1])
        if k == 3:
            return A[i, 2] * x[2] + fma(A[i, 0], x[0], A[i, 1] * x[1])
        return fma(A[i, 3], x[3], fma(A[i, 2], x[2], fma(A[i, 0], x[0], A[i, 1] * x[1])))
    if k <= 3 or r >= 4:
        s = A[i, 0] * x[0]
        for j in range(1, k):
            s = fma(A[i, j], x[j], s)
        return s
    return fma(A[i, 0], x[0], A[i, 1] * x[1]) + fma(A[i, 2], x[2], A[i, 3] * x[3])


@njit(cache=True, error_model="numpy")
def getf2(a, n, ipiv):
    """LU factorization with partial pivoting in place, as OpenBLAS ``getf2``.

    ``a[:n, :n]`` (row-major storage, logical matrix) becomes ``L`` (unit, below
    the diagonal) and ``U``; ``ipiv[j]`` is the row swapped with row ``j``.
    Left-looking: each column is brought up to date with ``ddot`` and ``gemv``
    (forward FMA chains), the pivot is the first entry of largest magnitude, and
    the column below it is scaled by the reciprocal of the pivot.

    Returns
    -------
    info : int
        0, or ``j + 1`` for the first exactly zero pivot (numpy's "Singular matrix").
    """
    info = 0
    for j in range(n):
        # apply the earlier interchanges to column j
        for i in range(min(j, n)):
            ip = ipiv[i]
            if ip != i:
                tmp = a[i, j]
                a[i, j] = a[ip, j]
                a[ip, j] = tmp
        for i in range(1, j):
            if i == 1:
                s = a[1, 0] * a[0, j]
            else:
                s = a[i, 0] * a[0, j]
                for k in range(1, i):
                    s = fma(a[i, k], a[k, j], s)
            a[i, j] = a[i, j] - s
        if j > 0:
            for r in range(j, n):
                s = a[r, 0] * a[0, j]
                for k in range(1, j):
                    s = fma(a[r, k], a[k, j], s)
                a[r, j] = a[r, j] - s
        jp = j
        big = abs(a[j, j])
        for r in range(j + 1, n):
            if abs(a[r, j]) > big:
                big = abs(a[r, j])
                jp = r
        ipiv[j] = jp
        p = a[jp, j]
        if p != 0.0:
            inv = 1.0 / p
            if jp != j:
                for k in range(j + 1):
                    tmp = a[j, k]
                    a[j, k] = a[jp, k]
                    a[jp, k] = tmp
            for r in range(j + 1, n):
                a[r, j] = a[r, j] * inv
        elif info == 0:
            info = j + 1
    return info


@njit(cache=True, error_model="numpy")
def getrs1(a, n, ipiv, b):
    """Solve with the factors of :func:`getf2` and one right-hand side in place (``trsv``)."""
    for i in range(n):
        ip = ipiv[i]
        if ip != i:
            tmp = b[i]
            b[i] = b[ip]
            b[ip] = tmp
    for i in range(n):
        for r in range(i + 1, n):
            b[r] = fma(-b[i], a[r, i], b[r])
    for i in range(n - 1, -1, -1):
        b[i] = b[i] / a[i, i]
        for r in range(i):
            b[r] = fma(-b[i], a[r, i], b[r])


@njit(cache=True, error_model="numpy")
def getrs_multi(a, n, ipiv, b):
    """Solve for one column of a several-right-hand-side solve, in place (``trsm``).

    ``trsm`` multiplies by reciprocals of the pivots where ``trsv`` divides.
    """
    for i in range(n):
        ip = ipiv[i]
        if ip != i:
            tmp = b[i]
            b[i] = b[ip]
            b[ip] = tmp
    for i in range(n):
        for r in range(i + 1, n):
            b[r] = fma(-b[i], a[r, i], b[r])
    for i in range(n - 1, -1, -1):
        b[i] = b[i] * (1.0 / a[i, i])
        for r in range(i):
            b[r] = fma(-b[i], a[r, i], b[r])


@njit(cache=True, error_model="numpy")
def lu_solve(A, idx, m, rhs, lu, ipiv, out):
    """``np.linalg.solve(A[ix_(idx, idx)], rhs)`` for one right-hand side.

    ``idx[:m]`` selects the block; ``lu`` and ``ipiv`` are scratch. Returns
    False where numpy raises ``LinAlgError`` (an exactly zero pivot).
    """
    for i in range(m):
        for j in range(m):
            lu[i, j] = A[idx[i], idx[j]]
        out[i] = rhs[i]
    if getf2(lu, m, ipiv) != 0:
        return False
    getrs1(lu, m, ipiv, out)
    return True


def getf2_numpy(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`getf2` on a copy of ``A``, from Python: ``(LU, ipiv, info)``."""
    a = np.array(A, dtype=float, order="C")
    n = a.shape[0]
    ipiv = np.zeros(max(n, 1), dtype=np.int64)
    info = getf2(a, n, ipiv) if n else 0
    return a, ipiv[:n], int(info)
