"""Atomic outputs: --force replaces only locmap's own folders, `--out .` works, files get normal modes."""

from __future__ import annotations

import os
import stat

import pytest

from locmap.atomic import output_folder, write_text
from locmap.errors import SettingsError


def _fill(tmp, name="metrics.json"):
    (tmp / name).write_text("{}")


def test_force_refuses_a_folder_locmap_did_not_write(tmp_path):
    mine = tmp_path / "mywork"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    with pytest.raises(SettingsError, match="not written by locmap"):
        with output_folder(mine, force=True, marker="metrics.json") as tmp:
            _fill(tmp)
    assert (mine / "notes.txt").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mywork"]  # no temporary folder left


def test_a_file_is_never_replaced_by_a_folder(tmp_path):
    target = tmp_path / "afile.txt"
    target.write_text("keep")
    with pytest.raises(SettingsError, match="not a folder"):
        with output_folder(target, force=True, marker="metrics.json") as tmp:
            _fill(tmp)
    assert target.read_text() == "keep"


def test_force_replaces_a_previous_run_and_a_failure_keeps_it(tmp_path):
    run = tmp_path / "run"
    with output_folder(run) as tmp:
        _fill(tmp)
        (tmp / "old.txt").write_text("1")
    with pytest.raises(RuntimeError):
        with output_folder(run, force=True, marker="metrics.json") as tmp:
            _fill(tmp)
            raise RuntimeError("interrupted")
    assert (run / "old.txt").is_file()
    with output_folder(run, force=True, marker="metrics.json") as tmp:
        _fill(tmp)
    assert not (run / "old.txt").exists() and (run / "metrics.json").is_file()


def test_the_current_folder_can_be_the_output(tmp_path, monkeypatch):
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    with output_folder(".") as tmp:
        _fill(tmp)
    assert (here / "metrics.json").is_file()
    with output_folder(".", force=True, marker="metrics.json") as tmp:
        _fill(tmp, "report.html")
    assert sorted(p.name for p in here.iterdir()) == ["report.html"]
    assert os.path.samefile(os.getcwd(), here)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]


def test_written_files_have_the_modes_of_a_plain_open(tmp_path):
    path = tmp_path / "a.txt"
    write_text(path, "x")
    plain = tmp_path / "b.txt"
    plain.write_text("x")
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    with pytest.raises(SettingsError, match="cannot write"):
        write_text(tmp_path / "no" / "such" / "c.txt", "x")
