"""The rigid-wheel model (eqs. 17-24; docs/model.md §5).

A rigid wheel of radius R and width b sunk to z0 touches the soil on
0 <= theta <= theta0 = acos(1 - z0 / R) (theta from the downward vertical,
positive toward the front). There

- sinkage ``z(theta) = R (cos theta - cos theta0)``, pressure from eq. 6;
- shear displacement ``j(theta) = R ((theta0 - theta) - (1 - i)(sin theta0 -
  sin theta))``, shear stress from eq. 7;

and the wheel carries the forces of eqs. 20-24 (:mod:`terramech.wheel.contact`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError
from terramech.wheel._quadrature import QUADRATURE_POINTS, singular_arc
from terramech.wheel.bekker import (
    WheelSoil,
    bekker_pressure,
    broadcast_shape,
    flatten,
    janosi_shear,
)
from terramech.wheel.contact import ContactForces, contact_forces
from terramech.wheel.soil import Soil
from terramech.wheel.tire import Tire

__all__ = ["RigidWheel", "rigid_forces"]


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
    p = bekker_pressure(z, ws.k[:, None], ws.n[:, None])
    j = R[:, None] * (
        (theta0[:, None] - theta) - (1.0 - ws.slip)[:, None] * (sin0[:, None] - sin_t)
    )
    tau = janosi_shear(p, j, ws.c[:, None], ws.tan_phi[:, None], ws.K[:, None])
    return contact_forces(tau, p, cos_t, sin_t, w, R, ws.b)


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
            raise InputError(
                "sinkage",
                "must be in [0, R] m; got values from "
                f"{float(np.min(z)):.6g} to {float(np.max(z)):.6g}. "
                "Give sinkages no deeper than the radius.",
            )
        out = rigid_forces(z, ws, quadrature_points)
        return ContactForces(*out.reshape((4, *shape)))
