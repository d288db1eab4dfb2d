"""The solver registry, third-party solvers, the ``nsdyn solvers`` and ``nsdyn lcp`` commands."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import inspect
import json
import re

import numpy as np
import pytest
from nsdyn.solvers import LCPSolver, Status, available, get_solver, registered, solver_class

from nsdyn import cli, solvers
from nsdyn.commands import lcp as lcp_command
from nsdyn.commands import solvers as solvers_command
from nsdyn.errors import FileFormatError, ParameterError, SolverNotFound


class ThirdPartySolver(LCPSolver):
    """A solver from elsewhere: z = max(0, -q) (right for diagonal M = I)."""

    name = "third-party"

    @dataclasses.dataclass(frozen=True)
    class Options:
        tol: float = 1e-10

    def _solve(self, M, q, z0):
        return np.maximum(0.0, -q), Status.SOLVED, 1, ""


@pytest.fixture
def clean_registry(monkeypatch):
    """A private copy of the registry, with entry points not yet loaded."""
    monkeypatch.setattr(solvers, "_REGISTRY", dict(solvers._BUILTIN))
    monkeypatch.setattr(solvers, "_ENTRY_POINTS_LOADED", False)


def test_register_a_third_party_solver(clean_registry):
    solvers.register(ThirdPartySolver)
    assert "third-party" in registered() and "third-party" in available()
    solver = get_solver("third-party")
    assert isinstance(solver, ThirdPartySolver)
    assert solver.solve(np.eye(2), np.array([-1.0, 2.0])).ok


def test_a_solver_from_an_entry_point(clean_registry, monkeypatch, tmp_path):
    module = tmp_path / "nsdyn_fake_plugin.py"
    module.write_text(
        "import dataclasses\n"
        "import numpy as np\n"
        "from nsdyn.solvers import LCPSolver, Status\n"
        "class Fake(LCPSolver):\n"
        "    '''A plugin solver.'''\n"
        "    name = 'fake-plugin'\n"
        "    def _solve(self, M, q, z0):\n"
        "        return np.maximum(0.0, -q), Status.SOLVED, 1, ''\n"
        "def family():\n"
        "    make = lambda name: type(name, (Fake,), {'name': name})\n"
        "    return [make('fake-a'), make('fake-b')]\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = [
        importlib.metadata.EntryPoint("fake-plugin", "nsdyn_fake_plugin:Fake", "nsdyn.solvers"),
        importlib.metadata.EntryPoint("fake-family", "nsdyn_fake_plugin:family", "nsdyn.solvers"),
    ]

    def entry_points(**kwargs):
        assert kwargs == {"group": "nsdyn.solvers"}
        return eps

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    names = registered()
    assert {"fake-plugin", "fake-a", "fake-b"} <= set(names)
    assert "fake-family" not in names
    solver = get_solver("fake-plugin")
    assert type(solver).__name__ == "Fake"
    assert get_solver("fake-b").solve(np.eye(1), np.array([-2.0])).z[0] == 2.0


def test_a_name_an_object_or_a_class():
    lemke = get_solver("lemke", tol=1e-9)
    assert get_solver(lemke) is lemke
    assert get_solver(lemke, tol=1e-6).options.tol == 1e-6
    assert isinstance(get_solver(type(lemke)), type(lemke))


def test_unknown_and_unavailable_solvers(clean_registry, monkeypatch):
    with pytest.raises(SolverNotFound, match="registered solvers: .*lemke"):
        get_solver("no-such-solver")

    class Missing(ThirdPartySolver):
        name = "missing-backend"
        requires = "a package that is not installed"

        @classmethod
        def available(cls):
            return False

    solvers.register(Missing)
    assert "missing-backend" in registered() and "missing-backend" not in available()
    with pytest.raises(SolverNotFound, match="not installed .*a package that is not installed"):
        get_solver("missing-backend")


def test_qp_family_lists_every_backend_installed_or_not():
    qp = [n for n in registered() if n.startswith("qp:")]
    assert {"qp:osqp", "qp:clarabel", "qp:osqp-native", "qp:clarabel-native"} <= set(qp)
    for name in qp:
        cls = solver_class(name)
        assert cls.name == name and cls.requires


def numpydoc_attributes(doc: str) -> dict[str, str]:
    """The entries of a numpydoc ``Attributes`` section: ``{name: description}``.

    An entry is a line ``name : type`` (or ``name1, name2 : type``) at the
    section's indentation, its description the more indented lines below it.
    """
    lines = inspect.cleandoc(doc or "").splitlines()
    try:
        start = next(i for i, line in enumerate(lines[:-1]) if line.strip() == "Attributes" and
                     set(lines[i + 1].strip()) == {"-"})  # fmt: skip
    except StopIteration:
        return {}
    entries: dict[str, list[str]] = {}
    current: list[str] = []
    for line in lines[start + 2 :]:
        if line and not line[0].isspace():
            if line.strip() and set(line.strip()) == {"-"}:  # the next section's underline
                break
            head = line.split(":", 1)[0]
            current = []
            for name in head.split(","):
                entries[name.strip()] = current
        elif line.strip():
            current.append(line.strip())
    return {name: " ".join(text) for name, text in entries.items()}


@pytest.mark.parametrize("name", available())
def test_every_solver_documents_its_options(name):
    cls = solver_class(name)
    documented = numpydoc_attributes(cls.Options.__doc__)
    fields = {field.name for field in dataclasses.fields(cls.Options)}
    missing = sorted(f for f in fields if not documented.get(f))
    assert not missing, f"{name}: options without a description in the Attributes section: {missing}"
    extra = set(documented) - fields
    assert not extra, f"{name}: documented options that do not exist: {extra}"


def _parser():
    parser = argparse.ArgumentParser(prog="nsdyn")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (solvers_command, lcp_command):
        module.add_parser(sub).set_defaults(_run=module.run)
    return parser


def _run(argv):
    args = _parser().parse_args(argv)
    return args._run(args)


def test_the_commands_are_listed_in_the_cli():
    assert "nsdyn.commands.solvers" in cli.COMMANDS and "nsdyn.commands.lcp" in cli.COMMANDS


def test_nsdyn_solvers_table_and_json(capsys):
    assert _run(["solvers"]) == 0
    table = capsys.readouterr().out
    assert "available" in table.splitlines()[0]
    for name in registered():
        assert name in table
    assert _run(["solvers", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == registered()
    assert {r["name"] for r in rows if r["available"]} == set(available())
    assert all(isinstance(r["available"], bool) for r in rows)


DEUDEU = "2\n0\n2\n2\n2\t2\n2 1\n1 2\n-5 -6\n"


@pytest.mark.parametrize("name", available())
def test_nsdyn_lcp_json(name, tmp_path, capsys):
    path = tmp_path / "deudeu.dat"
    path.write_text(DEUDEU)
    assert _run(["lcp", str(path), "--solver", name, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"solver", "status", "z", "w", "residual", "iterations", "time_s"} <= set(out)
    assert out["solver"] == name and out["status"] == "solved"
    np.testing.assert_allclose(out["z"], [4 / 3, 7 / 3], atol=1e-6)


@pytest.mark.parametrize("json_output", [True, False])
def test_nsdyn_lcp_reports_the_solve_after_a_warm_up(json_output, tmp_path, capsys, monkeypatch):
    """The time reported is that of a second solve of the problem: the first one compiles (numba)."""
    path = tmp_path / "deudeu.dat"
    path.write_text(DEUDEU)
    calls = []
    solve = LCPSolver.solve

    def counted(self, M, q, z0=None):
        result = solve(self, M, q, z0)
        calls.append((np.array(M), np.array(q), result))
        return result

    monkeypatch.setattr(LCPSolver, "solve", counted)
    assert _run(["lcp", str(path), "--solver", "lemke", *(["--json"] if json_output else [])]) == 0
    printed = capsys.readouterr().out
    assert len(calls) == 2  # the warm-up, then the timed solve
    for M, q, _ in calls:  # both of the file's problem
        np.testing.assert_array_equal(M, [[2, 1], [1, 2]])
        np.testing.assert_array_equal(q, [-5, -6])
    timed = calls[1][2].time_s
    if json_output:
        assert json.loads(printed)["time_s"] == timed
    else:
        assert f"solve time {timed * 1e3:.3f} ms" in printed


def test_nsdyn_lcp_exit_status_and_text(tmp_path, capsys):
    path = tmp_path / "infeasible.dat"
    path.write_text("1\n0\n1\n1\n1 1\n-1\n-1\n")
    assert _run(["lcp", str(path)]) == 1
    assert "secondary ray" in capsys.readouterr().out
    good = tmp_path / "deudeu.dat"
    good.write_text(DEUDEU)
    assert _run(["lcp", str(good), "--tol", "1e-12"]) == 0
    assert "solved" in capsys.readouterr().out


def test_nsdyn_lcp_malformed_file(tmp_path):
    path = tmp_path / "bad.dat"
    path.write_text("2\n0\n2\n2\n2 2\n2 1\n1 x\n")
    with pytest.raises(FileFormatError, match="line 7"):
        _run(["lcp", str(path)])


def test_a_nan_answer_is_never_solved():
    class Liar(ThirdPartySolver):
        name = "liar"

        def _solve(self, M, q, z0):
            return np.full(q.shape, np.nan), Status.SOLVED, 1, ""

    result = Liar().solve(np.eye(2), np.array([-1.0, 1.0]))
    assert result.status is Status.NUMERICAL_FAILURE and not np.isfinite(result.residual)


def test_iteration_caps_are_reported_not_solved():
    M = np.array([[1.0, 0.9], [0.9, 1.0]])
    q = np.array([-1.0, -1.0])
    assert get_solver("pgs", max_iter=1, polish=False).solve(M, q).status is Status.MAX_ITERATIONS
    assert get_solver("newton-fb", max_iter=1, polish=False).solve(M, q).status is Status.MAX_ITERATIONS
    M6, q6 = np.eye(6) + 2 * np.triu(np.ones((6, 6)), 1), -np.array([126, 124, 120, 112, 96, 64.0])
    assert get_solver("lemke", max_iter=10).solve(M6, q6).status is Status.MAX_ITERATIONS


def test_pgs_zero_diagonal_message():
    result = get_solver("pgs").solve(np.array([[1.0, 1.0], [1.0, 0.0]]), np.array([-1.0, -1.0]))
    assert result.status is Status.NUMERICAL_FAILURE
    assert "M[1, 1] is 0" in result.message


def test_qp_refuses_an_indefinite_symmetric_part():
    name = next((n for n in available() if n.startswith("qp:")), None)
    if name is None:
        pytest.skip("no QP backend installed")
    result = get_solver(name).solve(
        np.array([[0.0, 2.0], [-3.0, 0.0]]) + np.eye(2) * 0.1, np.array([-1.0, -1.0])
    )
    assert result.status is Status.UNSUPPORTED


@pytest.mark.parametrize(
    ("name", "options", "needle"),
    [
        ("newton-fb", {"max_iter": None}, "`max_iter` of solver 'newton-fb' must be an integer, got None"),
        ("lemke", {"max_iter": 1.5}, "`max_iter` of solver 'lemke' must be an integer or None, got 1.5"),
        ("pgs", {"tol": "1e-8"}, "option `tol` of solver 'pgs' must be a finite number, got '1e-8'"),
        ("enum", {"polish": 1}, "option `polish` of solver 'enum' must be true or false, got 1"),
        ("enum", {"max_size": -1}, "option `max_size` of solver 'enum' must be >= 0, got -1"),
        ("lemke", {"covering": 3}, "option `covering` of solver 'lemke' must be a name, got 3"),
    ],
)
def test_an_option_of_the_wrong_type_is_named(name, options, needle):
    """Each option is checked against its declared type (the Options field's annotation): a
    ParameterError naming the option, the solver and the value, not a TypeError from inside."""
    with pytest.raises(ParameterError, match=re.escape(needle)):
        get_solver(name, **options)
    assert get_solver("lemke", max_iter=None).options.max_iter is None  # declared int | None


def test_auto_names_its_method_without_repeating_the_status():
    M, q = np.array([[3.0, -3.0], [-2.0, 1.0]]), np.array([0.0, -1.0])  # infeasible
    text = get_solver("auto").solve(M, q).describe()
    assert text.count("no solution") == 1 and "(from enumeration)" in text, text
    assert get_solver("auto").solve(np.eye(2), -np.ones(2)).message == "by enumeration"
