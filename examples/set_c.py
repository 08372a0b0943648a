"""Li & Sandu (2007) Set C: see terramech.paper.set_c and MODEL.md section 9.

Run::

    .venv/bin/python examples/set_c.py --out paper          # the full study
    .venv/bin/python examples/set_c.py --out paper --quick  # a short check

Figures set-c-*.png go into --out; this set's rows replace its old ones in
--out/timings.csv (collocation and Monte Carlo wall times beside the paper's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from terramech.paper import Settings, set_c, write_timings


def main(argv: list[str] | None = None) -> int:
    """Run Set C; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="paper", help="output folder (default paper)")
    parser.add_argument("--quick", action="store_true", help="short runs, few samples")
    parser.add_argument(
        "--executor",
        default=None,
        help="inprocess, processes[:N], dask, dask://HOST:PORT",
    )
    args = parser.parse_args(argv)
    settings = Settings(quick=args.quick, executor=args.executor, log=print)
    rows = set_c(args.out, settings)
    path = write_timings(Path(args.out) / "timings.csv", rows)
    print(f"wrote {path} ({len(rows)} rows) and the set-c-*.png figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
