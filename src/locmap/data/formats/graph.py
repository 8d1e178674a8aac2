"""The pose-graph container ``PoseGraph`` and what the g2o, TORO and GTSAM text readers share: grouping a
file's lines by tag, checking its information matrices, and building the graph with file:line errors.

``PoseGraph`` holds what a file states: vertices with their initial poses, relative-pose edges with full
information matrices, point landmarks and the edges to them. It holds no solver code: a pipeline turns it into
factors. ``locmap.data.formats.posegraph`` reads and writes the files.

Information matrices are checked where they are read (``make_graph``): each must be symmetric and positive
semi-definite, its smallest eigenvalue no lower than -1e-9 times its largest magnitude. An indefinite one
makes the chi-square cost unbounded below, so a solver "converges" to garbage. With ``information="check"``
(the default) a file holding such edges is refused in one FormatError naming the line of the first and the
count of all; with ``"nearest-psd"`` each is replaced by its nearest positive semi-definite matrix in the
Frobenius norm, V max(Lambda, 0) V^T of its symmetric part's eigendecomposition (Higham, Linear Algebra
Appl. 103, 1988), and the graph's ``information_changed`` counts them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np

from ...errors import FormatError, InputError
from ._text import check_tag, floats, ints

__all__ = [
    "INFORMATION_MODES",
    "LANDMARK_KINDS",
    "PSD_TOL",
    "PoseGraph",
    "format_tagged",
    "group_rows",
    "make_graph",
    "nearest_psd",
    "overflow_quietly",
    "parse_rows",
    "positive_semidefinite",
    "symmetric_from_upper",
    "unique_ids",
    "unit_quaternions",
    "upper_entries",
]

LANDMARK_KINDS = ("xy", "bearing_range", "xyz")
INFORMATION_MODES = ("check", "nearest-psd")
# an eigenvalue below -PSD_TOL times the matrix's largest |eigenvalue| makes it indefinite
PSD_TOL = 1e-9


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
    - ``landmark_ids`` (L,) int and ``landmarks`` (L, 2|3) [m]: point landmarks with a position in the file,
      2-D in a planar graph, 3-D in a 3-D one.
    - ``landmark_edge_ids`` (K, 2) int ``(pose_id, landmark_id)``; ``landmark_measurements`` (K, 2|3) and
      ``landmark_information`` (K, 2, 2|3, 3), the information of the measurement's error. For
      ``landmark_kind`` ``"xy"`` (2-D) the landmark's ``[dx, dy]`` [m] in the pose's frame; for
      ``"xyz"`` (3-D, g2o's EDGE_SE3_TRACKXYZ) its ``[dx, dy, dz]`` [m] in the pose's frame, R_i^T (l - t_i);
      for ``"bearing_range"`` (2-D) ``[bearing, range]`` [rad, m]. Landmark ids live in their own namespace
      where the format has one (GTSAM's L(j) keys).
    - ``equivalences`` (Q, 2) int: TORO's EQUIV pairs, vertices the file declares to be one.
    - ``source``: the format the graph was read from (``"g2o"``, ``"toro"``, ``"gtsam"``), empty if built.
    - ``information_changed``: how many edges' information matrices the reader replaced by their nearest
      positive semi-definite matrix (``information="nearest-psd"``; module docstring).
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
    information_changed: int = 0

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise InputError(f"dim must be 2 or 3, got {self.dim!r}")
        if self.landmark_kind not in LANDMARK_KINDS:
            raise InputError(f"landmark_kind must be one of {LANDMARK_KINDS}, got {self.landmark_kind!r}")
        p = 3 if self.dim == 2 else 7
        r = 3 if self.dim == 2 else 6
        m = 2 if self.dim == 2 else 3
        kinds = ("xy", "bearing_range") if self.dim == 2 else ("xyz",)
        if len(self.landmark_edge_ids) and self.landmark_kind not in kinds:
            raise InputError(f"landmark_kind of a {self.dim}-D graph must be one of {kinds}")
        shapes = {
            "ids": ((None,), np.int64),
            "poses": ((None, p), float),
            "edge_ids": ((None, 2), np.int64),
            "measurements": ((None, p), float),
            "information": ((None, r, r), float),
            "fixed": ((None,), np.int64),
            "landmark_ids": ((None,), np.int64),
            "landmarks": ((None, m), float),
            "landmark_edge_ids": ((None, 2), np.int64),
            "landmark_measurements": ((None, m), float),
            "landmark_information": ((None, m, m), float),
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


def overflow_quietly(parse):
    """Run ``parse`` with numpy's overflow warnings off: a value that overflows becomes inf, which
    ``make_graph`` reports as a FormatError."""

    @functools.wraps(parse)
    def run(*args, **kwargs):
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            return parse(*args, **kwargs)

    return run


def make_graph(path, information: str, lines: tuple, *args, **kwargs) -> PoseGraph:
    """``PoseGraph(*args, **kwargs)`` of a file, its information matrices checked (module docstring).

    ``information`` is ``"check"`` or ``"nearest-psd"``; ``lines`` = (edge lines (E,), landmark edge lines
    (K,)), the 1-based line of each edge in the file. File values that overflow (inf once converted) raise
    FormatError too.
    """
    if information not in INFORMATION_MODES:
        raise InputError(f"information must be one of {INFORMATION_MODES}, got {information!r}")
    try:
        graph = PoseGraph(*args, **kwargs)
    except InputError as e:
        raise FormatError(path, None, f"values out of range: {e}") from None
    blocks = (graph.information, graph.landmark_information)
    bad = [~positive_semidefinite(m) for m in blocks]
    count = sum(int(b.sum()) for b in bad)
    if count == 0:
        return graph
    if information == "check":
        first = min(int(np.asarray(n)[b].min()) for n, b in zip(lines, bad, strict=True) if b.any())
        total = sum(len(m) for m in blocks)
        raise FormatError(
            path,
            first,
            f"information matrix not symmetric positive semi-definite ({count} of the file's {total} edges "
            "are not; this is the first); information='nearest-psd' (graph-slam: --set "
            "information=nearest-psd) clips their negative eigenvalues",
        )
    fixed = [m.copy() for m in blocks]
    for m, b in zip(fixed, bad, strict=True):
        m[b] = nearest_psd(m[b])
    return replace(graph, information=fixed[0], landmark_information=fixed[1], information_changed=count)


def positive_semidefinite(m: np.ndarray) -> np.ndarray:
    """Whether each of the matrices ``m`` (E, r, r) is symmetric (to 1e-9 of its largest entry) and positive
    semi-definite (module docstring) (E,) bool."""
    if len(m) == 0:
        return np.ones(0, dtype=bool)
    scale = np.max(np.abs(m), axis=(1, 2))
    symmetric = np.all(np.abs(m - np.swapaxes(m, 1, 2)) <= PSD_TOL * scale[:, None, None], axis=(1, 2))
    w = np.linalg.eigvalsh(m)  # of the lower triangle; asymmetric ones fail above
    return symmetric & (w[:, 0] >= -PSD_TOL * np.max(np.abs(w), axis=1))


def nearest_psd(m: np.ndarray) -> np.ndarray:
    """The nearest positive semi-definite matrices (E, r, r) to ``m`` in the Frobenius norm: the symmetric
    part's eigenvalues clipped at 0, V max(Lambda, 0) V^T."""
    w, V = np.linalg.eigh(0.5 * (m + np.swapaxes(m, 1, 2)))
    out = (V * np.maximum(w, 0.0)[:, None, :]) @ np.swapaxes(V, 1, 2)
    return 0.5 * (out + np.swapaxes(out, 1, 2))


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


def format_tagged(tag: str, ids: np.ndarray, values: np.ndarray) -> list[str]:
    """Lines ``TAG id... value...``; floats in their shortest exact form (``repr``)."""
    return [
        " ".join([tag, *map(str, i), *map(repr, v)])
        for i, v in zip(ids.tolist(), values.tolist(), strict=True)
    ]
