"""Pipeline ``grid-localization``: the histogram filter over (x, y, theta) cells against a landmark map.

Global localization from a uniform belief over the map's bounding box grown by ``margin`` (every heading).
Held velocity commands (delayed by the drive's dead time ``lag``) drive as the robots drive them (MR.CLAM,
``evidence/localization_errors.py``: the turn at ``turn_scale`` of the command, the speed down by
``slowdown`` |omega|); held commands or increments are summed over at most ``merge_dt`` seconds and applied
by ``locmap.localization.grid.predict_motion`` with a blur from the distance, the turn and the time
(``drift``: the heading diffusion of a turn-rate error of 0.05 rad/s correlated over 2 s, sigma sqrt(2 tau)).
Range-bearing readings of known landmarks multiply the belief by their likelihood at the cell centres. The
range is first corrected by the camera's range model r = (s + d b^2) r_true; its error is white noise plus
two errors correlated in time (each landmark's, and one common to all landmarks), first-order Gauss-Markov,
entered as the variance per reading that gives the information of the correlated sequence,
std^2 (1 + rho) / (1 - rho) with rho = exp(-dt / tau) since the previous reading (of that landmark, of any
landmark): readings 0.24 s apart of an error correlated over 10 s are worth one in 80, not each a new one.
The noise also includes the cells' own spread, so a coarse grid is not overconfident. Estimates: the
belief's mean and covariance (plus the in-cell variance res^2 / 12) after every update and every applied
motion.

The heading cell is 10 deg (36 cells), so that its own spread res / sqrt(12) = 0.05 rad, which enters every
bearing's noise, is no larger than the bearing noise itself (``bearing_std``); with 15 deg cells it was 0.076
rad, and a heading off its cell's centre by up to 7.5 deg moved the belief sideways by 0.13 m per metre
driven (each heading slice moves along its centre heading), which the readings then traded against the
position.

The defaults are neutral (no lag, no distortion, commands driven as given); the noise defaults are the
MR.CLAM residuals below. On MR.CLAM the platform profile (``profiles/mrclam.toml``) gives, from Dataset7
against the Vicon truth (analysis only, the same on every robot): range model s = 1.025-1.05 and
d = -0.44..-0.53 on the five robots (taken 1.035, -0.47); after it the range error has a std of 0.04-0.09 m
(0.03-0.05 m robust), correlated at 0.6-0.7 (one landmark, 0.25-2 s), 0.45-0.65 (5 s), 0.2-0.65 (10 s), and
0.1-0.45 between consecutive readings of different landmarks: white 0.025 m, per-landmark 0.03 m over 10 s,
common 0.03 m over 3 s. Command lag, turn scales and slowdown as ``locmap.localization.calibration``
documents them (0.2 s; 0.8-0.9 driving, 0.5-0.7 in place; 0.8 s/rad).
"""

from __future__ import annotations

import math

import numpy as np

from ..data.recording import Recording
from ..errors import SettingsError
from ..estimation.gaussian import Gaussian
from ..estimation.histogram import HistogramFilter
from ..geometry.angles import wrap
from ..localization.calibration import SPIN_SPEED
from ..localization.grid import cell_poses, pose_grid, predict_motion
from ..localization.particle import point_log_likelihood
from ..models.sensors import RangeBearing
from .base import Pipeline, Result, Setting
from .defaults import LOCALIZATION, named
from .kinds import NON_NEGATIVE, POSITIVE, Integer, Number, Vector
from .monitoring import FAULTS, HEALTH, Watch, displaced, inject_faults, total_noise
from .odometry import HELD, delayed, planar_odometry, require_landmarks, walk
from .readings import event_readings, flat_readings

__all__ = ["PIPELINE", "SETTINGS", "run"]

SETTINGS = (
    Setting("resolution", 0.2, "m", "cell size in x and y", POSITIVE),
    Setting(
        "headings",
        36,
        "",
        "heading cells over the circle (10 deg: a cell's own spread res / sqrt(12) about the bearing noise)",
        Integer(ge=4),
    ),
    Setting("margin", 1.0, "m", "margin around the landmarks' bounding box", NON_NEGATIVE),
    Setting(
        "range_model",
        [1.0, 0.0],
        "-, 1/rad^2",
        "the camera's range is (s + d bearing^2) times the true one: [s, d] (s > 0, s + d > 0)",
        Vector(2),
    ),
    Setting(
        "range_std", 0.025, "m", "white range noise standard deviation (after the range model)", POSITIVE
    ),
    Setting(
        "range_error_std", 0.03, "m", "stationary std of each landmark's correlated range error", NON_NEGATIVE
    ),
    Setting("range_error_tau", 10.0, "s", "correlation time of a landmark's range error", POSITIVE),
    Setting(
        "range_common_std",
        0.03,
        "m",
        "stationary std of the range error common to all landmarks",
        NON_NEGATIVE,
    ),
    Setting("range_common_tau", 3.0, "s", "correlation time of the common range error", POSITIVE),
    Setting("bearing_std", 0.05, "rad", "bearing noise standard deviation", POSITIVE),
    Setting("p_outlier", 0.05, "", "probability that a reading is an outlier", Number(ge=0.0, lt=1.0)),
    Setting("max_range", 10.0, "m", "the sensor's range span for the outlier density", POSITIVE),
    Setting(
        "motion_noise",
        [0.1, 0.2],
        "",
        "position std per sqrt(m) travelled, heading std per sqrt(rad) turned",
        Vector(2, ge=0.0),
    ),
    Setting(
        "drift",
        [0.05, 0.1],
        "m/sqrt(s), rad/sqrt(s)",
        "position and heading diffusion with time (heading: turn-rate error 0.05 rad/s correlated over 2 s)",
        Vector(2, ge=0.0),
    ),
    Setting(
        "lag", 0.0, "s", "dead time between a logged (held) command and the drive acting on it", NON_NEGATIVE
    ),
    Setting(
        "turn_scale",
        [1.0, 1.0],
        "",
        "true/commanded turn rate of a held command while driving and when turning in place",
        Vector(2, ge=0.0),
    ),
    Setting(
        "slowdown",
        0.0,
        "s/rad",
        "a held command's speed is (1 - slowdown |omega|) times the commanded one",
        NON_NEGATIVE,
    ),
    Setting("merge_dt", 0.5, "s", "apply motion at least this often (and before every update)", POSITIVE),
    *named(LOCALIZATION, "init_landmarks", "relocalize_after", "relocalize_window", "relocalize_std"),
    *HEALTH,
    *FAULTS,
)


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Run grid localization over ``rec``; see the module docstring."""
    odo = _check(rec, settings)
    rec, faults = inject_faults(rec, settings, rng)
    watch = Watch.of(rec, settings, faults, total_noise(settings), flat_readings(rec["landmarks"]))
    rec = delayed(rec, odo, settings["lag"])
    f = _Grid(rec, settings, odo)
    f.watch = watch
    for step in progress(walk(rec, odo, ("landmarks",)), desc="grid-localization"):
        f.kidnap(step.t)
        if step.u is not None:
            f.move(step)
        else:
            f.measure(step)
    f.flush()
    if f.t_last is not None and (not f.ts or f.t_last > f.ts[-1]):
        f.record(f.t_last)
    if not f.ts:
        raise SettingsError(f"recording {rec.name!r} has no odometry or measurements to run on")
    f.counters["cells"] = int(np.prod(f.grid.shape))
    return Result(
        np.asarray(f.ts),
        np.asarray(f.means),
        np.asarray(f.covs),
        counters=f.counters,
        extra_metrics=watch.metrics(f.ts[-1]),
        scoring=watch.scoring(f.ts[-1]),
    )


def _check(rec: Recording, settings: dict) -> str:
    """The odometry stream of ``rec``, which must have a landmark map and a landmarks stream."""
    require_landmarks(rec, "grid-localization")
    scale, distortion = settings["range_model"]
    if not (scale > 0 and scale + distortion > 0):
        raise SettingsError(
            f"setting range_model: got {settings['range_model']}, expected [s, d] with s > 0 and s + d > 0"
        )
    return planar_odometry(rec, "grid-localization")


class _Grid:
    """The loop's state: the histogram filter, the merged motion, the readings' last times, the estimates."""

    def __init__(self, rec: Recording, s: dict, odo: str):
        self.s, self.odo, self.stream, self.lm = s, odo, rec["landmarks"], rec.landmarks
        self.xy = self.lm.xy[:, :2]
        lo, hi = self.xy.min(axis=0) - s["margin"], self.xy.max(axis=0) + s["margin"]
        self.grid = grid = pose_grid((lo[0], hi[0], lo[1], hi[1]), s["resolution"], s["headings"])
        self.hf = HistogramFilter.uniform(grid)
        self.poses = cell_poses(grid)
        self.in_cell = np.diag(grid.resolution**2 / 12.0)
        self.white_r = s["range_std"] ** 2 + s["resolution"] ** 2 / 6.0
        self.var_b = s["bearing_std"] ** 2 + grid.resolution[2] ** 2 / 12.0
        self.last_seen: dict[int, float] = {}
        self.last_reading = None
        self.density = 1.0 / (s["max_range"] * 2.0 * math.pi)
        self.counters = {"measurements": 0, "unknown_ids": 0, "updates": 0, "motion_steps": 0}
        self.ts, self.means, self.covs = [], [], []
        self.ds = self.dth = self.travel = self.turn = self.elapsed = 0.0
        self.t_start = self.t_last = None
        self.watch = None

    def record(self, t: float) -> None:
        self.ts.append(t)
        self.means.append(self.hf.mean())
        self.covs.append(self.hf.cov() + self.in_cell)

    def move(self, step) -> None:
        """Merge an odometry step; apply the merged motion once it spans ``merge_dt``."""
        s = self.s
        u = _actual(step.u, step.dt, *s["turn_scale"], s["slowdown"]) if self.odo in HELD else step.u
        if self.t_start is None:
            self.t_start = step.t - step.dt
        self.ds, self.dth = self.ds + u[0], self.dth + u[1]
        self.travel, self.turn = self.travel + abs(u[0]), self.turn + abs(u[1])
        self.elapsed += step.dt
        self.t_last = step.t
        if step.t - self.t_start >= s["merge_dt"]:
            self.flush()
            self.record(self.t_last)

    def flush(self) -> None:
        """Apply the merged motion with its noise (``motion_noise`` per travel, ``drift`` per time)."""
        if self.t_start is None:
            return
        (k_xy, k_th), (q_xy, q_th) = self.s["motion_noise"], self.s["drift"]
        std_xy = math.sqrt(k_xy**2 * self.travel + q_xy**2 * self.elapsed)
        std_th = math.sqrt(k_th**2 * self.turn + q_th**2 * self.elapsed)
        self.hf = predict_motion(self.hf, self.ds, self.dth, std_xy, std_th)
        self.counters["motion_steps"] += 1
        self.ds = self.dth = self.travel = self.turn = self.elapsed = 0.0
        self.t_start = None

    def measure(self, step) -> None:
        """Weigh the cells by the known landmarks' readings of event ``step.index``."""
        s = self.s
        ids, z = event_readings(self.stream, step.index)
        rows = self.lm.index(ids)
        self.counters["measurements"] += len(ids)
        self.counters["unknown_ids"] += int(np.sum(rows < 0))
        known = rows >= 0
        if not np.any(known):
            return
        self.flush()
        scale, distortion = s["range_model"]
        common = _correlated(s["range_common_std"], step.t, self.last_reading, s["range_common_tau"])
        ll, alarm = 0.0, False
        mean, cov = self.hf.mean(), self.hf.cov() + self.in_cell
        for j, (r, b) in zip(rows[known].tolist(), z[known].tolist(), strict=True):
            own = _correlated(s["range_error_std"], step.t, self.last_seen.get(j), s["range_error_tau"])
            R = np.diag([self.white_r + common + own, self.var_b])
            zj = np.array([[r / (scale + distortion * b * b), b]])
            xy = self.xy[j : j + 1]
            alarm = self.watch.reading(step.t, self.watch.nis(mean, cov, xy[0], zj[0]))
            ll = ll + point_log_likelihood(
                self.poses, RangeBearing(), xy, zj, R, s["p_outlier"], self.density
            )
            self.last_seen[j] = step.t
        self.last_reading = step.t
        self.hf = self.hf.update(np.exp(ll - ll.max()).reshape(self.grid.shape))
        self.counters["updates"] += 1
        belief = Gaussian(self.hf.mean(), self.hf.cov() + self.in_cell) if alarm else None
        fix = self.watch.relocalize(step.t, belief=belief) if alarm else None
        if fix is not None:  # the consensus fix as the belief over the cells
            d = self.poses - fix.mean
            d[:, 2] = wrap(d[:, 2])
            q = np.einsum("ni,ij,nj->n", d, np.linalg.inv(fix.cov + self.in_cell), d)
            self.hf = HistogramFilter(self.grid, np.exp(-0.5 * (q - q.min())).reshape(self.grid.shape))
        self.record(step.t)

    def kidnap(self, t: float) -> None:
        """Move every cell's probability to the cell of its pose displaced by the kidnapping, when due
        (``Watch.kidnap_due``; what leaves the grid is lost)."""
        shift = self.watch.kidnap_due(t)
        if shift is None:
            return
        g = self.grid
        moved = displaced(self.poses, shift)
        cell = np.floor((moved - g.origin) / g.resolution).astype(int)
        cell[:, 2] %= g.shape[2]
        inside = np.all((cell >= 0) & (cell < np.array(g.shape)), axis=1)
        belief = np.zeros(g.shape)
        np.add.at(belief, tuple(cell[inside].T), self.hf.belief.ravel()[inside])
        self.hf = HistogramFilter(g, belief if belief.sum() > 0 else np.ones(g.shape))


def _actual(command, dt: float, k_move: float, k_spin: float, slowdown: float) -> np.ndarray:
    """The increments [ds, dtheta] [m, rad] a held command [v, omega] drives in ``dt``: the speed times
    (1 - slowdown |omega|) (not below 0), the turn rate times ``k_move``, or ``k_spin`` in place."""
    v, w = float(command[0]), float(command[1])
    k = k_move if abs(v) > SPIN_SPEED else k_spin
    return np.array([max(0.0, 1.0 - slowdown * abs(w)) * v * dt, k * w * dt])


def _correlated(std: float, t: float, previous: float | None, tau: float) -> float:
    """The variance a reading at ``t`` adds for an error of stationary ``std`` correlated by
    rho = exp(-dt / tau) with the reading at ``previous``: std^2 (1 + rho) / (1 - rho), the variance per
    reading that gives a stationary state the information of the correlated sequence (a first-order
    Gauss-Markov error; the first reading: std^2). dt is at least 1 ms, the log's time resolution."""
    if previous is None or std == 0.0:
        return std * std
    rho = math.exp(-max(t - previous, 1e-3) / tau)
    return std * std * (1.0 + rho) / (1.0 - rho)


PIPELINE = Pipeline(
    "grid-localization",
    "Grid (histogram) localization over (x, y, theta) cells on a landmark map, from a uniform belief",
    SETTINGS,
    run,
)
