"""nsdyn: nonsmooth mechanical systems with Moreau time-stepping.

Build a scene with :class:`SceneBuilder`, integrate it with :func:`simulate`
(or a :class:`MoreauMidpoint` stepper), choose the contact solver by name
(:func:`nsdyn.solvers.get_solver`).
"""

from nsdyn.errors import (
    ModelError,
    NsdynError,
    ParameterError,
    SolverFailure,
    SolverNotFound,
    StepFailure,
    UnstableStep,
)
from nsdyn.forces import FunctionForce, FunctionLaw, GapLaw, RationalAttraction
from nsdyn.results import Stats, Trajectory
from nsdyn.scene import Contact, ContactKind, Scene, SceneBuilder
from nsdyn.signals import Constant, FunctionSignal, Signal, Sine, SquareWave
from nsdyn.stepping import DEFAULT_SOLVER, MoreauMidpoint, simulate

__version__ = "0.1.0"

__all__ = [
    "Constant",
    "Contact",
    "ContactKind",
    "DEFAULT_SOLVER",
    "FunctionForce",
    "FunctionLaw",
    "FunctionSignal",
    "GapLaw",
    "ModelError",
    "MoreauMidpoint",
    "NsdynError",
    "ParameterError",
    "RationalAttraction",
    "Scene",
    "SceneBuilder",
    "Signal",
    "Sine",
    "SolverFailure",
    "SolverNotFound",
    "SquareWave",
    "StepFailure",
    "Stats",
    "Trajectory",
    "UnstableStep",
    "simulate",
]
