"""Occupancy maps as ROS map_server reads them: ``NAME.pgm`` + ``NAME.yaml`` (and a ``NAME.png`` to look at).

The YAML holds ``image`` (relative to the YAML's folder), ``resolution`` [m/pixel], ``origin`` [x, y, yaw]
(the pose of the lower-left pixel's lower-left corner; yaw must be 0 here), ``negate``, ``occupied_thresh``,
``free_thresh`` and ``mode``. A pixel v (0..255) stands for the occupancy probability p = (255 - v) / 255
(negate 0) or v / 255 (negate 1); map_server's trinary mode calls p > occupied_thresh occupied and
p < free_thresh free. locmap writes each cell's own probability rounded to a pixel, so map_server sees the
same occupied and free cells, and reading the map back recovers p to 1/510. The image's first row is the
map's top (largest y).

Maps are plain arrays here: ``write_map`` takes any grid with ``probabilities()``, ``resolution`` and
``origin`` (``locmap.mapping.OccupancyGrid``), and ``read_map`` returns a ``MapFile``.
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import FormatError, InputError
from .pointcloud import write_atomic_bytes

__all__ = [
    "FREE_THRESH",
    "OCCUPIED_THRESH",
    "MapFile",
    "map_files",
    "png_bytes",
    "read_map",
    "read_pgm",
    "write_map",
]

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196
_MODES = ("trinary", "scale", "raw")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\Z")


@dataclass(frozen=True)
class MapFile:
    """A map read from disk: ``probabilities`` (ny, nx) with row 0 at the bottom (smallest y),
    ``resolution`` [m/cell], ``origin`` (x, y) [m] of cell [0, 0]'s lower-left corner, the thresholds and
    ``mode`` of its YAML, and the ``path`` of that YAML."""

    probabilities: np.ndarray
    resolution: float
    origin: np.ndarray
    occupied_thresh: float
    free_thresh: float
    mode: str
    path: str

    @property
    def log_odds(self) -> np.ndarray:
        """log(p / (1 - p)) per cell, p kept within (1/512, 1 - 1/512)."""
        p = np.clip(self.probabilities, 1.0 / 512, 1.0 - 1.0 / 512)
        return np.log(p) - np.log1p(-p)


def write_map(folder, grid, name: str = "map", *, occupied_thresh: float = OCCUPIED_THRESH,
              free_thresh: float = FREE_THRESH) -> list[Path]:  # fmt: skip
    """Write ``grid`` as ``folder/NAME.pgm``, ``NAME.yaml`` and ``NAME.png``, each atomically; their paths."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"folder: {folder} is not a folder")
    paths = []
    for file, data in map_files(grid, name, occupied_thresh=occupied_thresh, free_thresh=free_thresh).items():
        write_atomic_bytes(folder / file, data)
        paths.append(folder / file)
    return paths


def map_files(grid, name: str = "map", *, occupied_thresh: float = OCCUPIED_THRESH,
              free_thresh: float = FREE_THRESH) -> dict[str, bytes]:  # fmt: skip
    """The three files of ``write_map`` as name -> bytes (a pipeline's ``Result.files``)."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise InputError(f"name must be a plain file name, got {name!r}")
    if not 0.0 <= free_thresh < occupied_thresh <= 1.0:
        raise InputError(
            f"need 0 <= free_thresh < occupied_thresh <= 1, got {free_thresh}, {occupied_thresh}"
        )
    p = np.asarray(grid.probabilities(), dtype=float)
    pixels = np.round((1.0 - p[::-1]) * 255.0).astype(np.uint8)  # top row first
    ny, nx = pixels.shape
    x0, y0 = (float(v) for v in grid.origin)
    yaml = (
        f"image: {name}.pgm\nresolution: {float(grid.resolution)!r}\norigin: [{x0!r}, {y0!r}, 0.0]\n"
        f"negate: 0\noccupied_thresh: {occupied_thresh!r}\nfree_thresh: {free_thresh!r}\nmode: trinary\n"
    )
    return {
        f"{name}.pgm": f"P5\n# locmap occupancy map\n{nx} {ny}\n255\n".encode() + pixels.tobytes(),
        f"{name}.yaml": yaml.encode(),
        f"{name}.png": png_bytes(pixels),
    }


def png_bytes(pixels) -> bytes:
    """An 8-bit grayscale PNG of ``pixels`` (rows, cols) uint8, first row at the top."""
    pixels = np.asarray(pixels, dtype=np.uint8)
    rows, cols = pixels.shape

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    raw = np.column_stack([np.zeros(rows, dtype=np.uint8), pixels]).tobytes()  # filter type 0 per row
    header = struct.pack(">IIBBBBB", cols, rows, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )


def read_map(yaml_path) -> MapFile:
    """The map of a map_server YAML and its PGM; a FormatError naming the file and line on any fault."""
    path = Path(yaml_path)
    keys = _read_yaml(path)
    for key in ("image", "resolution", "origin"):
        if key not in keys:
            raise FormatError(path, None, f"missing key {key!r} (map_server needs image, resolution, origin)")
    resolution = _number(path, keys["resolution"], positive=True)
    origin = _origin(path, keys["origin"])
    negate = _number(path, keys.get("negate", (None, "0")))
    occ = _number(path, keys.get("occupied_thresh", (None, str(OCCUPIED_THRESH))))
    free = _number(path, keys.get("free_thresh", (None, str(FREE_THRESH))))
    if not 0.0 <= free < occ <= 1.0:
        line = keys.get("free_thresh", keys.get("occupied_thresh", (None, "")))[0]
        raise FormatError(path, line, f"need 0 <= free_thresh < occupied_thresh <= 1, got {free}, {occ}")
    mode = keys.get("mode", (None, "trinary"))
    if mode[1] not in _MODES:
        raise FormatError(path, mode[0], f"mode must be one of {_MODES}, got {mode[1]!r}")
    line, image = keys["image"]
    image_path = path.parent / image.strip("'\"")
    shade = read_pgm(image_path, referenced=(path, line))
    p = shade if negate else 1.0 - shade
    return MapFile(p[::-1].copy(), resolution, origin, occ, free, mode[1], str(path))


def read_pgm(path, referenced=None) -> np.ndarray:
    """The pixels (rows, cols) of a binary (P5) or ASCII (P2) 8-bit PGM as v / maxval in [0, 1], first row at
    the top."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        where, line = referenced if referenced else (path, None)
        raise FormatError(where, line, f"cannot read the image {path} ({e.strerror or e})") from None
    fields, body, line = _pgm_header(path, raw)
    magic, cols, rows, maxval = fields
    if maxval > 255:
        raise FormatError(path, line, f"only 8-bit PGM maps are read (maxval <= 255), got {maxval}")
    if magic == b"P5":
        data = np.frombuffer(raw[body:], dtype=np.uint8)
        if len(data) < rows * cols:
            raise FormatError(
                path, line, f"{rows} x {cols} pixels declared, {len(data)} bytes follow the header"
            )
        return data[: rows * cols].reshape(rows, cols) / maxval
    tokens = raw[body:].split()
    if len(tokens) < rows * cols or not all(t.isdigit() for t in tokens[: rows * cols]):
        raise FormatError(path, line, f"{rows} x {cols} integer pixels declared, the data does not hold them")
    pixels = np.array(tokens[: rows * cols], dtype=np.int64).reshape(rows, cols)
    if pixels.max(initial=0) > maxval:
        raise FormatError(path, line, f"a pixel exceeds maxval {maxval}")
    return pixels / maxval


def _pgm_header(path, raw: bytes):
    """(magic, cols, rows, maxval), the offset of the pixel data and the header's last line number."""
    if raw[:2] not in (b"P5", b"P2"):
        raise FormatError(path, 1, f"not a PGM image (magic P5 or P2), starts with {raw[:2]!r}")
    values, pos, line = [raw[:2]], 2, 1
    while len(values) < 4:
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            line += raw[pos : pos + 1] == b"\n"
            pos += 1
        if raw[pos : pos + 1] == b"#":
            end = raw.find(b"\n", pos)
            pos = len(raw) if end < 0 else end
            continue
        start = pos
        while pos < len(raw) and not raw[pos : pos + 1].isspace():
            pos += 1
        token = raw[start:pos]
        if not token.isdigit() or int(token) <= 0:
            what = ("width", "height", "maxval")[len(values) - 1]
            raise FormatError(path, line, f"PGM header: {what} must be a positive integer, got {token!r}")
        values.append(int(token))
    return tuple(values), pos + 1, line


def _read_yaml(path) -> dict[str, tuple[int, str]]:
    """The ``key: value`` lines of a flat YAML file as key -> (line number, value text)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(path, None, f"cannot read the file ({e})") from None
    keys = {}
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        key, sep, value = body.partition(":")
        if not sep or not re.fullmatch(r"[A-Za-z_]+", key.strip()) or not value.strip():
            raise FormatError(path, number, f"expected 'key: value', got {line.strip()!r}")
        keys[key.strip()] = (number, value.strip())
    return keys


def _number(path, entry, positive: bool = False) -> float:
    line, text = entry
    if not _NUMBER.match(text) or (positive and float(text) <= 0):
        raise FormatError(path, line, f"expected a {'positive ' if positive else ''}number, got {text!r}")
    return float(text)


def _origin(path, entry) -> np.ndarray:
    line, text = entry
    parts = [p.strip() for p in text.strip().removeprefix("[").removesuffix("]").split(",")]
    if not (
        text.startswith("[") and text.endswith("]") and len(parts) == 3 and all(map(_NUMBER.match, parts))
    ):
        raise FormatError(path, line, f"origin must be [x, y, yaw], got {text!r}")
    if float(parts[2]) != 0.0:
        raise FormatError(path, line, f"rotated maps (origin yaw {parts[2]}) are not supported")
    return np.array([float(parts[0]), float(parts[1])])
