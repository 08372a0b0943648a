"""The step figures of two versions of the code, interleaved in one window.

Run: ``.venv/bin/python benchmarks/compare_commits.py BASE [--rounds 5]``
(BASE a git revision, e.g. ``HEAD~1``; it is compared with the working
tree, or with ``--head REV``).

The machine this runs on is shared and noisy: a figure measured minutes
apart moves by tens of percent. So each round runs every version once, in a
fresh process each, one after the other, and each process takes the fastest
of ``--repeats`` timings (the one least disturbed). The report gives, per
figure, the median over rounds and the ratio head / base. Each version runs
with its own ``terramech`` and its own ``benchmarks/run.py`` (whose imports
name the API; they exist in every version since the batch benchmark).

Figures (Set C heavy cargo at 20 m/s, 1 s runs, Euler 1 ms, 64 copies):

- ``bare_us``: ``mujoco.batch`` step, springs only, per copy-step;
- ``coupled_run_us``: ``simulate_copies`` with its setup, per copy-step;
- ``coupled_run_2threads_us``: the same on two MuJoCo threads;
- ``loop_us``: one ``simulate`` run, per step;
- ``ode_s``: one ``simulate_ode`` run of 2 s (RK45, rtol 3.2e-5, the
  accuracy of MuJoCo's RK4 at 5 ms).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: What each process runs, in the version's own tree (``run`` is its
#: benchmarks/run.py). Prints one JSON object.
_MEASURE = r"""
import json, sys, time
import mujoco
import run as R

def fastest(f, repeats):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter(); f(); best = min(best, time.perf_counter() - t)
    return best

repeats = int(sys.argv[1])
n = 64
short = R.Run(speed=20.0, duration=1.0)
copies = R._copies(n, short)
model = R.load_model(R.HEAVY, copies[0].heightfield)
model.opt.timestep = short.timestep
batch = mujoco.batch.Batch(model, n, nthread=1, persistent=True)
batch.forward()

def bare():
    for _ in range(short.n_steps):
        batch.step()

c, ground = copies[0], R.SoilGround()
R.simulate_copies(copies)  # tables and compiled kernels, outside the timing
R.simulate(c.heightfield, vehicle=c.vehicle, ground=ground, run=c.run)
ode_run = R.Run(speed=20.0, duration=2.0)
hf = R.run_heightfield(R.Sinusoidal(), R.HEAVY, ode_run)

def ode():
    R.simulate_ode(hf, vehicle=R.HEAVY, ground=ground, run=ode_run,
                   rtol=3.1623e-5, atol=3.1623e-8)

ode()
steps = short.n_steps * n
print(json.dumps({
    "bare_us": fastest(bare, repeats) / steps * 1e6,
    "coupled_run_us": fastest(lambda: R.simulate_copies(copies), repeats)
    / steps * 1e6,
    "coupled_run_2threads_us": fastest(
        lambda: R.simulate_copies(copies, nthread=2), repeats) / steps * 1e6,
    "loop_us": fastest(lambda: R.simulate(
        c.heightfield, vehicle=c.vehicle, ground=ground, run=c.run), repeats)
    / short.n_steps * 1e6,
    "ode_s": fastest(ode, repeats),
}))
"""


def _worktree(rev: str, into: Path) -> Path:
    """A detached checkout of ``rev`` under ``into``."""
    path = into / rev.replace("/", "_").replace("~", "_").replace("^", "_")
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), rev],
        check=True,
        capture_output=True,
    )
    return path


def _measure(tree: Path, repeats: int) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=f"{tree}{os.pathsep}{tree / 'benchmarks'}")
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(repeats)],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="git revision to compare against")
    parser.add_argument("--head", help="git revision (default: the working tree)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds (default 5)")
    parser.add_argument(
        "--repeats", type=int, default=9, help="timings per process (default 9)"
    )
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.repeats < 1:
        parser.error("--rounds and --repeats must be at least 1")
    with tempfile.TemporaryDirectory(prefix="terramech-compare-") as tmp:
        trees = {"base": _worktree(args.base, Path(tmp))}
        trees["head"] = _worktree(args.head, Path(tmp)) if args.head else ROOT
        try:
            rounds: dict[str, list[dict[str, float]]] = {"base": [], "head": []}
            for k in range(args.rounds):
                for name, tree in trees.items():
                    rounds[name].append(_measure(tree, args.repeats))
                print(f"round {k + 1}/{args.rounds} done", file=sys.stderr)
        finally:
            for tree in trees.values():
                if tree != ROOT:
                    subprocess.run(
                        ["git", "-C", str(ROOT), "worktree", "remove", "--force",
                         str(tree)],
                        check=False,
                    )  # fmt: skip
    figures = {
        name: {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        for name, runs in rounds.items()
    }
    label = {"base": args.base, "head": args.head or "working tree"}
    print(f"{'figure':26s} {label['base']:>14s} {label['head']:>14s}  head/base")
    for key in figures["base"]:
        b, h = figures["base"][key], figures["head"][key]
        print(f"{key:26s} {b:14.4g} {h:14.4g}  {h / b:9.3f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"revisions": label, **figures}, f, indent=2)
    return figures


if __name__ == "__main__":
    main()
