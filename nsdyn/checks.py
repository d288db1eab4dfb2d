"""Checks of values handed to nsdyn, shared by the modules that take them."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["file_path", "is_number", "machine_memory", "real_array"]


def real_array(value: Any, copy: bool = True) -> np.ndarray | None:
    """``value`` as a float array (any shape), or None if it holds anything but real numbers.

    Booleans and integers are converted; a string, an object, a complex number or a ragged
    sequence gives None, for the caller to name the parameter in its own error. With ``copy``
    False, a float array is returned as it is (not copied).
    """
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # a ragged sequence
        return None
    if array.dtype.kind not in "biuf":
        return None
    return array.astype(float, copy=copy)


def is_number(value: Any) -> bool:
    """True for an int or a float (numpy's included), False for a bool, a string, None, ..."""
    number = isinstance(value, (int, float, np.integer, np.floating))
    return number and not isinstance(value, (bool, np.bool_))


def machine_memory() -> int:
    """This machine's physical memory [bytes], 0 where the system does not say (not POSIX)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return 0


def file_path(value: Any, name: str = "path") -> Path:
    """``value`` as a :class:`~pathlib.Path`, for an output or input file named ``name``.

    Raises
    ------
    ParameterError
        If ``value`` is not a string or an ``os.PathLike`` (None, a number, an open file), or is
        the empty string.
    """
    from nsdyn.errors import ParameterError

    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)) or value == "":
        raise ParameterError(f"`{name}` must be a file path (a str or os.PathLike), got {value!r}")
    return Path(value)
