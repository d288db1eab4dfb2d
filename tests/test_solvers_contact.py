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
from nsdyn.solvers import Status, available, get_solver, solver_class
from nsdyn.solvers.base import refine_contact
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
    _agrees_with_enum(name, kind, problem, 1e-5)


def _agrees_with_enum(name: str, kind: str, problem: ContactProblem, atol: float) -> None:
    """``name`` solves ``problem`` where it must, and what it solves agrees with enum.

    ``atol`` is relative to the problem's impulse scale ``p_ref``.
    """
    reference = get_solver("enum").solve_contact(problem)
    assert reference.ok, reference.describe()
    solver = get_solver(name)
    sol = solver.solve_contact(problem)
    if _must_solve(name, kind):
        assert sol.ok, f"{kind}: {sol.describe()}"
    if sol.ok:
        _, p_ref = problem.scales()
        assert sol.residual <= solver.options.tol
        np.testing.assert_allclose(sol.impulse, reference.impulse, atol=atol * max(p_ref, 1e-300), rtol=0)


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


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize(
    ("impulse0", "message"),
    [
        ([1.0], r"`impulse0` must have shape \(2,\), one impulse \[N s\] per row of the contact problem, got "
         r"shape \(1,\)"),
        ([1.0, 0.0, 0.0], r"must have shape \(2,\).*got shape \(3,\)"),
        ([[1.0, 0.0]], r"must have shape \(2,\).*got shape \(1, 2\)"),
        ([np.nan, 0.0], r"`impulse0` holds a non-finite value"),
        ([1.0, np.inf], r"`impulse0` holds a non-finite value"),
        (["a", "b"], r"`impulse0` must be an array of real numbers"),
    ],
)
def test_a_bad_warm_start_is_refused_naming_it(name, impulse0, message):
    """Every solver checks ``impulse0`` alike (a wrong length was dropped without a word)."""
    from nsdyn.errors import ParameterError

    with pytest.raises(ParameterError, match=message):
        get_solver(name).solve_contact(_one_contact_with_friction(), impulse0=impulse0)
    # the right one is taken
    sol = get_solver(name).solve_contact(_one_contact_with_friction(), impulse0=[1.0, -0.3])
    if sol.ok:
        np.testing.assert_allclose(sol.impulse, [1.0, -0.3], atol=1e-6)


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


def test_pgs_at_its_sweep_cap_accepts_a_last_iterate_that_solves():
    """A sweep that lands on the solution has a large change; at the cap its iterate is checked
    (it was refused as MAX_ITERATIONS with residual 0), in both forms."""
    one_sweep = get_solver("pgs", max_iter=1)
    problem = ContactProblem.from_arrays(np.array([[2.0]]), np.array([-1.0]), 1, names=["floor"])
    sol = one_sweep.solve_contact(problem)
    assert sol.ok and sol.iterations == 1, sol.describe()
    np.testing.assert_allclose(sol.impulse, [0.5])
    lcp = one_sweep.solve(np.array([[2.0]]), np.array([-1.0]))
    assert lcp.status is Status.SOLVED and lcp.iterations == 1 and lcp.z[0] == 0.5
    # an iterate that does not solve still ends at the cap
    coupled = np.array([[2.0, 1.0], [1.0, 2.0]])
    assert one_sweep.solve(coupled, np.array([-1.0, -1.0])).status is Status.MAX_ITERATIONS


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


# A rigid box on a frictional floor (mu = 0.3) on its two lower corners, one step's problem
# captured from test_contact_laws_and_energy_at_every_step[qp:daqp] (rows: normal left,
# normal right, tangent left, tangent right). The Tresca fixed point of the QP family stopped
# with the tangent impulses bounded by the normal impulses of the round before: qp:daqp,
# qp:highs, qp:osqp-native and qp:scs reported SOLVED (residual 2.8e-7 < tol 1e-6) with
# |Lambda_T| above mu Lambda_N by 2.8e-7 P_ref; qp:piqp with friction="alternate" raised
# (it updated PIQP's read-only answer in place).
BOX_ON_TWO_CORNERS_G = np.array(
    [
        [3.399835477151225, -1.3999999859036536, -1.2001233745161481, -1.1997943570112914],
        [-1.3999999859036536, 3.400164505933159, 1.2002056429887087, 1.1998766029296977],
        [-1.2001233745161481, 1.2002056429887087, 1.6001645228487749, 1.5999999859036538],
        [-1.1997943570112912, 1.1998766029296977, 1.5999999859036538, 1.599835494066841],
    ]
)
BOX_ON_TWO_CORNERS_C = np.array(
    [0.057486591124241725, -0.02959163070038146, -0.4744472321474947, -0.4744432528084121]
)
FRICTION_CASES = [(name, {}) for name in SOLVERS] + [
    (name, {"friction": "alternate"}) for name in SOLVERS if issubclass(solver_class(name), QPSolver)
]


@pytest.mark.parametrize(
    ("name", "options"),
    FRICTION_CASES,
    ids=[n + "".join(f"-{v}" for v in o.values()) for n, o in FRICTION_CASES],
)
def test_solved_impulses_satisfy_the_friction_cone(name, options):
    """An answer reported solved is inside the cone of its own normal impulses.

    The natural-map residual accepts a violation of the bound up to ``tol``;
    the cone and the sign of the normal impulses are held to 1e-9 P_ref, as in
    the stepping property tests.
    """
    problem = ContactProblem.from_arrays(
        BOX_ON_TWO_CORNERS_G,
        BOX_ON_TWO_CORNERS_C,
        2,
        mu=[0.3, 0.3],
        normal_of=[0, 1],
        names=["box_left", "box_right", "box_left", "box_right"],
    )
    assert get_solver("enum").solve_contact(problem).ok
    sol = get_solver(name, **options).solve_contact(problem)
    if not sol.ok:
        assert sol.status is not Status.SOLVED
        return
    _, p_ref = problem.scales()
    lam_n, lam_t = sol.impulse[:2], sol.impulse[2:]
    assert np.all(lam_n >= -1e-9 * p_ref), lam_n
    excess = np.abs(lam_t) - problem.friction_bound(sol.impulse)
    assert np.all(excess <= 1e-9 * p_ref), f"|Lambda_T| - mu Lambda_N = {excess / p_ref} P_ref"


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize(("bound", "slip"), [(0.0, -0.01), (1e-8, 0.01)], ids=["zero-bound", "tiny-bound"])
def test_degenerate_contact_with_a_tiny_given_bound(name, bound, slip):
    """Resting (xi_N = 0 at Lambda_N = 0) and sliding against a given bound of 0 or 1e-8 N s.

    Found by test_contact_problems_agree_with_enum with random seeds. The normal
    row is degenerate (Lambda_N = xi_N = 0), where the interior-point backends
    stop at Lambda_N ~ 2e-5 P_ref. Zero bound: in the standard form the sliding
    row's xi_L has the block [0], and the support solve replaced the candidate's
    xi_L by the minimum-norm 0 (qp:clarabel not solved). Bound 1e-8 (1.25e-9
    P_ref): Clarabel stops "almost solved", which qpsolvers reports as no
    solution, and the iterate was thrown away (qp:clarabel not solved).
    """
    problem = ContactProblem.from_arrays(
        1e-3 * np.eye(2), np.array([0.0, slip]), 1, mu=[0.25], normal_of=[-1], bound=[bound]
    )
    _agrees_with_enum(name, "given-bound", problem, 1e-9)


@pytest.mark.parametrize("name", SOLVERS)
def test_standard_form_answers_are_checked_against_the_contact_laws(name):
    """Three frictional contacts, two coupled: SOLVED means a contact residual within ``tol``.

    ``newton-min`` solved the standard form to its LCP residual 1e-10 after 51
    gradient steps, and the impulses had a contact residual of 1.1e-10: reported
    solved beyond its tolerance, because the default ``solve_contact`` did not
    check the contact residual.
    """
    G = 1e-3 * np.eye(6)
    G[0, 0] = G[1, 1] = 1.05e-3
    G[0, 1] = G[1, 0] = -5e-5
    c = np.array([0.0, -0.01, 0.0, 0.0, 0.0, -0.01])
    problem = ContactProblem.from_arrays(G, c, 3, mu=[0.25, 0.25, 0.25], normal_of=[0, 1, 2])
    solver = get_solver(name)
    sol = solver.solve_contact(problem)
    assert sol.residual == problem.residual(sol.impulse)
    if sol.ok:
        assert sol.residual <= solver.options.tol


@pytest.mark.parametrize("name", SOLVERS)
def test_weakly_coupled_resting_contact(name):
    """Two resting contacts (c = 0), one coupled to the loaded third by G_01 = -2e-7 / kg.

    Found by test_contact_problems_agree_with_enum[qp:piqp] with a random seed.
    Lambda_1 = 1.4e-4 N s is small; PIQP stopped with Lambda_1 and xi_1 both
    about 1e-4 in residual units, one support solve dropped row 1 (residual
    2e-5 > tol), and a second one, on the signs of the first, is exact.
    """
    G = np.array(
        [[1.10000038e-03, -1.953125e-07, -1e-04], [-1.953125e-07, 1.2e-03, 0.0], [-1e-04, 0.0, 1.1e-03]]
    )
    problem = ContactProblem.from_arrays(G, np.array([0.0, 0.0, -0.01]), 3)
    _agrees_with_enum(name, "frictionless", problem, 1e-5)


@pytest.mark.parametrize("name", SOLVERS)
def test_small_penetrating_velocity_is_not_left_behind(name):
    """A tangent impulse at its tiny given bound (9e-8 N s) pushes a free contact at -9e-13 m/s.

    Found by test_contact_problems_agree_with_enum with a random seed: the
    first support ``enum`` accepted left that normal row at -tol in the units of
    the standard form, which is 1.1e-10 > tol in the units of the contact
    residual (the standard form is scaled by its largest entry, here the other,
    9 N s, bound). Solvers exact for every LCP must solve it in contact units.
    """
    G = np.diag([1.01992188e-03, 1e-03, 1.09375e-03, 1e-03])
    G[0, 2] = G[2, 0] = -9.375e-06
    problem = ContactProblem.from_arrays(
        G,
        np.array([0.0, 0.0, -0.01, 0.0]),
        2,
        mu=[0.25, 0.25],
        normal_of=[-1, -1],
        bound=[9.14285714e-08, 9.14285714],
    )
    solver = get_solver(name)
    sol = solver.solve_contact(problem)
    if "any" in solver_class(name).exact_for:
        assert sol.ok, sol.describe()
    if sol.ok:
        assert sol.residual <= solver.options.tol
        assert sol.impulse[0] > 0.0  # xi_N = 0 needs a normal impulse


def test_polishing_recomputes_the_bilateral_impulses():
    """A bilateral frictional contact (the rail model), answered 1e-9 off by a QP backend.

    In the standard form the bilateral impulse is eliminated, and the LCP
    unknowns of this answer, z = 0, solve the LCP exactly: the support solve
    keeps z, and the polished impulses must still be mapped back from it
    (qp:highs at tol 1e-12 stalled at residual 2.5e-10 when they were not).
    """
    problem = ContactProblem.from_arrays(
        np.eye(2), [-0.00981, 3.001], 1, bilateral=[True], mu=[0.4], normal_of=[0]
    )
    inexact = np.array([0.0098099990190001, -0.00392399960760004])
    assert problem.residual(inexact) > 1e-10
    refined = refine_contact(problem, inexact)
    assert problem.residual(refined) <= 1e-15
    np.testing.assert_allclose(refined, [0.00981, -0.003924], rtol=1e-14)
