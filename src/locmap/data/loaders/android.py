"""Google Smartphone Decimeter Challenge 2021 logs: ``*_derived.csv`` pseudoranges, ``*_ground_truth.csv``.

A folder holds one phone's ``<NAME>_derived.csv`` and ``<NAME>_ground_truth.csv`` (a folder with several
names needs ``name``). The derived file has, per satellite and epoch (``millisSinceGpsEpoch``), the satellite
ECEF position at transmission (``xSatPosM`` ...), its clock bias ``satClkBiasM``, the raw pseudorange
``rawPrM`` and its uncertainty ``rawPrUncM``, the inter-signal bias ``isrbM`` and the ionosphere and
troposphere delays. The loader gives stream ``pseudoranges``, one event per epoch at t [s of GPS time], with
ragged fields ``sat_xyz`` (K, 3) [m ECEF], ``pseudorange`` [m] corrected as
rawPrM + satClkBiasM - isrbM - ionoDelayM - tropoDelayM, ``sigma`` = rawPrUncM [m], ``svid`` and
``constellation`` (the Android constellation type).

Epoch times: the 2021 derived files label each epoch with the *next* epoch's millisSinceGpsEpoch (the
competition hosts' first correction; the raw log and the signal travel times agree), so an epoch's t is the
previous label / 1000, and the first epoch's its label less the median epoch interval. Rows whose travel
time t - receivedSvTimeInGpsNanos falls outside (0, 300) ms are timing outliers (the hosts' fifth
correction): dropped and counted in ``metadata["timing_outliers"]``. Ground truth (``latDeg``, ``lngDeg``,
``heightAboveWgs84EllipsoidM``) becomes a Trajectory in the local ENU frame [m] at its first point, whose
geodetic coordinates are ``metadata["enu_origin"]`` = (lat [rad], lon [rad], h [m]); identity orientations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import FormatError
from ..recording import Recording, Stream
from .android_common import chosen_log, paired_names, read_table, truth_in_enu

__all__ = ["DERIVED_SUFFIX", "TRUTH_SUFFIX", "android_names", "load_android"]

DERIVED_SUFFIX = "_derived.csv"
TRUTH_SUFFIX = "_ground_truth.csv"
_DERIVED = (
    "millisSinceGpsEpoch receivedSvTimeInGpsNanos constellationType svid xSatPosM ySatPosM zSatPosM "
    "satClkBiasM rawPrM rawPrUncM isrbM ionoDelayM tropoDelayM"
).split()
_TRUTH = "millisSinceGpsEpoch latDeg lngDeg heightAboveWgs84EllipsoidM".split()


def android_names(folder) -> list[str]:
    """The log names ``<NAME>`` of a folder holding ``<NAME>_derived.csv`` and ``<NAME>_ground_truth.csv``."""
    return paired_names(folder, DERIVED_SUFFIX, TRUTH_SUFFIX)


def load_android(folder, name: str | None = None) -> Recording:
    """The Recording of log ``name`` (the only one when None) in an Android derived-data folder."""
    folder, name = chosen_log(folder, name, DERIVED_SUFFIX, TRUTH_SUFFIX, "<NAME>")
    derived_path = folder / f"{name}{DERIVED_SUFFIX}"
    d, _ = _read_csv(derived_path, _DERIVED)
    truth_path = folder / f"{name}{TRUTH_SUFFIX}"
    g, g_lines = _read_csv(truth_path, _TRUTH)

    order = np.argsort(d["millisSinceGpsEpoch"], kind="stable")
    d = {k: v[order] for k, v in d.items()}
    labels, label_index = np.unique(d["millisSinceGpsEpoch"], return_inverse=True)
    step = float(np.median(np.diff(labels))) if len(labels) > 1 else 1000.0
    rx_millis = np.concatenate([[labels[0] - step], labels[:-1]])[label_index]
    travel = rx_millis - d["receivedSvTimeInGpsNanos"] / 1e6
    good = (travel > 0.0) & (travel < 300.0)
    if not np.any(good):
        raise FormatError(derived_path, None, "no row has a signal travel time within (0, 300) ms")
    d = {k: v[good] for k, v in d.items()}
    epochs, first, counts = np.unique(rx_millis[good], return_index=True, return_counts=True)
    pr = d["rawPrM"] + d["satClkBiasM"] - d["isrbM"] - d["ionoDelayM"] - d["tropoDelayM"]
    bad = ~(d["rawPrUncM"] > 0.0)
    if np.any(bad):
        raise FormatError(derived_path, None, f"rawPrUncM must be positive ({int(bad.sum())} rows are not)")
    stream = Stream(
        epochs / 1000.0,
        {},
        {
            "sat_xyz": np.column_stack([d["xSatPosM"], d["ySatPosM"], d["zSatPosM"]]),
            "pseudorange": pr,
            "sigma": d["rawPrUncM"],
            "svid": d["svid"].astype(np.int64),
            "constellation": d["constellationType"].astype(np.int64),
        },
        np.concatenate([first, [len(pr)]]),
    )
    if np.any(np.diff(g["millisSinceGpsEpoch"]) < 0):
        row = int(np.argmax(np.diff(g["millisSinceGpsEpoch"]) < 0)) + 1
        raise FormatError(truth_path, int(g_lines[row]), "millisSinceGpsEpoch must be non-decreasing")
    lat, lon, h = np.deg2rad(g["latDeg"]), np.deg2rad(g["lngDeg"]), g["heightAboveWgs84EllipsoidM"]
    truth, origin = truth_in_enu(g["millisSinceGpsEpoch"] / 1000.0, lat, lon, h)
    metadata = {
        "source": "Google Smartphone Decimeter Challenge 2021 (derived)",
        "log": name,
        "path": str(folder),
        "clock": "seconds of GPS time (millisSinceGpsEpoch / 1000)",
        "frame": "ground truth in local ENU at its first point",
        "enu_origin": origin,
        "timing_outliers": int(np.sum(~good)),
        "satellites_per_epoch": [int(c) for c in counts],
        "units": {"pseudorange": "m", "sigma": "m", "sat_xyz": "m ECEF"},
    }
    return Recording(name, {"pseudoranges": stream}, None, None, truth, metadata)


def _read_csv(path: Path, columns: list[str]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The named numeric ``columns`` of a CSV with a header line, and each row's line number."""
    _, index, table = read_table(path, columns)
    cols = [index[c] for c in columns]
    rows, lines = [], []
    for line, row in table:
        try:
            values = [float(row[i]) for i in cols]
        except (IndexError, ValueError):
            raise FormatError(path, line, f"expected numbers in columns {', '.join(columns)}") from None
        if not all(np.isfinite(values)):
            raise FormatError(path, line, "values must be finite")
        rows.append(values)
        lines.append(line)
    a = np.asarray(rows)
    return {c: a[:, k] for k, c in enumerate(columns)}, np.asarray(lines)
