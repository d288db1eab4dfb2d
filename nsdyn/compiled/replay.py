"""A sweep value's parameter vectors without generating its kernel's source again.

The values of a sweep branch give scenes of one structure that differ in a few numbers (the
forcing frequency, a stiffness): their kernels have the same source and differ in ``P``.
:func:`generate` is :func:`nsdyn.compiled.codegen.generate` with that reuse: a scene whose
structure was generated before gets the earlier source and its own ``P`` and ``PC``, computed
by the arithmetic the emitters did for the earlier scene, without running the emitters.

How it is made safe
-------------------
The key of a scene is made with the solver's and the fallback's compiled forms, the user forces'
keys, the kernel functions asked for and the generator's settings (its module constants and
its emitters' tables, which a test or a new part may change). The scene is *walked*
(:func:`fingerprint`): every part the generator can read (the scene's
name, coordinates, inverse mass, forces, contacts, gaps and observables) is reduced to a key
of everything in it that is not a Python ``float`` of a force, a signal (a contact's given
normal force too), a gap law or an observable (types, names, integers, arrays by their bytes,
the floats of contacts and gaps by their bits), and a list of those floats, the *leaves*. A
part the walk does not know (a function, an object that is not a dataclass) makes the scene
not replayable: it is generated in full, always.

The template of a key is made by one generation of the scene in which each leaf is a
:class:`Traced` number (:func:`_trace`): it computes as the float it stands for, but it is
not a float, and every use of it is recorded. Arithmetic gives another traced number that
remembers its expression; the generator's ``gen.param`` keeps a traced number as the recipe
of its slot of ``P``. Any other use *pins* the leaves the number was made from (their exact
bits become part of the template's condition): a comparison, a conversion (``float``,
``repr``, formatting into the source, ``math`` functions, a numpy array of floats), hashing,
an attribute. A comparison with 0 or +-1 (``x == 0.0``, ``x in (0.0, 1.0, -1.0)``,
``bool(x)``: how ``_lit``, ``_const``, ``term`` and ``_restitution_folded`` decide) of a leaf
itself records only the leaf's class (zero, one, minus one or other); of a number computed
from leaves, it pins them. The fields of the scene
the generator does not read (masses, the initial state, the model's parameters, the period,
the bodies, the aggregates) are replaced by objects that stop the traced generation on any
use, so that a generator that starts reading them loses the reuse, not its correctness.

So the traced generation's source is a function of the key, the pinned leaves' bits and the
classes of the classified leaves, and of nothing else: whatever a generator or an emitter
branches on, it must look at the number, and looking pins it. A later scene with the same
key, the same bits and the same classes has that source, and its ``P`` is the recorded
recipes evaluated at its leaves, the same operations on the same operands in the same order
(Python's float arithmetic), so the same bits. Before a template is kept, its source, ``P``
and ``PC`` for the scene it was made from are compared, bit for bit, with a full generation
of that scene (:func:`generate` makes the template for the second scene of a key it sees, so
that a scene generated once pays nothing more); a template that differs is not kept.
``tests/test_replay.py`` holds the reuse to full generation on every bundled model and on
random values that change the structure.

What a traced number cannot see: a test of its type (``isinstance(x, float)`` is False for it,
so a generator that branched on a value's type would take its other branch, which the
comparison with the full generation catches for the template's own scene only; the generator
and the emitters test no value's type), and ``is`` on the fields it does not read (so the
period's being None is part of the key). The contact code that :meth:`_Gen.contacts
<nsdyn.compiled.codegen._Gen.contacts>` caches is keyed by the contacts' numbers' bits and
names, so that a full generation, and the comparison with it, does not depend on the scenes
generated before.

Finding the key of a value's scene by the walk costs about half a generation; so a key with a
template also has a *matcher* (:func:`_matcher`): the walk of its first scene written out as a
function, each token with the test that gives it, which returns a scene's leaves if the walk
would give it the key (``tests/test_replay.py`` holds every matcher to the walk).
"""

from __future__ import annotations

import dataclasses
import enum
import operator
import struct
import threading
from typing import Any

import numpy as np

from nsdyn.geometry import Gap
from nsdyn.scene import Contact, Scene

from . import codegen, emitters

__all__ = ["Traced", "fingerprint", "generate", "replayed", "counters"]

#: Scenes generated through :func:`generate`, by how: ``"full"`` (the emitters ran) or
#: ``"replayed"`` (a template's source and recipes).
counters = {"full": 0, "replayed": 0}


class _Unreplayable(BaseException):
    """The scene cannot be replayed (a part the walk does not know, a field the generator must
    not read). A BaseException, so that no ``except Exception`` of the generator takes it."""


# -- the walk -------------------------------------------------------------------------------
#: The fields of a scene the generator reads, walked; the floats of the first two are leaves.
_SCENE_FREE = ("forces", "observables")
_SCENE_EXACT = ("name", "coordinates", "inverse_mass", "contacts", "gaps")
#: The fields it does not read: in the traced scene, :class:`_Unread` (the period's presence
#: is part of the key all the same: an ``is None`` test cannot be caught).
_SCENE_UNREAD = ("mass_matrix", "q0", "u0", "bodies", "parameters", "period", "aggregates")
_PACK = struct.Struct("<d").pack
_ATOMS = (str, int, bool, type(None))


class _Walk:
    """One walk of a scene: its key's tokens, its leaves and (``trace``) its traced copy, or
    (``record``) the source of its matcher (:func:`_matcher`).

    The tokens are a serialization of the parts in which every value has a tag that says how
    many tokens follow (a string and the bits of a float stand for themselves), so that two
    walks give equal tokens only for parts that are equal but for their leaves. Where the walk
    records, each token comes with the test of the matcher that a scene's part gives it.
    """

    __slots__ = ("tokens", "leaves", "trace", "memo", "program", "constants", "firsts")

    def __init__(self, trace: _Trace | None = None, record: bool = False):
        self.tokens: list = []
        self.leaves: list[float] = []
        self.trace = trace
        self.memo: dict[int, Any] = {}
        #: the matcher's lines, the constants they compare with, and the names of the parts met first
        self.program: list[str] | None = [] if record else None
        self.constants: list = []
        self.firsts: list[str] = []

    def _test(self, var: str, condition: str, *constants: Any) -> None:
        """Record the matcher's line ``if not (condition): return None`` (``{}``: the constants)."""
        names = []
        for c in constants:
            self.constants.append(c)
            names.append(f"C[{len(self.constants) - 1}]")
        self.program.append(f"if not ({condition.format(*names, v=var)}): return None")

    def part(self, obj: Any, free: bool, expr: str = "") -> Any:
        """Add ``obj`` to the key (its floats to the leaves where ``free``); returns its copy
        with traced leaves (the object itself when not tracing). ``expr``: the matcher's
        expression of the part (recording)."""
        t = type(obj)
        tokens = self.tokens
        rec = self.program
        var = "x"
        if rec is not None and (t in _ATOMS or t is float):
            rec.append(f"x = {expr}")
        if t is str:
            tokens.append(obj)
            if rec is not None:
                self._test(var, "type({v}) is str and {v} == {0}", obj)
            return obj
        if t is float:
            if not free:
                tokens.append(_PACK(obj))
                if rec is not None:
                    self._test(var, "type({v}) is float and pack({v}) == {0}", _PACK(obj))
                return obj
            tokens.append(float)
            self.leaves.append(obj)
            if rec is not None:
                self._test(var, "type({v}) is float")
                rec.append("leaves.append(x)")
            return obj if self.trace is None else self.trace.leaf(obj)
        if t in _ATOMS:
            tokens.append(t)
            tokens.append(obj)
            if rec is not None:
                self._test(var, "type({v}) is {0} and {v} == {1}", t, obj)
            return obj
        seen = self.memo.get(id(obj))
        if seen is not None:
            tokens.append(_Walk)  # a part met before: the same object again
            tokens.append(seen[0])
            if rec is not None:
                self._test(expr, "{v} is " + seen[2])
            return seen[1]
        index = len(self.memo)
        if rec is not None:
            var = f"v{index}"
            rec.append(f"{var} = {expr}")
            self.firsts.append(var)
        self.memo[id(obj)] = (index, obj, var)  # (kept alive by the scene during the walk)
        tokens.append(t)
        copy = obj
        tracing = self.trace is not None
        if t is np.ndarray:
            if obj.dtype.hasobject:
                raise _Unreplayable("an array of objects")
            tokens.append(obj.dtype)
            tokens.append(obj.shape)
            tokens.append(obj.tobytes())
            if rec is not None:
                self._test(var, "type({v}) is {0} and {v}.dtype == {1} and {v}.shape == {2} "
                           "and {v}.tobytes() == {3}", t, obj.dtype, obj.shape, obj.tobytes())  # fmt: skip
        elif t is tuple or t is list:
            tokens.append(len(obj))
            if rec is not None:
                self._test(var, "type({v}) is {0} and len({v}) == {1}", t, len(obj))
            out = self.values(obj, free, rec is not None and [f"{var}[{i}]" for i in range(len(obj))])
            if tracing:
                copy = t(out)
        elif t is dict:
            keys = tuple(obj)
            if not all(type(k) is str for k in keys):
                raise _Unreplayable("a dict with keys other than strings")
            tokens.append(keys)
            if rec is not None:
                self._test(var, "type({v}) is {0} and tuple({v}) == {1}", t, keys)
            out = self.values(obj.values(), free, rec is not None and [f"{var}[{k!r}]" for k in keys])
            if tracing:
                copy = dict(zip(keys, out, strict=True))
        elif _is_record(t):
            fields = obj.__dict__
            keys = tuple(fields)
            tokens.append(keys)
            exprs = None
            if rec is not None:
                self._test(var, "type({v}) is {0} and tuple({v}.__dict__) == {1}", t, keys)
                rec.append(f"d{index} = {var}.__dict__")
                exprs = [f"d{index}[{k!r}]" for k in keys]
            if isinstance(obj, Gap):  # a gap's numbers shape the contact code: by their bits
                out = [self.part(v, False, e) for v, e in zip(fields.values(), exprs or keys, strict=True)]
            elif t is Contact:  # so do a contact's, but its given normal force is a signal
                out = [
                    self.part(v, k == "normal_force", e)
                    for (k, v), e in zip(fields.items(), exprs or keys, strict=True)
                ]
            else:
                out = self.values(fields.values(), free, exprs)
            if tracing:
                copy = object.__new__(t)
                copy.__dict__.update(zip(keys, out, strict=True))
        elif isinstance(obj, (enum.Enum, np.generic)):
            tokens.append(obj)  # (a member by identity; a numpy scalar by its type and bits)
            if isinstance(obj, np.generic):
                tokens.append(obj.tobytes())
                if rec is not None:
                    self._test(var, "type({v}) is {0} and {v} == {1} and {v}.tobytes() == {2}", t, obj,
                               obj.tobytes())  # fmt: skip
            elif rec is not None:
                self._test(var, "type({v}) is {0} and {v} == {1}", t, obj)
        else:
            raise _Unreplayable(f"a part of type {t.__name__}")
        if tracing:
            self.memo[id(obj)] = (index, copy, var)
        return copy

    def values(self, values, free: bool, exprs: list[str] | None = None) -> list | None:
        """:meth:`part` of each of ``values`` (``exprs``: their matcher's expressions), the
        strings and the floats of a plain walk taken here (the bulk of a scene); returns the
        copies (tracing), else None."""
        if self.trace is not None or self.program is not None:
            return [self.part(v, free, e) for v, e in zip(values, exprs or [""] * len(values), strict=True)]
        tokens = self.tokens
        for v in values:
            t = type(v)
            if t is str:
                tokens.append(v)
            elif t is float:
                if free:
                    tokens.append(float)
                    self.leaves.append(v)
                else:
                    tokens.append(_PACK(v))
            else:
                self.part(v, free)
        return None

    def scene(self, scene: Scene) -> Scene | None:
        """Walk a scene's fields (see the module docstring); returns its traced copy (tracing)."""
        names = set(scene.__dict__)
        if type(scene) is not Scene or names != set(_SCENE_FREE + _SCENE_EXACT + _SCENE_UNREAD):
            raise _Unreplayable("a scene with other fields")
        rec = self.program
        if rec is not None:
            rec.append("if type(s) is not Scene: return None")
            rec.append("d = s.__dict__")
            self._test("d", "set({v}) == {0}", names)
        fields = {}
        for name in _SCENE_EXACT + _SCENE_FREE:
            self.tokens.append(name)
            fields[name] = self.part(scene.__dict__[name], name in _SCENE_FREE, f"d[{name!r}]")
        self.tokens.append(scene.period is None)
        if rec is not None:
            self._test("d", "({v}['period'] is None) == {0}", scene.period is None)
        if self.trace is None:
            return None
        copy = object.__new__(Scene)
        copy.__dict__.update(fields)
        copy.__dict__.update({name: _Unread(name) for name in _SCENE_UNREAD})
        return copy


def _matcher(scene: Scene):
    """The matcher of ``scene``'s key: a function of a scene that returns its leaves if its key
    is ``scene``'s (as :func:`fingerprint` finds it), else None; and that key.

    It is the walk of ``scene`` written out (each test of :meth:`_Walk.part` recorded with the
    token it gives), so that checking a scene of the same structure costs a few comparisons per
    part instead of a walk; the parts met first must be distinct objects, as the walk's memo
    makes them.
    """
    walk = _Walk(record=True)
    walk.scene(scene)
    body = ["def match(s):", "    leaves = []"]
    body += ["    " + line for line in walk.program]
    if walk.firsts:
        body.append(
            f"    if len({{{', '.join(f'id({v})' for v in walk.firsts)}}}) != {len(walk.firsts)}: return None"
        )
    body.append("    return leaves")
    namespace = {"C": tuple(walk.constants), "Scene": Scene, "pack": _PACK}
    exec(compile("\n".join(body), "<nsdyn scene matcher>", "exec"), namespace)
    return namespace["match"], tuple(walk.tokens)


#: Whether a type is walked as a record of fields (see :func:`_is_record`), by type.
_RECORDS: dict[type, bool] = {}


def _is_record(t: type) -> bool:
    """A dataclass whose instances hold all their attributes in ``__dict__`` (no slots)."""
    known = _RECORDS.get(t)
    if known is None:
        known = _RECORDS[t] = (
            dataclasses.is_dataclass(t)
            and all(not c.__dict__.get("__slots__") for c in t.__mro__)
            and "__dict__" in dir(t)
        )
    return known


def fingerprint(scene: Scene) -> tuple[tuple, list[float]] | None:
    """The key of ``scene``'s structure and its leaves (see the module docstring), or None for
    a scene that cannot be replayed.

    Returns
    -------
    key : tuple
        Hashable; equal for two scenes only if they differ in their leaves alone.
    leaves : list of float
        The floats of the forces, signals, gap laws and observables, in the walk's order.
    """
    walk = _Walk(None)
    try:
        walk.scene(scene)
    except (Exception, _Unreplayable):
        return None
    return tuple(walk.tokens), walk.leaves


# -- traced numbers -------------------------------------------------------------------------
class _Trace:
    """What one traced generation recorded: the leaves pinned and classified, the constants of
    the expressions."""

    def __init__(self) -> None:
        self.pinned: set[int] = set()
        self.classed: set[int] = set()
        self.constants: list[Any] = []
        self.count = 0

    def leaf(self, value: float) -> Traced:
        i = self.count
        self.count += 1
        return Traced(value, f"x[{i}]", (i,), self, i)

    def constant(self, value: Any) -> str:
        self.constants.append(value)
        return f"c[{len(self.constants) - 1}]"


#: The operand types an expression records as constants (the others pin the traced number).
_CONSTANTS = (float, int, bool)


def _number(self: Traced, other: Any) -> tuple[Any, str, tuple[int, ...]] | None:
    if type(other) is Traced:
        return other.value, other.source, other.deps
    if type(other) in _CONSTANTS:
        return other, self.trace.constant(other), ()
    return None


def _binary(op, symbol: str):
    def forward(self: Traced, other: Any):
        b = _number(self, other)
        if b is None:
            return op(self.pin(), other)
        return Traced(op(self.value, b[0]), f"({self.source} {symbol} {b[1]})", self.deps + b[2], self.trace)

    def reflected(self: Traced, other: Any):
        a = _number(self, other)
        if a is None:
            return op(other, self.pin())
        return Traced(op(a[0], self.value), f"({a[1]} {symbol} {self.source})", a[2] + self.deps, self.trace)

    return forward, reflected


def _pinning(name: str):
    def method(self: Traced, *args):
        args = tuple(a.pin() if type(a) is Traced else a for a in args)
        return getattr(self.pin(), name)(*args)

    method.__name__ = name
    return method


def _class_of(x: float) -> int:
    """The class of a number that a comparison with 0, 1 or -1 sees: 0, 1, -1, or 2 (other)."""
    return 0 if x == 0.0 else 1 if x == 1.0 else -1 if x == -1.0 else 2


class Traced:
    """A number of a traced generation (see the module docstring): ``value`` (a float), the
    expression that computes it from the leaves ``x`` and constants ``c`` (``source``), and the
    leaves it depends on (``deps``). Not a float: no use of it goes unseen."""

    __slots__ = ("value", "source", "deps", "trace", "leaf")

    def __init__(self, value: Any, source: str, deps: tuple[int, ...], trace: _Trace, leaf: int = -1):
        self.value = value
        self.source = source
        self.deps = deps
        self.trace = trace
        self.leaf = leaf

    def pin(self) -> Any:
        """The value, its leaves pinned (their bits become part of the template's condition)."""
        self.trace.pinned.update(self.deps)
        return self.value

    def _compare_unit(self, other: Any) -> bool:
        """Whether comparing with ``other`` sees only the class (a leaf against 0 or +-1)."""
        return self.leaf >= 0 and type(other) in _CONSTANTS and other in (0, 1, -1)

    def __eq__(self, other: Any) -> bool:
        if self._compare_unit(other):
            self.trace.classed.add(self.leaf)
            return self.value == other
        return self.pin() == (other.pin() if type(other) is Traced else other)

    def __ne__(self, other: Any) -> bool:
        return not self.__eq__(other)

    def __bool__(self) -> bool:
        return self.__ne__(0)

    def __hash__(self) -> int:
        return hash(self.pin())

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") and name.endswith("__"):
            self.pin()  # a protocol probed (numpy's __array__): the number is seen
            raise AttributeError(name)
        return getattr(self.pin(), name)

    (__add__, __radd__) = _binary(operator.add, "+")
    (__sub__, __rsub__) = _binary(operator.sub, "-")
    (__mul__, __rmul__) = _binary(operator.mul, "*")
    (__truediv__, __rtruediv__) = _binary(operator.truediv, "/")
    (__pow__, __rpow__) = _binary(operator.pow, "**")

    def __neg__(self) -> Traced:
        return Traced(-self.value, f"(-{self.source})", self.deps, self.trace)

    def __pos__(self) -> Traced:
        return Traced(+self.value, f"(+{self.source})", self.deps, self.trace)

    def __abs__(self) -> Traced:
        return Traced(abs(self.value), f"abs({self.source})", self.deps, self.trace)


for _name in (
    "__float__", "__int__", "__repr__", "__str__", "__format__", "__round__", "__trunc__", "__floor__",
    "__ceil__", "__lt__", "__le__", "__gt__", "__ge__", "__floordiv__", "__rfloordiv__", "__mod__",
    "__rmod__", "__divmod__", "__rdivmod__", "__reduce__", "__reduce_ex__", "__getnewargs__",
):  # fmt: skip
    if hasattr(float, _name):  # (no protocol a float lacks: a traced number fails where a float fails)
        setattr(Traced, _name, _pinning(_name))


class _Unread:
    """A field of the traced scene the generator does not read: any use stops the generation."""

    __slots__ = ("name",)

    def __init__(self, name: str):
        object.__setattr__(self, "name", name)

    def __getattribute__(self, attr: str) -> Any:
        raise _Unreplayable(f"the generator read the scene's {object.__getattribute__(self, 'name')!r}")


def _stop(self, *args):
    raise _Unreplayable(f"the generator used the scene's {object.__getattribute__(self, 'name')!r}")


for _name in (
    "__bool__", "__len__", "__iter__", "__getitem__", "__contains__", "__eq__", "__ne__", "__hash__",
    "__float__", "__int__", "__index__", "__repr__", "__str__", "__format__", "__array__", "__add__",
    "__radd__", "__sub__", "__rsub__", "__mul__", "__rmul__", "__matmul__", "__rmatmul__", "__truediv__",
    "__rtruediv__", "__neg__", "__lt__", "__le__", "__gt__", "__ge__", "__setattr__", "__reduce_ex__",
):  # fmt: skip
    setattr(_Unread, _name, _stop)


def _keep_traced(value: Any) -> Any:
    """``gen.param``'s conversion in a traced generation: a traced number stays (its slot's
    recipe), any other value is converted as in a full generation."""
    return value if type(value) is Traced else float(value)


# -- templates ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class _Template:
    """A traced generation: the source, the condition on the leaves and the recipes of ``P``."""

    source: str
    #: (leaf, class) of the classified leaves, (leaf, bits) of the pinned ones
    classes: tuple[tuple[int, int], ...]
    bits: tuple[tuple[int, bytes], ...]
    #: ``P`` with the values that do not depend on the leaves, the entries that do, and their
    #: values from the leaves ``x`` and the constants ``c`` (a function that returns them as a list)
    params: np.ndarray
    slots: np.ndarray
    recipes: Any
    constants: tuple
    contact_params: np.ndarray
    n: int
    nc: int
    callback: str
    user_functions: bool

    def matches(self, leaves: list[float]) -> bool:
        """Whether a scene with these leaves (and the template's key) has the template's source."""
        for i, cls in self.classes:
            if _class_of(leaves[i]) != cls:
                return False
        for i, bits in self.bits:
            if _PACK(leaves[i]) != bits:
                return False
        return True

    def generated(self, leaves: list[float]) -> codegen.Generated:
        """The :class:`~nsdyn.compiled.codegen.Generated` of a scene the template matches."""
        params = self.params.copy()
        if self.slots.size:
            params[self.slots] = self.recipes(leaves, self.constants)
        return codegen.Generated(
            source=self.source,
            params=params,
            contact_params=self.contact_params.copy(),
            n=self.n,
            nc=self.nc,
            callback=self.callback,
            user_functions=self.user_functions,
        )


def _trace(scene: Scene, solver, fallback, user_keys, kind: str, full: codegen.Generated) -> _Template | None:
    """The template of ``scene`` (a traced generation), if it gives ``full``'s source and vectors."""
    trace = _Trace()
    walk = _Walk(trace)
    try:
        traced = walk.scene(scene)
        gen, source = codegen.generation(traced, solver, fallback, user_keys, kind, _keep_traced)
        values = list(gen.values)
        cvalues = np.array(gen.cvalues, dtype=float)
        callback = gen.callback
    except (Exception, _Unreplayable):
        return None
    slots = [k for k, v in enumerate(values) if type(v) is Traced]
    # each value as gen.param converts it (float), from the expression the trace recorded
    recipes = eval(f"lambda x, c: [{', '.join(f'float({values[k].source})' for k in slots)}]")
    template = _Template(
        source=source,
        classes=tuple((i, _class_of(walk.leaves[i])) for i in sorted(trace.classed - trace.pinned)),
        bits=tuple((i, _PACK(walk.leaves[i])) for i in sorted(trace.pinned)),
        params=np.array([0.0 if type(v) is Traced else v for v in values], dtype=float),
        slots=np.array(slots, dtype=np.int64),
        recipes=recipes,
        constants=tuple(trace.constants),
        contact_params=cvalues,
        n=full.n,
        nc=full.nc,
        callback=callback,
        user_functions=full.user_functions,
    )
    try:
        again = template.generated(walk.leaves)
    except Exception:
        return None
    same = (
        source == full.source
        and callback == full.callback
        and again.params.shape == full.params.shape
        and again.params.tobytes() == full.params.tobytes()
        and again.contact_params.shape == full.contact_params.shape
        and again.contact_params.tobytes() == full.contact_params.tobytes()
    )
    return template if same else None


#: The generator's settings, the module constants of :mod:`~nsdyn.compiled.codegen` and
#: :mod:`~nsdyn.compiled.emitters` (``ARRAY_COORDINATES``, ``MAX_ENUMERATED``, ...): inputs of the
#: generator as the scene is, read at each use (a test sets them).
_SETTINGS = tuple(
    (module, name)
    for module in (codegen, emitters)
    for name, value in vars(module).items()
    if name.isupper() and type(value) in (int, float, str, bool)
)
#: The emitters' tables, read at each use (a registration changes the code of a part).
_TABLES = (
    emitters.FORCES,
    emitters.GAP_LAWS,
    emitters.SIGNALS,
    emitters.OBSERVABLES,
    emitters.GAPS,
    emitters._FUNCTION_EMITTERS,
)


#: The emitters' tables as :func:`_settings` last read them, and the number of their version.
_TABLES_READ: list = [None, 0]


def _settings() -> tuple:
    """The generator's settings as they are now, and the version of the registered emitters
    (a number that changes where a table does)."""
    tables = tuple(tuple(t.items()) for t in _TABLES)
    read = _TABLES_READ
    if tables != read[0]:  # (entries that are the same objects compare by identity: cheaply)
        read[:] = [tables, read[1] + 1]
    return (tuple(getattr(m, name) for m, name in _SETTINGS), read[1])


#: Templates by (scene key, solver, fallback, user keys, kind, settings); an empty list: seen once.
_TEMPLATES: dict[tuple, list[_Template]] = {}
#: Traced generations that gave no template, by key (tried again at most :data:`MAX_FAILURES` times).
_FAILED: dict[tuple, int] = {}
#: Most templates kept per key (one per pattern of classes and pinned bits), keys kept, and
#: traced generations tried per key that gave no template.
MAX_TEMPLATES, MAX_KEYS, MAX_FAILURES = 4, 256, 2
#: The matchers of the keys with templates and the keys' templates, by everything in a key but
#: the scene's part; the latest first, at most :data:`MAX_MATCHERS` per context (each tried
#: costs a few comparisons).
_MATCHERS: dict[tuple, list[tuple[Any, list[_Template]]]] = {}
MAX_MATCHERS = 8
_LOCK = threading.Lock()


def _replayed(templates: list[_Template], leaves: list[float]) -> codegen.Generated | None:
    """The generation of a scene with ``leaves`` from the first of ``templates`` that matches it."""
    for template in templates:
        if template.matches(leaves):
            try:
                out = template.generated(leaves)
            except Exception:  # (a recipe the scene's numbers make fail: a full generation says why)
                return None
            counters["replayed"] += 1
            return out
    return None


def _context(solver, fallback, user_keys: dict[str, str], kind: str) -> tuple:
    """What a scene's key holds besides the scene's part."""
    fallback_bits = None if fallback is None else fallback.bits
    return (solver, solver.bits, fallback, fallback_bits, tuple(user_keys.items()), kind, _settings())


def _matched(scene: Scene, context: tuple) -> codegen.Generated | None:
    """The generation of ``scene`` from the template of a matcher of ``context``, if one matches."""
    for match, templates in _MATCHERS.get(context, ()):
        try:
            leaves = match(scene)
        except Exception:  # (a scene of another shape: not this key)
            leaves = None
        if leaves is not None:
            return _replayed(templates, leaves)  # (its key; None if not its classes or bits)
    return None


def replayed(
    scene: Scene,
    solver: codegen.SolverSpec,
    fallback: codegen.SolverSpec | None = None,
    user_keys: dict[str, str] | None = None,
    kind: str = "both",
) -> codegen.Generated | None:
    """What :func:`generate` gives, where a template of the scene's structure gives it (the
    later values of a sweep); else None (and nothing else is done)."""
    return _matched(scene, _context(solver, fallback, dict(user_keys or {}), kind))


def generate(
    scene: Scene,
    solver: codegen.SolverSpec,
    fallback: codegen.SolverSpec | None = None,
    user_keys: dict[str, str] | None = None,
    kind: str = "both",
) -> codegen.Generated:
    """:func:`nsdyn.compiled.codegen.generate`, the same result: from a template where one
    matches the scene (see the module docstring), else by a full generation.

    The scene's key is found by the matchers of the keys that have templates (:func:`_matcher`,
    the walk written out for one structure), and only where none matches by the walk.

    Parameters and result as for :func:`~nsdyn.compiled.codegen.generate`: the source, ``P``
    (shape (number of parameters,)) and ``PC`` (shape (number of contact parameters,)).
    """
    user_keys = dict(user_keys or {})
    context = _context(solver, fallback, user_keys, kind)
    out = _matched(scene, context)
    if out is not None:
        return out
    walked = fingerprint(scene)
    if walked is None:
        counters["full"] += 1
        return codegen.generate(scene, solver, fallback, user_keys, kind)
    tokens, leaves = walked
    key = (tokens, context)
    templates = _TEMPLATES.get(key)
    out = _replayed(templates or (), leaves)
    if out is not None:
        return out
    full = codegen.generate(scene, solver, fallback, user_keys, kind)
    counters["full"] += 1
    if templates is None:  # the first scene of its key: made once, perhaps only once
        with _LOCK:
            if len(_TEMPLATES) >= MAX_KEYS:
                _TEMPLATES.pop(next(iter(_TEMPLATES)))
            _TEMPLATES.setdefault(key, [])
        return full
    if len(templates) < MAX_TEMPLATES and _FAILED.get(key, 0) < MAX_FAILURES:
        template = _trace(scene, solver, fallback, user_keys, kind, full)
        with _LOCK:
            if template is None:
                _FAILED[key] = _FAILED.get(key, 0) + 1
                return full
            if not templates:  # the key's first template: its matcher
                match, recorded = _matcher(scene)
                if recorded == tokens:
                    matchers = _MATCHERS.setdefault(context, [])
                    matchers.insert(0, (match, templates))
                    del matchers[MAX_MATCHERS:]
            templates.append(template)
    return full


def clear() -> None:
    """Forget the templates (tests)."""
    with _LOCK:
        _TEMPLATES.clear()
        _FAILED.clear()
        _MATCHERS.clear()
