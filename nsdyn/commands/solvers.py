"""``nsdyn solvers``: list the registered contact solvers.

    nsdyn solvers [--json]

The table has one row per registered solver (built in or added through the
``nsdyn.solvers`` entry-point group): its name, whether its backend is
installed, what it needs, and the first line of its description. ``--json``
prints a JSON list of objects with the keys ``name``, ``available``,
``requires`` and ``description``.
"""

from __future__ import annotations

import argparse
import json

from nsdyn import solvers


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``solvers`` subcommand."""
    p = sub.add_parser("solvers", help="list the contact solvers and whether they are available")
    p.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    return p


def solver_table() -> list[dict[str, object]]:
    """One dictionary per registered solver: ``name``, ``available``, ``requires``, ``description``."""
    rows = []
    for name in solvers.registered():
        cls = solvers.solver_class(name)
        doc = (cls.__doc__ or "").strip().splitlines()
        rows.append(
            {
                "name": name,
                "available": bool(cls.available()),
                "requires": cls.requires or "",
                "description": doc[0] if doc else "",
            }
        )
    return rows


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn solvers``."""
    rows = solver_table()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    headers = ("name", "available", "requires", "description")
    cells = [[r["name"], "yes" if r["available"] else "no", r["requires"], r["description"]] for r in rows]
    widths = [max(len(h), *(len(str(c[i])) for c in cells)) for i, h in enumerate(headers[:-1])]
    line = "  ".join(h.ljust(w) for h, w in zip(headers[:-1], widths, strict=True)) + "  " + headers[-1]
    print(line)
    print("-" * len(line))
    for c in cells:
        print("  ".join(str(v).ljust(w) for v, w in zip(c[:-1], widths, strict=True)) + "  " + c[-1])
    return 0
