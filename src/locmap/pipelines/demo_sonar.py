"""The demo's sonar section, the chapter's fusion example: a differential-drive WMR driven along a straight
line by the dynamic feedback-linearizing controller (12.87)-(12.93), with wheel encoders and sonars that
measure the distance to walls (12.78)-(12.83). Pure odometry, the joint EKF, the decentralized fusion (12.31)
and a particle filter estimate the pose from the same logged data."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from ..estimation import ekf, fusion
from ..estimation.gaussian import Gaussian
from ..estimation.particles import ParticleSet
from ..evaluation.consistency import nees_series
from ..geometry.angles import wrap
from ..localization.particle import MCL, MCLBelief
from ..models.control import FeedbackLinearizing, StraightLine, cross_track_error
from ..models.drives import DifferentialDrive
from ..models.sonar import SonarToPlane, distances, visibility
from ..plot import figures
from ..report.html import Section

__all__ = ["ESTIMATORS", "LABELS", "SonarRun", "SonarScenario", "estimate_all", "simulate", "sonar_section"]

ESTIMATORS = ("odometry", "ekf", "decentralized", "pf")
LABELS = {
    "odometry": "Pure odometry",
    "ekf": "Joint EKF",
    "decentralized": "Decentralized (12.31)",
    "pf": "Particle filter",
}


@dataclass(frozen=True)
class SonarScenario:
    """The constants of the example (the chapter's own values were lost; these are plausible ones).

    Walls are (p_r [m], p_n [rad]) as in (12.78); sonars (x_s, y_s, theta_s) [m, m, rad] in the body frame.
    ``slip_k`` [m^2/m] is the variance per metre of wheel travel between the encoder reading and the true
    travel, ``init_std`` the standard deviations of the initial pose knowledge [m, m, rad].
    """

    dt: float = 0.1
    duration: float = 40.0
    wheel_base: float = 0.4
    wheel_radius: float = 0.05
    line_angle: float = float(np.deg2rad(30.0))
    speed: float = 0.25
    start_pose: tuple[float, float, float] = (0.0, -0.3, 0.0)
    start_speed: float = 0.05
    walls: tuple[tuple[float, float], ...] = (
        (2.0, float(np.deg2rad(120.0))),
        (1.5, float(np.deg2rad(-60.0))),
        (12.0, float(np.deg2rad(30.0))),
    )
    sonars: tuple[tuple[float, float, float], ...] = (
        (0.15, 0.15, float(np.pi / 2)),
        (-0.15, -0.15, float(-np.pi / 2)),
        (0.2, 0.0, 0.0),
    )
    beam: float = float(np.deg2rad(30.0))
    sonar_std: float = 0.02
    slip_k: float = 2e-4
    kp: float = 1.0
    kd: float = 2.0
    init_std: tuple[float, float, float] = (0.05, 0.05, float(np.deg2rad(2.0)))
    particles: int = 2000

    @property
    def drive(self) -> DifferentialDrive:
        return DifferentialDrive(wheel_base=self.wheel_base, wheel_radius=self.wheel_radius)

    @property
    def line(self) -> StraightLine:
        return StraightLine(self.line_angle, self.speed)


@dataclass(frozen=True)
class SonarRun:
    """A simulated run: ``times (N+1,)`` [s], true poses ``truth (N+1, 3)``, encoder wheel travels
    ``wheels (N, 2)`` [m], per step the sonar readings ``readings[k]`` as rows (sonar, wall, distance [m]),
    the initial belief ``prior``, and the in-loop EKF's ``ekf_means (N+1, 3)`` and ``ekf_covs``."""

    times: np.ndarray
    truth: np.ndarray
    wheels: np.ndarray
    readings: list[np.ndarray]
    prior: Gaussian
    ekf_means: np.ndarray
    ekf_covs: np.ndarray


def sonar_section(rng: np.random.Generator, scenario: SonarScenario | None = None) -> tuple[Section, dict]:
    """Simulate the example, run the four estimators, and return a report section and its metrics."""
    sc = SonarScenario() if scenario is None else scenario
    run = simulate(sc, rng)
    est = estimate_all(sc, run, rng)
    metrics = _metrics(sc, run, est)
    return _section(sc, run, est, metrics), metrics


def simulate(sc: SonarScenario, rng: np.random.Generator) -> SonarRun:
    """Drive the robot with the controller (12.93) fed by the joint EKF's estimate, logging the sensors."""
    drive, line = sc.drive, sc.line
    ctrl = FeedbackLinearizing(sc.kp, sc.kd)
    steps = int(round(sc.duration / sc.dt))
    times = sc.dt * np.arange(steps + 1)
    truth = np.empty((steps + 1, 3))
    truth[0] = sc.start_pose
    init_cov = np.diag(np.square(sc.init_std))
    prior = Gaussian(truth[0] + rng.multivariate_normal(np.zeros(3), init_cov), init_cov)
    belief, xi = prior, sc.start_speed
    means, covs = [prior.mean], [prior.cov]
    wheels, readings = np.empty((steps, 2)), []
    for k in range(steps):
        p_d, v_d, a_d = line.at(times[k])
        accel, omega = ctrl.command(belief.mean, xi, p_d, v_d, a_d)
        wheels[k] = drive.inverse(np.array([xi * sc.dt, omega * sc.dt]))
        slip = rng.standard_normal(2) * np.sqrt(np.diag(drive.input_noise(wheels[k], sc.slip_k)))
        truth[k + 1] = drive.f(truth[k], wheels[k] + slip)
        xi += accel * sc.dt
        readings.append(_sonar_readings(sc, truth[k + 1], rng))
        belief = _ekf_step(sc, belief, wheels[k], readings[-1])
        means.append(belief.mean)
        covs.append(belief.cov)
    return SonarRun(times, truth, wheels, readings, prior, np.array(means), np.array(covs))


def estimate_all(sc: SonarScenario, run: SonarRun, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Pose estimates ``(N+1, 3)`` of every estimator in ``ESTIMATORS`` on the logged run."""
    drive = sc.drive
    odo, dec = [run.prior], [run.prior]
    mcl = MCL(extent=(-20.0, 20.0, -20.0, 20.0))
    states = rng.multivariate_normal(run.prior.mean, run.prior.cov, size=sc.particles)
    belief = MCLBelief(ParticleSet.uniform(states))
    pf = [belief.mean()]
    mounts, walls = np.asarray(sc.sonars), np.asarray(sc.walls)
    for u, z in zip(run.wheels, run.readings, strict=True):
        U = drive.input_noise(u, sc.slip_k)
        odo.append(ekf.predict(odo[-1], drive, u=u, u_cov=U))
        dec.append(_decentralized_step(sc, dec[-1], u, z))
        belief = mcl.predict(belief, drive, u, U, rng)
        if len(z):
            i, j = z[:, 0].astype(int), z[:, 1].astype(int)
            d = distances(belief.particles.states, mounts, walls)[:, i, j]
            ll = -0.5 * np.sum(((z[:, 2] - d) / sc.sonar_std) ** 2, axis=1)
            belief, _ = mcl.update(belief, ll, count=len(z))
            belief, _ = mcl.resample(belief, rng)
        pf.append(belief.mean())
    return {
        "odometry": np.array([g.mean for g in odo]),
        "ekf": run.ekf_means,
        "decentralized": np.array([g.mean for g in dec]),
        "pf": np.array(pf),
        "odometry_covs": np.array([g.cov for g in odo]),
    }


def _sonar_readings(sc: SonarScenario, pose: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Each sonar's echo from the nearest wall in its beam (12.78b), with Gaussian noise; rows (i, j, z)."""
    mounts, walls = np.asarray(sc.sonars), np.asarray(sc.walls)
    d = distances(pose, mounts, walls)
    seen = visibility(pose, mounts, walls, sc.beam)
    rows = []
    for i in range(len(mounts)):
        if seen[i].any():
            j = int(np.argmin(np.where(seen[i], d[i], np.inf)))
            rows.append((i, j, d[i, j] + sc.sonar_std * rng.standard_normal()))
    return np.array(rows, dtype=float).reshape(-1, 3)


def _models(sc: SonarScenario, z: np.ndarray) -> list[SonarToPlane]:
    return [SonarToPlane(sc.sonars[int(i)], sc.walls[int(j)], sc.beam) for i, j in z[:, :2]]


def _ekf_step(sc: SonarScenario, belief: Gaussian, u: np.ndarray, z: np.ndarray) -> Gaussian:
    """Encoder prediction, then one update with every sonar reading stacked (centralized fusion)."""
    prior = ekf.predict(belief, sc.drive, u=u, u_cov=sc.drive.input_noise(u, sc.slip_k))
    if not len(z):
        return prior
    R = np.array([[sc.sonar_std**2]])
    return ekf.update_batch(prior, z[:, 2:3], _models(sc, z), [R] * len(z))[0]


def _decentralized_step(sc: SonarScenario, belief: Gaussian, u: np.ndarray, z: np.ndarray) -> Gaussian:
    """Encoder prediction (the common prior), one local EKF update per sonar, fused by (12.31)."""
    prior = ekf.predict(belief, sc.drive, u=u, u_cov=sc.drive.input_noise(u, sc.slip_k))
    if not len(z):
        return prior
    R = np.array([[sc.sonar_std**2]])
    local = [ekf.update(prior, zi[2:3], m, R)[0] for zi, m in zip(z, _models(sc, z), strict=True)]
    return fusion.decentralized(prior, local, angle_dims=[2])


def _metrics(sc: SonarScenario, run: SonarRun, est: dict) -> dict:
    out = {}
    for name in ESTIMATORS:
        e = est[name][:, :2] - run.truth[:, :2]
        dth = wrap(est[name][:, 2] - run.truth[:, 2])
        out[f"{name}_pos_rmse_m"] = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
        out[f"{name}_heading_rmse_rad"] = float(np.sqrt(np.mean(dth**2)))
        out[f"{name}_final_error_m"] = float(np.hypot(*e[-1]))
    for name, covs in (("odometry", est["odometry_covs"]), ("ekf", run.ekf_covs)):
        nees = nees_series(est[name] - run.truth, covs, angle_dims=[2])
        out[f"{name}_nees_mean"] = float(np.mean(nees))
    out["decentralized_vs_ekf_max_m"] = float(np.max(np.abs(est["decentralized"][:, :2] - est["ekf"][:, :2])))
    tail = run.times >= run.times[-1] - 10.0
    out["cross_track_rms_last_10s_m"] = float(
        np.sqrt(np.mean(cross_track_error(run.truth[tail, :2], sc.line) ** 2))
    )
    out["sonar_readings"] = int(sum(len(z) for z in run.readings))
    return out


def _section(sc: SonarScenario, run: SonarRun, est: dict, metrics: dict) -> Section:
    walls = ", ".join(f"(p_r {r:.1f} m, p_n {np.degrees(n):.0f} deg)" for r, n in sc.walls)
    sonars = ", ".join(f"({x:.2f} m, {y:.2f} m, {np.degrees(t):.0f} deg)" for x, y, t in sc.sonars)
    text = [
        "The chapter's sonar example, with constants of our choosing (its own values were lost): a "
        f"differential-drive WMR (wheel radius {sc.wheel_radius} m, wheelbase {sc.wheel_base} m) starts at "
        f"({sc.start_pose[0]}, {sc.start_pose[1]}) m heading {np.degrees(sc.start_pose[2]):.0f} deg and "
        f"tracks the straight line from the origin at {np.degrees(sc.line_angle):.0f} deg to the x axis at "
        f"{sc.speed} m/s for {sc.duration:.0f} s, driven by the dynamic feedback-linearizing controller "
        f"(12.87)-(12.93) (PD gains k_p {sc.kp} 1/s^2, k_d {sc.kd} 1/s, fed by the joint EKF's estimate, "
        f"steps of {sc.dt} s).",
        f"Walls {walls}; sonars at {sonars} in the body frame, beam width {np.degrees(sc.beam):.0f} deg, "
        f"each reporting the nearest wall in its beam with noise {sc.sonar_std} m every step; the encoders "
        "read the commanded wheel travel, the true travel differs by slip of variance "
        f"{sc.slip_k} m^2 per metre. All estimators start from one draw of N(true start, P0), P0 with "
        f"standard deviations {sc.init_std[0]} m, {sc.init_std[1]} m, {np.degrees(sc.init_std[2]):.1f} deg.",
        "Pure odometry integrates the encoders; the joint EKF stacks every sonar reading of a step into one "
        "update (centralized fusion); the decentralized fusion runs one local EKF update per sonar from the "
        "common encoder prediction and combines them by (12.31), subtracting the common prior's information "
        "N - 1 times for N readings (it reproduces the joint EKF to rounding: max difference "
        f"{metrics['decentralized_vs_ekf_max_m']:.1e} m); the particle filter uses {sc.particles} particles. "
        f"Mean NEES over the run (3 dof): joint EKF {metrics['ekf_nees_mean']:.2f}, odometry "
        f"{metrics['odometry_nees_mean']:.2f}.",
    ]
    table = [["estimator", "position RMSE [m]", "heading RMSE [rad]", "final error [m]"]] + [
        [
            LABELS[n],
            metrics[f"{n}_pos_rmse_m"],
            metrics[f"{n}_heading_rmse_rad"],
            metrics[f"{n}_final_error_m"],
        ]
        for n in ESTIMATORS
    ]
    sec = Section("Sonar and encoder fusion on a line-tracking WMR", text, tables=[table])
    fig = figures.trajectory(
        {LABELS[n]: est[n] for n in ESTIMATORS},
        run.truth,
        est["odometry_covs"],
        ellipses=10,
        title="Sonar example: estimates, truth, walls",
    )
    _draw_scene(fig.axes[0], sc, run)
    sec.figures.append(("sonar_trajectory", fig, "Estimates against the truth; odometry's 3-sigma ellipses"))
    sec.figures.append(("sonar_errors", _error_figure(run, est), "Position error of each estimator"))
    return sec


def _draw_scene(ax, sc: SonarScenario, run: SonarRun) -> None:
    """The desired line and the walls, within the bounding box of the run."""
    lo, hi = run.truth[:, :2].min(axis=0) - 1.0, run.truth[:, :2].max(axis=0) + 1.0
    span = 0.5 * float(np.hypot(*(hi - lo)))
    p_d = sc.line.at(np.array([0.0, sc.duration]))[0]
    ax.plot(p_d[:, 0], p_d[:, 1], ":", color="0.4", lw=1.0, label="desired line")
    for k, (r, n) in enumerate(sc.walls):
        foot = r * np.array([np.cos(n), np.sin(n)])
        along = np.array([-np.sin(n), np.cos(n)])
        centre = foot + along * (along @ (0.5 * (lo + hi) - foot))
        seg = centre + np.outer([-span, span], along)
        ax.plot(seg[:, 0], seg[:, 1], "k-", lw=2.5, label="walls" if k == 0 else None)
    ax.legend(loc="best", fontsize=8)


def _error_figure(run: SonarRun, est: dict) -> Figure:
    fig = Figure(figsize=(7.5, 4.0))
    ax = fig.add_subplot()
    for i, n in enumerate(ESTIMATORS):
        ax.plot(
            run.times, np.hypot(*(est[n][:, :2] - run.truth[:, :2]).T), color=f"C{i}", lw=1.1, label=LABELS[n]
        )
    ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position error [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig
