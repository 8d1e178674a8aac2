"""The user cache of parsed recordings: hits while the files are unchanged, misses when they change, errors
still name the file and line, and the cached Recording equals a fresh parse."""

from __future__ import annotations

import os

import numpy as np
import pytest

from locmap.data import cache
from locmap.data.datasets import load_recording
from locmap.errors import FormatError

HEADER = "# a\n# b\n# c\n# d\n"


@pytest.fixture(autouse=True)
def cache_folder(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("LOCMAP_CACHE", str(folder))
    return folder


class Counter:
    def __init__(self):
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return {"calls": self.calls}


def source(tmp_path, text="1 2 3\n"):
    folder = tmp_path / "dataset"
    folder.mkdir(exist_ok=True)
    (folder / "a.txt").write_text(text)
    return folder


def test_a_second_load_reads_the_cache_until_a_file_changes(tmp_path):
    folder, load = source(tmp_path), Counter()
    assert cache.cached({"k": 1}, folder, load) == {"calls": 1}
    assert cache.cached({"k": 1}, folder, load) == {"calls": 1}
    assert cache.cached({"k": 2}, folder, load) == {"calls": 2}  # another key, another entry
    st = (folder / "a.txt").stat()
    os.utime(folder / "a.txt", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # touched, same bytes
    assert cache.cached({"k": 1}, folder, load) == {"calls": 1}
    (folder / "a.txt").write_text("1 2 4\n")  # same size, other bytes
    assert cache.cached({"k": 1}, folder, load) == {"calls": 3}
    (folder / "b.txt").write_text("")  # a new file
    assert cache.cached({"k": 1}, folder, load) == {"calls": 4}
    assert cache.cached({"k": 1}, folder, load) == {"calls": 4}


def test_off_corrupt_entries_and_failed_loads(tmp_path, cache_folder, monkeypatch):
    folder, load = source(tmp_path), Counter()
    cache.cached({}, folder, load)
    (entry,) = cache_folder.iterdir()
    entry.write_bytes(entry.read_bytes()[:-5])  # truncated: parsed again and replaced
    assert cache.cached({}, folder, load) == {"calls": 2}
    assert cache.cached({}, folder, load) == {"calls": 2}

    def fail():
        raise FormatError(folder / "a.txt", 3, "bad")

    with pytest.raises(FormatError, match=r"a\.txt:3: bad"):
        cache.cached({"other": 1}, folder, fail)
    assert len(list(cache_folder.iterdir())) == 1
    monkeypatch.setenv("LOCMAP_CACHE", "off")
    assert cache.cache_dir() is None
    assert cache.cached({}, folder, load) == {"calls": 3}


def test_cache_folder_follows_xdg(tmp_path, monkeypatch):
    monkeypatch.delenv("LOCMAP_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / "locmap"


def tiny_mrclam(folder, measurement):
    folder.mkdir()
    (folder / "Barcodes.dat").write_text(HEADER + "1 5\n6 63\n")
    (folder / "Landmark_Groundtruth.dat").write_text(HEADER + "6 1.0 2.0 0.1 0.2\n")
    (folder / "Robot1_Odometry.dat").write_text(HEADER + "0.5 0.1 0.0\n1.5 0.2 0.1\n")
    (folder / "Robot1_Measurement.dat").write_text(HEADER + measurement)
    (folder / "Robot1_Groundtruth.dat").write_text(HEADER + "0.5 0 0 0\n1.0 0.1 0 0.05\n")
    return folder


def test_cached_recording_equals_a_fresh_parse_and_errors_keep_file_and_line(tmp_path, cache_folder):
    folder = tiny_mrclam(tmp_path / "MRCLAM_DatasetX", "1.0 5 1.0 0.1\n2.0 63 2.0 0.2\n")
    fresh = load_recording(folder, robot=1)
    first = load_recording(folder, robot=1, cache=True)
    again = load_recording(folder, robot=1, cache=True)
    assert len(list(cache_folder.iterdir())) == 1
    for rec in (first, again):
        assert rec.name == fresh.name and rec.metadata == fresh.metadata
        for name, stream in fresh.streams.items():
            np.testing.assert_array_equal(rec[name].t, stream.t)
            for field in stream.fields:
                np.testing.assert_array_equal(rec[name][field], stream[field])
        np.testing.assert_array_equal(rec.groundtruth.planar, fresh.groundtruth.planar)
    (folder / "Robot1_Measurement.dat").write_text(HEADER + "1.0 5 1.0 0.1\n2.0 63 oops 0.2\n")
    for _ in range(2):
        with pytest.raises(FormatError, match=r"Robot1_Measurement\.dat:6: expected a number"):
            load_recording(folder, robot=1, cache=True)
