"""Pipeline ``strapdown``: pure strapdown mechanization (``locmap.inertial.mechanization``) from the initial
alignment, with no aiding after it: the drift of free inertial navigation.

The calibration and the initial state are those of ``gnss-ins`` (``inertial_setup``: clock offset, up axis,
gyro bias over the static window, heading from the receiver's course, position from the receiver at the
start; the forward axis, where not given, from the velocity mechanized from rest as the vehicle starts).
After that the IMU alone is integrated; the error covariance is propagated alongside (the filter with no
updates), so the scorer's NEES tells whether the stated noise explains the drift. ``duration`` limits the
run (free inertial drift grows with t^3: minutes are plenty).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from . import inertial_setup as setup
from .base import Pipeline, Result, Setting
from .kinds import POSITIVE


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    _, gnss = setup.streams(rec)
    cal = setup.calibrate(rec, settings)
    frame = setup.nav_frame(rec)
    forward, found = setup.forward_axis(rec, settings, cal, frame)
    opts = dict(settings, lever=np.zeros(3))
    until = None if settings["duration"] is None else rec["imu"].t[0] + cal.offset + settings["duration"]
    free = dict(opts, nhc=False, zupt=False)
    out, R_bv = setup.aided(rec, cal, forward, frame, np.zeros(len(gnss), bool), free, until=until)
    return setup.pose_result(
        out.track,
        R_bv,
        frame,
        cal,
        scoring={"drift": True},
        counters={"imu_samples": int(len(rec["imu"]))},
        extra_metrics=setup.calibration_metrics(cal, R_bv, found),
    )


PIPELINE = Pipeline(
    "strapdown",
    "free strapdown inertial navigation from an initial alignment (no aiding): the drift",
    settings=(
        *setup.CALIBRATION,
        Setting(
            "duration", None, "s", "integrate this long from the start; null: the whole recording", POSITIVE
        ),
    ),
    run=run,
)
