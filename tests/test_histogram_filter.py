"""The histogram filter against transition matrices built cell by cell, mass conservation, and its moments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.histogram import Grid, HistogramFilter, gaussian_kernel


def _transition(shape, periodic, kernel, shift_cells):
    """T[i, j] = P(cell i | cell j) for x' = x + shift + noise, by enumerating every source cell, kernel
    offset and the two cells a fractional shift splits between; bounded axes clamp to the border."""
    shape = tuple(shape)
    kernel = np.asarray(kernel, dtype=float)
    kernel = kernel / kernel.sum()
    whole = np.floor(shift_cells).astype(int)
    frac = np.asarray(shift_cells) - whole
    n = int(np.prod(shape))
    T = np.zeros((n, n))
    half = np.array(kernel.shape) // 2
    for j in itertools.product(*(range(s) for s in shape)):
        for o in itertools.product(*(range(s) for s in kernel.shape)):
            for corner in itertools.product((0, 1), repeat=len(shape)):
                p = kernel[o] * np.prod([f if c else 1.0 - f for c, f in zip(corner, frac, strict=True)])
                if p == 0.0:
                    continue
                dest = []
                for a in range(len(shape)):
                    x = j[a] + whole[a] + corner[a] + o[a] - half[a]
                    dest.append(x % shape[a] if periodic[a] else min(max(x, 0), shape[a] - 1))
                T[np.ravel_multi_index(dest, shape), np.ravel_multi_index(j, shape)] += p
    return T


def test_cyclic_corridor_against_the_matrix_computation():
    """A ring corridor of 10 cells with doors at 0, 3 and 7; the robot senses, moves one cell, senses ...
    Each step equals p <- diag(L) T p / sum, with T built cell by cell."""
    grid = Grid(origin=[0.0], resolution=[1.0], shape=(10,), periodic=(True,))
    doors = np.zeros(10, bool)
    doors[[0, 3, 7]] = True
    see_door = np.where(doors, 0.8, 0.1)
    see_wall = 1.0 - see_door
    kernel = np.array([0.1, 0.8, 0.1])
    T = _transition((10,), (True,), kernel, np.array([1.0]))
    f = HistogramFilter.uniform(grid)
    p = np.full(10, 0.1)
    for z in [see_door, see_wall, see_wall, see_door, see_wall, see_wall, see_wall, see_door]:
        f = f.update(z)
        p = z * p / np.sum(z * p)
        assert np.allclose(f.belief, p, rtol=1e-12, atol=1e-15)
        f = f.predict([1.0], kernel)
        p = T @ p
        assert np.allclose(f.belief, p, rtol=1e-12, atol=1e-15)
    assert f.mode()[0] == np.argmax(p) + 0.5


@pytest.mark.parametrize("shift", [2.5, -3.25, 13.0, 0.0])
@pytest.mark.parametrize("periodic", [True, False])
def test_1d_predict_equals_the_transition_matrix(shift, periodic):
    rng = np.random.default_rng(1)
    grid = Grid([-1.0], [0.5], (12,), (periodic,))
    kernel = rng.random(5)
    f = HistogramFilter(grid, rng.random(12))
    T = _transition((12,), (periodic,), kernel, np.array([shift / 0.5]))
    assert np.allclose(f.predict([shift], kernel).belief, T @ f.belief, rtol=1e-12, atol=1e-15)
    assert np.allclose(f.predict([shift], (kernel,)).belief, T @ f.belief, rtol=1e-12, atol=1e-15)
    assert np.allclose(f.predict_matrix(T).belief, T @ f.belief, rtol=1e-12, atol=1e-15)


def test_a_kernel_wider_than_a_periodic_axis_wraps_several_times():
    grid = Grid([0.0], [1.0], (4,), (True,))
    kernel = np.random.default_rng(2).random(15)
    f = HistogramFilter(grid, [0.1, 0.2, 0.3, 0.4])
    T = _transition((4,), (True,), kernel, np.array([1.5]))
    assert np.allclose(f.predict([1.5], kernel).belief, T @ f.belief, rtol=1e-12)


def test_2d_predict_with_a_full_kernel_equals_the_transition_matrix():
    """One periodic and one bounded axis, a non-separable kernel and a fractional shift."""
    rng = np.random.default_rng(3)
    grid = Grid([0.0, 0.0], [0.2, 0.1], (6, 5), (True, False))
    kernel = rng.random((3, 5))
    f = HistogramFilter(grid, rng.random((6, 5)))
    shift = np.array([0.5, -0.27])
    T = _transition((6, 5), (True, False), kernel, shift / grid.resolution)
    got = f.predict(shift, kernel).belief
    assert np.allclose(got.ravel(), T @ f.belief.ravel(), rtol=1e-12, atol=1e-15)


def test_separable_2d_predict_is_the_kronecker_product():
    grid = Grid([0.0, 0.0], [1.0, 1.0], (7, 6), (False, True))
    kx, ky = np.array([0.2, 0.5, 0.3]), np.array([0.1, 0.2, 0.4, 0.2, 0.1])
    Tx = _transition((7,), (False,), kx, np.array([2.3]))
    Ty = _transition((6,), (True,), ky, np.array([-1.6]))
    f = HistogramFilter(grid, np.random.default_rng(4).random((7, 6)))
    got = f.predict([2.3, -1.6], np.multiply.outer(kx, ky)).belief
    assert np.allclose(got.ravel(), np.kron(Tx, Ty) @ f.belief.ravel(), rtol=1e-12, atol=1e-15)


def test_predict_conserves_mass_on_an_x_y_theta_grid():
    grid = Grid([0.0, 0.0, -np.pi], [0.1, 0.1, 2 * np.pi / 12], (20, 15, 12), (False, False, True))
    f = HistogramFilter(grid, np.random.default_rng(5).random(grid.shape))
    kernel = gaussian_kernel(grid, [0.15, 0.05, 0.3])
    for shift in ([0.73, -0.4, 1.0], [-5.0, 0.05, -7.0], [100.0, 100.0, 0.0]):
        g = f.predict(shift, kernel)
        assert g.belief.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(g.belief >= 0.0)
    # everything pushed off the far x edge lands in the last x cell, whatever the distance
    far = f.predict([100.0, 0.0, 0.0], kernel).belief
    assert far[-1].sum() == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(far, f.predict([3.0, 0.0, 0.0], kernel).belief, atol=1e-15)


def test_a_shift_off_the_edge_clamps_to_the_border_cell():
    grid = Grid([0.0], [1.0], (10,))
    delta = np.zeros(10)
    delta[7] = 1.0
    out = HistogramFilter(grid, delta).predict([5.0]).belief
    assert out[9] == 1.0 and out.sum() == 1.0


def test_mean_mode_cov_on_bounded_axes_equal_weighted_sums():
    rng = np.random.default_rng(6)
    grid = Grid([1.0, -2.0, 0.5], [0.25, 0.5, 0.1], (8, 6, 5))
    f = HistogramFilter(grid, rng.random(grid.shape) ** 4)
    pts = grid.points().reshape(-1, 3)
    w = f.belief.ravel()
    assert np.allclose(f.mean(), w @ pts, rtol=1e-12)
    assert np.allclose(f.cov(), np.cov(pts.T, aweights=w, bias=True), rtol=1e-10, atol=1e-14)
    assert np.allclose(f.mode(), pts[np.argmax(w)])
    assert grid.centers(0)[0] == 1.125 and grid.centers(1)[-1] == 0.75


def test_circular_mean_and_cov_on_a_heading_axis():
    """Cells of pi/4 from -pi: centres -7pi/8 (weight 1/4) and 7pi/8 (weight 3/4). The resultant gives
    the mean pi - atan(0.5 tan(pi/8)); the covariance equals that of the unwrapped centres 7pi/8, 9pi/8."""
    grid = Grid([0.0, -np.pi], [1.0, np.pi / 4], (2, 8), (False, True))
    belief = np.zeros((2, 8))
    belief[0, 0], belief[1, 7] = 0.25, 0.75
    f = HistogramFilter(grid, belief)
    mean = f.mean()
    assert mean[0] == pytest.approx(0.5 * 0.25 + 1.5 * 0.75)
    assert mean[1] == pytest.approx(np.pi - np.arctan(0.5 * np.tan(np.pi / 8)), abs=1e-12)
    unwrapped = np.array([[0.5, 9 * np.pi / 8], [1.5, 7 * np.pi / 8]])
    assert np.allclose(f.cov(), np.cov(unwrapped.T, aweights=[0.25, 0.75], bias=True), rtol=0, atol=1e-14)
    even = HistogramFilter(grid, np.where(belief > 0, 1.0, 0.0)).mean()
    assert even[1] == pytest.approx(-np.pi, abs=1e-12)


def test_gaussian_kernel_has_the_requested_variance():
    grid = Grid([0.0, 0.0], [0.1, 0.5], (10, 10))
    kx, ky = gaussian_kernel(grid, [0.3, 0.0])
    assert kx.shape == (25,) and ky.shape == (1,) and kx.sum() == pytest.approx(1.0)
    offsets = (np.arange(25) - 12) * 0.1
    assert kx @ offsets == pytest.approx(0.0, abs=1e-15)
    assert kx @ offsets**2 == pytest.approx(0.3**2, rel=2e-3)


def test_separable_kernel_equals_its_full_outer_product():
    grid = Grid([0.0, 0.0, -np.pi], [0.1, 0.2, np.pi / 6], (9, 7, 12), (False, True, True))
    f = HistogramFilter(grid, np.random.default_rng(7).random(grid.shape))
    parts = gaussian_kernel(grid, [0.12, 0.3, 0.4])
    full = np.multiply.outer(np.multiply.outer(parts[0], parts[1]), parts[2])
    shift = [0.33, -0.5, 2.0]
    assert np.allclose(f.predict(shift, parts).belief, f.predict(shift, full).belief, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Grid([0.0], [0.0], (3,)), "resolution"),
        (lambda: Grid([0.0, 0.0], [1.0], (3, 3)), "resolution"),
        (lambda: Grid([0.0], [1.0], (0,)), "shape"),
        (lambda: Grid([0.0], [1.0], (3,), (True, False)), "periodic"),
        (lambda: HistogramFilter(Grid([0.0], [1.0], (3,)), [1.0, 1.0]), "belief must have shape"),
        (lambda: HistogramFilter(Grid([0.0], [1.0], (3,)), [0.0, 0.0, 0.0]), "zero everywhere"),
        (lambda: HistogramFilter.uniform(Grid([0.0], [1.0], (3,))).predict([1.0], [0.5, 0.5]), "odd size"),
        (lambda: HistogramFilter.uniform(Grid([0.0], [1.0], (3,))).predict([1.0, 2.0]), "shift"),
        (
            lambda: HistogramFilter.uniform(Grid([0.0] * 2, [1.0] * 2, (3, 3))).predict([0, 0], [[1.0]]),
            "separable",
        ),
        (
            lambda: HistogramFilter.uniform(Grid([0.0], [1.0], (2,))).predict_matrix(np.eye(2) * 0.5),
            "columns",
        ),
        (lambda: HistogramFilter.uniform(Grid([0.0], [1.0], (2,))).update([1.0, 1.0, 1.0]), "likelihood"),
    ],
)
def test_bad_inputs_raise(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_gaussian_kernel_keeps_the_variance_of_a_blur_narrower_than_a_cell():
    """Sampled at the cell offsets, N(0, (0.2 cell)^2) would be one tap (variance 1e-6 of the asked one);
    the kernel keeps std^2 exactly, so 50 such blurs spread a point mass as one blur of sqrt(50) std."""
    grid = Grid([0.0], [0.2], (201,))
    for std in (0.01, 0.04, 0.1, 0.19, 0.3, 0.6):
        (k,) = gaussian_kernel(grid, [std])
        offsets = (np.arange(len(k)) - len(k) // 2) * 0.2
        assert k.sum() == pytest.approx(1.0, abs=1e-15) and np.all(k >= 0.0)
        assert k @ offsets == pytest.approx(0.0, abs=1e-15)
        assert k @ offsets**2 == pytest.approx(std**2, rel=1e-12)
    belief = np.zeros(201)
    belief[100] = 1.0
    f = HistogramFilter(grid, belief)
    (k,) = gaussian_kernel(grid, [0.04])
    for _ in range(50):
        f = f.predict([0.0], [k])
    assert f.cov()[0, 0] == pytest.approx(50 * 0.04**2, rel=1e-9)
