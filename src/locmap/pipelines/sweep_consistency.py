"""The Monte Carlo consistency study of a sweep: the NEES averaged over N runs, per time step, against its
chi-square band.

For a consistent filter each run's NEES at step k is chi2(n) (n = 3 for a planar pose), so the average of N
independent runs is chi2(N n) / N and lies inside its two-sided 95% band at about 95% of the steps
(``locmap.evaluation.consistency``). Treating the steps as independent, the fraction inside lies in the 99%
binomial interval around 0.95 (a check, not a proof: neighbouring steps are correlated). Each run's NEES is
recomputed from its run folder: estimate.npz (mean, covariance) against groundtruth.tum at the same epochs.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.stats import binom

from ..atomic import write_text
from ..data.formats.tum import read_tum
from ..errors import SettingsError
from ..evaluation.consistency import chi2_interval, nees_series
from ..plot import figures

DOF = 3


@dataclass(frozen=True)
class Study:
    """``t`` (K,) the steps every run has [s], ``nees`` (K,) their NEES averaged over ``runs``, the band
    [``lower``, ``upper``] of ``probability``, the ``fraction_inside`` it, and ``binomial`` the 99% interval
    of that fraction for a consistent filter."""

    t: np.ndarray
    nees: np.ndarray
    runs: int
    probability: float
    lower: float
    upper: float
    fraction_inside: float
    binomial: tuple[float, float]

    @property
    def consistent(self) -> bool:
        return bool(self.binomial[0] <= self.fraction_inside <= self.binomial[1])

    def summary(self) -> dict:
        d = asdict(self)
        del d["t"], d["nees"]
        return {
            **d,
            "steps": len(self.t),
            "nees_mean": float(np.mean(self.nees)),
            "consistent": self.consistent,
        }


def run_nees(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """Times and NEES (e^T P^-1 e, heading error wrapped) of a planar run scored in the truth's frame."""
    est = np.load(folder / "estimate.npz")
    if str(est["kind"]) != "pose2" or str(est["alignment"]) != "none":
        raise SettingsError(
            f"{folder}: the NEES study needs planar poses in the truth's frame, got {est['kind']} "
            f"aligned {est['alignment']}"
        )
    truth = read_tum(folder / "groundtruth.tum")
    t = np.asarray(est["t"], dtype=float)
    k = np.clip(np.searchsorted(truth.t, t), 0, len(truth.t) - 1)
    keep = np.abs(truth.t[k] - t) < 1e-6
    e = np.asarray(est["mean"])[keep, :3] - truth.planar[k[keep]]
    return t[keep], nees_series(e, np.asarray(est["cov"])[keep, :3, :3], angle_dims=(2,))


def study(folders: list[Path], probability: float = 0.95) -> Study:
    """The NEES of ``folders`` averaged at the steps all of them have, against the chi-square band."""
    if len(folders) < 2:
        raise SettingsError(f"a consistency study needs at least 2 runs, got {len(folders)}")
    series = [run_nees(f) for f in folders]
    keys = [np.round(t, 6) for t, _ in series]
    common = keys[0]
    for k in keys[1:]:
        common = np.intersect1d(common, k)
    if len(common) == 0:
        raise SettingsError("the runs share no time step: a consistency study needs runs on one clock")
    stacked = np.array([_last_at(common, k, v) for k, (_, v) in zip(keys, series, strict=True)])
    runs = len(folders)
    mean = stacked.mean(axis=0)
    lo, hi = chi2_interval(DOF, runs, probability)
    inside = float(np.mean((mean >= lo) & (mean <= hi)))
    b_lo, b_hi = binom.interval(0.99, len(common), probability)
    return Study(common, mean, runs, probability, lo, hi, inside, (b_lo / len(common), b_hi / len(common)))


def _last_at(common: np.ndarray, keys: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` at the sorted times ``common``, the last of each time that repeats (the posterior)."""
    unique, first_reversed = np.unique(keys[::-1], return_index=True)
    return values[len(keys) - 1 - first_reversed][np.isin(unique, common)]


def write_study(s: Study, out: Path, name: str = "consistency") -> Path:
    """``name``.png (the averaged NEES against its band) and ``name``.json (``Study.summary``)."""
    fig = figures.consistency(s.t - s.t[0], s.nees, s.lower, s.upper, "NEES", DOF, mean_of=s.runs)
    fig.axes[0].set_title(
        f"NEES averaged over {s.runs} runs: {100 * s.fraction_inside:.1f}% of {len(s.t)} steps inside the "
        f"{100 * s.probability:.0f}% band (consistent: {100 * s.binomial[0]:.1f}-{100 * s.binomial[1]:.1f}%)",
        fontsize=9,
    )
    fig.savefig(out / f"{name}.png", dpi=110)
    write_text(out / f"{name}.json", json.dumps(s.summary(), indent=2) + "\n")
    return out / f"{name}.png"


def sweep_studies(out: Path, tasks, rows: list[dict]) -> list[tuple[str, Study, Path]]:
    """A study of each setting combination (and dataset, robot) of a sweep's finished runs, written as
    consistency.png/json (consistency-K.* for the K-th of several); (label, study, figure) each."""
    groups: dict[str, list[Path]] = {}
    for task, row in zip(tasks, rows, strict=True):
        if row["status"] == "ok":
            label = json.dumps({"dataset": task.dataset, "robot": task.robot, **task.swept})
            groups.setdefault(label, []).append(out / task.folder)
    done = []
    for i, (label, folders) in enumerate(groups.items()):
        s = study(folders)
        done.append(
            (label, s, write_study(s, out, "consistency" if len(groups) == 1 else f"consistency-{i}"))
        )
    return done
