"""Pose graphs: g2o, TORO and GTSAM text against the real files, against GTSAM's readers, and round trips."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import reference
from locmap.data.formats.g2o import read_g2o
from locmap.data.formats.posegraph import PoseGraph, read_graph, write_graph
from locmap.errors import FormatError, InputError


def _counts(path):
    """(tag -> number of lines) counted independently of the readers."""
    out = {}
    for line in open(path):
        tokens = line.split()
        if tokens:
            out[tokens[0]] = out.get(tokens[0], 0) + 1
    return out


@pytest.mark.parametrize(
    "name, dim, source",
    [
        ("intel.g2o", 2, "g2o"),
        ("input_M3500_g2o.g2o", 2, "g2o"),
        ("manhattan.g2o", 2, "g2o"),
        ("sphere2500.g2o", 3, "g2o"),
        ("parking-garage.g2o", 3, "g2o"),
        ("smallGrid3D.g2o", 3, "g2o"),
        ("gtsam_sphere2500.txt", 3, "toro"),
        ("gtsam_w100.graph", 2, "toro"),
        ("gtsam_example.graph", 2, "gtsam"),
    ],
)
def test_counts_match_the_files(data, name, dim, source):
    path = data / "posegraph" / name
    c = _counts(path)
    g = read_graph(path)
    assert (g.dim, g.source) == (dim, source)
    vertex = {"g2o": ("VERTEX_SE2", "VERTEX_SE3:QUAT"), "toro": ("VERTEX2", "VERTEX3"), "gtsam": ("VERTEX2",)}
    edge = {"g2o": ("EDGE_SE2", "EDGE_SE3:QUAT"), "toro": ("EDGE2", "EDGE3"), "gtsam": ("EDGE2",)}
    assert len(g.ids) == sum(c.get(t, 0) for t in vertex[source])
    assert len(g.edge_ids) == sum(c.get(t, 0) for t in edge[source])
    assert len(g.equivalences) == c.get("EQUIV", 0)
    assert len(g.landmark_edge_ids) == c.get("BR", 0)
    assert g.has_initial_guess == (len(g.ids) > 0 and not c.get("BR"))


def test_manhattan_has_no_initial_guess(data):
    g = read_graph(data / "posegraph" / "manhattan.g2o")
    assert len(g.ids) == 0 and g.poses.shape == (0, 3) and not g.has_initial_guess
    assert len(np.unique(g.edge_ids)) == 3500


def test_first_edge_of_intel_read_exactly(data):
    g = read_graph(data / "posegraph" / "intel.g2o")
    # EDGE_SE2 0 1 0.144012 -0.004462 -0.017453 115.187 -9.86523 -7.085 347.418 185.36 224.616
    np.testing.assert_array_equal(g.edge_ids[0], [0, 1])
    np.testing.assert_array_equal(g.measurements[0], [0.144012, -0.004462, -0.017453])
    want = [[115.187, -9.86523, -7.085], [-9.86523, 347.418, 185.36], [-7.085, 185.36, 224.616]]
    np.testing.assert_array_equal(g.information[0], want)


def test_g2o_quaternions_are_converted_to_scalar_first(data):
    g = read_graph(data / "posegraph" / "sphere2500.g2o")
    # VERTEX_SE3:QUAT 1 0.341895 -0.0416997 0.0330394 -0.00189341 0.00395691 0.0899835 0.995934
    q = np.array([0.995934, -0.00189341, 0.00395691, 0.0899835])
    np.testing.assert_allclose(
        g.poses[1], [0.341895, -0.0416997, 0.0330394, *(q / np.linalg.norm(q))], rtol=1e-15
    )


def test_intel_against_gtsam_readG2o(data):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "intel.g2o"
    graph, values = gtsam.readG2o(str(path), False)
    g = read_graph(path)
    assert graph.size() == len(g.edge_ids) and values.size() == len(g.ids)
    for k in range(0, graph.size(), 97):
        f = graph.at(k)
        assert list(f.keys()) == g.edge_ids[k].tolist()
        m = f.measured()
        np.testing.assert_allclose([m.x(), m.y(), m.theta()], g.measurements[k], atol=1e-12)
        np.testing.assert_allclose(f.noiseModel().information(), g.information[k], rtol=1e-9)
    p = values.atPose2(1000)
    row = g.poses[np.flatnonzero(g.ids == 1000)[0]]
    np.testing.assert_allclose([p.x(), p.y(), p.theta()], row, atol=1e-12)


def test_sphere2500_g2o_against_gtsam_readG2o(data):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "sphere2500.g2o"
    graph, values = gtsam.readG2o(str(path), True)
    g = read_graph(path)
    assert graph.size() == len(g.edge_ids) and values.size() == len(g.ids)
    for k in range(0, graph.size(), 211):
        f = graph.at(k)
        assert list(f.keys()) == g.edge_ids[k].tolist()
        t = f.measured().translation()
        q = f.measured().rotation().toQuaternion()
        np.testing.assert_allclose(t, g.measurements[k, :3], atol=1e-12)
        got = g.measurements[k, 3:]
        assert abs(abs(np.dot(got, [q.w(), q.x(), q.y(), q.z()])) - 1.0) < 1e-12
        # GTSAM orders its tangent rotation first: swap the blocks back into g2o's (translation, rotation)
        info = f.noiseModel().information()
        swapped = np.block([[info[3:, 3:], info[3:, :3]], [info[:3, 3:], info[:3, :3]]])
        np.testing.assert_allclose(swapped, g.information[k], rtol=1e-6, atol=1e-9)


def test_victoria_park_against_gtsam_load2D(data):
    gtsam = reference("gtsam")
    path = data / "victoria_park" / "gtsam_victoria_park.txt"
    graph, values = gtsam.load2D(str(path))
    g = read_graph(path)
    assert g.source == "gtsam" and not g.has_initial_guess
    assert graph.size() == len(g.edge_ids) + len(g.landmark_edge_ids) == 10608
    poses = np.union1d(g.edge_ids.ravel(), g.landmark_edge_ids[:, 0])
    assert values.size() == len(poses) + len(np.unique(g.landmark_edge_ids[:, 1])) == 7120
    between = {tuple(e): k for k, e in enumerate(g.edge_ids.tolist())}
    sightings = {tuple(e): k for k, e in enumerate(g.landmark_edge_ids.tolist())}
    checked = {"between": 0, "bearing_range": 0}
    for n in range(0, graph.size(), 37):
        f = graph.at(n)
        sigmas = f.noiseModel().sigmas()
        if type(f).__name__ == "BetweenFactorPose2":
            k = between[tuple(f.keys())]
            m = f.measured()
            np.testing.assert_allclose([m.x(), m.y(), m.theta()], g.measurements[k], atol=1e-15)
            np.testing.assert_allclose(sigmas, 1 / np.sqrt(np.diag(g.information[k])), rtol=1e-12)
            checked["between"] += 1
        else:
            key = f.keys()
            k = sightings[(key[0], gtsam.Symbol(key[1]).index())]
            m = f.measured()
            np.testing.assert_allclose(
                [m.bearing().theta(), m.range()], g.landmark_measurements[k], atol=1e-12
            )
            np.testing.assert_allclose(sigmas, 1 / np.sqrt(np.diag(g.landmark_information[k])), rtol=1e-12)
            checked["bearing_range"] += 1
    assert min(checked.values()) > 50
    # ODOMETRY's v1..v6 = 1e-4 0 0 4e-6 0 4e-6 is a covariance in upper-triangular order
    np.testing.assert_allclose(np.diag(g.information[0]), [1e4, 2.5e5, 2.5e5], rtol=1e-12)
    # LANDMARK 4 5 11.5387 -3.2007 0.4 0 0.4: bearing sigma sqrt(0.4 / 10), range sigma sqrt(0.4)
    np.testing.assert_allclose(np.diag(g.landmark_information[0]), [1 / 0.04, 1 / 0.4], rtol=1e-12)


def test_gtsam_example_graph_against_load2D(data):
    gtsam = reference("gtsam")
    path = data / "posegraph" / "gtsam_example.graph"
    graph, values = gtsam.load2D(str(path))
    g = read_graph(path)
    assert graph.size() == len(g.edge_ids) + len(g.landmark_edge_ids) == 516
    assert values.size() == len(g.ids) + len(np.unique(g.landmark_edge_ids[:, 1])) == 119
    # BR 0 144 0.185182458717 9.13212526936 0.0349 0.1
    np.testing.assert_array_equal(g.landmark_edge_ids[0], [0, 144])
    np.testing.assert_array_equal(g.landmark_measurements[0], [0.185182458717, 9.13212526936])
    np.testing.assert_allclose(np.diag(g.landmark_information[0]), [1 / 0.0349**2, 1 / 0.1**2], rtol=1e-12)


def test_toro_sphere_agrees_with_g2o_sphere(data):
    toro = read_graph(data / "posegraph" / "gtsam_sphere2500.txt")
    g2o = read_graph(data / "posegraph" / "sphere2500.g2o")
    row = {tuple(e): k for k, e in enumerate(toro.edge_ids.tolist())}
    idx = np.array([row[tuple(e)] for e in g2o.edge_ids.tolist()])
    a, b = toro.measurements[idx], g2o.measurements
    np.testing.assert_array_equal(a[:, :3], b[:, :3])
    # roll pitch yaw -> quaternion agrees with the g2o file's quaternions (written to 6 digits)
    assert np.max(np.abs(np.abs(np.sum(a[:, 3:] * b[:, 3:], axis=1)) - 1.0)) < 1e-9
    ia, ib = toro.information[idx], g2o.information
    np.testing.assert_array_equal(ia[:, :3, :3], ib[:, :3, :3])
    # TORO's rotational information (100, 100, 25 in Euler angles) is g2o's (400, 400, 100) over dq
    ratio = np.trace(ia[:, 3:, 3:], axis1=1, axis2=2) / np.trace(ib[:, 3:, 3:], axis1=1, axis2=2)
    assert np.all(np.abs(ratio - 1.0) < 0.015)


def test_toro_euler_convention_matches_gtsam_load3D(data):
    gtsam = reference("gtsam")
    from scipy.spatial.transform import Rotation

    path = data / "posegraph" / "gtsam_sphere2500.txt"
    graph, _ = gtsam.load3D(str(path))
    g = read_graph(path)
    for k in range(0, graph.size(), 301):
        f = graph.at(k)
        assert list(f.keys()) == g.edge_ids[k].tolist()
        ours = Rotation.from_quat(g.measurements[k, 3:], scalar_first=True).as_matrix()
        np.testing.assert_allclose(f.measured().rotation().matrix(), ours, atol=1e-12)


def test_toro_information_order(tmp_path):
    # EDGE2 i j dx dy dth I11 I12 I22 I33 I13 I23, all six distinct
    p = tmp_path / "g.graph"
    p.write_text("VERTEX2 0 0 0 0\nVERTEX2 1 1 0 0\nEDGE2 0 1 1 0.5 0.25 11 12 22 33 13 23\n")
    g = read_graph(p)
    assert g.source == "toro"
    np.testing.assert_array_equal(g.information[0], [[11, 12, 13], [12, 22, 23], [13, 23, 33]])
    write_graph(tmp_path / "out.graph", g, fmt="toro")
    assert (tmp_path / "out.graph").read_text().splitlines()[
        -1
    ] == "EDGE2 0 1 1.0 0.5 0.25 11.0 12.0 22.0 33.0 13.0 23.0"
    write_graph(tmp_path / "out.g2o", g)
    assert (tmp_path / "out.g2o").read_text().splitlines()[
        -1
    ] == "EDGE_SE2 0 1 1.0 0.5 0.25 11.0 12.0 13.0 22.0 23.0 33.0"


def test_toro_3d_euler_and_information_scaling(tmp_path):
    entries = " ".join(str(v) for v in [1, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 3, 0, 0, 0, 4, 0.5, 0, 5, 0, 6])
    p = tmp_path / "g.graph"
    p.write_text(f"VERTEX3 0 0 0 0 0 0 0\nEDGE3 0 1 1 2 3 0 0 {np.pi / 2!r} {entries}\n")
    g = read_graph(p)
    np.testing.assert_allclose(g.measurements[0], [1, 2, 3, np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-15)
    np.testing.assert_array_equal(np.diag(g.information[0]), [1, 2, 3, 16, 20, 24])
    assert g.information[0, 3, 4] == 2.0
    write_graph(tmp_path / "back.graph", g, fmt="toro")
    back = read_graph(tmp_path / "back.graph")
    np.testing.assert_allclose(back.measurements, g.measurements, atol=1e-15)
    np.testing.assert_allclose(back.information, g.information, rtol=1e-15)


@pytest.mark.parametrize("name", ["intel.g2o", "smallGrid3D.g2o", "manhattan.g2o"])
def test_g2o_write_read_round_trip_is_exact(data, tmp_path, name):
    g = read_graph(data / "posegraph" / name)
    write_graph(tmp_path / "out.g2o", g)
    back = read_g2o(tmp_path / "out.g2o")
    _assert_same(g, back)


def test_g2o_landmarks_and_fix_round_trip(tmp_path):
    text = (
        "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0.1\nVERTEX_XY 7 2 3\nFIX 0\n"
        "EDGE_SE2 0 1 1 0 0.1 100 1 2 100 3 400\nEDGE_SE2_XY 1 7 1.5 2.5 10 0.5 20\n"
    )
    (tmp_path / "in.g2o").write_text(text)
    g = read_graph(tmp_path / "in.g2o")
    assert g.landmark_kind == "xy" and g.fixed.tolist() == [0] and g.has_initial_guess
    np.testing.assert_array_equal(g.landmark_information[0], [[10, 0.5], [0.5, 20]])
    np.testing.assert_array_equal(g.landmarks, [[2, 3]])
    write_graph(tmp_path / "out.g2o", g)
    _assert_same(g, read_graph(tmp_path / "out.g2o"))


def test_writers_refuse_what_the_format_cannot_hold(data, tmp_path):
    g = read_graph(data / "posegraph" / "gtsam_example.graph")
    with pytest.raises(InputError, match="bearing-range"):
        write_graph(tmp_path / "x.g2o", g)
    with pytest.raises(InputError, match="landmarks"):
        write_graph(tmp_path / "x.graph", g, fmt="toro")
    with pytest.raises(InputError, match="fmt"):
        write_graph(tmp_path / "x.txt", g, fmt="gtsam")
    assert not list(tmp_path.iterdir())


def test_failed_write_leaves_the_old_file(tmp_path):
    out = tmp_path / "g.g2o"
    out.write_text("old\n")
    bad = PoseGraph(
        2, [0], [[0, 0, 0]], np.zeros((0, 2)), np.zeros((0, 3)), np.zeros((0, 3, 3)), equivalences=[[0, 1]]
    )
    with pytest.raises(InputError):
        write_graph(out, bad)
    assert out.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["g.g2o"]


@pytest.mark.parametrize(
    "text, line, message",
    [
        ("VERTEX_SE2 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0\n", 2, "EDGE_SE2 needs 11 fields"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 0 x 0\n", 2, "expected a finite number, got 'x'"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1.5 0 0 0\n", 2, "non-negative integer id"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 0 1 0 0\n", 2, "defined twice"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_FOO 1 0 0 0\n", 2, "unknown tag 'VERTEX_FOO'"),
        ("VERTEX_SE2 0 0 0 0\nVERTEX_SE3:QUAT 1 0 0 0 0 0 0 1\n", 2, "mixes 2-D and 3-D"),
        ("VERTEX_SE3:QUAT 1 0 0 0 0 0 0 0\n", 1, "quaternion of zero"),
        ("VERTEX_SE2 0 0 nan 0\n", 1, "finite number"),
        ("ODOMETRY 0 1 1 0 0 1 2 0 1 0 0\n", 1, "unrecognized covariance"),
        ("EDGE2 0 1 1 0 0 1 0 1\n", 1, "EDGE2 needs 11 fields"),
    ],
)
def test_malformed_files_name_the_line(tmp_path, text, line, message):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(FormatError, match=message) as e:
        read_graph(p)
    assert e.value.line == line and str(e.value).startswith(f"{p}:{line}: ")


def test_unreadable_and_unrecognized_files(tmp_path):
    with pytest.raises(FormatError, match="cannot read"):
        read_graph(tmp_path / "missing.g2o")
    (tmp_path / "empty.g2o").write_text("# nothing\n")
    with pytest.raises(FormatError, match="no pose-graph tag"):
        read_graph(tmp_path / "empty.g2o")
    (tmp_path / "bin.g2o").write_bytes(b"VERTEX_SE2 0 0 0 0\n\xff\xfe\n")
    with pytest.raises(FormatError, match="ASCII") as e:
        read_graph(tmp_path / "bin.g2o")
    assert e.value.line == 2


def _assert_same(a: PoseGraph, b: PoseGraph) -> None:
    for name in (
        "ids",
        "poses",
        "edge_ids",
        "measurements",
        "information",
        "fixed",
        "landmark_ids",
        "landmarks",
        "landmark_edge_ids",
        "landmark_measurements",
        "landmark_information",
        "equivalences",
    ):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.dim, a.landmark_kind) == (b.dim, b.landmark_kind)
