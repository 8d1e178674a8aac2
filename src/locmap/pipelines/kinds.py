"""The kinds of value a pipeline setting takes (``Setting.kind``): what each accepts and how it says so.

A setting's value comes from JSON (``--set``, ``--config``) or from Python (``estimate``). A kind's
``convert`` returns the value in its canonical form (a float setting given ``1`` holds ``1.0``, a vector a
list of floats, a choice the declared choice) or raises ValueError; ``Setting.check`` turns that into the
one-line SettingsError naming the setting, the value and ``describe()``, what is allowed. ``as_json`` is the
machine-readable form ``locmap run P --settings --json`` prints: ``type`` (bool, int, float, choice, vector,
object, any_of, list) and, where they apply, the bounds ``gt``, ``ge``, ``lt``, ``le`` (x > gt, x >= ge,
x < lt, x <= le), ``choices``, ``length``, ``keys`` and ``item``. Numbers must be finite: NaN and
infinities are refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import numpy as np

__all__ = [
    "AnyOf",
    "Choice",
    "FLAG",
    "Flag",
    "Integer",
    "NON_NEGATIVE",
    "Number",
    "NumberMap",
    "POSITIVE",
    "Vector",
]


@dataclass(frozen=True)
class Flag:
    """true or false."""

    def convert(self, value) -> bool:
        if isinstance(value, bool | np.bool_):
            return bool(value)
        raise ValueError

    def describe(self) -> str:
        return "true or false"

    def as_json(self) -> dict:
        return {"type": "bool"}


@dataclass(frozen=True)
class Number:
    """A finite real number within the bounds given (none: any finite number)."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def convert(self, value) -> float:
        x = _real(value)
        if not _within(self, x):
            raise ValueError
        return x

    def describe(self) -> str:
        return f"a number{_bounds_text(self)}"

    def as_json(self) -> dict:
        return {"type": "float", **_bounds_json(self)}


@dataclass(frozen=True)
class Integer:
    """An integer within the bounds given; an integral float (``1e3``) is taken as the integer."""

    ge: int | None = None
    le: int | None = None

    def convert(self, value) -> int:
        x = _real(value)
        if not x.is_integer() or not _within(self, x):
            raise ValueError
        return int(value)

    def describe(self) -> str:
        return f"an integer{_bounds_text(self)}"

    def as_json(self) -> dict:
        return {"type": "int", **_bounds_json(self)}


@dataclass(frozen=True, init=False)
class Choice:
    """One of the listed values (strings, or integers such as a method's version)."""

    choices: tuple

    def __init__(self, *choices):
        object.__setattr__(self, "choices", tuple(choices))

    def convert(self, value):
        if isinstance(value, bool | np.bool_):
            raise ValueError
        for c in self.choices:
            if isinstance(value, str) == isinstance(c, str) and value == c:
                return c
        raise ValueError

    def describe(self) -> str:
        return "one of " + ", ".join(_shown(c) for c in self.choices)

    def as_json(self) -> dict:
        return {"type": "choice", "choices": list(self.choices)}


@dataclass(frozen=True)
class Vector:
    """A list of ``length`` finite numbers (``length`` an int, or a tuple of the lengths allowed), each
    within the bounds given."""

    length: int | tuple[int, ...]
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def convert(self, value) -> list[float]:
        if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__"):
            raise ValueError
        items = [_real(v) for v in value]
        if len(items) not in self._lengths() or not all(_within(self, x) for x in items):
            raise ValueError
        return items

    def describe(self) -> str:
        n = [str(k) for k in self._lengths()]
        lengths = n[0] if len(n) == 1 else f"{', '.join(n[:-1])} or {n[-1]}"
        bounds = _bounds_text(self)
        return f"a list of {lengths} numbers" + (f", each{bounds}" if bounds else "")

    def as_json(self) -> dict:
        lengths = self._lengths()
        return {
            "type": "vector",
            "length": lengths[0] if len(lengths) == 1 else list(lengths),
            **_bounds_json(self),
        }

    def _lengths(self) -> tuple[int, ...]:
        return (self.length,) if isinstance(self.length, int) else tuple(self.length)


@dataclass(frozen=True)
class VectorList:
    """A list (possibly empty) of ``item`` vectors: ``[[166, 30], [250, 60]]`` for windows of two numbers."""

    item: Vector

    def convert(self, value) -> list[list[float]]:
        if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__"):
            raise ValueError
        return [self.item.convert(v) for v in value]

    def describe(self) -> str:
        return f"a list of items, each {self.item.describe()}"

    def as_json(self) -> dict:
        return {"type": "list", "item": self.item.as_json()}


@dataclass(frozen=True)
class NumberMap:
    """An object of finite numbers: the ``required`` keys and any of the ``optional`` ones, no others."""

    required: tuple[str, ...]
    optional: tuple[str, ...] = ()

    def convert(self, value) -> dict[str, float]:
        if not isinstance(value, dict):
            raise ValueError
        keys = set(value)
        if not set(self.required) <= keys or not keys <= set(self.required + self.optional):
            raise ValueError
        return {k: _real(v) for k, v in value.items()}

    def describe(self) -> str:
        text = "an object of numbers with keys " + ", ".join(self.required)
        return text + (f" (optional: {', '.join(self.optional)})" if self.optional else "")

    def as_json(self) -> dict:
        return {
            "type": "object",
            "keys": list(self.required + self.optional),
            "required": list(self.required),
        }


@dataclass(frozen=True, init=False)
class AnyOf:
    """A value that one of ``kinds`` accepts (the first that does converts it)."""

    kinds: tuple

    def __init__(self, *kinds):
        object.__setattr__(self, "kinds", tuple(kinds))

    def convert(self, value):
        for kind in self.kinds:
            try:
                return kind.convert(value)
            except ValueError:
                continue
        raise ValueError

    def describe(self) -> str:
        return " or ".join(kind.describe() for kind in self.kinds)

    def as_json(self) -> dict:
        return {"type": "any_of", "any_of": [kind.as_json() for kind in self.kinds]}


FLAG = Flag()
POSITIVE = Number(gt=0.0)
NON_NEGATIVE = Number(ge=0.0)


def _real(value) -> float:
    """``value`` as a finite float; ValueError for a bool, a non-number, NaN or an infinity."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError
    return float(value)


def _within(kind, x: float) -> bool:
    b = _bounds_json(kind)
    return (
        ("gt" not in b or x > b["gt"])
        and ("ge" not in b or x >= b["ge"])
        and ("lt" not in b or x < b["lt"])
        and ("le" not in b or x <= b["le"])
    )


def _bounds_json(kind) -> dict:
    names = ("gt", "ge", "lt", "le")
    return {k: getattr(kind, k) for k in names if getattr(kind, k, None) is not None}


def _bounds_text(kind) -> str:
    """' > 0', ' in (0, 1]', '' (no bounds)."""
    b = _bounds_json(kind)
    low = ("(", b["gt"]) if "gt" in b else ("[", b["ge"]) if "ge" in b else None
    high = (")", b["lt"]) if "lt" in b else ("]", b["le"]) if "le" in b else None
    if low and high:
        return f" in {low[0]}{_shown(low[1])}, {_shown(high[1])}{high[0]}"
    if low:
        return f" {'>' if low[0] == '(' else '>='} {_shown(low[1])}"
    if high:
        return f" {'<' if high[0] == ')' else '<='} {_shown(high[1])}"
    return ""


def _shown(value) -> str:
    """A bound or choice as a user types it: 0 for 0.0, 1e-05, huber unquoted, "" for the empty string."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value) if value != "" else '""'
