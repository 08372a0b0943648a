"""The per-step wheel-soil coupling: the plugin, its compiled twin, its reference."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from terramech.vehicle import Run, Sinusoidal, Vehicle
from terramech.vehicle.coupling import CarCoupling, WheelSoilCoupling, coupling_forces
from terramech.vehicle.model import CarModel, load_model
from terramech.vehicle.simulate import simulate
from terramech.wheel import Mode, RigidGround, Soil, SoilGround, Tire, solve_gap

LIGHT, HEAVY = Vehicle(), Vehicle(cargo_mass=2000.0)

#: A stand-in for a model's arrays: 8 copies, 10 bodies, 6 DOFs; the wheels
#: are bodies 2, 4, 6, 8 and their joints DOFs 1 to 4.
BODIES, DOFS = np.array([2, 4, 6, 8]), np.array([1, 2, 3, 4])
NAMES = CarModel(
    wheel_bodies=BODIES, slide_dofs=DOFS, slide_qpos=DOFS, chassis_qpos=np.arange(3),
    chassis_body=1, carrier_mocap=0,
)  # fmt: skip


def _arrays(seed: int, n: int = 8):
    """MuJoCo-like arrays with the wheels airborne to deep in the soil."""
    rng = np.random.default_rng(seed)
    h = rng.uniform(-0.05, 0.05, (n, 4))
    xipos = rng.uniform(0.3, 0.6, (n, 10, 3))
    xipos[:, BODIES, 2] = h + 0.5 - rng.uniform(-0.01, 0.12, (n, 4))
    qvel = rng.uniform(-1.0, 1.0, (n, 6))
    return h, xipos, qvel


@pytest.mark.parametrize(
    ("ground", "vehicle"),
    [
        (SoilGround(), HEAVY),
        (SoilGround(method="direct"), HEAVY),
        (RigidGround(), LIGHT),
        (SoilGround(), Vehicle(damper="mr")),
    ],
    ids=["table", "direct", "rigid", "mr-damper"],
)
@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
def test_the_loops_step_is_coupling_forces_bit_for_bit(ground, vehicle, compiled):
    h, xipos, qvel = _arrays(3)
    z, rate = xipos[:, BODIES, 2], qvel[:, DOFS]
    hook = coupling_forces(ground, vehicle, h, z, rate)
    coupling = CarCoupling(NAMES, vehicle, ground)
    coupling.wheels = WheelSoilCoupling(
        ground, np.asarray(vehicle.tire_stiffness)[..., None], BODIES, DOFS,
        compiled=compiled,
    )  # fmt: skip
    xfrc, qfrc = np.zeros((8, 10, 6)), np.zeros((8, 6))
    step = coupling.step(xipos, qvel, h, xfrc, qfrc)
    assert step.sound == bool(np.all(hook.state.converged))
    # The tire loads, written once into xfrc_applied and nowhere else.
    np.testing.assert_array_equal(xfrc[:, BODIES, 2], hook.wheel_force)
    xfrc[:, BODIES, 2] = 0.0
    assert not xfrc.any()
    np.testing.assert_array_equal(step.gap, hook.gap)
    for name, value in hook.state.as_dict().items():
        np.testing.assert_array_equal(getattr(step.state(), name), value, err_msg=name)
    np.testing.assert_array_equal(qfrc[:, DOFS], hook.slide_force)
    if vehicle.damper == "linear":
        assert not qfrc.any()


def test_the_compiled_step_equals_the_numpy_step():
    """Three soils in one call (two of them near bottoming out): the twins agree.

    The lookups may differ by an ulp or two (the logarithm comes from different
    libraries): values to 1e-14 of their scale, identical modes and flags, and
    the wheels the table leaves to the direct solve answered alike.
    """
    soil = Soil.michigan_sandy_loam(np.array([[15.0], [25.0], [5.0]]))
    ground = SoilGround(soil=soil)
    h, xipos, qvel = _arrays(11, n=3)
    steps = {}
    for compiled in (False, True):
        xfrc = np.zeros((3, 10, 6))
        coupling = WheelSoilCoupling(ground, 250e3, BODIES, DOFS, compiled=compiled)
        steps[compiled] = (coupling.step(xipos, qvel, h, xfrc), xfrc)
    (a, xa), (b, xb) = steps[False], steps[True]
    np.testing.assert_array_equal(b.wheel_height, a.wheel_height)
    np.testing.assert_array_equal(b.codes, a.codes)
    np.testing.assert_array_equal(b.converged, a.converged)
    scale = np.max(np.abs(a.values), axis=(1, 2), keepdims=True) + 1e-300
    assert np.max(np.abs(b.values - a.values) / scale) <= 1e-14
    np.testing.assert_allclose(xb, xa, rtol=1e-14, atol=0)
    assert a.sound and b.sound
    # Some wheels are off the ground, some left to the direct solve.
    assert np.any(a.codes[0] == Mode.AIRBORNE)
    assert ground.table(250e3).lookup(a.gap)[3] > 0


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
def test_a_state_that_is_not_finite_stops_its_copy_and_names_it(compiled):
    h, xipos, qvel = _arrays(5, n=3)
    qvel[1, DOFS[2]] = np.inf
    coupling = WheelSoilCoupling(SoilGround(), 250e3, BODIES, DOFS, compiled=compiled)
    step = coupling.step(xipos, qvel, h, np.zeros((3, 10, 6)))
    assert not step.sound
    np.testing.assert_array_equal(step.failed(), [False, True, False])
    assert "the state is not finite" in step.message(1, 0.25)
    assert step.message(0, 0.25) is None
    # The copy that is not finite was solved as airborne: nothing on it.
    assert np.all(step.state().mode[1] == Mode.AIRBORNE)


def test_a_wheel_that_sinks_past_its_radius_is_named():
    soft = Soil(kc=100.0, kphi=2e4, n=1.1, cohesion=100.0, friction_angle=0.35,
                shear_modulus=0.01)  # fmt: skip
    h, xipos, qvel = _arrays(7, n=2)
    xipos[0, BODIES, 2] = h[0] + 0.5 - 0.8  # rim 0.3 m below a very soft soil
    coupling = WheelSoilCoupling(SoilGround(soil=soft), 250e3, BODIES, DOFS)
    step = coupling.step(xipos, qvel, h, np.zeros((2, 10, 6)))
    assert step.failed()[0]
    assert "status SUNK" in step.message(0, 1.5)
    assert "at t = 1.5 s" in step.message(0, 1.5)


def test_of_model_finds_the_cars_wheels_by_name():
    model = load_model()
    names = CarModel.of(model)
    coupling = WheelSoilCoupling.of_model(
        model, SoilGround(), 250e3, [f"wheel_{w}" for w in ("fl", "fr", "rl", "rr")]
    )
    np.testing.assert_array_equal(coupling.bodies, names.wheel_bodies)
    np.testing.assert_array_equal(coupling.dofs, names.slide_dofs)


_WHEEL_ON_A_SLIDE = """
<mujoco>
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="hub" pos="0 0 0.45">
      <joint name="drop" type="slide" axis="0 0 1" damping="2000"/>
      <geom type="cylinder" size="0.5 0.075" euler="90 0 0" mass="300"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("ground", [SoilGround(), RigidGround()], ids=["soil", "rigid"])
def test_the_coupling_carries_any_wheeled_model(ground):
    """Not the car: one 300 kg wheel on a vertical slide, attached by body name.

    Started at the gap that carries its weight (the ground's rest gap), it
    stays there: the coupling's load balances gravity at every step.
    """
    model = mujoco.MjModel.from_xml_string(_WHEEL_ON_A_SLIDE)
    data = mujoco.MjData(model)
    weight = float(model.body("hub").mass[0]) * 9.81
    gap, warm = ground.rest_gap(np.full(1, weight), 250e3)
    data.qpos[0] = 0.5 - gap[0] - 0.45  # the hub's height is 0.45 m + qpos
    coupling = WheelSoilCoupling.of_model(model, ground, 250e3, ["hub"],
                                          warm_start=warm[None])  # fmt: skip
    heights = []
    for _ in range(500):
        mujoco.mj_step1(model, data)
        step = coupling.step(data.xipos[None], data.qvel[None], np.zeros((1, 1)),
                             data.xfrc_applied[None])  # fmt: skip
        assert step.sound
        heights.append(step.wheel_height[0, 0])
        mujoco.mj_step2(model, data)
    # At rest to the precision of the rest gap (1e-10 of the load): under a
    # micrometre over 0.5 s.
    assert np.ptp(heights) < 1e-6
    np.testing.assert_allclose(step.load[0, 0], weight, rtol=1e-6)
    expected = solve_gap(gap, Tire(), Soil.michigan_sandy_loam(), 250e3)
    if isinstance(ground, SoilGround):
        assert step.state().mode[0, 0] == expected.mode[0]


def test_car_on_the_table_agrees_with_the_car_on_the_direct_solve():
    # Set C light cargo at 20 m/s switches between rigid and flexible: the
    # table's switch cells are exercised. 0.6 s covers one load peak.
    run = Run(speed=20.0, duration=0.6)
    fast = simulate(Sinusoidal(), vehicle=LIGHT, ground=SoilGround(), run=run)
    slow = simulate(
        Sinusoidal(), vehicle=LIGHT, ground=SoilGround(method="direct"), run=run
    )
    assert np.any(fast.wheel.mode == Mode.FLEXIBLE)
    assert np.any(fast.wheel.mode == Mode.RIGID)
    np.testing.assert_array_equal(fast.wheel.mode, slow.wheel.mode)
    for a, b in zip(fast.dofs().values(), slow.dofs().values(), strict=True):
        # Forces agree to ~1e-6 of the load: the motions to far below 0.1 %
        # of their peak-to-peak.
        assert np.max(np.abs(a - b)) <= 1e-4 * np.ptp(b) + 1e-12
    np.testing.assert_allclose(fast.wheel.load, slow.wheel.load, rtol=1e-4)


_FALLBACK_RUN = """
import numpy as np
from terramech.wheel import lookup
from terramech.vehicle import Run, Sinusoidal, Vehicle, run_heightfield
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.simulate import simulate
from terramech.wheel import SoilGround
v, run = Vehicle(), Run(speed=20.0, duration=0.3)
hf = run_heightfield(Sinusoidal(), v, run)
one = simulate(hf, vehicle=v, run=run)
rk4 = simulate(hf, vehicle=v, run=Run(speed=20.0, duration=0.3, timestep=5e-3,
                                      integrator="rk4"))
both = simulate_copies([Copy(hf, v, SoilGround(), run)] * 2)
mr = Vehicle(damper="mr")
damped = simulate_copies([Copy(hf, mr, SoilGround(), run)] * 2)
np.save(__import__("sys").argv[1], np.concatenate(
    [one.heave, rk4.heave, both.heave.ravel(), one.wheel.load.ravel(),
     damped.heave.ravel(), damped.wheel["load"].ravel()]))
print(lookup.IMPLEMENTATION)
"""


@pytest.mark.subprocess
def test_without_numba_the_numpy_coupling_drives_the_same_car(tmp_path):
    """The optional extra changes the speed, not the answers (to a few ulps).

    Light cargo at 20 m/s meets both wheel models and the switch cells; with
    numba the batches run in C (the compiled callback), without it in the
    Python loop on numpy.
    """
    results = {}
    for flag in ("0", "1"):
        path = tmp_path / f"run{flag}.npy"
        env = {**os.environ, "TERRAMECH_NUMBA": flag}
        out = subprocess.run(
            [sys.executable, "-c", _FALLBACK_RUN, str(path)], env=env,
            capture_output=True, text=True, check=True, timeout=600,
        )  # fmt: skip
        results[out.stdout.split()[-1]] = np.load(path)
    assert set(results) == {"numpy", "numba"}
    np.testing.assert_allclose(
        results["numba"], results["numpy"], rtol=1e-9, atol=1e-12
    )
