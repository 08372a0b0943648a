"""Bekker pressure-sinkage, Janosi-Hanamoto shear and their closed forms.

Pure functions on arrays; every argument broadcasts against the others
(loads, tires and soils of any shape). Equation numbers are those of Li &
Sandu (2007); see ``shared/spec/MODEL.md`` sections 3 to 6.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from terramech.soil import Soil
from terramech.tire import Tire

__all__ = [
    "compaction_resistance_flexible",
    "compaction_resistance_rigid",
    "critical_pressure",
    "flexible_sinkage",
    "pressure",
    "rigid_sinkage_closed_form",
    "shear_stress",
]


def pressure(sinkage: ArrayLike, width: ArrayLike, soil: Soil) -> np.ndarray:
    """Bekker's pressure ``p = (kc / b + kphi) z**n`` [Pa] (eq. 6).

    Args:
        sinkage: sinkage z [m], >= 0 (negative values give 0).
        width: plate (tire) width b [m].
        soil: the soil.

    Returns:
        The pressure [Pa], broadcast shape.

    >>> soil = Soil.michigan_sandy_loam(15.0)
    >>> float(pressure(0.0, 0.15, soil))
    0.0
    """
    z = np.maximum(np.asarray(sinkage, dtype=float), 0.0)
    return soil.pressure_modulus(width) * z**soil.n


def shear_stress(
    normal_pressure: ArrayLike, shear_displacement: ArrayLike, soil: Soil
) -> np.ndarray:
    """Janosi-Hanamoto shear ``tau = (c + p tan phi)(1 - exp(-j / K))`` [Pa] (eq. 7).

    Args:
        normal_pressure: normal pressure p [Pa].
        shear_displacement: shear displacement j [m].
        soil: the soil.

    Returns:
        The shear stress [Pa], broadcast shape.
    """
    p = np.asarray(normal_pressure, dtype=float)
    j = np.asarray(shear_displacement, dtype=float)
    strength = soil.cohesion + p * np.tan(soil.friction_angle)
    return strength * -np.expm1(-j / soil.shear_modulus)


def critical_pressure(load: ArrayLike, tire: Tire, soil: Soil) -> np.ndarray:
    """Critical pressure p_cr [Pa] under a rigid wheel carrying ``load`` (eq. 16).

    ``p_cr = (kc/b + kphi)^(1/(2n+1)) (3 W / ((3 - n) b sqrt(2R)))^(2n/(2n+1))``,
    the Bekker pressure at the closed-form sinkage of eq. 17. The wheel is
    rigid where ``p_cr < p_agp``.

    Args:
        load: wheel load W [N], >= 0.
        tire: the tire (R, b).
        soil: the soil.

    Returns:
        p_cr [Pa], broadcast shape.
    """
    w = np.maximum(np.asarray(load, dtype=float), 0.0)
    n, b, R = soil.n, tire.width, tire.radius
    k = soil.pressure_modulus(b)
    e = 2.0 * n + 1.0
    return k ** (1.0 / e) * (3.0 * w / ((3.0 - n) * b * np.sqrt(2.0 * R))) ** (
        2.0 * n / e
    )


def rigid_sinkage_closed_form(load: ArrayLike, tire: Tire, soil: Soil) -> np.ndarray:
    """Closed-form maximum sinkage z0 [m] of a rigid wheel (eq. 17).

    ``z0 = (3 W / (b (3 - n) (kc/b + kphi) sqrt(2R)))^(2/(2n+1))``; the first
    guess of the iterated rigid-wheel sinkage.

    Args:
        load: wheel load W [N], >= 0.
        tire: the tire (R, b).
        soil: the soil.

    Returns:
        z0 [m], broadcast shape.
    """
    w = np.maximum(np.asarray(load, dtype=float), 0.0)
    n, b, R = soil.n, tire.width, tire.radius
    k = soil.pressure_modulus(b)
    return (3.0 * w / (b * (3.0 - n) * k * np.sqrt(2.0 * R))) ** (2.0 / (2.0 * n + 1.0))


def flexible_sinkage(tire: Tire, soil: Soil) -> np.ndarray:
    """Sinkage z0 [m] of a flexible tire, fixed by p_agp (eq. 25).

    ``z0 = (p_agp / (kc/b + kphi))^(1/n)``.

    >>> round(float(flexible_sinkage(Tire(), Soil.michigan_sandy_loam(15.0))), 5)
    0.07931
    """
    k = soil.pressure_modulus(tire.width)
    return np.asarray((tire.ground_pressure / k) ** (1.0 / soil.n), dtype=float)


def compaction_resistance_rigid(load: ArrayLike, tire: Tire, soil: Soil) -> np.ndarray:
    """Compaction resistance Rc [N] of a rigid wheel (eq. 22).

    ``Rc = (3W / ((3-n) sqrt(2R)))^((2n+2)/(2n+1)) / ((n+1) (kc + b kphi)^(1/(2n+1)))``.
    """
    w = np.maximum(np.asarray(load, dtype=float), 0.0)
    n, b, R = soil.n, tire.width, tire.radius
    e = 2.0 * n + 1.0
    kbk = soil.kc + b * soil.kphi
    return (3.0 * w / ((3.0 - n) * np.sqrt(2.0 * R))) ** ((2.0 * n + 2.0) / e) / (
        (n + 1.0) * kbk ** (1.0 / e)
    )


def compaction_resistance_flexible(tire: Tire, soil: Soil) -> np.ndarray:
    """Compaction resistance Rc [N] of a flexible tire (eq. 31).

    ``Rc = b / (n + 1) (kc/b + kphi)^(-1/n) p_agp^((n+1)/n)``: the work of
    pressing a strip of width b down to the flexible sinkage of eq. 25.
    """
    n, b = soil.n, tire.width
    k = soil.pressure_modulus(b)
    return np.asarray(
        b / (n + 1.0) * k ** (-1.0 / n) * tire.ground_pressure ** ((n + 1.0) / n),
        dtype=float,
    )


class WheelSoil(NamedTuple):
    """Tire and soil parameters flattened to 1-D arrays, one entry per wheel.

    The internal currency of the wheel kernels: built once per call by
    :func:`flatten`, then indexed to the wheels still being iterated.
    """

    R: np.ndarray
    b: np.ndarray
    p_agp: np.ndarray
    slip: np.ndarray
    rebound: np.ndarray
    k: np.ndarray
    kbk: np.ndarray
    n: np.ndarray
    c: np.ndarray
    tan_phi: np.ndarray
    K: np.ndarray

    def take(self, index: np.ndarray) -> WheelSoil:
        """The parameters of the wheels ``index`` (an integer array)."""
        return WheelSoil(*(field[index] for field in self))


def _fields(tire: Tire, soil: Soil) -> dict[str, ArrayLike]:
    return {
        "R": tire.radius,
        "b": tire.width,
        "p_agp": tire.ground_pressure,
        "slip": tire.slip,
        "rebound": tire.rebound_ratio,
        "kc": soil.kc,
        "kphi": soil.kphi,
        "n": soil.n,
        "c": soil.cohesion,
        "phi": soil.friction_angle,
        "K": soil.shear_modulus,
    }


def broadcast_shape(x: ArrayLike, tire: Tire, soil: Soil) -> tuple[int, ...]:
    """The shape of ``x`` broadcast with every tire and soil field.

    Raises:
        ValueError: if they do not broadcast, naming the shapes.
    """
    fields = _fields(tire, soil)
    try:
        return np.broadcast_shapes(np.shape(x), *(np.shape(v) for v in fields.values()))
    except ValueError:
        shapes = ", ".join(f"{k}{np.shape(v)}" for k, v in fields.items() if np.ndim(v))
        raise ValueError(
            f"the tire and soil fields must broadcast against the input shape "
            f"{np.shape(x)}; got {shapes}. Give arrays of compatible shapes."
        ) from None


#: Recently flattened parameters, keyed by the identity of the (immutable)
#: tire and soil: a car stepping thousands of times flattens them once.
_FLAT_CACHE: dict[tuple, tuple[Tire, Soil, WheelSoil]] = {}
_FLAT_CACHE_SIZE = 32


def flatten(shape: tuple[int, ...], tire: Tire, soil: Soil) -> WheelSoil:
    """Broadcast tire and soil to ``shape`` and flatten (see :class:`WheelSoil`).

    ``shape`` must be the full broadcast shape (:func:`broadcast_shape`).
    Tires and soils are frozen and their arrays read-only, so the result is
    cached by their identity (the cache holds them, so an id is never
    reused while cached).

    Raises:
        ValueError: if ``kc / b + kphi`` or
            ``kc + b kphi`` is not positive (the soil would carry no load).
    """
    key = (tuple(shape), id(tire), id(soil))
    hit = _FLAT_CACHE.get(key)
    if hit is not None and hit[0] is tire and hit[1] is soil:
        return hit[2]
    ws = _flatten(tuple(shape), tire, soil)
    if len(_FLAT_CACHE) >= _FLAT_CACHE_SIZE:
        _FLAT_CACHE.pop(next(iter(_FLAT_CACHE)))
    _FLAT_CACHE[key] = (tire, soil, ws)
    return ws


def _flatten(full: tuple[int, ...], tire: Tire, soil: Soil) -> WheelSoil:
    fields = _fields(tire, soil)
    flat = {
        k: np.broadcast_to(np.asarray(v, dtype=float), full).ravel()
        for k, v in fields.items()
    }
    k = flat["kc"] / flat["b"] + flat["kphi"]
    kbk = flat["kc"] + flat["b"] * flat["kphi"]
    if np.any(k <= 0.0) or np.any(kbk <= 0.0):
        raise ValueError(
            "the soil's kc / b + kphi and kc + b kphi must be positive for the tire "
            f"width; got min {float(np.min(k)):.6g} and {float(np.min(kbk)):.6g}. "
            "Check kc, kphi and the width."
        )
    for value in flat.values():
        value.setflags(write=False)
    k.setflags(write=False)
    kbk.setflags(write=False)
    tan_phi = np.tan(flat["phi"])
    tan_phi.setflags(write=False)
    return WheelSoil(
        R=flat["R"],
        b=flat["b"],
        p_agp=flat["p_agp"],
        slip=flat["slip"],
        rebound=flat["rebound"],
        k=k,
        kbk=kbk,
        n=flat["n"],
        c=flat["c"],
        tan_phi=tan_phi,
        K=flat["K"],
    )
