"""The compiled form of the semismooth Newton methods against their NumPy reference.

``newton-fb`` and ``newton-min`` run :func:`nsdyn.solvers.newton_kernel.newton_scaled`;
``NewtonFB._solve`` is the NumPy reference of the same method, which a subclass
that overrides ``_solve`` runs. The two must take the same steps: the same
status, step count and message, and answers equal to rounding (the sums are
loops in one and BLAS in the other, so not bitwise).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import Status, get_solver, lcp_residual
from nsdyn.solvers.newton import NewtonFB, NewtonMin

from nsdyn.contact_problem import ContactProblem


class ReferenceFB(NewtonFB):
    """``newton-fb`` on its NumPy reference."""

    def _solve(self, M, q, z0):
        return super()._solve(M, q, z0)


class ReferenceMin(NewtonMin):
    """``newton-min`` on its NumPy reference."""

    def _solve(self, M, q, z0):
        return super()._solve(M, q, z0)


PAIRS = [("newton-fb", ReferenceFB), ("newton-min", ReferenceMin)]


def fast_tol(result) -> float:
    """The ``tol`` of the solver that gave ``result`` (the defaults here)."""
    return get_solver(result.solver).options.tol


def assert_same_steps(fast, ref, M, q):
    """Same status, steps and message; ``z`` equal to rounding of the problem's size."""
    where = f"{fast.describe()} | reference {ref.describe()}"
    if not ref.ok:
        # a run that does not converge (no solution, a stationary point) amplifies the rounding
        # of its steps: its last iterate is no contract, the honesty of the status is
        assert np.all(np.isfinite(fast.z)), where
        assert not fast.ok or lcp_residual(M, q, fast.z) <= fast_tol(fast), where
        return
    assert fast.status is ref.status, where
    assert fast.iterations == ref.iterations, where
    assert fast.message == ref.message, where
    scale = max(1.0, float(np.max(np.abs(ref.z))) if ref.z.size else 1.0)
    n = q.size
    # rounding of a few Newton steps and of the final support solve: well below tol
    assert float(np.max(np.abs(fast.z - ref.z), initial=0.0)) <= 1e-9 * scale * max(n, 1), where


@st.composite
def lcps(draw):
    """Random LCPs: P-matrices (symmetric or not), singular PSD ones, and indefinite ones."""
    n = draw(st.integers(1, 7))
    entries = st.floats(-1.0, 1.0)
    A = np.array(draw(st.lists(entries, min_size=n * n, max_size=n * n))).reshape(n, n)
    B = np.array(draw(st.lists(entries, min_size=n * n, max_size=n * n))).reshape(n, n)
    kind = draw(st.sampled_from(["pd", "psd", "indefinite"]))
    if kind == "pd":
        M = A @ A.T + draw(st.floats(0.1, 2.0)) * np.eye(n) + draw(st.floats(0.0, 2.0)) * (B - B.T)
    elif kind == "psd":
        M = A[:, : max(1, n // 2)] @ A[:, : max(1, n // 2)].T
    else:
        M = A
    q = np.array(draw(st.lists(st.floats(-5.0, 5.0), min_size=n, max_size=n)))
    return M, q, kind


@pytest.mark.parametrize(("name", "reference"), PAIRS)
@settings(max_examples=25, deadline=None)
@given(problem=lcps(), warm=st.booleans())
def test_compiled_newton_takes_the_reference_steps(name, reference, problem, warm):
    """The same steps on P-matrices (a unique solution, a nonsingular Jacobian at it); honest
    statuses elsewhere, where a singular Jacobian or several solutions let the rounding of the
    sums (loops here, BLAS there) choose the path."""
    M, q, kind = problem
    z0 = np.abs(np.sin(np.arange(q.size) + 1.0)) if warm else None
    solver, ref_solver = get_solver(name), reference()
    assert solver.compiled_form() is not None and ref_solver.compiled_form() is None
    fast, ref = solver.solve(M, q, z0), ref_solver.solve(M, q, z0)
    if kind == "pd":
        assert fast.ok, fast.describe()
        assert_same_steps(fast, ref, M, q)
    for result in (fast, ref):
        assert np.all(np.isfinite(result.z)), result.describe()
        assert not result.ok or lcp_residual(M, q, result.z) <= solver.options.tol, result.describe()


@pytest.mark.parametrize(("name", "reference"), PAIRS)
@pytest.mark.parametrize("q0", [5.31483961e-137, 1e-300, 1.17549435e-38])
def test_a_warm_start_far_beyond_the_problems_scale_is_not_used(name, reference, q0):
    """LCP(1, q0) with a tiny q0 > 0 (z = 0) and a warm start of order one: scaled to order one
    the start is about 1 / q0, and Newton from there stopped at its iteration cap (or on a
    stationary point of the merit function). A start beyond ``START_LIMIT`` is not used, so the
    problem is solved as from a cold start, on both forms."""
    from nsdyn.solvers.kernels import START_LIMIT, usable_start

    M, q, z0 = np.array([[1.0]]), np.array([q0]), np.array([0.84])
    for solver in (get_solver(name), reference()):
        result = solver.solve(M, q, z0)
        assert result.ok and result.z.tolist() == [0.0], result.describe()
        assert result.iterations == solver.solve(M, q).iterations
    assert usable_start(np.array([START_LIMIT]), 1) and not usable_start(np.array([2 * START_LIMIT]), 1)
    assert not usable_start(np.array([np.nan]), 1)


@pytest.mark.parametrize(("name", "reference"), PAIRS)
def test_statuses_are_honest_on_infeasible_and_degenerate_problems(name, reference):
    # no solution: w = -z - 1 < 0 for every z >= 0
    M, q = np.array([[-1.0]]), np.array([-1.0])
    for solver in (get_solver(name), reference()):
        result = solver.solve(M, q)
        assert not result.ok and np.all(np.isfinite(result.z)), result.describe()
    fast, ref = get_solver(name).solve(M, q), reference().solve(M, q)
    assert fast.status is ref.status and fast.iterations == ref.iterations, fast.describe()
    # no solution either: z1 - z2 = -1 and -z1 + z2 = -1 cannot both hold with w >= 0
    M, q = np.array([[1.0, -1.0], [-1.0, 1.0]]), np.array([-1.0, -1.0])
    assert not get_solver(name).solve(M, q).ok
    # degenerate: z = w = 0 at the solution in every row (q = 0), and a redundant pair of rows
    M = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]])
    for q in (np.zeros(3), np.array([-1.0, -1.0, 0.0])):
        fast, ref = get_solver(name).solve(M, q), reference().solve(M, q)
        assert fast.ok, fast.describe()
        assert_same_steps(fast, ref, M, q)
    # an iteration cap is a cap, not a solution
    M, q = np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-1.0, -3.0])
    capped = get_solver(name, max_iter=1, polish=False).solve(M, q)
    assert capped.status is Status.MAX_ITERATIONS
    assert capped.message == reference(max_iter=1, polish=False).solve(M, q).message


@pytest.mark.parametrize(("name", "reference"), PAIRS)
def test_contact_form_warm_start_as_the_reference(name, reference):
    """``solve_contact`` maps the warm start to the LCP unknowns in both paths."""
    # two frictional contacts: 2 normal and 2 tangent rows of a positive definite Delassus matrix
    A = np.array([[1.0, 0.2, 0.3, -0.1], [0.2, 1.1, -0.3, 0.2], [0.1, -0.2, 0.9, 0.0], [0.3, 0.1, 0.0, 1.2]])
    c = np.array([-0.4, -0.1, 0.3, -0.2])
    problem = ContactProblem.from_arrays(A @ A.T, c, 2, mu=[0.5, 0.8], normal_of=[0, 1])
    cold = get_solver(name).solve_contact(problem)
    assert cold.ok, cold.describe()
    for warm in (None, cold.impulse, 0.9 * cold.impulse):
        fast, ref = get_solver(name).solve_contact(problem, warm), reference().solve_contact(problem, warm)
        assert fast.status is ref.status and fast.iterations == ref.iterations, fast.describe()
        scale = float(np.max(np.abs(ref.impulse)))
        np.testing.assert_allclose(fast.impulse, ref.impulse, rtol=0, atol=1e-9 * scale)
    assert get_solver(name).solve_contact(problem, cold.impulse).iterations <= cold.iterations
