"""The standard-form LCP of the contact problem solves the contact laws."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from nsdyn.solvers import get_solver

from nsdyn.contact_problem import ContactProblem


def problem(G, c, n_normal, bilateral=None, mu=(), normal_of=(), bound=(), sign=None):
    nt = len(mu)
    return ContactProblem(
        G=np.asarray(G, float),
        c=np.asarray(c, float),
        n_normal=n_normal,
        bilateral=np.zeros(n_normal, bool) if bilateral is None else np.asarray(bilateral, bool),
        mu=np.asarray(mu, float),
        normal_of=np.asarray(normal_of, np.int64),
        bound=np.asarray(bound, float) if len(bound) else np.zeros(nt),
        sign=np.ones(nt) if sign is None else np.asarray(sign, float),
        names=tuple(f"c{i}" for i in range(n_normal + nt)),
    )


def solve(p):
    return get_solver("enum").solve_contact(p)


def test_single_frictionless_contact_closed_form():
    p = problem([[2.0]], [-3.0], 1)
    sol = solve(p)
    assert sol.ok
    assert sol.impulse == pytest.approx([1.5], rel=1e-14)
    assert solve(problem([[2.0]], [3.0], 1)).impulse == pytest.approx([0.0])


@pytest.mark.parametrize(("c_t", "expected"), [(-1.0, 0.5), (-0.1, 0.05), (0.4, -0.2), (3.0, -0.5)])
def test_given_friction_bound_is_a_clip(c_t, expected):
    # a bilateral normal row decoupled from a tangent row with a given bound 0.5
    p = problem(np.diag([1.0, 2.0]), [0.0, c_t], 1, bilateral=[True], mu=[0.5], normal_of=[-1], bound=[0.5])
    sol = solve(p)
    assert sol.ok
    assert sol.impulse[1] == pytest.approx(float(np.clip(-c_t / 2.0, -0.5, 0.5)), rel=1e-13)
    assert sol.impulse[1] == pytest.approx(expected)


def test_block_on_floor_slides_or_sticks():
    # one point mass m = 1 on the floor: G = I; c_N = -g dt (weight), c_T = v (slip velocity)
    g_dt, mu = 0.01, 0.5
    for v, sticks in ((0.001, True), (0.1, False)):
        sol = solve(problem(np.eye(2), [-g_dt, v], 1, mu=[mu], normal_of=[0]))
        assert sol.ok
        assert sol.impulse[0] == pytest.approx(g_dt)
        expected = -v if sticks else -mu * g_dt
        assert sol.impulse[1] == pytest.approx(expected)


def test_bilateral_normal_of_either_sign():
    for c_n in (-0.3, 0.3):
        sol = solve(problem([[1.0]], [c_n], 1, bilateral=[True]))
        assert sol.ok
        assert sol.impulse[0] == pytest.approx(-c_n)


def test_redundant_bilateral_constraints_are_a_clear_error():
    from nsdyn.errors import ModelError

    p = problem(np.ones((2, 2)), [-1.0, -1.0], 2, bilateral=[True, True])
    with pytest.raises(ModelError, match=r"bilateral constraints \['c0', 'c1'\] are redundant"):
        p.to_lcp()


@st.composite
def contact_problems(draw):
    n_contacts = draw(st.integers(1, 3))
    n = draw(st.integers(2, 6))
    W = draw(arrays(float, (n, 2 * n_contacts), elements=st.floats(-1, 1)))
    masses = draw(arrays(float, n, elements=st.floats(0.1, 10)))
    friction = draw(st.lists(st.sampled_from([0.0, 0.3, 1.0]), min_size=n_contacts, max_size=n_contacts))
    bilateral = draw(st.lists(st.booleans(), min_size=n_contacts, max_size=n_contacts))
    given_bound = draw(st.lists(st.booleans(), min_size=n_contacts, max_size=n_contacts))
    frictional = [i for i in range(n_contacts) if friction[i] > 0]
    cols = list(range(n_contacts)) + [n_contacts + i for i in frictional]
    Wa = W[:, cols]
    G = Wa.T @ np.diag(1 / masses) @ Wa + 1e-3 * np.eye(len(cols))  # well posed
    c = draw(arrays(float, len(cols), elements=st.floats(-1, 1)))
    normal_of = [(-1 if given_bound[i] else i) for i in frictional]
    bound = [0.2 if given_bound[i] else 0.0 for i in frictional]
    # a bilateral frictional contact needs its normal-impulse sign; the stepper retries both
    return problem(
        G,
        c,
        n_contacts,
        bilateral=bilateral,
        mu=[friction[i] for i in frictional],
        normal_of=normal_of,
        bound=bound,
    )


@given(p=contact_problems())
def test_lcp_solution_satisfies_the_contact_laws(p):
    """Whatever enum finds on the standard form solves the laws in contact form."""
    sol = solve(p)
    if not sol.ok:
        # only the sign guess of a bilateral frictional contact may make it unsolvable
        has_bilateral_friction = np.any(p.bilateral[p.normal_of[p.normal_of >= 0]]) if p.n_tangent else False
        assert has_bilateral_friction
        flipped = ContactProblem(**{**p.__dict__, "sign": -p.sign})
        sol = solve(flipped)
        p = flipped
        if not sol.ok:
            return  # both signs: several bilateral frictional contacts with mixed signs
    assert p.residual(sol.impulse) <= 1e-9
    xi = p.velocities(sol.impulse)
    nn = p.n_normal
    uni = ~p.bilateral
    v_ref, p_ref = p.scales()
    assert np.all(sol.impulse[:nn][uni] >= -1e-9 * p_ref)
    assert np.all(xi[:nn][uni] >= -1e-9 * v_ref)
    assert np.all(np.abs(xi[:nn][~uni]) <= 1e-9 * v_ref)
    beta = p.friction_bound(sol.impulse)
    assert np.all(np.abs(sol.impulse[nn:]) <= beta + 1e-9 * p_ref)
