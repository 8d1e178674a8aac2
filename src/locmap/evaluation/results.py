"""Saved trajectory-error results (``locmap eval --save-results``) and their comparison (``locmap eval res``).

A result file is JSON: ``{"format": "locmap-eval-result", "version": 1, "kind": "ape"|"rpe", "relation",
"unit", "align", "ref", "est", "stats": {rmse, mean, median, std, min, max, sse}, "count", "T_align" (4x4,
[s R | t] applied to the estimate), "t": [...], "errors": [...]}``, with ``t`` the reference time [s] of each
error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..atomic import write_text
from ..errors import FormatError
from .metrics import ErrorResult

__all__ = ["FORMAT", "compare_results", "load_result", "result_figures", "save_result"]

FORMAT = "locmap-eval-result"
VERSION = 1


def save_result(path, kind: str, relation: str, summary: dict, result: ErrorResult, ref, est) -> None:
    """Write one evaluation (its ``summary`` from ``metrics.evaluate`` and its ErrorResult) to ``path``."""
    stats = {k: summary[k] for k in ("rmse", "mean", "median", "std", "min", "max", "sse")}
    record = {
        "format": FORMAT,
        "version": VERSION,
        "kind": kind,
        "relation": relation,
        "unit": summary["unit"],
        "align": result.alignment.method,
        "ref": str(ref),
        "est": str(est),
        "stats": stats,
        "count": len(result.errors),
        "T_align": result.alignment.matrix.tolist(),
        "t": result.t.tolist(),
        "errors": result.errors.tolist(),
    }
    write_text(path, json.dumps(record) + "\n")


def load_result(path) -> dict:
    """A saved result; a FormatError names the file where it is not one."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FormatError(path, None, f"not a saved locmap eval result ({e})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise FormatError(path, None, f'not a saved locmap eval result (no "format": "{FORMAT}")')
    missing = {"kind", "relation", "unit", "stats", "t", "errors"} - set(record)
    if missing:
        raise FormatError(path, None, f"saved result lacks {', '.join(sorted(missing))}")
    return record


def compare_results(paths) -> tuple[list[list[object]], Figure]:
    """A table (header first) of the saved results' statistics and a figure of their errors over time."""
    records = [load_result(p) for p in paths]
    rows = [["result", "kind", "relation", "align", "count", "rmse", "mean", "median", "std", "max", "unit"]]
    fig = Figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    for path, r in zip(paths, records, strict=True):
        s = r["stats"]
        rows.append(
            [Path(path).stem, r["kind"], r["relation"], r.get("align", "?"), r.get("count", len(r["errors"]))]
            + [s[k] for k in ("rmse", "mean", "median", "std", "max")]
            + [r["unit"]]
        )
        t = np.asarray(r["t"], dtype=float)
        ax.plot(t - t[0] if len(t) else t, r["errors"], lw=0.8, label=Path(path).stem)
    units = {r["unit"] for r in records}
    ax.set_xlabel("time from the first error [s]")
    ax.set_ylabel(f"error [{units.pop()}]" if len(units) == 1 else "error")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return rows, fig


def result_figures(kind: str, unit: str, result: ErrorResult) -> list[tuple[str, Figure, str]]:
    """The trajectories (reference and aligned estimate, on the plane of the reference's two widest axes:
    x-y for a robot, x-z for KITTI's camera frame), the error over time and the error coloured along the
    reference path, as (name, figure, caption)."""
    ref, est = result.ref, result.est
    a, b = sorted(np.argsort(np.var(ref.xyz, axis=0))[-2:])
    names = f"{'xyz'[a]} [m]", f"{'xyz'[b]} [m]"
    t0 = ref.t[0] if len(ref) else 0.0
    label = f"{kind.upper()} [{unit}]" if unit else kind.upper()
    top = Figure(figsize=(6, 5))
    ax = top.add_subplot()
    ax.plot(ref.xyz[:, a], ref.xyz[:, b], "k--", lw=0.9, label="reference")
    ax.plot(
        est.xyz[:, a],
        est.xyz[:, b],
        color="C0",
        lw=0.9,
        label=f"estimate (aligned: {result.alignment.method})",
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.legend(fontsize=8)
    over = Figure(figsize=(8, 3))
    ax = over.add_subplot()
    ax.plot(result.t - t0, result.errors, lw=0.8)
    ax.axhline(result.stats["rmse"], color="C3", lw=0.8, ls="--", label=f"rmse {result.stats['rmse']:.4g}")
    ax.set_xlabel("time from the start [s]")
    ax.set_ylabel(label)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    colored = Figure(figsize=(6, 5))
    ax = colored.add_subplot()
    xyz = ref.xyz if kind == "ape" else ref.xyz[np.clip(np.searchsorted(ref.t, result.t), 0, len(ref) - 1)]
    ax.plot(ref.xyz[:, a], ref.xyz[:, b], color="0.8", lw=0.6)
    points = ax.scatter(xyz[:, a], xyz[:, b], c=result.errors, s=4, cmap="viridis")
    colored.colorbar(points, ax=ax, label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    return [
        ("eval_trajectories", top, "Reference and aligned estimate, top view"),
        ("eval_errors", over, f"{label} over time"),
        ("eval_colored", colored, f"{label} along the reference path"),
    ]
