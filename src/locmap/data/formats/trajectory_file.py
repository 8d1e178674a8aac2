"""Trajectory files of either format, recognized from their first data line: TUM (8 numbers) or KITTI (12)."""

from __future__ import annotations

from ...errors import FormatError, SettingsError
from ..trajectory import Trajectory
from .kitti import read_kitti
from .tum import read_tum

__all__ = ["FORMATS", "detect_format", "read_trajectory"]

FORMATS = {8: "tum", 12: "kitti"}  # numbers per line -> format
_NAMES = {"tum": "t tx ty tz qx qy qz qw", "kitti": "the 12 numbers of [R | t]"}


def detect_format(path) -> str:
    """``tum`` or ``kitti`` from the count of numbers on the file's first data line."""
    try:
        with open(path, encoding="utf-8") as f:
            for number, line in enumerate(f, start=1):
                parts = line.split()
                if parts and not parts[0].startswith("#"):
                    if len(parts) in FORMATS:
                        return FORMATS[len(parts)]
                    raise FormatError(
                        path,
                        number,
                        f"{len(parts)} numbers: neither TUM ({_NAMES['tum']}) nor KITTI (12 numbers)",
                    )
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(path, None, f"cannot read the file ({e})") from None
    raise FormatError(path, None, "no data lines: not a trajectory file")


def read_trajectory(path, fmt: str = "auto") -> Trajectory:
    """Read a TUM or KITTI file (``fmt`` auto: recognized); a file of the other format named explicitly is a
    SettingsError that says which ``--format`` it looks like. KITTI files are timed by frame index."""
    found = detect_format(path)
    if fmt not in ("auto", *FORMATS.values()):
        raise SettingsError(f"format must be auto, tum or kitti; got {fmt!r}")
    if fmt != "auto" and fmt != found:
        raise SettingsError(
            f"{path} looks like a {found.upper()} file, not {fmt.upper()}: use --format {found}"
        )
    return read_tum(path) if found == "tum" else read_kitti(path)
