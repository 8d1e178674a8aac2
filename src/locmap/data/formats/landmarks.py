"""Landmark map CSV files: ``id,x,y[,z],var_x,cov_xy,var_y`` (planar) per landmark, metres and m^2."""

from __future__ import annotations

import io

import numpy as np

from ..recording import LandmarkMap

__all__ = ["format_landmarks"]


def format_landmarks(landmarks: LandmarkMap) -> str:
    """The CSV text of a landmark map: ``id,x,y,var_x,cov_xy,var_y`` (2-D) or ``id,x,y,z`` plus the six
    upper-triangular covariance entries (3-D); covariances NaN where the map has none."""
    d = landmarks.xy.shape[1]
    cov = landmarks.cov if landmarks.cov is not None else np.full((len(landmarks), d, d), np.nan)
    rows, cols = np.triu_indices(d)
    names = "xyz"[:d]
    header = ["id", *names] + [
        f"var_{names[i]}" if i == j else f"cov_{names[i]}{names[j]}" for i, j in zip(rows, cols, strict=True)
    ]
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    for i, p, c in zip(landmarks.ids, landmarks.xy, cov, strict=True):
        values = [f"{v:.6f}" for v in p] + [f"{v:.6e}" for v in c[rows, cols]]
        buf.write(f"{int(i)}," + ",".join(values) + "\n")
    return buf.getvalue()
