"""Reader for the Siconos LCP ``.dat`` format.

A file holds one LCP(M, q) as whitespace-separated numbers, read in order:

1. ``n``;
2. ``storage rows cols`` (``storage`` 0 = dense, 1 = sparse-block);
3. dense: ``rows cols`` again, then ``rows*cols`` values in **column-major**
   order (the writer puts one column per text line);
   sparse-block (block CSR): ``nbblocks``, ``nbr nbc``, the ``nbr`` cumulative
   block-row sizes, the ``nbc`` cumulative block-column sizes,
   ``filled1 filled2``, the ``filled1`` row pointers, the ``filled2`` block-column
   indices, then for each block its number and its values in column-major order;
4. ``q``: ``n`` values.

Anything after ``q`` (a book reference, ``#`` comment lines) is free text and is
kept as :attr:`LCPFile.comment`; it must not start with a number (numbers left
over after ``q`` mean that the declared sizes and the data disagree). Before
that, a missing or malformed number is a :class:`~nsdyn.errors.FileFormatError`
that names the line and what was expected. The declared sizes are checked
against the numbers the file holds before any array is allocated, so a file
that declares ``n = 100000`` and holds three numbers is an error, not an
attempt to allocate 80 GB.

>>> from nsdyn.lcpfile import read_lcp
>>> lcp = read_lcp("lcp_deudeu.dat")        # doctest: +SKIP
>>> lcp.M.shape, lcp.q.shape                # doctest: +SKIP
((2, 2), (2,))
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np

from nsdyn.checks import machine_memory
from nsdyn.errors import FileFormatError

__all__ = ["LCPFile", "read_lcp", "parse_lcp"]

_TOKEN = re.compile(r"\S+")


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_dense_size(tk: _Tokens, n: int) -> None:
    """Refuse an ``n`` whose dense ``M`` would take more than half of this machine's memory."""
    need = 8 * n * n
    memory = machine_memory()
    if memory and need > memory // 2:
        raise FileFormatError(
            f"{tk.source}: n = {n} needs a dense {n} x {n} matrix of {need / 2**30:.1f} GiB, "
            f"more than half of this machine's {memory / 2**30:.1f} GiB"
        )


@dataclasses.dataclass(frozen=True, eq=False)
class LCPFile:
    """One LCP(M, q) read from a file.

    Attributes
    ----------
    M : ndarray, shape (n, n)
    q : ndarray, shape (n,)
    name : str
        The file's stem (``lcp_deudeu`` for ``lcp_deudeu.dat``).
    storage : int
        0 (dense) or 1 (sparse-block), as stored.
    comment : str
        The free text after ``q`` (empty if none).
    """

    M: np.ndarray
    q: np.ndarray
    name: str
    storage: int
    comment: str = ""

    @property
    def size(self) -> int:
        """Problem size ``n``."""
        return self.q.shape[0]


class _Tokens:
    """The file's tokens with their line numbers, read one expected item at a time."""

    def __init__(self, text: str, source: str):
        self.source = source
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            for m in _TOKEN.finditer(line):
                self.items.append((m.group(), lineno))
        self.pos = 0
        self.text = text
        # run[i]: how many tokens from i on are numbers, without a break (the numbers ahead)
        self.run = [0] * (len(self.items) + 1)
        for i in range(len(self.items) - 1, -1, -1):
            self.run[i] = self.run[i + 1] + 1 if _is_number(self.items[i][0]) else 0

    def _where(self) -> str:
        if self.pos < len(self.items):
            return f"line {self.items[self.pos][1]}"
        return f"line {self.items[-1][1] if self.items else 1} (end of file)"

    def error(self, expected: str, got: str | None = None) -> FileFormatError:
        got = (
            got
            if got is not None
            else (repr(self.items[self.pos][0]) if self.pos < len(self.items) else "the end of the file")
        )
        return FileFormatError(f"{self.source}, {self._where()}: expected {expected}, got {got}")

    def number(self, expected: str) -> float:
        if self.pos >= len(self.items):
            raise self.error(expected)
        tok = self.items[self.pos][0]
        try:
            value = float(tok)
        except ValueError:
            raise self.error(expected) from None
        if not np.isfinite(value):
            raise self.error(f"{expected} (a finite number)")
        self.pos += 1
        return value

    def integer(self, expected: str, low: int = 0, high: int | None = None) -> int:
        start = self.pos
        value = self.number(expected)
        if value != int(value) or value < low or (high is not None and value > high):
            self.pos = start
            bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise self.error(f"{expected} (an integer {bounds})")
        return int(value)

    def values(self, count: int, expected: str) -> np.ndarray:
        out = np.empty(count)
        for k in range(count):
            out[k] = self.number(f"{expected} (value {k + 1} of {count})")
        return out

    def expect(self, count: int, describe) -> None:
        """Check that ``count`` numbers follow before reading or allocating anything for them.

        ``describe(k)`` names the ``k``-th of them (from 0); a shortfall is
        reported at the first token that is not one of them.
        """
        have = self.run[self.pos]
        if have < count:
            self.pos += have
            raise self.error(describe(have))

    def rest(self) -> str:
        if self.pos >= len(self.items):
            return ""
        line = self.items[self.pos][1]
        return "\n".join(self.text.splitlines()[line - 1 :]).strip()


def parse_lcp(text: str, name: str = "<string>", source: str | None = None) -> LCPFile:
    """Parse the text of a Siconos LCP file.

    Parameters
    ----------
    text : str
        The file's content.
    name : str
        The problem's name.
    source : str, optional
        What to call the input in error messages (default ``name``).

    Returns
    -------
    LCPFile

    Raises
    ------
    FileFormatError
        If a number is missing or malformed before the end of ``q``, or the
        sizes are inconsistent; the message names the line and what was expected.
    """
    tk = _Tokens(text, source or name)
    n = tk.integer("the problem size n", low=1)
    storage = tk.integer("the matrix storage (0 = dense, 1 = sparse-block)", low=0, high=1)
    start = tk.pos
    rows = tk.integer("the number of rows of M", low=1)
    cols = tk.integer("the number of columns of M", low=1)
    if rows != n or cols != n:
        tk.pos = start
        raise tk.error(f"the size of a {n} x {n} matrix", got=f"{rows} x {cols}")
    if storage == 0:
        M = _dense(tk, n)
    else:
        M = _sparse_block(tk, n)
    q = tk.values(n, "an entry of q")
    left = tk.run[tk.pos]
    if left:
        raise tk.error(
            f"the end of the numbers after the {n} entries of q",
            got=f"{left} more number(s), from {tk.items[tk.pos][0]!r} (the declared sizes and the data "
            "disagree)",
        )
    return LCPFile(M=M, q=q, name=name, storage=storage, comment=tk.rest())


def _dense(tk: _Tokens, n: int) -> np.ndarray:
    start = tk.pos
    rows = tk.integer("the number of rows of M (dense block)", low=1)
    cols = tk.integer("the number of columns of M (dense block)", low=1)
    if rows != n or cols != n:
        tk.pos = start
        raise tk.error(f"{n} {n} (the dense block size)", got=f"{rows} {cols}")
    tk.expect(n * n + n, lambda k: _dense_item(k, n))
    values = tk.values(n * n, "an entry of M in column-major order")
    return values.reshape((n, n), order="F")


def _dense_item(k: int, n: int) -> str:
    if k < n * n:
        return f"an entry of M in column-major order (value {k + 1} of {n * n})"
    return f"an entry of q (value {k - n * n + 1} of {n})"


def _sparse_item(k: int, count: int, n: int) -> str:
    if k < count:
        return f"a block number or an entry of a block of M (number {k + 1} of {count})"
    return f"an entry of q (value {k - count + 1} of {n})"


def _sparse_block(tk: _Tokens, n: int) -> np.ndarray:
    nbblocks = tk.integer("the number of non-zero blocks", low=0)
    nbr = tk.integer("the number of block rows", low=1, high=n)
    nbc = tk.integer("the number of block columns", low=1, high=n)
    row_end = [tk.integer("a cumulative block-row size", low=1, high=n) for _ in range(nbr)]
    col_end = [tk.integer("a cumulative block-column size", low=1, high=n) for _ in range(nbc)]
    for what, ends in (("row", row_end), ("column", col_end)):
        if any(b <= a for a, b in zip(ends, ends[1:], strict=False)) or ends[-1] != n:
            raise tk.error(f"increasing cumulative block-{what} sizes ending at {n}", got=str(ends))
    filled1 = tk.integer("the length of the row-pointer array", low=1)
    filled2 = tk.integer("the number of stored blocks", low=0)
    if filled1 != nbr + 1 or filled2 != nbblocks:
        raise tk.error(f"{nbr + 1} {nbblocks} (row-pointer length, block count)", got=f"{filled1} {filled2}")
    row_ptr = [tk.integer("a block-row pointer", low=0, high=nbblocks) for _ in range(filled1)]
    if (
        row_ptr[0] != 0
        or row_ptr[-1] != nbblocks
        or any(b < a for a, b in zip(row_ptr, row_ptr[1:], strict=False))
    ):
        raise tk.error(f"non-decreasing row pointers from 0 to {nbblocks}", got=str(row_ptr))
    col_idx = [tk.integer("a block-column index", low=0, high=nbc - 1) for _ in range(filled2)]
    row_start = [0] + row_end[:-1]
    col_start = [0] + col_end[:-1]
    count = 0
    for bi in range(nbr):
        for k in range(row_ptr[bi], row_ptr[bi + 1]):
            bj = col_idx[k]
            count += 1 + (row_end[bi] - row_start[bi]) * (col_end[bj] - col_start[bj])
    tk.expect(count + n, lambda k: _sparse_item(k, count, n))
    _check_dense_size(tk, n)
    M = np.zeros((n, n))
    for bi in range(nbr):
        for k in range(row_ptr[bi], row_ptr[bi + 1]):
            tk.integer(f"the number of block {k}", low=0)
            bj = col_idx[k]
            r0, r1 = row_start[bi], row_end[bi]
            c0, c1 = col_start[bj], col_end[bj]
            vals = tk.values((r1 - r0) * (c1 - c0), f"an entry of block {k} in column-major order")
            M[r0:r1, c0:c1] = vals.reshape((r1 - r0, c1 - c0), order="F")
    return M


def read_lcp(path: str | os.PathLike[str]) -> LCPFile:
    """Read a Siconos LCP ``.dat`` file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    LCPFile
        ``M`` (n, n), ``q`` (n,), ``name`` (the file's stem).

    Raises
    ------
    FileFormatError
        If the file is malformed (see :func:`parse_lcp`) or cannot be read.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise FileFormatError(f"cannot read the LCP file {str(path)!r}: {exc.strerror}") from None
    return parse_lcp(text, name=path.stem, source=str(path))
