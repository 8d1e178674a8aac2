"""locmap datasets fetch: every shared file restored byte for byte from a mirror on 127.0.0.1, a corrupted
file refused without leaving anything behind."""

from __future__ import annotations

import functools
import hashlib
import http.server
import shutil
import threading

import pytest

from locmap.cli import main
from locmap.data import datasets, paths
from locmap.data.datasets import DATASETS
from locmap.data.fetch import SOURCES, fetch, sources_of
from locmap.errors import InputError, SettingsError


@pytest.fixture
def mirror(tmp_path):
    """A quiet HTTP server on 127.0.0.1 serving ``tmp_path / "www"``; yields (folder, base URL)."""
    root = tmp_path / "www"
    root.mkdir()

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=root))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield root, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


def test_registry_hashes_are_the_shared_files(data):
    registered = {path for s in SOURCES.values() for path, _, _ in s.files}
    shared = {str(p.relative_to(data)) for p in data.rglob("*") if p.is_file() and p.name != "README.md"}
    assert registered == shared
    for s in SOURCES.values():
        for path, sha256, _ in s.files[:1]:  # one per source here; the fetch test checks them all
            assert hashlib.sha256((data / path).read_bytes()).hexdigest() == sha256


def test_fetch_all_restores_every_file(data, mirror, tmp_path, monkeypatch):
    root, url = mirror
    shutil.copytree(data, root, dirs_exist_ok=True)
    cache = tmp_path / "cache"
    monkeypatch.setenv("LOCMAP_CACHE", str(cache))
    assert main(["datasets", "fetch", "all", "--mirror", url]) == 0
    for s in SOURCES.values():
        for path, _, _ in s.files:
            assert (cache / "data" / path).read_bytes() == (data / path).read_bytes(), path
    # a second fetch keeps the files (pooch checks the hash and downloads nothing): an empty mirror suffices
    shutil.rmtree(root)
    root.mkdir()
    assert fetch("plaza1", mirror=url) == [cache / "data" / p for p, _, _ in SOURCES["plaza"].files]
    # and the datasets are found there once no data directory holds them
    monkeypatch.delenv("LOCMAP_DATA", raising=False)
    assert paths.data_dirs()[-1] == cache / "data"
    elsewhere = lambda explicit=None: [d for d in paths.data_dirs(explicit) if "shared" not in str(d)]
    monkeypatch.setattr(datasets, "data_dirs", elsewhere)
    assert datasets.resolve("plaza1") == cache / "data" / "plaza"


def test_corrupted_file_refused(data, mirror, tmp_path, capsys):
    root, url = mirror
    shutil.copytree(data / "plaza", root / "plaza")
    bad = root / "plaza" / "Plaza1_TD.txt"
    bad.write_bytes(bad.read_bytes()[:-1] + b"9")
    cache = tmp_path / "cache"
    with pytest.raises(InputError, match="Plaza1_TD.txt"):
        fetch("plaza", mirror=url, cache=cache)
    assert not (cache / "plaza" / "Plaza1_TD.txt").exists()
    assert not [p for p in (cache / "plaza").iterdir() if "TD" in p.name]
    assert main(["datasets", "fetch", "plaza1", "--mirror", url, "--cache", str(cache)]) == 2
    assert "Plaza1_TD.txt" in capsys.readouterr().err


def test_names_and_missing_origin(tmp_path, monkeypatch):
    monkeypatch.delenv("LOCMAP_MIRROR", raising=False)
    assert sources_of("mrclam7") == ["mrclam"] and sources_of("all") == list(SOURCES)
    assert all(sources_of(n) for n, d in DATASETS.items() if d.path.split("/")[0] in SOURCES)
    with pytest.raises(SettingsError, match="unknown dataset 'nope'"):
        sources_of("nope")
    with pytest.raises(SettingsError, match="asrl.utias.utoronto.ca"):
        fetch("mrclam7", cache=tmp_path)
    with pytest.raises(InputError, match="download of"):
        fetch("plaza", mirror="http://127.0.0.1:9/", cache=tmp_path)
