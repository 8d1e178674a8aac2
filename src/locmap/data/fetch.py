"""``locmap datasets fetch``: the shared datasets downloaded with pooch to a user cache, checked by SHA-256.

The registry is ``sources.toml`` beside this module. Each ``Source`` (one per folder of the data directory)
names the dataset's ``home`` (where it is published and described), its licence, and each file as we use it:
its path in the data directory, its SHA-256 (computed from the shared copy) and, where the file is published
byte for byte under a URL of its own, that ``origin`` URL (unverified from here: these machines reach no
other hosts; a wrong one fails its checksum).
Files go to ``locmap.data.paths.fetched_dir()`` (``data`` in the user cache folder, searched for datasets
after the data directories), never to ``LOCMAP_DATA``; a
download whose checksum differs is refused with an error naming the file and leaves nothing behind (pooch
writes to a temporary file and renames it only after the check). A ``mirror`` (``--mirror URL`` or
``LOCMAP_MIRROR``) serves every file at MIRROR/PATH, PATH its path in the data directory.
"""

from __future__ import annotations

import os
import sys
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from ..errors import InputError, SettingsError
from .datasets import DATASETS
from .paths import fetched_dir

__all__ = ["SOURCES", "Source", "fetch", "sources_of"]


@dataclass(frozen=True)
class Source:
    """A folder of datasets: ``home`` page, ``licence`` and ``files`` (path, sha256, origin URL or None)."""

    home: str
    licence: str
    files: tuple[tuple[str, str, str | None], ...]


def sources_of(name: str) -> list[str]:
    """The ``SOURCES`` keys ``name`` means: ``all``, a source folder, or a registered dataset's folder."""
    if name == "all":
        return list(SOURCES)
    if name in SOURCES:
        return [name]
    if name in DATASETS:
        return [DATASETS[name].path.split("/")[0]]
    valid = ", ".join(["all", *SOURCES, *(n for n in DATASETS if DATASETS[n].path.split("/")[0] in SOURCES)])
    raise SettingsError(f"unknown dataset {name!r} to fetch; valid: {valid}")


def fetch(
    name: str, mirror: str | None = None, cache: Path | None = None, progress: bool = False
) -> list[Path]:
    """Download the files of ``name`` (``sources_of``) into ``cache`` (default ``fetched_dir()``), each
    checked against its SHA-256 (files there with the right checksum stay); the paths, in registry order."""
    try:
        import pooch
    except ImportError:
        raise SettingsError('locmap datasets fetch needs pooch: pip install "locmap[fetch]"') from None
    mirror = mirror if mirror is not None else os.environ.get("LOCMAP_MIRROR")
    root = Path(cache) if cache is not None else fetched_dir()
    if root is None:
        raise SettingsError("LOCMAP_CACHE=off leaves no folder to fetch into: give one (--cache DIR)")
    wanted = [(f, s) for s in sources_of(name) for f in SOURCES[s].files]
    missing = [path for (path, _, origin), _ in wanted if origin is None and not mirror]
    if missing:
        homes = sorted({SOURCES[s].home for (p, _, o), s in wanted if o is None})
        raise SettingsError(
            f"{len(missing)} file(s) of {name!r} (first {missing[0]}) have no download of their own: give a "
            f"mirror (--mirror URL or LOCMAP_MIRROR) or get them from {', '.join(homes)}"
        )
    paths = []
    for (path, sha256, origin), _ in wanted:
        url = f"{mirror.rstrip('/')}/{path}" if mirror else origin
        target = root / path
        try:
            pooch.retrieve(
                url,
                known_hash=f"sha256:{sha256}",
                fname=target.name,
                path=target.parent,
                progressbar=progress and sys.stderr.isatty(),
            )
        except ValueError as e:
            if "hash" in str(e).lower():
                raise InputError(
                    f"{url}: SHA-256 differs from the registry's for {path}; file refused"
                ) from None
            raise
        except OSError as e:  # requests' errors derive from OSError: no server, 404, refused
            raise InputError(f"{url}: download of {path} failed: {e}") from None
        paths.append(target)
    return paths


def _sources() -> dict[str, Source]:
    table = tomllib.loads(files(__package__).joinpath("sources.toml").read_text(encoding="utf-8"))
    return {
        name: Source(entry["home"], entry["licence"], tuple((*f, None)[:3] for f in entry["files"]))
        for name, entry in table.items()
    }


SOURCES: dict[str, Source] = _sources()
