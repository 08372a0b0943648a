"""``terramech run``, ``scenarios``, ``paper``, ``compare-ode`` and ``demo``.

Each command writes its data files (:mod:`terramech.study.write`) and then
its figures (:mod:`terramech.viz`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from terramech.cli.wheel import print_table, units
from terramech.errors import InputError
from terramech.folders import hold_folder
from terramech.vehicle.mobility import OFF_TERRAIN

__all__ = ["OUT_FLAGS", "STUDY_FLAGS", "register"]

#: The output folder's flag (for error messages).
OUT_FLAGS = {"out": "--out"}

#: The inputs the study options set, and their flags (for error messages).
STUDY_FLAGS = {
    **OUT_FLAGS,
    "executor": "--executor",
    "chunk_size": "--chunk-size",
    "threads": "--threads",
    "sets": "--sets",
}

#: Failed nodes listed one per line after a study (the rest are counted).
_FAILURES_SHOWN = 20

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


def _cmd_scenarios(args) -> int:
    from terramech.scenario import BUILTIN_SCENARIOS, key_reference

    if args.keys:
        rows = [("key", "units", "default", "allowed", "uncertain")]
        rows += [tuple(row) for row in key_reference()]
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        for r in rows:
            cells = [c.ljust(w) for c, w in zip(r[:4], widths, strict=True)]
            print("  ".join([*cells, r[4]]).rstrip())
        return 0
    width = max(map(len, BUILTIN_SCENARIOS))
    for name, (description, _) in BUILTIN_SCENARIOS.items():
        print(f"builtin:{name:<{width}}  {description}")
    return 0


def _write_run(out, result, scenario, wall: float, terrain: dict) -> dict[str, Path]:
    """A run's results.nc and summary.json, then its figures."""
    from terramech.study.datasets import run_contents
    from terramech.study.write import write_results

    contents = run_contents(result, scenario, wall_time_s=wall)  # once, for both
    paths = write_results(
        out, result, scenario, wall_time_s=wall, terrain=terrain, contents=contents
    )
    from terramech.viz.plots import plot_run  # matplotlib: after the results

    paths.update(plot_run(contents, out))
    return paths


def _cmd_run(args) -> int:
    from terramech.scenario import load_scenario
    from terramech.study.single import run_scenario

    scenario = load_scenario(args.scenario)  # refused before anything is written
    if scenario.uncertainty is not None:
        return _run_study(scenario, args)  # holds the folder itself
    with hold_folder(args.out):  # probed and held before anything runs
        result, wall, terrain = run_scenario(scenario)
        paths = _write_run(args.out, result, scenario, wall, terrain)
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
        if scenario.run.drive != "prescribed":
            print(f"  mobility: {_mobility_line(result)}")
    if not result.complete and result.message.startswith(OFF_TERRAIN):
        print(f"terramech: note: {result.message}", file=sys.stderr)
        return 0
    if not result.complete:
        print(
            f"terramech: error: the run stopped early and is marked incomplete in "
            f"{paths['results']}: {result.message}",
            file=sys.stderr,
        )
        return 1
    return 0


def _mobility_line(result) -> str:
    """A run's GO/NO-GO in one line (summary.json's ``mobility``)."""
    from terramech.vehicle.mobility import run_mobility

    m = run_mobility(result)
    speeds = f"speed made good {m.mean_speed:.3g} m/s, final {m.final_speed:.3g} m/s"
    if m.go:
        return f"GO: {speeds}"
    return (
        f"NO-GO ({m.reason}) at t = {m.stop_time:.3g} s, x = {m.stop_x:.3g} m: {speeds}"
    )


def _describe_study(scenario) -> str:
    spec = scenario.uncertainty
    names = ", ".join(p.name for p in spec.parameters)
    if spec.method == "collocation" and spec.rule == "adaptive":
        return (
            f"collocation, adaptive sparse grid to a relative error of the std of "
            f"{spec.tolerance:g}, at most {spec.max_nodes} nodes; uncertain: {names}"
        )
    if spec.method == "collocation":
        how = f"collocation, {spec.rule} grid of order {spec.order}"
    else:
        how = f"Monte Carlo, {spec.samples} {spec.sampling} samples (seed {spec.seed})"
    return f"{how}, {spec.nodes().n_nodes} nodes; uncertain: {names}"


def _run_study(scenario, args, out=None) -> int:
    """Run a scenario's [uncertainty] study into its folder; print what it did."""
    from terramech.study.runner import run_study
    from terramech.study.write import write_study
    from terramech.viz.study_plots import plot_study

    given = args.out if out is None else out  # as typed: Path("") would be "."
    quiet = getattr(args, "quiet", False)

    def say(message: str) -> None:
        if not quiet:
            print(f"  {message}", flush=True)

    with hold_folder(given) as out:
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
        paths.update(plot_study(result, out))
        if scenario.run.drive != "prescribed":  # does it get through?
            from terramech.viz.go_plot import plot_go

            paths["go"] = plot_go(result, Path(out) / "go.png")
    if not quiet:
        ran = result.nodes.n_nodes - result.nodes_resumed
        print(
            f"{scenario.name}: {ran} nodes run, {result.nodes_resumed} reused, in "
            f"{result.wall_time_s:.2f} s; wrote"
        )
        for path in paths.values():
            print(f"  {path}")
    refinement = result.refinement
    if refinement is not None and not quiet:
        reached = "-" if refinement.reached is None else f"{refinement.reached:.3g}"
        met = "met" if refinement.stopped == "tolerance" else "stopped short of"
        print(
            f"{scenario.name}: refinement {met} the tolerance "
            f"{refinement.tolerance:g}: error estimate {reached} "
            f"({refinement.worst_output}) at "
            f"{refinement.nodes} nodes; {refinement.reason}"
        )
    failures = result.failures()
    if failures:
        print(
            f"terramech: error: {len(failures)} run(s) stopped early; each is NaN "
            f"from its stop in {paths['results']}, and so are the statistics "
            f"(summary.json: statistics_valid_until_s):",
            file=sys.stderr,
        )
        shown = list(failures.items())[:_FAILURES_SHOWN]
        for node, message in shown:
            which = "deterministic run" if node < 0 else f"node {node}"
            print(f"  {which}: {message}", file=sys.stderr)
        if len(failures) > len(shown):
            print(
                f"  ... and {len(failures) - len(shown)} more (results.nc: complete, "
                "message)",
                file=sys.stderr,
            )
        return 1
    return 0


def _cmd_paper(args) -> int:
    with hold_folder(args.out):
        return _run_paper(args)


def _run_paper(args) -> int:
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
    from terramech.scenario import load_scenario
    from terramech.study.compare import compare_ode, write_comparison
    from terramech.viz.plots import plot_comparison

    scenario = load_scenario(args.scenario)
    with hold_folder(args.out):
        mj, ode, report = compare_ode(scenario)
        paths = write_comparison(args.out, report)
        paths["plot"] = Path(args.out) / "ode_comparison.png"
        plot_comparison(mj, ode, paths["plot"], title=report["scenario"])
    print(
        f"{scenario.name}: MuJoCo {report['wall_time_mujoco_s']:.2f} s, ODE "
        f"{report['wall_time_ode_s']:.2f} s"
    )
    for dof, e in report["per_dof"].items():
        relative = (
            f"/ peak-to-peak {e['relative_error']:.2%}"
            if e["relative_error"] is not None
            else f"(at rest: peak-to-peak {e['peak_to_peak']:.1e})"
        )
        print(f"  {dof:<10} max |diff| {e['max_abs_error']:.3e}  {relative}")
    if report["worst_dof"] is None:
        print(f"every DOF at rest; max_abs_error {report['max_abs_error']:.3e}")
    else:
        print(
            f"max_relative_error {report['max_relative_error']:.2%} "
            f"({report['worst_dof']})"
        )
    for p in paths.values():
        print(f"  {p}")
    return 0


def _cmd_demo(args) -> int:
    with hold_folder(args.out):
        return _run_demo(args)


def _run_demo(args) -> int:
    from terramech.scenario import load_scenario
    from terramech.study.datasets import summary
    from terramech.study.single import run_scenario
    from terramech.viz.plots import plot_demo
    from terramech.wheel import Soil, Tire, sweep

    out = Path(args.out)
    soil, tire = Soil.michigan_sandy_loam(15.0), Tire()
    by_load = sweep("load", np.linspace(500.0, 20000.0, 40), tire=tire, soil=soil)
    # Static wheel loads of the light- and heavy-cargo car (docs/model.md §8).
    by_slip = [
        sweep("slip", np.linspace(0.0, 1.0, 21), load=w, tire=tire, soil=soil)
        for w in (4800.0, 10000.0)
    ]
    print("One wheel on Michigan sandy loam at 15 % moisture, slip 0.2, p_agp 200 kPa")
    print_table(by_load.rows()[::3], units("load"))
    for s in by_slip:
        print(f"\nAgainst slip at W = {s.load[0]:.0f} N")
        rows = [
            {**r, "Fd/W": float(c)}
            for r, c in zip(s.rows(), s.drawbar_pull_coefficient, strict=True)
        ]
        print_table(rows[::2], {**units("slip"), "Fd/W": "-"})
    path = out / "wheel_sweep.png"
    plot_demo(by_load, by_slip, path)
    print(f"\nplot written to {path}")

    scenario = load_scenario(f"builtin:{args.scenario}")
    print(f"\nThe car: builtin:{scenario.name} ({scenario.run.duration:g} s) ...")
    result, wall, terrain = run_scenario(scenario)
    paths = _write_run(out / scenario.name, result, scenario, wall, terrain)
    fractions = summary(result, scenario, wall_time_s=wall)["mode_fraction"]["FL"]
    shares = ", ".join(f"{k} {v:.0%}" for k, v in fractions.items())
    print(f"front-left wheel modes: {shares}; {wall:.1f} s wall time")
    for p in paths.values():
        print(f"  {p}")
    from terramech.cli.render import write_demo_video

    video = write_demo_video(paths["results"], out / f"{scenario.name}.mp4")
    if video:
        print(f"  {video}")
    status = 0 if result.complete else 1

    study = _demo_study(args)
    print(f"\nThe collocation study: {study.name} ...")
    status = max(status, _run_study(study, args, out=out / study.name))
    return status


def _demo_study(args):
    """The demo's study: ``--study``, or the car scenario with uncertain moisture."""
    from terramech.scenario import BUILTIN_SCENARIOS, load_scenario, parse_scenario

    if args.study != "auto":
        study = load_scenario(args.study)
        if study.uncertainty is None:
            raise InputError(
                "--study",
                f"must be a scenario with an [uncertainty] table; got {args.study!r}, "
                "a deterministic one. Give e.g. builtin:set-c-heavy-20-moisture.",
            )
        return study
    text = BUILTIN_SCENARIOS[args.scenario][1]
    if "[uncertainty]" not in text:
        text += DEMO_UNCERTAINTY
    return parse_scenario(text, name=f"{args.scenario}-moisture")


def _positive_integer(what: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(
                f"must be an integer >= 1 ({what}); got {text!r}"
            )
        return value

    return parse


def _add_batch_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--chunk-size", type=_positive_integer("nodes per lock-step batch"),
        default=None, metavar="N",
        help="nodes per lock-step batch and per checkpoint (default 64)",
    )  # fmt: skip
    p.add_argument(
        "--threads", type=_positive_integer("MuJoCo threads per batch"),
        default=None, metavar="N",
        help="MuJoCo threads per lock-step batch (default 1; the results do not "
        "depend on it)",
    )  # fmt: skip
    p.set_defaults(flags=STUDY_FLAGS)


def _add_study_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--executor", default=None, metavar="NAME",
        help="where the nodes of an [uncertainty] study run: inprocess (default), "
        "processes[:N] (local processes), dask (a local dask cluster) or "
        "dask://HOST:PORT (a running scheduler)",
    )  # fmt: skip
    _add_batch_options(p)


def register(subparsers) -> None:
    """Add ``scenarios``, ``run``, ``paper``, ``compare-ode`` and ``demo``."""
    p = subparsers.add_parser(
        "scenarios", help="list the built-in scenarios (or, with --keys, every key)",
        description="List the built-in scenarios (run one with builtin:NAME), or "
        "with --keys every scenario key with its units, default, allowed values "
        "and whether a study may make it uncertain.",
    )  # fmt: skip
    p.add_argument(
        "--keys", action="store_true", help="list every scenario key instead"
    )
    p.set_defaults(func=_cmd_scenarios)

    p = subparsers.add_parser(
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

    p = subparsers.add_parser(
        "paper", help="reproduce the paper's studies, Sets A to D",
        description="Run Li & Sandu's uncertainty studies (docs/model.md §9): "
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

    p = subparsers.add_parser(
        "compare-ode", help="run a scenario with MuJoCo and the hand-coded ODE",
        description="Run a scenario with the MuJoCo car and the hand-coded 7-DOF "
        "ODE; write ode_comparison.json (per DOF max |diff| and over peak-to-peak, "
        "max_relative_error) and a plot overlaying the two.",
    )  # fmt: skip
    p.add_argument("scenario", help="a scenario TOML file, or builtin:NAME")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_cmd_compare_ode, flags=OUT_FLAGS)


def register_demo(subparsers) -> None:
    """Add ``demo`` (last in the help, as the README's first command runs it)."""
    p = subparsers.add_parser(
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
