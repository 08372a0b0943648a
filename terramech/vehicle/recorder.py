"""The samples of a run of n model copies, recorded step by step.

One recorder for a single run (n = 1) and for lock-step copies: a sample is
copied into block buffers of :attr:`Recorder.BLOCK` samples (the positions,
the wheel states as the coupling packed them, the kinematics), and each
block is written into the (n, T, ...) arrays in one assignment per field.
Copying at once, rather than keeping the step's arrays until the block is
written, lets the next step's arrays reuse memory still in the cache (fresh
memory for each of 64 steps made the compiled plugin step half as slow
again).
"""

from __future__ import annotations

import numpy as np

from terramech.vehicle.model import CarModel
from terramech.vehicle.outputs import OUTPUTS
from terramech.vehicle.result import CarResult
from terramech.wheel.state import VALUE_FIELDS, unpack_state

__all__ = ["BLANK", "Recorder"]

#: What a sample holds before it is written, or after a copy stopped: NaN,
#: and these for the integer and flag fields.
BLANK = {"mode": -1, "status": -1, "converged": False}

_CHASSIS = ("heave", "pitch", "roll")
#: What a car that drives itself records each step besides its positions.
_KINEMATICS = ("speed", "slip", "spin_rate")
#: The arrays a sample's parts are written to, where the names differ.
_NAMES = {"wheel_height": "bounce"}
_DTYPES = {"mode": np.int8, "status": np.int8, "converged": bool}


class Recorder:
    """The recorded samples of n copies, (n, T, ...), blank until written.

    Args:
        names: the car's element indices in its model.
        n_copies: n.
        n_samples: T, the samples the run may record.
        wheel_fields: the :class:`~terramech.wheel.state.WheelState` fields
            to keep.

    Attributes:
        arrays: every recorded array by name: the car's outputs
            (:data:`~terramech.vehicle.outputs.OUTPUTS`) and the wheel
            fields, (n, T) or (n, T, 4).
    """

    BLOCK = 64

    def __init__(self, names: CarModel, n_copies: int, n_samples: int, wheel_fields):
        self.names = names
        self.wheel_fields = tuple(wheel_fields)
        self.arrays: dict[str, np.ndarray] = {}
        for field in CarResult.car_fields():
            per_wheel = OUTPUTS[field].per_wheel
            shape = (n_copies, n_samples, 4) if per_wheel else (n_copies, n_samples)
            self.arrays[field] = np.full(shape, np.nan)
        for name in self.wheel_fields:
            self.arrays[name] = np.full(
                (n_copies, n_samples, 4),
                BLANK.get(name, np.nan),
                dtype=_DTYPES.get(name, float),
            )
        self._block: dict | None = None  # part -> (BLOCK, ...) buffer
        self._pending = 0
        self.written = 0

    @property
    def n_recorded(self) -> int:
        """Samples recorded so far (written or pending)."""
        return self.written + self._pending

    def add(self, qpos: np.ndarray, step, kinematics=None) -> None:
        """Keep the next sample: every copy's positions and the coupling step.

        Args:
            qpos: (n, nq) the positions.
            step: the :class:`~terramech.vehicle.coupling.CouplingStep` (or
                anything with its ``wheel_height``, ``values``, ``codes``
                and ``converged``).
            kinematics: a car that drives itself: its ``travel`` and
                ``speed`` (n,), ``slip``, ``spin_rate`` and
                ``terrain_height`` (n, 4) by name, or several stacked
                under a tuple of their names ((k, n, 4): one copy, not k);
                None for a prescribed car (they are known before the run:
                :meth:`finish` takes them).

        Everything is copied: the arrays given may change afterwards.
        """
        parts = {
            "qpos": qpos, "wheel_height": step.wheel_height,
            VALUE_FIELDS: step.values, ("mode", "status"): step.codes,
            "converged": step.converged,
        }  # fmt: skip
        if kinematics is not None:
            parts.update(kinematics)
        if self._block is None:
            self._block = {
                name: np.empty((self.BLOCK, *np.shape(v)), dtype=np.asarray(v).dtype)
                for name, v in parts.items()
            }
        j = self._pending
        block = self._block
        for name, v in parts.items():
            block[name][j] = v
        self._pending = j + 1
        if self._pending == self.BLOCK:
            self.flush()

    def filled(self, n_samples: int) -> None:
        """Mark ``n_samples`` samples written straight into :attr:`arrays`.

        A run recorded in C (:mod:`terramech.vehicle.callback_run`) writes
        each copy's samples into the (n, T, ...) arrays itself.
        """
        self.flush()
        self.written = n_samples

    def flush(self) -> None:
        """Write the pending samples."""
        b = self._pending
        if not b:
            return
        s0, s1 = self.written, self.written + b
        names, out = self.names, self.arrays
        for part, buffer in self._block.items():
            samples = buffer[:b]  # (b, n, ...), or (b, k, n, ...) stacked
            if part == "qpos":
                q = samples.swapaxes(0, 1)  # (n, b, nq)
                for k, name in enumerate(_CHASSIS):
                    out[name][:, s0:s1] = q[:, :, names.chassis_qpos[k]]
                out["compression"][:, s0:s1] = q[:, :, names.slide_qpos]
            elif isinstance(part, tuple):  # rows by name; those not kept skipped
                for k, name in enumerate(part):
                    if name in out:
                        out[name][:, s0:s1] = samples[:, k].swapaxes(0, 1)
            else:
                out[_NAMES.get(part, part)][:, s0:s1] = samples.swapaxes(0, 1)
        self.written, self._pending = s1, 0

    def finish(
        self, n_valid: np.ndarray, travel, heights, kinematics=None
    ) -> dict[str, np.ndarray]:
        """Every array (n, T, ...), blank past each copy's stop.

        Args:
            n_valid: (n,) samples of each copy before it stopped.
            travel: (n, T') x of the recorded samples, or None where the
                samples hold it (a car that drives itself).
            heights: (n, T', 4) terrain heights of the recorded samples, or
                None where the samples hold them.
            kinematics: the ``speed``, ``slip`` and ``spin_rate`` of
                prescribed runs (:func:`~terramech.vehicle.run.prescribed_kinematics`,
                (n, T'...)), or None where the samples hold them.
        """
        self.flush()
        s1 = self.written
        if travel is not None:
            self.arrays["travel"][:, :s1] = travel
        if heights is not None:
            self.arrays["terrain_height"][:, :s1] = heights
        if kinematics is not None:
            for name in _KINEMATICS:
                self.arrays[name][:, :s1] = kinematics[name][:, :s1]
        for i in np.flatnonzero(n_valid < s1):
            stop = int(n_valid[i])
            for name, array in self.arrays.items():
                array[i, stop:] = BLANK.get(name, np.nan)
        return self.arrays

    def car_result(self, time, travel, heights, kinematics=None) -> CarResult:
        """The recording of a single run (n = 1), its samples so far.

        Args:
            time: (T,) the run's sample times [s].
            travel: (T,) x [m] at them, or None where the samples hold it.
            heights: (T, 4) the terrain heights under the wheels [m], or None
                where the samples hold them.
            kinematics: as in :meth:`finish` (n = 1), or None.
        """
        k = self.n_recorded
        arrays = self.finish(
            np.array([k]), None if travel is None else travel[None, :k],
            None if heights is None else heights[None, :k], kinematics,
        )  # fmt: skip
        one = {name: array[0] for name, array in arrays.items()}
        values = np.stack([one[name] for name in VALUE_FIELDS])
        codes = np.stack([one["mode"], one["status"]])
        wheel = unpack_state(values, codes, one["converged"])
        car = {field: one[field] for field in CarResult.car_fields()}
        return CarResult(time=time, **car, wheel=wheel)
