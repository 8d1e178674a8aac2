"""``locmap register`` on the Stanford bunny: PCL's transform, the printed fields, --init, --out, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from locmap.cli import main
from locmap.data.formats.ply import write_ply

# PCL's ICP test (bun0 -> bun4, 50 iterations, correspondence distance 0.05), from the data README
PCL_EXPECTED = np.array(
    [
        [0.8806, 0.0365, -0.4724, 0.03453],
        [-0.02354, 0.9992, 0.03326, -0.001519],
        [0.4732, -0.01817, 0.8808, 0.04116],
    ]
)
KEYS = {"T_target_source", "covariance", "fitness", "inlier_rmse_m", "iterations", "converged", "voxel",
        "max_distance", "method", "backend", "points", "solve_s"}  # fmt: skip


@pytest.fixture(scope="module")
def bunny(data):
    folder = data / "icp" / "bunny"
    return folder / "bun0.pcd", folder / "bun4.pcd"


def run_json(capsys, *args):
    assert main(["register", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_point_to_point_json_reproduces_pcl(bunny, capsys, tmp_path):
    out = run_json(capsys, *bunny, "--method", "p2p", "--max-distance", "0.05")
    assert set(out) == KEYS and out["voxel"] == 0.0 and out["points"] == [397, 361]
    T = np.array(out["T_target_source"])
    angle = np.degrees(Rotation.from_matrix(T[:3, :3] @ PCL_EXPECTED[:, :3].T).magnitude())
    assert angle < 0.01 and np.linalg.norm(T[:3, 3] - PCL_EXPECTED[:, 3]) < 1e-3
    cov = np.array(out["covariance"])
    assert cov.shape == (6, 6) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert out["fitness"] == 1.0 and out["solve_s"] > 0
    init = tmp_path / "init.txt"
    np.savetxt(init, T)  # started at the answer, ICP stays there
    again = run_json(capsys, *bunny, "--method", "p2p", "--max-distance", "0.05", "--init", init)
    np.testing.assert_allclose(again["T_target_source"], T, atol=1e-6)
    assert again["iterations"] < out["iterations"]


def test_text_output_and_overlay(bunny, capsys, tmp_path):
    assert main(["register", *map(str, bunny), "--backend", "numpy", "--out", str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    for word in ("T_target_source", "covariance", "fitness", "inlier RMSE", "iterations", "voxel", "solve_s"):
        assert word in text
    assert (tmp_path / "o" / "overlay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ply_source_and_voxel(bunny, capsys, tmp_path):
    from locmap.data.formats.pcd import read_pcd

    ply = tmp_path / "bun0.ply"
    xyz = read_pcd(bunny[0]).xyz
    write_ply(ply, xyz, binary=True)
    opts = ("--method", "p2p", "--voxel", "0.01", "--max-distance", "0.05")
    out = run_json(capsys, ply, bunny[1], *opts)
    cells = len(np.unique(np.floor(xyz / 0.01), axis=0))
    assert out["voxel"] == 0.01 and out["points"][0] == cells < len(xyz)
    same = run_json(capsys, *bunny, *opts)  # the PLY copy registers as the PCD file does
    np.testing.assert_allclose(out["T_target_source"], same["T_target_source"], atol=1e-9)


@pytest.mark.parametrize("bad", ["cloud.txt", "init"])
def test_user_mistakes_name_the_file(bunny, capsys, tmp_path, bad):
    if bad == "init":
        init = tmp_path / "init.txt"
        init.write_text("1 0 0\n0 1 0\n")
        args = [*map(str, bunny), "--init", str(init)]
    else:
        (tmp_path / bad).write_text("1 2 3\n")
        args = [str(tmp_path / bad), str(bunny[1])]
    assert main(["register", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("locmap: error:") and ("init.txt" in err or "cloud.txt" in err)


@pytest.mark.parametrize("start", ["identity", "perturbed"])
def test_lidar_pair_defaults_meet_the_accuracy_goal(capsys, tmp_path, start):
    """Two simulated 70 400-point sweeps 0.3 m and 3 deg apart with ``locmap register`` defaults (0.1 m grid,
    coarse-to-fine GICP), from identity and from the truth disturbed by 10 deg and 0.5 m: within 0.05 deg and
    0.5 cm of the true motion."""
    from locmap.data.sim_lidar import lidar_scan, room_scene
    from locmap.geometry import se3

    planes, boxes = room_scene(seed=1)
    rng = np.random.default_rng(3)
    T_a, T_b = np.eye(4), se3.exp([0.3, 0.1, 0.0, 0.0, 0.0, np.radians(3.0)])
    T_a[2, 3] = T_b[2, 3] = 1.5
    for name, T in (("a", T_a), ("b", T_b)):
        write_ply(
            tmp_path / f"{name}.ply", lidar_scan(planes, boxes, T, range_std=0.01, rng=rng), binary=True
        )
    truth = se3.relative(T_a, T_b)
    args = [tmp_path / "b.ply", tmp_path / "a.ply"]
    if start == "perturbed":
        axis = np.array([1.0, 2.0, 2.0]) / 3.0
        np.savetxt(
            tmp_path / "init.txt", se3.exp(np.r_[0.5 * axis[[2, 0, 1]], np.radians(10.0) * axis]) @ truth
        )
        args += ["--init", tmp_path / "init.txt"]
    out = run_json(capsys, *args)
    assert out["voxel"] == 0.1 and out["converged"]
    err = se3.relative(truth, np.array(out["T_target_source"]))
    assert np.degrees(Rotation.from_matrix(err[:3, :3]).magnitude()) < 0.05
    assert np.linalg.norm(err[:3, 3]) < 0.005
