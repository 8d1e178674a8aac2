"""A user cache of parsed recordings: a dataset's text files are parsed once, later loads read the result.

The folder is ``$LOCMAP_CACHE`` (``off`` turns the cache off), else ``$XDG_CACHE_HOME/locmap``, else
``~/.cache/locmap``. An entry is named by what was loaded (format, path, robot, run), the locmap, Python and
numpy versions and a hash of locmap's data-reading code, so editing a loader invalidates it. It stores the
size, mtime and SHA-1 of every source file as they were before parsing, and it is used while every file still
has its size and mtime, or else, for a file whose stat changed, its SHA-1 (a copied or touched file). In any
other case the dataset is parsed again, which also raises the parser's file:line errors; nothing is cached
for a dataset that does not parse.

Entries are pickles written atomically; a pickle can run code when read, so the folder must be the user's
own. An unreadable entry counts as missing, and a folder that cannot be written only costs the speed-up.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TypeVar

__all__ = ["cache_dir", "cached"]

T = TypeVar("T")
_MISSING = object()


def cached(key: Mapping[str, object], source: Path, load: Callable[[], T]) -> T:
    """``load()``, or the value a previous call with the same ``key`` stored, if ``source`` (a file or a
    folder, every file under it) is unchanged since then."""
    folder = cache_dir()
    if folder is None:
        return load()
    files = _files(Path(source))
    entry = folder / f"{_name(key)}.pickle"
    value = _read(entry, files)
    if value is not _MISSING:
        return value
    stamps = {name: _stamp(path) for name, path in files.items()}
    value = load()
    _write(entry, stamps, value)
    return value


def cache_dir() -> Path | None:
    """The cache folder (which may not exist yet), or None when ``LOCMAP_CACHE=off``."""
    configured = os.environ.get("LOCMAP_CACHE", "")
    if configured.lower() in ("off", "0", "false", "no"):
        return None
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "locmap"


def _files(source: Path) -> dict[str, Path]:
    if source.is_dir():
        return {p.relative_to(source).as_posix(): p for p in sorted(source.rglob("*")) if p.is_file()}
    return {source.name: source}


def _name(key: Mapping[str, object]) -> str:
    from .. import __version__

    numpy = sys.modules.get("numpy")
    code = hashlib.sha1()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        code.update(path.read_bytes())
    parts = [dict(key), __version__, sys.version, getattr(numpy, "__version__", ""), code.hexdigest()]
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _stamp(path: Path) -> tuple[int, int, str]:
    st = path.stat()
    return st.st_size, st.st_mtime_ns, _sha1(path)


def _sha1(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha1").hexdigest()


def _read(entry: Path, files: dict[str, Path]):
    try:
        with open(entry, "rb") as f:
            stamps = pickle.load(f)
            if not _unchanged(stamps, files):
                return _MISSING
            return pickle.load(f)
    except Exception:  # a missing, truncated or foreign entry: parse again
        return _MISSING


def _unchanged(stamps: dict[str, tuple[int, int, str]], files: dict[str, Path]) -> bool:
    if set(stamps) != set(files):
        return False
    for name, path in files.items():
        size, mtime, sha1 = stamps[name]
        st = path.stat()
        if st.st_size != size or (st.st_mtime_ns != mtime and _sha1(path) != sha1):
            return False
    return True


def _write(entry: Path, stamps: dict, value) -> None:
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=entry.parent, prefix=f".{entry.name}.", suffix=".tmp")
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(stamps, f, protocol=pickle.HIGHEST_PROTOCOL)
            pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, entry)
    except Exception:  # a full disk or an unpicklable value: no entry, no harm
        return
    finally:
        Path(tmp).unlink(missing_ok=True)
