"""MATLAB .mat files: loading named variables and checking their values, with errors that name the file, the
variable and the (1-based, MATLAB-style) index, since a .mat file has no lines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io

from ...errors import FormatError

__all__ = ["check_finite", "load_mat"]


def load_mat(path: Path, names: tuple[str, ...]) -> dict:
    """The variables ``names`` of a .mat file; a FormatError if it cannot be read or lacks one."""
    try:
        m = scipy.io.loadmat(path, variable_names=list(names))
    except (ValueError, TypeError, OSError, NotImplementedError) as e:
        raise FormatError(path, None, f"not a readable MATLAB file: {e}") from None
    missing = [n for n in names if n not in m]
    if missing:
        raise FormatError(path, None, f"missing variable(s) {', '.join(missing)}")
    return m


def check_finite(path: Path, name: str, a: np.ndarray) -> None:
    """Raise a FormatError naming ``name`` and the MATLAB index, e.g. ``GT(12, 3)`` or ``zt{5}(1, 2)`` (pass
    ``name="zt{5}"``), of the first NaN or infinite entry of ``a`` (in MATLAB's column-major order)."""
    a = np.asarray(a, dtype=float)
    bad = ~np.isfinite(a.ravel(order="F"))
    if np.any(bad):
        index = np.unravel_index(int(np.argmax(bad)), a.shape, order="F")
        where = ", ".join(str(int(i) + 1) for i in index)
        value = a.ravel(order="F")[int(np.argmax(bad))]
        raise FormatError(
            path, None, f"variable {name} holds {value} at {name}({where}): expected finite values"
        )
