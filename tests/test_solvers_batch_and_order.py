"""The batched entry point, enumeration's search order and the ``auto`` solver.

The solvers come from the registry (:func:`nsdyn.solvers.available`). No
timings here: the speed is measured by ``benchmarks/solver_overhead.py`` and
``benchmarks/compare_solvers.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import Status, available, get_solver
from nsdyn.solvers.base import LCPBatchResult, lcp_residual

from nsdyn.contact_problem import ContactProblem
from nsdyn.errors import ParameterError

SOLVERS = available()


@st.composite
def pd_batches(draw):
    """``k`` LCPs of one size with positive definite matrices (unique solutions)."""
    n = draw(st.integers(1, 6))
    k = draw(st.integers(1, 4))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1.0, 1.0, (k, n, n))
    M = A @ A.transpose(0, 2, 1) + 0.5 * np.eye(n)
    q = rng.uniform(-3.0, 3.0, (k, n))
    return M, q


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=5, deadline=None)
@given(batch=pd_batches())
def test_a_batch_gives_the_single_solves(name, batch):
    M, q = batch
    solver = get_solver(name)
    out = solver.solve_batch(M, q)
    assert isinstance(out, LCPBatchResult)
    assert len(out) == q.shape[0] and out.z.shape == q.shape and out.w.shape == q.shape
    for i in range(q.shape[0]):
        one = solver.solve(M[i], q[i])
        assert out.statuses[i] is one.status
        assert out.iterations[i] == one.iterations
        # the unique solution: the two answers agree to rounding (tolerance relative to the data)
        scale = max(1.0, float(np.max(np.abs(one.z))))
        if one.ok:
            np.testing.assert_allclose(out.z[i], one.z, atol=1e-7 * scale)
            atol = 1e-9 * max(1.0, np.abs(q[i]).max())
            np.testing.assert_allclose(out.w[i], M[i] @ out.z[i] + q[i], atol=atol)
            assert out.residuals[i] == pytest.approx(lcp_residual(M[i], q[i], out.z[i]), abs=1e-12)
        assert out.result(i).status is one.status
    assert np.array_equal(out.ok, np.array([s.ok for s in out.statuses]))


@pytest.mark.parametrize("name", SOLVERS)
def test_a_batch_names_its_bad_problem(name):
    M = np.stack([np.eye(2), np.eye(2)])
    q = np.array([[-1.0, 1.0], [np.nan, 0.0]])
    with pytest.raises(ParameterError, match=r"problem 1 .*`q` holds a NaN"):
        get_solver(name).solve_batch(M, q)
    with pytest.raises(ParameterError, match=r"`M` has shape"):
        get_solver(name).solve_batch(np.eye(2), q)


def test_a_batch_takes_warm_starts_of_its_shape():
    M = np.stack([np.eye(2)] * 3)
    q = -np.ones((3, 2))
    out = get_solver("enum").solve_batch(M, q, z0=np.ones((3, 2)))
    assert np.all(out.ok) and np.all(out.iterations == 1)
    with pytest.raises(ParameterError, match="`z0` has shape"):
        get_solver("enum").solve_batch(M, q, z0=np.ones(2))


def _pd(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1.0, 1.0, (n, n))
    return A @ A.T + n * np.eye(n), rng


@pytest.mark.parametrize("n", [3, 9, 12])
def test_enum_finds_a_full_support_solution_first(n):
    """lcp_trivial's kind: z = -M^-1 q > 0, found by the unconstrained guess (1 support, not 2^n)."""
    M, _ = _pd(n, n)
    q = -M @ np.linspace(1.0, 2.0, n)
    result = get_solver("enum").solve(M, q)
    assert result.ok and result.iterations == 1
    np.testing.assert_allclose(result.z, np.linspace(1.0, 2.0, n), rtol=1e-10)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 8))
def test_enum_with_the_solution_as_warm_start_tries_one_support(seed, n):
    """The same solution class as Lemke's (unique solution of a P-matrix LCP), and a warm start
    on the solution's support makes it one support solve."""
    M, rng = _pd(n, seed)
    q = rng.uniform(-2.0, 2.0, n)
    cold = get_solver("enum").solve(M, q)
    reference = get_solver("lemke").solve(M, q)
    assert cold.ok and reference.ok
    np.testing.assert_allclose(cold.z, reference.z, atol=1e-9 * max(1.0, np.abs(reference.z).max()))
    warm = get_solver("enum").solve(M, q, z0=cold.z)
    assert warm.ok and warm.iterations == 1
    np.testing.assert_allclose(warm.z, cold.z, atol=1e-12 * max(1.0, np.abs(cold.z).max()))


@pytest.mark.parametrize("n", [1, 3, 6])
def test_enum_tries_each_support_once_on_an_infeasible_problem(n):
    """w = -z - 1 < 0 for every z >= 0: the worst case, 2^n supports, none twice."""
    result = get_solver("enum").solve(-np.eye(n), -np.ones(n))
    assert result.status is Status.INFEASIBLE
    assert result.iterations == 2**n


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 7))
def test_enum_on_degenerate_problems_still_returns_a_solution(seed, n):
    """Singular PSD matrices with q from a known solution: several solutions, any one will do."""
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1.0, 1.0, (n, max(1, n - 1)))
    M = A @ A.T
    z = np.where(rng.random(n) < 0.5, rng.uniform(0.1, 2.0, n), 0.0)
    w = np.where(z > 0, 0.0, rng.uniform(0.0, 2.0, n))
    q = w - M @ z
    result = get_solver("enum").solve(M, q)
    assert result.ok
    assert lcp_residual(M, q, result.z) <= 1e-10


def test_enum_refuses_a_large_problem_and_names_the_alternatives():
    result = get_solver("enum").solve(np.eye(17), -np.ones(17))
    assert result.status is Status.TOO_LARGE
    for other in available():
        if other != "enum":
            assert other in result.message


def test_auto_enumerates_small_problems_and_pivots_on_large_ones():
    auto = get_solver("auto")
    small, _ = _pd(auto.options.enum_below, 1)
    large, _ = _pd(auto.options.enum_below + 1, 2)
    r_small = auto.solve(small, -np.ones(small.shape[0]))
    r_large = auto.solve(large, -np.ones(large.shape[0]))
    assert r_small.ok and r_small.message == "by enumeration" and auto.method(small.shape[0]) == "enum"
    assert r_large.ok and r_large.message == "by Lemke's method" and auto.method(large.shape[0]) == "lemke"
    # the same answers as the methods it runs
    np.testing.assert_allclose(r_small.z, get_solver("enum").solve(small, -np.ones(small.shape[0])).z)
    np.testing.assert_allclose(r_large.z, get_solver("lemke").solve(large, -np.ones(large.shape[0])).z)


def test_auto_settles_by_enumeration_what_lemke_leaves_on_a_ray(siconos_dir):
    """lcp_CPS_3: Lemke's method ends on a secondary ray although a solution exists."""
    from nsdyn.lcpfile import read_lcp

    lcp = read_lcp(siconos_dir / "lcp_CPS_3.dat")
    M, q = lcp.M, lcp.q
    assert not get_solver("lemke").solve(M, q).ok
    result = get_solver("auto", enum_below=0).solve(M, q)
    assert result.ok and result.message == "by enumeration after Lemke's method failed"
    assert lcp_residual(M, q, result.z) <= 1e-10


def test_auto_options_are_checked():
    with pytest.raises(ParameterError, match="enum_below"):
        get_solver("auto", enum_below=20, enum_max_size=16)


def test_auto_warm_starts_the_contact_solve_from_the_last_impulses():
    """A frictional contact pair, one contact sliding (6 LCP unknowns, enumerated here): many
    supports cold, one with the last step's impulses."""
    G = np.array([[1.0, 0.2, 0.0, 0.1], [0.2, 1.0, 0.1, 0.0], [0.0, 0.1, 1.0, 0.2], [0.1, 0.0, 0.2, 1.0]])
    c = np.array([-1.0, -0.8, 2.0, -0.02])
    problem = ContactProblem.from_arrays(G, c, 2, mu=[0.5, 0.5], normal_of=[0, 1])
    auto = get_solver("auto", enum_below=6)
    cold = auto.solve_contact(problem)
    warm = auto.solve_contact(problem, impulse0=cold.impulse)
    assert cold.ok and warm.ok
    assert cold.iterations > 1 and warm.iterations == 1
    np.testing.assert_allclose(warm.impulse, cold.impulse, atol=1e-10 * np.abs(cold.impulse).max())


def _balls_on_the_floor(count: int):
    """``count`` point masses falling onto the floor side by side: ``count`` frictionless contacts."""
    import nsdyn

    b = nsdyn.SceneBuilder("balls on the floor")
    floor = b.fixed_point()
    for k in range(count):
        ball = b.point_mass(f"m{k}", mass=1.0 + 0.1 * k, x=f"x{k}", y=f"y{k}")
        b.unilateral(f"floor{k}", b.gap(f"floor{k}", floor, ball.point(), normal=(0.0, 1.0)), restitution=0.5)
        b.constant_force(f"gravity{k}", {f"y{k}": -(1.0 + 0.1 * k) * 9.81})
    b.initial(q={f"y{k}": 0.0 for k in range(count)}, u={f"y{k}": -1.0 for k in range(count)})
    return b.build()


def test_a_step_enum_refuses_names_the_alternatives_and_auto_takes():
    import nsdyn

    scene = _balls_on_the_floor(17)
    with pytest.raises(nsdyn.StepFailure, match="other solvers: .*auto"):
        nsdyn.simulate(scene, dt=1e-3, steps=2, solver="enum")
    result = nsdyn.simulate(scene, dt=1e-3, steps=2, solver="auto", record_impulses=True)
    # Newton's impact law: each ball leaves at 0.5 m/s (restitution 0.5); the impulse is
    # m (1 + 0.5) m/s plus the step's weight m g dt [N s]
    np.testing.assert_allclose(result.u[1][1::2], 0.5, rtol=1e-12)
    mass = 1.0 + 0.1 * np.arange(17)
    np.testing.assert_allclose(result.impulse_normal[0], mass * (1.5 + 9.81e-3), rtol=1e-12)


def test_no_read_only_array_reaches_a_compiled_solver():
    """numba compiles a function again for a read-only argument, and a later call with a writable
    one may run either version, whichever the process loaded first (and numba's cache holds):
    the answers then depended on the calls before them, by rounding. Every array handed to the
    compiled solvers is writable: a read-only M, q, z0 or warm start is copied, and the Python
    stepper's first step (no warm start) and later ones (warm) call one version."""
    import sys

    import numba
    from numba.core.dispatcher import Dispatcher

    import nsdyn

    M = np.array([[2.0, 1.0], [1.0, 2.0]])
    q = np.array([-1.0, 1.0])
    frozen = [a.copy() for a in (M, q)]
    for a in frozen:
        a.setflags(write=False)
    for name in ("lemke", "pgs", "enum"):
        solver = get_solver(name)
        a, b = solver.solve(*frozen), solver.solve(M, q)
        np.testing.assert_array_equal(a.z, b.z)
        warm = np.zeros(2)
        warm.setflags(write=False)
        solver.solve(M, q, warm)
    box = nsdyn.SceneBuilder("box")
    body = box.rigid_body("box", 1.0, 0.01, x="x", y="y", angle="th")
    for i, dx in enumerate((-0.1, 0.1)):
        box.unilateral(f"c{i}", box.gap(f"c{i}", box.fixed_point(), body.point(dx, -0.05)), friction=0.3)
    box.constant_force("gravity", {"y": -9.81})
    box.initial(q={"y": 0.06, "th": 0.1})
    nsdyn.simulate(box.build(), dt=1e-3, steps=100, solver="lemke")
    problem = ContactProblem.from_arrays(M, q, 2)
    impulse0 = np.zeros(2)
    impulse0.setflags(write=False)
    get_solver("lemke").solve_contact(problem, impulse0=impulse0)
    modules = [m for name, m in list(sys.modules.items()) if name.split(".")[0] in ("nsdyn", "solvers")]
    dispatchers = {id(d): d for m in modules for d in vars(m).values() if isinstance(d, Dispatcher)}
    assert len(dispatchers) > 20
    for dispatcher in dispatchers.values():
        for signature in dispatcher.signatures:
            read_only = [t for t in signature if isinstance(t, numba.types.Array) and not t.mutable]
            assert not read_only, (dispatcher.py_func.__qualname__, signature)
