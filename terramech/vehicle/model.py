"""The 7-DOF car as a MuJoCo model: built, parameterised and posed by name.

``mjcf/scene.xml`` is the car of ``mjcf/car.xml`` on a terrain heightfield.
:func:`load_model` compiles it for a vehicle on a heightfield
(:func:`apply_heightfield` before compiling, :func:`write_heightfield` and
:func:`apply_vehicle` after); :class:`CarModel` looks the car's elements up
by name once; :func:`set_rest`, :func:`place_state` and :func:`place_car`
put a model's data in a given state. The physics runs in the car's own
frame (the mocap body ``carrier`` stays at the origin, docs/model.md §11):
:func:`place_car` moves the carrier to where the wheels read the terrain,
for drawing.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from terramech import mjcf
from terramech.errors import InputError
from terramech.fields import params
from terramech.vehicle.params import WHEELS, Vehicle
from terramech.vehicle.rest import corner_map, rest_pose
from terramech.vehicle.terrain import Heightfield

__all__ = [
    "CarModel",
    "apply_heightfield",
    "apply_vehicle",
    "load_model",
    "place_car",
    "place_state",
    "set_rest",
    "write_heightfield",
]


def load_model(
    vehicle: Vehicle | None = None,
    terrain: Heightfield | None = None,
    scene: str = "scene.xml",
) -> mujoco.MjModel:
    """Compile ``mjcf/scene.xml`` for a vehicle on a terrain heightfield.

    The heightfield's size and data are set by name through ``MjSpec`` before
    compiling (:func:`apply_heightfield`), its exact
    float32 grid written after (:func:`write_heightfield`),
    and the vehicle applied by name (:func:`apply_vehicle`).

    Args:
        vehicle: the vehicle (default :class:`Vehicle`).
        terrain: the heightfield (default: the scene's 2 x 2 placeholder).
        scene: the scene file in ``mjcf/``: ``"scene.xml"`` (the 7-DOF car)
            or ``"scene_drive.xml"`` (the car that drives itself).

    Returns:
        The compiled model.
    """
    spec = mujoco.MjSpec.from_file(str(mjcf.path(scene)))
    if terrain is not None:
        apply_heightfield(spec, terrain)
    model = spec.compile()
    if terrain is not None:
        write_heightfield(model, terrain)
    apply_vehicle(model, Vehicle() if vehicle is None else vehicle)
    return model


@dataclass(frozen=True, eq=False)
class CarModel:
    """Indices of the car's elements in a model, looked up by name once.

    Attributes:
        wheel_bodies: (4,) the wheel bodies, FL, FR, RL, RR.
        slide_dofs: (4,) the suspension slides' DOFs (the wheel bodies' only
            joints).
        slide_qpos: (4,) their qpos addresses.
        chassis_qpos: (3,) heave, pitch and roll qpos addresses.
        chassis_body: the chassis body.
        carrier_mocap: the mocap index of the carrier.
    """

    wheel_bodies: np.ndarray
    slide_dofs: np.ndarray
    slide_qpos: np.ndarray
    chassis_qpos: np.ndarray  # heave, pitch, roll
    chassis_body: int
    carrier_mocap: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> CarModel:
        """The indices in ``model`` (a model of ``mjcf/car.xml``)."""
        slides = [model.joint(f"suspension_{w}") for w in WHEELS]
        return cls(
            wheel_bodies=np.array([model.body(f"wheel_{w}").id for w in WHEELS]),
            slide_dofs=np.array([j.dofadr[0] for j in slides]),
            slide_qpos=np.array([j.qposadr[0] for j in slides]),
            chassis_qpos=np.array(
                [model.joint(n).qposadr[0] for n in ("heave", "pitch", "roll")]
            ),
            chassis_body=model.body("chassis").id,
            carrier_mocap=int(model.body("carrier").mocapid[0]),
        )


def _scalar(vehicle: Vehicle, name: str) -> float:
    value = getattr(vehicle, name)
    if np.ndim(value) != 0:
        raise InputError(
            f"vehicle.{name}",
            f"must be a number to apply to one model; got an array of shape "
            f"{np.shape(value)}. Apply one vehicle per model copy, or write "
            "per-copy arrays with mujoco.batch.Batch.expand.",
        )
    return float(value)


def apply_vehicle(
    model: mujoco.MjModel, vehicle: Vehicle, scratch: mujoco.MjData | None = None
) -> None:
    """Write a vehicle into a compiled model of ``mjcf/car.xml``, by name.

    Sets the chassis mass to ``m2 + W_load`` (the cargo is a point mass at the
    centre of mass, so the inertias stay ``J2x, J2y``), the wheel masses to
    ``m1``, each suspension slide's spring polynomial and springref
    (:meth:`Vehicle.spring_polynomial`) and damping ``c``, the corner
    positions ``(x_i, y_i)`` and, in the car that drives itself
    (``car_drive.xml``), the wheels' spin inertia; then calls
    ``mj_setConst``. The MR term is not in the model: the car applies it
    each step.

    Args:
        model: a model compiled from ``car.xml`` or ``scene.xml`` (modified in
            place).
        vehicle: the vehicle; every field must be a number.
        scratch: an ``MjData`` of this model or of another copy of the same
            compiled model, reset and used for ``mj_setConst`` (allocating a
            fresh one is most of this function's 0.8 ms); None: a fresh one.

    Raises:
        ValueError: if a field is an array, the model lacks an element of
            ``car.xml``, or ``scratch`` is laid out for another model.
    """
    for name in params(Vehicle):
        _scalar(vehicle, name)
    try:
        chassis = model.body("chassis")
        wheels = [model.body(f"wheel_{w}") for w in WHEELS]
        slides = [model.joint(f"suspension_{w}") for w in WHEELS]
    except KeyError as error:
        raise InputError(
            "model",
            f"has no {error}; apply_vehicle needs a model compiled from "
            "terramech.mjcf.path('car.xml') or 'scene.xml'.",
        ) from None
    chassis.mass[0] = float(vehicle.total_sprung_mass)
    chassis.inertia[:2] = [float(vehicle.roll_inertia), float(vehicle.pitch_inertia)]
    springref, poly = vehicle.spring_polynomial()
    xs, ys = vehicle.corner_x(), vehicle.corner_y()
    for i, (wheel, slide) in enumerate(zip(wheels, slides, strict=True)):
        wheel.mass[0] = float(vehicle.unsprung_mass)
        wheel.pos[:2] = [xs[i], ys[i]]
        slide.stiffness[0] = poly[i, 0]
        slide.stiffnesspoly[:] = poly[i, 1:]
        slide.qpos_spring[0] = springref[i]
        model.dof_damping[slide.dofadr[0]] = float(vehicle.damping)
    if _has_joint(model, "spin_fl"):  # the car that drives itself
        J = float(vehicle.wheel_inertia)
        for wheel in wheels:  # axisymmetric about the axle: J/2 about the others
            wheel.inertia[:] = [0.5 * J, J, 0.5 * J]
    if scratch is None:
        scratch = mujoco.MjData(model)
    else:
        _check_scratch(model, scratch)
        mujoco.mj_resetData(model, scratch)  # as a fresh one
    mujoco.mj_setConst(model, scratch)


def _check_scratch(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Refuse an ``MjData`` whose arrays are not laid out for ``model``."""
    shapes = {
        "qpos": (model.nq,), "qvel": (model.nv,), "xpos": (model.nbody, 3),
        "ctrl": (model.nu,), "userdata": (model.nuserdata,),
        "mocap_pos": (model.nmocap, 3), "geom_xpos": (model.ngeom, 3),
    }  # fmt: skip
    wrong = [k for k, shape in shapes.items() if getattr(data, k).shape != shape]
    if wrong or data.narena != model.narena:
        raise InputError(
            "scratch",
            f"is an MjData of another model ({', '.join(wrong) or 'arena'} "
            "differ); give one made from this model or a copy of it, or None.",
        )


def _has_joint(model: mujoco.MjModel, name: str) -> bool:
    # By id: the accessor's KeyError for a missing name costs 0.16 ms.
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0


def apply_heightfield(
    spec: mujoco.MjSpec, hf: Heightfield, name: str = "terrain"
) -> None:
    """Size the named hfield and its geom in a spec to a heightfield, by name.

    Sets the ``<hfield>``'s nrow, ncol, size and data and moves the hfield
    geom (the one whose ``hfield`` attribute is ``name``) to
    :attr:`Heightfield.center`. MuJoCo normalises compile-time data to
    [0, 1] in single precision; :func:`write_heightfield` writes the exact
    float32 grid after compiling.

    Args:
        spec: a spec with an ``<hfield name=name>`` (``mjcf/scene.xml``).
        hf: the heightfield.
        name: the hfield's name.

    Raises:
        ValueError: if the spec has no such hfield or no geom using it.
    """
    asset = spec.hfield(name)
    geoms = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_HFIELD]
    geoms = [g for g in geoms if g.hfieldname == name]
    if asset is None or not geoms:
        raise InputError(
            "spec",
            f"has no hfield {name!r} with a geom using it. Load "
            "terramech.mjcf.path('scene.xml'), or name the hfield.",
        )
    asset.nrow, asset.ncol = hf.nrow, hf.ncol
    asset.size = list(hf.size)
    asset.userdata = hf.data.ravel().tolist()
    for geom in geoms:
        geom.pos = list(hf.center)


def write_heightfield(
    model: mujoco.MjModel, hf: Heightfield, name: str = "terrain"
) -> None:
    """Write a heightfield's float32 grid into a compiled model's hfield_data.

    Values written at run time are used as they are (MuJoCo normalises only
    compile-time data). Rendering contexts need ``mjr_uploadHField`` after.

    Raises:
        ValueError: if the model's hfield ``name`` has another nrow or ncol.
    """
    hid = model.hfield(name).id
    shape = (int(model.hfield_nrow[hid]), int(model.hfield_ncol[hid]))
    if shape != hf.data.shape:
        raise InputError(
            "heightfield",
            f"is {hf.nrow} x {hf.ncol}, but the model's hfield {name!r} is "
            f"{shape[0]} x {shape[1]}. Size the spec with apply_heightfield before "
            "compiling.",
        )
    start = int(model.hfield_adr[hid])
    model.hfield_data[start : start + hf.data.size] = hf.data.ravel()


def set_rest(model, data, names: CarModel, vehicle: Vehicle, wheel_height) -> None:
    """Place the MuJoCo car at rest with wheel centres at given heights.

    Starts from :func:`~terramech.vehicle.rest.rest_pose` and corrects for what
    the small-angle pose
    leaves out: the slides tilt with the body, so a wheel balances its
    vertical load (W - m1 g = F0) along its slide with a spring force of only
    ``F0 cos(tilt)``. Each slide gets the compression giving that force, and
    the body is moved so that the wheel centres keep their heights.
    """
    wheel_height = np.asarray(wheel_height, dtype=float)
    z2, theta, phi, warp = rest_pose(vehicle, wheel_height)
    pose = np.array([z2, theta, phi])
    A = corner_map(vehicle)
    fit = np.linalg.pinv(A)  # least squares of the corners, (3, 4)
    f0 = vehicle.static_suspension_loads()
    k2, k3 = float(vehicle.spring_stiffness), float(vehicle.spring_cubic)
    data.qpos[:] = 0.0
    data.qvel[:] = 0.0
    for _ in range(6):
        data.qpos[names.chassis_qpos] = pose
        mujoco.mj_kinematics(model, data)
        axis_z = data.xmat[names.chassis_body].reshape(3, 3)[2, 2]
        tilt = np.zeros(4)
        for _ in range(4):  # Newton on k2 u + k3 u^3 = F0 (cos(tilt) - 1)
            tilt -= (k2 * tilt + k3 * tilt**3 - f0 * (axis_z - 1.0)) / (
                k2 + 3 * k3 * tilt**2
            )
        data.qpos[names.slide_qpos] = warp + tilt
        mujoco.mj_kinematics(model, data)
        error = wheel_height - data.xipos[names.wheel_bodies, 2]
        if np.max(np.abs(error)) <= 1e-14:  # converged (to 10 fm)
            break
        correction = fit @ error
        pose = pose + correction
        warp = warp + (error - A @ correction) / axis_z
    data.qpos[names.chassis_qpos] = pose
    mujoco.mj_kinematics(model, data)


def place_state(model, data, names: CarModel, vehicle: Vehicle, y: np.ndarray) -> None:
    """Put the MuJoCo car in a state given in the ODE's coordinates.

    ``y`` (14,) is ``z2, theta, phi, Z_1..Z_4`` and their rates (as in
    :mod:`terramech.vehicle.ode`); the slides
    are set so that the wheel centres are at Z_i, their rates to
    ``dZ_i/dt`` minus the corners' vertical rates.
    """
    y = np.asarray(y, dtype=float)
    if y.shape != (14,) or not np.all(np.isfinite(y)):
        raise InputError(
            "initial_state",
            f"must be 14 finite numbers; got shape {y.shape}. Give z2, theta, phi, "
            "Z_1..Z_4 and their rates (see terramech.vehicle.ode).",
        )
    data.qpos[:] = 0.0
    data.qvel[:] = 0.0
    data.qpos[names.chassis_qpos] = y[:3]
    for _ in range(3):  # the slide axes tilt with the body
        mujoco.mj_kinematics(model, data)
        axis_z = data.xmat[names.chassis_body].reshape(3, 3)[2, 2]
        data.qpos[names.slide_qpos] += (
            y[3:7] - data.xipos[names.wheel_bodies, 2]
        ) / axis_z
    A = corner_map(vehicle)
    data.qvel[names.chassis_qpos] = y[7:10]  # hinges and slides: qvel = qpos rate
    data.qvel[names.slide_dofs] = (y[10:14] - A @ y[7:10]) / axis_z
    mujoco.mj_kinematics(model, data)


def place_car(model: mujoco.MjModel, data: mujoco.MjData, result, index: int) -> None:
    """Pose the car of a recorded MuJoCo run at one sample, for drawing.

    Sets heave, pitch, roll and the suspension compressions from the result,
    puts the carrier at the travelled distance ``x0 + v t`` so that the car
    stands where its wheels read the terrain (the car that drives itself,
    ``car_drive.xml``: its travel slide, and each wheel's spin angle where
    the result has ``spin_angle`` (T, 4) [rad]), and calls ``mj_fwdPosition``
    (which, unlike ``mj_kinematics``, also places the lights).

    Args:
        model: the model the run used (or one compiled like it).
        data: its data (modified).
        result: a result of :func:`terramech.vehicle.simulate.simulate` (or
            anything with its fields: a replay's recording).
        index: the sample, ``0 <= index < len(result.time)``.
    """
    n = result.time.size
    if not -n <= index < n:
        raise InputError(
            "index", f"must be in [0, {n}); got {index}. Give the sample to draw."
        )
    names = CarModel.of(model)
    data.qpos[names.chassis_qpos] = [
        result.heave[index],
        result.pitch[index],
        result.roll[index],
    ]
    data.qpos[names.slide_qpos] = result.compression[index]
    if _has_joint(model, "travel"):  # the car that drives itself: its own slide
        data.mocap_pos[names.carrier_mocap] = [0.0, 0.0, 0.0]
        data.qpos[model.joint("travel").qposadr[0]] = result.travel[index]
        angle = getattr(result, "spin_angle", None)
        if angle is not None:
            for k, w in enumerate(WHEELS):
                data.qpos[model.joint(f"spin_{w}").qposadr[0]] = angle[index, k]
    else:
        data.mocap_pos[names.carrier_mocap] = [result.travel[index], 0.0, 0.0]
    mujoco.mj_fwdPosition(model, data)
