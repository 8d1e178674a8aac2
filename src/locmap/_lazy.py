"""Lazy package exports (PEP 562): a package lists what it offers; each submodule is imported on first use.

So ``import locmap.localization.ekf`` does not import the particle filter's scipy.stats, nor ``locmap.data``
every file format: a package ``__init__`` costs nothing until one of its names is used.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping

__all__ = ["exports"]


def exports(package: str, table: Mapping[str, tuple[str, ...]]) -> tuple[list[str], Callable, Callable]:
    """``(__all__, __getattr__, __dir__)`` for ``package``, which offers ``table``: submodule (relative,
    dotted) -> the names it defines (``"Grid as HistogramGrid"`` renames one); the submodule's own last name
    offers the submodule itself (so a module cannot offer a function of its own name: import such eagerly).
    """
    where: dict[str, tuple[str, str | None]] = {}
    for module, names in table.items():
        for entry in names:
            name, _, alias = entry.partition(" as ")
            where[alias or name] = (module, None if name == module.rpartition(".")[2] else name)

    def __getattr__(name: str):
        try:
            module, attr = where[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        found = importlib.import_module(f".{module}", package)
        value = found if attr is None else getattr(found, attr)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        """The API: ``__all__`` and the submodules imported so far (not ``exports`` nor ``annotations``)."""
        module = sys.modules[package]
        loaded = {
            n
            for n, v in vars(module).items()
            if n[0] != "_" and getattr(v, "__name__", "") == f"{package}.{n}"
        }
        return sorted(set(module.__all__) | set(where) | loaded)

    return sorted(where), __getattr__, __dir__
