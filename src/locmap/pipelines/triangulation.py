"""Pipeline ``triangulation``: a snapshot pose from bearings alone to three or more known landmarks.

Epochs are gathered as for ``beacon-pose`` (the latest bearing to each landmark within ``window`` seconds),
but only the bearings are used. A bearing taken earlier becomes a virtual beacon (the chapter's variation,
``locmap.positioning.virtual``): its landmark moved by the odometry since, which needs the current heading;
the fix is therefore solved twice, first with the landmarks unmoved, then with them moved along the first
fix's heading. ``locmap.positioning.triangulation.triangulate`` refuses fixes whose geometry (robot and
landmarks near one circle) cannot support them; fixes with a predicted position sigma above
``max_position_sigma`` are refused too.
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..positioning.triangulation import triangulate
from ..positioning.virtual import virtual_beacons, virtual_bearings
from .base import Pipeline, Result, Setting
from .beacon_pose import landmark_epochs, solve_epochs
from .defaults import virtual_settings
from .kinds import NON_NEGATIVE, POSITIVE, Integer

__all__ = ["PIPELINE", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    obs = landmark_epochs(rec, settings, min_count=settings["min_landmarks"])
    loss = None if settings["loss"] == "none" else settings["loss"]
    sb0, odo, turn = (settings[k] for k in ("sigma_bearing", "odometry_noise", "heading_noise"))

    def solve(e):
        phi = virtual_bearings(e.measured, e.earlier)
        sb = e.bearing_sigma(sb0, odo, turn)
        fix = triangulate(e.landmarks, phi, sb, loss=loss)
        if np.any(e.travel > 0.0):
            vb = virtual_beacons(e.landmarks, e.earlier, fix.x[2])
            fix = triangulate(vb, phi, sb, x0=fix.x, loss=loss)
        return fix

    return solve_epochs(obs, solve, float(settings["max_position_sigma"]), progress, "triangulation")


PIPELINE = Pipeline(
    "triangulation",
    "snapshot pose from bearings alone to three or more known landmarks",
    settings=(
        Setting(
            "window",
            0.0,
            "s",
            "bearings older than this before an epoch are used as virtual beacons",
            NON_NEGATIVE,
        ),
        Setting("min_landmarks", 3, "", "distinct landmarks needed for a pose (at least 3)", Integer(ge=3)),
        Setting("sigma_bearing", 0.03, "rad", "bearing noise", POSITIVE),
        Setting(
            "odometry_noise",
            0.05,
            "m/m",
            "added to a virtual bearing's noise per metre travelled",
            NON_NEGATIVE,
        ),
        Setting(
            "max_position_sigma",
            2.0,
            "m",
            "fixes whose predicted position sigma exceeds this are refused",
            POSITIVE,
        ),
        *virtual_settings(0.3, "virtual beacons"),
    ),
    run=run,
)
