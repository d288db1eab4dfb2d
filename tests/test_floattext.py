"""nsdyn.floattext writes every double as ``repr`` does, and rows as csv.writer does."""

from __future__ import annotations

import csv
import io
import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nsdyn.floattext import reprs, row_texts, write_rows, write_table


def _expected(values) -> list[str]:
    return [repr(float(v)) for v in np.asarray(values, dtype=float).reshape(-1).tolist()]


EDGES = [
    0.0, -0.0, 1.0, -1.0, 0.1, 0.5, 2 / 3, 0.3, 1e15, 1e16, 1.5e16, 9007199254740993.0, 123456789012345678.0,
    1e-4, 1e-5, 0.0001234, 1e21, 1e22, 1e23, 1e100, 1e-100, 1e300, 4.35, 100.0, 1234.5, 9.5367431640625e-07,
    5e-324, 2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348618157e308, math.nan, math.inf,
    -math.inf, -math.nan,
]


def test_edge_values_and_every_power_of_two_and_ten():
    values = EDGES + [2.0**k for k in range(-1074, 1024)] + [10.0**k for k in range(-323, 309)]
    values += [float(k) for k in range(1, 5000)]
    assert reprs(values) == _expected(values)
    # the neighbours of each (the rounding interval is uneven at powers of two)
    finite = np.array([v for v in values if math.isfinite(v)])
    for direction in (math.inf, -math.inf):
        near = np.nextafter(finite, direction)
        assert reprs(near) == _expected(near)


def test_random_bit_patterns():
    # every exponent, every mantissa pattern: NaNs with payloads, subnormals, both signs
    words = np.random.default_rng(20261224).integers(0, 2**64, size=200_000, dtype=np.uint64)
    values = words.view(np.float64)
    assert reprs(values) == _expected(values)


@given(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True))
def test_any_double(x):
    assert reprs([x]) == [repr(x)]


@given(st.integers(min_value=0, max_value=2**64 - 1))
def test_any_bit_pattern(word):
    x = struct.unpack("<d", struct.pack("<Q", word))[0]
    assert reprs([x]) == [repr(x)]


@pytest.mark.parametrize("shape", [(0, 3), (1, 1), (3, 0), (257, 7), (20000, 2)])
def test_rows_are_those_of_csv_writer(shape, monkeypatch):
    import nsdyn.floattext as ft

    monkeypatch.setattr(ft, "CHUNK_ROWS", 64)  # several chunks
    rng = np.random.default_rng(sum(shape))
    data = rng.normal(size=shape) * 10.0 ** rng.integers(-40, 40, size=shape)
    if data.size:
        data.flat[::7] = np.nan
        data.flat[::11] = -0.0
        data.flat[::13] = -np.inf
    expected = io.StringIO()
    csv.writer(expected).writerows([[repr(float(v)) for v in row] for row in data])
    got = io.StringIO()
    write_rows(got, data)
    assert got.getvalue() == expected.getvalue()
    if shape[1]:
        assert row_texts(data) == [line for line in expected.getvalue().split("\r\n")[:-1]]


def _csv_text(columns) -> str:
    """What csv.writer writes of the rows of ``columns`` (repr of floats, str of the rest)."""
    out = io.StringIO()
    rows = zip(*[[repr(float(v)) if isinstance(v, float) else str(v) for v in np.asarray(c).tolist()]
                 for c in columns], strict=True)  # fmt: skip
    csv.writer(out).writerows(rows)
    return out.getvalue()


@pytest.mark.parametrize("rows", [1, 5, 300])
def test_tables_are_those_of_csv_writer(rows, monkeypatch):
    """Float, integer, unsigned, boolean and text columns (a text column given as a list of its
    cells or as an array of strings), over several chunks of rows."""
    import nsdyn.floattext as ft

    monkeypatch.setattr(ft, "CHUNK_ROWS", 64)
    rng = np.random.default_rng(rows)
    ints = rng.integers(-(2**63), 2**63 - 1, size=rows, endpoint=True)
    ints[:3] = [-(2**63), 2**63 - 1, 0][:rows]
    columns = [
        np.array(["up", "down"] * rows)[:rows],
        rng.normal(size=rows) * 10.0 ** rng.integers(-30, 30, size=rows),
        ints,
        np.arange(rows, dtype=np.uint64) + np.uint64(2**63),  # beyond int64: written from its text
        np.arange(rows, dtype=np.int16) - 7,
        rng.random(rows) < 0.5,
        [f"x\u00e9{k % 3}" for k in range(rows)],
        np.float32(1.1) * np.arange(rows, dtype=np.float32),
    ]
    got = io.StringIO()
    write_table(got, columns)
    assert got.getvalue() == _csv_text(columns)


@given(st.lists(st.tuples(st.integers(-(2**63), 2**63 - 1), st.floats(), st.sampled_from(["a", "bc", "up"])),
                min_size=1, max_size=40))  # fmt: skip
def test_any_table(rows):
    columns = [np.array(c) for c in zip(*rows, strict=True)]
    columns[1] = columns[1].astype(float)
    got = io.StringIO()
    write_table(got, columns)
    assert got.getvalue() == _csv_text(columns)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="2-D"):
        write_rows(io.StringIO(), np.zeros(3))
    with pytest.raises(ValueError, match=r"shape \(rows, columns >= 1\)"):
        row_texts(np.zeros((2, 0)))
    assert reprs([]) == []
