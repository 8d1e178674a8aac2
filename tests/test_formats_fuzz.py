"""Fuzz: corrupted pose graphs, CARMEN and MINES logs parse or raise FormatError, never anything else."""

from __future__ import annotations

import gzip
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from locmap.data.formats.posegraph import read_graph
from locmap.data.loaders.carmen import load_carmen
from locmap.data.loaders.mines import load_mines
from locmap.errors import FormatError

_MINES_LINE = " ".join(["212387282", "14710", "29221", "25178"] + ["0"] * 20 + ["1500"] * 683) + " \n"

SEEDS = {
    "g2o2": (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1.03 0.01 -0.01\nVERTEX_XY 5 2 3\nFIX 0\n"
        "EDGE_SE2 0 1 1.03 0.011 -0.013 44.6 -7.9 0 376.5 0 9745.8\nEDGE_SE2_XY 1 5 1 2 10 0 10\n"
    ),
    "g2o3": (
        "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0.0899 0.9959\n"
        "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0.0899 0.9959 10 0 0 0 0 0 10 0 0 0 0 10 0 0 0 400 0 0 400 0 100\n"
    ),
    "toro2": "VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0\nEDGE2 0 1 1 0 0 1 0 1 1 0 0\nEQUIV 1 0\n",
    "toro3": "VERTEX3 0 0 0 0 0 0 0\nEDGE3 0 1 0.34 -0.04 0.03 -0.003 0.008 0.18 "
    + " ".join(["1"] * 21)
    + "\n",
    "gtsam": (
        "VERTEX2 0 0 0 0\nODOMETRY 0 1 0.001 0 0 0.0001 0 0 4e-06 0 4e-06\nEDGE2 1 2 1 0 0 1 0 1 1 0 0\n"
        "LANDMARK 1 5 11.5 -3.2 0.4 0 0.4\nBR 0 144 0.18 9.13 0.0349 0.1\n"
    ),
}
CARMEN = (
    "# header\nPARAM robot_frontlaser_offset 0.0 nohost 0\nODOM 0 0 0 0 0 0 0.1 pippo 0.1\n"
    "FLASER 4 1.0 1.1 1.2 81.91 0.5 0.1 0.2 0.5 0.1 0.2 0.3 pippo 0.3\nODOM 0.5 0.1 0.2 0 0 0 0 pippo 0\n"
    "NEFF 30\nROBOTLASER1 0 -1.57 3.14 0.785 80 0.01 0 5 1 2 3 4 5 0 "
    "1 2 0.3 1.1 2.1 0.31 0 0 0 0 0 0.4 h 0.4\n"
    "ODOM 0.6 0.1 0.25 0 0 0 0.5 pippo 0.5\n"
)
GARBAGE = st.one_of(
    st.binary(min_size=1, max_size=8),
    st.sampled_from(
        [
            b"nan",
            b"inf",
            b"-1",
            b"1e999",
            b"1.5",
            b"0x10",
            b"1_0",
            b"#",
            b"\x00",
            b"FLASER",
            b"EDGE2",
            b"1e308",
            b"1e-320",
        ]
    ),
)


@st.composite
def corrupted(draw, seed: bytes):
    """``seed`` with a few edits: truncation, token replacement or deletion, binary junk, line deletion."""
    data = seed
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(["truncate", "replace", "delete", "insert", "drop_line", "empty", "gzip"])
        )
        tokens = data.split(b" ")
        if kind == "truncate":
            data = data[: draw(st.integers(0, max(len(data) - 1, 0)))]
        elif kind == "replace" and tokens:
            k = draw(st.integers(0, len(tokens) - 1))
            data = b" ".join(tokens[:k] + [draw(GARBAGE)] + tokens[k + 1 :])
        elif kind == "delete" and tokens:
            k = draw(st.integers(0, len(tokens) - 1))
            data = b" ".join(tokens[:k] + tokens[k + 1 :])
        elif kind == "insert":
            k = draw(st.integers(0, len(data)))
            data = data[:k] + draw(GARBAGE) + data[k:]
        elif kind == "drop_line":
            lines = data.split(b"\n")
            k = draw(st.integers(0, len(lines) - 1))
            data = b"\n".join(lines[:k] + lines[k + 1 :])
        elif kind == "empty":
            data = b""
        elif kind == "gzip":
            packed = gzip.compress(data)
            data = packed[: draw(st.integers(0, len(packed)))]
    return data


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _only_format_errors(reader, path, data: bytes) -> None:
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning either
        try:
            reader(path)
        except FormatError as e:
            assert str(e).startswith(str(path))


FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("kind", sorted(SEEDS))
@pytest.mark.parametrize("fmt", [None, "g2o", "toro", "gtsam"])
def test_pose_graph_readers(folder, kind, fmt):
    @FUZZ
    @given(corrupted(SEEDS[kind].encode()))
    def run(data):
        _only_format_errors(lambda p: read_graph(p, fmt), folder / f"{kind}-{fmt}.txt", data)

    run()


def test_seeds_parse(folder):
    for kind, text in SEEDS.items():
        (folder / "seed.txt").write_text(text)
        assert read_graph(folder / "seed.txt").source == kind.rstrip("23")
    (folder / "seed.log").write_text(CARMEN)
    assert len(load_carmen(folder / "seed.log")["scans"]) == 2
    (folder / "seed.dat").write_text(_MINES_LINE * 3)
    assert len(load_mines(folder / "seed.dat")["scans"]) == 3


@FUZZ
@given(corrupted(CARMEN.encode()))
def test_carmen_loader(folder, data):
    _only_format_errors(load_carmen, folder / "fuzz.log", data)


@settings(max_examples=60, deadline=None)
@given(corrupted((_MINES_LINE * 2).encode()))
def test_mines_loader(folder, data):
    _only_format_errors(load_mines, folder / "fuzz.dat", data)
