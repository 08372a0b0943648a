import itertools
import warnings

import chaospy
import numpy as np
import pytest

import pc

# Ishigami function, a = 7, b = 0.1, three U(-pi, pi) inputs: closed forms of
# the variance and of the partial variances V1, V2, V13 (Ishigami and Homma).
A, B = 7.0, 0.1
V1 = 0.5 * (1 + B * np.pi**4 / 5) ** 2
V2 = A**2 / 8
V13 = B**2 * np.pi**8 * (1 / 18 - 1 / 50)
VAR = V1 + V2 + V13
ISHIGAMI = pc.Joint(*[pc.Uniform(-np.pi, np.pi)] * 3)


def ishigami(x):
    return (
        np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])
    )


def ishigami_fit(order):
    grid = pc.tensor_grid(ISHIGAMI, order)
    return pc.fit_quadrature(ISHIGAMI, grid, ishigami(grid.points), order)


def test_ishigami_closed_forms():
    # the figures, to the digits it gives
    assert VAR == pytest.approx(13.844588, abs=5e-7)
    np.testing.assert_allclose([V1 / VAR, V2 / VAR], [0.3139, 0.4424], atol=5e-5)
    assert (V1 + V13) / VAR == pytest.approx(0.5576, abs=5e-5)
    assert V13 / VAR == pytest.approx(0.2437, abs=5e-5)


def test_ishigami_degree_12_on_a_13_cubed_gauss_grid():
    fit = ishigami_fit(12)
    assert pc.tensor_grid(ISHIGAMI, 12).n_nodes == 13**3
    # the mean's integrand is resolved to rounding
    assert fit.mean == pytest.approx(3.5, abs=1e-12)
    # truncation of sin(x1) x3^4 at total degree 12 leaves ~3e-6 of variance
    assert fit.var == pytest.approx(13.844588, abs=1e-5)
    assert fit.std == pytest.approx(np.sqrt(13.844588), abs=1e-5)
    # same truncation: the indices are right to ~2e-5
    np.testing.assert_allclose(fit.sobol_first(), [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(fit.sobol_total(), [0.5576, 0.4424, 0.2437], atol=1e-4)
    # x3 enters only through x1 * x3^4: its first-order index is zero up to
    # rounding, not merely small
    assert abs(fit.sobol_first()[2]) < 1e-12


def test_ishigami_converges_and_a_low_order_is_visibly_wrong():
    errors = []
    for order in (4, 6, 8, 10, 12):
        fit = ishigami_fit(order)
        errors.append(
            max(
                abs(fit.var - VAR) / VAR,
                np.max(
                    np.abs(fit.sobol_total() - [(V1 + V13) / VAR, V2 / VAR, V13 / VAR])
                ),
            )
        )
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))
    # order 4: the variance is off by over 20 %, Sobol indices by over 0.1
    assert errors[0] > 0.2
    # order 12: over four orders of magnitude better (seen ~2e-6)
    assert errors[-1] < 1e-5


def test_time_series_fitted_at_once():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    t = np.linspace(0.5, 10.0, 20)
    grid = pc.tensor_grid(joint, 6)
    alpha, beta = grid.points[:, :1], grid.points[:, 1:]
    values = alpha * np.exp(-beta * t)  # (n_nodes, n_time)
    fit = pc.fit_quadrature(joint, grid, values, 6)
    mean = 15.0 * (np.exp(-0.1 * t) - np.exp(-0.2 * t)) / t
    var = 11.45 * (np.exp(-0.2 * t) - np.exp(-0.4 * t)) / t - mean**2
    assert fit.mean.shape == fit.var.shape == fit.std.shape == (20,)
    # linear in alpha; exp(-beta t) with beta t <= 2 is resolved by degree 6
    # to ~1e-13 relative (seen 2e-13); 1e-11 leaves room for rounding
    np.testing.assert_allclose(fit.mean, mean, rtol=1e-11)
    np.testing.assert_allclose(fit.var, var, rtol=1e-11)
    assert fit.sobol_first().shape == (2, 20)
    # alpha x g(beta): the totals count the interaction twice, so they sum to
    # at least 1 and the first-order indices to at most 1 (rounding aside)
    assert np.all(fit.sobol_total().sum(axis=0) >= 1.0 - 1e-12)
    assert np.all(fit.sobol_first().sum(axis=0) <= 1.0 + 1e-12)


def test_trailing_shape_with_a_constant_time_point():
    # the collocation runner's case: (n_nodes, n_time, 4 wheels), and t = 0
    # where every node gives the same value (zero variance)
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2), pc.Uniform(0, 1))
    grid = pc.sparse_grid(joint, 3)
    t = np.linspace(0.0, 5.0, 6)
    wheel = np.arange(1, 5)
    x = grid.points
    values = (
        np.exp(-x[:, 1, None, None] * t[None, :, None]) * wheel
        + x[:, 0, None, None] * x[:, 2, None, None] * t[None, :, None]
    )
    values[:, 2, 1] = 3.25  # one element constant across the nodes
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning, no warning at all
        fit = pc.fit_quadrature(joint, grid, values, 3)
        first, total = fit.sobol_first(), fit.sobol_total()
    assert fit.mean.shape == fit.std.shape == (6, 4)
    assert first.shape == total.shape == (3, 6, 4)
    assert np.all(np.isfinite(first)) and np.all(np.isfinite(total))
    # t = 0: exp(0) * wheel, constant; and the constant element
    np.testing.assert_array_equal(first[:, 0, :], 0.0)
    np.testing.assert_array_equal(total[:, 2, 1], 0.0)
    np.testing.assert_allclose(fit.mean[0], wheel, rtol=1e-12)  # rounding only
    assert fit.mean[2, 1] == pytest.approx(3.25, rel=1e-12)  # rounding only
    # the whole trailing shape went through one product: element (3, 2)
    # equals a separate scalar fit, to rounding
    alone = pc.fit_quadrature(joint, grid, values[:, 3, 2], 3)
    assert fit.mean[3, 2] == pytest.approx(alone.mean, rel=1e-13)
    assert fit.var[3, 2] == pytest.approx(alone.var, rel=1e-12)
    assert fit(x[:5]).shape == (5, 6, 4)
    assert fit.sample(7, seed=0).shape == (7, 6, 4)


def mixed_model(x):
    """Mixed normal/uniform model, x of shape (n, 3)."""
    return x[:, 0] * np.exp(-3.0 * x[:, 1]) + x[:, 0] ** 2 * x[:, 2] + np.sin(x[:, 2])


def test_moments_of_a_mixed_model_agree_with_chaospy():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2), pc.Uniform(-1, 2))
    dist = chaospy.J(
        chaospy.Normal(1.5, 0.2), chaospy.Uniform(0.1, 0.2), chaospy.Uniform(-1, 2)
    )
    order = 4
    grid = pc.tensor_grid(joint, order)
    fit = pc.fit_quadrature(joint, grid, mixed_model(grid.points), order)

    nodes, weights = chaospy.generate_quadrature(order, dist, rule="gaussian")
    basis = chaospy.generate_expansion(order, dist, normed=True)
    theirs = chaospy.fit_quadrature(basis, nodes, weights, mixed_model(nodes.T))
    # the same projection on the same nodes: rounding only
    assert fit.mean == pytest.approx(chaospy.E(theirs, dist), rel=1e-12)
    assert fit.var == pytest.approx(chaospy.Var(theirs, dist), rel=1e-10)


def test_sobol_indices_of_a_mixed_model_agree_with_chaospy():
    # two inputs and order 3: chaospy's symbolic Sens_m / Sens_t are slow
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    dist = chaospy.J(chaospy.Normal(1.5, 0.2), chaospy.Uniform(0.1, 0.2))

    def model(x):
        return x[:, 0] * np.exp(-3.0 * x[:, 1]) + x[:, 0] ** 2 * x[:, 1]

    grid = pc.tensor_grid(joint, 3)
    fit = pc.fit_quadrature(joint, grid, model(grid.points), 3)
    nodes, weights = chaospy.generate_quadrature(3, dist, rule="gaussian")
    basis = chaospy.generate_expansion(3, dist, normed=True)
    values = model(nodes.T)
    theirs = chaospy.fit_quadrature(basis, nodes, weights, values)
    # the same projection on the same nodes: rounding only
    np.testing.assert_allclose(
        fit.sobol_first(), chaospy.Sens_m(theirs, dist), atol=1e-10
    )
    np.testing.assert_allclose(
        fit.sobol_total(), chaospy.Sens_t(theirs, dist), atol=1e-10
    )


def test_sparse_grid_fit_matches_the_tensor_fit():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2), pc.Uniform(-1, 2))
    tensor = pc.tensor_grid(joint, 8)
    sparse = pc.sparse_grid(joint, 8)
    a = pc.fit_quadrature(joint, tensor, mixed_model(tensor.points), 8)
    b = pc.fit_quadrature(joint, sparse, mixed_model(sparse.points), 8)
    # both well converged on a smooth model (errors ~1e-10 seen)
    assert b.mean == pytest.approx(a.mean, rel=1e-9)
    assert b.var == pytest.approx(a.var, rel=1e-8)


@pytest.mark.parametrize("kind", ["tensor", "sparse"])
def test_projection_recovers_any_polynomial_of_the_resolvable_degree(kind):
    joint = pc.Joint(pc.Uniform(-2, 3), pc.Normal(1.0, 0.5), pc.Uniform(0, 1))
    degree = 4
    grid = (pc.tensor_grid if kind == "tensor" else pc.sparse_grid)(joint, degree)
    indices = pc.multi_indices(3, degree)
    coefficients = np.random.default_rng(0).normal(size=(indices.shape[0], 2))
    values = pc.evaluate_basis(joint, indices, grid.points) @ coefficients
    fit = pc.fit_quadrature(joint, grid, values, degree)
    # exact discrete orthogonality: rounding only
    np.testing.assert_allclose(fit.coefficients, coefficients, atol=1e-12)
    np.testing.assert_array_equal(fit.indices, indices)


def test_square_collocation_interpolates_and_reports_the_condition_number():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    grid = pc.tensor_grid(joint, 3)
    values = mixed_model(np.column_stack([grid.points, grid.points[:, 1]]))
    fit = pc.fit_collocation(joint, grid.points, values, 3, basis="tensor")
    assert fit.method == "collocation"
    assert fit.coefficients.shape == (16,)
    # Gauss points with a tensor basis: a well-conditioned square system
    assert 1.0 <= fit.condition_number < 100.0
    # interpolation, to rounding amplified by the condition number
    np.testing.assert_allclose(fit(grid.points), values, rtol=1e-12)
    with pytest.raises(ValueError, match="more points than terms"):
        fit.loo_error()
    # on a Gauss grid the tensor collocation is the tensor projection
    projection = pc.fit_quadrature(joint, grid, values, 3, basis="tensor")
    np.testing.assert_allclose(fit.coefficients, projection.coefficients, atol=1e-12)


def test_loo_error_falls_as_the_degree_rises():
    joint = pc.Joint(*[pc.Uniform(-1, 1)] * 3)
    x = joint.sample(200, seed=1, rule="sobol")
    y = np.exp(0.5 * x[:, 0]) * np.sin(1.5 * x[:, 1]) + x[:, 2] ** 2
    errors = []
    for degree in range(1, 8):
        fit = pc.fit_collocation(joint, x, y, degree)
        assert fit.method == "least-squares"
        errors.append(float(fit.loo_error()))
    assert all(later < earlier for earlier, later in itertools.pairwise(errors))
    # degree 1 misses x3^2 and the curvature (seen 0.22); degree 7 ~4e-9
    assert errors[0] > 0.1
    assert errors[-1] < 1e-7


def test_loo_error_matches_refitting_without_each_point():
    joint = pc.Joint(pc.Normal(0, 1), pc.Uniform(0, 1))
    x = joint.sample(30, seed=2, rule="lhs")
    y = np.column_stack([np.sin(x[:, 0]) * x[:, 1], np.cos(x[:, 1]), np.full(30, 2.0)])
    fit = pc.fit_collocation(joint, x, y, 3)
    residuals = []
    for i in range(30):
        keep = np.arange(30) != i
        partial = pc.fit_collocation(joint, x[keep], y[keep], 3)
        residuals.append(y[i] - partial(x[i : i + 1])[0])
    residuals = np.array(residuals)
    var = np.var(y, axis=0)
    loo = fit.loo_error()
    assert loo.shape == (3,)
    # the hat-matrix formula is exact algebra: rounding only
    np.testing.assert_allclose(
        loo[:2], np.mean(residuals[:, :2] ** 2, axis=0) / var[:2], rtol=1e-8
    )
    assert loo[2] == 0.0  # constant values: documented as 0


def test_pdf_of_a_linear_model_is_the_input_density():
    joint = pc.Joint(pc.Normal(2.0, 0.5))
    grid = pc.tensor_grid(joint, 2)
    fit = pc.fit_quadrature(joint, grid, 3.0 * grid.points[:, 0], 2)  # N(6, 1.5)
    x = np.array([4.5, 6.0, 7.5])
    exact = np.exp(-0.5 * ((x - 6.0) / 1.5) ** 2) / (1.5 * np.sqrt(2 * np.pi))
    # Gaussian KDE of 10 000 samples: the bandwidth (Scott, ~0.24 sigma)
    # widens the peak by ~3 % and the sampling noise is ~1 %
    np.testing.assert_allclose(fit.pdf(x), exact, rtol=0.06)
    np.testing.assert_array_equal(fit.pdf(x), fit.pdf(x))  # fixed seed
    assert fit.pdf(np.zeros((2, 3))).shape == (2, 3)


def test_pdf_of_a_vector_model_needs_an_output():
    joint = pc.Joint(pc.Uniform(0, 1))
    grid = pc.tensor_grid(joint, 2)
    values = np.column_stack([grid.points[:, 0], np.ones(3)])
    fit = pc.fit_quadrature(joint, grid, values, 2)
    with pytest.raises(ValueError, match="output must name one element"):
        fit.pdf(0.5)
    with pytest.raises(ValueError, match="output must index"):
        fit.pdf(0.5, output=(2,))
    with pytest.raises(ValueError, match="point mass"):
        fit.pdf(0.5, output=1)
    # U(0, 1): density 1 inside; KDE of 10 000 samples, ~5 % noise and bias
    assert fit.pdf(0.5, output=0) == pytest.approx(1.0, rel=0.1)


def test_bad_fit_inputs_are_refused():
    joint = pc.Joint(pc.Uniform(0, 1), pc.Normal(0, 1))
    tensor = pc.tensor_grid(joint, 3)
    sparse = pc.sparse_grid(joint, 2)
    y = np.ones(tensor.n_nodes)
    with pytest.raises(ValueError, match=r"degree must be <= 3 .* got 4"):
        pc.fit_quadrature(joint, tensor, y, 4)
    with pytest.raises(ValueError, match=r"degree must be <= 2 .* got 3"):
        pc.fit_quadrature(joint, sparse, np.ones(sparse.n_nodes), 3)
    with pytest.raises(ValueError, match=r"degree must be <= 1 .* got 2"):
        pc.fit_quadrature(joint, sparse, np.ones(sparse.n_nodes), 2, basis="tensor")
    with pytest.raises(ValueError, match=r"degree must be an integer >= 0, got -1"):
        pc.fit_quadrature(joint, tensor, y, -1)
    with pytest.raises(ValueError, match=r"n_nodes = 16 .* got shape \(15, 2\)"):
        pc.fit_quadrature(joint, tensor, np.ones((15, 2)), 2)
    with pytest.raises(ValueError, match="values must be finite"):
        pc.fit_quadrature(joint, tensor, np.full(16, np.nan), 2)
    with pytest.raises(ValueError, match="grid was built for"):
        other = pc.Joint(pc.Uniform(0, 2), pc.Normal(0, 1))
        pc.fit_quadrature(other, tensor, y, 2)
    with pytest.raises(ValueError, match=r"grid must be a pc\.Grid"):
        pc.fit_quadrature(joint, tensor.points, y, 2)
    with pytest.raises(ValueError, match="loo_error: needs a least-squares fit"):
        pc.fit_quadrature(joint, tensor, y, 2).loo_error()
    points = joint.sample(10, seed=0)
    with pytest.raises(ValueError, match=r"at most n_points = 10 terms, got degree 4"):
        pc.fit_collocation(joint, points, np.ones(10), 4)
    with pytest.raises(ValueError, match=r"n_nodes = 10 .* got shape \(9,\)"):
        pc.fit_collocation(joint, points, np.ones(9), 2)
    with pytest.raises(ValueError, match="support"):
        pc.fit_collocation(joint, points + np.array([1.5, 0.0]), np.ones(10), 2)
    with pytest.raises(ValueError, match="singular"):
        pc.fit_collocation(joint, np.repeat(points[:1], 10, axis=0), np.ones(10), 2)
    with pytest.raises(ValueError, match=r"shape \(n_points, 2\)"):
        pc.fit_collocation(joint, points[:, 0], np.ones(10), 2)
