"""Turn a Recording's odometry stream into motion steps, interleaved in time with its measurements.

Two kinds of odometry exist. Held inputs (``velocity``, ``speed_steering``) are commands that hold until the
next one: the motion between two consecutive events is the held command times the elapsed time. Increments
(``increments``, ``wheels``, ``ticks``) report the travel since the previous reading: one step each.
``walk`` yields both kinds as one sequence of ``Step``s, so a filter loop reads the same for every dataset.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from ..data.recording import INPUT_STREAMS, Recording, Stream
from ..errors import SettingsError

__all__ = ["HELD", "Step", "delayed", "odometry_stream", "planar_odometry", "require_landmarks", "walk"]

HELD = ("velocity", "speed_steering")
_FIELDS = {
    "velocity": ("v", "omega"),
    "speed_steering": ("speed", "steering"),
    "increments": ("distance", "dtheta"),
    "wheels": ("left", "right"),
    "ticks": ("left", "right"),
}


@dataclass(frozen=True)
class Step:
    """A motion step ending at ``t`` (``u`` the input over it, ``dt`` its length), or a measurement event
    (``stream`` and its row ``index``; ``u`` is None)."""

    t: float
    u: np.ndarray | None = None
    dt: float = 0.0
    stream: str | None = None
    index: int = -1


def odometry_stream(rec: Recording, name: str | None = None) -> str:
    """The odometry stream to use: ``name`` if given, else the only (or first) input stream present."""
    present = [s for s in INPUT_STREAMS if s in rec]
    if name is not None:
        if name not in present:
            raise SettingsError(f"recording {rec.name!r} has no odometry stream {name!r}; it has {present}")
        return name
    if not present:
        raise SettingsError(
            f"recording {rec.name!r} has no odometry stream (one of {', '.join(INPUT_STREAMS)})"
        )
    return present[0]


def walk(rec: Recording, odometry: str, measurements: tuple[str, ...] = ()) -> Iterator[Step]:
    """Motion and measurement steps in time order (inputs before measurements at equal times).

    For a held stream, ``u`` is the command in force (e.g. [v, omega]) and ``dt`` > 0 the time it held; no
    motion is yielded before the first command. For an increment stream, ``u`` is the reading's increment
    (for ``ticks``: the change in cumulative counts since the previous reading) and ``dt`` the time since it.
    """
    stream = rec[odometry]
    values = np.column_stack([np.asarray(stream[f], dtype=float) for f in _FIELDS[odometry]])
    wanted = {odometry, *measurements}
    held = odometry in HELD
    command, last_t = None, None
    previous_ticks = None
    for t, name, i in rec.events():
        if name not in wanted:
            continue
        if held:
            if command is not None and t > last_t:
                yield Step(t, command, t - last_t)
            if command is not None or name == odometry:
                last_t = t
            if name == odometry:
                command = values[i]
                continue
        elif name == odometry:
            u = values[i]
            if odometry == "ticks":
                u, previous_ticks = (None if previous_ticks is None else u - previous_ticks), u
            dt = 0.0 if last_t is None else t - last_t
            last_t = t
            if u is not None:
                yield Step(t, u, dt)
            continue
        yield Step(t, stream=name, index=i)


def delayed(rec: Recording, odometry: str, lag: float) -> Recording:
    """``rec`` with its held ``odometry`` commands acting ``lag`` [s] later (increments are not moved)."""
    if not lag or odometry not in HELD:
        return rec
    moved = rec[odometry]
    return replace(rec, streams={**rec.streams, odometry: Stream(moved.t + lag, moved.fields)})


def require_landmarks(rec: Recording, pipeline: str) -> None:
    """Raise unless ``rec`` has a landmark map and a landmarks stream."""
    if rec.landmarks is None or len(rec.landmarks) == 0 or "landmarks" not in rec:
        raise SettingsError(f"{pipeline} needs a landmark map and a landmarks stream; {rec.name!r} lacks it")


def planar_odometry(rec: Recording, pipeline: str) -> str:
    """``rec``'s odometry stream, which must be velocity commands or increments."""
    odo = odometry_stream(rec)
    if odo not in ("velocity", "increments"):
        raise SettingsError(f"{pipeline} reads velocity or increments odometry, not {odo!r}")
    return odo
