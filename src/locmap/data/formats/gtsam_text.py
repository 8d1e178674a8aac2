"""GTSAM's planar text graph format, read into ``PoseGraph`` as ``gtsam.load2D`` (default options) reads it.

Lines:

- ``VERTEX id x y theta`` (also ``VERTEX2``, ``VERTEX_SE2``): a pose; ``VERTEX_XY id x y``: a landmark
- ``EDGE i j dx dy dtheta v1 .. v6`` (also ``EDGE2``, ``EDGE_SE2``, ``ODOMETRY``): the pose of j in i's frame.
  As load2D's automatic noise format decides, v1..v6 is a covariance: either TORO-ordered
  ``[v1 v2 v5; v2 v3 v6; v5 v6 v4]`` when v1, v3, v4 are non-zero and v2, v5, v6 zero, or upper-triangular
  ``[v1 v2 v3; v2 v4 v5; v3 v5 v6]`` when v1, v4, v6 are non-zero and v2, v3, v5 zero. Any other pattern is
  an error (load2D refuses it too). Both patterns are diagonal; ``information`` holds their inverse.
- ``BR i j bearing range bearing_sigma range_sigma``: landmark j seen from pose i [rad, m]
- ``LANDMARK i j dx dy v1 v2 v3``: landmark j at (dx, dy) in pose i's frame, which load2D turns into the
  bearing-range measurement ``[atan2(dy, dx), hypot(dx, dy)]`` with bearing sigma sqrt(v1 / 10) and range
  sigma sqrt(v1) when |v1 - v3| < 1e-4, and sigmas 1 and 1 otherwise (it ignores v2).

Landmark edges are ``landmark_kind = "bearing_range"`` with information diag(1 / sigma_b^2, 1 / sigma_r^2);
landmark ids are GTSAM's L(j) namespace, apart from pose ids. Lines with other tags are skipped, as load2D
skips them. load2D invents initial values for poses and landmarks the file does not give (composing edges,
or the first sighting); this reader does not: ``has_initial_guess`` tells the solver to build them.
"""

from __future__ import annotations

import numpy as np

from ...errors import FormatError
from ._text import read_lines
from .graph import PoseGraph, group_rows, make_graph, overflow_quietly, parse_rows, unique_ids

__all__ = ["parse_gtsam", "read_gtsam"]

_POSE_TAGS = ("VERTEX", "VERTEX2", "VERTEX_SE2")
_EDGE_TAGS = ("EDGE", "EDGE2", "EDGE_SE2", "ODOMETRY")
_COUNTS = {
    **dict.fromkeys(_POSE_TAGS, 5),
    "VERTEX_XY": 4,
    **dict.fromkeys(_EDGE_TAGS, 12),
    "BR": 7,
    "LANDMARK": 8,
}


def read_gtsam(path, information: str = "check") -> PoseGraph:
    """Read a GTSAM text graph (plain or gzip); ``information`` as in ``locmap.data.formats.graph.make_graph``
    (the information matrices of this format are diagonal with positive variances, so always PSD)."""
    return parse_gtsam(read_lines(path), path, information)


@overflow_quietly
def parse_gtsam(lines: list[tuple[int, list[str]]], path, information: str = "check") -> PoseGraph:
    """A PoseGraph from the ``(line number, tokens)`` lines of a GTSAM text graph (module docstring)."""
    g = group_rows(path, lines, _COUNTS, unknown="skip")
    vrows = sorted((r for t in _POSE_TAGS for r in g[t]), key=lambda r: r[0])
    erows = sorted((r for t in _EDGE_TAGS for r in g[t]), key=lambda r: r[0])
    lrows = sorted(g["BR"] + g["LANDMARK"], key=lambda r: r[0])
    if not (vrows or erows or lrows or g["VERTEX_XY"]):
        raise FormatError(path, None, "no vertex, edge or landmark line")
    ids, poses = parse_rows(path, vrows, "VERTEX", 1, 3)
    unique_ids(path, ids[:, 0], vrows, "pose")
    mark_ids, marks = parse_rows(path, g["VERTEX_XY"], "VERTEX_XY", 1, 2)
    unique_ids(path, mark_ids[:, 0], g["VERTEX_XY"], "landmark")
    edge_ids, e = parse_rows(path, erows, "EDGE", 2, 9)
    mark_edge_ids, z, info = _bearing_range(path, lrows)
    return make_graph(
        path,
        information,
        ([n for n, _ in erows], [n for n, _ in lrows]),
        2,
        ids[:, 0],
        poses,
        edge_ids,
        e[:, :3],
        _information(path, erows, e[:, 3:]),
        landmark_ids=mark_ids[:, 0],
        landmarks=marks,
        landmark_edge_ids=mark_edge_ids,
        landmark_measurements=z,
        landmark_information=info,
        landmark_kind="bearing_range",
        source="gtsam",
    )


def _information(path, rows, v: np.ndarray) -> np.ndarray:
    """Information ``(E, 3, 3)`` from load2D's automatically recognized diagonal covariances v1..v6."""
    nz = v != 0.0
    toro = nz[:, 0] & ~nz[:, 1] & nz[:, 2] & nz[:, 3] & ~nz[:, 4] & ~nz[:, 5]
    upper = nz[:, 0] & ~nz[:, 1] & ~nz[:, 2] & nz[:, 3] & ~nz[:, 4] & nz[:, 5]
    bad = np.flatnonzero(~(toro | upper))
    if len(bad):
        raise FormatError(
            path,
            rows[bad[0]][0],
            "unrecognized covariance layout (load2D expects v1 0 v3 v4 0 0 or v1 0 0 v4 0 v6, zeros exact)",
        )
    variances = np.where(toro[:, None], v[:, [0, 2, 3]], v[:, [0, 3, 5]])
    if np.any(variances < 0):
        raise FormatError(
            path, rows[int(np.flatnonzero(np.any(variances < 0, axis=1))[0])][0], "negative variance"
        )
    info = np.zeros((len(v), 3, 3))
    info[:, [0, 1, 2], [0, 1, 2]] = 1.0 / variances
    return info


def _bearing_range(path, rows):
    """Landmark edge ids ``(K, 2)``, ``[bearing, range]`` ``(K, 2)`` and information ``(K, 2, 2)``."""
    ids = np.zeros((len(rows), 2), dtype=np.int64)
    z = np.zeros((len(rows), 2))
    sigma = np.zeros((len(rows), 2))
    for tag in ("BR", "LANDMARK"):
        sel = [k for k, (_, t) in enumerate(rows) if t[0] == tag]
        sub = [rows[k] for k in sel]
        i, v = parse_rows(path, sub, tag, 2, 4 if tag == "BR" else 5)
        ids[sel] = i
        if tag == "BR":
            z[sel], sigma[sel] = v[:, :2], v[:, 2:]
        else:
            z[sel] = np.column_stack([np.arctan2(v[:, 1], v[:, 0]), np.hypot(v[:, 0], v[:, 1])])
            uniform = np.abs(v[:, 2] - v[:, 4]) < 1e-4
            var = np.where(uniform, v[:, 2], 1.0)
            if np.any(var < 0):
                raise FormatError(
                    path, sub[int(np.flatnonzero(var < 0)[0])][0], "LANDMARK: negative variance v1"
                )
            sigma[sel] = np.column_stack([np.where(uniform, np.sqrt(var / 10.0), 1.0), np.sqrt(var)])
    bad = np.flatnonzero(~np.all(sigma > 0, axis=1))
    if len(bad):
        raise FormatError(path, rows[bad[0]][0], "bearing and range sigmas must be positive")
    info = np.zeros((len(rows), 2, 2))
    info[:, [0, 1], [0, 1]] = 1.0 / sigma**2
    return ids, z, info
