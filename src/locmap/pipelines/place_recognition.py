"""The ``place-recognition`` pipeline: loop detection over a recording's laser scans, scored against the
reference poses by precision and recall (``slam.place_recognition``).

The scans are first registered into laser odometry (``laser_odometry.register_scans``, from the raw odometry
increments only), which stitches each scan's last ``stitch`` predecessors into a local cloud in its frame.
Each scan k queries the earlier scans by two searches: its Scan Context descriptor's nearest ring keys
(``PlaceIndex``, ranked by the descriptor distance; ICP starts from the descriptor's heading), and, with
``search_radius`` > 0, the scans the current estimate places within that radius (ICP starts from their
estimated relative pose). Candidates at least ``min_gap`` older are verified by ICP of scan k's cloud onto the
candidate's cloud (its ``stitch`` neighbours on either side); a verified match whose measured offset is
within ``max_offset`` and ``max_angle`` (the place's extent) is a loop.

The Result is the laser odometry (frame ``odom``, alignment ``origin``); the loops go to ``loops.csv`` (i, j,
x, y, theta, fitness, rmse) and to the scorer (``scoring["loops"]``), which reports precision and recall.
"""

from __future__ import annotations

import io

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..geometry import se2
from ..slam.place_recognition import Loop, PlaceIndex, scan_context, verify
from . import laser_odometry
from .base import Pipeline, Result
from .defaults import PLACE_RECOGNITION


class Front:
    """The scans' clouds, their laser-odometry poses and the loop search over them (module docstring)."""

    def __init__(self, rec: Recording, settings: dict, progress):
        if "scans" not in rec:
            raise SettingsError(f"recording {rec.name!r} has no laser scans")
        scans = rec["scans"]
        self.t, self.settings = np.asarray(scans.t, dtype=float), settings
        guesses = laser_odometry.odometry_increments(rec, settings)
        self.clouds = [laser_odometry.scan_cloud(scans, k, settings) for k in range(len(scans))]
        self.odometry, _, self.step_covs, self.counts = laser_odometry.register_scans(
            self.clouds, guesses, settings, progress
        )
        self.index = PlaceIndex(
            settings["min_gap"], settings["candidates"], int(round(settings["max_angle"] / (2 * np.pi / 60)))
        )
        self.verified = 0

    def stitched(self, k: int, before: int, after: int) -> np.ndarray:
        """Scans k - before .. k + after in scan k's frame by the laser odometry."""
        parts = []
        for m in range(max(0, k - before), min(len(self.clouds), k + after + 1)):
            T = se2.to_matrix(se2.relative(self.odometry[k], self.odometry[m]))
            parts.append(self.clouds[m] @ T[:2, :2].T + T[:2, 2])
        return np.concatenate(parts)

    def detect(self, k: int, estimate: np.ndarray) -> list[Loop]:
        """Loops of scan k with earlier scans, ``estimate`` (>= k + 1, 3) the current poses."""
        s = self.settings
        source = self.stitched(k, int(s["stitch"]), 0)
        desc = scan_context(source, 20, 60, float(s["descriptor_radius"]))
        tries = [(j, (0.0, 0.0, shift * 2 * np.pi / 60)) for j, _, shift in self.index.query(self.t[k], desc)]
        tries = tries[: int(s["verify"])] + self._near(k, estimate)
        self.index.add(self.t[k], desc)
        loops, seen = [], set()
        for j, init in tries:
            if j in seen or len(loops) >= int(s["max_loops"]):
                continue
            seen.add(j)
            self.verified += 1
            match = verify(
                source,
                self.stitched(j, int(s["stitch"]), int(s["stitch"])),
                init,
                max_distance=float(s["verify_distance"]),
                min_fitness=float(s["min_fitness"]),
                max_rmse=float(s["max_rmse"]),
            )
            z = None if match is None else match.z
            if z is not None and np.hypot(z[0], z[1]) <= s["max_offset"] and abs(z[2]) <= s["max_angle"]:
                loops.append(Loop(k, j, match))
        return loops

    def _near(self, k: int, estimate: np.ndarray) -> list:
        """Up to ``verify`` scans at least ``min_gap`` older within ``search_radius`` of scan k's estimate,
        nearest first, with their estimated relative poses."""
        radius = float(self.settings["search_radius"])
        old = int(np.searchsorted(self.t, self.t[k] - float(self.settings["min_gap"]), side="right"))
        if radius <= 0 or old == 0:
            return []
        d = np.hypot(*(estimate[:old, :2] - estimate[k, :2]).T)
        near = np.flatnonzero(d < radius)
        near = near[np.argsort(d[near])][: int(self.settings["verify"])]
        return [(int(j), se2.relative(estimate[j], estimate[k])) for j in near]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Loop detection over ``rec``'s scans (see the module docstring)."""
    front = Front(rec, settings, progress)
    loops = [loop for k in range(len(front.t)) for loop in front.detect(k, front.odometry)]
    pairs = np.array([(lp.i, lp.j) for lp in loops], dtype=np.int64).reshape(-1, 2)
    return Result(
        front.t,
        front.odometry,
        np.full((len(front.t), 3, 3), np.nan),
        frame="odom",
        alignment="origin",
        scoring={"loops": pairs.tolist()},
        counters={"scans": len(front.t), "verified": front.verified, "loops": len(loops), **front.counts},
        files={"loops.csv": loops_csv(loops)},
    )


def loops_csv(loops) -> bytes:
    """The loops as CSV text: i, j, x, y, theta (scan i's pose in scan j's frame), fitness, rmse."""
    out = io.StringIO()
    out.write("i,j,x,y,theta,fitness,rmse\n")
    for lp in loops:
        z = lp.match.z
        out.write(
            f"{lp.i},{lp.j},{z[0]:.6f},{z[1]:.6f},{z[2]:.6f},{lp.match.fitness:.4f},{lp.match.rmse:.5f}\n"
        )
    return out.getvalue().encode()


PIPELINE = Pipeline(
    "place-recognition",
    "Laser loop detection: Scan Context ring-key search, ICP verification, precision and recall",
    settings=(*laser_odometry.PIPELINE.settings, *PLACE_RECOGNITION),
    run=run,
)
