"""The batched weighted least squares against ``multilaterate`` per epoch, and the ragged-to-dense helper."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.datasets import load_recording
from locmap.errors import InputError
from locmap.positioning.multilateration import multilaterate
from locmap.positioning.multilateration_batch import dense, multilaterate_batch


def test_batch_equals_multilaterate_per_epoch(data):
    s = load_recording("android2023", data_dir=data)["pseudoranges"]
    sat, rho, sig = dense(s.offsets, s.ragged["sat_xyz"], s.ragged["pseudorange"], s.ragged["sigma"])
    assert sat.shape == (len(s), int(np.diff(s.offsets).max()), 3)
    rho[2, 3:] = np.nan  # epoch 2 keeps 3 pseudoranges: unsolvable
    b = multilaterate_batch(sat, rho, sig)
    for i in range(len(s)):
        if i == 2:
            assert np.all(np.isnan(b.x[i])) and np.all(np.isnan(b.cov[i]))
            continue
        r = s.row(i)
        f = multilaterate(r["sat_xyz"], r["pseudorange"], r["sigma"], earth_rotation=True)
        np.testing.assert_allclose(b.x[i], f.x, atol=1e-6)
        np.testing.assert_allclose(b.cov[i], f.cov, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(b.residuals[i, : len(r["pseudorange"])], f.residuals, atol=1e-6)
        assert np.all(np.isnan(b.residuals[i, len(r["pseudorange"]) :]))


def test_batch_input_errors():
    with pytest.raises(InputError, match="satellites must be"):
        multilaterate_batch(np.zeros((2, 5, 2)), np.zeros((2, 5)), np.ones((2, 5)))
    with pytest.raises(InputError, match="sigma must be positive"):
        multilaterate_batch(np.ones((1, 5, 3)), np.zeros((1, 5)), np.zeros((1, 5)))
