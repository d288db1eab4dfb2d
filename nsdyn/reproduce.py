"""The studies of Nagy et al. (ICRA 2010), as data, and how to reproduce them.

Each :class:`Study` says which model parameters are fixed, what is swept
(:class:`SweepSpec`) or which time history is recorded
(:class:`TimeHistorySpec`), and how the paper draws it (:class:`PlotSpec`).
:func:`reproduce` runs a list of studies -- all their branches through one
executor, so studies and branches run in parallel when it allows -- and writes
``DIR/ID.csv`` (the long-form table of :mod:`nsdyn.sweep`, or the time history),
``DIR/ID.png`` and ``DIR/ID.json`` (settings and measured run times). The up
and down branches of a grid combination are one task
(:func:`~nsdyn.sweep.run_branch_group`: each value's scene and kernel
parameters are built once for both), tasks are submitted costliest first,
and a study's CSV and PNG are written as soon as its tasks are done, while
the others run; the JSON files follow at the end, with the wall time.

Figures are drawn as the paper draws them: every recorded period of every
parameter value is a dot, so period-k responses and chaotic bands show as
several dots at one abscissa; the up and down branches are told apart by
marker and colour. Frequencies are ``f~ = f / f_n``, velocities in mm/s and
displacements in um.

``scale`` in (0, 1] runs a reduced version (fewer values and periods, coarser
steps) for tests and quick looks; ``scale = 1`` is the paper's numerics
(30 transient periods, 20 recorded, ``dt = T / 1000``).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nsdyn.errors import ParameterError
from nsdyn.floattext import write_rows
from nsdyn.modelfile import load_model
from nsdyn.periodic import run_periodic
from nsdyn.stepping import DEFAULT_SOLVER, MoreauMidpoint
from nsdyn.sweep import (
    Branch,
    SweepResult,
    SweepSettings,
    Task,
    check_kernel_cache,
    execute,
    make_branches,
    parse_values,
    run_branch_group,
)

__all__ = [
    "SweepSpec",
    "TimeHistorySpec",
    "Panel",
    "PlotSpec",
    "Study",
    "StudyOutcome",
    "STUDIES",
    "BEYOND",
    "IN_ALL",
    "study",
    "reproduce",
    "run_time_history",
    "count_distinct",
    "plot_sweep",
    "plot_time_history",
]

MODEL = "wrmma"
MM_PER_S = 1e3  # m/s -> mm/s
UM = 1e6  # m -> um
MT = 1e3  # T -> mT


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep study walks.

    Attributes
    ----------
    param : str
        The swept model parameter.
    values : tuple of float
        Its values (sorted; the branches walk them up and/or down).
    direction : {"up", "down", "both"}
    grid : tuple of (str, tuple)
        Further parameters, each combination swept separately.
    """

    param: str
    values: tuple[float, ...]
    direction: str = "both"
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()


@dataclasses.dataclass(frozen=True)
class TimeHistorySpec:
    """One recorded period after the transient, every step kept."""

    columns: tuple[str, ...] = ("t", "t_over_T", "x1", "u_x1", "x2", "u_x2", "gap", "magnet", "clamping")


@dataclasses.dataclass(frozen=True)
class Panel:
    """One axes of a figure: a column plotted in ``scale`` times its SI unit."""

    column: str
    label: str
    scale: float = 1.0


@dataclasses.dataclass(frozen=True)
class PlotSpec:
    """How a study is drawn.

    Attributes
    ----------
    x : str
        The column on the horizontal axis.
    x_label : str
    panels : tuple of Panel
        Stacked axes sharing x.
    x_scale : float
        Factor from the column's unit to the plotted one.
    series : str or None
        A grid parameter whose values get one colour each.
    series_label : str
        Format of a series' legend entry, given the value times ``series_scale``.
    series_scale : float
    """

    x: str
    x_label: str
    panels: tuple[Panel, ...]
    x_scale: float = 1.0
    series: str | None = None
    series_label: str = "{}"
    series_scale: float = 1.0
    legend: str = "best"  # a matplotlib location, or "outside" (to the right of the axes)


@dataclasses.dataclass(frozen=True)
class Study:
    """One figure of the paper: its set-up, what is run, how it is drawn.

    Attributes
    ----------
    id : str
        ``fig4b``, ``fig5``, ...
    title : str
    paper : str
        What the paper's figure shows (for the documentation).
    params : tuple of (str, value)
        Fixed parameters of the WRMMA model (SI units).
    sweep : SweepSpec or None
    time_history : TimeHistorySpec or None
    plot : PlotSpec
    transient_periods, record_periods, steps_per_period : int
        The numerics (the paper's: 30, 20, 1000).
    model : str
        The model file (bundled name or path).
    """

    id: str
    title: str
    paper: str
    params: tuple[tuple[str, Any], ...]
    plot: PlotSpec
    sweep: SweepSpec | None = None
    time_history: TimeHistorySpec | None = None
    transient_periods: int = 30
    record_periods: int = 20
    steps_per_period: int = 1000
    model: str = MODEL

    def __post_init__(self) -> None:
        if (self.sweep is None) == (self.time_history is None):
            raise ParameterError(f"study {self.id!r} needs exactly one of `sweep` and `time_history`")

    @property
    def n_values(self) -> int:
        """Values per branch (1 for a time history)."""
        return len(self.sweep.values) if self.sweep else 1

    def scaled(self, scale: float) -> Study:
        """A reduced version: about ``scale`` of the values and periods, ``scale`` of the steps.

        At least 3 values (the first and last kept), 1 transient and 2 recorded
        periods, and 200 steps per period.
        """
        if not isinstance(scale, (int, float)) or not 0 < scale <= 1:
            raise ParameterError(f"`scale` must be in (0, 1], got {scale!r}")
        if scale == 1:
            return self
        sweep = self.sweep
        if sweep is not None:
            n = len(sweep.values)
            keep = max(3, math.ceil(n * scale))
            if keep < n:
                idx = np.unique(np.round(np.linspace(0, n - 1, keep)).astype(int))
                sweep = dataclasses.replace(sweep, values=tuple(sweep.values[i] for i in idx))
        return dataclasses.replace(
            self,
            sweep=sweep,
            transient_periods=max(1, round(self.transient_periods * scale)),
            record_periods=max(2, round(self.record_periods * scale)),
            steps_per_period=max(200, round(self.steps_per_period * scale)),
        )

    def with_numerics(self, **numerics: int | None) -> Study:
        """A copy with some of transient_periods, record_periods, steps_per_period replaced."""
        unknown = set(numerics) - {"transient_periods", "record_periods", "steps_per_period"}
        if unknown:
            raise ParameterError(f"unknown numerics {sorted(unknown)}")
        return dataclasses.replace(self, **{k: v for k, v in numerics.items() if v is not None})

    def settings(self, solver: Any = DEFAULT_SOLVER, backend: str = "auto") -> SweepSettings:
        """The :class:`~nsdyn.sweep.SweepSettings` of this study."""
        return SweepSettings(
            self.transient_periods, self.record_periods, self.steps_per_period, solver, backend
        )

    def branches(
        self, solver: Any = DEFAULT_SOLVER, backend: str = "auto", check_values: bool = True
    ) -> list[Branch]:
        """The sweep branches of the study (empty for a time history).

        ``check_values`` as for :func:`~nsdyn.sweep.make_branches`: build the
        model at every value first (False: at the first value only).
        """
        if self.sweep is None:
            return []
        return make_branches(
            self.model,
            self.sweep.param,
            self.sweep.values,
            direction=self.sweep.direction,
            grid={k: list(v) for k, v in self.sweep.grid},
            fixed=dict(self.params),
            settings=self.settings(solver, backend),
            check_values=check_values,
        )


def _f_axis(label: str = r"$\tilde f = f / f_n$") -> str:
    return label


_V_ROBOT = Panel("v_robot", "robot velocity [mm/s]", MM_PER_S)
# untethered sweeps: 0.01 over 0.8-2, refined to 0.0025 over 0.9-1.6, where a coarse
# sweep showed the responses (near f_n with the body stuck, near sqrt(2) f_n when it slides)
_F_RANGE = parse_values("f_ratio", "0.8:2:0.01,0.9:1.6:0.0025")
_PHI = tuple(i * math.pi / 72 for i in range(145))  # 0 .. 2 pi in 2.5 degree steps

_UNCLAMPED = (("Fc", 0.0),)


def _fig9(letter: str, B: float, beta: float) -> Study:
    return Study(
        id=f"fig9{letter}",
        title=f"Robot velocity with clamping, phi = pi, B = {B * MT:g} mT, beta = {beta:g}",
        paper="Fig. 9: robot velocity against frequency with electrostatic clamping at phase pi.",
        params=(("B", B), ("beta", beta), ("Fc", 1e-4), ("phi", math.pi)),
        sweep=SweepSpec("f_ratio", tuple(_F_RANGE)),
        plot=PlotSpec("f_ratio", _f_axis(), (_V_ROBOT,)),
    )


#: The ten studies, by id.
STUDIES: dict[str, Study] = {
    s.id: s
    for s in (
        Study(
            id="fig4b",
            title="Tethered hammer velocity response for several fields",
            paper="Fig. 4b: maximal hammer velocity of the tethered device (body fixed) against "
            "frequency for fields from 1 to 5 mT; folds and hysteresis between up and down sweeps.",
            params=(("tethered", True),),
            sweep=SweepSpec(
                "f_ratio",
                tuple(parse_values("f_ratio", "0.8:1.3:0.0025")),
                grid=(("B", (1e-3, 1.42e-3, 2e-3, 3e-3, 5e-3)),),
            ),
            plot=PlotSpec(
                "f_ratio",
                _f_axis(),
                (Panel("v_hammer_max", "max hammer velocity [mm/s]", MM_PER_S),),
                series="B",
                series_label="B = {:g} mT",
                series_scale=MT,
                legend="outside",
            ),
        ),
        Study(
            id="fig5",
            title="Tethered maximal hammer displacement, B = 5 mT",
            paper="Fig. 5: maximal hammer displacement (as the gap) of the tethered device, up and down.",
            params=(("tethered", True), ("B", 5e-3)),
            sweep=SweepSpec("f_ratio", tuple(parse_values("f_ratio", "0.9:1.25:0.0025"))),
            plot=PlotSpec("f_ratio", _f_axis(), (Panel("gap_max", "max gap $g_{N2}$ [um]", UM),)),
        ),
        Study(
            id="fig6a",
            title="Untethered, unclamped robot velocity, B = 5 mT, beta = 10",
            paper="Fig. 6a: robot velocity without clamping against frequency (beta = 10).",
            params=(("B", 5e-3), ("beta", 10.0), *_UNCLAMPED),
            sweep=SweepSpec("f_ratio", tuple(_F_RANGE)),
            plot=PlotSpec("f_ratio", _f_axis(), (_V_ROBOT,)),
        ),
        Study(
            id="fig6b",
            title="Untethered, unclamped robot velocity, B = 5 mT, beta = 100",
            paper="Fig. 6b: robot velocity without clamping against frequency (beta = 100).",
            params=(("B", 5e-3), ("beta", 100.0), *_UNCLAMPED),
            sweep=SweepSpec("f_ratio", tuple(_F_RANGE)),
            plot=PlotSpec("f_ratio", _f_axis(), (_V_ROBOT,)),
        ),
        Study(
            id="fig7",
            title="Time history over one period, f~ = 1.06, B = 5 mT, beta = 100 (unclamped)",
            paper="Fig. 7: body velocity and gap over one period after the transient "
            "(the set-up of Fig. 6b).",
            params=(("B", 5e-3), ("beta", 100.0), *_UNCLAMPED, ("f_ratio", 1.06)),
            time_history=TimeHistorySpec(),
            plot=PlotSpec(
                "t_over_T",
                "$t / T$",
                (Panel("u_x1", "body velocity [mm/s]", MM_PER_S), Panel("gap", "gap $g_{N2}$ [um]", UM)),
            ),
        ),
        Study(
            id="fig8",
            title="Robot velocity against clamping phase, B = 2.5 mT, beta = 10",
            paper="Fig. 8: robot velocity against the clamping phase phi at f~ = 1.0, 1.1, 1.2.",
            params=(("B", 2.5e-3), ("beta", 10.0), ("Fc", 1e-4)),
            sweep=SweepSpec("phi", _PHI, grid=(("f_ratio", (1.0, 1.1, 1.2)),)),
            plot=PlotSpec(
                "phi",
                r"clamping phase $\varphi / \pi$",
                (_V_ROBOT,),
                x_scale=1 / math.pi,
                series="f_ratio",
                series_label="f~ = {:g}",
                legend="outside",
            ),
        ),
        _fig9("a", 2.5e-3, 10.0),
        _fig9("b", 5e-3, 10.0),
        _fig9("c", 5e-3, 100.0),
        _fig9("d", 2.5e-3, 100.0),
    )
}


_HAMMER_LOAD = (("B", 5e-3), ("beta", 10.0), *_UNCLAMPED)  # the paper's field and load (fig6a)

#: Studies beyond the paper: actuators with several hammers (``n_hammers`` of the model).
BEYOND: dict[str, Study] = {
    s.id: s
    for s in (
        Study(
            id="hammers",
            title="Robot velocity with 1, 2 and 4 hammers, B = 5 mT, beta = 10 (unclamped)",
            paper="Beyond the paper: the set-up of Fig. 6a with n identical hammers on the paper's "
            "side, driven in phase.",
            params=(*_HAMMER_LOAD, ("per_hammer_observables", False)),  # one table for every n
            sweep=SweepSpec(
                "f_ratio", tuple(parse_values("f_ratio", "0.8:2.5:0.02")), grid=(("n_hammers", (1, 2, 4)),)
            ),
            plot=PlotSpec(
                "f_ratio",
                _f_axis(),
                (_V_ROBOT, Panel("impacts", "impacts per period (all hammers)")),
                series="n_hammers",
                series_label="n = {:g}",
                legend="outside",
            ),
        ),
        Study(
            id="hammers_phase",
            title="Two opposite hammers against their drive phase, B = 5 mT, beta = 10 (unclamped)",
            paper="Beyond the paper: hammer 1 on the paper's side, hammer 2 on the other end of the "
            "body, hammer 2's magnet leading by the swept phase.",
            params=(*_HAMMER_LOAD, ("n_hammers", 2), ("side", (1, -1))),
            sweep=SweepSpec(
                "phase_step",
                tuple(i * math.pi / 18 for i in range(37)),
                grid=(("f_ratio", (1.0, 1.41, 1.73)),),
            ),
            plot=PlotSpec(
                "phase_step",
                r"phase of hammer 2's drive over hammer 1's $/ \pi$",
                (_V_ROBOT,),
                x_scale=1 / math.pi,
                series="f_ratio",
                series_label="f~ = {:g}",
                legend="outside",
            ),
        ),
    )
}

#: What ``nsdyn reproduce all`` runs: the paper's ten studies and the cheap ones beyond it.
#: ``hammers`` is left out: the first run of its four-hammer kernel compiles for minutes
#: (see docs/wrmma.md); ``nsdyn reproduce hammers`` runs it.
IN_ALL = (*STUDIES, "hammers_phase")


def study(study_id: str) -> Study:
    """The study called ``study_id`` (one of the paper's :data:`STUDIES` or of :data:`BEYOND`)."""
    found = STUDIES.get(study_id) or BEYOND.get(study_id)
    if found is None:
        known = ", ".join([*STUDIES, *BEYOND])
        raise ParameterError(f"unknown study {study_id!r}; studies are {known} (or 'all')")
    return found


# -- the time history (fig7) ---------------------------------------------------------------------


def run_time_history(
    model: str,
    params: dict[str, Any],
    settings: SweepSettings,
    on_progress: Callable[[int], Any] | None = None,
) -> dict[str, Any]:
    """Run the transient from rest, then record one period at every step.

    The transient goes through :func:`~nsdyn.periodic.run_periodic` (the
    compiled path when there is one); the recorded period, every state kept,
    through the same path (the compiled ``simulate`` or the Python stepper).

    Returns
    -------
    dict
        ``columns`` (dict of arrays: ``t`` [s] from 0 to T, ``t_over_T``, the
        coordinates [m] and velocities ``u_*`` [m/s], ``gap`` [m], ``magnet``
        and ``clamping`` on/off), ``elapsed`` [s], ``steps``, ``backend``.
    """
    scene = load_model(model).build(**params)
    period = scene.period
    start = time.perf_counter()
    pre = run_periodic(
        scene,
        steps_per_period=settings.steps_per_period,
        transient_periods=settings.transient_periods,
        record_periods=0,
        solver=settings.solver,
        backend=settings.backend,
    )
    # the transient lasts whole periods, so the recorded one starts again at phase 0
    dt = period / settings.steps_per_period
    if pre.settings.get("backend") == "compiled":
        # the scene's trajectory kernel (the Python stepper would compile the general contact
        # step of every solver, a minute in an empty cache, for one period)
        from nsdyn import compiled

        steps = settings.steps_per_period
        traj = compiled.simulate(
            scene, dt=dt, steps=steps, solver=settings.solver, q0=pre.q, u0=pre.u, stuck0=pre.stuck
        )
    else:
        stepper = MoreauMidpoint(scene, dt, solver=settings.solver)
        traj = stepper.run(settings.steps_per_period, 0.0, pre.q, pre.u, stuck0=pre.stuck)
    elapsed = time.perf_counter() - start
    cols: dict[str, np.ndarray] = {"t": traj.t, "t_over_T": traj.t / period}
    for name in scene.coordinates:
        cols[name] = traj.coordinate(name)
    for name in scene.coordinates:
        cols[f"u_{name}"] = traj.velocity(name)
    gap = scene.gaps["hammer"]
    cols["gap"] = traj.q @ gap.w0 + gap.b0
    for force in ("magnet", "clamping"):
        element = next((e for e in scene.forces if e.name == force), None)
        cols[force] = np.array(
            [0.0 if element is None else float(element.signal.value(t) != 0) for t in traj.t]
        )
    if on_progress is not None:
        on_progress(1)
    return {
        "columns": cols,
        "elapsed": elapsed,
        "steps": pre.stats.steps + traj.stats.steps,
        "backend": str(pre.settings.get("backend", settings.backend)),
    }


# -- drawing ----------------------------------------------------------------------------------------

# markers of area 5 pt^2 (a scatter's s=5), drawn as a line's markers: the same dots, but
# Agg stamps one rasterized marker instead of drawing a path per point
_UP = dict(marker="^", markersize=math.sqrt(5), alpha=0.8)
_DOWN = dict(marker="v", markersize=math.sqrt(5), alpha=0.8)
_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def _figure(study: Study, height: float):
    from matplotlib.figure import Figure

    n = len(study.plot.panels)
    width = 8.5 if study.plot.legend == "outside" else 7.0
    fig = Figure(figsize=(width, height * n), layout="constrained")
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(f"{study.id}: {study.title}", fontsize=10)
    return fig, axes


def plot_sweep(study: Study, result: SweepResult, path: str | Path) -> Path:
    """Draw a sweep study: every recorded point a dot, up and down told apart."""
    plot = study.plot
    fig, axes = _figure(study, 3.6)
    series = [None] if plot.series is None else list(dict(study.sweep.grid)[plot.series])
    for ax, panel in zip(axes, plot.panels, strict=True):
        for si, value in enumerate(series):
            grid = {} if value is None else {plot.series: value}
            for direction, style in (("up", _UP), ("down", _DOWN)):
                rows = result.select(direction, **grid)
                if not len(rows["period"]):
                    continue
                if value is None:
                    colour = _COLOURS[0] if direction == "up" else _COLOURS[1]
                    label = f"sweep {direction}"
                else:
                    colour = _COLOURS[si % len(_COLOURS)]
                    label = plot.series_label.format(value * plot.series_scale) + f", {direction}"
                face = colour if direction == "up" else "none"
                ax.plot(
                    rows[plot.x] * plot.x_scale,
                    rows[panel.column] * panel.scale,
                    linestyle="none",
                    label=label,
                    color=colour,
                    markerfacecolor=face,
                    markeredgecolor=colour,
                    markeredgewidth=0.6,
                    **style,
                )
        ax.set_ylabel(panel.label)
        ax.grid(True, lw=0.3, alpha=0.5)
        if plot.legend == "outside":
            ax.legend(fontsize=7, markerscale=2, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        else:
            ax.legend(fontsize=7, markerscale=2, ncol=2 if len(series) > 1 else 1, loc=plot.legend)
    axes[-1].set_xlabel(plot.x_label)
    path = Path(path)
    fig.savefig(path, dpi=150)
    return path


def plot_time_history(study: Study, columns: dict[str, np.ndarray], path: str | Path) -> Path:
    """Draw a time history over one period, with the magnet-on interval shaded."""
    plot = study.plot
    fig, axes = _figure(study, 2.6)
    x = columns[plot.x] * plot.x_scale
    for ax, panel in zip(axes, plot.panels, strict=True):
        ax.plot(x, columns[panel.column] * panel.scale, lw=1.2, color="k")
        on = columns["magnet"] > 0
        ax.fill_between(x, 0, 1, where=on, transform=ax.get_xaxis_transform(), color="tab:orange",
                        alpha=0.15, lw=0, label="magnet on")  # fmt: skip
        if np.any(columns["clamping"] > 0):
            ax.fill_between(x, 0, 1, where=columns["clamping"] > 0, transform=ax.get_xaxis_transform(),
                            color="tab:blue", alpha=0.1, lw=0, label="clamping on")  # fmt: skip
        ax.set_ylabel(panel.label)
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0].legend(fontsize=7, loc=plot.legend)
    axes[-1].set_xlabel(plot.x_label)
    axes[-1].set_xlim(0, 1)
    path = Path(path)
    fig.savefig(path, dpi=150)
    return path


# -- summaries --------------------------------------------------------------------------------------


def count_distinct(samples: Sequence[float], tol: float) -> int:
    """Number of distinct values among ``samples``, values closer than ``tol`` counted once.

    A period-k response gives k; a chaotic band gives (nearly) as many as there are samples.
    """
    x = np.sort(np.asarray(samples, dtype=float))
    if x.size == 0:
        return 0
    return int(1 + np.count_nonzero(np.diff(x) > tol))


# -- running studies -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class StudyOutcome:
    """What reproducing a study wrote and how long it took.

    Attributes
    ----------
    study : Study
        As run (after ``scale`` and overrides).
    csv, png, json : Path
    compute_seconds : float
        Sum of the run times of its branches (or of the time history) [s]:
        what it costs on one core.
    steps : int
        Time steps taken.
    backend : str
    """

    study: Study
    csv: Path
    png: Path
    json: Path
    compute_seconds: float
    steps: int
    backend: str


def _write_columns(path: Path, columns: dict[str, np.ndarray]) -> Path:
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerow(list(columns))
        write_rows(fh, np.column_stack([np.asarray(v, dtype=float) for v in columns.values()]))
    return path


def reproduce(
    ids: Sequence[str],
    out_dir: str | Path = "results",
    *,
    scale: float = 1.0,
    transient_periods: int | None = None,
    record_periods: int | None = None,
    steps_per_period: int | None = None,
    solver: Any = DEFAULT_SOLVER,
    backend: str = "auto",
    executor: Any = None,
    checkpoint_dir: str | Path | None = None,
    progress: bool = False,
) -> list[StudyOutcome]:
    """Run studies and write ``ID.csv``, ``ID.png`` and ``ID.json`` for each into ``out_dir``.

    Parameters
    ----------
    ids : sequence of str
        Study ids, or ``["all"]`` (:data:`IN_ALL`).
    out_dir : path
    scale : float in (0, 1]
        Reduced runs (see :meth:`Study.scaled`); 1 is the paper's numerics.
    transient_periods, record_periods, steps_per_period : int, optional
        Override the numerics (after ``scale``).
    solver, backend :
        As for :func:`~nsdyn.periodic.run_periodic`.
    executor :
        As for :func:`nsdyn.sweep.sweep`; all branches of all studies go through it.
    checkpoint_dir : path, optional
        Keep each branch's continuation state there, and resume from it.
    progress : bool
        Show a progress bar.
    """
    ids = list(ids)
    if ids == ["all"]:
        ids = list(IN_ALL)
    if not ids:
        raise ParameterError("give at least one study id, or 'all'")
    numerics = dict(
        transient_periods=transient_periods, record_periods=record_periods, steps_per_period=steps_per_period
    )
    studies = [study(i).scaled(scale).with_numerics(**numerics) for i in dict.fromkeys(ids)]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = None if checkpoint_dir is None else str(Path(checkpoint_dir).resolve())
    tasks: list[Task] = []
    owner: list[tuple[int, int]] = []  # per task: (study index, position among the study's tasks)
    shapes: list[tuple] = []  # per task: a guess at its kernel's structure (see _submission_order)
    for k, s in enumerate(studies):
        if s.sweep is not None:
            # one task per grid combination: its up and down branches walk the same values,
            # so each value's scene and kernel parameters are built once for both
            # the studies' values are fixed (tests/test_reproduce.py builds them all), so
            # the model is built at the first value of each combination only, here
            branches = s.branches(solver, backend, check_values=False)
            groups = [tuple(g) for _, g in itertools.groupby(branches, lambda b: b.grid)]
            for j, group in enumerate(groups):
                n = sum(len(b.values) for b in group)
                label = " + ".join(b.label for b in group)
                cost = _branch_cost(n, s, len(group))
                tasks.append(Task(run_branch_group, (group, ckpt), weight=n, label=label, cost=cost))
                owner.append((k, j))
                first = group[0]
                shapes.append(_shape({**dict(first.fixed), first.param: first.values[0]}))
        else:
            settings = s.settings(solver, backend)
            task = Task(run_time_history, (s.model, dict(s.params), settings), weight=1, label=s.id,
                        cost=_time_history_cost(s))  # fmt: skip
            tasks.append(task)
            owner.append((k, 0))
            shapes.append(_shape(dict(s.params)))
    parts: list[list[Any]] = [[None] * sum(1 for o in owner if o[0] == k) for k in range(len(studies))]
    missing = [len(p) for p in parts]
    written: dict[int, tuple[Path, Path, dict[str, Any]]] = {}

    def collect(i: int, result: Any) -> None:
        # a study's CSV and PNG are written as soon as its last task is in, while the
        # executor's workers run the other studies
        k, j = owner[i]
        parts[k][j] = result
        missing[k] -= 1
        if missing[k] == 0:
            written[k] = _write_outputs(studies[k], parts[k], out)

    check_kernel_cache([backend])  # before the workers start: they inherit its fallback
    start = time.perf_counter()
    order = _submission_order(tasks, shapes)
    execute(tasks, executor=executor, progress=progress, desc="reproduce", on_result=collect, order=order)
    wall = time.perf_counter() - start
    outcomes = []
    for k, s in enumerate(studies):
        if k not in written:  # a study without tasks (cannot happen for the ten studies)
            written[k] = _write_outputs(s, parts[k], out)
        outcomes.append(_write_meta(s, written[k], out, wall, scale, s.settings(solver, backend)))
    return outcomes


#: Rough costs for scheduling [s]: a compiled step, a Python step (untethered WRMMA), and
#: the Python work of each sweep value (building the scene and its kernel parameters,
#: shared by the branches of a group).
_STEP_COMPILED = 2.5e-8
_STEP_PYTHON = 3e-4
_PER_VALUE = 4e-4


def _branch_cost(n_values: int, s: Study, n_branches: int = 1) -> float:
    steps = (s.transient_periods + s.record_periods) * s.steps_per_period
    return n_values * (_PER_VALUE / n_branches + steps * _STEP_COMPILED)


def _shape(params: dict[str, Any]) -> tuple:
    """A guess at the structure of the kernel the model gets for ``params``.

    The generated code depends on which values are zero (and on the booleans),
    not on the others: ``Fc = 0`` leaves out the clamping, ``phi = 0`` the phase
    of its signal, ``tethered`` the body. Only the order of the tasks uses it.
    """
    return tuple(sorted((k, v if isinstance(v, bool) else v == 0) for k, v in params.items()))


def _submission_order(tasks: list[Task], shapes: list[tuple]) -> list[int]:
    """The order to submit the tasks in: what matters with empty caches, costliest first otherwise.

    With empty caches, the first call of each kernel compiles it (1 s for the
    tethered one, 4-5 s for an untethered one, 13 s for the first untethered
    one, which compiles the runtime they all call), and a worker that needs a
    kernel another one is compiling waits for it (:mod:`nsdyn.compiled`). So:
    the costliest task first; the tethered tasks next, which the second worker
    runs meanwhile; then the first task of each other structure (that of the
    first task's structure first, so that both workers generate the same
    sources), so that the workers compile different kernels at the same time;
    then the rest, costliest first. With warm caches only the end of the order
    matters, and it ends with the shortest tasks.
    """
    by_cost = sorted(range(len(tasks)), key=lambda i: -tasks[i].priority)
    if not by_cost:
        return by_cost
    lead = by_cost[0]
    tethered = dict(shapes[lead]).get("tethered", False)
    early = [i for i in by_cost[1:] if dict(shapes[i]).get("tethered", False) and not tethered]
    rest = [i for i in by_cost[1:] if i not in set(early)]
    firsts: dict[tuple, int] = {}
    for i in rest:
        firsts.setdefault(shapes[i], i)
    heads = sorted(firsts.values(), key=lambda i: (shapes[i] != shapes[lead], rest.index(i)))
    return [lead, *early, *heads, *(i for i in rest if i not in set(heads))]


def _time_history_cost(s: Study) -> float:
    return s.transient_periods * s.steps_per_period * _STEP_COMPILED + s.steps_per_period * _STEP_PYTHON


def _write_outputs(s: Study, results: list[Any], out: Path) -> tuple[Path, Path, dict[str, Any]]:
    """Write a study's CSV and PNG; returns their paths and the measured part of its JSON."""
    csv_path, png_path = out / f"{s.id}.csv", out / f"{s.id}.png"
    meta: dict[str, Any] = {}
    if s.sweep is not None:
        results = [r for group in results for r in group]  # the study's branches, in order
        result = SweepResult.from_branches(results)
        result.to_csv(csv_path)
        plot_sweep(s, result, png_path)
        meta["compute_seconds"] = result.elapsed
        meta["steps"] = sum(r.stats.steps for r in results)
        meta["backend"] = "+".join(sorted({r.backend for r in results}))
        meta["branches"] = [
            {
                "label": r.branch.label,
                "direction": r.branch.direction.value,
                "grid": dict(r.branch.grid),
                "values": len(r.branch.values),
                "seconds": float(r.elapsed.sum()),
                "resumed": r.resumed,
                "steps": r.stats.steps,
            }
            for r in results
        ]
    else:
        (th,) = results
        _write_columns(csv_path, th["columns"])
        plot_time_history(s, th["columns"], png_path)
        meta.update(compute_seconds=th["elapsed"], steps=th["steps"], backend=th["backend"])
    return csv_path, png_path, meta


def _write_meta(
    s: Study,
    written: tuple[Path, Path, dict[str, Any]],
    out: Path,
    wall: float,
    scale: float,
    settings: SweepSettings,
) -> StudyOutcome:
    """Write a study's JSON (settings, measured times) once the wall time of the run is known."""
    csv_path, png_path, measured = written
    json_path = out / f"{s.id}.json"
    meta: dict[str, Any] = {
        "id": s.id,
        "title": s.title,
        "model": s.model,
        "params": {k: v for k, v in s.params},
        "scale": scale,
        "settings": settings.to_dict(),
        "wall_seconds_all_studies": wall,
    }
    if s.sweep is not None:
        meta["sweep"] = {"param": s.sweep.param, "values": len(s.sweep.values), "grid": dict(s.sweep.grid)}
        meta["branches"] = measured["branches"]
    compute, steps, backend = measured["compute_seconds"], measured["steps"], measured["backend"]
    meta.update(compute_seconds=compute, steps=steps, backend=backend)
    json_path.write_text(json.dumps(meta, indent=1, default=str))
    return StudyOutcome(s, csv_path, png_path, json_path, compute, steps, backend)
