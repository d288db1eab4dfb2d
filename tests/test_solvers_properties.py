"""Property tests of every available solver on random LCPs.

Each solver declares the matrix classes on which it is exact
(``LCPSolver.exact_for``); here it must solve every problem of those classes,
any answer it calls solved must be a solution, and on an infeasible problem it
must never claim one. The solvers come from the registry
(:func:`nsdyn.solvers.available`), never from a list of names.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import available, get_solver, solver_class
from nsdyn.solvers.base import lcp_scale

SOLVERS = available()


def _matrix(draw, n, low=-1.0, high=1.0):
    values = draw(st.lists(st.floats(low, high), min_size=n * n, max_size=n * n))
    return np.array(values).reshape(n, n)


@st.composite
def p_matrix_lcps(draw):
    """``A A^T + d I`` (symmetric PD) or that plus a skew part (nonsymmetric, PD symmetric part)."""
    n = draw(st.integers(1, 8))
    A = _matrix(draw, n)
    d = draw(st.floats(0.2, 2.0))
    M = A @ A.T + d * np.eye(n)
    symmetric = draw(st.booleans())
    if not symmetric:
        B = _matrix(draw, n)
        M = M + draw(st.floats(0.1, 2.0)) * (B - B.T)
    q = np.array(draw(st.lists(st.floats(-10.0, 10.0), min_size=n, max_size=n)))
    classes = {"P", "monotone", "copositive-plus", "any"}
    if symmetric:
        classes |= {"symmetric-pd", "symmetric-psd"}
    return M, q, classes


@st.composite
def psd_feasible_lcps(draw):
    """Singular ``A A^T`` (rank < n), possibly plus a skew part, with q from a known solution."""
    n = draw(st.integers(2, 8))
    k = draw(st.integers(1, n - 1))
    A = _matrix(draw, n)[:, :k]
    M = A @ A.T
    symmetric = draw(st.booleans())
    if not symmetric:
        B = _matrix(draw, n)
        M = M + (B - B.T)
    support = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    z = np.where(support, np.array(draw(st.lists(st.floats(0.1, 3.0), min_size=n, max_size=n))), 0.0)
    w = np.where(support, 0.0, np.array(draw(st.lists(st.floats(0.0, 3.0), min_size=n, max_size=n))))
    q = w - M @ z
    classes = {"monotone", "copositive-plus", "any"}
    if symmetric:
        classes.add("symmetric-psd")
    return M, q, classes


def _check_answer(result, M, q, tol):
    scale = lcp_scale(M, q)
    z, w = result.z, M @ result.z + q
    assert np.all(np.isfinite(z))
    assert np.all(z >= -tol * scale)
    assert np.all(w >= -tol * scale)
    assert np.max(np.abs(np.minimum(z, w))) <= tol * scale


def _run(name, M, q, classes):
    solver = get_solver(name)
    result = solver.solve(M, q)
    if result.ok:
        _check_answer(result, M, q, solver.options.tol)
    exact = solver_class(name).exact_for & classes
    if exact:
        assert result.ok, f"{name} is exact for {sorted(exact)} but returned {result.describe()}"
    return result


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25)
@given(problem=p_matrix_lcps())
def test_p_matrices(name, problem):
    _run(name, *problem)


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25)
@given(problem=psd_feasible_lcps())
def test_psd_with_a_feasible_point(name, problem):
    _run(name, *problem)


@settings(max_examples=25)
@given(problem=p_matrix_lcps())
def test_every_solver_finds_the_same_w_on_p_matrices(problem):
    """A P-matrix LCP has one solution: every solved answer agrees with it."""
    M, q, _ = problem
    scale = lcp_scale(M, q)
    ws = {}
    for name in SOLVERS:
        result = get_solver(name).solve(M, q)
        if result.ok:
            ws[name] = (result.w, get_solver(name).options.tol)
    reference = get_solver("enum").solve(M, q)
    assert reference.ok
    for name, (w, tol) in ws.items():
        # error bound of a P-matrix LCP: |w - w*| <= C(M) residual; C is moderate here
        assert np.max(np.abs(w - reference.w)) <= max(1e-7, 1e3 * tol) * scale, name


@st.composite
def infeasible_lcps(draw):
    """Row ``i`` of M is <= 0 and q_i < 0: w_i < 0 for every z >= 0."""
    n = draw(st.integers(1, 8))
    M = _matrix(draw, n, -2.0, 2.0) + 3.0 * np.eye(n)
    q = np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=n, max_size=n)))
    i = draw(st.integers(0, n - 1))
    M[i] = -np.abs(M[i]) * draw(st.sampled_from([0.0, 1.0]))
    q[i] = -draw(st.floats(0.1, 5.0))
    return M, q


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=20)
@given(problem=infeasible_lcps())
def test_no_solution_claimed_on_infeasible_problems(name, problem):
    M, q = problem
    result = get_solver(name).solve(M, q)
    assert not result.ok, result.describe()
    assert result.status.name != "SOLVED"


@pytest.mark.parametrize("name", SOLVERS)
def test_nan_is_never_solved_and_options_are_checked(name):
    from nsdyn.errors import ParameterError

    solver = get_solver(name)
    with pytest.raises(ParameterError, match="unknown option"):
        get_solver(name, no_such_option=1)
    with pytest.raises(ParameterError):
        solver.solve(np.array([[np.nan]]), np.array([-1.0]))
    # an empty problem is solved by z = []
    assert solver.solve(np.zeros((0, 0)), np.zeros(0)).ok


def test_declared_classes_use_known_names():
    known = {"any", "P", "symmetric-pd", "symmetric-psd", "monotone", "copositive-plus"}
    for name in SOLVERS:
        assert solver_class(name).exact_for <= known, name
