"""Shared test fixtures: where the real datasets are, and reference libraries that must exist in CI."""

from __future__ import annotations

import importlib
import os

import pytest

from locmap.data.paths import data_dir

IN_CI = os.environ.get("CI", "").lower() == "true"
# Tests that run the CLI neither read nor fill the user's cache of parsed recordings (test_data_cache sets
# its own).
os.environ["LOCMAP_CACHE"] = "off"


def reference(module: str):
    """Import a test-only reference library; in CI its absence fails the test instead of skipping it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        if IN_CI:
            pytest.fail(f"reference library {module!r} is required in CI")
        pytest.skip(f"reference library {module!r} not installed")


@pytest.fixture(scope="session")
def data():
    """The shared data directory (LOCMAP_DATA, else ../shared/data); in CI its absence fails."""
    d = data_dir()
    if d is None:
        if IN_CI:
            pytest.fail("the shared datasets are required in CI (set LOCMAP_DATA)")
        pytest.skip("shared datasets not found")
    return d


def platform_settings(pipeline, given: dict, platform: str = "mrclam") -> dict:
    """``pipeline``'s settings as ``locmap run`` resolves them on a recording of ``platform``: its defaults,
    the platform profile over them, ``given`` over that."""
    from locmap.pipelines.profiles import load_profile, resolve_with_profile

    return resolve_with_profile(pipeline, given, load_profile(platform))[0]


# The laser localization pipelines on intel's first half as the map and 30 s of its second half, shared by the
# run-contract and browser tests (pipeline, dataset, robot, excerpt start, duration, settings).
GRID_MAP_CASES = [
    (
        "laser-mcl",
        "intel-log",
        None,
        0.0,
        None,
        {"localize_duration": 30.0, "particles": 5000, "resolution": 0.1},
    ),
    (
        "scan-to-map",
        "intel-log",
        None,
        0.0,
        None,
        {"localize_duration": 30.0, "init": "truth", "resolution": 0.1},
    ),
]
