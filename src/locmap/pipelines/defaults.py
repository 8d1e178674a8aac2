"""Settings and defaults that several pipelines share, declared once (the pipelines import them from here).

``LOCALIZATION`` is the landmark-map localization filter's: ``ekf-localization`` and ``ukf-localization`` take
all of it, ``cooperative-localization`` all but the single-robot ones (``SINGLE_ROBOT``; each robot's block
is that filter's state), ``pf-localization`` the noise, calibration and first-fix settings (``named``).
``LOSS`` and ``ODOMETRY`` are the kinds of the snapshot pipelines' robust loss and odometry settings.
``SLAM`` are ``ekf-slam``'s settings, which ``fastslam`` shares but for ``method``; a SLAM setting left at
null takes its value from the defaults of the recording's reading stream, ``SLAM_BY_STREAM`` (also the
defaults of ``graph-slam`` on recordings): the two differ only in association and gating. ``GRID_MAP`` are the
grid-map settings of ``occupancy-grid``, ``laser-mcl`` and ``scan-to-map`` (resolution, ranges, inverse sensor
model), ``LASER_MCL`` the laser MCL's of ``laser-mcl`` and ``scan-to-map`` (whose global start it is).

Every default here is neutral, a property of no robot: no command lag, unit scales, no slowdown. What a
platform adds (MR.CLAM's lag and turn scales, its camera's noise, Victoria Park's laser) lives in its profile
(``locmap.pipelines.profiles``), which the runner lays over these defaults.
"""

from __future__ import annotations

import numpy as np

from ..data.recording import INPUT_STREAMS
from ..localization.calibration import SensorCalibration
from .base import Setting
from .kinds import FLAG, NON_NEGATIVE, POSITIVE, Choice, Integer, Number, Vector

__all__ = [
    "PLACE_RECOGNITION",
    "GRID_MAP",
    "LASER_MCL",
    "LOCALIZATION",
    "LOSS",
    "ODOMETRY",
    "SENSOR_CALIBRATION",
    "SINGLE_ROBOT",
    "SLAM",
    "SLAM_BY_STREAM",
    "SLAM_SENSOR",
    "named",
    "sensor_calibration",
    "virtual_settings",
    "without",
]

# the robust losses of the snapshot solvers (gnss-wls, trilateration, beacon-pose, triangulation)
LOSS = Choice("none", "huber", "cauchy")
# the odometry the snapshot pipelines dead-reckon between epochs (``trilateration.dead_reckon_at``); "": the
# recording's first
ODOMETRY = Choice("", "increments", "velocity")

LOCALIZATION = (
    Setting(
        "init",
        "data",
        "",
        "data: first fix from >= 2 landmarks; truth: the true pose (evaluation only)",
        Choice("data", "truth"),
    ),
    Setting("init_window", 5.0, "s", "readings of the first fix lie within this window", NON_NEGATIVE),
    Setting("init_landmarks", 3, "", "distinct landmarks the first fix needs (at least 2)", Integer(ge=2)),
    Setting("range_std", 0.07, "m", "white range noise (standard deviation)", POSITIVE),
    Setting("bearing_std", 0.02, "rad", "white bearing noise (standard deviation)", POSITIVE),
    Setting("range_scale_std", 0.05, "", "prior standard deviation of the range scale", NON_NEGATIVE),
    Setting(
        "range_distortion_std",
        1.0,
        "1/rad^2",
        "prior std of d_r: the range is (s_r + d_r bearing^2) times the true one (a camera's distortion)",
        NON_NEGATIVE,
    ),
    Setting("range_offset_std", 0.05, "m", "prior standard deviation of the range offset", NON_NEGATIVE),
    Setting("bearing_bias_std", 0.01, "rad", "prior standard deviation of the bearing bias", NON_NEGATIVE),
    Setting(
        "range_error_std", 0.15, "m", "stationary std of each landmark's correlated range error", NON_NEGATIVE
    ),
    Setting("range_error_tau", 5.0, "s", "correlation time of the landmarks' range errors", POSITIVE),
    Setting(
        "range_common_std",
        0.1,
        "m",
        "stationary std of the range error common to all landmarks",
        NON_NEGATIVE,
    ),
    Setting("range_common_tau", 3.0, "s", "correlation time of the common range error", POSITIVE),
    Setting(
        "gate",
        0.99,
        "",
        "chi-square probability of the NIS validation gate (1 disables it)",
        Number(gt=0.0, le=1.0),
    ),
    Setting(
        "alpha",
        [0.01, 0.001, 0.001, 0.0001],
        "",
        "input noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)",
        Vector(4, ge=0.0),
    ),
    Setting(
        "calibrate",
        True,
        "",
        "estimate command scales, a correlated turn-rate error, the range scale/offset, the bearing bias and "
        "the landmarks' correlated range errors online",
        FLAG,
    ),
    Setting(
        "slowdown_prior",
        [0.0, 0.3],
        "s/rad",
        "prior mean and std of c_v: the speed is (k_v - c_v |omega|) times the commanded speed",
        Vector(2, ge=0.0),
    ),
    Setting(
        "spin_scale_prior",
        [1.0, 0.3],
        "",
        "prior mean and std of the turn-rate scale in place",
        Vector(2, ge=0.0),
    ),
    Setting("lag", 0.0, "s", "dead time between a logged command and the drive acting on it", NON_NEGATIVE),
    Setting(
        "scale_prior_std",
        [0.1, 0.3],
        "",
        "prior standard deviation of the speed and turn-rate scales",
        Vector(2, ge=0.0),
    ),
    Setting(
        "scale_walk",
        [0.002, 0.01],
        "1/sqrt(s)",
        "random-walk density of the speed and turn-rate scales",
        Vector(2, ge=0.0),
    ),
    Setting("bias_std", 0.05, "rad/s", "stationary std of the correlated turn-rate error", NON_NEGATIVE),
    Setting("bias_tau", 2.0, "s", "correlation time of the turn-rate error", POSITIVE),
    Setting(
        "relocalize_after",
        5,
        "",
        "after this many readings gated out in a row, reset the pose to a closed-form fix (0: never)",
        Integer(ge=0),
    ),
    Setting(
        "relocalize_window", 2.0, "s", "readings of a relocalization fix lie within this window", NON_NEGATIVE
    ),
    Setting(
        "relocalize_std",
        0.3,
        "m",
        "a closed-form fix (first or relocalization) must determine x, y to this std",
        POSITIVE,
    ),
    Setting("iterations", 1, "", "EKF update iterations (more than 1: iterated EKF)", Integer(ge=1)),
    Setting("epoch", 0.1, "s", "longest time between estimate epochs", POSITIVE),
    Setting(
        "odometry",
        None,
        "",
        "odometry stream (None: the recording's first; velocity commands are calibrated)",
        Choice(*INPUT_STREAMS),
    ),
    Setting(
        "drive",
        "auto",
        "",
        '"auto" (from the stream and metadata) or the drive of a non-velocity stream',
        Choice("auto", "unicycle", "differential", "ackermann", "tricycle"),
    ),
    Setting("k_wheel", 1e-4, "m^2/m", "wheel travel variance per metre (wheels, ticks)", NON_NEGATIVE),
    Setting("k_speed", 1e-3, "m^2/m", "encoder travel variance per metre (speed and steering)", NON_NEGATIVE),
    Setting("steering_std", 0.01, "rad", "steering noise per step (speed and steering)", NON_NEGATIVE),
    Setting("smooth", False, "", "Rauch-Tung-Striebel smoothing of the filtered run", FLAG),
    Setting(
        "outliers",
        0.0,
        "",
        "fraction of readings replaced by uniform outliers (robustness experiments)",
        Number(ge=0.0, lt=1.0),
    ),
)

# the settings of LOCALIZATION that only the single-robot filters take
# the LOCALIZATION settings of the range-bearing calibration, in SensorCalibration's order
SENSOR_CALIBRATION = (
    "range_scale_std",
    "range_distortion_std",
    "range_offset_std",
    "bearing_bias_std",
    "range_error_std",
    "range_error_tau",
    "range_common_std",
    "range_common_tau",
)
SINGLE_ROBOT = ("iterations", "smooth", "outliers", "odometry", "drive", "k_wheel", "k_speed", "steering_std")

SLAM_BY_STREAM = {
    "landmarks": {
        "association": "known",
        "range_std": 0.15,
        "bearing_std": 0.05,
        "alpha": [0.05, 0.02, 0.02, 0.005],
        "k_wheel": 1e-4,
        "k_encoder": 1e-3,
        "steering_std": 0.01,
        "gate": 0.9999,
        "new_gate": 0.9999,
        "min_range": 0.0,
        "max_range": 1e9,
        "confirm": 3,
        "max_misses": 3,
        "patience": 20,
    },
    "detections": {
        "association": "unknown",
        "range_std": 0.15,
        "bearing_std": 0.05,
        "alpha": [0.05, 0.02, 0.02, 0.005],
        "k_wheel": 1e-4,
        "k_encoder": 1e-3,
        "steering_std": 0.01,
        "gate": 0.99,
        "new_gate": 0.9999,
        "min_range": 0.0,
        "max_range": 1e9,
        "confirm": 3,
        "max_misses": 4,
        "patience": 25,
    },
}

# the SLAM settings of the sensor and the odometry (graph-slam takes these of SLAM)
SLAM_SENSOR = (
    "range_std",
    "bearing_std",
    "alpha",
    "k_wheel",
    "k_encoder",
    "steering_std",
    "min_range",
    "max_range",
)
_GATE = Number(gt=0.0, lt=1.0)
SLAM = (
    Setting(
        "init", "origin", "", "origin (the map frame is the start pose) or truth", Choice("origin", "truth")
    ),
    Setting("association", None, "", "known (by id) or unknown", Choice("known", "unknown")),
    Setting(
        "method", "nn", "", "unknown association: nn (gated nearest neighbour) or jcbb", Choice("nn", "jcbb")
    ),
    Setting("range_std", None, "m", "range noise standard deviation", POSITIVE),
    Setting("bearing_std", None, "rad", "bearing noise standard deviation", POSITIVE),
    Setting(
        "alpha",
        None,
        "",
        "unicycle input noise for velocity odometry (a1 rad, a2 rad^2/m, a3 m, a4)",
        Vector(4, ge=0.0),
    ),
    Setting("k_wheel", None, "m^2/m", "differential drive: wheel travel variance per metre", NON_NEGATIVE),
    Setting("k_encoder", None, "m^2/m", "Ackermann: encoder travel variance per metre", NON_NEGATIVE),
    Setting("steering_std", None, "rad", "Ackermann: steering noise per step", NON_NEGATIVE),
    Setting(
        "gate", None, "", "chi-square gate probability of an association (known: outlier rejection)", _GATE
    ),
    Setting(
        "new_gate", None, "", "unknown association: a reading outside this gate starts a landmark", _GATE
    ),
    Setting("min_range", None, "m", "readings nearer than this are ignored", NON_NEGATIVE),
    Setting(
        "max_range", None, "m", "readings farther than this are ignored (also the visibility range)", POSITIVE
    ),
    Setting("confirm", None, "", "associations that confirm a landmark", Integer(ge=1)),
    Setting("max_misses", None, "", "misses that remove a tentative landmark", Integer(ge=1)),
    Setting("patience", None, "", "scans after which a still tentative landmark is removed", Integer(ge=1)),
    Setting(
        "gnss_outlier",
        10.0,
        "m",
        "GPS fixes farther than this from the aligned path are not scored",
        POSITIVE,
    ),
)


def named(settings: tuple[Setting, ...], *names: str) -> tuple[Setting, ...]:
    """The settings called ``names``, in that order."""
    by_name = {s.name: s for s in settings}
    return tuple(by_name[name] for name in names)


def without(settings: tuple[Setting, ...], *names: str) -> tuple[Setting, ...]:
    """``settings`` but those called ``names``, in their order."""
    return tuple(s for s in settings if s.name not in names)


def sensor_calibration(settings: dict) -> SensorCalibration:
    """The range-bearing sensor's calibration model from the settings (``SENSOR_CALIBRATION``)."""
    return SensorCalibration(*(settings[k] for k in SENSOR_CALIBRATION))


def virtual_settings(heading_noise: float, virtual: str) -> tuple[Setting, ...]:
    """``heading_noise`` (default given), ``loss`` and ``odometry`` of the snapshot pose pipelines that move
    old readings by the odometry (``virtual``: what the moved readings are called in the help)."""
    return (
        Setting(
            "heading_noise",
            heading_noise,
            "rad/s",
            "added to a virtual bearing's noise per second since it was taken",
            NON_NEGATIVE,
        ),
        Setting("loss", "huber", "", "robust loss: none, huber or cauchy", LOSS),
        Setting(
            "odometry", "", "", f"odometry stream for {virtual} (default: the recording's first)", ODOMETRY
        ),
    )


GRID_MAP = (
    Setting("resolution", 0.05, "m", "cell size of the grid map", POSITIVE),
    Setting("min_range", 0.05, "m", "shorter returns are ignored", NON_NEGATIVE),
    Setting("max_range", 40.0, "m", "returns at or beyond it are no-return beams", POSITIVE),
    Setting(
        "free_range", 10.0, "m", "a no-return beam marks free space up to this range (0: none)", NON_NEGATIVE
    ),
    Setting(
        "p_occ", 0.7, "", "inverse sensor model: p(occupied) of a beam's end cell", Number(gt=0.5, lt=1.0)
    ),
    Setting(
        "p_free",
        0.4,
        "",
        "inverse sensor model: p(occupied) of a cell a beam crosses",
        Number(gt=0.0, lt=0.5),
    ),
    Setting("p_min", 0.12, "", "clamping: lowest p(occupied) of a cell", Number(gt=0.0, lt=0.5)),
    Setting("p_max", 0.97, "", "clamping: highest p(occupied) of a cell", Number(gt=0.5, lt=1.0)),
)

LASER_MCL = (
    Setting("map_fraction", 0.5, "", "the first part of the span that makes the map", Number(gt=0.0, lt=1.0)),
    Setting(
        "localize_duration",
        None,
        "s",
        "seconds localized after the map's part (null: to the end)",
        POSITIVE,
    ),  # fmt: skip
    Setting("particles", 100000, "", "particles of the global start (and the KLD maximum)", Integer(ge=10)),
    Setting("n_min", 3000, "", "KLD minimum particle count", Integer(ge=1)),
    Setting("kld_epsilon", 0.05, "", "KLD bound epsilon", POSITIVE),
    Setting("kld_bin", [0.2, 0.2, 0.1], "m, m, rad", "KLD histogram bin", Vector(3, gt=0.0)),
    Setting("resample_threshold", 0.5, "", "resample when ESS < this fraction", Number(ge=0.0, le=1.0)),
    Setting(
        "ess_target",
        0.3,
        "",
        "progressive correction keeps the ESS at this fraction",
        Number(gt=0.0, lt=1.0),
    ),  # fmt: skip
    Setting("sigma", 0.05, "m", "likelihood field: hit noise", POSITIVE),
    Setting(
        "sigma_levels",
        4,
        "",
        "likelihood fields of sigma, 2 sigma, 4 sigma, ... for spread clouds",
        Integer(ge=1),
    ),  # fmt: skip
    Setting("z_rand", 0.1, "", "likelihood field: random-return weight", Number(gt=0.0, lt=1.0)),
    Setting("beam_step", 4, "", "use every n-th beam", Integer(ge=1)),
    Setting(
        "beam_weight",
        0.5,
        "",
        "log-likelihood weight of a beam (beams are not independent)",
        Number(gt=0.0, le=1.0),
    ),  # fmt: skip
    Setting(
        "alphas", [0.1, 0.02, 0.05, 0.01], "", "odometry noise alpha1..4 (Table 5.6)", Vector(4, ge=0.0)
    ),  # fmt: skip
    Setting("alpha_slow", 0.01, "", "augmented MCL: slow likelihood average rate", NON_NEGATIVE),
    Setting("alpha_fast", 0.1, "", "augmented MCL: fast rate (0: no injection)", NON_NEGATIVE),
    Setting("inject_ratio", 0.2, "", "inject only when w_fast < ratio * w_slow", Number(gt=0.0, le=1.0)),
    Setting(
        "kidnap",
        None,
        "s, m, m, rad",
        "[t, dx, dy, dtheta]: a false increment at t (null: none)",
        Vector(4),
    ),  # fmt: skip
)


PLACE_RECOGNITION = (  # place-recognition, and laser-slam's loop search
    Setting("min_gap", 30.0, "s", "loop partners are at least this much older", NON_NEGATIVE),
    Setting("stitch", 5, "", "neighbouring scans stitched into a scan's cloud", Integer(ge=0)),
    Setting("descriptor_radius", 15.0, "m", "Scan Context's outer radius", POSITIVE),
    Setting("candidates", 50, "", "nearest ring keys ranked by the descriptor distance", Integer(ge=1)),
    Setting("verify", 2, "", "candidates verified by ICP from each search", Integer(ge=1)),
    Setting("search_radius", 0.0, "m", "also verify scans this near in the estimate (0: none)", NON_NEGATIVE),
    Setting("max_loops", 1, "", "loops kept per query scan", Integer(ge=1)),
    Setting("verify_distance", 1.0, "m", "ICP's first correspondence gate (it halves twice)", POSITIVE),
    Setting("min_fitness", 0.8, "", "fraction of points matched at the final gate", Number(gt=0.0, le=1.0)),
    Setting("max_rmse", 0.08, "m", "largest RMS distance of the matched points", POSITIVE),
    Setting("max_offset", 2.0, "m", "a loop's measured offset is at most this", POSITIVE),
    Setting("max_angle", float(np.deg2rad(30.0)), "rad", "and its heading change at most this", POSITIVE),
)
