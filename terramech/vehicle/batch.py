"""Many model copies of the car stepped in lock step, one soil solve per step.

Every copy is its own ``MjModel`` (its vehicle applied by
:func:`terramech.vehicle.model.apply_vehicle`, with the constants
``mj_setConst`` derives from the masses, and its own heightfield), and all
of them run in one ``mujoco.batch.Batch`` (``set_models``) stepped with
``stage=mjSTAGE_VEL``, which equals ``mj_step1``/``mj_step2`` bit for bit
(docs/model.md §11). The soil, tire and vehicle fields are stacked, one
value per copy, so a wheel of copy i sees exactly the numbers it would see
alone. Where it can (numba, a tabulated soil, no ruts) the batch runs in C:
the coupling is MuJoCo's compiled control callback, called for each copy at
each step on the batch's threads (:mod:`terramech.vehicle.callback_run`);
otherwise, between two steps the wheels of every copy go through ONE
coupling step in Python (:class:`terramech.vehicle.coupling.CarCoupling`).
The two give the same numbers bit for bit.

The arithmetic of each copy is the arithmetic of
:func:`terramech.vehicle.simulate.simulate` for that copy alone, so
:func:`simulate_copies` of one copy returns the deterministic run bit for
bit, and a batch equals its copies run one at a time. The stacked ground is
built once per batch, so its wheel table (:mod:`terramech.wheel.table`) is
tabulated once for all the copies' soils, one row per distinct soil; the
rest gaps stop each copy's refinement when its own four wheels are done
(:meth:`terramech.wheel.ground.SoilGround.rest_gap`), as that copy alone
would.

Limits: copies of one batch share one wheel-table grid, which spans the
largest tire radius among them, so with an uncertain ``tire.radius`` a
batch agrees with its copies alone to the table's accuracy (1e-6 of the
load) rather than bit for bit; all copies need one time step, duration
and integrator (they step together); and RK4 runs only in C.

A copy that fails (a non-finite state, a root find that did not converge,
a MuJoCo warning) stops there, as :func:`~terramech.vehicle.simulate.simulate`
does with ``raise_on_failure=False``: its later samples are NaN, it is
marked incomplete with the message ``simulate`` would give, and the other
copies go on (the stopped copy stays in the coupling, solved as airborne,
so that the call keeps its shape and its table). MuJoCo's warnings are
taken off the terminal while the batch runs
(:func:`~terramech.vehicle.simulate.mujoco_warnings`, on the batch's threads
too); after a step in which one arrived, the batch's warning counters
(``Batch.warning``) say which copies warned, and those stop before that
step is recorded, at the step a single run stops (a batch step with
``stage=mjSTAGE_VEL`` checks the new state as the next ``mj_step1`` does;
the rest state, which ``Batch.forward`` does not check, goes through
MuJoCo's checks as a single run's first ``mj_step1`` makes them).
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import mujoco
import mujoco.batch
import numpy as np

from terramech import callbacks
from terramech.errors import InputError, check_integer
from terramech.fields import stack_params
from terramech.plugin.contact import batch_arrays
from terramech.plugin.terrain import CopiesTerrain
from terramech.vehicle.callback_run import applies, run_in_c
from terramech.vehicle.coupling import CarCoupling
from terramech.vehicle.drive import (
    DRIVE_SCENE,
    DriveModel,
    DriveStep,
    drive_contact,
    off_terrain_message,
    place_drive,
    recorded_sample,
    sample_kinematics,
)
from terramech.vehicle.joint_forces import LoadJacobian
from terramech.vehicle.model import (
    CarModel,
    apply_vehicle,
    load_model,
    set_rest,
    write_heightfield,
)
from terramech.vehicle.params import WHEELS, Vehicle
from terramech.vehicle.recorder import Recorder
from terramech.vehicle.rest import rest_wheel_heights
from terramech.vehicle.result import CarResult
from terramech.vehicle.run import (
    Run,
    check_drive,
    prescribed_kinematics,
    terrain_at,
    wheel_terrain_heights,
)
from terramech.vehicle.ruts import track_ruts
from terramech.vehicle.simulate import mujoco_warnings, warning_message
from terramech.vehicle.terrain import Heightfield
from terramech.wheel.ground import Ground, RigidGround, SoilGround
from terramech.wheel.soil import Soil
from terramech.wheel.state import RECORDED_FIELDS
from terramech.wheel.tire import Tire

__all__ = ["CopiesResult", "Copy", "simulate_copies"]

_VEL = mujoco.mjtStage.mjSTAGE_VEL
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}


@dataclass(frozen=True, eq=False)
class Copy:
    """One model copy: what :func:`~terramech.vehicle.simulate.simulate` takes.

    Attributes:
        heightfield: the grid the copy drives on (and draws).
        vehicle: the vehicle; numbers only.
        ground: :class:`~terramech.wheel.ground.SoilGround` or
            :class:`~terramech.wheel.ground.RigidGround`; numbers only.
        run: speed, start, duration and time step. Every copy of a batch
            needs the same time step and number of steps, and one drive.
        grade: the heightfield's rise over run along +x [-] (its heights
            hold it): the soil's frame for a car that drives itself.
    """

    heightfield: Heightfield
    vehicle: Vehicle
    ground: Ground
    run: Run
    grade: float = 0.0


@dataclass(frozen=True, eq=False)
class CopiesResult:
    """Time series of n copies, recorded every ``every`` steps (T samples).

    Attributes:
        time: t [s], (T,).
        travel: the centre of mass's x, ``x0 + v t`` [m], (n, T).
        speed: the car's forward speed [m/s], (n, T).
        slip: each wheel's signed slip [-], (n, T, 4).
        spin_rate: each wheel's spin rate [rad/s], (n, T, 4).
        heave: z2 [m], (n, T).
        pitch: theta [rad], (n, T).
        roll: phi [rad], (n, T).
        bounce: wheel-centre heights Z_i [m], (n, T, 4).
        compression: suspension compressions [m], (n, T, 4).
        terrain_height: h_i under the wheels [m], (n, T, 4).
        wheel: the recorded wheel fields
            (:data:`~terramech.wheel.state.RECORDED_FIELDS`) by name, each
            (n, T, 4).
        complete: whether each copy ran to the end, (n,).
        messages: why each incomplete copy stopped ('' when complete), (n,).
        n_valid: recorded samples of each copy before it stopped, (n,).
        every: steps between two samples.
    """

    time: np.ndarray
    travel: np.ndarray
    speed: np.ndarray
    slip: np.ndarray
    spin_rate: np.ndarray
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


def _stacked_vehicle(vehicles: Sequence[Vehicle]) -> Vehicle:
    dampers = {v.damper for v in vehicles}
    if len(dampers) != 1:
        raise InputError(
            "vehicle.damper",
            f"must be the same in every copy of a batch; got {sorted(dampers)}. Run "
            "copies with different dampers in separate batches.",
        )
    return stack_params(vehicles, Vehicle, (), damper=vehicles[0].damper)


def _stacked_ground(grounds: Sequence[Ground]) -> Ground:
    kinds = {type(g) for g in grounds}
    if len(kinds) != 1:
        raise InputError(
            "ground",
            "must be of one kind (soil or rigid) in every copy of a batch; got "
            f"{sorted(k.__name__ for k in kinds)}. Run them in separate batches.",
        )
    tire = stack_params([g.tire for g in grounds], Tire, (1,))
    if isinstance(grounds[0], RigidGround):
        return RigidGround(tire=tire)
    settings = {(g.rtol, g.method, g.ruts) for g in grounds}
    if len(settings) != 1:
        raise InputError(
            "ground",
            "rtol, method and ruts must be the same in every copy of a batch; got "
            f"{sorted(settings, key=str)}. Run them in separate batches.",
        )
    soil = stack_params([g.soil for g in grounds], Soil, (1,))
    return SoilGround(
        soil=soil, tire=tire, rtol=grounds[0].rtol, method=grounds[0].method,
        ruts=grounds[0].ruts,
    )  # fmt: skip


def _models(copies: Sequence[Copy]) -> tuple[list, list]:
    """A model per copy: compiled once per grid shape, then copied and edited.

    A copy of a compiled model with another vehicle applied
    (:func:`~terramech.vehicle.model.apply_vehicle` rewrites every vehicle
    field and calls ``mj_setConst``) and its own heightfield written equals
    the model :func:`~terramech.vehicle.model.load_model` compiles for that
    copy.

    Returns:
        ``(models, scratch)``: per copy its model, and an ``MjData`` shared by
        every model copied from one compiled model (their data are laid out
        alike): the scratch of ``mj_setConst`` and of the rest placement
        (allocating one, 0.9 MB for the car, is 0.45 ms: most of a copy's
        setup where each copy has its own vehicle).
    """
    compiled: dict[tuple[int, int], tuple[mujoco.MjModel, Heightfield]] = {}
    scratch_of: dict[tuple[int, int], mujoco.MjData] = {}
    # Copies on one grid with equal vehicles share one model: MuJoCo only
    # reads a model while stepping, and a study's nodes often differ in the
    # soil alone.
    shared: dict[tuple, mujoco.MjModel] = {}
    models, scratch = [], []
    for c in copies:
        hf = c.heightfield
        key = (hf.data.shape, c.run.drive != "prescribed")
        try:
            same = (id(hf), c.vehicle, c.run.timestep, c.run.integrator)
            hash(same)
        except TypeError:  # a vehicle holding arrays: no sharing
            same = None
        if same is not None and same in shared:
            models.append(shared[same])
            scratch.append(scratch_of[key])
            continue
        if key not in compiled:
            scene = "scene.xml" if c.run.drive == "prescribed" else DRIVE_SCENE
            model = load_model(c.vehicle, hf, scene=scene)
            compiled[key] = (model, hf)
            scratch_of[key] = mujoco.MjData(model)
        else:
            base, base_hf = compiled[key]
            model = copy.copy(base)
            if hf is not base_hf:
                _write_grid(model, hf)
            apply_vehicle(model, c.vehicle, scratch=scratch_of[key])
        model.opt.timestep = c.run.timestep
        model.opt.integrator = _INTEGRATORS[c.run.integrator]
        models.append(model)
        scratch.append(scratch_of[key])
        if same is not None:
            shared[same] = model
    return models, scratch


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
        raise InputError("copies", "must hold at least one Copy; got none.")
    run = copies[0].run
    for i, c in enumerate(copies):
        if c.run.integrator != run.integrator:
            raise InputError(
                "run.integrator",
                f"must be the same in every copy of a batch: copy {i} has "
                f"{c.run.integrator!r}, copy 0 {run.integrator!r}.",
            )
        if c.run.drive != run.drive:
            raise InputError(
                "run.drive",
                f"must be the same in every copy of a batch: copy {i} has "
                f"{c.run.drive!r}, copy 0 {run.drive!r}. Run them in separate batches.",
            )
        if c.run.timestep != run.timestep or c.run.n_steps != run.n_steps:
            raise InputError(
                "run",
                f"must step in lock step in every copy: copy {i} has run.timestep = "
                f"{c.run.timestep:g} s and {c.run.n_steps} steps, copy 0 "
                f"{run.timestep:g} s and {run.n_steps}. Give all copies one time "
                "step and duration.",
            )
    return run


def simulate_copies(
    copies: Sequence[Copy],
    *,
    every: int = 1,
    nthread: int = 1,
    progress: Callable[[float], None] | None = None,
    compiled: bool | None = None,
) -> CopiesResult:
    """Drive n copies of the car in lock step (docs/model.md §4b and §11).

    Each copy starts at rest on its ground, as in
    :func:`terramech.vehicle.simulate.simulate`, and each step couples the
    wheels of all copies in one :class:`~terramech.vehicle.coupling.CarCoupling`
    step.

    Args:
        copies: the copies; all with one time step and number of steps, one
            damper law, one kind of ground.
        every: record every ``every``-th step (step 0 always), >= 1.
        nthread: threads of the MuJoCo batch (in C the coupling runs on
            them; in the Python loop, in this thread).
        progress: called now and then with the fraction of steps done.
        compiled: run the coupling inside MuJoCo's step, as its compiled
            control callback (:mod:`terramech.vehicle.callback_run`): the
            batch steps in C, on its threads, with no Python per step.
            None (default): where it can (numba, a tabulated soil, no
            ruts); False: the Python loop; True: insist. Both give the same
            numbers. RK4 runs only this way.

    Returns:
        The time series of every copy. A copy of one is
        :func:`~terramech.vehicle.simulate.simulate`'s run, sample for sample.

    Raises:
        terramech.errors.InputError: copies that cannot step together, or a
            run leaving its heightfield.

    >>> from terramech.vehicle.run import run_heightfield
    >>> from terramech.vehicle.terrain import Flat
    >>> v, run = Vehicle(), Run(duration=0.01)
    >>> c = Copy(run_heightfield(Flat(), v, run), v, RigidGround(), run)
    >>> out = simulate_copies([c, c])
    >>> out.heave.shape, bool(out.complete.all())
    ((2, 11), True)
    """
    every = check_integer("every", every, 1, fix="Record every step with 1.")
    run = _check_runs(copies)
    if run.integrator != "euler" and compiled is False:
        raise InputError("compiled", "= False cannot run RK4: " + _RK4_IN_C)
    if run.drive != "prescribed":
        return _simulate_drive_copies(copies, run, every, nthread, progress)
    n = len(copies)
    vehicle_all = _stacked_vehicle([c.vehicle for c in copies])
    ground_all = _stacked_ground([c.ground for c in copies])
    heights = np.stack(_terrain_heights(copies), axis=1)  # (n_steps + 1, n, 4)
    stages = _STAGES[run.integrator]
    # RK4's stages read the heights at every half step.
    under = heights if stages == 1 else np.stack(_terrain_heights(copies, 2), axis=1)
    steps = np.arange(0, run.n_steps + 1, every)
    time = steps * run.timestep  # equals run.times()[steps]
    travel = np.stack([c.run.travel(time) for c in copies])  # (n, T)
    models, scratch = _models(copies)
    names = CarModel.of(models[0])
    with mujoco_warnings() as seen, callbacks.no_timer():
        batch = mujoco.batch.Batch(models[0], n, nthread=nthread, persistent=True)
        batch.set_models(models)
        qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
        counters = batch.warning  # (n, mjNWARNING, 2): lastinfo, number; live
        wheel_height, warm = rest_wheel_heights(vehicle_all, ground_all, heights[0])
        messages = _rest(copies, models, scratch, names, wheel_height, qpos, qvel)
        batch.forward(stage=_VEL)
        ruts = track_ruts(vehicle_all, ground_all, run, n)
        jacobian = LoadJacobian.of(models[0], names.wheel_bodies)
        coupling = CarCoupling(names, vehicle_all, ground_all, warm, ruts, jacobian)
        in_c = _in_c(coupling, run.integrator, compiled)
        rec = Recorder(names, n, steps.size, RECORDED_FIELDS)
        running = np.array([not m for m in messages])
        if in_c:
            n_valid = run_in_c(
                batch, models, names, coupling, under, stages=stages,
                every=every, n_samples=steps.size, timestep=run.timestep,
                running=running, messages=messages, rec=rec, progress=progress,
            )  # fmt: skip
            active = np.flatnonzero(running)
        else:
            n_valid, active = _run_loop(
                batch, models, coupling, heights, every, run.timestep, running,
                messages, rec, seen, progress,
            )  # fmt: skip
        # Warnings that reached another handler than ours: the step is unknown.
        _stop_warned(running, counters, models, messages, None, active)
    written = rec.n_recorded
    kinematics = prescribed_kinematics(
        [c.run.speed for c in copies], ground_all.tire.slip, ground_all.tire.radius,
        written,
    )  # fmt: skip
    arrays = rec.finish(
        n_valid, travel[:, :written], np.moveaxis(heights[steps[:written]], 0, 1),
        kinematics,
    )  # fmt: skip
    return _copies_result(time, arrays, messages, n_valid, every)


def _run_loop(batch, models, coupling, heights, every, timestep, running, messages,
              rec, seen, progress):  # fmt: skip
    """:func:`simulate_copies`' Python loop: the coupling between MuJoCo's steps.

    Returns:
        ``(n_valid, active)``: the samples each copy recorded, and the copies
        still running (None: all).
    """
    n = running.size
    n_steps = heights.shape[0] - 1
    qpos, qvel, xipos = batch.bind("qpos"), batch.bind("qvel"), batch.bind("xipos")
    xfrc, qfrc = batch.bind("xfrc_applied"), batch.bind("qfrc_applied")
    xaxis, xanchor = batch.bind("xaxis"), batch.bind("xanchor")
    counters = batch.warning
    n_valid = np.zeros(n, dtype=int)
    active = None if running.all() else np.flatnonzero(running)
    report = max(1, n_steps // 100)
    for k in range(n_steps + 1):
        if seen:  # a warning arrived in the last step: whose?
            seen.clear()
            t = k * timestep
            active = _stop_warned(running, counters, models, messages, t, active)
        if active is not None and active.size == 0:
            break
        step = coupling.step(xipos, qvel, heights[k], xfrc, qfrc,
                             None if active is None else running,
                             time=k * timestep, xaxis=xaxis,
                             xanchor=xanchor)  # fmt: skip
        if not step.sound:
            bad = running & step.failed()
            for i in np.flatnonzero(bad):
                messages[i] = step.message(int(i), float(k * timestep))
            active = _stop(running, bad, active)
            if active is not None and active.size == 0:
                break
        if k % every == 0:
            rec.add(qpos, step)
            n_valid[running] = k // every + 1
        if k < n_steps:
            _advance(batch, active)
        if progress is not None and (k % report == 0 or k == n_steps):
            progress(k / n_steps)
    return n_valid, active


#: MuJoCo's calls of the control callback per step, by integrator.
_STAGES = {"euler": 1, "rk4": 4}
_RK4_IN_C = (
    "copies step RK4 in lock step only with the coupling compiled into MuJoCo's "
    "step (its control callback at every stage; mujoco.batch refuses Python "
    "callbacks), which needs numba (the 'fast' extra, not switched off by "
    "TERRAMECH_NUMBA=0), a tabulated soil and no ruts. Use integrator = 'euler', "
    "or terramech.vehicle.simulate.simulate for single RK4 runs."
)


def _in_c(coupling: CarCoupling, integrator: str, compiled: bool | None) -> bool:
    """Whether the batch runs with the coupling in MuJoCo's step (callback_run).

    Raises:
        terramech.errors.InputError: ``compiled`` True, or RK4, where it cannot.
    """
    if compiled is False:
        return False
    if applies(coupling):
        return True
    if integrator != "euler":
        raise InputError("run.integrator", "= 'rk4' cannot run here: " + _RK4_IN_C)
    if compiled:
        raise InputError(
            "compiled",
            "= True needs numba (not switched off by TERRAMECH_NUMBA=0), a "
            "tabulated soil and no ruts. Leave compiled at None to take the Python "
            "loop where it cannot.",
        )
    return False


def _copies_result(time, arrays, messages, n_valid, every) -> CopiesResult:
    """The :class:`CopiesResult` of a recorder's finished arrays."""
    return CopiesResult(
        time=time,
        **{name: arrays[name] for name in CarResult.car_fields()},
        wheel={name: arrays[name] for name in RECORDED_FIELDS},
        complete=np.array([not m for m in messages]),
        messages=tuple(messages),
        n_valid=n_valid,
        every=every,
    )


def _stop(running: np.ndarray, bad: np.ndarray, active):
    """Stop the copies ``bad`` (n,): ``running`` changed in place; the new ``active``.

    ``active`` is None while every copy runs, else the indices of those that do.
    """
    if not bad.any():
        return active
    running &= ~bad
    return np.flatnonzero(running)


def _stop_warned(running, counters, models, messages, time, active):
    """Stop the running copies whose MuJoCo warning counters rose; the new ``active``.

    Their messages (``messages``, changed in place) name the warning and
    ``time`` [s] (None: the step is unknown).
    """
    bad = running & (counters[:, :, 1] > 0).any(axis=1)
    for i in np.flatnonzero(bad):
        messages[i] = _warned(counters[i], time, models[i])
    return _stop(running, bad, active)


def _advance(batch, active) -> None:
    """The batch's next step: every copy, or those still running."""
    if active is None:  # basic slicing while every copy runs
        batch.step(stage=_VEL)
    else:
        batch.step(ids=active, stage=_VEL)


def _warned(counters: np.ndarray, time: float | None, model) -> str | None:
    """The message of one copy's warning counters (mjNWARNING, 2)."""
    return warning_message(counters[:, 1], counters[:, 0], time, model)


def _rest(copies, models, scratch, names, wheel_height, qpos, qvel) -> list[str]:
    """Every copy at rest on its wheel heights (n, 4); equal copies share one placement.

    Each rest state goes through MuJoCo's checks as ``mj_step1`` makes them
    before a single run's first step (``mj_checkPos``, ``mj_checkVel``), in
    the copy's scratch data (:func:`_models`), reset first: as a fresh one.

    Returns:
        Per copy, the message of a rest state MuJoCo refuses, or ''.
    """
    rests: dict[tuple, tuple[np.ndarray, np.ndarray, str]] = {}
    messages = []
    for i, c in enumerate(copies):
        target = wheel_height[i]
        try:
            key = (id(models[i]), c.vehicle, target.tobytes())
            hash(key)
        except TypeError:  # a vehicle holding arrays
            key = (i,)
        if key not in rests:
            model, data = models[i], scratch[i]
            mujoco.mj_resetData(model, data)
            set_rest(model, data, names, c.vehicle, target)
            state = (data.qpos.copy(), data.qvel.copy())
            mujoco.mj_checkPos(model, data)
            mujoco.mj_checkVel(model, data)
            w = data.warning
            message = warning_message(w.number, w.lastinfo, 0.0, model) or ""
            rests[key] = (*state, message)
        qpos[i], qvel[i], message = rests[key]
        messages.append(message)
    return messages


def _terrain_heights(copies: Sequence[Copy], per_step: int = 1) -> list[np.ndarray]:
    """Every copy's (per_step n_steps + 1, 4) terrain heights, once per input.

    ``per_step`` 2: at every half step (RK4's stages).
    """
    known: dict = {}
    out = []
    for c in copies:
        try:
            key = (id(c.heightfield), c.vehicle, c.run)
            hash(key)
        except TypeError:  # a vehicle holding arrays
            key = object()
        if key not in known:
            if per_step == 1:
                known[key] = wheel_terrain_heights(c.heightfield, c.vehicle, c.run)
            else:
                times = np.arange(per_step * c.run.n_steps + 1) * (
                    c.run.timestep / per_step
                )
                known[key] = terrain_at(c.heightfield, c.vehicle, c.run, times)
        out.append(known[key])
    return out


def _simulate_drive_copies(copies, run, every, nthread, progress) -> CopiesResult:
    """:func:`simulate_copies` for the car that drives itself (docs/model.md §17).

    The loop of :func:`simulate_copies` with the drive's step
    (:class:`~terramech.vehicle.drive.DriveStep`): each copy starts at rest
    at its start, moving at its speed with its drive's controls; a copy
    that drives off its terrain stops there (it got through).
    """
    n = len(copies)
    vehicle_all = _stacked_vehicle([c.vehicle for c in copies])
    ground_all = _stacked_ground([c.ground for c in copies])
    for c in copies:
        check_drive(c.ground, c.run)
    grades = {c.grade for c in copies}
    if len(grades) != 1:
        raise InputError(
            "grade",
            f"must be the same in every copy of a batch; got {sorted(grades)}. Run "
            "them in separate batches.",
        )
    steps = np.arange(0, run.n_steps + 1, every)
    time = steps * run.timestep
    models, scratch = _models(copies)
    names, drive = CarModel.of(models[0]), DriveModel.of(models[0])
    with mujoco_warnings() as seen, callbacks.no_timer():
        batch = mujoco.batch.Batch(models[0], n, nthread=nthread, persistent=True)
        batch.set_models(models)
        qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        qfrc = batch.bind("qfrc_applied")
        counters = batch.warning
        messages = []
        for i, c in enumerate(copies):  # rest, speed and controls, per copy
            data = scratch[i]
            mujoco.mj_resetData(models[i], data)  # as a fresh one
            place_drive(models[i], data, names, drive, c.vehicle, c.ground, c.run,
                        c.heightfield)  # fmt: skip
            qpos[i], qvel[i], ctrl[i] = data.qpos, data.qvel, data.ctrl
            mujoco.mj_checkPos(models[i], data)
            mujoco.mj_checkVel(models[i], data)
            w = data.warning
            messages.append(warning_message(w.number, w.lastinfo, 0.0, models[i]) or "")
        batch.forward(stage=_VEL)
        terrain = CopiesTerrain([c.heightfield for c in copies])
        contact = drive_contact(models[0], vehicle_all, ground_all, terrain,
                                copies[0].grade)  # fmt: skip
        rec = Recorder(names, n, steps.size, RECORDED_FIELDS)
        hook = DriveStep(contact, names, drive, vehicle_all, batch_arrays(batch),
                         qpos, qvel, qfrc, rec,
                         LoadJacobian.of(models[0], names.wheel_bodies))  # fmt: skip
        n_valid = np.zeros(n, dtype=int)
        running = np.array([not m for m in messages])
        active = None if running.all() else np.flatnonzero(running)
        report = max(1, run.n_steps // 100)
        for k in range(run.n_steps + 1):
            t = k * run.timestep
            if seen:  # a warning arrived in the last step: whose?
                seen.clear()
                active = _stop_warned(running, counters, models, messages, t, active)
            if active is not None and active.size == 0:
                break
            step = hook(None if active is None else running)
            if np.count_nonzero(terrain.off):
                off = running & terrain.off
                for i in np.flatnonzero(off):
                    x = float(qpos[i, drive.travel_qpos])
                    messages[i] = off_terrain_message(t, x)
                active = _stop(running, off, active)
            if k % every == 0:
                kinematics = sample_kinematics(qpos, qvel, drive, step)
                rec.add(qpos, recorded_sample(step), kinematics)
                n_valid[running] = k // every + 1
            if not step.sound:
                bad = running & step.failed()
                for i in np.flatnonzero(bad):
                    messages[i] = step.message(int(i), t, WHEELS) or ""
                active = _stop(running, bad, active)
            if active is not None and active.size == 0:
                break
            if k < run.n_steps:
                _advance(batch, active)
            if progress is not None and (k % report == 0 or k == run.n_steps):
                progress(k / run.n_steps)
        _stop_warned(running, counters, models, messages, None, active)
    arrays = rec.finish(n_valid, None, None, None)
    return _copies_result(time, arrays, messages, n_valid, every)
