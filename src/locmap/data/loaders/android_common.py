"""What the two Android GNSS loaders share: pairing a log with its ground truth, reading a CSV table, and the
ground truth as an ENU trajectory."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ...errors import FormatError
from ...geometry.wgs84 import ecef_to_enu, geodetic_to_ecef
from ..trajectory import Trajectory
from ._choice import choose

__all__ = ["chosen_log", "paired_names", "read_table", "truth_in_enu"]


def paired_names(folder, suffix: str, truth_suffix: str) -> list[str]:
    """The names N of the files ``N + suffix`` in ``folder`` that have their ``N + truth_suffix`` beside."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    names = sorted(p.name[: -len(suffix)] for p in folder.glob(f"*{suffix}"))
    return [n for n in names if (folder / f"{n}{truth_suffix}").is_file()]


def chosen_log(
    folder, name: str | None, suffix: str, truth_suffix: str, placeholder: str
) -> tuple[Path, str]:
    """``folder`` as a Path and the log ``name`` among its ``paired_names`` (the only one when None);
    SettingsError naming the files it looks for (``placeholder`` for the name) when there is none."""
    folder = Path(folder)
    empty = f"no {placeholder}{suffix} with its {placeholder}{truth_suffix}"
    return folder, choose(folder, paired_names(folder, suffix, truth_suffix), name, "log", empty)


def read_table(path: Path, required) -> tuple[list[str], dict[str, int], list[tuple[int, list[str]]]]:
    """A CSV file's header, its column indices by (stripped) name, and its non-blank rows with their line
    numbers; FormatError when the file is empty, not text, lacks a ``required`` column or has no rows."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                raise FormatError(path, 1, "empty file: expected a header line")
            index = {h.strip(): i for i, h in enumerate(header)}
            missing = [c for c in required if c not in index]
            if missing:
                raise FormatError(path, 1, f"header lacks column(s) {', '.join(missing)}")
            rows = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    except UnicodeDecodeError:
        raise FormatError(path, None, "not a text file") from None
    if not rows:
        raise FormatError(path, None, "no data rows")
    return header, index, rows


def truth_in_enu(t, lat, lon, h) -> tuple[Trajectory, tuple[float, float, float]]:
    """Geodetic ground truth (``lat``, ``lon`` [rad], ``h`` [m] at ``t`` [s]) as a Trajectory in the local ENU
    frame at its first point, identity orientations, and that origin (lat, lon, h)."""
    origin = (float(lat[0]), float(lon[0]), float(h[0]))
    enu = ecef_to_enu(geodetic_to_ecef(lat, lon, h), *origin)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(enu), 1))
    return Trajectory(t, enu, quat), origin
