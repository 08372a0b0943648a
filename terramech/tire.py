"""Tire (wheel) parameters for the wheel-soil model."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from terramech._validation import as_param, check_range

__all__ = ["Tire"]


@dataclass(frozen=True)
class Tire:
    """One tire, or arrays of them (fields broadcast like numpy arrays).

    Attributes:
        radius: undeformed radius R [m], > 0. Default 0.5 m (MODEL.md §8).
        width: tire width b [m], > 0; the smaller dimension of the contact
            patch in Bekker's equation. Default 0.15 m (MODEL.md §3).
        ground_pressure: average ground pressure p_agp [Pa] (inflation plus
            carcass), > 0. Default 200 kPa.
        slip: longitudinal slip ratio i [-], in [0, 1]. Default 0.2.
        rebound_ratio: soil rebound ratio lambda [-] in [0, 1] that closes the
            flexible tire's exit angle (MODEL.md §6). Default 0: no rebound.

    >>> Tire(slip=1.5)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: slip must be in [0, 1]; got 1.5. Give the slip ratio as a fraction...
    """

    radius: float | np.ndarray = 0.5
    width: float | np.ndarray = 0.15
    ground_pressure: float | np.ndarray = 200.0e3
    slip: float | np.ndarray = 0.2
    rebound_ratio: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        check_range(
            "radius",
            self.radius,
            0.0,
            low_open=True,
            unit="m",
            fix="Give the undeformed tire radius in metres.",
        )
        check_range(
            "width",
            self.width,
            0.0,
            low_open=True,
            unit="m",
            fix="Give the tire width in metres.",
        )
        check_range(
            "ground_pressure",
            self.ground_pressure,
            0.0,
            low_open=True,
            unit="Pa",
            fix="Give the average ground pressure in pascals (200 kPa = 200000).",
        )
        check_range(
            "slip",
            self.slip,
            0.0,
            1.0,
            fix="Give the slip ratio as a fraction (0.2 means 20 %).",
        )
        check_range(
            "rebound_ratio",
            self.rebound_ratio,
            0.0,
            1.0,
            fix="Give the soil rebound ratio as a fraction (0: no rebound).",
        )
        for name in ("radius", "width", "ground_pressure", "slip", "rebound_ratio"):
            object.__setattr__(self, name, as_param(getattr(self, name)))

    def with_(self, **changes: ArrayLike) -> Tire:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)
