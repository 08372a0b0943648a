"""Li & Sandu (2007) Set C: see terramech.paper.set_c and docs/model.md §9.

Run::

    .venv/bin/python examples/set_c.py --out paper          # the full study
    .venv/bin/python examples/set_c.py --out paper --quick  # a short check

Figures set-c-*.png go into --out; this set's rows replace its old ones in
--out/timings.csv (collocation and Monte Carlo wall times beside the paper's).
"""

from terramech.paper import example_main


def main(argv: list[str] | None = None) -> int:
    """Run Set C; returns the exit status."""
    return example_main("c", argv)


if __name__ == "__main__":
    raise SystemExit(main())
