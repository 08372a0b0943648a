"""Validation helpers shared by the modules of ``pc``.

Every failure is a ``ValueError`` whose message names the argument, what was
expected, what came and how to fix it. User input is never checked with
``assert``.
"""

from __future__ import annotations

import numbers

import numpy as np

# Relative standard deviation below which a variance is floating-point noise:
# a projection of values that are constant across the nodes leaves
# coefficients of order 1e-16 times the mean, i.e. a relative std near 1e-15.
_RELATIVE_STD_FLOOR = 1e-12


def _integer(owner: str, name: str, value: object, minimum: int, fix: str) -> int:
    """Return ``value`` as an int ``>= minimum`` or raise a ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(
            f"{owner}: {name} must be an integer >= {minimum}, got {value!r} "
            f"of type {type(value).__name__}; {fix}."
        )
    if value < minimum:
        raise ValueError(
            f"{owner}: {name} must be an integer >= {minimum}, got {value}; {fix}."
        )
    return int(value)


def _finite_float(owner: str, name: str, value: object, fix: str) -> float:
    """Return ``value`` as a finite float or raise a ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(
            f"{owner}: {name} must be a finite real number, got {value!r} "
            f"of type {type(value).__name__}; {fix}."
        )
    result = float(value)
    if not np.isfinite(result):
        raise ValueError(
            f"{owner}: {name} must be a finite real number, got {result}; {fix}."
        )
    return result


def _choice(owner: str, name: str, value: object, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed`` or raise a ``ValueError``."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(
            f"{owner}: {name} must be one of {', '.join(map(repr, allowed))}, "
            f"got {value!r}; pass one of those strings."
        )
    return value


def _points(owner: str, name: str, points: object, dim: int) -> np.ndarray:
    """Return ``points`` as a finite float array of shape (n, dim)."""
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != dim or array.shape[0] < 1:
        raise ValueError(
            f"{owner}: {name} must have shape (n_points, {dim}) with n_points >= 1, "
            f"got shape {array.shape}; one row per point, one column per input "
            f"(reshape a single point with np.reshape(x, (1, {dim})))."
        )
    if not np.all(np.isfinite(array)):
        bad = np.count_nonzero(~np.isfinite(array))
        raise ValueError(
            f"{owner}: {name} must be finite, got {bad} non-finite entries; "
            f"remove or replace them."
        )
    return array


def _values(owner: str, values: object, n_nodes: int) -> np.ndarray:
    """Return ``values`` as a finite float array whose first axis is ``n_nodes``."""
    array = np.asarray(values, dtype=float)
    if array.ndim < 1 or array.shape[0] != n_nodes:
        raise ValueError(
            f"{owner}: values must have shape (n_nodes, ...) with n_nodes = "
            f"{n_nodes} (one model output per node, in node order), got shape "
            f"{array.shape}; evaluate the model at every node and stack the "
            f"outputs along the first axis."
        )
    if not np.all(np.isfinite(array)):
        bad = np.unique(np.nonzero(~np.isfinite(array.reshape(n_nodes, -1)))[0])
        raise ValueError(
            f"{owner}: values must be finite, got non-finite outputs at nodes "
            f"{bad[:10].tolist()}; rerun the model at those nodes."
        )
    return array


def _zero_variance(var: np.ndarray, second_moment: np.ndarray) -> np.ndarray:
    """Mask of elements whose variance is floating-point noise (or exactly 0)."""
    return var <= (_RELATIVE_STD_FLOOR**2) * second_moment
