"""The car at rest: the body pose over its wheels, and the rest state.

Pure (numpy): the small-angle statics of docs/model.md §2. The MuJoCo car
refines this pose for its tilting slides (:func:`terramech.vehicle.model.set_rest`);
the hand-coded ODE starts from :func:`rest_state` as it is.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from terramech.vehicle.params import Vehicle
from terramech.wheel.ground import Ground
from terramech.wheel.state import WheelState

__all__ = ["corner_map", "rest_pose", "rest_state", "rest_wheel_heights"]


def corner_map(vehicle: Vehicle) -> np.ndarray:
    """(4, 3): corner heights ``z2 - x_i theta + y_i phi`` from (z2, theta, phi)."""
    return np.stack([np.ones(4), -vehicle.corner_x(), vehicle.corner_y()], axis=1)


def rest_pose(
    vehicle: Vehicle, wheel_height: ArrayLike
) -> tuple[float, float, float, np.ndarray]:
    """The body pose over given wheel-centre heights, springs at static length.

    Small-angle least squares of the corners ``z2 - x_i theta + y_i phi`` on
    the wheel heights: exact on level ground, where all four suspensions
    then sit at their static compression u = 0; on uneven ground the
    residual (the warp) is taken up by the suspensions.

    Args:
        vehicle: the vehicle (corner positions).
        wheel_height: Z_i [m], (4,).

    Returns:
        ``(z2, theta, phi, u)``: heave [m], pitch and roll [rad], and the
        suspension compressions ``u_i = Z_i - (z2 - x_i theta + y_i phi)``
        [m], (4,).
    """
    z = np.asarray(wheel_height, dtype=float)
    A = corner_map(vehicle)
    (z2, theta, phi), *_ = np.linalg.lstsq(A, z, rcond=None)
    return float(z2), float(theta), float(phi), z - A @ np.array([z2, theta, phi])


def rest_wheel_heights(
    vehicle: Vehicle, ground: Ground, terrain_height: ArrayLike
) -> tuple[np.ndarray, WheelState]:
    """The wheel-centre heights at rest, each tire carrying its static load.

    ``Z_i = h_i + R - gap_i`` with the gap at which the ground carries
    ``W_i = F0_i + m1 g`` (:meth:`~terramech.wheel.ground.SoilGround.rest_gap`;
    docs/model.md §2 and §4b). The one rest placement of the MuJoCo car (one
    or many copies) and the ODE.

    Args:
        vehicle: the vehicle; fields one value, or (n,) for n copies.
        ground: the ground; fields one value, or (n, 1).
        terrain_height: h_i under the wheels [m], (4,) or (n, 4).

    Returns:
        ``(Z, state)``: the wheel-centre heights [m] and the wheel states at
        rest, both of the terrain heights' shape.
    """
    h = np.asarray(terrain_height, dtype=float)
    loads = np.broadcast_to(vehicle.static_tire_loads(), h.shape)
    k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
    gap, state = ground.rest_gap(loads, k1)
    return h + ground.tire.radius - gap, state


def rest_state(
    vehicle: Vehicle, ground: Ground, terrain_height: ArrayLike
) -> tuple[np.ndarray, WheelState]:
    """The state at rest on the ground, in the ODE's 14 coordinates.

    Every tire carries its static load (:func:`rest_wheel_heights`); the
    body sits on the wheels with the suspensions at their static compression
    (:func:`rest_pose`).

    Args:
        vehicle: the vehicle.
        ground: the ground.
        terrain_height: h_i under the wheels [m], (4,).

    Returns:
        ``(y0, state)``: ``z2, theta, phi, Z_1..Z_4`` and seven zero rates,
        (14,), and the wheel states at rest, fields (4,).
    """
    Z, state = rest_wheel_heights(vehicle, ground, terrain_height)
    z2, theta, phi, _ = rest_pose(vehicle, Z)
    return np.concatenate([[z2, theta, phi], Z, np.zeros(7)]), state
