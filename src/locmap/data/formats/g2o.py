"""g2o pose-graph text files, read into and written from ``PoseGraph``.

Lines (one element each; ``#`` starts a comment line):

- ``VERTEX_SE2 id x y theta``
- ``EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`` (information, upper triangle row by row)
- ``VERTEX_SE3:QUAT id x y z qx qy qz qw``
- ``EDGE_SE3:QUAT i j dx dy dz qx qy qz qw`` + 21 upper-triangular information entries over
  ``[dx, dy, dz, dqx, dqy, dqz]``
- ``VERTEX_XY id x y`` (a 2-D point landmark), ``EDGE_SE2_XY i j dx dy I11 I12 I22`` (the landmark in i's
  frame)
- ``VERTEX_TRACKXYZ id x y z`` (a 3-D point landmark), ``EDGE_SE3_TRACKXYZ i j offset dx dy dz I11 I12 I13
  I22 I23 I33``: landmark j at ``[dx, dy, dz]`` in the frame of the sensor at T_i S, S the sensor offset
  ``PARAMS_SE3OFFSET offset x y z qx qy qz qw``. As GTSAM's ``readG2o`` does, only identity offsets are
  accepted, so the measurement is R_i^T (l_j - t_i); the writer writes ``PARAMS_SE3OFFSET 0 0 0 0 0 0 0 1``.
- ``FIX id [id ...]`` (vertices held constant)

Quaternions are written ``qx qy qz qw`` in the file and stored ``[qw, qx, qy, qz]`` in locmap; both
conversions happen here. Any other tag is an error: g2o has many element types and silently dropping one
would change the problem. A file of edges without vertices (manhattan.g2o) gives an empty ``ids``/``poses``.
Pose and landmark vertices share one id space.
"""

from __future__ import annotations

import numpy as np

from ...errors import FormatError, InputError
from ._text import ints, read_lines
from .graph import (
    PoseGraph,
    format_tagged,
    group_rows,
    make_graph,
    overflow_quietly,
    parse_rows,
    symmetric_from_upper,
    unique_ids,
    unit_quaternions,
    upper_entries,
)

__all__ = ["format_g2o", "parse_g2o", "read_g2o"]

_COUNTS = {
    "VERTEX_SE2": 5,
    "EDGE_SE2": 12,
    "VERTEX_SE3:QUAT": 9,
    "EDGE_SE3:QUAT": 31,
    "VERTEX_XY": 4,
    "EDGE_SE2_XY": 8,
    "VERTEX_TRACKXYZ": 5,
    "EDGE_SE3_TRACKXYZ": 13,
    "PARAMS_SE3OFFSET": 9,
    "FIX": -2,
}
_TAGS_2D = ("VERTEX_SE2", "EDGE_SE2", "VERTEX_XY", "EDGE_SE2_XY")
_TAGS_3D = ("VERTEX_SE3:QUAT", "EDGE_SE3:QUAT", "VERTEX_TRACKXYZ", "EDGE_SE3_TRACKXYZ")
_IDENTITY_OFFSET = "PARAMS_SE3OFFSET 0 0.0 0.0 0.0 0.0 0.0 0.0 1.0"


def read_g2o(path, information: str = "check") -> PoseGraph:
    """Read a g2o file (plain or gzip); ``information`` as in ``locmap.data.formats.graph.make_graph``."""
    return parse_g2o(read_lines(path), path, information)


@overflow_quietly
def parse_g2o(lines: list[tuple[int, list[str]]], path, information: str = "check") -> PoseGraph:
    """A PoseGraph from the ``(line number, tokens)`` lines of a g2o file (see the module docstring)."""
    g = group_rows(path, lines, _COUNTS)
    first3 = min((r[0][0] for t in _TAGS_3D if (r := g[t])), default=None)
    if first3 is not None and any(g[t] for t in _TAGS_2D):
        raise FormatError(path, first3, "the file mixes 2-D and 3-D elements")
    if not any(g[t] for t in _TAGS_2D + _TAGS_3D):
        raise FormatError(path, None, "no vertex or edge line")
    fixed = np.array([i for n, t in g["FIX"] for i in ints(path, [(n, t[1:])], "FIX")[0]], dtype=np.int64)
    dim = 2 if first3 is None else 3
    pose_tag, edge_tag, mark_tag, mark_edge_tag = (_TAGS_2D if dim == 2 else _TAGS_3D)[:4]
    if dim == 2:
        ids, poses = parse_rows(path, g[pose_tag], pose_tag, 1, 3)
        edge_ids, e = parse_rows(path, g[edge_tag], edge_tag, 2, 9)
        measurements, info = e[:, :3], symmetric_from_upper(e[:, 3:], 3)
        mark_edge_ids, m = parse_rows(path, g[mark_edge_tag], mark_edge_tag, 2, 5)
    else:
        ids, v = parse_rows(path, g[pose_tag], pose_tag, 1, 7)
        edge_ids, e = parse_rows(path, g[edge_tag], edge_tag, 2, 28)
        poses = np.column_stack([v[:, :3], unit_quaternions(path, v[:, [6, 3, 4, 5]], g[pose_tag])])
        rot = unit_quaternions(path, e[:, [6, 3, 4, 5]], g[edge_tag])
        measurements, info = np.column_stack([e[:, :3], rot]), symmetric_from_upper(e[:, 7:], 6)
        mark_edge_ids, m = _track_edges(path, g)
    k = dim  # a point landmark has dim coordinates
    mark_ids, marks = parse_rows(path, g[mark_tag], mark_tag, 1, k)
    unique_ids(path, np.concatenate([ids[:, 0], mark_ids[:, 0]]), g[pose_tag] + g[mark_tag], "vertex")
    return make_graph(
        path,
        information,
        ([n for n, _ in g[edge_tag]], [n for n, _ in g[mark_edge_tag]]),
        dim,
        ids[:, 0],
        poses,
        edge_ids,
        measurements,
        info,
        fixed=fixed,
        landmark_ids=mark_ids[:, 0],
        landmarks=marks,
        landmark_edge_ids=mark_edge_ids,
        landmark_measurements=m[:, :k],
        landmark_information=symmetric_from_upper(m[:, k:], k),
        landmark_kind="xy" if dim == 2 else "xyz",
        source="g2o",
    )


def _track_edges(path, g) -> tuple[np.ndarray, np.ndarray]:
    """EDGE_SE3_TRACKXYZ ids (K, 2) and values (K, 9) ``dx dy dz`` + 6 information entries, each edge's sensor
    offset checked to be an identity PARAMS_SE3OFFSET."""
    rows = g["EDGE_SE3_TRACKXYZ"]
    pids, p = parse_rows(path, g["PARAMS_SE3OFFSET"], "PARAMS_SE3OFFSET", 1, 7)
    unique_ids(path, pids[:, 0], g["PARAMS_SE3OFFSET"], "PARAMS_SE3OFFSET")
    identity = dict(
        zip(pids[:, 0].tolist(), np.all(p == [0, 0, 0, 0, 0, 0, 1], axis=1).tolist(), strict=True)
    )
    ids, values = parse_rows(path, rows, "EDGE_SE3_TRACKXYZ", 3, 9)
    for (number, _), offset in zip(rows, ids[:, 2].tolist(), strict=True):
        if offset not in identity:
            raise FormatError(
                path, number, f"EDGE_SE3_TRACKXYZ names sensor offset {offset}: no PARAMS_SE3OFFSET"
            )
        if not identity[offset]:
            raise FormatError(
                path,
                number,
                f"PARAMS_SE3OFFSET {offset} is not the identity (only identity offsets are read)",
            )
    return ids[:, :2], values


def format_g2o(graph: PoseGraph) -> str:
    """The g2o text of ``graph``: vertices, landmark vertices, FIX lines, edges, landmark edges."""
    if len(graph.equivalences):
        raise InputError("g2o has no EQUIV element: the graph's equivalences cannot be written as g2o")
    if len(graph.landmark_edge_ids) and graph.landmark_kind == "bearing_range":
        raise InputError(
            "g2o's EDGE_SE2_XY holds [dx, dy]: bearing-range landmark edges cannot be written as g2o"
        )
    lines = []
    marks = np.column_stack([graph.landmark_measurements, upper_entries(graph.landmark_information)])
    if graph.dim == 2:
        lines += format_tagged("VERTEX_SE2", graph.ids[:, None], graph.poses)
        lines += format_tagged("VERTEX_XY", graph.landmark_ids[:, None], graph.landmarks)
    else:
        lines += format_tagged("VERTEX_SE3:QUAT", graph.ids[:, None], graph.poses[:, [0, 1, 2, 4, 5, 6, 3]])
        lines += format_tagged("VERTEX_TRACKXYZ", graph.landmark_ids[:, None], graph.landmarks)
    lines += [f"FIX {i}" for i in graph.fixed.tolist()]
    if graph.dim == 2:
        values = np.column_stack([graph.measurements, upper_entries(graph.information)])
        lines += format_tagged("EDGE_SE2", graph.edge_ids, values)
        lines += format_tagged("EDGE_SE2_XY", graph.landmark_edge_ids, marks)
    else:
        values = np.column_stack(
            [graph.measurements[:, [0, 1, 2, 4, 5, 6, 3]], upper_entries(graph.information)]
        )
        lines += format_tagged("EDGE_SE3:QUAT", graph.edge_ids, values)
        if len(graph.landmark_edge_ids):
            ids = np.column_stack([graph.landmark_edge_ids, np.zeros(len(marks), dtype=np.int64)])
            lines += [_IDENTITY_OFFSET, *format_tagged("EDGE_SE3_TRACKXYZ", ids, marks)]
    return "\n".join(lines) + "\n"
