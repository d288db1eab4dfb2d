"""Bad surroundings outside sweeps: kernel caches that cannot be used, malformed LCP files,
non-finite numbers in JSON output."""

from __future__ import annotations

import errno
import importlib.util
import json
import math
import os
import re
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

import nsdyn
from nsdyn import numba_cache
from nsdyn.cli import main
from nsdyn.compiled import cache
from nsdyn.compiled.cache import KernelCacheWarning
from nsdyn.errors import FileFormatError
from nsdyn.lcpfile import parse_lcp

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


@pytest.fixture()
def fresh_cache_state(monkeypatch):
    """Forget which cache directories this process has checked and which warnings it gave."""
    cache._made.cache_clear()
    monkeypatch.setattr(numba_cache, "_WARNED", set())
    yield
    cache._made.cache_clear()


def _read_only(monkeypatch, directory: Path) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o555)
    if ROOT:  # permissions do not stop root: refuse the directory's new files as a read-only mount would
        real = tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if dir is not None and Path(dir).resolve().is_relative_to(directory.resolve()):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dir))
            return real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


@pytest.mark.parametrize("case", ["read-only", "empty read-only", "not a directory"])
def test_an_unusable_kernel_cache_is_bypassed_with_one_warning(
    tmp_path, monkeypatch, fresh_cache_state, case
):
    root = tmp_path / "cache"
    if case == "read-only":
        (root / "kernels").mkdir(parents=True)
        _read_only(monkeypatch, root / "kernels")
    elif case == "empty read-only":
        _read_only(monkeypatch, root)
    else:
        root.write_text("a file where the cache should be")
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(root))
    try:
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            directory = cache.cache_dir()
            module, _ = cache.load_source("ANSWER = 42\n")
            again = cache.cache_dir()
    finally:
        for path in (root, root / "kernels"):
            if path.is_dir():
                path.chmod(0o755)
    assert module.ANSWER == 42
    assert directory == again and not directory.is_relative_to(root)
    assert os.environ["NSDYN_CACHE_DIR"] == str(directory.parent)  # worker processes inherit it
    kinds = [w for w in record if issubclass(w.category, KernelCacheWarning)]
    assert len(kinds) == 1 and str(root) in str(kinds[0].message), [str(w.message) for w in record]


def _full_disk(monkeypatch, directory: Path) -> None:
    """Data written to files under ``directory`` fails with ENOSPC, as on a full disk: making an
    empty file there still works (it needs no data block)."""
    real = os.write

    def write(fd, data):
        if Path(os.readlink(f"/proc/self/fd/{fd}")).is_relative_to(directory.resolve()):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(os, "write", write)


linux_only = pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs /proc (Linux)")


@linux_only
def test_a_full_kernel_cache_is_found_by_the_probe(tmp_path, monkeypatch, fresh_cache_state):
    """A full disk lets an empty file be made; the probe writes real bytes, so it fails there, and
    the cache falls back at once (not at the first kernel, in every worker)."""
    root = tmp_path / "cache"
    _full_disk(monkeypatch, root)
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(root))
    with pytest.warns(KernelCacheWarning, match=r"kernels' cannot be written \(No space left on device\)"):
        directory = cache.cache_dir()
    assert not directory.is_relative_to(root) and os.environ["NSDYN_CACHE_DIR"] == str(directory.parent)
    assert list((root / "kernels").iterdir()) == []  # no probe file left behind


def test_no_directory_for_the_kernels_compiles_them_in_memory(tmp_path, monkeypatch, fresh_cache_state):
    """The kernel cache and then the temporary directory refuse the kernel's file (both disks
    full): the kernel is compiled in memory, with one warning, and the run goes on (the cache never
    stops a run). A scene's kernel runs and agrees with the Python path."""
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path / "cache"))

    def written(directory, key, source):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(cache, "_written", written)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        module, _ = cache.load_source("ANSWER = 42\n")
    assert module.ANSWER == 42
    said = [str(w.message) for w in record if issubclass(w.category, KernelCacheWarning)]
    assert len(said) == 1 and "and so did the temporary directory" in said[0], said
    assert "compiled in memory for this run" in said[0]
    import nsdyn
    import nsdyn.compiled as compiled
    from nsdyn.modelfile import load_model

    scene = load_model("bouncing_ball").build()
    fast = compiled.simulate(scene, dt=1e-3, steps=500)
    ref = nsdyn.simulate(scene, dt=1e-3, steps=500)
    assert abs(fast.q[-1] - ref.q[-1]).max() <= 1e-12


def _worker_cache(source: str, on_progress=None) -> tuple[str, str, list[str]]:
    """In a worker: its kernel cache, where a kernel goes, and the warnings it gave."""
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        _, key = cache.load_source(source)
        directory = cache.cache_dir()
    return str(directory), str(directory / f"nsdyn_k_{key}.py"), [str(w.message) for w in record]


@linux_only
def test_the_workers_inherit_the_fallback_of_a_full_kernel_cache(tmp_path, monkeypatch, fresh_cache_state):
    """The parent settles the cache before its pool starts (one warning); the workers use its
    private cache, so a kernel is written and compiled once for all of them."""
    from nsdyn.sweep import Task, check_kernel_cache, execute

    root = tmp_path / "cache"
    _full_disk(monkeypatch, root)
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(root))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        check_kernel_cache(["auto"])
    private = cache.cache_dir()
    assert [str(w.message).count(str(root)) for w in record] == [1]
    try:
        tasks = [Task(_worker_cache, ("ANSWER = 44\n",)) for _ in range(2)]
        found = execute(tasks, executor=2)
    finally:
        cache._made.cache_clear()
    assert {f[0] for f in found} == {str(private)} and {f[2] == [] for f in found} == {True}, found
    assert Path(found[0][1]).read_text() == "ANSWER = 44\n"


def test_a_python_only_run_leaves_the_kernel_cache_alone(tmp_path, monkeypatch, fresh_cache_state):
    from nsdyn.sweep import check_kernel_cache

    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path / "cache"))
    check_kernel_cache(["python", "python"])
    assert not (tmp_path / "cache").exists()


PRIVATE_CACHES = """
import sys
from nsdyn.compiled import cache
from nsdyn.sweep import Task, check_kernel_cache, execute


def late(i, on_progress=None):  # a worker whose cache fails during the run makes its own
    return str(cache._private("the cache failed"))


if __name__ == "__main__":
    check_kernel_cache(["compiled"])
    print(cache.cache_dir())
    for path in execute([Task(late, (i,)) for i in range(2)], executor=2):
        print(path)
"""


@linux_only
def test_the_private_caches_are_removed_when_the_parent_exits(tmp_path):
    """Workers run no exit handlers: the parent removes their private caches too."""
    import subprocess

    script = tmp_path / "private.py"
    script.write_text(PRIVATE_CACHES)
    (tmp_path / "file").write_text("a file where the cache should be")
    env = {**os.environ, "NSDYN_CACHE_DIR": str(tmp_path / "file"), "TMPDIR": str(tmp_path)}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    made = [Path(line) for line in done.stdout.split()]
    assert len(made) == 3 and {p.parent.parent for p in made} == {tmp_path} and len(set(made)) == 3
    assert done.stderr.count("KernelCacheWarning") == 1, done.stderr
    assert not [p for p in made if p.exists()] and not list(tmp_path.glob("nsdyn-cache-*"))


@linux_only
def test_a_full_numba_cache_dir_is_dropped_once_for_the_workers(tmp_path, monkeypatch, fresh_cache_state):
    """A ``NUMBA_CACHE_DIR`` on a full disk is dropped in the parent (workers inherit the
    configuration and the environment): numba caches in its other places; one warning."""
    from numba.core import caching, config

    full = tmp_path / "numba"
    _full_disk(monkeypatch, full)
    numba_cache.unwritable.cache_clear()
    monkeypatch.setattr(config, "CACHE_DIR", str(full))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(full))
    monkeypatch.setattr(numba_cache, "_DROPPED", None)
    try:
        numba_cache._settle_cache_dir()
        assert config.CACHE_DIR == "" and "NUMBA_CACHE_DIR" not in os.environ
        with pytest.warns(KernelCacheWarning, match=r"NUMBA_CACHE_DIR .* \(No space left on device\)"):
            numba_cache.report_settled()
        # numba's check of each location writes real bytes: a full __pycache__ is passed over
        locator = caching.InTreeCacheLocator(_worker_cache, str(full / "module.py"))
        with pytest.raises(OSError, match="No space left on device"):
            locator.ensure_cache_path()
    finally:
        numba_cache.unwritable.cache_clear()


def test_a_damaged_kernel_file_is_written_again(tmp_path, monkeypatch, fresh_cache_state):
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path))
    source = "ANSWER = 43\n"
    path = cache.cache_dir() / f"nsdyn_k_{cache.source_key(source)}.py"
    path.write_bytes(b"\xff\xfe not python \x00")
    module, _ = cache.load_source(source)
    assert module.ANSWER == 43 and path.read_text() == source


KERNEL = "from numba import njit\n\n\n@njit(cache=True)\ndef add_one(x):\n    return x + 1.0\n"


def _fresh_import(path: Path):
    """The kernel file imported once more: a new numba dispatcher, which looks in numba's cache."""
    spec = importlib.util.spec_from_file_location(f"again_{len(sys.modules)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_damaged_numba_cache_files_are_compiled_again(tmp_path, monkeypatch, fresh_cache_state):
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path))
    module, key = cache.load_source(KERNEL)
    assert module.add_one(1.0) == 2.0  # compiled, and saved in numba's cache
    path = cache.cache_dir() / f"nsdyn_k_{key}.py"
    # numba's cache files: beside the kernel, or under NUMBA_CACHE_DIR where the user sets one
    from numba.core import config

    roots = [path.parent / "__pycache__"] + ([Path(config.CACHE_DIR)] if config.CACHE_DIR else [])
    damaged = sorted(p for root in roots if root.is_dir() for p in root.rglob(f"nsdyn_k_{key}*.nb[ic]"))
    assert {p.suffix for p in damaged} == {".nbi", ".nbc"}
    for p in damaged:
        p.write_bytes(b"garbage, not a pickle")
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        assert _fresh_import(path).add_one(2.0) == 3.0
    kinds = [w for w in record if issubclass(w.category, KernelCacheWarning)]
    assert len(kinds) == 1 and "unreadable" in str(kinds[0].message)
    # the entry was rewritten: the next dispatcher loads it from the cache, silently
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        again = _fresh_import(path)
        assert again.add_one(3.0) == 4.0
    assert not [w for w in record if issubclass(w.category, KernelCacheWarning)]
    assert sum(again.add_one.stats.cache_hits.values()) == 1


def test_an_unwritable_numba_cache_keeps_the_code_in_memory(tmp_path, monkeypatch, fresh_cache_state):
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path))
    module, key = cache.load_source(KERNEL.replace("1.0", "2.0"))
    from numba.core import caching

    def full(self, overloads):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(caching.IndexDataCacheFile, "_save_index", full)
    with pytest.warns(KernelCacheWarning, match="cannot be written"):
        assert module.add_one(1.0) == 3.0


# -- LCP files ------------------------------------------------------------------------------------


def test_a_huge_declared_size_is_refused_before_allocating():
    with pytest.raises(FileFormatError, match=r"line 5 \(end of file\).*value 4 of 10000000000"):
        parse_lcp("100000\n0\n100000 100000\n100000 100000\n1 2 3\n", "huge")


def test_a_huge_sparse_declared_size_is_refused_before_allocating():
    # one 100000 x 100000 block announced, one number of it given
    text = "100000\n1\n100000 100000\n1\n1 1\n100000\n100000\n2 1\n0 1\n0\n0\n1\n"
    with pytest.raises(FileFormatError, match=r"number 3 of 10000000001"):
        parse_lcp(text, "huge")


def test_a_sparse_size_that_fits_the_data_but_not_memory_is_refused(monkeypatch):
    memory = {"SC_PAGE_SIZE": 4096, "SC_PHYS_PAGES": 2**18}  # a machine of 1 GiB
    monkeypatch.setattr("nsdyn.lcpfile.os.sysconf", memory.__getitem__)
    n = 20_000  # no stored block, all of q: consistent, but M would take 3 GiB
    text = f"{n}\n1\n{n} {n}\n0\n1 1\n{n}\n{n}\n2 0\n0 0\n" + " 1" * n + "\n"
    with pytest.raises(FileFormatError, match=r"3.0 GiB, more than half of this machine's 1.0 GiB"):
        parse_lcp(text, "wide")


@pytest.mark.parametrize(
    "text",
    [
        "2\n0\n2 2\n2 2\n1 0 7\n0 1\n-1 -1\n",  # one number too many in M: read as q before
        "1\n0\n1 1\n1 1\n2\n-1\n3\n",  # one number after q
    ],
)
def test_left_over_numbers_are_an_error(text):
    with pytest.raises(FileFormatError, match="more number.*declared sizes and the data disagree"):
        parse_lcp(text, "extra")


def test_text_after_q_is_still_a_comment():
    lcp = parse_lcp("1\n0\n1 1\n1 1\n2\n-1\n# a note 3\n", "note")
    assert lcp.comment == "# a note 3"


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"{name} in JSON output")

    return json.loads(text, parse_constant=refuse)


def test_lcp_json_is_strict(tmp_path, capsys):
    path = tmp_path / "overflow.dat"
    path.write_text("1\n0\n1 1\n1 1\n1e-300\n-1e300\n")  # z = 1e600 overflows
    assert main(["lcp", str(path), "--solver", "enum", "--json"]) == 1
    out = _strict(capsys.readouterr().out)
    assert out["residual"] is None and out["status"] == "numerical_failure"
    # the overflowing answer is not handed on: zero, and the message says why
    assert out["z"] == [0.0] and "not finite (reported as zero)" in out["message"]
    ok = tmp_path / "ok.dat"
    ok.write_text("1\n0\n1 1\n1 1\n2\n-1\n")
    assert main(["lcp", str(ok), "--json"]) == 0
    assert _strict(capsys.readouterr().out)["z"] == [0.5]


def test_lcp_file_errors_are_one_line(tmp_path, capsys):
    path = tmp_path / "huge.dat"
    path.write_text("100000\n0\n100000 100000\n100000 100000\n1 2 3\n")
    assert main(["lcp", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "huge.dat" in err


def test_no_writable_place_for_numbas_cache_compiles_in_memory(monkeypatch):
    """Where numba finds no cache location (read-only package and home), the compiled functions
    are compiled in memory, with one warning, instead of failing at import."""
    import numba

    def njit(cache=False, **options):
        if cache:
            raise RuntimeError("cannot cache function 'f': no locator available for file 'f.py'")
        return numba.njit(**options)

    monkeypatch.setattr(numba_cache, "njit", njit)
    monkeypatch.setattr(numba_cache, "_WARNED", set())
    with pytest.warns(KernelCacheWarning, match="no writable place"):
        f = numba_cache.cached_njit(error_model="numpy")(lambda x: 2.0 * x)
    assert f(1.5) == 3.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g = numba_cache.cached_njit()(lambda x: x + 1.0)  # one warning per process
    assert g(1.0) == 2.0


def test_a_constant_argument_does_not_compile_the_callee_again():
    """numba types a constant argument as a literal and compiles the callee (and what it calls)
    once more for it; the calls of nsdyn's compiled functions are typed by plain types."""
    import numba

    f = numba_cache.unliteral_calls(numba.njit(lambda a, k: a + k))

    @numba.njit
    def g(a):
        z = 0
        return f(a, 0) + f(a, 1) + f(a, z)

    assert g(1.0) == 4.0
    assert [[str(t) for t in sig] for sig in f.signatures] == [["float64", "int64"]]


def test_every_compiled_function_of_nsdyn_types_its_calls_without_literals():
    import importlib
    import pkgutil
    import sys

    import nsdyn.solvers
    from numba.core.registry import CPUDispatcher

    import nsdyn.compiled.runtime  # noqa: F401 - imports the contact step and the solvers' kernels

    for info in pkgutil.iter_modules(nsdyn.solvers.__path__):
        importlib.import_module(f"nsdyn.solvers.{info.name}")
    found = [
        (name, key, value)
        for name, module in list(sys.modules.items())
        if name.startswith("nsdyn.")
        for key, value in vars(module).items()
        if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name
    ]
    assert len(found) > 50  # the solvers, the contact step, the runtime
    assert [f"{name}.{key}" for name, key, d in found if "get_call_template" not in vars(d)] == []


def test_no_writable_place_for_numbas_cache_compiles_callbacks_in_memory(monkeypatch):
    """The kernels' C callbacks too: compiled in memory, with the one warning, instead of numba's
    "no locator available" error ending the run."""
    import numba

    real = numba.cfunc

    def cfunc(signature, cache=False, **options):
        if cache:
            raise RuntimeError("cannot cache function '_refine': no locator available for file 'runtime.py'")
        return real(signature, **options)

    monkeypatch.setattr(numba, "cfunc", cfunc)
    monkeypatch.setattr(numba_cache, "_WARNED", set())
    with pytest.warns(KernelCacheWarning, match="no writable place"):
        callback = numba_cache.cached_cfunc("float64(float64)", lambda x: 2.0 * x)
    assert callback.ctypes(1.5) == 3.0


def test_a_run_shorter_than_half_a_step_is_refused():
    """t_end - t0 below dt / 2 rounds to no step at all: an error naming both, not a run of 0 steps."""
    import nsdyn
    from nsdyn.errors import ParameterError
    from nsdyn.modelfile import load_model

    scene = load_model("bouncing_ball").build()
    with pytest.raises(ParameterError, match=r"`t_end` - t0 = 0.3 s is less than half a step of `dt` = 1 s"):
        nsdyn.simulate(scene, dt=1.0, t_end=0.3)
    assert nsdyn.simulate(scene, dt=1.0, t_end=0.0).q.shape[0] == 1  # t_end = t0: the initial state


# -- bad input at the public API: an nsdyn error that names the parameter --------------------


def _ball_builder():
    b = nsdyn.SceneBuilder("ball")
    m = b.point_mass("m", 1.0, y="y")
    b.gap("floor", b.fixed_point(0.0, 0.0), m.point(0.0, 0.0))
    b.constant_force("weight", {"y": -9.81})
    b.unilateral("c", "floor", restitution=0.5)
    b.initial(q={"y": 1.0})
    return b, m


@pytest.mark.parametrize(
    "add, named",
    [
        (lambda b, m: b.point_mass("m2", "abc", x="x"), "`mass`"),
        (lambda b, m: b.point_mass("m2", None, x="x"), "`mass`"),
        (lambda b, m: b.rigid_body("r", 1.0, [1.0], angle="th"), "`inertia`"),
        (lambda b, m: b.coordinates(["a"], "abc"), "`mass_matrix`"),
        (lambda b, m: b.coordinates(None, [[1.0]]), "`names`"),
        (lambda b, m: b.coordinates("ab", [[1.0, 0.0], [0.0, 1.0]]), "`names`"),
        (lambda b, m: b.gap("g2", b.fixed_point(), m.point(), normal="ab"), "`normal`"),
        (lambda b, m: b.gap("g2", b.fixed_point(), m.point(), offset="a"), "`offset`"),
        (lambda b, m: b.gap("g2", b.fixed_point(), m.point(), tangent="ab"), "`tangent`"),
        (lambda b, m: b.gap("g2", "ground", m.point()), "`a`"),
        (lambda b, m: b.linear_gap("g2", "y"), "`weights`"),
        (lambda b, m: b.linear_gap("g2", {"y": "a"}), "`weights`"),
        (lambda b, m: b.linear_gap("g2", {"y": 1.0}, constant="a"), "`constant`"),
        (lambda b, m: b.linear_gap("g2", {"y": 1.0}, tangent={"y": "a"}), "`tangent`"),
        (lambda b, m: b.disk_line_gap("g2", m, 1.0, point="ab"), "`point`"),
        (lambda b, m: b.disk_line_gap("g2", "m", 1.0), "`disk`"),
        (lambda b, m: b.disk_gap("g2", m, 1.0, None, 1.0), "`b`"),
        (lambda b, m: b.constant_force("f", [1.0]), "`force`"),
        (lambda b, m: b.spring("s", "floor", "a"), "`stiffness`"),
        (lambda b, m: b.spring("s", "floor", 1.0, None), "`rest`"),
        (lambda b, m: b.spring("s", ["floor"], 1.0), "unknown gap"),
        (lambda b, m: b.damper("d", "floor", "a"), "`damping`"),
        (lambda b, m: b.gap_force("gf", "floor", None), "`law`"),
        (lambda b, m: b.user_force("uf", lambda q, u, t: q, None), "`acts_on`"),
        (lambda b, m: b.unilateral("c2", ["floor"]), "`gap`"),
    ],
)
def test_bad_scene_input_is_a_model_error_that_names_it(add, named):
    b, m = _ball_builder()
    add(b, m)
    with pytest.raises(nsdyn.ModelError, match=re.escape(named)):
        b.build()


@pytest.mark.parametrize(
    "call, named",
    [
        (lambda b, m: b.fixed_point("a", 0.0), "`x`"),
        (lambda b, m: m.point(None, 0.0), "`dx`"),
        (lambda b, m: b.initial(q=[1.0]), "`q`"),
    ],
)
def test_bad_builder_arguments_are_parameter_errors(call, named):
    b, m = _ball_builder()
    with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
        call(b, m)


@pytest.mark.parametrize(
    "kwargs, named",
    [
        (dict(t_end=1.0, t0="a"), "`t0`"),
        (dict(t_end=1.0, t0=None), "`t0`"),
        (dict(t_end=1.0, t0=float("nan")), "`t0`"),
        (dict(dt=1e-300, t_end=1e300), "`dt`"),
        (dict(dt=True, steps=1), "`dt`"),
        (dict(steps=3, q0="a"), "`q0`"),
        (dict(steps=3, q0={"y": "a"}), "`q0`"),
    ],
)
def test_bad_run_arguments_are_parameter_errors(kwargs, named):
    scene = _ball_builder()[0].build()
    kwargs = dict(dict(dt=1e-3), **kwargs)
    with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
        nsdyn.simulate(scene, **kwargs)


def test_a_scene_that_is_not_one_is_a_parameter_error():
    from nsdyn import compiled
    from nsdyn.periodic import prepare, run_periodic

    for call in (
        lambda: nsdyn.simulate(None, dt=1e-3, steps=1),
        lambda: nsdyn.MoreauMidpoint("bouncing_ball", 1e-3),
        lambda: run_periodic(None),
        lambda: prepare("wrmma"),
        lambda: compiled.simulate(None, dt=1e-3, steps=1),
        lambda: compiled.supports(None, "enum"),
        lambda: compiled.explain("ball"),
        lambda: compiled.build(None),
    ):
        with pytest.raises(nsdyn.ParameterError, match="`scene`"):
            call()


@pytest.mark.parametrize(
    "args", [dict(a="a"), dict(q1=None), dict(q2=float("nan")), dict(q2=0.0), dict(q1=-3.0)]
)
def test_rational_attraction_refuses_bad_coefficients(args):
    values = dict(dict(a=1.0, q1=1.0, q2=1.0), **args)
    with pytest.raises(nsdyn.ParameterError, match="RationalAttraction"):
        nsdyn.RationalAttraction(**values)


def test_a_huge_hammer_count_is_refused_before_building():
    from nsdyn.modelfile import load_model

    with pytest.raises(nsdyn.ParameterError, match="`n_hammers`"):
        load_model("wrmma").build(n_hammers=10**9)


@pytest.mark.parametrize("name", ["enum", "lemke", "pgs", "newton-fb"])
def test_lcp_data_that_are_not_real_numbers_are_parameter_errors(name):
    from nsdyn.solvers import get_solver

    solver = get_solver(name)
    M, q = np.array([[2.0, 1.0], [1.0, 2.0]]), np.array([-1.0, -1.0])
    for args, named in (
        (("a", q), "`M`"),
        ((M, ["a", "b"]), "`q`"),
        ((M.astype(complex), q), "`M`"),
        ((M, q, "a"), "`z0`"),
    ):
        with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
            solver.solve(*args)
    with pytest.raises(nsdyn.ParameterError, match="`M`"):
        solver.solve_batch("a", q[None])


def test_the_python_path_checks_the_warm_start_too():
    from nsdyn.solvers import available, get_solver

    solver = get_solver("qp:osqp") if "qp:osqp" in available() else None
    if solver is None:
        pytest.skip("qp:osqp is not installed")
    with pytest.raises(nsdyn.ParameterError, match="`z0`"):
        solver.solve(np.eye(2), -np.ones(2), np.zeros(3))


@pytest.mark.parametrize(
    "kwargs, named",
    [
        (dict(n_normal=5), "`n_normal`"),
        (dict(n_normal=-1), "`n_normal`"),
        (dict(G=np.eye(3)), "`G`"),
        (dict(c=np.zeros((2, 1))), "`c`"),
        (dict(mu=[-0.5]), "`mu`"),
        (dict(mu=[0.5, 0.5]), "`mu`"),
        (dict(mu=[float("nan")]), "`mu`"),
        (dict(normal_of=[7]), "`normal_of`"),
        (dict(normal_of=[-1], bound=[float("nan")]), "`bound`"),
        (dict(sign=[0.5]), "`sign`"),
        (dict(G="ab"), "`G`"),
    ],
)
def test_a_contact_problem_from_arrays_is_checked(kwargs, named):
    from nsdyn.contact_problem import ContactProblem

    args = dict(G=np.array([[2.0, 0.5], [0.5, 1.0]]), c=np.array([-1.0, 0.5]), n_normal=1, mu=[0.5])
    args.update(kwargs)
    with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
        ContactProblem.from_arrays(args.pop("G"), args.pop("c"), args.pop("n_normal"), **args)


def test_a_non_finite_delassus_matrix_is_named():
    from nsdyn.solvers import get_solver

    from nsdyn.contact_problem import ContactProblem

    problem = ContactProblem.from_arrays(np.full((2, 2), np.nan), np.array([-1.0, 0.5]), 1, mu=[0.5])
    with pytest.raises(nsdyn.ParameterError, match="`G`"):
        get_solver("enum").solve_contact(problem)


@pytest.mark.parametrize(
    "kwargs, named",
    [
        (dict(grid=[1, 2]), "`grid`"),
        (dict(grid={"B": 1e-3}), "'B'"),
        (dict(fixed=[1]), "`fixed`"),
        (dict(checkpoint_dir=3), "`checkpoint_dir`"),
        (dict(on_branch=3), "`on_branch`"),
    ],
)
def test_bad_sweep_arguments_are_parameter_errors_before_any_run(kwargs, named):
    from nsdyn.sweep import sweep

    settings = dict(transient_periods=0, record_periods=1, steps_per_period=10, backend="python")
    with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
        sweep("wrmma", "f_ratio", [1.0], **settings, **kwargs)


def test_an_extremum_or_aggregation_given_by_its_value_is_that_one():
    from nsdyn.observables import Aggregate, Aggregation, Extremum, GapExtremum, VelocityExtremum

    # "min" used to fail `which is Extremum.MIN` and so gave the maximum, without a word
    assert GapExtremum("g", "floor", "min").which is Extremum.MIN
    assert VelocityExtremum("v", "y", "max_abs").which is Extremum.MAX_ABS
    assert Aggregate("a", ["p", "q"], "max").how is Aggregation.MAX


@pytest.mark.parametrize(
    "make, named",
    [
        (lambda o: o.GapExtremum("g", "floor", "median"), "`which`"),
        (lambda o: o.GapExtremum("g", "floor", o.Extremum.MAX_ABS), "`which`"),
        (lambda o: o.VelocityExtremum("v", "y", 3), "`which`"),
        (lambda o: o.Aggregate("a", ("p", "q"), "median"), "`how`"),
        (lambda o: o.Aggregate("a", "gap_min"), "`parts`"),
        (lambda o: o.MeanVelocity(None, "y"), "`name`"),
        (lambda o: o.ImpactCount("i", 3), "`contact`"),
    ],
)
def test_bad_observables_are_parameter_errors(make, named):
    from nsdyn import observables

    with pytest.raises(nsdyn.ParameterError, match=re.escape(named)):
        make(observables)


@pytest.mark.parametrize("value", ["a", None, [1.0, "b"]])
def test_a_model_parameter_that_is_not_a_number_is_named(value):
    from nsdyn.modelfile import load_model

    with pytest.raises(nsdyn.ParameterError, match="`m`"):
        load_model("bouncing_ball").build(m=value)


@pytest.mark.parametrize("path", ["python", "compiled"])
def test_a_recording_beyond_the_memory_is_refused_before_allocating(path):
    from nsdyn import compiled

    scene = _ball_builder()[0].build()
    run = nsdyn.simulate if path == "python" else compiled.simulate
    with pytest.raises(nsdyn.ParameterError, match="`record_every`"):
        run(scene, dt=1e-3, steps=10**15)


def test_a_model_file_that_fails_as_it_is_loaded_is_a_model_error(tmp_path):
    from nsdyn.modelfile import load_model

    path = tmp_path / "broken.py"
    path.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(nsdyn.ModelError, match="broken.py.*RuntimeError: boom"):
        load_model(str(path))


@pytest.mark.parametrize("path", [None, "", 3, b"out.csv"])
def test_a_write_to_no_file_path_is_refused_naming_it(path, tmp_path):
    """Each writer of results names `path` and the value, instead of passing on a TypeError."""
    from nsdyn.errors import ParameterError
    from nsdyn.modelfile import load_model
    from nsdyn.streaming import simulate_to_csv
    from nsdyn.sweep import sweep

    scene = load_model("bouncing_ball").build()
    trajectory = nsdyn.simulate(scene, dt=1e-3, steps=5)
    result = sweep("wrmma", "f_ratio", [1.0], transient_periods=0, record_periods=1, steps_per_period=50)
    message = re.escape(f"`path` must be a file path (a str or os.PathLike), got {path!r}")
    for write in (trajectory.to_csv, result.to_csv, result.write):
        with pytest.raises(ParameterError, match=message):
            write(path)
    with pytest.raises(ParameterError, match=message):
        simulate_to_csv(scene, path, dt=1e-3, steps=5)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("value", ["yes", 1, None])
@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_record_impulses_takes_a_bool(value, backend):
    from nsdyn.errors import ParameterError
    from nsdyn.modelfile import load_model

    scene = load_model("bouncing_ball").build()
    if backend == "python":
        run = nsdyn.simulate
    else:
        from nsdyn.compiled import simulate as run
    message = re.escape(f"`record_impulses` must be True or False, got {value!r}")
    with pytest.raises(ParameterError, match=message):
        run(scene, dt=1e-3, steps=5, record_impulses=value)


def test_a_directory_given_for_a_result_file_is_named_as_open_names_it(tmp_path):
    """``to_csv`` of a directory fails as ``open`` does, naming the directory (not a temporary
    file made beside it, which it no longer makes)."""
    from nsdyn.modelfile import load_model
    from nsdyn.sweep import sweep

    scene = load_model("bouncing_ball").build()
    trajectory = nsdyn.simulate(scene, dt=1e-3, steps=5)
    result = sweep("wrmma", "f_ratio", [1.0], transient_periods=0, record_periods=1, steps_per_period=50)
    for write in (trajectory.to_csv, result.to_csv):
        with pytest.raises(IsADirectoryError) as info:
            write(tmp_path)
        assert info.value.filename == str(tmp_path) and info.value.filename2 is None
    from nsdyn.errors import OutputError
    from nsdyn.streaming import simulate_to_csv

    message = re.escape(f"cannot write {str(tmp_path)!r} (Is a directory); no step was computed")
    with pytest.raises(OutputError, match=message):
        simulate_to_csv(scene, tmp_path, dt=1e-3, steps=5)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("theta", [2.0, -1, "a", math.nan])
def test_prepare_refuses_a_bad_theta_at_once(theta):
    """``prepare`` checks ``theta`` itself (it was taken, with a fallback warning, and refused only
    when the prepared scene first ran)."""
    from nsdyn.errors import ParameterError
    from nsdyn.modelfile import load_model
    from nsdyn.periodic import prepare

    scene = load_model("wrmma").build()
    message = re.escape(f"`theta` must be None or a number in [0, 1], got {theta!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no fallback warning before the refusal
        with pytest.raises(ParameterError, match=message):
            prepare(scene, "enum", "auto", theta=theta)
