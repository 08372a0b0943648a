"""Many model copies of the car stepped in lock step, one soil solve per step.

Every copy is its own ``MjModel`` (its vehicle applied by
:func:`terramech.vehicle.apply_vehicle`, with the constants ``mj_setConst``
derives from the masses, and its own heightfield), and all of them run in
one ``mujoco.batch.Batch`` (``set_models``) stepped with
``stage=mjSTAGE_VEL``, which equals ``mj_step1``/``mj_step2`` bit for bit
(``shared/notes/MUJOCO.md``). Between two steps the wheels of every copy go
through ONE call of :func:`terramech.car.coupling_forces`: the soil, tire
and vehicle fields are stacked, one value per copy, so a wheel of copy i sees
exactly the numbers it would see alone.

The arithmetic of each copy is the arithmetic of :func:`terramech.car.simulate`
for that copy alone, so :func:`simulate_copies` of one copy returns the
deterministic run bit for bit, and a batch equals its copies run one at a
time (``tests/test_collocation.py``). The stacked ground is built once per
batch, so its wheel table (:mod:`terramech.wheel_table`) is tabulated once
for all the copies' soils, one row per distinct soil. Two places where a
vectorised call is not elementwise are handled here:

- :meth:`terramech.car.SoilGround.rest_gap` refines the gaps until every
  wheel of the call carries its load; :func:`_rest_gaps` runs the same
  steps for all copies and stops each copy when its own four wheels are
  done, as that copy alone would.
- the direct :func:`terramech.wheel.solve_gap` warm-starts the flexible
  tires' deflections only when every flexible tire of the call has a
  previous deflection. With ``SoilGround(method="direct")``, when a tire of
  one copy turns flexible, the copies it did not concern are solved again
  on their own (only at such steps). The table method's rare direct
  fallbacks share that rule; the tests compare batches with loops on it.

While every copy runs, a step with the tabulated soil is one call from
MuJoCo's bound arrays to the tire loads in ``xfrc_applied``
(``terramech.car._Wheels.couple``; compiled with the optional numba extra),
and the recorded wheel states stay packed arrays, written into the results
in blocks of 64 steps: per copy, the coupled step costs about 1.5 times
MuJoCo's own (``benchmarks/run.py``).

Two limits: copies of one batch share one wheel-table grid, which spans the
largest tire radius among them, so with an uncertain ``tire.radius`` a
batch agrees with its copies alone to the table's accuracy (1e-6 of the
load) rather than bit for bit; and all copies need one time step and
duration (they step together).

A copy that fails (a non-finite state, a root find that did not converge,
a MuJoCo warning) stops there, as :func:`~terramech.car.simulate` does with
``raise_on_failure=False``: its later samples are NaN, it is marked
incomplete with the message ``simulate`` would give, and the other copies go
on (the stopped copy stays in the soil call, its wheels lifted clear of the
ground, so that the call keeps its shape and its table).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import mujoco
import mujoco.batch
import numpy as np

from terramech.car import (
    Coupling,
    Ground,
    RigidGround,
    Run,
    SoilGround,
    _failure,
    _Names,
    _set_rest,
    _warnings,
    _Wheels,
    coupling_forces,
    load_model,
    wheel_terrain_heights,
)
from terramech.soil import Soil
from terramech.terrain import Heightfield, write_heightfield
from terramech.tire import Tire
from terramech.vehicle import Vehicle, apply_vehicle
from terramech.wheel import VALUE_FIELDS, Mode, WheelState, pack_state, solve_load

__all__ = ["RECORDED_WHEEL_FIELDS", "CopiesResult", "Copy", "simulate_copies"]

#: The :class:`~terramech.wheel.WheelState` fields recorded for every wheel
#: (all but the warm-start helper ``rigid_sinkage``).
RECORDED_WHEEL_FIELDS = tuple(
    f.name for f in dataclasses.fields(WheelState) if f.name != "rigid_sinkage"
)

_VEL = mujoco.mjtStage.mjSTAGE_VEL


@dataclass(frozen=True, eq=False)
class Copy:
    """One model copy: what :func:`terramech.car.simulate` takes for one run.

    Attributes:
        heightfield: the grid the copy drives on (and draws).
        vehicle: the vehicle; numbers only.
        ground: :class:`~terramech.car.SoilGround` or
            :class:`~terramech.car.RigidGround`; numbers only.
        run: speed, start, duration and time step. Every copy of a batch
            needs the same time step and number of steps.
    """

    heightfield: Heightfield
    vehicle: Vehicle
    ground: Ground
    run: Run


@dataclass(frozen=True, eq=False)
class CopiesResult:
    """Time series of n copies, recorded every ``every`` steps (T samples).

    Attributes:
        time: t [s], (T,).
        travel: the centre of mass's x, ``x0 + v t`` [m], (n, T).
        heave: z2 [m], (n, T).
        pitch: theta [rad], (n, T).
        roll: phi [rad], (n, T).
        bounce: wheel-centre heights Z_i [m], (n, T, 4).
        compression: suspension compressions [m], (n, T, 4).
        terrain_height: h_i under the wheels [m], (n, T, 4).
        wheel: the :data:`RECORDED_WHEEL_FIELDS` by name, each (n, T, 4).
        complete: whether each copy ran to the end, (n,).
        messages: why each incomplete copy stopped ('' when complete), (n,).
        n_valid: recorded samples of each copy before it stopped, (n,).
        every: steps between two samples.
    """

    time: np.ndarray
    travel: np.ndarray
    heave: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    bounce: np.ndarray
    compression: np.ndarray
    terrain_height: np.ndarray
    wheel: dict[str, np.ndarray]
    complete: np.ndarray
    messages: tuple[str, ...]
    n_valid: np.ndarray
    every: int

    @property
    def n_copies(self) -> int:
        """n, the number of copies."""
        return int(self.complete.size)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-copy array by name (wheel fields without a prefix)."""
        out = {
            f.name: getattr(self, f.name)
            for f in fields(self)
            if f.name not in ("time", "wheel", "messages", "every")
        }
        out.update(self.wheel)
        return out


def _stack(objects: Sequence, cls, names: Sequence[str], trailing: tuple, **extra):
    """One dataclass whose numeric fields hold every object's value, (n, *trailing).

    A field equal in every object stays the objects' own number; one that
    differs becomes an array with a value per object. Either way each copy's
    element is its own float, so the arithmetic per copy is unchanged.
    """
    values = {}
    for name in names:
        column = [getattr(o, name) for o in objects]
        if all(np.ndim(v) == 0 for v in column) and len(set(column)) == 1:
            values[name] = column[0]
        else:
            values[name] = np.asarray(column, dtype=float).reshape(
                len(objects), *trailing
            )
    return cls(**values, **extra)


_VEHICLE_NUMBERS = tuple(f.name for f in fields(Vehicle) if f.name != "damper")
_TIRE_NUMBERS = tuple(f.name for f in fields(Tire))
_SOIL_NUMBERS = tuple(f.name for f in fields(Soil) if f.name != "name")


def _stacked_vehicle(vehicles: Sequence[Vehicle]) -> Vehicle:
    dampers = {v.damper for v in vehicles}
    if len(dampers) != 1:
        raise ValueError(
            "every copy of a batch needs the same vehicle.damper; got "
            f"{sorted(dampers)}. Run copies with different dampers in separate batches."
        )
    return _stack(vehicles, Vehicle, _VEHICLE_NUMBERS, (), damper=vehicles[0].damper)


def _stacked_ground(grounds: Sequence[Ground]) -> Ground:
    kinds = {type(g) for g in grounds}
    if len(kinds) != 1:
        raise ValueError(
            "every copy of a batch needs the same kind of ground (soil or rigid); got "
            f"{sorted(k.__name__ for k in kinds)}. Run them in separate batches."
        )
    tire = _stack([g.tire for g in grounds], Tire, _TIRE_NUMBERS, (1,))
    if isinstance(grounds[0], RigidGround):
        return RigidGround(tire=tire)
    settings = {(g.rtol, getattr(g, "method", None)) for g in grounds}
    if len(settings) != 1:
        raise ValueError(
            "every copy of a batch needs the same ground.rtol and ground.method; got "
            f"{sorted(settings, key=str)}."
        )
    soil = _stack([g.soil for g in grounds], Soil, _SOIL_NUMBERS, (1,))
    extra = {"method": grounds[0].method} if hasattr(grounds[0], "method") else {}
    return SoilGround(soil=soil, tire=tire, rtol=grounds[0].rtol, **extra)


def _models(copies: Sequence[Copy]) -> list[mujoco.MjModel]:
    """A model per copy: compiled once per grid shape, then copied and edited.

    A copy of a compiled model with another vehicle applied
    (:func:`~terramech.vehicle.apply_vehicle` rewrites every vehicle field
    and calls ``mj_setConst``) and its own heightfield written equals the
    model :func:`~terramech.car.load_model` compiles for that copy.
    """
    compiled: dict[tuple[int, int], tuple[mujoco.MjModel, Heightfield]] = {}
    # Copies on one grid with equal vehicles share one model: MuJoCo only
    # reads a model while stepping, and a study's nodes often differ in the
    # soil alone.
    shared: dict[tuple, mujoco.MjModel] = {}
    models = []
    for c in copies:
        hf = c.heightfield
        try:
            same = (id(hf), c.vehicle, c.run.timestep)
            hash(same)
        except TypeError:  # a vehicle holding arrays: no sharing
            same = None
        if same is not None and same in shared:
            models.append(shared[same])
            continue
        key = hf.data.shape
        if key not in compiled:
            model = load_model(c.vehicle, hf)
            compiled[key] = (model, hf)
        else:
            base, base_hf = compiled[key]
            model = copy.copy(base)
            if hf is not base_hf:
                _write_grid(model, hf)
            apply_vehicle(model, c.vehicle)
        model.opt.timestep = c.run.timestep
        models.append(model)
        if same is not None:
            shared[same] = model
    return models


def _write_grid(model: mujoco.MjModel, hf: Heightfield) -> None:
    """A heightfield of the compiled shape: its data, elevation and position."""
    write_heightfield(model, hf)
    hid = model.hfield("terrain").id
    model.hfield_size[hid] = hf.size
    for g in np.flatnonzero(model.geom_dataid == hid):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD:
            model.geom_pos[g] = hf.center


def _check_runs(copies: Sequence[Copy]) -> Run:
    if not copies:
        raise ValueError("copies must hold at least one Copy; got none.")
    run = copies[0].run
    for i, c in enumerate(copies):
        if c.run.integrator != "euler":
            raise ValueError(
                f"copy {i} has run.integrator = {c.run.integrator!r}; copies step in "
                "lock step with semi-implicit Euler (mujoco.batch runs the coupling "
                "between MuJoCo's half steps and refuses Python callbacks). Use "
                "integrator='euler', or terramech.car.simulate for an RK4 run."
            )
        if c.run.timestep != run.timestep or c.run.n_steps != run.n_steps:
            raise ValueError(
                f"every copy must step in lock step: copy {i} has run.timestep = "
                f"{c.run.timestep:g} s and {c.run.n_steps} steps, copy 0 "
                f"{run.timestep:g} s and {run.n_steps}. Give all copies one time "
                "step and duration."
            )
    return run


class _Recorder:
    """The recorded samples, (n, T, ...): NaN (-1 for integers, False) until written.

    A recorded step is kept as the arrays the step made (no copies but the
    positions) and written in blocks of :attr:`BLOCK` samples: one
    assignment per field and block instead of one per field and step.
    """

    BLOCK = 64

    def __init__(self, n: int, n_samples: int, names):
        self.names = names
        self.arrays: dict[str, np.ndarray] = {}
        for name in _POSITIONS:
            shape = (n, n_samples) if name in _SCALARS else (n, n_samples, 4)
            self.arrays[name] = np.full(shape, np.nan)
        for name in RECORDED_WHEEL_FIELDS:
            dtype = {"mode": np.int8, "status": np.int8, "converged": bool}
            self.arrays[name] = np.full(
                (n, n_samples, 4),
                _BLANK.get(name, np.nan),
                dtype=dtype.get(name, float),
            )
        self.pending: list[tuple] = []
        self.written = 0  # samples written

    @property
    def n_recorded(self) -> int:
        """Samples recorded so far (written or pending)."""
        return self.written + len(self.pending)

    def add(self, qpos, z, values, codes, converged) -> None:
        """Keep the next sample: every copy's positions and packed wheel states."""
        self.pending.append((qpos.copy(), z, values, codes, converged))
        if len(self.pending) == self.BLOCK:
            self.flush()

    def flush(self) -> None:
        if not self.pending:
            return
        s0, s1 = self.written, self.n_recorded
        names, out = self.names, self.arrays

        def block(j):  # (b, ...) from the pending samples' j-th arrays
            return np.array([p[j] for p in self.pending])

        q = block(0).swapaxes(0, 1)  # (n, b, nq)
        for k, name in enumerate(("heave", "pitch", "roll")):
            out[name][:, s0:s1] = q[:, :, names.chassis_qpos[k]]
        out["compression"][:, s0:s1] = q[:, :, names.slide_qpos]
        out["bounce"][:, s0:s1] = block(1).swapaxes(0, 1)
        values, codes = block(2), block(3)  # (b, 10, n, 4), (b, 2, n, 4)
        for i, name in enumerate(VALUE_FIELDS):
            if name in out:  # all but the warm-start helper
                out[name][:, s0:s1] = values[:, i].swapaxes(0, 1)
        out["mode"][:, s0:s1] = codes[:, 0].swapaxes(0, 1)
        out["status"][:, s0:s1] = codes[:, 1].swapaxes(0, 1)
        out["converged"][:, s0:s1] = block(4).swapaxes(0, 1)
        self.written, self.pending = s1, []

    def finish(self, n_valid: np.ndarray, travel, heights) -> dict[str, np.ndarray]:
        """Every array (n, T, ...), blank past each copy's stop.

        Args:
            n_valid: (n,) samples of each copy before it stopped.
            travel: (n, T') x of the recorded samples.
            heights: (n, T', 4) terrain heights of the recorded samples.
        """
        self.flush()
        s1 = self.written
        self.arrays["travel"][:, :s1] = travel
        self.arrays["terrain_height"][:, :s1] = heights
        for i in np.flatnonzero(n_valid < s1):
            stop = int(n_valid[i])
            for name, array in self.arrays.items():
                array[i, stop:] = _BLANK.get(name, np.nan)
        return self.arrays


_SCALARS = ("travel", "heave", "pitch", "roll")
_POSITIONS = (*_SCALARS, "bounce", "compression", "terrain_height")
_BLANK = {"mode": -1, "status": -1, "converged": False}


def simulate_copies(
    copies: Sequence[Copy],
    *,
    every: int = 1,
    nthread: int = 1,
    progress: Callable[[float], None] | None = None,
) -> CopiesResult:
    """Drive n copies of the car in lock step (MODEL.md section 4b).

    Each copy starts at rest on its ground, as in
    :func:`terramech.car.simulate`, and each step evaluates the wheels of
    all copies still running in one :func:`~terramech.car.coupling_forces`
    call.

    Args:
        copies: the copies; all with one time step and number of steps, one
            damper law, one kind of ground.
        every: record every ``every``-th step (step 0 always), >= 1.
        nthread: threads of the MuJoCo batch (the soil solve, which costs
            most, runs in this thread).
        progress: called now and then with the fraction of steps done.

    Returns:
        The time series of every copy. A copy of one is
        :func:`~terramech.car.simulate`'s run, sample for sample.

    Raises:
        ValueError: copies that cannot step together, or a run leaving its
            heightfield.

    >>> from terramech.car import run_heightfield
    >>> from terramech.terrain import Flat
    >>> v, run = Vehicle(), Run(duration=0.01)
    >>> c = Copy(run_heightfield(Flat(), v, run), v, RigidGround(), run)
    >>> out = simulate_copies([c, c])
    >>> out.heave.shape, bool(out.complete.all())
    ((2, 11), True)
    """
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
        raise ValueError(
            f"every must be an integer >= 1; got {every!r}. Record every step with 1."
        )
    every = int(every)
    run = _check_runs(copies)
    n = len(copies)
    vehicles = [c.vehicle for c in copies]
    grounds = [c.ground for c in copies]
    vehicle_all = _stacked_vehicle(vehicles)
    ground_all = _stacked_ground(grounds)
    heights = np.stack(_terrain_heights(copies), axis=1)  # (n_steps + 1, n, 4)
    travel = np.stack([c.run.travel(c.run.times()) for c in copies])  # (n, T_all)
    models = _models(copies)
    names = _Names.of(models[0])

    batch = mujoco.batch.Batch(models[0], n, nthread=nthread, persistent=True)
    batch.set_models(models)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    xfrc, qfrc = batch.bind("xfrc_applied"), batch.bind("qfrc_applied")
    k1 = np.asarray(vehicle_all.tire_stiffness, dtype=float)[..., None]
    loads = np.broadcast_to(vehicle_all.static_tire_loads(), (n, 4))
    gap0, warm = _rest_gaps(ground_all, loads, k1)
    scratch: dict[int, mujoco.MjData] = {}  # one MjData per distinct model
    rests: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}  # equal inputs, one rest
    for i, c in enumerate(copies):
        target = heights[0, i] + float(c.ground.tire.radius) - gap0[i]
        try:
            key = (id(models[i]), c.vehicle, target.tobytes())
            hash(key)
        except TypeError:  # a vehicle holding arrays
            key = (i,)
        if key not in rests:
            data = scratch.get(id(models[i]))
            if data is None:
                data = scratch[id(models[i])] = mujoco.MjData(models[i])
            _set_rest(models[i], data, names, c.vehicle, target)
            rests[key] = (data.qpos.copy(), data.qvel.copy())
        qpos[i], qvel[i] = rests[key]
    batch.forward(stage=_VEL)
    xipos = batch.bind("xipos")
    radius = np.broadcast_to(np.asarray(ground_all.tire.radius, float), (n, 1))
    mr = vehicle_all.damper != "linear"  # a linear damper leaves qfrc_applied at 0
    tabulated = isinstance(ground_all, SoilGround) and ground_all.method == "table"
    wheels = _Wheels(ground_all, vehicle_all, warm) if tabulated else None

    steps = np.arange(0, run.n_steps + 1, every)
    rec = _Recorder(n, steps.size, names)
    n_valid = np.zeros(n, dtype=int)
    messages = [""] * n
    running = np.ones(n, dtype=bool)
    active, every_copy = np.arange(n), True
    report = max(1, run.n_steps // 100)
    for k in range(run.n_steps + 1):
        h = heights[k]
        stopped = False
        # While every copy runs, the tabulated soil takes one compiled call
        # from MuJoCo's arrays to the tire loads in xfrc_applied.
        fast = (
            wheels.couple(xipos, qvel, h, xfrc, names)
            if wheels and every_copy
            else None
        )
        if fast is not None:
            z, values, codes, converged, slide, sound = fast
            coupling = (
                None if sound else wheels.coupling(h, z, qvel[:, names.slide_dofs])
            )
        else:
            z = xipos[:, names.wheel_bodies, 2]
            rate = qvel[:, names.slide_dofs]
            if not np.isfinite(z.sum() + rate.sum()):
                # the soil solve refuses non-finite gaps
                lost = running & ~np.all(np.isfinite(z) & np.isfinite(rate), axis=1)
                for i in np.flatnonzero(lost):
                    messages[i] = (
                        f"copy {i} at t = {k * run.timestep:.6g} s: the state is not "
                        "finite. Check the time step and the vehicle parameters."
                    )
                running &= ~lost
                stopped = bool(lost.any())
            if stopped or not every_copy:
                if not running.any():
                    break
                # Stopped copies stay in the call (the stacked soil keeps its
                # shape and its table) with their wheels 1 m above the ground:
                # airborne, no root finds, no effect on the others.
                z = np.where(running[:, None], z, h + radius + 1.0)
                rate = np.where(running[:, None], rate, 0.0)
            if wheels is not None:  # the tabulated soil: packed, no states built
                values, codes, converged, slide, sound = wheels.solve(h, z, rate)
                coupling = None if sound else wheels.coupling(h, z, rate)
            else:
                coupling = _solve(ground_all, vehicle_all, h, z, rate, warm, copies)
                warm = coupling.state
                values, codes, converged = pack_state(warm)
                slide = coupling.slide_force
                # One cheap test for the common case; the per-copy one if not.
                sound = bool(converged.all()) and bool(
                    np.isfinite(coupling.wheel_force.sum() + slide.sum())
                )
            xfrc[:, names.wheel_bodies, 2] = values[0]  # the tire loads
        if not sound:
            bad = running & _bad_copies(coupling, z)
            time = float(k * run.timestep)
            for i in np.flatnonzero(bad):
                messages[i] = _failure(
                    _take(coupling, slice(i, i + 1)), z[i : i + 1], time
                )
            running &= ~bad
            stopped |= bool(bad.any())
        if stopped:
            active = np.flatnonzero(running)
            if active.size == 0:
                break
            # Basic slicing while every copy runs: no gathers on the hot path.
            every_copy = False
        sel = slice(None) if every_copy else active
        if mr:
            qfrc[:, names.slide_dofs] = slide
        if k % every == 0:
            rec.add(qpos, z, values, codes, converged)
            n_valid[sel] = k // every + 1
        if k < run.n_steps:
            if every_copy:
                batch.step(stage=_VEL)
            else:
                batch.step(ids=active, stage=_VEL)
        if progress is not None and (k % report == 0 or k == run.n_steps):
            progress(k / run.n_steps)
    written = rec.n_recorded
    arrays = rec.finish(
        n_valid, travel[:, steps[:written]], np.moveaxis(heights[steps[:written]], 0, 1)
    )
    active = np.flatnonzero(running)
    for i in active:  # MuJoCo's warnings, as simulate reports them
        message = _warnings(batch.get_data(int(i), data=scratch[id(models[i])]))
        if message:
            messages[i] = message
    complete = np.array([not m for m in messages])
    return CopiesResult(
        time=steps * run.timestep,
        **{name: arrays[name] for name in _POSITIONS},
        wheel={name: arrays[name] for name in RECORDED_WHEEL_FIELDS},
        complete=complete,
        messages=tuple(messages),
        n_valid=n_valid,
        every=every,
    )


def _terrain_heights(copies: Sequence[Copy]) -> list[np.ndarray]:
    """Every copy's (n_steps + 1, 4) terrain heights, once per distinct input."""
    known: dict = {}
    out = []
    for c in copies:
        try:
            key = (id(c.heightfield), c.vehicle, c.run)
            hash(key)
        except TypeError:  # a vehicle holding arrays
            key = object()
        if key not in known:
            known[key] = wheel_terrain_heights(c.heightfield, c.vehicle, c.run)
        out.append(known[key])
    return out


def _solve(ground, vehicle, h, z, rate, warm, copies):
    """One coupling call for all copies, equal to one call per copy."""
    coupling = coupling_forces(ground, vehicle, h, z, rate, warm)
    if not isinstance(ground, SoilGround) or getattr(ground, "method", "") != "direct":
        return coupling
    # The direct solve_gap warm-starts the flexible deflections only if every
    # flexible tire of the call had one: a tire turning flexible in one copy
    # must not cold-start the others (see the module docstring).
    flexible = coupling.state.mode == Mode.FLEXIBLE
    new = flexible & ~(warm.deflection > 0.0)
    if not new.any():
        return coupling
    redo = np.flatnonzero(flexible.any(axis=1) & ~new.any(axis=1))
    if redo.size == 0:
        return coupling
    sub = coupling_forces(
        _stacked_ground([copies[i].ground for i in redo]),
        _stacked_vehicle([copies[i].vehicle for i in redo]),
        h[redo],
        z[redo],
        rate[redo],
        warm[redo],
    )
    return _put(coupling, redo, sub)


def _rest_gaps(ground: Ground, load: np.ndarray, k1: np.ndarray):
    """Every copy's :meth:`~terramech.car.SoilGround.rest_gap`, in one batch.

    ``rest_gap`` refines the gaps of its wheels until all of them carry
    their loads; a copy alone stops when its own four do. This runs the same
    secant steps on all copies at once and freezes each copy when its four
    wheels are done, so every copy gets the gaps and states it gets alone.

    Returns:
        ``(gap, state)``: (n, 4) gaps [m] and the wheel states at rest.
    """
    if not isinstance(ground, SoilGround):
        gap, state = ground.rest_gap(load, k1)
        return np.broadcast_to(gap, load.shape), state
    state = solve_load(load, ground.tire, ground.soil, rtol=min(ground.rtol, 1e-9))
    gap = state.sinkage + load / k1
    # as car._refine_gap, with a copy's iteration stopping on its own
    new = ground.solve(gap, k1, state)
    running = np.ones(load.shape[0], dtype=bool)
    previous_gap = previous_error = None
    for _ in range(20):
        error = new.load - load
        done = np.all(np.abs(error) <= 1e-10 * np.maximum(load, 1.0), axis=1)
        running &= ~done
        if not running.any():
            break
        if previous_gap is None:
            slope = k1 / 2.0
        else:
            denominator = gap - previous_gap
            safe = np.where(denominator == 0.0, 1.0, denominator)
            slope = np.where(denominator == 0.0, k1, (error - previous_error) / safe)
            slope = np.where(slope > 0.0, slope, k1)
        previous_gap, previous_error = gap, error
        gap = np.where(running[:, None], gap - error / slope, gap)
        step = ground.solve(gap, k1, new)
        new = WheelState(
            **{
                name: np.where(running[:, None], value, getattr(new, name))
                for name, value in step.as_dict().items()
            }
        )
    return gap, new


def _bad_copies(coupling, z) -> np.ndarray:
    finite = np.isfinite(z) & np.isfinite(coupling.wheel_force)
    finite &= np.isfinite(coupling.slide_force)
    return np.any(~finite | ~coupling.state.converged, axis=1)


def _take(coupling, index):
    return Coupling(
        wheel_force=coupling.wheel_force[index],
        slide_force=coupling.slide_force[index],
        gap=coupling.gap[index],
        state=coupling.state[index],
    )


def _put(coupling, rows, sub):
    """``coupling`` with the copies ``rows`` replaced by ``sub``."""

    def put(a, b):
        a = np.array(a)
        a[rows] = b
        return a

    state = WheelState(
        **{
            k: put(v, getattr(sub.state, k))
            for k, v in coupling.state.as_dict().items()
        }
    )
    return Coupling(
        wheel_force=put(coupling.wheel_force, sub.wheel_force),
        slide_force=put(coupling.slide_force, sub.slide_force),
        gap=put(coupling.gap, sub.gap),
        state=state,
    )
