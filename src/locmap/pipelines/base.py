"""What a pipeline is: named settings with defaults and units, a function from a Recording to a Result."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..data.recording import LandmarkMap
from ..data.trajectory import Trajectory
from ..errors import SettingsError
from ..evaluation.align import METHODS as ALIGNMENTS
from ..report.html import Section

__all__ = ["CONTRACT_FILES", "FRAMES", "Pipeline", "Result", "Setting", "States", "parse_assignment"]


@dataclass(frozen=True)
class Setting:
    """A pipeline setting: its default, unit ('' when unitless), a one-line description, and the ``kind`` of
    value it takes (``locmap.pipelines.kinds``: type and bounds or choices). A setting whose default is None
    also takes null (the pipeline then chooses, as its help says)."""

    name: str
    default: object
    unit: str
    help: str
    kind: object

    def __post_init__(self):
        if self.default is not None:
            try:
                ok = self.kind.convert(self.default) == self.default
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(
                    f"setting {self.name}: default {self.default!r} is not {self.kind.describe()}"
                )

    @property
    def nullable(self) -> bool:
        return self.default is None

    def check(self, value):
        """``value`` in its canonical form; a one-line SettingsError naming the setting, the value given and
        what is allowed otherwise."""
        if value is None and self.nullable:
            return None
        try:
            return self.kind.convert(value)
        except ValueError:
            unit = f" [{self.unit}]" if self.unit else ""
            raise SettingsError(
                f"setting {self.name}: got {_shown(value)}, expected {self.allowed()}{unit}"
            ) from None

    def allowed(self) -> str:
        """What the setting takes, in words ("a number > 0", "null or one of nn, jcbb")."""
        return ("null or " if self.nullable else "") + self.kind.describe()

    def as_json(self) -> dict:
        """name, type and bounds or choices, default, unit, nullable, help (``kinds`` documents the keys)."""
        return {
            "name": self.name,
            **self.kind.as_json(),
            "default": self.default,
            "unit": self.unit,
            "nullable": self.nullable,
            "help": self.help,
        }


# The files the runner writes from a Result; a pipeline's own ``files`` may not take these names.
CONTRACT_FILES = (
    "estimate.tum",
    "estimate.npz",
    "groundtruth.tum",
    "metrics.json",
    "states.npz",
    "landmarks.csv",
    "report.html",
)
FRAMES = ("map", "odom", "slam", "enu", "ecef", "graph")
_KIND_LABELS = {
    "pose2": ("x", "y", "theta"),
    "pose3": ("x", "y", "z", "qw", "qx", "qy", "qz"),
    "position2": ("x", "y"),
    "position3": ("x", "y", "z"),
}


@dataclass(frozen=True)
class States:
    """States that are not pose, written to states.npz: ``values`` (N, k) at times ``t`` (N,) [s], with a
    label and a unit per column (IMU biases, clock bias and drift, calibration terms)."""

    t: np.ndarray
    values: np.ndarray
    labels: tuple[str, ...]
    units: tuple[str, ...]

    def __post_init__(self):
        values = np.asarray(self.values, dtype=float).reshape(len(self.t), -1)
        if not (values.shape[1] == len(self.labels) == len(self.units)):
            raise ValueError(
                f"states: {values.shape[1]} columns, {len(self.labels)} labels, {len(self.units)} units"
            )
        object.__setattr__(self, "values", values)


@dataclass(frozen=True)
class Result:
    """What a pipeline returns: what it estimates, in which frame, and how that frame is scored.

    ``t`` (N,) are the estimate epochs [s] and ``mean`` (N, n) the estimate, whose leading columns are the
    ``kind``'s: ``pose2`` x y theta, ``pose3`` x y z qw qx qy qz, ``position2`` x y, ``position3`` x y z
    (``state_labels`` names the columns; the kind defaults from them). ``cov`` (N, d, d) is over the error
    coordinates ``cov_labels``: for pose3 the tangent space x y z rx ry rz (position in the frame, rotation
    vector on the right: R = R_est Exp(phi)); NaN where not computed, never zeros.

    ``frame`` names the estimate's frame (``FRAMES``: ``map`` the dataset's, ``odom`` the start pose's,
    ``slam`` a map of its own, ``enu`` about ``origin`` {lat_deg, lon_deg, height_m}, ``ecef``, ``graph`` a
    graph file's) and ``alignment`` what scoring needs against the truth: none, origin, se2, se3 or sim3.
    ``landmarks`` is an estimated map (written to landmarks.csv, scored against the surveyed map),
    ``states`` the non-pose states (states.npz), ``point_clouds`` point-cloud maps (name -> (N, 3) points [m]
    in the estimate's frame, written as ``name.ply``), ``nis`` the readings' NIS values of ``nis_dof`` for the
    verdict, ``scoring`` options of the scorer (``drift``: report drift figures; ``outages``: [[t0, t1], ...]
    [s] aiding outages to report the errors through; ``gnss_outlier_m`` and ``gnss_align_distance_m`` for
    scoring against GPS fixes).
    ``counters`` are the pipeline's own counts, ``sections`` extra report sections, ``files`` extra output
    files (name -> bytes; not a name of ``CONTRACT_FILES``), ``extra_metrics`` numbers for metrics.json;
    ``solver`` the solve's status ({final_cost, iterations, converged}) where there is one. ``grid`` is an
    estimated occupancy grid map (``mapping.OccupancyGrid``, in the estimate's frame): written as map.pgm,
    map.yaml and map.png and scored against the recording's scans at the truth (``scoring.score_map``;
    ``scoring["map_max_range_m"]`` [m] bounds the returns it counts).
    """

    t: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    state_labels: tuple[str, ...] = ("x", "y", "theta")
    kind: str | None = None
    frame: str = "map"
    alignment: str = "none"
    origin: Mapping[str, float] | None = None
    cov_labels: tuple[str, ...] | None = None
    landmarks: LandmarkMap | None = None
    states: States | None = None
    nis: np.ndarray | None = None
    nis_dof: int = 2
    scoring: Mapping[str, object] = field(default_factory=dict)
    solver: Mapping[str, object] | None = None
    counters: Mapping[str, object] = field(default_factory=dict)
    sections: list[Section] = field(default_factory=list)
    point_clouds: Mapping[str, np.ndarray] = field(default_factory=dict)
    files: Mapping[str, bytes] = field(default_factory=dict)
    extra_metrics: Mapping[str, object] = field(default_factory=dict)
    grid: object | None = None

    def __post_init__(self):
        labels = tuple(self.state_labels)
        matching = [k for k, v in _KIND_LABELS.items() if labels[: len(v)] == v]
        kind = self.kind or max(matching, key=lambda k: len(_KIND_LABELS[k]), default=None)
        if kind is None or labels[: len(_KIND_LABELS[kind])] != _KIND_LABELS[kind]:
            raise ValueError(f"state_labels {labels} do not start with the labels of a kind {_KIND_LABELS}")
        if self.frame not in FRAMES or self.alignment not in ALIGNMENTS:
            raise ValueError(
                f"frame {self.frame!r} / alignment {self.alignment!r} not in {FRAMES} / {ALIGNMENTS}"
            )
        own = set(CONTRACT_FILES) | {f"{n}.ply" for n in self.point_clouds}
        maps = {"map.pgm", "map.yaml", "map.png"} if self.grid is not None else set()
        clash = sorted(set(self.files) & (own | maps))
        if clash:
            raise ValueError(f"pipeline files {clash} collide with the run folder's own files")
        object.__setattr__(self, "kind", kind)
        if self.cov_labels is None:
            default = ("x", "y", "z", "rx", "ry", "rz") if kind == "pose3" else labels
            object.__setattr__(self, "cov_labels", default)

    def trajectory(self) -> Trajectory:
        """The estimate as a Trajectory in its frame: planar kinds with z = 0, positions with identity
        rotations."""
        m = np.asarray(self.mean, dtype=float)
        n = len(m)
        if self.kind == "pose2":
            return Trajectory.from_planar(self.t, m[:, :3])
        if self.kind == "pose3":
            return Trajectory(self.t, m[:, :3], m[:, 3:7])
        xyz = np.zeros((n, 3))
        d = 2 if self.kind == "position2" else 3
        xyz[:, :d] = m[:, :d]
        return Trajectory(self.t, xyz, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))

    def last_per_epoch(self) -> Result:
        """This Result with one estimate per time: where epochs repeat a time, the last (the posterior of
        that time's readings) is kept. Times must not decrease."""
        t = np.asarray(self.t, dtype=float)
        step = np.diff(t)
        if np.any(step < 0):
            raise ValueError("Result times must be non-decreasing")
        if np.all(step > 0):
            return self
        keep = np.r_[step > 0, True]
        return replace(self, t=t[keep], mean=np.asarray(self.mean)[keep], cov=np.asarray(self.cov)[keep])

    def error_cov(self) -> np.ndarray:
        """The covariance over the kind's error coordinates (the leading block of ``cov``)."""
        d = {"pose2": 3, "pose3": 6, "position2": 2, "position3": 3}[self.kind]
        return np.asarray(self.cov, dtype=float)[:, :d, :d]


@dataclass(frozen=True)
class Pipeline:
    """A named, runnable method. ``run(recording, settings, rng, progress) -> Result``.

    A ``joint`` pipeline estimates several robots at once: given the list of a multi-robot dataset's
    Recordings (``--robot all``) its ``run`` returns one Result per Recording, in the same order.
    """

    name: str
    summary: str
    settings: tuple[Setting, ...]
    run: Callable
    joint: bool = False

    def resolve(self, given: Mapping[str, object]) -> dict[str, object]:
        """Defaults overridden by ``given``, each given value checked by its setting (``Setting.check``); an
        unknown key is a SettingsError listing the valid ones."""
        known = {s.name: s for s in self.settings}
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise SettingsError(
                f"unknown setting(s) {', '.join(unknown)} for pipeline {self.name!r}; "
                f"valid: {', '.join(sorted(known)) or '(none)'}"
            )
        return {name: s.check(given[name]) if name in given else s.default for name, s in known.items()}


def parse_assignment(text: str) -> tuple[str, object]:
    """``key=value`` from ``--set``: the value is a JSON literal where it parses, else a string."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise SettingsError(f"--set expects key=value, got {text!r}")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key.strip(), parsed


def _shown(value) -> str:
    """A setting's value as JSON shows it (NaN as NaN), else its repr."""
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)
