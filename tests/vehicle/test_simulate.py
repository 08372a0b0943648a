"""The coupled MuJoCo car: rest, the rigid/flexible switch, lift-off, RK4."""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
import pytest

from terramech.vehicle import Bumps, Flat, Run, Sinusoidal, Vehicle
from terramech.vehicle.coupling import coupling_forces
from terramech.vehicle.model import CarModel, load_model, place_car, set_rest
from terramech.vehicle.result import SimulationError
from terramech.vehicle.run import run_heightfield, wheel_terrain_heights
from terramech.vehicle.simulate import coupled_control, simulate
from terramech.wheel import Mode, RigidGround, SoilGround, WheelState

LIGHT, HEAVY = Vehicle(), Vehicle(cargo_mass=2000.0)

#: The paper's switch p_cr = p_agp at 15 % moisture (docs/model.md §8).
SWITCH_LOAD = 6.6e3


def _drift(result) -> float:
    """Largest excursion of any DOF from its initial value [m or rad]."""
    return max(np.abs(x - x[0]).max() for x in result.dofs().values())


@pytest.mark.parametrize(
    ("vehicle", "ground", "duration"),
    [
        (LIGHT, RigidGround(), 2.0),
        (LIGHT, SoilGround(), 2.0),
        # Heavy cargo is flexible (3x the cost per step): 1 s shows the same.
        (HEAVY, SoilGround(), 1.0),
    ],
    ids=["light-rigid", "light-soil", "heavy-soil"],
)
def test_flat_ground_stays_at_rest(vehicle, ground, duration):
    r = simulate(Flat(), vehicle=vehicle, ground=ground, run=Run(duration=duration))
    assert r.complete
    # docs/model.md §2: at rest within 1e-6 over 2 s. Measured ~1e-10:
    # the root finds' 1e-6 relative load tolerance is what is left.
    assert _drift(r) < 1e-6
    np.testing.assert_allclose(r.wheel.load[-1], vehicle.static_tire_loads(), rtol=1e-6)
    if isinstance(ground, SoilGround):
        # The sinkage is the one the soil model gives for the static load.
        assert np.all(r.wheel.sinkage > 0.01)


@pytest.mark.parametrize(("method", "rtol"), [("direct", 1e-12), ("table", 1e-7)])
def test_rest_on_the_soil_sinks_the_car(method, rtol):
    """Same static loads, lower car: by the sinkage plus the tire deflection.

    The direct solve makes W = k1 (gap - z) exact; the table interpolates W
    and z separately, each to ~1e-6 of the load (a few 1e-9 m here).
    """
    ground = SoilGround(method=method)
    soil = simulate(Flat(), ground=ground, run=Run(duration=0.01))
    rigid = simulate(Flat(), ground=RigidGround(), run=Run(duration=0.01))
    np.testing.assert_allclose(
        rigid.bounce[0] - soil.bounce[0], soil.wheel.sinkage[0], rtol=rtol
    )


class TestSetC:
    """The paper's Set C switching at the front-left wheel (docs/model.md §8)."""

    def test_light_cargo_10_ms_rigid_throughout(self):
        r = simulate(Sinusoidal(), vehicle=LIGHT, run=Run(speed=10.0, duration=2.0))
        assert np.all(r.wheel.mode[:, 0] == Mode.RIGID)
        assert r.wheel.load[:, 0].max() < SWITCH_LOAD

    def test_light_cargo_20_ms_flexible_at_load_peaks(self):
        r = simulate(Sinusoidal(), vehicle=LIGHT, run=Run(speed=20.0, duration=1.5))
        mode, load = r.wheel.mode[:, 0], r.wheel.load[:, 0]
        flexible = mode == Mode.FLEXIBLE
        assert 0.05 < flexible.mean() < 0.5
        # Flexible exactly where the load is above the switch: the two load
        # ranges meet at p_cr(W) = p_agp (~6.58 kN; 2 % covers the switch's
        # small mismatch between eq. 16 and the integrals, docs/model.md §6).
        assert load[flexible].min() > 0.98 * SWITCH_LOAD
        assert load[mode == Mode.RIGID].max() < 1.02 * SWITCH_LOAD

    def test_heavy_cargo_flexible_nearly_throughout(self):
        r = simulate(Sinusoidal(), vehicle=HEAVY, run=Run(speed=10.0, duration=1.0))
        assert (r.wheel.mode[:, 0] == Mode.FLEXIBLE).mean() > 0.95
        assert np.all(r.wheel.deflection[r.wheel.mode == Mode.FLEXIBLE] > 0.0)


def test_wheel_lifted_off_a_bump_gets_zero_forces():
    run = Run(speed=10.0, duration=0.6, start_x=7.0)  # over the left bump
    r = simulate(Bumps(), vehicle=Vehicle(damper="mr"), run=run)
    assert r.complete
    airborne = r.wheel.mode == Mode.AIRBORNE
    # The left wheels leave the ground behind the 0.1 m bump at 10 m/s.
    assert airborne[:, 0].sum() >= 5 and airborne[:, 2].sum() >= 5
    for name, value in r.wheel.as_dict().items():
        assert np.all(np.isfinite(value)), name
        if name not in ("mode", "status", "converged"):
            assert np.all(value[airborne] == 0.0), name
    assert np.all(r.wheel.converged)
    # Airborne means the undeformed tire is above the ground.
    gap = r.terrain_height - (r.bounce - 0.5)
    assert np.all(gap[airborne] <= 0.0) and np.all(gap[~airborne] > 0.0)


def test_halving_the_time_step_changes_little():
    vehicle, terrain = LIGHT, Sinusoidal()
    coarse = simulate(terrain, vehicle=vehicle, run=Run(speed=20.0, duration=0.5))
    fine = simulate(
        terrain, vehicle=vehicle, run=Run(speed=20.0, duration=0.5, timestep=5e-4)
    )
    for name, x in coarse.dofs().items():
        y = fine.dofs()[name][::2]
        # Semi-implicit Euler is first order in its phase: 1e-3 s against
        # 10 Hz wheel hop moves peaks by under 1 % of peak-to-peak.
        assert np.abs(x - y).max() < 0.01 * np.ptp(y), name


def test_two_identical_runs_are_identical():
    kwargs = dict(vehicle=Vehicle(damper="mr"), run=Run(speed=20.0, duration=0.2))
    a, b = simulate(Sinusoidal(), **kwargs), simulate(Sinusoidal(), **kwargs)
    for name, x in a.dofs().items():
        np.testing.assert_array_equal(x, b.dofs()[name], err_msg=name)
    for name, x in a.wheel.as_dict().items():
        np.testing.assert_array_equal(x, getattr(b.wheel, name), err_msg=name)


def test_hook_equals_per_copy_calls_exactly():
    """One call over (n, 4) wheels equals n calls over (1, 4), bit for bit."""
    rng = np.random.default_rng(3)
    n = 5
    vehicle = Vehicle(tire_stiffness=rng.uniform(2e5, 3e5, n), damper="mr")
    ground = SoilGround()
    h = rng.uniform(-0.05, 0.05, (n, 4))
    z = 0.5 + h - rng.uniform(-0.01, 0.15, (n, 4))  # some airborne, some sunk
    rate = rng.normal(0.0, 0.1, (n, 4))
    together = coupling_forces(ground, vehicle, h, z, rate)
    for i in range(n):
        one = coupling_forces(
            ground,
            vehicle.with_(tire_stiffness=vehicle.tire_stiffness[i]),
            h[i : i + 1],
            z[i : i + 1],
            rate[i : i + 1],
        )
        np.testing.assert_array_equal(together.wheel_force[i], one.wheel_force[0])
        np.testing.assert_array_equal(together.slide_force[i], one.slide_force[0])
    # The MR force opposes the compression rate.
    assert np.all(together.slide_force * rate <= 0.0)


def test_batch_of_copies_equals_simulate_bit_for_bit():
    """The hook drives mujoco.batch (stage=mjSTAGE_VEL) exactly like simulate:
    the tire loads as generalised forces (J^T F, LoadJacobian), the MR force
    added on the slides."""
    from terramech.vehicle.joint_forces import LoadJacobian

    vehicle, ground = Vehicle(damper="mr"), SoilGround()
    runs = [Run(speed=20.0, duration=0.1, start_x=x) for x in (0.0, 3.0, 7.5)]
    hf = run_heightfield(
        Sinusoidal(), vehicle, Run(speed=20.0, duration=0.6, start_x=-0.5)
    )
    model = load_model(vehicle, hf)
    loop = [
        simulate(hf, vehicle=vehicle, ground=ground, run=r, model=model) for r in runs
    ]

    names = CarModel.of(model)
    batch = mujoco.batch.Batch(model, len(runs), nthread=1, persistent=True)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    qfrc = batch.bind("qfrc_applied")
    xaxis, xanchor = batch.bind("xaxis"), batch.bind("xanchor")
    jacobian = LoadJacobian.of(model, names.wheel_bodies)
    heights = np.stack([wheel_terrain_heights(hf, vehicle, r) for r in runs], axis=1)
    data = mujoco.MjData(model)
    gap0, rest = ground.rest_gap(
        vehicle.static_tire_loads(), float(vehicle.tire_stiffness)
    )
    for i in range(len(runs)):
        set_rest(model, data, names, vehicle, heights[0, i] + 0.5 - gap0)
        qpos[i] = data.qpos
    warm = WheelState(
        **{k: np.tile(v, (len(runs), 1)) for k, v in rest.as_dict().items()}
    )
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
    xipos = batch.bind("xipos")
    heave = []
    for k in range(runs[0].n_steps + 1):
        z, rate = xipos[:, names.wheel_bodies, 2], qvel[:, names.slide_dofs]
        hook = coupling_forces(ground, vehicle, heights[k], z, rate, warm)
        warm = hook.state
        jacobian.apply(qfrc, hook.wheel_force, xipos, xaxis, xanchor)
        qfrc[:, names.slide_dofs] += hook.slide_force
        heave.append(qpos[:, :3].copy())
        if k < runs[0].n_steps:
            batch.step(stage=mujoco.mjtStage.mjSTAGE_VEL)
    heave = np.array(heave)
    for i, r in enumerate(loop):
        np.testing.assert_array_equal(heave[:, i, 0], r.heave)
        np.testing.assert_array_equal(heave[:, i, 1], r.pitch)
        np.testing.assert_array_equal(heave[:, i, 2], r.roll)


class _NaNAfter(RigidGround):
    """A ground that breaks at a given time (to test the failure path)."""

    def __init__(self, steps: int):
        super().__init__()
        object.__setattr__(self, "_left", [steps])

    def solve_packed(self, gap, tire_stiffness, warm_start=None):
        # What the coupling calls every step (and solve, for the rest gap).
        values, codes, converged = super().solve_packed(gap, tire_stiffness, warm_start)
        self._left[0] -= 1
        if self._left[0] < 0:
            values[0][..., 1] = np.nan  # the tire load of wheel FR
        return values, codes, converged


def test_failure_names_wheel_and_time_and_keeps_the_result():
    # rest_gap calls solve once; then 50 good steps (t = 0 .. 0.049 s).
    with pytest.raises(SimulationError, match=r"wheel fr at t = 0\.05 s") as caught:
        simulate(Flat(), ground=_NaNAfter(51), run=Run(duration=0.2))
    result = caught.value.result
    assert not result.complete
    assert result.time.size == 50 and np.all(np.isfinite(result.heave))
    quiet = simulate(
        Flat(), ground=_NaNAfter(51), run=Run(duration=0.2), raise_on_failure=False
    )
    assert not quiet.complete and "wheel fr" in quiet.message


def test_coupled_control_matches_simulate():
    vehicle, ground = LIGHT, RigidGround()
    run = Run(speed=20.0, duration=0.2)
    hf = run_heightfield(Sinusoidal(), vehicle, run)
    reference = simulate(hf, vehicle=vehicle, ground=ground, run=run)
    model = load_model(vehicle, hf)
    data = mujoco.MjData(model)
    heave = []
    with coupled_control(model, data, hf, vehicle=vehicle, ground=ground, run=run):
        for _ in range(run.n_steps):
            heave.append(data.qpos[0])
            mujoco.mj_step(model, data)
    assert mujoco.get_mjcb_control() is None
    # The callback also moves the carrier: last-bit differences only.
    np.testing.assert_allclose(heave, reference.heave[:-1], rtol=0, atol=1e-12)
    assert data.mocap_pos[0, 0] == pytest.approx(run.travel(data.time - run.timestep))


def test_place_car_puts_the_wheels_on_the_terrain():
    run = Run(speed=10.0, duration=0.3, start_x=2.0)
    hf = run_heightfield(Sinusoidal(), LIGHT, run)
    result = simulate(hf, ground=RigidGround(), run=run)
    model = load_model(LIGHT, hf)
    data = mujoco.MjData(model)
    place_car(model, data, result, -1)
    names = CarModel.of(model)
    wheels = data.xipos[names.wheel_bodies]
    # Drawn where the wheels read the terrain, x0 + v t + x_i, up to the
    # slides' tilt: u sin(theta) with u < 0.1 m, theta < 0.02 rad: 2 mm.
    np.testing.assert_allclose(
        wheels[:, 0], result.travel[-1] + LIGHT.corner_x(), atol=2e-3
    )
    np.testing.assert_allclose(wheels[:, 2], result.bounce[-1], atol=1e-12)


def test_run_leaving_the_heightfield_is_refused():
    hf = run_heightfield(Flat(), LIGHT, Run(duration=1.0))
    with pytest.raises(ValueError, match="the run leaves the heightfield"):
        simulate(hf, run=Run(duration=2.0))


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Run(speed=-1.0), r"run\.speed must be >= 0 m/s"),
        (lambda: Run(timestep=0.1), r"run\.timestep must be in \(0, 0.01\] s"),
        (lambda: Vehicle(sprung_mass=-5.0), r"vehicle\.sprung_mass must be > 0 kg"),
        (
            lambda: Vehicle(tire_stiffness=0.0),
            r"vehicle\.tire_stiffness must be > 0 N/m",
        ),
        (lambda: Vehicle(cargo_mass=-1.0), r"vehicle\.cargo_mass must be >= 0 kg"),
        (
            lambda: Vehicle(damper="magnetic"),
            r"vehicle\.damper must be one of 'linear', 'mr'",
        ),
    ],
)
def test_errors_name_the_input(build, match):
    with pytest.raises(ValueError, match=match):
        build()


# --------------------------------------------------------------------------
# The step loops' packed wheel solve and MuJoCo's RK4.


def test_an_unknown_integrator_is_refused():
    with pytest.raises(
        ValueError, match=r"run\.integrator must be one of 'euler', 'rk4'"
    ):
        Run(integrator="rk45")


def test_rk4_converges_at_fourth_order_speed_where_euler_is_first_order():
    """Set C heavy at 20 m/s over 1 s, against RK4 at 0.5 ms (converged).

    Measured: RK4 at 5 ms errs 4.5e-5 of peak-to-peak, Euler at 1 ms 2.5e-3
    (first order: its error halves with the step). Bounds with a margin of
    about 3 on each.
    """
    run = Run(speed=20.0, duration=1.0)
    hf = run_heightfield(Sinusoidal(), HEAVY, run)

    def drive(timestep, integrator):
        r = Run(speed=20.0, duration=1.0, timestep=timestep, integrator=integrator)
        return simulate(hf, vehicle=HEAVY, run=r)

    reference = drive(5e-4, "rk4")

    def error(result, every):
        worst = 0.0
        for a, b in zip(result.dofs().values(), reference.dofs().values(), strict=True):
            worst = max(worst, np.max(np.abs(a - b[::every])) / np.ptp(b))
        return worst

    rk4 = error(drive(5e-3, "rk4"), 10)
    euler = error(drive(1e-3, "euler"), 2)
    assert rk4 <= 1.5e-4
    assert 1e-3 <= euler <= 8e-3
    assert drive(5e-3, "rk4").time.size == 201  # a sample per step, and the last


def test_rk4_at_rest_stays_at_rest_and_restores_the_callback():
    # Rigid flat ground: the rest state balances every force exactly enough
    # that nothing moves by more than the root-find tolerance allows.
    before = mujoco.get_mjcb_control()
    r = simulate(Flat(), ground=RigidGround(), run=Run(duration=0.5, timestep=5e-3,
                                                       integrator="rk4"))  # fmt: skip
    assert r.complete and _drift(r) <= 1e-9
    assert mujoco.get_mjcb_control() is before


def test_an_rk4_failure_keeps_the_samples_and_restores_the_callback():
    # rest_gap calls solve once, then four stages per step: call 48 after
    # that is the first stage of step 12 (t = 0.06 s at 5 ms), before its
    # sample is kept.
    ground = _NaNAfter(49)
    run = Run(duration=0.2, timestep=5e-3, integrator="rk4")
    with pytest.raises(SimulationError, match=r"wheel fr at t = 0\.06 s") as caught:
        simulate(Flat(), ground=ground, run=run)
    result = caught.value.result
    assert result.time.size == 12 and np.all(np.isfinite(result.heave))
    assert mujoco.get_mjcb_control() is None


def test_copies_refuse_rk4_where_the_coupling_cannot_run_in_c():
    from terramech.vehicle.batch import Copy, simulate_copies

    run = Run(duration=0.01, integrator="rk4")
    c = Copy(run_heightfield(Flat(), LIGHT, run), LIGHT, RigidGround(), run)
    # Hard ground has no wheel table: no compiled callback, no RK4 batch.
    with pytest.raises(
        ValueError, match=r"integrator = 'euler', or terramech\.vehicle"
    ):
        simulate_copies([c])
    soil = Copy(c.heightfield, LIGHT, SoilGround(), run)
    with pytest.raises(ValueError, match=r"compiled = False cannot run RK4"):
        simulate_copies([soil], compiled=False)


def test_copies_of_different_vehicles_equal_their_single_runs():
    """Each copy has its own model (its own masses and springs), all of them
    set up in one shared scratch MjData (mj_setConst, the rest placement),
    reset before each use: as a fresh one, so each copy is its single run."""
    from terramech.vehicle.batch import Copy, simulate_copies

    run = Run(speed=20.0, duration=0.2)
    vehicles = [Vehicle(damper="mr", cargo_mass=m) for m in (2000.0, 0.0, 900.0)]
    hf = run_heightfield(Sinusoidal(), vehicles[0], run)
    ground = SoilGround()
    batch = simulate_copies([Copy(hf, v, ground, run) for v in vehicles])
    for i, v in enumerate(vehicles):
        alone = simulate(hf, vehicle=v, ground=ground, run=run)
        np.testing.assert_array_equal(batch.heave[i], alone.heave)
        np.testing.assert_array_equal(batch.wheel["load"][i], alone.wheel.load)


def test_a_scratch_data_of_another_model_is_refused():
    from terramech import mjcf
    from terramech.errors import InputError
    from terramech.vehicle.model import apply_vehicle

    car = mujoco.MjModel.from_xml_path(str(mjcf.path("car.xml")))
    other = mujoco.MjData(mujoco.MjModel.from_xml_path(str(mjcf.path("car_drive.xml"))))
    with pytest.raises(InputError, match="scratch is an MjData of another model"):
        apply_vehicle(car, Vehicle(), scratch=other)
    fresh, reused = (mujoco.MjModel.from_xml_path(str(mjcf.path("car.xml")))
                     for _ in range(2))  # fmt: skip
    scratch = mujoco.MjData(reused)
    mujoco.mj_step(reused, scratch)  # a used scratch: reset before mj_setConst
    apply_vehicle(fresh, Vehicle(cargo_mass=500.0))
    apply_vehicle(reused, Vehicle(cargo_mass=500.0), scratch=scratch)
    for name in ("body_subtreemass", "dof_M0", "body_invweight0", "dof_invweight0"):
        np.testing.assert_array_equal(getattr(reused, name), getattr(fresh, name))
