"""The forces a contact patch carries: eqs. 20, 21, 23 and 24 (docs/model.md §5).

Over the contact, with theta measured from the downward vertical and the
pressure p and shear stress tau at each angle, a wheel of radius R and width
b carries

- the normal load ``N = R b (int tau sin + int p cos)``      (eq. 20)
- the tractive force ``F = R b int tau cos``                 (eq. 21)
- the drawbar pull ``Fd = R b (int tau cos - int p sin)``    (eq. 23)
- the torque ``T = R^2 b int tau``                           (eq. 24)

The rigid wheel (:mod:`terramech.wheel.rigid`) and the flexible tire
(:mod:`terramech.wheel.flexible`) sum these over their contact sections.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["ContactForces", "contact_forces"]


class ContactForces(NamedTuple):
    """Integrated contact forces, each an array of the input's shape."""

    normal_load: np.ndarray
    """N [N], eq. 20."""
    tractive_force: np.ndarray
    """F [N], eq. 21."""
    drawbar_pull: np.ndarray
    """Fd [N], eq. 23."""
    torque: np.ndarray
    """T [N m], eq. 24."""


def contact_forces(tau, p, cos_t, sin_t, w, R, b) -> np.ndarray:
    """Sum the eq. 20-24 integrands over quadrature nodes.

    Args:
        tau: (M, Q) shear stress at the nodes [Pa].
        p: (M, Q) pressure at the nodes [Pa].
        cos_t: (M, Q) cos of the node angles.
        sin_t: (M, Q) sin of the node angles.
        w: (M, Q) quadrature weights [rad].
        R: (M,) radius [m].
        b: (M,) width [m].

    Returns:
        (4, M): N, F, Fd [N] and T [N m].
    """
    tau_cos = np.einsum("mq,mq,mq->m", tau, cos_t, w)
    tau_sin = np.einsum("mq,mq,mq->m", tau, sin_t, w)
    p_cos = np.einsum("mq,mq,mq->m", p, cos_t, w)
    p_sin = np.einsum("mq,mq,mq->m", p, sin_t, w)
    tau_int = np.einsum("mq,mq->m", tau, w)
    Rb = R * b
    return np.stack(
        [Rb * (tau_sin + p_cos), Rb * tau_cos, Rb * (tau_cos - p_sin), R * Rb * tau_int]
    )
