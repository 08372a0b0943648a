"""Polynomial chaos: distributions, bases, collocation grids, fits, statistics.

Generic and non-intrusive: it hands out nodes, takes the values a model
produced at them and returns an expansion. It never imports ``terramech``.
"""

__all__: list[str] = []
