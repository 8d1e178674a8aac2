"""Atomic outputs: a file or a whole folder appears complete or not at all, and never replaces what it
should not.

``write_text`` writes through a temporary file beside the target and a rename, with the permissions a plain
``open`` would give (0666 less the umask). ``output_folder`` stages a folder's contents in a temporary folder
beside it; only when the block completes do they take the folder's place. With ``force`` an existing folder is
replaced only if it is empty or holds ``marker`` (a folder locmap wrote: a run folder's metrics.json, a
recording folder's recording.json); anything else there, or a file of that name, is refused. The current
working directory (``--out .``) and mount points cannot be renamed, so there the old entries are moved aside
and the new ones moved in one by one, and put back if that fails.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import SettingsError

__all__ = ["output_folder", "write_text"]


def write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically; a failure leaves any previous file as it was.

    An OSError (a missing folder, no permission) is a SettingsError naming the path.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise SettingsError(f"{path}: cannot write the file ({e.strerror or e})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


@contextmanager
def output_folder(out, force: bool = False, marker: str | None = None) -> Iterator[Path]:
    """A temporary folder whose contents become ``out`` when the block completes (module docstring).

    A non-empty ``out`` is refused unless ``force`` and it holds ``marker`` (a glob pattern); on any error or
    interrupt the temporary folder is removed and ``out`` is left as it was.
    """
    out = Path(out).absolute()
    _check_replaceable(out, force, marker)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _swap(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _check_replaceable(out: Path, force: bool, marker: str | None) -> None:
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise SettingsError(f"{out} exists and is not a folder; choose another output folder")
    if not out.exists() or not any(out.iterdir()):
        return
    if not force:
        raise SettingsError(f"output folder {out} exists and is not empty; use --force to replace it")
    if marker is None or not any(out.glob(marker)):
        raise SettingsError(
            f"output folder {out} is not empty and was not written by locmap (no {marker or 'marker file'}); "
            "--force replaces only a previous output of this kind"
        )


def _swap(tmp: Path, out: Path) -> None:
    """Put the finished ``tmp`` in the place of ``out``: a rename where possible, else entry by entry."""
    if not out.exists():
        os.replace(tmp, out)
        return
    if not _is_cwd_or_mount(out):
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
        os.replace(out, old / out.name)
        os.replace(tmp, out)
        shutil.rmtree(old, ignore_errors=True)
        return
    aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".old", dir=out.parent))
    moved_old, moved_new = [], []
    try:
        for entry in list(out.iterdir()):
            os.replace(entry, aside / entry.name)
            moved_old.append(entry.name)
        for entry in list(tmp.iterdir()):
            os.replace(entry, out / entry.name)
            moved_new.append(entry.name)
    except BaseException:
        for name in moved_new:
            os.replace(out / name, tmp / name)
        for name in moved_old:
            os.replace(aside / name, out / name)
        shutil.rmtree(aside, ignore_errors=True)
        raise
    shutil.rmtree(aside, ignore_errors=True)
    os.rmdir(tmp)


def _is_cwd_or_mount(path: Path) -> bool:
    try:
        return os.path.samefile(path, os.getcwd()) or os.path.ismount(path)
    except OSError:
        return False


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
