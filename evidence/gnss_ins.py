"""Evidence for locmap.inertial on the Canadian Planetary rover, run 3: the error-state EKF over the whole run
with the real receiver's fixes, scored against the reference pose, and simulated GNSS outages.

The filter's calibration comes from the IMU and the receiver alone: the IMU's clock offset (gyro yaw rate
against the receiver's course rate), its up axis (gravity over the first static second), its forward axis
(the candidate with the smallest GNSS NIS over the first minute; the margin is small, see the printout),
the initial heading (course over ground), its noise (the IMU's spread while driving), the receiver's noise
(GNSS NIS mean 3). The reference pose scores, and checks the mounting. One choice rests on it: the antenna
lever arm is the .mat's ``larm`` negated (read as antenna-to-IMU in IMU axes: 0.51 m ahead, 0.16 m right),
as the GNSS NIS cannot tell the signs apart and only the negated one brings the receiver's along-track
offset, the "1.4 s lag" against the reference (0.51 m at 0.35 m/s), out (0.68 m horizontal, +larm 1.29 m).

Run: python evidence/gnss_ins.py  (uses LOCMAP_DATA or ../shared/data; about a minute)
"""

from __future__ import annotations

import time

import numpy as np

from locmap.data.datasets import load_recording
from locmap.geometry import so3
from locmap.geometry.angles import wrap
from locmap.inertial import GnssIns, ImuNoise, NavFrame, NavState, course_at, run_aided, static_alignment
from locmap.inertial.calibration import (
    clock_offset,
    course_rate,
    horizontal_candidates,
    up_axis,
    vehicle_axes,
)

STATIC_S = 1.0  # the rover stands still for the IMU's first second only
COURSE_SPAN_S = 8.0  # course-rate smoothing: the receiver's 20 Hz fixes are too noisy for less
GNSS_STD = np.array([0.25, 0.25, 0.5])  # receiver fix std [m] east, north, up: GNSS NIS mean 2.97 at 1 Hz
NHC_STD, NHC_RATE = 0.05, 2.0  # lateral vehicle velocity 0 +- 0.05 m/s, twice a second
GYRO_BIAS_WALK, ACCEL_BIAS_WALK = 1e-5, 1e-3  # [rad/s/sqrt(s)], [m/s^2/sqrt(s)]
OUTAGES = ((166.0, 196.0), (166.0, 226.0))  # [s after the first reference pose]


def calibrate(rec, verbose=True):
    """Clock offset, up axis, gyro bias and noise of the IMU, from the IMU and the receiver only."""
    imu, gnss = rec["imu"], rec["gnss"]
    n_static = int(STATIC_S * 200)
    up = up_axis(imu["accel"][:n_static])
    grid, rate = course_rate(gnss.t, gnss["xyz"], min_speed=0.1, span=COURSE_SPAN_S)
    n = int(COURSE_SPAN_S * 200)
    yaw_rate = imu["gyro"] @ up
    smooth = np.convolve(np.convolve(yaw_rate, np.ones(n) / n, "same"), np.ones(n) / n, "same")
    clock = clock_offset(imu.t, smooth, grid, rate, (-10.0, 10.0))
    moving = slice(n_static, None)
    noise = ImuNoise(
        accel_noise=float(np.mean(imu["accel"][moving].std(0))) / np.sqrt(200.0),
        gyro_noise=float(np.mean(imu["gyro"][moving].std(0))) / np.sqrt(200.0) * 0.5,
        accel_bias_walk=ACCEL_BIAS_WALK,
        gyro_bias_walk=GYRO_BIAS_WALK,
    )
    if verbose:
        print(f"IMU up axis (gravity over the first {STATIC_S:.0f} s): {np.round(up, 4)}")
        print(
            f"IMU clock offset against the receiver's course rate: {clock.offset:+.3f} s "
            f"(correlation {clock.correlation:.3f}); the IMU's t = 0 is UNIX {imu.t[0] + clock.offset:.3f}"
        )
        a, g = noise.accel_noise, noise.gyro_noise
        print(f"IMU noise while driving: {a:.4f} m/s/sqrt(s), {g:.5f} rad/sqrt(s)")
    return {"up": up, "offset": clock.offset, "noise": noise, "n_static": n_static, "clock": clock}


def initial_yaw(rec, cal, t_course=3.0):
    """ENU yaw of the vehicle's forward axis at the IMU's start: the receiver's course over 3 s around
    ``t_course`` s in, less the gyro's turn since the start."""
    imu, gnss = rec["imu"], rec["gnss"]
    t_imu = imu.t + cal["offset"]
    t_c = t_imu[0] + t_course
    turned = float(np.sum(imu["gyro"][: np.searchsorted(t_imu, t_c)] @ cal["up"]) / 200.0)
    return wrap(course_at(gnss.t, gnss["xyz"], t_c) - turned)


def make_filter(rec, cal, forward, frame):
    imu = rec["imu"]
    n = cal["n_static"]
    R_bv = vehicle_axes(cal["up"], forward)
    yaw = initial_yaw(rec, cal)
    a = static_alignment(imu["gyro"][:n], imu["accel"][:n], yaw, frame, forward=R_bv[:, 0])
    t0 = imu.t[0] + cal["offset"]
    p0 = np.array([np.interp(t0, rec["gnss"].t, rec["gnss"]["xyz"][:, i]) for i in range(3)])
    sigma = np.r_[[1.0] * 3, [0.2] * 3, np.radians([2.0, 2.0, 10.0]), [0.05] * 3, [2e-3] * 3]
    state = NavState(p0, np.zeros(3), a.R)
    return GnssIns(frame, state, np.diag(sigma**2), cal["noise"], t0=t0 - 0.005, bg=a.bg, record=True), R_bv


def run(rec, cal, forward, fix_keep=None, until=None, smooth=False, lever=None, every=20, nhc=None):
    frame = NavFrame(*rec.metadata["enu_origin"], earth_rate=False)
    filt, R_bv = make_filter(rec, cal, forward, frame)
    imu, gnss = rec["imu"], rec["gnss"]
    t = imu.t + cal["offset"]
    fix = np.arange(len(gnss)) % every == 0  # every 20th: 1 Hz
    if fix_keep is not None:
        fix &= fix_keep
    end = t[-1] if until is None else until
    k = t <= end
    fix &= gnss.t <= end
    lever = np.zeros(3) if lever is None else lever
    return run_aided(
        filt, t[k], imu["gyro"][k], imu["accel"][k], gnss.t[fix], gnss["xyz"][fix], np.diag(GNSS_STD**2),
        lever=lever, nhc_std=(nhc or (NHC_STD, NHC_RATE))[0], nhc_rate=(nhc or (NHC_STD, NHC_RATE))[1],
        R_body_vehicle=R_bv, nhc_rows=(1,), smooth=smooth,
    ), R_bv  # fmt: skip


def choose_forward(rec, cal, verbose=True):
    """The horizontal body axis with the smallest mean GNSS NIS over the first minute."""
    best = None
    for cand in horizontal_candidates(cal["up"]):
        out, _ = run(rec, cal, cand, until=rec["imu"].t[0] + cal["offset"] + 60.0)
        score = float(np.nanmean(out.gnss_nis))
        if verbose:
            print(f"  forward axis {cand.astype(int)}: mean GNSS NIS {score:9.2f} over the first 60 s")
        if best is None or score < best[0]:
            best = (score, cand)
    return best[1]


def score(rec, track, R_bv, shift=0.0):
    """Position errors (N, 3) and heading errors (N,) [rad] against the reference at its times (+ shift)."""
    gt = rec.groundtruth
    tq = gt.t + shift
    inside = (tq >= track.t[0]) & (tq <= track.t[-1])
    tq = tq[inside]
    p = np.column_stack([np.interp(tq, track.t, track.p[:, i]) for i in range(3)])
    k = np.clip(np.searchsorted(track.t, tq), 0, len(track.t) - 1)
    R = so3.quat_to_matrix(track.quat[k]) @ R_bv
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return gt.t[inside], p - gt.xyz[inside], wrap(yaw - gt.planar[inside, 2])


def rmse(e):
    return float(np.sqrt(np.mean(np.sum(np.atleast_2d(e) ** 2, axis=-1))))


def reference_mounting(rec, offset):
    """R_ref_imu by Procrustes of the reference's body rates on the gyro's: a check of the calibration."""
    from scipy.spatial.transform import Rotation

    gt, imu = rec.groundtruth, rec["imu"]
    t = imu.t + offset
    rot = so3.to_scipy(gt.quat)
    rates = (rot[:-1].inv() * rot[1:]).as_rotvec() / np.diff(gt.t)[:, None]
    k = np.searchsorted(t, gt.t)
    gyro = np.array([imu["gyro"][a:b].mean(0) for a, b in zip(k[:-1], k[1:], strict=True)])
    return Rotation.align_vectors(rates, gyro)[0].as_matrix()


def report(label, rec, out, R_bv, cpu):
    span = out.track.t[-1] - out.track.t[0]
    nis = out.gnss_nis[np.isfinite(out.gnss_nis)]
    print(f"\n{label}: {cpu:.2f} s CPU for {span:.0f} s, realtime factor {span / cpu:.0f}")
    print(f"  GNSS NIS mean {nis.mean():.2f} (chi2(3): 3), {out.accepted.mean():.1%} of {len(nis)} accepted")
    for name, track in (("filter", out.track), ("smoother", out.smoothed)):
        if track is None:
            continue
        _, e, eh = score(rec, track, R_bv)
        print(
            f"  {name:8s} horizontal RMSE {rmse(e[:, :2]):.3f} m, 3-D {rmse(e):.3f} m, heading RMSE "
            f"{np.degrees(rmse(eh[:, None])):.2f} deg (mean {np.degrees(eh.mean()):+.2f}), "
            f"mean vertical error {e[:, 2].mean():+.2f} m"
        )


def main():
    rec = load_recording("planetary3")
    lever_mat = -np.asarray(rec.metadata["synthetic_lever_arm_m"])
    cal = calibrate(rec)
    print("forward axis from the GNSS innovations:")
    forward = choose_forward(rec, cal)
    R_bv = vehicle_axes(cal["up"], forward)
    print(f"mounting R_body_vehicle (columns: vehicle forward, left, up in IMU axes):\n{np.round(R_bv, 4)}")
    R_ref_imu = reference_mounting(rec, cal["offset"])
    check = np.degrees(np.arccos(np.clip(np.sum(R_bv * R_ref_imu.T, axis=0), -1, 1)))
    print(f"check against the reference's mounting: forward, left, up axes {np.round(check, 2)} deg apart")
    gt = rec.groundtruth
    g = rec["gnss"]
    x = np.column_stack([np.interp(gt.t, g.t, g["xyz"][:, i]) for i in range(3)])
    print(
        f"\nreceiver alone: horizontal RMSE {rmse((x - gt.xyz)[:, :2]):.3f} m, 3-D {rmse(x - gt.xyz):.3f} m"
    )
    for label, lever, every in (
        ("receiver at 1 Hz, no lever arm", None, 20),
        (f"receiver at 1 Hz, antenna at -larm = {lever_mat} m (IMU axes)", lever_mat, 20),
        ("receiver at 20 Hz, antenna at -larm", lever_mat, 1),
    ):
        t0 = time.process_time()
        out, _ = run(rec, cal, forward, smooth=every == 20, lever=lever, every=every)
        report(label, rec, out, R_bv, time.process_time() - t0)
    print()
    for a, b in OUTAGES:
        for nhc in ((NHC_STD, NHC_RATE), (0.1, 10.0), (0.02, 10.0)):
            outage(rec, cal, forward, lever_mat, R_bv, a, b, nhc)


def outage(rec, cal, forward, lever, R_bv, a, b, nhc):
    """Drop the fixes from ``a`` to ``b`` s after the first reference pose; print the drift through the gap
    and the NIS of the first fix after it (the drift as the filter itself sees it, without the reference)."""
    gt, g = rec.groundtruth, rec["gnss"]
    t_a, t_b = gt.t[0] + a, gt.t[0] + b
    keep = (g.t < t_a) | (g.t > t_b)
    out, _ = run(rec, cal, forward, fix_keep=keep, lever=lever, nhc=nhc)
    ts, e, _ = score(rec, out.track, R_bv)
    inside = (ts >= t_a) & (ts <= t_b)
    end, before = np.argmin(np.abs(ts - t_b)), np.argmin(np.abs(ts - t_a))
    hold = np.array([np.interp(t_a, g.t, g["xyz"][:, i]) for i in range(2)])
    hold_err = np.linalg.norm(gt.xyz[end, :2] - hold)
    e0, e1 = np.linalg.norm(e[before, :2]), np.linalg.norm(e[end, :2])
    worst = np.max(np.linalg.norm(e[inside, :2], axis=1))
    back = float(out.gnss_nis[np.flatnonzero(out.gnss_t > t_b)[0]])
    print(
        f"outage {a:.0f}-{b:.0f} s ({b - a:.0f} s), NHC {nhc[0]} m/s at {nhc[1]:.0f} Hz: horizontal error "
        f"{e0:.2f} m at its start, {e1:.2f} m at its end, max {worst:.2f} m (holding the last fix: "
        f"{hold_err:.2f} m); NIS of the first fix after it {back:.1f}"
    )


if __name__ == "__main__":
    main()
