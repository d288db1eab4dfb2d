"""The exceptions of nsdyn.

Every error nsdyn raises on purpose derives from :class:`NsdynError`, so a caller
can catch them all at once, or one kind at a time:

- :class:`ParameterError`: a value handed to nsdyn is out of its domain (it names
  the parameter and the value received).
- :class:`OutputError`: a result could not be written; it says why, and where
  the results were kept instead.
- :class:`UnstableStep`: a time step is beyond the stability limit of the
  explicit scheme for the scene's linear springs and dampers; it names
  :math:`\\omega \\Delta t` and the remedies.
- :class:`FileFormatError`: a data file (an LCP ``.dat`` file) is malformed; it
  names the file, the line and what was expected there.
- :class:`ModelError`: a scene or model file is inconsistent; all problems found
  are collected into one message.
- :class:`SolverNotFound`: a solver name is not registered or its backend is not
  installed; the message lists what is available.
- :class:`SolverFailure`: a contact solver did not solve a problem.
- :class:`StepFailure`: a time step could not be completed; it says when, with
  which active contacts, and what the solver reported.
"""

from __future__ import annotations

__all__ = [
    "NsdynError",
    "ParameterError",
    "FileFormatError",
    "OutputError",
    "UnstableStep",
    "ModelError",
    "SolverNotFound",
    "SolverFailure",
    "StepFailure",
]


class NsdynError(Exception):
    """Base class of every error raised by nsdyn."""


class ParameterError(NsdynError, ValueError):
    """A parameter value is outside its domain, of the wrong shape, or unknown."""


class UnstableStep(ParameterError):
    """The explicit step would blow up (``omega dt`` beyond the limit); raised before any step."""


class FileFormatError(ParameterError):
    """A data file is malformed (the message names the file, the line and what was expected)."""


class OutputError(NsdynError, OSError):
    """A result could not be written where asked.

    Attributes
    ----------
    rescued : pathlib.Path or None
        Where the results were written instead (None if nowhere).
    """

    def __init__(self, message: str, rescued: object = None):
        super().__init__(message)
        self.rescued = rescued

    def __str__(self) -> str:  # OSError would format its arguments as (errno, strerror)
        return str(self.args[0]) if self.args else ""


class ModelError(NsdynError, ValueError):
    """A scene or a model file is inconsistent.

    Parameters
    ----------
    problems : list of str
        Every problem found; they are joined into one message.
    """

    def __init__(self, problems: list[str] | str):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        if len(self.problems) == 1:
            msg = self.problems[0]
        else:
            msg = f"{len(self.problems)} problems in the model:\n" + "\n".join(
                f"  - {p}" for p in self.problems
            )
        super().__init__(msg)


class SolverNotFound(NsdynError, KeyError):
    """A solver name is not registered, or its optional backend is missing."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class SolverFailure(NsdynError, RuntimeError):
    """A contact solver returned without a solution.

    Attributes
    ----------
    result : object
        The solver's result object (status, iterations, residual), if any.
    """

    def __init__(self, message: str, result: object = None):
        super().__init__(message)
        self.result = result


class StepFailure(SolverFailure):
    """A time step failed.

    Attributes
    ----------
    t : float
        Start time of the failed step [s].
    active : tuple of str
        Names of the contacts that were active in the step.
    result : object
        What the contact solver returned.
    """

    def __init__(self, message: str, t: float, active: tuple[str, ...], result: object = None):
        super().__init__(message, result)
        self.t = t
        self.active = active

    def __reduce__(self):
        # pickled with its arguments (a worker process sends it to the parent): the default
        # calls the class with ``args`` alone, the message, which lacks ``t`` and ``active``
        return type(self), (self.args[0], self.t, self.active, self.result), self.__dict__

    @classmethod
    def non_finite_contact_data(cls, t: float, active: tuple[str, ...], hint: str = "") -> StepFailure:
        """The failure of a step whose contact problem holds a NaN or an infinity: a force or
        the state blew up before the contacts were solved (both paths raise this one, with the
        ``hint`` of :func:`nsdyn.stability.unchecked_forces`)."""
        return cls(
            f"non-finite velocity before the contact problem of the step at t = {t:.9g} s "
            f"(active contacts: {', '.join(active)}): a force or the state is not finite{hint}",
            t,
            tuple(active),
        )
