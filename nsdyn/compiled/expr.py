"""Printing sums of products as Python source.

A :class:`Term` is one product ``a_j x_j`` of a sum: the coefficient's value is
known when the kernel is generated (so a zero or a unit coefficient is part of
the kernel's structure), its code is a name; the variable is a name, or
``None`` where it is known to be zero. :func:`emit_linear` prints the sum left
to right with the zero terms removed and the unit coefficients folded, which
changes no bit of the result.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["Term", "emit_linear"]


class Term(NamedTuple):
    """One product of a sum: coefficient (value and code) times a variable (code or None)."""

    value: float
    code: str
    var: str | None

    @property
    def zero(self) -> bool:
        """True if the product is exactly zero."""
        return self.value == 0.0 or self.var is None

    def product(self) -> str:
        """Source of the product (a unit coefficient folded)."""
        if self.value == 1.0:
            return self.var
        if self.value == -1.0:
            return f"(-{self.var})"
        return f"({self.code} * {self.var})"


def emit_linear(terms: list[Term]) -> str | None:
    """Source of the sum of ``terms``, left to right; ``None`` if it is exactly zero."""
    out = None
    for t in terms:
        if t.zero:
            continue
        if out is None:
            out = t.product()
        elif t.value == 1.0:
            out = f"({out} + {t.var})"
        elif t.value == -1.0:
            out = f"({out} - {t.var})"
        else:
            out = f"({out} + {t.code} * {t.var})"
    return out
