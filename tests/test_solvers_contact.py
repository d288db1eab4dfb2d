"""Contact problems built by hand, solved by every available solver and compared with enum.

With a positive definite Delassus matrix the frictionless problem, the problem
with given friction bounds and the problem with bilateral rows have one
solution; with Coulomb friction bounded by the unknown normal impulses so has
the problem for a small enough friction coefficient (here mu <= 0.3 and a
diagonally dominant G). Every solver that reports SOLVED must agree with enum.
Solvers that are exact in contact form must solve: the QP family on problems
with known bounds, and every solver declared exact for "any".
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import available, get_solver, solver_class
from nsdyn.solvers.qp import QPSolver

from nsdyn.contact_problem import ContactProblem

SOLVERS = available()


@st.composite
def delassus(draw, m):
    """A diagonally dominant SPD Delassus matrix [1/kg] of a random mass scale."""
    values = draw(st.lists(st.floats(-1.0, 1.0), min_size=m * m, max_size=m * m))
    A = np.array(values).reshape(m, m)
    G = 0.3 * (A @ A.T) / m + np.eye(m)
    return G * 10.0 ** draw(st.sampled_from([-3, 0, 2]))


def velocities(draw, m):
    values = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=m, max_size=m)))
    return values * 10.0 ** draw(st.sampled_from([-2, 0, 1]))


@st.composite
def contact_problems(draw):
    kind = draw(st.sampled_from(["frictionless", "coulomb", "given-bound", "bilateral"]))
    nc = draw(st.integers(1, 3))
    if kind == "frictionless":
        G = draw(delassus(nc))
        return kind, ContactProblem.from_arrays(G, velocities(draw, nc), nc)
    if kind == "bilateral":
        G = draw(delassus(nc + 1))
        bilateral = [True] + [False] * nc
        return kind, ContactProblem.from_arrays(G, velocities(draw, nc + 1), nc + 1, bilateral=bilateral)
    G = draw(delassus(2 * nc))
    c = velocities(draw, 2 * nc)
    mu = np.array(draw(st.lists(st.floats(0.05, 0.3), min_size=nc, max_size=nc)))
    if kind == "coulomb":
        return kind, ContactProblem.from_arrays(G, c, nc, mu=mu, normal_of=np.arange(nc))
    p_scale = float(np.max(np.abs(c))) / float(np.max(np.diag(G)))
    bound = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=nc, max_size=nc))) * p_scale
    return kind, ContactProblem.from_arrays(G, c, nc, mu=mu, normal_of=np.full(nc, -1), bound=bound)


def _must_solve(name: str, kind: str) -> bool:
    cls = solver_class(name)
    if "any" in cls.exact_for:
        return True
    return issubclass(cls, QPSolver) and kind != "coulomb" and "symmetric-pd" in cls.exact_for


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25)
@given(case=contact_problems())
def test_contact_problems_agree_with_enum(name, case):
    kind, problem = case
    reference = get_solver("enum").solve_contact(problem)
    assert reference.ok, reference.describe()
    solver = get_solver(name)
    sol = solver.solve_contact(problem)
    if _must_solve(name, kind):
        assert sol.ok, f"{kind}: {sol.describe()}"
    if sol.ok:
        _, p_ref = problem.scales()
        assert sol.residual <= solver.options.tol
        np.testing.assert_allclose(sol.impulse, reference.impulse, atol=1e-5 * max(p_ref, 1e-300), rtol=0)


def _one_contact_with_friction(mu=0.3, c=(-1.0, 2.0)):
    return ContactProblem.from_arrays(np.eye(2), np.array(c), 1, mu=[mu], normal_of=[0])


@pytest.mark.parametrize("name", SOLVERS)
def test_sliding_contact_hand_solution(name):
    """One contact, unit Delassus: Lambda_N = 1, sliding, Lambda_T = -mu Lambda_N."""
    sol = get_solver(name).solve_contact(_one_contact_with_friction())
    if sol.ok:
        np.testing.assert_allclose(sol.impulse, [1.0, -0.3], atol=1e-6)


@pytest.mark.parametrize("name", SOLVERS)
def test_separating_contact_gives_zero_impulse(name):
    sol = get_solver(name).solve_contact(_one_contact_with_friction(c=(0.5, -3.0)))
    assert sol.ok, sol.describe()
    np.testing.assert_allclose(sol.impulse, 0.0, atol=1e-9)


def test_pgs_reports_a_zero_delassus_diagonal():
    G = np.array([[1.0, 0.0], [0.0, 0.0]])
    problem = ContactProblem.from_arrays(G, np.array([-1.0, -1.0]), 2, names=["floor", "wall"])
    sol = get_solver("pgs").solve_contact(problem)
    assert sol.status.name == "NUMERICAL_FAILURE"
    assert "'wall'" in sol.message and "diagonal" in sol.message


def test_pgs_warm_start_from_the_solution_takes_one_sweep():
    problem = _one_contact_with_friction()
    pgs = get_solver("pgs")
    cold = pgs.solve_contact(problem)
    warm = pgs.solve_contact(problem, impulse0=cold.impulse)
    assert warm.ok and warm.iterations == 1 <= cold.iterations


@pytest.mark.parametrize("strategy", ["tresca", "alternate"])
def test_qp_friction_strategies(strategy):
    name = next((n for n in SOLVERS if issubclass(solver_class(n), QPSolver)), None)
    if name is None:
        pytest.skip("no QP backend installed")
    W = np.array([[1.0, 0.2, 0.0, 0.1], [0.0, 1.0, 0.3, 0.0], [0.2, 0.0, 1.0, 0.4], [0.0, 0.1, 0.0, 1.0]])
    problem = ContactProblem.from_arrays(W @ W.T, np.array([-1.0, -0.5, 2.0, -1.5]), 2, mu=[0.3, 0.2])
    sol = get_solver(name, friction=strategy).solve_contact(problem)
    ref = get_solver("enum").solve_contact(problem)
    assert sol.ok, sol.describe()
    np.testing.assert_allclose(sol.impulse, ref.impulse, atol=1e-7)
