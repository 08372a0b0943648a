"""Scenario files, the results they produce, and the bad ones refused."""

import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from terramech import Mode
from terramech._io import atomic_path
from terramech.cli import main
from terramech.scenario import (
    BUILTIN_SCENARIOS,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from terramech.terrain import Bumps, Flat, Sinusoidal, Stochastic

SHORT = "[run]\nduration = 0.2\n"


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
        ("[run]\nduration = 0", "run.duration must be > 0 s; got 0"),
        ("[run]\nduration = -2", "run.duration must be > 0 s; got -2"),
        ("[soil]\nmoisture = 31", "soil.moisture must be in [0, 30] %; got 31"),
        ("[soil]\nmoisture = -1", "soil.moisture must be in [0, 30] %; got -1"),
        ("[tire]\nslip = 1.2", "tire.slip must be in [0, 1]; got 1.2"),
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


def test_bad_scenario_on_the_command_line_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nsprung_mass = -1\n")
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "terramech", "run", str(bad), "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "terramech: error: vehicle.sprung_mass must be > 0 kg; got -1. Use SI units "
        "(kg, m, N, s); MODEL.md section 8 lists the defaults."
    ]
    assert not out.exists()
    missing = subprocess.run(
        [sys.executable, "-m", "terramech", "run", str(tmp_path / "nope.toml"), "--out",
         str(out)], capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert missing.returncode == 2 and "cannot read scenario file" in missing.stderr
    assert not out.exists()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    scenario = out / "heavy.toml"
    scenario.write_text("[vehicle]\ncargo_mass = 2000\n" + SHORT)
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 0
    return out, scenario.read_text()


def test_results_nc_is_labelled(short_run):
    out, text = short_run
    with xr.open_dataset(out / "results.nc") as ds:
        assert ds.sizes == {"time": 201, "wheel": 4}
        assert list(ds["wheel"].values) == ["FL", "FR", "RL", "RR"]
        for name in ("heave", "pitch", "roll"):
            assert ds[name].dims == ("time",)
        for name in (
            "bounce", "wheel_load", "sinkage", "deflection", "critical_pressure",
            "tractive_force", "drawbar_pull", "torque", "resistance", "mode",
        ):  # fmt: skip
            assert ds[name].dims == ("time", "wheel"), name
        units = {n: ds[n].attrs.get("units") for n in ds.data_vars}
        assert units["heave"] == "m" and units["pitch"] == "rad"
        assert units["wheel_load"] == "N" and units["torque"] == "N m"
        assert all(units.values()), units
        assert ds["time"].attrs["units"] == "s"
        assert ds["mode"].attrs["flag_meanings"] == "airborne rigid flexible"
        assert list(ds["mode"].attrs["flag_values"]) == [0, 1, 2]
        assert ds.attrs["scenario_toml"] == text
        assert ds.attrs["complete"] == 1
        # A heavy-cargo wheel (about 10 kN static) runs flexible (MODEL.md §8).
        assert np.all(ds["mode"].sel(wheel="FL").values == Mode.FLEXIBLE)
        np.testing.assert_allclose(ds["time"].values[-1], 0.2)


def test_summary_and_plots(short_run):
    out, _ = short_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 200 and summary["wall_time_s"] > 0
    for wheel in ("FL", "FR", "RL", "RR"):
        fractions = summary["mode_fraction"][wheel]
        assert set(fractions) == {"airborne", "rigid", "flexible"}
        assert sum(fractions.values()) == pytest.approx(1.0)
    for png in ("chassis.png", "wheel_fl.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_atomic_writes_leave_nothing_half_written(tmp_path):
    target = tmp_path / "results.nc"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash while writing")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.nc"]


def test_scenarios_command_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in BUILTIN_SCENARIOS:
        assert f"builtin:{name}" in out


def test_stochastic_run_reports_the_kl_variance_share(tmp_path, capsys):
    scenario = tmp_path / "field.toml"
    scenario.write_text(
        '[terrain]\nkind = "stochastic"\nmean = "flat"\nkl_terms = 4\nseed = 3\n'
        "[run]\nduration = 0.1\nspeed = 10\n"
    )
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 0
    assert "KL terms keep" in capsys.readouterr().out
    info = json.loads((tmp_path / "out" / "summary.json").read_text())["terrain"]
    assert info["kind"] == "stochastic" and info["kl_terms"] == 4
    # Four terms of a 2 m x 1 m correlated field on a grid tens of metres
    # long keep a small but non-zero share of its variance.
    assert 0.0 < info["kl_variance_share"] < 1.0


def test_compare_ode_writes_the_report(tmp_path, capsys):
    scenario = tmp_path / "heavy.toml"
    scenario.write_text(
        "[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 20\nduration = 0.4\n"
    )
    out = tmp_path / "cmp"
    assert main(["compare-ode", str(scenario), "--out", str(out)]) == 0
    report = json.loads((out / "ode_comparison.json").read_text())
    dofs = {
        "heave",
        "pitch",
        "roll",
        "bounce_fl",
        "bounce_fr",
        "bounce_rl",
        "bounce_rr",
    }
    assert set(report["per_dof"]) == dofs
    for e in report["per_dof"].values():
        assert e["relative_error"] == pytest.approx(
            e["max_abs_error"] / e["peak_to_peak"]
        )
    worst = max(e["relative_error"] for e in report["per_dof"].values())
    assert report["max_relative_error"] == worst
    # The bound: MuJoCo within 2 % of the ODE's peak-to-peak.
    assert report["max_relative_error"] < 0.02
    assert (out / "ode_comparison.png").read_bytes()[:4] == b"\x89PNG"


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
    with pytest.raises(ScenarioError, match="cannot be used with \\[uncertainty\\]"):
        parse_scenario(study)
