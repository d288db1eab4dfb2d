"""The reader of the Siconos LCP .dat format."""

from __future__ import annotations

import numpy as np
import pytest

from nsdyn.errors import FileFormatError, ParameterError
from nsdyn.lcpfile import parse_lcp, read_lcp


def test_dense_storage_is_column_major():
    lcp = parse_lcp("2\n0\n2\n2\n2 2\n1 3\n2 4\n-1 -2\n", name="t")
    np.testing.assert_array_equal(lcp.M, [[1, 2], [3, 4]])
    np.testing.assert_array_equal(lcp.q, [-1, -2])
    assert lcp.name == "t" and lcp.storage == 0 and lcp.size == 2 and lcp.comment == ""


def test_reading_stops_at_the_first_non_number_after_q():
    text = "1\n0\n1\n1\n1 1\n2\n-1\n\n# from Murty (1988)\n3 4 5\n"
    lcp = parse_lcp(text)
    assert lcp.q.tolist() == [-1.0]
    assert lcp.comment.startswith("# from Murty")


def test_sparse_block_storage():
    # 3x3 as block rows (2, 1) and block columns (2, 1): blocks (0,0) 2x2, (1,1) 1x1, (0,1) 2x1
    text = "\n".join(
        [
            "3",
            "1",
            "3",
            "3",
            "3",  # blocks
            "2",
            "2",  # block rows, block columns
            "2 3",
            "2 3",  # cumulative sizes
            "3 3",  # row pointer length, block count
            "0 2 3",  # row pointers
            "0 1 1",  # block columns
            "0",
            "1",
            "2",
            "3",
            "4",  # block 0, column-major: [[1, 3], [2, 4]]
            "1",
            "5",
            "6",  # block 1 at (0, 1): [[5], [6]]
            "2",
            "7",  # block 2 at (1, 1)
            "-1 -1 -1",
        ]
    )
    lcp = parse_lcp(text)
    np.testing.assert_array_equal(lcp.M, [[1, 3, 5], [2, 4, 6], [0, 0, 7]])
    assert lcp.storage == 1


@pytest.mark.parametrize(
    "text, line, what",
    [
        ("", "line 1", "the problem size"),
        ("2\n0\n2\n2\n2 2\n1 2\n3\n", "line 7", "an entry of M"),
        ("2\n0\n2\n2\n2 2\n1 2\n3 x\n-1 -1\n", "line 7", "an entry of M"),
        ("2\n5\n2\n2\n", "line 2", "storage"),
        ("2\n0\n3\n3\n", "line 3", "a 2 x 2 matrix"),
        ("1\n0\n1\n1\n1 1\n1\n", "end of file", "an entry of q"),
        ("1.5\n", "line 1", "an integer"),
        ("1\n0\n1\n1\n1 1\nnan\n1\n", "line 6", "finite"),
    ],
)
def test_malformed_files_name_the_line_and_what_was_expected(text, line, what):
    with pytest.raises(FileFormatError, match=line) as info:
        parse_lcp(text, name="bad")
    assert what in str(info.value)
    assert isinstance(info.value, ParameterError)


def test_missing_file(tmp_path):
    with pytest.raises(FileFormatError, match="cannot read"):
        read_lcp(tmp_path / "nope.dat")


def test_the_collection_reads_and_block_twins_match(siconos_dir):
    lcps = {p.stem: read_lcp(p) for p in sorted(siconos_dir.glob("*.dat"))}
    assert len(lcps) == 20
    for name in ("lcp_deudeu", "lcp_ortiz", "lcp_trivial"):
        dense, block = lcps[name], lcps[name + "_block"]
        assert dense.storage == 0 and block.storage == 1
        np.testing.assert_array_equal(dense.M, block.M)
        np.testing.assert_array_equal(dense.q, block.q)
    # column-major: Murty's matrix is upper triangular with 2 above the unit diagonal
    M = lcps["lcp_exp_murty"].M
    np.testing.assert_array_equal(M, np.eye(6) + 2 * np.triu(np.ones((6, 6)), 1))
    assert lcps["lcp_tobenna"].size == 40 and lcps["lcp_mmc"].size == 26
