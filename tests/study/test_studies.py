"""Lock-step runs of many model copies: exact against single runs, and PC against MC.

Durations are short: 0.3 s (300 steps) starts from rest, passes the initial
transient and (at 20 m/s, 6 m of a 12 m sine wave) both a load trough and
a load peak, where light-cargo wheels switch between rigid and flexible;
that is every code path the exactness tests need. The Monte Carlo
comparison runs 0.5 s, nearly a whole wavelength.
"""

from dataclasses import replace

import numpy as np
import pytest
import xarray as xr

from terramech.cli import main
from terramech.scenario import (
    ground_of,
    load_scenario,
    nominal,
    parse_scenario,
    scenario_at,
    scenario_heightfield,
)
from terramech.study import run_scenario, run_study
from terramech.vehicle.batch import Copy, simulate_copies
from terramech.vehicle.outputs import STATISTICS as OUTPUTS
from terramech.vehicle.simulate import simulate
from terramech.wheel import Mode, RigidGround, Soil, SoilGround

SHORT = 0.3


def _scenario(name: str, duration: float = SHORT):
    s = load_scenario(f"builtin:{name}")
    return replace(s, run=replace(s.run, duration=duration))  # as conftest's shortened


def _assert_same_run(copies_result, i, car_result):
    """Copy i of a lock-step result equals a simulate() result, bit for bit."""
    for name in ("heave", "pitch", "roll", "bounce", "compression", "terrain_height"):
        np.testing.assert_array_equal(
            getattr(copies_result, name)[i], getattr(car_result, name), err_msg=name
        )
    for name, array in copies_result.wheel.items():
        np.testing.assert_array_equal(
            array[i], getattr(car_result.wheel, name), err_msg=name
        )


@pytest.mark.parametrize(
    "name",
    ["set-c-light-20", "set-c-heavy-20", "bump-mr", "stochastic-terrain", "rigid"],
)
def test_one_copy_alone_is_the_deterministic_run_bit_for_bit(name):
    if name == "rigid":
        s = replace(
            _scenario("set-c-light-20"),
            soil=replace(_scenario("set-c-light-20").soil, name="rigid"),
        )
        assert isinstance(ground_of(s), RigidGround)
    else:
        s = _scenario(name)
    expected = run_scenario(s).result
    copy = Copy(scenario_heightfield(s), s.vehicle, ground_of(s), s.run)
    out = simulate_copies([copy])
    assert out.complete.tolist() == [True]
    _assert_same_run(out, 0, expected)


MOISTURE = """
[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = {low}
high = {high}
"""


def test_order_zero_reproduces_terramech_run_exactly(tmp_path):
    """Zero input variance, as one collocation node at the mean (order 0).

    The node is moisture 15 %, the nominal scenario's value, so its run and
    the expansion's mean equal `terramech run` of the nominal scenario bit
    for bit (the mean is 1.0 times the node's value), and the std is 0.
    """
    head = f"[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 20\nduration = {SHORT}\n"
    (tmp_path / "nominal.toml").write_text(head)
    study = (
        head
        + "[uncertainty]\norder = 0\noutput_interval = 0.001\n"
        + MOISTURE.format(low=0, high=30)
    )
    (tmp_path / "study.toml").write_text(study)
    assert (
        main(
            [
                "run",
                str(tmp_path / "nominal.toml"),
                "--out",
                str(tmp_path / "a"),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "run",
                str(tmp_path / "study.toml"),
                "--out",
                str(tmp_path / "b"),
                "--quiet",
            ]
        )
        == 0
    )
    with (
        xr.open_dataset(tmp_path / "a" / "results.nc") as a,
        xr.open_dataset(tmp_path / "b" / "results.nc") as b,
    ):
        assert b.sizes["node"] == 1 and b["node_value"].values.tolist() == [[15.0]]
        np.testing.assert_array_equal(a["time"].values, b["time"].values)
        for name in OUTPUTS:
            np.testing.assert_array_equal(
                b[name].values[0], a[name].values, err_msg=name
            )
            np.testing.assert_array_equal(
                b[f"{name}_mean"].values, a[name].values, err_msg=name
            )
            np.testing.assert_array_equal(
                b[f"{name}_deterministic"].values, a[name].values, err_msg=name
            )
            assert np.all(b[f"{name}_std"].values == 0.0), name
        np.testing.assert_array_equal(b["mode"].values[0], a["mode"].values)


def test_a_tiny_input_width_gives_the_deterministic_mean_and_no_spread():
    """Zero input variance approached by a uniform 2e-9 % wide (order 2, 3 nodes)."""
    text = (
        f"[run]\nspeed = 20\nduration = {SHORT}\n[uncertainty]\norder = 2\n"
        + MOISTURE.format(low=15 - 1e-9, high=15 + 1e-9)
    )
    result = run_study(parse_scenario(text))
    for name in ("sinkage", "drawbar_pull", "tractive_force", "heave", "wheel_load"):
        det = result.deterministic[name]
        scale = np.max(np.abs(det))
        # d(output)/d(moisture) is at most a few percent of the output per
        # percent of moisture: a 1e-9 % half-width moves it by ~1e-10 of it.
        np.testing.assert_allclose(
            result.mean(name), det, rtol=0, atol=1e-8 * scale, err_msg=name
        )
        assert np.max(result.std(name)) <= 1e-8 * scale, name


def test_batched_equals_one_copy_at_a_time_bit_for_bit():
    """Nine nodes (model copies with their own masses, springs, dampers and soils).

    Light cargo at 20 m/s with moisture from 0 to 30 % switches wheels
    between rigid and flexible at different steps in different copies; the
    vehicle inputs change each copy's MuJoCo model (and its derived
    constants); the MR damper adds the per-step slide forces.
    """
    text = (
        f'[vehicle]\ndamper = "mr"\n[run]\nspeed = 20\nduration = {SHORT}\n'
        '[uncertainty]\norder = 1\nrule = "sparse"\noutput_interval = 0.002\n'
        + MOISTURE.format(low=0, high=30)
        + '[[uncertainty.parameter]]\nname = "vehicle.tire_stiffness"\ndistribution = "uniform"\nlow = 170000\nhigh = 330000\n'
        + '[[uncertainty.parameter]]\nname = "vehicle.damping"\ndistribution = "normal"\nmean = 3000\nstd = 600\n'
        + '[[uncertainty.parameter]]\nname = "vehicle.sprung_mass"\ndistribution = "uniform"\nlow = 1400\nhigh = 1800\n'
    )
    s = parse_scenario(text)
    assert s.uncertainty.nodes().n_nodes == 9
    together = run_study(s, chunk_size=64)
    alone = run_study(s, chunk_size=1)
    modes = np.unique(together.raw["mode"])
    assert Mode.RIGID in modes and Mode.FLEXIBLE in modes
    assert together.complete and alone.complete
    for name, array in together.raw.items():
        if name != "wall_time_s":
            np.testing.assert_array_equal(array, alone.raw[name], err_msg=name)
    for name, value in together.deterministic.items():
        if name != "wall_time_s":
            np.testing.assert_array_equal(
                value, alone.deterministic[name], err_msg=name
            )


def test_a_batch_of_soils_equals_simulate_of_each():
    """The lock step against the plain simulate() of every copy, on the direct soil solve."""
    s = _scenario("set-c-light-20")
    hf = scenario_heightfield(s)
    soils = [Soil.michigan_sandy_loam(m) for m in (2.0, 11.0, 26.0)]
    copies = [
        Copy(hf, s.vehicle, SoilGround(soil=soil, tire=s.tire, method="direct"), s.run)
        for soil in soils
    ]
    out = simulate_copies(copies)
    for i, c in enumerate(copies):
        _assert_same_run(
            out, i, simulate(hf, vehicle=c.vehicle, ground=c.ground, run=c.run)
        )


def test_every_node_of_a_stochastic_terrain_drives_its_own_terrain():
    """Each node's heightfield is the one `terramech run` builds for its xi."""
    text = (
        '[vehicle]\ncargo_mass = 2000\n[terrain]\nkind = "stochastic"\nmean = "sinusoidal"\n'
        f"kl_terms = 2\n[run]\nspeed = 20\nduration = {SHORT}\n"
        "[uncertainty]\norder = 1\noutput_interval = 0.001\n"
        '[[uncertainty.parameter]]\nname = "terrain.field"\n'
    )
    s = parse_scenario(text)
    result = run_study(s)
    nodes = s.uncertainty.nodes()
    heights = result.raw["terrain_height"]
    assert np.ptp(heights[:, 0, 0]) > 1e-3  # the nodes' terrains differ
    for i in (0, 3):
        alone = run_scenario(scenario_at(s, nodes.values(i))).result
        np.testing.assert_array_equal(heights[i], alone.terrain_height)
        np.testing.assert_array_equal(result.raw["heave"][i], alone.heave)
    mean_run = run_scenario(nominal(s)).result  # xi = 0: the mean terrain
    np.testing.assert_array_equal(result.deterministic["heave"], mean_run.heave)


PAGP = """
[[uncertainty.parameter]]
name = "tire.ground_pressure"
distribution = "uniform"
low = {low}
high = {high}
"""


def test_sinkage_std_is_zero_while_the_wheel_is_rigid():
    """Uncertain p_agp: the paper's observation that a rigid wheel's sinkage has no spread.

    p_agp enters only the flexible tire (eq. 25) and the choice of model
    (eq. 16): while the wheel is rigid at every node, every node runs the
    same arithmetic and the sinkage std is zero (to the rounding of the
    quadrature weights). With light cargo at 10 m/s the wheels stay rigid
    for p_agp in [200, 250] kPa (docs/model.md §8: the switch is near
    6.6 kN at 200 kPa, the static load 4.8 kN); the paper's lower end,
    150 kPa, already makes the static light-cargo wheel of this vehicle
    flexible. Heavy cargo is flexible, where the sinkage depends on p_agp
    (eq. 25) and its std is not zero.
    """
    rigid = run_study(
        parse_scenario(
            f"[run]\nspeed = 10\nduration = {SHORT}\n[uncertainty]\norder = 4\n"
            + PAGP.format(low=200e3, high=250e3)
        )
    )
    assert np.all(rigid.raw["mode"] == Mode.RIGID)
    sinkage = rigid.deterministic["sinkage"]
    assert np.max(rigid.std("sinkage")) <= 1e-14 * np.max(sinkage)
    np.testing.assert_allclose(rigid.mean("sinkage"), sinkage, rtol=1e-14)

    flexible = run_study(
        parse_scenario(
            f"[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 10\nduration = {SHORT}\n[uncertainty]\norder = 4\n"
            + PAGP.format(low=150e3, high=250e3)
        )
    )
    all_flexible = np.all(flexible.raw["mode"][:, :, 0] == Mode.FLEXIBLE, axis=0)
    assert all_flexible.mean() > 0.5
    std = flexible.std("sinkage")[:, 0]
    assert np.min(std[all_flexible]) > 0.05 * np.max(flexible.mean("sinkage")[:, 0])


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.mark.slow
def test_collocation_matches_500_run_monte_carlo_on_uncertain_moisture():
    """Set C, heavy cargo at 20 m/s, moisture uniform on [0, 30] %: the FL wheel.

    Mean and std of drawbar pull, sinkage and tractive force from
    collocation (order 4: 5 nodes) agree with 500 Monte Carlo runs within
    10 % of the Monte Carlo std, rms over time. The Monte Carlo samples are
    a Latin hypercube (seeded): with one input its mean and std are far
    closer to the truth than 500 random draws (whose std alone scatters by
    1/sqrt(1000), about 3 %), so the comparison tests the collocation rather
    than the sampling noise. Measured: about 0.1 % of the std.
    """
    head = "[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 20\nduration = 0.5\n[uncertainty]\n"
    mc = run_study(
        parse_scenario(
            head
            + 'method = "montecarlo"\nsamples = 500\nseed = 1\nsampling = "lhs"\n'
            + MOISTURE.format(low=0, high=30)
        ),
        chunk_size=500,
    )
    pc = run_study(
        parse_scenario(head + "order = 4\n" + MOISTURE.format(low=0, high=30))
    )
    assert mc.complete and pc.complete and mc.nodes.n_nodes == 500
    for name in ("drawbar_pull", "sinkage", "tractive_force"):
        scale = _rms(mc.std(name)[:, 0])
        assert scale > 0
        mean_error = _rms(pc.mean(name)[:, 0] - mc.mean(name)[:, 0]) / scale
        std_error = _rms(pc.std(name)[:, 0] - mc.std(name)[:, 0]) / scale
        assert mean_error < 0.10, (name, mean_error)
        assert std_error < 0.10, (name, std_error)
        # The collocation's own estimate of its error is small too.
        assert pc.accuracy(name) < 0.05, name


SOFT = """
[soil]
name = "custom"
kc = 100.0
kphi = 1.0e6
n = 1.1
cohesion = 100.0
friction_angle_deg = 20.0
shear_modulus = 0.01
[run]
speed = 10
duration = 0.2
[uncertainty]
order = 2
[[uncertainty.parameter]]
name = "soil.kphi"
distribution = "uniform"
low = 1.0e4
high = 1.0e6
"""


def test_a_failing_node_stops_alone_as_simulate_would(tmp_path, capsys):
    """kphi = 2e4 sinks the wheels past their radius: that node fails, the others run."""
    (tmp_path / "soft.toml").write_text(SOFT)
    assert (
        main(
            [
                "run",
                str(tmp_path / "soft.toml"),
                "--out",
                str(tmp_path / "o"),
                "--quiet",
            ]
        )
        == 1
    )
    assert "1 run(s) stopped early" in capsys.readouterr().err
    s = parse_scenario(SOFT)
    alone = run_scenario(scenario_at(s, s.uncertainty.nodes().values(0))).result
    assert not alone.complete and "status SUNK" in alone.message
    with xr.open_dataset(tmp_path / "o" / "results.nc") as ds:
        assert ds["node_complete"].values.tolist() == [0, 1, 1]
        assert ds.attrs["complete"] == 0
        assert np.all(
            np.isnan(ds["heave"].values[0])
        )  # stopped before its first sample
        assert np.all(np.isfinite(ds["heave"].values[1:]))
        assert np.all(np.isnan(ds["heave_mean"].values))
    import json

    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["nodes_failed"] == 1 and summary["failures"]["0"] == alone.message
