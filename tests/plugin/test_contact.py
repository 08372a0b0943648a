"""The soil plugin on models we wrote only for the test: kinematics, forces, copies."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from terramech.errors import InputError
from terramech.plugin import (
    SoilContact,
    Wheel,
    _contact_kernel,
    batch_arrays,
    data_arrays,
    forward_axis,
    point_velocity,
    signed_slip,
    speed_weight,
)
from terramech.wheel import Soil, Tire, solve_gap

R = 0.5


def _wheel_xml(integrator="implicitfast", kv=1e6, pitch=0.0):
    """A wheel on a carriage (slide x) under a dead load (slide z), spun by a servo."""
    return f"""<mujoco><option timestep="0.001" integrator="{integrator}">
    <flag contact="disable"/></option><worldbody>
    <body name="carriage"><joint name="carriage_x" type="slide" axis="1 0 0"/>
    <inertial pos="0 0 0" mass="100" diaginertia="1 1 1"/>
    <body name="axle" pos="0 0 {R}" euler="0 {pitch} 0">
    <joint name="load_z" type="slide" axis="0 0 1" damping="20000"/>
    <inertial pos="0 0 0" mass="469" diaginertia="1 1 1"/>
    <body name="wheel"><joint name="spin" type="hinge" axis="0 1 0"/>
    <inertial pos="0 0 0" mass="20" diaginertia="2 4 2"/></body></body></body>
    </worldbody><actuator><velocity name="carriage" joint="carriage_x" kv="{kv}"/>
    <velocity name="spin" joint="spin" kv="{kv}"/></actuator></mujoco>"""


def test_the_signed_slip_is_the_driven_and_the_braked_slip_above_the_floor():
    rim = np.array([12.5, 10.0, 8.0, 0.0, -12.5, 3.0])
    v = np.array([10.0, 10.0, 10.0, 10.0, -10.0, 0.0])
    i, s = signed_slip(rim, v, 1.0)
    driven = 1.0 - v[0] / rim[0]  # 1 - v / (omega R)
    braked = rim[2] / v[2] - 1.0  # omega R / v - 1
    assert i[0] == pytest.approx(driven, abs=1e-15)
    assert i[1] == 0.0
    assert i[2] == pytest.approx(braked, abs=1e-15)
    assert i[3] == -1.0  # locked wheel
    assert i[4] == pytest.approx(driven) and s[4] == -1.0  # reversing: the mirror
    assert i[5] == 1.0  # spinning in place
    # Below the floor the slip stays finite and goes to 0 with both speeds.
    i0, _ = signed_slip(np.array([0.0, 1e-12, 0.02]), np.array([0.0, 0.0, 0.01]), 1.0)
    assert np.all(np.isfinite(i0)) and i0[0] == 0.0 and abs(i0[1]) < 1e-11
    assert i0[2] == pytest.approx(0.01)  # (omega R - v) / v0
    w = speed_weight(np.array([0.0, 0.5, 3.0]), np.array([0.0, 0.2, 0.0]), 1.0)
    assert w.tolist() == [0.0, 0.5, 1.0]


def test_the_forward_axis_is_the_axle_across_the_normal():
    axle = np.array([[0.0, 1.0, 0.0], [0.0, np.cos(0.3), np.sin(0.3)]])
    f = forward_axis(axle, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(f, [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-15)
    n = np.array([-np.sin(0.1), 0.0, np.cos(0.1)])  # a grade rising along +x
    f = forward_axis(axle[:1], n)
    np.testing.assert_allclose(f, [[np.cos(0.1), 0.0, np.sin(0.1)]], atol=1e-15)


def test_point_velocity_is_mujocos_object_velocity():
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    data = mujoco.MjData(model)
    data.qvel[:] = [2.0, -0.3, 9.0]
    mujoco.mj_forward(model, data)
    b = model.body("wheel").id
    root = model.body_rootid[b]
    w, v = point_velocity(data.cvel[b], data.subtree_com[root], data.xipos[b])
    expected = np.zeros(6)  # [angular, linear] at the body's centre of mass
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, expected, 0)
    np.testing.assert_allclose(w, expected[:3], atol=1e-12)
    np.testing.assert_allclose(v, expected[3:], atol=1e-12)


def _steady(model, contact, v, slip, steps=2500):
    data = mujoco.MjData(model)
    omega = v / (R * (1.0 - slip))
    data.ctrl[:] = [v, omega]
    data.qvel[:] = [v, 0.0, omega]
    with contact.installed() as last:
        for _ in range(steps):
            mujoco.mj_step(model, data)
    return data, last[-1]


def test_the_forces_and_torque_land_on_the_carriage_and_the_motor():
    """Steady state: the carriage servo holds the drawbar pull, the spin servo T."""
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    contact = SoilContact(model, [Wheel("wheel", "spin", Tire())])
    data, step = _steady(model, contact, 3.0, 0.2)
    s = step.state
    # Newton per body at rest relative to the carriage: the servos' forces
    # balance the wheel's, to the settling left after 2.5 s (1e-6 of W).
    assert -data.actuator_force[0] == pytest.approx(
        float(s.drawbar_pull[0, 0]), rel=1e-5
    )
    assert data.actuator_force[1] == pytest.approx(float(s.torque[0, 0]), rel=1e-5)
    # Vertically the dead load, to the slide damper's share of a slow settling
    # (2e-5 m/s at 20 kN s/m is 0.4 N, 1e-4 of W).
    assert float(s.load[0, 0]) == pytest.approx(489 * 9.81, rel=1e-3)
    # The state solved is the single-wheel calculation at that slip and gap,
    # to the root finds' tolerance (1e-6 of the load; the plugin's are warm).
    soil = Soil.michigan_sandy_loam(15.0)
    ref = solve_gap(step.gap, Tire(slip=float(step.slip[0, 0])), soil, 250e3)
    assert float(s.drawbar_pull[0, 0]) == pytest.approx(
        float(ref.drawbar_pull[0, 0]), rel=1e-5
    )
    # The slip reached is the one the servos set (the servo error is T / kv).
    assert float(step.slip[0, 0]) == pytest.approx(0.2, abs=1e-3)


def test_rk4_and_euler_reach_the_same_steady_state():
    """The contact at every RK4 stage (installed as the control callback)."""
    states = []
    for integrator in ("implicitfast", "RK4"):
        # RK4 is explicit in the servos: gains RK4 keeps stable at 1 ms
        # (kv dt / J = 0.5 on the spin), the same in both runs.
        model = mujoco.MjModel.from_xml_string(_wheel_xml(integrator, kv=2e3))
        contact = SoilContact(model, [Wheel("wheel", "spin", Tire())])
        data, step = _steady(model, contact, 3.0, 0.2, steps=4000)
        states.append(
            [float(step.slip[0, 0]), float(step.state.drawbar_pull[0, 0]),
             float(data.actuator_force[1])]
        )  # fmt: skip
    # The same steady state: slip (soft servos lag by T / kv, alike in
    # both), drawbar pull and motor torque, to the settling left after 4 s.
    np.testing.assert_allclose(states[0], states[1], rtol=1e-4)


@pytest.mark.parametrize("method", ["direct", "table"])
def test_lock_step_copies_equal_single_runs_bit_for_bit(method):
    """Copies of different soils (direct), or of one (one slip table for all)."""
    model = mujoco.MjModel.from_xml_string(_wheel_xml(kv=1e5))
    moistures = (10.0, 20.0) if method == "direct" else (15.0, 15.0)
    soils = [Soil.michigan_sandy_loam(m) for m in moistures]
    speeds = [2.0, 4.0]
    singles = []
    for soil, v in zip(soils, speeds, strict=True):
        contact = SoilContact(model, [Wheel("wheel", "spin")], soil=soil, method=method)
        data = mujoco.MjData(model)
        data.ctrl[:] = [v, v / (R * 0.8)]
        data.qvel[:] = [v, 0.0, v / (R * 0.8)]
        for _ in range(200):
            mujoco.mj_step1(model, data)
            contact.step(data_arrays(data))
            mujoco.mj_step2(model, data)
        singles.append(data.qpos.copy())
    batch = mujoco.batch.Batch(model, 2, nthread=1, persistent=True)
    qvel, ctrl, qpos = batch.bind("qvel"), batch.bind("ctrl"), batch.bind("qpos")
    for i, v in enumerate(speeds):
        qvel[i] = [v, 0.0, v / (R * 0.8)]
        ctrl[i] = [v, v / (R * 0.8)]
    stacked = Soil.michigan_sandy_loam(np.array(moistures)[:, None])
    contact = SoilContact(model, [Wheel("wheel", "spin")], soil=stacked, method=method)
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
    arrays = batch_arrays(batch)
    for k in range(200):
        contact.step(arrays)
        if k < 199:
            batch.step(stage=mujoco.mjtStage.mjSTAGE_VEL)
    batch.step(stage=mujoco.mjtStage.mjSTAGE_VEL)  # the last mj_step2 (and a step1)
    np.testing.assert_array_equal(qpos[0], singles[0])
    np.testing.assert_array_equal(qpos[1], singles[1])


def test_on_a_grade_the_load_acts_along_the_normal_and_the_pull_along_the_slope():
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    grade = 0.2
    contact = SoilContact(model, [Wheel("wheel", "spin")], grade=grade)
    data = mujoco.MjData(model)
    data.qpos[1] = -0.05  # the wheel into the ground
    data.qvel[:] = [3.0, 0.0, 3.0 / (R * 0.8)]
    mujoco.mj_forward(model, data)
    step = contact.step(data_arrays(data))
    b = model.body("wheel").id
    force = data.xfrc_applied[b, :3]
    alpha = np.arctan(grade)
    n = np.array([-np.sin(alpha), 0.0, np.cos(alpha)])
    t = np.array([np.cos(alpha), 0.0, np.sin(alpha)])
    s = step.state
    assert force @ n == pytest.approx(float(s.load[0, 0]), rel=1e-12)
    assert force @ t == pytest.approx(float(s.drawbar_pull[0, 0]), rel=1e-12)
    np.testing.assert_allclose(
        data.xfrc_applied[b, 3:], [0.0, -float(s.torque[0, 0]), 0.0], rtol=1e-12
    )
    # The gap is the overlap normal to the slope: R - (Z - h) cos(alpha).
    z, x = data.xipos[b, 2], data.xipos[b, 0]
    assert float(step.gap[0, 0]) == pytest.approx(
        R - (z - grade * x) * np.cos(alpha), rel=1e-12
    )


def test_per_region_soils_are_read_under_each_wheel():
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    wet, dry = Soil.michigan_sandy_loam(25.0), Soil.michigan_sandy_loam(5.0)
    contact = SoilContact(
        model,
        [Wheel("wheel", "spin")],
        soil=[dry, wet],
        regions=lambda x, y: (x > 1.0).astype(int),
    )
    alone = SoilContact(model, [Wheel("wheel", "spin")], soil=wet, method="direct")
    data = mujoco.MjData(model)
    data.qpos[:2] = [2.0, -0.05]
    data.qvel[:] = [3.0, 0.0, 7.5]
    mujoco.mj_forward(model, data)
    a = contact.step(data_arrays(data)).state
    b = alone.step(data_arrays(data)).state
    assert float(a.sinkage[0, 0]) == float(b.sinkage[0, 0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wheels": [Wheel("wheel_x", "spin")]}, "wheels[0].body names no body of the model; got 'wheel_x'"),
        ({"wheels": [Wheel("wheel", "nope")]}, "wheels[0].spin_joint names no joint of the model"),
        ({"wheels": [Wheel("wheel", "load_z")]}, "wheels[0].spin_joint must be a hinge"),
        ({"wheels": [Wheel("axle", "spin")]}, "must be a joint of the wheel body 'axle'"),
        ({"grade": 1.5}, "grade must be in [-1, 1]; got 1.5"),
        ({"speed_floor": 0.0}, "speed_floor must be > 0 m/s"),
        ({"soil": [Soil.michigan_sandy_loam(15.0)] * 2}, "must hold one soil per wheel (1); got 2"),
    ],
)  # fmt: skip
def test_bad_plugin_inputs_are_refused_naming_them(kwargs, message):
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    kwargs = {"wheels": [Wheel("wheel", "spin")], **kwargs}
    with pytest.raises(InputError) as info:
        SoilContact(model, **kwargs)
    assert message in str(info.value)


def test_a_negative_tire_stiffness_is_refused():
    with pytest.raises(InputError, match=r"wheel.tire_stiffness must be > 0 N/m"):
        Wheel("wheel", "spin", tire_stiffness=-1.0)


def test_one_contact_at_a_time_is_installed():
    model = mujoco.MjModel.from_xml_string(_wheel_xml())
    a = SoilContact(model, [Wheel("wheel", "spin")])
    b = SoilContact(model, [Wheel("wheel", "spin")])
    refused = pytest.raises(RuntimeError, match="another SoilContact is installed")
    with a.installed(), refused, b.installed():
        pass
    assert mujoco.get_mjcb_control() is None
    data = mujoco.MjData(model)
    data.qpos[1] = -0.05  # in the ground: a load
    with b.installed():  # free again once the first left
        mujoco.mj_forward(model, data)
        assert data.xfrc_applied[model.body("wheel").id, 2] > 0.0
    assert not data.xfrc_applied.any()  # no stale soil force after the block


def test_the_compiled_step_is_the_numpy_step():
    """The compiled kinematics and forces against numpy's, on a moving wheel."""
    model = mujoco.MjModel.from_xml_string(_wheel_xml(pitch=0.1))
    datas = []
    for compiled in (False, True):
        contact = SoilContact(model, [Wheel("wheel", "spin")], grade=0.15,
                              compiled=compiled, method="direct")  # fmt: skip
        data = mujoco.MjData(model)
        data.qpos[:] = [0.3, -0.04, 0.2]
        data.qvel[:] = [2.0, -0.1, 3.1]
        mujoco.mj_forward(model, data)
        step = contact.step(data_arrays(data))
        datas.append((data.xfrc_applied.copy(), step))
    (f0, s0), (f1, s1) = datas
    np.testing.assert_allclose(f1, f0, rtol=1e-12, atol=1e-9)
    for name in ("slip", "spin_rate", "ground_speed", "gap", "weight", "direction"):
        np.testing.assert_allclose(getattr(s1, name), getattr(s0, name), rtol=1e-12)


def test_the_compiled_heights_are_the_heightfields(monkeypatch):
    from terramech.plugin import CopiesTerrain
    from terramech.vehicle.terrain import Sinusoidal, heightfield

    hf = heightfield(Sinusoidal(), x_range=(0.0, 5.0), y_range=(-2.0, 2.0))
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 5.5, (6, 4))  # some off the grid
    y = rng.uniform(-1.5, 1.5, (6, 4))
    fast = CopiesTerrain([hf] * 6)
    h_fast = fast.height(x, y)
    monkeypatch.setattr(_contact_kernel, "AVAILABLE", False)
    slow = CopiesTerrain([hf] * 6)
    h_slow = slow.height(x, y)
    np.testing.assert_allclose(h_fast, h_slow, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fast.off, slow.off)
    assert fast.off.any() and not fast.off.all()


def _copies_on_two_grids():
    """Four copies of the wheel: two heightfields, one copy off its grid."""
    from terramech.plugin import CopiesTerrain
    from terramech.vehicle.terrain import Sinusoidal, heightfield

    model = mujoco.MjModel.from_xml_string(_wheel_xml(pitch=0.05))
    near = heightfield(Sinusoidal(), x_range=(-2.0, 8.0), y_range=(-1.0, 1.0))
    far = heightfield(Sinusoidal(amplitude=0.08, wavelength_x=3.0),
                      x_range=(-2.0, 8.0), y_range=(-1.0, 1.0))  # fmt: skip
    terrain = CopiesTerrain([near, near, far, far])
    batch = mujoco.batch.Batch(model, 4, nthread=1, persistent=True)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    qpos[:] = [
        [0.3, -0.04, 0.2],
        [1.1, -0.3, 0.0],
        [2.0, -0.02, 1.0],
        [9.0, -0.05, 0.0],
    ]
    qvel[:] = [[2.0, -0.1, 3.1], [0.4, 0.0, 0.0], [5.0, 0.2, 9.0], [1.0, 0.0, 2.0]]
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
    return model, terrain, batch


@pytest.mark.parametrize("grade", [0.0, 0.12])
def test_the_fused_step_is_the_step_in_parts(grade):
    """One compiled call against the compiled parts and numpy, every output.

    Copy 1's wheel is 0.3 m deep, past the slip table (a direct solve, then
    its forces again), copy 3 is off its grid, copy 2 is not active.
    """
    model, terrain, batch = _copies_on_two_grids()
    arrays = batch_arrays(batch)
    active = np.array([True, True, False, True])
    runs = {}
    for kind in ("fused", "parts", "numpy"):
        contact = SoilContact(model, [Wheel("wheel", "spin")], terrain=terrain,
                              grade=grade, compiled=kind != "numpy")  # fmt: skip
        assert contact._fused == (kind != "numpy")  # one table, heightfields
        contact._fused = kind == "fused"  # "parts": the compiled loops one by one
        arrays["xfrc_applied"][:] = 0.0
        arrays["xfrc_applied"][:, model.body("wheel").id] = np.nan  # all written
        step = contact.step(arrays, active)
        runs[kind] = (step, arrays["xfrc_applied"].copy(), terrain.off.copy())
        if kind == "fused":  # the case is what the docstring says
            table = contact._slip_table()
            _, _, answered, _, _ = table.lookup(step.gap, step.slip)
            assert not answered[0, 1, 0] and answered[0, [0, 2], 0].all()
    fused, xfrc, off = runs["fused"]
    np.testing.assert_array_equal(off, [False, False, False, True])
    assert not xfrc[2].any()  # the inactive copy feels nothing
    for kind, tol in (("parts", 1e-13), ("numpy", 1e-12)):
        # The same arithmetic: parts and fused run the same compiled loops
        # (1e-13 leaves room for a compiler's reordering); numpy's
        # logarithm and trigonometry are other libraries' (1e-12, as above).
        step, xfrc_k, off_k = runs[kind]
        np.testing.assert_allclose(xfrc, xfrc_k, rtol=tol, atol=1e-9)
        np.testing.assert_array_equal(off, off_k)
        for name in ("slip", "spin_rate", "ground_speed", "gap", "terrain_height",
                     "weight", "direction", "longitudinal", "centre"):  # fmt: skip
            np.testing.assert_allclose(getattr(fused, name), getattr(step, name),
                                       rtol=tol, atol=1e-12, err_msg=name)  # fmt: skip
        for name, value in fused.state.as_dict().items():
            np.testing.assert_allclose(value, getattr(step.state, name), rtol=1e-9,
                                       atol=1e-9, err_msg=name)  # fmt: skip
        assert fused.sound == step.sound
        np.testing.assert_array_equal(fused.failed(), step.failed())
