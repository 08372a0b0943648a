"""Two hand-written pieces of terramech against the library alternatives.

Run: ``.venv/bin/pip install tqdm && .venv/bin/python
benchmarks/bench_library_choices.py [--quick] [--json FILE]`` (tqdm is not a
dependency of terramech: this script is what decided so; scipy >= 1.15).

1. Progress bars: terramech's ``ProgressBar`` (study nodes, video frames)
   against ``tqdm.tqdm``:

   a. the cost of one ``update`` call in microseconds (median over repeats
      of 10^5 calls; 2 x 10^4 with ``--quick``) when the bar draws nothing
      (disabled, or the stream is not a terminal) and when it draws to a fake
      terminal (an ``io.StringIO`` whose ``isatty()`` is True), plus the cost
      of one forced redraw;
   b. tqdm's import time (``python -X importtime -c "import tqdm"``,
      cumulative microseconds, median of fresh processes; also after
      ``import terramech``, which loads part of what tqdm needs) beside the
      own import time of ``terramech.progress``;
   c. whether tqdm does what ours does: fractional counts, an initial count
      for resumed work that does not count in the rate, drawing only on a
      terminal (``disable=None``), and a final line on ``close``.

2. Root finding: the rigid wheel in series with the tire spring, as
   ``solve_gap`` solves it (find z in (0, min(gap, R)) with
   N_rigid(z) = k1 (gap - z), |N - W| <= 1e-6 W), for M wheels with gaps
   uniform in [0.005, 0.12] m, ``Tire()``, Michigan sandy loam at 15 %
   moisture and k1 = 250 kN/m. terramech's ``solve_increasing``, called by
   ``solve.rigid_series_root`` as ``solve_gap`` calls it (cold: from its
   series guess; warm: from the converged root perturbed by a relative 1e-4)
   against ``scipy.optimize.elementwise.find_root`` (cold:
   the bracket [0, min(gap, R)]; warm: a bracket [0.99 z, 1.01 z] around the
   warm value, given directly or grown by ``bracket_root``). For M = 4, 64 and
   10^4: the wall time per call (median of repeats, all methods interleaved
   in one process), the calls of the residual and the element evaluations
   (scipy's including the one extra evaluation of the integrals that gives
   the forces at its root; ours returns them from its last evaluation) and
   the largest |N - W| / W at the returned roots.

The machine this was written on is shared and noisy: compare the ratios of
figures printed by one run, not absolute times across runs.
"""

from __future__ import annotations

import argparse
import io
import json
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import elementwise

try:
    import tqdm
except ImportError:
    raise SystemExit(
        "bench_library_choices.py needs tqdm, the alternative it measures: "
        ".venv/bin/pip install tqdm"
    ) from None

# --- terramech: the only block that names its modules (paths may move) -----
# (internals on purpose: the benchmark times the pieces themselves)
from terramech import Soil, Tire, solve_gap
from terramech import progress as progress_module
from terramech.progress import ProgressBar
from terramech.wheel.bekker import broadcast_shape, flatten
from terramech.wheel.rigid import rigid_forces
from terramech.wheel.solve import rigid_series_root

# -----------------------------------------------------------------------------

#: The study's relative load tolerance and quadrature points.
RTOL = 1e-6
POINTS = 16
#: Tire stiffness k1 [N/m] and the gap range [m].
K1 = 250e3
GAP_RANGE = (0.005, 0.12)
#: Relative perturbation of the warm start, and the half-width of scipy's
#: narrowed warm bracket.
WARM_PERTURBATION = 1e-4
WARM_BRACKET = 0.01


class FakeTTY(io.StringIO):
    """A string buffer that claims to be a terminal."""

    def isatty(self) -> bool:
        """Claim to be a terminal."""
        return True


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


# --- 1. Progress bars ---------------------------------------------------------


def _per_call_us(make: Callable[[], Callable[[int], object]], calls, repeats):
    """Median microseconds per call of ``make()(i)`` for i in range(calls)."""
    times = []
    for _ in range(repeats):
        step = make()
        start = time.perf_counter()
        for i in range(calls):
            step(i)
        times.append((time.perf_counter() - start) / calls * 1e6)
        closer = getattr(step, "close", None)
        if closer is not None:
            closer()
    return _median(times)


class _Step:
    """A callable that advances one bar by one unit; ``close`` ends it."""

    def __init__(self, step, close=None):
        self.step, self.close = step, close or (lambda: None)

    def __call__(self, i):
        return self.step(i)


def _progress_cases(total: int) -> dict[str, Callable[[], _Step]]:
    """The update paths to time, by name: ``make() -> _Step``."""

    def noop():
        def step(i):
            return None

        return _Step(step)

    def ours(stream, enabled=True, force=False, frac=0.5):
        def make():
            bar = ProgressBar(total, 0.0, enabled=enabled, stream=stream())
            if force:
                return _Step(lambda i: bar.update(i * frac, force=True), bar.close)
            return _Step(lambda i: bar.update(i * frac), bar.close)

        return make

    def tq(stream, disable, how):
        def make():
            bar = tqdm.tqdm(
                total=total,
                initial=0,
                disable=disable,
                file=stream(),
                mininterval=0.25,
                unit="node",
            )
            if how == "update1":
                step = bar.update
                return _Step(lambda i: step(1), bar.close)
            if how == "absolute":
                # ours' API: set the (fractional) count done.
                def absolute(i):
                    bar.update(0.5 * i - bar.n)

                return _Step(absolute, bar.close)

            def assign(i):  # "n assignment + refresh()": a draw every call
                bar.n = 0.5 * i
                bar.refresh()

            return _Step(assign, bar.close)

        return make

    return {
        "empty call (baseline)": noop,
        "ours ProgressBar, not a TTY": ours(io.StringIO),
        "ours ProgressBar, TTY, enabled=False": ours(FakeTTY, enabled=False),
        "ours ProgressBar, TTY (<= 4 draws/s)": ours(FakeTTY),
        "tqdm disable=True": tq(io.StringIO, True, "update1"),
        "tqdm disable=None, not a TTY": tq(io.StringIO, None, "update1"),
        "tqdm TTY update(1) (mininterval 0.25)": tq(FakeTTY, None, "update1"),
        "tqdm TTY update(done - n) (float)": tq(FakeTTY, None, "absolute"),
        # Every call draws: fewer calls.
        "draw: ours ProgressBar update(force=True)": ours(FakeTTY, force=True),
        "draw: tqdm n = ...; refresh()": tq(FakeTTY, None, "assign"),
    }


def _import_us(module: str, processes: int, *, before: str = "", own=False):
    """Median import time [us] of ``module`` in fresh processes.

    Cumulative (``module`` and what it imports that was not yet loaded), after
    importing ``before``; with ``own``, the module's own (self) time only, for
    a submodule whose parent package is imported under its line.
    """
    code = f"import {before}; import {module}" if before else f"import {module}"
    values = []
    for _ in range(processes):
        out = subprocess.run(
            [sys.executable, "-X", "importtime", "-c", code],
            capture_output=True,
            text=True,
            check=True,
        ).stderr
        for line in out.splitlines():
            parts = line.split("|")
            if len(parts) == 3 and parts[2].strip() == module:
                self_us = float(parts[0].rsplit(":", 1)[1])
                values.append(self_us if own else float(parts[1]))
    return _median(values)


def _tail(stream: io.StringIO) -> str:
    """The last drawn line of a stream written with carriage returns."""
    text = stream.getvalue().rstrip("\n")
    return text.split("\r")[-1].strip()


def _remaining_s(line: str, pattern: str) -> float:
    match = re.search(pattern, line)
    if match is None:
        return float("nan")
    fields = [int(x) for x in match.group(1).split(":")]
    seconds = 0
    for value in fields:
        seconds = 60 * seconds + value
    return float(seconds)


def _progress_features() -> dict[str, object]:
    """Check, by running both, what tqdm does of what ours does."""
    out: dict[str, object] = {}

    # Fractional counts.
    s = FakeTTY()
    bar = tqdm.tqdm(total=500, initial=12.5, file=s, mininterval=0, unit="node")
    for _ in range(3):
        bar.update(0.1)
    out["tqdm_float_n"] = bar.n
    out["tqdm_float_line"] = _tail(s)
    bar.close()
    s = FakeTTY()
    bar = tqdm.tqdm(
        total=500,
        initial=12.5,
        file=s,
        mininterval=0,
        bar_format="nodes {n:.1f}/{total_fmt} {bar} {elapsed}<{remaining}",
    )
    bar.update(0.3)
    out["tqdm_float_line_bar_format"] = _tail(s)
    bar.close()
    s = FakeTTY()
    ours = ProgressBar(500, 12.5, stream=s)
    ours.update(12.8, force=True)
    out["ours_float_line"] = _tail(s)

    # Resumed work: 10 of 100 done at the start, 10 more in 10 s. Excluding
    # the initial count, 80 s remain; counting it, 40 s.
    for smoothing in (0.3, 0.0):
        s = FakeTTY()
        bar = tqdm.tqdm(
            total=100, initial=10, file=s, mininterval=0, smoothing=smoothing
        )
        clock = [1000.0]
        bar._time = lambda clock=clock: clock[0]
        bar.start_t = bar.last_print_t = 1000.0
        clock[0] = 1010.0
        bar.update(10)
        key = f"tqdm_remaining_s_smoothing_{smoothing:g}"
        out[key] = _remaining_s(_tail(s), r"<(\d+(?::\d\d)+)")
        clock[0] = 1020.0
        bar.update(10)
        bar.close()
        out[key.replace("remaining", "close_rate")] = (
            _tail(s).split(",")[-1].strip(" ]")
        )
    s = FakeTTY()
    ours = ProgressBar(100, 10, stream=s)
    ours.start -= 10.0
    ours.update(20, force=True)
    out["ours_remaining_s"] = _remaining_s(_tail(s), r"remaining (\d+(?::\d\d)+)")

    # Drawing only on a terminal.
    for name, disable in (("None", None), ("False", False)):
        s = io.StringIO()
        bar = tqdm.tqdm(total=10, file=s, disable=disable)
        bar.update(5)
        bar.close()
        out[f"tqdm_disable_{name}_writes_to_non_tty"] = bool(s.getvalue())
    s = FakeTTY()
    bar = tqdm.tqdm(total=10, file=s, disable=None)
    out["tqdm_draws_on_construction"] = bool(s.getvalue())
    out["tqdm_starts_monitor_thread"] = tqdm.tqdm.monitor is not None
    bar.close()
    s = io.StringIO()
    ours = ProgressBar(10, stream=s)
    ours.update(5, force=True)
    ours.close()
    out["ours_writes_to_non_tty"] = bool(s.getvalue())
    s = FakeTTY()
    ours = ProgressBar(10, stream=s)
    out["ours_draws_on_construction"] = bool(s.getvalue())

    # A final line on close (and closing twice writes nothing more).
    s = FakeTTY()
    bar = tqdm.tqdm(total=10, file=s, mininterval=0.25)
    bar.update(7)
    bar.close()
    first = s.getvalue()
    bar.close()
    out["tqdm_close_final_line"] = first.endswith("\n") and "7/10" in _tail(s)
    out["tqdm_close_idempotent"] = s.getvalue() == first
    s = FakeTTY()
    ours = ProgressBar(10, stream=s)
    ours.update(7)
    ours.close()
    first = s.getvalue()
    ours.close()
    out["ours_close_final_line"] = first.endswith("\n") and "7.0/10" in _tail(s)
    out["ours_close_idempotent"] = s.getvalue() == first

    # Past the total: ours clamps, tqdm counts on.
    s = FakeTTY()
    bar = tqdm.tqdm(total=10, file=s, mininterval=0)
    bar.update(12)
    out["tqdm_past_total_line"] = _tail(s)
    bar.close()
    return out


def bench_progress(calls: int, repeats: int, processes: int) -> dict[str, object]:
    """Per-call costs, import times and the feature checks of the bars."""
    per_call = {}
    for name, make in _progress_cases(total=calls).items():
        n = calls // 10 if name.startswith("draw") else calls
        per_call[name] = _per_call_us(make, n, repeats)
    package = progress_module.__name__.split(".")[0]
    imports = {
        "tqdm, fresh process": _import_us("tqdm", processes),
        f"tqdm, after import {package}": _import_us("tqdm", processes, before=package),
        f"{progress_module.__name__} (own)": _import_us(
            progress_module.__name__, processes, own=True
        ),
    }
    return {
        "update_us_per_call": per_call,
        "import_us_cumulative": imports,
        "features": _progress_features(),
    }


# --- 2. Root finding ----------------------------------------------------------


class Counter:
    """Counts the calls of a residual and the elements it evaluated."""

    def __init__(self):
        self.calls = 0
        self.elements = 0

    def add(self, n: int) -> None:
        """Record one call on ``n`` elements."""
        self.calls += 1
        self.elements += int(n)


class Problem:
    """The rigid series solve of ``solve_gap`` for M wheels."""

    def __init__(self, m: int, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.gap = rng.uniform(*GAP_RANGE, m)
        self.tire, self.soil = Tire(), Soil.michigan_sandy_loam(15.0)
        shape = broadcast_shape(self.gap, self.tire, self.soil)
        self.ws = flatten(shape, self.tire, self.soil)
        self.k1 = np.full(m, K1)
        self.hi = np.minimum(self.gap, self.ws.R)
        self.index = np.arange(m)

    def forces(self, z, index, counter: Counter) -> np.ndarray:
        """(4, m) rigid-wheel N, F, Fd, T at sinkage z of wheels ``index``."""
        counter.add(z.size)
        return rigid_forces(z, self.ws.take(index), POINTS)

    def load_error(self, z) -> float:
        """Largest |N - W| / W at z (one uncounted evaluation)."""
        N = rigid_forces(z, self.ws, POINTS)[0]
        W = self.k1 * (self.gap - z)
        return float(np.max(np.abs(N - W) / W))


def ours_solve(p: Problem, x0: np.ndarray | None, counter: Counter):
    """``solve_gap``'s own rigid step: returns (z, forces (4, M), converged)."""

    def forces(z, ws, points):
        counter.add(z.size)
        return rigid_forces(z, ws, points)

    root = rigid_series_root(p.gap, p.k1, p.ws, x0, RTOL, POINTS, forces=forces)
    return root.x, root.values, root.converged


def _scipy_residual(p: Problem, counter: Counter, relative: bool):
    """f(z, index) for find_root: (N - W) / (N + W), or N - W."""

    def f(z, index):
        N = p.forces(z, index, counter)[0]
        W = p.k1[index] * (p.gap[index] - z)
        return (N - W) / (N + W) if relative else N - W

    return f


#: |N - W| <= t (N + W) implies |N - W| <= 2 t / (1 - t) W = RTOL W.
MATCHED_TOLERANCES = {"fatol": RTOL / (2.0 + RTOL), "frtol": 0.0}


def scipy_solve(
    p: Problem, bracket, counter: Counter, *, relative=True, grow=False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """find_root on ``bracket``; then the forces at its root (one more call).

    ``relative``: the residual (N - W) / (N + W) with ``fatol`` chosen so that
    |N - W| <= RTOL W (find_root's tolerances are scalars, W varies per
    wheel); else N - W with find_root's default tolerances (the bracket
    closed to a few ulps). ``grow``: pass the bracket through ``bracket_root``
    (bounded by [0, min(gap, R)]) first.
    """
    f = _scipy_residual(p, counter, relative)
    lo, hi = bracket
    if grow:
        b = elementwise.bracket_root(f, lo, hi, xmin=0.0, xmax=p.hi, args=(p.index,))
        lo, hi = b.bracket
    tolerances = MATCHED_TOLERANCES if relative else None
    res = elementwise.find_root(f, (lo, hi), args=(p.index,), tolerances=tolerances)
    z = res.x
    return z, p.forces(z, p.index, counter), res.success


def _methods(p: Problem, z_ref: np.ndarray, rng) -> dict[str, Callable]:
    """The solves to compare, by name: ``method(counter) -> (z, forces, ok)``."""
    sign = rng.choice([-1.0, 1.0], z_ref.size)
    warm = z_ref * (1.0 + sign * WARM_PERTURBATION)
    narrow = (
        np.maximum(warm * (1.0 - WARM_BRACKET), 0.0),
        np.minimum(warm * (1.0 + WARM_BRACKET), p.hi),
    )
    cold = (np.zeros_like(p.hi), p.hi)
    return {
        "cold ours (series guess)": lambda c: ours_solve(p, None, c),
        "cold scipy [0, hi], matched tol": lambda c: scipy_solve(p, cold, c),
        "cold scipy [0, hi], default tol": lambda c: scipy_solve(
            p, cold, c, relative=False
        ),
        "warm ours (root +-1e-4)": lambda c: ours_solve(p, warm, c),
        "warm scipy [0.99z, 1.01z]": lambda c: scipy_solve(p, narrow, c),
        "warm scipy bracket_root+find_root": lambda c: scipy_solve(
            p, narrow, c, grow=True
        ),
    }


def bench_roots(sizes: list[int], repeats: dict[int, int]) -> dict[str, object]:
    """Time, evaluations and load error of each solve for each M."""
    out: dict[str, object] = {}
    for m in sizes:
        p = Problem(m)
        # The reference root: the bracket closed to a few ulps.
        z_ref, _, ok = scipy_solve(p, (np.zeros(m), p.hi), Counter(), relative=False)
        assert np.all(ok), "the reference solve failed"
        f = _scipy_residual(p, Counter(), relative=False)
        sign_hi = bool(np.all(f(p.hi, p.index) > 0.0))
        sign_lo = bool(np.all(f(np.zeros(m), p.index) < 0.0))
        # The replica of solve_gap's rigid step gives its roots bit for bit.
        state = solve_gap(p.gap, p.tire, p.soil, K1, rtol=RTOL)
        z_ours, _, _ = ours_solve(p, None, Counter())
        methods = _methods(p, z_ref, np.random.default_rng(1))
        rows: dict[str, dict[str, float]] = {}
        for name, method in methods.items():
            counter = Counter()
            z, forces, ok = method(counter)
            rows[name] = {
                "calls": counter.calls,
                "element_evals_per_wheel": counter.elements / m,
                "max_rel_load_error": p.load_error(z),
                "all_converged": bool(np.all(ok)),
                "max_rel_dz_vs_ref": float(np.max(np.abs(z - z_ref) / z_ref)),
                "forces_match_fresh": bool(
                    np.array_equal(forces, rigid_forces(z, p.ws, POINTS))
                ),
            }
        times: dict[str, list[float]] = {name: [] for name in methods}
        for _ in range(repeats[m]):
            for name, method in methods.items():
                start = time.perf_counter()
                method(Counter())
                times[name].append(time.perf_counter() - start)
        base = _median(times["cold ours (series guess)"])
        base_warm = _median(times["warm ours (root +-1e-4)"])
        for name in methods:
            t = _median(times[name])
            rows[name]["ms_per_call"] = t * 1e3
            rows[name]["time_over_ours"] = t / (
                base_warm if name.startswith("warm") else base
            )
        out[str(m)] = {
            "residual_negative_at_0": sign_lo,
            "residual_positive_at_hi": sign_hi,
            "replica_matches_solve_gap": bool(
                np.array_equal(z_ours, state.rigid_sinkage)
            ),
            "methods": rows,
        }
    return out


# --- main ---------------------------------------------------------------------


def _print_tables(figures: dict[str, object]) -> None:
    prog = figures["progress"]
    print("1. Progress bars (us per call; 'draw' rows draw on every call)")
    for name, us in prog["update_us_per_call"].items():
        print(f"   {name:44s} {us:9.3f}")
    print("   import time, us (median of fresh processes):")
    for name, us in prog["import_us_cumulative"].items():
        print(f"   {name:44s} {us:9.0f}")
    print("   features:")
    for name, value in prog["features"].items():
        print(f"   {name:44s} {value}")
    print()
    print("2. Rigid series solve, |N - W| <= 1e-6 W")
    for m, block in figures["roots"].items():
        print(
            f"   M = {m}: residual < 0 at 0: {block['residual_negative_at_0']}, "
            f"> 0 at min(gap, R): {block['residual_positive_at_hi']}; replica == "
            f"solve_gap: {block['replica_matches_solve_gap']}"
        )
        print(
            f"   {'method':36s} {'ms/call':>9s} {'x ours':>7s} {'calls':>6s} "
            f"{'evals/wheel':>11s} {'max|N-W|/W':>11s} {'|dz|/z ref':>10s} {'ok':>3s}"
        )
        for name, r in block["methods"].items():
            print(
                f"   {name:36s} {r['ms_per_call']:9.3f} {r['time_over_ours']:7.2f} "
                f"{r['calls']:6d} {r['element_evals_per_wheel']:11.2f} "
                f"{r['max_rel_load_error']:11.2e} {r['max_rel_dz_vs_ref']:10.1e} "
                f"{'y' if r['all_converged'] else 'n':>3s}"
            )
    print(
        "   (scipy's calls and evals include the one that gives the forces at x; "
        "ref: the root closed to a few ulps)"
    )


def main(argv: list[str] | None = None) -> dict[str, object]:
    """Measure and print both comparisons; returns the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls, repeats")
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    quick = args.quick
    sizes = [4, 64, 10_000]
    repeats = {4: 15, 64: 10, 10_000: 3} if quick else {4: 60, 64: 40, 10_000: 9}
    figures: dict[str, object] = {
        "versions": {
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "scipy": __import__("scipy").__version__,
            "tqdm": tqdm.__version__,
        },
        "progress": bench_progress(
            calls=20_000 if quick else 100_000,
            repeats=3 if quick else 7,
            processes=3 if quick else 9,
        ),
        "roots": bench_roots(sizes, repeats),
    }
    _print_tables(figures)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)
    return figures


if __name__ == "__main__":
    main()
