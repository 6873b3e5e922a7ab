"""Legendre-Gauss node mathematics: nodes, weights, barycentric weights, D and integration.

Every function here is pure and cached by order. Arrays returned are read-only.

Notation
--------
K : number of Legendre-Gauss (LG) collocation nodes in one interval.
The *support points* of the state polynomial are ``{tau_0 = -1, tau_1 .. tau_K}``:
the interval start plus the K LG nodes (Benson et al. 2006, "Direct trajectory
optimization and costate estimation via an orthogonal collocation method", JGCD 29(6)).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt
from numpy.polynomial import legendre

__all__ = [
    "lg_nodes",
    "barycentric_weights",
    "differentiation_matrix",
    "point_differentiation_matrix",
    "support_points",
    "lagrange_matrix",
    "integration_matrix",
]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_order(k: int) -> int:
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise ValueError(f"number of LG nodes must be an integer >= 1 (got {k!r})")
    return int(k)


@lru_cache(maxsize=128)
def _lg(k: int) -> tuple[np.ndarray, np.ndarray]:
    tau, w = legendre.leggauss(k)
    return _frozen(tau), _frozen(w)


def lg_nodes(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss nodes and quadrature weights on [-1, 1].

    Parameters
    ----------
    k : int
        Number of nodes, ``k >= 1``.

    Returns
    -------
    tau : ndarray, shape (k,)
        The roots of the Legendre polynomial P_k, ascending.
    w : ndarray, shape (k,)
        Gauss weights; the rule is exact for polynomials of degree <= 2k - 1.
    """
    return _lg(_check_order(k))


def barycentric_weights(points: np.ndarray) -> np.ndarray:
    """Barycentric weights ``w_j = 1 / prod_{m != j} (x_j - x_m)`` of distinct points.

    Scaled by the largest magnitude (the scale cancels in every barycentric formula).
    """
    x = np.asarray(points, dtype=float)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    # Products of differences can under/overflow for large n; the 4/(b-a) capacity scaling of
    # Berrut & Trefethen (2004) is unnecessary on [-1, 1] for the orders used here (< 100).
    w = 1.0 / np.prod(diff, axis=1)
    scaled: np.ndarray = w / np.max(np.abs(w))
    return scaled


def _support(k: int) -> np.ndarray:
    tau, _ = lg_nodes(k)
    return np.concatenate(([-1.0], tau))


def point_differentiation_matrix(points: np.ndarray) -> np.ndarray:
    """Square matrix ``D[i, j] = l_j'(x_i)`` of the Lagrange basis over distinct ``points``.

    Barycentric form (Berrut & Trefethen 2004, eq. 9.4) with the negative-sum trick for the
    diagonal (Baltensperger & Trummer 2003), so that every row sums to exactly zero.

    Returns
    -------
    D : ndarray, shape (n, n)
    """
    x = np.asarray(points, dtype=float)
    bw = barycentric_weights(x)
    n = x.size
    dx = x[:, None] - x[None, :]
    np.fill_diagonal(dx, 1.0)
    d: np.ndarray = (bw[None, :] / bw[:, None]) / dx
    np.fill_diagonal(d, 0.0)
    d[np.arange(n), np.arange(n)] = -d.sum(axis=1)
    return d


@lru_cache(maxsize=128)
def _dmat(k: int) -> np.ndarray:
    return _frozen(point_differentiation_matrix(_support(k))[1:, :])


def support_points(k: int) -> np.ndarray:
    """The state support points ``{-1, tau_1, .., tau_K}``, shape (k + 1,)."""
    return _support(_check_order(k))


def differentiation_matrix(k: int) -> np.ndarray:
    """The K x (K+1) Gauss pseudospectral differentiation matrix.

    ``D[i, j] = dL_j/dtau (tau_{i+1})``: row i is the derivative at LG node i of the
    Lagrange basis over the support points ``{-1, tau_1, .., tau_K}``, built in barycentric
    form. ``D @ X`` differentiates any polynomial of degree <= K sampled at the support
    points exactly.

    Returns
    -------
    D : ndarray, shape (k, k + 1)
    """
    return _dmat(_check_order(k))


def lagrange_matrix(points: npt.ArrayLike, x: npt.ArrayLike) -> np.ndarray:
    """Matrix ``L[i, j] = l_j(x_i)`` of the Lagrange basis over ``points``, evaluated at ``x``.

    Evaluated in barycentric form (second kind); exact at the points themselves.

    Parameters
    ----------
    points : ndarray, shape (n,)
    x : ndarray, shape (m,)

    Returns
    -------
    L : ndarray, shape (m, n)
    """
    pts = np.asarray(points, dtype=float)
    xx = np.atleast_1d(np.asarray(x, dtype=float))
    bw = barycentric_weights(pts)
    diff = xx[:, None] - pts[None, :]
    exact = diff == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = bw[None, :] / diff
        mat: np.ndarray = terms / terms.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    mat[rows] = exact[rows].astype(float)
    return mat


@lru_cache(maxsize=128)
def _imat(k: int) -> np.ndarray:
    tau, _ = lg_nodes(k)
    # A[i, j] = integral_{-1}^{tau_i} l_j(s) ds for the Lagrange basis l_j over the LG nodes;
    # each integral of a degree k-1 polynomial is done exactly by k-point Gauss quadrature.
    s, ws = lg_nodes(k)
    a = np.empty((k + 1, k))
    ends = np.concatenate((tau, [1.0]))
    for i, b in enumerate(ends):
        half = (b + 1.0) / 2.0
        pts = -1.0 + half * (s + 1.0)
        a[i] = half * (ws @ lagrange_matrix(tau, pts))
    return _frozen(a)


def integration_matrix(k: int) -> np.ndarray:
    """Integration matrix on the LG nodes, used for the error estimate.

    ``A[i, j] = integral_{-1}^{tau_i} l_j(s) ds`` for the Lagrange basis over the k LG
    nodes, i = 0..k-1 the nodes and row k the end point tau = 1 (that row equals the Gauss
    weights). ``x(tau_i) = x(-1) + A @ f`` integrates a polynomial of degree <= k-1 exactly.

    Returns
    -------
    A : ndarray, shape (k + 1, k)
    """
    return _imat(_check_order(k))
