"""What the inertial pipelines (``strapdown``, ``gnss-ins``) share: the IMU's calibration from the IMU and
GNSS streams alone, the initial alignment, and the filter's track as a ``pose3`` Result in ENU.

Calibration (``locmap.inertial.calibration``), from the recording's ``imu`` (``accel``, ``gyro``) and
``gnss`` (``xyz`` ENU) streams, never the reference pose:

- the IMU clock offset, where the recording says the IMU's clock is unknown (``metadata["imu_clock"]``):
  the gyro's yaw rate about the up axis against the receiver's course rate, both smoothed over
  ``COURSE_SPAN_S``; otherwise 0 (or the ``imu_clock_offset`` setting);
- the up axis: the mean specific force over the first ``static_s`` seconds (the vehicle stands still);
- the IMU's white noise: the spread of its readings after that window (accelerometer: std / sqrt(rate); gyro:
  half that, ``GYRO_SPREAD_SHARE``, as the turns make up part of the gyro's spread);
- the forward axis: among the four horizontal signed body axes, the one nearest the direction of the
  velocity mechanized from rest in the body frame as the vehicle starts (``forward_axis``);
- the initial attitude: levelled over the static window; its yaw the receiver's course over the first
  ``HEADING_WINDOW_S`` seconds, each step between fixes rotated back by the gyro's turn
  (``alignment.course_at``), less the gyro's turn since the start.

Pose: the vehicle (base_link) is taken at the IMU's position with attitude R_nv = C_b^n R_bv (R_bv the
mounting, columns the vehicle's forward, left, up axes in IMU axes). The filter's attitude error is on the
left in n, C = exp([phi x]) C_hat, so R_nv = R_nv_hat Exp(R_nv_hat^T phi): the Result's right-perturbation
rotation error is A phi with A = R_nv_hat^T, and its covariance blocks are P_pp, P_p,phi A^T, A P_phi,phi A^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from ..data.recording import Recording
from ..errors import InputError, SettingsError
from ..geometry import so3
from ..geometry.angles import wrap
from ..inertial import (
    GnssIns,
    ImuNoise,
    NavFrame,
    NavState,
    course_at,
    run_aided,
    static_alignment,
    stationary,
)
from ..inertial import errorstate as es
from ..inertial.calibration import (
    clock_offset,
    course_rate,
    forward_from_rest,
    horizontal_candidates,
    up_axis,
    vehicle_axes,
)
from ..report.html import Section
from .base import Result, Setting, States
from .kinds import POSITIVE, Number, Vector

COURSE_SPAN_S = 8.0  # course-rate smoothing [s]: a receiver's 20 Hz fixes are too noisy for less
CLOCK_SEARCH_S = (-10.0, 10.0)  # IMU clock offsets searched [s]
GYRO_SPREAD_SHARE = 0.5  # share of the gyro's spread while driving taken as white noise
HEADING_WINDOW_S = 20.0  # the initial course: GNSS steps over this window rotated back by the gyro's turn
P0_SIGMA = np.r_[[1.0] * 3, [0.2] * 3, np.radians([2.0, 2.0, 10.0]), [0.05] * 3, [2e-3] * 3]

# the calibration settings both inertial pipelines take
CALIBRATION = (
    Setting(
        "static_s",
        1.0,
        "s",
        "the vehicle stands still this long at the start (levelling, gyro bias)",
        POSITIVE,
    ),
    Setting(
        "imu_clock_offset",
        None,
        "s",
        "added to the IMU stamps; null: estimated from the gyro yaw rate and course rate where unknown",
        Number(),
    ),
    Setting(
        "forward_axis",
        None,
        "",
        "the vehicle's forward axis in IMU axes; null: the IMU axis the velocity from rest points along",
        Vector(3),
    ),
    Setting(
        "accel_noise", None, "m/s/sqrt(s)", "velocity random walk; null: the accelerometers' spread", POSITIVE
    ),
    Setting("gyro_noise", None, "rad/sqrt(s)", "angle random walk; null: half the gyros' spread", POSITIVE),
    Setting("accel_bias_walk", 1e-3, "m/s^2/sqrt(s)", "accelerometer bias random walk", POSITIVE),
    Setting("gyro_bias_walk", 1e-5, "rad/s/sqrt(s)", "gyro bias random walk", POSITIVE),
)


@dataclass(frozen=True)
class Calibration:
    """The IMU's ``offset`` [s] (added to its stamps), whether it was ``estimated`` and its ``correlation``,
    body ``up`` axis, ``noise``, sample ``rate`` [Hz] and static samples ``n_static``."""

    offset: float
    estimated: bool
    correlation: float | None
    up: np.ndarray
    noise: ImuNoise
    rate: float
    n_static: int


def streams(rec: Recording):
    """The ``imu`` and ``gnss`` streams; a SettingsError naming what is missing."""
    missing = [k for k in ("imu", "gnss") if k not in rec]
    if missing:
        raise SettingsError(f"recording {rec.name!r} has no {' or '.join(missing)} stream (an IMU+GNSS log)")
    return rec["imu"], rec["gnss"]


def calibrate(rec: Recording, settings: dict) -> Calibration:
    """The IMU's clock offset, up axis and noise (module docstring)."""
    imu, gnss = streams(rec)
    rate = 1.0 / float(np.median(np.diff(imu.t)))
    n_static = max(2, int(round(settings["static_s"] * rate)))
    if n_static >= len(imu):
        raise SettingsError(f"setting static_s: {settings['static_s']} s covers the whole IMU stream")
    up = up_axis(imu["accel"][:n_static])
    given = settings["imu_clock_offset"]
    correlation = None
    if given is not None:
        offset = float(given)
    elif "unknown" in str(rec.metadata.get("imu_clock", "")):
        grid, course = course_rate(gnss.t, gnss["xyz"], min_speed=0.1, span=COURSE_SPAN_S)
        n = max(1, int(round(COURSE_SPAN_S * rate)))
        box = np.ones(n) / n
        yaw_rate = np.convolve(np.convolve(imu["gyro"] @ up, box, "same"), box, "same")
        fit = clock_offset(imu.t, yaw_rate, grid, course, CLOCK_SEARCH_S)
        offset, correlation = fit.offset, fit.correlation
    else:
        offset = 0.0
    moving = slice(n_static, None)
    acc_noise = settings["accel_noise"]
    gyr_noise = settings["gyro_noise"]
    noise = ImuNoise(
        accel_noise=acc_noise or float(np.mean(imu["accel"][moving].std(0))) / np.sqrt(rate),
        gyro_noise=gyr_noise
        or GYRO_SPREAD_SHARE * float(np.mean(imu["gyro"][moving].std(0))) / np.sqrt(rate),
        accel_bias_walk=settings["accel_bias_walk"],
        gyro_bias_walk=settings["gyro_bias_walk"],
    )
    return Calibration(
        offset, given is None and correlation is not None, correlation, up, noise, rate, n_static
    )


def decimated(t: np.ndarray, rate: float) -> np.ndarray:
    """Fixes at most ``rate`` Hz: each kept one at least 1 / rate (less 1 %) after the previous kept one."""
    keep = np.zeros(len(t), bool)
    last = -np.inf
    gap = 0.99 / rate
    for i, ti in enumerate(t):
        if ti - last >= gap:
            keep[i], last = True, ti
    return keep


def nav_frame(rec: Recording) -> NavFrame:
    """The ENU frame about ``metadata["enu_origin"]`` (lat, lon [rad], h [m]), Earth rate off (a consumer
    IMU cannot sense it)."""
    origin = rec.metadata.get("enu_origin")
    if origin is None:
        raise SettingsError(f"recording {rec.name!r} states no enu_origin for its gnss xyz")
    return NavFrame(*origin, earth_rate=False)


def origin_json(frame: NavFrame) -> dict:
    return {
        "lat_deg": float(np.degrees(frame.lat)),
        "lon_deg": float(np.degrees(frame.lon)),
        "height_m": frame.h,
    }


def initial_filter(rec: Recording, cal: Calibration, forward, frame: NavFrame) -> tuple[GnssIns, np.ndarray]:
    """The filter at the IMU's first sample (levelled, course-aligned, at the receiver's position then) and
    the mounting R_bv."""
    imu, gnss = streams(rec)
    R_bv = vehicle_axes(cal.up, forward)
    t_imu = imu.t + cal.offset
    turn = np.cumsum((imu["gyro"] - imu["gyro"][: cal.n_static].mean(0)) @ cal.up) / cal.rate
    yaw = None
    for t_c in t_imu[0] + np.arange(0.5 * HEADING_WINDOW_S, t_imu[-1] - t_imu[0] - HEADING_WINDOW_S, 1.0):
        try:
            course = course_at(gnss.t, gnss["xyz"], float(t_c), HEADING_WINDOW_S, (t_imu, turn))
        except InputError:
            continue
        yaw = wrap(course - np.interp(t_c, t_imu, turn))
        break
    if yaw is None:
        raise SettingsError(f"recording {rec.name!r}: the GNSS track never moves, no initial heading")
    n = cal.n_static
    a = static_alignment(imu["gyro"][:n], imu["accel"][:n], yaw, frame, forward=R_bv[:, 0])
    p0 = np.array([np.interp(t_imu[0], gnss.t, gnss["xyz"][:, i]) for i in range(3)])
    state = NavState(p0, np.zeros(3), a.R)
    filt = GnssIns(
        frame, state, np.diag(P0_SIGMA**2), cal.noise, t0=t_imu[0] - 1.0 / cal.rate, bg=a.bg, record=True
    )
    return filt, R_bv


def aided(rec, cal, forward, frame, fixes, settings, until=None, smooth=False):
    """``run_aided`` from the initial filter with the GNSS fixes selected by ``fixes`` (bool over the gnss
    stream) and the constraints the settings switch on; returns (AidedRun, R_bv)."""
    imu, gnss = streams(rec)
    filt, R_bv = initial_filter(rec, cal, forward, frame)
    t = imu.t + cal.offset
    keep = np.ones(len(t), bool) if until is None else t <= until
    fixes = fixes & (gnss.t <= t[keep][-1])
    still = None
    if settings.get("zupt"):
        window = max(2, int(round(0.5 * cal.rate)))
        still = stationary(
            imu["gyro"] - filt.bg, imu["accel"], window, settings["zupt_gyro"], settings["zupt_accel"]
        )
        still = still[keep]
    cov = np.diag(np.square(settings.get("gnss_std", [1.0, 1.0, 1.0])))
    out = run_aided(
        filt,
        t[keep],
        imu["gyro"][keep],
        imu["accel"][keep],
        gnss.t[fixes],
        gnss["xyz"][fixes],
        cov,
        lever=settings["lever"],
        gate=settings.get("gate"),
        nhc_std=settings["nhc_std"] if settings.get("nhc") else None,
        nhc_rate=settings.get("nhc_rate", 10.0),
        R_body_vehicle=R_bv,
        nhc_rows=(1, 2) if settings.get("nhc_vertical") else (1,),
        still=still,
        zupt_std=settings.get("zupt_std", 0.02),
        smooth=smooth,
    )
    return out, R_bv


def choose_lever(rec, cal, frame, fixes, settings, forward, levers: dict) -> tuple:
    """The lever arm among ``levers`` (name: (3,) [m, IMU axes]) with the smallest median GNSS NIS of a
    filter run over the first ``calibration_s`` seconds (the median: the receiver's errors are
    heavy-tailed). Returns (lever, {name: median NIS}), the dict None for a single candidate."""
    if len(levers) == 1:
        return np.asarray(next(iter(levers.values())), dtype=float), None
    t0 = rec["imu"].t[0] + cal.offset
    scores = {}
    for name, lever in levers.items():
        opts = dict(settings, lever=np.asarray(lever, dtype=float))
        out, _ = aided(rec, cal, forward, frame, fixes, opts, until=t0 + settings["calibration_s"])
        nis = out.gnss_nis[np.isfinite(out.gnss_nis)]
        scores[name] = float(np.median(nis)) if len(nis) else np.inf
    best = min(scores, key=scores.get)
    if not np.isfinite(scores[best]):
        raise SettingsError("setting calibration_s: no GNSS fix inside it to choose the lever arm")
    return np.asarray(levers[best], dtype=float), scores


def forward_axis(rec: Recording, settings, cal: Calibration, frame: NavFrame) -> tuple[np.ndarray, dict]:
    """The forward axis given, or the horizontal signed IMU axis nearest the direction the IMU's velocity
    from rest points along (``calibration.forward_from_rest``); and what it found, for the metrics."""
    given = settings["forward_axis"]
    if given is not None:
        return np.asarray(given, dtype=float), {}
    imu = rec["imu"]
    try:
        d, speed = forward_from_rest(imu["gyro"], imu["accel"], cal.rate, cal.n_static, frame)
    except InputError as e:
        raise SettingsError(f"setting forward_axis: none given and none found ({e})") from None
    cands = horizontal_candidates(cal.up)
    best = cands[int(np.argmax([c @ d for c in cands]))]
    angle = float(np.degrees(np.arccos(np.clip(best @ d / np.linalg.norm(best), -1.0, 1.0))))
    return best, {
        "forward_from_rest": d.tolist(),
        "forward_from_rest_speed": speed,
        "forward_snap_deg": angle,
    }


def pose_result(track, R_bv, frame: NavFrame, cal: Calibration, **fields) -> Result:
    """The vehicle's poses along a filter Track as a ``pose3`` Result in ENU about ``frame``'s origin, the
    biases and calibration as its states; ``fields`` the rest of the Result (scoring, counters, ...)."""
    mean, cov = pose_result_arrays(track, R_bv)
    return Result(
        track.t,
        mean,
        cov,
        ("x", "y", "z", "qw", "qx", "qy", "qz"),
        frame="enu",
        origin=origin_json(frame),
        states=bias_states(track, cal, R_bv),
        **fields,
    )


def pose_result_arrays(track, R_bv) -> tuple[np.ndarray, np.ndarray]:
    """``mean`` (N, 7) x y z qw qx qy qz of the vehicle and ``cov`` (N, 6, 6) over x y z rx ry rz (right
    perturbation; module docstring) from a filter Track."""
    R_nb = so3.quat_to_matrix(track.quat)
    R_nv = R_nb @ R_bv
    mean = np.column_stack([track.p, so3.matrix_to_quat(R_nv)])
    n = len(track.t)
    T = np.zeros((n, 6, 15))
    T[:, :3, es.P] = np.eye(3)
    T[:, 3:, es.PHI] = np.swapaxes(R_nv, 1, 2)
    cov = T @ track.P @ np.swapaxes(T, 1, 2)
    return mean, 0.5 * (cov + np.swapaxes(cov, 1, 2))


def bias_states(track, cal: Calibration, R_bv) -> States:
    """Biases with their 1-sigma, and the constant calibration: clock offset, mounting rotation vector."""
    sig = np.sqrt(np.einsum("nii->ni", track.P))
    mount = so3.log(R_bv)
    n = len(track.t)
    values = np.column_stack(
        [track.ba, track.bg, sig[:, es.BA], sig[:, es.BG], np.full(n, cal.offset), np.tile(mount, (n, 1))]
    )
    axes = ("x", "y", "z")
    labels = (
        *(f"ba_{a}" for a in axes),
        *(f"bg_{a}" for a in axes),
        *(f"ba_{a}_sigma" for a in axes),
        *(f"bg_{a}_sigma" for a in axes),
        "imu_clock_offset",
        *(f"mount_r{a}" for a in axes),
    )
    units = ("m/s^2",) * 3 + ("rad/s",) * 3 + ("m/s^2",) * 3 + ("rad/s",) * 3 + ("s",) + ("rad",) * 3
    return States(track.t, values, labels, units)


def calibration_metrics(cal: Calibration, R_bv, found: dict) -> dict:
    """The calibration as metrics.json prints it."""
    out = {
        "imu_clock_offset_s": cal.offset,
        "imu_clock_offset_estimated": cal.estimated,
        "imu_clock_correlation": cal.correlation,
        "imu_up_axis": cal.up.tolist(),
        "mounting_R_body_vehicle": R_bv.tolist(),
        "mounting_rotvec_rad": so3.log(R_bv).tolist(),
        "imu_accel_noise": cal.noise.accel_noise,
        "imu_gyro_noise": cal.noise.gyro_noise,
        "mounting_rpy_deg": np.degrees(so3.matrix_to_euler(R_bv)).tolist(),
    }
    out.update(found)
    return out


def bias_section(track, t_start: float) -> Section:
    """A report section: the estimated IMU biases over time (seconds from ``t_start``) with 3-sigma bands."""
    fig = Figure(figsize=(8, 5))
    axes = fig.subplots(2, 1, sharex=True)
    sig = np.sqrt(np.einsum("nii->ni", track.P))
    t = track.t - t_start
    for ax, est, block, unit in ((axes[0], track.ba, es.BA, "m/s^2"), (axes[1], track.bg, es.BG, "rad/s")):
        for i, axis in enumerate("xyz"):
            s3 = 3.0 * sig[:, block][:, i]
            ax.fill_between(t, est[:, i] - s3, est[:, i] + s3, color=f"C{i}", alpha=0.15, lw=0)
            ax.plot(t, est[:, i], color=f"C{i}", lw=0.8, label=axis)
        ax.set_ylabel(f"{'accel' if block == es.BA else 'gyro'} bias [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    caption = "IMU biases (IMU axes) estimated by the filter, with their 3-sigma bands"
    return Section("IMU biases", figures=[("biases", fig, caption)])
