"""Pipeline ``gnss-ins``: the loosely coupled 15-state error-state EKF (``locmap.inertial.ekf``) at the IMU
rate with GNSS position updates, the non-holonomic constraint and zero-velocity updates, and the RTS smoother.

Calibration and the initial alignment come from the IMU and the receiver alone (``inertial_setup``). The
receiver's fixes are decimated to ``gnss_rate`` and fixes inside the ``outages`` windows ([start, duration]
[s] from the recording's start) are withheld; the scorer then reports the horizontal error at the end of each
window and the worst inside it (``scoring.outage_errors``). With ``holdout`` k, every k-th of the fixes left
is withheld too, and the scorer compares the antenna's estimated position with them (``holdout_rmse_m``:
for a log without a reference trajectory).

The antenna lever arm: ``lever_arm`` given [m, IMU axes], or ``select``: where the recording states one
(``metadata["lever_arm_m"]``, else the synthetic GNSS's ``synthetic_lever_arm_m``) the sign convention of
such a number is ambiguous (IMU-to-antenna or antenna-to-IMU), so both signs are run over the first
``calibration_s`` seconds and the one with the smaller median GNSS NIS is kept
(``inertial_setup.choose_lever``; the median: the receiver's errors are heavy-tailed); with none stated, 0.

The non-holonomic constraint is applied at ``nhc_rate`` (10 Hz) with ``nhc_std`` (0.1 m/s) each time: the
information per second rate / std^2 = 1000 (s/m)^2 that keeps the simulated figure-eight's Monte Carlo NEES in
its band, spread over time (the same information at 2 Hz lets the velocity wander between the updates).

The receiver's noise: ``gnss_std``, scaled up where the median GNSS NIS over the first ``calibration_s``
seconds (the lever-arm run) is above chi2(3)'s median (``gnss_inflate``), so a receiver noisier than the
default is not trusted as one of 0.25 m.

Output: a ``pose3`` Result in ``enu`` about the recording's ENU origin, at the filter's covariance epochs
(``cov_step``), the vehicle pose (``inertial_setup``: the rotation covariance converted to the right
perturbation), filtered or, with ``smooth``, smoothed. States: the IMU biases with their sigmas, the clock
offset and the mounting. The GNSS NIS values go to the NIS verdict (3 dof).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import Recording
from ..geometry import so3
from . import inertial_setup as setup
from .base import Pipeline, Result, Setting
from .kinds import FLAG, POSITIVE, AnyOf, Choice, Integer, Number, Vector, VectorList

CHI2_3_MEDIAN = 2.3659738843753377  # the median of chi-square with 3 degrees of freedom


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    _, gnss = setup.streams(rec)
    cal = setup.calibrate(rec, settings)
    frame = setup.nav_frame(rec)
    t_start = rec.span[0]
    fixes, held, windows = _fixes(gnss.t, t_start, settings)
    forward, found = setup.forward_axis(rec, settings, cal, frame)
    levers = _levers(rec, settings)
    lever, lever_nis = setup.choose_lever(rec, cal, frame, fixes, settings, forward, levers)
    scale = _r_scale(min(lever_nis.values())) if settings["gnss_inflate"] else 1.0
    opts = dict(settings, lever=lever, gnss_std=list(np.sqrt(scale) * np.asarray(settings["gnss_std"])))
    out, R_bv = setup.aided(rec, cal, forward, frame, fixes, opts, smooth=settings["smooth"])
    track = out.smoothed if settings["smooth"] else out.track
    nis = out.gnss_nis[np.isfinite(out.gnss_nis)]
    extra = setup.calibration_metrics(cal, R_bv, found)
    extra.update(
        lever_arm_m=lever.tolist(),
        lever_arm_nis=lever_nis if len(levers) > 1 else None,
        gnss_std_used=opts["gnss_std"],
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
    scoring = {"outages": windows} if windows else {}
    if held.any():
        scoring["holdout"] = {"predicted": _antenna(track, gnss.t[held], lever), "fixes": gnss["xyz"][held]}
    return setup.pose_result(
        track,
        R_bv,
        frame,
        cal,
        nis=nis,
        nis_dof=3,
        scoring=scoring,
        counters=counters,
        sections=[setup.bias_section(track, t_start)],
        extra_metrics=extra,
    )


def _fixes(t, t_start: float, settings) -> tuple[np.ndarray, np.ndarray, list]:
    """The fixes the filter uses and those withheld for scoring (bool over the gnss stream), and the outage
    windows [s]: decimated to ``gnss_rate``, none inside an outage, every ``holdout``-th of the rest held."""
    fixes = setup.decimated(t, settings["gnss_rate"])
    windows = [[t_start + a, t_start + a + d] for a, d in settings["outages"]]
    for a, b in windows:
        fixes &= (t < a) | (t > b)
    held = np.zeros(len(t), bool)
    if settings["holdout"]:
        k = settings["holdout"]
        held[np.flatnonzero(fixes)[k - 1 :: k]] = True
    return fixes & ~held, held, windows


def _antenna(track, t, lever) -> np.ndarray:
    """The antenna's ENU positions (M, 3) at times ``t`` inside the track: p interpolated, plus C l with C
    at the nearest epoch (a 0.05 s step turns a lever arm of a metre by well under a centimetre)."""
    p = np.column_stack([np.interp(t, track.t, track.p[:, i]) for i in range(3)])
    k = np.clip(np.searchsorted(track.t, t), 1, len(track.t) - 1)
    k -= (t - track.t[k - 1]) < (track.t[k] - t)
    return p + so3.quat_to_matrix(track.quat[k]) @ lever


def _r_scale(median_nis: float) -> float:
    """The factor on R that brings a calibration run's median GNSS NIS down to chi2(3)'s median, or 1 where
    it is below: a receiver noisier than stated is inflated; innovations smaller than stated (time-correlated
    receiver errors look so at 1 Hz) never shrink R."""
    return max(1.0, median_nis / CHI2_3_MEDIAN)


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
            "gnss_inflate",
            True,
            "",
            "scale gnss_std up where the calibration run's median GNSS NIS is above chi2(3)'s median",
            FLAG,
        ),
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
        Setting("nhc_std", 0.1, "m/s", "the constraint's std at each of its updates", POSITIVE),
        Setting("nhc_rate", 10.0, "Hz", "how often the constraint is applied", POSITIVE),
        Setting("zupt", False, "", "zero-velocity updates where the IMU says the vehicle stands still", FLAG),
        Setting("zupt_std", 0.02, "m/s", "zero-velocity update std", POSITIVE),
        Setting("zupt_gyro", 0.03, "rad/s", "standing still: mean gyro norm below this over 0.5 s", POSITIVE),
        Setting(
            "zupt_accel", 0.05, "m/s^2", "standing still: specific-force std below this over 0.5 s", POSITIVE
        ),
        Setting("smooth", False, "", "report the RTS-smoothed run instead of the filtered one", FLAG),
        Setting(
            "holdout",
            0,
            "",
            "withhold every k-th fix the filter would use and score the antenna's estimate on them (0: none)",
            Integer(ge=0),
        ),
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
