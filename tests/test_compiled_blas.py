"""The reproduced numpy/OpenBLAS arithmetic of nsdyn.compiled.blas, checked against numpy.

The compiled path agrees with the Python path to the bit only if these orders
of summation and these LU steps are the ones numpy's BLAS uses on this
machine. A failure here means the machine's BLAS sums differently: the
kernels then agree with the Python path to rounding only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsdyn.compiled import blas
from nsdyn.compiled.runtime import pow2, pow2_pair, sin_positive
from nsdyn.contact_problem import _pow2

RNG_SEED = 20240611


def _check_rows(A, x, tree_of_row):
    y = A @ x
    for i in range(A.shape[0]):
        tree, exact = tree_of_row(i)
        assert exact
        assert blas.evaluate_tree(tree, A[i], x) == y[i]


@pytest.mark.parametrize("k", range(1, 16))
def test_ddot_order(k):
    rng = np.random.default_rng(RNG_SEED + k)
    for _ in range(40):
        a, x = rng.standard_normal(k), rng.standard_normal(k)
        tree, exact = blas.tree_dot(k)
        assert exact and blas.evaluate_tree(tree, a, x) == float(a @ x)
        assert blas.dot1(a, x, k) == float(a @ x)


@pytest.mark.parametrize("r", [1, 2, 3, 5])
@pytest.mark.parametrize("k", range(1, 8))
def test_gemv_row_major_order(r, k):
    rng = np.random.default_rng(RNG_SEED + 10 * r + k)
    for _ in range(30):
        A, x = rng.standard_normal((r, k)), rng.standard_normal(k)
        _check_rows(A, x, lambda i: blas.tree_c(r, k))
        y = A @ x
        assert all(blas.dot_c(A, i, x, r, k) == y[i] for i in range(r))


@pytest.mark.parametrize("r", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("k", range(1, 5))
def test_gemv_transposed_order(r, k):
    rng = np.random.default_rng(RNG_SEED + 100 * r + k)
    for _ in range(30):
        W = rng.standard_normal((k, r))  # C-ordered, used as W.T as the stepper does
        x = rng.standard_normal(k)
        _check_rows(W.T, x, lambda i: blas.tree_f(r, k, i))
        y = W.T @ x
        Wt = np.asfortranarray(W.T)
        assert all(blas.dot_f(Wt, i, x, r, k) == y[i] for i in range(r))


@pytest.mark.parametrize("n", range(1, 6))
def test_lu_solve_like_numpy(n):
    rng = np.random.default_rng(RNG_SEED + 1000 + n)
    for trial in range(60):
        A = rng.standard_normal((n, n))
        if trial % 3 == 0:
            A = np.round(2 * A) / 2  # ties in the pivot search
        b = rng.standard_normal(n)
        LU, ipiv, info = blas.getf2_numpy(A)
        try:
            ref = np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            assert info != 0
            continue
        assert info == 0
        x = b.copy()
        blas.getrs1(LU, n, ipiv, x)
        assert np.array_equal(x, ref)
        if n in (1, 2, 4):  # several right-hand sides (trsm)
            B = rng.standard_normal((n, 3))
            ref = np.linalg.solve(A, B)
            for j in range(3):
                col = B[:, j].copy()
                blas.getrs_multi(LU, n, ipiv, col)
                assert np.array_equal(col, ref[:, j])


def test_pow2_like_contact_problem():
    rng = np.random.default_rng(RNG_SEED)
    xs = np.exp(rng.uniform(-600, 600, 20000))
    near = [math.sqrt(2.0) * 2.0**k * (1 + d) for k in range(-40, 40) for d in (-1e-13, 0.0, 1e-13)]
    for x in list(xs) + near + [1.0, 2.0, 0.75]:
        ref = _pow2(float(x))
        assert pow2(x) == ref
        p, ip = pow2_pair(x)
        assert p == ref and ip == 1.0 / ref


def test_square_wave_sign_like_sin():
    rng = np.random.default_rng(RNG_SEED)
    xs = np.concatenate(
        [
            rng.uniform(-1e3, 1e3, 20000),
            np.pi * np.arange(-200, 200) + rng.uniform(-1e-9, 1e-9, 400),
            np.pi * np.arange(-200, 200),
            [0.0, -0.0, 1e7, -1e7],
        ]
    )
    for x in xs:
        assert sin_positive(x) == (math.sin(x) > 0.0)
