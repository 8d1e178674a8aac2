"""Range-bearing readings of a ``Stream``, one per event or ragged (``offsets``): per event, or flat over
the whole stream."""

from __future__ import annotations

import numpy as np

from ..data.recording import Stream

__all__ = ["event_readings", "flat_index", "flat_readings"]


def event_readings(stream: Stream, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Ids (k,) (-1 without ids) and readings [range, bearing] (k, 2) of event ``i``."""
    row = stream.row(i)
    z = np.column_stack([np.atleast_1d(row["range"]), np.atleast_1d(row["bearing"])]).astype(float)
    ids = np.atleast_1d(np.asarray(row["id"], dtype=np.int64)) if "id" in row else np.full(len(z), -1)
    return ids, z


def flat_readings(stream: Stream) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (K,), id (K,), z (K, 2) [range, bearing]) of every reading."""
    t = stream.t if stream.offsets is None else np.repeat(stream.t, np.diff(stream.offsets))
    z = np.column_stack([np.asarray(stream["range"], float), np.asarray(stream["bearing"], float)])
    return t, np.asarray(stream["id"], dtype=np.int64), z


def flat_index(stream: Stream) -> list[range]:
    """Per event, the rows of its readings in ``flat_readings``'s arrays."""
    if stream.offsets is None:
        return [range(i, i + 1) for i in range(len(stream))]
    o = stream.offsets
    return [range(int(o[i]), int(o[i + 1])) for i in range(len(stream))]
