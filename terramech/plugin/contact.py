"""Wheel-soil contact for any wheeled MuJoCo model (docs/model.md §17).

:class:`SoilContact` attaches the soil to the wheels of a compiled
``MjModel``, named by body (and by spin joint where the wheel has one).
Each step, for n copies of the model at once (one ``MjData``, or the copies
of a ``mujoco.batch.Batch``), it

1. reads each wheel's centre (``xipos``), its axle (the spin joint's
   ``xaxis``, else the body's y axis), its angular velocity and the
   velocity of its centre (``cvel`` about ``subtree_com``);
2. forms the ground frame (the grade's normal n, the forward direction
   ``a x n``), the spin rate, the rim and ground speeds and the signed slip
   (:mod:`terramech.plugin.kinematics`), and the gap under the wheel centre
   to the terrain (its height plus the grade);
3. solves the tire and the soil together at that gap and slip for every
   wheel of every copy in one call (docs/model.md §4b): the response
   tabulated over gap and slip (:class:`~terramech.wheel.slip_table.SlipTable`)
   where the wheels share one tire and soil, else
   :func:`terramech.wheel.solve.solve_gap`, warm-started from the last step;
4. writes into ``xfrc_applied`` at each wheel body's centre of mass the
   tire load W along n plus the drawbar pull ``Fd = F - Rc`` along the
   forward direction, and the soil's torque ``-T`` about the axle: the
   resultant of the contact stresses at the wheel centre (pressure is
   radial, so only the shear has a moment about the axle).

A wheel with a spin joint gets its slip from its motion; one without gets
its tire's ``slip`` (prescribed) and no torque. A motor, a brake or a
servo on the spin joint is the model's own (an actuator); in a steady state
its torque equals the soil's T.

Single ``MjData``: call :meth:`SoilContact.apply` between ``mj_step1`` and
``mj_step2`` (Euler), or install the contact as MuJoCo's control callback
for the block of a ``with`` (:meth:`SoilContact.installed`), which works
with every integrator, RK4 included (the contact at each stage). Lock-step
copies: :meth:`SoilContact.step` on a batch's bound arrays
(:func:`batch_arrays`) between ``Batch.step(stage=mjSTAGE_VEL)`` calls.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from terramech import callbacks
from terramech.errors import InputError, check_choice, check_range
from terramech.fields import params, stack_params
from terramech.plugin import _contact_kernel
from terramech.plugin.kinematics import (
    DEFAULT_SPEED_FLOOR,
    forward_axis,
    point_velocity,
    signed_slip,
    speed_weight,
)
from terramech.plugin.terrain import CopiesTerrain
from terramech.vehicle.terrain import check_grade
from terramech.wheel.slip_table import SlipTable
from terramech.wheel.soil import Soil
from terramech.wheel.solve import DEFAULT_RTOL, check_gap, solve_gap
from terramech.wheel.state import Mode, Status, WheelState, empty_state, unpack_state
from terramech.wheel.tire import Tire

__all__ = [
    "ARRAYS",
    "WHEEL_KINEMATICS",
    "ContactStep",
    "SoilContact",
    "Wheel",
    "batch_arrays",
    "data_arrays",
]

#: The ``MjData`` arrays a step reads and writes, by name.
ARRAYS = (
    "xipos", "xmat", "xaxis", "xanchor", "cvel", "subtree_com", "xfrc_applied",
)  # fmt: skip

#: The rows of :attr:`ContactStep.wheel_kinematics`, by the step's names.
WHEEL_KINEMATICS = ("slip", "spin_rate", "terrain_height")


@dataclass(frozen=True)
class Wheel:
    """One wheel of a model: its body, its spin joint and its tire.

    Attributes:
        body: the wheel body's name. Its centre of mass is the wheel centre.
        spin_joint: the hinge the wheel spins on (its axis is the axle,
            pointing to the wheel's left), or None for a wheel without one:
            its slip is then ``tire.slip`` and no torque is applied.
        tire: radius R, width b, p_agp and rebound (and the prescribed slip
            of a wheel without a spin joint).
        tire_stiffness: k1, the tire's radial stiffness [N/m], > 0.
    """

    body: str
    spin_joint: str | None = None
    tire: Tire = field(default_factory=Tire)
    tire_stiffness: float = 250.0e3

    def __post_init__(self) -> None:
        if not isinstance(self.body, str) or not self.body:
            raise InputError("wheel.body", f"must be a body's name; got {self.body!r}.")
        k1 = check_range(
            "wheel.tire_stiffness", self.tire_stiffness, 0.0, low_open=True,
            unit="N/m", fix="Give the radial tire stiffness k1 in N/m.",
        )  # fmt: skip
        object.__setattr__(self, "tire_stiffness", float(k1))


class ContactStep:
    """One step of the contact for n copies of W wheels.

    Attributes:
        state: the wheel states, fields (n, W): load W, sinkage, tractive
            force F, drawbar pull Fd, torque T, resistance, mode ... as the
            wheel model gives them in the wheel's own frame (forwards, the
            mirror of a wheel going backwards).
        slip: the signed slip i solved with [-], (n, W).
        direction: +1 going forwards, -1 backwards, (n, W).
        weight: the standstill fade of the longitudinal force [-], (n, W).
        spin_rate: omega [rad/s], (n, W) (0 for wheels without a spin joint).
        ground_speed: v [m/s], (n, W).
        gap: [m], (n, W).
        terrain_height: h [m] under the wheel centres, grade included, (n, W).
        centre: the wheel centres [m], (n, W, 3).
        longitudinal: the force applied along the forward direction [N],
            ``direction weight Fd``, (n, W).
        wheel_kinematics: slip, spin_rate and terrain_height stacked,
            (3, n, W) (:data:`WHEEL_KINEMATICS`): what a recording keeps of
            them, in one array.
        finite: (n,) whether each copy's state was finite.
        sound: every copy finite and every wheel converged.
        packed: the states packed (:func:`~terramech.wheel.state.pack_state`)
            where the solve gave them so, else None.
    """

    def __init__(self, **values):
        self.__dict__.update(values)

    @functools.cached_property
    def state(self) -> WheelState:
        """The wheel states (unpacked from ``packed`` when first read)."""
        return unpack_state(*self.packed)

    def failed(self) -> np.ndarray:
        """(n,) the copies whose state is not finite or whose wheels failed."""
        bad = ~np.asarray(self.state.converged) | ~np.isfinite(self.state.load)
        return np.any(bad, axis=-1) | ~self.finite

    def message(self, copy: int, time: float, names: Sequence[str]) -> str | None:
        """Why copy ``copy`` failed at ``time`` [s], or None if it did not."""
        if not self.finite[copy]:
            return (
                f"at t = {time:.6g} s the wheels' positions or velocities are not "
                "finite. Check the time step and the model."
            )
        s = self.state[copy]
        bad = ~np.asarray(s.converged) | ~np.isfinite(s.load)
        if not bad.any():
            return None
        k = int(np.flatnonzero(bad)[0])
        return (
            f"wheel {names[k]!r} at t = {time:.6g} s did not converge (gap = "
            f"{self.gap[copy, k]:.6g} m, slip = {self.slip[copy, k]:.4g}, W = "
            f"{float(s.load[k]):.6g} N, sinkage = {float(s.sinkage[k]):.6g} m, mode "
            f"{Mode(int(s.mode[k])).name}, status {Status(int(s.status[k])).name}). "
            "The wheel may be sinking past its radius: check the load, the soil "
            "and the tire."
        )


class _PlanarStep(ContactStep):
    """A fused step's :class:`ContactStep`, its (n, W) outputs rows of one array.

    Each output is made a view of its row only when read: a step is made
    every time step, and most of its outputs are never read.
    """

    def __init__(self, planar, flags2, centre, packed):
        self.planar, self.flags2, self.centre, self.packed = (
            planar, flags2, centre, packed,
        )  # fmt: skip

    slip = property(lambda self: self.planar[0])
    spin_rate = property(lambda self: self.planar[1])
    terrain_height = property(lambda self: self.planar[2])
    ground_speed = property(lambda self: self.planar[3])
    direction = property(lambda self: self.planar[4])
    weight = property(lambda self: self.planar[5])
    gap = property(lambda self: self.planar[6])
    longitudinal = property(lambda self: self.planar[7])
    finite = property(lambda self: self.flags2[0])
    wheel_kinematics = property(lambda self: self.planar[:3])


def data_arrays(data: mujoco.MjData) -> dict[str, np.ndarray]:
    """One ``MjData``'s arrays of :data:`ARRAYS` as (1, ...) views."""
    return {name: getattr(data, name)[None] for name in ARRAYS}


def batch_arrays(batch) -> dict[str, np.ndarray]:
    """A ``mujoco.batch.Batch``'s arrays of :data:`ARRAYS`, bound (n, ...)."""
    return {name: batch.bind(name) for name in ARRAYS}


class _Installed:
    """The one contact installed as MuJoCo's (process-global) control callback."""

    lock = threading.Lock()
    owner: SoilContact | None = None


class SoilContact:
    """Bekker/Janosi soil under the wheels of a MuJoCo model (docs/model.md §17).

    Args:
        model: the compiled ``mujoco.MjModel``.
        wheels: the wheels (:class:`Wheel`), W of them.
        terrain: anything with ``height(x, y) -> h`` [m] (a terrain of
            :mod:`terramech.vehicle.terrain` or the
            :class:`~terramech.vehicle.terrain.Heightfield` the model draws);
            default: level ground at z = 0.
        soil: one :class:`~terramech.wheel.soil.Soil` for every wheel, or a
            sequence: one per wheel, or (with ``regions``) one per region.
        regions: where each soil lies: a function of the wheel centres'
            ``(x, y)`` [m] (arrays (n, W)) giving the index of the soil in
            ``soil`` under each; None: ``soil`` is one per wheel (or one).
        grade: the ground's rise over run along +x [-], in [-1, 1]: the
            terrain is tilted by it (heights ``h(x, y) + grade x``) and the
            soil's frame with it: the load acts along the grade's normal,
            the drawbar pull along the grade.
        speed_floor: v0 [m/s], > 0: the slip's denominator is at least v0,
            and the longitudinal force and torque fade in linearly below it
            (:mod:`terramech.plugin.kinematics`). Default 1 m/s.
        rtol: the wheel root finds' relative load tolerance.
        graded_terrain: the terrain's heights already hold the grade (a
            heightfield sampled with it, as a scenario's is): the grade then
            only sets the soil's frame.
        tire: a tire for every wheel instead of the wheels' own, its fields
            broadcasting against (n, W): lock-step copies with a tire each
            give fields (n, 1).
        tire_stiffness: k1 [N/m] likewise, instead of the wheels' own.
        method: ``"table"`` (default): where every wheel of every copy has
            one tire, soil and k1, the response tabulated over gap and slip
            (:class:`~terramech.wheel.slip_table.SlipTable`, built on the
            first step, about 0.7 s; within 1e-4 of the direct solve, the
            direct solve itself where the table cannot be trusted), else
            the direct solve; ``"direct"``: root finds every step (the
            reference).
        compiled: the kinematics and the forces in compiled loops
            (:mod:`terramech.plugin._contact_kernel`, numba); None (default)
            where numba is installed and not switched off
            (``TERRAMECH_NUMBA=0``). Both give the same numbers (to 1e-12).

    Attributes:
        names: the wheels' body names.
        bodies: (W,) their body ids.
        spin_joints: (W,) their spin joints' ids (-1: none).
        spin_dofs: (W,) their spin joints' DOFs (-1: none).
        radius: R [m], (W,) (or the ``tire`` given's shape).
        normal: the ground's unit normal (3,).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        wheels: Sequence[Wheel],
        *,
        terrain=None,
        soil: Soil | Sequence[Soil] | None = None,
        regions: Callable[[np.ndarray, np.ndarray], ArrayLike] | None = None,
        grade: float = 0.0,
        speed_floor: float = DEFAULT_SPEED_FLOOR,
        rtol: float = DEFAULT_RTOL,
        graded_terrain: bool = False,
        tire: Tire | None = None,
        tire_stiffness: ArrayLike | None = None,
        method: str = "table",
        compiled: bool | None = None,
    ):
        wheels = tuple(wheels)
        if not wheels or not all(isinstance(w, Wheel) for w in wheels):
            raise InputError(
                "wheels",
                "must be a non-empty sequence of terramech.plugin.Wheel; got "
                f"{wheels!r}. Name each wheel's body (and spin joint).",
            )
        self.model, self.wheels = model, wheels
        self.names = tuple(w.body for w in wheels)
        self.bodies = np.array([_body(model, w.body, k) for k, w in enumerate(wheels)])
        joints = [_spin_joint(model, w, k) for k, w in enumerate(wheels)]
        self.spin_joints = np.array(joints, dtype=np.intp)
        self.spin_dofs = np.array(
            [int(model.jnt_dofadr[j]) if j >= 0 else -1 for j in joints], dtype=np.intp
        )
        self._spins = self.spin_joints >= 0
        self.roots = np.asarray(model.body_rootid[self.bodies], dtype=np.intp)
        if tire is None:
            tire = stack_params([w.tire for w in wheels], Tire, ())
        self.tire = tire
        radius = np.asarray(tire.radius, float)
        self.radius = radius if radius.ndim else np.full(len(wheels), float(radius))
        if tire_stiffness is None:
            tire_stiffness = [w.tire_stiffness for w in wheels]
        self.tire_stiffness = np.asarray(tire_stiffness, dtype=float)
        self.terrain = terrain
        self.grade = check_grade(grade, "grade")
        self.graded_terrain = bool(graded_terrain)
        cos = 1.0 / math.sqrt(1.0 + self.grade**2)
        self._cos = cos
        self.normal = np.array([-self.grade * cos, 0.0, cos])
        if self.grade == 0.0:
            self.normal = np.array([0.0, 0.0, 1.0])
        floor = check_range(
            "speed_floor", speed_floor, 0.0, low_open=True, unit="m/s",
            fix="Give the speed below which the slip is regularised (1 m/s).",
        )  # fmt: skip
        self.speed_floor = float(floor)
        self.rtol = rtol
        self._soil, self._regions = _soils(soil, regions, len(wheels))
        self._warm: WheelState | None = None
        self._packed = None
        check_choice("method", method, ("table", "direct"),
                     fix="'table' is fast, 'direct' is the reference.")  # fmt: skip
        self.method = method
        if compiled is None:
            compiled = _contact_kernel.AVAILABLE
        elif compiled and _contact_kernel.frames is None:
            raise InputError(
                "compiled",
                "= True needs numba; got no such module. Install the extra: pip "
                "install 'terramech[fast]', or leave compiled at None.",
            )
        self._compiled = bool(compiled)
        self._scratch = None  # the compiled loops' per-size arrays
        self._fixed = None  # the fused step's per-size and fixed arguments
        self._table = None if method == "direct" else _uniform(
            self.tire, self._soil, self._regions, self.tire_stiffness
        )  # fmt: skip
        # The whole step in one compiled call: one slip table for every
        # wheel, and heightfields (or level ground) under them.
        self._fused = (
            self._compiled
            and self._table is not None
            and _contact_kernel.fused_step is not None
            and (terrain is None or isinstance(terrain, CopiesTerrain))
        )

    # -- the step ----------------------------------------------------------

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The ground's height [m] at (x, y) [m]: the terrain's plus the grade's."""
        h = np.zeros(np.shape(x)) if self.terrain is None else self.terrain.height(x, y)
        if self.grade != 0.0 and not self.graded_terrain:
            h = h + self.grade * x
        return np.asarray(h, dtype=float)

    def soil_at(self, x: np.ndarray, y: np.ndarray) -> Soil:
        """The soil under wheel centres at (x, y) [m], (n, W): fields broadcast."""
        if self._regions is None:
            return self._soil
        index = np.asarray(self._regions(x, y))
        soils = self._soil
        if index.shape != np.shape(x) or not np.issubdtype(index.dtype, np.integer):
            raise InputError(
                "regions",
                f"must return one integer per wheel, shape {np.shape(x)}; got "
                f"{index.dtype} of shape {index.shape}.",
            )
        if index.min() < 0 or index.max() >= len(soils):
            raise InputError(
                "regions",
                f"must return indices in [0, {len(soils) - 1}] into soil; got "
                f"{int(index.min())} to {int(index.max())}.",
            )
        return stack_params([soils[k] for k in index.ravel()], Soil, index.shape)

    def step(
        self,
        arrays: dict[str, np.ndarray],
        active: np.ndarray | None = None,
    ) -> ContactStep:
        """One contact step of n copies: MuJoCo's arrays in, forces written.

        Args:
            arrays: the (n, ...) arrays of :data:`ARRAYS` with fresh
                kinematics and velocities (after ``mj_step1``, or a batch's
                ``step(stage=mjSTAGE_VEL)``): :func:`data_arrays`,
                :func:`batch_arrays`.
            active: (n,) the copies still running, or None for all: the
                others are solved as airborne, and their forces are zero.

        Returns:
            The step; ``arrays["xfrc_applied"]`` holds the wheels' forces.
        """
        if self._fused:
            return self._step_fused(arrays, active)
        if self._compiled:
            return self._step_compiled(arrays, active)
        xipos, cvel = arrays["xipos"], arrays["cvel"]
        centre = xipos[:, self.bodies]
        axle = self._axles(arrays)
        w, vel = point_velocity(
            cvel[:, self.bodies], arrays["subtree_com"][:, self.roots], centre
        )
        forward = forward_axis(axle, self.normal)
        finite = np.all(np.isfinite(centre), axis=(1, 2)) & np.all(
            np.isfinite(w) & np.isfinite(vel) & np.isfinite(forward), axis=(1, 2)
        )
        keep = finite if active is None else finite & active
        x = np.where(keep[:, None], centre[..., 0], 0.0)
        y = np.where(keep[:, None], centre[..., 1], 0.0)
        h = self.height(x, y)
        gap = self._gap(h, centre[..., 2])
        gap = np.where(keep[:, None], gap, -1.0)
        spin = np.where(self._spins, np.einsum("nwi,nwi->nw", w, axle), 0.0)
        v = np.einsum("nwi,nwi->nw", vel, forward)
        spin = np.where(keep[:, None], spin, 0.0)
        v = np.where(keep[:, None], v, 0.0)
        slip, direction = signed_slip(spin * self.radius, v, self.speed_floor)
        weight = speed_weight(spin * self.radius, v, self.speed_floor)
        prescribed = np.broadcast_to(np.asarray(self.tire.slip, float), slip.shape)
        slip = np.where(self._spins, slip, prescribed)
        direction = np.where(self._spins, direction, 1.0)
        weight = np.where(self._spins, weight, 1.0)
        state = self._solve(gap, slip, x, y)
        longitudinal = direction * weight * state.drawbar_pull
        torque = np.where(self._spins, direction * weight * state.torque, 0.0)
        xfrc = arrays["xfrc_applied"]
        force = state.load[..., None] * self.normal + longitudinal[..., None] * forward
        force = np.where(keep[:, None, None], force, 0.0)
        moment = np.where(keep[:, None, None], -torque[..., None] * axle, 0.0)
        xfrc[:, self.bodies, :3] = force
        xfrc[:, self.bodies, 3:] = moment
        return self._result(
            active, state=state, slip=slip, direction=direction, weight=weight,
            spin_rate=spin, ground_speed=v, gap=gap, terrain_height=h,
            centre=centre, longitudinal=longitudinal, finite=finite,
        )  # fmt: skip

    def _result(self, active, **values) -> ContactStep:
        """The :class:`ContactStep` of a step's values, and whether it is sound."""
        finite = values["finite"]
        if "state" in values:
            state = values["state"]
            converged, load = state.converged, state.load
        else:  # packed: (values, codes, converged)
            converged, load = self._packed[2], self._packed[0][0]
        bad = ~np.asarray(converged) | ~np.isfinite(load)
        if "wheel_kinematics" not in values:
            values["wheel_kinematics"] = np.stack(
                [values[name] for name in WHEEL_KINEMATICS]
            )
        if active is not None:
            bad &= np.asarray(active, dtype=bool)[:, None]
        sound = bool(finite.all()) and not bad.any()
        return ContactStep(**values, sound=sound, n=finite.size, packed=self._packed)

    def _warm_state(self, shape) -> WheelState | None:
        """The last step's states (the root finds' warm start), if of ``shape``."""
        warm = self._warm
        if isinstance(warm, tuple):  # packed by the fused step
            warm = unpack_state(*warm)
        return warm if warm is not None and warm.shape == shape else None

    def _solve(self, gap, slip, x, y) -> WheelState:
        """Step 3: the wheels' states at their gaps and slips, warm-started."""
        warm = self._warm_state(gap.shape)
        if self._table is not None:
            packed = self._slip_table().solve_packed(gap, slip, warm)
            state = unpack_state(*packed)
        else:
            packed = None
            state = solve_gap(
                gap, self.tire.with_(slip=slip), self.soil_at(x, y),
                self.tire_stiffness, warm_start=warm, rtol=self.rtol,
            )  # fmt: skip
        self._warm, self._packed = state, packed
        return state

    def _step_compiled(self, arrays, active) -> ContactStep:
        """:meth:`step` with the kinematics and the forces compiled."""
        xipos = arrays["xipos"]
        n, W = xipos.shape[0], len(self.wheels)
        if self._scratch is None or self._scratch[0].shape[0] != n:
            radius = np.ascontiguousarray(np.broadcast_to(self.radius, (n, W)))
            slip0 = np.asarray(self.tire.slip, dtype=float)
            prescribed = np.ascontiguousarray(np.broadcast_to(slip0, (n, W)))
            self._scratch = (radius, prescribed, np.ones(n, dtype=bool))
        radius, prescribed, every = self._scratch
        centre, axle, forward, spin, v, slip, direction, weight, finite = (
            _contact_kernel.outputs(n, W)
        )
        run = every if active is None else np.asarray(active, bool)
        _contact_kernel.frames(
            xipos, arrays["xmat"], arrays["xaxis"], arrays["cvel"],
            arrays["subtree_com"], self.bodies, self.spin_joints, self.roots,
            self.normal, radius, self.speed_floor, prescribed, run, centre, axle,
            forward, spin, v, slip, direction, weight, finite,
        )  # fmt: skip
        keep = finite & run
        x = np.where(keep[:, None], centre[..., 0], 0.0)
        y = np.where(keep[:, None], centre[..., 1], 0.0)
        h = self.height(x, y)
        gap = np.where(keep[:, None], self._gap(h, centre[..., 2]), -1.0)
        state = self._solve(gap, slip, x, y)
        longitudinal = np.empty((n, W))
        _contact_kernel.write_forces(
            arrays["xfrc_applied"], self.bodies, self.spin_joints, self.normal,
            forward, axle, state.load, state.drawbar_pull, state.torque,
            direction, weight, keep, longitudinal,
        )  # fmt: skip
        return self._result(
            active, state=state, slip=slip, direction=direction, weight=weight,
            spin_rate=spin, ground_speed=v, gap=gap, terrain_height=h,
            centre=centre, longitudinal=longitudinal, finite=finite,
        )  # fmt: skip

    def _step_fused(self, arrays, active) -> ContactStep:
        """:meth:`step` in one compiled call; Python solves what the table left."""
        xipos = arrays["xipos"]
        n, W = xipos.shape[0], len(self.wheels)
        table = self._slip_table()
        if self._fixed is None or self._fixed[0] != n:
            radius = np.ascontiguousarray(np.broadcast_to(self.radius, (n, W)))
            slip0 = np.asarray(self.tire.slip, dtype=float)
            prescribed = np.ascontiguousarray(np.broadcast_to(slip0, (n, W)))
            if self.terrain is None:
                grids = (np.zeros(1), *(np.zeros(1, np.int64) for _ in range(3)),
                         np.zeros((1, 4)))  # fmt: skip
                grid_of, off = np.full(n, -1, dtype=np.int64), np.zeros(n, bool)
            else:
                if self.terrain.grid_of.size != n:
                    raise InputError(
                        "terrain",
                        f"holds the heightfields of {self.terrain.grid_of.size} "
                        f"copies; the step has {n}. Give one per copy.",
                    )
                grids, grid_of, off = (
                    self.terrain.grids, self.terrain.grid_of, self.terrain.off
                )  # fmt: skip
            level = self.grade == 0.0
            grade_add = 0.0 if self.graded_terrain else self.grade
            scratch = (np.empty((n, W, 3)), np.empty((n, W, 3)), np.empty((n, W)),
                       np.empty((n, W)), off)  # axle, forward, x, y; off  # fmt: skip
            fixed = (self.bodies, self.spin_joints, self.roots, self.normal, radius,
                     self.speed_floor, prescribed, *grids, grid_of, grade_add,
                     level, self._cos, *table.kernel, *scratch)  # fmt: skip
            self._fixed = (n, np.ones(n, dtype=bool), scratch[0], scratch[1], fixed)
        _, every, axle, forward, fixed = self._fixed
        # Fresh each step: a recording keeps them.
        centre = np.empty((n, W, 3))
        planar = np.empty((8, n, W))
        flags2 = np.empty((2, n), dtype=bool)
        out = np.empty((n, W, _contact_kernel.F))  # point-major
        codes = np.empty((2, n, W), dtype=np.int8)
        flags = np.empty((2, n, W), dtype=bool)
        run = every if active is None else np.asarray(active, bool)
        xfrc = arrays["xfrc_applied"]
        n_left, n_bad, n_nonfinite = _contact_kernel.fused_step(
            xipos, arrays["xmat"], arrays["xaxis"], arrays["cvel"],
            arrays["subtree_com"], xfrc, run, centre, planar, flags2, out, codes,
            flags, *fixed,
        )  # fmt: skip
        values = out.transpose(2, 0, 1)  # (F, n, W)
        if not (n_bad or n_left):  # every wheel answered (or airborne)
            self._packed = self._warm = (values, codes, flags[1])
            step = _PlanarStep(planar, flags2, centre, self._packed)
            step.sound, step.n = n_nonfinite == 0, n
            return step
        slip, spin, h, v, direction, weight, gap, longitudinal = planar
        finite, keep = flags2
        if n_bad:  # never from finite kinematics: name what is wrong
            check_gap(gap)
            check_range("slip", slip, -1.0, 1.0)
        # The last step's states start the root finds (set only after them).
        table.complete(gap, slip, values, codes, flags, self._warm_state(gap.shape))
        _contact_kernel.write_forces(
            xfrc, self.bodies, self.spin_joints, self.normal, forward, axle,
            values[_contact_kernel.LOAD], values[_contact_kernel.PULL],
            values[_contact_kernel.TORQUE], direction, weight, keep, longitudinal,
        )  # fmt: skip
        self._packed = self._warm = (values, codes, flags[1])
        return self._result(
            active, slip=slip, direction=direction, weight=weight, spin_rate=spin,
            ground_speed=v, gap=gap, terrain_height=h, centre=centre,
            longitudinal=longitudinal, finite=finite, wheel_kinematics=planar[:3],
        )  # fmt: skip

    def _slip_table(self):
        """The slip table of the one tire, soil and k1 (built on first use)."""
        if not isinstance(self._table, SlipTable):
            tire, soil, k1 = self._table
            self._table = SlipTable.cached(tire, soil, k1, rtol=self.rtol)
        return self._table

    def apply(self, data: mujoco.MjData) -> ContactStep:
        """:meth:`step` for one ``MjData`` (after ``mj_step1`` or ``mj_forward``).

        Raises:
            terramech.vehicle.result.SimulationError: where a wheel failed
                (its message names the wheel and why).
        """
        step = self.step(data_arrays(data))
        if not step.sound:
            from terramech.vehicle.result import SimulationError

            message = step.message(0, float(data.time), self.names)
            raise SimulationError(message or "the contact failed.", None)
        return step

    def reset(self) -> None:
        """Forget the last step's states (the warm start of the root finds)."""
        self._warm = None

    @contextlib.contextmanager
    def installed(self) -> Iterator[list[ContactStep]]:
        """Run :meth:`apply` as MuJoCo's control callback inside the block.

        Every ``mj_step`` (any integrator: RK4 calls it at each of its four
        stages) and ``mj_forward`` of any model then applies this contact
        to the data it is given. ``mjcb_control`` is one for the whole
        process: one contact can be installed at a time (another is
        refused, with this message), and the previous callback is restored
        on exit, also after an exception, and the wheels' forces in every
        data it touched are cleared (a later ``mj_step`` outside the block
        feels no stale soil force). ``mujoco.batch`` refuses Python
        callbacks: step lock-step copies with :meth:`step`.

        Yields:
            A list holding the last step (``steps[-1]``), replaced each call.

        Raises:
            RuntimeError: if another contact is installed.
        """
        with _Installed.lock:
            if _Installed.owner is not None:
                raise RuntimeError(
                    "another SoilContact is installed as MuJoCo's control "
                    "callback (it is one for the whole process). Leave its "
                    "`with` block first, or step the copies with "
                    "SoilContact.step."
                )
            _Installed.owner = self
        last: list[ContactStep] = []
        touched: dict[int, mujoco.MjData] = {}

        def control(model, data) -> None:
            touched.setdefault(id(data), data)
            last[:] = [self.apply(data)]

        try:
            with callbacks.exclusive(control, "SoilContact.installed"):
                yield last
        finally:
            for data in touched.values():  # no soil force outlives the block
                data.xfrc_applied[self.bodies] = 0.0
            with _Installed.lock:
                _Installed.owner = None

    # -- helpers -----------------------------------------------------------

    def _axles(self, arrays) -> np.ndarray:
        """(n, W, 3) the wheels' unit spin axes in the world."""
        n = arrays["xipos"].shape[0]
        body_y = arrays["xmat"][:, self.bodies].reshape(n, -1, 3, 3)[..., :, 1]
        if not self._spins.any():
            return body_y
        joint = arrays["xaxis"][:, np.where(self._spins, self.spin_joints, 0)]
        return np.where(self._spins[None, :, None], joint, body_y)

    def _gap(self, h: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The overlap ``R - d`` of each tire with the ground [m].

        d is the wheel centre's distance from the ground plane through the
        point below it: ``(z - h) cos(alpha)`` on a grade alpha; level
        ground gives the car's ``h - (Z - R)`` (docs/model.md §4b) bit for
        bit.
        """
        if self.grade == 0.0:
            return h - (z - self.radius)
        return self.radius - (z - h) * self._cos

    def empty_state(self, n: int) -> WheelState:
        """Airborne states of n copies' wheels, fields (n, W)."""
        return unpack_state(*empty_state((n, len(self.wheels))))


def _body(model, name: str, k: int) -> int:
    """The id of the body named ``name`` (wheel k), or a clear refusal."""
    try:
        return int(model.body(name).id)
    except KeyError:
        known = [model.body(b).name for b in range(1, model.nbody)]
        raise InputError(
            f"wheels[{k}].body",
            f"names no body of the model; got {name!r}. The model's bodies: "
            f"{', '.join(repr(b) for b in known[:20])}"
            f"{' ...' if len(known) > 20 else ''}.",
        ) from None


def _spin_joint(model, wheel: Wheel, k: int) -> int:
    """The id of a wheel's spin hinge (-1 for none), checked."""
    if wheel.spin_joint is None:
        return -1
    try:
        joint = model.joint(wheel.spin_joint)
    except KeyError:
        raise InputError(
            f"wheels[{k}].spin_joint",
            f"names no joint of the model; got {wheel.spin_joint!r}. Name the "
            "wheel's spin hinge, or None for a wheel without one.",
        ) from None
    if int(model.jnt_type[joint.id]) != mujoco.mjtJoint.mjJNT_HINGE:
        raise InputError(
            f"wheels[{k}].spin_joint",
            f"must be a hinge; {wheel.spin_joint!r} is a "
            f"{mujoco.mjtJoint(int(model.jnt_type[joint.id])).name}.",
        )
    if int(model.jnt_bodyid[joint.id]) != int(model.body(wheel.body).id):
        raise InputError(
            f"wheels[{k}].spin_joint",
            f"must be a joint of the wheel body {wheel.body!r}; {wheel.spin_joint!r} "
            f"moves body {model.body(int(model.jnt_bodyid[joint.id])).name!r}.",
        )
    return int(joint.id)


def _uniform(tire: Tire, soil, regions, k1: np.ndarray):
    """(tire, soil, k1) as numbers if every wheel and copy shares them, else None."""
    if regions is not None:
        return None

    def one(obj, cls):
        values = {}
        for name in params(cls):
            v = np.asarray(getattr(obj, name), dtype=float)
            if v.size == 0 or np.any(v != v.flat[0]):
                return None
            values[name] = float(v.flat[0])
        return values

    t, so = one(tire, Tire), one(soil, Soil)
    k = np.asarray(k1, dtype=float)
    if t is None or so is None or np.any(k != k.flat[0]):
        return None
    return Tire(**t), Soil(name=soil.name, **so), float(k.flat[0])


def _soils(soil, regions, n_wheels: int):
    """The soil (fields (W,) or scalars) or the region soils, checked."""
    if soil is None:
        soil = Soil.michigan_sandy_loam(15.0)
    if isinstance(soil, Soil):
        if regions is not None:
            raise InputError(
                "soil", "must be a sequence of soils when regions are given."
            )
        return soil, None
    soils = tuple(soil)
    if not soils or not all(isinstance(s, Soil) for s in soils):
        raise InputError(
            "soil", f"must be a Soil or a sequence of Soils; got {soil!r}."
        )
    if regions is not None:
        return soils, regions
    if len(soils) != n_wheels:
        raise InputError(
            "soil",
            f"must hold one soil per wheel ({n_wheels}); got {len(soils)}. Give one "
            "Soil for all, one per wheel, or regions.",
        )
    return stack_params(soils, Soil, ()), None
