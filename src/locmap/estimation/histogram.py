"""Discrete Bayes: the Bayes update (12.15) and a histogram (grid) Bayes filter over a regular grid.

The belief is a probability per cell of a regular d-dimensional grid (x, y, theta for grid localization, a
cell index along a corridor, ...). Prediction is a shift plus a noise kernel (a convolution, O(cells x
kernel)) or, for small problems, a transition matrix; the update multiplies by a likelihood per cell and
normalizes.
Axes may be periodic (a heading, a ring corridor): their probability wraps around; on a bounded axis the
probability that would leave the grid stays in the border cell, so prediction conserves total probability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._checks import as_vector
from ..errors import InputError

__all__ = ["Grid", "HistogramFilter", "bayes_update", "gaussian_kernel"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


def bayes_update(prior, likelihood) -> np.ndarray:
    """Posterior P(H_i | e) = P(e | H_i) P(H_i) / sum_j P(e | H_j) P(H_j), the Bayes updating rule (12.15b).

    ``prior`` and ``likelihood`` are arrays of one shape over the hypotheses (any shape: a grid is fine);
    neither need be normalized. The likelihood is scaled by its maximum first, so likelihoods of 1e-300
    do not underflow. Raises InputError when the evidence has zero probability under every hypothesis.
    """
    p = _probabilities(prior, "prior")
    like = _probabilities(likelihood, "likelihood", p.shape)
    top = np.max(like)
    joint = p * (like / top) if top > 0.0 else like
    evidence = np.sum(joint)
    if not evidence > 0.0:
        raise InputError("the evidence has zero probability: likelihood * prior is zero for every hypothesis")
    return joint / evidence


@dataclass(frozen=True)
class Grid:
    """A regular grid: cell ``i`` along axis ``a`` spans ``origin[a] + [i, i + 1) * resolution[a]``.

    ``origin (d,)`` is the lower corner of cell 0 and ``resolution (d,)`` the cell sizes, in state units
    (m, rad); ``shape`` the cell counts; ``periodic`` marks axes that wrap around (period
    ``shape[a] * resolution[a]``, e.g. a heading axis with origin -pi and resolution 2 pi / shape).
    """

    origin: np.ndarray
    resolution: np.ndarray
    shape: tuple[int, ...]
    periodic: tuple[bool, ...] | None = None

    def __post_init__(self):
        shape = tuple(np.atleast_1d(np.asarray(self.shape)).tolist())
        if not shape or not all(isinstance(s, int) and s >= 1 for s in shape):
            raise InputError(f"shape must be positive integers, got {self.shape!r}")
        d = len(shape)
        origin = as_vector(np.atleast_1d(self.origin), "origin", d)
        res = as_vector(np.atleast_1d(self.resolution), "resolution", d)
        if np.any(res <= 0.0):
            raise InputError(f"resolution must be positive, got {res}")
        periodic = (
            (False,) * d if self.periodic is None else tuple(bool(p) for p in np.atleast_1d(self.periodic))
        )
        if len(periodic) != d:
            raise InputError(f"periodic must have {d} entries, got {len(periodic)}")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "periodic", periodic)

    @property
    def ndim(self) -> int:
        return len(self.shape)

    def centers(self, axis: int) -> np.ndarray:
        """Cell centres along ``axis``, ``(shape[axis],)``, in state units."""
        return self.origin[axis] + (np.arange(self.shape[axis]) + 0.5) * self.resolution[axis]

    def points(self) -> np.ndarray:
        """The centre of every cell, ``shape + (d,)``: evaluate a likelihood on it for a likelihood grid."""
        return np.stack(np.meshgrid(*(self.centers(a) for a in range(self.ndim)), indexing="ij"), axis=-1)

    def period(self, axis: int) -> float:
        """The extent of ``axis``, shape * resolution (the period of a periodic axis)."""
        return self.shape[axis] * self.resolution[axis]


def gaussian_kernel(grid: Grid, std) -> tuple[np.ndarray, ...]:
    """A separable noise kernel: per axis, N(0, std^2) sampled at the cell offsets out to 4 sigma, normalized,
    with the variance std^2 kept exactly.

    ``std (d,)`` in state units; an axis with std 0 gets no spread. Sampling loses variance where std is
    below about a cell (the samples at +-1 cell are then tiny: 1e-6 of the centre at std = 0.2 cells): the
    mass missing from the variance moves from the centre tap to the two neighbours, so that a series of
    small blurs (a motion applied often) spreads the belief as their summed variance says. Returns d
    odd-sized 1-D kernels, the form ``HistogramFilter.predict`` convolves axis by axis (``np.multiply.outer``
    of them is the full kernel).
    """
    std = as_vector(np.atleast_1d(std), "std", grid.ndim)
    if np.any(std < 0.0):
        raise InputError(f"std must be non-negative, got {std}")
    axes = []
    for a in range(grid.ndim):
        s = std[a] / grid.resolution[a]
        if not s > 0:
            axes.append(np.ones(1))
            continue
        half = int(np.ceil(4.0 * s))
        k = np.arange(-half, half + 1)
        g = np.exp(-0.5 * (k / s) ** 2)
        g /= g.sum()
        missing = s * s - g @ (k * k)
        if missing > 0.0:
            move = min(missing, g[half])
            g[half] -= move
            g[half - 1] += 0.5 * move
            g[half + 1] += 0.5 * move
        axes.append(g)
    return tuple(axes)


@dataclass(frozen=True)
class HistogramFilter:
    """A belief over the cells of ``grid``: ``belief`` has ``grid.shape`` and sums to one.

    Each step returns a new filter. Construction normalizes a non-negative array.
    """

    grid: Grid
    belief: np.ndarray

    def __post_init__(self):
        if not isinstance(self.grid, Grid):
            raise InputError(f"grid must be a Grid, got {type(self.grid).__name__}")
        p = _probabilities(self.belief, "belief", self.grid.shape)
        if not np.sum(p) > 0.0:
            raise InputError("belief is zero everywhere")
        object.__setattr__(self, "belief", p / np.sum(p))

    @classmethod
    def uniform(cls, grid: Grid) -> HistogramFilter:
        """Every cell equally likely."""
        return cls(grid, np.ones(grid.shape))

    def predict(self, shift, kernel=None) -> HistogramFilter:
        """Predict a motion ``shift (d,)`` [state units] plus noise: p'(x') = sum_x K(x' - x - shift) p(x).

        The shift may be fractional: it is split linearly between the two nearest cell offsets. ``kernel`` is
        the noise: a non-negative d-D array of odd size per axis centred on offset 0, or a separable kernel
        given as d such 1-D arrays (as ``gaussian_kernel`` makes; convolved axis by axis, much cheaper); it
        is normalized here, and None means no noise. Periodic axes wrap; on bounded axes probability leaving
        the grid piles up in the border cell, so the total stays one.
        """
        g = self.grid
        s = as_vector(np.atleast_1d(shift), "shift", g.ndim) / g.resolution
        whole = np.floor(s).astype(int)
        kernel, separable = _noise(kernel, g.ndim, s - whole)
        half = np.array([len(k) for k in kernel] if separable else kernel.shape) // 2
        p = self.belief
        pad = []
        for a in range(g.ndim):
            if g.periodic[a]:
                p = np.roll(p, whole[a] % g.shape[a], axis=a)
                pad.append(0)
            else:
                # beyond shape + half cells every cell has already reached the border
                whole[a] = int(np.clip(whole[a], -(g.shape[a] + half[a]), g.shape[a] + half[a]))
                pad.append(abs(whole[a]) + half[a])
        p = np.pad(p, [(w, w) for w in pad])
        for a in range(g.ndim):
            if not g.periodic[a]:
                p = np.roll(p, whole[a], axis=a)
        # 'wrap' is the circular convolution on periodic axes; the zero padding keeps bounded ones linear
        if separable:
            for a, k in enumerate(kernel):
                p = ndimage.convolve1d(p, k, axis=a, mode="wrap")
        else:
            p = ndimage.convolve(p, kernel, mode="wrap")
        for a in range(g.ndim):
            if pad[a]:
                p = _fold(p, a, pad[a], g.shape[a])
        return _trusted(g, p)

    def predict_matrix(self, T) -> HistogramFilter:
        """Prediction by a transition matrix: p' = T p, ``T[i, j] = P(x_{k+1} = i | x_k = j)``.

        ``T`` is ``(N, N)`` with N the number of cells (the belief flattened in C order); its columns must
        sum to one. For small problems: the cost is O(N^2).
        """
        n = int(np.prod(self.grid.shape))
        T = _probabilities(T, "T", (n, n))
        if not np.allclose(T.sum(axis=0), 1.0, atol=1e-9):
            raise InputError("T must have columns summing to one (T[i, j] = P(i | j))")
        return _trusted(self.grid, (T @ self.belief.ravel()).reshape(self.grid.shape))

    def update(self, likelihood) -> HistogramFilter:
        """Update (12.15b): the belief times ``likelihood`` (P(z | cell), ``grid.shape``), normalized."""
        return _trusted(self.grid, bayes_update(self.belief, likelihood))

    def mean(self) -> np.ndarray:
        """Mean cell centre ``(d,)``; on a periodic axis the circular mean, in [origin, origin + period)."""
        g = self.grid
        out = np.empty(g.ndim)
        for a in range(g.ndim):
            m = self._marginal(a)
            c = g.centers(a)
            if g.periodic[a]:
                L = g.period(a)
                phi = 2.0 * np.pi * (c - g.origin[a]) / L
                ang = np.arctan2(m @ np.sin(phi), m @ np.cos(phi)) % (2.0 * np.pi)
                x = g.origin[a] + L * ang / (2.0 * np.pi)
                out[a] = x - L if x >= g.origin[a] + L else x  # ang may round up to 2 pi
            else:
                out[a] = m @ c
        return out

    def mode(self) -> np.ndarray:
        """Centre ``(d,)`` of the most probable cell (the first one on ties)."""
        idx = np.unravel_index(np.argmax(self.belief), self.grid.shape)
        return np.array([self.grid.centers(a)[i] for a, i in enumerate(idx)])

    def cov(self) -> np.ndarray:
        """Covariance ``(d, d)`` of the cell-centre distribution.

        On periodic axes the deviations from the circular mean are wrapped to half a period and recentred on
        their mean, so a belief straddling the seam has the covariance of its unwrapped cells. The spread
        within a cell (res^2 / 12 for a uniform one) is not included.
        """
        g = self.grid
        mean = self.mean()
        dev = []
        for a in range(g.ndim):
            d = g.centers(a) - mean[a]
            if g.periodic[a]:
                L = g.period(a)
                d = (d + 0.5 * L) % L - 0.5 * L
                d -= self._marginal(a) @ d
            dev.append(d)
        out = np.empty((g.ndim, g.ndim))
        for a in range(g.ndim):
            out[a, a] = self._marginal(a) @ dev[a] ** 2
            for b in range(a + 1, g.ndim):
                other = tuple(i for i in range(g.ndim) if i not in (a, b))
                out[a, b] = out[b, a] = dev[a] @ self.belief.sum(axis=other) @ dev[b]
        return out

    def _marginal(self, axis: int) -> np.ndarray:
        return self.belief.sum(axis=tuple(i for i in range(self.grid.ndim) if i != axis))


def _trusted(grid: Grid, belief: np.ndarray) -> HistogramFilter:
    """Build without validation, for beliefs valid by construction."""
    h = object.__new__(HistogramFilter)
    object.__setattr__(h, "grid", grid)
    object.__setattr__(h, "belief", belief)
    return h


def _probabilities(value, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if shape is not None and a.shape != tuple(shape):
        raise InputError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if a.size == 0:
        raise InputError(f"{name} is empty")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise InputError(f"{name} must be finite and non-negative")
    return a


def _noise(kernel, d: int, frac: np.ndarray) -> tuple[np.ndarray | list[np.ndarray], bool]:
    """The normalized noise kernel with the fractional shift folded in, and whether it is separable
    (then a list of d 1-D kernels, else one d-D array). None is the separable no-noise kernel."""
    if kernel is None:
        kernel = [np.ones(1)] * d
    if isinstance(kernel, list | tuple) and kernel and all(np.ndim(k) == 1 for k in kernel):
        if len(kernel) != d:
            raise InputError(f"a separable kernel needs {d} 1-D arrays, got {len(kernel)}")
        return [_taps(_kernel(k, 1), 0, f) for k, f in zip(kernel, frac, strict=True)], True
    k = _kernel(kernel, d)
    for a, f in enumerate(frac):
        k = _taps(k, a, f)
    return k, False


def _taps(k: np.ndarray, axis: int, f: float) -> np.ndarray:
    """``k`` convolved along ``axis`` with the taps (1 - f) at offset 0 and f at +1 (unchanged if f = 0)."""
    if f == 0.0:
        return k
    k = np.pad(k, [(1, 1) if i == axis else (0, 0) for i in range(k.ndim)])
    return (1.0 - f) * k + f * np.roll(k, 1, axis=axis)


def _kernel(kernel, d: int) -> np.ndarray:
    k = _probabilities(kernel, "kernel")
    if k.ndim != d or any(n % 2 == 0 for n in k.shape):
        raise InputError(f"kernel must be a {d}-D array of odd size per axis, got shape {k.shape}")
    if not np.sum(k) > 0.0:
        raise InputError("kernel is zero everywhere")
    return k / np.sum(k)


def _fold(p: np.ndarray, axis: int, pad: int, n: int) -> np.ndarray:
    """Crop ``pad`` cells from both ends of ``axis``, adding their mass to the border cells."""
    p = np.moveaxis(p, axis, 0)
    out = p[pad : pad + n].copy()
    out[0] += p[:pad].sum(axis=0)
    out[-1] += p[pad + n :].sum(axis=0)
    return np.moveaxis(out, 0, axis)
