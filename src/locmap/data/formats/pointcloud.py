"""The plain container that the PCD and PLY readers return, and atomic writing of a file's bytes."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import FormatError, InputError

__all__ = [
    "PointCloud",
    "ascii_rows",
    "check_cloud",
    "data_lines",
    "header_lines",
    "read_bytes",
    "write_atomic_bytes",
]


@dataclass(frozen=True)
class PointCloud:
    """Points ``xyz`` ``(N, 3)`` [m] (float64, NaN where a file marks a point invalid) and every other
    per-point field of the file by its name, each ``(N,)`` or ``(N, count)`` in the file's own type."""

    xyz: np.ndarray
    fields: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return self.xyz.shape[0]

    def normals(self) -> np.ndarray | None:
        """The ``(N, 3)`` normals when the file has them (PCD ``normal_x..z``, PLY ``nx..nz``), else None."""
        for names in (("normal_x", "normal_y", "normal_z"), ("nx", "ny", "nz")):
            if all(n in self.fields for n in names):
                return np.column_stack([self.fields[n] for n in names]).astype(float)
        return None

    def finite(self) -> PointCloud:
        """The points whose x, y and z are all finite (organized scans mark missing returns by NaN)."""
        keep = np.all(np.isfinite(self.xyz), axis=1)
        return PointCloud(self.xyz[keep], {k: v[keep] for k, v in self.fields.items()})


def check_cloud(points, fields) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``points`` as ``(N, 3)`` floats and ``fields`` as per-point arrays of N rows; InputError naming the
    argument otherwise. Used by the writers."""
    xyz = np.asarray(points)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or not np.issubdtype(xyz.dtype, np.number):
        raise InputError(f"points must be a numeric (N, 3) array, got shape {xyz.shape}")
    if xyz.dtype != np.float32:
        xyz = xyz.astype(np.float64)
    out = {}
    for name, value in (fields or {}).items():
        v = np.asarray(value)
        if not name or any(c.isspace() for c in name) or name in ("x", "y", "z"):
            raise InputError(f"fields: invalid field name {name!r}")
        if v.ndim not in (1, 2) or v.shape[0] != len(xyz) or not np.issubdtype(v.dtype, np.number):
            raise InputError(f"fields[{name!r}] must be numeric with {len(xyz)} rows, got shape {v.shape}")
        out[name] = v
    return xyz, out


def write_atomic_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory and ``os.replace``.

    A failure leaves any previous file at ``path`` as it was.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise FormatError(path, None, f"cannot write the file ({e})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def read_bytes(path) -> bytes:
    """The file's bytes; FormatError naming the file when it cannot be read."""
    try:
        return Path(path).read_bytes()
    except OSError as e:
        raise FormatError(path, None, f"cannot read the file ({e})") from None


def data_lines(raw: bytes, offset: int, first_line: int) -> tuple[list[bytes], list[int]]:
    """The non-blank text lines of ``raw`` from byte ``offset`` and their 1-based file line numbers, the
    first being ``first_line``."""
    pairs = [(ln, first_line + i) for i, ln in enumerate(raw[offset:].splitlines()) if ln.strip()]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def ascii_rows(path, lines: list[bytes], numbers: list[int], width: int, what: str) -> np.ndarray:
    """Whitespace-separated rows of ``width`` numbers ``(len(lines), width)`` as float64.

    ``numbers`` are the lines' 1-based file line numbers; a row of the wrong length or with a token that is
    not a number raises FormatError naming its line and ``what`` the row holds. "nan" reads as NaN.
    """
    rows = [ln.split() for ln in lines]
    for i, parts in enumerate(rows):
        if len(parts) != width:
            raise FormatError(path, numbers[i], f"expected {width} numbers ({what}), got {len(parts)}")
    try:
        return np.array(rows, dtype=float).reshape(len(rows), width)
    except ValueError:
        for i, parts in enumerate(rows):
            for p in parts:
                try:
                    float(p)
                except ValueError:
                    raise FormatError(
                        path, numbers[i], f"{p.decode(errors='replace')!r} is not a number ({what})"
                    ) from None
        raise


def header_lines(path, raw: bytes, until: str):
    """Yield (line number, stripped text, byte offset after the line) of the ASCII header lines of ``raw``;
    the caller stops at its last header line. A FormatError names the file and line where the header is not
    ASCII, or where the bytes end before ``until`` (what ends the header)."""
    pos, number = 0, 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise FormatError(path, number or None, f"the header ends before {until}")
        number += 1
        try:
            text = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise FormatError(path, number, "the header is not ASCII text") from None
        pos = end + 1
        yield number, text, pos
