"""The ``terramech`` command line.

Every user error prints one line, ``terramech: error: ...``, naming the
input, the allowed range and the value received, and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from terramech.soil import SOIL_NAMES, Soil
from terramech.sweep import SWEEP_VARIABLES, sweep
from terramech.tire import Tire
from terramech.wheel import Mode, WheelState, solve_load

__all__ = ["main"]

#: Output keys of ``terramech wheel --json`` with their units.
WHEEL_KEYS = {
    "mode": "",
    "load": "N",
    "normal_load": "N",
    "sinkage": "m",
    "deflection": "m",
    "critical_pressure": "Pa",
    "tractive_force": "N",
    "drawbar_pull": "N",
    "torque": "N m",
    "resistance": "N",
    "converged": "",
    "status": "",
}


#: Python argument names and the command-line flags that set them.
_FLAGS = {
    "load": "--load",
    "moisture": "--moisture",
    "slip": "--slip",
    "ground_pressure": "--p-agp",
    "radius": "--radius",
    "width": "--width",
    "rebound_ratio": "--rebound",
}


def _as_flag(message: str) -> str:
    """Name the flag in a library message (``slip must ...`` -> ``--slip must``)."""
    name, sep, rest = message.partition(" must ")
    return f"{_FLAGS[name]}{sep}{rest}" if sep and name in _FLAGS else message


class UsageError(ValueError):
    """A user error the command line reports in one line (exit status 2)."""


def _soil(args) -> Soil:
    if args.soil == "michigan-sandy-loam":
        return Soil.michigan_sandy_loam(args.moisture)
    if args.moisture_given:
        raise UsageError(
            f"--moisture applies only to --soil michigan-sandy-loam; got --soil "
            f"{args.soil}. Drop --moisture or choose michigan-sandy-loam."
        )
    return Soil.named(args.soil)


def _tire(args, **override) -> Tire:
    values = {
        "radius": args.radius,
        "width": args.width,
        "ground_pressure": args.p_agp,
        "slip": args.slip,
        "rebound_ratio": args.rebound,
    }
    values.update(override)
    return Tire(**values)


def _state_record(state: WheelState, index=()) -> dict[str, object]:
    from terramech.wheel import Status

    record: dict[str, object] = {}
    for key in WHEEL_KEYS:
        if key == "mode":
            record[key] = Mode(int(state.mode[index])).name.lower()
        elif key == "status":
            record[key] = Status(int(state.status[index])).name.lower()
        elif key == "converged":
            record[key] = bool(state.converged[index])
        else:
            record[key] = float(getattr(state, key)[index])
    return record


def _print_record(record: dict[str, object]) -> None:
    width = max(map(len, record))
    for key, value in record.items():
        unit = WHEEL_KEYS.get(key, "")
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text} {unit}".rstrip())


def _print_table(rows: list[dict[str, object]], units: dict[str, str]) -> None:
    if not rows:
        return
    keys = list(rows[0])
    cells = [
        [f"{r[k]:.5g}" if isinstance(r[k], float) else str(r[k]) for k in keys]
        for r in rows
    ]
    heads = [f"{k} [{units[k]}]" if units.get(k) else k for k in keys]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    print("  ".join(h.rjust(w) for h, w in zip(heads, widths, strict=True)))
    for c in cells:
        print("  ".join(v.rjust(w) for v, w in zip(c, widths, strict=True)))


def _units(variable: str) -> dict[str, str]:
    return {**WHEEL_KEYS, variable: SWEEP_VARIABLES[variable]}


# --------------------------------------------------------------------------
# Commands.


def _cmd_wheel(args) -> int:
    state = solve_load(args.load, _tire(args), _soil(args))
    record = _state_record(state)
    if args.json:
        print(json.dumps(record))
    else:
        _print_record(record)
    return 0


def _sweep_values(args) -> np.ndarray:
    if args.num < 2:
        raise UsageError(
            f"--num must be >= 2; got {args.num}. Give the number of points."
        )
    return np.linspace(args.start, args.stop, args.num)


def _cmd_sweep(args) -> int:
    values = _sweep_values(args)
    soil = None if args.variable == "moisture" else _soil(args)
    result = sweep(
        args.variable,
        values,
        load=args.load,
        moisture=args.moisture,
        tire=_tire(args),
        soil=soil,
    )
    rows = result.rows()
    if args.json:
        print(json.dumps({"variable": args.variable, "rows": rows}))
    else:
        _print_table(rows, _units(args.variable))
    if args.plot:
        from terramech.plots import plot_sweep

        plot_sweep(result, args.plot)
        if not args.json:
            print(f"plot written to {args.plot}")
    return 0


def _cmd_demo(args) -> int:
    from terramech.plots import plot_demo

    out = Path(args.out)
    soil = Soil.michigan_sandy_loam(15.0)
    tire = Tire()
    loads = np.linspace(500.0, 20000.0, 40)
    by_load = sweep("load", loads, tire=tire, soil=soil)
    # Static wheel loads of the light- and heavy-cargo car (MODEL.md §8).
    by_slip = [
        sweep("slip", np.linspace(0.0, 1.0, 21), load=w, tire=tire, soil=soil)
        for w in (4800.0, 10000.0)
    ]
    print("One wheel on Michigan sandy loam at 15 % moisture, slip 0.2, p_agp 200 kPa")
    _print_table(by_load.rows()[::3], _units("load"))
    for s in by_slip:
        print(f"\nAgainst slip at W = {s.load[0]:.0f} N")
        rows = [
            {**r, "Fd/W": float(c)}
            for r, c in zip(s.rows(), s.drawbar_pull_coefficient, strict=True)
        ]
        _print_table(rows[::2], {**_units("slip"), "Fd/W": "-"})
    path = out / "wheel_sweep.png"
    plot_demo(by_load, by_slip, path)
    print(f"\nplot written to {path}")

    from terramech.results import write_results
    from terramech.runner import run_scenario
    from terramech.scenario import load_scenario

    scenario = load_scenario(f"builtin:{args.scenario}")
    print(f"\nThe car: builtin:{scenario.name} ({scenario.run.duration:g} s) ...")
    result, wall, terrain = run_scenario(scenario)
    paths = write_results(
        out / scenario.name, result, scenario, wall_time_s=wall, terrain=terrain
    )
    from terramech.results import summary

    fractions = summary(result, scenario, wall_time_s=wall)["mode_fraction"]["FL"]
    shares = ", ".join(f"{k} {v:.0%}" for k, v in fractions.items())
    print(f"front-left wheel modes: {shares}; {wall:.1f} s wall time")
    for p in paths.values():
        print(f"  {p}")
    from terramech._cli_render import write_demo_video

    video = write_demo_video(paths["results"], out / f"{scenario.name}.mp4")
    if video:
        print(f"  {video}")
    status = 0 if result.complete else 1

    study = _demo_study(args)
    print(f"\nThe collocation study: {study.name} ...")
    status = max(status, _run_study(study, args, out=out / study.name))
    return status


#: What ``terramech demo`` adds to its car scenario: uncertain moisture.
DEMO_UNCERTAINTY = """
[uncertainty]
method = "collocation"
order = 4
rule = "tensor"

[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = 0.0
high = 30.0
"""


def _demo_study(args):
    """The demo's study: ``--study``, or the car scenario with uncertain moisture."""
    from terramech.scenario import BUILTIN_SCENARIOS, load_scenario, parse_scenario

    if args.study != "auto":
        study = load_scenario(args.study)
        if study.uncertainty is None:
            raise UsageError(
                f"--study must be a scenario with an [uncertainty] table; got "
                f"{args.study!r}, a deterministic one. Give e.g. "
                "builtin:set-c-heavy-20-moisture."
            )
        return study
    text = BUILTIN_SCENARIOS[args.scenario][1]
    if "[uncertainty]" not in text:
        text += DEMO_UNCERTAINTY
    return parse_scenario(text, name=f"{args.scenario}-moisture")


def _cmd_scenarios(args) -> int:
    from terramech.scenario import BUILTIN_SCENARIOS

    width = max(map(len, BUILTIN_SCENARIOS))
    for name, (description, _) in BUILTIN_SCENARIOS.items():
        print(f"builtin:{name:<{width}}  {description}")
    return 0


def _cmd_run(args) -> int:
    from terramech.results import write_results
    from terramech.runner import run_scenario
    from terramech.scenario import load_scenario

    scenario = load_scenario(args.scenario)  # refused before anything is written
    if scenario.uncertainty is not None:
        return _run_study(scenario, args)
    result, wall, terrain = run_scenario(scenario)
    paths = write_results(args.out, result, scenario, wall_time_s=wall, terrain=terrain)
    if not args.quiet:
        steps = result.time.size - 1
        print(f"{scenario.name}: {steps} steps in {wall:.2f} s; wrote")
        if "kl_variance_share" in terrain:
            print(
                f"  random field: {terrain['kl_terms']} KL terms keep "
                f"{terrain['kl_variance_share']:.1%} of its variance on this grid"
            )
        for path in paths.values():
            print(f"  {path}")
    if not result.complete:
        print(
            f"terramech: error: the run stopped early and is marked incomplete in "
            f"{paths['results']}: {result.message}",
            file=sys.stderr,
        )
        return 1
    return 0


def _describe_study(scenario) -> str:
    spec = scenario.uncertainty
    names = ", ".join(p.name for p in spec.parameters)
    if spec.method == "collocation":
        how = f"collocation, {spec.rule} grid of order {spec.order}"
    else:
        how = f"Monte Carlo, {spec.samples} {spec.sampling} samples (seed {spec.seed})"
    return f"{how}, {spec.nodes().n_nodes} nodes; uncertain: {names}"


def _run_study(scenario, args, out=None) -> int:
    """Run a scenario's [uncertainty] study into its folder; print what it did."""
    from terramech.study import run_study, write_study

    out = Path(args.out if out is None else out)
    quiet = getattr(args, "quiet", False)

    def say(message: str) -> None:
        if not quiet:
            print(f"  {message}", flush=True)

    if not quiet:
        print(f"{scenario.name}: {_describe_study(scenario)}", flush=True)
    result = run_study(
        scenario,
        out,
        executor=getattr(args, "executor", None),
        chunk_size=getattr(args, "chunk_size", None),
        threads=getattr(args, "threads", None) or 1,
        quiet=quiet,
        log=say,
    )
    paths = write_study(out, result)
    if not quiet:
        ran = result.nodes.n_nodes - result.nodes_resumed
        print(
            f"{scenario.name}: {ran} nodes run, {result.nodes_resumed} reused, in "
            f"{result.wall_time_s:.2f} s; wrote"
        )
        for path in paths.values():
            print(f"  {path}")
    failures = result.failures()
    if failures:
        first = next(iter(failures.items()))
        which = "the deterministic run" if first[0] < 0 else f"node {first[0]}"
        print(
            f"terramech: error: {len(failures)} run(s) stopped early and are NaN "
            f"after that in {paths['results']}; {which}: {first[1]}",
            file=sys.stderr,
        )
        return 1
    return 0


def _cmd_paper(args) -> int:
    from terramech.paper import run_paper

    run_paper(
        args.out,
        quick=args.quick,
        sets=args.sets,
        executor=args.executor,
        log=None if args.quiet else print,
        chunk_size=args.chunk_size,
        threads=args.threads or 1,
    )
    return 0


def _cmd_compare_ode(args) -> int:
    from terramech.compare import compare_ode, write_comparison
    from terramech.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    mj, ode, report = compare_ode(scenario)
    paths = write_comparison(args.out, mj, ode, report)
    print(
        f"{scenario.name}: MuJoCo {report['wall_time_mujoco_s']:.2f} s, ODE "
        f"{report['wall_time_ode_s']:.2f} s"
    )
    for dof, e in report["per_dof"].items():
        print(
            f"  {dof:<10} max |diff| {e['max_abs_error']:.3e}  "
            f"/ peak-to-peak {e['relative_error']:.2%}"
        )
    print(
        f"max_relative_error {report['max_relative_error']:.2%} ({report['worst_dof']})"
    )
    for p in paths.values():
        print(f"  {p}")
    return 0


# --------------------------------------------------------------------------
# The parser.


def _add_wheel_options(p: argparse.ArgumentParser, *, load_required: bool) -> None:
    p.add_argument(
        "--load",
        type=float,
        required=load_required,
        default=8000.0,
        metavar="N",
        help="wheel load W [N]" + ("" if load_required else " (default 8000)"),
    )
    p.add_argument(
        "--moisture",
        type=float,
        default=None,
        metavar="PCT",
        help="moisture of Michigan sandy loam [%%], 0 to 30 (default 15)",
    )
    p.add_argument(
        "--slip",
        type=float,
        default=0.2,
        metavar="I",
        help="slip ratio in [0, 1] (default 0.2)",
    )
    p.add_argument(
        "--p-agp",
        type=float,
        default=200e3,
        metavar="PA",
        help="average ground pressure [Pa] (default 200000)",
    )
    p.add_argument(
        "--radius",
        type=float,
        default=0.5,
        metavar="M",
        help="tire radius [m] (default 0.5)",
    )
    p.add_argument(
        "--width",
        type=float,
        default=0.15,
        metavar="M",
        help="tire width [m] (default 0.15)",
    )
    p.add_argument(
        "--rebound",
        type=float,
        default=0.0,
        metavar="L",
        help="soil rebound ratio in [0, 1] (default 0)",
    )
    p.add_argument(
        "--soil",
        choices=SOIL_NAMES,
        default="michigan-sandy-loam",
        help="soil (default michigan-sandy-loam)",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (SI units)"
    )


def _chunk_size(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(
            f"must be an integer >= 1 (nodes per lock-step batch); got {text!r}"
        )
    return value


def _threads(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(
            f"must be an integer >= 1 (MuJoCo threads per batch); got {text!r}"
        )
    return value


def _add_study_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--executor", default=None, metavar="NAME",
        help="where the nodes of an [uncertainty] study run: inprocess (default), "
        "processes[:N] (local processes), dask (a local dask cluster) or "
        "dask://HOST:PORT (a running scheduler)",
    )  # fmt: skip
    _add_batch_options(p)


def _add_batch_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--chunk-size", type=_chunk_size, default=None, metavar="N",
        help="nodes per lock-step batch and per checkpoint (default 64)",
    )  # fmt: skip
    p.add_argument(
        "--threads", type=_threads, default=None, metavar="N",
        help="MuJoCo threads per lock-step batch (default 1; the results do not "
        "depend on it)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``terramech``."""
    parser = argparse.ArgumentParser(
        prog="terramech",
        description="Traction of off-road vehicles on deformable soil (Bekker, "
        "Janosi-Hanamoto; Li & Sandu 2007). All inputs and outputs in SI units.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "wheel",
        help="one wheel for a given load: mode, sinkage, forces, torque",
        description="The single-wheel calculation for a given load.",
    )
    _add_wheel_options(p, load_required=True)
    p.set_defaults(func=_cmd_wheel)

    p = sub.add_parser(
        "sweep",
        help="one wheel over a range of slip, load or moisture",
        description="Evaluate one wheel over a range of one variable; print a table "
        "and optionally save a plot.",
    )
    p.add_argument("variable", choices=list(SWEEP_VARIABLES), help="what to vary")
    p.add_argument(
        "--start", type=float, required=True, help="first value (SI; moisture in %%)"
    )
    p.add_argument("--stop", type=float, required=True, help="last value")
    p.add_argument("--num", type=int, default=21, help="number of values (default 21)")
    p.add_argument("--plot", metavar="FILE.png", help="save a plot to this PNG")
    _add_wheel_options(p, load_required=False)
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser(
        "scenarios", help="list the built-in scenarios",
        description="List the built-in scenarios (run one with builtin:NAME).",
    )  # fmt: skip
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser(
        "run", help="run a car scenario or an uncertainty study (TOML or builtin:NAME)",
        description="Drive the MuJoCo car through a scenario and write results.nc, "
        "summary.json and plots into --out. A scenario with an [uncertainty] "
        "table runs every node (one model copy each, in lock-step chunks), saves "
        "each finished chunk under --out/checkpoints (the same command resumes "
        "from them; delete that folder to start afresh), and adds mean and std "
        "to the outputs.",
    )  # fmt: skip
    p.add_argument("scenario", help="a scenario TOML file, or builtin:NAME")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--quiet", action="store_true",
        help="print nothing on success (no progress bar either)",
    )  # fmt: skip
    _add_study_options(p)
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser(
        "paper", help="reproduce the paper's studies, Sets A to D",
        description="Run Li & Sandu's uncertainty studies (MODEL.md section 9): "
        "figures set-a-*.png ... set-d-*.png and timings.csv (collocation and "
        "500-run Monte Carlo wall times beside the paper's) into --out.",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--quick", action="store_true",
        help="short runs and few Monte Carlo samples: a few minutes in all",
    )  # fmt: skip
    p.add_argument(
        "--sets", default="abcd", metavar="LETTERS",
        help="which sets to run, e.g. 'c' or 'ab' (default abcd)",
    )  # fmt: skip
    p.add_argument(
        "--executor", default=None, metavar="NAME",
        help="inprocess (default), processes[:N], dask or dask://HOST:PORT",
    )  # fmt: skip
    _add_batch_options(p)
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser(
        "compare-ode", help="run a scenario with MuJoCo and the hand-coded ODE",
        description="Run a scenario with the MuJoCo car and the hand-coded 7-DOF "
        "ODE; write ode_comparison.json (per DOF max |diff| and over peak-to-peak, "
        "max_relative_error) and a plot overlaying the two.",
    )  # fmt: skip
    p.add_argument("scenario", help="a scenario TOML file, or builtin:NAME")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_compare_ode)

    from terramech._cli_render import register as register_render

    register_render(sub)

    p = sub.add_parser(
        "demo",
        help="the built-in default study: a wheel-soil sweep, a car run and a "
        "collocation study",
        description="Run the built-in default study and save its plots: a "
        "wheel-soil sweep, the car through builtin:set-c-heavy-20, and a "
        "collocation study of it with uncertain soil moisture.",
    )
    p.add_argument("--out", default="demo", help="output folder (default ./demo)")
    p.add_argument(
        "--scenario", default="set-c-heavy-20",
        help="built-in car scenario to run (default set-c-heavy-20)",
    )  # fmt: skip
    p.add_argument(
        "--study", default="auto",
        help="the collocation study to run: a scenario with [uncertainty] (file or "
        "builtin:NAME), or auto (default): the car scenario with moisture uniform "
        "on [0, 30] %%, collocation order 4 (for set-c-heavy-20 that is "
        "builtin:set-c-heavy-20-moisture)",
    )  # fmt: skip
    _add_study_options(p)
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if hasattr(args, "moisture"):
        args.moisture_given = args.moisture is not None
        if args.moisture is None:
            args.moisture = 15.0
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except ValueError as error:  # user input: one line, no traceback
        print(f"terramech: error: {_as_flag(str(error))}", file=sys.stderr)
        return 2
