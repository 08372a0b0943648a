"""Li & Sandu (2007) Set D: see terramech.paper.set_d and docs/model.md §9.

Run::

    .venv/bin/python examples/set_d.py --out paper          # the full study
    .venv/bin/python examples/set_d.py --out paper --quick  # a short check

Figures set-d-*.png go into --out; this set's rows replace its old ones in
--out/timings.csv (collocation and Monte Carlo wall times beside the paper's).
"""

from terramech.paper import example_main


def main(argv: list[str] | None = None) -> int:
    """Run Set D; returns the exit status."""
    return example_main("d", argv)


if __name__ == "__main__":
    raise SystemExit(main())
