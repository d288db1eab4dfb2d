"""Subcommands of the ``nsdyn`` command line (one module each), and the options they share."""

from __future__ import annotations

import argparse

from nsdyn.backends import BACKENDS

#: The help of ``--backend`` (``nsdyn simulate``, ``nsdyn sweep``): what each value runs.
BACKEND_HELP = (
    "auto (default): the scene's compiled kernel when it supports the scene and the solver, "
    "else the reference stepper; python: the reference stepper; compiled: the compiled kernel "
    "(compiled once, then cached), an error where it cannot run the scene"
)


def add_backend_option(p: argparse.ArgumentParser) -> None:
    """``--backend {auto,python,compiled}`` (default auto), with :data:`BACKEND_HELP`."""
    p.add_argument("--backend", choices=BACKENDS, default="auto", help=BACKEND_HELP)
