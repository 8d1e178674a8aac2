"""TORO pose-graph text files, read into and written from ``PoseGraph``.

Lines (``#`` starts a comment line):

- ``VERTEX2 id x y theta``
- ``EDGE2 i j dx dy dtheta I11 I12 I22 I33 I13 I23``: the information entries in TORO's order (xx, xy, yy,
  tt, xt, yt), not g2o's row-by-row upper triangle; they are reordered into the (x, y, theta) matrix here
- ``VERTEX3 id x y z roll pitch yaw``
- ``EDGE3 i j dx dy dz roll pitch yaw`` + 21 upper-triangular information entries over
  ``[dx, dy, dz, droll, dpitch, dyaw]``
- ``EQUIV i j``: vertices i and j are one (TORO collapses the edge between them); kept in ``equivalences``

Rotations are R = Rz(yaw) Ry(pitch) Rx(roll), stored as quaternions ``[qw, qx, qy, qz]``. The 3-D information
is turned into locmap's (g2o's) convention, whose rotational error is the vector part of the error quaternion,
about half the small Euler angles: Omega_g2o = D Omega_toro D with D = diag(1, 1, 1, 2, 2, 2) (exact to first
order in the error). So sphere2500 read from TORO agrees with sphere2500.g2o. Any other tag is an error.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ...errors import FormatError, InputError
from . import graph as _graph
from ._text import read_lines
from .graph import PoseGraph

__all__ = [
    "INFO2_ORDER",
    "format_toro",
    "parse_toro",
    "quaternions_from_rpy",
    "read_toro",
    "rpy_from_quaternions",
]

_COUNTS = {"VERTEX2": 5, "EDGE2": 12, "VERTEX3": 8, "EDGE3": 30, "EQUIV": 3}
INFO2_ORDER = ((0, 0), (0, 1), (1, 1), (2, 2), (0, 2), (1, 2))
_D = np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])


def read_toro(path, information: str = "check") -> PoseGraph:
    """Read a TORO file (plain or gzip); ``information`` as in ``locmap.data.formats.graph.make_graph``."""
    return parse_toro(read_lines(path), path, information)


@_graph.overflow_quietly
def parse_toro(lines: list[tuple[int, list[str]]], path, information: str = "check") -> PoseGraph:
    """A PoseGraph from the ``(line number, tokens)`` lines of a TORO file (see the module docstring)."""
    g = _graph.group_rows(path, lines, _COUNTS)
    first3 = min((r[0][0] for t in ("VERTEX3", "EDGE3") if (r := g[t])), default=None)
    if first3 is not None and (g["VERTEX2"] or g["EDGE2"]):
        raise FormatError(path, first3, "the file mixes 2-D and 3-D elements")
    if not any(g[t] for t in ("VERTEX2", "EDGE2", "VERTEX3", "EDGE3")):
        raise FormatError(path, None, "no vertex or edge line")
    equivalences, _ = _graph.parse_rows(path, g["EQUIV"], "EQUIV", 2, 0)
    dim = 2 if first3 is None else 3
    vertex, edge = f"VERTEX{dim}", f"EDGE{dim}"
    ids, v = _graph.parse_rows(path, g[vertex], vertex, 1, 3 * dim - 3)
    edge_ids, e = _graph.parse_rows(path, g[edge], edge, 2, 9 if dim == 2 else 27)
    _graph.unique_ids(path, ids[:, 0], g[vertex], "vertex")
    if dim == 2:
        poses, measurements = v, e[:, :3]
        info = _graph.symmetric_from_upper(e[:, 3:], 3, INFO2_ORDER)
    else:
        poses = np.column_stack([v[:, :3], quaternions_from_rpy(v[:, 3:6])])
        measurements = np.column_stack([e[:, :3], quaternions_from_rpy(e[:, 3:6])])
        info = _graph.symmetric_from_upper(e[:, 6:], 6) * _D[:, None] * _D[None, :]
    rows, arrays = ([n for n, _ in g[edge]], []), (ids[:, 0], poses, edge_ids, measurements, info)
    return _graph.make_graph(path, information, rows, dim, *arrays, equivalences=equivalences, source="toro")


def format_toro(graph: PoseGraph) -> str:
    """The TORO text of ``graph``: vertices, edges, EQUIV lines."""
    if len(graph.landmark_ids) or len(graph.landmark_edge_ids):
        raise InputError("TORO has no landmarks: a graph with landmarks cannot be written as TORO")
    if len(graph.fixed):
        raise InputError("TORO has no FIX element: a graph with fixed vertices cannot be written as TORO")
    if graph.dim == 2:
        lines = _graph.format_tagged("VERTEX2", graph.ids[:, None], graph.poses)
        values = np.column_stack([graph.measurements, _graph.upper_entries(graph.information, INFO2_ORDER)])
        lines += _graph.format_tagged("EDGE2", graph.edge_ids, values)
    else:
        poses = np.column_stack([graph.poses[:, :3], rpy_from_quaternions(graph.poses[:, 3:])])
        lines = _graph.format_tagged("VERTEX3", graph.ids[:, None], poses)
        info = graph.information / (_D[:, None] * _D[None, :])
        meas = np.column_stack([graph.measurements[:, :3], rpy_from_quaternions(graph.measurements[:, 3:])])
        lines += _graph.format_tagged(
            "EDGE3", graph.edge_ids, np.column_stack([meas, _graph.upper_entries(info)])
        )
    lines += [f"EQUIV {i} {j}" for i, j in graph.equivalences.tolist()]
    return "\n".join(lines) + "\n"


def quaternions_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(N, 4)`` [w, x, y, z] of Rz(yaw) Ry(pitch) Rx(roll) from rows [roll, pitch, yaw]."""
    if len(rpy) == 0:
        return np.zeros((0, 4))
    return Rotation.from_euler("ZYX", rpy[:, ::-1]).as_quat(scalar_first=True)


def rpy_from_quaternions(q: np.ndarray) -> np.ndarray:
    """Rows [roll, pitch, yaw] of unit quaternions ``(N, 4)`` [w, x, y, z]."""
    if len(q) == 0:
        return np.zeros((0, 3))
    return Rotation.from_quat(q, scalar_first=True).as_euler("ZYX")[:, ::-1]
