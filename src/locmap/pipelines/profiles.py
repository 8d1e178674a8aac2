"""Platform profiles: what is a property of a robot or a sensor, in one named TOML file per platform.

A pipeline's own defaults are neutral (no command lag, unit scales, no distortion: ``locmap run ...
--profile none``). A Recording names its platform (``Recording.platform``, set by its loader or by the
``platform`` key of a recording folder); the runner looks up the profile of that name among those shipped in
``locmap/profiles/`` (``PROFILES``), takes the values it binds to the pipeline's settings (``BINDINGS``) and
lets ``--config`` and ``--set`` override them. A profile file reads::

    name = "mrclam"
    description = "UTIAS MR.CLAM: iRobot Create robots driven by velocity commands, a camera reading barcodes"

    [command]                      # a section: the velocity-command drive
    source = "fitted with ground truth (Vicon) on MR.CLAM Dataset7 robots 1-5"
    lag = 0.2                      # takes the section's source
    turn_scale = { value = 0.85, source = "median of robots 1-5 (evidence/localization_errors.py)" }

Every value says how it was obtained: its own ``source`` or its section's (a value without either is an
error). Keys are ``section.key`` of ``KEYS``, which gives each one's kind, unit and meaning; an unknown key,
a value of the wrong kind or a missing source is a FormatError naming the file, the line and the key. One
sensor has one description: ``ekf-slam`` takes the camera's white and correlated range errors as one white
noise (the root sum of their variances, ``_total``; the bearing with its bias), the localization filters take
them apart.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FormatError, SettingsError
from .kinds import NON_NEGATIVE, POSITIVE, Vector

__all__ = [
    "BINDINGS",
    "KEYS",
    "NEUTRAL",
    "PROFILES",
    "Profile",
    "ProfileValue",
    "load_profile",
    "profile_of",
    "profile_settings",
    "resolve_with_profile",
]

PROFILES = Path(__file__).resolve().parent.parent / "profiles"

_PAIR = Vector(2)
_SCALES = Vector(2, ge=0.0)
_ALPHA = Vector(4, ge=0.0)
# key: (kind, unit, meaning)
KEYS = {
    "command.lag": (NON_NEGATIVE, "s", "dead time between a logged velocity command and the drive acting"),
    "command.turn_scale": (NON_NEGATIVE, "", "true/commanded turn rate while driving"),
    "command.spin_scale": (NON_NEGATIVE, "", "true/commanded turn rate when turning in place"),
    "command.spin_scale_std": (NON_NEGATIVE, "", "prior spread of the turn scale in place"),
    "command.slowdown": (NON_NEGATIVE, "s/rad", "the speed is (1 - slowdown |omega|) times the command's"),
    "command.slowdown_std": (NON_NEGATIVE, "s/rad", "prior spread of the slowdown"),
    "command.speed_scale_range": (_SCALES, "", "[low, high] the speed scale lies in"),
    "command.turn_scale_range": (_SCALES, "", "[low, high] the turn scale while driving lies in"),
    "command.spin_scale_range": (_SCALES, "", "[low, high] the turn scale in place lies in"),
    "command.slowdown_range": (_SCALES, "s/rad", "[low, high] the slowdown lies in"),
    "range_bearing.range_std": (POSITIVE, "m", "white range noise"),
    "range_bearing.bearing_std": (POSITIVE, "rad", "white bearing noise"),
    "range_bearing.bearing_bias_std": (NON_NEGATIVE, "rad", "spread of a bearing bias (constant per run)"),
    "range_bearing.range_error_std": (NON_NEGATIVE, "m", "each landmark's range error, correlated in time"),
    "range_bearing.range_error_tau": (POSITIVE, "s", "correlation time of a landmark's range error"),
    "range_bearing.range_common_std": (NON_NEGATIVE, "m", "the range error common to all landmarks"),
    "range_bearing.range_common_tau": (POSITIVE, "s", "correlation time of the common range error"),
    "range_bearing.min_range": (NON_NEGATIVE, "m", "readings nearer than this are not trusted"),
    "range_bearing.max_range": (POSITIVE, "m", "farthest reading (also the visibility range)"),
    "range_bearing.range_model": (_PAIR, "-, 1/rad^2", "[s, d]: ranges read (s + d bearing^2) times true"),
    "range_bearing_residual.range_std": (POSITIVE, "m", "white range noise after the fixed range model"),
    "range_bearing_residual.bearing_std": (POSITIVE, "rad", "bearing noise beside a fixed range model"),
    "range_bearing_residual.range_error_std": (NON_NEGATIVE, "m", "per-landmark correlated range error"),
    "range_bearing_residual.range_error_tau": (POSITIVE, "s", "its correlation time"),
    "range_bearing_residual.range_common_std": (NON_NEGATIVE, "m", "common correlated range error"),
    "range_bearing_residual.range_common_tau": (POSITIVE, "s", "its correlation time"),
    "ranger.range_std": (POSITIVE, "m", "range noise of a range-only sensor (radio beacons)"),
    "ranger.scale_std": (NON_NEGATIVE, "", "spread of its range scale about 1"),
    "ranger.offset_std": (NON_NEGATIVE, "m", "spread of its range offset about 0"),
    "odometry.alpha": (_ALPHA, "", "increments' noise (a1 rad, a2 rad^2/m, a3 m, a4 m^2/rad)"),
    "vehicle.k_encoder": (NON_NEGATIVE, "m^2/m", "rear-axle encoder travel variance per metre"),
    "vehicle.steering_std": (NON_NEGATIVE, "rad", "steering noise per step"),
}


@dataclass(frozen=True)
class ProfileValue:
    """One number (or list) of a profile and how it was obtained."""

    value: object
    source: str


@dataclass(frozen=True)
class Profile:
    """A named platform's values (``section.key`` -> ProfileValue) and the file they came from."""

    name: str
    description: str = ""
    values: Mapping[str, ProfileValue] = field(default_factory=dict)
    path: str = ""


NEUTRAL = Profile("none", "neutral library defaults")


def _total(*stds: float | None) -> float:
    """One white noise for white and correlated errors together: sqrt(sum of their variances); a missing
    (None) error counts as none."""
    return math.sqrt(sum(s * s for s in stds if s is not None))


_RB = "range_bearing."
_RES = "range_bearing_residual."
# a binding: setting -> profile key, or (function, keys...) of the values of the keys: the first must be in
# the profile, the others may be missing (None)
_COMMAND_PRIORS = {
    "lag": "command.lag",
    "slowdown_prior": (lambda m, s: [m, s], "command.slowdown", "command.slowdown_std"),
    "spin_scale_prior": (lambda m, s: [m, s], "command.spin_scale", "command.spin_scale_std"),
}
_NOISE = (
    "range_std",
    "bearing_std",
    "range_error_std",
    "range_error_tau",
    "range_common_std",
    "range_common_tau",
)
_CAMERA = {k: _RB + k for k in (*_NOISE, "bearing_bias_std")}
_LOCALIZATION = _COMMAND_PRIORS | _CAMERA
_SLAM = {
    "range_std": (_total, _RB + "range_std", _RB + "range_error_std", _RB + "range_common_std"),
    "bearing_std": (_total, _RB + "bearing_std", _RB + "bearing_bias_std"),
    "min_range": _RB + "min_range",
    "max_range": _RB + "max_range",
    "k_encoder": "vehicle.k_encoder",
    "steering_std": "vehicle.steering_std",
}
BINDINGS: dict[str, dict[str, str | tuple]] = {
    "ekf-localization": _LOCALIZATION,
    "ukf-localization": _LOCALIZATION,
    "cooperative-localization": _LOCALIZATION,
    "pf-localization": {"lag": "command.lag"}
    | _CAMERA
    | {
        "speed_scale": "command.speed_scale_range",
        "turn_scale": "command.turn_scale_range",
        "slowdown": "command.slowdown_range",
        "spin_scale": "command.spin_scale_range",
    },
    "grid-localization": {
        "lag": "command.lag",
        "turn_scale": (lambda a, b: [a, b], "command.turn_scale", "command.spin_scale"),
        "slowdown": "command.slowdown",
        "range_model": _RB + "range_model",
        **{k: _RES + k for k in _NOISE},
    },
    "ekf-slam": _SLAM,
    # FastSLAM with few particles degenerates on the camera's own noise (MR.CLAM Dataset7 robot 1, 90 s,
    # 30 particles, 2.0: map error 0.53 m against 0.24 m at 0.15 m / 0.05 rad): it keeps its defaults there
    "fastslam": {k: v for k, v in _SLAM.items() if k not in ("range_std", "bearing_std")},
    "graph-slam": _SLAM,
    "range-only": {
        "range_std": "ranger.range_std",
        "scale_std": "ranger.scale_std",
        "offset_std": "ranger.offset_std",
        "alpha": "odometry.alpha",
    },
}


def profile_settings(pipeline, profile: Profile) -> dict[str, tuple[object, str]]:
    """The settings of ``pipeline`` that ``profile`` gives: name -> (value, how it was obtained)."""
    names = {s.name for s in pipeline.settings}
    out = {}
    for name, binding in BINDINGS.get(pipeline.name, {}).items():
        fn, *keys = (None, binding) if isinstance(binding, str) else binding
        if name not in names or keys[0] not in profile.values:
            continue
        found = [k for k in keys if k in profile.values]
        values = [profile.values[k].value if k in profile.values else None for k in keys]
        value = values[0] if fn is None else fn(*values)
        sources = dict.fromkeys(profile.values[k].source for k in found)
        out[name] = (value, f"profile {profile.name}: {' + '.join(found)} ({'; '.join(sources)})")
    return out


def resolve_with_profile(pipeline, settings: Mapping, profile: Profile) -> tuple[dict, dict]:
    """The settings of a run: the pipeline's defaults, over them the profile's values, over those
    ``settings`` (``Pipeline.resolve`` checks them all); and what the profile gave ({name, path, settings:
    {setting: how it was obtained}})."""
    given = {k: v for k, v in profile_settings(pipeline, profile).items() if k not in settings}
    resolved = pipeline.resolve({**{k: value for k, (value, _) in given.items()}, **settings})
    used = {"name": profile.name, "path": profile.path, "settings": {k: src for k, (_, src) in given.items()}}
    return resolved, used


def profile_of(recording) -> Profile:
    """The shipped profile of the platform ``recording`` names (``Recording.platform``); NEUTRAL when it
    names none, or one without a profile, or ``recording`` is None."""
    platform = None if recording is None else recording.platform
    if platform and re.fullmatch(r"[A-Za-z0-9_-]+", platform) and (PROFILES / f"{platform}.toml").is_file():
        return load_profile(platform)
    return NEUTRAL


def load_profile(spec: str | Path) -> Profile:
    """``none`` (NEUTRAL), the name of a shipped profile (``PROFILES``) or a profile file, validated."""
    text = str(spec)
    if text == "none":
        return NEUTRAL
    shipped = PROFILES / f"{text}.toml"
    path = shipped if re.fullmatch(r"[A-Za-z0-9_-]+", text) and shipped.is_file() else Path(spec)
    if not path.is_file():
        names = ", ".join(sorted(p.stem for p in PROFILES.glob("*.toml")))
        raise SettingsError(f"--profile {text}: no such profile or file (profiles: none, {names})")
    return _parse(path, path.read_text())


def _parse(path: Path, text: str) -> Profile:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        line = re.search(r"line (\d+)", str(e))
        raise FormatError(path, int(line.group(1)) if line else None, f"not valid TOML: {e}") from None
    for key in ("name", "description"):
        if not isinstance(doc.get(key, ""), str):
            raise FormatError(path, _line(text, None, key), f"{key} must be a string")
    values = {}
    for section, table in doc.items():
        if section in ("name", "description"):
            continue
        if not isinstance(table, dict):
            raise FormatError(path, _line(text, None, section), f"{section}: expected a [section] table")
        values.update(_section(path, text, section, table))
    return Profile(str(doc.get("name", path.stem)), str(doc.get("description", "")), values, str(path))


def _section(path: Path, text: str, section: str, table: dict) -> dict[str, ProfileValue]:
    """The checked values of one ``[section]`` (module docstring)."""
    common = table.get("source")
    out = {}
    for key, raw in table.items():
        if key == "source":
            continue
        name, line = f"{section}.{key}", _line(text, section, key)
        if name not in KEYS:
            raise FormatError(path, line, f"unknown key {name}; known: {', '.join(KEYS)}")
        value, source = (
            (raw.get("value"), raw.get("source", common)) if isinstance(raw, dict) else (raw, common)
        )
        kind, unit, _ = KEYS[name]
        if not isinstance(source, str) or not source.strip():
            raise FormatError(path, line, f"{name}: say how it was obtained (its source or the section's)")
        try:
            value = kind.convert(value)
        except ValueError:
            unit = f" [{unit}]" if unit else ""
            raise FormatError(
                path, line, f"{name}: got {value!r}, expected {kind.describe()}{unit}"
            ) from None
        out[name] = ProfileValue(value, source)
    return out


def _line(text: str, section: str | None, key: str) -> int | None:
    """The 1-based line of ``key =`` (inside ``[section]``, or before any section), None if not found."""
    inside = section is None
    for i, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith("["):
            inside = stripped.strip("[] ") == section
        elif inside and re.match(rf"{re.escape(key)}\s*=", stripped):
            return i
    return None
