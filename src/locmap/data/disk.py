"""The on-disk form of a Recording: a folder of CSV files indexed by ``recording.json``.

Users bring their own data in this form, ``locmap datasets convert`` writes any loaded dataset into it, and
every command that takes a dataset reads it back. A recording folder ``DIR`` holds::

    DIR/recording.json               the index (below)
    DIR/streams/<stream>.csv         one row per event: column t [s], then the per-event fields
    DIR/streams/<stream>_ragged.csv  ragged fields in long form: column event, then one row per item
    DIR/landmarks.csv                the known landmark map (optional)
    DIR/beacons.csv                  the known beacon map (optional), columns as landmarks.csv
    DIR/groundtruth.csv              true trajectory (optional): t,x,y,z,qw,qx,qy,qz (scalar-first quaternion)

CSV files are comma separated, with one header line of column names, then one line of numbers per row (no
quoting, no comments). A scalar field ``v`` is the column ``v``; a vector field ``xyz`` of shape (3,) is
``xyz_0,xyz_1,xyz_2``; a matrix field ``cov`` of shape (3, 3) is ``cov_0_0,cov_0_1,...,cov_2_2`` (row-major).
In a ``_ragged.csv`` file the ``event`` column is the 0-based row, in ``<stream>.csv``, of the event that owns
the item; it is non-decreasing, and an event may own no items. The map files have the columns ``id,x,y``
(``id,x,y,z`` in 3-D), followed, when the map has covariances, by their upper triangle ``var_x,cov_xy,var_y``
(3-D: ``var_x,cov_xy,cov_xz,var_y,cov_yz,var_z``) [m^2].

``recording.json``, as written::

    {"format": "locmap-recording", "version": 1, "name": "MRCLAM_Dataset7/robot1", "platform": "mrclam",
     "metadata": {...},
     "streams": {"velocity": {"file": "streams/velocity.csv", "events": 58598,
                              "fields": {"v": {"dtype": "float64", "shape": []}, ...}},
                 "detections": {"file": "streams/detections.csv", "events": 7249, "fields": {},
                                "ragged_file": "streams/detections_ragged.csv",
                                "ragged": {"range": {"dtype": "float64", "shape": []}, ...}}},
     "landmarks": "landmarks.csv", "beacons": null, "groundtruth": "groundtruth.csv"}

A hand-written index may be as short as ``{"name": "myrun", "streams": ["velocity", "landmarks"]}``: then
each stream's fields are read from its CSV header (columns ``name_0, name_1, ...`` form a vector; ``id`` is
an integer, every other field float64), its ragged file is read when it exists, and the map and ground-truth
files are read when they exist. ``platform`` (optional, a string or null) names the robot the run was recorded
on and so its profile (``locmap.pipelines.profiles``: ``mrclam``, ``plaza``, ``victoria_park``, or a name of
the user's own, which gets the neutral defaults); it becomes ``metadata["platform"]``
(``Recording.platform``). Stream names and fields follow ``locmap.data.recording``. Metadata is stored
as JSON: numpy values become lists and numbers, dictionary keys become strings.

Writing is atomic: the folder is filled under a temporary name beside it and renamed into place, and an
existing non-empty folder is replaced only when asked. A malformed file raises ``FormatError`` naming the file
and line.
"""

from __future__ import annotations

import bisect
import json
import re
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..atomic import output_folder
from ..errors import FormatError, InputError, LocmapError, SettingsError
from .recording import LandmarkMap, Recording, Stream
from .trajectory import Trajectory

__all__ = [
    "FORMAT",
    "GROUNDTRUTH_COLUMNS",
    "INDEX",
    "MAX_TIME_REPAIR",
    "TimeOrderWarning",
    "VERSION",
    "check_finite",
    "check_integers",
    "check_rows",
    "check_times",
    "data_line",
    "is_recording_folder",
    "jsonable",
    "read_recording",
    "read_recordings",
    "read_table",
    "recording_subfolders",
    "sort_times",
    "write_recording",
    "write_recordings",
]

MAX_TIME_REPAIR = 1.0  # s: the longest jump back of a time stamp that ``sort_times`` repairs


class TimeOrderWarning(UserWarning):
    """Time stamps out of order were sorted by time (``sort_times``: a repaired log glitch)."""


FORMAT = "locmap-recording"
VERSION = 1
INDEX = "recording.json"
GROUNDTRUTH_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_STREAM = re.compile(r"[A-Za-z0-9_-]+\Z")
_AXES = "xyz"


def write_recording(rec: Recording, folder, overwrite: bool = False) -> Path:
    """Write ``rec`` as a recording folder at ``folder``, atomically; return the folder.

    An existing non-empty ``folder`` is a SettingsError unless ``overwrite``; then it is replaced only once
    the new folder is complete.
    """
    _check_writable(rec)
    return _atomic_folder(Path(folder), overwrite, lambda tmp: _fill(rec, tmp), INDEX)


def write_recordings(recs: Sequence[Recording], folder, overwrite: bool = False) -> Path:
    """Write several Recordings (one per robot) as subfolders ``robotN`` of ``folder``, atomically.

    N is the recording's ``metadata["robot"]`` when it has one, else its 1-based position.
    """
    names = [f"robot{r.metadata.get('robot', i + 1)}" for i, r in enumerate(recs)]
    if len(set(names)) != len(names):
        raise InputError(f"recordings must have distinct metadata['robot'] numbers, got {names}")
    for r in recs:
        _check_writable(r)

    def fill(tmp: Path):
        for name, r in zip(names, recs, strict=True):
            (tmp / name).mkdir()
            _fill(r, tmp / name)

    return _atomic_folder(Path(folder), overwrite, fill, f"robot*/{INDEX}")


def is_recording_folder(path) -> bool:
    """Whether ``path`` is a recording folder (it holds ``recording.json``)."""
    return (Path(path) / INDEX).is_file()


def recording_subfolders(path) -> list[Path]:
    """The recording folders directly inside ``path`` (as ``write_recordings`` makes them), in name order."""
    path = Path(path)
    if not path.is_dir():
        return []
    subs = [p for p in path.iterdir() if p.is_dir() and is_recording_folder(p)]
    return sorted(subs, key=lambda p: _natural_key(p.name))


def read_recordings(folder) -> list[Recording]:
    """The Recordings of a folder written by ``write_recordings`` (a recording folder gives a list of one)."""
    folder = Path(folder)
    if is_recording_folder(folder):
        return [read_recording(folder)]
    subs = recording_subfolders(folder)
    if not subs:
        raise SettingsError(f"{folder}: no {INDEX} there nor in its subfolders")
    return [read_recording(p) for p in subs]


def read_recording(folder) -> Recording:
    """Read a recording folder (module docstring) into a Recording."""
    folder = Path(folder)
    index_path = folder / INDEX
    if not index_path.is_file():
        raise SettingsError(f"{folder}: not a recording folder (no {INDEX})")
    index = _read_index(index_path)
    streams_spec = index["streams"]
    if isinstance(streams_spec, list):
        streams_spec = {name: {} for name in streams_spec}
    streams = {}
    for name, spec in streams_spec.items():
        if not isinstance(name, str) or not _STREAM.match(name) or not isinstance(spec, dict):
            raise FormatError(
                index_path, None, f"stream {name!r}: expected a name of letters, digits, _ or -"
            )
        streams[name] = _read_stream(folder, index_path, name, spec)
    # a key the index leaves out means "read <key>.csv if it is there"; a key set to null means none
    maps = {}
    for key in ("landmarks", "beacons"):
        rel = index[key] if key in index else f"{key}.csv"
        maps[key] = None if rel is None else _read_map(folder, index_path, key, rel, key in index)
    rel = index["groundtruth"] if "groundtruth" in index else "groundtruth.csv"
    gt = None if rel is None else _read_groundtruth(folder, index_path, rel, "groundtruth" in index)
    metadata = index.get("metadata", {})
    if not isinstance(metadata, dict):
        raise FormatError(index_path, None, "metadata must be a JSON object")
    platform = index.get("platform", metadata.get("platform"))
    if platform is not None and not isinstance(platform, str):
        raise FormatError(index_path, None, f"platform must be a string or null, got {platform!r}")
    metadata = {**metadata, "platform": platform} if platform is not None else metadata
    return Recording(str(index["name"]), streams, maps["landmarks"], maps["beacons"], gt, metadata)


def read_table(
    path, ncols: int | None = None, *, delimiter: str | None = None, skip_rows: int = 0, comments="#"
):
    """The numbers of a text table as a float ``(N, ncols)`` array; a malformed line, or one holding NaN or
    an infinity, is a FormatError naming it.

    ``delimiter`` None splits on whitespace; ``skip_rows`` leading lines (a header) are skipped, as are
    blank lines and, when ``comments`` is given, lines starting with it. Fast (numpy's C parser); the file
    is scanned line by line only to report an error.
    """
    path = Path(path)
    if not path.is_file():
        raise SettingsError(f"{path}: file not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            a = np.loadtxt(
                path, dtype=float, delimiter=delimiter, skiprows=skip_rows, comments=comments, ndmin=2
            )
    except (ValueError, UnicodeDecodeError) as e:
        _raise_bad_line(path, ncols, delimiter, skip_rows, comments, str(e))
    if a.size == 0:
        return np.empty((0, ncols or 0))
    if ncols is not None and a.shape[1] != ncols:
        _raise_bad_line(path, ncols, delimiter, skip_rows, comments, f"expected {ncols} columns")
    check_finite(path, a, "expected finite numbers, got NaN or an infinity", skip_rows, comments)
    return a


def jsonable(obj):
    """``obj`` with numpy arrays and scalars as lists and numbers, tuples as lists, keys as strings."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


# --- writing ---


def _check_writable(rec: Recording):
    for name, s in rec.streams.items():
        if not _STREAM.match(name):
            raise InputError(f"stream name {name!r} must be letters, digits, _ or -")
        for kind, fields in (("field", s.fields), ("ragged field", s.ragged)):
            for k, v in fields.items():
                if not _NAME.match(k) or k in ("t", "event"):
                    raise InputError(f"stream {name!r}: {kind} name {k!r} cannot be a CSV column")
                if v.dtype.kind not in "biuf":
                    raise InputError(f"stream {name!r}: {kind} {k!r} of dtype {v.dtype} is not numeric")
    for key in ("landmarks", "beacons"):
        m = getattr(rec, key)
        if m is None:
            continue
        d = m.xy.shape[1]
        if d not in (2, 3):
            raise InputError(f"{key} positions must be 2-D or 3-D, got shape {m.xy.shape}")
        if m.cov is not None and np.shape(m.cov) != (len(m), d, d):
            raise InputError(f"{key} cov must have shape {(len(m), d, d)}, got {np.shape(m.cov)}")


def _atomic_folder(folder: Path, overwrite: bool, fill, marker: str) -> Path:
    with output_folder(folder, overwrite, marker) as tmp:
        fill(tmp)
    return folder


def _fill(rec: Recording, folder: Path):
    (folder / "streams").mkdir()
    index = {"format": FORMAT, "version": VERSION, "name": rec.name, "platform": rec.platform}
    index["metadata"] = jsonable({k: v for k, v in rec.metadata.items() if k != "platform"})
    index["streams"] = {name: _write_stream(folder, name, s) for name, s in rec.streams.items()}
    for key in ("landmarks", "beacons"):
        m = getattr(rec, key)
        index[key] = None if m is None else _write_map(folder / f"{key}.csv", m)
    index["groundtruth"] = None
    if rec.groundtruth is not None:
        gt = rec.groundtruth
        _write_csv(folder / "groundtruth.csv", GROUNDTRUTH_COLUMNS, [gt.t, *gt.xyz.T, *gt.quat.T])
        index["groundtruth"] = "groundtruth.csv"
    text = json.dumps(index, indent=1, allow_nan=False, default=str)
    (folder / INDEX).write_text(text + "\n")


def _write_stream(folder: Path, name: str, s: Stream) -> dict:
    rel = f"streams/{name}.csv"
    spec = {"file": rel, "events": len(s), "fields": _write_table(folder / rel, ["t"], [s.t], s.fields)}
    if s.offsets is not None:
        spec["ragged_file"] = rel_r = f"streams/{name}_ragged.csv"
        event = np.repeat(np.arange(len(s)), np.diff(s.offsets))
        spec["ragged"] = _write_table(folder / rel_r, ["event"], [event], s.ragged)
    return spec


def _write_table(path: Path, names: list[str], cols: list, fields: dict) -> dict:
    """Write ``fields`` after the leading columns ``names``/``cols`` to CSV ``path``; their specs by name."""
    specs = {}
    for k, v in fields.items():
        specs[k] = _field_spec(v)
        n, c = _columns(k, v)
        names, cols = names + n, cols + c
    _write_csv(path, names, cols)
    return specs


def _field_spec(v: np.ndarray) -> dict:
    dtype = "bool" if v.dtype.kind == "b" else "int64" if v.dtype.kind in "iu" else "float64"
    return {"dtype": dtype, "shape": list(v.shape[1:])}


def _columns(name: str, v: np.ndarray) -> tuple[list[str], list[np.ndarray]]:
    """The CSV column names and columns of one field."""
    flat = v.reshape(v.shape[0], int(np.prod(v.shape[1:], dtype=np.int64)))
    return _column_names(name, v.shape[1:]), list(flat.T)


def _column_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """``name`` for a scalar field, else ``name_i[_j...]`` in row-major order."""
    if not shape:
        return [name]
    return [f"{name}_" + "_".join(map(str, idx)) for idx in np.ndindex(*shape)]


def _write_map(path: Path, m: LandmarkMap) -> str:
    d = m.xy.shape[1]
    names, cols = ["id", *_AXES[:d]], [m.ids, *m.xy.T]
    if m.cov is not None:
        cov = np.asarray(m.cov, dtype=float)
        names += _tri_names(d)
        cols += [cov[:, i, j] for i, j in zip(*np.triu_indices(d), strict=True)]
    _write_csv(path, names, cols)
    return path.name


def _tri_names(d: int) -> list[str]:
    """Column names of the upper triangle of a d x d covariance: var_x, cov_xy, ..."""
    ij = zip(*np.triu_indices(d), strict=True)
    return [f"var_{_AXES[i]}" if i == j else f"cov_{_AXES[i]}{_AXES[j]}" for i, j in ij]


def _write_csv(path: Path, names: Sequence[str], cols: Sequence[np.ndarray]):
    """One header line, then rows; floats in their shortest exact form, integers and booleans as integers."""
    text = []
    for c in cols:
        c = np.asarray(c)
        if c.dtype.kind in "biu":
            text.append([str(x) for x in c.astype(np.int64).tolist()])
        else:
            text.append([repr(x) for x in c.astype(float).tolist()])
    lines = [",".join(names)] + [",".join(row) for row in zip(*text, strict=True)]
    path.write_text("\n".join(lines) + "\n")


# --- reading ---


def _read_index(path: Path) -> dict:
    try:
        index = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise FormatError(path, e.lineno, f"not valid JSON: {e.msg}") from None
    except UnicodeDecodeError:
        raise FormatError(path, None, "not a UTF-8 text file") from None
    if not isinstance(index, dict):
        raise FormatError(path, 1, "expected a JSON object")
    if index.get("format", FORMAT) != FORMAT:
        raise FormatError(path, None, f"format must be {FORMAT!r}, got {index['format']!r}")
    version = index.get("version", VERSION)
    if not isinstance(version, int) or version > VERSION:
        raise FormatError(path, None, f"version {version!r} is not supported (this locmap reads {VERSION})")
    for key in ("name", "streams"):
        if key not in index:
            raise FormatError(path, None, f"missing key {key!r}")
    if not isinstance(index["streams"], list | dict):
        raise FormatError(path, None, "streams must be a list of names or an object")
    return index


def _read_stream(folder: Path, index_path: Path, name: str, spec: dict) -> Stream:
    path = _member(folder, index_path, spec.get("file", f"streams/{name}.csv"), f"stream {name!r}")
    header, rows = _read_csv(path)
    if not header or header[0] != "t":
        raise FormatError(path, 1, f"the first column must be t, got {header[:1]}")
    fields = _fields(path, header[1:], rows[:, 1:], spec.get("fields"))
    t = rows[:, 0]
    check_times(path, t)
    n = len(t)
    if "events" in spec and spec["events"] != n:
        raise FormatError(path, None, f"expected {spec['events']} events as {index_path.name} says, got {n}")
    ragged_rel = spec.get("ragged_file", f"streams/{name}_ragged.csv")
    ragged_path = folder / ragged_rel
    if "ragged_file" not in spec and not ragged_path.is_file():
        return Stream(t, fields)
    ragged_path = _member(folder, index_path, ragged_rel, f"stream {name!r} ragged fields")
    header, rows = _read_csv(ragged_path)
    if not header or header[0] != "event":
        raise FormatError(ragged_path, 1, f"the first column must be event, got {header[:1]}")
    ragged = _fields(ragged_path, header[1:], rows[:, 1:], spec.get("ragged"))
    offsets = _offsets(ragged_path, rows[:, 0], n)
    return Stream(t, fields, ragged, offsets)


def _member(folder: Path, index_path: Path, rel, what: str) -> Path:
    if not isinstance(rel, str):
        raise FormatError(index_path, None, f"{what}: file must be a relative path, got {rel!r}")
    path = folder / rel
    if not path.is_file():
        raise FormatError(index_path, None, f"{what}: file {rel} not found")
    return path


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline()
    except UnicodeDecodeError:
        raise FormatError(path, 1, "not a UTF-8 text file") from None
    header = [h.strip() for h in first.strip().split(",")] if first.strip() else []
    for h in header:
        if not _NAME.match(h):
            raise FormatError(path, 1, f"bad column name {h!r} in the header")
    if len(set(header)) != len(header):
        raise FormatError(path, 1, "repeated column names in the header")
    rows = read_table(path, len(header), delimiter=",", skip_rows=1, comments=None)
    return header, rows


def _fields(path: Path, header: list[str], rows: np.ndarray, spec) -> dict[str, np.ndarray]:
    """Per-field arrays from CSV columns, shaped and typed by ``spec`` (or inferred from the header)."""
    if spec is None:
        spec = _infer_spec(header)
    if not isinstance(spec, dict):
        raise FormatError(path, None, "fields must be an object of name: {dtype, shape}")
    parsed = {}
    for k, f in spec.items():
        try:
            parsed[k] = (tuple(int(s) for s in f.get("shape", [])), np.dtype(f.get("dtype", "float64")))
        except (TypeError, ValueError, AttributeError):
            raise FormatError(path, None, f"field {k!r}: bad dtype or shape {f!r}") from None
    names = [c for k, (shape, _) in parsed.items() for c in _column_names(k, shape)]
    if names != header:
        raise FormatError(path, 1, f"expected columns {names}, got {header}")
    out, col = {}, 0
    for k, (shape, dtype) in parsed.items():
        width = int(np.prod(shape, dtype=np.int64))
        out[k] = _cast(path, k, rows[:, col : col + width], dtype).reshape(len(rows), *shape)
        col += width
    return out


def _infer_spec(header: list[str]) -> dict:
    """Fields from column names: ``name_0, name_1, ...`` (``name_i_j`` row-major) form one array field."""
    spec, i = {}, 0
    pattern = re.compile(r"(.+?)((?:_\d+)+)\Z")
    while i < len(header):
        m = pattern.match(header[i])
        if m:
            base, depth = m.group(1), m.group(2).count("_")
            j = i
            while j < len(header) and (mm := pattern.match(header[j])) and mm.group(1) == base:
                j += 1
            idx = [tuple(int(x) for x in pattern.match(h).group(2)[1:].split("_")) for h in header[i:j]]
            shape = tuple(max(ix[d] for ix in idx) + 1 for d in range(depth))
            if all(len(ix) == depth for ix in idx) and idx == list(np.ndindex(*shape)):
                spec[base] = {"dtype": "float64", "shape": list(shape)}
                i = j
                continue
        spec[header[i]] = {"dtype": "int64" if header[i] == "id" else "float64", "shape": []}
        i += 1
    return spec


def _cast(path: Path, name: str, values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    if dtype.kind == "f":
        return values.astype(dtype)
    if dtype.kind not in "biu":
        raise FormatError(path, None, f"field {name!r}: dtype {dtype} is not supported")
    check_integers(path, values, f"field {name!r} must hold {dtype} values")
    if dtype.kind == "b" and np.any((values != 0) & (values != 1)):
        row = int(np.argwhere((values != 0) & (values != 1))[0, 0])
        raise FormatError(path, data_line(path, row), f"field {name!r} must hold 0 or 1")
    return values.astype(dtype)


def check_times(path, t: np.ndarray, skip_rows: int = 1, comments: str | None = None):
    """Raise a FormatError at the line of the first non-finite or decreasing time in ``t``.

    ``skip_rows`` and ``comments`` say how rows map to lines (``data_line``).
    """
    check_rows(path, ~np.isfinite(t), "times must be finite", skip_rows, comments)
    back = np.concatenate([[False], np.diff(t) < 0])
    check_rows(path, back, "times must be non-decreasing", skip_rows, comments)


def sort_times(
    path,
    table: np.ndarray,
    skip_rows: int = 1,
    comments: str | None = None,
    max_back: float = MAX_TIME_REPAIR,
) -> tuple[np.ndarray, int]:
    """``table`` (N, k), column 0 its times [s], repaired by the rule for log glitches: rows sorted stably by
    time (rows of equal time keep their order), with the number of stamps out of order (the fewest rows that,
    moved, sort it: N minus the longest non-decreasing run of rows, not necessarily adjacent).

    A time earlier than one before it by at most ``max_back`` seconds is a glitch of the logger (MR.CLAM:
    a first stamp 0.1 s after the second); it is repaired, and a ``TimeOrderWarning`` says where and how
    many. A jump back of more than ``max_back``, or a non-finite time, cannot be told from a broken file:
    a FormatError at its line (``skip_rows`` and ``comments`` map rows to lines, ``data_line``).
    """
    t = np.asarray(table)[:, 0] if len(table) else np.empty(0)
    check_rows(path, ~np.isfinite(t), "times must be finite", skip_rows, comments)
    if len(t) < 2 or np.all(np.diff(t) >= 0):
        return table, 0
    back = np.concatenate([[0.0], np.maximum.accumulate(t)[:-1] - t[1:]])
    check_rows(
        path,
        back > max_back,
        f"time jumps back by more than {max_back:g} s (repaired only up to that: a sort by time)",
        skip_rows,
        comments,
    )
    count = _out_of_order(t)
    first = data_line(path, int(np.argmax(back > 0)), skip_rows, comments)
    warnings.warn(
        f"{path}:{first}: {count} time stamp(s) out of order by up to {back.max():.3g} s, sorted by time",
        TimeOrderWarning,
        stacklevel=2,
    )
    return table[np.argsort(t, kind="stable")], count


def _out_of_order(t: np.ndarray) -> int:
    """len(t) minus the length of its longest non-decreasing subsequence (patience sorting, O(N log N))."""
    tails: list[float] = []
    for x in t.tolist():
        i = bisect.bisect_right(tails, x)
        tails[i : i + 1] = [x]
    return len(t) - len(tails)


def check_finite(path, values: np.ndarray, message: str, skip_rows: int = 1, comments: str | None = None):
    """Raise a FormatError with ``message`` at the line of the first row of ``values`` holding NaN or inf."""
    v = _rows(values)
    check_rows(path, ~np.all(np.isfinite(v), axis=1), message, skip_rows, comments)


def check_integers(path, values: np.ndarray, message: str, skip_rows: int = 1, comments: str | None = None):
    """Raise a FormatError with ``message`` at the line of the first row of ``values`` ((N,) or (N, k)) that
    holds anything but an exactly representable integer (finite, |x| <= 2^53)."""
    v = _rows(values)
    with np.errstate(invalid="ignore"):
        bad = np.any(~np.isfinite(v) | (np.abs(v) > 2.0**53) | (v != np.round(v)), axis=1)
    check_rows(path, bad, message, skip_rows, comments)


def _rows(values: np.ndarray) -> np.ndarray:
    """``values`` (N, ...) as a 2-D (N, k) array."""
    values = np.asarray(values)
    return values.reshape(values.shape[0], int(np.prod(values.shape[1:], dtype=np.int64)))


def check_rows(path, bad: np.ndarray, message: str, skip_rows: int = 1, comments: str | None = None):
    """Raise a FormatError with ``message`` at the line of the first True row of ``bad`` (N,), if any."""
    if np.any(bad):
        raise FormatError(path, data_line(path, int(np.argmax(bad)), skip_rows, comments), message)


def _offsets(path: Path, event: np.ndarray, n: int) -> np.ndarray:
    check_integers(path, event, f"event must be an integer in [0, {n})")
    bad = (event < 0) | (event >= n)
    if np.any(bad):
        raise FormatError(path, data_line(path, int(np.argmax(bad))), f"event must be an integer in [0, {n})")
    back = np.diff(event) < 0
    if np.any(back):
        raise FormatError(path, data_line(path, int(np.argmax(back)) + 1), "event must be non-decreasing")
    counts = np.bincount(event.astype(np.int64), minlength=n)
    return np.concatenate([[0], np.cumsum(counts)])


def _read_map(folder: Path, index_path: Path, key: str, rel, required: bool) -> LandmarkMap | None:
    if not required and not (folder / str(rel)).is_file():
        return None
    path = _member(folder, index_path, rel, key)
    header, rows = _read_csv(path)
    for d in (3, 2):
        base = ["id", *_AXES[:d]]
        if header in (base, base + _tri_names(d)):
            break
    else:
        want = "id,x,y[,var_x,cov_xy,var_y] or id,x,y,z[,var_x,...,var_z]"
        raise FormatError(path, 1, f"expected columns {want}, got {','.join(header)}")
    ids = _cast(path, "id", rows[:, 0], np.dtype(np.int64))
    cov = None
    if len(header) > d + 1:
        cov = np.empty((len(rows), d, d))
        for c, (i, j) in enumerate(zip(*np.triu_indices(d), strict=True)):
            cov[:, i, j] = cov[:, j, i] = rows[:, d + 1 + c]
    return LandmarkMap(ids, rows[:, 1 : d + 1], cov)


def _read_groundtruth(folder: Path, index_path: Path, rel, required: bool) -> Trajectory | None:
    if not required and not (folder / str(rel)).is_file():
        return None
    path = _member(folder, index_path, rel, "groundtruth")
    header, rows = _read_csv(path)
    if tuple(header) != GROUNDTRUTH_COLUMNS:
        raise FormatError(
            path, 1, f"expected columns {','.join(GROUNDTRUTH_COLUMNS)}, got {','.join(header)}"
        )
    norms = np.linalg.norm(rows[:, 4:8], axis=1)
    bad = ~np.isfinite(rows).all(axis=1) | (np.abs(norms - 1.0) > 1e-6)
    if np.any(bad):
        raise FormatError(
            path, data_line(path, int(np.argmax(bad))), "expected finite values, unit quaternion"
        )
    try:
        return Trajectory(rows[:, 0], rows[:, 1:4], rows[:, 4:8])
    except LocmapError as e:
        raise FormatError(path, None, str(e)) from None


# --- errors with line numbers ---


def _raise_bad_line(path: Path, ncols, delimiter, skip_rows, comments, reason: str):
    """Find the first line that does not hold ``ncols`` numbers and raise a FormatError naming it."""
    want = ncols
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            if lineno <= skip_rows:
                continue
            s = line.strip()
            if not s or (comments and s.startswith(comments)):
                continue
            tokens = [x.strip() for x in s.split(delimiter)]
            if want is None:
                want = len(tokens)
            if len(tokens) != want:
                raise FormatError(path, lineno, f"expected {want} numbers, got {len(tokens)}: {s[:80]!r}")
            for tok in tokens:
                try:
                    float(tok)
                except ValueError:
                    raise FormatError(path, lineno, f"expected a number, got {tok[:40]!r}") from None
    raise FormatError(path, None, f"cannot read the table: {reason}")


def data_line(path, row: int, skip_rows: int = 1, comments: str | None = None) -> int | None:
    """The 1-based line number of data row ``row`` (0-based) of a table file, as ``read_table`` counts rows:
    after ``skip_rows`` lines, not counting blank lines nor lines starting with ``comments``."""
    seen = -1
    with open(path, encoding="utf-8", errors="replace") as f:
        for lineno, line in enumerate(f, start=1):
            s = line.strip()
            if lineno > skip_rows and s and not (comments and s.startswith(comments)):
                seen += 1
                if seen == row:
                    return lineno
    return None


def _natural_key(name: str):
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name)]
