"""CMU Plaza range-only runs (Djugash and Singh; the files as shipped with GTSAM's examples).

A Plaza folder holds one or more runs ``<RUN>`` (``Plaza1``, ``Plaza2``, ...), each as three files:

- ``<RUN>_DR.txt``: time [s], distance increment [m], heading increment [rad] -> stream ``increments``
  (``distance``, ``dtheta``: travel and heading change since the previous event).
- ``<RUN>_TD.txt``: time [s], sender id, beacon id, range [m] -> stream ``beacons`` (``id`` = beacon id,
  ``range``, and ``sender``, the id of the robot's radio). The file is not quite in time order (Plaza1 has
  two backward jumps); the loader sorts it stably by time and counts the backward jumps in
  ``metadata["ranges_reordered"]``.
- ``<RUN>_.mat``: ``GT`` (time, x, y, theta) -> ground truth, ``TL`` (beacon id, x, y) -> the beacon map.

The odometry file gets the repair rule of log glitches (``locmap.data.disk.sort_times``: stamps out of order
by at most 1 s sorted by time, counted in ``metadata["times_repaired"]``); the range file's reordering is not
a glitch but how it was merged (Plaza1 jumps back 64 s), so it is sorted whatever the jump.

All times are seconds of the run's one clock. A NaN or an infinity is a FormatError naming the file and the
line (text files) or the variable and index (``.mat``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import FormatError, SettingsError
from ..disk import check_integers, read_table, sort_times
from ..recording import LandmarkMap, Recording, Stream
from ..trajectory import Trajectory
from ._choice import choose
from .matfile import check_finite, load_mat

__all__ = ["load_plaza", "plaza_runs"]

_RUN_FILE = re.compile(r"(.+)_DR\.txt\Z")


def load_plaza(folder, run: str | None = None) -> Recording:
    """Run ``run`` (e.g. ``"Plaza2"``) of a Plaza folder; a folder holding one run needs no ``run``."""
    folder = Path(folder)
    run = choose(folder, plaza_runs(folder), run, "run", "not a Plaza folder (no <RUN>_DR.txt file)")
    for suffix in ("_TD.txt", "_.mat"):
        if not (folder / f"{run}{suffix}").is_file():
            raise SettingsError(f"{folder}: run {run} lacks its file {run}{suffix}")

    dr_path = folder / f"{run}_DR.txt"
    dr, repaired = sort_times(dr_path, read_table(dr_path, 3), 0, "#")
    td_path = folder / f"{run}_TD.txt"
    td = read_table(td_path, 4)
    check_integers(td_path, td[:, 1:3], "expected integer ids", 0, "#")
    reordered = int(np.sum(np.diff(td[:, 0]) < 0))
    td = td[np.argsort(td[:, 0], kind="stable")]
    gt, tl = _read_mat(folder / f"{run}_.mat")

    streams = {
        "increments": Stream(dr[:, 0], {"distance": dr[:, 1], "dtheta": dr[:, 2]}),
        "beacons": Stream(
            td[:, 0],
            {"id": td[:, 2].astype(np.int64), "range": td[:, 3], "sender": td[:, 1].astype(np.int64)},
        ),
    }
    metadata = {
        "platform": "plaza",
        "source": "CMU Plaza (range-only)",
        "run": run,
        "path": str(folder),
        "clock": "seconds of the run's clock",
        "ranges_reordered": reordered,
        "times_repaired": {dr_path.name: repaired} if repaired else {},
        "units": {"distance": "m", "dtheta": "rad", "range": "m"},
    }
    beacons = LandmarkMap(tl[:, 0].astype(np.int64), tl[:, 1:3])
    groundtruth = Trajectory.from_planar(gt[:, 0], gt[:, 1:4])
    return Recording(run, streams, None, beacons, groundtruth, metadata)


def plaza_runs(folder) -> list[str]:
    """The run names in a Plaza folder (those with a ``<RUN>_DR.txt``), in natural order."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    runs = [m.group(1) for p in folder.iterdir() if (m := _RUN_FILE.match(p.name))]
    return sorted(runs, key=lambda r: [int(x) if x.isdigit() else x for x in re.split(r"(\d+)", r)])


def _read_mat(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``GT`` (N, 4) and ``TL`` (M, 3) of a run's .mat file, checked."""
    m = load_mat(path, ("GT", "TL"))
    out = []
    for name, ncols in (("GT", 4), ("TL", 3)):
        a = np.asarray(m[name])
        if a.dtype.kind not in "iuf" or a.ndim != 2 or a.shape[1] != ncols:
            raise FormatError(path, None, f"variable {name} must be a numeric N x {ncols} matrix")
        check_finite(path, name, a)
        out.append(a.astype(float))
    gt, tl = out
    if np.any(np.diff(gt[:, 0]) < 0):
        raise FormatError(path, None, "GT times must be non-decreasing")
    return gt, tl
