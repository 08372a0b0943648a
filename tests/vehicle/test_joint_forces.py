"""The tire loads as generalised forces (J^T F) against MuJoCo's own projection."""

import mujoco
import numpy as np
import pytest

from terramech import mjcf
from terramech.errors import InputError
from terramech.vehicle import joint_forces
from terramech.vehicle.joint_forces import LoadJacobian
from terramech.vehicle.model import CarModel


@pytest.fixture(scope="module")
def car():
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("scene.xml")))
    return model, CarModel.of(model)


def test_each_wheel_hangs_from_its_slide_the_roll_the_pitch_and_the_heave(car):
    model, names = car
    jac = LoadJacobian.of(model, names.wheel_bodies)
    kinds = {"heave": 0, "pitch": 1, "roll": 1}  # 1: a hinge
    for w, slide in enumerate(names.slide_dofs):
        chain = [int(d) for d in jac.dofs[w] if d >= 0]
        assert chain[0] == slide and jac.hinge[w, 0] == 0
        names_up = [model.joint(int(model.dof_jntid[d])).name for d in chain[1:]]
        assert names_up == ["roll", "pitch", "heave"]
        assert [int(h) for h in jac.hinge[w, 1:4]] == [kinds[n] for n in names_up]
    np.testing.assert_array_equal(jac.chain, np.arange(model.nv))


@pytest.mark.parametrize("implementation", ["numba", "numpy"])
def test_the_projection_is_mujocos_own(car, monkeypatch, implementation):
    """mj_applyFT of a vertical force at each wheel centre, in tilted and
    bounced poses: the same generalised forces to rounding (1e-13 of the
    largest; the sums are taken in another order)."""
    if implementation == "numpy":
        monkeypatch.setattr(joint_forces, "AVAILABLE", False)
    model, names = car
    data = mujoco.MjData(model)
    jac = LoadJacobian.of(model, names.wheel_bodies)
    rng = np.random.default_rng(5)
    for _ in range(20):
        data.qpos[:] = model.qpos0 + rng.normal(0.0, 0.08, model.nq)
        data.mocap_pos[names.carrier_mocap] = rng.uniform(-5.0, 5.0, 3)
        mujoco.mj_forward(model, data)  # mj_applyFT reads cdof and subtree_com
        load = rng.uniform(0.0, 2e4, (1, 4))
        load[0, rng.integers(4)] = 0.0  # a wheel in the air
        ours = np.full((1, model.nv), 123.0)  # every entry is written
        jac.apply(ours, load, data.xipos[None], data.xaxis[None], data.xanchor[None])
        theirs = np.zeros(model.nv)
        for w, b in enumerate(names.wheel_bodies):
            force = np.array([0.0, 0.0, load[0, w]])
            mujoco.mj_applyFT(model, data, force, np.zeros(3), data.xipos[b], b,
                              theirs)  # fmt: skip
        np.testing.assert_allclose(ours[0], theirs, rtol=0,
                                   atol=1e-13 * np.abs(theirs).max())  # fmt: skip


def test_the_compiled_and_numpy_projections_agree_bit_for_bit(car, monkeypatch):
    model, names = car
    data = mujoco.MjData(model)
    jac = LoadJacobian.of(model, names.wheel_bodies)
    rng = np.random.default_rng(6)
    n = 5
    xipos, xaxis, xanchor = (np.empty((n, k, 3)) for k in (model.nbody, model.njnt,
                                                            model.njnt))  # fmt: skip
    for c in range(n):
        data.qpos[:] = model.qpos0 + rng.normal(0.0, 0.05, model.nq)
        mujoco.mj_kinematics(model, data)
        xipos[c], xaxis[c], xanchor[c] = data.xipos, data.xaxis, data.xanchor
    load = rng.uniform(0.0, 2e4, (n, 4))
    compiled, plain = np.zeros((n, model.nv)), np.zeros((n, model.nv))
    jac.apply(compiled, load, xipos, xaxis, xanchor)
    monkeypatch.setattr(joint_forces, "AVAILABLE", False)
    jac.apply(plain, load, xipos, xaxis, xanchor)
    np.testing.assert_array_equal(compiled, plain)


def test_a_wheel_below_a_free_joint_is_refused():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body name='car'><freejoint/><geom size='.1'/>"
        "<body name='wheel'><joint type='hinge'/><geom size='.1'/></body>"
        "</body></worldbody></mujoco>"
    )
    with pytest.raises(InputError, match="FREE joint above wheel body"):
        LoadJacobian.of(model, [model.body("wheel").id])


@pytest.mark.parametrize("implementation", ["numba", "numpy"])
def test_wrenches_moved_to_the_joints_are_mujocos_projection(monkeypatch,
                                                             implementation):  # fmt: skip
    """The free car's soil wrenches (a force and a moment at each wheel
    centre): J^T into qfrc_applied, as mj_applyFT projects them, and the
    wheel rows of xfrc_applied emptied."""
    if implementation == "numpy":
        monkeypatch.setattr(joint_forces, "AVAILABLE", False)
    model = mujoco.MjModel.from_xml_path(str(mjcf.path("scene_drive.xml")))
    names = CarModel.of(model)
    data = mujoco.MjData(model)
    jac = LoadJacobian.of(model, names.wheel_bodies)
    assert jac.dofs.shape[1] == 6  # spin, slide, roll, pitch, heave, travel
    rng = np.random.default_rng(8)
    for _ in range(10):
        data.qpos[:] = model.qpos0 + rng.normal(0.0, 0.08, model.nq)
        mujoco.mj_forward(model, data)
        xfrc = np.zeros((1, model.nbody, 6))
        xfrc[0, names.wheel_bodies] = rng.normal(0.0, 5e3, (4, 6))
        xfrc[0, names.wheel_bodies[1]] = 0.0  # a wheel in the air
        theirs = np.zeros(model.nv)
        for b in names.wheel_bodies:
            mujoco.mj_applyFT(model, data, xfrc[0, b, :3], xfrc[0, b, 3:],
                              data.xipos[b], b, theirs)  # fmt: skip
        ours = np.full((1, model.nv), 7.0)
        jac.move_wrenches(ours, xfrc, data.xipos[None], data.xaxis[None],
                          data.xanchor[None])  # fmt: skip
        np.testing.assert_allclose(ours[0], theirs, rtol=0,
                                   atol=1e-12 * np.abs(theirs).max())  # fmt: skip
        assert not xfrc.any()
