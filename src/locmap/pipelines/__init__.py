"""The runnable pipelines of ``locmap run``: each glues a Recording to a method and returns a Result.

``estimate`` runs one from Python; ``runner.run`` also writes the run folder that ``locmap run`` writes.
Importing this package imports no pipeline (``registry`` names them and imports one when asked for it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .base import Result

__all__ = ["Result", "estimate"]


def estimate(name: str, recording, seed: int = 0, **settings) -> Result:
    """Run pipeline ``name`` on ``recording`` with ``settings`` overriding its defaults; return its Result."""
    import numpy as np

    from .registry import get

    pipeline = get(name)
    return pipeline.run(recording, pipeline.resolve(settings), np.random.default_rng(seed), _no_progress)


def __getattr__(name: str):
    if name == "Result":
        from .base import Result

        return Result
    raise AttributeError(f"module 'locmap.pipelines' has no attribute {name!r}")


def _no_progress(iterable, total=None, desc=""):
    return iterable
