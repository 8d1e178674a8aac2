"""Pose graphs read from and written to g2o, TORO and GTSAM text files, as ``PoseGraph`` containers.

``read_graph`` recognizes the format from the tags in the file and checks every information matrix
(``locmap.data.formats.graph``); ``write_graph`` writes g2o or TORO atomically. The container and the parsing
helpers the formats share live in ``graph``, the formats in ``g2o``, ``toro`` and ``gtsam_text``.
"""

from __future__ import annotations

from ...atomic import write_text
from ...errors import FormatError, InputError
from . import g2o, gtsam_text, toro
from ._text import read_lines
from .graph import LANDMARK_KINDS, PoseGraph

__all__ = ["FORMATS", "LANDMARK_KINDS", "WRITABLE", "PoseGraph", "detect_format", "read_graph", "write_graph"]

FORMATS = ("g2o", "toro", "gtsam")
WRITABLE = ("g2o", "toro")

_G2O_TAGS = {"VERTEX_SE2", "EDGE_SE2", "VERTEX_SE3:QUAT", "EDGE_SE3:QUAT", "VERTEX_XY", "EDGE_SE2_XY", "FIX"}
_G2O_TAGS |= {"VERTEX_TRACKXYZ", "EDGE_SE3_TRACKXYZ", "PARAMS_SE3OFFSET"}
_TORO_TAGS = {"VERTEX2", "EDGE2", "VERTEX3", "EDGE3", "EQUIV"}
_GTSAM_ONLY_TAGS = {"VERTEX", "EDGE", "ODOMETRY", "LANDMARK", "BR"}


def read_graph(path, fmt: str | None = None, information: str = "check") -> PoseGraph:
    """Read a pose graph; ``fmt`` (``"g2o"``, ``"toro"``, ``"gtsam"``) or, if None, recognized from the tags.

    Recognition: any of VERTEX, EDGE, ODOMETRY, LANDMARK, BR makes it GTSAM text (read as ``gtsam.load2D``
    does); else any g2o tag (VERTEX_SE2, EDGE_SE2, VERTEX_SE3:QUAT, ...) makes it g2o; else TORO (VERTEX2,
    EDGE2, VERTEX3, EDGE3, EQUIV). A file with TORO tags alone is read as TORO, whose EDGE2 holds information;
    pass ``fmt="gtsam"`` to read it as ``load2D`` would. Plain or gzip-compressed files are accepted.

    ``information``: ``"check"`` refuses a file with an information matrix that is not symmetric positive
    semi-definite, ``"nearest-psd"`` replaces each such matrix by its nearest PSD one and counts them in
    ``information_changed`` (``locmap.data.formats.graph``).
    """
    lines = read_lines(path)
    if fmt is None:
        fmt = detect_format(lines, path)
    parsers = {"g2o": g2o.parse_g2o, "toro": toro.parse_toro, "gtsam": gtsam_text.parse_gtsam}
    if fmt not in parsers:
        raise InputError(f"fmt must be one of {FORMATS}, got {fmt!r}")
    return parsers[fmt](lines, path, information)


def write_graph(path, graph: PoseGraph, fmt: str = "g2o") -> None:
    """Write ``graph`` as g2o or TORO text, atomically (a temporary file beside ``path``, then a rename).

    Floats are written in their shortest exact form, so reading the file back gives the same arrays. A writer
    refuses what its format cannot hold (TORO: landmarks, FIX; g2o: bearing-range landmarks, EQUIV).
    """
    writers = {"g2o": g2o.format_g2o, "toro": toro.format_toro}
    if fmt not in writers:
        raise InputError(f"fmt must be one of {WRITABLE} for writing, got {fmt!r}")
    write_text(path, writers[fmt](graph))


def detect_format(lines: list[tuple[int, list[str]]], path) -> str:
    """The format of a pose-graph file from its tags (see ``read_graph``)."""
    tags = {tokens[0] for _, tokens in lines}
    if tags & _GTSAM_ONLY_TAGS:
        return "gtsam"
    if tags & _G2O_TAGS:
        return "g2o"
    if tags & _TORO_TAGS:
        return "toro"
    raise FormatError(path, None, "no pose-graph tag found (expected g2o, TORO or GTSAM text lines)")
