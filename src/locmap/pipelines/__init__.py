"""The runnable pipelines of ``locmap run``: each glues a Recording to a method and returns a Result.

``estimate`` runs one from Python; ``runner.run`` also writes the run folder that ``locmap run`` writes.
Importing this package imports no pipeline (``registry`` names them and imports one when asked for it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .base import Result

__all__ = ["Result", "estimate"]


def estimate(name: str, recording, seed: int = 0, profile=None, **settings) -> Result:
    """Run pipeline ``name`` on ``recording`` with ``settings`` overriding the platform profile's values,
    which override its defaults (``profile``: None the one the recording names, ``"none"`` neutral defaults,
    a shipped profile's name or a TOML file; ``profiles.resolve_with_profile``); return its Result."""
    import numpy as np

    from .profiles import load_profile, profile_of, resolve_with_profile
    from .registry import get

    pipeline = get(name)
    first = recording[0] if isinstance(recording, list) and recording else recording
    chosen = profile_of(first) if profile is None else load_profile(profile)
    resolved, _ = resolve_with_profile(pipeline, settings, chosen)
    return pipeline.run(recording, resolved, np.random.default_rng(seed), _no_progress)


def __getattr__(name: str):
    if name == "Result":
        from .base import Result

        return Result
    raise AttributeError(f"module 'locmap.pipelines' has no attribute {name!r}")


def _no_progress(iterable, total=None, desc=""):
    return iterable
