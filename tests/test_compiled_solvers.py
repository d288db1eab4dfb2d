"""The compiled solvers (nsdyn.compiled.runtime) against the Python solvers, problem by problem.

The kernels run the compiled counterparts of ``enum``, ``lemke`` and ``pgs``;
they must do what the Python solvers do, to the bit: the same status, the same
impulses (or LCP solution), the same iteration count. These tests hand the
same random problems to both, including the degenerate ones that make the
solvers take their rarer branches (redundant contacts, a singular Delassus
matrix, friction bounds of zero or of 1e-8 beside bounds of order one, a
sign-dependent friction bound of a bilateral contact, entries 1e-14 beside
entries of 1). A change to a Python solver that the runtime does not follow
fails here first, with the problem that shows it. The problems have at most 7
LCP unknowns, the sizes for which :mod:`nsdyn.compiled.blas` reproduces
numpy's summation order (beyond, the two agree to rounding only).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import get_solver

import nsdyn
import nsdyn.compiled as compiled
import nsdyn.compiled.runtime as rt
from nsdyn.contact_problem import ContactProblem
from nsdyn.errors import ModelError, ParameterError

SOLVERS = compiled.SOLVERS
ENTRY = {"enum": rt.solve_contact_enum, "lemke": rt.solve_contact_lemke, "pgs": rt.solve_contact_pgs}


def run_compiled(name: str, problem: ContactProblem, warm=None):
    """``(status code, impulses, iterations)`` of the compiled ``name`` on ``problem``.

    ``warm``: the warm start (``impulse0``), zero if not given.
    """
    spec = compiled.solver_spec(name)
    m, nn = problem.size, problem.n_normal
    work = rt.make_work(max(m, 1))
    imp = np.zeros(m) if warm is None else np.array(warm, dtype=float)
    status, iterations = ENTRY[name](
        np.array(spec.options),
        m,
        nn,
        np.ascontiguousarray(problem.G, dtype=float),
        np.array(problem.c, dtype=float),
        np.array(problem.bilateral, dtype=np.bool_),
        np.array(problem.mu, dtype=float),
        np.array(problem.normal_of, dtype=np.int64),
        np.array(problem.bound, dtype=float),
        np.array(problem.sign, dtype=float),
        work,
        imp,
    )
    return int(status), imp, int(iterations)


def rebuild(problem: ContactProblem) -> str:
    """Python source that rebuilds ``problem`` exactly (for the failure messages)."""
    return (
        f"ContactProblem.from_arrays(np.array({problem.G.tolist()!r}), {problem.c.tolist()!r}, "
        f"{problem.n_normal}, bilateral={problem.bilateral.tolist()!r}, mu={problem.mu.tolist()!r}, "
        f"normal_of={problem.normal_of.tolist()!r}, bound={problem.bound.tolist()!r}, "
        f"sign={problem.sign.tolist()!r})"
    )


def assert_same(name: str, problem: ContactProblem, warm=None) -> None:
    """The compiled and the Python solver give the same answer on ``problem`` (from ``warm``)."""
    status, imp, iterations = run_compiled(name, problem, warm)
    try:
        sol = get_solver(name).solve_contact(problem, impulse0=warm)
    except ParameterError:
        assert status == rt.BAD_DATA, f"{name}: Python raised ParameterError, compiled status {status}"
        return
    except ModelError:
        assert status == rt.SINGULAR_BILATERAL, f"{name}: Python raised ModelError, compiled status {status}"
        return
    where = f"{name}: {sol.describe()}; problem: {rebuild(problem)}"
    assert rt.STATUS_NAMES[status] == sol.status.name, (where, imp)
    if sol.ok:
        np.testing.assert_array_equal(imp, sol.impulse, err_msg=where)
        assert iterations == sol.iterations, (where, iterations)


@st.composite
def delassus(draw, m, rank=None):
    """An SPD Delassus matrix, or a singular PSD one of rank ``rank`` (redundant contacts)."""
    k = m if rank is None else rank
    values = draw(st.lists(st.floats(-1.0, 1.0), min_size=m * k, max_size=m * k))
    J = np.array(values).reshape(m, k)
    if rank is None:
        G = 0.3 * (J @ J.T) / m + np.eye(m)
    else:
        G = J @ J.T
        if not np.any(G):
            G = np.ones((m, m))
    return G * 10.0 ** draw(st.sampled_from([-6, -3, 0, 2]))


def velocities(draw, m):
    values = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=m, max_size=m)))
    zero = np.array(draw(st.lists(st.booleans(), min_size=m, max_size=m)))
    values[zero] = 0.0  # resting contacts: c = 0 exactly
    return values * 10.0 ** draw(st.sampled_from([-9, -2, 0, 1]))


@st.composite
def contact_problems(draw):
    kinds = ["frictionless", "redundant", "coulomb", "given-bound", "bilateral", "bilateral-friction"]
    kind = draw(st.sampled_from(kinds))
    # at most 7 LCP unknowns: the sizes for which nsdyn.compiled.blas reproduces numpy's sums
    nc = draw(st.integers(1, 3 if kind in ("frictionless", "redundant", "bilateral") else 2))
    if kind == "frictionless":
        G = draw(delassus(nc))
        return ContactProblem.from_arrays(G, velocities(draw, nc), nc)
    if kind == "redundant":
        G = draw(delassus(nc + 1, rank=draw(st.integers(1, nc))))
        return ContactProblem.from_arrays(G, velocities(draw, nc + 1), nc + 1)
    if kind == "bilateral":
        G = draw(delassus(nc + 1))
        bilateral = [True] + [False] * nc
        return ContactProblem.from_arrays(G, velocities(draw, nc + 1), nc + 1, bilateral=bilateral)
    mu = np.array(draw(st.lists(st.floats(0.05, 0.5), min_size=nc, max_size=nc)))
    if kind == "bilateral-friction":
        # a rail: the first contact bilateral, its friction bounded by mu |Lambda_N| with a guessed sign
        G = draw(delassus(2 * nc))
        bilateral = [True] + [False] * (nc - 1)
        sign = np.array(draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=nc, max_size=nc)))
        return ContactProblem.from_arrays(
            G, velocities(draw, 2 * nc), nc, bilateral=bilateral, mu=mu, normal_of=np.arange(nc), sign=sign
        )
    G = draw(delassus(2 * nc))
    c = velocities(draw, 2 * nc)
    if kind == "coulomb":
        return ContactProblem.from_arrays(G, c, nc, mu=mu, normal_of=np.arange(nc))
    p_scale = float(np.max(np.abs(c))) / float(np.max(np.diag(G))) or 1.0
    bound = np.array(draw(st.lists(st.sampled_from([0.0, 1e-8, 0.3, 1.0]), min_size=nc, max_size=nc)))
    return ContactProblem.from_arrays(G, c, nc, mu=mu, normal_of=np.full(nc, -1), bound=bound * p_scale)


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=60, deadline=None)
@given(problem=contact_problems())
def test_compiled_solver_equals_python(name, problem):
    assert_same(name, problem)


@settings(max_examples=60, deadline=None)
@given(problem=contact_problems(), noise=st.floats(-0.5, 0.5))
def test_compiled_pgs_with_a_warm_start_equals_python(problem, noise):
    """PGS from a warm start near the solution (as the stepper hands it the last step's impulses)."""
    try:
        reference = get_solver("enum").solve_contact(problem)
    except (ParameterError, ModelError):
        return
    warm = reference.impulse * (1.0 + noise) if reference.ok else np.ones(problem.size)
    assert_same("pgs", problem, warm)


@pytest.mark.parametrize("name", SOLVERS)
def test_known_hard_problems(name):
    """Problems that took the solvers into rare branches (see tests/test_solvers_*.py)."""
    problems = [
        # a bilateral frictional contact answered inexactly, polished through the standard form
        ContactProblem.from_arrays(
            np.eye(2), [-0.00981, 3.001], 1, bilateral=[True], mu=[0.4], normal_of=[0]
        ),
        # a tangent bound of 5.5e-7 beside a separating contact
        ContactProblem.from_arrays(
            np.array(
                [
                    [1.075e-03, 0.0, 0.0, 7.5e-05],
                    [0.0, 1.0e-03, 0.0, 0.0],
                    [0.0, 0.0, 1.0e-03, 0.0],
                    [7.5e-05, 0.0, 0.0, 1.075e-03],
                ]
            ),
            [0.01, 0.0, 0.0, 0.0],
            2,
            mu=[0.25, 0.25],
            normal_of=[-1, -1],
            bound=[0.0, 5.54461812e-07],
        ),
        # two identical contacts (a singular Delassus matrix), approaching
        ContactProblem.from_arrays(np.ones((2, 2)), [-1.0, -1.0], 2),
        # a block on two corners with friction: redundant in the normal direction
        ContactProblem.from_arrays(
            np.array(
                [[2.0, 0.0, 1.0, 1.0], [0.0, 2.0, 1.0, 1.0], [1.0, 1.0, 2.0, 2.0], [1.0, 1.0, 2.0, 2.0]]
            ),
            [-1.0, -1.0, 0.5, 0.5],
            2,
            mu=[0.3, 0.3],
            normal_of=[0, 1],
        ),
    ]
    for problem in problems:
        assert_same(name, problem)


def run_lcp_compiled(name: str, M: np.ndarray, q: np.ndarray):
    """``(status name, z, iterations)`` of the compiled LCP solver ``name``."""
    spec = compiled.solver_spec(name)
    n = q.size
    work = rt.make_work(n)
    o = spec.options
    if name == "enum":
        status, it = rt.enum_lcp(M, q, n, o[0], int(o[1]), o[2] != 0.0, work)
    else:
        status, it = rt.lemke_lcp(M, q, n, o[0], int(o[1]), o[2], int(o[3]), o[4] != 0.0, work)
    return int(status), work[1][3][:n].copy(), int(it)


@st.composite
def lcps(draw):
    """Symmetric PSD LCPs of rank up to n, with tiny entries and a q of mixed magnitudes."""
    n = draw(st.integers(1, 4))
    k = draw(st.integers(1, n))
    values = draw(st.lists(st.floats(-1.0, 1.0), min_size=n * k, max_size=n * k))
    A = np.array(values).reshape(n, k)
    A[np.abs(A) < 1e-3] = 0.0
    tiny = draw(st.sampled_from([1.0, 2.0**-23, 1e-10]))
    A[0] *= tiny  # a row tiny beside the others
    M = A @ A.T
    x = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)))
    x[x < 0.3] = 0.0
    q = -(M @ x) + np.array(draw(st.lists(st.sampled_from([0.0, 0.0, 1.0, 1e-15]), min_size=n, max_size=n)))
    return M, q


@pytest.mark.parametrize("name", ["enum", "lemke"])
@settings(max_examples=80, deadline=None)
@given(problem=lcps())
def test_compiled_lcp_solver_equals_python(name, problem):
    M, q = problem
    status, z, it = run_lcp_compiled(name, M, q)
    result = get_solver(name).solve(M, q)
    assert rt.STATUS_NAMES[status] == result.status.name, (name, result.describe(), z)
    if result.ok:
        np.testing.assert_array_equal(z, result.z, err_msg=result.describe())
        assert it == result.iterations


def test_lemke_ray_where_zero_solves_the_problem_compiled():
    """The problem of test_lemke_ray_where_zero_solves_the_problem, compiled."""
    M = np.zeros((5, 5))
    M[0, 0], M[0, 1], M[1, 0], M[1, 1] = 1.0, -(2.0**-23), -(2.0**-23), 2.0**-46
    q = np.array([1.0 + 2.0**-23, -(2.0**-46), 0.0, 0.0, 0.0])
    status, z, _ = run_lcp_compiled("lemke", M, q)
    assert rt.STATUS_NAMES[status] == "SOLVED"
    np.testing.assert_array_equal(z, get_solver("lemke").solve(M, q).z)


@st.composite
def point_mass_scenes(draw):
    """A point mass under gravity in a corner: a floor and a wall, both with friction.

    Random mass and initial state (at the corner, on the floor, at the wall, in
    the air): impacts, sliding, sticking and resting contacts, one or both
    active, the contact problems that the kernels unroll (``enum``) or solve at
    run time (``lemke``, ``pgs``). The mass scales every Delassus matrix alike,
    so the structure of the kernel (down to the pivot order of the unrolled
    LU factors) does not change and each solver compiles one kernel; random
    friction coefficients are covered problem by problem above.
    """
    b = nsdyn.SceneBuilder("point mass in a corner")
    floor_pt = b.fixed_point()
    wall_pt = b.fixed_point(x=-1.0)
    m = draw(st.floats(0.1, 5.0))
    body = b.point_mass("m", mass=m, x="x", y="y")
    for name, pt, normal, eps, mu in (
        ("floor", floor_pt, (0.0, 1.0), 0.5, 0.5),
        ("wall", wall_pt, (1.0, 0.0), 0.3, 1.2),
    ):
        b.unilateral(name, b.gap(name, pt, body.point(), normal=normal), restitution=eps, friction=mu)
    b.constant_force("gravity", {"y": -m * 9.81})
    b.initial(
        q={"x": draw(st.sampled_from([-1.0, -0.999, -0.9])), "y": draw(st.sampled_from([0.0, 0.001, 0.05]))},
        u={"x": draw(st.floats(-3.0, 3.0)), "y": draw(st.floats(-3.0, 1.0))},
    )
    return b.build()


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25, deadline=None)
@given(scene=point_mass_scenes())
def test_compiled_simulation_equals_python_on_random_scenes(name, scene):
    """Whole trajectories (300 steps of 1 ms) of the compiled and the Python path, bit for bit."""
    kw = dict(dt=1e-3, steps=300, solver=name, record_impulses=True)
    try:
        ref = nsdyn.simulate(scene, **kw)
    except nsdyn.StepFailure as failure:
        with pytest.raises(nsdyn.StepFailure) as fast_failure:
            compiled.simulate(scene, **kw)
        assert fast_failure.value.t == failure.t
        return
    fast = compiled.simulate(scene, **kw)
    assert fast.settings["path"] == "compiled"
    for field in ("t", "q", "u", "impulse_normal", "impulse_tangent", "active"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(ref, field), err_msg=field)
    assert fast.stats == ref.stats
