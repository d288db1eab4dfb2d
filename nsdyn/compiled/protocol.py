"""The names of the kernel protocol: failure codes and the slots of the report vectors.

A generated kernel returns 0, or a :class:`Fail` code after writing the
details into its ``fail`` vector at the slots :class:`FailSlot`;
:meth:`nsdyn.compiled.Kernel.raise_failure` decodes them into the exception
the Python path raises. Its ``stats`` vector has the slots
:class:`nsdyn.contact_step.Slot`. The generator writes these names' values
into the source, and the decoder reads them back, from here alone.
"""

from __future__ import annotations

import enum

__all__ = ["Fail", "FailSlot", "fail_lines", "FAIL_SIZE"]


class Fail(enum.IntEnum):
    """Why a kernel stopped."""

    #: a velocity became NaN or infinite
    NONFINITE_VELOCITY = 1
    #: the contact problem of a step was not solved (slot STATUS: its :class:`~nsdyn.solvers.kernels.Code`)
    CONTACT = 2
    #: a given normal force was negative (slot WHICH: the contact, VALUE: the force [N])
    NEGATIVE_NORMAL_FORCE = 3
    #: a user force returned a vector of the wrong length (WHICH: the force, VALUE: the length)
    USER_SHAPE = 4
    #: a user force returned a NaN or an infinity (WHICH: the force, VALUE: the coordinate)
    USER_NONFINITE = 5
    #: a NaN or an infinity in a contact problem's data
    BAD_DATA = 6
    #: the two centres of a disk-disk gap coincide (its normal is undefined)
    COINCIDENT_CENTRES = 7


class FailSlot(enum.IntEnum):
    """Slots of the ``fail`` vector."""

    CODE = 0
    TIME = 1
    ACTIVE_SET = 2
    STATUS = 3
    WHICH = 4
    VALUE = 5
    TIME_MID = 6


#: Length of the ``fail`` vector.
FAIL_SIZE = 8


def fail_lines(kind: Fail, **slots: str) -> list[str]:
    """Source lines that report ``kind`` (slot names in lower case, values as source) and return."""
    parts = [f"fail[{int(FailSlot.CODE)}] = {float(int(kind))!r}"]
    for name, value in slots.items():
        parts.append(f"fail[{int(FailSlot[name.upper()])}] = {value}")
    return ["; ".join(parts), f"return {int(kind)}"]
