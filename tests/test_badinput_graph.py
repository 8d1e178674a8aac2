"""Bad input to graph SLAM: indefinite information matrices are refused where they are read (or clipped on
request), and a solve that diverges is a failed run (DivergenceError, exit status 3), never a success."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.formats import graph as graph_module
from locmap.data.formats.posegraph import read_graph
from locmap.errors import DivergenceError, FormatError, InputError
from locmap.slam.graph import factors as fx
from locmap.slam.graph.solver import optimize

# 0-1-2 on a line, edges of 1 m, a loop edge 0-2 of 2.5 m; the 0-1 edge's first information entry is -500
THREE = """VERTEX_SE2 0 0 0 0
VERTEX_SE2 1 1 0 0
VERTEX_SE2 2 2 0 0
EDGE_SE2 0 1 1 0 0 -500 0 0 1 0 1
EDGE_SE2 1 2 1 0 0 1 0 0 1 0 1
EDGE_SE2 0 2 2.5 0 0 1 0 0 1 0 1
"""


@pytest.fixture
def three(tmp_path):
    path = tmp_path / "three.g2o"
    path.write_text(THREE)
    return path


def test_indefinite_information_is_refused_naming_file_line_and_count(three):
    with pytest.raises(FormatError, match=r"three\.g2o:4: .*1 of the file's 3 edges"):
        read_graph(three)
    with pytest.raises(InputError, match="information must be one of"):
        read_graph(three, information="ignore")


def test_nearest_psd_clips_and_solves_to_the_closed_form(three, tmp_path):
    g = read_graph(three, information="nearest-psd")
    assert g.information_changed == 1
    np.testing.assert_array_equal(g.information[0], np.diag([0.0, 1.0, 1.0]))  # eigenvalue -500 -> 0
    np.testing.assert_array_equal(g.information[1:], np.tile(np.eye(3), (2, 1, 1)))  # the others untouched
    out = tmp_path / "run"
    argv = ["run", "graph-slam", "--dataset", str(three), "--out", str(out), "--no-report"]
    assert main([*argv, "--set", "information=nearest-psd"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["information_edges_changed"] == 1
    # edge 0-1 now constrains only y and theta: x1 = x2 - 1 from edge 1-2, x2 = 2.5 from the loop edge
    poses = read_graph(out / "optimized.g2o").poses
    np.testing.assert_allclose(poses, [[0, 0, 0], [1.5, 0, 0], [2.5, 0, 0]], atol=1e-9)


@pytest.mark.parametrize("entry", [9, 11])  # I22 and I33 among EDGE_SE2 i j dx dy dth I11 I12 I13 I22 I23 I33
def test_intel_with_a_negative_diagonal_entry_is_refused_at_line_1729(data, tmp_path, entry):
    lines = (data / "posegraph" / "intel.g2o").read_text().split("\n")
    tokens = lines[1728].split()
    assert tokens[0] == "EDGE_SE2" and float(tokens[entry]) > 0  # the first edge
    tokens[entry] = "-500"
    lines[1728] = " ".join(tokens)
    path = tmp_path / "intel.g2o"
    path.write_text("\n".join(lines))
    with pytest.raises(FormatError, match=r"intel\.g2o:1729: .*1 of the file's 2512 edges"):
        read_graph(path)
    assert read_graph(path, information="nearest-psd").information_changed == 1


def _indefinite_problem(bad):
    """The 3-vertex graph's factors built directly through the API, bypassing the reader's check, with the
    information ``bad`` on edge 0-1."""
    keys = np.array([[0, 1], [1, 2], [0, 2]])
    z = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.5, 0.0, 0.0]])
    info = np.tile(np.eye(3), (3, 1, 1))
    info[0] = bad
    values = fx.Values(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    return [fx.batch(fx.Between2D, keys, z, info)], values


INDEFINITE = [np.diag([-500.0, 1.0, 1.0]), np.array([[1.0, 0.0, 2.0], [0.0, 1.0, 0.0], [2.0, 0.0, 1.0]])]


# (undamped Gauss-Newton cannot factor the off-diagonal case's indefinite system and says so as before)
@pytest.mark.parametrize(
    "method, bad",
    [(m, INDEFINITE[0]) for m in ("gn-lm", "lm", "gn")] + [(m, INDEFINITE[1]) for m in ("gn-lm", "lm")],
)
def test_solve_with_indefinite_information_raises_divergence(method, bad):
    assert np.linalg.eigvalsh(bad)[0] < 0
    factors, values = _indefinite_problem(bad)
    with pytest.raises(DivergenceError, match="indefinite"):
        optimize(factors, values, method=method)


def test_non_finite_cost_raises_divergence():
    prior = fx.batch(fx.Position2D, [[0]], [[1e200, 0.0]], np.eye(2)[None])  # (1e200)^2 overflows
    with pytest.raises(DivergenceError, match="not finite"):
        optimize([prior], fx.Values(np.zeros((1, 3))), fixed=())


def test_cli_exits_3_on_divergence_and_leaves_the_folder(three, tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("{}\n")
    monkeypatch.setattr(graph_module, "positive_semidefinite", lambda a: np.ones(len(a), dtype=bool))
    argv = ["run", "graph-slam", "--dataset", str(three), "--out", str(out), "--force", "--no-report"]
    assert main(argv) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("locmap: failed:") and "indefinite" in err and "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "three.g2o"]  # no temporary folder left
    assert [p.name for p in out.iterdir()] == ["metrics.json"] and (
        out / "metrics.json"
    ).read_text() == "{}\n"
