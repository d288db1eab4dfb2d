"""Work-precision diagrams: what each digit of accuracy costs in time.

A **case** is a scene with a stated reference solution and an error measure;
:func:`run_cases` integrates each case over two axes of cost and times every
run, in the manner of DiffEqDevTools' work-precision sets:

- the **step axis**: ``dt = T / N`` for ``N`` from about 100 to 32000 (``T`` the
  case's time scale: a forcing period, the Zeno time, ...) with every solver at
  a tight tolerance;
- the **tolerance axis**: at the fixed step ``dt = T / 1000`` (the paper's),
  the iterative solvers (PGS, semismooth Newton, the QP backends' ``eps``) at
  tolerances from 1e-2 to 1e-10, with and without their final polish on the
  support; the exact methods (enumeration, Lemke) give one point each.

Timing: each line (case, solver, setting) starts with a warm-up run at its
coarsest step, which compiles the kernel (on the compiled path) or imports
the backend; then every point is run ``repeats`` times and the minimum and the
median are kept. ``compile_s`` is the warm-up's excess over the timed cost of
the same number of steps. The path (``compiled`` or ``python``) is recorded.
A line stops refining when one run took more than the time budget, and a
point whose predicted cost exceeds the budget is skipped; both are recorded
with the reason, as are solvers that are not installed and runs that fail.

:func:`run_lcp` does the same at the level of one LCP: the residual each
solver reaches against its solve time, on the problems of the solver
comparison (:mod:`nsdyn.lcp_suite`).

:func:`fold_shift` answers whether the step size moves the folds of a sweep:
the jumps of a study's branches (:mod:`nsdyn.reproduce`) at two resolutions.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nsdyn import reference
from nsdyn.errors import NsdynError, ParameterError
from nsdyn.lcp_suite import solver_at_tolerance
from nsdyn.modelfile import load_model
from nsdyn.solvers import LCPSolver, available, get_solver, registered
from nsdyn.stepping import DEFAULT_SOLVER

__all__ = [
    "CASES",
    "Case",
    "Line",
    "Outcome",
    "Plan",
    "Row",
    "fold_shift",
    "folds",
    "observed_order",
    "plan",
    "plot_cases",
    "plot_lcp",
    "run_cases",
    "run_lcp",
    "write_csv",
]

#: Iterative solvers (their tolerance is the tolerance axis); the others are exact methods.
EXACT = frozenset({"enum", "lemke"})
#: Tolerance of the step axis (tight); QP backends get ``tol / 100`` (see :func:`solver_at_tolerance`).
TIGHT_TOL = 1e-10
#: Steps per time scale on the tolerance axis (the paper's 1000 per period).
FIXED_N = 1000
#: A run longer than this [s] is timed once (after the warm-up).
LONG_RUN_S = 1.0


def _steps_axis(lo: int, hi: int, count: int) -> tuple[int, ...]:
    return tuple(sorted({int(round(lo * (hi / lo) ** (i / (count - 1)))) for i in range(count)}))


# -- cases -------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Outcome:
    """What one run measured against its reference.

    Attributes
    ----------
    error : float
        The headline error, relative (dimensionless): the one plotted.
    measures : dict of str to float
        The case's own error measures, each name ending in its SI unit (``_s``, ``_m``, ``_m_s``).
    """

    error: float
    measures: dict[str, float]


class Case:
    """A scene, a reference and an error measure.

    Subclasses set the class attributes and implement :meth:`scene`,
    :meth:`_run` (one integration, ``N`` steps per time scale) and
    :meth:`_compare` (its error against :meth:`reference`).

    Attributes
    ----------
    name : str
    description : str
    reference_text : str
        What the reference is.
    error_text : str
        What ``error`` measures.
    measures : tuple of str
        Names of the case's own measures (CSV columns).
    contacts : bool
        False for a case whose contact solver is never called.
    """

    name: str = ""
    description: str = ""
    reference_text: str = ""
    error_text: str = ""
    measures: tuple[str, ...] = ()
    contacts: bool = True

    def __init__(self) -> None:
        self._reference = None

    def time_scale(self) -> float:
        """``T`` [s]: the step axis has ``dt = T / N``."""
        raise NotImplementedError

    def scene(self):
        """The scene (built once per call)."""
        raise NotImplementedError

    def supports_compiled(self, solver: LCPSolver) -> bool:
        """True if the compiled kernels run this case with ``solver``; else its runs take the
        Python path, and a :class:`~nsdyn.compiled.CompiledFallbackWarning` names the part of
        the scene that has no compiled form (if that is the reason)."""
        try:
            from nsdyn import compiled
        except ImportError:  # pragma: no cover - numba missing
            return False
        return not compiled.explain(self.scene(), solver, warn=True)

    def steps(self, N: int) -> int:
        """Time steps of one run at ``N`` steps per time scale."""
        raise NotImplementedError

    def run(self, N: int, solver: LCPSolver, path: str) -> Any:
        """One integration with ``dt = T / N`` on ``path`` ("compiled" or "python")."""
        return self._run(N, solver, path)

    def warm_up(self, N: int, solver: LCPSolver, path: str) -> int:
        """A short run that compiles the kernel or imports the backend; returns its number of steps.

        The default is the run at ``N`` itself; a case whose runs are long makes a shorter one.
        """
        self.run(N, solver, path)
        return self.steps(N)

    def reference(self, finest_N: int) -> Any:
        """The reference, computed once (``finest_N``: the finest step of the run, for fine-step ones)."""
        if self._reference is None:
            self._reference = self._make_reference(finest_N)
        return self._reference

    def compare(self, result: Any, finest_N: int) -> Outcome:
        """The error of one run."""
        return self._compare(result, self.reference(finest_N))

    # to implement
    def _run(self, N, solver, path):  # pragma: no cover - abstract
        raise NotImplementedError

    def _make_reference(self, finest_N):  # pragma: no cover - abstract
        raise NotImplementedError

    def _compare(self, result, ref) -> Outcome:  # pragma: no cover - abstract
        raise NotImplementedError


def _simulate(scene, dt: float, steps: int, solver, path: str, record_impulses: bool = False, every: int = 1):
    if path == "compiled":
        from nsdyn import compiled

        return compiled.simulate(
            scene, dt=dt, steps=steps, solver=solver, record_impulses=record_impulses, record_every=every
        )
    import nsdyn

    return nsdyn.simulate(
        scene, dt=dt, steps=steps, solver=solver, record_impulses=record_impulses, record_every=every
    )


class BouncingBall(Case):
    """The bundled bouncing ball (h0 = 1 m, e = 0.5) until well after its Zeno time."""

    name = "bouncing_ball"
    description = "ball dropped from 1 m on a rigid floor, restitution 0.5, run to 1.5 times the Zeno time"
    reference_text = "exact impact times t_k = t1 (1 + 2 sum e^j) and Zeno time t1 (1 + e) / (1 - e)"
    error_text = "largest error of the first 4 impact times / Zeno time"
    measures = ("impact_time_error_s", "zeno_time_error_s")
    IMPACTS = 4

    def scene(self):
        return load_model("bouncing_ball").build()

    def time_scale(self) -> float:
        p = self.scene().parameters
        return reference.bouncing_ball_impacts(p["h0"], p["e"], p["g"], 1)[1]

    def steps(self, N):
        return int(round(1.5 * N))

    def _run(self, N, solver, path):
        T = self.time_scale()
        traj = _simulate(self.scene(), T / N, self.steps(N), solver, path, record_impulses=True)
        active = traj.active[:, 0]
        impulse = traj.impulse_normal[:, 0]
        dt = T / N
        mid = traj.t[:-1] + 0.5 * dt
        # an impact: a step with a positive impulse after a step without contact
        starts = np.nonzero(active & (impulse > 0) & ~np.concatenate([[False], active[:-1]]))[0]
        # the ball rests from the first step after which every step is in contact
        inactive = np.nonzero(~active)[0]
        rest = mid[inactive[-1] + 1] if inactive.size and inactive[-1] + 1 < active.size else math.nan
        return mid[starts], rest, traj

    def _make_reference(self, finest_N):
        p = self.scene().parameters
        return reference.bouncing_ball_impacts(p["h0"], p["e"], p["g"], self.IMPACTS)

    def _compare(self, result, ref):
        times, rest, _ = result
        exact, zeno = ref
        if times.size < self.IMPACTS or not math.isfinite(rest):
            return Outcome(math.inf, {"impact_time_error_s": math.inf, "zeno_time_error_s": math.inf})
        dt_err = float(np.abs(times[: self.IMPACTS] - exact).max())
        return Outcome(dt_err / zeno, {"impact_time_error_s": dt_err, "zeno_time_error_s": abs(rest - zeno)})


class TetheredWRMMA(Case):
    """The tethered WRMMA at 5 mT and f = f_n: 20 periods from rest, impacts from period 13 on."""

    name = "wrmma_tethered"
    description = (
        "tethered WRMMA, B = 5 mT, f~ = 1.0, 20 periods from rest (one impact per period once built up)"
    )
    reference_text = "event-driven integration (solve_ivp, rtol 1e-11, Newton impact map): nsdyn.reference"
    error_text = "largest error of the per-period max hammer speed / its largest value"
    measures = ("v_hammer_max_error_m_s", "gap_max_error_m")
    PERIODS = 20

    def scene(self):
        return load_model("wrmma").build(tethered=True, B=5e-3, f_ratio=1.0)

    def time_scale(self):
        return self.scene().period

    def steps(self, N):
        return N * self.PERIODS

    def _run(self, N, solver, path):
        from nsdyn.periodic import run_periodic

        r = run_periodic(
            self.scene(),
            steps_per_period=N,
            transient_periods=0,
            record_periods=self.PERIODS,
            solver=solver,
            backend=path,
        )
        col = dict(zip(r.names, r.values.T, strict=True))
        return col["v_hammer_max"], col["gap_max"]

    def _make_reference(self, finest_N):
        # extremes sampled densely enough (20000 per smooth piece) that sampling them is not the
        # reference's error: 400 samples miss a peak by about (pi / 400)^2 / 2 = 3e-5 of it
        return reference.tethered_wrmma(self.scene().parameters, self.PERIODS, samples=20000)

    def _compare(self, result, ref):
        v, gap = result
        dv = float(np.abs(v - ref.v_max).max())
        dg = float(np.abs(gap - ref.gap_max).max())
        return Outcome(dv / float(ref.v_max.max()), {"v_hammer_max_error_m_s": dv, "gap_max_error_m": dg})


class UntetheredWRMMA(Case):
    """The untethered WRMMA of fig. 6a (5 mT, beta = 10, unclamped) at the paper's numerics."""

    name = "wrmma_untethered"
    description = (
        "untethered WRMMA, B = 5 mT, beta = 10, no clamping (fig. 6a), f~ = 0.8 and 1.2; "
        "30 transient and 20 recorded periods"
    )
    reference_text = "the same runs with 16 times the finest step count of the axis (enum)"
    error_text = "largest relative error of the mean v_robot over the recorded periods"
    measures = ("v_robot_error_m_s",)
    F_RATIOS = (0.8, 1.2)
    TRANSIENT, RECORD = 30, 20

    def scenes(self):
        model = load_model("wrmma")
        return [model.build(B=5e-3, beta=10.0, Fc=0.0, f_ratio=f) for f in self.F_RATIOS]

    def scene(self):
        return self.scenes()[0]

    def time_scale(self):
        return self.scene().period

    def steps(self, N):
        return N * (self.TRANSIENT + self.RECORD) * len(self.F_RATIOS)

    def _run(self, N, solver, path):
        from nsdyn.periodic import run_periodic

        out = []
        for scene in self.scenes():
            r = run_periodic(
                scene,
                steps_per_period=N,
                transient_periods=self.TRANSIENT,
                record_periods=self.RECORD,
                solver=solver,
                backend=path,
            )
            out.append(float(r.values[:, r.names.index("v_robot")].mean()))
        return np.array(out)

    def warm_up(self, N, solver, path):
        from nsdyn.periodic import run_periodic

        run_periodic(self.scene(), steps_per_period=N, transient_periods=1, record_periods=1,
                     solver=solver, backend=path)  # fmt: skip
        return 2 * N

    def _make_reference(self, finest_N):
        enum = get_solver("enum")
        return self._run(16 * finest_N, enum, "compiled" if self.supports_compiled(enum) else "python")

    def _compare(self, result, ref):
        dv = np.abs(result - ref)
        return Outcome(float((dv / np.abs(ref)).max()), {"v_robot_error_m_s": float(dv.max())})


def sliding_box_scene(v0: float = 2.0, mu: float = 0.5, width: float = 0.2, height: float = 0.1):
    """A box (1 kg) sliding flat on a floor on its two bottom corners, friction ``mu`` at both.

    Coordinates ``(x, y, th)``: the centre [m] and the tilt [rad]; the corner
    gaps and tangents are linearised in ``th`` (small angles, as in the
    woodpecker model), so the scene runs on the compiled path. Each step
    solves a contact problem with two normal and two friction unknowns.

    Parameters
    ----------
    v0 : float
        Initial horizontal velocity [m/s].
    mu : float
        Friction coefficient of both corner contacts [-].
    width, height : float
        Box size [m]; it does not tip while ``mu * height < width``.
    """
    import nsdyn

    if not mu * height < width:
        raise ParameterError(f"the box would tip: need mu * height < width, got {mu} * {height} >= {width}")
    b = nsdyn.SceneBuilder("sliding_box")
    m, g = 1.0, 9.81
    b.parameters = dict(v0=v0, mu=mu, m=m, g=g, width=width, height=height)
    b.coordinates(["x", "y", "th"], np.diag([m, m, m * (width**2 + height**2) / 12]))
    for side, dx in (("left", -width / 2), ("right", width / 2)):
        # corner (dx, -h/2) in the box frame: height y + dx th - h/2, abscissa x + (h/2) th
        gap = b.linear_gap(
            f"corner_{side}", {"y": 1.0, "th": dx}, -height / 2, tangent={"x": 1.0, "th": height / 2}
        )
        b.unilateral(f"corner_{side}", gap, restitution=0.0, friction=mu)
    b.constant_force("gravity", {"y": -m * g})
    b.initial(q={"y": height / 2}, u={"x": v0})
    return b.build()


class SlidingBox(Case):
    """A box sliding to rest on two frictional corner contacts (a 4 x 4 contact problem per step)."""

    name = "sliding_box"
    description = (
        "box sliding at 2 m/s on two frictional corners (mu = 0.5) until it stops, "
        "run for 0.6 s (t_s = 0.408 s)"
    )
    reference_text = "exact: deceleration mu g, stop time v0 / (mu g), distance v0^2 / (2 mu g)"
    error_text = "stop time error / stop time"
    measures = ("stop_time_error_s", "stop_distance_error_m")

    def scene(self):
        return sliding_box_scene()

    def time_scale(self):
        # 1 s, not the stop time: with T = t_s the stop would fall on a step for every N
        return 1.0

    def steps(self, N):
        return int(round(0.6 * N))

    def _run(self, N, solver, path):
        T = self.time_scale()
        traj = _simulate(self.scene(), T / N, self.steps(N), solver, path)
        v0 = self.scene().parameters["v0"]
        stopped = np.nonzero(np.abs(traj.velocity("x")) <= 1e-9 * v0)[0]
        t_stop = float(traj.t[stopped[0]]) if stopped.size else math.nan
        return t_stop, float(traj.coordinate("x")[-1])

    def _make_reference(self, finest_N):
        p = self.scene().parameters
        return reference.sliding_stop(p["v0"], p["mu"], p["g"])

    def _compare(self, result, ref):
        t_stop, x_end = result
        ts, ds = ref
        if not math.isfinite(t_stop):
            return Outcome(
                math.inf, {"stop_time_error_s": math.inf, "stop_distance_error_m": abs(x_end - ds)}
            )
        return Outcome(
            abs(t_stop - ts) / ts,
            {"stop_time_error_s": abs(t_stop - ts), "stop_distance_error_m": abs(x_end - ds)},
        )


def stiff_chain_scene(ratio: float = 100.0):
    """Two 1 kg masses: a soft spring to a wall and a stiff one between them, no contacts.

    The soft spring gives about 1 Hz; the stiff one is ``ratio**2 / 2`` times
    stiffer, so the fast mode's angular frequency is about ``ratio`` times the
    slow one's and the explicit stability limit ``omega_fast dt = 2`` falls at
    about ``dt = T_slow / (pi ratio)``.
    """
    import nsdyn

    k_soft = (2.0 * math.pi) ** 2
    k_stiff = k_soft * ratio**2 / 2.0
    b = nsdyn.SceneBuilder("stiff_chain")
    b.parameters = dict(k_soft=k_soft, k_stiff=k_stiff, m=1.0)
    b.point_mass("first", mass=1.0, x="x1")
    b.point_mass("second", mass=1.0, x="x2")
    wall = b.linear_gap("wall", {"x1": 1.0})
    link = b.linear_gap("link", {"x2": 1.0, "x1": -1.0})
    b.spring("soft spring", wall, stiffness=k_soft, rest=1.0)
    b.spring("stiff spring", link, stiffness=k_stiff, rest=0.1)
    # both modes excited: the soft spring stretched by 10 mm, the stiff one by 1 mm
    b.initial(q={"x1": 1.01, "x2": 1.111})
    return b.build()


class StiffChain(Case):
    """A smooth stiff case: no contacts, the fast mode near the explicit stability limit."""

    name = "stiff_spring"
    description = (
        "two masses, a soft spring and a stiff one (fast mode 141 times the slow one), two slow periods; "
        "omega_fast dt = 2, the stability limit, at N = 444"
    )
    reference_text = "exact normal-mode solution (nsdyn.reference.linear_free_response)"
    error_text = "largest position error of the first mass / its amplitude"
    measures = ("position_error_m", "omega_fast_dt")
    contacts = False
    PERIODS = 2

    def scene(self):
        return stiff_chain_scene()

    def _modes(self):
        s = self.scene()
        K = np.array(
            [
                [s.parameters["k_soft"] + s.parameters["k_stiff"], -s.parameters["k_stiff"]],
                [-s.parameters["k_stiff"], s.parameters["k_stiff"]],
            ]
        )
        w = np.sqrt(np.linalg.eigvals(np.linalg.solve(s.mass_matrix, K)).real)
        return K, np.sort(w)

    def time_scale(self):
        return 2.0 * math.pi / self._modes()[1][0]

    def steps(self, N):
        return N * self.PERIODS

    def _run(self, N, solver, path):
        T = self.time_scale()
        try:
            traj = _simulate(self.scene(), T / N, self.steps(N), solver, path)
        except NsdynError as exc:  # a non-finite state: the scheme is unstable at this step
            if "non-finite" in str(exc):
                return None
            raise
        return traj.t, traj.coordinate("x1")

    def _make_reference(self, finest_N):
        s = self.scene()
        K, _ = self._modes()
        f = np.array(
            [s.parameters["k_soft"] * 1.0 - s.parameters["k_stiff"] * 0.1, s.parameters["k_stiff"] * 0.1]
        )
        return lambda t: reference.linear_free_response(s.mass_matrix, K, f, s.q0, s.u0, t)[0][:, 0]

    def _compare(self, result, ref):
        if result is None or not np.all(np.isfinite(result[1])):
            return Outcome(math.inf, {"position_error_m": math.inf})  # unstable
        t, x1 = result
        exact = ref(t)
        amplitude = float(np.abs(exact - 1.0).max())
        err = float(np.abs(x1 - exact).max())
        if err > 10 * amplitude:  # the response grew tenfold: the scheme is unstable at this step
            return Outcome(math.inf, {"position_error_m": err})
        omega_dt = self._modes()[1][-1] * (t[1] - t[0])
        return Outcome(err / amplitude, {"position_error_m": err, "omega_fast_dt": float(omega_dt)})


#: The cases, by name.
CASES: dict[str, type[Case]] = {
    c.name: c for c in (BouncingBall, TetheredWRMMA, UntetheredWRMMA, SlidingBox, StiffChain)
}


# -- the plan ------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Line:
    """One line of a diagram: a case, an axis, a solver and its setting, and its points.

    Attributes
    ----------
    case : str
    axis : {"step", "tol"}
    solver : str
        Registry name.
    setting : str
        Label of the solver's options (``tol=1e-10``, ``polish off``, ...).
    points : tuple
        Pairs ``(N, tol)``: steps per time scale and solver tolerance of each point, coarse to fine.
    options : dict
        Further solver options (``polish``).
    """

    case: str
    axis: str
    solver: str
    setting: str
    points: tuple[tuple[int, float], ...]
    options: tuple[tuple[str, Any], ...] = ()

    @property
    def label(self) -> str:
        """Legend entry."""
        return f"{self.solver} ({self.setting})"


@dataclasses.dataclass(frozen=True)
class Plan:
    """What :func:`run_cases` runs.

    Attributes
    ----------
    cases : tuple of str
    solvers : tuple of str
        The available solvers to run.
    skipped : tuple
        Pairs ``(solver, reason)``: the solvers asked for (or registered) that cannot run.
    step_N : tuple of int
        Steps per time scale of the step axis.
    tols : tuple of float
        Tolerances of the tolerance axis.
    repeats : int
        Timed runs per point (after the warm-up).
    budget_s : float
        Time budget of one run [s].
    fixed_N : int
        Steps per time scale of the tolerance axis.
    polish_off : bool
        Also run the iterative solvers without their final polish on the tolerance axis.
    """

    cases: tuple[str, ...]
    solvers: tuple[str, ...]
    skipped: tuple[tuple[str, str], ...]
    step_N: tuple[int, ...]
    tols: tuple[float, ...]
    repeats: int
    budget_s: float
    fixed_N: int = FIXED_N
    polish_off: bool = True

    def lines(self) -> list[Line]:
        """Every line, in the order they run."""
        out = []
        for case in self.cases:
            contacts = CASES[case].contacts
            solvers = self.solvers if contacts else (DEFAULT_SOLVER,)
            for s in solvers:
                out.append(
                    Line(case, "step", s, f"tol={TIGHT_TOL:g}", tuple((N, TIGHT_TOL) for N in self.step_N))
                )
            if not contacts:
                continue
            for s in self.solvers:
                if s in EXACT:
                    out.append(Line(case, "tol", s, "exact", ((self.fixed_N, TIGHT_TOL),)))
                    continue
                for polish in (True, False) if self.polish_off else (True,):
                    out.append(
                        Line(
                            case,
                            "tol",
                            s,
                            "polish" if polish else "polish off",
                            tuple((self.fixed_N, t) for t in self.tols),
                            (("polish", polish),),
                        )
                    )
        return out


def _choose(kind: str, given: str | Sequence[str] | None, choices: Sequence[str]) -> list[str]:
    if given is None:
        return list(choices)
    names = [n.strip() for n in given.split(",")] if isinstance(given, str) else list(given)
    names = [n for n in names if n]
    if not names:
        raise ParameterError(f"`{kind}` names nothing; choices: {', '.join(choices)}")
    unknown = [n for n in names if n not in choices]
    if unknown:
        raise ParameterError(f"unknown {kind} {', '.join(map(repr, unknown))}; choices: {', '.join(choices)}")
    return list(dict.fromkeys(names))


def plan(
    cases: str | Sequence[str] | None = None,
    solvers: str | Sequence[str] | None = None,
    quick: bool = False,
    step_N: Sequence[int] | None = None,
    tols: Sequence[float] | None = None,
    repeats: int | None = None,
    budget_s: float | None = None,
) -> Plan:
    """Check the names and settle what runs (before anything runs).

    Parameters
    ----------
    cases : str (comma-separated) or sequence of str, optional
        Case names (default: all of :data:`CASES`).
    solvers : str or sequence of str, optional
        Registry names (default: every registered solver; those not installed
        are skipped, with the reason).
    quick : bool
        A reduced run: ``N`` from 100 to 3200 (6 points), the tolerance axis at
        ``N = 200`` with tolerances 1e-3, 1e-6, 1e-9 and the default polish only,
        1 repeat, a 2 s budget; else ``N`` from 100 to 32000 (9 points),
        the tolerance axis at ``N = 1000`` with tolerances 1e-2 .. 1e-10, with and
        without polish, 3 repeats, 6 s.
    step_N, tols, repeats, budget_s : optional
        Override the axis, the repeats and the budget [s].

    Raises
    ------
    ParameterError
        For an unknown case or solver name (naming it and the choices).
    """
    case_names = _choose("case", cases, list(CASES))
    registered_names = registered()
    solver_names = _choose("solver", solvers, registered_names)
    installed = set(available())
    run = tuple(s for s in solver_names if s in installed)
    skipped = tuple((s, "not installed (its backend is missing)") for s in solver_names if s not in installed)
    step_N = tuple(step_N) if step_N else (_steps_axis(100, 3200, 6) if quick else _steps_axis(100, 32000, 9))
    if any(not isinstance(n, int) or n < 1 for n in step_N):
        raise ParameterError(f"`step_N` must hold integers >= 1, got {step_N}")
    tols = tuple(tols) if tols else ((1e-3, 1e-6, 1e-9) if quick else (1e-2, 1e-4, 1e-6, 1e-8, 1e-10))
    if any(not t > 0 for t in tols):
        raise ParameterError(f"`tols` must be > 0, got {tols}")
    repeats = repeats if repeats is not None else (1 if quick else 3)
    if not isinstance(repeats, int) or repeats < 1:
        raise ParameterError(f"`repeats` must be an integer >= 1, got {repeats!r}")
    budget_s = budget_s if budget_s is not None else (2.0 if quick else 6.0)
    if not budget_s > 0:
        raise ParameterError(f"`budget_s` must be > 0 [s], got {budget_s!r}")
    if not run:
        raise ParameterError(f"none of the solvers {solver_names} is installed")
    return Plan(
        tuple(case_names), run, skipped, step_N, tols, repeats, float(budget_s),
        fixed_N=200 if quick else FIXED_N, polish_off=not quick,
    )  # fmt: skip


# -- running ----------------------------------------------------------------------------------------
@dataclasses.dataclass
class Row:
    """One row of ``work_precision.csv`` (see :data:`COLUMNS`)."""

    case: str
    axis: str
    solver: str
    setting: str
    path: str
    N: int | None
    dt: float | None
    tol: float | None
    backend_tol: float | None
    error: float
    time_s: float
    time_median_s: float
    repeats: int
    compile_s: float | None
    steps: int | None
    status: str
    reason: str = ""
    measures: dict[str, float] = dataclasses.field(default_factory=dict)


#: The fixed columns of ``work_precision.csv``; the cases' own measures follow.
COLUMNS = (
    "case",
    "axis",
    "solver",
    "setting",
    "path",
    "N",
    "dt",
    "tol",
    "backend_tol",
    "error",
    "time_s",
    "time_median_s",
    "repeats",
    "compile_s",
    "steps",
    "status",
    "reason",
)


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _solver(line: Line, tol: float) -> LCPSolver:
    return solver_at_tolerance(line.solver, tol, **dict(line.options))


def _backend_tol(solver: LCPSolver) -> float | None:
    return getattr(solver.options, "backend_tol", None)


def _run_line(case: Case, line: Line, plan_: Plan, finest_N: int, tick: Callable[[], None]) -> list[Row]:
    """The rows of one line: warm-up, then each point timed ``repeats`` times."""
    rows: list[Row] = []
    first_solver = _solver(line, line.points[0][1])
    path = "compiled" if case.supports_compiled(first_solver) else "python"
    scale = case.time_scale()

    def row(N, tol, solver, **kw) -> Row:
        base = dict(
            case=line.case,
            axis=line.axis,
            solver=line.solver,
            setting=line.setting,
            path=path,
            N=N,
            dt=scale / N,
            tol=tol,
            backend_tol=_backend_tol(solver),
            steps=case.steps(N),
        )
        base.update(kw)
        return Row(**base)

    # warm-up at the coarsest step of the plan: compiles the kernel or imports the backend
    N0 = min(plan_.step_N)
    try:
        warm_steps, warm_s = _timed(lambda: case.warm_up(N0, first_solver, path))
    except NsdynError:
        warm_steps, warm_s = case.steps(N0), math.nan  # the points say why
    # the cost of a step [s]: on the Python path the warm-up predicts it, on the compiled path
    # (where the warm-up is mostly compilation) the first timed point does
    per_step = warm_s / warm_steps if path == "python" and math.isfinite(warm_s) else None
    compile_s = None
    timed_once = False
    stop_reason = ""
    for N, tol in line.points:
        solver = _solver(line, tol)
        steps = case.steps(N)
        nan = dict(error=math.inf, time_s=math.nan, time_median_s=math.nan, repeats=0, compile_s=None)
        if stop_reason:
            rows.append(row(N, tol, solver, status="skipped", reason=stop_reason, **nan))
            tick()
            continue
        if per_step is not None and per_step * steps > plan_.budget_s:
            rows.append(
                row(N, tol, solver, status="skipped", **nan,
                    reason=f"predicted {per_step * steps:.3g} s > budget {plan_.budget_s:g} s")
            )  # fmt: skip
            tick()
            continue
        times = []
        result = None
        try:
            for _ in range(plan_.repeats):
                result, elapsed = _timed(lambda solver=solver, N=N: case.run(N, solver, path))
                times.append(elapsed)
                if elapsed > LONG_RUN_S:  # a long run is its own average
                    break
        except NsdynError as exc:
            rows.append(row(N, tol, solver, status="failed", reason=_one_line(exc), **nan))
            tick()
            continue
        best = min(times)
        if not timed_once:
            timed_once = True
            per_step = best / steps
            if math.isfinite(warm_s):
                compile_s = max(0.0, warm_s - per_step * warm_steps)
        outcome = case.compare(result, finest_N)
        status = "ok" if math.isfinite(outcome.error) else "unstable"
        rows.append(
            row(
                N,
                tol,
                solver,
                error=outcome.error,
                time_s=best,
                time_median_s=statistics.median(times),
                repeats=len(times),
                compile_s=compile_s,
                status=status,
                measures=outcome.measures,
            )
        )
        if best > plan_.budget_s:
            stop_reason = f"a coarser run took {best:.3g} s > budget {plan_.budget_s:g} s"
        tick()
    if path == "python":
        for r in rows:
            r.compile_s = None
    else:
        for r in rows:
            r.compile_s = compile_s
    return rows


def _one_line(exc: Exception) -> str:
    return " ".join(str(exc).split())[:300]


def run_cases(plan_: Plan, progress: bool = False, partial: str | Path | None = None) -> list[Row]:
    """Run every line of the plan; returns the rows (the skipped solvers first, one row per case).

    Parameters
    ----------
    plan_ : Plan
        From :func:`plan`.
    progress : bool
        Show a tqdm progress bar (one tick per point).
    partial : path, optional
        Rewrite this CSV after every line, so that an interrupted run keeps what it measured.
    """
    lines = plan_.lines()
    rows: list[Row] = []
    for case in plan_.cases:
        for s, why in plan_.skipped:
            rows.append(
                Row(
                    case,
                    "-",
                    s,
                    "-",
                    "-",
                    None,
                    None,
                    None,
                    None,
                    math.inf,
                    math.nan,
                    math.nan,
                    0,
                    None,
                    None,
                    "skipped",
                    why,
                )
            )
    bar = _bar(sum(len(line.points) for line in lines), progress, "work-precision")
    finest = max(plan_.step_N)
    cases = {name: CASES[name]() for name in plan_.cases}
    try:
        for line in lines:
            bar.set_postfix_str(f"{line.case} {line.axis} {line.label}", refresh=False)
            rows += _run_line(cases[line.case], line, plan_, finest, bar.update)
            if partial is not None:
                write_csv(rows, partial)
    finally:
        bar.close()
    return rows


def _bar(total: int, progress: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not progress, desc=desc, unit="run", leave=False)


def write_csv(rows: Iterable[Row], path: str | Path) -> Path:
    """Write the rows with :data:`COLUMNS`, then every case measure that occurs (blank where absent)."""
    rows = list(rows)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    extra = list(dict.fromkeys(k for r in rows for k in r.measures))
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*COLUMNS, *extra])
        for r in rows:
            w.writerow([_cell(getattr(r, c)) for c in COLUMNS] + [_cell(r.measures.get(k)) for k in extra])
    return path


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


# -- the LCP level ----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LCPRow:
    """One solver at one tolerance on one problem of :mod:`nsdyn.lcp_suite`."""

    solver: str
    tol: float
    problem: str
    family: str
    n: int
    residual: float
    solved: bool
    time_s: float
    status: str


def run_lcp(
    solvers: Sequence[str],
    tols: Sequence[float],
    repeats: int = 3,
    quick: bool = False,
    siconos: str | Path | None = None,
    seed: int = 0,
    progress: bool = False,
) -> list[LCPRow]:
    """Residual reached and solve time of each solver at each tolerance on the comparison problems.

    Parameters
    ----------
    solvers : sequence of str
        Available solver names.
    tols : sequence of float
        Tolerances (see :func:`~nsdyn.lcp_suite.solver_at_tolerance`).
    repeats : int
        Timed solves per problem after one warm-up solve; the minimum is kept.
    quick : bool
        Only the generated problems up to n = 20 (no Siconos files, no recorded scenes).
    siconos : path, optional
        The Siconos collection's folder (skipped when absent or None).
    seed : int
        Seed of the generated problems.

    Returns
    -------
    list of LCPRow
    """
    from nsdyn import lcp_suite

    problems = lcp_suite.generated_problems(np.random.default_rng(seed))
    if quick:
        problems = [p for p in problems if p.size <= 20]
    else:
        if siconos is not None:
            problems = lcp_suite.siconos_problems(siconos) + problems
        problems += lcp_suite.scene_problems()
    out = []
    bar = _bar(len(solvers) * len(tols) * len(problems), progress, "lcp")
    try:
        for name in solvers:
            for tol in tols if name not in EXACT else tols[-1:]:
                solver = solver_at_tolerance(name, tol)
                for p in problems:
                    p.solve(solver)  # warm-up (jit, backend import)
                    best = math.inf
                    for _ in range(repeats):
                        (sol, residual), elapsed = _timed(lambda p=p, solver=solver: p.solve(solver))
                        best = min(best, elapsed)
                    residual = residual if math.isfinite(residual) else math.inf
                    out.append(
                        LCPRow(
                            name,
                            tol,
                            p.name,
                            p.family,
                            p.size,
                            residual,
                            bool(sol.ok and residual <= tol),
                            best,
                            str(sol.status.value),
                        )
                    )
                    bar.update()
    finally:
        bar.close()
    return out


def lcp_summary(rows: Sequence[LCPRow]) -> list[Row]:
    """Per solver and tolerance: median residual (``error``) and shifted geometric mean time (10 ms shift)."""
    out = []
    keys = list(dict.fromkeys((r.solver, r.tol) for r in rows))
    for solver, tol in keys:
        sel = [r for r in rows if r.solver == solver and r.tol == tol]
        res = [r.residual for r in sel]
        sgm = math.exp(statistics.fmean(math.log(r.time_s + 0.01) for r in sel)) - 0.01
        solved = sum(r.solved for r in sel) / len(sel)
        out.append(
            Row(
                "lcp_suite",
                "tol",
                solver,
                "exact" if solver in EXACT else "polish",
                "python",
                None,
                None,
                tol,
                None,
                float(np.median(res)),
                sgm,
                float(np.median([r.time_s for r in sel])),
                1,
                None,
                None,
                "ok",
                "",
                {"solved_fraction": solved, "residual_p90": float(np.percentile(res, 90))},
            )
        )
    return out


def write_lcp_csv(rows: Sequence[LCPRow], path: str | Path) -> Path:
    """Write the per-problem LCP rows."""
    path = Path(path)
    fields = [f.name for f in dataclasses.fields(LCPRow)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(fields)
        for r in rows:
            w.writerow([_cell(getattr(r, f)) for f in fields])
    return path


def read_csv(path: str | Path) -> list[Row]:
    """The rows of a ``work_precision.csv`` written by :func:`write_csv`."""
    fixed = {f.name for f in dataclasses.fields(Row)} - {"measures"}

    def num(text: str, kind=float):
        return None if text == "" else kind(text)

    rows = []
    with Path(path).open(newline="") as fh:
        for rec in csv.DictReader(fh):
            measures = {k: float(v) for k, v in rec.items() if k not in fixed and v != ""}
            rows.append(
                Row(
                    case=rec["case"],
                    axis=rec["axis"],
                    solver=rec["solver"],
                    setting=rec["setting"],
                    path=rec["path"],
                    N=num(rec["N"], int),
                    dt=num(rec["dt"]),
                    tol=num(rec["tol"]),
                    backend_tol=num(rec["backend_tol"]),
                    error=float(rec["error"]),
                    time_s=float(rec["time_s"]),
                    time_median_s=float(rec["time_median_s"]),
                    repeats=int(rec["repeats"]),
                    compile_s=num(rec["compile_s"]),
                    steps=num(rec["steps"], int),
                    status=rec["status"],
                    reason=rec["reason"],
                    measures=measures,
                )
            )
    return rows


def summarize(rows: Sequence[Row], target: float = 0.01) -> dict[str, Any]:
    """The numbers of the diagrams.

    Per case: the observed order of each solver's step-axis line with at least
    three finite errors (the slope of :func:`observed_order` over its three and
    four finest such points, and over all of them), the cheapest run reaching
    the error ``target`` (step or tolerance axis), per tolerance-axis line the
    errors and times at each tolerance, and per solver the coarsest step from
    which every finer step measured stays within ``target``; for the LCP level,
    each solver's median residual and time per tolerance.

    Returns
    -------
    dict
        Plain data (JSON-ready).
    """
    out: dict[str, Any] = {"target_error": target, "cases": {}}
    for case in dict.fromkeys(r.case for r in rows):
        sel = [r for r in rows if r.case == case and r.status == "ok"]
        if case == "lcp_suite":
            out["lcp_suite"] = {
                r.solver + f" tol={r.tol:g}": {
                    "median_residual": r.error,
                    "sgm_time_s": r.time_s,
                    "solved_fraction": r.measures.get("solved_fraction"),
                }
                for r in sel
            }
            continue
        info: dict[str, Any] = {"orders": {}, "tol_axis": {}, "cheapest_within_target": None}
        lines: dict[tuple[str, str, str], list[Row]] = {}
        for r in sel:
            lines.setdefault((r.axis, r.solver, r.setting), []).append(r)
        for (axis, solver, setting), rs in lines.items():
            if axis == "step":
                rs = sorted(rs, key=lambda r: r.dt)
                usable = [r for r in rs if math.isfinite(r.error) and r.error > 0]
                if len(usable) >= 3:
                    fine = usable[:4]
                    info["orders"][solver] = {
                        "finest_3": observed_order([r.dt for r in usable[:3]], [r.error for r in usable[:3]]),
                        "finest_4": observed_order([r.dt for r in fine], [r.error for r in fine]),
                        "all": observed_order([r.dt for r in usable], [r.error for r in usable]),
                        "N": [r.N for r in usable],
                        "path": rs[0].path,
                    }
            else:
                rs = sorted(rs, key=lambda r: -(r.tol or 0))
                info["tol_axis"][f"{solver} ({setting})"] = {
                    "tol": [r.tol for r in rs],
                    "error": [r.error for r in rs],
                    "time_s": [r.time_s for r in rs],
                    "backend_tol": [r.backend_tol for r in rs],
                    "path": rs[0].path,
                }
        within = [r for r in sel if r.error <= target]
        if within:
            best = min(within, key=lambda r: r.time_s)
            info["cheapest_within_target"] = {
                "solver": best.solver,
                "setting": best.setting,
                "axis": best.axis,
                "N": best.N,
                "tol": best.tol,
                "error": best.error,
                "time_s": best.time_s,
                "path": best.path,
                "measures": best.measures,
            }
        # per solver: the coarsest step from which every finer step measured stays within the target
        steady = {}
        for (axis, solver, _), rs in lines.items():
            if axis != "step":
                continue
            rs = sorted(rs, key=lambda r: -r.dt)
            for i, r in enumerate(rs):
                if all(q.error <= target for q in rs[i:]):
                    steady[solver] = {"N": r.N, "error": r.error, "time_s": r.time_s, "path": r.path,
                                      "finest_N_measured": rs[-1].N}  # fmt: skip
                    break
        info["steadily_within_target_from"] = steady
        info["compile_s"] = {
            f"{r.solver}": r.compile_s for r in sel if r.compile_s is not None and r.axis == "step"
        }
        out["cases"][case] = info
    return out


def format_summary(summary: dict[str, Any]) -> str:
    """A few readable lines of :func:`summarize`'s result."""
    lines = []
    target = summary["target_error"]
    for case, info in summary["cases"].items():
        orders = ", ".join(
            f"{s} {o['finest_3']:.2f} / {o['finest_4']:.2f} / {o['all']:.2f}"
            for s, o in info["orders"].items()
        )
        lines.append(f"{case}: observed order (3 / 4 finest steps / all): {orders or '-'}")
        best = info["cheapest_within_target"]
        if best:
            lines.append(
                f"  cheapest run with error <= {target:g}: {best['solver']} ({best['setting']}), "
                f"N = {best['N']}, "
                f"tol = {best['tol']:g}, error {best['error']:.3g}, {best['time_s']:.3g} s ({best['path']})"
            )
        for solver, v in info.get("steadily_within_target_from", {}).items():
            lines.append(
                f"  {solver}: error <= {target:g} from N = {v['N']} on (to N = {v['finest_N_measured']}), "
                f"{v['time_s']:.3g} s there ({v['path']})"
            )
    for key, v in summary.get("lcp_suite", {}).items():
        lines.append(
            f"lcp {key}: median residual {v['median_residual']:.3g}, {v['sgm_time_s'] * 1e3:.3g} ms, "
            f"solved {100 * (v['solved_fraction'] or 0):.0f}%"
        )
    return "\n".join(lines)


# -- analysis -------------------------------------------------------------------------------------------
def observed_order(dt: Sequence[float], error: Sequence[float]) -> float:
    """Least-squares slope of ``log(error)`` against ``log(dt)`` (finite, positive errors only).

    Raises
    ------
    ParameterError
        With fewer than two usable points.
    """
    dt, error = np.asarray(dt, float), np.asarray(error, float)
    keep = np.isfinite(error) & (error > 0) & np.isfinite(dt) & (dt > 0)
    if keep.sum() < 2:
        raise ParameterError(f"the observed order needs two finite, positive errors, got {error.tolist()}")
    return float(np.polyfit(np.log(dt[keep]), np.log(error[keep]), 1)[0])


def folds(x: Sequence[float], mean: Sequence[float]) -> list[tuple[float, float]]:
    """The jumps of a branch: intervals ``(x_lo, x_hi)`` over which the mean response jumps.

    A jump is a change between neighbouring values larger than ten times the
    median change and than a quarter of the branch's range (the criterion of
    ``docs/figures/summarize.py``); jumps in neighbouring intervals are one
    fold, spread over several grid steps.

    Parameters
    ----------
    x : sequence of float, ascending
        Swept values.
    mean : sequence of float
        The response at each value (e.g. the mean over the recorded periods).
    """
    x, mean = np.asarray(x, float), np.asarray(mean, float)
    steps = np.abs(np.diff(mean))
    if steps.size == 0:
        return []
    big = np.nonzero(steps > max(10 * float(np.median(steps)), 0.25 * float(np.ptp(mean))))[0]
    out: list[tuple[float, float]] = []
    last = None
    for i in big:
        if last is not None and i == last + 1:
            out[-1] = (out[-1][0], float(x[i + 1]))
        else:
            out.append((float(x[i]), float(x[i + 1])))
        last = i
    return out


def fold_shift(
    study_id: str,
    steps: Sequence[int] = (1000, 16000),
    observable: str | None = None,
    solver: str = DEFAULT_SOLVER,
    progress: bool = False,
) -> dict[str, Any]:
    """The folds of a study's up and down branches at several steps per period.

    Runs the study's sweep (:func:`nsdyn.sweep.sweep`, both directions, the
    study's fixed parameters and its transient and recorded periods) once per
    entry of ``steps``, finds each branch's jumps with :func:`folds` on the mean
    over the recorded periods, and measures how far each jump moved from the
    first resolution to the last, in grid steps.

    Parameters
    ----------
    study_id : str
        A sweep study of :data:`nsdyn.reproduce.STUDIES` without a grid (``fig5``, ``fig6a``, ...).
    steps : sequence of int
        Steps per period; the first is compared with the last.
    observable : str, optional
        Default: the study's first panel.
    solver : str

    Returns
    -------
    dict
        ``study``, ``observable``, ``grid_step`` (the smallest spacing of the swept values),
        ``folds`` (per steps per period and direction, the jump intervals),
        ``shift`` (per direction, the largest distance between a jump at the first and the
        nearest at the last resolution, in grid steps; ``inf`` when their numbers differ),
        ``seconds`` (wall time per resolution).
    """
    from nsdyn.reproduce import study as get_study
    from nsdyn.sweep import sweep

    s = get_study(study_id)
    if s.sweep is None or s.sweep.grid:
        raise ParameterError(f"study {study_id!r} is not a sweep without a grid")
    observable = observable or s.plot.panels[0].column
    values = np.array(sorted(s.sweep.values))
    grid_step = float(np.min(np.diff(values)))
    found: dict[int, dict[str, list]] = {}
    seconds = {}
    for n in steps:
        t0 = time.perf_counter()
        result = sweep(
            s.model,
            s.sweep.param,
            values,
            direction="both",
            fixed=dict(s.params),
            transient_periods=s.transient_periods,
            record_periods=s.record_periods,
            steps_per_period=int(n),
            solver=solver,
            progress=progress,
        )
        seconds[int(n)] = time.perf_counter() - t0
        found[int(n)] = {}
        col = result.columns
        for d in ("up", "down"):
            sel = col["direction"] == d
            x = col[s.sweep.param][sel]
            y = col[observable][sel]
            order = np.unique(x)
            mean = np.array([y[x == v].mean() for v in order])
            found[int(n)][d] = folds(order, mean)
    first, last = int(steps[0]), int(steps[-1])
    shift = {}
    for d in ("up", "down"):
        a, b = found[first][d], found[last][d]
        if len(a) != len(b):
            shift[d] = math.inf
        elif not a:
            shift[d] = 0.0
        else:
            ca = np.array([(lo + hi) / 2 for lo, hi in a])
            cb = np.array([(lo + hi) / 2 for lo, hi in b])
            shift[d] = float(max(np.abs(cb - v).min() for v in ca) / grid_step)
    return dict(
        study=study_id, observable=observable, grid_step=grid_step, folds=found, shift=shift, seconds=seconds
    )


# -- plots -------------------------------------------------------------------------------------------------
def _axes_lines(rows: Sequence[Row], case: str, axis: str):
    groups: dict[tuple[str, str], list[Row]] = {}
    for r in rows:
        if r.case == case and r.axis == axis and r.status == "ok":
            groups.setdefault((r.solver, r.setting), []).append(r)
    return groups


def plot_cases(rows: Sequence[Row], out: str | Path, cases_: Sequence[str] | None = None) -> list[Path]:
    """One PNG per case: error against time (log-log), step axis and tolerance axis side by side.

    Returns the paths written (``OUT/wp_<case>.png``).
    """
    from matplotlib.figure import Figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for case in cases_ or list(dict.fromkeys(r.case for r in rows if r.case in CASES)):
        fig = Figure(figsize=(13, 5), layout="constrained")
        axes = fig.subplots(1, 2)
        info = CASES[case]
        titles = {
            "step": f"step size: dt = T/N, N = {_n_range(rows, case)}, tight tolerance",
            "tol": f"solver tolerance at dt = T/{_fixed_n(rows, case)}",
        }
        for ax, axis in zip(axes, ("step", "tol"), strict=True):
            groups = _axes_lines(rows, case, axis)
            for (solver, setting), rs in sorted(groups.items()):
                t = [r.time_s for r in rs]
                e = [max(r.error, 1e-17) for r in rs]
                style = "-" if setting != "polish off" else "--"
                ax.plot(
                    t,
                    e,
                    style,
                    marker="o",
                    ms=3.5,
                    lw=1.2,
                    color=_colour(solver),
                    label=f"{solver} ({setting})",
                )
                if axis == "tol" and len(rs) > 1:
                    for r in (rs[0], rs[-1]):
                        ax.annotate(f"{r.tol:g}", (r.time_s, max(r.error, 1e-17)), fontsize=6, alpha=0.7)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("time per run [s] (min of repeats, compilation excluded)")
            ax.set_ylabel("error (relative)")
            ax.set_title(titles[axis], fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            if groups:
                ax.legend(fontsize=6, ncol=2)
            else:
                why = "no contact problems: the solver is never called" if not info.contacts else "no points"
                ax.text(0.5, 0.5, why, transform=ax.transAxes, ha="center", fontsize=9)
        fig.suptitle(
            f"{case}: {info.description}\nreference: {info.reference_text}\nerror: {info.error_text}",
            fontsize=9,
        )
        path = out / f"wp_{case}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _fixed_n(rows, case) -> str:
    ns = sorted({r.N for r in rows if r.case == case and r.axis == "tol" and r.N})
    return ",".join(map(str, ns)) or "-"


def _n_range(rows, case) -> str:
    ns = sorted({r.N for r in rows if r.case == case and r.axis == "step" and r.N})
    return f"{ns[0]}..{ns[-1]}" if ns else "-"


def _colour(solver: str) -> str:
    names = registered()
    import matplotlib

    cmap = matplotlib.colormaps["tab20"]
    return matplotlib.colors.to_hex(cmap(names.index(solver) % 20 if solver in names else 19))


def plot_lcp(rows: Sequence[Row], path: str | Path) -> Path:
    """Residual against shifted-geometric-mean solve time per solver (log-log): median and 90th percentile.

    Residuals of 0 (an exact solve on the support) are drawn at 1e-17.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 5), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    groups: dict[str, list[Row]] = {}
    for r in rows:
        if r.case == "lcp_suite":
            groups.setdefault(r.solver, []).append(r)
    for ax, (label, value) in zip(
        axes,
        (
            ("median residual", lambda r: r.error),
            ("90th percentile of the residual", lambda r: r.measures.get("residual_p90", math.nan)),
        ),
        strict=True,
    ):
        for solver, rs in sorted(groups.items()):
            rs = sorted(rs, key=lambda r: -r.tol)
            t = [r.time_s for r in rs]
            e = [max(value(r), 1e-17) for r in rs]
            ax.plot(t, e, marker="o", ms=4, color=_colour(solver), label=solver)
            for r, x, y in ((rs[0], t[0], e[0]), (rs[-1], t[-1], e[-1])) if len(rs) > 1 else ():
                ax.annotate(f"{r.tol:g}", (x, y), fontsize=6, alpha=0.7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("shifted geometric mean solve time [s] (10 ms shift)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle("LCP level: residual reached against time (labels: loosest and tightest tol)", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
