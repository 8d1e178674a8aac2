"""Progress on stderr covers loading, the run and the report: shown on a terminal, silent with --quiet,
--json or when stderr is not a terminal (a pipe, a log file)."""

from __future__ import annotations

import io
import sys

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.disk import write_recording
from locmap.data.recording import Recording, Stream
from locmap.data.trajectory import Trajectory


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    t = np.linspace(0.0, 20.0, 201)
    truth = Trajectory.from_planar(t, np.column_stack([t * 0.5, np.zeros_like(t), np.zeros_like(t)]))
    rec = Recording(
        "line",
        {"velocity": Stream(t, {"v": np.full_like(t, 0.5), "omega": np.zeros_like(t)})},
        groundtruth=truth,
    )
    return write_recording(rec, tmp_path_factory.mktemp("rec") / "line")


def _run(folder, out, extra, stderr, monkeypatch, capsys):
    monkeypatch.setattr(sys, "stderr", stderr)
    assert main(["run", "dead-reckoning", "--dataset", str(folder), "--out", str(out), *extra]) == 0
    return stderr.getvalue() if isinstance(stderr, io.StringIO) else ""


def test_a_terminal_sees_loading_running_and_report_writing(folder, tmp_path, monkeypatch, capsys):
    shown = _run(folder, tmp_path / "a", [], _Terminal(), monkeypatch, capsys)
    lines = [line.split("\x1b[K")[-1] for line in shown.replace("\r", "\n").splitlines() if line.strip()]
    finished = [line for line in lines if line.endswith(" s")]
    assert [line.rsplit(":", 1)[0] for line in finished] == [
        "loading " + str(folder),
        "running dead-reckoning",
        "writing the report",
    ]
    assert all(float(line.rsplit(":", 1)[1][:-2]) >= 0.0 for line in finished)
    assert (tmp_path / "a" / "report.html").is_file()


@pytest.mark.parametrize("extra", [["--quiet"], ["-q"], ["--json"]])
def test_quiet_or_json_shows_no_progress(folder, tmp_path, monkeypatch, capsys, extra):
    assert _run(folder, tmp_path / "b", extra, _Terminal(), monkeypatch, capsys) == ""


def test_no_progress_when_stderr_is_not_a_terminal(folder, tmp_path, monkeypatch, capsys):
    assert _run(folder, tmp_path / "c", ["--no-report"], io.StringIO(), monkeypatch, capsys) == ""
