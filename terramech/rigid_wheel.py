"""The rigid-wheel model (eqs. 17-24).

A rigid wheel of radius R and width b sunk to z0 touches the soil on
0 <= theta <= theta0 = acos(1 - z0 / R) (theta from the downward vertical,
positive toward the front). There

- sinkage ``z(theta) = R (cos theta - cos theta0)``, pressure from eq. 6;
- shear displacement ``j(theta) = R ((theta0 - theta) - (1 - i)(sin theta0 -
  sin theta))``, shear stress from eq. 7;

and the wheel carries

- normal load ``N = R b (int tau sin + int p cos)``      (eq. 20)
- tractive force ``F = R b int tau cos``                 (eq. 21)
- drawbar pull ``Fd = R b (int tau cos - int p sin)``    (eq. 23)
- torque ``T = R^2 b int tau``                          (eq. 24)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from terramech._quadrature import QUADRATURE_POINTS, singular_arc
from terramech.bekker import WheelSoil, broadcast_shape, flatten
from terramech.soil import Soil
from terramech.tire import Tire

__all__ = ["ContactForces", "RigidWheel"]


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


def rigid_forces(z0: np.ndarray, ws: WheelSoil, points: int) -> np.ndarray:
    """Rigid-wheel integrals on flat arrays.

    Args:
        z0: (M,) sinkage [m], 0 <= z0 <= R.
        ws: (M,) flattened parameters.
        points: Gauss-Legendre points.

    Returns:
        (4, M) array of N, F, Fd [N] and T [N m].
    """
    R = ws.R
    cos0 = 1.0 - z0 / R
    theta0 = np.arccos(np.clip(cos0, 0.0, 1.0))
    sin0 = np.sin(theta0)
    theta, w = singular_arc(theta0, np.zeros_like(theta0), points)
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    z = np.maximum(R[:, None] * (cos_t - cos0[:, None]), 0.0)
    p = ws.k[:, None] * z ** ws.n[:, None]
    j = R[:, None] * (
        (theta0[:, None] - theta) - (1.0 - ws.slip)[:, None] * (sin0[:, None] - sin_t)
    )
    tau = (ws.c[:, None] + p * ws.tan_phi[:, None]) * -np.expm1(-j / ws.K[:, None])
    return _integrate(tau, p, cos_t, sin_t, w, R, ws.b)


def _integrate(tau, p, cos_t, sin_t, w, R, b) -> np.ndarray:
    """Sum the eq. 20-24 integrands over the nodes: (4, M)."""
    tau_cos = np.einsum("mq,mq,mq->m", tau, cos_t, w)
    tau_sin = np.einsum("mq,mq,mq->m", tau, sin_t, w)
    p_cos = np.einsum("mq,mq,mq->m", p, cos_t, w)
    p_sin = np.einsum("mq,mq,mq->m", p, sin_t, w)
    tau_int = np.einsum("mq,mq->m", tau, w)
    Rb = R * b
    return np.stack(
        [Rb * (tau_sin + p_cos), Rb * tau_cos, Rb * (tau_cos - p_sin), R * Rb * tau_int]
    )


class RigidWheel:
    """The rigid wheel: forces as a function of the sinkage."""

    name = "rigid"

    @staticmethod
    def forces(
        sinkage: ArrayLike,
        tire: Tire,
        soil: Soil,
        *,
        quadrature_points: int = QUADRATURE_POINTS,
    ) -> ContactForces:
        """Contact forces of a rigid wheel sunk to ``sinkage``.

        Args:
            sinkage: maximum sinkage z0 [m], in [0, R]; any shape.
            tire: the tire (R, b, slip); fields broadcast against ``sinkage``.
            soil: the soil; fields broadcast likewise.
            quadrature_points: Gauss-Legendre points on the contact arc.

        Returns:
            N, F, Fd [N] and T [N m], each of the broadcast shape.

        >>> f = RigidWheel.forces(0.03, Tire(), Soil.michigan_sandy_loam(15.0))
        >>> bool(f.normal_load > 0 and f.tractive_force > f.drawbar_pull)
        True
        """
        z = np.asarray(sinkage, dtype=float)
        shape = broadcast_shape(z, tire, soil)
        ws = flatten(shape, tire, soil)
        z = np.broadcast_to(z, shape).ravel()
        if np.any(~np.isfinite(z)) or np.any(z < 0.0) or np.any(z > ws.R):
            raise ValueError(
                "sinkage must be in [0, R] m; got values from "
                f"{float(np.min(z)):.6g} to {float(np.max(z)):.6g}. "
                "Give sinkages no deeper than the radius."
            )
        out = rigid_forces(z, ws, quadrature_points)
        return ContactForces(*out.reshape((4, *shape)))
