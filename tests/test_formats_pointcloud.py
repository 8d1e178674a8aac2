"""PCD and PLY readers and writers: round trips, bytes built independently with struct, the bunny files, and
errors that name the file and line."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from locmap.data.formats.pcd import read_pcd, write_pcd
from locmap.data.formats.ply import read_ply, write_ply
from locmap.errors import FormatError, InputError


def _cloud(n=50, seed=0):
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(n, 3))
    fields = {
        "intensity": rng.random(n).astype(np.float32),
        "ring": rng.integers(0, 64, n).astype(np.uint16),
        "label": rng.integers(-5, 5, n).astype(np.int32),
    }
    return xyz, fields


@pytest.mark.parametrize("binary", [False, True])
def test_pcd_round_trip_keeps_values_and_types(tmp_path, binary):
    xyz, fields = _cloud()
    fields["normal"] = np.random.default_rng(1).normal(size=(50, 3))  # COUNT 3
    write_pcd(tmp_path / "c.pcd", xyz, fields, binary=binary)
    back = read_pcd(tmp_path / "c.pcd")
    assert np.array_equal(back.xyz, xyz)
    for k, v in fields.items():
        assert back.fields[k].dtype == v.dtype and np.array_equal(back.fields[k], v)


@pytest.mark.parametrize("binary", [False, True])
def test_ply_round_trip_keeps_values_and_types(tmp_path, binary):
    xyz, fields = _cloud()
    write_ply(tmp_path / "c.ply", xyz, fields, binary=binary)
    back = read_ply(tmp_path / "c.ply")
    assert np.array_equal(back.xyz, xyz)
    for k, v in fields.items():
        assert back.fields[k].dtype == v.dtype and np.array_equal(back.fields[k], v)


def test_binary_pcd_with_padding_read_from_struct_bytes(tmp_path):
    pts = [(1.5, -2.0, 3.25, 7), (0.0, 1e-3, -4.0, 65535)]
    head = b"VERSION .7\nFIELDS x _ y z ring\nSIZE 4 2 8 4 2\nTYPE F U F F U\nCOUNT 1 1 1 1 1\n"
    head += b"WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA binary\n"
    body = b"".join(struct.pack("<fHdfH", x, 9, y, z, r) for x, y, z, r in pts)
    (tmp_path / "p.pcd").write_bytes(head + body)
    c = read_pcd(tmp_path / "p.pcd")
    assert np.allclose(c.xyz, [p[:3] for p in pts], rtol=0, atol=1e-7)
    assert list(c.fields) == ["ring"] and c.fields["ring"].tolist() == [7, 65535]


def test_big_endian_ply_with_faces_reads_vertices(tmp_path):
    head = (
        b"ply\nformat binary_big_endian 1.0\ncomment made by struct\nelement vertex 3\nproperty double x\n"
        b"property double y\nproperty double z\nproperty uchar red\nelement face 1\n"
        b"property list uchar int vertex_indices\nend_header\n"
    )
    verts = [(0.0, 0.0, 0.0, 10), (1.0, 0.0, 0.5, 20), (0.0, 2.0, -1.0, 30)]
    body = b"".join(struct.pack(">dddB", *v) for v in verts) + struct.pack(">Biii", 3, 0, 1, 2)
    (tmp_path / "t.ply").write_bytes(head + body)
    c = read_ply(tmp_path / "t.ply")
    assert np.array_equal(c.xyz, [v[:3] for v in verts]) and c.fields["red"].tolist() == [10, 20, 30]


def test_ascii_ply_skips_an_element_before_the_vertices(tmp_path):
    text = (
        "ply\nformat ascii 1.0\nelement camera 1\nproperty float fx\nelement vertex 2\nproperty float x\n"
        "property float y\nproperty float z\nend_header\n500\n1 2 3\n4 5 6\n"
    )
    (tmp_path / "a.ply").write_text(text)
    assert np.array_equal(read_ply(tmp_path / "a.ply").xyz, [[1, 2, 3], [4, 5, 6]])


def test_bunny_pcd_matches_its_text(data):
    path = data / "icp" / "bunny" / "bun0.pcd"
    c = read_pcd(path)
    table = np.loadtxt(path, skiprows=11)  # an independent parse of the 11 header lines' data
    assert c.xyz.shape == (397, 3) and np.allclose(c.xyz, table[:, :3], rtol=0, atol=1e-7)
    assert np.allclose(c.normals(), table[:, 3:6], rtol=0, atol=1e-7)
    assert read_pcd(data / "icp" / "bunny" / "bun4.pcd").xyz.shape == (361, 3)  # VERSION .5, no VIEWPOINT


def test_nan_points_read_and_drop(tmp_path):
    head = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\n"
    (tmp_path / "n.pcd").write_text(head + "1 2 3\nnan nan nan\n")
    c = read_pcd(tmp_path / "n.pcd")
    assert np.isnan(c.xyz[1]).all() and len(c.finite()) == 1


PCD_HEAD = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"


@pytest.mark.parametrize(
    "text, where, words",
    [
        (PCD_HEAD + "1 2 3\n1 2\n", ":10:", "expected 3 numbers (x y z), got 2"),
        (PCD_HEAD + "1 2 3\n1 b 3\n", ":10:", "'b' is not a number"),
        (PCD_HEAD.replace("TYPE F F F", "TYPE F F Q"), ":4:", "TYPE 'Q' of field 'z'"),
        (PCD_HEAD.replace("SIZE 4 4 4", "SIZE 4 4"), ":3:", "SIZE has 2 entries for 3 FIELDS"),
        (PCD_HEAD.replace("FIELDS x y z", "FIELDS x y w"), ":2:", "FIELDS has no 'z'"),
        (PCD_HEAD.replace("POINTS 2", "POINTS 3"), ":7:", "POINTS 3 is not WIDTH x HEIGHT"),
        (PCD_HEAD.replace("DATA ascii", "DATA binary_compressed"), ":8:", "binary_compressed"),
        (PCD_HEAD.replace("WIDTH 2", "WDTH 2"), ":5:", "unknown header entry 'WDTH'"),
        (PCD_HEAD + "1 2 3\n", "pcd:", "POINTS says 2 points, the ASCII data has 1 lines"),
        ("FIELDS x y z\n", ":1:", "the header ends before a DATA line"),
    ],
)
def test_pcd_errors_name_file_and_line(tmp_path, text, where, words):
    (tmp_path / "bad.pcd").write_text(text)
    with pytest.raises(FormatError) as e:
        read_pcd(tmp_path / "bad.pcd")
    assert "bad.pcd" in str(e.value) and where in str(e.value) and words in str(e.value)


def test_truncated_binary_pcd_says_how_many_bytes(tmp_path):
    (tmp_path / "t.pcd").write_bytes(PCD_HEAD.replace("ascii", "binary").encode() + b"\0" * 20)
    with pytest.raises(FormatError, match="holds 20 bytes, 2 points of 12 need 24"):
        read_pcd(tmp_path / "t.pcd")


PLY_HEAD = (
    "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
    "end_header\n"
)


@pytest.mark.parametrize(
    "text, where, words",
    [
        ("plx\n" + PLY_HEAD[4:], ":1:", "starts with 'ply'"),
        (PLY_HEAD.replace("ascii", "text"), ":2:", "format must be one of"),
        (PLY_HEAD.replace("float z", "quad z"), ":6:", "expected 'property TYPE NAME'"),
        (PLY_HEAD.replace("property float z\n", ""), ":3:", "no property 'z'"),
        (PLY_HEAD + "1 2 3\n4 5\n", ":9:", "expected 3 numbers (x y z), got 2"),
        (PLY_HEAD + "1 2 3\n", "ply:", "the ASCII body has 1 lines, the header declares 2"),
        (PLY_HEAD.replace("element vertex 2", "element vertex two"), ":3:", "element NAME COUNT"),
        (PLY_HEAD.replace("end_header\n", ""), ":6:", "ends before end_header"),
    ],
)
def test_ply_errors_name_file_and_line(tmp_path, text, where, words):
    (tmp_path / "bad.ply").write_text(text)
    with pytest.raises(FormatError) as e:
        read_ply(tmp_path / "bad.ply")
    assert "bad.ply" in str(e.value) and where in str(e.value) and words in str(e.value)


def test_writers_check_their_arguments_and_leave_the_old_file(tmp_path):
    path = tmp_path / "keep.pcd"
    write_pcd(path, np.zeros((2, 3)))
    before = path.read_bytes()
    with pytest.raises(InputError, match="points must be a numeric"):
        write_pcd(path, np.zeros((2, 2)))
    with pytest.raises(InputError, match=r"fields\['i'\] must be numeric with 2 rows"):
        write_ply(path, np.zeros((2, 3)), {"i": np.zeros(3)})
    assert path.read_bytes() == before
    with pytest.raises(FormatError, match="cannot read"):
        read_ply(tmp_path / "missing.ply")
