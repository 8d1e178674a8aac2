"""The odometry walk: held commands integrate over the time they hold; increments step once each."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.recording import Recording, Stream
from locmap.errors import SettingsError
from locmap.pipelines.odometry import odometry_stream, walk


def test_held_commands_hold_until_the_next_and_inputs_come_first():
    vel = Stream(np.array([0.0, 1.0, 3.0]), {"v": np.array([1.0, 2.0, 0.5]), "omega": np.zeros(3)})
    obs = Stream(
        np.array([0.5, 1.0, 4.0]), {"id": np.array([6, 7, 8]), "range": np.ones(3), "bearing": np.zeros(3)}
    )
    rec = Recording("r", {"velocity": vel, "landmarks": obs})
    steps = list(walk(rec, "velocity", ("landmarks",)))
    kinds = [("m" if s.u is not None else s.stream, s.t) for s in steps]
    assert kinds == [
        ("m", 0.5),
        ("landmarks", 0.5),
        ("m", 1.0),
        ("landmarks", 1.0),
        ("m", 3.0),
        ("m", 4.0),
        ("landmarks", 4.0),
    ]
    travelled = sum(s.u[0] * s.dt for s in steps if s.u is not None)
    assert travelled == pytest.approx(1.0 * 1.0 + 2.0 * 2.0 + 0.5 * 1.0)  # the integral of v over [0, 4]


def test_ticks_become_differences_and_increments_pass_through():
    ticks = Stream(
        np.array([0.0, 0.1, 0.2]), {"left": np.array([10.0, 14.0, 20.0]), "right": np.array([5.0, 5, 9])}
    )
    steps = list(walk(Recording("r", {"ticks": ticks}), "ticks"))
    assert [list(s.u) for s in steps] == [[4.0, 0.0], [6.0, 4.0]]
    inc = Stream(np.array([0.0, 1.0]), {"distance": np.array([0.1, 0.2]), "dtheta": np.array([0.0, 0.01])})
    steps = list(walk(Recording("r", {"increments": inc}), "increments"))
    assert [list(s.u) for s in steps] == [[0.1, 0.0], [0.2, 0.01]]


def test_missing_odometry_is_a_settings_error():
    with pytest.raises(SettingsError, match="no odometry stream"):
        odometry_stream(Recording("r", {}))
