"""The text of many floats at once, exactly as :func:`repr` writes each.

The tables of a sweep or a study hold 10^5 to 10^6 doubles, and Python's
``repr`` of a double with 17 significant digits costs about half a
microsecond: writing a table cost a sweep of fast values more than a tenth of
its time. :func:`reprs` gives the same strings, character for character, from
compiled code: the shortest decimal that reads back as the same double (the
one nearest the double where several are as short), found with the Ryu
algorithm (Ulf Adams, "Ryu: fast float-to-string conversion", PLDI 2018),
then laid out as Python lays out ``repr`` (fixed notation for decimal
exponents from -4 to 15, else ``d.ddde+XX``; ``nan``, ``inf``, ``-0.0``).
"""

from __future__ import annotations

import numpy as np

from nsdyn.numba_cache import cached_njit

__all__ = ["CHUNK_ROWS", "reprs", "row_texts", "write_rows", "write_table"]

_U = np.uint64
_M32 = _U(0xFFFFFFFF)
_POW5_BITCOUNT = 125
_POW5_INV_BITCOUNT = 125


def _tables() -> tuple[np.ndarray, np.ndarray]:
    """Ryu's tables of 5^i (top 125 bits) and of 2^k / 5^i (rounded up), as (low, high) 64-bit words."""
    mask = (1 << 64) - 1
    split = np.empty((326, 2), dtype=np.uint64)
    for i in range(326):
        p = 5**i
        shift = p.bit_length() - _POW5_BITCOUNT
        v = p >> shift if shift >= 0 else p << -shift
        split[i] = (v & mask, v >> 64)
    inv = np.empty((342, 2), dtype=np.uint64)
    for i in range(342):
        p = 5**i
        v = (1 << (p.bit_length() - 1 + _POW5_INV_BITCOUNT)) // p + 1
        inv[i] = (v & mask, v >> 64)
    return split, inv


_POW5_SPLIT, _POW5_INV_SPLIT = _tables()


@cached_njit(nogil=True)
def _mul_shift(m, lo, hi, j):
    """``(m * (hi 2^64 + lo)) >> j`` for ``m < 2^55`` and ``64 < j < 128`` (unsigned 64-bit words)."""
    # the high word of m * lo
    a_lo, a_hi = m & _M32, m >> _U(32)
    b_lo, b_hi = lo & _M32, lo >> _U(32)
    mid = a_hi * b_lo + ((a_lo * b_lo) >> _U(32))
    mid2 = a_lo * b_hi + (mid & _M32)
    p0_hi = a_hi * b_hi + (mid >> _U(32)) + (mid2 >> _U(32))
    # m * hi, both words
    b_lo, b_hi = hi & _M32, hi >> _U(32)
    low = a_lo * b_lo
    mid = a_hi * b_lo + (low >> _U(32))
    mid2 = a_lo * b_hi + (mid & _M32)
    p2_hi = a_hi * b_hi + (mid >> _U(32)) + (mid2 >> _U(32))
    p2_lo = (mid2 << _U(32)) | (low & _M32)
    # (p2 + p0_hi) >> j
    s_lo = p2_lo + p0_hi
    s_hi = p2_hi + (_U(1) if s_lo < p0_hi else _U(0))
    d = _U(j - 64)
    return (s_lo >> d) | (s_hi << (_U(64) - d))


@cached_njit(nogil=True)
def _pow5_factor(v):
    n = 0
    while v % _U(5) == _U(0):
        v = v // _U(5)
        n += 1
    return n


@cached_njit(nogil=True)
def _drop_digit(vr, vp, vm, last, vr_zeros):
    """Ryu's general case: the last digit of the candidate and of the interval's ends removed,
    with the removed digit and whether every digit removed before it was zero."""
    vr_zeros = vr_zeros and last == _U(0)
    return vr // _U(10), vp // _U(10), vm // _U(10), vr % _U(10), vr_zeros


@cached_njit(nogil=True)
def _shortest(bits):
    """Ryu's shortest decimal ``(digits, exponent)`` of a finite double > 0 given by its bits."""
    mantissa = bits & _U((1 << 52) - 1)
    exponent = np.int64((bits >> _U(52)) & _U(0x7FF))
    if exponent == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = mantissa
    else:
        e2 = exponent - 1023 - 52 - 2
        m2 = mantissa | _U(1 << 52)
    accept = (m2 & _U(1)) == _U(0)
    mv = _U(4) * m2
    mm_shift = _U(1) if (mantissa != _U(0) or exponent <= 1) else _U(0)
    vm_zeros = False
    vr_zeros = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = _POW5_INV_BITCOUNT + ((q * 1217359) >> 19) + 1 - 1
        i = -e2 + q + k
        lo, hi = _POW5_INV_SPLIT[q, 0], _POW5_INV_SPLIT[q, 1]
        vr = _mul_shift(mv, lo, hi, i)
        vp = _mul_shift(mv + _U(2), lo, hi, i)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, i)
        if q <= 21:
            if mv % _U(5) == _U(0):
                vr_zeros = _pow5_factor(mv) >= q
            elif accept:
                vm_zeros = _pow5_factor(mv - _U(1) - mm_shift) >= q
            elif _pow5_factor(mv + _U(2)) >= q:
                vp -= _U(1)
    else:
        q = ((-e2 * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = ((i * 1217359) >> 19) + 1 - _POW5_BITCOUNT
        j = q - k
        lo, hi = _POW5_SPLIT[i, 0], _POW5_SPLIT[i, 1]
        vr = _mul_shift(mv, lo, hi, j)
        vp = _mul_shift(mv + _U(2), lo, hi, j)
        vm = _mul_shift(mv - _U(1) - mm_shift, lo, hi, j)
        if q <= 1:
            vr_zeros = True
            if accept:
                vm_zeros = mm_shift == _U(1)
            else:
                vp -= _U(1)
        elif q < 63:
            vr_zeros = (mv & ((_U(1) << _U(q)) - _U(1))) == _U(0)
    removed = 0
    last = _U(0)
    if vm_zeros or vr_zeros:
        while vp // _U(10) > vm // _U(10):
            vm_zeros = vm_zeros and vm % _U(10) == _U(0)
            vr, vp, vm, last, vr_zeros = _drop_digit(vr, vp, vm, last, vr_zeros)
            removed += 1
        while vm_zeros and vm % _U(10) == _U(0):
            vr, vp, vm, last, vr_zeros = _drop_digit(vr, vp, vm, last, vr_zeros)
            removed += 1
        if vr_zeros and last == _U(5) and vr % _U(2) == _U(0):
            last = _U(4)  # round half to even
        up = (vr == vm and (not accept or not vm_zeros)) or last >= _U(5)
    else:
        up = False
        while vp // _U(10) > vm // _U(10):
            up = vr % _U(10) >= _U(5)
            vr //= _U(10)
            vp //= _U(10)
            vm //= _U(10)
            removed += 1
        up = vr == vm or up
    out = vr + (_U(1) if up else _U(0))
    return out, e10 + removed


@cached_njit(nogil=True)
def _put_digits(buf, n, digits, first, last):
    """``digits[first]`` down to ``digits[last]`` (the most significant first: ``digits`` holds
    them from the least) into ``buf`` at ``n``; returns the new end."""
    for k in range(first, last - 1, -1):
        buf[n] = digits[k]
        n += 1
    return n


@cached_njit(nogil=True)
def _put_float(buf, n, x, bits, digits):
    """The repr of ``x`` (``bits``: its bits) into ``buf`` at ``n``; returns the new end
    (``digits``: room for 20 digits)."""
    if x != x:
        buf[n] = 110  # "nan"
        buf[n + 1] = 97
        buf[n + 2] = 110
        return n + 3
    if bits >> _U(63):
        buf[n] = 45  # "-"
        n += 1
        x = -x
        bits = bits & _U((1 << 63) - 1)
    if x == 0.0:
        buf[n] = 48  # "0.0"
        buf[n + 1] = 46
        buf[n + 2] = 48
        return n + 3
    if x == np.inf:
        buf[n] = 105  # "inf"
        buf[n + 1] = 110
        buf[n + 2] = 102
        return n + 3
    d, e = _shortest(bits)
    while d % _U(10) == _U(0):
        d //= _U(10)
        e += 1
    nd = 0
    while d:
        digits[nd] = 48 + np.uint8(d % _U(10))
        d //= _U(10)
        nd += 1
    # digits[nd - 1] is the first; the value is 0.d1d2... * 10^point
    point = nd + e
    if -4 < point <= 16:
        if point <= 0:
            buf[n] = 48
            buf[n + 1] = 46
            n += 2
            for _ in range(-point):
                buf[n] = 48
                n += 1
            n = _put_digits(buf, n, digits, nd - 1, 0)
        elif point >= nd:
            n = _put_digits(buf, n, digits, nd - 1, 0)
            for _ in range(point - nd):
                buf[n] = 48
                n += 1
            buf[n] = 46
            buf[n + 1] = 48
            n += 2
        else:  # the point inside the digits
            n = _put_digits(buf, n, digits, nd - 1, nd - point)
            buf[n] = 46
            n = _put_digits(buf, n + 1, digits, nd - point - 1, 0)
    else:
        n = _put_digits(buf, n, digits, nd - 1, nd - 1)
        if nd > 1:
            buf[n] = 46
            n = _put_digits(buf, n + 1, digits, nd - 2, 0)
        x10 = point - 1
        buf[n] = 101  # "e"
        buf[n + 1] = 45 if x10 < 0 else 43
        n += 2
        x10 = abs(x10)
        if x10 >= 100:
            buf[n] = 48 + x10 // 100
            n += 1
        buf[n] = 48 + (x10 // 10) % 10
        buf[n + 1] = 48 + x10 % 10
        n += 2
    return n


@cached_njit(nogil=True)
def _write(values, words, buf, ncols):
    """The reprs of ``values`` (``words``: their bits) into ``buf`` as CSV rows of ``ncols`` cells
    (cells joined by ``,``, each row ended by ``\\r\\n``); returns the length used."""
    digits = np.empty(20, dtype=np.uint8)
    n = 0
    for idx in range(values.size):
        if idx:  # the end of the cell before
            if idx % ncols:
                buf[n] = 44
                n += 1
            else:
                buf[n] = 13
                buf[n + 1] = 10
                n += 2
        n = _put_float(buf, n, values[idx], words[idx], digits)
    if values.size:
        buf[n] = 13
        buf[n + 1] = 10
        n += 2
    return n


@cached_njit(nogil=True)
def _put_int(buf, n, value, digits):
    """``str`` of the integer ``value`` into ``buf`` at ``n``; returns the new end."""
    if value < 0:
        buf[n] = 45  # "-"
        n += 1
        m = _U(-(value + 1)) + _U(1)  # (the most negative int64 too)
    else:
        m = _U(value)
    nd = 0
    while True:
        digits[nd] = 48 + np.uint8(m % _U(10))
        m //= _U(10)
        nd += 1
        if m == _U(0):
            break
    return _put_digits(buf, n, digits, nd - 1, 0)


@cached_njit(nogil=True)
def _write_table(kinds, F, W, I, text, offsets, buf):
    """Rows of cells into ``buf`` (cells joined by ``,``, rows ended by ``\\r\\n``); returns
    the length used. Cell ``j`` of row ``i`` is, by ``kinds[j]``: 0, the repr of ``F[i, j]``
    (``W``: its bits); 1, the integer ``I[i, j]``; 2, text number ``I[i, j]``, the bytes
    ``text[offsets[c]:offsets[c + 1]]``."""
    digits = np.empty(20, dtype=np.uint8)
    n = 0
    for i in range(F.shape[0]):
        for j in range(kinds.size):
            if j:
                buf[n] = 44
                n += 1
            kind = kinds[j]
            if kind == 0:
                n = _put_float(buf, n, F[i, j], W[i, j], digits)
            elif kind == 1:
                n = _put_int(buf, n, I[i, j], digits)
            else:
                c = I[i, j]
                for b in range(offsets[c], offsets[c + 1]):
                    buf[n] = text[b]
                    n += 1
        buf[n] = 13
        buf[n + 1] = 10
        n += 2
    return n


#: The most bytes a value takes: "-2.2250738585072014e-308" and "\\r\\n".
_WIDTH = 26


def _text(flat: np.ndarray, ncols: int) -> str:
    buf = np.empty(_WIDTH * flat.size, dtype=np.uint8)
    n = _write(flat, flat.view(np.uint64), buf, ncols)
    return buf[:n].tobytes().decode("ascii")


def reprs(values) -> list[str]:
    """``[repr(v) for v in values]`` for an array of doubles, from compiled code.

    Parameters
    ----------
    values : array_like of float, any shape
        Flattened in C order.

    Returns
    -------
    list of str
        The same strings as ``repr`` of each value as a Python float.
    """
    flat = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    return row_texts(flat.reshape(-1, 1))


def row_texts(data) -> list[str]:
    """The CSV text of each row of ``data``: ``repr`` of its values joined by ``,``.

    Parameters
    ----------
    data : array_like of float, shape (rows, columns), columns >= 1

    Returns
    -------
    list of str
        One string per row, as :class:`csv.writer` writes the row's cells (without the
        line ending).
    """
    data = np.ascontiguousarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] < 1:
        raise ValueError(f"row_texts: `data` must have shape (rows, columns >= 1), got {data.shape}")
    if data.shape[0] == 0:
        return []
    return _text(data.reshape(-1), data.shape[1])[:-2].split("\r\n")


#: Rows formatted at once by :func:`write_rows` (a buffer of about 26 bytes a value).
CHUNK_ROWS = 1 << 14


def write_rows(fh, data) -> None:
    """Write the rows of ``data`` to the text file ``fh`` as :class:`csv.writer` writes rows of
    ``repr`` of each value (cells joined by ``,``, rows ended by ``\\r\\n``).

    Parameters
    ----------
    fh : text file
    data : array_like of float, shape (rows, columns)
    """
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2:
        raise ValueError(f"write_rows: `data` must be 2-D, got shape {data.shape}")
    if data.shape[1] == 0:
        fh.write("\r\n" * data.shape[0])  # (csv.writer's empty rows)
        return
    for start in range(0, data.shape[0], CHUNK_ROWS):
        block = np.ascontiguousarray(data[start : start + CHUNK_ROWS]).reshape(-1)
        fh.write(_text(block, data.shape[1]))



def write_table(fh, columns: list) -> None:
    """Write the rows made of ``columns`` to the text file ``fh`` as :class:`csv.writer` writes
    them where no cell needs quotes (cells joined by ``,``, rows ended by ``\\r\\n``), from
    compiled code.

    Parameters
    ----------
    fh : text file
    columns : list of array_like, each of length rows, at least one
        A float array's cells are the ``repr`` of its values, an integer array's the ``str``
        of its values, an array of strings its strings; anything else is a sequence of cells,
        written as their ``str``. The caller has found that no text needs quotes (no ``,``,
        quote or line break, none empty).
    """
    rows, ncols = len(columns[0]), len(columns)
    kinds = np.empty(ncols, dtype=np.int64)
    data = []  # each column as floats, integers or the numbers of its texts
    texts: dict[str, int] = {}  # each distinct text cell (of any column) once, by its number
    for j, column in enumerate(columns):
        kind = column.dtype.kind if isinstance(column, np.ndarray) else ""
        if kind == "f":
            kinds[j] = 0
        elif kind and kind in "iu" and np.can_cast(column.dtype, np.int64):
            kinds[j] = 1
        else:
            kinds[j] = 2
            if kind == "U":  # an array of strings: its distinct cells found by numpy
                distinct, numbers = np.unique(column, return_inverse=True)
                known = [texts.setdefault(c, len(texts)) for c in distinct.tolist()]
                column = np.array(known, dtype=np.int64)[numbers.reshape(-1)]
            else:
                column = np.array([texts.setdefault(str(c), len(texts)) for c in column], dtype=np.int64)
        data.append(column)
    encoded = [c.encode() for c in texts]
    offsets = np.cumsum([0] + [len(b) for b in encoded], dtype=np.int64)
    text = np.frombuffer(b"".join(encoded), dtype=np.uint8).copy() if encoded else np.zeros(0, np.uint8)
    longest = max((len(b) for b in encoded), default=0)
    width = 2 + sum(_WIDTH if k == 0 else 21 if k == 1 else 1 + longest for k in kinds.tolist())
    for start in range(0, rows, CHUNK_ROWS):
        stop = min(start + CHUNK_ROWS, rows)
        F = np.zeros((stop - start, ncols))
        I = np.zeros((stop - start, ncols), dtype=np.int64)
        for j, column in enumerate(data):
            (F if kinds[j] == 0 else I)[:, j] = column[start:stop]
        buf = np.empty(width * (stop - start), dtype=np.uint8)
        n = _write_table(kinds, F, F.view(np.uint64), I, text, offsets, buf)
        fh.write(buf[:n].tobytes().decode())
