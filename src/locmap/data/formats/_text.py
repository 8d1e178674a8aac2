"""Whitespace-separated numeric text files: reading with file:line errors, and atomic writing."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from ...errors import FormatError


def read_rows(path, ncols: int, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``ncols`` finite numbers ``(M, ncols)`` and their 1-based line numbers ``(M,)``.

    Blank lines and lines starting with ``#`` are skipped. ``layout`` names the columns for error messages.
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(path, None, f"cannot read the file ({e})") from None
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) != ncols:
            raise FormatError(path, number, f"expected {ncols} numbers ({layout}), got {len(parts)}")
        rows.append(parts)
        lines.append(number)
    if not rows:
        raise FormatError(path, None, f"no data lines; expected lines of {ncols} numbers ({layout})")
    try:
        values = np.array(rows, dtype=float)
    except ValueError:
        values = np.array(
            [_parse(path, number, parts, layout) for number, parts in zip(lines, rows, strict=True)]
        )
    lines = np.asarray(lines)
    finite = np.all(np.isfinite(values), axis=1)
    if not np.all(finite):
        raise FormatError(
            path, int(lines[~finite][0]), f"non-finite value; expected {ncols} numbers ({layout})"
        )
    return values, lines


def write_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and ``os.replace``.

    A failure leaves any previous file at ``path`` as it was.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise FormatError(path, None, f"cannot write the file ({e})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def format_rows(values: np.ndarray) -> str:
    """Rows of numbers as text lines, each number in the shortest form that reads back exactly."""
    return "".join(" ".join(map(repr, row)) + "\n" for row in np.asarray(values, dtype=float).tolist())


def _parse(path, number: int, parts: list[str], layout: str) -> list[float]:
    try:
        return [float(p) for p in parts]
    except ValueError:
        bad = next(p for p in parts if not _is_float(p))
        raise FormatError(path, number, f"expected numbers ({layout}), got {bad!r}") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
