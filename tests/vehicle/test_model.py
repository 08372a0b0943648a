"""The shipped MJCF: structure, parameters by name, springs, keyframe, warnings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from terramech import mjcf
from terramech.vehicle import GRAVITY, WHEELS, Vehicle, rest_state
from terramech.vehicle.model import apply_vehicle, load_model
from terramech.wheel import RigidGround

DOFS = ["heave", "pitch", "roll", *(f"suspension_{w}" for w in WHEELS)]


@pytest.fixture(scope="module", params=["car.xml", "scene.xml"])
def model(request) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(mjcf.path(request.param)))


def _names(model, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) for i in range(count)]


def test_exactly_seven_named_dofs(model):
    assert model.nq == model.nv == 7
    assert _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt) == DOFS
    # qpos order is the table's order in mjcf/README.md.
    assert [model.joint(n).qposadr[0] for n in DOFS] == list(range(7))


def test_every_element_is_named(model):
    kinds = {
        mujoco.mjtObj.mjOBJ_BODY: model.nbody,
        mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
        mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
        mujoco.mjtObj.mjOBJ_CAMERA: model.ncam,
        mujoco.mjtObj.mjOBJ_LIGHT: model.nlight,
        mujoco.mjtObj.mjOBJ_MATERIAL: model.nmat,
        mujoco.mjtObj.mjOBJ_KEY: model.nkey,
    }
    for obj, count in kinds.items():
        names = _names(model, obj, count)
        # body 0 is MuJoCo's world body, named "world".
        assert all(names), (obj, names)
        assert len(set(names)) == len(names)
    assert model.ncam >= 2
    assert "home" in _names(model, mujoco.mjtObj.mjOBJ_KEY, model.nkey)


def test_no_contacts_and_massless_visuals(model):
    assert np.all(model.geom_contype == 0)
    assert np.all(model.geom_conaffinity == 0)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    # The masses are exactly the <inertial> ones of docs/model.md §8.
    assert model.body("chassis").mass[0] == 1600.0
    np.testing.assert_array_equal(
        model.body("chassis").inertia, [600.0, 2400.0, 2800.0]
    )
    for w in WHEELS:
        assert model.body(f"wheel_{w}").mass[0] == 60.0
    assert model.body("carrier").mocapid[0] >= 0


def test_xml_numbers_are_the_default_vehicle():
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("car.xml")))
    vehicle = Vehicle()
    ref, poly = vehicle.spring_polynomial()
    for i, w in enumerate(WHEELS):
        joint = model.joint(f"suspension_{w}")
        # The XML holds 12 significant digits.
        np.testing.assert_allclose(joint.stiffness[0], poly[i, 0], rtol=1e-11)
        np.testing.assert_allclose(joint.stiffnesspoly, poly[i, 1:], rtol=1e-11)
        np.testing.assert_allclose(joint.qpos_spring[0], ref[i], rtol=1e-11)
        assert model.dof_damping[joint.dofadr[0]] == vehicle.damping
        np.testing.assert_allclose(
            model.body(f"wheel_{w}").pos,
            [vehicle.corner_x()[i], vehicle.corner_y()[i], 0.0],
            rtol=0,
            atol=0,
        )


@pytest.mark.parametrize("cargo", [0.0, 2000.0])
def test_spring_polynomial_is_the_preloaded_cubic(cargo):
    """MuJoCo's qfrc_spring on each slide equals -(F0 + k2 u + k3 u^3)."""
    vehicle = Vehicle(cargo_mass=cargo)
    model = load_model(vehicle)
    data = mujoco.MjData(model)
    slides = [model.joint(f"suspension_{w}") for w in WHEELS]
    for u in (-0.08, -0.01, 0.0, 0.02, 0.1):
        data.qpos[:] = 0.0
        data.qpos[model.joint("heave").qposadr[0]] = 0.5
        for j in slides:
            data.qpos[j.qposadr[0]] = u
        mujoco.mj_forward(model, data)
        expected = -vehicle.spring_force(np.full(4, u))
        got = data.qfrc_spring[[j.dofadr[0] for j in slides]]
        # Rounding of a cubic expanded about another point: ~1e-12 relative.
        np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_apply_vehicle_by_name():
    vehicle = Vehicle(
        cargo_mass=2000.0,
        unsprung_mass=80.0,
        pitch_inertia=2500.0,
        cg_to_front_axle=1.3,
        damping=2000.0,
    )
    model = load_model()
    apply_vehicle(model, vehicle)
    assert model.body("chassis").mass[0] == 3600.0
    # Cargo is a point mass at the centre of mass: inertias unchanged.
    np.testing.assert_array_equal(model.body("chassis").inertia[:2], [600.0, 2500.0])
    assert model.body("wheel_fl").mass[0] == 80.0
    assert model.body("wheel_fr").pos[0] == 1.3
    assert model.dof_damping[model.joint("suspension_rr").dofadr[0]] == 2000.0
    # mj_setConst ran: the subtree mass follows.
    assert model.body_subtreemass[model.body("chassis").id] == pytest.approx(3600 + 320)


def test_apply_vehicle_refuses_arrays():
    with pytest.raises(ValueError, match=r"vehicle\.tire_stiffness|vehicle\.damping"):
        apply_vehicle(load_model(), Vehicle(damping=np.array([1000.0, 2000.0])))


def test_home_keyframe_is_rest_on_hard_ground():
    """With the tire loads of the hard ground applied, home does not move."""
    model = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    y0, _ = rest_state(Vehicle(), RigidGround(), np.zeros(4))
    # The keyframe's 12 digits; the MuJoCo rest differs from the small-angle
    # one by the slide tilt (~1e-8 m on hard ground).
    np.testing.assert_allclose(data.qpos[:3], y0[:3], rtol=0, atol=1e-8)
    wheels = [model.body(f"wheel_{w}").id for w in WHEELS]
    for _ in range(500):
        mujoco.mj_step1(model, data)
        gap = 0.0 - (data.xipos[wheels, 2] - 0.5)
        data.xfrc_applied[wheels, 2] = 250_000.0 * np.maximum(gap, 0.0)
        mujoco.mj_step2(model, data)
    home = model.key("home").qpos
    # 12-digit keyframe plus the tilt: the car stays within 1e-7 m.
    np.testing.assert_allclose(data.qpos, home, rtol=0, atol=1e-7)
    assert all(w.number == 0 for w in data.warning)


def test_static_loads_balance_gravity():
    v = Vehicle(cargo_mass=2000.0)
    f0 = v.static_suspension_loads()
    assert f0.sum() == pytest.approx(3600.0 * GRAVITY, rel=1e-14)
    # No pitch moment: a F_front = b F_rear, summed over both sides.
    assert f0[0] * 1.2 == pytest.approx(f0[2] * 1.4, rel=1e-14)


def test_scene_steps_without_warnings():
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("scene.xml")))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    assert data.ncon == 0
    # Nothing holds the car up: its centre of mass falls freely (no contacts
    # at all). Euler integrates a constant acceleration's velocity exactly.
    mujoco.mj_forward(model, data)  # after mj_step the kinematics are stale
    mujoco.mj_subtreeVel(model, data)
    fall = data.subtree_linvel[model.body("chassis").id, 2]
    assert fall == pytest.approx(-GRAVITY * 100 * model.opt.timestep, rel=1e-9)
