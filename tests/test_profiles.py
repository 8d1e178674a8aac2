"""Platform profiles: shipped files valid and sourced, bound to real settings, laid between the neutral
defaults and the user's settings; one sensor, one noise; a user's file validated with file, line and key."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.recording import Recording
from locmap.errors import FormatError, SettingsError
from locmap.pipelines.profiles import (
    BINDINGS,
    KEYS,
    NEUTRAL,
    PROFILES,
    load_profile,
    profile_of,
    profile_settings,
    resolve_with_profile,
)
from locmap.pipelines.registry import get

SHIPPED = sorted(p.stem for p in PROFILES.glob("*.toml"))


def test_shipped_profiles_load_and_say_where_each_value_comes_from():
    assert {"mrclam", "plaza", "victoria_park"} <= set(SHIPPED)
    for name in SHIPPED:
        p = load_profile(name)
        assert p.name == name and p.description
        for key, v in p.values.items():
            assert key in KEYS and len(v.source) > 20, (name, key)
    # what was fitted with ground truth says so, and on which data
    lag = load_profile("mrclam").values["command.lag"]
    assert lag.value == 0.2 and "ground truth" in lag.source and "Dataset7 robots 1-5" in lag.source


def test_bindings_name_real_settings_and_keys():
    bound = set()
    for pipeline, table in BINDINGS.items():
        names = {s.name for s in get(pipeline).settings}
        for setting, binding in table.items():
            keys = [binding] if isinstance(binding, str) else list(binding[1:])
            assert set(keys) <= set(KEYS), (pipeline, setting)
            bound.update(keys)
            assert setting in names, (pipeline, setting)
    assert bound == set(KEYS)  # no key that no pipeline reads


def test_profile_between_neutral_defaults_and_user_settings():
    ekf = get("ekf-localization")
    mrclam = Recording("r", {}, metadata={"platform": "mrclam"})
    resolved, used = resolve_with_profile(ekf, {"range_std": 0.1}, profile_of(mrclam))
    assert resolved["lag"] == 0.2 and resolved["slowdown_prior"] == [0.8, 0.3]
    assert resolved["range_std"] == 0.1 and "range_std" not in used["settings"]
    assert "Dataset7" in used["settings"]["lag"]
    neutral, used = resolve_with_profile(ekf, {}, NEUTRAL)
    assert neutral["lag"] == 0.0 and neutral["slowdown_prior"][0] == 0.0 and used["settings"] == {}
    grid = resolve_with_profile(get("grid-localization"), {}, NEUTRAL)[0]
    assert grid["range_model"] == [1.0, 0.0] and grid["turn_scale"] == [1.0, 1.0] and grid["lag"] == 0.0
    assert profile_of(Recording("r", {}, metadata={"platform": "my-robot"})) is NEUTRAL
    assert profile_of(Recording("r", {})) is NEUTRAL


def test_one_camera_one_noise_in_localization_and_slam():
    p = load_profile("mrclam")
    loc = {k: v for k, (v, _) in profile_settings(get("ekf-localization"), p).items()}
    for name in ("ekf-slam", "graph-slam"):
        slam = {k: v for k, (v, _) in profile_settings(get(name), p).items()}
        white = [loc[k] for k in ("range_std", "range_error_std", "range_common_std")]
        assert slam["range_std"] == pytest.approx(math.sqrt(np.sum(np.square(white))))
        assert slam["bearing_std"] == pytest.approx(math.hypot(loc["bearing_std"], loc["bearing_bias_std"]))
    assert profile_settings(get("pf-localization"), p)["range_std"][0] == loc["range_std"]


def _write(tmp_path, text):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


def test_a_profile_file_is_validated_with_file_line_and_key(tmp_path):
    good = _write(tmp_path, 'name = "mine"\n[command]\nsource = "measured"\nlag = 0.05\n')
    p = load_profile(str(good))
    assert p.name == "mine" and p.values["command.lag"].value == 0.05
    cases = [
        ('[command]\nsource = "x"\nlagg = 0.1\n', r"robot\.toml:3: unknown key command\.lagg"),
        (
            '[command]\nsource = "x"\nlag = -1\n',
            r"robot\.toml:3: command\.lag: got -1, expected a number >= 0",
        ),
        ("[command]\nlag = 0.1\n", r"robot\.toml:2: command\.lag: say how it was obtained"),
        ('[command]\nlag = { value = 0.1, source = "" }\n', r"robot\.toml:2: command\.lag: say how"),
        ("[command\nlag = 0.1\n", r"robot\.toml:1: not valid TOML"),
        ("lag = 0.1\n", r"robot\.toml:1: lag: expected a \[section\] table"),
    ]
    for text, message in cases:
        with pytest.raises(FormatError, match=message):
            load_profile(str(_write(tmp_path, text)))
    with pytest.raises(SettingsError, match="no such profile or file"):
        load_profile("nonesuch")


def test_cli_profile_none_file_and_set(tmp_path, data, capsys):
    d7 = str(data / "mrclam" / "MRCLAM_Dataset7")
    own = _write(tmp_path, '[command]\nsource = "a guess"\nlag = 0.05\n')
    runs = {"default": [], "none": ["--profile", "none"], "file": ["--profile", str(own)]}
    runs["set"] = ["--set", "lag=0.3"]
    lags = {}
    for label, extra in runs.items():
        out = tmp_path / label
        args = [
            "run",
            "ekf-localization",
            "--dataset",
            d7,
            "--robot",
            "1",
            "--duration",
            "20",
            "--out",
            str(out),
        ]
        assert main([*args, "--no-report", "--json", "--set", "init=truth", *extra]) == 0
        metrics = json.loads((out / "metrics.json").read_text())
        lags[label] = (metrics["settings"]["lag"], metrics["platform_profile"]["name"])
    capsys.readouterr()
    assert lags == {
        "default": (0.2, "mrclam"),
        "none": (0.0, "none"),
        "file": (0.05, "robot"),
        "set": (0.3, "mrclam"),
    }


def test_the_readme_example_profile_loads(tmp_path):
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    (block,) = re.findall(r"```toml\n(.*?)```", readme, flags=re.S)
    p = load_profile(str(_write(tmp_path, block)))
    assert p.name == "myrobot" and p.values["command.lag"].value == 0.15
    assert p.values["command.turn_scale"].source == "measured on a turntable"
    assert p.values["range_bearing.bearing_std"].source == "manufacturer's data sheet"
