"""What a pipeline is: named settings with defaults and units, a function from a Recording to a Result."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import SettingsError
from ..report.html import Section


@dataclass(frozen=True)
class Setting:
    """A pipeline setting: its default, unit ('' when unitless) and a one-line description."""

    name: str
    default: object
    unit: str
    help: str


@dataclass(frozen=True)
class Result:
    """What a pipeline returns.

    ``t`` (N,) are the estimate epochs [s], ``mean`` (N, n) and ``cov`` (N, n, n) the fixed-size pose part of
    the state, labelled by ``state_labels``; ``heading`` says whether the third label is theta.
    ``counters`` are the pipeline's own counts (measurements used, gated out, ...), ``sections`` extra report
    sections, ``files`` extra output files (name -> bytes), ``extra_metrics`` numbers to add to metrics.json.
    """

    t: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    state_labels: tuple[str, ...] = ("x", "y", "theta")
    counters: Mapping[str, object] = field(default_factory=dict)
    sections: list[Section] = field(default_factory=list)
    files: Mapping[str, bytes] = field(default_factory=dict)
    extra_metrics: Mapping[str, object] = field(default_factory=dict)

    @property
    def heading(self) -> bool:
        return len(self.state_labels) >= 3 and self.state_labels[2] == "theta"


@dataclass(frozen=True)
class Pipeline:
    """A named, runnable method. ``run(recording, settings, rng, progress) -> Result``.

    A ``joint`` pipeline estimates several robots at once: given the list of a multi-robot dataset's
    Recordings (``--robot all``) its ``run`` returns one Result per Recording, in the same order.
    """

    name: str
    summary: str
    settings: tuple[Setting, ...]
    run: Callable
    joint: bool = False

    def resolve(self, given: Mapping[str, object]) -> dict[str, object]:
        """Defaults overridden by ``given``; an unknown key is a SettingsError listing the valid ones."""
        known = {s.name: s.default for s in self.settings}
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise SettingsError(
                f"unknown setting(s) {', '.join(unknown)} for pipeline {self.name!r}; "
                f"valid: {', '.join(sorted(known)) or '(none)'}"
            )
        return {**known, **given}


def parse_assignment(text: str) -> tuple[str, object]:
    """``key=value`` from ``--set``: the value is a JSON literal where it parses, else a string."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise SettingsError(f"--set expects key=value, got {text!r}")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key.strip(), parsed
