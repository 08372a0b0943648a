"""Lock-step copies run in C: the coupling as MuJoCo's control callback.

:func:`run_in_c` is the loop of :func:`terramech.vehicle.batch.simulate_copies`
with the coupling compiled into MuJoCo's own step
(:mod:`terramech.vehicle._callback_kernel`): the batch steps a stretch of
steps at a time in C, on its own threads, and MuJoCo calls the callback for
each copy at each step (each RK4 stage), which reads the wheels, writes
the forces and records the samples. Python runs between stretches only (to
report progress and take stopped copies out), and inside the callback only
for the wheels the wheel table leaves to the direct solve
(:meth:`CallbackBatch.solve_left`, under the GIL).

The numbers are those of the Python loop: the same compiled table lookup,
the same gaps, the same direct solves with the same warm starts (one copy's
wheels per call, as a single run solves them), the same stop rules (a copy
stops before the step at which MuJoCo warned, whose state is not finite, or
whose root find failed). Tested equal, array for array, in
``tests/vehicle/test_callback_run.py``.

The callback is MuJoCo's one global ``mjcb_control``
(:func:`terramech.callbacks.shared` installs it around the run): batches in
other threads share it; a Python callback held meanwhile refuses to run.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable

import mujoco
import numpy as np

from terramech import callbacks
from terramech.vehicle import _callback_kernel as kernel
from terramech.vehicle.coupling import CarCoupling
from terramech.vehicle.data_layout import layout
from terramech.vehicle.model import CarModel
from terramech.vehicle.recorder import Recorder
from terramech.vehicle.result import failure_message, not_finite_message
from terramech.vehicle.run import RK4_HALF_STEPS
from terramech.vehicle.simulate import warning_message
from terramech.wheel.state import VALUE_FIELDS, unpack_state

__all__ = ["AVAILABLE", "CallbackBatch", "applies", "run_in_c"]

#: Whether batches can run in C here (numba, not switched off).
AVAILABLE = kernel.AVAILABLE

_VEL = mujoco.mjtStage.mjSTAGE_VEL
_keys = itertools.count(1)
_COMPILING = threading.Lock()
#: Progress reports (and the Python work between stretches) per run.
STRETCHES = 100


def applies(coupling: CarCoupling) -> bool:
    """Whether a batch with this coupling can run in C.

    It needs numba (not switched off), a tabulated soil, virgin soil (no
    ruts: their memory is kept in Python) and the wheels' joint chains (the
    loads go into ``qfrc_applied`` as ``J^T F``).
    """
    wheels = coupling.wheels
    return (
        AVAILABLE
        and wheels.table is not None
        and wheels.compiled
        and coupling.ruts is None
        and coupling.jacobian is not None
    )


class CallbackBatch:
    """What the callback reads and writes for one batch of n copies.

    Args:
        coupling: the batch's coupling (its table, tire and damper).
        names: the car's element indices.
        heights: (S, n, W) terrain heights [m] under the wheels at every step
            (S = n_steps + 1), or at every half step with RK4
            (S = 2 n_steps + 1).
        stages: 1 (Euler) or 4 (RK4).
        every: record every ``every``-th step.
        n_samples: T, the samples recorded.
        model: one copy's model (its sizes).
        warnings: (n, mjNWARNING) the copies' warning counts at the start.
        rec: the recorder whose arrays the callback writes the samples into.

    Attributes:
        status: (n, 4) int64 per copy: why it stopped (0: running), the
            first step not recorded, its last call, how many wheel-calls the
            direct solve took.
        errors: exceptions raised in :meth:`solve_left`, (copy, error).
    """

    def __init__(self, coupling, names: CarModel, heights, stages, every, n_samples,
                 model, warnings, rec: Recorder):  # fmt: skip
        S, n, W = heights.shape
        table = coupling.wheels.table
        base, log_gap0, step, columns, cells = table.kernel((n, W))
        F = columns.shape[0]
        self.table, self.n, self.W, self.F = table, n, W, F
        self.stages = stages
        vehicle = coupling.vehicle
        radius = np.asarray(coupling.wheels.radius, dtype=float).reshape(-1)
        mr = vehicle.damper != "linear"

        def per_copy(value) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(np.asarray(value, float), n))

        keep = {  # every array the callback reads or writes, kept alive here
            # copy-major: a copy's steps read one run of memory, not one
            # cache line per step
            "heights": np.ascontiguousarray(heights.swapaxes(0, 1), dtype=float),
            "bodies": np.asarray(names.wheel_bodies, dtype=np.int64),
            "dofs": np.asarray(names.slide_dofs, dtype=np.int64),
            "radius": per_copy(radius),
            "base": np.ascontiguousarray(base, dtype=np.int64),
            "columns": np.ascontiguousarray(columns),
            "ints": np.ascontiguousarray(cells.ints),
            "floats": np.ascontiguousarray(cells.floats),
            # at least one row: an empty array's address is not one to read
            "nodes": np.ascontiguousarray(
                cells.nodes if cells.nodes.shape[0] else np.zeros((1, 2, 8 + F))
            ),
            "out": np.zeros((F, n * W)),
            "codes": np.zeros((2, n * W), dtype=np.int8),
            "flags": np.ones((2, n * W), dtype=bool),
            "z": np.full((n, W), np.nan),
            "gaps": np.full((n, W), np.nan),
            "mrf": per_copy(vehicle.mr_yield_force if mr else 0.0),
            "mrv": per_copy(vehicle.mr_velocity if mr else 1.0),
            "rec_ptrs": _record_addresses(rec, n, n_samples, W),
            "rec_index": np.concatenate([names.chassis_qpos, names.slide_qpos]).astype(
                np.int64
            ),
            "status": np.zeros((n, 4), dtype=np.int64),
            "warnings": np.zeros((n, warnings.shape[1], 2), dtype=np.int32),
            "fctx": np.array([log_gap0, step], dtype=float),
            "prev_warn": np.ascontiguousarray(warnings, dtype=np.int32),
            # the loads as J^T F: the wheels' joint chains
            "jbodies": np.ascontiguousarray(coupling.jacobian.bodies),
            "jdofs": np.ascontiguousarray(coupling.jacobian.dofs),
            "jjoints": np.ascontiguousarray(coupling.jacobian.joints),
            "jhinge": np.ascontiguousarray(coupling.jacobian.hinge),
            "jchain": np.ascontiguousarray(coupling.jacobian.chain),
        }
        self.arrays = keep
        self.status, self.errors = keep["status"], []
        self.key = next(_keys)
        sizes = {
            "n": n, "W": W, "F": F, "stages": stages, "every": every,
            "T": n_samples, "nq": model.nq, "nv": model.nv, "nbody": model.nbody,
            "K": cells.n_points, "mr": int(mr), "S": S, "PK": columns.shape[1],
            "ncell": cells.ints.shape[1], "nwarn": warnings.shape[1], "key": self.key,
            "J": max(1, cells.nodes.shape[0]), "NW": 8 + F,
            "D": coupling.jacobian.dofs.shape[1],
            "nchain": coupling.jacobian.chain.size, "njnt": model.njnt,
        }  # fmt: skip
        ctx = np.zeros(len(kernel.CTX), dtype=np.int64)
        for i, name in enumerate(kernel.CTX):
            ctx[i] = sizes[name] if name in sizes else keep[name].ctypes.data
        self.ctx = ctx

    def mark(self, userdata: np.ndarray, running: np.ndarray) -> None:
        """Write every running copy's context into its ``userdata`` (n, 5)."""
        userdata[:] = 0.0
        userdata[running, 0] = kernel.MAGIC
        userdata[:, 1] = np.arange(self.n)
        userdata[:, 2] = float(self.ctx.ctypes.data)

    def solve_left(self, c: int) -> int:
        """Solve copy c's wheels the table left; 0 if sound, else 1 (the GIL held)."""
        values, codes, flags = self._columns(c)
        a = self.arrays
        cols = slice(self.W * c, self.W * (c + 1))
        gaps = a["gaps"][c][None]  # (1, W)
        # The loads of the last step are still where the table left a wheel:
        # the Python loop's warm start (only sinkage and deflection are read).
        warm = unpack_state(values[:, None], codes[:, None], flags[1][None])
        self.table.complete(gaps, values, codes, flags, warm, base=a["base"][cols])
        sound = flags[1].all() and np.isfinite(values[0]).all()
        return 0 if sound else 1

    def _columns(self, c: int) -> tuple:
        """Copy c's columns of the working arrays: values, codes, flags (views)."""
        a, cols = self.arrays, slice(self.W * c, self.W * (c + 1))
        return a["out"][:, cols], a["codes"][:, cols], a["flags"][:, cols]

    def call_time(self, c: int, timestep: float) -> float:
        """The time [s] of copy c's last call (RK4: of its stage)."""
        j = int(self.status[c, 2])
        k, stage = divmod(j, self.stages)
        if self.stages == 1:
            return k * timestep
        return (2 * k + RK4_HALF_STEPS[stage]) * 0.5 * timestep

    def message(self, c: int, timestep: float, model, counters) -> str:
        """Why copy c stopped."""
        reason, stop = int(self.status[c, 0]), int(self.status[c, 1])
        a = self.arrays
        if reason == kernel.WARNED:
            w = a["warnings"][c]
            return warning_message(w[:, 1], w[:, 0], stop * timestep, model) or ""
        if reason == kernel.NOT_FINITE:
            return not_finite_message(self.call_time(c, timestep))
        if reason == kernel.FAILED:
            values, codes, flags = self._columns(c)
            state = unpack_state(values, codes, flags[1])
            t = self.call_time(c, timestep)
            text = failure_message(t, a["z"][c], a["gaps"][c], state)
            return text or not_finite_message(t)
        # MuJoCo reset the copy (its marker is gone): the warning says why.
        return warning_message(counters[:, 1], counters[:, 0], stop * timestep, model)


def run_in_c(
    batch,
    models,
    names: CarModel,
    coupling: CarCoupling,
    heights: np.ndarray,
    *,
    stages: int,
    every: int,
    n_samples: int,
    timestep: float,
    running: np.ndarray,
    messages: list,
    rec: Recorder,
    progress: Callable[[float], None] | None = None,
) -> np.ndarray:
    """Run a batch to its end with the coupling in MuJoCo's step.

    Args:
        batch: the persistent ``mujoco.batch.Batch``, forwarded to its rest
            state (``stage=mjSTAGE_VEL``).
        models: the copies' models (for warning messages).
        names: the car's element indices.
        coupling: the batch's :class:`~terramech.vehicle.coupling.CarCoupling`
            (:func:`applies` must hold).
        heights: see :class:`CallbackBatch`.
        stages: 1 (Euler) or 4 (RK4).
        every: record every ``every``-th step.
        n_samples: T, the samples to record.
        timestep: the time step [s].
        running: (n,) bool, the copies that start (changed in place).
        messages: per copy, '' or why it stopped (changed in place).
        rec: the recorder; the callback writes every sample into its arrays.
        progress: called now and then with the fraction of steps done.

    Returns:
        (n,) the samples each copy recorded before it stopped.
    """
    n_steps = (heights.shape[0] - 1) // (2 if stages == 4 else 1)
    counters = batch.warning
    context = CallbackBatch(coupling, names, heights, stages, every, n_samples,
                            models[0], np.array(counters[:, :, 1]), rec)  # fmt: skip
    userdata = batch.bind("userdata")
    context.mark(userdata, running)
    kernel.CONTEXTS[context.key] = context
    with _COMPILING:  # one callback per process, also when threads start at once
        _, function = kernel.callback(layout())
    stretch = max(1, math.ceil(n_steps / STRETCHES))
    done = 0

    def every_running():
        ids = np.flatnonzero(running)
        return None if ids.size == running.size else ids

    try:
        with callbacks.shared(function):
            while done < n_steps and running.any():
                nstep = min(stretch, n_steps - done)
                batch.step(ids=every_running(), nstep=nstep, stage=_VEL)
                done += nstep
                _take_stopped(context, userdata, running)
                if progress is not None:
                    progress(done / n_steps)
            if running.any():  # the last state's coupling and sample
                batch.forward(ids=every_running())
                _take_stopped(context, userdata, running)
    finally:
        kernel.CONTEXTS.pop(context.key, None)
        userdata[:, 0] = 0.0
    status = context.status
    n_valid = np.full(running.size, n_samples)
    for c in range(running.size):
        if messages[c]:  # stopped at rest
            n_valid[c] = 0
        elif status[c, 0] != kernel.RUNNING:
            n_valid[c] = min(n_samples, -(-int(status[c, 1]) // every))
            messages[c] = context.message(c, timestep, models[c], counters[c])
    rec.filled(n_samples)
    return n_valid


def _record_addresses(rec: Recorder, n: int, T: int, W: int) -> np.ndarray:
    """The addresses of the recorder's arrays, as ``_record`` reads them (0: none)."""
    arrays = rec.arrays
    names = (
        *VALUE_FIELDS, "heave", "pitch", "roll", "compression", "bounce", "mode",
        "status", "converged",
    )  # fmt: skip
    out = np.zeros(len(names), dtype=np.int64)
    for i, name in enumerate(names):
        array = arrays.get(name)
        if array is None:
            continue
        per_wheel = (n, T, W) if array.ndim == 3 else (n, T)
        if array.shape != per_wheel or not array.flags.c_contiguous:
            raise ValueError(f"recorder array {name!r} is {array.shape}")
        out[i] = array.ctypes.data
    return out


def _take_stopped(context: CallbackBatch, userdata, running) -> None:
    """Take the copies that stopped out of ``running`` (in place).

    A copy MuJoCo reset (its marker zeroed with the rest of its data) stopped
    after its last call: the callback never saw it again. An error raised in
    the callback's Python part is raised here.
    """
    if context.errors:
        c, error = context.errors[0]
        raise RuntimeError(f"copy {c}: the direct solve raised {error!r}") from error
    status = context.status
    reset = running & (userdata[:, 0] != kernel.MAGIC)
    reset &= status[:, 0] == kernel.RUNNING
    for c in np.flatnonzero(reset):
        status[c, 0] = kernel.RESET
        status[c, 1] = int(status[c, 2]) // context.stages + 1
    running &= status[:, 0] == kernel.RUNNING
