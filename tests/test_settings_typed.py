"""Typed pipeline settings: every value outside a setting's declared type, bounds or choices is refused by
``locmap run`` with exit status 2 and one line naming the setting, before any data is read.

The bad values are generated from each setting's declaration (``locmap.pipelines.kinds``): just past each
bound, NaN, the wrong JSON type, a choice not offered, a vector of the wrong length or with an element out
of bounds. Values on the allowed side of each bound are accepted, so the checks are not merely strict.
"""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import pytest

import locmap.data.datasets as datasets
from locmap.cli import main
from locmap.errors import SettingsError
from locmap.pipelines import kinds
from locmap.pipelines.defaults import SLAM, SLAM_BY_STREAM
from locmap.pipelines.registry import PIPELINES

NAN = float("nan")


def _bounds(kind) -> dict:
    return {k: getattr(kind, k) for k in ("gt", "ge", "lt", "le") if getattr(kind, k, None) is not None}


def _past_bounds(kind) -> list:
    """Numbers just outside each declared bound."""
    b = _bounds(kind)
    out = []
    if "gt" in b:
        out.append(b["gt"])
    if "ge" in b:
        out.append(b["ge"] - (1 if isinstance(kind, kinds.Integer) else 1e-9))
    if "lt" in b:
        out.append(b["lt"])
    if "le" in b:
        out.append(b["le"] + (1 if isinstance(kind, kinds.Integer) else 1e-9))
    return out


def _inside(kind) -> list:
    """Numbers on the allowed side of each bound (the bound itself where it is inclusive)."""
    b = _bounds(kind)
    out = [b[k] for k in ("ge", "le") if k in b]
    out += [b["gt"] + 1e-9] if "gt" in b else []
    out += [b["lt"] - 1e-9] if "lt" in b else []
    return out or [0.5]


def _allows(b: dict, x: float) -> bool:
    """Whether ``x`` obeys the bounds ``b`` (keys gt, ge, lt, le, as declared and as listed in JSON)."""
    return (
        x > b.get("gt", -math.inf)
        and x >= b.get("ge", -math.inf)
        and x < b.get("lt", math.inf)
        and x <= b.get("le", math.inf)
    )


def _lengths(kind: kinds.Vector) -> tuple[int, ...]:
    return (kind.length,) if isinstance(kind.length, int) else tuple(kind.length)


def bad_values(kind) -> list:
    """Values ``kind`` must refuse, generated from its declaration."""
    if isinstance(kind, kinds.Flag):
        return ["yes", 1, None]
    if isinstance(kind, kinds.Number):
        return [*_past_bounds(kind), NAN, math.inf, "abc", True, [1.0], None]
    if isinstance(kind, kinds.Integer):
        return [*_past_bounds(kind), 2.5, NAN, "abc", True, None]
    if isinstance(kind, kinds.Choice):
        return ["no-such-choice", [kind.choices[0]], True, None]
    if isinstance(kind, kinds.Vector):
        good, n = _inside(kind)[0], max(_lengths(kind))
        out = [[good] * (n + 1), [good] * (min(_lengths(kind)) - 1), [good] * (n - 1) + [NAN], "abc", good]
        return out + [[good] * (n - 1) + [x] for x in _past_bounds(kind)] + [None]
    if isinstance(kind, kinds.VectorList):
        return [[v] for v in bad_values(kind.item) if v is not None] + ["abc", 1.0, None]
    if isinstance(kind, kinds.NumberMap):
        return [{}, {kind.required[0]: "x"}, {kind.required[0]: 1.0, "no_such_key": 1.0}, [1.0], None]
    if isinstance(kind, kinds.AnyOf):
        return ["no-such-choice", [0.0], [0.0, 0.0, NAN], True, None]
    raise AssertionError(f"no bad values for {kind!r}")


def _cases():
    for name, pipeline in sorted(PIPELINES.items()):
        for setting in pipeline.settings:
            values = [v for v in bad_values(setting.kind) if not (v is None and setting.nullable)]
            yield pytest.param(name, setting.name, values, id=f"{name}-{setting.name}")


@pytest.fixture
def no_data(monkeypatch):
    """Fail the test if the command reaches the dataset lookup before refusing the settings."""

    def refuse(*args, **kwargs):
        raise AssertionError("the dataset was looked up before the settings were checked")

    monkeypatch.setattr(datasets, "resolve", refuse)
    monkeypatch.setattr(datasets, "load_recording", refuse)


@pytest.mark.parametrize(("pipeline", "key", "values"), list(_cases()))
def test_out_of_bounds_wrong_type_and_bad_choices_exit_2_before_loading(
    pipeline, key, values, no_data, capsys
):
    assert values
    for value in values:
        text = json.dumps(value)  # what a user types after --set key= (NaN and Infinity parse as numbers)
        code = main(["run", pipeline, "--dataset", "mrclam7", "--robot", "1", "--set", f"{key}={text}"])
        out, err = capsys.readouterr()
        lines = err.splitlines()
        assert code == 2, (key, text, err)
        assert len(lines) == 1 and lines[0].startswith(f"locmap: error: setting {key}: got "), (text, err)
        assert "expected" in lines[0] and out == ""


@pytest.mark.parametrize("pipeline", sorted(PIPELINES))
def test_values_inside_the_bounds_are_taken_in_their_canonical_type(pipeline):
    p = PIPELINES[pipeline]
    for s in p.settings:
        kind = s.kind
        if isinstance(kind, kinds.Number):
            for x in _inside(kind):
                assert p.resolve({s.name: x})[s.name] == x
            if _allows(_bounds(kind), 1.0):
                got = p.resolve({s.name: 1})[s.name]  # an integer given for a float setting
                assert got == 1.0 and type(got) is float
        elif isinstance(kind, kinds.Integer):
            for x in _inside(kind):
                got = p.resolve({s.name: float(x)})[s.name]  # 1e3 in JSON is a float
                assert got == x and type(got) is int
        elif isinstance(kind, kinds.Choice):
            assert [p.resolve({s.name: c})[s.name] for c in kind.choices] == list(kind.choices)
        elif isinstance(kind, kinds.Vector):
            x = _inside(kind)[0]
            for n in _lengths(kind):
                value = (int(x) if float(x).is_integer() else x,) * n  # a tuple, integers where they can be
                got = p.resolve({s.name: value})[s.name]
                assert got == [float(v) for v in value] and all(type(v) is float for v in got)
        if s.nullable:
            assert p.resolve({s.name: None})[s.name] is None


def test_a_default_outside_its_kind_is_a_declaration_error():
    from locmap.pipelines.base import Setting

    with pytest.raises(ValueError, match="setting k: default -1"):
        Setting("k", -1.0, "m", "a length", kinds.POSITIVE)
    with pytest.raises(ValueError, match="setting c: default"):
        Setting("c", "c", "", "a choice", kinds.Choice("a", "b"))


@pytest.mark.parametrize("pipeline", sorted(PIPELINES))
def test_settings_json_lists_every_setting_with_its_type_and_bounds(pipeline, capsys):
    assert main(["run", pipeline, "--settings", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    declared = PIPELINES[pipeline].settings
    assert [e["name"] for e in listed] == [s.name for s in declared]
    for entry, s in zip(listed, declared, strict=True):
        assert entry["default"] == s.default and entry["unit"] == s.unit and entry["help"] == s.help
        assert entry["type"] in ("bool", "int", "float", "choice", "vector", "object", "any_of", "list")
        assert entry["nullable"] == (s.default is None)
        if entry["type"] == "choice":
            assert s.default is None or s.default in entry["choices"]
        if entry["type"] in ("int", "float") and s.default is not None:  # the default obeys the bounds listed
            assert _allows(entry, s.default), entry
    assert main(["run", pipeline, "--settings"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == len(declared) + 1
    for row, s in zip(table[1:], declared, strict=True):
        assert row.startswith(s.name + " ") and s.allowed() in row


def test_slam_profiles_obey_the_slam_settings():
    by_name = {s.name: s for s in SLAM}
    for profile in SLAM_BY_STREAM.values():
        for key, value in profile.items():
            assert by_name[key].check(value) == value, key


def test_relations_between_settings_stay_single_checks():
    from locmap.data.sim import demo_scenario

    rec = demo_scenario(seed=0, duration=2.0)
    pf = PIPELINES["pf-localization"]
    with pytest.raises(SettingsError, match="low <= high"):
        pf.run(rec, pf.resolve({"speed_scale": [1.2, 0.9]}), None, lambda it, **k: it)


def test_no_pipeline_imports_another_pipelines_settings_or_profiles():
    folder = Path(__file__).resolve().parents[1] / "src" / "locmap" / "pipelines"
    shared_from = {"defaults", "base", "kinds"}
    for path in sorted(folder.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module not in shared_from:
                names = [a.name for a in node.names]
                assert not any(n.endswith(("SETTINGS", "PROFILES")) for n in names), (path.name, names)
            if isinstance(node, ast.Attribute) and node.attr in ("SETTINGS", "PROFILES"):
                raise AssertionError(f"{path.name}: reads another module's {node.attr}")
