"""Benchmark of ``pc``: sparse against tensor grids, and Sobol indices in 9-D.

Run ``python benchmarks/bench_pc.py``. It prints

1. for ``exp(0.2 sum x_i)`` with eight ``U(-1, 1)`` inputs, the relative
   error of the mean and variance each grid reaches (``E = sum w y``,
   ``Var = sum w y^2 - E^2``), the smallest sparse and tensor grids that reach
   1e-6 in both, and the ratio of their node counts (the claim: <= 1/10);
2. the time of ``sobol_first()`` + ``sobol_total()`` of a 9-D degree-4
   expansion (715 terms), for a scalar output and for a (200, 4) output, and
   the error of the indices against their closed form.
"""

from __future__ import annotations

import time

import numpy as np

import pc

TARGET = 1e-6


def exact_moments(c: np.ndarray) -> tuple[float, float]:
    """Mean and variance of ``exp(sum c_i x_i)``, ``x_i ~ U(-1, 1)``."""
    first = np.prod(np.sinh(c) / c)
    second = np.prod(np.sinh(2 * c) / (2 * c))
    return float(first), float(second - first**2)


def grid_errors(grid: pc.Grid, c: np.ndarray) -> tuple[float, float]:
    """Relative errors of the grid's mean and variance of ``exp(c . x)``."""
    mean, var = exact_moments(c)
    y = np.exp(grid.points @ c)
    grid_mean = grid.weights @ y
    grid_var = grid.weights @ y**2 - grid_mean**2
    return abs(grid_mean / mean - 1), abs(grid_var / var - 1)


def sparse_versus_tensor() -> None:
    """Part 1: nodes needed by each grid to reach the target in 8-D."""
    d = 8
    c = np.full(d, 0.2)
    joint = pc.Joint(*[pc.Uniform(-1, 1)] * d)
    print(f"1. exp(0.2 sum x_i), {d} inputs U(-1, 1): relative errors of E and Var")
    print(f"   {'grid':<10} {'nodes':>8} {'mean err':>10} {'var err':>10}")
    reached = {}
    for kind, make, sizes in (
        ("sparse", pc.sparse_grid, range(6)),
        ("tensor", pc.tensor_grid, range(4)),
    ):
        for size in sizes:
            grid = make(joint, size)
            mean_error, var_error = grid_errors(grid, c)
            name = f"{kind} {'L' if kind == 'sparse' else 'k'}={size}"
            errors = f"{mean_error:>10.2e} {var_error:>10.2e}"
            print(f"   {name:<10} {grid.n_nodes:>8} {errors}")
            if max(mean_error, var_error) <= TARGET:
                reached[kind] = grid
                break
    sparse, tensor = reached["sparse"], reached["tensor"]
    ratio = sparse.n_nodes / tensor.n_nodes
    print(
        f"   smallest reaching {TARGET:g}: sparse level {sparse.max_degree} with "
        f"{sparse.n_nodes} nodes, tensor order {tensor.max_degree} with "
        f"{tensor.n_nodes} nodes; ratio {ratio:.3f} "
        f"({'meets' if ratio <= 0.1 else 'MISSES'} the 1/10 claim)"
    )
    y = np.exp(sparse.points @ c)
    fit = pc.fit_quadrature(joint, sparse, y, sparse.max_degree)
    mean, var = exact_moments(c)
    mean_error, var_error = abs(fit.mean / mean - 1), abs(fit.var / var - 1)
    print(
        f"   its degree-{fit.degree} expansion: mean err {mean_error:.2e}, "
        f"var err {var_error:.2e} (relative; the variance of the expansion "
        f"misses the terms above degree {fit.degree})"
    )


def sobol_timing() -> None:
    """Part 2: Sobol indices of a 9-D degree-4 expansion."""
    d, degree = 9, 4
    c = 0.4 / np.arange(1, d + 1)
    joint = pc.Joint(*[pc.Uniform(-1, 1)] * d)
    grid = pc.sparse_grid(joint, degree)
    y = np.exp(grid.points @ c)
    start = time.perf_counter()
    fit = pc.fit_quadrature(joint, grid, y, degree)
    fit_time = time.perf_counter() - start
    repeats = 20
    start = time.perf_counter()
    for _ in range(repeats):
        first, total = fit.sobol_first(), fit.sobol_total()
    scalar_time = (time.perf_counter() - start) / repeats

    # closed form for a product of independent factors g_i = exp(c_i x_i)
    e1 = np.sinh(c) / c
    e2 = np.sinh(2 * c) / (2 * c)
    var = np.prod(e2) - np.prod(e1) ** 2
    exact_first = (e2 - e1**2) * np.prod(e1**2) / e1**2 / var
    exact_total = (np.prod(e2) - e1**2 * np.prod(e2) / e2) / var
    first_error = np.max(np.abs(first - exact_first))
    total_error = np.max(np.abs(total - exact_total))

    t = np.linspace(0.0, 2.0, 200)
    wheels = np.arange(1, 5)
    values = np.exp(np.multiply.outer(grid.points @ c, t))[:, :, None] * wheels
    vector_fit = pc.fit_quadrature(joint, grid, values, degree)
    start = time.perf_counter()
    vector_first, vector_total = vector_fit.sobol_first(), vector_fit.sobol_total()
    vector_time = time.perf_counter() - start

    print(
        f"2. Sobol indices, {d}-D degree-{degree} expansion "
        f"({fit.indices.shape[0]} terms, fitted on {grid.n_nodes} sparse nodes "
        f"in {fit_time * 1e3:.1f} ms):"
    )
    print(
        f"   scalar output: sobol_first + sobol_total in {scalar_time * 1e3:.3f} ms; "
        f"max error vs closed form: first {first_error:.1e}, total {total_error:.1e}"
    )
    print(
        f"   output shape {vector_fit.output_shape}: both in "
        f"{vector_time * 1e3:.1f} ms, shapes {vector_first.shape} and "
        f"{vector_total.shape}"
    )


def main() -> None:
    """Run both parts and print their figures."""
    sparse_versus_tensor()
    sobol_timing()


if __name__ == "__main__":
    main()
