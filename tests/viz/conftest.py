"""Recorded runs shared by the rendering and replay tests."""

import pytest

from terramech.scenario import parse_scenario
from terramech.study.datasets import to_dataset
from terramech.study.single import run_scenario

#: Light cargo at 20 m/s on the default sine: the front-left wheel turns
#: flexible at about 0.4 s while the others stay rigid.
SCENARIO = """
[vehicle]
cargo_mass = 0
[terrain]
kind = "sinusoidal"
[run]
speed = 20.0
duration = 0.5
"""
#: The same run on hard ground: every wheel rigid (or airborne).
RIGID = SCENARIO + '[soil]\nname = "rigid"\n'


def _write(tmp, text, name):
    scenario = parse_scenario(text, name=name)
    result, wall, _ = run_scenario(scenario)
    assert result.complete
    ds = to_dataset(result, scenario, wall_time_s=wall)
    path = tmp / f"{name}.nc"
    ds.to_netcdf(path, engine="netcdf4")
    return path, ds


@pytest.fixture(scope="session")
def runs(tmp_path_factory):
    """(soil results file, its dataset, rigid-ground dataset)."""
    tmp = tmp_path_factory.mktemp("runs")
    path, ds = _write(tmp, SCENARIO, "soil")
    _, rigid = _write(tmp, RIGID, "rigid")
    return path, ds, rigid


@pytest.fixture(scope="session")
def results(runs):
    """The soil run's results.nc."""
    return runs[0]
