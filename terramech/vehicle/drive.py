"""The car that drives itself (docs/model.md §17).

``mjcf/scene_drive.xml`` is the 7-DOF car of ``mjcf/car.xml`` with a
longitudinal slide, four wheel spin hinges and motors; its soil is the
plugin (:class:`~terramech.plugin.contact.SoilContact`): the same wheel
solve as the prescribed car's, with each wheel's slip from its own motion
and the drawbar pull and soil torque applied. A :class:`~terramech.vehicle.run.Run`
with ``drive = "torque"`` drives every wheel with its ``drive_torque``;
``drive = "speed"`` servos the wheels to ``rim_speed`` (the target omega R);
``speed`` is then the initial speed and the car's speed and slips emerge.

One step (one copy or lock-step copies, the same code):

1. fresh kinematics and velocities (``mj_step1``, or a batch's
   ``step(stage=mjSTAGE_VEL)``);
2. the contact (:meth:`SoilContact.step`): gaps, slips, the wheel solve,
   the forces and torques into ``xfrc_applied``;
3. the MR damper's force on the suspension slides, as for the prescribed car;
4. the sample: positions, the wheel states, travel, speed, slips, spins;
5. ``mj_step2`` (semi-implicit Euler: the joint damping, the suspension's
   and a wheel-speed servo's, is implicit).

:func:`simulate_drive` runs one car; :func:`terramech.vehicle.batch.simulate_copies`
runs lock-step copies of it through :class:`DriveStep` too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from terramech import callbacks
from terramech.errors import InputError
from terramech.plugin.contact import (
    WHEEL_KINEMATICS,
    SoilContact,
    Wheel,
    data_arrays,
)
from terramech.plugin.terrain import CopiesTerrain
from terramech.vehicle.coupling import slide_force
from terramech.vehicle.joint_forces import LoadJacobian
from terramech.vehicle.mobility import OFF_TERRAIN
from terramech.vehicle.model import CarModel, load_model, set_rest
from terramech.vehicle.params import WHEELS, Vehicle
from terramech.vehicle.recorder import Recorder
from terramech.vehicle.rest import rest_wheel_heights
from terramech.vehicle.result import CarResult, SimulationError
from terramech.vehicle.run import Run, check_drive, run_heightfield
from terramech.vehicle.terrain import Heightfield, Terrain
from terramech.wheel.ground import Ground, SoilGround
from terramech.wheel.state import VALUE_FIELDS, pack_state

__all__ = [
    "DRIVE_SCENE",
    "SERVO_GAIN",
    "DriveModel",
    "DriveStep",
    "check_drive",
    "drive_contact",
    "off_terrain_message",
    "place_drive",
    "recorded_sample",
    "sample_kinematics",
    "simulate_drive",
]

#: The scene of the car that drives itself, in ``mjcf/``.
DRIVE_SCENE = "scene_drive.xml"

#: The wheel-speed servo's gain kv [N m s] (``drive = "speed"``): 20 kN m s
#: holds a wheel to its target within T / kv (0.05 rad/s at a soil torque
#: of 1 kN m). It is the spin joint's damping, which semi-implicit Euler
#: integrates implicitly (stable at any gain), with the motor giving
#: ``kv omega*``; no torque limit.
SERVO_GAIN = 2.0e4

_ALL_FIELDS = ("mode", "status", "converged", *VALUE_FIELDS)


@dataclass(frozen=True, eq=False)
class DriveModel:
    """Indices of what the car that drives itself adds to the 7-DOF car.

    Attributes:
        travel_qpos: the travel slide's qpos address (the centre of mass's x).
        travel_dof: its DOF (the car's speed).
        spin_dofs: (4,) the wheels' spin DOFs, FL, FR, RL, RR.
        motors: (4,) the torque motors' actuator ids.
    """

    travel_qpos: int
    travel_dof: int
    spin_dofs: np.ndarray
    motors: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> DriveModel:
        """The indices in a model of ``mjcf/car_drive.xml``.

        Raises:
            terramech.errors.InputError: a model without the travel slide,
                the spin joints or the motors (the 7-DOF car of ``car.xml``).
        """
        try:
            travel = model.joint("travel")
            spins = [model.joint(f"spin_{w}") for w in WHEELS]
            motors = [model.actuator(f"drive_{w}").id for w in WHEELS]
        except KeyError as error:
            raise InputError(
                "run.drive",
                f"needs the car that drives itself: the model has no {error} (its "
                "wheels have no spin joints to drive). Load terramech.mjcf.path"
                f"({DRIVE_SCENE!r}) (load_model(..., scene={DRIVE_SCENE!r})).",
            ) from None
        return cls(
            travel_qpos=int(travel.qposadr[0]),
            travel_dof=int(travel.dofadr[0]),
            spin_dofs=np.array([int(j.dofadr[0]) for j in spins]),
            motors=np.array(motors),
        )


def drive_contact(
    model: mujoco.MjModel,
    vehicle: Vehicle,
    ground: SoilGround,
    terrain: Heightfield,
    grade: float,
) -> SoilContact:
    """The soil under the four wheels of the car that drives itself.

    Vehicle and ground fields may hold one value per copy, (n,) and (n, 1).
    """
    wheels = [Wheel(f"wheel_{w}", f"spin_{w}") for w in WHEELS]
    k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
    return SoilContact(
        model, wheels, terrain=terrain, soil=ground.soil, grade=grade,
        graded_terrain=True, rtol=ground.rtol, tire=ground.tire, tire_stiffness=k1,
    )  # fmt: skip


def set_drive(
    model: mujoco.MjModel, drive: DriveModel, run: Run, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Set the spin damping for a run; its controls and initial spin rate.

    Driven by speed, each wheel is servoed to ``omega* = rim_speed / R`` by
    ``kv (omega* - omega)``: the spin joint's damping kv (implicit under
    Euler) and the motor's ``kv omega*``. Otherwise the spins are free.

    Returns:
        ``ctrl`` (nu,) and the wheels' initial spin rate ``v / R`` [rad/s]
        (rolling without slip at the initial speed).
    """
    ctrl = np.zeros(model.nu)
    kv = SERVO_GAIN if run.drive == "speed" else 0.0
    model.dof_damping[drive.spin_dofs] = kv
    if run.drive == "torque":
        ctrl[drive.motors] = np.broadcast_to(run.drive_torque, 4)
    elif run.drive == "speed":
        ctrl[drive.motors] = kv * run.rim_speed / radius
    return ctrl, np.full(4, run.speed / radius)


class DriveStep:
    """Steps 2-4 of the drive loop for n copies: contact, MR damper, sample.

    Args:
        contact: the soil under the wheels.
        names: the car's indices; drive: the drive's indices.
        vehicle: the vehicle (the MR damper; fields (n,) or one for all).
        arrays: the contact's (n, ...) MuJoCo arrays.
        qpos, qvel, qfrc: (n, nq), (n, nv), (n, nv) views.
        recorder: where the samples go.
        jacobian: the wheels' joint chains
            (:class:`~terramech.vehicle.joint_forces.LoadJacobian`), or None:
            the contact's wrenches are moved from ``xfrc_applied`` into
            ``qfrc_applied`` (``J^T``: MuJoCo's projection, without its cost
            per body and step), as the paper's car's loads are.
    """

    def __init__(self, contact, names, drive, vehicle, arrays, qpos, qvel, qfrc,
                 recorder, jacobian=None):  # fmt: skip
        self.contact, self.names, self.drive = contact, names, drive
        self.arrays, self.qpos, self.qvel, self.qfrc = arrays, qpos, qvel, qfrc
        self.vehicle, self.recorder, self.jacobian = vehicle, recorder, jacobian
        self._mr = vehicle.damper != "linear"

    def __call__(self, active: np.ndarray | None):
        """Steps 2-3; returns the :class:`~terramech.plugin.contact.ContactStep`."""
        a = self.arrays
        step = self.contact.step(a, active)
        if self.jacobian is not None:
            self.jacobian.move_wrenches(self.qfrc, a["xfrc_applied"], a["xipos"],
                                        a["xaxis"], a["xanchor"])  # fmt: skip
        if self._mr:
            rate = self.qvel[:, self.names.slide_dofs]
            keep = step.finite if active is None else step.finite & active
            rate = np.where(keep[:, None], rate, 0.0)
            force = slide_force(self.vehicle, rate)
            if self.jacobian is not None:
                self.qfrc[:, self.names.slide_dofs] += force
            else:
                self.qfrc[:, self.names.slide_dofs] = force
        return step

    def record(self, step) -> None:
        """Step 4: the sample of every copy."""
        self.recorder.add(
            self.qpos, recorded_sample(step),
            sample_kinematics(self.qpos, self.qvel, self.drive, step),
        )  # fmt: skip


def recorded_sample(step):
    """What :meth:`~terramech.vehicle.recorder.Recorder.add` reads of a contact step."""
    values, codes, converged = step.packed or pack_state(step.state)
    return _Sample(step.centre[..., 2], values, codes, converged)


def sample_kinematics(qpos, qvel, drive: DriveModel, step) -> dict[str, np.ndarray]:
    """A drive sample's travel, speed, slips, spin rates and terrain heights.

    Views of the live arrays: the recorder copies them.
    """
    return {
        "travel": qpos[:, drive.travel_qpos],
        "speed": qvel[:, drive.travel_dof],
        WHEEL_KINEMATICS: step.wheel_kinematics,  # slip, spin rate, heights
    }


class _Sample(NamedTuple):
    """What :meth:`Recorder.add` reads of a step (a tuple: made every step)."""

    wheel_height: np.ndarray
    values: np.ndarray
    codes: np.ndarray
    converged: np.ndarray


def simulate_drive(
    terrain: Terrain | Heightfield,
    *,
    vehicle: Vehicle | None = None,
    ground: Ground | None = None,
    run: Run | None = None,
    grade: float = 0.0,
    model: mujoco.MjModel | None = None,
    raise_on_failure: bool = True,
) -> CarResult:
    """Let the car drive itself over a terrain (docs/model.md §17).

    The car starts at rest on the ground as the prescribed car does, moving
    at ``run.speed`` with its wheels rolling (spin ``v / R``), and then
    goes as its drive and the soil let it.

    Args:
        terrain: a terrain, or a heightfield covering the run (sampled with
            the grade: its heights hold it).
        vehicle: the vehicle (default :class:`Vehicle`).
        ground: a :class:`~terramech.wheel.ground.SoilGround` (default).
        run: the run; its ``drive`` is ``"torque"`` or ``"speed"``.
        grade: the terrain's rise over run along +x [-] (the soil's frame).
        model: a model of ``mjcf/scene_drive.xml`` compiled for this vehicle
            and heightfield, to reuse.
        raise_on_failure: as for :func:`~terramech.vehicle.simulate.simulate`.

    Returns:
        The time series, every step; ``travel``, ``speed``, ``slip`` and
        ``spin_rate`` as the car moved.
    """
    from terramech.vehicle.simulate import mujoco_warnings, own_warning

    vehicle = Vehicle() if vehicle is None else vehicle
    ground = SoilGround() if ground is None else ground
    run = Run(drive="torque") if run is None else run
    if run.drive == "prescribed":
        raise InputError(
            "run.drive",
            "= 'prescribed' is the paper's car: run it with simulate(). Give "
            "run.drive = 'torque' or 'speed' here.",
        )
    check_drive(ground, run)
    R = float(ground.tire.radius)
    hf = (
        terrain
        if isinstance(terrain, Heightfield)
        else run_heightfield(terrain, vehicle, run, radius=R, grade=grade)
    )
    if model is None:
        model = load_model(vehicle, hf, scene=DRIVE_SCENE)
    model.opt.timestep = run.timestep
    data = mujoco.MjData(model)
    names, drive = CarModel.of(model), DriveModel.of(model)
    place_drive(model, data, names, drive, vehicle, ground, run, hf)

    recorder = Recorder(names, 1, run.n_steps + 1, _ALL_FIELDS)
    terrain_under = CopiesTerrain([hf])
    contact = drive_contact(model, vehicle, ground, terrain_under, grade)
    views = data_arrays(data)
    hook = DriveStep(contact, names, drive, vehicle, views, data.qpos[None],
                     data.qvel[None], data.qfrc_applied[None], recorder,
                     LoadJacobian.of(model, names.wheel_bodies))  # fmt: skip
    message = None
    with mujoco_warnings() as seen, callbacks.no_timer():
        for k in range(run.n_steps + 1):
            mujoco.mj_step1(model, data)
            t = k * run.timestep
            if seen:
                message = own_warning(model, data, seen, t)
                if message is not None:
                    break
            step = hook(None)
            if terrain_under.off[0]:
                message = off_terrain_message(t, float(data.qpos[drive.travel_qpos]))
                break
            hook.record(step)
            if not step.sound:  # recorded: the wheel that stopped the car
                message = step.message(0, t, WHEELS)
                if message is not None:
                    break
            if k < run.n_steps:
                mujoco.mj_step2(model, data)
    time = run.times()
    result = recorder.car_result(time, None, None, None)
    if message is None:
        return result
    result = result.truncated(recorder.n_recorded, message)
    if raise_on_failure and not message.startswith(OFF_TERRAIN):
        raise SimulationError(message, result)
    return result


def off_terrain_message(time: float, x: float) -> str:
    """The message of a run whose wheel left its heightfield at ``time`` [s]."""
    return (
        f"{OFF_TERRAIN} at t = {time:.6g} s (x = {x:.6g} m): it got through. Give a "
        "longer terrain (it covers Run.reach()) or a shorter run.duration to see "
        "it to the end."
    )


def place_drive(model, data, names, drive, vehicle, ground, run, hf) -> np.ndarray:
    """Put the car at rest on the ground at ``run.start_x``, moving at ``run.speed``.

    Returns:
        The wheel heights it rests at, (4,).
    """
    xs, ys = vehicle.corner_x(), vehicle.corner_y()
    h0 = hf.height(run.start_x + xs, ys)
    wheel_height, _ = rest_wheel_heights(vehicle, ground, h0)
    set_rest(model, data, names, vehicle, wheel_height)
    ctrl, spin = set_drive(model, drive, run, float(ground.tire.radius))
    data.qpos[drive.travel_qpos] = run.start_x
    data.qvel[drive.travel_dof] = run.speed
    data.qvel[drive.spin_dofs] = spin
    data.ctrl[:] = ctrl
    mujoco.mj_kinematics(model, data)
    return wheel_height
