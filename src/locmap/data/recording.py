"""One robot's run: time-stamped sensor streams, the known map, ground truth and metadata.

Streams are columnar: a ``Stream`` holds event times ``t`` (N,) in seconds (float64, on the dataset's clock)
and named per-event arrays whose first axis has length N. Ragged data (scans of varying size, several
detections per event) is stored flat in ``ragged`` arrays with ``offsets`` (N + 1,): event i owns rows
``offsets[i]:offsets[i + 1]``.

Stream names and their fields (a loader or the simulator provides those it has):

==================  ========================================================================================
``velocity``        ``v`` [m/s], ``omega`` [rad/s]: commanded velocities, each holding until the next command
``wheels``          ``left``, ``right`` [m]: wheel travel since the previous event
``ticks``           ``left``, ``right`` [ticks]: cumulative encoder counts (metadata: ticks per revolution)
``speed_steering``  ``speed`` [m/s], ``steering`` [rad]: holding until the next event
``increments``      ``distance`` [m], ``dtheta`` [rad]: travel and heading change since the previous event
``landmarks``       ``id`` (int), ``range`` [m], ``bearing`` [rad]: observations of map landmarks (id -1:
                    unknown)
``robots``          ``id`` (int), ``range`` [m], ``bearing`` [rad]: observations of other robots
``beacons``         ``id`` (int), ``range`` [m]: ranges to beacons (Plaza adds ``sender``, the radio's id)
``gnss``            ``xyz`` (N, 3) [m] in the recording's frame, ``cov`` (N, 3, 3), or ``lat``/``lon`` [rad],
                    ``h`` [m]
``imu``             ``accel`` (N, 3) [m/s^2] specific force, ``gyro`` (N, 3) [rad/s], body frame
``scans``           per scan ``angle_min``, ``angle_increment`` [rad]; ragged ``ranges`` [m]
``detections``      ragged ``range`` [m], ``bearing`` [rad] (sensor frame, 0 forward, counter-clockwise),
                    ``diameter`` [m]: unidentified point features found in each scan (Victoria Park's trees)
==================  ========================================================================================

Events that share a timestamp are ordered inputs first (odometry streams), then measurements, then by their
order in the file; ``events()`` iterates in that order across streams.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from .._checks import as_vector
from ..errors import InputError
from .trajectory import Trajectory

__all__ = ["INPUT_STREAMS", "LandmarkMap", "Recording", "Stream"]

INPUT_STREAMS = ("velocity", "wheels", "ticks", "speed_steering", "increments")


@dataclass(frozen=True)
class Stream:
    """Columnar, time-stamped events. See the module docstring for the layout."""

    t: np.ndarray
    fields: Mapping[str, np.ndarray] = field(default_factory=dict)
    ragged: Mapping[str, np.ndarray] = field(default_factory=dict)
    offsets: np.ndarray | None = None

    def __post_init__(self):
        t = as_vector(self.t, "t")
        if np.any(np.diff(t) < 0):
            raise InputError("stream times must be non-decreasing")
        n = t.shape[0]
        fields = {k: np.asarray(v) for k, v in self.fields.items()}
        for k, v in fields.items():
            if v.ndim == 0 or v.shape[0] != n:
                raise InputError(f"field {k!r} must have {n} rows, got shape {v.shape}")
        ragged = {k: np.asarray(v) for k, v in self.ragged.items()}
        offsets = self.offsets
        if ragged or offsets is not None:
            if offsets is None:
                raise InputError("ragged fields need offsets")
            offsets = np.asarray(offsets, dtype=np.int64)
            if offsets.shape != (n + 1,) or offsets[0] != 0 or np.any(np.diff(offsets) < 0):
                raise InputError(f"offsets must be a non-decreasing (N + 1,) index from 0, N = {n}")
            for k, v in ragged.items():
                if v.ndim == 0 or v.shape[0] != offsets[-1]:
                    raise InputError(f"ragged field {k!r} must have {offsets[-1]} rows, got shape {v.shape}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "fields", fields)
        object.__setattr__(self, "ragged", ragged)
        object.__setattr__(self, "offsets", offsets)

    def __len__(self) -> int:
        return self.t.shape[0]

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.fields:
            return self.fields[name]
        if name in self.ragged:
            return self.ragged[name]
        raise KeyError(f"stream has no field {name!r}; it has {sorted({**self.fields, **self.ragged})}")

    def row(self, i: int) -> dict[str, np.ndarray]:
        """Event ``i`` as a dict: its per-event fields and its slice of each ragged field."""
        out = {k: v[i] for k, v in self.fields.items()}
        if self.offsets is not None:
            a, b = self.offsets[i], self.offsets[i + 1]
            out.update({k: v[a:b] for k, v in self.ragged.items()})
        return out

    def select(self, index: np.ndarray) -> Stream:
        """The sub-stream of the events at ``index`` (sorted integer indices or a boolean mask)."""
        idx = np.arange(len(self))[index]
        fields = {k: v[idx] for k, v in self.fields.items()}
        if self.offsets is None:
            return Stream(self.t[idx], fields)
        counts = np.diff(self.offsets)[idx]
        rows = (
            np.concatenate([np.arange(self.offsets[i], self.offsets[i + 1]) for i in idx]) if len(idx) else []
        )
        rows = np.asarray(rows, dtype=np.int64)
        ragged = {k: v[rows] for k, v in self.ragged.items()}
        return Stream(self.t[idx], fields, ragged, np.concatenate([[0], np.cumsum(counts)]))

    def between(self, t0: float, t1: float) -> Stream:
        """Events with t0 <= t < t1."""
        return self.select((self.t >= t0) & (self.t < t1))


@dataclass(frozen=True)
class LandmarkMap:
    """Known point landmarks or beacons: integer ``ids`` (M,), positions ``xy`` (M, 2) or (M, 3), optional
    ``cov`` (M, d, d) [m^2]."""

    ids: np.ndarray
    xy: np.ndarray
    cov: np.ndarray | None = None

    def __post_init__(self):
        ids = np.asarray(self.ids, dtype=np.int64)
        xy = np.asarray(self.xy, dtype=float)
        if ids.ndim != 1 or xy.ndim != 2 or xy.shape[0] != ids.shape[0]:
            raise InputError(f"landmark ids {ids.shape} and positions {xy.shape} do not match")
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "xy", xy)

    def __len__(self) -> int:
        return self.ids.shape[0]

    def index(self, ids) -> np.ndarray:
        """Row of each id in ``ids``, -1 where the map does not hold it."""
        order = np.argsort(self.ids)
        ids = np.asarray(ids, dtype=np.int64)
        pos = np.clip(np.searchsorted(self.ids, ids, sorter=order), 0, max(len(self.ids) - 1, 0))
        rows = order[pos] if len(self.ids) else np.full(ids.shape, -1)
        return np.where(len(self.ids) and (self.ids[rows] == ids), rows, -1)


@dataclass(frozen=True)
class Recording:
    """One robot's run. ``streams`` maps stream names (module docstring) to Streams.

    ``landmarks`` and ``beacons`` are the known map, ``groundtruth`` the true trajectory, ``metadata`` a dict
    of name, source, units and sensor constants (wheel radius, ticks per revolution, ...). A multi-robot
    dataset loads as a list of Recordings on one clock.
    """

    name: str
    streams: Mapping[str, Stream]
    landmarks: LandmarkMap | None = None
    beacons: LandmarkMap | None = None
    groundtruth: Trajectory | None = None
    metadata: Mapping[str, object] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Stream:
        try:
            return self.streams[name]
        except KeyError:
            raise KeyError(
                f"recording {self.name!r} has no stream {name!r}; it has {sorted(self.streams)}"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self.streams

    @property
    def platform(self) -> str | None:
        """The platform the run was recorded on (``metadata["platform"]``, set by its loader or by a recording
        folder's ``platform`` key, e.g. ``mrclam``), which names its profile of robot and sensor properties
        (``locmap.pipelines.profiles``); None when unknown."""
        platform = self.metadata.get("platform")
        return None if platform is None else str(platform)

    @property
    def span(self) -> tuple[float, float]:
        """First and last event time over all streams."""
        ts = [s.t for s in self.streams.values() if len(s)]
        if not ts:
            return (0.0, 0.0)
        return (min(float(t[0]) for t in ts), max(float(t[-1]) for t in ts))

    @property
    def duration(self) -> float:
        t0, t1 = self.span
        return t1 - t0

    def events(self) -> Iterator[tuple[float, str, int]]:
        """(t, stream name, index) of every event in time order; at equal times inputs before measurements."""
        names = list(self.streams)
        t = np.concatenate([self.streams[n].t for n in names]) if names else np.empty(0)
        which = (
            np.concatenate([np.full(len(self.streams[n]), i) for i, n in enumerate(names)]) if names else []
        )
        index = np.concatenate([np.arange(len(self.streams[n])) for n in names]) if names else []
        rank = np.array([0 if n in INPUT_STREAMS else 1 for n in names])[np.asarray(which, dtype=int)]
        order = np.lexsort((index, which, rank, t))
        for k in order:
            yield float(t[k]), names[int(which[k])], int(index[k])

    def between(self, t0: float, t1: float) -> Recording:
        """The part of the run with t0 <= t < t1 (ground truth sliced alike)."""
        gt = self.groundtruth
        if gt is not None:
            keep = (gt.t >= t0) & (gt.t < t1)
            gt = Trajectory(gt.t[keep], gt.xyz[keep], gt.quat[keep])
        streams = {k: s.between(t0, t1) for k, s in self.streams.items()}
        return Recording(self.name, streams, self.landmarks, self.beacons, gt, dict(self.metadata))

    def excerpt(self, start: float = 0.0, duration: float | None = None) -> Recording:
        """The part from ``start`` to ``start + duration`` seconds after the run's first event (to the end
        when ``duration`` is None); an InputError names the argument when the excerpt would be empty."""
        if not np.isfinite(start) or start < 0:
            raise InputError(f"start must be a non-negative number of seconds, got {start!r}")
        if duration is not None and not (np.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
        t0, t1 = self.span
        if start > t1 - t0:
            raise InputError(f"start {start!r} s lies past the end of {self.name!r} ({t1 - t0:.1f} s long)")
        end = np.inf if duration is None else t0 + start + duration
        return self.between(t0 + start, end)

    def summary(self) -> dict:
        """Duration, and per stream its event count and mean rate; landmarks and ground truth if present."""
        out = {"name": self.name, "duration_s": self.duration, "streams": {}}
        for k, s in self.streams.items():
            span = float(s.t[-1] - s.t[0]) if len(s) > 1 else 0.0
            out["streams"][k] = {"events": len(s), "rate_hz": (len(s) - 1) / span if span > 0 else None}
        out["landmarks"] = 0 if self.landmarks is None else len(self.landmarks)
        out["beacons"] = 0 if self.beacons is None else len(self.beacons)
        out["groundtruth_poses"] = 0 if self.groundtruth is None else len(self.groundtruth)
        return out
