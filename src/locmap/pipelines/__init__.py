"""The runnable pipelines of ``locmap run``: each glues a Recording to a method and returns a Result.

``estimate`` runs one from Python; ``runner.run`` also writes the run folder that ``locmap run`` writes.
"""

from __future__ import annotations

import numpy as np

from .base import Result


def estimate(name: str, recording, seed: int = 0, **settings) -> Result:
    """Run pipeline ``name`` on ``recording`` with ``settings`` overriding its defaults; return its Result."""
    from .registry import get

    pipeline = get(name)
    return pipeline.run(recording, pipeline.resolve(settings), np.random.default_rng(seed), _no_progress)


def _no_progress(iterable, total=None, desc=""):
    return iterable


__all__ = ["Result", "estimate"]
