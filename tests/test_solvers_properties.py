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
from nsdyn.solvers import Status, available, get_solver, solver_class
from nsdyn.solvers.base import lcp_residual, lcp_scale, lcp_scales
from nsdyn.solvers.kernels import NOT_FINITE

SOLVERS = available()


def _flush(values, tiny):
    """Entries below ``tiny`` in magnitude set to zero (no-op for ``tiny`` = 0)."""
    values = np.array(values, dtype=float)
    values[np.abs(values) < tiny] = 0.0
    return values


def _matrix(draw, n, low=-1.0, high=1.0, tiny=0.0):
    values = draw(st.lists(st.floats(low, high), min_size=n * n, max_size=n * n))
    return _flush(values, tiny).reshape(n, n)


@st.composite
def p_matrix_lcps(draw, tiny=0.0):
    """``A A^T + d I`` (symmetric PD) or that plus a skew part (nonsymmetric, PD symmetric part).

    ``tiny``: drawn entries below it in magnitude are zero (for problems that
    must survive scaling by 1e-270 without underflow).
    """
    n = draw(st.integers(1, 8))
    A = _matrix(draw, n, tiny=tiny)
    d = draw(st.floats(0.2, 2.0))
    M = A @ A.T + d * np.eye(n)
    symmetric = draw(st.booleans())
    if not symmetric:
        B = _matrix(draw, n, tiny=tiny)
        M = M + draw(st.floats(0.1, 2.0)) * (B - B.T)
    # no subnormal entries: the solution of LCP(0.75, -5e-324) is 6.6e-324, between two subnormals,
    # and no double meets a relative tolerance there (test_a_solution_finer_than_the_doubles_...)
    q = _flush(draw(st.lists(st.floats(-10.0, 10.0, allow_subnormal=False), min_size=n, max_size=n)), tiny)
    classes = {"P", "monotone", "copositive-plus", "any"}
    if symmetric:
        classes |= {"symmetric-pd", "symmetric-psd"}
    return M, q, classes


@st.composite
def psd_feasible_lcps(draw, tiny=0.0):
    """Singular ``A A^T`` (rank < n), possibly plus a skew part, with q from a known solution."""
    n = draw(st.integers(2, 8))
    k = draw(st.integers(1, n - 1))
    A = _matrix(draw, n, tiny=tiny)[:, :k]
    M = A @ A.T
    symmetric = draw(st.booleans())
    if not symmetric:
        B = _matrix(draw, n, tiny=tiny)
        M = M + (B - B.T)
    # no entries at the end of the doubles (products of tiny drawn entries): there ``M z`` of the
    # known solution rounds to a neighbouring subnormal, and that row's w is off by half its
    # size, which no solver's row-wise measure calls solved (as for p_matrix_lcps' q)
    M[np.abs(M) < 2.0**-960] = 0.0
    support = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    z = np.where(support, np.array(draw(st.lists(st.floats(0.1, 3.0), min_size=n, max_size=n))), 0.0)
    w = np.where(support, 0.0, _flush(draw(st.lists(st.floats(0.0, 3.0), min_size=n, max_size=n)), tiny))
    q = w - M @ z
    classes = {"monotone", "copositive-plus", "any"}
    if symmetric:
        classes.add("symmetric-psd")
    return M, q, classes


def _check_answer(result, M, q, tol):
    """An answer called solved solves the LCP within ``tol``, up to the rounding of evaluating
    ``w = M z + q`` (a solution on a nearly singular block is large, and ``w`` is the small
    difference of its large terms: that rounding, ``n eps sum_j |M_ij z_j|``, no solver can beat).

    ``tol`` is relative to the scale the solvers measure in (``lcp_residual``): the power of two
    nearest to ``max |q|``, up to twice it (``|min(z, w)| = 3.1e-10`` is within 1e-10 of
    ``q`` of size 3, scaled by 4), and at least 1 (an absolute floor on order-one data)."""
    scale = max(lcp_scale(M, q), lcp_scales(M, q)[1])
    z, w = result.z, M @ result.z + q
    rounding = (q.size + 1) * np.finfo(float).eps * (np.abs(M) @ np.abs(z) + np.abs(q))
    assert np.all(np.isfinite(z))
    assert np.all(z >= -tol * scale)
    assert np.all(w >= -tol * scale - rounding)
    assert np.all(np.abs(np.minimum(z, w)) <= tol * scale + rounding)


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
def test_a_solution_finer_than_the_doubles_is_reported_not_solved(name):
    """LCP(0.75, -5e-324): the solution 6.6e-324 lies between two subnormal doubles, so no answer
    meets a relative tolerance; every solver says so (not SOLVED), with a finite answer."""
    result = get_solver(name).solve(np.array([[0.75]]), np.array([-5e-324]))
    assert not result.ok and result.status is not Status.SOLVED
    assert np.all(np.isfinite(result.z)) and np.all(np.isfinite(result.w)) and np.isfinite(result.residual)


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


def test_lemke_on_a_problem_below_its_pivot_tolerance():
    """M = diag(eps, 0), q = (-eps, 0) with eps = 1.3e-313 (subnormal): solved by z = (1, t).

    Found by test_psd_with_a_feasible_point[lemke]: every entry was below the
    absolute pivot floor of the tableau, so Lemke ended on a false secondary
    ray, and enum and newton "solved" it with z = 0, because a residual
    absolute in q accepted w = (-eps, 0). Scaled to order one the problem is
    M = diag(1, 0), q = (-1, 0).
    """
    eps = 1.32231767e-313
    M, q = np.array([[eps, 0.0], [0.0, 0.0]]), np.array([-eps, 0.0])
    classes = {"symmetric-psd", "monotone", "copositive-plus", "any"}
    for name in SOLVERS:
        result = _run(name, M, q, classes)
        if result.ok:
            assert result.z[0] == pytest.approx(1.0, rel=1e-12), name
            assert lcp_residual(M, q, result.z) <= get_solver(name).options.tol, name
    assert get_solver("lemke").solve(M, q).ok


def test_lemke_ray_at_a_point_that_solves_the_problem():
    """Row 0 is 1e-311 beside row 1 of order one: Lemke's path ends on a ray at z0 = 2e-311.

    M = a a^T with a = (4.4e-156, 1) and q = (-1.9e-311, 1), solved by z = (1, 0)
    (found by test_psd_with_a_feasible_point[lemke] with a random seed). The entry of
    the entering column in row 0 is below the pivot tolerance, so the ray is false: its
    last point z = 0 is within tol (w_0 = -1.9e-311), and polishing it gives (1, 0).
    """
    M = np.array([[1.94310739e-311, 4.40806918e-156], [4.40806918e-156, 1.0]])
    q = np.array([-1.94310739e-311, 1.0])
    result = _run("lemke", M, q, {"symmetric-psd", "monotone", "copositive-plus", "any"})
    assert result.ok and "secondary ray" in result.message
    np.testing.assert_allclose(result.z, [1.0, 0.0], rtol=1e-12, atol=0)
    unpolished = get_solver("lemke", polish=False).solve(M, q)
    assert unpolished.ok and np.array_equal(unpolished.z, [0.0, 0.0])  # the last point of the path


def test_lemke_ray_where_zero_solves_the_problem():
    """M = a a^T with a = (1, -2^-23) padded with zero rows, q = (1 + 2^-23, -2^-46, 0, 0, 0).

    Found by test_psd_with_a_feasible_point[lemke] with a random seed: the entry
    2^-46 of the entering column is below the pivot tolerance, the path ends on a
    ray at a point with residual 1.2e-7, but z = 0 is within tol (w_1 = -2^-46),
    and polishing it gives the exact solution z = (0, 1, 0, 0, 0).
    """
    M = np.zeros((5, 5))
    M[0, 0], M[0, 1], M[1, 0], M[1, 1] = 1.0, -(2.0**-23), -(2.0**-23), 2.0**-46
    q = np.array([1.0 + 2.0**-23, -(2.0**-46), 0.0, 0.0, 0.0])
    result = _run("lemke", M, q, {"symmetric-psd", "monotone", "copositive-plus", "any"})
    assert result.ok and "z = 0 solves" in result.message
    np.testing.assert_allclose(result.z, [0.0, 1.0, 0.0, 0.0, 0.0], rtol=1e-12, atol=0)
    assert lcp_residual(M, q, result.z) == 0.0


@st.composite
def magnitudes(draw):
    """Factors ``a``, ``b`` > 0 from about 1e-270 to 1e290, with ``b / a`` within about 1e-250 .. 1e250.

    Returns ``(a, b, exact)``; ``exact`` when both are powers of two. With the
    entries of :func:`p_matrix_lcps` and :func:`psd_feasible_lcps` drawn at
    ``tiny=1e-6`` (nonzero entries then exceed about 1e-28, cancellation
    included) neither ``a M``, ``b q`` nor ``z b / a`` under- or overflows.
    """
    if draw(st.booleans()):
        k_a = draw(st.integers(-890, 960))
        k_b = draw(st.integers(max(-890, k_a - 830), min(960, k_a + 830)))
        return 2.0**k_a, 2.0**k_b, True
    log_a = draw(st.floats(-270.0, 290.0))
    log_b = draw(st.floats(max(-270.0, log_a - 250.0), min(290.0, log_a + 250.0)))
    return 10.0**log_a, 10.0**log_b, False


def _check_scaled(name, problem, factors):
    """LCP(a M, b q) is solved by ``z b / a`` whenever LCP(M, q) is solved by ``z``.

    By powers of two the scaling is exact, so the solver sees the very same
    scaled problem and must return the very same answer, scaled, whatever it is.
    By other factors the data are rounded: a solver must then solve the problem
    if it is exact for its class, and any answer it calls solved must, mapped
    back, solve LCP(M, q) (the residual is relative to the data).
    """
    M, q, classes = problem
    a, b, exact = factors
    reference = get_solver(name).solve(M, q)
    solver = get_solver(name)  # a fresh one: the -native QP members keep the last set-up
    scaled = solver.solve(a * M, b * q)
    where = f"a = {a:.3g}, b = {b:.3g}: {scaled.describe()} (unscaled: {reference.describe()})"
    if exact:
        assert scaled.status is reference.status, where
        assert scaled.iterations == reference.iterations, where
        expected = reference.z * (b / a)
        diverged = NOT_FINITE in scaled.message or NOT_FINITE in reference.message
        if not diverged and np.all(np.isfinite(expected)):
            # (a diverged iterate near the end of the double range overflows in one unit and not
            # in the other, and is then reported as zero; its status, a failure, is compared
            # above)
            assert np.array_equal(scaled.z, expected), where
    if solver_class(name).exact_for & classes:
        assert scaled.ok, where
    if not scaled.ok:
        assert scaled.status.name != "SOLVED"
        return None
    back = scaled.z * (a / b)
    assert np.all(np.isfinite(back))
    # the residual is relative to the powers of two nearest to max|M| and max|q|: the same
    # for factors that are powers of two, within a factor 4 for others, plus the rounding of
    # a M and b q: the solver solved the rounded data, whose w differs from that of LCP(M, q)
    # by a few units in the last place of the terms |M_ij z_j|, which the residual counts
    # relative to max|q| (large where the answer lies far out on an unbounded set of
    # solutions of a singular M: z ~ 5e15 for entries and q of order one)
    rounding = 0.0
    if not exact:
        terms = float(np.abs(M).max() * np.abs(back).max())
        rounding = 4 * len(q) * np.finfo(float).eps * terms / (float(np.abs(q).max()) or 1.0)
    assert lcp_residual(M, q, back) <= (1.0 if exact else 4.0) * solver.options.tol + rounding + 1e-12, where
    return reference, back


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25)
@given(problem=p_matrix_lcps(tiny=1e-6), factors=magnitudes())
def test_scaled_p_matrix_lcps_have_the_scaled_solution(name, problem, factors):
    """One solution: ``z`` of LCP(a M, b q) is ``z b / a`` of LCP(M, q)."""
    checked = _check_scaled(name, problem, factors)
    if checked is not None and checked[0].ok:
        reference, back = checked
        tol = get_solver(name).options.tol
        scale = max(1.0, float(np.max(np.abs(reference.z))))
        assert np.max(np.abs(back - reference.z)) <= max(1e-7, 1e3 * tol) * scale


@pytest.mark.parametrize("name", SOLVERS)
@settings(max_examples=25)
@given(problem=psd_feasible_lcps(tiny=1e-6), factors=magnitudes())
def test_scaled_psd_lcps_are_solved(name, problem, factors):
    """Many solutions: the one found for LCP(a M, b q), times a / b, solves LCP(M, q)."""
    _check_scaled(name, problem, factors)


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


@settings(max_examples=30)
@given(problem=st.one_of(p_matrix_lcps(), psd_feasible_lcps()))
def test_enumeration_keeps_the_polished_point_without_polishing_it(problem):
    """``enum`` skips the polish where its support solve would repeat the accepted one
    (``_support_kept``): the answer is the polished one, to rounding, with the same count."""
    from nsdyn.solvers.enumeration import enum_search
    from nsdyn.solvers.kernels import refine_scaled, scale_lcp

    M, q, _ = problem
    Ms, qs, _, _ = scale_lcp(M, q)
    n = q.size
    for guesses in (True, False):
        polished, plain = np.zeros(n), np.zeros(n)
        code, tries, _ = enum_search(np.array([1e-10, 16.0, 1.0]), Ms, qs, np.empty(0), polished, guesses)
        code2, tries2, _ = enum_search(np.array([1e-10, 16.0, 0.0]), Ms, qs, np.empty(0), plain, guesses)
        assert (code, tries) == (code2, tries2)
        if code == 0:
            refine_scaled(Ms, qs, plain)
        scale = max(1.0, float(np.max(np.abs(plain), initial=0.0)))
        np.testing.assert_allclose(polished, plain, rtol=0.0, atol=1e-12 * scale)


# An SPD LCP of order 8 (cond 175) and Clarabel's answer to its QP: within Clarabel's
# tolerances, but with z_3 = 6.1e-5 above w_3 = 2.5e-6 where the solution has z_3 = 0 (and
# a degenerate row 5), so its support is wrong on row 3.
_IP_M = np.array([
    [0.6298993219096235, 0.19245002977890849, -0.15192011241576797, -0.00029476385727920912,
     -0.2062925932193923, -0.07355586245961658, -0.042007638248116416, 0.27556244070787145],
    [0.19245002977890849, 0.48122012758722643, -0.12351924312109348, 0.20742963173325246,
     0.2014100154477089, 0.15805483337321297, -0.012851252644417896, -0.04679879145573198],
    [-0.15192011241576797, -0.12351924312109348, 0.37212243921041116, -0.05580940839286396,
     0.22687085238017454, 0.015528814154908675, -0.1352639511023301, -0.36034176272972135],
    [-0.00029476385727920912, 0.20742963173325246, -0.05580940839286396, 0.25350949194976746,
     0.2957408310470534, -0.01650149375965988, -0.04741508340162164, -0.07399655680266971],
    [-0.2062925932193923, 0.2014100154477089, 0.22687085238017454, 0.2957408310470534,
     0.8243327156088338, -0.032572358159718845, -0.15732494219438423, -0.2770677529803578],
    [-0.07355586245961658, 0.15805483337321297, 0.015528814154908675, -0.01650149375965988,
     -0.032572358159718845, 0.39215526828229313, 0.12228955743880175, -0.16552149352457055],
    [-0.042007638248116416, -0.012851252644417896, -0.1352639511023301, -0.04741508340162164,
     -0.15732494219438423, 0.12228955743880175, 0.14598780588985427, 0.13320961332755957],
    [0.27556244070787145, -0.04679879145573198, -0.36034176272972135, -0.07399655680266971,
     -0.2770677529803578, -0.16552149352457055, 0.13320961332755957, 0.638880625120107],
])
_IP_Q = np.array([-1.0795329216932232, -0.817144158016202, 0.1816455397694758, -0.25963654210956755,
                  -0.2288420615107596, -0.03907916471636727, 0.15569150836441792, -0.25873153741578186])
_IP_Z = np.array([1.421806570665191, 1.2716700449115477, 0.8097313825062165, 6.076909234400292e-05,
                  0.26406526398496455, 5.750753368042271e-05, 0.09039356747542332, 0.4372716673413168])


def test_refinement_corrects_a_wrong_support_whose_first_solve_is_worse():
    """The support solve of an interior-point answer that holds a row with ``z_i > w_i`` where
    the solution has ``z_i = 0`` is worse than the answer (it pushes ``z_i`` below zero); the
    active-set iteration goes on from it and reaches the solution, instead of returning the
    answer unrefined."""
    from nsdyn.solvers.base import refine_on_support

    assert lcp_residual(_IP_M, _IP_Q, _IP_Z) > 1e-6  # the answer misses the QP family's tol
    z = refine_on_support(_IP_M, _IP_Q, _IP_Z)
    assert lcp_residual(_IP_M, _IP_Q, z) <= 1e-15
    assert z[3] == 0.0 and z[5] == 0.0


@pytest.mark.skipif("qp:clarabel" not in available(), reason="clarabel is not installed")
def test_clarabel_solves_the_spd_problem_whose_answer_has_a_wrong_support():
    """qp:clarabel claims symmetric positive definite matrices; on this one its answer had
    a wrong support, and the polish left it at residual 6e-6 > tol (NOT_CONVERGED)."""
    result = get_solver("qp:clarabel").solve(_IP_M, _IP_Q)
    assert result.ok
    assert result.residual <= 1e-15


@st.composite
def rank_deficient_systems(draw):
    """A square ``B`` of order n and rank k <= n (singular values 1 to 1e3 and zeros), and ``r``."""
    n = draw(st.integers(1, 7))
    k = draw(st.integers(0, n))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    s = np.zeros(n)
    s[:k] = 10.0 ** rng.uniform(0.0, 3.0, k)
    scale = 10.0 ** draw(st.integers(-12, 12))
    return scale * (U * s) @ V.T, scale * rng.standard_normal(n), k


@settings(max_examples=40)
@given(system=rank_deficient_systems())
def test_the_least_squares_solve_is_the_minimum_norm_solution(system):
    """``lstsq_min_norm`` (the singular-block solve of the refinement, plain loops) gives the
    minimum-norm least-squares solution and the rank, as LAPACK's ``gelsd`` does, to rounding."""
    from nsdyn.solvers.kernels import lstsq_min_norm

    B, r, k = system
    x = np.full(r.size, np.nan)
    rank = lstsq_min_norm(B, r, 1e-9, x)
    ref, _, ref_rank, _ = np.linalg.lstsq(B, r, rcond=1e-9)
    assert rank == ref_rank == k
    if k == 0:
        np.testing.assert_array_equal(x, 0.0)
        return
    nB, nr = np.linalg.norm(B, 2), np.linalg.norm(r)
    # |x| <= |r| / s_min with s_min >= 1e-3 |B| (the drawn spectrum)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * nr / nB)
    # the normal equations hold
    np.testing.assert_allclose(B.T @ (B @ x - r), 0.0, atol=1e-9 * nB * nr)
    B0 = B.copy()
    lstsq_min_norm(B, r, 1e-9, x)
    np.testing.assert_array_equal(B, B0)
