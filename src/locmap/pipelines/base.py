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
    """A pipeline setting: its default, unit ('' when unitless), a one-line description, and the ``kind`` of
    value it takes (``locmap.pipelines.kinds``: type and bounds or choices). A setting whose default is None
    also takes null (the pipeline then chooses, as its help says)."""

    name: str
    default: object
    unit: str
    help: str
    kind: object

    def __post_init__(self):
        if self.default is not None:
            try:
                ok = self.kind.convert(self.default) == self.default
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(
                    f"setting {self.name}: default {self.default!r} is not {self.kind.describe()}"
                )

    @property
    def nullable(self) -> bool:
        return self.default is None

    def check(self, value):
        """``value`` in its canonical form; a one-line SettingsError naming the setting, the value given and
        what is allowed otherwise."""
        if value is None and self.nullable:
            return None
        try:
            return self.kind.convert(value)
        except ValueError:
            unit = f" [{self.unit}]" if self.unit else ""
            raise SettingsError(
                f"setting {self.name}: got {_shown(value)}, expected {self.allowed()}{unit}"
            ) from None

    def allowed(self) -> str:
        """What the setting takes, in words ("a number > 0", "null or one of nn, jcbb")."""
        return ("null or " if self.nullable else "") + self.kind.describe()

    def as_json(self) -> dict:
        """name, type and bounds or choices, default, unit, nullable, help (``kinds`` documents the keys)."""
        return {
            "name": self.name,
            **self.kind.as_json(),
            "default": self.default,
            "unit": self.unit,
            "nullable": self.nullable,
            "help": self.help,
        }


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
        """Defaults overridden by ``given``, each given value checked by its setting (``Setting.check``); an
        unknown key is a SettingsError listing the valid ones."""
        known = {s.name: s for s in self.settings}
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise SettingsError(
                f"unknown setting(s) {', '.join(unknown)} for pipeline {self.name!r}; "
                f"valid: {', '.join(sorted(known)) or '(none)'}"
            )
        return {name: s.check(given[name]) if name in given else s.default for name, s in known.items()}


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


def _shown(value) -> str:
    """A setting's value as JSON shows it (NaN as NaN), else its repr."""
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)
