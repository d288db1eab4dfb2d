"""Generate the Python source of a scene's stepping kernel.

:func:`generate` walks a scene's parts and writes a module with two
``numba.njit`` functions, ``periodic`` (whole forcing periods, observables
evaluated in the loop) and ``trajectory`` (a plain run, as ``simulate``), that
take the step of :class:`~nsdyn.stepping.MoreauMidpoint`. What is specific to
a scene is written out (its forces, gaps and signals, the effects it has, the
unrolled small supports); the rest of the contact step calls the compiled
functions that the Python stepper calls too (:mod:`nsdyn.contact_step`,
:mod:`nsdyn.solvers.kernels`). The *structure* of the scene is written into the source: which
coordinates each force and gap involves, which coefficients are zero or one,
which signals exist (a zero clamping amplitude leaves no code), the active sets
and, for each, how its contact problem is solved. The *values* (masses,
stiffnesses, frequencies, Delassus blocks, LU factors, solver tolerances) go
into one parameter vector ``P`` that the kernel reads at entry. So a parameter
sweep reuses one compiled kernel as long as the structure stays the same.

Contact problems per active set (the unilateral contacts with ``g(q_M) <=`` their
activation tolerance, a value in ``P``,
plus the bilateral ones), where every active set can be written out (at most
:data:`MAX_ENUMERATED` unilateral contacts, and each set solved in one of the
first two ways):

- no contact active: no contact code at all;
- ``enum`` on one frictionless unilateral contact: the closed form
  ``Lambda = -c / G`` for ``c < 0`` (else 0), which is what enumeration
  returns for a one-row LCP;
- ``enum`` on an LCP whose matrix is fixed for the active set (no friction bound
  that depends on the sign of a bilateral impulse, LCP size <= 4): the
  standard form written out, with the LCP matrix and the elimination of
  bilateral rows computed once, when the kernel is built; then, for the small
  LCPs (:data:`MAX_UNROLLED_LCP`, :data:`UNROLL_BUDGET`), the enumeration
  unrolled, with its principal blocks' LU factors
  (:func:`nsdyn.solvers.kernels.lu_factor`), the rare polish that changes the
  support calling :func:`nsdyn.solvers.kernels.refine_scaled`; for the larger
  ones, a call of the search the Python stepper's ``enum`` runs
  (:func:`nsdyn.solvers.enumeration.enum_search_into`); a frictional row with
  static friction has one such block per coefficient (``mu`` and ``mu_s``
  enter the LCP matrix through the bound ``mu Lambda_N``), chosen by whether
  its contact stuck in the last step;
Otherwise (more unilateral contacts, ``lemke``, ``pgs``, ``auto``, a fallback
solver, sign-dependent bounds, an LCP of more than :data:`MAX_STATIC_LCP` rows)
the kernel finds its active set at run time
(:func:`nsdyn.compiled.runtime.active_contacts`): the contacts' gap
gradients, ``M^-1 W`` and the Delassus matrix of all rows (constant for gaps
linear in ``q``) are arrays read from the parameter vector, and each step
selects the rows of the active contacts and solves their problem with
:func:`nsdyn.compiled.runtime.contact_velocity`, which calls
:func:`nsdyn.contact_step.solve_step`, the function the Python stepper calls,
through a C callback (so that the kernel does not compile the solvers again).
The generated code of such a kernel has loops over arrays, not a block per
active set, so its size and compile time grow slowly with the number of contacts.

How the coordinates are held: a scene with at most :data:`ARRAY_COORDINATES`
coordinates (the WRMMA, the bouncing ball, the rocking block) gets a scalar
per coordinate and per quantity (``q0``, ``u0``, the midpoint ``qm0``, the
forces ``h0``, the free velocity ``uf0``, the velocity after the contacts
``ue0``), each step written out coordinate by coordinate, which LLVM keeps in
registers: the fastest code for a small scene. A larger scene gets arrays
(``qs``, ``us``, ``qm``, ``h``, ``uf``, ``ue``; the state is copied in at the
kernel's start and written back at its end, as the scalars are), and the
coordinate-wise parts of the step are loops: the midpoint, the constant forces
(one block of ``P``), the free velocity ``u + M^-1 h dt`` (``M^-1`` a block of
``P``: its diagonal, or its compressed rows), the velocity jump of the
contacts, the finiteness test, the update, the recording and the write-back.
What stays per element (a spring, a damper, a gap force, a signal force on a few
coordinates, an observable) indexes the arrays (``qm[3]``). Every emitter
names a coordinate through :meth:`_Gen.var`, which knows the mode. So the
kernel of a chain of n balls has the same number of lines for every n above
the threshold, and its compile time no longer grows with n
(``benchmarks/bench_compile.py``).

A scene whose contact directions depend on the configuration (a point on a
turning body, two disks) has no fixed Delassus block: its contacts' gaps are
data (a block of ``PC``), evaluated with their rows of ``W`` at ``q_M`` in the
step by loops over the contacts (calling :mod:`nsdyn.kinematics` as the
Python path does), the active set's
block is formed there and solved by :func:`nsdyn.contact_step.solve_step`
through a C callback too (:func:`nsdyn.compiled.runtime.solve_step_c`,
:meth:`_Gen._turning_contacts`): the kernel has the same lines for any number
of such contacts.

Static friction (``Contact.static_friction``): the kernel keeps which contacts
stuck in the last step (the argument ``stk``, read at entry and written back,
as the Python stepper keeps it between runs), uses ``mu_s`` in the bound of a
contact that stuck, and after each solve tests which stuck with the Python
stepper's test (:func:`nsdyn.contact_step.sticks` on
:func:`nsdyn.solvers.kernels.row_bound` in unrolled code,
:func:`nsdyn.contact_step.sticking` on the problem's arrays elsewhere). An
open contact's state is reset. The trajectory kernel records the state of
each step (``STK``) with the impulses.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import re
import struct

import numpy as np

from nsdyn.contact_problem import ContactLCP, ContactProblem
from nsdyn.contact_step import Slot
from nsdyn.errors import ParameterError
from nsdyn.forces import ConstantForce
from nsdyn.geometry import DiskDiskGap
from nsdyn.scene import ContactKind, Scene
from nsdyn.signals import Signal
from nsdyn.solvers import kernels as K
from nsdyn.solvers.kernels import Code, Kind

from . import runtime as RT
from .emitters import CONTACT_GAPS, FORCES, GAPS, OBSERVABLES, SIGNALS, lookup
from .expr import Term, emit_linear
from .protocol import Fail, fail_lines

#: Contact code already generated in this process, by the contacts' data (see ``_Gen.contacts``).
_CONTACT_CODE: dict = {}

__all__ = [
    "Unsupported", "SolverSpec", "Generated", "generate", "MAX_ENUMERATED", "MAX_STATIC_LCP",
    "MAX_UNROLLED_LCP", "ARRAY_COORDINATES",
]

#: Most unilateral contacts a kernel enumerates active sets for (2**k sets, each its own block);
#: a scene with more finds its active set at run time (see the module's docstring). Two: the
#: unrolled blocks cost compile time out of proportion beyond it (a chain of two balls, with
#: three blocks and four unrolled supports, took 8 s of CPU to compile, of three balls 31 s;
#: its run-time kernel, any number of balls, 2-4 s; benchmarks/bench_compile.py), while the
#: run-time active set costs microseconds per step where the unrolled blocks cost about 0.1:
#: the WRMMA with two hammers (``nsdyn reproduce hammers_phase``, 1.1e7 steps) would take a
#: minute instead of a second.
MAX_ENUMERATED = 2
#: The decorator of the generated kernel functions. ``fastmath={"contract"}`` lets LLVM fuse a
#: product and a sum into one multiply-add where the CPU has it (and nothing else: no
#: reassociation, no assumptions about NaN or infinities), which shortens the step's chains of
#: sums; the result agrees with the unfused sums to rounding, the contract between the paths.
KERNEL_DECORATOR = '@njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})'

#: Most coordinates a kernel writes as scalars (``q0``, ``qm0``, ``h0``, ... one statement per
#: coordinate); a scene with more holds them in arrays (``qs``, ``qm``, ``h``, ...) and its
#: coordinate-wise steps are loops, so that the kernel's source and compile time do not grow
#: with the coordinates (see the module docstring). Chosen by measurement (docs/performance.md,
#: ``benchmarks/bench_compile.py --mode``): the scalar kernel of a chain of balls compiles in
#: about 4 s of CPU at 16 coordinates, 7 s at 32 and 13 s at 64 (the array kernel in 3 s at any
#: size), and it is the faster per step where the step is short (a spring column over one
#: enumerated contact: the array kernel takes 10-50 % more ns per step; no difference where the
#: run-time active set takes microseconds).
ARRAY_COORDINATES = 16
#: In array mode, a force along a vector with more nonzero entries than this is a loop over
#: the vector (a block of ``P``), not a statement per entry.
ARRAY_ENTRIES = 4
#: The array of each per-coordinate quantity in array mode (the scalars are its stem and index).
_ARRAY_NAMES = {"q": "qs", "u": "us", "qm": "qm", "h": "h", "uf": "uf", "ue": "ue"}

#: Largest LCP of an active set with a fixed matrix that a kernel solves without the run-time
#: active set: by the unrolled enumeration up to :data:`MAX_UNROLLED_LCP`, by a call of the
#: shared search above it (:meth:`_Gen._enum_call`).
MAX_STATIC_LCP = 4
#: Largest LCP whose 2**n supports are written out. numba's compile time grows faster than the
#: kernel's source (about as its 1.7th power, with the number of branches): the 16 unrolled
#: supports of a four-row LCP were half the compile time of the WRMMA with two hammers, where a
#: call of the shared search (:func:`nsdyn.solvers.enumeration.enum_search_into`) costs about
#: 1 us in the steps that have that active set. Three rows (eight supports) stay unrolled: the
#: WRMMA's own sets.
MAX_UNROLLED_LCP = 3
#: Most supports unrolled in one kernel, over all its active sets, whole sizes at a time
#: (:meth:`_Gen._unrolled_size`): the WRMMA with one hammer unrolls its 4 + 8, a frictional
#: contact with static friction (the stick-slip oscillator) its 2 x 8. The sets above
#: are solved by a call of the shared search (:meth:`_Gen._enum_call`). The WRMMA with two
#: hammers (sets of 2, 3, 3 and 4 rows) unrolls the first only: its kernel compiles in about
#: 15 s of CPU instead of 33 s with every support written out, and its steps cost the same
#: within the machine's noise, because its hammers touch in few steps; a call costs about 1 us
#: more than unrolled supports in a step that has its set (``benchmarks/bench_compile.py``).
UNROLL_BUDGET = 16


#: The data of a kernel's turning contacts (:meth:`_Gen._turning_contacts`), per contact ``i``:
#: ``tk[i]`` 0 for a point gap (:class:`~nsdyn.geometry.Gap`: an affine part and rotation
#: terms; any gap linear in ``q``), 1 for two disks (:class:`~nsdyn.geometry.DiskDiskGap`);
#: ``tbil``, ``tfr``, ``tgiven`` whether it is bilateral, frictional, has a given normal force;
#: the affine normal part ``w0`` in compressed rows (entries ``twp[i] .. twp[i + 1] - 1`` of
#: ``twi``, the coordinates, and ``twv``, the coefficients), the tangent part in ``ttp, tti,
#: ttv``; the rotation terms in ``trp, tri`` (the angle's coordinate) and ``trv`` (the offset
#: [m], two entries a term); ``tgeo[7 i:7 i + 7]`` = ``b0`` [m], the normal ``(nx, ny)``, the
#: tangent ``(tx, ty)`` and the radii ``(Ra, Rb)`` [m]; ``tdix[6 i:6 i + 6]`` the coordinates of
#: x and y of disk a's centre, of disk b's, of their angles (-1: none), ``tdfx[4 i:4 i + 4]``
#: the values of the axes without a coordinate [m]; per row kind ``ten``, ``tet`` the
#: restitutions, ``tvs`` the surface velocity term [m/s], ``tmu``, ``tmus`` the kinetic and
#: static coefficients, ``ttol`` the activation tolerance [m]; and the columns of ``M^-1`` in
#: ``tmcp, tmci, tmcv``.
_TURNING_DATA = {
    "int": ("tk", "tbil", "tfr", "tgiven", "twp", "twi", "ttp", "tti", "trp", "tri", "tdix", "tmcp", "tmci"),
    "float": ("twv", "ttv", "trv", "tgeo", "tdfx", "ten", "tet", "tvs", "tmu", "tmus", "ttol", "tmcv"),
}


class _RunTime(Exception):
    """An active set needs the shared step solver: the kernel finds its active sets at run time."""


class Unsupported(ParameterError):
    """The scene or the solver has a part the kernel generator cannot compile (the message names it)."""


@dataclasses.dataclass(frozen=True)
class SolverSpec:
    """A compiled solver: kind, registry name and option vector (see :mod:`.runtime`)."""

    name: str
    kind: int
    options: tuple[float, ...]
    tol: float

    @functools.cached_property
    def bits(self) -> bytes:
        """The options' and the tolerance's bits: a key of what a kernel is made from holds them
        (equal specs may differ in them, -0.0 and 0.0, and the kernel's parameters with them)."""
        return struct.pack(f"<{len(self.options) + 1}d", *self.options, self.tol)


@dataclasses.dataclass
class Generated:
    """The generated module source with its parameter vectors."""

    source: str
    params: np.ndarray
    contact_params: np.ndarray
    n: int
    nc: int
    #: the C callback the kernel functions take as their last argument ``cv``: ``"contact_step"``
    #: (:func:`nsdyn.compiled.runtime.contact_step_c`), ``"solve_step"``
    #: (:func:`nsdyn.compiled.runtime.solve_step_c`), ``"refine"``
    #: (:func:`nsdyn.compiled.runtime.refine_c`) or ``""`` (none)
    callback: str = ""
    #: whether the kernel calls a researcher's compiled functions (a user force, a part's
    #: ``compiled_form``), whose checks (:func:`nsdyn.compiled.explain`) can depend on the numbers
    user_functions: bool = False


def _lu(A: np.ndarray):
    """``(LU, pivots)`` of :func:`nsdyn.solvers.kernels.lu_factor` for a fixed block, ``(None, None)``
    if it is singular."""
    LU = np.array(A, dtype=np.float64, order="C")
    piv = np.zeros(LU.shape[0], dtype=np.int64)
    if not K.lu_factor(LU, piv):
        return None, None
    return LU, piv


class _Lines:
    def __init__(self):
        self.lines: list[str] = []
        self.level = 0
        self.prefix = ""

    def __call__(self, text: str = "") -> None:
        self.lines.append(self.prefix + text if text else "")

    def indent(self):
        self.level += 1
        self.prefix = "    " * self.level

    def dedent(self):
        self.level -= 1
        self.prefix = "    " * self.level

    def extend(self, lines: list[str], extra: int = 0) -> None:
        if not extra and not self.level:
            self.lines.extend(lines)
            return
        prefix = "    " * (self.level + extra)
        self.lines.extend([prefix + line if line else "" for line in lines])


def _lit(value: float) -> str:
    return repr(float(value))


#: The bits of six numbers (a key's floats, exactly: ``0.0 == -0.0`` would merge two keys).
_BITS6 = struct.Struct("<6d").pack


def _restitution_folded(contact, tangent: bool, eps: float) -> bool:
    """Whether a row's restitution ``eps`` is written as the literal 0 (no term), not as a
    parameter: a unilateral contact's normal restitution is a parameter whatever its value (a
    sweep through e = 0 keeps the kernel); a bilateral one has none, and a tangent row's is a
    term only where it is not zero."""
    return eps == 0.0 and (tangent or contact.kind is not ContactKind.UNILATERAL)


class _Gen:
    def __init__(self, scene: Scene, solver: SolverSpec, fallback: SolverSpec | None, user_keys):
        self.scene = scene
        self.solver = solver
        self.fallback = fallback
        self.user_keys = user_keys
        # parameters of the forces, signals and observables (P), and of the contacts (PC):
        # the contact code and its parameters are reused for scenes with the same contacts
        self.values: list[float] = []
        self.cvalues: list[float] = []
        self.sink = self.values
        self.n = scene.n
        self.nc = len(scene.contacts)
        #: per step: the signal terms so far, by function (see emitters._shared)
        self.signal_cache: dict[str, list[tuple[str, str]]] = {}
        #: the square waves' state, carried from step to step: (their sign, the step number
        #: from which it is evaluated again, the line of its argument's growth per step)
        self.signal_state: list[tuple[str, str, str]] = []
        #: a researcher's compiled functions the kernel calls: key -> the part they belong to
        self.user_functions: dict[str, str] = {}
        self.tmp = 0
        self.uses_refine = False
        #: an active set's enumeration calls nsdyn.solvers.enumeration.enum_search_into
        self.uses_enum = False
        #: the turning contacts' step calls nsdyn.contact_step.solve_step
        self.uses_dynamic = False
        #: lines of the kernel's start that the turning contacts need (their arrays)
        self.contact_setup: list[str] = []
        #: set-up lines of the run-time active set (None: the active sets are enumerated)
        self.runtime: list[str] | None = None
        #: the per-coordinate quantities are arrays (see :data:`ARRAY_COORDINATES`, :meth:`var`)
        self.arrays = self.n > ARRAY_COORDINATES
        #: ranges of ``P`` read as array views (:meth:`param_block`), not as scalars
        self.blocks: list[tuple[int, int]] = []
        #: set-up lines of those views
        self.block_setup: list[str] = []
        #: a contact has static friction: the kernel keeps which contacts stuck (argument ``stk``)
        self.static = scene.has_static_friction

    # -- parameters and terms -------------------------------------------------------------
    #: How a value becomes an entry of ``P`` (:func:`float`; a traced generation keeps its traced
    #: numbers, see :mod:`nsdyn.compiled.replay`).
    value = staticmethod(float)

    def param(self, value: float) -> str:
        if self.sink is self.values:
            self.values.append(self.value(value))
            return f"p{len(self.values) - 1}"
        self.cvalues.append(float(value))
        return f"pc{len(self.cvalues) - 1}"

    def param_block(self, values) -> str:
        """Put ``values`` into ``P`` as one block; returns the name of its view (set up at the
        kernel's start), which the generated code indexes."""
        if self.sink is not self.values:
            raise AssertionError("parameter blocks are not for the contact code")
        start = len(self.values)
        self.values.extend(self.value(v) for v in values)
        self.blocks.append((start, len(self.values)))
        name = f"pb{len(self.blocks) - 1}"
        self.block_setup.append(f"{name} = P[{start}:{len(self.values)}]")
        return name

    # -- the per-coordinate quantities ----------------------------------------------------
    def var(self, stem: str, j: int) -> str:
        """The name of coordinate ``j`` of a per-coordinate quantity, whichever the kernel's mode.

        ``stem`` is one of ``"q"``, ``"u"`` (the state), ``"qm"`` (the midpoint), ``"h"`` (the
        forces), ``"uf"`` (the free velocity), ``"ue"`` (the velocity at the step's end). Scalar
        mode: ``qm3``; array mode (:data:`ARRAY_COORDINATES`): ``qm[3]``. Every emitter names the
        coordinates through this function.
        """
        if self.arrays:
            return f"{_ARRAY_NAMES[stem]}[{j}]"
        return f"{stem}{j}"

    def vars(self, stem: str) -> list[str]:
        """:meth:`var` of every coordinate."""
        return [self.var(stem, j) for j in range(self.n)]

    def loop(self, L: _Lines, body: list[str], count: int | None = None) -> None:
        """Emit ``for j_a in range(count)`` (default: the coordinates) over ``body``."""
        L(f"for j_a in range({self.n if count is None else count}):")
        for line in body:
            L("    " + line)

    def dense(self, w) -> bool:
        """Whether a vector over the coordinates is written as a loop (array mode, more than
        :data:`ARRAY_ENTRIES` nonzero entries), not as a statement per entry."""
        return self.arrays and int(np.count_nonzero(w)) > ARRAY_ENTRIES

    def copy_coordinates(self, dst: str, src: str, L: _Lines) -> None:
        """Emit ``dst = src`` for every coordinate (stems of :meth:`var`)."""
        if self.arrays:
            self.loop(L, [f"{_ARRAY_NAMES[dst]}[j_a] = {_ARRAY_NAMES[src]}[j_a]"])
            return
        for j in range(self.n):
            L(f"{dst}{j} = {src}{j}")

    def velocity_jump(self, jumps: list[str | None], L: _Lines) -> None:
        """Emit ``ue_j = uf_j + jumps[j]`` (``uf_j`` where ``jumps[j]`` is None)."""
        if not self.arrays:
            for j, du in enumerate(jumps):
                L(f"ue{j} = uf{j} + {du}" if du else f"ue{j} = uf{j}")
            return
        if any(du is None for du in jumps):
            self.copy_coordinates("ue", "uf", L)
        for j, du in enumerate(jumps):
            if du:
                L(f"ue[{j}] = uf[{j}] + {du}")

    def term(self, value: float, var: str | None) -> Term:
        value = float(value)
        if value in (0.0, 1.0, -1.0):
            return Term(value, _lit(value), var)
        return Term(value, self.param(value), var)

    def fresh(self, stem: str) -> str:
        """A new temporary name: ``stem`` and a number (``stem_c`` and a number in contact code)."""
        self.tmp += 1
        return f"{stem}{self.tmp}" if self.sink is self.values else f"{stem}_c{self.tmp}"

    def dot(self, coeffs, vars_) -> str | None:
        """Source of the sum of products ``coeffs . vars_`` (left to right, zeros dropped, units
        folded); ``None`` if it is exactly zero."""
        if isinstance(coeffs, np.ndarray):
            coeffs = coeffs.tolist()  # (the same values; Python floats compare faster)
        return emit_linear([self.term(a, v) for a, v in zip(coeffs, vars_, strict=True) if a != 0.0])

    # -- signals and forces (the emitters of nsdyn.compiled.emitters) ----------------------
    def signal(self, sig: Signal, L: _Lines) -> str:
        """Emit lines computing ``sig.value(tM)``; returns an expression."""
        exprs = []
        for p in sig.terms():
            emitter = lookup(SIGNALS, p)
            if emitter is None:
                raise Unsupported(f"signal {p!r} has no compiled form")
            e = emitter.emit(self, p, L)
            if e != "0.0":
                exprs.append(e)
        if not exprs:
            return "0.0"
        out = exprs[0]
        for e in exprs[1:]:
            out = f"({out} + {e})"
        return out

    def constant_forces(self) -> np.ndarray:
        """The sum of the scene's constant forces, shape (n,)."""
        hc = np.zeros(self.n)
        for element in self.scene.forces:
            if isinstance(element, ConstantForce):
                hc += element.force
        return hc

    def forces(self, L: _Lines) -> None:
        """Emit the forces ``h`` at the midpoint (in array mode, after :meth:`step` has set them to the
        constant forces)."""
        if not self.arrays:
            hc = self.constant_forces()
            # every coordinate a constant force is given on has a parameter, whatever its value
            named = np.zeros(self.n, dtype=bool)
            for element in self.scene.forces:
                if isinstance(element, ConstantForce):
                    named |= element.coordinates_acted_on
            for j in range(self.n):
                L(f"h{j} = {self.param(hc[j]) if named[j] else _lit(0.0)}")
        for element in self.scene.forces:
            if isinstance(element, ConstantForce):
                continue
            emitter = lookup(FORCES, element)
            if emitter is None:
                raise Unsupported(
                    f"force element {element.name!r} ({type(element).__name__}) has no compiled form"
                )
            L(f"# {type(element).__name__} {element.name!r}")
            emitter.emit(self, element, L)

    def gap_value(self, gap, owner: str, L: _Lines, q: list[str] | None = None) -> str:
        """Emit the value of a gap at ``q`` (names; default the midpoint ``qm``); returns its name."""
        q = q or self.vars("qm")
        if not gap.is_linear:
            return self._gap_form(gap, owner).value(self, gap, q, L)
        d = self.dot(gap.w0, q) or "0.0"
        g = self.fresh("g")
        L(f"{g} = {d}" if gap.b0 == 0.0 else f"{g} = {d} + {self.param(gap.b0)}")
        return g

    @staticmethod
    def _gap_form(gap, owner: str):
        form = GAPS.get(type(gap))
        if form is None:
            raise Unsupported(f"{owner!r}: gap {gap.name!r} ({type(gap).__name__}) has no compiled form")
        return form

    def _touches(self, gap, owner: str) -> set[int]:
        """The coordinates a gap's normal and tangent directions can involve."""
        if gap.is_linear:
            return {int(j) for j in np.nonzero(gap.w0)[0]} | {int(j) for j in np.nonzero(gap.tangent_w0)[0]}
        return self._gap_form(gap, owner).touches(gap)

    def gap_direction(
        self, gap, L: _Lines, q: list[str] | None = None, tangent: bool = False, owner: str = ""
    ) -> list[str | None]:
        """Emit the normal (or tangent) direction of a gap at ``q`` (default ``qm``): one expression
        per coordinate, None where it is exactly zero."""
        q = q or self.vars("qm")
        if gap.is_linear:
            w = gap.tangent_w0 if tangent else gap.w0
            return [None if v == 0.0 else self.term(v, "").code for v in w]
        return self._gap_form(gap, owner or gap.name).direction(self, gap, q, L, tangent)

    def add_along_gap(self, gap, s: str, op: str, L: _Lines) -> None:
        """Emit ``h = h op s w(q_M)`` along the gap's normal direction."""
        if gap.is_linear:
            self.add_along(gap.w0, s, op, L)
            return
        for j, e in enumerate(self.gap_direction(gap, L)):
            if e is not None:
                h = self.var("h", j)
                L(f"{h} = {h} {op} {s} * {e}")

    def add_along(self, w, s: str, op: str, L: _Lines) -> None:
        """Emit ``h = h op s w`` (``op`` "+" or "-") for the nonzero entries of ``w`` (in array mode,
        a loop over ``w`` as a block of ``P`` where it has more than :data:`ARRAY_ENTRIES` of them)."""
        if self.dense(w):
            blk = self.param_block(w)
            self.loop(L, [f"h[j_a] = h[j_a] {op} {s} * {blk}[j_a]"])
            return
        for j in range(self.n):
            if w[j] == 0.0:
                continue
            h = self.var("h", j)
            if w[j] == 1.0:
                L(f"{h} = {h} {op} {s}")
            elif w[j] == -1.0:
                L(f"{h} = {h} {'+' if op == '-' else '-'} {s}")
            else:
                L(f"{h} = {h} {op} {s} * {self.param(w[j])}")

    # -- the step -------------------------------------------------------------------------
    def step(self) -> list[str]:
        scene = self.scene
        n, nc = self.n, self.nc
        L = _Lines()
        self.signal_cache = {}
        self.signal_state = []
        L("tM = t + hdt")
        if self.arrays:  # the midpoint; the constant forces a block of P, whatever their values
            hc = self.param_block(self.constant_forces())
            self.loop(L, ["qm[j_a] = qs[j_a] + hdt * us[j_a]", f"h[j_a] = {hc}[j_a]"])
        else:
            for j in range(n):
                L(f"qm{j} = q{j} + hdt * u{j}")
        self.forces(L)
        for i, c in enumerate(scene.contacts):
            if c.frictional and c.normal_force is not None:
                L(f"# normal force of contact {c.name!r}")
                L(f"nfs{i} = {self.signal(c.normal_force, L)}")
        if self.arrays:
            self.free_velocity(L)
        else:
            for j in range(n):
                L(f"xh{j} = h{j} * dt")
            Minv = scene.inverse_mass
            for i in range(n):
                du = self.dot(Minv[i], [f"xh{j}" for j in range(n)])
                L(f"uf{i} = u{i} + {du}" if du else f"uf{i} = u{i}")
        if nc == 0:
            self.copy_coordinates("ue", "uf", L)
        else:
            self.contacts(L)
        L("fin = True")
        if self.arrays:
            # the update and the test in one pass: a failed step returns before the state
            # is written back, so the updated ``qs`` of a failed step is never seen
            self.loop(L, ["if not math.isfinite(ue[j_a]):", "    fin = False",
                          "qs[j_a] = qm[j_a] + hdt * ue[j_a]", "us[j_a] = ue[j_a]"])  # fmt: skip
        else:
            for j in range(n):
                L(f"if not math.isfinite(ue{j}):")
                L("    fin = False")
        L("if not fin:")
        L.extend(fail_lines(Fail.NONFINITE_VELOCITY, time="t", active_set="aset"), 1)
        if not self.arrays:
            for j in range(n):
                L(f"q{j} = qm{j} + hdt * ue{j}")
                L(f"u{j} = ue{j}")
        return L.lines

    def free_velocity(self, L: _Lines) -> None:
        """Array mode: ``u_free = u + M^-1 h dt`` as a loop, ``M^-1`` a block of ``P`` (its diagonal,
        or its compressed rows). The sums are those of the scalar code (``M^-1_ij (h_j dt)``,
        left to right over the row's nonzero entries)."""
        Minv = self.scene.inverse_mass
        n = self.n
        if not np.any(Minv - np.diag(np.diag(Minv))):
            mi = self.param_block(np.diag(Minv))
            self.loop(L, [f"uf[j_a] = us[j_a] + {mi}[j_a] * (h[j_a] * dt)"])
            return
        ptr, idx, val = [0], [], []
        for i in range(n):
            nz = np.nonzero(Minv[i])[0]
            idx.extend(int(j) for j in nz)
            val.extend(float(Minv[i, j]) for j in nz)
            ptr.append(len(idx))
        # the integers are exact in P (far below 2**53)
        mp, mc, mv = self.param_block(ptr), self.param_block(idx), self.param_block(val)
        self.loop(L, [
            "dua = 0.0",
            f"for k_a in range(int({mp}[j_a]), int({mp}[j_a + 1])):",
            f"    dua += {mv}[k_a] * (h[int({mc}[k_a])] * dt)",
            "uf[j_a] = us[j_a] + dua",
        ])  # fmt: skip

    def contacts(self, L: _Lines) -> None:
        """The contact part of the step, reused from :data:`_CONTACT_CODE` for equal contacts."""
        key = self._contact_key()
        hit = _CONTACT_CODE.get(key)
        if hit is None:
            sub = _Lines()
            # numbered on their own, so that the cached code is the same whichever scene
            # first generated it (a kernel's source must not depend on the process's history)
            tmp, self.tmp = self.tmp, 0
            self.sink = self.cvalues
            try:
                self._contacts(sub)
            finally:
                self.sink = self.values
                self.tmp = tmp
            hit = (sub.lines, list(self.cvalues), self.uses_dynamic, self.uses_refine, self.runtime,
                   list(self.contact_setup), self.uses_enum)  # fmt: skip
            if len(_CONTACT_CODE) > 256:
                _CONTACT_CODE.clear()
            _CONTACT_CODE[key] = hit
        lines, cvalues, dynamic, refines, runtime, setup, enum_calls = hit
        self.contact_setup = list(setup)
        self.uses_enum = self.uses_enum or enum_calls
        self.uses_dynamic = self.uses_dynamic or dynamic
        L.extend(lines)
        self.cvalues = list(cvalues)
        self.uses_refine = self.uses_refine or refines
        self.runtime = runtime

    def _contact_key(self):
        """Everything the contact code and its parameters are made from: the contacts' names (the
        code's comments), kinds and gaps, and their numbers by their bits (-0.0 is not 0.0 in
        ``PC``), so that the code cached for one scene is the code of every scene with the key."""
        scene = self.scene
        fallback = None if self.fallback is None else (self.fallback, self.fallback.bits)
        parts = [self.n, self.nc, self.arrays, scene.inverse_mass.tobytes(), self.solver, self.solver.bits,
                 fallback]  # fmt: skip
        for c in scene.contacts:
            g = c.gap
            form = GAPS.get(type(g))
            parts.append(
                (
                    c.name,
                    type(g).__name__,
                    None if g.is_linear or form is None else form.key(g),
                    c.kind.value,
                    g.w0.tobytes(),
                    g.tangent_w0.tobytes(),
                    _BITS6(g.b0, c.restitution, c.tangent_restitution, c.friction, c.surface_velocity,
                           c.activation_tolerance),  # fmt: skip
                    c.normal_force is None,
                    None if c.static_friction is None else struct.pack("<d", c.static_friction),
                )
            )
        return tuple(parts)

    def _contacts(self, L: _Lines) -> None:
        scene = self.scene
        contacts = scene.contacts
        if not scene.is_linear:
            self._turning_contacts(L)
            return
        WN = np.column_stack([c.gap.w0 for c in contacts])
        WT = np.column_stack([c.gap.tangent_w0 for c in contacts])
        b = np.array([c.gap.b0 for c in contacts])
        W = np.hstack([WN, WT])
        MinvW = scene.inverse_mass @ W
        G_all = W.T @ MinvW
        self.WN, self.WT, self.MinvW, self.G_all, self.b = WN, WT, MinvW, G_all, b
        uni = [i for i, c in enumerate(contacts) if c.kind is ContactKind.UNILATERAL]
        if len(uni) <= MAX_ENUMERATED:
            sub = _Lines()
            saved = len(self.cvalues), self.tmp, len(self.contact_setup)
            try:
                self._enumerated(sub, uni)
            except _RunTime:
                del self.cvalues[saved[0] :]
                self.tmp = saved[1]
                del self.contact_setup[saved[2] :]
                self.uses_refine = False
                self.uses_enum = False
            else:
                L.extend(sub.lines)
                return
        self.run_time_active_set(L)

    def _enumerated(self, L: _Lines, uni: list[int]) -> None:
        """The active sets written out, each solved in closed form or by the unrolled enumeration
        (raises :class:`_RunTime` for a set that needs the shared step solver)."""
        scene = self.scene
        contacts = scene.contacts
        WN, b = self.WN, self.b
        bil = [i for i, c in enumerate(contacts) if c.kind is ContactKind.BILATERAL]
        qm = self.vars("qm")
        self.unrolled_size = self._unrolled_size(uni, bil)
        L("aset = 0")
        for bit, i in enumerate(uni):
            g = self.dot(WN[:, i], qm)
            g = g or "0.0"
            if b[i] != 0.0:
                g = f"{g} + {self.param(b[i])}"
            # the scene's activation tolerance, read as data (as MoreauMidpoint.step reads it)
            L(f"act{i} = ({g}) <= {self.param(contacts[i].activation_tolerance)}")
            L(f"if act{i}:")
            L(f"    aset |= {1 << bit}")
        for i in bil:
            L(f"act{i} = True")
        self.sign_dependent = any(
            c.kind is ContactKind.BILATERAL and c.frictional and c.normal_force is None for c in contacts
        )
        count = 1 << len(uni)
        for mask in range(count):
            a = sorted(bil + [i for bit, i in enumerate(uni) if mask >> bit & 1])
            if count == 1:
                L("if True:")
            elif mask == 0:
                L(f"if aset == {mask}:")
            elif mask == count - 1:
                L("else:")
            else:
                L(f"elif aset == {mask}:")
            L.indent()
            self.active_set(a, L)
            L.dedent()

    def _unrolled_size(self, uni: list[int], bil: list[int]) -> int:
        """The largest LCP whose supports the kernel writes out: the largest ``s`` <=
        :data:`MAX_UNROLLED_LCP` for which the supports of all active sets with an LCP of at
        most ``s`` rows fit in :data:`UNROLL_BUDGET` (sets of one size are treated alike, so that
        two equal contacts cost the same per step)."""
        contacts = self.scene.contacts
        sets = []  # (LCP size, blocks: one per combination of static coefficients)
        for mask in range(1 << len(uni)):
            a = bil + [i for bit, i in enumerate(uni) if mask >> bit & 1]
            nt = sum(1 for i in a if contacts[i].frictional)
            sticky = sum(1 for i in a if contacts[i].frictional and contacts[i].static_friction is not None)
            sets.append((len(a) + 2 * nt - len(bil), 2**sticky))  # the bilateral normal rows are eliminated
        best = 0
        for size in range(1, MAX_UNROLLED_LCP + 1):
            if sum(blocks * 2**k for k, blocks in sets if 0 < k <= size) <= UNROLL_BUDGET:
                best = size
        return best

    def active_set(self, a: list[int], L: _Lines) -> None:
        scene = self.scene
        contacts = scene.contacts
        n, nc = self.n, self.nc
        for i in range(nc):
            if i not in a:
                L(f"pn{i} = 0.0")
                L(f"pt{i} = 0.0")
        if not a:
            self.copy_coordinates("ue", "uf", L)
        f = [i for i in a if contacts[i].frictional]
        if self.static:  # an open (or frictionless) contact has nothing to stick to
            for i in range(nc):
                if i not in f:
                    L(f"sk{i} = False")
        if not a:
            return
        rows = a + [nc + i for i in f]
        m = len(rows)
        nn = len(a)
        nt = len(f)
        Wsub = np.hstack([self.WN[:, a], self.WT[:, f]])
        G = self.G_all[np.ix_(rows, rows)]
        eps = [contacts[i].restitution for i in a] + [contacts[i].tangent_restitution for i in f]
        names = [contacts[i].name for i in a] + [contacts[i].name for i in f]
        L(f"# active: {', '.join(names[:nn])}" + (f"; friction: {', '.join(names[nn:])}" if nt else ""))
        ufv = self.vars("uf")
        uv = self.vars("u")
        for r in range(m):
            wuf = self.dot(Wsub[:, r], ufv) or "0.0"
            if not _restitution_folded(contacts[a[r]] if r < nn else contacts[f[r - nn]], r >= nn, eps[r]):
                wu = self.dot(Wsub[:, r], uv) or "0.0"
                L(f"c{r} = {wuf} + {self.param(eps[r])} * {wu}")
            else:
                L(f"c{r} = {wuf}")
        for t, i in enumerate(f):
            vs = contacts[i].surface_velocity
            if vs != 0.0:
                L(f"c{nn + t} = c{nn + t} - {self.param((1.0 + contacts[i].tangent_restitution) * vs)}")
        # friction bounds (static friction: the coefficient ``mf`` of a row is mu_s after a step
        # in which its contact stuck, ``sk``)
        pos = {i: k for k, i in enumerate(a)}
        normal_of = []
        given = []
        for t, i in enumerate(f):
            if self.static:
                mu_k = self.param(contacts[i].friction)
                ms = contacts[i].static_friction
                L(f"mf{t} = {self.param(ms)} if sk{i} else {mu_k}" if ms is not None else f"mf{t} = {mu_k}")
            nf = contacts[i].normal_force
            if nf is None:
                normal_of.append(pos[i])
                given.append(False)
                L(f"bd{t} = 0.0")
            else:
                normal_of.append(-1)
                given.append(True)
                L(f"nf{t} = nfs{i}")
                mf = f"mf{t}" if self.static else self.param(contacts[i].friction)
                L(f"bd{t} = {mf} * nf{t} * dt")
                L(f"if bd{t} < 0.0:")
                L.extend(
                    fail_lines(
                        Fail.NEGATIVE_NORMAL_FORCE, time="t", active_set="aset", which=str(i),
                        value=f"nf{t}", time_mid="tM",
                    ),
                    1,
                )  # fmt: skip
        bilateral = [contacts[i].kind is ContactKind.BILATERAL for i in a]
        mu = [contacts[i].friction for i in f]
        spec = self.solver
        closed = (
            spec.kind == Kind.ENUM
            and self.fallback is None
            and m == 1
            and not bilateral[0]
            and spec.tol < 0.5
            and spec.options[1] >= 1
        )
        sign_dep = self.sign_dependent and any(k >= 0 for k in normal_of)
        static = spec.kind == Kind.ENUM and self.fallback is None and not sign_dep
        # static friction: a frictional row's coefficient, in the LCP matrix (through mu Lambda_N),
        # is mu or mu_s as its contact stuck or not: one block per combination
        sticky = [t for t, i in enumerate(f) if contacts[i].static_friction is not None]
        variants = []
        self.enum_call = False
        for combo in range(1 << len(sticky)):
            mu_v = list(mu)
            for bit, t in enumerate(sticky):
                if combo >> bit & 1:
                    mu_v[t] = contacts[f[t]].static_friction
            prob = ContactProblem(
                G=G,
                c=np.ones(m),
                n_normal=nn,
                bilateral=np.array(bilateral, dtype=bool),
                mu=np.array(mu_v, dtype=float),
                normal_of=np.array(normal_of, dtype=np.int64),
                bound=np.ones(nt),
                sign=np.ones(nt),
                names=tuple(names),
            )
            lcp = None
            if static and not closed:
                try:
                    lcp = ContactLCP.from_problem(prob)
                except Exception:
                    static = False
                if lcp is not None and (lcp.q.size > MAX_STATIC_LCP or lcp.q.size > spec.options[1]):
                    static = False
                if static and lcp.q.size > self.unrolled_size:
                    self.enum_call = True  # beyond the unrolled supports' bounds: a call of the shared search
            variants.append((prob, lcp))
        if closed:
            self.closed_form(G, a, L)
        elif static and len(variants) == 1:
            self.static_enum(variants[0][0], variants[0][1], given, L)
        elif static:
            L("sv = " + " | ".join(f"({int(1 << bit)} if sk{f[t]} else 0)" for bit, t in enumerate(sticky)))
            for combo, (prob, lcp) in enumerate(variants):
                last = combo == len(variants) - 1
                L("if sv == 0:" if combo == 0 else "else:" if last else f"elif sv == {combo}:")
                L.indent()
                self.static_enum(prob, lcp, given, L)
                L.dedent()
        else:
            raise _RunTime  # this set needs the shared step solver: the kernel's sets are found at run time
        # impulses -> velocity
        imp = [f"imp{r}" for r in range(m)]
        self.velocity_jump([self.dot(self.MinvW[i, rows], imp) for i in range(n)], L)
        for k, i in enumerate(a):
            L(f"pn{i} = imp{k}")
        for i in a:
            if i not in f:
                L(f"pt{i} = 0.0")
        for t, i in enumerate(f):
            L(f"pt{i} = imp{nn + t}")
        if self.static:  # which contacts stuck: the Python stepper's test (nsdyn.contact_step.sticks)
            for t, i in enumerate(f):
                k = normal_of[t]
                normal = f"imp{k}" if k >= 0 else "0.0"
                L(f"sk{i} = sticks(imp{nn + t}, row_bound(mf{t}, 1.0, {normal}, {k}, bd{t}))")

    def _turning_contacts(self, L: _Lines) -> None:
        """Contacts whose directions depend on the configuration (a turning body, two disks).

        As :meth:`MoreauMidpoint.step <nsdyn.stepping.MoreauMidpoint.step>` with nonlinear gaps:
        the gaps at ``q_M`` decide the active set; the rows of ``W`` of the active contacts
        (normals, then the tangents of the frictional ones) are evaluated at ``q_M``; the
        Delassus block ``G = W^T M^-1 W`` and ``c = W^T u_free + eps W^T u`` are formed in the
        step and the problem is solved by :func:`nsdyn.contact_step.solve_step` (through the
        callback :func:`~nsdyn.compiled.runtime.solve_step_c`).

        Every contact's gap is data (:data:`_TURNING_DATA`), with the contacts' restitutions,
        friction coefficients and tolerances and the columns of ``M^-1``, one block of ``PC``.
        The step is loops over the contacts and the rows (:meth:`_turning_gap`,
        :meth:`_turning_row`), the same lines for any number of contacts, so that the kernel's
        source, compile time and memory do not grow with them. The per-contact state (active,
        impulses, signs, stuck) is in arrays, as the run-time active set keeps it. The arrays
        are read in place: a helper function taking them as arguments would count references
        to each of them at every call, which cost more than the step's arithmetic.
        """
        scene = self.scene
        n, nc = self.n, self.nc
        contacts = scene.contacts
        Minv = scene.inverse_mass
        fr = [i for i, c in enumerate(contacts) if c.frictional]
        mmax = nc + len(fr)
        self.uses_dynamic = True
        ints: dict[str, list[int]] = {k: [] for k in _TURNING_DATA["int"]}
        floats: dict[str, list[float]] = {k: [] for k in _TURNING_DATA["float"]}
        for key in ("twp", "ttp", "trp"):
            ints[key].append(0)
        width = 1
        for c in contacts:
            g = c.gap
            disks = type(g) is DiskDiskGap
            if not g.is_linear and type(g) not in CONTACT_GAPS:  # (explain says so before)
                raise Unsupported(
                    f"contact {c.name!r}: gap {g.name!r} ({type(g).__name__}) has no compiled form"
                )
            width = max(width, len(self._touches(g, c.name)))
            ints["tk"].append(int(disks))
            ints["tbil"].append(int(c.kind is ContactKind.BILATERAL))
            ints["tfr"].append(int(c.frictional))
            ints["tgiven"].append(int(c.frictional and c.normal_force is not None))
            for w, idx, val, ptr in ((g.w0, "twi", "twv", "twp"), (g.tangent_w0, "tti", "ttv", "ttp")):
                nz = [] if disks else [int(j) for j in np.nonzero(w)[0]]
                ints[idx].extend(nz)
                floats[val].extend(float(w[j]) for j in nz)
                ints[ptr].append(len(ints[idx]))
            if disks:
                ints["tdix"].extend(int(v) for v in (*g.centre_index.ravel(), *g.angle_index))
                floats["tdfx"].extend(float(v) for v in g.centre_fixed.ravel())
                floats["tgeo"].extend([0.0] * 5 + [float(g.radii[0]), float(g.radii[1])])
            else:
                if not g.is_linear:
                    ints["tri"].extend(int(j) for j in g.rot_index)
                    floats["trv"].extend(float(v) for v in g.rot_vec.ravel())
                nx, ny = (float(v) for v in g.normal) if not g.is_linear else (0.0, 0.0)
                tx, ty = (float(v) for v in g.tangent) if not g.is_linear else (0.0, 0.0)
                floats["tgeo"].extend([float(g.b0), nx, ny, tx, ty, 0.0, 0.0])
                ints["tdix"].extend([-1] * 6)
                floats["tdfx"].extend([0.0] * 4)
            ints["trp"].append(len(ints["tri"]))
            floats["ten"].append(float(c.restitution))
            floats["tet"].append(float(c.tangent_restitution))
            floats["tvs"].append((1.0 + c.tangent_restitution) * c.surface_velocity if c.frictional else 0.0)
            floats["tmu"].append(float(c.friction))
            floats["tmus"].append(float(c.static_coefficient))
            floats["ttol"].append(float(c.activation_tolerance))
        # the columns of M^-1: column k's entries tmcp[k] .. tmcp[k + 1] - 1 of tmci (rows), tmcv
        ints["tmcp"].append(0)
        for k in range(n):
            nz = np.nonzero(Minv[:, k])[0]
            ints["tmci"].extend(int(j) for j in nz)
            floats["tmcv"].extend(float(Minv[j, k]) for j in nz)
            ints["tmcp"].append(len(ints["tmci"]))
        # one block of PC each (the integers exact, far below 2**53), read as views
        fstart = len(self.cvalues)
        views = []
        for name, vals in floats.items():
            a = len(self.cvalues) - fstart
            views.append(f"{name} = tF[{a}:{a + len(vals)}]")
            self.cvalues.extend(vals)
        fend = len(self.cvalues)
        istart = fend
        for name, vals in ints.items():
            a = len(self.cvalues) - istart
            views.append(f"{name} = tI[{a}:{a + len(vals)}]")
            self.cvalues.extend(float(v) for v in vals)
        n_int = len(self.cvalues) - istart
        n_opt, n_opt2 = len(self.solver.options), len((self.fallback or self.solver).options)
        size_f, size_i = RT.step_blocks(n_opt, n_opt2, mmax, len(fr))
        H = RT.StepHeader
        self.contact_setup = [
            f"# {nc} contacts with turning gaps, as data",
            f"tF = PC[{fstart}:{fend}]",
            f"tI = np.empty({max(n_int, 1)}, dtype=np.int64)",
            f"for j_t in range({n_int}):",
            f"    tI[j_t] = int(PC[{istart} + j_t])",
            *views,
            f"tw_W = np.zeros(({mmax}, {n}))",
            f"tw_MW = np.zeros(({mmax}, {n}))",
            f"tw_e = np.zeros({mmax})",
            f"tw_vs = np.zeros({mmax})",
            f"tw_nz = np.zeros(({mmax}, {width}), dtype=np.int64)",
            f"tw_nn = np.zeros({mmax}, dtype=np.int64)",
            # the blocks of the callback solve_step_c (nsdyn.compiled.runtime.step_views)
            f"tw_F = np.zeros({size_f})",
            f"tw_I = np.zeros({size_i}, dtype=np.int64)",
            f"tw_I[{int(H.KIND)}] = kind1",
            f"tw_I[{int(H.KIND2)}] = kind2",
            f"tw_I[{int(H.N_OPT)}] = {n_opt}",
            f"tw_I[{int(H.N_OPT2)}] = {n_opt2}",
            # loops, not slice assignments, whose shape check numba compiles with its error message
            f"for j_o in range({n_opt}):",
            "    tw_F[j_o] = opt[j_o]",
            f"for j_o in range({n_opt2}):",
            f"    tw_F[{n_opt} + j_o] = opt2[j_o]",
            f"rn = np.zeros({nc}, dtype=np.int64)",
            f"rt = np.zeros({nc}, dtype=np.int64)",
            # the per-contact state: the step's active set is the argument ``act`` itself (so that a
            # failure reports it), the last step's a copy; the signs are ``sgn``
            "c_act = act",
            "c_pa = act.copy()",
            "c_sg = sgn",
            f"c_pn = np.zeros({nc})",
            f"c_pt = np.zeros({nc})",
            f"c_nf = np.zeros({nc})",
            *(["tq = qm", "tu = us", "tuf = uf", "tue = ue"] if self.arrays else
              [f"tq = np.empty({n})", f"tu = np.empty({n})", f"tuf = np.empty({n})", f"tue = np.empty({n})"]),
        ]  # fmt: skip
        if self.static:
            self.contact_setup += [
                f"c_sk = np.zeros({nc}, dtype=np.bool_)",
                f"for j_t in range({nc}):",
                "    c_sk[j_t] = stk[j_t]",
                f"tw_beta = np.zeros({max(len(fr), 1)})",
                f"tw_stuck = np.zeros({max(len(fr), 1)}, dtype=np.bool_)",
            ]
        coincident = fail_lines(Fail.COINCIDENT_CENTRES, time="t")
        eps_any = any(not _restitution_folded(c, False, c.restitution) for c in contacts) or any(
            not _restitution_folded(contacts[i], True, contacts[i].tangent_restitution) for i in fr
        )
        vs_any = any(contacts[i].surface_velocity != 0.0 for i in fr)
        for i, c in enumerate(contacts):
            if c.frictional and c.normal_force is not None:
                L(f"c_nf[{i}] = nfs{i}")
        for j in () if self.arrays else range(n):
            L(f"tq[{j}] = qm{j}")
            L(f"tu[{j}] = u{j}")
            L(f"tuf[{j}] = uf{j}")
        # the active set at the midpoint (a failed step reports it through ``act``: aset = -1)
        L("aset = -1")
        L("n_act = 0")
        L(f"for i_c in range({nc}):")
        L("    if tbil[i_c] != 0:")
        L("        c_act[i_c] = True")
        L("    else:")
        L.indent()
        L.indent()
        self._turning_gap(L, coincident)
        L.dedent()
        L.dedent()
        L("        c_act[i_c] = g_c <= ttol[i_c]")
        L("    if c_act[i_c]:")
        L("        n_act += 1")
        L("if n_act > 0:")
        L.indent()
        # the rows: normals of the active contacts, then tangents of the frictional ones
        L("m = 0")
        for tangent, mark, eps, flag in ((False, "rn", "ten", ""), (True, "rt", "tet", " and tfr[i_c] != 0")):
            L(f"for i_c in range({nc}):")
            L(f"    if c_act[i_c]{flag}:")
            L.indent()
            L.indent()
            self._turning_row(L, tangent, coincident)
            L.dedent()
            L.dedent()
            if eps_any:
                L(f"        tw_e[m] = {eps}[i_c]")
            if vs_any:
                L(f"        tw_vs[m] = {'tvs[i_c]' if tangent else '0.0'}")
            L(f"        {mark}[i_c] = m")
            L("        m += 1")
            if not tangent:
                L("nn = m")
        L("nt = m - nn")
        L(f"tw_I[{int(H.ROWS)}] = m")
        L(f"tw_I[{int(H.NORMAL_ROWS)}] = nn")
        L(f"tw_I[{int(H.TANGENT_ROWS)}] = nt")
        L("_, _, G, c, wst, imp, mu, bd, sg, bil, nof = step_views(tw_F, tw_I)")
        # the problem's data of each active contact; the warm start: the last step's impulses
        L(f"for i_c in range({nc}):")
        L("    if c_act[i_c]:")
        L("        bil[rn[i_c]] = tbil[i_c]")
        L("        wst[rn[i_c]] = c_pn[i_c]")
        L("        if tfr[i_c] != 0:")
        L("            kf = rt[i_c] - nn")
        # the static coefficient after a step that stuck
        L("            mu[kf] = " + ("tmus[i_c] if c_sk[i_c] else tmu[i_c]" if self.static else "tmu[i_c]"))
        L("            if tgiven[i_c] != 0:")
        L("                nof[kf] = -1")
        L("                bd[kf] = mu[kf] * c_nf[i_c] * dt")
        L("                if bd[kf] < 0.0:")
        L.extend(
            fail_lines(
                Fail.NEGATIVE_NORMAL_FORCE, time="t", active_set="aset", which="i_c", value="c_nf[i_c]",
                time_mid="tM",
            ),
            5,
        )  # fmt: skip
        L("            else:")
        L("                nof[kf] = rn[i_c]")
        L("                bd[kf] = 0.0")
        L("            sg[kf] = c_sg[i_c]")
        L("            wst[rt[i_c]] = c_pt[i_c]")
        # each row's nonzero entries; M^-1 W by the columns of M^-1; c
        L("for r in range(m):")
        L.indent()
        L("k_n = 0")
        L(f"for j_t in range({n}):")
        L("    tw_MW[r, j_t] = 0.0")
        L("    if tw_W[r, j_t] != 0.0:")
        L("        tw_nz[r, k_n] = j_t")
        L("        k_n += 1")
        L("tw_nn[r] = k_n")
        L("cu = 0.0")
        if eps_any:
            L("wu = 0.0")
        L("for k_t in range(k_n):")
        L("    j_t = tw_nz[r, k_t]")
        L("    w_t = tw_W[r, j_t]")
        L("    for p_t in range(tmcp[j_t], tmcp[j_t + 1]):")
        L("        tw_MW[r, tmci[p_t]] += tmcv[p_t] * w_t")
        L("    cu += w_t * tuf[j_t]")
        if eps_any:
            L("    wu += w_t * tu[j_t]")
        L("c[r] = cu" + (" + tw_e[r] * wu" if eps_any else "") + (" - tw_vs[r]" if vs_any else ""))
        L.dedent()
        L("for r in range(m):")
        L("    for s in range(m):")
        L("        gs = 0.0")
        L("        for k_t in range(tw_nn[r]):")
        L("            j_t = tw_nz[r, k_t]")
        L("            gs += tw_W[r, j_t] * tw_MW[s, j_t]")
        L("        G[r, s] = gs")
        L("st = cv(tw_F.ctypes, tw_F.size, tw_I.ctypes, tw_I.size, stats.ctypes)")
        L("if st != 0:")
        L.extend(fail_lines(Fail.CONTACT, time="t", active_set="aset", status="st"), 1)
        if self.static:
            # which contacts stuck (nsdyn.contact_step.sticking, the Python stepper's test)
            L("sticking(nn, mu, nof, bd, sg, imp, tw_beta[:nt], tw_stuck[:nt])")
            L(f"for i_c in range({nc}):")
            L("    c_sk[i_c] = c_act[i_c] and tfr[i_c] != 0 and tw_stuck[rt[i_c] - nn]")
        L(f"for j_t in range({n}):")
        L("    du = 0.0")
        L("    for r in range(m):")
        L("        du += tw_MW[r, j_t] * imp[r]")
        L("    tue[j_t] = tuf[j_t] + du")
        L(f"for i_c in range({nc}):")
        L("    if c_act[i_c]:")
        L("        c_pn[i_c] = imp[rn[i_c]]")
        L("        if tfr[i_c] != 0:")
        L("            c_pt[i_c] = imp[rt[i_c]]")
        L("            c_sg[i_c] = sg[rt[i_c] - nn]")
        L("        else:")
        L("            c_pt[i_c] = 0.0")
        L("    else:")
        L("        c_pn[i_c] = 0.0")
        L("        c_pt[i_c] = 0.0")
        L.dedent()
        L("else:")
        L(f"    for j_t in range({n}):")
        L("        tue[j_t] = tuf[j_t]")
        L(f"    for i_c in range({nc}):")
        L("        c_pn[i_c] = 0.0")
        L("        c_pt[i_c] = 0.0")
        if self.static:  # an open contact has nothing to stick to
            L("        c_sk[i_c] = False")
        for j in () if self.arrays else range(n):
            L(f"ue{j} = tue[{j}]")

    def _turning_centres(self, L: _Lines) -> None:
        """Emit ``nx_c, ny_c, d_c``: :func:`~nsdyn.kinematics.centre_line` of the two disks of
        contact ``i_c`` (``DiskDiskGap._centres``: an axis without a coordinate is fixed)."""
        for k, name in enumerate(("xa_c", "ya_c", "xb_c", "yb_c")):
            L(f"{name} = tq[tdix[6 * i_c + {k}]] if tdix[6 * i_c + {k}] >= 0 else tdfx[4 * i_c + {k}]")
        L("nx_c, ny_c, d_c = centre_line(xa_c, ya_c, xb_c, yb_c)")

    def _turning_gap(self, L: _Lines, coincident: list[str]) -> None:
        """Emit ``g_c``, the gap of contact ``i_c`` at ``tq`` [m], summed as ``Gap.value`` and
        ``DiskDiskGap.value`` sum it (see :data:`_TURNING_DATA`); coincident disk centres stop
        the kernel with ``coincident``."""
        L("if tk[i_c] == 1:")
        L.indent()
        self._turning_centres(L)
        L("if d_c == 0.0:")
        L.extend(coincident, 1)
        L("g_c = d_c - (tgeo[7 * i_c + 5] + tgeo[7 * i_c + 6])")
        L.dedent()
        L("else:")
        L("    g_c = 0.0")
        L("    for k_t in range(twp[i_c], twp[i_c + 1]):")
        L("        g_c += twv[k_t] * tq[twi[k_t]]")
        L("    g_c = g_c + tgeo[7 * i_c]")
        L("    for k_t in range(trp[i_c], trp[i_c + 1]):")
        L("        g_c += rotation_term(tq[tri[k_t]], trv[2 * k_t], trv[2 * k_t + 1], tgeo[7 * i_c + 1], "
          "tgeo[7 * i_c + 2])")  # fmt: skip

    def _turning_row(self, L: _Lines, tangent: bool, coincident: list[str]) -> None:
        """Emit row ``m`` of ``tw_W``: the normal (or ``tangent``) direction of contact ``i_c``'s gap
        at ``tq``, as ``Gap.jacobian`` (``_turning``), ``Gap.tangent_jacobian`` and
        ``DiskDiskGap._direction`` compute it."""
        L(f"for j_t in range({self.n}):")
        L("    tw_W[m, j_t] = 0.0")
        L("if tk[i_c] == 1:")
        L.indent()
        self._turning_centres(L)
        L("if d_c == 0.0:")
        L.extend(coincident, 1)
        # -v at centre a, +v at centre b (v = n, or t = (ny, -nx)); the tangent has the radii at
        # the angles (the rims' points move with them)
        vx, vy = ("ny_c", "(-nx_c)") if tangent else ("nx_c", "ny_c")
        for k, v in enumerate((f"-{vx}", f"-{vy}", vx, vy)):
            L(f"if tdix[6 * i_c + {k}] >= 0:")
            L(f"    tw_W[m, tdix[6 * i_c + {k}]] += {v}")
        for k in range(2) if tangent else ():
            L(f"if tdix[6 * i_c + {4 + k}] >= 0:")
            L(f"    tw_W[m, tdix[6 * i_c + {4 + k}]] += tgeo[7 * i_c + {5 + k}]")
        L.dedent()
        L("else:")
        ptr, idx, val, d = ("ttp", "tti", "ttv", 3) if tangent else ("twp", "twi", "twv", 1)
        L(f"    for k_t in range({ptr}[i_c], {ptr}[i_c + 1]):")
        L(f"        tw_W[m, {idx}[k_t]] = {val}[k_t]")
        L("    for k_t in range(trp[i_c], trp[i_c + 1]):")
        L("        j_r = tri[k_t]")
        L(f"        tw_W[m, j_r] += rotation_slope(tq[j_r], trv[2 * k_t], trv[2 * k_t + 1], "
          f"tgeo[7 * i_c + {d}], tgeo[7 * i_c + {d + 1}])")  # fmt: skip

    # -- the run-time active set ----------------------------------------------------------
    def run_time_active_set(self, L: _Lines) -> None:
        """The contact part of a kernel that finds its active set at run time.

        Set-up (:attr:`runtime`, at the kernel's start): the blocks ``rF``
        (floats) and ``rI`` (integers) of :func:`nsdyn.compiled.runtime.contact_step_c`
        (layout :func:`nsdyn.compiled.runtime.layout`): the compressed rows of
        ``W`` and of ``M^-1 W`` (normal rows, then tangent rows), the Delassus
        matrix of all rows, the rows' restitutions and surface velocities, the
        friction coefficients, the gaps' offsets and activation tolerances
        (values), and the compressed rows' structure and which contacts are
        frictional, have a given normal force and are bilateral (integers),
        each one block of ``PC``. Per step: the midpoint, the active set
        (:func:`~nsdyn.compiled.runtime.active_contacts`) and, if a contact is
        active, the contact velocity, by the callback ``cv``.
        """
        scene = self.scene
        n, nc = self.n, self.nc
        contacts = scene.contacts
        frictional = np.array([c.frictional for c in contacts], dtype=bool)
        # the tangent rows of frictionless contacts are never selected: no entries
        keep = np.concatenate([np.ones(nc, dtype=bool), frictional])
        W = np.hstack([self.WN, self.WT]) * keep
        MinvW = self.MinvW * keep
        given = [c.frictional and c.normal_force is not None for c in contacts]

        def rows(columns: np.ndarray):
            ptr, idx, val = [0], [], []
            for r in range(columns.shape[1]):
                nz = np.nonzero(columns[:, r])[0]
                idx.extend(int(j) for j in nz)
                val.extend(float(columns[j, r]) for j in nz)
                ptr.append(len(idx))
            return ptr, idx, val

        w_ptr, w_idx, w_val = rows(W)
        m_ptr, m_idx, m_val = rows(MinvW)
        n_opt = len(self.solver.options)
        n_opt2 = len((self.fallback or self.solver).options)
        f, g = RT.layout(nc, n, n_opt, n_opt2, len(w_val), len(m_val))
        f, g = [int(v) for v in f], [int(v) for v in g]
        eps = [c.restitution for c in contacts] + [c.tangent_restitution for c in contacts]
        surface = [0.0] * nc + [
            (1.0 + c.tangent_restitution) * c.surface_velocity if c.frictional else 0.0 for c in contacts
        ]
        values = np.concatenate(
            [w_val, m_val, self.G_all.ravel(), eps, surface, [c.friction for c in contacts],
             [c.gap.b0 for c in contacts], [c.activation_tolerance for c in contacts],
             [c.static_coefficient for c in contacts]]
        )  # fmt: skip
        assert values.size == f[11] - f[2]
        start = len(self.cvalues)
        self.cvalues.extend(float(v) for v in values)
        head = [0] * int(RT.Header.SIZE)
        head[RT.Header.N_CONTACTS] = nc
        head[RT.Header.N_COORDINATES] = n
        head[RT.Header.N_OPT] = n_opt
        head[RT.Header.N_OPT2] = n_opt2
        head[RT.Header.NNZ_W] = len(w_val)
        head[RT.Header.NNZ_MINV_W] = len(m_val)
        head[RT.Header.STATIC] = int(self.static)
        ints = head + w_ptr + w_idx + m_ptr + m_idx + [0] * nc + [int(v) for v in frictional] + [
            int(v) for v in given
        ] + [int(c.kind is ContactKind.BILATERAL) for c in contacts]
        assert len(ints) == g[9]
        # the integers too are read from PC (exact: they are far below 2**53): a literal list of
        # them in the source costs numba's type inference a fifth of the kernel's compile time
        istart = len(self.cvalues)
        self.cvalues.extend(float(v) for v in ints)

        def view(block: str, offsets, k: int) -> str:
            return f"{block}[{offsets[k]}:{offsets[k + 1]}]"

        self.runtime = [
            f"# run-time active set of {nc} contacts",
            # (loops, not slice assignments: numba compiles a slice assignment's shape check for
            # seconds)
            f"rF = np.zeros({f[-1]})",
            f"for j_rt in range({n_opt}):",
            f"    rF[{f[0]} + j_rt] = opt[j_rt]",
            f"for j_rt in range({n_opt2}):",
            f"    rF[{f[1]} + j_rt] = opt2[j_rt]",
            f"for j_rt in range({values.size}):",
            f"    rF[{f[2]} + j_rt] = PC[{start} + j_rt]",
            f"rI = np.empty({g[-1]}, dtype=np.int64)",
            f"for j_rt in range({len(ints)}):",
            f"    rI[j_rt] = int(PC[{istart} + j_rt])",
            f"rI[{int(RT.Header.KIND)}] = kind1",
            f"rI[{int(RT.Header.KIND2)}] = kind2",
            f"rw_p = {view('rI', g, 1)}",
            f"rw_i = {view('rI', g, 2)}",
            f"rw_v = {view('rF', f, 2)}",
            f"rbil = {view('rI', g, 8)}",
            f"rb = {view('rF', f, 8)}",
            f"rtol = {view('rF', f, 9)}",
            f"r_act = {view('rI', g, 5)}",
            f"c_nf = {view('rF', f, 11)}",
            f"c_pn = {view('rF', f, 12)}",
            f"c_pt = {view('rF', f, 13)}",
            f"c_u = {view('rF', f, 14)}",
            f"c_uf = {view('rF', f, 15)}",
            f"c_ue = {view('rF', f, 16)}",
            # array mode: the midpoint, the free and the final velocity are the callback's arrays
            *(["c_qm = qm", "uf = c_uf", "ue = c_ue"] if self.arrays else [f"c_qm = np.empty({n})"]),
            # the active set of this step is the argument ``act`` itself (so that a failure
            # reports it), the last step's a copy
            "c_act = act",
            "c_pa = act.copy()",
            "c_sg = sgn",
            "aset = -1",
        ]
        if self.static:  # the stick state, kept in rI from the argument ``stk`` (written back at the end)
            self.runtime += [
                f"c_sk = {view('rI', g, 9)}",
                f"for j_rt in range({nc}):",
                "    c_sk[j_rt] = stk[j_rt]",
            ]
        for i, gv in enumerate(given):
            if gv:
                L(f"c_nf[{i}] = nfs{i}")
        for j in () if self.arrays else range(n):
            L(f"c_qm[{j}] = qm{j}")
        for j in () if self.arrays else range(n):
            L(f"c_uf[{j}] = uf{j}")
        L("n_act = active_contacts(rw_p, rw_i, rw_v, rb, rtol, rbil, c_qm, c_act)")
        L("if n_act == 0:")
        L(f"    for j_rt in range({nc}):")
        L("        c_pn[j_rt] = 0.0")
        L("        c_pt[j_rt] = 0.0")
        if self.static:  # an open contact has nothing to stick to
            L("        c_sk[j_rt] = 0")
        L(f"    for j_rt in range({n}):")
        L("        c_ue[j_rt] = c_uf[j_rt]")
        L("else:")
        L.indent()
        if self.arrays:
            self.loop(L, ["c_u[j_a] = us[j_a]"])
        for j in () if self.arrays else range(n):
            L(f"c_u[{j}] = u{j}")
        L(f"for j_rt in range({nc}):")
        L("    r_act[j_rt] = c_act[j_rt]")
        L("st = cv(rF.ctypes, rF.size, rI.ctypes, rI.size, stats.ctypes, c_sg.ctypes, dt)")
        L(f"if st == {RT.NEGATIVE_NORMAL_FORCE}:")
        L(f"    which = rI[{int(RT.Header.WHICH)}]")
        L.extend(
            fail_lines(
                Fail.NEGATIVE_NORMAL_FORCE, time="t", active_set="aset", which="which",
                value="c_nf[which]", time_mid="tM",
            ),
            1,
        )  # fmt: skip
        L("if st != 0:")
        L.extend(fail_lines(Fail.CONTACT, time="t", active_set="aset", status="st"), 1)
        L.dedent()
        for j in () if self.arrays else range(n):
            L(f"ue{j} = c_ue[{j}]")

    @staticmethod
    def _contact_failure(code: Code) -> list[str]:
        return fail_lines(Fail.CONTACT, time="t", active_set="aset", status=str(int(code)))

    # -- the three ways of solving --------------------------------------------------------
    def closed_form(self, G, a, L: _Lines) -> None:
        g00 = self.param(G[0, 0])
        L("if not math.isfinite(c0):")
        L.extend(fail_lines(Fail.BAD_DATA, time="t", active_set="aset"), 1)
        L("if c0 < 0.0:")
        L(f"    imp0 = (-c0) / {g00}")
        L("    it = 2")
        L("else:")
        L("    imp0 = 0.0")
        L("    it = 1")
        L("n_solves += 1")
        L("n_iter += it")
        # ContactProblem.residual, for the statistics (v_ref, p_ref are powers of two:
        # dividing by them and multiplying by their reciprocals give the same bits)
        L("if c0 != 0.0:")
        L("    vr, ivr = pow2_pair(abs(c0))")
        L(f"    ipr = ivr * {self.param(K.pow2(float(G[0, 0])))}")
        L(f"    xi = ({g00} * imp0 + c0) * ivr")
        L("    res = abs(min(imp0 * ipr, xi))")
        L("    if res > max_res:")
        L("        max_res = res")
        # finalize_contact (the impulse is exact: this never fails, but it is the contract)
        L(f"    if not res <= {self.param(self.solver.tol)}:")
        L.extend(self._contact_failure(Code.NOT_CONVERGED), 2)

    def static_enum(self, prob: ContactProblem, lcp: ContactLCP, given, L: _Lines) -> None:
        """The standard form and the enumeration for a fixed LCP matrix, unrolled."""
        m, nn = prob.size, prob.n_normal
        nt = m - nn
        mf = nn + 2 * nt
        G = prob.G
        g_ref = float(K.pow2(float(np.max(np.diag(G)))))
        Gs = G / g_ref
        tol = self.solver.tol
        L("ok_c = True")
        for r in range(m):
            L(f"if not math.isfinite(c{r}):")
            L("    ok_c = False")
        L("if not ok_c:")
        L.extend(fail_lines(Fail.BAD_DATA, time="t", active_set="aset"), 1)
        # scales (ContactProblem.scales, ContactLCP.from_problem)
        L("vr0 = " + ("max(" + ", ".join(f"abs(c{r})" for r in range(m)) + ")" if m > 1 else "abs(c0)"))
        gidx = [t for t in range(nt) if given[t]]
        gr = self.param(g_ref)
        if nt:
            if gidx:
                bmax = (
                    "max(" + ", ".join(f"abs(bd{t})" for t in gidx) + ")"
                    if len(gidx) > 1
                    else f"abs(bd{gidx[0]})"
                )
                L(f"vr0 = max(vr0, {gr} * {bmax})")
        # Below, the LCP's right-hand side and unknowns are v_ref times those of
        # ContactLCP.from_problem. v_ref and p_ref are powers of two and scaling by
        # a power of two changes no bit, so the arithmetic is the same; only the
        # tolerance tests, relative to max(1, |q|), need v_ref (and it is off the
        # critical path of the step).
        ig = self.param(1.0 / g_ref)
        L("if vr0 == 0.0:")
        L("    vr = 1.0")
        L("    ivr = 1.0")
        L("else:")
        L("    vr, ivr = pow2_pair(vr0)")
        beta_vars = []
        for t in range(nt):
            if given[t]:
                L(f"b0{t} = bd{t} * {gr}")
                beta_vars.append(f"b0{t}")
            else:
                beta_vars.append(None)
        # b = (c_N - G_NT beta0, c_T - G_TT beta0, 2 beta0)
        bexpr = []
        for i in range(nn):
            s = self.dot(Gs[i, nn:], beta_vars) if nt else None
            bexpr.append(f"c{i} - {s}" if s else f"c{i}")
        for t in range(nt):
            s = self.dot(Gs[nn + t, nn:], beta_vars)
            bexpr.append(f"c{nn + t} - {s}" if s else f"c{nn + t}")
        for t in range(nt):
            bexpr.append(f"2.0 * b0{t}" if given[t] else None)
        for k, e in enumerate(bexpr):
            L(f"bb{k} = {e if e is not None else '0.0'}")
        free = [i for i in range(nn) if prob.bilateral[i]]
        kept = [i for i in range(mf) if i not in free]
        nl = lcp.q.size
        assert nl == (len(kept) if free else mf)
        Mst = lcp.M
        if free:
            A = K.standard_matrix(
                prob.G, g_ref, nn, prob.mu, prob.normal_of, prob.sign
            )  # the matrix of ContactLCP.from_problem
            LU, ipiv = _lu(A[np.ix_(free, free)])
            s = self._perm([f"bb{i}" for i in free], ipiv)
            names = self._tri_solve(LU, s, "sv", L, reciprocal=True)
            Akf = A[np.ix_(kept, free)]
            for j, kk in enumerate(kept):
                d = self.dot(Akf[j], names)
                L(f"qq{j} = bb{kk} - {d}" if d else f"qq{j} = bb{kk}")
        else:
            for j in range(mf):
                L(f"qq{j} = bb{j}")
        qv = [f"qq{j}" for j in range(nl)]
        if nl:
            # LCPSolver.solve scales the LCP by powers of two, which changes no bit: solve
            # with M and the v_ref-scaled q, test with the tolerances of the scaled problem
            if self.enum_call:
                self._enum_call(Mst, qv, tol, L)
            else:
                self._enum(Mst, qv, tol, L)
        else:
            L("it = 0")  # an empty LCP: solved without an iteration
        # x = X z + x0, impulses
        X = lcp.X
        zv = [f"z{j}" for j in range(nl)]
        xv = []
        for i in range(mf):
            if free and i in free:
                d = self.dot(X[i], zv)
                k = free.index(i)
                x0 = f"(-{names[k]})"
                L(f"xx{i} = {d} + {x0}" if d else f"xx{i} = {x0}")
            else:
                d = self.dot(X[i], zv)
                L(f"xx{i} = {d if d else '0.0'}")
            xv.append(f"xx{i}")
        for i in range(nn):
            L(f"imp{i} = xx{i} * {ig}")
        for t in range(nt):
            if given[t]:
                L(f"imp{nn + t} = xx{nn + t} * {ig} - bd{t}")
            else:
                mus = self.param(float(prob.mu[t] * prob.sign[t]))
                L(f"imp{nn + t} = xx{nn + t} * {ig} - {mus} * imp{prob.normal_of[t]}")
        L("n_solves += 1")
        L("n_iter += it")
        self._residual(prob, given, gr, L)

    @staticmethod
    def _perm(names: list[str], ipiv) -> list[str]:
        names = list(names)
        for i, ip in enumerate(ipiv):
            if ip != i:
                names[i], names[ip] = names[ip], names[i]
        return names

    def _tri_solve(
        self, LU, rhs: list[str | None], stem: str, L: _Lines, reciprocal: bool = False
    ) -> list[str]:
        """Forward and back substitution with fixed factors (as :func:`nsdyn.solvers.kernels.lu_solve`).

        ``reciprocal``: multiply by the pivots' reciprocals, computed when the kernel is built, instead
        of dividing (a division costs several multiplications; the result agrees to rounding).

        ``rhs`` holds the (already permuted) right-hand side names, ``None`` for
        an exact zero. Returns the names of the solution.
        """
        k = len(rhs)
        cur = list(rhs)

        def new():
            return self.fresh(stem)

        for i in range(k):
            for r in range(i + 1, k):
                lv = float(LU[r, i])
                if lv == 0.0 or cur[i] is None:
                    continue
                cur[r] = self._eliminate(new(), cur[r], cur[i], lv, L)
        for i in range(k - 1, -1, -1):
            nm = new()
            d = float(LU[i, i])
            if cur[i] is None:
                L(f"{nm} = 0.0")
            elif reciprocal:
                inv = 1.0 / d
                L(f"{nm} = {cur[i]}" if inv == 1.0 else f"{nm} = {cur[i]} * {self.param(inv)}")
            else:
                L(f"{nm} = {cur[i]}" if d == 1.0 else f"{nm} = {cur[i]} / {self.param(d)}")
            cur[i] = nm
            for r in range(i):
                uv = float(LU[r, i])
                if uv == 0.0:
                    continue
                cur[r] = self._eliminate(new(), cur[r], cur[i], uv, L)
        return cur

    def _eliminate(self, name: str, target: str | None, pivot: str, coeff: float, L: _Lines) -> str:
        """``name = target - pivot * coeff``; returns ``name``.

        ``target`` None is a zero entry of the right-hand side. Unit coefficients are folded (exact).
        """
        if target is None:
            if coeff == 1.0:
                L(f"{name} = -{pivot}")
            elif coeff == -1.0:
                L(f"{name} = {pivot}")
            else:
                L(f"{name} = -({pivot} * {self.param(coeff)})")
        elif coeff == 1.0:
            L(f"{name} = {target} - {pivot}")
        elif coeff == -1.0:
            L(f"{name} = {target} + {pivot}")
        else:
            L(f"{name} = {target} - {pivot} * {self.param(coeff)}")
        return name

    def _lcp_tolerance(self, qv: list[str], tol: float, L: _Lines) -> None:
        """Emit ``sq``, the power of two of ``max |q|`` that scales the LCP to order one, and
        ``tola = tol sq``, the tolerance on ``w`` in the kernel's units."""
        tp = self.param(tol)
        L("sqm = " + (f"max({', '.join(f'abs({q})' for q in qv)})" if len(qv) > 1 else f"abs({qv[0]})"))
        L("sq = pow2_bits(sqm)")
        L(f"tola = {tp} * sq")

    def _lcp_residual(self, M: np.ndarray, qv: list[str], zs: str, L: _Lines) -> None:
        """Emit ``w = M z + q`` (``w0``, ...) and ``lres = max |min(z zs, w)|``, finalize's residual
        of LCP(M, q) at ``z0``, ... (``zs`` the factor that puts ``z`` in the units of ``w``)."""
        parts = []
        for i in range(len(qv)):
            d = self.dot(M[i], [f"z{j}" for j in range(len(qv))])
            L(f"w{i} = {d} + {qv[i]}" if d else f"w{i} = {qv[i]}")
            parts.append(f"abs(min(z{i} * {zs}, w{i}))")
        L("lres = " + (f"max({', '.join(parts)})" if len(parts) > 1 else parts[0]))

    def _enum_call(self, M: np.ndarray, qv: list[str], tol: float, L: _Lines) -> None:
        """The enumeration of an active set's fixed LCP by a call of
        :func:`nsdyn.solvers.enumeration.enum_search_into` (as
        :func:`~nsdyn.solvers.enumeration.enum_by_size`, in arrays made once at the kernel's
        start), the search (and polish) the Python
        stepper's ``enum`` runs, on the LCP scaled to order one by powers of two as
        ``LCPSolver.solve`` scales it; then ``finalize``'s residual test, written out as in
        :meth:`_enum`. For a set whose supports are not unrolled (see :data:`MAX_UNROLLED_LCP`):
        its code is a few lines whatever the LCP's size, and the search's compiled code is
        shared by every kernel, while each unrolled support costs compile time.
        """
        nl = len(qv)
        sm = float(K.pow2(float(np.max(np.abs(M)))))
        name = self.fresh("en")
        # the scaled matrix (exact: sm is a power of two) and the options (tol, max_size, polish),
        # in arrays made once at the kernel's start
        ms = M / sm
        opts = [float(v) for v in self.solver.options[:3]]
        self.contact_setup.append(f"{name}M = np.empty(({nl}, {nl}))")
        for i in range(nl):
            self.contact_setup.append(
                "; ".join(f"{name}M[{i}, {j}] = {_lit(0.0) if ms[i, j] == 0.0 else self.param(ms[i, j])}"
                          for j in range(nl))
            )  # fmt: skip
        self.contact_setup.append(f"{name}O = np.array([{', '.join(self.param(v) for v in opts)}])")
        self.contact_setup.append(f"{name}Q = np.empty({nl})")
        self.contact_setup.append(f"{name}Z = np.empty({nl})")
        self.contact_setup.append(f"{name}W = np.empty(0)")  # no warm start: the order by size
        self.contact_setup.append(f"{name}I = np.empty({2 * nl}, dtype=np.int64)")  # the search's arrays
        self.contact_setup.append(f"{name}F = np.empty({nl * nl + nl})")
        self.contact_setup.append(f"{name}B = np.empty({5 * nl}, dtype=np.bool_)")
        self.uses_enum = True
        self._lcp_tolerance(qv, tol, L)
        for j in range(nl):
            L(f"{name}Q[{j}] = {qv[j]} / sq")
        L(f"ecode, it, _ = enum_search_into({name}O, {name}M, {name}Q, {name}W, {name}Z, False, "
          f"{name}I, {name}F, {name}B)")
        L(f"if ecode != {int(Code.SOLVED)}:")
        L.extend(self._contact_failure(Code.INFEASIBLE), 1)
        izs = self.param(1.0 / sm)
        zs = self.param(sm)
        for j in range(nl):
            L(f"z{j} = {name}Z[{j}] * sq * {izs}")
        self._lcp_residual(M, qv, zs, L)
        L("if not lres <= tola:")
        L.extend(self._contact_failure(Code.NOT_CONVERGED), 1)

    def _enum(self, M: np.ndarray, qv: list[str], tol: float, L: _Lines) -> None:
        """``Enumeration._solve`` and ``finalize`` on a fixed matrix, written out.

        The LCP is scaled to order one by powers of two (``scale_lcp``): ``M``
        and ``qv`` are used as they are (the scaling changes no bit) and the
        tolerances are those of the scaled problem, ``tol s_q`` on ``w`` and
        ``tol s_q / s_M`` on ``z``.
        """
        nl = len(qv)
        self._lcp_tolerance(qv, tol, L)
        sm = float(K.pow2(float(np.max(np.abs(M)))))
        L(f"tolz = tola * {self.param(1.0 / sm)}")
        zs = self.param(sm)  # the factor that puts z in the units of w

        def zw(z: str) -> str:
            return z if zs == "1.0" else f"{z} * {zs}"

        for j in range(nl):
            L(f"z{j} = 0.0")
        L("found = False")
        L("it = 0")
        L("fs = -1")
        for size in range(nl + 1):
            for S in itertools.combinations(range(nl), size):
                L("if not found:")
                L.indent()
                L("it += 1")
                if size == 0:
                    # z = 0: min(z, w) = min(0, q), within tola if q >= -tola
                    cond = " and ".join(f"{q} >= -tola" for q in qv) or "True"
                    L(f"if {cond}:")
                    L("    found = True")
                    L("    fs = 0")
                    L.dedent()
                    continue
                block = M[np.ix_(S, S)]
                LU, ipiv = _lu(block)
                if LU is None:
                    L("pass  # singular block")
                    L.dedent()
                    continue
                rhs = [f"(-{qv[j]})" for j in S]
                rhs = self._perm(rhs, ipiv)
                ys = self._tri_solve(LU, rhs, "y", L)
                fin = " and ".join(f"math.isfinite({y})" for y in ys)
                L(f"if {fin}:")
                L.indent()
                zmap = {j: ys[k] for k, j in enumerate(S)}
                conds = [f"{y} >= -tolz" for y in ys]
                gaps = []
                for i in range(nl):
                    d = self.dot(M[i], [zmap.get(j) for j in range(nl)])
                    wn = f"w{i}"
                    L(f"{wn} = {d} + {qv[i]}" if d else f"{wn} = {qv[i]}")
                    conds.append(f"{wn} >= -tola")
                    zi = zmap.get(i)
                    gaps.append(f"abs(min({zw(zi)}, {wn}))" if zi is not None else f"abs(min(0.0, {wn}))")
                L("gp = " + (f"max({', '.join(gaps)})" if len(gaps) > 1 else gaps[0]))
                conds.append("gp <= tola")
                L(f"if {' and '.join(conds)}:")
                L.indent()
                L("found = True")
                L(f"fs = {sum(1 << j for j in S)}")
                for j, y in zmap.items():
                    L(f"z{j} = max({y}, 0.0)")
                L.dedent()
                L.dedent()
                L.dedent()
        L("if not found:")
        L.extend(self._contact_failure(Code.INFEASIBLE), 1)
        # polish (Enumeration option `polish`: refine_on_support on the scaled LCP), then
        # finalize: the residual of the clipped z
        self._lcp_residual(M, qv, zs, L)
        if self.solver.options[2] != 0.0:
            # In the units of scale_lcp, z' = z s_M / s_q and w' = w / s_q (exact). The first
            # support solve of refine_on_support is on {z' > w'}; when that is the support
            # found, it solves the same block with the same right-hand side and returns z
            # itself (the same factorization and substitution), and the second round stops on
            # the same support. Only otherwise (a degenerate row) the refinement runs.
            L("if lres != 0.0:")
            L.indent()
            L("ps = 0")
            for i in range(nl):
                L(f"if {zw(f'z{i}')} > w{i}:")
                L(f"    ps |= {1 << i}")
            L("if ps != fs:")
            L.indent()
            # the shared refinement (nsdyn.solvers.kernels.refine_scaled) on the scaled LCP
            # through the callback refine_c (the block M, q, z of nsdyn.compiled.runtime.refine_views)
            Ms = M / sm
            nq, nz = nl * nl, nl * nl + nl
            # one buffer per block size, made once at the kernel's start (not at each polish: an
            # allocation and a reference count per call)
            rb = f"rB{nl}"
            made = f"{rb} = np.empty({nz + nl})"
            if made not in self.contact_setup:
                self.contact_setup.append(made)
            for i in range(nl):
                L("; ".join(f"{rb}[{i * nl + j}] = {_lit(0.0) if Ms[i, j] == 0.0 else self.param(Ms[i, j])}"
                            for j in range(nl)))  # fmt: skip
            for i in range(nl):
                L(f"{rb}[{nq + i}] = {qv[i]} / sq")
                L(f"{rb}[{nz + i}] = {zw(f'z{i}')} / sq")
            L(f"cv({rb}.ctypes, {nl})")
            self.uses_refine = True
            for i in range(nl):
                L(f"z{i} = {rb}[{nz + i}] * sq * {self.param(1.0 / sm)}")
            self._lcp_residual(M, qv, zs, L)
            L.dedent()
            L.dedent()
        L("if not lres <= tola:")
        L.extend(self._contact_failure(Code.NOT_CONVERGED), 1)

    def _residual(self, prob: ContactProblem, given, gr: str, L: _Lines) -> None:
        """``ContactProblem.residual`` of the impulses, for ``Stats.max_residual``.

        Written ``v_ref`` times larger (exact, see :meth:`static_enum`): with
        ``imp / p_ref = imp g_ref / v_ref``.
        """
        m, nn = prob.size, prob.n_normal
        nt = m - nn
        G = prob.G
        L("if vr0 == 0.0:")
        parts = [f"abs(imp{r})" for r in range(m)]
        L("    res = " + (f"max({', '.join(parts)})" if m > 1 else parts[0]))
        L("else:")
        L.indent()
        iv = [f"imp{r}" for r in range(m)]
        parts = []
        for r in range(m):
            d = self.dot(G[r], iv)
            L(f"xi{r} = {d} + c{r}" if d else f"xi{r} = c{r}")
        for i in range(nn):
            if prob.bilateral[i]:
                parts.append(f"abs(xi{i})")
            else:
                parts.append(f"abs(min(imp{i} * {gr}, xi{i}))")
        for t in range(nt):
            if given[t]:
                L(f"be{t} = b0{t}")
            else:
                L(f"be{t} = {self.param(float(prob.mu[t] * prob.sign[t]))} * imp{prob.normal_of[t]} * {gr}")
            L(f"lt{t} = imp{nn + t} * {gr}")
            L(f"pj{t} = min(max(lt{t} - xi{nn + t}, -abs(be{t})), abs(be{t}))")
            L(f"rt{t} = max(abs(lt{t} - pj{t}), max(-be{t}, 0.0))")
            parts.append(f"rt{t}")
        L("res = " + (f"max({', '.join(parts)})" if len(parts) > 1 else parts[0]) + " * ivr")
        L.dedent()
        L("if res > max_res:")
        L("    max_res = res")
        # finalize_contact: the answer must meet the tolerance in contact units too
        L(f"if not res <= {self.param(self.solver.tol)}:")
        L.extend(self._contact_failure(Code.NOT_CONVERGED), 1)

    # -- the module -----------------------------------------------------------------------
    def module(self, kind: str = "both") -> str:
        """The module source with the kernel function ``kind`` ("periodic", "trajectory" or "both")."""
        scene = self.scene
        step = self.step()
        # observables
        obs = scene.observables if kind != "trajectory" else ()
        frictional = [i for i, c in enumerate(scene.contacts) if c.frictional]
        obs_init = _Lines()
        obs_step = _Lines()
        obs_end = _Lines()
        for k, o in enumerate(obs):
            emitter = OBSERVABLES.get(type(o))
            if emitter is None:
                raise Unsupported(f"observable {o.name!r} ({type(o).__name__}) has no compiled form")
            emitter.emit(self, o, k, obs_init, obs_step, obs_end)
        if self.state_arrays:
            for block in (obs_init, obs_step, obs_end):
                block.lines[:0] = _contact_aliases(block.lines)
        runtime = self.runtime is not None
        opt_lines = self._opt_lines() if runtime or self.uses_dynamic else []
        # Everything below writes text from what the lines above made, and adds no parameter: a
        # sweep's values, whose scenes differ only in their parameters, give the same inputs
        # here, so the text is made once (the parameters above are still made for each value).
        frame = (
            kind,
            tuple(step),
            tuple(obs_init.lines),
            tuple(obs_step.lines),
            tuple(obs_end.lines),
            bool(obs),
            tuple(opt_lines),
            None if self.runtime is None else tuple(self.runtime),
            tuple(self.contact_setup),
            len(self.values),
            tuple(self.blocks),
            tuple(self.block_setup),
            len(self.cvalues),
            scene.name,
            tuple(scene.coordinates),
            tuple(c.name for c in scene.contacts),
            tuple(frictional),
            self.solver.name,
            None if self.fallback is None else self.fallback.name,
            self.uses_dynamic,
            self.uses_enum,
            self.static,
            self.arrays,
            self.callback,
            any(not g.is_linear for g in scene.gaps.values()),
            tuple(self.user_keys.items()),
            tuple(self.user_functions.items()),
            tuple(self.signal_state),
        )
        text = _ASSEMBLED.get(frame)
        if text is None:
            text = self._assemble(kind, step, obs, obs_init, obs_step, obs_end, opt_lines, frictional)
            if len(_ASSEMBLED) >= 64:
                _ASSEMBLED.pop(next(iter(_ASSEMBLED)))  # the oldest
            _ASSEMBLED[frame] = text
        return text

    def _assemble(self, kind, step, obs, obs_init, obs_step, obs_end, opt_lines, frictional) -> str:
        """The module's text around the step's lines (see :meth:`module`: it reads only what
        ``module`` keys :data:`_ASSEMBLED` with)."""
        scene = self.scene
        n, nc = self.n, self.nc
        runtime = self.runtime is not None
        arrays = self.state_arrays
        in_block = {k for a, b in self.blocks for k in range(a, b)}
        loads = [f"p{k} = P[{k}]" for k in range(len(self.values)) if k not in in_block]
        loads += self.block_setup
        if not arrays:  # the run-time active set and the turning contacts read theirs as blocks
            loads += [f"pc{k} = PC[{k}]" for k in range(len(self.cvalues))]
        head = [
            '"""nsdyn kernel (generated by nsdyn.compiled.codegen; do not edit)."""',
            f"# scene {scene.name!r}: {n} coordinates {list(scene.coordinates)}, "
            f"{nc} contacts {[c.name for c in scene.contacts]}",
            f"# solver {self.solver.name!r}"
            + (f", fallback {self.fallback.name!r}" if self.fallback else ""),
            "import math",
            "",
            "import numpy as np",
            "from numba import njit",
            "",
            "from nsdyn.compiled.runtime import pow2_bits, pow2_pair, sin_positive, sin_positive_steps",
        ]
        if self.uses_dynamic:
            head.append("from nsdyn.compiled.runtime import step_views")
            if self.static:
                head.append("from nsdyn.contact_step import sticking")
        if self.static and not runtime and not self.uses_dynamic:
            head.append("from nsdyn.contact_step import sticks")
            head.append("from nsdyn.solvers.kernels import row_bound")
        if any(not g.is_linear for g in scene.gaps.values()):
            head.append("from nsdyn.kinematics import centre_line, rotation_slope, rotation_term")
        if runtime:
            head.append("from nsdyn.compiled.runtime import active_contacts")
        if self.uses_enum:
            head.append("from nsdyn.solvers.enumeration import enum_search_into")
        head.append("")
        if self.user_keys or self.user_functions:
            head.append("from nsdyn.compiled.user import lookup")
            for name, key in self.user_keys.items():
                head.append(f"{key} = lookup({key!r})  # user force {name!r}")
            for key, owner in self.user_functions.items():
                head.append(f"{key} = lookup({key!r})  # {owner}")
            head.append("")
        head.append(f"N_PARAMS = {len(self.values)}")
        head.append(f"N_CONTACT_PARAMS = {len(self.cvalues)}")
        head.append("")

        def setup(L: _Lines) -> None:
            L.extend(loads)
            if self.arrays:  # the state is written back at the end, as the scalars are
                L("qs = q.copy()")
                L("us = u.copy()")
                L(f"qm = np.empty({n})")
                L(f"h = np.empty({n})")
                if not runtime:  # (else the run-time active set's arrays)
                    L(f"uf = np.empty({n})")
                    L(f"ue = np.empty({n})")
            if opt_lines:
                L.extend(opt_lines)
            if runtime:
                L.extend(self.runtime)
            L.extend(self.contact_setup)
            if self.user_keys:
                L(f"qb = np.zeros({n})")
                L(f"ub = np.zeros({n})")
            for j in () if self.arrays else range(n):
                L(f"q{j} = q[{j}]")
                L(f"u{j} = u[{j}]")
            for i in range(0 if arrays else nc):
                L(f"pa{i} = act[{i}]")
                L(f"act{i} = pa{i}")
                L(f"pn{i} = 0.0")
                L(f"pt{i} = 0.0")
            for i in () if arrays else frictional:
                L(f"sg{i} = sgn[{i}]")
            for i in range(nc) if self.static and not arrays else ():
                L(f"sk{i} = stk[{i}]")
            L("hdt = 0.5 * dt")
            for on, until, growth in self.signal_state:
                L(growth)
                L(f"{until} = 0")
                L(f"{on} = False")
            L("n_steps = 0")
            L("n_solves = 0")
            L("n_iter = 0")
            L("max_res = 0.0")
            if not runtime:
                L("aset = 0")

        def writeback(L: _Lines) -> None:
            if self.arrays:
                self.loop(L, ["q[j_a] = qs[j_a]", "u[j_a] = us[j_a]"])
            for j in () if self.arrays else range(n):
                L(f"q[{j}] = q{j}")
                L(f"u[{j}] = u{j}")
            # (the run-time active set and the turning contacts keep their state in ``act`` and
            # ``sgn`` themselves)
            for i in range(0 if arrays else nc):
                L(f"act[{i}] = pa{i}")
            for i in () if arrays else frictional:
                L(f"sgn[{i}] = sg{i}")
            if self.static and arrays:
                L(f"for j_rt in range({nc}):")
                L("    stk[j_rt] = c_sk[j_rt] != 0")
            for i in range(nc) if self.static and not arrays else ():
                L(f"stk[{i}] = sk{i}")
            L(f"stats[{int(Slot.STEPS)}] += n_steps")
            L(f"stats[{int(Slot.CONTACT_SOLVES)}] += n_solves")
            L(f"stats[{int(Slot.ITERATIONS)}] += n_iter")
            L(f"stats[{int(Slot.MAX_RESIDUAL)}] = max(stats[{int(Slot.MAX_RESIDUAL)}], max_res)")

        B = _Lines()
        B.lines = list(head)
        if kind in ("periodic", "both"):
            self._periodic(B, setup, writeback, step, obs, obs_init, obs_step, obs_end)
        if kind in ("trajectory", "both"):
            self._trajectory(B, setup, writeback, step)
        return "\n".join(B.lines)

    def _periodic(self, B, setup, writeback, step, obs, obs_init, obs_step, obs_end) -> None:
        B(KERNEL_DECORATOR)
        cv = ", cv" if self.callback else ""
        B(
            "def periodic(P, PC, q, u, act, sgn, stk, n_transient, n_record, spp, period, dt, values, stats, "
            f"fail{cv}):"
        )
        B.indent()
        B('"""Whole forcing periods; observables of the recorded ones in ``values``."""')
        setup(B)
        B("for per in range(n_transient + n_record):")
        B.indent()
        B("t0 = per * period")
        for _, until, _ in self.signal_state:  # (a period's steps are counted from its start)
            B(f"{until} = 0")
        B("rec = per >= n_transient")
        B("row = per - n_transient")
        if obs and obs_init.lines:  # an empty block is a syntax error (a mean velocity needs none)
            B("if rec:")
            B.indent()
            B.extend(obs_init.lines)
            B.dedent()
        B("for i in range(spp):")
        B.indent()
        B("t = t0 + i * dt")
        B.extend(step)
        B("n_steps += 1")
        if obs and obs_step.lines:
            B("if rec:")
            B.indent()
            B.extend(obs_step.lines)
            B.dedent()
        self._last_active(B)
        B.dedent()
        if obs and obs_end.lines:
            B("if rec:")
            B.indent()
            B.extend(obs_end.lines)
            B.dedent()
        B.dedent()
        writeback(B)
        B("return 0")
        B.dedent()
        B("")
        B("")

    def _trajectory(self, B, setup, writeback, step) -> None:
        n, nc = self.n, self.nc
        B(KERNEL_DECORATOR)
        B(
            "def trajectory(P, PC, q, u, act, sgn, stk, n_steps_run, t0, dt, record_every, T, Q, U, PN, PT, "
            "ACT, STK, rec_imp, stats, fail" + (", cv):" if self.callback else "):")
        )
        B.indent()
        B('"""A plain run of ``n_steps_run`` steps from ``t0``, keeping every ``record_every``-th state."""')
        setup(B)
        B("k = 1")
        B("for i in range(n_steps_run):")
        B.indent()
        B("t = t0 + i * dt")
        B.extend(step)
        B("n_steps += 1")
        self._last_active(B)
        B("if rec_imp:")
        B.indent()
        if self.state_arrays:
            B(f"for j_rt in range({nc}):")
            B("    PN[i, j_rt] = c_pn[j_rt]")
            B("    PT[i, j_rt] = c_pt[j_rt]")
            B("    ACT[i, j_rt] = c_act[j_rt]")
            if self.static:
                B("    STK[i, j_rt] = c_sk[j_rt] != 0")
        elif nc:
            for i in range(nc):
                B(f"PN[i, {i}] = pn{i}")
                B(f"PT[i, {i}] = pt{i}")
                B(f"ACT[i, {i}] = act{i}")
                if self.static:
                    B(f"STK[i, {i}] = sk{i}")
        else:
            B("pass")
        B.dedent()
        B("if (i + 1) % record_every == 0 or i + 1 == n_steps_run:")
        B.indent()
        B("T[k] = t0 + (i + 1) * dt")
        if self.arrays:
            self.loop(B, ["Q[k, j_a] = qs[j_a]", "U[k, j_a] = us[j_a]"])
        for j in () if self.arrays else range(n):
            B(f"Q[k, {j}] = q{j}")
            B(f"U[k, {j}] = u{j}")
        B("k += 1")
        B.dedent()
        B.dedent()
        writeback(B)
        B("return 0")
        B.dedent()
        B("")

    def _last_active(self, B: _Lines) -> None:
        """The step's active set becomes the last step's."""
        if self.state_arrays:
            B(f"for j_rt in range({self.nc}):")
            B("    c_pa[j_rt] = c_act[j_rt]")
        for i in range(0 if self.state_arrays else self.nc):
            B(f"pa{i} = act{i}")

    @property
    def state_arrays(self) -> bool:
        """Whether the per-contact state is in arrays (``c_act``, ``c_pa``, ``c_pn``, ``c_pt``,
        ``c_sg``, ``c_sk``: the run-time active set and the turning contacts), not a scalar per
        contact (``act3``, ``pn3``, ...: the enumerated active sets)."""
        return self.runtime is not None or self.uses_dynamic

    @property
    def callback(self) -> str:
        """The C callback the kernel functions take as their last argument ``cv``: ``"contact_step"``
        (:func:`~nsdyn.compiled.runtime.contact_step_c`, the run-time active set),
        ``"solve_step"`` (:func:`~nsdyn.compiled.runtime.solve_step_c`, turning contacts),
        ``"refine"`` (:func:`~nsdyn.compiled.runtime.refine_c`, the unrolled enumeration's
        polish of a degenerate row) or ``""`` (none)."""
        if self.runtime is not None:
            return "contact_step"
        if self.uses_dynamic:
            return "solve_step"
        return "refine" if self.uses_refine else ""

    def _opt_lines(self) -> list[str]:
        kind2 = -1 if self.fallback is None else int(self.fallback.kind)
        # read from P, not written as literals: numba compiles a callee once per literal
        # argument, and the shared functions' cached machine code is for plain integers
        out = [f"kind1 = int({self.param(self.solver.kind)})", f"kind2 = int({self.param(kind2)})"]
        for name, spec in (("opt", self.solver), ("opt2", self.fallback or self.solver)):
            out.append(f"{name} = np.empty({len(spec.options)})")
            for k, v in enumerate(spec.options):
                out.append(f"{name}[{k}] = {self.param(v)}")
        return out


#: The module texts :meth:`_Gen.module` assembled, by everything they are made from.
_ASSEMBLED: dict[tuple, str] = {}

_CONTACT_NAME = re.compile(r"\b(act|pa|pn|pt)(\d+)\b")
_CONTACT_ARRAY = {"act": "c_act", "pa": "c_pa", "pn": "c_pn", "pt": "c_pt"}


def _contact_aliases(lines: list[str]) -> list[str]:
    """The per-contact names (``act3``, ``pn3``, ...) that observables' ``lines`` read, taken from
    the arrays of the run-time active set."""
    names = sorted({m.group(0): m for line in lines for m in _CONTACT_NAME.finditer(line)}.items())
    return [f"{name} = {_CONTACT_ARRAY[m.group(1)]}[{m.group(2)}]" for name, m in names]


def generation(scene: Scene, solver: SolverSpec, fallback, user_keys, kind: str, value=float):
    """The generator of ``scene`` after it wrote the module ``kind``, and the module's source
    (``value``: how a value becomes an entry of ``P``, see :attr:`_Gen.value`)."""
    gen = _Gen(scene, solver, fallback, dict(user_keys or {}))
    if value is not float:
        gen.value = value
    return gen, gen.module(kind)


def generate(
    scene: Scene,
    solver: SolverSpec,
    fallback: SolverSpec | None = None,
    user_keys: dict[str, str] | None = None,
    kind: str = "both",
) -> Generated:
    """Generate the kernel module of ``scene`` for ``solver``.

    ``kind`` selects the kernel functions: ``"periodic"``, ``"trajectory"`` or ``"both"``.

    Raises
    ------
    Unsupported
        Naming the part that has no compiled form.
    """
    gen, source = generation(scene, solver, fallback, user_keys, kind)
    return Generated(
        source=source,
        params=np.array(gen.values, dtype=float),
        contact_params=np.array(gen.cvalues, dtype=float),
        n=scene.n,
        nc=len(scene.contacts),
        callback=gen.callback,
        user_functions=bool(gen.user_keys or gen.user_functions),
    )
