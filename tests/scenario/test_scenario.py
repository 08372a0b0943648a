"""Scenario files, the results they produce, and the bad ones refused."""

import numpy as np
import pytest

from terramech.scenario import (
    BUILTIN_SCENARIOS,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from terramech.vehicle import Bumps, Flat, Sinusoidal, Stochastic


@pytest.mark.parametrize("name", list(BUILTIN_SCENARIOS))
def test_every_builtin_parses(name):
    scenario = load_scenario(f"builtin:{name}")
    assert scenario.name == name
    assert scenario.text == BUILTIN_SCENARIOS[name][1]


def test_defaults_are_model_md():
    s = parse_scenario("")
    assert s.vehicle.sprung_mass == 1600 and s.vehicle.tire_stiffness == 250e3
    assert s.tire.slip == 0.2 and s.tire.ground_pressure == 200e3
    assert s.soil.name == "michigan-sandy-loam" and s.soil.moisture == 15
    assert isinstance(s.terrain, Sinusoidal) and s.terrain.amplitude == 0.05
    assert (s.run.timestep, s.run.duration) == (1e-3, 5.0)


def test_set_c_builtins_have_the_paper_cargo_and_speed():
    for cargo, weight in ((0, "light"), (2000, "heavy")):
        for speed in (10, 20):
            s = load_scenario(f"builtin:set-c-{weight}-{speed}")
            assert (s.vehicle.cargo_mass, s.run.speed) == (cargo, speed)
            assert isinstance(s.terrain, Sinusoidal)


def test_terrain_kinds_and_soils():
    assert isinstance(parse_scenario('[terrain]\nkind = "flat"').terrain, Flat)
    bumps = parse_scenario(
        '[terrain]\nkind = "bump"\n[[terrain.bumps]]\nx = 5\ny = 0.8\nheight = 0.05\n'
        "length = 1\nwidth = 0.8\n"
    ).terrain
    assert isinstance(bumps, Bumps) and bumps.bumps[0].height == 0.05
    st = parse_scenario(
        '[terrain]\nkind = "stochastic"\nmean = "sinusoidal"\nkl_terms = 3\n'
        "field = [1.0, -0.5, 0.2]\n"
    ).terrain
    assert isinstance(st, Stochastic) and st.xi == (1.0, -0.5, 0.2)
    assert isinstance(st.mean, Sinusoidal)
    assert parse_scenario('[soil]\nname = "rigid"').soil.soil() is None
    custom = parse_scenario(
        '[soil]\nname = "custom"\nkc = 1e4\nkphi = 1e6\nn = 0.8\ncohesion = 1e3\n'
        "friction_angle_deg = 30\nshear_modulus = 0.01\n"
    ).soil.soil()
    assert custom.friction_angle == pytest.approx(np.radians(30))
    assert parse_scenario('[soil]\nname = "lete-sand"').soil.soil().name == "lete-sand"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[vehicle]\nsprung_mass = -1", "vehicle.sprung_mass must be > 0 kg; got -1"),
        ("[vehicle]\ncargo_mass = -5", "vehicle.cargo_mass must be >= 0 kg; got -5"),
        ("[vehicle]\nunsprung_mass = 0", "vehicle.unsprung_mass must be > 0"),
        ("[vehicle]\ntire_stiffness = 0", "vehicle.tire_stiffness must be > 0"),
        ("[vehicle]\nspring_stiffness = -1e3", "vehicle.spring_stiffness must be > 0"),
        ("[vehicle]\ndamper = 'lin'", "vehicle.damper must be one of 'linear', 'mr'"),
        ("[run]\ntimestep = 0", "run.timestep must be in (0, 0.01] s; got 0"),
        ("[run]\ntimestep = 0.02", "run.timestep must be in (0, 0.01] s; got 0.02"),
        ("[run]\nduration = 0", "run.duration must be in (0, 3600] s; got 0"),
        ("[run]\nduration = -2", "run.duration must be in (0, 3600] s; got -2"),
        ("[run]\nduration = 4000", "run.duration must be in (0, 3600] s; got 4000"),
        ("[terrain]\nkind = 'stochastic'\nstd = -1", "terrain.std must be >= 0 m; got -1"),
        ("[terrain]\nkind = 'bump'\n[[terrain.bumps]]\nwidth = 0", "terrain.bumps[0].width must be > 0 m; got 0"),
        ("[soil]\nname = 'custom'\nkc = 1e4\nkphi = 1e6\nn = 0.8\ncohesion = 1e3\nfriction_angle_deg = 95\nshear_modulus = 0.01", "soil.friction_angle_deg must be in [0, 90) deg; got 95"),
        ("[soil]\nmoisture = 31", "soil.moisture must be in [0, 30] %; got 31"),
        ("[soil]\nmoisture = -1", "soil.moisture must be in [0, 30] %; got -1"),
        ("[tire]\nslip = 1.2", "tire.slip must be in [-1, 1]; got 1.2"),
        ("[terrain]\ngrade = 1.5", "terrain.grade must be in [-1, 1]; got 1.5"),
        ("[vehicle]\nwheel_inertia = -1", "vehicle.wheel_inertia must be > 0 kg m^2; got -1"),
        ("[run]\ndrive_torque = 100", "run.drive_torque applies only to run.drive = 'torque'"),
        ("[run]\ndrive = 'torque'\ndrive_torque = [1, 2]", "run.drive_torque must be one number or four"),
        ("[run]\nrim_speed = 5", "run.rim_speed applies only to run.drive = 'speed'"),
        ("[run]\ndrive = 'pushed'", "run.drive must be one of 'prescribed', 'torque', 'speed'; got 'pushed'"),
        ("[tire]\nground_pressure = 0", "tire.ground_pressure must be > 0 Pa"),
        ("[terrain]\nkind = 'stochastic'\nkl_terms = 0", "terrain.kl_terms must be an integer >= 1"),
        ("[vehicle]\nsprung_mas = 1", "unknown key 'vehicle.sprung_mas'. Did you mean 'sprung_mass'?"),
        ("[vehicel]\n", "unknown table [vehicel]. Did you mean 'vehicle'?"),
        ("[terrain]\nkind = 'bumpy'", "Did you mean 'bump'?"),
        ("[uncertainty]\nmethod = 'collocation'", "uncertainty needs at least one [[uncertainty.parameter]] entry"),
        ("[run]\nspeed = 'fast'", "run.speed must be a number; got 'fast'"),
        ("[soil]\nname = 'snow'\nmoisture = 10", "soil.moisture applies only to"),
        ("[run\n", "not valid TOML"),
    ],
)  # fmt: skip
def test_bad_scenarios_are_refused_naming_the_key(text, message):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    assert message in str(info.value)
    # The key is carried apart from the text, not parsed out of it.
    if " must " in message:
        assert info.value.label == message.split(" must ")[0]


def test_the_integrator_is_read_and_checked():
    s = parse_scenario('[run]\nintegrator = "rk4"\ntimestep = 0.005\n')
    assert s.run.integrator == "rk4" and s.run.timestep == 0.005
    assert parse_scenario("").run.integrator == "euler"
    with pytest.raises(ScenarioError, match=r"run\.integrator must be one of"):
        parse_scenario('[run]\nintegrator = "rk45"\n')
    study = """[run]
integrator = "rk4"
[uncertainty]
order = 2
[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = 10.0
high = 20.0
"""
    # A study runs RK4 in C (numba); not on hard ground, nor with ruts.
    assert parse_scenario(study).run.integrator == "rk4"
    rigid = study.replace("[uncertainty]", '[soil]\nname = "rigid"\n[uncertainty]')
    with pytest.raises(ScenarioError, match="needs a soil: hard ground"):
        parse_scenario(rigid)
    ruts = study.replace("[uncertainty]", "[soil]\nruts = true\n[uncertainty]")
    with pytest.raises(ScenarioError, match=r"cannot keep soil\.ruts"):
        parse_scenario(ruts)
