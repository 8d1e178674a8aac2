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
