"""Wheel evaluations per second: 10^4 wheels in one call against a loop.

Run: ``.venv/bin/python benchmarks/bench_wheel.py [--quick]``.

Both paths solve the same wheels (loads, moistures and slips drawn once) with
``solve_load`` and ``solve_gap``; the ratio of the two rates is the figure
to quote (this machine is shared and noisy: absolute times vary, ratios
measured in one run much less). Each figure is the median of repeats.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from terramech import Soil, Tire, solve_gap, solve_load


def _median_time(func, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Measure and print the rates; returns them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer wheels and repeats")
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    n_vec = 2_000 if args.quick else 10_000
    n_loop = 50 if args.quick else 300
    repeats = 3 if args.quick else 5

    rng = np.random.default_rng(0)
    loads = rng.uniform(500.0, 15_000.0, n_vec)
    gaps = rng.uniform(0.005, 0.08, n_vec)
    moisture = rng.uniform(0.0, 30.0, n_vec)
    slip = rng.uniform(0.05, 0.6, n_vec)
    tire, soil = Tire(slip=slip), Soil.michigan_sandy_loam(moisture)
    k1 = 250e3

    figures: dict[str, float] = {}
    for name, solve, x in (("load", solve_load, loads), ("gap", solve_gap, gaps)):
        extra = () if name == "load" else (k1,)
        t_vec = _median_time(
            lambda s=solve, x=x, e=extra: s(x, tire, soil, *e), repeats
        )
        singles = [
            (x[k], Tire(slip=slip[k]), Soil.michigan_sandy_loam(moisture[k]))
            for k in range(n_loop)
        ]

        def loop(s=solve, e=extra, singles=singles):
            for xk, tk, sk in singles:
                s(xk, tk, sk, *e)

        t_loop = _median_time(loop, repeats)
        rate_vec, rate_loop = n_vec / t_vec, n_loop / t_loop
        figures[f"wheels_per_s_vectorised_{name}"] = rate_vec
        figures[f"wheels_per_s_loop_{name}"] = rate_loop
        figures[f"vectorised_speedup_{name}"] = rate_vec / rate_loop
        print(
            f"solve_{name}: {n_vec} wheels in one call {rate_vec:10.0f} wheels/s; "
            f"loop of single wheels {rate_loop:8.0f} wheels/s; "
            f"ratio {rate_vec / rate_loop:6.1f}x"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return figures


if __name__ == "__main__":
    main()
