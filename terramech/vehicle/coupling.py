"""The per-step wheel-soil coupling: MuJoCo's arrays in, tire loads out.

This is the one place a step of the coupling is written (docs/model.md §4b
and §11). For n copies of a model (one MuJoCo ``MjData``, or the copies of
a ``mujoco.batch.Batch``), :meth:`WheelSoilCoupling.step`

1. reads the wheel-centre heights Z from ``xipos`` (the wheel bodies'
   centres of mass) and the velocities of the wheel bodies' joints from
   ``qvel``, which must be finite;
2. forms the gaps ``h - (Z - R)`` (:func:`terramech.wheel.solve.gap`) with
   the terrain heights h under the wheels;
3. solves every wheel of every copy in one call of the ground
   (:meth:`~terramech.wheel.ground.SoilGround.solve_packed`: the tabulated
   response, or the direct root finds, or hard ground), warm-started from
   the last step;
4. writes the tire loads W into ``xfrc_applied`` as vertical world forces at
   the wheel bodies' centres (no moment);

and returns a :class:`CouplingStep`: what it read and solved, and whether
every copy is sound (else :meth:`CouplingStep.message` says why a copy
failed). With a tabulated soil and the optional numba extra, steps 1 to 4
are one compiled call (:mod:`terramech.vehicle._coupling_kernel`), the
compiled twin of the numpy code here, tested equal to it.

:class:`WheelSoilCoupling` knows a model only by its wheel bodies and their
joints, so it attaches to any wheeled MuJoCo model
(:meth:`WheelSoilCoupling.of_model`). :class:`CarCoupling` is the 7-DOF
car's use of it: the wheel-soil coupling plus the MR damper's force on the
suspension slides, the loads moved into ``qfrc_applied`` as ``J^T F``
(:mod:`terramech.vehicle.joint_forces`). :func:`coupling_forces` is the
same step on plain arrays (the wheel-centre heights given), the reference
the tests hold the loops to.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError
from terramech.vehicle import _coupling_kernel
from terramech.vehicle.joint_forces import LoadJacobian
from terramech.vehicle.model import CarModel
from terramech.vehicle.params import Vehicle
from terramech.vehicle.result import failure_message, not_finite_message
from terramech.vehicle.ruts import TrackRuts
from terramech.wheel.ground import Ground, SoilGround
from terramech.wheel.solve import check_gap, gap
from terramech.wheel.state import VALUE_FIELDS, WheelState, unpack_state

_SINKAGE = VALUE_FIELDS.index("sinkage")

__all__ = [
    "CarCoupling",
    "Coupling",
    "CouplingStep",
    "WheelSoilCoupling",
    "coupling_forces",
    "slide_force",
]


class CouplingStep:
    """One coupling step of n copies: what was read, solved and written.

    Attributes:
        terrain_height: h [m], (n, 4).
        wheel_height: Z [m], (n, 4).
        radius: R [m], a number or (n, 1).
        values: (F, n, 4) the wheel states' floats, in the order of
            :data:`~terramech.wheel.state.VALUE_FIELDS` (``values[0]`` is the
            tire load written into ``xfrc_applied``).
        codes: (2, n, 4) int8 mode and status.
        converged: (n, 4) whether each wheel's root finds converged.
        finite: (n,) whether each copy's positions and velocities were
            finite, or None when all were.
        sound: every copy finite and every wheel converged with a finite load.
    """

    __slots__ = (
        "codes",
        "converged",
        "finite",
        "radius",
        "sound",
        "terrain_height",
        "values",
        "wheel_height",
    )

    def __init__(self, terrain_height, wheel_height, radius, values, codes,
                 converged, finite, sound):  # fmt: skip
        self.terrain_height, self.wheel_height, self.radius = (
            terrain_height,
            wheel_height,
            radius,
        )
        self.values, self.codes, self.converged = values, codes, converged
        self.finite, self.sound = finite, sound

    @property
    def load(self) -> np.ndarray:
        """The tire loads W [N], (n, 4)."""
        return self.values[0]

    @property
    def gap(self) -> np.ndarray:
        """The gaps ``h - (Z - R)`` [m], (n, 4)."""
        return gap(self.terrain_height, self.wheel_height, self.radius)

    def state(self) -> WheelState:
        """The wheel states, fields (n, 4) (views of the packed arrays)."""
        return unpack_state(self.values, self.codes, self.converged)

    def failed(self) -> np.ndarray:
        """(n,) the copies that are not sound: not finite, or a bad wheel."""
        bad = ~self.converged | ~np.isfinite(self.values[0])
        bad |= ~np.isfinite(self.wheel_height)
        failed = np.any(bad, axis=-1)
        if self.finite is not None:
            failed |= ~self.finite
        return failed

    def message(self, copy: int, time: float) -> str | None:
        """Why copy ``copy`` failed at ``time`` [s], or None if it did not."""
        if self.finite is not None and not self.finite[copy]:
            return not_finite_message(time)
        return failure_message(
            time, self.wheel_height[copy], self.gap[copy], self.state()[copy]
        )


class WheelSoilCoupling:
    """Wheel-soil contact for the wheels of n copies of a MuJoCo model.

    Args:
        ground: what the tires stand on (tire parameters and soil); its
            fields hold one value per copy, shape (n, 1), or one for all.
        tire_stiffness: k1 [N/m], a number or (n, 1).
        bodies: (W,) the wheel bodies' ids.
        dofs: the DOFs whose velocities the coupling reads (the wheel
            bodies' joints): a step stops a copy whose velocities there are
            not finite.
        warm_start: the wheel states to start the first step's root finds
            from (the rest state), or None.
        compiled: take the compiled step where it applies (a tabulated soil,
            every copy running); None (default) when numba is installed and
            not switched off (``TERRAMECH_NUMBA=0``). Both give the same
            numbers.

    Attributes:
        ground: as given.
        tire_stiffness: k1 as a float array.
        bodies: as given.
        dofs: as given.
        radius: R [m] of the ground's tire.
    """

    def __init__(
        self,
        ground: Ground,
        tire_stiffness: ArrayLike,
        bodies: ArrayLike,
        dofs: ArrayLike,
        *,
        warm_start: WheelState | None = None,
        compiled: bool | None = None,
    ):
        self.ground = ground
        self.tire_stiffness = np.asarray(tire_stiffness, dtype=float)
        self.bodies = np.asarray(bodies, dtype=np.intp)
        self.dofs = np.asarray(dofs, dtype=np.intp)
        self.radius = ground.tire.radius
        tabulated = isinstance(ground, SoilGround) and ground.method == "table"
        self._table = ground.table(self.tire_stiffness) if tabulated else None
        if compiled is None:
            compiled = _coupling_kernel.AVAILABLE
        elif compiled and _coupling_kernel.couple is None:
            raise InputError(
                "compiled",
                "= True needs numba; got no such module. Install the extra: pip "
                "install 'terramech[fast]', or leave compiled at None.",
            )
        self._compiled = self._table is not None and bool(compiled)
        self._warm, self._last = warm_start, None
        self._kernel_args: tuple | None = None

    @classmethod
    def of_model(
        cls,
        model,
        ground: Ground,
        tire_stiffness: ArrayLike,
        wheels: Sequence[str],
        *,
        warm_start: WheelState | None = None,
    ) -> WheelSoilCoupling:
        """The coupling of a model's wheels, named by body.

        Each wheel body's centre of mass is its wheel centre; the velocities
        read are those of the wheel bodies' own joints.

        Args:
            model: the ``mujoco.MjModel``.
            ground: what the tires stand on.
            tire_stiffness: k1 [N/m].
            wheels: the wheel bodies' names.
            warm_start: as in the constructor.
        """
        bodies = [model.body(name).id for name in wheels]
        dofs = [
            int(model.body_dofadr[b]) + k
            for b in bodies
            for k in range(model.body_dofnum[b])
        ]
        return cls(ground, tire_stiffness, bodies, dofs, warm_start=warm_start)

    @property
    def table(self):
        """The :class:`~terramech.wheel.table.WheelTable` it looks up, or None."""
        return self._table

    @property
    def compiled(self) -> bool:
        """Whether it takes the compiled step (a table and numba)."""
        return self._compiled

    def warm_start(self) -> WheelState | None:
        """The last step's wheel states (the next step's warm start), or None."""
        if self._warm is None and self._last is not None:
            self._warm = unpack_state(*self._last)
        return self._warm

    def step(
        self,
        xipos: np.ndarray,
        qvel: np.ndarray,
        terrain_height: np.ndarray,
        xfrc: np.ndarray,
        active: np.ndarray | None = None,
        compaction: np.ndarray | None = None,
    ) -> CouplingStep:
        """One coupling step: wheel heights in, tire loads into ``xfrc`` out.

        Args:
            xipos: (n, nbody, 3) the bodies' centres of mass [m].
            qvel: (n, nv) the velocities.
            terrain_height: (n, W) h under the wheels [m].
            xfrc: (n, nbody, 6) the applied forces; each wheel body's vertical
                force is set to its tire load.
            active: (n,) the copies still running, or None for all: a copy
                that is not is solved as airborne and left out of ``sound``.
            compaction: (n, W) the compaction depth z_u [m] of the rut each
                wheel runs in (docs/model.md §15), or None: virgin soil. The
                wheels in ruts are solved directly
                (:meth:`~terramech.wheel.ground.SoilGround.solve_in_ruts`).

        Returns:
            The step.
        """
        if compaction is not None and np.any(compaction > 0.0):
            warm = self.warm_start()
            step = self._step(xipos, qvel, terrain_height, xfrc, active)
            return self._in_ruts(step, xfrc, active, compaction, warm)
        return self._step(xipos, qvel, terrain_height, xfrc, active)

    def _in_ruts(self, step, xfrc, active, compaction, warm) -> CouplingStep:
        """The step with the wheels in ruts solved again in them."""
        rut = compaction > 0.0
        if active is not None:
            rut &= active[:, None]
        if step.finite is not None:
            rut &= step.finite[:, None]
        if not rut.any():
            return step
        gaps = np.where(rut, step.gap, -1.0)
        values, codes, converged = self.ground.solve_in_ruts(
            gaps, self.tire_stiffness, warm, np.where(rut, compaction, 0.0)
        )
        step.values[:, rut] = values[:, rut]
        step.codes[:, rut] = codes[:, rut]
        step.converged[rut] = converged[rut]
        self._write_loads(xfrc, step.values[0])
        bad = ~step.converged | ~np.isfinite(step.values[0])
        if active is not None:
            bad &= active[:, None]
        step.sound = step.finite is None and not bad.any()
        return step

    def _step(self, xipos, qvel, terrain_height, xfrc, active) -> CouplingStep:
        """:meth:`step` on virgin soil."""
        if self._compiled and active is None:
            step = self._step_compiled(xipos, qvel, terrain_height, xfrc)
            if step is not None:
                return step
        z = xipos[:, self.bodies, 2]
        finite = None
        rates = qvel[:, self.dofs]
        if not np.isfinite(z.sum() + rates.sum()):
            finite = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(rates), axis=1)
        gaps = gap(terrain_height, z, self.radius)
        out = None if finite is None else ~finite
        if active is not None:
            out = ~active if out is None else out | ~active
        if out is not None:  # solved as airborne: no root finds, no effect
            gaps = np.where(out[:, None], -1.0, gaps)
        if self._table is not None:  # the warm start only where the table defers
            values, codes, flags, n_left, n_nonfinite = self._table.lookup(gaps)
            if n_nonfinite:
                check_gap(gaps)
            if n_left:
                self._table.complete(gaps, values, codes, flags, self.warm_start())
            converged = flags[1]
        else:
            values, codes, converged = self.ground.solve_packed(
                gaps, self.tire_stiffness, self.warm_start()
            )
        self._last, self._warm = (values, codes, converged), None
        self._write_loads(xfrc, values[0])
        bad = ~converged | ~np.isfinite(values[0])
        if out is not None:
            bad = bad & ~out[:, None]
        sound = finite is None and not bad.any()
        return CouplingStep(terrain_height, z, self.radius, values, codes,
                            converged, finite, sound)  # fmt: skip

    def _step_compiled(self, xipos, qvel, h, xfrc) -> CouplingStep | None:
        """The step in one compiled call; None where a state is not finite."""
        args = self._kernel_args
        if args is None or args[0].shape[0] != h.shape[0]:
            radius = np.asarray(self.radius, dtype=float).reshape(-1)
            radius = np.ascontiguousarray(np.broadcast_to(radius, h.shape[0]))
            args = self._kernel_args = (radius, *self._table.kernel(h.shape))
        z, values, codes, flags, n_left, n_nonfinite = _coupling_kernel.couple(
            xipos, self.bodies, qvel, self.dofs, h, *args, xfrc
        )
        if n_nonfinite:  # the numpy step says which copies
            return None
        shape = h.shape
        values = values.reshape(-1, *shape)
        codes, flags = codes.reshape(2, *shape), flags.reshape(2, *shape)
        sound = True
        if n_left:  # the gaps the table leaves to the direct solve
            self._table.complete(
                gap(h, z, self.radius), values, codes, flags, self.warm_start()
            )
            self._write_loads(xfrc, values[0])
            sound = bool(flags[1].all())
        self._last, self._warm = (values, codes, flags[1]), None
        return CouplingStep(h, z, self.radius, values, codes, flags[1], None, sound)

    def _write_loads(self, xfrc: np.ndarray, load: np.ndarray) -> None:
        """The tire loads [N], (n, W), as vertical forces on the wheel bodies."""
        xfrc[:, self.bodies, 2] = load


class CarCoupling:
    """The 7-DOF car's per-step forces: the wheel-soil coupling and the MR damper.

    The tire loads go into ``xfrc_applied`` (:class:`WheelSoilCoupling`);
    the MR damper's ``-F_mr tanh(du/dt / v_mr)``, the part of the suspension
    force MuJoCo cannot carry natively, into ``qfrc_applied`` on each
    suspension slide (an internal force between chassis and wheel; a linear
    damper leaves it zero).

    Args:
        names: the car's element indices in its model.
        vehicle: the vehicle (k1 and the damper; fields one per copy, (n,),
            or one for all).
        ground: the ground (fields (n, 1) or one for all).
        warm_start: the wheel states at rest, or None.
        ruts: the soil's memory of the wheels' passes
            (:class:`~terramech.vehicle.ruts.TrackRuts`), or None: every wheel
            on virgin soil.
        jacobian: the wheels' joint chains
            (:class:`~terramech.vehicle.joint_forces.LoadJacobian`), or None.
            With it, and the joints' frames given to :meth:`step`, the tire
            loads go into ``qfrc_applied`` as ``J^T F`` instead of into
            ``xfrc_applied`` (MuJoCo's own projection of them costs a sixth
            of its step): what every run of the car does.

    Attributes:
        wheels: the :class:`WheelSoilCoupling`.
        ruts: as given.
        jacobian: as given.
    """

    def __init__(
        self,
        names: CarModel,
        vehicle: Vehicle,
        ground: Ground,
        warm_start: WheelState | None = None,
        ruts: TrackRuts | None = None,
        jacobian: LoadJacobian | None = None,
    ):
        self.names, self.vehicle, self.ruts = names, vehicle, ruts
        self.jacobian = jacobian
        k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
        self.wheels = WheelSoilCoupling(
            ground, k1, names.wheel_bodies, names.slide_dofs, warm_start=warm_start
        )
        self._mr = vehicle.damper != "linear"

    def step(self, xipos, qvel, terrain_height, xfrc, qfrc, active=None, *,
             time=None, commit=True, xaxis=None, xanchor=None):  # fmt: skip
        """One step (see :meth:`WheelSoilCoupling.step`); MR forces into ``qfrc``.

        Args:
            xipos: (n, nbody, 3) the bodies' centres of mass [m].
            qvel: (n, nv) the velocities.
            terrain_height: (n, 4) h under the wheels [m].
            xfrc: (n, nbody, 6) the applied Cartesian forces.
            qfrc: (n, nv) the applied generalised forces.
            active: (n,) the copies still running, or None for all.
            time: the step's time [s]; with ruts, where the wheels are along
                their tracks (ignored without).
            commit: with ruts, keep the compaction the wheels leave as the
                next sample (False for RK4's inner stages).
            xaxis: (n, njnt, 3) the joints' world axes: with
                :attr:`jacobian` and ``xanchor``, the loads go into ``qfrc``
                (its wheels' chains set to ``J^T F``, the MR force added) and
                the wheels' vertical forces in ``xfrc`` stay zero. Without
                them, into ``xfrc``.
            xanchor: (n, njnt, 3) the joints' world anchors [m].

        Returns:
            The :class:`CouplingStep`.
        """
        ruts = self.ruts
        if ruts is None:
            step = self.wheels.step(xipos, qvel, terrain_height, xfrc, active)
        else:
            zu = ruts.compaction(time)
            step = self.wheels.step(xipos, qvel, terrain_height, xfrc, active, zu)
            if commit:
                ruts.record(zu, step.values[_SINKAGE], step.values[0])
        joints = self.jacobian is not None and xaxis is not None
        if joints:  # the loads as generalised forces: J^T F
            xfrc[:, self.names.wheel_bodies, 2] = 0.0
            self.jacobian.apply(qfrc, step.values[0], xipos, xaxis, xanchor)
        if self._mr:
            rate = qvel[:, self.names.slide_dofs]
            if step.finite is not None or active is not None:
                keep = np.ones(rate.shape[0], dtype=bool)
                if step.finite is not None:
                    keep &= step.finite
                if active is not None:
                    keep &= active
                rate = np.where(keep[:, None], rate, 0.0)
            force = slide_force(self.vehicle, rate)
            if joints:
                qfrc[:, self.names.slide_dofs] += force
            else:
                qfrc[:, self.names.slide_dofs] = force
        return step


def slide_force(vehicle: Vehicle, rate: np.ndarray) -> np.ndarray:
    """The MR damper's ``-F_mr tanh(du/dt / v_mr)`` on the slides [N], (n, 4).

    :meth:`~terramech.vehicle.params.Vehicle.mr_force`, negated, computed as
    the compiled callback computes it where numba is used (numpy's tanh may
    differ from the C library's in the last bit).

    Args:
        vehicle: the vehicle (fields one per copy, (n,), or one for all).
        rate: (n, 4) the slides' compression rates [m/s].
    """
    if vehicle.damper != "linear" and _coupling_kernel.AVAILABLE:
        rate = np.asarray(rate, dtype=float)
        if rate.ndim == 2:
            return _coupling_kernel.mr_force(
                rate, vehicle.mr_yield_force, vehicle.mr_velocity
            )
    return -vehicle.mr_force(rate)


@dataclass(frozen=True, eq=False)
class Coupling:
    """What :func:`coupling_forces` gives: forces to apply and the wheel states.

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
    """The car's forces of one step, on plain arrays: the reference of the loops.

    Pure and vectorised: one wheel solve for all the wheels of all the
    copies. The step loops (:class:`CarCoupling`) give these numbers bit for
    bit. Vehicle fields may be arrays of shape (n,) (one value per copy).

    Args:
        ground: :class:`~terramech.wheel.ground.SoilGround` or
            :class:`~terramech.wheel.ground.RigidGround`.
        vehicle: the vehicle (k1 and the damper are used).
        terrain_height: h_i under each wheel [m], (n, 4).
        wheel_height: wheel-centre heights Z_i [m], (n, 4).
        compression_rate: suspension compression rates du_i/dt [m/s], (n, 4)
            (the slides' velocities).
        warm_start: the previous step's wheel states, or None.

    Returns:
        The forces, gaps and wheel states.

    >>> from terramech.wheel import RigidGround
    >>> forces = coupling_forces(RigidGround(), Vehicle(), np.zeros((1, 4)),
    ...                          np.full((1, 4), 0.49), np.zeros((1, 4)))
    >>> forces.wheel_force.round(6).tolist()
    [[2500.0, 2500.0, 2500.0, 2500.0]]
    """
    gaps = gap(
        np.asarray(terrain_height, dtype=float),
        np.asarray(wheel_height, dtype=float),
        ground.tire.radius,
    )
    k1 = np.asarray(vehicle.tire_stiffness, dtype=float)[..., None]
    state = ground.solve(gaps, k1, warm_start)
    slide = slide_force(vehicle, compression_rate)
    if slide.shape != state.load.shape:
        slide = np.broadcast_to(slide, state.load.shape)
    return Coupling(wheel_force=state.load, slide_force=slide, gap=gaps, state=state)
