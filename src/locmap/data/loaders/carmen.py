"""CARMEN laser logs (plain or gzip) into a Recording: laser scans, raw odometry poses, corrected poses.

Messages read (one a line; ``#`` lines are comments):

- ``FLASER n r1..rn x y theta odom_x odom_y odom_theta ipc_timestamp ipc_host logger_timestamp``: a front
  laser scan, ranges [m]. The old format has no angles: as CARMEN guesses them, the scan starts at -90 deg and
  steps 1 deg for 180 or 181 beams, 0.5 deg for 360 or 361, 0.25 deg for 400 or 401, else 180 deg / (n - 1).
  So the 360-beam Freiburg 079 scans cover 180 deg in 0.5 deg steps (its PARAM
  laser_front_laser_resolution is 0.5).
- ``ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode n r1..rn m e1..em
  laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
  ipc_timestamp ipc_host logger_timestamp``: the newer front laser message, with its angles.
- ``ODOM x y theta tv rv accel ipc_timestamp ipc_host logger_timestamp``: the base's odometry pose.
- ``PARAM name value ...``: kept in ``metadata["params"]`` (value as text). Every other message type (NEFF,
  SYNC, TRUEPOS, RLASER, ...) is skipped and counted in ``metadata["skipped_messages"]``.

Streams:

- ``scans``: per scan ``angle_min``, ``angle_increment`` [rad], ``pose`` (N, 3) the laser pose the message
  carries and ``odom`` (N, 3) its odometry pose; ragged ``ranges`` [m]. FLASER and ROBOTLASER1 messages are
  merged in file order.
- ``odometry_pose``: ``x``, ``y`` [m], ``theta`` [rad], the robot's pose as its odometry integrates it, from
  the ODOM messages (from the scans' odometry fields when a log has no ODOM). In the "corrected" logs each
  laser message is echoed by an ODOM line with the corrected pose and a garbage timestamp (0 or a denormal):
  an ODOM that directly follows a laser message and repeats its pose is such an echo, dropped and counted in
  ``metadata["odometry_echoes_dropped"]``.

``groundtruth`` is the laser poses of the scans as a Trajectory. In the corrected logs these are the output of
a SLAM run (scan matching), not an independent measurement: use them as a reference, not as truth.

Times are the messages' ipc timestamps [s]. These are logging times, and the Intel log's go backwards now and
then (by up to a second); the file order is the order of events, so a time earlier than its predecessor's in
the same stream is raised to it (for scans, to 1 us after it, so that the ground truth's times strictly
increase), counted per stream in ``metadata["retimed"]``.

Each scan also carries ``odometry_increment`` (N, 3): the raw odometry motion into it from the previous
scan (``odometry_increments``), the input for laser odometry; the poses themselves are the answer.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ...errors import FormatError
from ...geometry import se2
from ..formats._text import check_tag, floats, ints, read_lines
from ..recording import Recording, Stream
from ..trajectory import Trajectory

__all__ = ["carmen_angle_increment", "load_carmen", "odometry_increments", "strictly_increasing"]


def load_carmen(path) -> Recording:
    """Read a CARMEN log (plain or gzip) into a Recording (see the module docstring)."""
    lasers, odoms, echo_of, after, params, skipped = _scan_lines(path, read_lines(path))
    if not lasers and not odoms:
        raise FormatError(path, None, "no FLASER, ROBOTLASER1 or ODOM message")
    scans, poses, odom_fields, raw_t = _laser_stream(path, lasers)
    values = floats(path, odoms, "ODOM").reshape(len(odoms), 4)
    echo = _echoes(values, echo_of, poses)
    odometry, raw_odom_t = _planar_stream(values[~echo, 3], values[~echo, :3]), values[~echo, 3]
    if not odoms:
        odometry = _planar_stream(raw_t, odom_fields)
        raw_odom_t = raw_t
    increments = odometry_increments(values[:, :3], after, echo, odom_fields)
    scans = Stream(scans.t, {**scans.fields, "odometry_increment": increments}, scans.ragged, scans.offsets)
    retimed = {"scans": _retimed(raw_t), "odometry_pose": _retimed(raw_odom_t)}
    streams = {"scans": scans, "odometry_pose": odometry}
    groundtruth = Trajectory.from_planar(scans.t, poses) if len(scans) else None
    name = Path(path).name
    for suffix in (".gz", ".log", ".clf"):
        name = name.removesuffix(suffix)
    metadata = {
        "name": name,
        "source": f"CARMEN log {Path(path).name}",
        "units": {"ranges": "m", "angles": "rad", "time": "s (logging time)"},
        "groundtruth": "the logged laser poses; in corrected logs a SLAM estimate, not an independent truth",
        "params": params,
        "skipped_messages": dict(skipped),
        "odometry_echoes_dropped": int(echo.sum()),
        "retimed": retimed,
    }
    return Recording(name, streams, groundtruth=groundtruth, metadata=metadata)


def carmen_angle_increment(n: int) -> float:
    """CARMEN's guess of the angle between beams of an old-format (FLASER) scan of ``n`` beams [rad]."""
    if n in (180, 181):
        return np.pi / 180.0
    if n in (360, 361):
        return np.pi / 360.0
    if n in (400, 401):
        return np.pi / 720.0
    return np.pi / max(n - 1, 1)


def _scan_lines(path, lines):
    """Sort the lines into laser and odometry records; note which ODOM directly follows a laser message."""
    lasers, odoms, echo_of, after = [], [], [], []
    params: dict[str, str] = {}
    skipped: Counter = Counter()
    previous_laser = -1
    for number, tokens in lines:
        tag = tokens[0]
        check_tag(path, number, tag)
        if tag == "FLASER":
            lasers.append(_flaser(path, number, tokens))
        elif tag == "ROBOTLASER1":
            lasers.append(_robotlaser(path, number, tokens))
        elif tag == "ODOM":
            if len(tokens) != 10:
                raise FormatError(path, number, f"ODOM needs 9 fields after the tag, got {len(tokens) - 1}")
            odoms.append((number, tokens[1:4] + tokens[7:8]))
            echo_of.append(previous_laser)
            after.append(len(lasers))
        elif tag == "PARAM":
            if len(tokens) < 3:
                raise FormatError(path, number, "PARAM needs a name and a value")
            params[tokens[1]] = tokens[2]
        else:
            skipped[tag] += 1
        previous_laser = len(lasers) - 1 if tag in ("FLASER", "ROBOTLASER1") else -1
    return (
        lasers,
        odoms,
        np.asarray(echo_of, dtype=np.int64),
        np.asarray(after, dtype=np.int64),
        params,
        skipped,
    )


def _flaser(path, number, tokens):
    """(line, n, angle_min, angle_increment, range tokens, 8 tokens: laser pose, odometry pose, 2 times)."""
    if len(tokens) < 2:
        raise FormatError(path, number, "FLASER needs the number of readings")
    n = int(ints(path, [(number, tokens[1:2])], "FLASER number of readings")[0, 0])
    if len(tokens) != n + 11:
        raise FormatError(
            path, number, f"FLASER with {n} readings needs {n + 10} fields, got {len(tokens) - 1}"
        )
    numeric = tokens[2 + n : 2 + n + 7] + tokens[-1:]
    return number, n, -np.pi / 2.0, carmen_angle_increment(n), tokens[2 : 2 + n], numeric


def _robotlaser(path, number, tokens):
    """As ``_flaser`` for a ROBOTLASER1 message, whose angles are in the message."""
    if len(tokens) < 10:
        raise FormatError(path, number, "ROBOTLASER1 needs 8 configuration fields and the number of readings")
    n = int(ints(path, [(number, tokens[8:9])], "ROBOTLASER1 number of readings")[0, 0])
    if len(tokens) < n + 10:
        raise FormatError(path, number, f"ROBOTLASER1 with {n} readings ends before its remission count")
    m = int(ints(path, [(number, tokens[9 + n : 10 + n])], "ROBOTLASER1 number of remissions")[0, 0])
    if len(tokens) != n + m + 24:
        raise FormatError(
            path,
            number,
            f"ROBOTLASER1 with {n} readings, {m} remissions needs {n + m + 23} fields, got {len(tokens) - 1}",
        )
    config = floats(path, [(number, tokens[2:5:2])], "ROBOTLASER1 angles")[0]
    rest = tokens[10 + n + m :]
    numeric = rest[0:6] + rest[11:12] + rest[-1:]
    return number, n, config[0], config[1], tokens[9 : 9 + n], numeric


def _laser_stream(path, lasers):
    """The scans Stream, the laser poses (N, 3), the odometry poses (N, 3) and the raw times (N,)."""
    rows = [(number, rng) for number, _, _, _, rng, _ in lasers]
    flat = [tok for _, rng in rows for tok in rng]
    ranges = _flat_floats(path, rows, flat, "range")
    numeric = floats(path, [(r[0], r[5]) for r in lasers], "laser pose and time").reshape(len(lasers), 8)
    raw_t = numeric[:, 6]
    counts = np.array([r[1] for r in lasers], dtype=np.int64)
    if np.any(ranges < 0):
        k = int(np.searchsorted(np.cumsum(counts), np.flatnonzero(ranges < 0)[0], side="right"))
        raise FormatError(path, lasers[k][0], "negative range")
    fields = {
        "angle_min": np.array([r[2] for r in lasers], dtype=float),
        "angle_increment": np.array([r[3] for r in lasers], dtype=float),
        "pose": numeric[:, 0:3],
        "odom": numeric[:, 3:6],
    }
    offsets = np.concatenate([[0], np.cumsum(counts)])
    scans = Stream(strictly_increasing(raw_t), fields, {"ranges": ranges}, offsets)
    return scans, numeric[:, 0:3], numeric[:, 3:6], raw_t


def odometry_increments(values, after, echo, odom_fields) -> np.ndarray:
    """The raw odometry motion (N, 3) [m, m, rad] into each scan from the one before (row 0: zero).

    ``values`` (M, 3) are the ODOM poses in file order, ``after`` (M,) the number of scans before each,
    ``echo`` (M,) which are resets to a scan's pose, ``odom_fields`` (N, 3) the scans' odometry poses. Where
    scan k - 1 is followed by a reset, the increment is the last ODOM before scan k relative to that reset
    (zero when none follows the reset); otherwise scan k's odometry field relative to scan k - 1's."""
    n = len(odom_fields)
    ref, last = odom_fields.copy(), odom_fields.copy()
    reset = after[echo] - 1
    ref[reset] = values[echo]
    inside = reset + 1 < n
    last[reset[inside] + 1] = values[echo][inside]  # no ODOM after the reset: no motion
    later = ~echo & np.isin(after - 1, reset) & (after < n)
    last[after[later]] = values[later]  # in file order, so the last one before scan k stays
    out = np.zeros((n, 3))
    if n > 1:
        out[1:] = se2.relative(ref[:-1], last[1:])
    return out


def _echoes(values, echo_of, laser_poses) -> np.ndarray:
    """Which ODOM records (M,) directly follow a laser message and repeat its pose."""
    echo = echo_of >= 0
    echo[echo] = np.all(values[echo, :3] == laser_poses[echo_of[echo]], axis=1)
    return echo


def strictly_increasing(raw_t, step: float = 1e-6) -> np.ndarray:
    """``raw_t`` with each time not later than its predecessor's raised to ``step`` [s] after it, so that
    the scan times (and the ground truth at them) strictly increase."""
    t = np.array(raw_t, dtype=float)
    for i in np.flatnonzero(np.diff(t) <= 0) + 1:  # few: the raised times are a handful per log
        t[i] = max(t[i], t[i - 1] + step)
    return t


def _planar_stream(raw_t, poses) -> Stream:
    t = np.maximum.accumulate(raw_t) if len(raw_t) else raw_t
    return Stream(t, {"x": poses[:, 0], "y": poses[:, 1], "theta": poses[:, 2]})


def _retimed(raw_t) -> int:
    """How many times in ``raw_t`` are earlier than an earlier one."""
    if len(raw_t) < 2:
        return 0
    return int(np.sum(raw_t[1:] < np.maximum.accumulate(raw_t)[:-1]))


def _flat_floats(path, rows, flat, what) -> np.ndarray:
    try:
        a = np.array(flat, dtype=float)
        ok = bool(np.all(np.isfinite(a)))
    except ValueError:
        ok = False
    if not ok:
        floats(path, [(number, [tok]) for number, toks in rows for tok in toks], what)
    return a
