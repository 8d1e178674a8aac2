"""The ``dead-reckoning`` pipeline: integrate a recording's odometry through its drive model, with covariance.

The drive follows the odometry stream (``drive`` = "auto"): ``velocity`` commands and ``increments`` through
the Unicycle (u = [v dt, omega dt] or [distance, dtheta]), ``wheels`` and ``ticks`` through the differential
drive (the recording's wheel radius, axle and ticks per revolution), ``speed_steering`` through the Ackermann
car (``metadata["car"]``: wheelbase L, encoder offset H). Steps longer than ``max_dt`` are split evenly, so an
estimate comes at least every ``max_dt`` seconds. ``calibrated`` applies systematic-error parameters:
[scale_v, scale_omega, bias_omega] for velocity commands, [scale_distance, scale_dtheta] for increments,
[E_d, E_b] for wheels and ticks (see ``locmap.odometry.calibration`` and ``umbmark``).

Scoring: dead reckoning from ``init=origin`` knows only where it started, so its Result is in the ``odom``
frame with alignment ``origin``: the runner makes its first pose coincide with the ground truth's and reports
the drift (``final_position_error_m`` at the last scored epoch, ``error_per_100m`` per 100 m of the truth's
path). From ``init=truth`` or a given pose it is in the data's frame, scored with NEES. Without ground truth
but with GNSS (Victoria Park) the GNSS fixes are fitted by a planar rigid transform over the first
``align_distance`` metres travelled; the errors after that are the drift (``gnss_*``).
"""

from __future__ import annotations

import numpy as np

from ..data.recording import INPUT_STREAMS, Recording
from ..errors import SettingsError
from ..models.drives import Ackermann, DifferentialDrive, Tricycle
from ..models.motion import Unicycle, velocity_increment
from ..odometry.dead_reckoning import dead_reckon
from .base import Pipeline, Result, Setting
from .kinds import FLAG, NON_NEGATIVE, POSITIVE, AnyOf, Choice, NumberMap, Vector
from .odometry import HELD, odometry_stream, walk

__all__ = ["PIPELINE", "drive_inputs", "run"]


def run(rec: Recording, settings: dict, rng: np.random.Generator, progress) -> Result:
    """Dead-reckon ``rec``'s odometry from the initial pose the settings choose."""
    stream = odometry_stream(rec, settings["odometry"])
    t, raw, dt = _steps(rec, stream)
    t0 = t[0] - dt[0]
    if dt[0] == 0.0:  # an increment stream's first reading: its travel began before the clock's first event
        t, raw, dt = t[1:], raw[1:], dt[1:]
    t, raw, dt = _subdivide(t, raw, dt, stream in HELD, settings["max_dt"])
    model, u, U, drive = drive_inputs(rec, stream, raw, dt, settings)
    x0 = _initial_pose(rec, settings["init"], t0)
    P0 = np.diag(np.square(np.asarray(settings["init_std"], dtype=float)))
    dr = dead_reckon(model, x0, P0, u, U)
    times = np.concatenate([[t0], t])
    odom = isinstance(settings["init"], str) and settings["init"] == "origin"
    return Result(
        times,
        dr.poses,
        dr.covs,
        frame="odom" if odom else "map",
        alignment="origin" if odom else "none",
        scoring={"drift": True, "gnss_align_distance_m": float(settings["align_distance"])},
        counters={"odometry": stream, "drive": drive, "steps": len(u)},
        extra_metrics={"path_length_m": float(np.sum(np.hypot(*np.diff(dr.poses[:, :2], axis=0).T)))},
    )


PIPELINE = Pipeline(
    "dead-reckoning",
    "dead reckoning of the odometry through the drive model, with the propagated covariance",
    settings=(
        Setting(
            "init",
            "origin",
            "",
            '"origin", "truth" (first ground-truth pose) or [x, y, theta]',
            AnyOf(Choice("origin", "truth"), Vector(3)),
        ),
        Setting(
            "init_std",
            [0.01, 0.01, 0.001],
            "m, m, rad",
            "standard deviations of the initial pose",
            Vector(3, ge=0.0),
        ),
        Setting(
            "odometry",
            None,
            "",
            "odometry stream to use (None: the recording's first)",
            Choice(*INPUT_STREAMS),
        ),
        Setting(
            "drive",
            "auto",
            "",
            '"auto" (from the stream), "unicycle", "differential", "ackermann" or "tricycle"',
            Choice("auto", "unicycle", "differential", "ackermann", "tricycle"),
        ),
        Setting("exact", True, "", "integrate along the arc (True) or by the midpoint rule (False)", FLAG),
        Setting(
            "max_dt", 0.1, "s", "split longer steps so that an estimate comes at least this often", POSITIVE
        ),
        Setting(
            "alpha",
            [1e-3, 1e-4, 1e-3, 1e-4],
            "rad, rad^2/m, m, m^2/rad",
            "Unicycle input noise",
            Vector(4, ge=0.0),
        ),
        Setting(
            "k_wheel", 1e-4, "m^2/m", "wheel travel variance per metre (differential drive)", NON_NEGATIVE
        ),
        Setting("k_speed", 1e-3, "m^2/m", "encoder travel variance per metre (Ackermann)", NON_NEGATIVE),
        Setting("steering_std", 0.01, "rad", "steering noise per step (Ackermann)", NON_NEGATIVE),
        Setting("wheel_base", None, "m", "differential axle length (None: from the metadata)", POSITIVE),
        Setting("wheel_radius", None, "m", "wheel radius for ticks (None: from the metadata)", POSITIVE),
        Setting(
            "ticks_per_rev",
            None,
            "",
            "encoder ticks per wheel revolution (None: from the metadata)",
            POSITIVE,
        ),
        Setting(
            "car",
            None,
            "m",
            "{L: wheelbase, H: encoder offset left of the centreline} (None: metadata)",
            NumberMap(("L",), ("H",)),
        ),
        Setting(
            "calibrated",
            None,
            "",
            "systematic-error parameters to apply (module docstring; 3, 2, 2 or 1 numbers by stream)",
            Vector((1, 2, 3)),
        ),
        Setting(
            "align_distance", 50.0, "m", "travel over which GNSS is aligned to the dead reckoning", POSITIVE
        ),
    ),
    run=run,
)


# --- inputs ------------------------------------------------------------------------------------------------


def _steps(rec: Recording, stream: str):
    """End times (N,), raw inputs (N, 2) and durations (N,) of the odometry's motion steps."""
    steps = [s for s in walk(rec, stream) if s.u is not None]
    if not steps:
        raise SettingsError(f"recording {rec.name!r}: the {stream} stream holds no motion")
    t = np.array([s.t for s in steps])
    return t, np.array([s.u for s in steps], dtype=float), np.array([s.dt for s in steps])


def _subdivide(t, raw, dt, held: bool, max_dt: float):
    """Split each step into ceil(dt / max_dt) equal parts (held commands keep u, increments divide it)."""
    n = np.maximum(1, np.ceil(dt / max_dt - 1e-9)).astype(int)
    if np.all(n == 1):
        return t, raw, dt
    k = np.repeat(n, n)
    j = np.arange(k.size) - np.repeat(np.cumsum(n) - n, n)  # 0..n-1 within each step
    part = np.repeat(dt, n) / k
    t_new = np.repeat(t - dt, n) + (j + 1) * part
    u = np.repeat(raw, n, axis=0)
    if not held:
        u = u / k[:, None]
    return t_new, u, part


def drive_inputs(rec: Recording, stream: str, raw, dt, settings):
    """(model, inputs (N, m), input covariances (N, m, m), drive name) for the stream and settings.

    ``raw`` (N, 2) are the stream's values over steps of ``dt`` (N,) [s] (``walk``); ``settings`` holds the
    keys of this pipeline's drive settings. A ``speed_steering`` stream drives the Ackermann car, or the
    tricycle (``metadata["car"]["L"]`` its wheelbase) where ``drive`` or ``metadata["drive"]`` says so.
    """
    drive = settings["drive"]
    auto = {
        "velocity": "unicycle",
        "increments": "unicycle",
        "wheels": "differential",
        "ticks": "differential",
    }
    steered = "tricycle" if "tricycle" in (drive, rec.metadata.get("drive")) else "ackermann"
    auto["speed_steering"] = steered
    if drive == "auto":
        drive = auto[stream]
    if drive != auto[stream]:
        raise SettingsError(f"drive {drive!r} does not take the {stream} stream (it takes {auto[stream]!r})")
    exact = settings["exact"]
    cal = settings["calibrated"]
    needed = {"velocity": 3, "increments": 2, "wheels": 2, "ticks": 2, "speed_steering": 1}[stream]
    if cal is not None and len(cal) != needed:
        raise SettingsError(
            f"setting calibrated: got {cal}, expected {needed} numbers for the {stream} stream"
        )
    if drive == "unicycle":
        model = Unicycle(exact=exact)
        if stream == "velocity":
            s_v, s_w, b_w = cal if cal is not None else (1.0, 1.0, 0.0)
            u = velocity_increment(s_v * raw[:, 0], s_w * raw[:, 1] + b_w, dt)
        else:
            s_d, s_t = cal if cal is not None else (1.0, 1.0)
            u = raw * np.array([s_d, s_t])
        return model, u, model.input_noise(u, settings["alpha"]), drive
    if drive == "differential":
        E_d, E_b = cal if cal is not None else (1.0, 1.0)
        meta = rec.metadata
        base = _meta(settings["wheel_base"], meta, ("wheel_base", "wheel_base_m"), "wheel_base")
        model = DifferentialDrive(base, E_d=E_d, E_b=E_b, exact=exact)
        u = raw
        if stream == "ticks":
            radius = _meta(settings["wheel_radius"], meta, ("wheel_radius", "wheel_radius_m"), "wheel_radius")
            tpr = _meta(settings["ticks_per_rev"], meta, ("ticks_per_revolution",), "ticks_per_rev")
            u = DifferentialDrive(base, radius, tpr).wheels_from_ticks(raw)
        return model, u, model.input_noise(u, settings["k_wheel"], floor=1e-12), drive
    car = settings["car"] if settings["car"] is not None else rec.metadata.get("car")
    if not isinstance(car, dict) or "L" not in car:
        raise SettingsError(f"the {drive} drive needs car = {{L: wheelbase, H: encoder offset}} [m]")
    if drive == "tricycle":
        model = Tricycle(float(car["L"]), exact=exact)
    else:
        model = Ackermann(float(car["L"]), float(car.get("H", 0.0)), exact=exact)
    s_v = cal[0] if cal is not None else 1.0
    u = model.from_velocity(s_v * raw[:, 0], raw[:, 1], dt)
    U = model.input_noise(u, settings["k_speed"], settings["steering_std"])
    return model, u, U, drive


def _initial_pose(rec: Recording, init, t0: float) -> np.ndarray:
    if init == "origin":
        return np.zeros(3)
    if init == "truth":
        gt = rec.groundtruth
        if gt is None or len(gt) == 0:
            raise SettingsError(f"init=truth: recording {rec.name!r} has no ground truth")
        return gt.interpolate([t0]).planar[0] if gt.covers([t0])[0] else gt[0].planar[0]
    return np.asarray(init, dtype=float)


# --- recording metadata ----------------------------------------------------------------------------------


def _meta(given, meta, keys, name: str) -> float:
    if given is not None:
        return given
    for k in keys:
        if k in meta:
            return float(meta[k])
    raise SettingsError(f"setting {name} is needed: the recording's metadata has none of {', '.join(keys)}")
