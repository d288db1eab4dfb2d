"""Subcommands of the ``nsdyn`` command line (one module each)."""
