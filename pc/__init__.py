"""Polynomial chaos: distributions, bases, collocation grids, fits, statistics.

Generic and non-intrusive: it hands out nodes, takes the values a model
produced at them and returns an expansion. It never imports ``terramech``.

Typical use::

    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    grid = pc.tensor_grid(joint, order=4)          # or pc.sparse_grid(joint, 4)
    values = np.stack([model(x) for x in grid.points])   # (n_nodes, ...)
    fit = pc.fit_quadrature(joint, grid, values, degree=4)
    fit.mean, fit.std, fit.sobol_first(), fit.sobol_total()

Expansions are built in the standard variables (``U(-1, 1)`` with
orthonormal Legendre polynomials, ``N(0, 1)`` with orthonormal probabilists'
Hermite polynomials); physical units appear only in the points.

The names load on first use (PEP 562): ``import pc`` costs nothing until a
name is read, so a program that only might need chaos (one deterministic
run) does not pay scipy.special's 0.1 s import.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "pc.adaptive": ("AdaptiveGrid", "adaptive_reach"),
    "pc.distributions": ("Joint", "Marginal", "Normal", "Uniform"),
    "pc.expansion": ("Expansion", "fit_collocation", "fit_quadrature", "n_terms"),
    "pc.polynomials": ("evaluate_basis", "multi_indices", "orthonormal"),
    "pc.quadrature": ("Grid", "sparse_grid", "tensor_grid"),
    "pc.rules": ("clenshaw_curtis", "gauss", "genz_keister"),
    "pc.sampling": ("unit_samples",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'pc' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next read costs nothing
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
