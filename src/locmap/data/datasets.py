"""The datasets locmap knows by short name, where it looks for them, and loading any dataset by name or path.

A short name (``locmap datasets list``) stands for a path relative to the data directory; locmap looks in
``--data-dir`` (the ``data_dir`` arguments), then ``$LOCMAP_DATA``, then ``../shared/data`` beside the
checkout (``locmap.data.paths.data_dirs``). Wherever a name is taken a path works too, and the format is
recognized from the files (``detect_format``); a registered name wins over a path of the same spelling.
"""

from __future__ import annotations

import gzip
import importlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from ..errors import SettingsError
from .disk import jsonable, read_recording, recording_subfolders
from .formats._text import is_float
from .loaders.android import load_android
from .loaders.android_gnss import load_android_gnss
from .loaders.mrclam import load_mrclam, load_mrclam_robot
from .loaders.rinex import is_rinex_observation, load_rinex
from .paths import data_dirs
from .recording import Recording

__all__ = [
    "CARMEN_TAGS",
    "DATASETS",
    "Dataset",
    "DatasetRow",
    "FORMATS",
    "GRAPH_TAGS",
    "KINDS",
    "LOADABLE_KINDS",
    "MINES_MIN_COLUMNS",
    "detect_format",
    "find",
    "info",
    "list_datasets",
    "load_graph",
    "load_recording",
    "resolve",
]

KINDS = ("recording", "graph", "gnss", "imu", "pointcloud")
LOADABLE_KINDS = ("recording", "graph", "imu")


@dataclass(frozen=True)
class Dataset:
    """A registered dataset: short ``name``, ``path`` relative to the data directory, ``kind`` (one of
    ``KINDS``), a one-line ``description`` and, for a folder of several runs, the ``run`` it names."""

    name: str
    path: str
    kind: str
    description: str
    run: str | None = None


class DatasetRow(NamedTuple):
    """A row of ``list_datasets``: where the dataset is (``path``, absolute when ``found``)."""

    name: str
    kind: str
    path: Path
    found: bool
    description: str


DATASETS: dict[str, Dataset] = {
    d.name: d
    for d in (
        Dataset(
            "mrclam1",
            "mrclam/MRCLAM_Dataset1",
            "recording",
            "UTIAS MR.CLAM 1: 5 robots, 1490 s, no robot truth",
        ),
        Dataset(
            "mrclam7", "mrclam/MRCLAM_Dataset7", "recording", "UTIAS MR.CLAM 7: 5 robots, 900 s, Vicon truth"
        ),
        Dataset(
            "victoria-park", "victoria_park", "recording", "Victoria Park: car, speed/steering, trees, GPS"
        ),
        Dataset(
            "victoria-park-graph",
            "victoria_park/gtsam_victoria_park.txt",
            "graph",
            "Victoria Park as GTSAM's text graph (odometry and landmark sightings)",
        ),
        Dataset(
            "plaza1", "plaza", "recording", "CMU Plaza1: range-only, 4 beacons, odometry, truth", "Plaza1"
        ),
        Dataset(
            "intel-log", "carmen/intel-corrected.log.gz", "recording", "Intel Research Lab CARMEN laser log"
        ),
        Dataset("aces-log", "carmen/aces-corrected.log.gz", "recording", "ACES building CARMEN laser log"),
        Dataset(
            "fr079-log", "carmen/freiburg-079-corrected.log.gz", "recording", "Freiburg 079 CARMEN laser log"
        ),
        Dataset("mines1", "mines/exp1.dat", "recording", "MINES ParisTech: Hokuyo scans with wheel ticks"),
        Dataset(
            "m3500", "posegraph/input_M3500_g2o.g2o", "graph", "M3500 2-D pose graph with odometry guess"
        ),
        Dataset("manhattan", "posegraph/manhattan.g2o", "graph", "M3500 2-D pose graph, edges only"),
        Dataset("intel-graph", "posegraph/intel.g2o", "graph", "Intel Research Lab 2-D pose graph"),
        Dataset("sphere2500", "posegraph/sphere2500.g2o", "graph", "Sphere 3-D pose graph, 2500 poses"),
        Dataset("garage", "posegraph/parking-garage.g2o", "graph", "Parking garage 3-D pose graph"),
        Dataset("android2021", "gnss/android", "recording", "Smartphone Decimeter Challenge 2021 excerpt"),
        Dataset(
            "android2023", "gnss/android2023", "recording", "Smartphone Decimeter 2023 (device_gnss.csv)"
        ),
        Dataset(
            "rinex0759", "gnss/rinex", "recording", "RINEX 2.10 observations + navigation, GEONET 0759, 1 h"
        ),
        Dataset(
            "planetary3",
            "imu_gnss/canadian_planetary_run3",
            "imu",
            "Canadian Planetary rover run 3: IMU, GNSS",
        ),
        Dataset("bunny", "icp/bunny", "pointcloud", "Stanford bunny partial scans (PCD)"),
    )
}

FORMATS = {
    "mrclam": "UTIAS MR.CLAM dataset folder",
    "victoria-park": "Victoria Park folder (aa3_dr.mat, VictoriaParkSinSincronizar.mat)",
    "plaza": "Plaza folder (<RUN>_DR.txt, <RUN>_TD.txt, <RUN>_.mat)",
    "android": "Android GNSS folder (<NAME>_derived.csv, <NAME>_ground_truth.csv)",
    "android-gnss": "Android GNSS folder (<PREFIX>device_gnss.csv, <PREFIX>ground_truth.csv)",
    "planetary": "Canadian Planetary rover folder (imu_planetary.mat, gps-latlong.txt)",
    "rinex": "RINEX observation file with its navigation file (folder or observation file)",
    "carmen": "CARMEN log (.log or .log.gz)",
    "mines": "MINES log (.dat, one scan per line)",
    "graph": "pose graph text (g2o, TORO or GTSAM)",
    "recording": "locmap recording folder (recording.json)",
    "rosbag": "ROS 1 bag (.bag) or ROS 2 bag folder (metadata.yaml), read with rosbags",
    "recordings": "folder of locmap recording folders (robotN/)",
}
GRAPH_TAGS = frozenset(
    "VERTEX_SE2 EDGE_SE2 VERTEX_SE3:QUAT EDGE_SE3:QUAT VERTEX_XY EDGE_SE2_XY VERTEX2 EDGE2 VERTEX3 EDGE3 "
    "VERTEX EDGE ODOMETRY LANDMARK BR POINT2 POINT3".split()
)
CARMEN_TAGS = frozenset(
    "PARAM SYNC ODOM FLASER RLASER RAWLASER1 RAWLASER2 ROBOTLASER1 ROBOTLASER2 TRUEPOS NEFF".split()
)
MINES_MIN_COLUMNS = 25


def list_datasets(data_dir=None) -> list[DatasetRow]:
    """Every registered dataset, whether it is found and where (the first data directory holding it)."""
    rows = []
    for d in DATASETS.values():
        found = find(d.name, data_dir)
        rows.append(DatasetRow(d.name, d.kind, found or Path(d.path), found is not None, d.description))
    return rows


def find(name: str, data_dir=None) -> Path | None:
    """The path of registered dataset ``name`` in the first data directory that holds it, or None."""
    entry = _entry(name)
    for base in data_dirs(data_dir):
        p = base / entry.path
        if p.exists():
            return p
    return None


def resolve(name_or_path, data_dir=None) -> Path:
    """The path of a registered dataset name, or ``name_or_path`` itself when it is an existing path."""
    key = str(name_or_path)
    if key in DATASETS:
        found = find(key, data_dir)
        if found is None:
            where = ", ".join(str(p) for p in data_dirs(data_dir))
            raise SettingsError(
                f"dataset {key!r} ({DATASETS[key].path}) not found; looked in: {where} "
                "(give --data-dir or set LOCMAP_DATA)"
            )
        return found
    path = Path(name_or_path)
    if path.exists():
        return path
    raise SettingsError(
        f"{key!r} is neither a known dataset nor an existing path; known datasets: {', '.join(DATASETS)}"
    )


_FOLDER_FORMATS = (
    ("recording", ".disk", "is_recording_folder"),
    ("mrclam", ".loaders.mrclam", "is_mrclam_folder"),
    ("victoria-park", ".loaders.victoria_park", "is_victoria_park_folder"),
    ("plaza", ".loaders.plaza", "plaza_runs"),
    ("android", ".loaders.android", "android_names"),
    ("android-gnss", ".loaders.android_gnss", "android_gnss_names"),
    ("planetary", ".loaders.planetary", "is_planetary_folder"),
    ("rinex", ".loaders.rinex", "rinex_names"),
    ("rosbag", ".formats.rosbag", "is_bag"),
    ("recordings", ".disk", "recording_subfolders"),
)


def detect_format(path) -> str:
    """The format of a dataset path, one of ``FORMATS``, recognized from its files."""
    path = Path(path)
    if not path.exists():
        raise SettingsError(f"{path}: no such file or folder")
    if path.is_dir():
        for fmt, module, test in _FOLDER_FORMATS:  # in order; each loader imported only when reached
            if getattr(importlib.import_module(module, __package__), test)(path):
                return fmt
    else:
        if is_rinex_observation(path):
            return "rinex"
        if path.suffix == ".bag":
            return "rosbag"
        first = _first_tokens(path)
        name = path.name.lower()
        if name.endswith((".log", ".log.gz")) or (first and first[0] in CARMEN_TAGS):
            return "carmen"
        if first and first[0] in GRAPH_TAGS:
            return "graph"
        if name.endswith(".dat") and len(first) >= MINES_MIN_COLUMNS and all(map(is_float, first)):
            return "mines"
    raise SettingsError(f"{path}: not a dataset locmap recognizes; it reads: {'; '.join(FORMATS.values())}")


def load_recording(
    name_or_path, robot: int | str | None = None, run: str | None = None, data_dir=None, cache: bool = False
) -> Recording | list[Recording]:
    """Load a dataset (registered name or path) as a Recording, or a list of them for a multi-robot one.

    ``robot``: for a multi-robot dataset None or ``"all"`` gives the list of every robot, N (1-based) robot N;
    for a single-robot one None or 1 gives the Recording and ``"all"`` a list of one. ``run`` picks a run of a
    folder holding several (Plaza); the name ``plaza1`` picks ``Plaza1``. ``cache``: keep the parsed result
    in the user cache folder and read it from there while the dataset's files are unchanged
    (``locmap.data.cache``; ``locmap run`` does).
    """
    entry = DATASETS.get(str(name_or_path))
    if entry is not None and entry.kind not in LOADABLE_KINDS:
        raise SettingsError(f"dataset {entry.name!r} ({entry.kind}): that loader is not available yet")
    if entry is not None and entry.kind == "graph":
        raise SettingsError(f"dataset {entry.name!r} is a pose graph, not a recording: use load_graph")
    path = resolve(name_or_path, data_dir)
    fmt = detect_format(path)
    if run is not None and fmt not in ("plaza", "rinex"):
        raise SettingsError(
            f"{name_or_path}: run {run!r} given, but only Plaza and RINEX folders hold several runs"
        )
    if fmt == "graph":
        raise SettingsError(f"{path} is a pose graph, not a recording: use load_graph")
    if fmt == "plaza" and run is None and entry is not None:
        run = entry.run
    if not cache:
        return _load(path, fmt, robot, run)
    from .cache import cached

    key = {"format": fmt, "path": str(path.resolve()), "robot": robot, "run": run}
    return cached(key, path, lambda: _load(path, fmt, robot, run))


def load_graph(name_or_path, data_dir=None):
    """Read a pose graph (registered name or path; g2o, TORO or GTSAM text) into a PoseGraph."""
    entry = DATASETS.get(str(name_or_path))
    if entry is not None and entry.kind != "graph":
        raise SettingsError(f"dataset {entry.name!r} is a {entry.kind}, not a pose graph")
    path = resolve(name_or_path, data_dir)
    if detect_format(path) != "graph":
        raise SettingsError(f"{path} is not a pose graph (g2o, TORO or GTSAM text)")
    return _external("locmap.data.formats.posegraph", "read_graph", "pose graph")(path)


def info(name_or_path, data_dir=None, robot: int | str | None = None, run: str | None = None) -> dict:
    """A JSON-ready summary: for a recording its duration, streams with counts and rates, landmarks, beacons
    and ground truth (per robot for a multi-robot dataset); for a pose graph its line counts per tag."""
    key = str(name_or_path)
    entry = DATASETS.get(key)
    path = resolve(name_or_path, data_dir)
    out = {"dataset": entry.name if entry else path.name, "path": str(path)}
    if entry is not None and entry.kind not in LOADABLE_KINDS:
        files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
        out.update(kind=entry.kind, loader="not available yet")
        out["files"] = {
            str(p.relative_to(path) if path.is_dir() else p.name): p.stat().st_size for p in files
        }
        return out
    fmt = detect_format(path)
    out["format"] = fmt
    if fmt == "graph":
        out["kind"] = "graph"
        out.update(_graph_counts(path))
        return out
    out["kind"] = "recording"
    loaded = load_recording(path, robot=robot, run=run if run is not None else (entry.run if entry else None))
    if isinstance(loaded, list):
        out["recordings"] = [_summary(r) for r in loaded]
    else:
        out.update(_summary(loaded))
    return out


def _load(path: Path, fmt: str, robot, run: str | None) -> Recording | list[Recording]:
    """The dataset at ``path`` in format ``fmt`` (``load_recording``'s arguments checked)."""
    if fmt == "mrclam":
        if robot is None or robot == "all":
            return load_mrclam(path)
        return load_mrclam_robot(path, _robot_number(robot))
    if fmt == "recordings":
        return _pick_robot(path, [read_recording(p) for p in recording_subfolders(path)], robot)
    if fmt == "plaza":
        from .loaders.plaza import load_plaza

        rec = load_plaza(path, run)
    elif fmt == "victoria-park":
        from .loaders.victoria_park import load_victoria_park

        rec = load_victoria_park(path)
    elif fmt == "android":
        rec = load_android(path)
    elif fmt == "android-gnss":
        rec = load_android_gnss(path)
    elif fmt == "planetary":
        from .loaders.planetary import load_planetary

        rec = load_planetary(path)
    elif fmt == "rinex":
        rec = load_rinex(path, run)
    elif fmt == "recording":
        rec = read_recording(path)
    elif fmt == "rosbag":
        from .formats.rosbag import read_bag

        rec = read_bag(path)
    elif fmt == "carmen":
        rec = _external("locmap.data.loaders.carmen", "load_carmen", "CARMEN")(path)
    else:
        rec = _external("locmap.data.loaders.mines", "load_mines", "MINES")(path)
    return rec if robot is None else _pick_robot(path, [rec], robot)


def _entry(name: str) -> Dataset:
    try:
        return DATASETS[name]
    except KeyError:
        raise SettingsError(f"unknown dataset {name!r}; known datasets: {', '.join(DATASETS)}") from None


def _summary(rec: Recording) -> dict:
    out = rec.summary()
    out["span_s"] = list(rec.span)
    if rec.groundtruth is not None and len(rec.groundtruth):
        out["groundtruth_span_s"] = [float(rec.groundtruth.t[0]), float(rec.groundtruth.t[-1])]
    out["metadata"] = jsonable(dict(rec.metadata))
    return out


def _graph_counts(path: Path) -> dict:
    """Lines per tag of a pose-graph text file, and how many are vertices (VERTEX*, POINT*) and edges."""
    tags = Counter()
    with _open_text(path) as f:
        for line in f:
            parts = line.split(maxsplit=1)
            if parts and not parts[0].startswith("#"):
                tags[parts[0]] += 1
    vertices = sum(n for t, n in tags.items() if t.startswith(("VERTEX", "POINT")))
    edges = sum(n for t, n in tags.items() if t in GRAPH_TAGS and not t.startswith(("VERTEX", "POINT")))
    return {"vertices": vertices, "edges": edges, "lines_by_tag": dict(tags)}


def _pick_robot(path: Path, recs: list[Recording], robot) -> Recording | list[Recording]:
    if robot is None or robot == "all":
        return recs
    n = _robot_number(robot)
    numbers = [r.metadata.get("robot", i + 1) for i, r in enumerate(recs)]
    if n not in numbers:
        raise SettingsError(f"{path}: no robot {n}; robots there: {', '.join(map(str, numbers))}")
    return recs[numbers.index(n)]


def _robot_number(robot) -> int:
    try:
        n = int(robot)
    except (TypeError, ValueError):
        n = 0
    if isinstance(robot, bool) or n < 1 or (isinstance(robot, float) and robot != n):
        raise SettingsError(f"robot must be a number from 1, or 'all'; got {robot!r}")
    return n


def _external(module: str, function: str, what: str):
    """``module.function``, imported now; a missing module means that loader has not landed yet."""
    try:
        return getattr(importlib.import_module(module), function)
    except ModuleNotFoundError as e:
        if e.name != module:
            raise
        raise SettingsError(f"the {what} reader ({module}) is not available yet") from None


def _first_tokens(path: Path) -> list[str]:
    """The whitespace-separated tokens of the first line that is not blank nor a ``#`` comment."""
    try:
        with _open_text(path) as f:
            for i, line in enumerate(f):
                tokens = line.split()
                if tokens and not tokens[0].startswith("#"):
                    return tokens
                if i > 1000:
                    break
    except (OSError, EOFError, gzip.BadGzipFile):
        return []
    return []


def _open_text(path: Path):
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rt", encoding="utf-8", errors="replace")
    return open(path, encoding="utf-8", errors="replace")
