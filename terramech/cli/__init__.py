"""The ``terramech`` command line (see ``terramech --help``).

- :mod:`~terramech.cli.wheel`: ``wheel`` and ``sweep``;
- :mod:`~terramech.cli.runs`: ``scenarios``, ``run``, ``paper``,
  ``compare-ode`` and ``demo``;
- :mod:`~terramech.cli.render`: ``render`` and ``replay``;
- :mod:`~terramech.cli.main`: the parser and :func:`main`.
"""

from terramech.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
