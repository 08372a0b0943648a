"""The 7-DOF MuJoCo car on a heightfield, coupled to the wheel-soil model.

The model is ``mjcf/scene.xml`` (the car of ``mjcf/car.xml`` on a terrain
heightfield); MuJoCo integrates the tree, the preloaded cubic springs and the
linear dampers natively. Each step follows MODEL.md section 4b and the
measured rules of ``shared/notes/MUJOCO.md``:

1. ``mj_step1``: positions and velocities of the current state.
2. The wheel-centre heights Z_i (the wheel bodies' centres of mass) and the
   terrain heights h_i under the wheels give the gaps ``h - (Z - R)``.
3. One vectorised wheel solve for every wheel (:func:`coupling_forces`):
   by default from the response tabulated against the gap
   (:mod:`terramech.wheel_table`), else :func:`terramech.wheel.solve_gap`
   warm-started from the last step.
4. The tire load W_i as a vertical world force at each wheel body's centre
   (``xfrc_applied``, no moment), and the MR damper's ``F_mr tanh(du/dt /
   v_mr)`` as an internal force on each suspension slide (``qfrc_applied``).
5. ``mj_step2``.

That is semi-implicit Euler, ``Run(integrator="euler")``, what batches of
copies use. ``Run(integrator="rk4")`` runs MuJoCo's RK4 instead, with steps
2-4 as MuJoCo's control callback at each of its four stages: fourth order,
for single accurate runs (:func:`simulate` only).

The car moves forward at a prescribed speed v without a degree of freedom for
it: wheel i reads the terrain at ``x = x0 + v t + x_i, y = y_i`` (MODEL.md
section 2), so those heights are known before the run. The physics runs in
the car's own frame (the mocap body ``carrier`` stays at the origin); to draw
the car where its wheels read the terrain, a replay or a viewer puts the
carrier at ``x0 + v t`` (``data.mocap_pos``, see :func:`place_car`). Moving
it during the run would change nothing physical but the last bits: a
``mujoco.batch`` step reading moved mocap bodies differs from
``mj_step1``/``mj_step2`` by 1e-22, and the plain loop here is meant to
match a batch bit for bit.

:func:`coupling_forces` is the step hook: a plain function on arrays of shape
(n_copies, 4), so that many model copies (``mujoco.batch.Batch`` stepped with
``stage=mjSTAGE_VEL``) can evaluate all their wheels in one call.
:func:`simulate` drives one model with it and returns time series. The step
loops here and in :mod:`terramech.batch` compute exactly what it computes,
through a leaner path (``_Wheels``): with a tabulated soil one call reads
the wheel heights from MuJoCo's arrays and writes the tire loads back
(compiled with the optional numba extra, ``terramech._table_lookup``), and
the wheel states stay packed arrays until the run is recorded.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field, fields

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from terramech import _table_lookup, mjcf
from terramech._validation import check_range
from terramech.soil import Soil
from terramech.terrain import (
    DEFAULT_RESOLUTION,
    Heightfield,
    Terrain,
    apply_heightfield,
    heightfield,
    write_heightfield,
)
from terramech.tire import Tire
from terramech.vehicle import WHEELS, Vehicle, apply_vehicle
from terramech.wheel import (
    DEFAULT_RTOL,
    VALUE_FIELDS,
    Mode,
    Status,
    WheelState,
    pack_state,
    solve_gap,
    solve_load,
    unpack_state,
)
from terramech.wheel_table import WheelTable

__all__ = [
    "GROUND_METHODS",
    "INTEGRATORS",
    "CarResult",
    "Coupling",
    "Ground",
    "RigidGround",
    "Run",
    "SimulationError",
    "SoilGround",
    "coupled_control",
    "coupling_forces",
    "load_model",
    "place_car",
    "rest_pose",
    "rest_state",
    "run_heightfield",
    "run_inputs",
    "simulate",
    "wheel_terrain_heights",
]


#: How :class:`SoilGround` solves the wheels: tabulated (fast) or directly.
GROUND_METHODS = ("table", "direct")

#: MuJoCo integrators a :class:`Run` can use.
INTEGRATORS = ("euler", "rk4")

# --------------------------------------------------------------------------
# Inputs.


@dataclass(frozen=True)
class Run:
    """How the car is driven: prescribed speed, start, length and step.

    Attributes:
        speed: forward speed v [m/s], >= 0. Default 10.
        duration: simulated time [s], > 0. Default 5 (MODEL.md section 8).
        start_x: x0, the centre of mass's x at t = 0 [m]. Default 0.
        timestep: MuJoCo time step [s], in (0, 0.01]. Default 1 ms.
        integrator: MuJoCo's integrator, ``"euler"`` (default: semi-implicit
            Euler, the coupling once per step between ``mj_step1`` and
            ``mj_step2``; first order, about 2.4e-3 of peak-to-peak off the
            converged run at 1 ms on Set C) or ``"rk4"`` (MuJoCo's 4th-order
            Runge-Kutta, the coupling at each of its four stages through
            MuJoCo's control callback; about 5e-5 at 5 ms). ``"rk4"`` runs
            one model at a time: :mod:`terramech.batch` (studies) needs
            ``"euler"``.
    """

    speed: float = 10.0
    duration: float = 5.0
    start_x: float = 0.0
    timestep: float = 1.0e-3
    integrator: str = "euler"

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"run.integrator must be one of {', '.join(INTEGRATORS)}; got "
                f"{self.integrator!r}. 'euler' (1 ms) is the default and what "
                "studies use; 'rk4' is 4th order (one run at a time, 5 ms steps)."
            )
        checks = {
            "speed": dict(low=0.0, unit="m/s"),
            "duration": dict(low=0.0, low_open=True, unit="s"),
            "start_x": dict(unit="m"),
            "timestep": dict(low=0.0, high=0.01, low_open=True, unit="s"),
        }
        for name, kw in checks.items():
            value = check_range(
                f"run.{name}",
                getattr(self, name),
                **kw,
                fix="MODEL.md section 8: 10 or 20 m/s, 5 s, 1 ms.",
            )
            if value.ndim != 0:
                raise ValueError(
                    f"run.{name} must be a number; got {getattr(self, name)!r}."
                )
            object.__setattr__(self, name, float(value))

    @property
    def n_steps(self) -> int:
        """Number of MuJoCo steps, ``round(duration / timestep)``."""
        return max(1, round(self.duration / self.timestep))

    def times(self) -> np.ndarray:
        """The recorded times [s], (n_steps + 1,): 0, dt, ..., n_steps dt."""
        return np.arange(self.n_steps + 1) * self.timestep

    def travel(self, time: ArrayLike) -> np.ndarray:
        """The centre of mass's x [m] at times [s]: ``x0 + v t``."""
        return self.start_x + self.speed * np.asarray(time, dtype=float)


@dataclass(frozen=True)
class SoilGround:
    """Deformable soil under the tires (MODEL.md sections 3-6).

    Attributes:
        soil: the soil. Default Michigan sandy loam at 15 % moisture.
        tire: the tire (radius R, width b, p_agp, slip, rebound ratio).
        rtol: relative load tolerance of the wheel root finds.
        method: ``"table"`` (default: the response tabulated against the gap,
            :mod:`terramech.wheel_table`) or ``"direct"`` (root finds every
            step: the reference, several times slower).
    """

    soil: Soil = field(default_factory=lambda: Soil.michigan_sandy_loam(15.0))
    tire: Tire = field(default_factory=Tire)
    rtol: float = DEFAULT_RTOL
    method: str = "table"
    _tables: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.method not in GROUND_METHODS:
            raise ValueError(
                f"method must be one of {', '.join(GROUND_METHODS)}; got "
                f"{self.method!r}. 'table' is fast, 'direct' is the reference."
            )

    def solve(
        self, gap: np.ndarray, tire_stiffness: ArrayLike, warm_start: WheelState | None
    ) -> WheelState:
        """The wheel states for gaps [m] (section 4b), any shape.

        ``method="direct"`` solves :func:`~terramech.wheel.solve_gap` every
        call; ``"table"`` (the default) answers from a
        :class:`~terramech.wheel_table.WheelTable` built on first use for
        these tire-stiffness values (with the direct solve where the table
        cannot be trusted), within about 1e-6 of the load of the direct solve.
        """
        if self.method == "direct":
            return solve_gap(
                gap, self.tire, self.soil, tire_stiffness, warm_start=warm_start,
                rtol=self.rtol,
            )  # fmt: skip
        return self.table(tire_stiffness).solve(gap, warm_start)

    def table(self, tire_stiffness: ArrayLike) -> WheelTable:
        """The wheel table for these tire stiffnesses k1 [N/m].

        Remembered by value (:meth:`WheelTable.cached`), so grounds and runs
        with the same soil, tire and k1 share one table.
        """
        k1 = np.asarray(tire_stiffness, dtype=float)
        key = (k1.shape, k1.tobytes())
        table = self._tables.get(key)
        if table is None:
            if len(self._tables) >= 4:
                self._tables.pop(next(iter(self._tables)))
            table = WheelTable.cached(self.tire, self.soil, k1, rtol=self.rtol)
            self._tables[key] = table
        return table

    def rest_gap(
        self, load: np.ndarray, tire_stiffness: ArrayLike
    ) -> tuple[np.ndarray, WheelState]:
        """The gaps [m] at which the wheels carry given loads [N], and their states.

        The sinkage under the load comes from :func:`terramech.wheel.solve_load`
        (MODEL.md section 2); a few secant steps on :meth:`solve` then make
        the gap reproduce the load to 1e-10 of it, so that a car started there
        is at rest to the precision of the root finds.
        """
        k1 = np.asarray(tire_stiffness, dtype=float)
        state = solve_load(load, self.tire, self.soil, rtol=min(self.rtol, 1e-9))
        gap = state.sinkage + load / k1
        return _refine_gap(self, gap, load, k1, state)


@dataclass(frozen=True)
class RigidGround:
    """Hard ground, for checking the ride model: ``W = max(0, k1 gap)``.

    There is no sinkage and every soil force is zero. The mode is
    :attr:`Mode.RIGID` in contact (no soil model: nothing deforms but the
    tire spring) and :attr:`Mode.AIRBORNE` off the ground.

    Attributes:
        tire: the tire; only its radius R is used.
    """

    tire: Tire = field(default_factory=Tire)

    def solve(
        self,
        gap: np.ndarray,
        tire_stiffness: ArrayLike,
        warm_start: WheelState | None = None,
    ) -> WheelState:
        """The wheel states for gaps [m]: ``W = k1 max(gap, 0)``, any shape."""
        del warm_start  # nothing to iterate
        gap = np.asarray(gap, dtype=float)
        k1 = np.asarray(tire_stiffness, dtype=float)
        load = k1 * np.maximum(gap, 0.0)
        zero = np.zeros(load.shape)
        return WheelState(
            mode=np.where(gap > 0.0, Mode.RIGID, Mode.AIRBORNE).astype(np.int8),
            status=np.full(load.shape, Status.OK, dtype=np.int8),
            converged=np.ones(load.shape, dtype=bool),
            load=load,
            normal_load=load.copy(),
            sinkage=zero,
            deflection=zero,
            critical_pressure=zero,
            tractive_force=zero,
            drawbar_pull=zero,
            torque=zero,
            resistance=zero,
            rigid_sinkage=zero,
        )

    def rest_gap(
        self, load: np.ndarray, tire_stiffness: ArrayLike
    ) -> tuple[np.ndarray, WheelState]:
        """The gaps [m] carrying given loads [N]: ``W / k1``."""
        gap = np.asarray(load, dtype=float) / np.asarray(tire_stiffness, dtype=float)
        return gap, self.solve(gap, tire_stiffness)


#: Either ground: what :func:`coupling_forces` and :func:`simulate` accept.
Ground = SoilGround | RigidGround


def _refine_gap(ground, gap, load, k1, state):
    """Secant steps on ``W(gap) = load`` with the step's own solver."""
    warm = state
    new = ground.solve(gap, k1, warm)
    previous_gap, previous_error = None, None
    for _ in range(20):
        error = new.load - load
        if np.all(np.abs(error) <= 1e-10 * np.maximum(load, 1.0)):
            break
        if previous_gap is None:
            slope = k1 / 2.0  # between the soil and the tire in series
        else:
            denominator = gap - previous_gap
            safe = np.where(denominator == 0.0, 1.0, denominator)
            slope = np.where(denominator == 0.0, k1, (error - previous_error) / safe)
            slope = np.where(slope > 0.0, slope, k1)
        previous_gap, previous_error = gap, error
        gap = gap - error / slope
        new = ground.solve(gap, k1, new)
    return gap, new


# --------------------------------------------------------------------------
# The model.


def run_heightfield(
    terrain: Terrain,
    vehicle: Vehicle,
    run: Run,
    *,
    radius: float = 0.5,
    half_width: float = 3.0,
    margin: float = 2.0,
    resolution: float = DEFAULT_RESOLUTION,
) -> Heightfield:
    """A heightfield covering a run, with room to draw the car.

    x spans ``x0 - b - R - margin`` to ``x0 + v T + a + R + margin``: every
    wheel position of the run plus the car's length; y spans
    ``max(half_width, B/2 + R + margin)`` either side.

    Args:
        terrain: the terrain to sample.
        vehicle: the vehicle (its axle distances and track).
        run: the run (start, speed, duration).
        radius: tire radius R [m], for the margins.
        half_width: half the grid's width [m].
        margin: extra length beyond the wheels [m].
        resolution: grid spacing [m] (default 0.05).

    Returns:
        The heightfield.
    """
    a, b = (
        float(np.max(vehicle.cg_to_front_axle)),
        float(np.max(vehicle.cg_to_rear_axle)),
    )
    half_track = float(np.max(vehicle.track_width)) / 2.0
    x_min = run.start_x - b - radius - margin
    x_max = run.start_x + run.speed * run.duration + a + radius + margin
    half = max(half_width, half_track + radius + margin)
    return heightfield(
        terrain, x_range=(x_min, x_max), y_range=(-half, half), resolution=resolution
    )


def load_model(
    vehicle: Vehicle | None = None, terrain: Heightfield | None = None
) -> mujoco.MjModel:
    """Compile ``mjcf/scene.xml`` for a vehicle on a terrain heightfield.

    The heightfield's size and data are set by name through ``MjSpec`` before
    compiling (:func:`terramech.terrain.apply_heightfield`), its exact
    float32 grid written after (:func:`terramech.terrain.write_heightfield`),
    and the vehicle applied by name (:func:`terramech.vehicle.apply_vehicle`).

    Args:
        vehicle: the vehicle (default :class:`Vehicle`).
        terrain: the heightfield (default: the scene's 2 x 2 placeholder).

    Returns:
        The compiled model.
    """
    spec = mujoco.MjSpec.from_file(str(mjcf.path("scene.xml")))
    if terrain is not None:
        apply_heightfield(spec, terrain)
    model = spec.compile()
    if terrain is not None:
        write_heightfield(model, terrain)
    apply_vehicle(model, Vehicle() if vehicle is None else vehicle)
    return model


@dataclass(frozen=True, eq=False)
class _Names:
    """Indices of the car's elements in a model, looked up by name once."""

    wheel_bodies: np.ndarray
    slide_dofs: np.ndarray
    slide_qpos: np.ndarray
    chassis_qpos: np.ndarray  # heave, pitch, roll
    chassis_body: int
    carrier_mocap: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> _Names:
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


# --------------------------------------------------------------------------
# The step hook.


@dataclass(frozen=True, eq=False)
class Coupling:
    """What the step hook gives: forces to apply and the wheel states.

    Attributes:
        wheel_force: vertical world force on each wheel body [N], (n, 4):
            the tire load W_i, for ``xfrc_applied[wheel, 2]``.
        slide_force: generalised force on each suspension slide [N], (n, 4):
            ``-F_mr tanh(du/dt / v_mr)`` (zero for a linear damper), for
            ``qfrc_applied[slide]``; internal between chassis and wheel.
        gap: the gaps ``h - (Z - R)`` [m], (n, 4).
        state: the wheel states, fields (n, 4).
    """

    wheel_force: np.ndarray
    slide_force: np.ndarray
    gap: np.ndarray
    state: WheelState


def coupling_forces(
    ground: Ground,
    vehicle: Vehicle,
    terrain_height: ArrayLike,
    wheel_height: ArrayLike,
    compression_rate: ArrayLike,
    warm_start: WheelState | None = None,
) -> Coupling:
    """The step hook: tire loads and MR damper forces for many cars at once.

    Pure and vectorised: one :func:`~terramech.wheel.solve_gap` call for all
    the wheels of all the copies. Vehicle fields may be arrays of shape
    (n,) (one value per copy).

    Args:
        ground: :class:`SoilGround` or :class:`RigidGround`.
        vehicle: the vehicle (k1 and the damper are used).
        terrain_height: h_i under each wheel [m], (n, 4).
        wheel_height: wheel-centre heights Z_i [m], (n, 4).
        compression_rate: suspension compression rates du_i/dt [m/s], (n, 4)
            (the slides' velocities).
        warm_start: the previous step's wheel states, or None.

    Returns:
        The forces, gaps and wheel states.

    >>> hook = coupling_forces(RigidGround(), Vehicle(), np.zeros((1, 4)),
    ...                        np.full((1, 4), 0.49), np.zeros((1, 4)))
    >>> hook.wheel_force.round(6).tolist()
    [[2500.0, 2500.0, 2500.0, 2500.0]]
    """
    h = np.asarray(terrain_height, dtype=float)
    z = np.asarray(wheel_height, dtype=float)
    gap = h - (z - ground.tire.radius)
    k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
    state = ground.solve(gap, k1, warm_start)
    slide = -vehicle.mr_force(compression_rate)
    if slide.shape != state.load.shape:
        slide = np.broadcast_to(slide, state.load.shape)
    return Coupling(
        wheel_force=state.load,
        slide_force=slide,
        gap=gap,
        state=state,
    )


class _Wheels:
    """The wheel solve of the step loops, packed (:func:`~terramech.wheel.pack_state`).

    The arithmetic of :func:`coupling_forces`, with what does not change in
    a run looked up once: with a tabulated :class:`SoilGround` it calls the
    table's :meth:`~terramech.wheel_table.WheelTable.lookup` and builds no
    :class:`~terramech.wheel.WheelState` unless a direct solve needs a warm
    start; any other ground goes through :func:`coupling_forces`. It keeps
    the last answer as the next warm start.
    """

    def __init__(self, ground: Ground, vehicle: Vehicle, warm: WheelState | None):
        self.ground, self.vehicle = ground, vehicle
        self.radius = ground.tire.radius
        self.k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
        tabulated = isinstance(ground, SoilGround) and ground.method == "table"
        self.table = ground.table(self.k1) if tabulated else None
        self.mr = vehicle.damper != "linear"
        self._warm, self._last, self._radius = warm, None, None

    def warm(self) -> WheelState | None:
        """The last answer as a state (built when first asked)."""
        if self._warm is None and self._last is not None:
            self._warm = unpack_state(*self._last)
        return self._warm

    def solve(self, h, z, rate):
        """Forces and wheel states for terrain heights h, wheel heights z [m].

        Args:
            h: (n, 4) terrain heights [m].
            z: (n, 4) wheel-centre heights [m], finite.
            rate: (n, 4) compression rates [m/s], finite.

        Returns:
            ``(values, codes, converged, slide, sound)``: the packed states
            (``values[0]`` is the tire load, the force on the wheel), the MR
            force on the slides [N] (None for a linear damper), and whether
            every wheel converged with finite forces (else see
            :func:`_failure`).
        """
        gap = h - (z - self.radius)
        slide = -self.vehicle.mr_force(rate) if self.mr else None
        if self.table is not None:
            values, codes, flags, n_left, _ = self.table.lookup(gap)
            converged, sound = self._keep(gap, values, codes, flags, n_left)
            return values, codes, converged, slide, sound
        state = self.ground.solve(gap, self.k1, self.warm())
        values, codes, converged = pack_state(state)
        sound = bool(converged.all()) and bool(np.isfinite(values[0].sum()))
        self._last, self._warm = (values, codes, converged), None
        return values, codes, converged, slide, sound

    def _keep(self, gap, values, codes, flags, n_left):
        """The direct solves the table left, and the answer kept as the warm start."""
        if n_left:
            self.table.complete(gap, values, codes, flags, self.warm())
        converged = flags[1]
        self._last, self._warm = (values, codes, converged), None
        return converged, not n_left or bool(converged.all())

    def couple(self, xipos, qvel, h, xfrc, names: _Names):
        """One coupling step straight from MuJoCo's arrays (tabulated soil only).

        :meth:`solve` with the wheel heights read and the tire loads written
        in the same compiled call (:func:`terramech._table_lookup.couple`):
        the numbers :meth:`solve` gives, bit for bit.

        Args:
            xipos: (n, nbody, 3) bodies' centres of mass [m].
            qvel: (n, nv) velocities.
            h: (n, 4) terrain heights [m].
            xfrc: (n, nbody, 6) applied forces; the wheels' vertical forces
                are set to their tire loads.
            names: the model's element indices.

        Returns:
            None (nothing written) without a table or when the state is not
            finite: take :meth:`solve` then. Else ``(z, values, codes,
            converged, slide, sound)``: the (n, 4) wheel-centre heights [m]
            and :meth:`solve`'s answer.
        """
        if self.table is None:
            return None
        if self._radius is None or self._radius.shape[0] != h.shape[0]:
            radius = np.asarray(self.radius, dtype=float).reshape(-1)
            self._radius = np.ascontiguousarray(np.broadcast_to(radius, h.shape[0]))
        table = self.table
        z, out, codes, flags, n_left, n_nonfinite = _table_lookup.couple(
            xipos, names.wheel_bodies, qvel, names.slide_dofs, h, self._radius,
            table._base(h.shape), table.log_gap0, table.step, table._columns,
            table._cells, xfrc,
        )  # fmt: skip
        if n_nonfinite:
            return None
        shape = h.shape
        values, codes, flags = (
            out.reshape(-1, *shape),
            codes.reshape(2, *shape),
            flags.reshape(2, *shape),
        )
        gap = h - (z - self.radius) if n_left else None
        converged, sound = self._keep(gap, values, codes, flags, n_left)
        if n_left:  # the direct answers' loads too
            xfrc[:, names.wheel_bodies, 2] = values[0]
        slide = -self.vehicle.mr_force(qvel[:, names.slide_dofs]) if self.mr else None
        return z, values, codes, converged, slide, sound

    def coupling(self, h, z, rate) -> Coupling:
        """The last answer as :func:`coupling_forces` gives it (for messages)."""
        values, codes, converged = self._last
        state = unpack_state(values, codes, converged)
        slide = -self.vehicle.mr_force(rate)
        return Coupling(
            wheel_force=state.load,
            slide_force=np.broadcast_to(slide, state.load.shape),
            gap=h - (z - self.radius),
            state=state,
        )


def _failure(coupling: Coupling, wheel_height, time: float) -> str | None:
    """A message naming the first bad wheel, or None when all is well."""
    state = coupling.state
    finite = np.isfinite(wheel_height) & np.isfinite(coupling.wheel_force)
    finite &= np.isfinite(coupling.slide_force)
    bad = ~finite | ~state.converged
    if not np.any(bad):
        return None
    index = tuple(np.argwhere(bad)[0])
    wheel = WHEELS[index[-1]]
    what = "is not finite" if not finite[index] else "did not converge"
    status = Status(int(state.status[index])).name
    mode = Mode(int(state.mode[index])).name
    z = float(np.asarray(wheel_height)[index])
    gap, load = float(coupling.gap[index]), float(state.load[index])
    sinkage = float(state.sinkage[index])
    return (
        f"wheel {wheel} at t = {time:.6g} s: the state {what} (Z = {z:.6g} m, "
        f"gap = {gap:.6g} m, W = {load:.6g} N, sinkage = {sinkage:.6g} m, "
        f"mode {mode}, status {status}). Check the "
        "terrain, the speed and the soil: the wheel may be sinking past its radius."
    )


# --------------------------------------------------------------------------
# Initial state.


def rest_pose(
    vehicle: Vehicle, wheel_height: ArrayLike
) -> tuple[float, float, float, np.ndarray]:
    """The body pose over given wheel-centre heights, springs at static length.

    Small-angle least squares of the corners ``z2 - x_i theta + y_i phi`` on
    the wheel heights: exact on level ground, where all four suspensions
    then sit at their static compression u = 0; on uneven ground the
    residual (the warp) is taken up by the suspensions.

    Args:
        vehicle: the vehicle (corner positions).
        wheel_height: Z_i [m], (4,).

    Returns:
        ``(z2, theta, phi, u)``: heave [m], pitch and roll [rad], and the
        suspension compressions ``u_i = Z_i - (z2 - x_i theta + y_i phi)``
        [m], (4,).
    """
    z = np.asarray(wheel_height, dtype=float)
    A = _corner_map(vehicle)
    (z2, theta, phi), *_ = np.linalg.lstsq(A, z, rcond=None)
    return float(z2), float(theta), float(phi), z - A @ np.array([z2, theta, phi])


def _set_rest(model, data, names: _Names, vehicle: Vehicle, wheel_height):
    """Place the MuJoCo car at rest with wheel centres at given heights.

    Starts from :func:`rest_pose` and corrects for what the small-angle pose
    leaves out: the slides tilt with the body, so a wheel balances its
    vertical load (W - m1 g = F0) along its slide with a spring force of only
    ``F0 cos(tilt)``. Each slide gets the compression giving that force, and
    the body is moved so that the wheel centres keep their heights.
    """
    wheel_height = np.asarray(wheel_height, dtype=float)
    z2, theta, phi, warp = rest_pose(vehicle, wheel_height)
    pose = np.array([z2, theta, phi])
    A = _corner_map(vehicle)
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


def _corner_map(vehicle: Vehicle) -> np.ndarray:
    """(4, 3): corner heights ``z2 - x_i theta + y_i phi`` from (z2, theta, phi)."""
    return np.stack([np.ones(4), -vehicle.corner_x(), vehicle.corner_y()], axis=1)


def _place(model, data, names: _Names, vehicle: Vehicle, y: np.ndarray) -> None:
    """Put the MuJoCo car in a state given in the ODE's coordinates.

    ``y`` (14,) is ``z2, theta, phi, Z_1..Z_4`` and their rates; the slides
    are set so that the wheel centres are at Z_i, their rates to
    ``dZ_i/dt`` minus the corners' vertical rates.
    """
    y = np.asarray(y, dtype=float)
    if y.shape != (14,) or not np.all(np.isfinite(y)):
        raise ValueError(
            f"initial_state must be 14 finite numbers; got shape {y.shape}. Give "
            "z2, theta, phi, Z_1..Z_4 and their rates (see terramech.ode)."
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
    A = _corner_map(vehicle)
    data.qvel[names.chassis_qpos] = y[7:10]  # hinges and slides: qvel = qpos rate
    data.qvel[names.slide_dofs] = (y[10:14] - A @ y[7:10]) / axis_z
    mujoco.mj_kinematics(model, data)


def rest_state(
    vehicle: Vehicle, ground: Ground, terrain_height: ArrayLike
) -> tuple[np.ndarray, WheelState]:
    """The state at rest on the ground, in the ODE's 14 coordinates.

    Every tire carries its static load ``W_i = F0_i + m1 g`` at the sinkage
    that load gives (MODEL.md section 2); the body sits on the wheels with
    the suspensions at their static compression (:func:`rest_pose`).

    Args:
        vehicle: the vehicle.
        ground: the ground.
        terrain_height: h_i under the wheels [m], (4,).

    Returns:
        ``(y0, state)``: ``z2, theta, phi, Z_1..Z_4`` and seven zero rates,
        (14,), and the wheel states at rest, fields (4,).
    """
    gap, state = ground.rest_gap(
        vehicle.static_tire_loads(), float(vehicle.tire_stiffness)
    )
    Z = np.asarray(terrain_height, dtype=float) + float(ground.tire.radius) - gap
    z2, theta, phi, _ = rest_pose(vehicle, Z)
    return np.concatenate([[z2, theta, phi], Z, np.zeros(7)]), state


# --------------------------------------------------------------------------
# Results.


@dataclass(frozen=True, eq=False)
class CarResult:
    """Time series of one run (MuJoCo or the hand-coded ODE).

    Attributes:
        time: t [s], (T,).
        travel: the centre of mass's x, ``x0 + v t`` [m], (T,).
        heave: z2, the centre of mass's height [m], (T,).
        pitch: theta [rad], positive nose down, (T,).
        roll: phi [rad], positive left side up, (T,).
        bounce: wheel-centre heights Z_i [m], (T, 4) in order FL, FR, RL, RR.
        compression: suspension compressions u_i from static [m], (T, 4).
        terrain_height: h_i under the wheels [m], (T, 4).
        wheel: the wheel states, every field (T, 4).
        complete: False if the run stopped early (then ``message`` says why
            and the arrays hold what was computed).
        message: empty, or why the run stopped.
    """

    time: np.ndarray
    travel: np.ndarray
    heave: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    bounce: np.ndarray
    compression: np.ndarray
    terrain_height: np.ndarray
    wheel: WheelState
    complete: bool = True
    message: str = ""

    def dofs(self) -> dict[str, np.ndarray]:
        """The seven degrees of freedom by name, each (T,).

        Keys: heave, pitch, roll, bounce_fl, bounce_fr, bounce_rl, bounce_rr.
        """
        out = {"heave": self.heave, "pitch": self.pitch, "roll": self.roll}
        out.update({f"bounce_{w}": self.bounce[:, i] for i, w in enumerate(WHEELS)})
        return out

    def truncated(self, n: int, message: str) -> CarResult:
        """The first n samples, marked incomplete."""
        arrays = {
            f.name: getattr(self, f.name)[:n]
            for f in fields(self)
            if f.name not in ("wheel", "complete", "message")
        }
        return CarResult(
            **arrays, wheel=self.wheel[:n], complete=False, message=message
        )


class SimulationError(RuntimeError):
    """A run stopped: a state turned non-finite or a root find failed.

    Attributes:
        result: the :class:`CarResult` up to the failure (``complete`` False).
    """

    def __init__(self, message: str, result: CarResult):
        super().__init__(message)
        self.result = result


class _Recorder:
    """The samples of one run, kept as the step made them and stacked at the end.

    A sample is the arrays of one step (the positions copied, the wheels
    packed as the solve returned them): appending costs one list append
    where writing 19 preallocated rows cost a microsecond each.
    """

    def __init__(self, n: int):
        self.n = n
        self.samples: list[tuple] = []

    @property
    def k(self) -> int:
        """Samples recorded."""
        return len(self.samples)

    def add(self, chassis, bounce, compression, h, values, codes, converged) -> None:
        """One sample: (3,) heave, pitch, roll; (4,) Z, u and h; packed wheels."""
        self.samples.append((chassis, bounce, compression, h, values, codes, converged))

    def result(self, time, travel) -> CarResult:
        n, k = self.n, self.k
        shapes = {"chassis": 3, "bounce": 4, "compression": 4, "terrain_height": 4}
        arrays = {name: np.zeros((n, width)) for name, width in shapes.items()}
        values = np.zeros((n, len(VALUE_FIELDS), 4))
        codes = np.zeros((n, 2, 4), dtype=np.int8)
        converged = np.zeros((n, 4), dtype=bool)
        if k:
            for j, name in enumerate(arrays):
                arrays[name][:k] = np.array([s[j] for s in self.samples]).reshape(k, -1)
            values[:k] = np.array([s[4] for s in self.samples]).reshape(k, -1, 4)
            codes[:k] = np.array([s[5] for s in self.samples]).reshape(k, 2, 4)
            converged[:k] = np.array([s[6] for s in self.samples]).reshape(k, 4)
        chassis = arrays.pop("chassis")
        wheel = {
            f: np.ascontiguousarray(values[:, i]) for i, f in enumerate(VALUE_FIELDS)
        }
        return CarResult(
            time=time,
            travel=travel,
            heave=chassis[:, 0],
            pitch=chassis[:, 1],
            roll=chassis[:, 2],
            **arrays,
            wheel=WheelState(
                mode=codes[:, 0].copy(),
                status=codes[:, 1].copy(),
                converged=converged,
                **wheel,
            ),
        )


def _finish(recorder: _Recorder, run: Run, message: str | None, raise_on_failure: bool):
    time = run.times()
    result = recorder.result(time, run.travel(time))
    if message is None:
        return result
    result = result.truncated(recorder.k, message)
    if raise_on_failure:
        raise SimulationError(message, result)
    return result


# --------------------------------------------------------------------------
# The simulation.


def run_inputs(
    terrain: Terrain | Heightfield,
    vehicle: Vehicle | None,
    ground: Ground | None,
    run: Run | None,
) -> tuple[Vehicle, Ground, Run, Heightfield]:
    """The defaults of a run filled in, and the heightfield it drives on.

    Shared by :func:`simulate` and :func:`terramech.ode.simulate_ode`: a
    terrain is sampled with :func:`run_heightfield` for the ground's tire.
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    ground = SoilGround() if ground is None else ground
    run = Run() if run is None else run
    hf = (
        terrain
        if isinstance(terrain, Heightfield)
        else run_heightfield(terrain, vehicle, run, radius=float(ground.tire.radius))
    )
    return vehicle, ground, run, hf


def wheel_terrain_heights(hf: Heightfield, vehicle: Vehicle, run: Run) -> np.ndarray:
    """h_i under each wheel at every recorded time [m], (n_steps + 1, 4).

    Raises:
        ValueError: if a wheel leaves the heightfield during the run.
    """
    return _terrain_at(hf, vehicle, run, run.times())


def _terrain_at(hf: Heightfield, vehicle: Vehicle, run: Run, times) -> np.ndarray:
    """h_i under each wheel at times [s], (T, 4)."""
    x = run.travel(times)[:, None] + vehicle.corner_x()
    y = np.broadcast_to(vehicle.corner_y(), x.shape)
    try:
        return hf.height(x, y)
    except ValueError as error:
        raise ValueError(
            f"the run leaves the heightfield: {error} Use run_heightfield(terrain, "
            "vehicle, run) to build one that covers it."
        ) from None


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
    """Drive the MuJoCo car over a terrain (MODEL.md section 4b).

    The car starts at rest on the ground (every tire carrying its static
    load ``F0_i + m1 g`` at the sinkage that load gives), then moves forward
    at the run's speed.

    Args:
        terrain: a terrain (sampled with :func:`run_heightfield` at 0.05 m)
            or a :class:`Heightfield` covering the run.
        vehicle: the vehicle (default :class:`Vehicle`); numbers only.
        ground: :class:`SoilGround` (default) or :class:`RigidGround`.
        run: speed, duration, start and time step (default :class:`Run`).
        model: a model from :func:`load_model` to reuse; it must have been
            compiled for this vehicle (its heightfield is only drawn).
        initial_state: start here instead of at rest: ``z2, theta, phi,
            Z_1..Z_4`` and their rates (14,), as in :mod:`terramech.ode`.
        raise_on_failure: raise :class:`SimulationError` (carrying the partial
            result) when a state turns non-finite or a root find fails;
            False returns the partial result with ``complete`` False.

    Returns:
        The time series, sampled every step (T = n_steps + 1).

    Raises:
        SimulationError: see ``raise_on_failure``.
        ValueError: if the run leaves the heightfield.
    """
    vehicle, ground, run, hf = run_inputs(terrain, vehicle, ground, run)
    radius = float(ground.tire.radius)
    heights = wheel_terrain_heights(hf, vehicle, run)
    if model is None:
        model = load_model(vehicle, hf)
    model.opt.timestep = run.timestep
    data = mujoco.MjData(model)
    names = _Names.of(model)

    if initial_state is None:
        gap0, warm = ground.rest_gap(
            vehicle.static_tire_loads(), float(vehicle.tire_stiffness)
        )
        _set_rest(model, data, names, vehicle, heights[0] + radius - gap0)
        warm = warm[None]
    else:
        _place(model, data, names, vehicle, initial_state)
        warm = None

    recorder = _Recorder(run.n_steps + 1)
    hook = _Hook(ground, vehicle, names, data, recorder, warm)
    if run.integrator == "euler":
        message = _run_euler(model, data, hook, heights, run.n_steps)
    else:
        message = _run_rk4(model, data, hook, hf, vehicle, run)
    if message is None:
        message = _warnings(data)
    return _finish(recorder, run, message, raise_on_failure)


class _Hook:
    """The coupling of one MuJoCo car: state in, forces out, samples kept."""

    def __init__(self, ground, vehicle, names, data, recorder, warm):
        self.names, self.recorder = names, recorder
        self.wheels = _Wheels(ground, vehicle, warm)
        self.xfrc, self.qfrc = data.xfrc_applied, data.qfrc_applied
        # Views of the data's arrays, as one copy of a batch: (1, ...).
        self.xipos, self.qvel = data.xipos[None], data.qvel[None]
        self.xfrc1, self.qpos = data.xfrc_applied[None], data.qpos

    def __call__(self, data, h: np.ndarray, record: bool) -> str | None:
        """Apply the forces for terrain heights h (4,); a message if it fails."""
        names = self.names
        h = h[None, :]
        answer = self.wheels.couple(self.xipos, self.qvel, h, self.xfrc1, names)
        if answer is None:  # no table, or a state that is not finite
            z = self.xipos[:, names.wheel_bodies, 2]
            rate = self.qvel[:, names.slide_dofs]
            if not np.isfinite(z.sum() + rate.sum()):  # the solve refuses such gaps
                return (
                    f"at t = {data.time:.6g} s the state is not finite. Check the "
                    "time step and the vehicle parameters."
                )
            answer = (z, *self.wheels.solve(h, z, rate))
            self.xfrc[names.wheel_bodies, 2] = answer[1][0, 0]  # the tire loads
        z, values, codes, converged, slide, sound = answer
        if not sound:
            rate = self.qvel[:, names.slide_dofs]
            message = _failure(self.wheels.coupling(h, z, rate), z, float(data.time))
            if message is not None:
                return message
        if slide is not None:
            self.qfrc[names.slide_dofs] = slide[0]
        if record:
            q = self.qpos
            self.recorder.add(
                q[names.chassis_qpos], z[0], q[names.slide_qpos], h[0], values, codes,
                converged,
            )  # fmt: skip
        return None


def _run_euler(model, data, hook: _Hook, heights: np.ndarray, n_steps: int):
    """Semi-implicit Euler: the coupling between ``mj_step1`` and ``mj_step2``."""
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    for k in range(n_steps + 1):
        mujoco.mj_step1(model, data)
        message = hook(data, heights[k], record=True)
        if message is not None:
            return message
        if k < n_steps:
            mujoco.mj_step2(model, data)
    return None


class _StopError(Exception):
    """Raised in the control callback to end a run."""


def _run_rk4(model, data, hook: _Hook, hf: Heightfield, vehicle: Vehicle, run: Run):
    """MuJoCo's RK4 with the coupling as its control callback, at every stage.

    Stage j of step k runs at ``t_k + c_j dt`` with ``c = 0, 1/2, 1/2, 1``;
    the terrain heights are tabulated on the half steps before the run. The
    first stage of a step sees the step's own state with fresh kinematics:
    that is where the sample is recorded, and a last ``mj_forward`` records
    the final one. The callback is MuJoCo's global ``mjcb_control``: it is
    installed for the run only (the previous one is restored), and no other
    thread may use MuJoCo callbacks meanwhile.
    """
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    half = np.arange(2 * run.n_steps + 1) * (0.5 * run.timestep)
    heights = _terrain_at(hf, vehicle, run, half)
    stage_offset = (0, 1, 1, 2)
    calls = 0
    message = None

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        nonlocal calls, message
        k, j = divmod(calls, 4)
        calls += 1
        message = hook(d, heights[2 * k + stage_offset[j]], record=j == 0)
        if message is not None:
            raise _StopError

    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(control)
    try:
        for _ in range(run.n_steps):
            mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)  # the last sample
    except _StopError:
        pass
    finally:
        mujoco.set_mjcb_control(previous)
    return message


def _warnings(data: mujoco.MjData) -> str | None:
    """A message listing MuJoCo's warnings in a run, or None."""
    if not data.warning.number.any():
        return None
    raised = [
        f"{mujoco.mjtWarning(i).name} x{w.number}"
        for i, w in enumerate(data.warning)
        if w.number > 0
    ]
    if not raised:
        return None
    return (
        f"MuJoCo raised warnings at t <= {data.time:.6g} s: {', '.join(raised)}. "
        "Check the time step and the vehicle parameters."
    )


def place_car(
    model: mujoco.MjModel, data: mujoco.MjData, result: CarResult, index: int
) -> None:
    """Pose the car of a recorded MuJoCo run at one sample, for drawing.

    Sets heave, pitch, roll and the suspension compressions from the result,
    puts the carrier at the travelled distance ``x0 + v t`` so that the car
    stands where its wheels read the terrain, and calls ``mj_fwdPosition``
    (which, unlike ``mj_kinematics``, also places the lights).

    Args:
        model: the model the run used (or one compiled like it).
        data: its data (modified).
        result: a result of :func:`simulate`.
        index: the sample, ``0 <= index < len(result.time)``.
    """
    n = result.time.size
    if not -n <= index < n:
        raise ValueError(
            f"index must be in [0, {n}); got {index}. Give the sample to draw."
        )
    names = _Names.of(model)
    data.qpos[names.chassis_qpos] = [
        result.heave[index],
        result.pitch[index],
        result.roll[index],
    ]
    data.qpos[names.slide_qpos] = result.compression[index]
    data.mocap_pos[names.carrier_mocap] = [result.travel[index], 0.0, 0.0]
    mujoco.mj_fwdPosition(model, data)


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
    control stage, writes them into ``xfrc_applied`` and ``qfrc_applied``,
    and moves the carrier to ``x0 + v t``. The data is put at rest on the
    ground on entry.

    Limits: ``mjcb_control`` is global (one callback for every model and
    thread in the process), runs Python with the GIL held on every step,
    ``mujoco.batch.Batch`` refuses it, and compiling any model fails while it
    is installed. The previous callback is restored on exit. Use
    :func:`simulate` or :func:`coupling_forces` where you can.

    Args:
        model: a model from :func:`load_model` for this vehicle.
        data: its data (modified).
        terrain: the heightfield the wheels read.
        vehicle: the vehicle (default :class:`Vehicle`).
        ground: the ground (default :class:`SoilGround`).
        run: its speed and start are used (default :class:`Run`).

    Yields:
        Nothing; step the model inside the block.
    """
    vehicle = Vehicle() if vehicle is None else vehicle
    ground = SoilGround() if ground is None else ground
    run = Run() if run is None else run
    names = _Names.of(model)
    xs, ys = vehicle.corner_x(), vehicle.corner_y()
    radius = float(ground.tire.radius)
    h0 = terrain.height(run.start_x + xs, ys)
    gap0, warm0 = ground.rest_gap(
        vehicle.static_tire_loads(), float(vehicle.tire_stiffness)
    )
    data.time = 0.0
    _set_rest(model, data, names, vehicle, h0 + radius - gap0)
    state = {"warm": warm0[None]}

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        x = run.travel(d.time)
        d.mocap_pos[names.carrier_mocap, 0] = x
        h = terrain.height(x + xs, ys)[None, :]
        z = d.xipos[names.wheel_bodies, 2][None, :]
        rate = d.qvel[names.slide_dofs][None, :]
        coupling = coupling_forces(ground, vehicle, h, z, rate, state["warm"])
        state["warm"] = coupling.state
        d.xfrc_applied[names.wheel_bodies, 2] = coupling.wheel_force[0]
        d.qfrc_applied[names.slide_dofs] = coupling.slide_force[0]

    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(control)
    try:
        yield
    finally:
        mujoco.set_mjcb_control(previous)
