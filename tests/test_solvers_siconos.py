"""The Siconos LCP collection as an oracle for every available solver.

For each file the expected outcome of each solver is derived from the math,
not copied from a run:

- the matrix classes of each file are computed here from M (symmetric,
  positive (semi)definite symmetric part, P-matrix by principal minors,
  nonpositive diagonal entries); the only infeasible file is
  ``lcp_Pang_isolated_sol_perturbed`` (README; enum confirms it);
- a solver must solve a solvable problem of a class it declares exact for
  (``exact_for``; ``enum`` within its ``max_size``), and nobody may claim a
  solution of the infeasible one;
- PGS cannot start on a zero or negative diagonal entry, the QP family
  refuses a matrix whose symmetric part is indefinite (nonconvex QP), enum
  refuses n > max_size: those must fail;
- two facts of Lemke's method with the covering vector e, known from the
  literature and the Siconos runs (README): it ends on a secondary ray on the
  bimatrix game CPS_3, and it solves tobenna (126 pivots in Siconos).

Anything else is "no claim", but an answer reported solved must still be one.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from nsdyn.solvers import available, get_solver, solver_class
from nsdyn.solvers.base import lcp_scale
from nsdyn.solvers.lemke import Lemke
from nsdyn.solvers.pgs import PGS
from nsdyn.solvers.qp import QPSolver

from nsdyn.lcpfile import read_lcp

FILES = [
    "lcp_CPS_1",
    "lcp_CPS_2",
    "lcp_CPS_3",
    "lcp_CPS_4",
    "lcp_CPS_4bis",
    "lcp_CPS_5",
    "lcp_Pang_isolated_sol",
    "lcp_Pang_isolated_sol_perturbed",
    "lcp_deudeu",
    "lcp_deudeu_block",
    "lcp_enum_fails",
    "lcp_exp_murty",
    "lcp_exp_murty2",
    "lcp_inf_sol_perturbed",
    "lcp_mmc",
    "lcp_ortiz",
    "lcp_ortiz_block",
    "lcp_tobenna",
    "lcp_trivial",
    "lcp_trivial_block",
]
INFEASIBLE = {"lcp_Pang_isolated_sol_perturbed"}
#: Facts about Lemke's method with covering vector e (see the module docstring).
LEMKE_FACTS = {"lcp_CPS_3": False, "lcp_tobenna": True}


def matrix_classes(M: np.ndarray) -> set[str]:
    """The classes of ``exact_for`` that M belongs to, computed from M."""
    n = M.shape[0]
    scale = max(1.0, float(np.max(np.abs(M))))
    sym = np.max(np.abs(M - M.T)) <= 1e-12 * scale
    eig = float(np.linalg.eigvalsh((M + M.T) / 2)[0])
    classes = {"any"}
    if eig >= -1e-12 * scale:
        classes |= {"monotone", "copositive-plus"}  # PSD matrices are copositive-plus
        if sym:
            classes.add("symmetric-psd")
    if eig > 1e-12 * scale:
        classes.add("P")  # a positive definite symmetric part makes a P-matrix
        if sym:
            classes.add("symmetric-pd")
    elif n <= 12 and np.min(np.diag(M)) > 0:
        minors = (
            np.linalg.det(M[np.ix_(s, s)])
            for k in range(1, n + 1)
            for s in itertools.combinations(range(n), k)
        )
        if all(d > 0 for d in minors):
            classes.add("P")
    return classes


def expected(name: str, lcp, classes: set[str]) -> bool | None:
    """True: must solve; False: must not; None: no claim."""
    cls = solver_class(name)
    solver = get_solver(name)
    if lcp.name in INFEASIBLE:
        return False
    if issubclass(cls, PGS) and np.min(np.diag(lcp.M)) <= 0:
        return False
    if issubclass(cls, QPSolver) and "monotone" not in classes:
        return False
    max_size = getattr(solver.options, "max_size", None)
    if max_size is not None and lcp.size > max_size:
        return False
    if issubclass(cls, Lemke) and lcp.name in LEMKE_FACTS:
        return LEMKE_FACTS[lcp.name]
    if cls.exact_for & classes:
        return True
    return None


@pytest.fixture(scope="module")
def collection(siconos_dir):
    return {name: read_lcp(siconos_dir / f"{name}.dat") for name in FILES}


def test_the_collection_is_complete(siconos_dir):
    assert sorted(p.stem for p in siconos_dir.glob("*.dat")) == sorted(FILES)


def test_computed_classes_match_the_readme(collection):
    assert "symmetric-pd" in matrix_classes(collection["lcp_mmc"].M)
    assert "P" in matrix_classes(collection["lcp_ortiz"].M)
    assert "P" in matrix_classes(collection["lcp_exp_murty"].M)  # triangular, unit diagonal
    assert "symmetric-psd" in matrix_classes(collection["lcp_CPS_1"].M)
    assert "monotone" not in matrix_classes(collection["lcp_CPS_3"].M)


@pytest.mark.parametrize("name", available())
def test_solver_on_the_collection(name, collection):
    solver = get_solver(name)
    failures = []
    for file, lcp in collection.items():
        classes = matrix_classes(lcp.M)
        result = solver.solve(lcp.M, lcp.q)
        if result.ok:
            scale = lcp_scale(lcp.M, lcp.q)
            w = lcp.M @ result.z + lcp.q
            assert np.min(result.z) >= -solver.options.tol * scale, file
            assert np.min(w) >= -solver.options.tol * scale, file
            assert np.max(np.abs(np.minimum(result.z, w))) <= solver.options.tol * scale, file
        want = expected(name, lcp, classes)
        if want is not None and want != result.ok:
            failures.append(f"{file}: expected {'solved' if want else 'not solved'}, got {result.describe()}")
    assert not failures, "\n".join(failures)


def test_known_solutions(collection):
    """Solutions stated in the README."""
    lemke = get_solver("lemke")
    cases = {
        "lcp_deudeu": [4 / 3, 7 / 3],
        "lcp_ortiz": [2 / 3, 0, 1 / 3, 0],
        "lcp_CPS_2": [0, 1, 3],
        "lcp_CPS_4": [2, 2, 2, 92],
        "lcp_CPS_4bis": [3, 3, 0, 83],
        "lcp_exp_murty2": [0, 0, 0, 0, 0, 64],
        "lcp_trivial": [1 / i for i in range(1, 10)],
    }
    for file, z in cases.items():
        lcp = collection[file]
        result = lemke.solve(lcp.M, lcp.q)
        assert result.ok, file
        np.testing.assert_allclose(result.z, z, atol=1e-9, err_msg=file)


def test_murty_needs_exponentially_many_pivots(collection):
    lcp = collection["lcp_exp_murty2"]
    result = get_solver("lemke").solve(lcp.M, lcp.q)
    assert result.ok and result.iterations == 2**6
