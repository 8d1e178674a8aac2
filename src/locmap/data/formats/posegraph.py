"""Pose graphs as a plain container of arrays, read from and written to g2o, TORO and GTSAM text files.

``PoseGraph`` holds what a file states: vertices with their initial poses, relative-pose edges with full
information matrices, point landmarks and the edges to them. It holds no solver code: a pipeline turns it into
factors. ``read_graph`` recognizes the format from the tags in the file; ``write_graph`` writes g2o or TORO
atomically. The line-reading helpers at the end are shared by locmap's text readers (CARMEN, MINES too).
"""

from __future__ import annotations

import functools
import gzip
import os
import re
import tempfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import FormatError, InputError

__all__ = [
    "FORMATS",
    "LANDMARK_KINDS",
    "PoseGraph",
    "WRITABLE",
    "check_tag",
    "detect_format",
    "floats",
    "format_rows",
    "group_rows",
    "ints",
    "make_graph",
    "overflow_quietly",
    "parse_rows",
    "read_graph",
    "read_lines",
    "symmetric_from_upper",
    "unique_ids",
    "unit_quaternions",
    "upper_entries",
    "write_graph",
    "write_text_atomic",
]

FORMATS = ("g2o", "toro", "gtsam")
WRITABLE = ("g2o", "toro")
LANDMARK_KINDS = ("xy", "bearing_range")

_G2O_TAGS = {"VERTEX_SE2", "EDGE_SE2", "VERTEX_SE3:QUAT", "EDGE_SE3:QUAT", "VERTEX_XY", "EDGE_SE2_XY", "FIX"}
_TORO_TAGS = {"VERTEX2", "EDGE2", "VERTEX3", "EDGE3", "EQUIV"}
_GTSAM_ONLY_TAGS = {"VERTEX", "EDGE", "ODOMETRY", "LANDMARK", "BR"}
_TAG = re.compile(r"[A-Za-z_][A-Za-z0-9_:]*\Z")


def _ints(n=0):
    return np.zeros((n,), dtype=np.int64)


@dataclass(frozen=True)
class PoseGraph:
    """A pose graph as a file states it. Every edge is a relative measurement: the pose of j in i's frame.

    Poses (``dim`` 2): rows ``[x, y, theta]`` [m, rad]. Poses (``dim`` 3): rows ``[x, y, z, qw, qx, qy, qz]``
    [m], unit quaternions scalar first (g2o files write ``qx qy qz qw``; the readers and writers convert).

    - ``ids`` (N,) int: vertices with an initial pose in the file; ``poses`` (N, 3|7): their poses
      T_world_vertex. Files with edges only (manhattan.g2o, GTSAM's odometry files) leave both empty:
      ``has_initial_guess`` is False and the solver builds the initial guess (for example from odometry).
    - ``edge_ids`` (E, 2) int ``(i, j)``; ``measurements`` (E, 3|7): T_i_j, the pose of j in i's frame, laid
      out like the poses; ``information`` (E, 3, 3|6, 6): the inverse covariance of the edge's error, in the
      g2o ordering: ``[dx, dy, dtheta]`` in 2-D; ``[dx, dy, dz, dqx, dqy, dqz]`` in 3-D, translation in i's
      frame and the rotation as the vector part of the error quaternion (g2o's EDGE_SE3:QUAT convention;
      dq ~ dphi / 2 for a small rotation vector dphi, so a rotation-vector solver uses S Omega S with
      S = diag(1, 1, 1, 1/2, 1/2, 1/2)).
    - ``fixed`` (F,) int: vertices a FIX line holds constant (g2o).
    - ``landmark_ids`` (L,) int and ``landmarks`` (L, 2) [m]: 2-D point landmarks with a position in the file.
    - ``landmark_edge_ids`` (K, 2) int ``(pose_id, landmark_id)``; ``landmark_measurements`` (K, 2) and
      ``landmark_information`` (K, 2, 2): for ``landmark_kind`` ``"xy"`` the landmark's ``[dx, dy]`` [m] in
      the pose's frame; for ``"bearing_range"`` ``[bearing, range]`` [rad, m] and the information of that
      pair. Landmark ids live in their own namespace where the format has one (GTSAM's L(j) keys).
    - ``equivalences`` (Q, 2) int: TORO's EQUIV pairs, vertices the file declares to be one.
    - ``source``: the format the graph was read from (``"g2o"``, ``"toro"``, ``"gtsam"``), empty if built.
    """

    dim: int
    ids: np.ndarray
    poses: np.ndarray
    edge_ids: np.ndarray
    measurements: np.ndarray
    information: np.ndarray
    fixed: np.ndarray = field(default_factory=_ints)
    landmark_ids: np.ndarray = field(default_factory=_ints)
    landmarks: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    landmark_edge_ids: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    landmark_measurements: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    landmark_information: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    landmark_kind: str = "xy"
    equivalences: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    source: str = ""

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise InputError(f"dim must be 2 or 3, got {self.dim!r}")
        if self.landmark_kind not in LANDMARK_KINDS:
            raise InputError(f"landmark_kind must be one of {LANDMARK_KINDS}, got {self.landmark_kind!r}")
        p = 3 if self.dim == 2 else 7
        r = 3 if self.dim == 2 else 6
        shapes = {
            "ids": ((None,), np.int64),
            "poses": ((None, p), float),
            "edge_ids": ((None, 2), np.int64),
            "measurements": ((None, p), float),
            "information": ((None, r, r), float),
            "fixed": ((None,), np.int64),
            "landmark_ids": ((None,), np.int64),
            "landmarks": ((None, 2), float),
            "landmark_edge_ids": ((None, 2), np.int64),
            "landmark_measurements": ((None, 2), float),
            "landmark_information": ((None, 2, 2), float),
            "equivalences": ((None, 2), np.int64),
        }
        for name, (shape, dtype) in shapes.items():
            a = np.asarray(getattr(self, name))
            if a.size == 0:
                a = a.reshape((0,) + shape[1:])
            if a.ndim != len(shape) or a.shape[1:] != shape[1:]:
                want = "(N" + "".join(f", {s}" for s in shape[1:]) + ")"
                raise InputError(f"{name} must have shape {want}, got {a.shape}")
            if dtype is np.int64:
                if a.dtype.kind not in "iu" and not (a.dtype.kind == "f" and np.all(a == np.round(a))):
                    raise InputError(f"{name} must hold integer ids")
            elif not np.all(np.isfinite(a)):
                raise InputError(f"{name} contains NaN or infinite values")
            object.__setattr__(self, name, a.astype(dtype))
        for rows, other in (("ids", "poses"), ("edge_ids", "measurements"), ("edge_ids", "information")):
            self._same_rows(rows, other)
        for rows, other in (
            ("landmark_ids", "landmarks"),
            ("landmark_edge_ids", "landmark_measurements"),
            ("landmark_edge_ids", "landmark_information"),
        ):
            self._same_rows(rows, other)
        if self.dim == 3 and (len(self.landmark_ids) or len(self.landmark_edge_ids)):
            raise InputError("landmarks are 2-D points: a 3-D pose graph cannot hold them")

    def _same_rows(self, a: str, b: str) -> None:
        na, nb = len(getattr(self, a)), len(getattr(self, b))
        if na != nb:
            raise InputError(f"{a} has {na} rows but {b} has {nb}")

    @property
    def has_initial_guess(self) -> bool:
        """Whether every vertex and landmark an edge names has an initial value in the file."""
        poses = np.union1d(self.edge_ids.ravel(), self.landmark_edge_ids[:, 0])
        marks = np.unique(self.landmark_edge_ids[:, 1])
        return bool(np.all(np.isin(poses, self.ids)) and np.all(np.isin(marks, self.landmark_ids)))


def read_graph(path, fmt: str | None = None) -> PoseGraph:
    """Read a pose graph; ``fmt`` (``"g2o"``, ``"toro"``, ``"gtsam"``) or, if None, recognized from the tags.

    Recognition: any of VERTEX, EDGE, ODOMETRY, LANDMARK, BR makes it GTSAM text (read as ``gtsam.load2D``
    does); else any g2o tag (VERTEX_SE2, EDGE_SE2, VERTEX_SE3:QUAT, ...) makes it g2o; else TORO (VERTEX2,
    EDGE2, VERTEX3, EDGE3, EQUIV). A file with TORO tags alone is read as TORO, whose EDGE2 holds information;
    pass ``fmt="gtsam"`` to read it as ``load2D`` would. Plain or gzip-compressed files are accepted.
    """
    from . import g2o, gtsam_text, toro

    lines = read_lines(path)
    if fmt is None:
        fmt = detect_format(lines, path)
    parsers = {"g2o": g2o.parse_g2o, "toro": toro.parse_toro, "gtsam": gtsam_text.parse_gtsam}
    if fmt not in parsers:
        raise InputError(f"fmt must be one of {FORMATS}, got {fmt!r}")
    return parsers[fmt](lines, path)


def write_graph(path, graph: PoseGraph, fmt: str = "g2o") -> None:
    """Write ``graph`` as g2o or TORO text, atomically (a temporary file beside ``path``, then a rename).

    Floats are written in their shortest exact form, so reading the file back gives the same arrays. A writer
    refuses what its format cannot hold (TORO: landmarks, FIX; g2o: bearing-range landmarks, EQUIV).
    """
    from . import g2o, toro

    writers = {"g2o": g2o.format_g2o, "toro": toro.format_toro}
    if fmt not in writers:
        raise InputError(f"fmt must be one of {WRITABLE} for writing, got {fmt!r}")
    write_text_atomic(path, writers[fmt](graph))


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


# ---- shared by the text readers --------------------------------------------------------------------------


def overflow_quietly(parse):
    """Run ``parse`` with numpy's overflow warnings off: a value that overflows becomes inf, which
    ``make_graph`` reports as a FormatError."""

    @functools.wraps(parse)
    def run(*args, **kwargs):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            return parse(*args, **kwargs)

    return run


def make_graph(path, *args, **kwargs) -> PoseGraph:
    """``PoseGraph(*args, **kwargs)``; file values that overflow it (inf once converted) raise FormatError."""
    try:
        return PoseGraph(*args, **kwargs)
    except InputError as e:
        raise FormatError(path, None, f"values out of range: {e}") from None


def read_lines(path) -> list[tuple[int, list[str]]]:
    """The non-blank, non-comment lines of a text file (plain or gzip) as ``(1-based line number, tokens)``.

    A line whose first token starts with ``#`` is a comment. The file must be ASCII.
    """
    data = _read_bytes(path)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as e:
        raise FormatError(
            path, data.count(b"\n", 0, e.start) + 1, "expected ASCII text, found a binary byte"
        ) from None
    out = []
    for number, line in enumerate(text.split("\n"), start=1):
        tokens = line.split()
        if tokens and not tokens[0].startswith("#"):
            out.append((number, tokens))
    return out


def check_tag(path, number: int, tag: str) -> None:
    """Raise a FormatError unless ``tag`` looks like a tag (a letter, then letters, digits, _ or :)."""
    if not _TAG.match(tag):
        raise FormatError(path, number, f"expected a tag, got {tag[:40]!r}")


def floats(path, rows: list[tuple[int, list[str]]], what: str) -> np.ndarray:
    """``(len(rows), n)`` finite floats from rows of n tokens each; an error names the line and the token."""
    if not rows:
        return np.zeros((0, 0))
    try:
        a = np.array([tokens for _, tokens in rows], dtype=float)
    except ValueError:
        a = None
    if a is None or not np.all(np.isfinite(a)):
        for number, tokens in rows:
            for tok in tokens:
                try:
                    ok = np.isfinite(float(tok))
                except ValueError:
                    ok = False
                if not ok:
                    raise FormatError(path, number, f"{what}: expected a finite number, got {tok[:40]!r}")
    if a is None:
        raise FormatError(path, rows[0][0], f"{what}: lines of unequal length")
    return a


def ints(path, rows: list[tuple[int, list[str]]], what: str) -> np.ndarray:
    """``(len(rows), n)`` non-negative int64 ids from rows of n tokens each."""
    out = np.zeros((len(rows), len(rows[0][1]) if rows else 0), dtype=np.int64)
    for k, (number, tokens) in enumerate(rows):
        for m, tok in enumerate(tokens):
            if not (tok.isascii() and tok.isdigit()) or len(tok) > 18:
                raise FormatError(
                    path, number, f"{what}: expected a non-negative integer id, got {tok[:40]!r}"
                )
            out[k, m] = int(tok)
    return out


def group_rows(path, lines, counts: dict[str, int], unknown: str = "error"):
    """Group lines by tag, checking each tag's token count (tag included); ``counts`` lists the known tags.

    ``unknown="error"`` raises on any other tag; ``"skip"`` skips well-formed unknown tags.
    """
    groups: dict[str, list[tuple[int, list[str]]]] = {tag: [] for tag in counts}
    for number, tokens in lines:
        tag = tokens[0]
        check_tag(path, number, tag)
        if tag not in counts:
            if unknown == "skip":
                continue
            raise FormatError(
                path, number, f"unknown tag {tag!r}; expected one of {', '.join(sorted(counts))}"
            )
        want = counts[tag]
        if want > 0 and len(tokens) != want:
            raise FormatError(
                path, number, f"{tag} needs {want - 1} fields after the tag, got {len(tokens) - 1}"
            )
        if want < 0 and len(tokens) < -want:
            raise FormatError(path, number, f"{tag} needs at least {-want - 1} fields after the tag")
        groups[tag].append((number, tokens))
    return groups


def parse_rows(path, rows, tag: str, n_ids: int, n_values: int) -> tuple[np.ndarray, np.ndarray]:
    """Split rows ``TAG id*n_ids value*n_values`` into int ids ``(R, n_ids)`` and values ``(R, n_values)``."""
    if not rows:
        return np.zeros((0, n_ids), dtype=np.int64), np.zeros((0, n_values))
    ids = ints(path, [(n, t[1 : 1 + n_ids]) for n, t in rows], tag)
    values = floats(path, [(n, t[1 + n_ids :]) for n, t in rows], tag)
    return ids, values


def unique_ids(path, ids: np.ndarray, rows, what: str) -> None:
    """Raise a FormatError naming the line of the first id that is defined twice."""
    seen: dict[int, int] = {}
    for i, (number, _) in zip(ids.tolist(), rows, strict=True):
        if i in seen:
            raise FormatError(path, number, f"{what} {i} defined twice (first on line {seen[i]})")
        seen[i] = number


def unit_quaternions(path, q: np.ndarray, rows) -> np.ndarray:
    """Normalize quaternions (rows), leaving those unit to a few ulp as they are. Zero norm is an error."""
    n = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(~((n > 1e-12) & np.isfinite(n)))
    if len(bad):
        raise FormatError(path, rows[bad[0]][0], "quaternion of zero or overflowing norm")
    scale = np.where(np.abs(n - 1.0) <= 4 * np.finfo(float).eps, 1.0, n)
    return q / scale[:, None]


def symmetric_from_upper(values: np.ndarray, n: int, order=None) -> np.ndarray:
    """``(E, n, n)`` symmetric matrices from ``(E, n(n+1)/2)`` entries listed in ``order`` (row-major upper
    triangle by default), a sequence of ``(row, col)`` pairs."""
    rows, cols = np.triu_indices(n) if order is None else np.array(order).T
    out = np.zeros((values.shape[0], n, n))
    out[:, rows, cols] = values
    out[:, cols, rows] = values
    return out


def upper_entries(m: np.ndarray, order=None) -> np.ndarray:
    """The entries of ``(E, n, n)`` matrices in ``order`` (row-major upper triangle by default)."""
    rows, cols = np.triu_indices(m.shape[-1]) if order is None else np.array(order).T
    return m[:, rows, cols]


def format_rows(tag: str, ids: np.ndarray, values: np.ndarray) -> list[str]:
    """Lines ``TAG id... value...``; floats in their shortest exact form (``repr``)."""
    return [
        " ".join([tag, *map(str, i), *map(repr, v)])
        for i, v in zip(ids.tolist(), values.tolist(), strict=True)
    ]


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise InputError(f"cannot write {path}: {e.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_bytes(path) -> bytes:
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise FormatError(path, None, f"cannot read: {e.strerror or e}") from None
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as e:
            raise FormatError(path, None, f"corrupt gzip data: {e}") from None
    return data
