"""One run of the 7-DOF MuJoCo car on a heightfield, coupled to the soil.

The model is ``mjcf/scene.xml`` (:func:`terramech.vehicle.model.load_model`);
MuJoCo integrates the tree, the preloaded cubic springs and the linear
dampers natively. Each step runs the car's coupling
(:class:`~terramech.vehicle.coupling.CarCoupling`: the wheel heights in, the
tire loads and the MR damper forces out; docs/model.md §11):

- ``Run(integrator="euler")``, semi-implicit Euler: ``mj_step1``, the
  coupling, ``mj_step2``; what lock-step copies use
  (:mod:`terramech.vehicle.batch`).
- ``Run(integrator="rk4")``: MuJoCo's RK4 with the coupling as its control
  callback at each of its four stages; fourth order, for single accurate
  runs.

The car moves forward at a prescribed speed without a degree of freedom for
it; wheel i reads the terrain at ``x = x0 + v t + x_i, y = y_i``
(:func:`terramech.vehicle.run.terrain_at`), so those heights are known
before the run. The physics runs in the car's own frame (the mocap body
``carrier`` stays at the origin): moving it would change nothing physical
but the last bits (a ``mujoco.batch`` step reading moved mocap bodies
differs from ``mj_step1``/``mj_step2`` by 1e-22), and a run here is meant
to equal a batch copy bit for bit. :func:`~terramech.vehicle.model.place_car`
puts the carrier where a replay draws the car.

:func:`coupled_control` installs the same coupling as MuJoCo's control
callback for people stepping MuJoCo themselves.

MuJoCo's warnings end a run where they happen. When a state turns bad
(NaN, Inf or beyond 1e10) MuJoCo warns and, unless the model disables it,
resets the simulation to the model's defaults and goes on: every later
sample would be the reset car (heave frozen at 0.5 m), finite and wrong.
While a run steps, :func:`mujoco_warnings` routes MuJoCo's warning text away
from the terminal and the ``MUJOCO_LOG.TXT`` file; that a warning arrived is
all the step loop checks (one truth test of a list per step), and only then
does it read the run's own warning counters, which say whether the warning
was its own and which one. (MuJoCo passes a warning to the handler when its
counter in that ``MjData`` rises from 0: a run's first warning, the one it
stops at, always arrives.) The run stops before recording that step, with
:func:`warning_message` naming the step's time and MuJoCo's warning.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from terramech import callbacks
from terramech.errors import InputError
from terramech.vehicle.coupling import CarCoupling
from terramech.vehicle.joint_forces import LoadJacobian
from terramech.vehicle.model import (
    CarModel,
    load_model,
    place_state,
    set_rest,
)
from terramech.vehicle.params import Vehicle
from terramech.vehicle.recorder import Recorder
from terramech.vehicle.rest import rest_wheel_heights
from terramech.vehicle.result import CarResult, RunStopped, SimulationError
from terramech.vehicle.run import (
    RK4_HALF_STEPS,
    Run,
    prescribed_kinematics,
    run_inputs,
    terrain_at,
    wheel_terrain_heights,
)
from terramech.vehicle.ruts import track_ruts
from terramech.vehicle.terrain import Heightfield, Terrain
from terramech.wheel.ground import Ground, SoilGround
from terramech.wheel.state import VALUE_FIELDS

__all__ = [
    "coupled_control",
    "mujoco_warnings",
    "own_warning",
    "simulate",
    "warning_message",
]

_ALL_FIELDS = ("mode", "status", "converged", *VALUE_FIELDS)

#: The warnings of a bad state, after which MuJoCo resets the simulation.
_BAD_STATE = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
_FIX = "Check the time step and the vehicle parameters."


class _WarningRoute:
    """MuJoCo's warning handler while runs step: one for the whole process.

    ``mju_user_warning`` is process-global and is called on whichever thread
    warns (a batch's C threads too, holding the GIL while it runs). The first
    run to enter installs :meth:`handle`, the last to leave restores the
    handler it found; in between every warning is appended to the list of
    every run inside, as MuJoCo's text does not say which simulation warned.
    """

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.lists: tuple[list[str], ...] = ()
        self.previous = None

    def handle(self, text: str) -> None:
        for seen in self.lists:  # a tuple: replaced, never changed in place
            seen.append(text)

    def enter(self) -> list[str]:
        seen: list[str] = []
        with self.lock:
            if not self.lists:
                self.previous = mujoco.get_mju_user_warning()
                mujoco.set_mju_user_warning(self.handle)
            self.lists = (*self.lists, seen)
        return seen

    def leave(self, seen: list[str]) -> None:
        with self.lock:
            self.lists = tuple(s for s in self.lists if s is not seen)
            if not self.lists:
                mujoco.set_mju_user_warning(self.previous)
                self.previous = None


_ROUTE = _WarningRoute()


@contextlib.contextmanager
def mujoco_warnings() -> Iterator[list[str]]:
    """Take MuJoCo's warnings off the terminal while the block runs.

    MuJoCo's default handler prints each warning and appends it to
    ``MUJOCO_LOG.TXT`` in the current directory; inside the block a handler
    of this module takes them instead (``mujoco.set_mju_user_warning``), and
    the handler found on entry is restored on exit, also after an exception.
    Blocks may nest and overlap on several threads: the handler stays
    installed until the last one exits. The handler is process-global, so
    warnings of other simulations in the process meanwhile are taken too;
    check your own ``MjData.warning`` counters, which count every warning.

    Yields:
        A list MuJoCo's warning texts are appended to, those of every
        simulation in the process (clear it when you have read it). A step
        loop tests it for truth after each step.

    >>> with mujoco_warnings() as seen:
    ...     model = mujoco.MjModel.from_xml_string("<mujoco/>")
    >>> seen
    []
    """
    seen = _ROUTE.enter()
    try:
        yield seen
    finally:
        _ROUTE.leave(seen)


def warning_message(
    number: np.ndarray,
    lastinfo: np.ndarray,
    time: float | None,
    model: mujoco.MjModel | None = None,
) -> str | None:
    """Why a run stopped whose MuJoCo warning counters are not all zero, or None.

    Args:
        number: the counters, ``MjData.warning.number``, (mjNWARNING,).
        lastinfo: what each warning last reported (a DOF), (mjNWARNING,).
        time: the first time not recorded [s], or None where the step is
            unknown.
        model: the run's model, whose options say whether MuJoCo resets a
            bad state (``autoreset``); None: it does.

    Returns:
        One line naming the time, each warning's text and its name.

    >>> n = np.zeros(int(mujoco.mjtWarning.mjNWARNING), int)
    >>> n[mujoco.mjtWarning.mjWARN_BADQACC] = 1
    >>> print(warning_message(n, np.full(n.size, 3), 0.125))  # doctest: +ELLIPSIS
    MuJoCo reset the simulation at t = 0.125 s: Nan, Inf or huge value in QACC at DOF 3. The simulation is unstable. (mjWARN_BADQACC). Check ...
    """  # noqa: E501
    raised = np.flatnonzero(np.asarray(number) > 0)
    if raised.size == 0:
        return None
    texts = "; ".join(
        f"{mujoco.mju_warningText(int(w), int(lastinfo[w]))} "
        f"({mujoco.mjtWarning(int(w)).name})"
        for w in raised
    )
    reset = model is None or not (
        model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    )
    what = (
        "reset the simulation"
        if reset and any(int(w) in _BAD_STATE for w in raised)
        else "warned"
    )
    when = (
        f"at t = {time:.6g} s"
        if time is not None
        else "during the run (at a step not known: another log handler took "
        "the warning)"
    )
    return f"MuJoCo {what} {when}: {texts}. {_FIX}"


def own_warning(model, data, seen: list[str], time: float | None) -> str | None:
    """After a warning arrived: the message of this run's own, or None.

    Clears ``seen`` first: the run's own warnings were all appended during
    its last MuJoCo call, and what arrives later is another's or the next
    call's.
    """
    seen.clear()
    w = data.warning
    return warning_message(w.number, w.lastinfo, time, model)


def simulate(
    terrain: Terrain | Heightfield,
    *,
    vehicle: Vehicle | None = None,
    ground: Ground | None = None,
    run: Run | None = None,
    model: mujoco.MjModel | None = None,
    initial_state: ArrayLike | None = None,
    raise_on_failure: bool = True,
) -> CarResult:
    """Drive the MuJoCo car over a terrain (docs/model.md §4b and §11).

    The car starts at rest on the ground (every tire carrying its static
    load ``F0_i + m1 g`` at the sinkage that load gives), then moves forward
    at the run's speed.

    Args:
        terrain: a terrain (sampled with
            :func:`~terramech.vehicle.run.run_heightfield` at 0.05 m) or a
            :class:`~terramech.vehicle.terrain.Heightfield` covering the run.
        vehicle: the vehicle (default :class:`~terramech.vehicle.params.Vehicle`);
            numbers only.
        ground: :class:`~terramech.wheel.ground.SoilGround` (default) or
            :class:`~terramech.wheel.ground.RigidGround`.
        run: speed, duration, start and time step (default
            :class:`~terramech.vehicle.run.Run`).
        model: a model from :func:`~terramech.vehicle.model.load_model` to
            reuse; it must have been compiled for this vehicle (its
            heightfield is only drawn).
        initial_state: start here instead of at rest: ``z2, theta, phi,
            Z_1..Z_4`` and their rates (14,), as in :mod:`terramech.vehicle.ode`.
        raise_on_failure: raise :class:`~terramech.vehicle.result.SimulationError`
            (carrying the partial result) when a state turns non-finite, a
            root find fails or MuJoCo warns (it resets a bad state: the
            samples stop before the step it did); False returns the partial
            result with ``complete`` False.

    Returns:
        The time series, sampled every step (T = n_steps + 1).

    Raises:
        terramech.vehicle.result.SimulationError: see ``raise_on_failure``.
        terramech.errors.InputError: if the run leaves the heightfield.
    """
    vehicle, ground, run, hf = run_inputs(terrain, vehicle, ground, run)
    if run.drive != "prescribed":
        raise InputError(
            "run.drive",
            f"= {run.drive!r} drives the car of mjcf/car_drive.xml: run it with "
            "terramech.vehicle.drive.simulate_drive (simulate pushes the 7-DOF car "
            "at run.speed).",
        )
    heights = wheel_terrain_heights(hf, vehicle, run)
    if model is None:
        model = load_model(vehicle, hf)
    model.opt.timestep = run.timestep
    data = mujoco.MjData(model)
    names = CarModel.of(model)

    if initial_state is None:
        wheel_height, warm = rest_wheel_heights(vehicle, ground, heights[0])
        set_rest(model, data, names, vehicle, wheel_height)
        warm = warm[None]
    else:
        place_state(model, data, names, vehicle, initial_state)
        warm = None

    recorder = Recorder(names, 1, run.n_steps + 1, _ALL_FIELDS)
    ruts = track_ruts(vehicle, ground, run, 1)
    jacobian = LoadJacobian.of(model, names.wheel_bodies)
    coupling = CarCoupling(names, vehicle, ground, warm, ruts, jacobian)
    hook = _CarStep(coupling, data, recorder)
    with mujoco_warnings() as seen, callbacks.no_timer():
        if run.integrator == "euler":
            message = _run_euler(model, data, hook, heights, run.n_steps, seen)
        else:
            message = _run_rk4(model, data, hook, hf, vehicle, run, seen)
    if message is None:  # warnings no handler of ours saw (another took them)
        message = own_warning(model, data, [], None)
    time = run.times()
    kinematics = prescribed_kinematics(
        run.speed, ground.tire.slip, ground.tire.radius, time.size
    )
    result = recorder.car_result(time, run.travel(time), heights, kinematics)
    if message is None:
        return result
    result = result.truncated(recorder.n_recorded, message)
    if raise_on_failure:
        raise SimulationError(message, result)
    return result


class _CarStep:
    """The coupling of one MuJoCo car, as one copy of a batch: (1, ...) views."""

    def __init__(
        self, coupling: CarCoupling, data: mujoco.MjData, recorder: Recorder | None
    ):
        self.coupling, self.recorder = coupling, recorder
        self.xipos, self.qvel = data.xipos[None], data.qvel[None]
        self.xfrc, self.qfrc = data.xfrc_applied[None], data.qfrc_applied[None]
        self.xaxis, self.xanchor = data.xaxis[None], data.xanchor[None]
        self.qpos = data.qpos[None]

    def __call__(self, data, h: np.ndarray, record: bool, time: float) -> str | None:
        """Apply the forces for terrain heights h (4,) at ``time`` [s].

        Returns:
            None, or the message of a failed step.
        """
        step = self.coupling.step(
            self.xipos, self.qvel, h[None, :], self.xfrc, self.qfrc,
            time=time, commit=record, xaxis=self.xaxis, xanchor=self.xanchor,
        )  # fmt: skip
        if not step.sound:
            message = step.message(0, float(data.time))
            if message is not None:
                return message
        if record:
            self.recorder.add(self.qpos, step)
        return None


def _run_euler(model, data, hook: _CarStep, heights: np.ndarray, n_steps: int, seen):
    """Semi-implicit Euler: the coupling between ``mj_step1`` and ``mj_step2``.

    ``mj_step1`` checks the state of step k and ``mj_step2`` the acceleration
    of step k - 1: a warning seen after ``mj_step1`` stops the run before
    step k is recorded.
    """
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    for k in range(n_steps + 1):
        mujoco.mj_step1(model, data)
        if seen:
            message = own_warning(model, data, seen, k * model.opt.timestep)
            if message is not None:
                return message
        message = hook(data, heights[k], True, k * model.opt.timestep)
        if message is not None:
            return message
        if k < n_steps:
            mujoco.mj_step2(model, data)
    return None


def _run_rk4(
    model, data, hook: _CarStep, hf: Heightfield, vehicle: Vehicle, run: Run, seen
):
    """MuJoCo's RK4 with the coupling as its control callback, at every stage.

    Stage j of step k runs at ``t_k + c_j dt`` with ``c = 0, 1/2, 1/2, 1``;
    the terrain heights are tabulated on the half steps before the run. The
    first stage of a step sees the step's own state with fresh kinematics:
    that is where the sample is recorded, and a last ``mj_forward`` records
    the final one. The callback is MuJoCo's global ``mjcb_control``: it is
    installed for the run only (:func:`terramech.callbacks.exclusive`; the
    previous one is restored, and a batch running in C meanwhile makes this
    refuse), and no other
    thread may use MuJoCo callbacks meanwhile. MuJoCo checks the state
    before the first stage and the acceleration after it; a warning seen at
    any stage stops the run before the next sample.
    """
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    half = np.arange(2 * run.n_steps + 1) * (0.5 * run.timestep)
    heights = terrain_at(hf, vehicle, run, half)
    calls = 0
    message = None

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        nonlocal calls, message
        k, j = divmod(calls, 4)
        calls += 1
        if seen:
            t = (k + (j > 0)) * run.timestep  # the first sample not recorded
            message = own_warning(m, d, seen, t)
            if message is not None:
                raise RunStopped
        half_steps = 2 * k + RK4_HALF_STEPS[j]
        message = hook(d, heights[half_steps], j == 0, half_steps * 0.5 * run.timestep)
        if message is not None:
            raise RunStopped

    with callbacks.exclusive(control, "an RK4 run (simulate)"):
        try:
            for _ in range(run.n_steps):
                mujoco.mj_step(model, data)
            mujoco.mj_forward(model, data)  # the last sample
        except RunStopped:
            pass
    return message


@contextlib.contextmanager
def coupled_control(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    terrain: Heightfield,
    *,
    vehicle: Vehicle | None = None,
    ground: Ground | None = None,
    run: Run | None = None,
) -> Iterator[None]:
    """Install the coupling as MuJoCo's control callback, for plain ``mj_step``.

    For people driving MuJoCo themselves (a viewer, their own loop): inside
    the ``with`` block every ``mj_step(model, data)`` (and ``mj_forward``)
    computes the tire loads and MR forces from the current state at the
    control stage (:class:`~terramech.vehicle.coupling.CarCoupling`), writes
    them into ``qfrc_applied`` (the loads as ``J^T F``: ``xfrc_applied`` of
    the wheels stays zero), and moves the carrier
    to ``x0 + v t``. The data is put at rest on the ground on entry.

    Limits: ``mjcb_control`` is global (one callback for every model and
    thread in the process), runs Python with the GIL held on every step,
    ``mujoco.batch.Batch`` refuses it, and compiling any model fails while it
    is installed. The previous callback is restored on exit. Use
    :func:`simulate` or :func:`terramech.vehicle.batch.simulate_copies` where
    you can.

    Args:
        model: a model from :func:`~terramech.vehicle.model.load_model` for
            this vehicle.
        data: its data (modified).
        terrain: the heightfield the wheels read.
        vehicle: the vehicle (default :class:`~terramech.vehicle.params.Vehicle`).
        ground: the ground (default :class:`~terramech.wheel.ground.SoilGround`).
        run: its speed and start are used (default
            :class:`~terramech.vehicle.run.Run`).

    Yields:
        Nothing; step the model inside the block.

    Raises:
        terramech.vehicle.result.SimulationError: from ``mj_step`` inside the
            block, when the state turns non-finite or a root find fails (its
            ``result`` is None: nothing is recorded).
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    ground = SoilGround() if ground is None else ground
    run = Run() if run is None else run
    names = CarModel.of(model)
    xs, ys = vehicle.corner_x(), vehicle.corner_y()
    h0 = terrain.height(run.start_x + xs, ys)
    wheel_height, warm0 = rest_wheel_heights(vehicle, ground, h0)
    data.time = 0.0
    set_rest(model, data, names, vehicle, wheel_height)
    if getattr(ground, "ruts", False):
        raise InputError(
            "ground.ruts",
            "is not kept by coupled_control (it records nothing, and a rut is the "
            "record of the wheels' passes). Use simulate, or a ground without ruts.",
        )
    jacobian = LoadJacobian.of(model, names.wheel_bodies)
    coupling = CarCoupling(names, vehicle, ground, warm0[None], jacobian=jacobian)
    hook = _CarStep(coupling, data, None)

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        x = run.travel(d.time)
        d.mocap_pos[names.carrier_mocap, 0] = x
        message = hook(d, terrain.height(x + xs, ys), False, float(d.time))
        if message is not None:
            raise SimulationError(message, None)

    with callbacks.exclusive(control, "coupled_control"):
        yield
