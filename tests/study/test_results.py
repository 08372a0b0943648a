"""What a run writes: results.nc, summary.json and the figures, through the command line."""

import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from terramech.cli import main
from terramech.files import atomic_path
from terramech.scenario import parse_scenario
from terramech.study.datasets import run_contents, to_dataset
from terramech.study.single import run_scenario
from terramech.study.write import write_results
from terramech.vehicle.outputs import OUTPUTS
from terramech.wheel import Mode

SHORT = "[run]\nduration = 0.2\n"


@pytest.mark.subprocess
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
        "(kg, m, N, s); docs/model.md §8 lists the defaults."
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
        # Every output of the catalogue, with its declared attributes, and the
        # mode, convergence and status flags.
        assert set(ds.data_vars) == {*OUTPUTS, "mode", "converged", "status"}
        for name, output in OUTPUTS.items():
            assert ds[name].attrs["units"] == output.units, name
            assert ds[name].attrs["long_name"] == output.long_name, name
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
        # A heavy-cargo wheel (about 10 kN static) runs flexible (docs/model.md §8).
        assert np.all(ds["mode"].sel(wheel="FL").values == Mode.FLEXIBLE)
        np.testing.assert_allclose(ds["time"].values[-1], 0.2)


def test_results_nc_reads_back_as_the_runs_dataset(tmp_path):
    """results.nc is written with netCDF4 itself (no xarray): xarray reads it
    back as :func:`to_dataset` builds it, values, attributes and all, and
    every numeric variable carries its Fletcher-32 checksum."""
    import netCDF4

    scenario = parse_scenario("[vehicle]\ncargo_mass = 2000\n" + SHORT, "heavy")
    result, wall, terrain = run_scenario(scenario)
    paths = write_results(tmp_path, result, scenario, wall_time_s=wall, terrain=terrain)
    expected = to_dataset(result, scenario, wall_time_s=wall)
    with xr.open_dataset(paths["results"]) as ds:
        xr.testing.assert_identical(ds.load(), expected)
        for name in [*ds.data_vars, "time"]:
            assert ds[name].dtype == expected[name].dtype, name
    with netCDF4.Dataset(paths["results"]) as nc:
        assert nc.data_model == "NETCDF4"
        for name, var in nc.variables.items():
            assert var.filters()["fletcher32"] == (name != "wheel"), name
    contents = run_contents(result, scenario, wall_time_s=wall)
    np.testing.assert_array_equal(contents["sinkage"], expected["sinkage"].values)
    with pytest.raises(KeyError):
        contents["no_such_output"]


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
