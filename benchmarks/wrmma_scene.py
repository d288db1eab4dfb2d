"""The WRMMA scene for the benchmarks: ``models/wrmma.py``, loaded once.

:func:`wrmma` takes the model's keyword parameters (SI units; ``f_ratio`` is
``f / f_n``; see ``models/wrmma.py`` for every parameter and its unit).
"""

from __future__ import annotations

import functools
from pathlib import Path

import nsdyn
from nsdyn.modelfile import load_model

MODEL = Path(__file__).resolve().parents[1] / "models" / "wrmma.py"


@functools.lru_cache(maxsize=1)
def _model():
    return load_model(str(MODEL))


def wrmma(**parameters) -> nsdyn.Scene:
    """The WRMMA scene of ``models/wrmma.py`` with the given parameters."""
    return _model().build(**parameters)
