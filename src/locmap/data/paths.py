"""Where locmap looks for the shared datasets: an explicit directory, then ``LOCMAP_DATA``, then
``../shared/data`` beside the checkout (or beside the current directory), then the files ``locmap datasets
fetch`` downloaded (``fetched_dir``)."""

from __future__ import annotations

import os
from pathlib import Path

from .cache import cache_dir

__all__ = ["data_dir", "data_dirs", "fetched_dir"]


def data_dirs(explicit: str | os.PathLike | None = None) -> list[Path]:
    """The candidate data directories in search order (existing or not)."""
    out = []
    if explicit:
        out.append(Path(explicit))
    if os.environ.get("LOCMAP_DATA"):
        out.append(Path(os.environ["LOCMAP_DATA"]))
    checkout = Path(__file__).resolve().parents[3]
    out.append(checkout.parent / "shared" / "data")
    out.append(Path.cwd().parent / "shared" / "data")
    fetched = fetched_dir()
    if fetched is not None:
        out.append(fetched)
    seen, unique = set(), []
    for p in out:
        key = str(p.resolve()) if p.exists() else str(p)
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def fetched_dir() -> Path | None:
    """Where ``locmap datasets fetch`` stores datasets: ``data`` in the user cache folder
    (``locmap.data.cache.cache_dir``), laid out as the data directory; None when the cache is off."""
    folder = cache_dir()
    return None if folder is None else folder / "data"


def data_dir(explicit: str | os.PathLike | None = None) -> Path | None:
    """The first existing data directory, or None."""
    for p in data_dirs(explicit):
        if p.is_dir():
            return p
    return None
