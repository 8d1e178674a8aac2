"""Choosing one run of a dataset folder that may hold several."""

from __future__ import annotations

from pathlib import Path

from ...errors import SettingsError


def choose(folder: Path, found: list[str], wanted: str | None, what: str, empty: str) -> str:
    """``wanted`` among the ``what``s (e.g. "run") ``found`` in ``folder``; the only one when None.

    No candidates raise ``empty``; several without ``wanted``, or an unknown one, list the candidates.
    """
    if not found:
        raise SettingsError(f"{folder}: {empty}")
    if wanted is None:
        if len(found) > 1:
            raise SettingsError(
                f"{folder} holds several {what}s: choose one of {', '.join(found)} (--run NAME)"
            )
        return found[0]
    if wanted not in found:
        raise SettingsError(f"{folder}: no {what} {wanted!r}; {what}s there: {', '.join(found)}")
    return wanted
