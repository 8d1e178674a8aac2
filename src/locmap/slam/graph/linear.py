"""Sparse symmetric positive definite solves with CHOLMOD (through cvxopt), for the graph solver and its
initializations.

Measured on H of M3500 (n = 10497) and sphere2500 (n = 14994), one factorization and solve: scipy splu
COLAMD 83 / 905 ms, splu symmetric mode with MMD(H + H^T) 59 / 307 ms, spsolve 80 / 711 ms, CHOLMOD through
cvxopt 58 / 147 ms (a numeric refactorization with its symbolic analysis reused 13 / 120 ms), qdldl 50 /
626 ms, cholespy 99 / 439 ms. CHOLMOD is the only one whose symbolic analysis a solver can keep.
"""

from __future__ import annotations

import cvxopt
import numpy as np
import scipy.sparse as sp
from cvxopt import cholmod

__all__ = ["lower_matrix", "solve_factor", "spd_solve"]


def lower_matrix(A) -> cvxopt.spmatrix:
    """The lower triangle of the symmetric scipy sparse matrix ``A`` as a cvxopt matrix."""
    L = sp.tril(A, format="coo")
    return cvxopt.spmatrix(L.data.tolist(), L.row.tolist(), L.col.tolist(), L.shape)


def spd_solve(A, b: np.ndarray) -> np.ndarray:
    """x of A x = b for a symmetric positive definite scipy sparse ``A`` (n, n), ``b`` (n,) or (n, k)."""
    M = lower_matrix(A)
    F = cholmod.symbolic(M, uplo="L")
    cholmod.numeric(M, F)
    return solve_factor(F, b)


def solve_factor(F, b: np.ndarray) -> np.ndarray:
    """x of A x = b, ``b`` (n,) or (n, k), with CHOLMOD's numeric factor ``F`` of A."""
    x = cvxopt.matrix(np.asfortranarray(b, dtype=float).reshape(len(b), -1))
    cholmod.solve(F, x)
    return np.array(x).reshape(b.shape)
