"""Gauss-Legendre rules for the contact-angle integrals.

The contact pressure behaves like ``(theta_e - theta)**n`` at the angle
theta_e where the rim meets the undisturbed soil (entry, or exit with
rebound): a power with 0 < n < 1.4 whose derivative is unbounded there. Plain
Gauss-Legendre converges slowly on such an end, so each arc that ends at a
zero of the sinkage is integrated in ``s`` with
``theta = theta_e + (theta_other - theta_e) s**2``; the integrand then goes
like ``s**(2n + 1)`` and a 16-point rule reaches about 1e-6 relative accuracy
over the whole Michigan sandy loam range (tested against adaptive quadrature).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from terramech.errors import check_integer

#: Default number of Gauss-Legendre points per contact section.
QUADRATURE_POINTS = 16


@cache
def _legendre01(points: int) -> tuple[np.ndarray, np.ndarray]:
    check_integer("quadrature_points", points, 2,
                  fix=f"The default is {QUADRATURE_POINTS}.")  # fmt: skip
    x, w = np.polynomial.legendre.leggauss(points)
    s = 0.5 * (x + 1.0)
    weights = 0.5 * w
    s.setflags(write=False)
    weights.setflags(write=False)
    return s, weights


def singular_arc(
    theta_end: np.ndarray, theta_other: np.ndarray, points: int
) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on an arc whose ``theta_end`` is a sinkage zero.

    Args:
        theta_end: (M,) angle [rad] where the sinkage is zero.
        theta_other: (M,) the other end of the arc [rad].
        points: number of Gauss-Legendre points Q.

    Returns:
        theta (M, Q) [rad] and weights (M, Q) [rad] such that
        ``sum(f(theta) * weights, axis=1)`` approximates the integral of f
        over the arc, taken from its smaller to its larger angle.
    """
    s, w = _legendre01(points)
    span = theta_other - theta_end
    theta = theta_end[:, None] + span[:, None] * (s * s)[None, :]
    weights = 2.0 * np.abs(span)[:, None] * (s * w)[None, :]
    return theta, weights


def plain_arc(
    theta_low: np.ndarray, theta_high: np.ndarray, points: int
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes (M, Q) and weights (M, Q) on [theta_low, theta_high]."""
    s, w = _legendre01(points)
    span = theta_high - theta_low
    theta = theta_low[:, None] + span[:, None] * s[None, :]
    weights = span[:, None] * w[None, :]
    return theta, weights
