"""One-dimensional quadrature rules for the standard variables.

All weights are probability weights (they sum to 1) for the standard
variable of a family: ``U(-1, 1)`` for ``"legendre"``, ``N(0, 1)`` for
``"hermite"``. Nodes are sorted in increasing order.

* :func:`gauss`: Gauss-Legendre / Gauss-Hermite (probabilists') from
  ``scipy.special``; ``n`` points integrate degree ``2 n - 1`` exactly.
* :func:`clenshaw_curtis`: nested rules for ``U(-1, 1)`` with 1, 3, 5, 9, 17,
  ... points; ``n`` (odd) points integrate degree ``n`` exactly.
* :func:`genz_keister`: nested rules for ``N(0, 1)`` with 1, 3, 9, 19 and 35
  points, integrating degree 1, 5, 15, 29 and 51 exactly.
"""

from __future__ import annotations

import numpy as np
from scipy.special import roots_hermitenorm, roots_legendre

from pc._checks import _choice, _integer

# Genz-Keister rules, the nested extensions of the 3-point Gauss-Hermite rule
# by A. Genz and B. D. Keister, "Fully symmetric interpolatory rules for
# multiple integrals over infinite regions with Gaussian weight", J. Comput.
# Appl. Math. 71 (1996) 299-309; values as tabulated by J. Burkardt
# (``hermite_genz_keister``), for the weight ``exp(-t**2)`` on the real line.
# Only the nodes t >= 0 are listed; the rules are symmetric. The number of
# points, the exactness degree and the moments are checked in
# tests/pc/test_grids.py against the standard normal.
_GENZ_KEISTER_PHYSICISTS = {
    1: (
        (0.0,),
        (1.7724538509055159,),
    ),
    3: (
        (
            0.0,
            1.224744871391589,
        ),
        (
            1.1816359006036772,
            0.2954089751509193,
        ),
    ),
    9: (
        (
            0.0,
            0.5240335474869576,
            1.224744871391589,
            2.0232301911005157,
            2.959210779063838,
        ),
        (
            0.45014700975378197,
            0.47869428549114124,
            0.16811892894767771,
            0.014173117873979098,
            0.00016708826306882348,
        ),
    ),
    19: (
        (
            0.0,
            0.5240335474869576,
            0.8700408953529029,
            1.224744871391589,
            1.8357079751751868,
            2.0232301911005157,
            2.2665132620567876,
            2.959210779063838,
            3.667774215946338,
            4.499599398310388,
        ),
        (
            0.5378816070051017,
            0.3692464336892085,
            0.10838861955003017,
            0.11360729895748269,
            0.03205524309944588,
            -0.011232438489069229,
            0.0051133174390883855,
            0.00010656589772852267,
            1.0802767206624762e-06,
            1.5295717705322357e-09,
        ),
    ),
    35: (
        (
            0.0,
            0.17606414208200893,
            0.5240335474869576,
            0.8700408953529029,
            1.224744871391589,
            1.5794121348467671,
            1.8357079751751868,
            2.0232301911005157,
            2.2665132620567876,
            2.5705583765842968,
            2.959210779063838,
            3.3491639537131945,
            3.667774215946338,
            4.029220140504371,
            4.499599398310388,
            5.036089944473094,
            5.643257857885745,
            6.375939270982236,
        ),
        (
            0.0009126267536373792,
            0.3398859558558522,
            0.26244871488784277,
            0.16371221555735804,
            0.08024551814739089,
            0.027780508908535097,
            0.005592882891146918,
            0.004096752772034405,
            0.0014515580425155904,
            0.0004878539930444377,
            6.332862080561789e-05,
            4.846279973702046e-06,
            4.373781804092699e-07,
            3.792022239231953e-08,
            8.15537218169169e-10,
            5.489683694849946e-12,
            9.659946627856324e-15,
            1.8684014894510604e-18,
        ),
    ),
}

GENZ_KEISTER_SIZES = (1, 3, 9, 19, 35)
"""Numbers of points of the embedded Genz-Keister rules."""

GENZ_KEISTER_EXACTNESS = (1, 5, 15, 29, 51)
"""Degree integrated exactly by each embedded Genz-Keister rule."""


def gauss(family: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss rule with ``n`` points for the standard variable of ``family``.

    The nodes are the roots of the degree-``n`` orthogonal polynomial; the
    rule integrates every polynomial of degree ``2 n - 1`` exactly.

    Args:
        family: ``"legendre"`` (U(-1, 1)) or ``"hermite"`` (N(0, 1)).
        n: Number of points, >= 1.

    Returns:
        ``(nodes, weights)``, each of shape (n,); the weights sum to 1.

    Examples:
        >>> nodes, weights = gauss("hermite", 3)
        >>> (nodes**2).round(12).tolist(), weights.round(12).tolist()
        ([3.0, 0.0, 3.0], [0.166666666667, 0.666666666667, 0.166666666667])
    """
    family = _choice("gauss", "family", family, ("legendre", "hermite"))
    n = _integer("gauss", "n", n, 1, "ask for at least one point")
    if family == "legendre":
        nodes, weights = roots_legendre(n)
    else:
        nodes, weights = roots_hermitenorm(n)
    return nodes, weights / np.sum(weights)


def clenshaw_curtis(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Clenshaw-Curtis rule with ``n`` points for ``U(-1, 1)``.

    Nodes ``-cos(pi k / (n - 1))``, ``k = 0..n-1`` (the midpoint for
    ``n = 1``); weights from the closed form of Trefethen, *Spectral Methods
    in MATLAB* (2000), ``clencurt``. Odd ``n`` integrates degree ``n``
    exactly; the rules with 1, 3, 5, 9, 17, ... points are nested.

    Args:
        n: Number of points, >= 1.

    Returns:
        ``(nodes, weights)``, each of shape (n,); the weights sum to 1.

    Examples:
        >>> nodes, weights = clenshaw_curtis(3)
        >>> nodes.round(12).tolist(), weights.round(12).tolist()
        ([-1.0, 0.0, 1.0], [0.166666666667, 0.666666666667, 0.166666666667])
    """
    n = _integer("clenshaw_curtis", "n", n, 1, "ask for at least one point")
    if n == 1:
        return np.zeros(1), np.ones(1)
    big_n = n - 1
    theta = np.pi * np.arange(n) / big_n
    weights = np.zeros(n)
    inner = theta[1:-1]
    v = np.ones(n - 2)
    if big_n % 2 == 0:
        weights[0] = weights[-1] = 1.0 / (big_n**2 - 1)
        for k in range(1, big_n // 2):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k**2 - 1)
        v -= np.cos(big_n * inner) / (big_n**2 - 1)
    else:
        weights[0] = weights[-1] = 1.0 / big_n**2
        for k in range(1, (big_n - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k**2 - 1)
    weights[1:-1] = 2.0 * v / big_n
    nodes = -np.cos(theta)
    nodes[np.abs(nodes) < 1e-15] = 0.0  # the midpoint exactly, for nesting
    return nodes, weights / 2.0


def genz_keister(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Genz-Keister rule with ``n`` points for ``N(0, 1)``.

    Nested rules (every node of a rule is a node of the next) with 1, 3, 9,
    19 or 35 points, integrating degree 1, 5, 15, 29 or 51 exactly. Some
    weights are negative. Source: Genz and Keister (1996), see the module.

    Args:
        n: Number of points, one of 1, 3, 9, 19, 35.

    Returns:
        ``(nodes, weights)``, each of shape (n,); the weights sum to 1.

    Raises:
        ValueError: ``n`` is not one of the embedded sizes.

    Examples:
        >>> nodes, weights = genz_keister(3)
        >>> (nodes**2).round(12).tolist()
        [3.0, 0.0, 3.0]
    """
    if isinstance(n, bool) or n not in GENZ_KEISTER_SIZES:
        raise ValueError(
            f"genz_keister: n must be one of {GENZ_KEISTER_SIZES}, got {n!r}; "
            f"larger nested Hermite rules are not embedded here (use "
            f"pc.tensor_grid for higher accuracy)."
        )
    half_nodes, half_weights = (np.array(a) for a in _GENZ_KEISTER_PHYSICISTS[n])
    nodes = np.concatenate([-half_nodes[:0:-1], half_nodes]) * np.sqrt(2.0)
    weights = np.concatenate([half_weights[:0:-1], half_weights]) / np.sqrt(np.pi)
    return nodes, weights / np.sum(weights)


def nested(family: str, exactness: int) -> tuple[np.ndarray, np.ndarray]:
    """Smallest nested rule of ``family`` integrating degree ``exactness``.

    Clenshaw-Curtis for ``"legendre"``, Genz-Keister for ``"hermite"``; this is
    the slow-growth choice used by :func:`pc.sparse_grid`.

    Args:
        family: ``"legendre"`` or ``"hermite"``.
        exactness: Polynomial degree to integrate exactly, >= 0.

    Returns:
        ``(nodes, weights)``, each of shape (n,).

    Raises:
        ValueError: For ``"hermite"`` when ``exactness`` exceeds 51, the
            largest embedded Genz-Keister rule.

    Examples:
        >>> nested("legendre", 7)[0].size, nested("hermite", 7)[0].size
        (9, 9)
    """
    family = _choice("nested", "family", family, ("legendre", "hermite"))
    exactness = _integer("nested", "exactness", exactness, 0, "pass a degree >= 0")
    if family == "legendre":
        n = 1
        while n < exactness:
            n = 2 * n + 1 if n == 1 else 2 * n - 1
        return clenshaw_curtis(n)
    for n, degree in zip(GENZ_KEISTER_SIZES, GENZ_KEISTER_EXACTNESS, strict=True):
        if degree >= exactness:
            return genz_keister(n)
    raise ValueError(
        f"nested: exactness must be <= {GENZ_KEISTER_EXACTNESS[-1]} for "
        f"'hermite' (the 35-point Genz-Keister rule), got {exactness}; lower the "
        f"sparse-grid level or use pc.tensor_grid."
    )
