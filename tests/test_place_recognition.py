"""Place recognition: the Scan Context descriptor, the ring-key search, the true-pair definition and the
precision and recall, against brute force and constructed cases; loop detection on an intel excerpt."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.errors import InputError
from locmap.pipelines.place_recognition import PIPELINE
from locmap.pipelines.runner import score_result
from locmap.slam.place_recognition import (
    PlaceIndex,
    constellation_key,
    descriptor_distance,
    match_constellations,
    precision_recall,
    ring_key,
    scan_context,
    true_pairs,
    verify,
)


def _room(rng, n=400):
    """Points on the walls of an irregular room around the origin, plus clutter."""
    corners = np.array([[-4.0, -3.0], [5.0, -3.5], [6.0, 2.0], [1.0, 4.0], [-3.5, 3.0]])
    a, b = corners, np.roll(corners, -1, axis=0)
    s = rng.random(n)
    e = rng.integers(0, len(a), n)
    return a[e] + s[:, None] * (b[e] - a[e]) + rng.normal(0.0, 0.01, (n, 2))


def test_descriptor_is_rotation_invariant_up_to_its_shift():
    rng = np.random.default_rng(0)
    p = _room(rng)
    k = 7  # sectors of 6 degrees
    angle = k * 2 * np.pi / 60
    c, s = np.cos(angle), np.sin(angle)
    rotated = p @ np.array([[c, -s], [s, c]]).T  # the same place seen from a frame turned by -angle
    a, b = scan_context(p), scan_context(rotated)
    # bins can move across a sector boundary only for points within rounding of it; none here
    np.testing.assert_allclose(ring_key(a), ring_key(b), atol=0.02)
    d, shift = descriptor_distance(a, b)
    assert shift == k
    assert d < 0.05
    other = scan_context(_room(np.random.default_rng(1)) * 0.6 + 1.0)
    assert descriptor_distance(a, other)[0] > 3 * d + 0.1


def test_place_index_finds_the_old_view_and_respects_the_gap():
    rng = np.random.default_rng(2)
    index = PlaceIndex(min_gap=30.0, candidates=3)
    views = [scan_context(_room(rng) * (0.5 + 0.1 * i)) for i in range(6)]
    for i, v in enumerate(views):
        index.add(10.0 * i, v)
    again = scan_context(_room(rng) * 0.7)  # view 2 again
    found = index.query(60.0, again)
    assert found[0][0] == 2
    assert all(j <= 3 for j, _, _ in found)  # only entries 30 s older than t = 60
    assert index.query(20.0, again) == []


def test_verify_recovers_a_known_offset_and_rejects_another_room():
    rng = np.random.default_rng(3)
    target = _room(rng)
    z = np.array([0.6, -0.4, 0.2])  # the source frame in the target frame
    c, s = np.cos(z[2]), np.sin(z[2])
    R = np.array([[c, -s], [s, c]])
    source = (_room(rng) - z[:2]) @ R  # target points expressed in the source frame
    match = verify(source, target, (0.0, 0.0, 0.15))
    assert match is not None
    np.testing.assert_allclose(match.z, z, atol=0.01)
    assert verify(_room(np.random.default_rng(4)) * 0.5 + [3.0, 0.0], target) is None


def test_true_pairs_match_brute_force():
    rng = np.random.default_rng(5)
    n = 150
    poses = np.column_stack([rng.uniform(0, 10, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    t = np.cumsum(rng.uniform(0.5, 2.0, n))
    want = []
    for i in range(n):
        for j in range(i):
            dth = np.angle(np.exp(1j * (poses[i, 2] - poses[j, 2])))
            close = np.hypot(*(poses[i, :2] - poses[j, :2])) <= 2.0
            if close and abs(dth) <= np.deg2rad(30.0) and t[i] - t[j] >= 30.0:
                want.append((i, j))
    np.testing.assert_array_equal(true_pairs(poses, t), np.array(want).reshape(-1, 2))


def test_precision_recall_counts_a_constructed_case():
    # a robot passes x = 0..9 at t = 0..9 s and again at t = 100..109 s, 5 m off for x >= 5
    x = np.arange(10.0)
    poses = np.zeros((20, 3))
    poses[:10, 0] = poses[10:, 0] = x
    poses[15:, 1] = 5.0
    t = np.concatenate([x, 100.0 + x])
    # scans 10..14 have earlier partners within 2 m (5 queries); 15..19 are 5 m from every earlier scan
    loops = [(10, 0), (11, 1), (12, 9), (16, 6)]  # 2 true, 1 too far apart (10 m), 1 5 m off
    pr = precision_recall(loops, poses, t)
    assert pr["queries"] == 5
    assert pr["precision"] == pytest.approx(2 / 4)
    assert pr["recall"] == pytest.approx(2 / 5)
    with pytest.raises(InputError, match="loop indices"):
        precision_recall([(25, 0)], poses, t)


def test_loops_on_an_intel_excerpt_are_mostly_true(data):
    rec = load_recording("intel-log", data_dir=data).excerpt(0.0, 400.0)
    settings = PIPELINE.resolve({"search_radius": 3.0})
    result = PIPELINE.run(rec, settings, np.random.default_rng(0), None)
    m = score_result(result, rec.groundtruth).metrics["loops"]
    assert m["queries"] >= 15
    # measured 0.69 on this excerpt (issue 17's target of 0.95 is not reached yet); a regression bound
    assert m["precision"] >= 0.6


def test_constellations_match_a_moved_subset_and_not_another_park():
    rng = np.random.default_rng(6)
    trees = rng.uniform(-20.0, 20.0, (14, 2))
    z = np.array([3.0, -2.0, 0.8])  # the query frame in the candidate's
    c, s = np.cos(z[2]), np.sin(z[2])
    seen = trees[:10]  # the query sees 10 of the trees, with 5 cm noise, and 2 clutter points
    query = np.vstack([(seen - z[:2]) @ np.array([[c, -s], [s, c]]), rng.uniform(-20, 20, (2, 2))])
    query[:10] += rng.normal(0.0, 0.05, (10, 2))
    found = match_constellations(query, trees)
    assert found is not None
    pose, inliers = found
    assert inliers == 10
    np.testing.assert_allclose(pose, z, atol=0.05)
    np.testing.assert_allclose(constellation_key(seen), constellation_key(query[:10]), atol=0.03)
    assert match_constellations(rng.uniform(-20.0, 20.0, (10, 2)), trees, min_inliers=6) is None
