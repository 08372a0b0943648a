"""The hand-coded 7-DOF ODE, and the MuJoCo car against it."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from terramech.vehicle import (
    Bumps,
    Flat,
    Run,
    Sinusoidal,
    Vehicle,
    rest_state,
    run_heightfield,
)
from terramech.vehicle.ode import mass_stiffness, simulate_ode
from terramech.vehicle.simulate import simulate
from terramech.wheel import Mode, RigidGround, SoilGround

#: MuJoCo against the ODE: the issue's bound, as a share of peak-to-peak.
AGREEMENT = 0.02


@pytest.mark.parametrize("ground", [RigidGround(), SoilGround()], ids=["rigid", "soil"])
def test_rest_on_flat_ground(ground):
    r = simulate_ode(Flat(), ground=ground, run=Run(duration=1.0))
    # The small-angle rest is exact; what moves is the root finds' 1e-6
    # relative load tolerance (and nothing at all on hard ground).
    for name, x in r.dofs().items():
        assert np.abs(x - x[0]).max() < 1e-7, name


def _agreement(terrain, vehicle, run):
    hf = run_heightfield(terrain, vehicle, run)
    mj = simulate(hf, vehicle=vehicle, run=run)
    ode = simulate_ode(hf, vehicle=vehicle, run=run, rtol=1e-5)
    errors = {
        name: np.abs(x - ode.dofs()[name]).max() / np.ptp(ode.dofs()[name])
        for name, x in mj.dofs().items()
    }
    return mj, ode, errors


@pytest.mark.parametrize("speed", [20.0, 10.0])
def test_mujoco_agrees_with_ode_sinusoidal_heavy_cargo(speed):
    # 1 s at 20 m/s and 1.5 s at 10 m/s cover 20 m and 15 m, over a wave
    # length of 12 m: every DOF swings through its range (the full 5 s runs
    # give 0.65 % and 0.99 %; see the issue report).
    run = Run(speed=speed, duration=20.0 / speed if speed > 15 else 1.5)
    mj, ode, errors = _agreement(Sinusoidal(), Vehicle(cargo_mass=2000.0), run)
    assert max(errors.values()) < AGREEMENT, errors
    # Same rigid/flexible pattern, sample by sample, but for a few samples at
    # the switch (2 %).
    assert (mj.wheel.mode != ode.wheel.mode).mean() < 0.02


def test_mujoco_agrees_with_ode_bumps_mr_damper():
    # From 3 m before the left bump until the rear wheels leave the right one.
    run = Run(speed=10.0, duration=1.6, start_x=7.0)
    mj, ode, errors = _agreement(Bumps(), Vehicle(damper="mr"), run)
    assert max(errors.values()) < AGREEMENT, errors
    # Both lift the left wheels off behind the bump, with zero forces there.
    for r in (mj, ode):
        airborne = r.wheel.mode == Mode.AIRBORNE
        assert airborne[:, 0].any()
        assert np.all(r.wheel.load[airborne] == 0.0)
        assert np.all(np.isfinite(r.wheel.load))


def test_linear_limit_natural_frequencies():
    """Small oscillations run at the eigenfrequencies of K and M, uncoupled."""
    vehicle, ground = Vehicle(damping=0.0), RigidGround()
    M, K = mass_stiffness(vehicle)
    omega2, modes = scipy.linalg.eigh(K, M)  # M-orthonormal mode shapes
    frequency = np.sqrt(omega2) / (2 * np.pi)
    rest, _ = rest_state(vehicle, ground, np.zeros(4))
    for k in (0, 1, 2, 3, 6):  # heave-pitch, pitch-heave, roll, two wheel hops
        shape = modes[:, k] / np.abs(modes[:, k]).max()
        y0 = rest.copy()
        y0[:7] += 1e-4 * shape  # 0.1 mm: k3 u^2 / k2 ~ 3e-7, linear
        run = Run(speed=0.0, duration=3.0 / frequency[k])
        for sim, kwargs in (
            (simulate, {}),
            (simulate_ode, {"rtol": 1e-9, "atol": 1e-13}),
        ):
            r = sim(
                Flat(),
                vehicle=vehicle,
                ground=ground,
                run=run,
                initial_state=y0,
                **kwargs,
            )
            q = np.column_stack([r.heave, r.pitch, r.roll, r.bounce]) - rest[:7]
            eta = q @ M @ modes  # modal coordinates
            main = eta[:, k]
            sign = np.sign(main)
            i = np.flatnonzero(sign[:-1] * sign[1:] < 0)
            crossing = r.time[i] - main[i] * (r.time[i + 1] - r.time[i]) / (
                main[i + 1] - main[i]
            )
            measured = (crossing.size - 1) / (2 * (crossing[-1] - crossing[0]))
            # Semi-implicit Euler shifts a frequency by (omega dt)^2 / 24:
            # 2e-4 at 11 Hz with 1 ms; the ODE is exact to its tolerance.
            tol = 5e-4 if sim is simulate else 1e-6
            assert measured == pytest.approx(frequency[k], rel=tol), (sim.__name__, k)
            # No energy leaks into the other modes (the tree adds no
            # couplings): under 0.5 % of the amplitude (MuJoCo's tilting
            # slides couple at second order).
            leak = np.abs(np.delete(eta, k, axis=1)).max() / abs(main[0])
            assert leak < (5e-3 if sim is simulate else 1e-5), (sim.__name__, k)


def test_tolerance_refinement_changes_little():
    run = Run(speed=20.0, duration=0.5)
    hf = run_heightfield(Sinusoidal(), Vehicle(), run)
    coarse = simulate_ode(hf, ground=RigidGround(), run=run, rtol=1e-5)
    fine = simulate_ode(hf, ground=RigidGround(), run=run, rtol=1e-7, atol=1e-11)
    for name, x in coarse.dofs().items():
        # The default-ish tolerance is 1e-4 of peak-to-peak from converged.
        assert np.abs(x - fine.dofs()[name]).max() < 1e-4 * np.ptp(x), name


def test_two_identical_runs_are_identical():
    kwargs = dict(
        ground=RigidGround(), vehicle=Vehicle(damper="mr"), run=Run(duration=0.3)
    )
    a, b = simulate_ode(Sinusoidal(), **kwargs), simulate_ode(Sinusoidal(), **kwargs)
    for name, x in a.dofs().items():
        np.testing.assert_array_equal(x, b.dofs()[name], err_msg=name)


def test_errors_name_the_input():
    with pytest.raises(ValueError, match="method must be one of RK45"):
        simulate_ode(Flat(), method="Euler", run=Run(duration=0.01))
    with pytest.raises(ValueError, match=r"initial_state must have shape \(14,\)"):
        simulate_ode(Flat(), initial_state=np.zeros(3), run=Run(duration=0.01))
