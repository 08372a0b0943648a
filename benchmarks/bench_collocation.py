"""Collocation against 500-run Monte Carlo, and batched copies against a loop.

Run: ``.venv/bin/python benchmarks/bench_collocation.py [--quick] [--json FILE]``.

For Set C, heavy cargo at 20 m/s, moisture uniform on [0, 30] % (5 s; 0.5 s
with ``--quick``), all in this process (the in-process executor):

1. the wall time of a 500-run Monte Carlo study (chunks of 64 copies in
   lock step) and of collocation studies of orders 2 to 6 (3 to 7 nodes,
   plus the deterministic run), with the collocation mean and std of the
   front-left drawbar pull, sinkage and tractive force against the Monte
   Carlo ones (rms over time, over the Monte Carlo std);
2. the order-6 nodes run as one lock-step batch against one copy at a time
   (chunks of one): ``batched_speedup``; and 64 copies (0.5 s runs) the
   same way: ``batched_speedup_64``.

The paper's figures for this case are 36 h of Monte Carlo against 20 min
of collocation (docs/model.md §9). Times measured in one run; the machine
is shared and noisy, and 2 vCPUs give about one core of throughput, so no
process or thread scaling is measured here.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from terramech.scenario import parse_scenario
from terramech.study.runner import run_study

PAPER_MC_S = 36 * 3600.0
PAPER_PC_S = 20 * 60.0

HEAD = """[vehicle]
cargo_mass = 2000
[terrain]
kind = "sinusoidal"
[run]
speed = 20
duration = {duration}
"""
MOISTURE = """[[uncertainty.parameter]]
name = "soil.moisture"
distribution = "uniform"
low = 0.0
high = 30.0
"""


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def main(argv: list[str] | None = None) -> dict:
    """Measure and print; returns the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="0.5 s runs")
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    duration = 0.5 if args.quick else 5.0
    head = HEAD.format(duration=duration)

    def study(table: str, **kw):
        scenario = parse_scenario(head + "[uncertainty]\n" + table + MOISTURE, "bench")
        start = time.perf_counter()
        result = run_study(scenario, **kw)
        return result, time.perf_counter() - start

    mc, mc_wall = study('method = "montecarlo"\nsamples = 500\nseed = 0\n')
    figures: dict = {
        "duration_s": duration,
        "monte_carlo_500_s": mc_wall,
        "paper_monte_carlo_500_s": PAPER_MC_S,
        "paper_collocation_s": PAPER_PC_S,
        "collocation": {},
    }
    print(f"Set C heavy cargo, 20 m/s, uncertain moisture, {duration:g} s runs")
    print(
        "  (|PC - MC|: rms over time, worst of the FL drawbar pull, sinkage and "
        "tractive force; 500 random runs alone scatter by ~1/sqrt(500) = 4.5 % of "
        "the std in the mean)"
    )
    print(
        f"  Monte Carlo, 500 runs: {mc_wall:8.1f} s   "
        f"(paper: 36 h = {PAPER_MC_S:.0f} s)"
    )
    for order in range(2, 7):
        pc, wall = study(f"order = {order}\n")
        agreement = {}
        for name in ("drawbar_pull", "sinkage", "tractive_force"):
            scale = _rms(mc.std(name)[:, 0])
            agreement[name] = {
                "mean": _rms(pc.mean(name)[:, 0] - mc.mean(name)[:, 0]) / scale,
                "std": _rms(pc.std(name)[:, 0] - mc.std(name)[:, 0]) / scale,
            }
        worst_mean = max(v["mean"] for v in agreement.values())
        worst_std = max(v["std"] for v in agreement.values())
        figures["collocation"][order] = {
            "nodes": pc.nodes.n_nodes,
            "wall_s": wall,
            "speedup_vs_monte_carlo": mc_wall / wall,
            "vs_monte_carlo": agreement,
        }
        print(
            f"  collocation order {order} ({pc.nodes.n_nodes} nodes): {wall:7.1f} s   "
            f"{mc_wall / wall:5.1f}x faster than MC; |PC - MC| / MC std: mean "
            f"{worst_mean:.1%}, std {worst_std:.1%}"
        )
    print(
        f"  (paper: collocation 20 min = {PAPER_PC_S:.0f} s, "
        f"{PAPER_MC_S / PAPER_PC_S:.0f}x)"
    )

    batched, batched_wall = study("order = 6\n", chunk_size=64)
    alone, alone_wall = study("order = 6\n", chunk_size=1)
    same = all(
        np.array_equal(
            batched.raw[k], alone.raw[k], equal_nan=batched.raw[k].dtype.kind == "f"
        )
        for k in batched.raw
        if k != "wall_time_s"
    )
    figures.update(
        batched_s=batched_wall,
        one_copy_at_a_time_s=alone_wall,
        batched_speedup=alone_wall / batched_wall,
        batched_equals_one_at_a_time=same,
    )
    print(
        f"  7 nodes + the deterministic run: one lock-step batch {batched_wall:.1f} s, "
        f"one copy at a time {alone_wall:.1f} s ({alone_wall / batched_wall:.1f}x); "
        f"identical: {same}"
    )
    # 64 nodes (Monte Carlo draws) of 0.5 s runs, whatever --quick says: the
    # batch size a study uses, against 64 separate runs.
    short = HEAD.format(duration=0.5) + "[uncertainty]\n"
    draws = parse_scenario(
        short + 'method = "montecarlo"\nsamples = 63\nseed = 1\n' + MOISTURE, "b64"
    )  # 63 draws + the deterministic run: 64 copies
    start = time.perf_counter()
    run_study(draws, chunk_size=64)
    batch64 = time.perf_counter() - start
    start = time.perf_counter()
    run_study(draws, chunk_size=1)
    loop64 = time.perf_counter() - start
    figures.update(
        batch_of_64_s=batch64,
        loop_of_64_s=loop64,
        batched_speedup_64=loop64 / batch64,
        per_copy_step_us_64=batch64 / 64 / 500 * 1e6,
    )
    print(
        f"  64 copies, 0.5 s runs: one lock-step batch {batch64:.1f} s "
        f"({batch64 / 64 / 500 * 1e6:.0f} us per copy-step), one copy at a time "
        f"{loop64:.1f} s ({loop64 / batch64:.1f}x)"
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return figures


if __name__ == "__main__":
    main()
