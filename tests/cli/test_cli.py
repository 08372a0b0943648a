"""The command line: outputs, plots, and one-line errors with exit status 2."""

import json

import numpy as np
import pytest

from terramech import Soil, Tire, solve_load
from terramech.cli import main

JSON_KEYS = {
    "mode",
    "sinkage",
    "deflection",
    "critical_pressure",
    "normal_load",
    "tractive_force",
    "drawbar_pull",
    "torque",
    "resistance",
}


def test_wheel_json_is_one_object_in_si_units(capsys):
    assert (
        main(["wheel", "--load", "8000", "--moisture", "15", "--slip", "0.2", "--json"])
        == 0
    )
    out = capsys.readouterr().out
    record = json.loads(out)  # exactly one JSON document, nothing else
    assert JSON_KEYS <= set(record)
    assert record["mode"] in {"rigid", "flexible", "airborne"}
    expected = solve_load(8000.0, Tire(slip=0.2), Soil.michigan_sandy_loam(15.0))
    for key in JSON_KEYS - {"mode"}:
        assert record[key] == pytest.approx(float(getattr(expected, key)), rel=1e-12), (
            key
        )


def test_wheel_options_reach_the_model(capsys):
    argv = [
        "wheel",
        "--load",
        "9000",
        "--moisture",
        "12",
        "--slip",
        "0.3",
        "--p-agp",
        "150000",
    ]
    argv += ["--radius", "0.45", "--width", "0.2", "--rebound", "0.3", "--json"]
    assert main(argv) == 0
    record = json.loads(capsys.readouterr().out)
    tire = Tire(
        radius=0.45, width=0.2, ground_pressure=150e3, slip=0.3, rebound_ratio=0.3
    )
    expected = solve_load(9000.0, tire, Soil.michigan_sandy_loam(12.0))
    assert record["drawbar_pull"] == pytest.approx(
        float(expected.drawbar_pull), rel=1e-12
    )


def test_wheel_defaults_are_the_tires(capsys):
    """Without tire flags the command solves Tire()'s wheel: the flags' defaults
    are read from the declaration, so the two cannot drift apart."""
    assert main(["wheel", "--load", "7000", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    expected = solve_load(7000.0, Tire(), Soil.michigan_sandy_loam(15.0))
    assert record["drawbar_pull"] == float(expected.drawbar_pull)  # same inputs


def test_wheel_table_is_readable(capsys):
    assert main(["wheel", "--load", "4000", "--moisture", "15", "--slip", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "mode" in out and "rigid" in out and "N m" in out


def test_named_soil_and_airborne(capsys):
    assert main(["wheel", "--load", "0", "--soil", "lete-sand", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["mode"] == "airborne" and record["drawbar_pull"] == 0.0


def test_sweep_prints_a_table_and_saves_a_plot(tmp_path, capsys):
    png = tmp_path / "slip.png"
    argv = [
        "sweep",
        "slip",
        "--start",
        "0",
        "--stop",
        "1",
        "--num",
        "11",
        "--load",
        "6000",
    ]
    assert main([*argv, "--plot", str(png)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[0] == "slip"
    assert len(out) == 1 + 11 + 1  # header, rows, "plot written"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sweep_json_over_moisture(capsys):
    argv = ["sweep", "moisture", "--start", "0", "--stop", "30", "--num", "4", "--json"]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["moisture"] for r in rows] == [0.0, 10.0, 20.0, 30.0]
    expected = solve_load(
        8000.0, Tire(), Soil.michigan_sandy_loam([0.0, 10.0, 20.0, 30.0])
    )
    np.testing.assert_allclose(
        [r["sinkage"] for r in rows], expected.sinkage, rtol=1e-12
    )


def test_scenarios_command_lists_the_builtins_and_the_keys(capsys):
    from terramech.scenario import BUILTIN_SCENARIOS, key_reference

    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in BUILTIN_SCENARIOS:
        assert f"builtin:{name}" in out
    assert main(["scenarios", "--keys"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["key", "units", "default", "allowed", "uncertain"]
    assert [line.split()[0] for line in lines[1:]] == [r.key for r in key_reference()]


@pytest.mark.slow
def test_demo_writes_its_plots(tmp_path, capsys):
    # The shortest built-in car scenario keeps the suite fast; `make demo`
    # runs set-c-heavy-20 through the same code.
    assert main(["demo", "--out", str(tmp_path), "--scenario", "flat-rest"]) == 0
    assert (tmp_path / "wheel_sweep.png").stat().st_size > 10_000
    for name in ("results.nc", "summary.json", "chassis.png", "wheel_fl.png"):
        assert (tmp_path / "flat-rest" / name).is_file(), name
    out = capsys.readouterr().out
    assert "Michigan sandy loam" in out and "front-left wheel modes" in out


@pytest.mark.subprocess
def test_help_and_python_dash_m(terramech_process):
    run = terramech_process
    top = run("--help")
    assert top.returncode == 0 and "wheel" in top.stdout and "sweep" in top.stdout
    assert run("wheel", "--help").returncode == 0
    done = run("wheel", "--load", "5000", "--json")
    assert done.returncode == 0 and json.loads(done.stdout)["mode"] == "rigid"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--moisture", "35"], "--moisture must be in [0, 30] %; got 35"),
        (["--moisture", "-2"], "--moisture must be in [0, 30] %; got -2"),
        (["--load", "-1"], "--load must be >= 0 N; got -1"),
        (["--load", "inf"], "--load must be >= 0 N; got inf"),
        (["--load", "nan"], "--load must be >= 0 N; got nan"),
        (["--slip", "1.5"], "--slip must be in [-1, 1]; got 1.5"),
        (["--slip", "-1.1"], "--slip must be in [-1, 1]; got -1.1"),
        (["--p-agp", "0"], "--p-agp must be > 0 Pa; got 0"),
        (["--p-agp", "-5"], "--p-agp must be > 0 Pa; got -5"),
        (["--radius", "0"], "--radius must be > 0 m; got 0"),
        (["--width", "-0.1"], "--width must be > 0 m; got -0.1"),
        (["--rebound", "2"], "--rebound must be in [0, 1]; got 2"),
        (["--soil", "snow", "--moisture", "10"], "--moisture applies only to"),
    ],
)
@pytest.mark.subprocess
def test_bad_input_one_line_exit_2(argv, expected, terramech_process):
    base = {"--load": "5000"}
    args = ["wheel"]
    if "--load" not in argv:
        args += ["--load", base["--load"]]
    done = terramech_process(*args, *argv)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr  # one line, no traceback
    assert lines[0].startswith("terramech: error: ")
    assert expected in lines[0]
    assert done.stdout == ""


def test_the_command_freezes_its_objects_for_a_quick_exit(monkeypatch, capsys):
    """As the command (argv None) main freezes the garbage collector's
    objects before it returns (the process ends: its exit then skips walking
    them, 0.35 s of a short run); called with arguments (a library user, the
    tests) it leaves the collector alone."""
    import gc

    from terramech.cli import main

    gc.unfreeze()
    try:
        assert main(["scenarios"]) == 0
        assert gc.get_freeze_count() == 0
        monkeypatch.setattr("sys.argv", ["terramech", "scenarios"])
        assert main() == 0
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert "builtin:" in capsys.readouterr().out
