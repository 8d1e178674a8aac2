"""The covariance an ICP solve reports, checked by Monte Carlo on synthetic scans.

Each case draws seeded noise on the source scan many times, registers, and compares the errors
delta = Log(T_true T_hat^-1) (the left perturbation the covariance is defined over) with the predicted
covariances: the summed NEES must lie in its chi-square band, and the sample covariance whitened by the mean
predicted one must have chi-square diagonal entries. Four times the true covariance must fail the same test.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from conftest import reference
from locmap.registration import icp, log_left

RUNS = 120


def _transform(d):
    T = np.eye(d + 1)
    if d == 2:
        a = np.radians(2.0)
        T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        T[:2, 2] = [0.03, -0.02]
    else:
        T[:3, :3] = Rotation.from_rotvec(np.radians(2.0) * np.array([0.6, -0.48, 0.64])).as_matrix()
        T[:3, 3] = [0.03, -0.02, 0.01]
    return T


def _jittered_grid(d, rng, n=8, spacing=0.1):
    axes = np.meshgrid(*[np.arange(n) * spacing for _ in range(d)], indexing="ij")
    grid = np.stack([a.ravel() for a in axes], axis=1) - 0.5 * n * spacing
    return grid + rng.uniform(-0.02, 0.02, grid.shape) + [1.0, 0.5, 0.2][:d]


def _patches(d, rng):
    """Separate flat patches (3-D squares, 2-D segments) with varied normals: a dense target on them, and a
    sampler of fresh points in their interiors for the source."""
    if d == 2:
        normals = np.array([[1, 0], [0, 1], [0.6, 0.8], [-0.8, 0.6], [0.96, -0.28]])
        centres = np.array([[3, 0], [0, 3], [-2, 2.5], [-2.5, -2], [1.5, -3]], dtype=float)
    else:
        normals = np.array(
            [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.6, 0.8, 0], [0, 0.6, 0.8], [0.48, -0.6, 0.64]], dtype=float
        )
        centres = np.array(
            [[3, 0, 0], [0, 3, 0], [0, 0, 3], [-3, 1, 0], [1, -2, -2.5], [-2, -2, 2]], dtype=float
        )
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    bases = [np.linalg.svd(n[None, :])[2][1:] for n in normals]  # in-plane directions of each patch
    u = np.linspace(-0.5, 0.5, 16 if d == 3 else 26)
    grid = np.stack(np.meshgrid(*([u] * (d - 1)), indexing="ij"), -1).reshape(-1, d - 1)
    target = np.vstack([c + grid @ B for c, B in zip(centres, bases, strict=True)])

    def sample(m):
        return np.vstack(
            [c + rng.uniform(-0.4, 0.4, (m, d - 1)) @ B for c, B in zip(centres, bases, strict=True)]
        )

    return target, sample


def _check(errors, covs):
    """True when the NEES sum is inside its 99 % band and the whitened sample covariance's diagonal is inside
    its chi-square 99.9 % band."""
    dof = errors.shape[1]
    nees = sum(e @ np.linalg.solve(P, e) for e, P in zip(errors, covs, strict=True))
    band = chi2.ppf([0.005, 0.995], dof * len(errors))
    L = np.linalg.cholesky(np.mean(covs, axis=0))
    white = np.linalg.solve(L, errors.T)
    diag = np.sum(white**2, axis=1)
    lo, hi = chi2.ppf([0.0005, 0.9995], len(errors))
    return band[0] <= nees <= band[1] and bool(np.all((diag >= lo) & (diag <= hi))), nees / len(errors)


CASES = [(d, m, "numpy") for d in (2, 3) for m in ("p2p", "p2plane", "gicp")]


@pytest.mark.parametrize(
    ("d", "method", "backend"), [*CASES, (3, "p2p", "small_gicp"), (3, "gicp", "small_gicp")]
)
def test_monte_carlo_errors_match_the_predicted_covariance(d, method, backend):
    """small_gicp's covariance is its Hessian taken through the adjoint: the same band must hold."""
    if backend == "small_gicp":
        reference("small_gicp")
    rng = np.random.default_rng(100 * d + len(method))
    T = _transform(d)
    sigma = 0.003
    if method == "p2p":
        target = _jittered_grid(d, rng, n=8 if d == 3 else 20)
    else:
        target, sample = _patches(d, rng)
    errors, covs, converged = [], [], 0
    for _ in range(RUNS):
        clean = target if method == "p2p" else sample(100)
        source = (clean - T[:d, d]) @ T[:d, :d] + rng.normal(0, sigma, clean.shape)  # T^-1 clean, noisy
        gate = 0.05 if method == "p2p" else 0.3
        tol = 1e-9 if backend == "numpy" else 1e-6
        r = icp(source, target, method=method, max_distance=gate, tol_translation=tol, tol_rotation=tol,
                backend=backend)  # fmt: skip
        converged += r.converged
        errors.append(log_left(T @ np.linalg.inv(r.T)))
        covs.append(r.cov)
    # small_gicp now and then stops after a few steps without meeting its tolerance (converged False)
    assert converged == RUNS if backend == "numpy" else converged >= 0.95 * RUNS
    errors, covs = np.array(errors), np.array(covs)
    ok, mean_nees = _check(errors, covs)
    print(f"{method} {backend} {d}-D: mean NEES {mean_nees:.2f} for {errors.shape[1]} dof")
    assert ok, f"mean NEES {mean_nees:.2f} for {errors.shape[1]} dof"
    assert not _check(errors, 4.0 * covs)[0]
