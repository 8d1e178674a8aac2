"""Pipeline ``gnss-ins``: the loosely coupled 15-state error-state EKF (``locmap.inertial.ekf``) at the IMU
rate with GNSS position updates, the non-holonomic constraint and zero-velocity updates, and the RTS smoother.

Calibration and the initial alignment come from the IMU and the receiver alone (``inertial_setup``). The
receiver's fixes are decimated to ``gnss_rate`` and fixes inside the ``outages`` windows ([start, duration]
[s] from the recording's start) are withheld; the scorer then reports the horizontal error at the end of each
window and the worst inside it (``scoring.outage_errors``).

The antenna lever arm: ``lever_arm`` given [m, IMU axes], or ``select``: where the recording states one
(``metadata["lever_arm_m"]``, else the synthetic GNSS's ``synthetic_lever_arm_m``) the sign convention of
such a number is ambiguous (IMU-to-antenna or antenna-to-IMU), so both signs are run over the first
``calibration_s`` seconds and the one with the smaller median GNSS NIS is kept
(``inertial_setup.choose_lever``; the median: the receiver's errors are heavy-tailed); with none stated, 0.

Output: a ``pose3`` Result in ``enu`` about the recording's ENU origin, at the filter's covariance epochs
(``cov_step``), the vehicle pose (``inertial_setup``: the rotation covariance converted to the right
perturbation), filtered or, with ``smooth``, smoothed. States: the IMU biases with their sigmas, the clock
offset and the mounting. The GNSS NIS values go to the NIS verdict (3 dof).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from . import inertial_setup as setup
from .base import Pipeline, Result, Setting
from .kinds import FLAG, POSITIVE, AnyOf, Choice, Number, Vector, VectorList


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    _, gnss = setup.streams(rec)
    cal = setup.calibrate(rec, settings)
    frame = setup.nav_frame(rec)
    fixes = setup.decimated(gnss.t, settings["gnss_rate"])
    t_start = rec.span[0]
    windows = [[t_start + a, t_start + a + d] for a, d in settings["outages"]]
    for a, b in windows:
        fixes &= (gnss.t < a) | (gnss.t > b)
    forward, found = setup.forward_axis(rec, settings, cal, frame)
    lever, lever_nis = setup.choose_lever(rec, cal, frame, fixes, settings, forward, _levers(rec, settings))
    opts = dict(settings, lever=lever)
    out, R_bv = setup.aided(rec, cal, forward, frame, fixes, opts, smooth=settings["smooth"])
    track = out.smoothed if settings["smooth"] else out.track
    nis = out.gnss_nis[np.isfinite(out.gnss_nis)]
    extra = setup.calibration_metrics(cal, R_bv, found)
    extra.update(
        lever_arm_m=lever.tolist(),
        lever_arm_nis=lever_nis,
        gnss_nis_mean=float(np.mean(nis)) if len(nis) else None,
        gnss_accepted=float(np.mean(out.accepted)) if len(nis) else None,
        estimate="smoothed" if settings["smooth"] else "filtered",
    )
    counters = {
        "imu_samples": int(len(rec["imu"])),
        "gnss_fixes_used": int(np.count_nonzero(fixes)),
        "gnss_rejected": int(np.count_nonzero(~out.accepted)),
        "nhc_updates": out.nhc_updates,
        "zupt_updates": out.zupt_updates,
    }
    return setup.pose_result(
        track,
        R_bv,
        frame,
        cal,
        nis=nis,
        nis_dof=3,
        scoring={"outages": windows} if windows else {},
        counters=counters,
        sections=[setup.bias_section(track, t_start)],
        extra_metrics=extra,
    )


def _levers(rec, opts) -> dict:
    """The lever arm candidates: the one given, both signs of the one the recording states, or zero."""
    given = opts["lever_arm"]
    if given != "select":
        return {"given": np.asarray(given, dtype=float)}
    stated = rec.metadata.get("lever_arm_m", rec.metadata.get("synthetic_lever_arm_m"))
    if stated is None:
        return {"0": np.zeros(3)}
    return {"+stated": np.asarray(stated, dtype=float), "-stated": -np.asarray(stated, dtype=float)}


PIPELINE = Pipeline(
    "gnss-ins",
    "GNSS-aided inertial navigation: 15-state error-state EKF at the IMU rate, NHC, ZUPT, RTS smoother",
    settings=(
        *setup.CALIBRATION,
        Setting("calibration_s", 60.0, "s", "the window of the lever arm's choice", POSITIVE),
        Setting("gnss_rate", 1.0, "Hz", "receiver fixes used at most this often", POSITIVE),
        Setting("gnss_std", [0.25, 0.25, 0.5], "m", "receiver fix std east, north, up", Vector(3, gt=0.0)),
        Setting(
            "gate", 0.9999, "", "chi-square gate probability of the GNSS updates", Number(gt=0.0, lt=1.0)
        ),
        Setting(
            "lever_arm",
            "select",
            "m",
            "GNSS antenna in IMU axes; select: the sign of the recording's stated one by GNSS NIS (none: 0)",
            AnyOf(Choice("select"), Vector(3)),
        ),
        Setting("nhc", True, "", "non-holonomic constraint: no lateral vehicle velocity", FLAG),
        Setting("nhc_vertical", False, "", "the constraint also holds the vertical vehicle velocity", FLAG),
        Setting("nhc_std", 0.05, "m/s", "the constraint's std", POSITIVE),
        Setting("nhc_rate", 2.0, "Hz", "how often the constraint is applied", POSITIVE),
        Setting("zupt", False, "", "zero-velocity updates where the IMU says the vehicle stands still", FLAG),
        Setting("zupt_std", 0.02, "m/s", "zero-velocity update std", POSITIVE),
        Setting("zupt_gyro", 0.03, "rad/s", "standing still: mean gyro norm below this over 0.5 s", POSITIVE),
        Setting(
            "zupt_accel", 0.05, "m/s^2", "standing still: specific-force std below this over 0.5 s", POSITIVE
        ),
        Setting("smooth", False, "", "report the RTS-smoothed run instead of the filtered one", FLAG),
        Setting(
            "outages",
            [],
            "s",
            "GNSS outages simulated: [start, duration] pairs from the recording's start",
            VectorList(Vector(2, ge=0.0)),
        ),
    ),
    run=run,
)
