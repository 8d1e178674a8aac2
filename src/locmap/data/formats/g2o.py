"""g2o pose-graph text files, read into and written from ``PoseGraph``.

Lines (one element each; ``#`` starts a comment line):

- ``VERTEX_SE2 id x y theta``
- ``EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`` (information, upper triangle row by row)
- ``VERTEX_SE3:QUAT id x y z qx qy qz qw``
- ``EDGE_SE3:QUAT i j dx dy dz qx qy qz qw`` + 21 upper-triangular information entries over
  ``[dx, dy, dz, dqx, dqy, dqz]``
- ``VERTEX_XY id x y`` (a 2-D point landmark), ``EDGE_SE2_XY i j dx dy I11 I12 I22`` (the landmark in i's
  frame)
- ``FIX id [id ...]`` (vertices held constant)

Quaternions are written ``qx qy qz qw`` in the file and stored ``[qw, qx, qy, qz]`` in locmap; both
conversions happen here. Any other tag is an error: g2o has many element types and silently dropping one
would change the problem. A file of edges without vertices (manhattan.g2o) gives an empty ``ids``/``poses``.
"""

from __future__ import annotations

import numpy as np

from ...errors import FormatError, InputError
from .posegraph import (
    PoseGraph,
    format_rows,
    group_rows,
    ints,
    make_graph,
    overflow_quietly,
    parse_rows,
    read_lines,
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
    "FIX": -2,
}
_TAGS_2D = ("VERTEX_SE2", "EDGE_SE2", "VERTEX_XY", "EDGE_SE2_XY")
_TAGS_3D = ("VERTEX_SE3:QUAT", "EDGE_SE3:QUAT")


def read_g2o(path) -> PoseGraph:
    """Read a g2o file (plain or gzip)."""
    return parse_g2o(read_lines(path), path)


@overflow_quietly
def parse_g2o(lines: list[tuple[int, list[str]]], path) -> PoseGraph:
    """A PoseGraph from the ``(line number, tokens)`` lines of a g2o file (see the module docstring)."""
    g = group_rows(path, lines, _COUNTS)
    first3 = min((r[0][0] for t in _TAGS_3D if (r := g[t])), default=None)
    if first3 is not None and any(g[t] for t in _TAGS_2D):
        raise FormatError(path, first3, "the file mixes 2-D and 3-D elements")
    if not any(g[t] for t in _TAGS_2D + _TAGS_3D):
        raise FormatError(path, None, "no vertex or edge line")
    fixed = np.array([i for n, t in g["FIX"] for i in ints(path, [(n, t[1:])], "FIX")[0]], dtype=np.int64)
    if first3 is not None:
        ids, v = parse_rows(path, g["VERTEX_SE3:QUAT"], "VERTEX_SE3:QUAT", 1, 7)
        edge_ids, e = parse_rows(path, g["EDGE_SE3:QUAT"], "EDGE_SE3:QUAT", 2, 28)
        poses = np.column_stack([v[:, :3], unit_quaternions(path, v[:, [6, 3, 4, 5]], g["VERTEX_SE3:QUAT"])])
        rot = unit_quaternions(path, e[:, [6, 3, 4, 5]], g["EDGE_SE3:QUAT"])
        measurements = np.column_stack([e[:, :3], rot])
        information = symmetric_from_upper(e[:, 7:], 6)
        unique_ids(path, ids[:, 0], g["VERTEX_SE3:QUAT"], "vertex")
        return make_graph(
            path, 3, ids[:, 0], poses, edge_ids, measurements, information, fixed=fixed, source="g2o"
        )
    ids, poses = parse_rows(path, g["VERTEX_SE2"], "VERTEX_SE2", 1, 3)
    edge_ids, e = parse_rows(path, g["EDGE_SE2"], "EDGE_SE2", 2, 9)
    mark_ids, marks = parse_rows(path, g["VERTEX_XY"], "VERTEX_XY", 1, 2)
    mark_edge_ids, m = parse_rows(path, g["EDGE_SE2_XY"], "EDGE_SE2_XY", 2, 5)
    unique_ids(path, np.concatenate([ids[:, 0], mark_ids[:, 0]]), g["VERTEX_SE2"] + g["VERTEX_XY"], "vertex")
    return make_graph(
        path,
        2,
        ids[:, 0],
        poses,
        edge_ids,
        e[:, :3],
        symmetric_from_upper(e[:, 3:], 3),
        fixed=fixed,
        landmark_ids=mark_ids[:, 0],
        landmarks=marks,
        landmark_edge_ids=mark_edge_ids,
        landmark_measurements=m[:, :2],
        landmark_information=symmetric_from_upper(m[:, 2:], 2),
        landmark_kind="xy",
        source="g2o",
    )


def format_g2o(graph: PoseGraph) -> str:
    """The g2o text of ``graph``: vertices, landmark vertices, FIX lines, edges, landmark edges."""
    if len(graph.equivalences):
        raise InputError("g2o has no EQUIV element: the graph's equivalences cannot be written as g2o")
    if len(graph.landmark_edge_ids) and graph.landmark_kind != "xy":
        raise InputError(
            "g2o's EDGE_SE2_XY holds [dx, dy]: bearing-range landmark edges cannot be written as g2o"
        )
    lines = []
    if graph.dim == 2:
        lines += format_rows("VERTEX_SE2", graph.ids[:, None], graph.poses)
        lines += format_rows("VERTEX_XY", graph.landmark_ids[:, None], graph.landmarks)
    else:
        lines += format_rows("VERTEX_SE3:QUAT", graph.ids[:, None], graph.poses[:, [0, 1, 2, 4, 5, 6, 3]])
    lines += [f"FIX {i}" for i in graph.fixed.tolist()]
    if graph.dim == 2:
        values = np.column_stack([graph.measurements, upper_entries(graph.information)])
        lines += format_rows("EDGE_SE2", graph.edge_ids, values)
        values = np.column_stack([graph.landmark_measurements, upper_entries(graph.landmark_information)])
        lines += format_rows("EDGE_SE2_XY", graph.landmark_edge_ids, values)
    else:
        values = np.column_stack(
            [graph.measurements[:, [0, 1, 2, 4, 5, 6, 3]], upper_entries(graph.information)]
        )
        lines += format_rows("EDGE_SE3:QUAT", graph.edge_ids, values)
    return "\n".join(lines) + "\n"
