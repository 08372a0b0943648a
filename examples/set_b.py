"""Li & Sandu (2007) Set B: see terramech.paper.set_b and docs/model.md §9.

Run::

    .venv/bin/python examples/set_b.py --out paper          # the full study
    .venv/bin/python examples/set_b.py --out paper --quick  # a short check

Figures set-b-*.png go into --out; this set's rows replace its old ones in
--out/timings.csv (collocation and Monte Carlo wall times beside the paper's).
"""

from terramech.paper import example_main


def main(argv: list[str] | None = None) -> int:
    """Run Set B; returns the exit status."""
    return example_main("b", argv)


if __name__ == "__main__":
    raise SystemExit(main())
