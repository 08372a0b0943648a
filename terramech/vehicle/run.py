"""How a car is driven: a prescribed speed, a start, a length and a time step.

The car moves forward at a prescribed speed v without a degree of freedom
for it (docs/model.md §2): wheel i reads the terrain at
``x = x0 + v t + x_i, y = y_i``, so the terrain heights under the wheels are
known before the run (:func:`terrain_at`). Pure: numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError
from terramech.fields import check_params, choice, param
from terramech.vehicle.params import Vehicle
from terramech.vehicle.terrain import (
    DEFAULT_RESOLUTION,
    Heightfield,
    Terrain,
    grid_axes,
    heightfield,
)
from terramech.wheel.ground import Ground, SoilGround

__all__ = [
    "DRIVES",
    "INTEGRATORS",
    "MAX_DURATION",
    "MAX_STEPS",
    "RK4_HALF_STEPS",
    "Run",
    "check_drive",
    "prescribed_kinematics",
    "run_grid",
    "run_heightfield",
    "run_inputs",
    "terrain_at",
    "wheel_terrain_heights",
]

#: MuJoCo integrators a :class:`Run` can use.
INTEGRATORS = ("euler", "rk4")
#: RK4's stage j of step k runs at half step ``2 k + RK4_HALF_STEPS[j]``
#: (``t_k + c_j dt`` with c = 0, 1/2, 1/2, 1).
RK4_HALF_STEPS = (0, 1, 1, 2)

#: How the car is driven (docs/model.md §17): pushed along at the run's
#: speed and the tire's slip (the paper's car), by a torque on every wheel,
#: or by a wheel-speed servo; in the last two the speed and slips emerge.
DRIVES = ("prescribed", "torque", "speed")

#: Longest run accepted [s].
MAX_DURATION = 3600.0

#: Most MuJoCo steps a run may take, ``duration / timestep``. A run keeps
#: the terrain heights of every step and a single run records every step,
#: about 0.5 kB per step: 10^7 steps are some 5 GB and, at about 15 us a
#: step, minutes of stepping (3600 s at 1 ms are 3.6 10^6 steps). Beyond it
#: a run is refused before anything is allocated.
MAX_STEPS = 10_000_000

_FIX = "docs/model.md §8: 10 or 20 m/s, 5 s, 1 ms."
_LOCK_STEP = "all nodes step in lock step, with one {}"


@dataclass(frozen=True)
class Run:
    """How the car is driven: its speed or drive, start, length and step.

    Attributes:
        speed: forward speed v [m/s], >= 0. Default 10. With a free drive
            (``drive`` not ``"prescribed"``) the initial speed.
        duration: simulated time [s], in (0, 3600]. Default 5 (docs/model.md
            §8).
        start_x: x0, the centre of mass's x at t = 0 [m]. Default 0.
        timestep: MuJoCo time step [s], in (0, 0.01] and at least
            ``duration / MAX_STEPS`` (at most :data:`MAX_STEPS` steps).
            Default 1 ms.
        integrator: MuJoCo's integrator, ``"euler"`` (default: semi-implicit
            Euler, the coupling once per step between ``mj_step1`` and
            ``mj_step2``; first order) or ``"rk4"`` (MuJoCo's 4th-order
            Runge-Kutta, the coupling at each of its four stages through
            MuJoCo's control callback). ``"rk4"`` runs one model at a time:
            lock-step copies (studies) need ``"euler"``. The README's
            Performance section gives the accuracy of each.
        drive: ``"prescribed"`` (default: the car is pushed along at
            ``speed`` with the tire's slip, the paper's car, no DOF for it),
            ``"torque"`` (every wheel driven by ``drive_torque``) or
            ``"speed"`` (a wheel-speed servo to ``rim_speed``): the car of
            ``mjcf/car_drive.xml``, whose speed and slips emerge
            (docs/model.md §17).
        drive_torque: with ``drive = "torque"``, the torque on each wheel
            [N m]: one number for all, or four (FL, FR, RL, RR). Default 0
            (towed: the wheels roll free).
        rim_speed: with ``drive = "speed"``, the servo's target ``omega R``
            [m/s]. Default 0 (a servo holding the wheels still: braking).
    """

    speed: float = param(10.0, "m/s", low=0.0, scalar=True, fix=_FIX)
    duration: float = param(
        5.0, "s", low=0.0, high=MAX_DURATION, low_open=True, scalar=True,
        uncertain=False, fixed=_LOCK_STEP.format("duration"),
        fix="Split longer studies into several runs.",
    )  # fmt: skip
    start_x: float = param(0.0, "m", scalar=True, fix=_FIX)
    timestep: float = param(
        1.0e-3, "s", low=0.0, high=0.01, low_open=True, scalar=True,
        uncertain=False, fixed=_LOCK_STEP.format("time step"), fix=_FIX,
    )  # fmt: skip
    integrator: str = choice(
        "euler", INTEGRATORS,
        fix="'euler' (1 ms) is the default and what studies use; 'rk4' is 4th "
        "order (one run at a time, 5 ms steps).",
    )  # fmt: skip
    drive: str = choice(
        "prescribed", DRIVES,
        fix="'prescribed' pushes the car at run.speed and tire.slip (the paper's "
        "car); 'torque' drives every wheel with run.drive_torque; 'speed' servos "
        "the wheels to run.rim_speed.",
    )  # fmt: skip
    drive_torque: float | tuple[float, ...] = param(
        0.0, "N m", low=-1.0e5, high=1.0e5,
        fix="Give the wheel torque in N m: one number for every wheel, or four "
        "(FL, FR, RL, RR); positive drives forwards.",
    )  # fmt: skip
    rim_speed: float = param(
        0.0, "m/s", low=-100.0, high=100.0, scalar=True,
        fix="Give the wheel-speed servo's target rim speed omega R in m/s.",
    )  # fmt: skip

    def __post_init__(self) -> None:
        check_params(self, "run")
        torque = np.asarray(self.drive_torque, dtype=float)
        if torque.ndim > 1 or (torque.ndim == 1 and torque.size != 4):
            raise InputError(
                "run.drive_torque",
                f"must be one number or four (FL, FR, RL, RR); got {torque.size} "
                f"values of shape {torque.shape}.",
            )
        object.__setattr__(
            self,
            "drive_torque",
            float(torque) if torque.ndim == 0 else tuple(float(t) for t in torque),
        )
        if self.drive != "torque" and np.any(torque != 0.0):
            raise InputError(
                "run.drive_torque",
                f"applies only to run.drive = 'torque'; got run.drive = "
                f"{self.drive!r}. Set run.drive = 'torque', or drop run.drive_torque.",
            )
        if self.drive != "speed" and self.rim_speed != 0.0:
            raise InputError(
                "run.rim_speed",
                f"applies only to run.drive = 'speed'; got run.drive = {self.drive!r}. "
                "Set run.drive = 'speed', or drop run.rim_speed.",
            )
        steps = self.duration / self.timestep  # a float: inf for a tiny step
        if steps > MAX_STEPS + 0.5:  # round(steps) > MAX_STEPS
            raise InputError(
                "run.timestep",
                f"must be >= run.duration / {MAX_STEPS:,} = "
                f"{self.duration / MAX_STEPS:.3g} s (a run takes at most "
                f"{MAX_STEPS:,} steps); got {self.timestep:.6g} s with run.duration "
                f"= {self.duration:.6g} s, {steps:.3g} steps. Use a longer "
                "run.timestep (default 0.001 s) or a shorter run.duration.",
            )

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

    def reach(self) -> float:
        """How far the car may travel in the run [m] (the terrain must cover it).

        Prescribed: ``v T``. Driven by speed: at the faster of the initial
        speed and the target rim speed, plus a quarter. Driven by torque, with
        no speed it must settle to (Bekker/Janosi forces depend on the slip,
        not the speed): as if the car held 1.25 times its initial speed plus
        5 m/s, and at least 50 m; a car that drives off the end of its
        terrain stops there (its mobility says it got through).
        """
        T = self.duration
        if self.drive == "prescribed":
            return self.speed * T
        if self.drive == "speed":
            return 1.25 * max(self.speed, abs(self.rim_speed)) * T + 5.0
        return max(50.0, (1.25 * self.speed + 5.0) * T)


def check_drive(ground: Ground, run: Run) -> None:
    """Refuse what the car that drives itself does not model, naming the input."""
    if run.drive == "prescribed":
        return
    if not isinstance(ground, SoilGround):
        raise InputError(
            "soil.name",
            f"must be a deformable soil with run.drive = {run.drive!r}: hard ground "
            "('rigid') has no traction model. Choose a soil, or drive = "
            "'prescribed'.",
        )
    if ground.ruts:
        raise InputError(
            "soil.ruts",
            f"= true is not modelled with run.drive = {run.drive!r} (ruts follow a "
            "prescribed speed). Drop soil.ruts, or drive = 'prescribed'.",
        )
    if run.integrator != "euler":
        raise InputError(
            "run.integrator",
            f"= {run.integrator!r} is not available with run.drive = {run.drive!r}: "
            "the car that drives itself steps with semi-implicit Euler between "
            "mj_step1 and mj_step2 (its wheel-speed servo is stiff, and implicit "
            "only there). Use integrator = 'euler'; the plugin itself runs under "
            "RK4 (SoilContact.installed).",
        )


def prescribed_kinematics(
    speed: ArrayLike, slip: ArrayLike, radius: ArrayLike, n_samples: int
) -> dict[str, np.ndarray]:
    """The speed, slips and spin rates of prescribed runs, as recorded.

    Args:
        speed: v [m/s], a number or (n,) one per copy.
        slip: the tires' slip i [-], broadcasting against (n, 1).
        radius: R [m], broadcasting against (n, 1).
        n_samples: T.

    Returns:
        ``speed`` (n, T), ``slip`` and ``spin_rate`` (n, T, 4): omega =
        ``v / (R (1 - i))``, NaN at i = 1 (spinning in place).
    """
    v = np.atleast_1d(np.asarray(speed, dtype=float)).reshape(-1, 1)
    n = v.shape[0]
    i = np.broadcast_to(np.asarray(slip, dtype=float), (n, 1))
    R = np.broadcast_to(np.asarray(radius, dtype=float), (n, 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = np.where(i < 1.0, v / (R * (1.0 - i)), np.nan)
    return {
        "speed": np.repeat(v, n_samples, axis=1),
        "slip": np.broadcast_to(i[:, None, :], (n, n_samples, 4)).copy(),
        "spin_rate": np.broadcast_to(omega[:, None, :], (n, n_samples, 4)).copy(),
    }


def run_heightfield(
    terrain: Terrain,
    vehicle: Vehicle,
    run: Run,
    *,
    radius: float = 0.5,
    half_width: float = 3.0,
    margin: float = 2.0,
    resolution: float = DEFAULT_RESOLUTION,
    grade: float = 0.0,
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
        grade: rise over run along +x [-] the terrain is tilted by.

    Returns:
        The heightfield.
    """
    x_range, y_range = _extent(vehicle, run, radius, half_width, margin)
    return heightfield(
        terrain, x_range=x_range, y_range=y_range, resolution=resolution, grade=grade
    )


def run_grid(
    vehicle: Vehicle,
    run: Run,
    *,
    radius: float = 0.5,
    half_width: float = 3.0,
    margin: float = 2.0,
    resolution: float = DEFAULT_RESOLUTION,
) -> tuple[np.ndarray, np.ndarray]:
    """The x and y coordinates [m] of :func:`run_heightfield`'s grid, sampling nothing.

    What a terrain is sampled on, known before it is (a scenario checks its
    random field's terms on it); the arguments are :func:`run_heightfield`'s.

    Returns:
        x (ncol,) and y (nrow,) [m].
    """
    x_range, y_range = _extent(vehicle, run, radius, half_width, margin)
    return grid_axes(x_range, y_range, resolution)


def _extent(vehicle: Vehicle, run: Run, radius, half_width, margin):
    a, b = (
        float(np.max(vehicle.cg_to_front_axle)),
        float(np.max(vehicle.cg_to_rear_axle)),
    )
    half_track = float(np.max(vehicle.track_width)) / 2.0
    x_min = run.start_x - b - radius - margin
    x_max = run.start_x + run.reach() + a + radius + margin
    half = max(half_width, half_track + radius + margin)
    return (x_min, x_max), (-half, half)


def run_inputs(
    terrain: Terrain | Heightfield,
    vehicle: Vehicle | None,
    ground: Ground | None,
    run: Run | None,
) -> tuple[Vehicle, Ground, Run, Heightfield]:
    """The defaults of a run filled in, and the heightfield it drives on.

    Shared by :func:`terramech.vehicle.simulate.simulate` and
    :func:`terramech.vehicle.ode.simulate_ode`: a terrain is sampled with
    :func:`run_heightfield` for the ground's tire.

    Args:
        terrain: a terrain, or a heightfield covering the run.
        vehicle: the vehicle, or None for :class:`Vehicle`.
        ground: a :class:`~terramech.wheel.ground.SoilGround` or
            :class:`~terramech.wheel.ground.RigidGround`, or None for the
            default soil.
        run: the run, or None for :class:`Run`.

    Returns:
        ``(vehicle, ground, run, heightfield)``.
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


def terrain_at(hf: Heightfield, vehicle: Vehicle, run: Run, times) -> np.ndarray:
    """h_i under each wheel at times [s], (T, 4): at ``x0 + v t + x_i, y_i``.

    Raises:
        terramech.errors.InputError: if a wheel leaves the heightfield.
    """
    x = run.travel(times)[:, None] + vehicle.corner_x()
    y = np.broadcast_to(vehicle.corner_y(), x.shape)
    try:
        return hf.height(x, y)
    except InputError as error:
        raise InputError(
            "run",
            f"leaves the heightfield: {error} Use run_heightfield(terrain, vehicle, "
            "run) to build one that covers it.",
            label="the run",
        ) from None


def wheel_terrain_heights(hf: Heightfield, vehicle: Vehicle, run: Run) -> np.ndarray:
    """h_i under each wheel at every recorded time [m], (n_steps + 1, 4).

    Raises:
        terramech.errors.InputError: if a wheel leaves the heightfield.
    """
    return terrain_at(hf, vehicle, run, run.times())
