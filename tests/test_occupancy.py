"""Occupancy grid mapping: ray casting against a closed form, the ROS map files, map agreement."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.formats.occupancy_map import map_files, read_map, read_pgm, write_map
from locmap.errors import FormatError, InputError
from locmap.evaluation.maps import map_agreement
from locmap.mapping.occupancy import L_FREE, L_MAX, L_MIN, L_OCC, OccupancyGrid, integrate_scans

RES = 0.1


def _wall_scan(x_wall=2.05, pose=(0.05, 0.05, 0.0), n=41, half=0.6):
    """Ranges from ``pose`` to the wall x = x_wall: r = (x_wall - x) / cos(a)."""
    angles = np.linspace(-half, half, n)
    ranges = (x_wall - pose[0]) / np.cos(pose[2] + angles)
    return np.array([pose]), ranges[None], angles


def test_ray_casting_matches_a_wall_in_closed_form():
    poses, ranges, angles = _wall_scan()
    grid = integrate_scans(None, poses, ranges, angles, max_range=10.0, resolution=RES)
    # every end point lies on x = 2.05, in the column of cells x in [2.0, 2.1), each hit once
    ends = poses[0, :2] + ranges[0, :, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    hit = {tuple(c) for c in grid.world_to_cell(ends)}
    occupied = {tuple(c) for c in np.argwhere(grid.log_odds > 0)}
    assert occupied == hit
    assert np.allclose(grid.log_odds[tuple(np.array(sorted(hit)).T)], L_OCC)
    assert {j for _, j in hit} == {int(np.floor((2.05 - grid.origin[0]) / RES))}
    # the cell a beam crosses at distance d in front of the robot (x = 0.05 + d) is free, once per scan
    for d in (0.3, 1.0, 1.7):
        i, j = grid.world_to_cell(np.array([0.05 + d, 0.05]))
        assert grid.log_odds[i, j] == pytest.approx(L_FREE)
    # nothing behind the wall or behind the robot
    behind = grid.cell_to_world(np.argwhere(grid.log_odds != 0))
    assert behind[:, 0].max() < 2.1 and behind[:, 0].min() > 0.0


def test_free_cells_are_the_exact_traversal_of_each_beam():
    """A cell is free iff a beam's segment from the sensor to its end passes through its interior
    (checked by dense sampling of each segment), end cells excluded."""
    rng = np.random.default_rng(3)
    angles = np.linspace(-np.pi, np.pi, 60, endpoint=False)
    pose = np.array([[0.013, -0.027, 0.4]])
    ranges = rng.uniform(0.5, 3.0, (1, len(angles)))
    grid = integrate_scans(None, pose, ranges, angles, max_range=10.0, resolution=RES)
    s = np.linspace(0.0, 1.0, 20001)[:, None, None]
    ends = pose[0, :2] + ranges[0, :, None] * np.column_stack([np.cos(0.4 + angles), np.sin(0.4 + angles)])
    samples = pose[0, :2] + s * (ends - pose[0, :2])
    crossed = {tuple(c) for c in grid.world_to_cell(samples.reshape(-1, 2))}
    hits = {tuple(c) for c in grid.world_to_cell(ends)}
    assert {tuple(c) for c in np.argwhere(grid.log_odds < 0)} == crossed - hits
    assert {tuple(c) for c in np.argwhere(grid.log_odds > 0)} == hits


def test_clamping_and_no_return_beams():
    poses, ranges, angles = _wall_scan()
    many = np.repeat(poses, 20, axis=0), np.repeat(ranges, 20, axis=0)
    grid = integrate_scans(None, *many, angles, max_range=10.0, resolution=RES)
    assert grid.log_odds.max() == L_MAX and grid.log_odds.min() == L_MIN
    # no return (r >= max_range or NaN): free up to free_range, no hit
    r = np.full_like(ranges, np.nan)
    r[0, ::2] = 50.0
    open_grid = integrate_scans(None, poses, r, angles, max_range=10.0, free_range=1.5, resolution=RES)
    assert not np.any(open_grid.log_odds > 0)
    free_xy = open_grid.cell_to_world(np.argwhere(open_grid.log_odds < 0))
    assert np.hypot(*(free_xy - poses[0, :2]).T).max() < 1.5 + RES
    assert np.hypot(*(free_xy - poses[0, :2]).T).max() > 1.5 - 2 * RES
    none = integrate_scans(None, poses, r, angles, max_range=10.0, free_range=0.0, resolution=RES)
    assert not np.any(none.log_odds)


def test_a_grid_grows_on_its_lattice_and_is_not_modified():
    poses, ranges, angles = _wall_scan()
    first = integrate_scans(None, poses, ranges, angles, max_range=10.0, resolution=RES)
    before = first.log_odds.copy()
    far = poses + [[-5.0, 3.0, 0.0]]
    both = integrate_scans(first, far, ranges, angles, max_range=10.0)
    assert np.array_equal(first.log_odds, before)
    shift = np.round((first.origin - both.origin) / RES).astype(int)
    assert np.allclose((first.origin - both.origin) / RES, shift)
    ny, nx = first.shape
    assert np.array_equal(both.log_odds[shift[1] : shift[1] + ny, shift[0] : shift[0] + nx] != 0, before != 0)


def test_bad_inputs_raise_input_errors():
    poses, ranges, angles = _wall_scan()
    with pytest.raises(InputError, match="ranges"):
        integrate_scans(None, poses, ranges[:, :-1], angles, max_range=10.0)
    with pytest.raises(InputError, match="poses"):
        integrate_scans(None, poses[:, :2], ranges, angles, max_range=10.0)
    with pytest.raises(InputError, match="l_free"):
        integrate_scans(None, poses, ranges, angles, max_range=10.0, l_free=0.3)


def _grid():
    rng = np.random.default_rng(0)
    poses, ranges, angles = _wall_scan()
    poses = poses + rng.normal(0, 0.05, (8, 3))
    ranges = np.repeat(ranges, 8, axis=0) + rng.normal(0, 0.02, (8, ranges.shape[1]))
    return integrate_scans(None, poses, ranges, angles, max_range=10.0, resolution=RES)


def test_map_files_round_trip(tmp_path):
    grid = _grid()
    paths = write_map(tmp_path, grid, "m")
    assert sorted(p.name for p in paths) == ["m.pgm", "m.png", "m.yaml"]
    back = read_map(tmp_path / "m.yaml")
    p = grid.probabilities()
    assert back.probabilities.shape == p.shape
    assert np.max(np.abs(back.probabilities - p)) <= 0.5 / 255 + 1e-12
    assert np.allclose(back.origin, grid.origin) and back.resolution == grid.resolution
    clear = np.abs(p - back.occupied_thresh) > 1 / 255
    again = OccupancyGrid(back.log_odds, back.resolution, back.origin)
    assert np.array_equal(again.occupied(back.occupied_thresh)[clear], grid.occupied()[clear])
    # the PNG is a valid 8-bit grayscale image of the same pixels (matplotlib reads it back)
    image = pytest.importorskip("matplotlib.image").imread(tmp_path / "m.png")
    assert np.allclose(image, read_pgm(tmp_path / "m.pgm"), atol=1e-6)


def test_ascii_pgm_and_negate(tmp_path):
    (tmp_path / "a.pgm").write_text("P2\n# comment\n3 2\n10\n0 5 10\n10 10 0\n")
    (tmp_path / "a.yaml").write_text("image: a.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 1\n")
    m = read_map(tmp_path / "a.yaml")
    assert np.allclose(m.probabilities, [[1.0, 1.0, 0.0], [0.0, 0.5, 1.0]])  # bottom row first
    assert np.allclose(m.origin, [1.0, -2.0]) and m.occupied_thresh == 0.65 and m.mode == "trinary"


@pytest.mark.parametrize(
    ("yaml", "line", "match"),
    [
        ("image: m.pgm\nresolution: 0.1\n", None, "missing key 'origin'"),
        ("image: m.pgm\nresolution: -0.1\norigin: [0, 0, 0]\n", 2, "positive number"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", 3, r"\[x, y, yaw\]"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0.3]\n", 3, "rotated"),
        ("image: m.pgm\nresolution 0.1\n", 2, "key: value"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", 4, "mode"),
        ("image: none.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", 1, "cannot read the image"),
    ],
)
def test_malformed_yaml_names_file_and_line(tmp_path, yaml, line, match):
    write_map(tmp_path, _grid(), "m")
    (tmp_path / "m.yaml").write_text(yaml)
    with pytest.raises(FormatError, match=match) as err:
        read_map(tmp_path / "m.yaml")
    assert err.value.line == line and err.value.path.endswith("m.yaml")


@pytest.mark.parametrize(
    ("pgm", "line", "match"),
    [
        (b"P6\n2 2\n255\n0000", 1, "magic"),
        (b"P5\n2 x\n255\n0000", 2, "height"),
        (b"P5\n2 2\n65535\n00000000", 3, "8-bit"),
        (b"P5\n# c\n2 2\n255\n000", 4, "3 bytes"),
        (b"P2\n2 2\n255\n0 0 0\n", 3, "integer pixels"),
    ],
)
def test_malformed_pgm_names_file_and_line(tmp_path, pgm, line, match):
    write_map(tmp_path, _grid(), "m")
    (tmp_path / "m.pgm").write_bytes(pgm)
    with pytest.raises(FormatError, match=match) as err:
        read_map(tmp_path / "m.yaml")
    assert err.value.line == line and err.value.path.endswith("m.pgm")


def test_map_agreement_of_the_reference_map_and_of_a_shifted_one():
    rng = np.random.default_rng(1)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 91)
    poses = np.column_stack([rng.uniform(-0.5, 0.5, (30, 2)), rng.uniform(-0.2, 0.2, 30)])
    ranges = (2.05 - poses[:, :1]) / np.cos(poses[:, 2:3] + angles)  # the wall x = 2.05
    ranges = np.where(ranges < 0, np.inf, ranges)
    grid = integrate_scans(None, poses, ranges, angles, max_range=6.0, resolution=RES)
    own = map_agreement(grid, poses, ranges, angles, max_range=6.0)
    assert own.agreement == 1.0 and own.coverage == 1.0 and own.occupied_cells > 10
    # the reference moved 0.35 m (3.5 cells) along x: no occupied cell is within one cell of a hit
    T = np.array([[1.0, 0.0, 0.35], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    moved = map_agreement(grid, poses, ranges, angles, T, max_range=6.0)
    assert moved.agreement == 0.0 and moved.coverage == 0.0
    # ... and taken back by the alignment, the same as the reference
    shifted = poses + [0.35, 0.0, 0.0]
    back = map_agreement(grid, shifted, ranges, angles, np.linalg.inv(T), max_range=6.0)
    assert back.agreement == 1.0 and back.coverage == 1.0


def test_map_files_refuse_bad_names():
    with pytest.raises(InputError, match="name"):
        map_files(_grid(), "../x")
