"""Orthonormal polynomials, multi-indices and the chaos basis.

The 1-D polynomials are orthonormal for the standard variables:

* Legendre for ``xi ~ U(-1, 1)``: ``psi_k = sqrt(2 k + 1) P_k``;
* probabilists' Hermite for ``xi ~ N(0, 1)``: ``psi_k = He_k / sqrt(k!)``.

A multi-index ``alpha`` (one degree per input) names the product
``Psi_alpha(xi) = prod_j psi_{alpha_j}(xi_j)``; since the inputs are
independent these products are orthonormal too, ``E[Psi_a Psi_b] = delta_ab``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.special import eval_hermitenorm, eval_legendre, gammaln

from pc._checks import _choice, _integer, _points
from pc.distributions import Joint

FAMILIES = ("legendre", "hermite")
BASES = ("total", "tensor")


def orthonormal(family: str, degree: int, xi: np.ndarray) -> np.ndarray:
    """Evaluate the orthonormal polynomials of degree 0..degree at ``xi``.

    Args:
        family: ``"legendre"`` (for U(-1, 1)) or ``"hermite"`` (for N(0, 1)).
        degree: Highest degree, >= 0.
        xi: Standard values, shape (n,).

    Returns:
        Array of shape (n, degree + 1); column ``k`` is ``psi_k(xi)``.

    Examples:
        >>> orthonormal("hermite", 2, np.array([0.0, 1.0])).round(4).tolist()
        [[1.0, 0.0, -0.7071], [1.0, 1.0, 0.0]]
    """
    family = _choice("orthonormal", "family", family, FAMILIES)
    degree = _integer("orthonormal", "degree", degree, 0, "pass a degree >= 0")
    xi = np.asarray(xi, dtype=float).reshape(-1, 1)
    k = np.arange(degree + 1)
    if family == "legendre":
        return eval_legendre(k, xi) * np.sqrt(2.0 * k + 1.0)
    return eval_hermitenorm(k, xi) * np.exp(-0.5 * gammaln(k + 1.0))


def multi_indices(dim: int, degree: int, basis: str = "total") -> np.ndarray:
    """Multi-indices of a total-degree or tensor basis.

    Args:
        dim: Number of inputs ``d``, >= 1.
        degree: Highest degree, >= 0.
        basis: ``"total"``: every ``alpha`` with ``sum(alpha) <= degree``,
            ``C(d + degree, d)`` terms; ``"tensor"``: every ``alpha`` with
            ``max(alpha) <= degree``, ``(degree + 1)**d`` terms.

    Returns:
        Integer array of shape (n_terms, d), sorted by total degree, then by
        decreasing degree of the first inputs. Row 0 is the constant term.

    Examples:
        >>> multi_indices(2, 2).tolist()
        [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
        >>> multi_indices(2, 1, basis="tensor").tolist()
        [[0, 0], [1, 0], [0, 1], [1, 1]]
    """
    dim = _integer("multi_indices", "dim", dim, 1, "pass the number of inputs")
    degree = _integer("multi_indices", "degree", degree, 0, "pass a degree >= 0")
    basis = _choice("multi_indices", "basis", basis, BASES)
    if basis == "total":
        rows = _bounded_sum(dim, degree)
    else:
        grids = np.meshgrid(*[np.arange(degree + 1)] * dim, indexing="ij")
        rows = [tuple(r) for r in np.stack(grids, axis=-1).reshape(-1, dim).tolist()]
    rows = sorted(rows, key=lambda a: (sum(a), tuple(-x for x in a)))
    return np.array(rows, dtype=int).reshape(-1, dim)


def _bounded_sum(dim: int, degree: int) -> list[tuple[int, ...]]:
    """All tuples of ``dim`` non-negative integers summing to at most ``degree``."""
    if dim == 1:
        return [(k,) for k in range(degree + 1)]
    return [
        (k, *rest)
        for k in range(degree + 1)
        for rest in _bounded_sum(dim - 1, degree - k)
    ]


def evaluate_basis(joint: Joint, indices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Evaluate the chaos basis at physical points.

    Args:
        joint: The inputs.
        indices: Multi-indices, shape (n_terms, d).
        points: Physical points, shape (n, d).

    Returns:
        Matrix ``A`` of shape (n, n_terms) with ``A[i, j] = Psi_j(xi_i)``.

    Examples:
        >>> from pc.distributions import Uniform
        >>> joint = Joint(Uniform(0, 2))
        >>> evaluate_basis(joint, multi_indices(1, 1), np.array([[2.0]])).round(4)
        array([[1.    , 1.7321]])
    """
    xi = joint.to_standard(points)
    return _basis_standard(joint.families, np.asarray(indices), xi)


def _basis_standard(
    families: Sequence[str], indices: np.ndarray, xi: np.ndarray
) -> np.ndarray:
    """Basis matrix (n, n_terms) at standard points ``xi`` (n, d)."""
    xi = _points("evaluate_basis", "points", xi, len(families))
    indices = np.asarray(indices, dtype=int)
    if indices.ndim != 2 or indices.shape[1] != len(families):
        raise ValueError(
            f"evaluate_basis: indices must have shape (n_terms, {len(families)}), "
            f"got {indices.shape}; build them with pc.multi_indices."
        )
    matrix = np.ones((xi.shape[0], indices.shape[0]))
    for j, family in enumerate(families):
        table = orthonormal(family, int(indices[:, j].max()), xi[:, j])
        matrix *= table[:, indices[:, j]]
    return matrix
