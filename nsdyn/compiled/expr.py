"""Printing sums of products as Python source, in a given evaluation order.

A :class:`Term` is one product ``a_j x_j`` of a sum: the coefficient's value is
known when the kernel is generated (so a zero or a unit coefficient is part of
the kernel's structure), its code is a name; the variable is a name, or
``None`` where it is known to be zero. :func:`emit` prints an evaluation tree
(:mod:`nsdyn.compiled.blas`) with the zero terms removed and the unit
coefficients folded, which changes no bit of the result:
``fma(0, x, e) = e``, ``fma(1, x, e) = e + x``, ``fma(a, x, 0) = a x``.
"""

from __future__ import annotations

import dataclasses

__all__ = ["Term", "emit", "emit_sum"]


@dataclasses.dataclass(frozen=True)
class Term:
    """One product of a sum: coefficient (value and code) times a variable (code or None)."""

    value: float
    code: str
    var: str | None

    @property
    def zero(self) -> bool:
        return self.value == 0.0 or self.var is None

    def product(self) -> str:
        if self.value == 1.0:
            return self.var
        if self.value == -1.0:
            return f"(-{self.var})"
        return f"({self.code} * {self.var})"


def emit(tree, terms: list[Term]) -> str | None:
    """Source of the sum described by ``tree``; ``None`` if it is exactly zero."""
    if tree is None:
        return None
    kind = tree[0]
    if kind == "p":
        t = terms[tree[1]]
        return None if t.zero else t.product()
    if kind == "add":
        a = emit(tree[1], terms)
        b = emit(tree[2], terms)
        if a is None:
            return b
        if b is None:
            return a
        return f"({a} + {b})"
    t = terms[tree[1]]
    rest = emit(tree[2], terms)
    if t.zero:
        return rest
    if rest is None:
        return t.product()
    if t.value == 1.0:
        return f"({rest} + {t.var})"
    if t.value == -1.0:
        return f"({rest} - {t.var})"
    return f"fma({t.code}, {t.var}, {rest})"


def emit_sum(tree, terms: list[Term], zero: str = "0.0") -> str:
    """Like :func:`emit`, with ``zero`` for an exactly zero sum."""
    out = emit(tree, terms)
    return zero if out is None else out
