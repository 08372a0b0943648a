"""What one wheel evaluation gives: its mode, status and forces (docs/model.md §4b).

:class:`WheelState` holds every field of an evaluation as arrays of the
input's shape. Its float fields are declared as outputs
(:func:`terramech.fields.output`: units, long name, results name, plot
label, the wheel table's error budget): the results files, the plots, the
command line and the table read them from there. The step loops carry a
state packed into three arrays (:func:`pack_state`), in the order of
:data:`VALUE_FIELDS`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields

import numpy as np

from terramech.fields import output, outputs

__all__ = [
    "RECORDED_FIELDS",
    "RECORD_UNITS",
    "VALUE_FIELDS",
    "Mode",
    "Status",
    "WheelState",
    "empty_state",
    "pack_state",
    "unpack_state",
]


class Mode(enum.IntEnum):
    """Which model carries the wheel (stored as int8; CF flag values)."""

    AIRBORNE = 0
    RIGID = 1
    FLEXIBLE = 2


class Status(enum.IntEnum):
    """Why a root find ended (stored as int8)."""

    OK = 0
    BOTTOMED_OUT = 1
    SUNK = 2
    NOT_CONVERGED = 3


# Every wheel output is per wheel; its interpolation error in the wheel table
# is measured against the load, the load times R, 10 R or 10 p_agp.
_FORCE = {"per_wheel": True, "tolerance": "force"}
_TORQUE = {"per_wheel": True, "tolerance": "torque"}
_LENGTH = {"per_wheel": True, "tolerance": "length"}
_PRESSURE = {"per_wheel": True, "tolerance": "pressure"}


@dataclass(frozen=True, eq=False)
class WheelState:
    """Everything one evaluation gives, each an array of the input's shape.

    Attributes:
        mode: :class:`Mode` as int8.
        status: :class:`Status` as int8.
        converged: whether |N - W| <= rtol W was reached (True when airborne).
        load: wheel load W [N] (given, or ``k1 (gap - sinkage)``); called
            ``wheel_load`` in the results files.
        normal_load: N [N] from eq. 20 over the contact.
        sinkage: sinkage z0 [m].
        deflection: tire deflection delta [m] (0 unless flexible).
        critical_pressure: p_cr [Pa] at the load W (eq. 16).
        tractive_force: F [N] (eq. 21).
        drawbar_pull: Fd [N] (eq. 23).
        torque: T [N m] (eq. 24).
        resistance: compaction resistance Rc [N] (eq. 22 rigid, eq. 31
            flexible).
        rigid_sinkage: the rigid-wheel sinkage [m] of docs/model.md §4b step 2
            (0 where not computed); kept to warm-start the next step, not
            recorded.
    """

    mode: np.ndarray
    status: np.ndarray
    converged: np.ndarray
    load: np.ndarray = output(
        "N", "tire load W on the unsprung mass", "tire load W [kN]", 1e-3,
        name="wheel_load", **_FORCE,
    )  # fmt: skip
    normal_load: np.ndarray = output(
        "N", "normal load N from the contact integrals", "normal load N [kN]", 1e-3,
        **_FORCE,
    )  # fmt: skip
    sinkage: np.ndarray = output("m", "sinkage z0", "sinkage z0 [mm]", 1e3, **_LENGTH)
    deflection: np.ndarray = output(
        "m", "tire deflection delta", "deflection [mm]", 1e3, **_LENGTH
    )
    critical_pressure: np.ndarray = output(
        "Pa", "critical pressure p_cr", "p_cr [kPa]", 1e-3, **_PRESSURE
    )
    tractive_force: np.ndarray = output(
        "N", "tractive force F", "tractive force F [kN]", 1e-3, **_FORCE
    )
    drawbar_pull: np.ndarray = output(
        "N", "drawbar pull Fd", "drawbar pull Fd [kN]", 1e-3, **_FORCE
    )
    torque: np.ndarray = output(
        "N m", "tractive torque T", "torque T [kN m]", 1e-3, **_TORQUE
    )
    resistance: np.ndarray = output(
        "N", "compaction resistance Rc", "resistance Rc [kN]", 1e-3, **_FORCE
    )
    rigid_sinkage: np.ndarray = output(
        "m", "rigid-wheel sinkage (warm start)", "rigid sinkage [mm]", 1e3,
        recorded=False, **_LENGTH,
    )  # fmt: skip

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of every field."""
        return self.load.shape

    def as_dict(self) -> dict[str, np.ndarray]:
        """The fields by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, index) -> WheelState:
        """The state of some wheels (numpy indexing on every field)."""
        return WheelState(**{k: v[index] for k, v in self.as_dict().items()})

    def record(self, index=()) -> dict[str, float | str | bool]:
        """One wheel as plain values, in SI units: what ``terramech wheel`` prints.

        Keys (:data:`RECORD_UNITS`): ``mode``, the recorded floats
        (``load``, ``normal_load``, ..., ``resistance``), ``converged`` and
        ``status`` (mode and status as lower-case names).

        >>> from terramech.wheel import Soil, Tire, solve_load
        >>> solve_load(5000.0, Tire(), Soil.michigan_sandy_loam()).record()["mode"]
        'rigid'
        """
        out: dict[str, float | str | bool] = {
            "mode": Mode(int(self.mode[index])).name.lower()
        }
        for name in _RECORDED_VALUES:
            out[name] = float(getattr(self, name)[index])
        out["converged"] = bool(self.converged[index])
        out["status"] = Status(int(self.status[index])).name.lower()
        return out


#: The float fields of :class:`WheelState`, in the order of a packed state.
#: The tire load comes first: the step loops write ``values[0]``.
VALUE_FIELDS: tuple[str, ...] = tuple(o.field for o in outputs(WheelState))
assert VALUE_FIELDS[0] == "load"

#: The fields a run records for every wheel: all but the warm-start helper.
RECORDED_FIELDS: tuple[str, ...] = tuple(
    f.name
    for f in fields(WheelState)
    if f.name not in {o.field for o in outputs(WheelState) if not o.recorded}
)


_RECORDED_VALUES = tuple(o.field for o in outputs(WheelState) if o.recorded)

#: The keys of :meth:`WheelState.record` and their units.
RECORD_UNITS: dict[str, str] = {
    "mode": "",
    **{o.field: o.units for o in outputs(WheelState) if o.recorded},
    "converged": "",
    "status": "",
}


def empty_state(shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A packed state of airborne wheels: zeros, mode and status 0, converged."""
    return (
        np.zeros((len(VALUE_FIELDS), *shape)),
        np.zeros((2, *shape), dtype=np.int8),
        np.ones(shape, dtype=bool),
    )


def pack_state(state: WheelState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A state as three arrays: the step loops' and the wheel table's layout.

    Returns:
        ``(values, codes, converged)``: (F, *shape) floats in the order of
        :data:`VALUE_FIELDS`, (2, *shape) int8 mode and status, and
        (*shape) bool.
    """
    values = np.stack([np.asarray(getattr(state, f), float) for f in VALUE_FIELDS])
    codes = np.stack([state.mode, state.status]).astype(np.int8)
    return values, codes, np.asarray(state.converged, dtype=bool)


def unpack_state(values, codes, converged) -> WheelState:
    """The :class:`WheelState` of packed arrays (its fields are views of them).

    Equal to ``WheelState(**fields)`` at a fraction of the cost of a frozen
    dataclass's ``__init__`` (there is nothing to check).
    """
    state = object.__new__(WheelState)
    state.__dict__.update(zip(VALUE_FIELDS, values, strict=True))
    state.__dict__.update(mode=codes[0], status=codes[1], converged=converged)
    return state
