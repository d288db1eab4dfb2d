"""LCPs that break naive solvers, run through every registered solver.

Expectation for each: a solver that claims the matrix class (``exact_for``)
solves it; any solver's SOLVED answer is a solution, checked here row by row
in each row's own units (independently of the solvers' own residual); a NaN
is never a solution; anything else is a failure status, not a wrong answer.
"""

from __future__ import annotations

import numpy as np
import pytest
from nsdyn.solvers import available, get_solver, solver_class
from nsdyn.solvers.base import Status, lcp_residual

from nsdyn.contact_problem import ContactProblem

pytestmark = pytest.mark.hard


def row_violation(M, q, z):
    """max_i of |min(z_i / z_scale, w_i / row_scale_i)|, each row of w in its own units (a check for
    tests)."""
    M = np.asarray(M, dtype=float)
    z = np.asarray(z, dtype=float)
    w = M @ z + q
    zscale = max(float(np.max(np.abs(z))), 1e-300)
    out = 0.0
    for i in range(len(q)):
        scale = max(abs(q[i]), float(np.max(np.abs(M[i] * zscale))), float(np.max(np.abs(M[i] * z))))
        if scale == 0:
            continue
        out = max(out, abs(min(z[i] / zscale, w[i] / scale)))
    return out


def check(name, M, q, classes, tol_factor=100.0):
    solver = get_solver(name)
    result = solver.solve(M, q)
    if result.ok:
        assert np.all(np.isfinite(result.z)), name
        assert row_violation(M, q, result.z) <= tol_factor * solver.options.tol, (name, result.describe())
    else:
        assert result.status is not Status.SOLVED
    if solver_class(name).exact_for & classes:
        assert result.ok, (
            f"{name} claims {sorted(solver_class(name).exact_for & classes)}: {result.describe()}"
        )
    return result


def murty(n):
    """Murty's matrix: 1 on the diagonal, 2 above it; with q = -1 Lemke's method takes 2^n - 1 pivots."""
    return np.eye(n) + 2 * np.triu(np.ones((n, n)), 1), -np.ones(n)


@pytest.mark.parametrize("name", available())
def test_murty_exponential_case(name):
    """Murty (1978), n = 10: a P-matrix LCP on which complementary pivoting needs exponentially many steps.

    Its unique solution is z = (0, ..., 0, 1).
    """
    M, q = murty(10)
    result = check(name, M, q, frozenset({"P", "copositive-plus", "any"}))
    if result.ok:
        want = np.zeros(10)
        want[-1] = 1.0
        np.testing.assert_allclose(result.z, want, atol=1e-8)


@pytest.mark.parametrize("name", available())
def test_degenerate_cycling_prone(name):
    """Ties in every ratio test and a zero q row (degenerate): the classic set-up for cycling pivots.

    M is symmetric positive semidefinite (rank 2 of 3) and q is in its range,
    so the problem is solvable; the solution set is a segment.
    """
    a = np.array([1.0, 1.0, 0.0])
    b = np.array([0.0, 1.0, 1.0])
    M = np.outer(a, a) + np.outer(b, b)
    q = np.array([-1.0, -2.0, -1.0])
    check(name, M, q, frozenset({"symmetric-psd", "monotone", "copositive-plus", "any"}))


def friction_lcp(mu=0.5):
    """The standard-form LCP of a sliding contact (a block thrown on a floor): zero diagonal in its xi_L
    rows.
    """
    G = np.array([[1.0, 0.0], [0.0, 1.0]])
    problem = ContactProblem.from_arrays(G, [-0.00981, 1.0], 1, mu=[mu], normal_of=[0])
    return problem


@pytest.mark.parametrize("name", available())
def test_zero_diagonal_friction_lcp(name):
    """The friction LCP has zeros on its diagonal (the xi_L rows): PGS on it must fail clearly, not divide
    by zero.

    In contact form (the stepper's path) every solver must give the sliding answer or a clear failure.
    """
    problem = friction_lcp()
    lcp = problem.to_lcp()
    assert np.any(np.diag(lcp.M) == 0)
    check(name, lcp.M, lcp.q, frozenset({"any"}))
    sol = get_solver(name).solve_contact(problem)
    if sol.ok:
        np.testing.assert_allclose(sol.impulse, [0.00981, -0.5 * 0.00981], rtol=1e-6)
    else:
        assert sol.status is not Status.SOLVED and not np.isnan(sol.residual)


@pytest.mark.parametrize("eps", [1e-8, 1e-14])
@pytest.mark.parametrize("name", available())
def test_nearly_singular(name, eps):
    """M = [[1, 1], [1, 1 + eps]]: positive definite by a hair (condition 4/eps); any answer must be a
    solution.
    """
    M = np.array([[1.0, 1.0], [1.0, 1.0 + eps]])
    q = np.array([-1.0, -1.0 - eps / 2])
    check(name, M, q, frozenset({"symmetric-psd", "monotone", "copositive-plus", "any"}), tol_factor=1e3)


def scaled_rows():
    """Row 0 scaled by 1e300, row 1 by 1e-300 (the same solution set as the unscaled LCP)."""
    M0 = np.array([[2.0, 0.1], [0.1, 3.0]])
    q0 = np.array([-1.0, -1.0])
    D = np.array([1e300, 1e-300])
    return D[:, None] * M0, D * q0, M0, q0


def test_row_violated_by_100_percent_is_not_solved():
    """With rows scaled by 1e300 and 1e-300, z solving row 0 only violates row 1 by 100 %: residual order one.

    The norm-wise residual of the globally scaled problem sees row 1 as zero;
    the residual is row-wise scale aware (nsdyn.solvers.base._row_residual).
    """
    M, q, M0, q0 = scaled_rows()
    wrong = np.array([0.5, 0.0])  # w_0 = 0, w_1 = q_1 (its whole size)
    assert lcp_residual(M, q, wrong) >= 0.25
    right = np.linalg.solve(M0, -q0)
    assert lcp_residual(M, q, right) <= 1e-15


@pytest.mark.parametrize("name", available())
def test_rows_scaled_by_1e300_and_1e_minus_300(name):
    """Every solver: the true solution, or a failure status; never the 100 %-wrong answer reported as
    solved."""
    M, q, M0, q0 = scaled_rows()
    result = check(name, M, q, frozenset())
    if result.ok:
        np.testing.assert_allclose(result.z, np.linalg.solve(M0, -q0), rtol=1e-8)


@pytest.mark.parametrize("n", [2, 5])
@pytest.mark.parametrize("name", ["enum", "auto"])
def test_a_full_support_beyond_the_guess_limit_is_found(name, n):
    """M = diag(1e-10, 1, ..., 1), q = -1: the only solution is the full support, with z_0 = 1e10,
    beyond the limit a guessed support's solution may have (1e8 on the scaled problem). The guess
    is set aside, and the exhaustive order must try the full support again in its turn: it
    skipped it, and ``enum`` and ``auto`` called the problem infeasible."""
    M, q = np.diag([1e-10] + [1.0] * (n - 1)), -np.ones(n)
    result = check(name, M, q, frozenset({"any"}))
    np.testing.assert_allclose(result.z, np.linalg.solve(M, -q), rtol=1e-12)


@pytest.mark.parametrize("name", available())
def test_a_failed_result_holds_no_nan_or_infinity(name):
    """An infeasible LCP (z1 = 0 gives w1 = -1; PGS diverges on it) and a contact problem whose
    Delassus matrix is not positive semidefinite (the QP solvers refuse it): whatever the status,
    the answer holds finite numbers only, and a diverged iterate is reported as zero."""
    M, q = np.array([[3.0, -3.0], [-2.0, 1.0]]), np.array([0.0, -1.0])
    result = get_solver(name).solve(M, q)
    assert not result.ok and np.isfinite(result.z).all() and np.isfinite(result.w).all(), result.describe()
    batch = get_solver(name).solve_batch(M[None], q[None])
    np.testing.assert_array_equal(batch.z[0], result.z)
    sol = get_solver(name).solve_contact(ContactProblem.from_arrays(M, q, 2))
    assert np.isfinite(sol.impulse).all(), sol.describe()
    indefinite = ContactProblem.from_arrays(np.array([[1.0, 2.0], [2.0, 1.0]]), np.array([-1.0, -1.0]), 2)
    sol = get_solver(name).solve_contact(indefinite)
    assert np.isfinite(sol.impulse).all(), sol.describe()


def test_pgs_sweeps_on_until_finalize_accepts_its_answer():
    """A symmetric positive definite problem (``pgs``'s class) from the warm start 0.1: the sweeps'
    own test (the rows at the problem's scale) passed after 15 sweeps at a point whose residual,
    with each row in its own units, was 1.01e-8 > tol = 1e-8, and finalize refused it
    (NOT_CONVERGED). PGS now sweeps on until the residual finalize measures holds."""
    M = np.array([
        [1.379, -0.368, 0.937, -0.057, -0.941, 0.603, 1.287, 0.529],
        [-0.368, 3.874, -0.033, 0.137, 4.114, -1.298, 1.481, -4.448],
        [0.937, -0.033, 8.619, 3.459, -0.728, 2.419, 4.394, 3.428],
        [-0.057, 0.137, 3.459, 7.999, 1.656, -1.297, -0.163, 4.858],
        [-0.941, 4.114, -0.728, 1.656, 10.107, -4.202, 0.49, -5.694],
        [0.603, -1.298, 2.419, -1.297, -4.202, 4.878, 0.437, 0.671],
        [1.287, 1.481, 4.394, -0.163, 0.49, 0.437, 4.985, -0.195],
        [0.529, -4.448, 3.428, 4.858, -5.694, 0.671, -0.195, 15.104],
    ])  # fmt: skip
    q = np.array([-1.168, 3.787, -4.621, -2.162, 5.0, -0.463, -3.006, -10.087])
    assert np.linalg.eigvalsh(M).min() > 0
    for z0 in (None, 0.1 * np.ones(8), np.ones(8)):
        result = get_solver("pgs").solve(M, q, z0)
        assert result.ok and lcp_residual(M, q, result.z) <= 1e-8, result.describe()


def test_enum_takes_no_support_that_finalize_refuses():
    """A singular PSD problem whose entries span 1e-303 to 1 (found by
    test_psd_with_a_feasible_point with a random seed): at the problem's scale the support {0},
    with z_0 = 1.7e125, passes; in its own units row 5 is violated by 87 %, and finalize refused
    it (NOT_CONVERGED), ending the search. The LCP solver's enumeration now checks the rows as
    finalize does, and goes on to the solution z = e_5."""
    M = np.zeros((6, 6))
    M[0, 0] = 3.529284078401274e-251
    M[0, 5] = M[5, 0] = 5.940777792849413e-126
    M[3, 5] = M[5, 3] = 1.2621256555512617e-303
    M[5, 5] = 1.0
    q = np.array([-5.940777792849413e-126, 0.0, 0.0, -1.2621256555512617e-303, 0.0, -1.0])
    result = check("enum", M, q, frozenset({"any"}))
    np.testing.assert_array_equal(result.z, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("name", ["enum", "auto"])
def test_q_at_least_zero_is_answered_by_z_zero(name):
    """q = (0, 5e-324) with a skew M (found by test_psd_with_a_feasible_point with a random seed):
    z = 0 solves it; the unconstrained solution's support, tried first, gave another solution of
    the scaled problem, which underflowed to a few bits when mapped back, and finalize refused it.
    Where q >= 0 the enumeration now takes z = 0 first."""
    M, q = np.array([[0.0, 0.1484375], [-0.1484375, 0.0]]), np.array([0.0, 5e-324])
    result = check(name, M, q, frozenset({"any"}))
    assert result.z.tolist() == [0.0, 0.0] and result.iterations == 1


@pytest.mark.parametrize("name", ["enum", "auto", "lemke", "newton-fb", "newton-min"])
def test_a_row_in_other_units_is_solved_not_refused(name):
    """A P-matrix LCP with its third row scaled by 1e-11 (the same solution set): z = 0 passes a
    test at the problem's scale (row 3 looks like zero there) and misses finalize's, which
    measures each row in its own units. enum and the Newton methods stopped on z = 0 and were
    refused (NOT_CONVERGED); they now stop only where finalize's measure holds."""
    M0, q0 = np.array([[8.0, 0.0, 2.0], [-2.0, 2.0, -1.0], [2.0, 0.0, 3.0]]), np.array([3.0, 0.0, -2.0])
    D = np.array([1.0, 1.0, 1e-11])
    result = check(name, D[:, None] * M0, D * q0, frozenset({"P", "any"}))
    assert result.ok, result.describe()
    np.testing.assert_allclose(result.z, [0.0, 1.0 / 3.0, 2.0 / 3.0], rtol=1e-12, atol=1e-15)
