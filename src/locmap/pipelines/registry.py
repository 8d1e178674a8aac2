"""The one place pipelines register: each module below defines ``PIPELINE``, a ``base.Pipeline``."""

from __future__ import annotations

import importlib

from ..errors import SettingsError
from .base import Pipeline

_MODULES: tuple[str, ...] = (
    "pf_localization",
    "range_only",
    "grid_localization",
    "dead_reckoning",
    "graph_slam",
    "gnss_wls",
    "gnss_spp",
    "gnss_ekf",
    "trilateration",
    "beacon_pose",
    "triangulation",
    "ekf_localization",
    "ukf_localization",
    "ekf_slam",
    "fastslam",
    "cooperative",
)


def _load() -> dict[str, Pipeline]:
    found = {}
    for name in _MODULES:
        p = importlib.import_module(f"{__package__}.{name}").PIPELINE
        found[p.name] = p
    return found


PIPELINES: dict[str, Pipeline] = _load()


def get(name: str) -> Pipeline:
    """The pipeline called ``name``; a SettingsError listing the valid names otherwise."""
    try:
        return PIPELINES[name]
    except KeyError:
        raise SettingsError(f"unknown pipeline {name!r}; valid: {', '.join(PIPELINES) or '(none)'}") from None
