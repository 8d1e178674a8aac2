"""Text files: reading lines and numbers with file:line errors (every text reader and loader of locmap uses
these), and formatting numbers to read back exactly. Files are written through ``locmap.atomic.write_text``.

Every number read through here is checked finite: a NaN or an infinity in a file is a FormatError naming the
file and the line (``read_rows``, ``floats``).
"""

from __future__ import annotations

import gzip
import re
import zlib
from pathlib import Path

import numpy as np

from ...errors import FormatError

_TAG = re.compile(r"[A-Za-z_][A-Za-z0-9_:]*\Z")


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


def format_rows(values: np.ndarray) -> str:
    """Rows of numbers as text lines, each number in the shortest form that reads back exactly."""
    return "".join(" ".join(map(repr, row)) + "\n" for row in np.asarray(values, dtype=float).tolist())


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


def _parse(path, number: int, parts: list[str], layout: str) -> list[float]:
    try:
        return [float(p) for p in parts]
    except ValueError:
        bad = next(p for p in parts if not is_float(p))
        raise FormatError(path, number, f"expected numbers ({layout}), got {bad!r}") from None


def is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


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
