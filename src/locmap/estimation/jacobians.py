"""Finite-difference Jacobians, and a check of a model's analytic Jacobians against them.

Every analytic Jacobian in locmap is tested with ``check_jacobians``: the motion model's (F, G) =
(df/dx, df/du) of (12.35a) and the measurement model's H = dh/dx of (12.35b).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .interfaces import normalize, residual

__all__ = ["JacobianCheck", "check_jacobians", "numerical_jacobian"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


_EPS_SCALE = np.finfo(float).eps ** (1.0 / 3.0)  # optimal step of central differences, relative to |x|


def numerical_jacobian(fun, x, eps=None, diff=None) -> np.ndarray:
    """d fun / dx at ``x`` by central differences, ``(k, n)`` for ``fun: (n,) -> (k,)``.

    ``eps`` is the step, a scalar or ``(n,)``; by default ``eps_machine^(1/3) * max(1, |x_i|)``, which
    balances truncation (O(eps^2)) against rounding error. ``diff(a, b)`` computes ``a - b`` of two outputs:
    pass an angle-wrapping residual when ``fun`` returns angles, so a step across +-pi does not jump by 2 pi.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise InputError(f"x must be a 1-D array, got shape {x.shape}")
    n = x.shape[0]
    if eps is None:
        steps = _EPS_SCALE * np.maximum(1.0, np.abs(x))
    else:
        steps = np.broadcast_to(np.asarray(eps, dtype=float), (n,))
        if not np.all(steps > 0.0):
            raise InputError("eps must be positive")
    columns = []
    for i in range(n):
        dx = np.zeros(n)
        dx[i] = steps[i]
        plus = np.asarray(fun(x + dx), dtype=float)
        minus = np.asarray(fun(x - dx), dtype=float)
        delta = plus - minus if diff is None else np.asarray(diff(plus, minus), dtype=float)
        columns.append(delta / (2.0 * steps[i]))
    if columns and columns[0].ndim != 1:
        raise InputError(f"the function must return a 1-D array, got shape {columns[0].shape}")
    return np.stack(columns, axis=-1) if columns else np.zeros((0, 0))


@dataclass(frozen=True)
class JacobianCheck:
    """Analytic against finite-difference Jacobians.

    ``max_abs_error`` is the largest entry of |analytic - numerical|; ``max_rel_error`` that error divided by
    the largest entry of the numerical Jacobian it belongs to (by 1 if that is zero); ``worst`` names the
    worst entry (e.g. "G[1, 0]");
    ``passed`` is True when every entry satisfies |analytic - numerical| <= atol + rtol * |numerical|.
    """

    max_abs_error: float
    max_rel_error: float
    worst: str
    passed: bool


def check_jacobians(model, x, u=None, atol: float = 1e-6, rtol: float = 1e-5) -> JacobianCheck:
    """Compare a model's analytic Jacobians with central differences at ``x`` (and ``u``).

    With ``u`` the model is a motion model and both F = df/dx and G = df/du of ``model.jacobians(x, u)`` are
    checked (differences of states wrapped by the model's ``normalize``); without ``u`` it is a measurement
    model and H = ``model.jacobian(x)`` is checked (differences wrapped by the model's ``residual``).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise InputError(f"x must be a 1-D array, got shape {x.shape}")
    if u is None:
        if not hasattr(model, "h") or not hasattr(model, "jacobian"):
            raise InputError("without u, model must be a measurement model with h(x) and jacobian(x)")
        pairs = [
            ("H", model.jacobian(x), numerical_jacobian(model.h, x, diff=lambda a, b: residual(model, a, b)))
        ]
    else:
        u = np.asarray(u, dtype=float)
        if u.ndim != 1:
            raise InputError(f"u must be a 1-D array, got shape {u.shape}")
        if not hasattr(model, "f") or not hasattr(model, "jacobians"):
            raise InputError("with u, model must be a motion model with f(x, u) and jacobians(x, u)")
        state_diff = lambda a, b: normalize(model, a - b)
        F, G = model.jacobians(x, u)
        pairs = [
            ("F", F, numerical_jacobian(lambda xx: model.f(xx, u), x, diff=state_diff)),
            ("G", G, numerical_jacobian(lambda uu: model.f(x, uu), u, diff=state_diff)),
        ]
    return _compare(pairs, atol, rtol)


def _compare(pairs, atol: float, rtol: float) -> JacobianCheck:
    max_abs, max_rel, worst, passed = 0.0, 0.0, "", True
    for name, analytic, numerical in pairs:
        analytic = np.asarray(analytic, dtype=float)
        if analytic.shape != numerical.shape:
            raise InputError(f"analytic {name} has shape {analytic.shape}, expected {numerical.shape}")
        err = np.abs(analytic - numerical)
        if err.size == 0:
            continue
        passed = passed and bool(np.all(err <= atol + rtol * np.abs(numerical)))
        idx = np.unravel_index(int(np.argmax(err)), err.shape)
        if err[idx] >= max_abs:
            max_abs = float(err[idx])
            worst = f"{name}[{', '.join(str(int(i)) for i in idx)}]"
        scale = float(np.max(np.abs(numerical)))
        max_rel = max(max_rel, float(err[idx]) / scale if scale > 0.0 else float(err[idx]))
    return JacobianCheck(max_abs_error=max_abs, max_rel_error=max_rel, worst=worst, passed=passed)
