"""Li & Sandu (2007) Set A: see terramech.paper.set_a and docs/model.md §9.

Run::

    .venv/bin/python examples/set_a.py --out paper          # the full study
    .venv/bin/python examples/set_a.py --out paper --quick  # a short check

Figures set-a-*.png go into --out; this set's rows replace its old ones in
--out/timings.csv (collocation and Monte Carlo wall times beside the paper's).
"""

from terramech.paper import example_main


def main(argv: list[str] | None = None) -> int:
    """Run Set A; returns the exit status."""
    return example_main("a", argv)


if __name__ == "__main__":
    raise SystemExit(main())
