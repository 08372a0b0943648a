"""Copies run in C (the coupling as MuJoCo's compiled control callback).

The oracle is the Python loop of the same batch (``compiled=False``), which
uses the same compiled table lookup: every array must be equal bit for bit,
every message and stop the same, with healthy copies, copies that fail
(MuJoCo resets one, a root find fails in another), the MR damper, the wheels
the table leaves to Python's direct solve, several threads, and RK4 (whose
oracle is the single RK4 run, the batch loop cannot run RK4).
"""

from __future__ import annotations

import ctypes
import threading

import mujoco
import mujoco.batch
import numpy as np
import pytest

from terramech import callbacks
from terramech.errors import InputError
from terramech.vehicle import _callback_kernel as kernel
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.data_layout import POINTER_FIELDS, layout
from terramech.vehicle.model import load_model
from terramech.vehicle.params import Vehicle
from terramech.vehicle.run import Run, run_heightfield
from terramech.vehicle.simulate import simulate
from terramech.vehicle.terrain import Sinusoidal
from terramech.wheel.ground import SoilGround
from terramech.wheel.soil import Soil
from terramech.wheel.table import WheelTable

HF = run_heightfield(Sinusoidal(), Vehicle(cargo_mass=2000.0), Run(duration=0.35))
# Failures found by scanning the spring on soil: at 1e16 N/m MuJoCo resets
# the copy a step in (a huge acceleration), at 1e9 N/m the wheel's root find
# fails first (bottomed out) at 2 ms.
RESET, NOT_CONVERGED = Vehicle(spring_stiffness=1e16), Vehicle(spring_stiffness=1e9)


def _equal(a, b) -> None:
    """Two CopiesResults: every array bit for bit, the same messages."""
    assert a.messages == b.messages
    for name, x in a.arrays().items():
        np.testing.assert_array_equal(b.arrays()[name], x, err_msg=name)


@pytest.mark.parametrize("nthread", [1, 3])
@pytest.mark.parametrize("every", [1, 4])
def test_the_batch_in_c_is_the_python_loop(every, nthread):
    vehicles = [Vehicle(), RESET, Vehicle(cargo_mass=800.0), NOT_CONVERGED]
    run = Run(duration=0.05)
    copies = [Copy(HF, v, SoilGround(), run) for v in vehicles]
    loop = simulate_copies(copies, every=every, compiled=False)
    in_c = simulate_copies(copies, every=every, nthread=nthread, compiled=True)
    _equal(loop, in_c)
    assert in_c.complete.tolist() == [True, False, True, False]
    assert in_c.messages[1].startswith("MuJoCo reset the simulation at t = 0.001 s")
    assert "did not converge" in in_c.messages[3]
    # Stopped before steps 1 and 2: samples at steps 0 and (every 1) 1 kept.
    full = -(-51 // every)
    assert in_c.n_valid.tolist() == [full, 1, full, -(-2 // every)]


def test_the_mr_damper_in_c_is_the_python_loop():
    run = Run(duration=0.2)
    mr = [Vehicle(damper="mr", cargo_mass=m) for m in (0.0, 900.0)]
    copies = [Copy(HF, v, SoilGround(), run) for v in mr]
    _equal(simulate_copies(copies, compiled=False), simulate_copies(copies))


def test_the_wheels_the_table_leaves_are_solved_as_in_the_loop(monkeypatch):
    """4 t of cargo on dry soil: some steps leave a wheel to the direct solve.

    Python solves them inside the callback, one copy's wheels at a time, with
    the last step's states as the warm start: the same numbers as the loop.
    """
    left = []
    complete = WheelTable.complete

    def counting(self, gap, values, codes, flags, warm_start=None, base=None):
        left.append(int(np.count_nonzero(~flags[0])))
        return complete(self, gap, values, codes, flags, warm_start, base)

    monkeypatch.setattr(WheelTable, "complete", counting)
    run = Run(duration=0.3, speed=20.0)
    copies = [
        Copy(HF, Vehicle(cargo_mass=m), SoilGround(soil=Soil.michigan_sandy_loam(0.0)),
             run)
        for m in (4000.0, 2000.0)
    ]  # fmt: skip
    loop = simulate_copies(copies, every=3, compiled=False)
    n_loop, left[:] = sum(left), []
    in_c = simulate_copies(copies, every=3, nthread=2)
    assert sum(left) == n_loop >= 50  # the same wheel-steps, one copy at a time
    assert max(left) <= 4
    _equal(loop, in_c)
    assert in_c.complete.all()


@pytest.mark.parametrize("damper", ["linear", "mr"])
def test_an_rk4_batch_is_its_single_runs(damper):
    """The callback at every stage: each copy is the single RK4 run, bit for bit."""
    run = Run(duration=0.3, timestep=5e-3, integrator="rk4")
    vehicles = [Vehicle(damper=damper), Vehicle(damper=damper, cargo_mass=700.0)]
    out = simulate_copies([Copy(HF, v, SoilGround(), run) for v in vehicles],
                          every=2, nthread=2)  # fmt: skip
    for i, v in enumerate(vehicles):
        single = simulate(HF, vehicle=v, run=run)
        for name in ("heave", "pitch", "roll", "bounce", "compression"):
            np.testing.assert_array_equal(
                out.arrays()[name][i], getattr(single, name)[::2]
            )
        np.testing.assert_array_equal(out.wheel["load"][i], single.wheel.load[::2])
        np.testing.assert_array_equal(out.wheel["mode"][i], single.wheel.mode[::2])


def test_an_rk4_copy_that_fails_stops_where_its_single_run_stops():
    run = Run(duration=0.05, timestep=1e-3, integrator="rk4")
    out = simulate_copies([Copy(HF, v, SoilGround(), run) for v in (Vehicle(), RESET)])
    single = simulate(HF, vehicle=RESET, run=run, raise_on_failure=False)
    assert out.complete.tolist() == [True, False]
    assert out.messages[1] == single.message
    n = single.heave.size
    assert out.n_valid[1] == n
    np.testing.assert_array_equal(out.heave[1, :n], single.heave)


def test_batches_in_two_threads_share_the_callback_and_their_numbers():
    """Two studies' chunks at once (a thread executor): each as it is alone."""
    run = Run(duration=0.1)
    groups = [
        [Copy(HF, Vehicle(cargo_mass=m), SoilGround(), run) for m in (0.0, 500.0)],
        [Copy(HF, v, SoilGround(), run) for v in (Vehicle(), RESET)],
    ]
    alone = [simulate_copies(g, nthread=2) for g in groups]
    out: list = [None, None]

    def work(i: int) -> None:
        out[i] = simulate_copies(groups[i], nthread=2)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, out, strict=True):
        _equal(a, b)
    assert mujoco.get_mjcb_control() is None


def test_the_layout_points_at_the_fields_of_a_cars_data():
    model = load_model()
    data = mujoco.MjData(model)
    found = layout()
    assert model.nuserdata == len(kernel.USERDATA)
    for name in POINTER_FIELDS:
        word = ctypes.c_uint64.from_address(data._address + found.offset(name)).value
        assert word == getattr(data, name).ctypes.data, name
    count = ctypes.c_int32.from_address(model._address + found.nuserdata).value
    assert count == model.nuserdata


def test_data_not_marked_as_a_copy_of_ours_is_left_alone():
    """Another model, and our own car unmarked, step alike with the callback in."""
    _, function = kernel.callback(layout())
    other = mujoco.MjModel.from_xml_string(
        '<mujoco><size nuserdata="5"/><worldbody><body><joint type="slide"/>'
        '<geom size=".1" mass="1"/></body></worldbody></mujoco>'
    )
    for model in (other, load_model()):
        plain, called = mujoco.MjData(model), mujoco.MjData(model)
        plain.userdata[:] = called.userdata[:] = [1.0, 0.0, 0.0, 0.0, 0.0]
        for _ in range(20):
            mujoco.mj_step(model, plain)
        with callbacks.shared(function):
            for _ in range(20):
                mujoco.mj_step(model, called)
        np.testing.assert_array_equal(called.qpos, plain.qpos)
        np.testing.assert_array_equal(called.xfrc_applied, plain.xfrc_applied)
    assert mujoco.get_mjcb_control() is None


def test_the_callback_is_shared_by_batches_and_refused_to_python_callbacks():
    _, function = kernel.callback(layout())
    with callbacks.shared(function):
        with callbacks.shared(function):  # a second batch (another thread)
            pass
        assert mujoco.get_mjcb_control() is not None  # still the first's
        refused = pytest.raises(InputError, match="mjcb_control is held by a compiled")
        with refused, callbacks.exclusive(lambda m, d: None, "an RK4 run"):
            pass
    assert mujoco.get_mjcb_control() is None
    with callbacks.exclusive(lambda m, d: None, "an RK4 run"):  # noqa: SIM117
        with pytest.raises(InputError, match="is held by an RK4 run"):
            with callbacks.shared(function):
                pass
    assert mujoco.get_mjcb_control() is None
