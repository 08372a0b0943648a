from math import comb

import chaospy
import numpy as np
import pytest
from scipy.special import factorial2

import pc

FAMILIES = ["legendre", "hermite"]


def standard_moment(family, k):
    """E[xi**k] for U(-1, 1) or N(0, 1)."""
    if k % 2:
        return 0.0
    if family == "legendre":
        return 1.0 / (k + 1)
    return float(factorial2(k - 1)) if k > 0 else 1.0


def assert_integrates_basis(nodes, weights, family, degree):
    """The rule gives E[psi_k] = delta_k0 for k <= degree."""
    table = pc.orthonormal(family, degree, nodes)
    integral = weights @ table
    scale = np.abs(weights) @ np.abs(table)
    expected = np.zeros(degree + 1)
    expected[0] = 1.0
    # exact in exact arithmetic: rounding of a sum of terms of size `scale`
    assert np.all(np.abs(integral - expected) <= 1e-13 * np.maximum(scale, 1.0))


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("order", [0, 1, 2, 5, 9])
def test_gauss_order_k_integrates_degree_2k_plus_1_exactly(family, order):
    nodes, weights = pc.gauss(family, order + 1)
    for k in range(2 * order + 2):
        error = abs(weights @ nodes**k - standard_moment(family, k))
        # exact in exact arithmetic: rounding of a sum of terms w_i |x_i|^k
        assert error <= 1e-13 * (weights @ np.abs(nodes) ** k)
    # and no further: psi_{k+1}^2 has degree 2k + 2 and mean 1, but vanishes
    # at the nodes (the roots of psi_{k+1}); rounding leaves ~1e-28
    psi = pc.orthonormal(family, order + 1, nodes)[:, -1]
    assert weights @ psi**2 < 1e-20


@pytest.mark.parametrize("order", [0, 3, 6])
def test_tensor_grid_integrates_physical_moments(order):
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    grid = pc.tensor_grid(joint, order)
    assert grid.points.shape == ((order + 1) ** 2, 2)
    assert grid.weights.shape == ((order + 1) ** 2,)
    assert grid.weights.sum() == pytest.approx(1.0, abs=1e-14)  # rounding
    x, y = grid.points.T
    # E[alpha^(2k+1)] and E[beta^(2k+1)] from the binomial expansion of the
    # standard moments; exact quadrature, rounding only
    k = 2 * order + 1
    e_alpha = sum(
        comb(k, j) * 1.5 ** (k - j) * 0.2**j * standard_moment("hermite", j)
        for j in range(k + 1)
    )
    e_beta = (0.2 ** (k + 1) - 0.1 ** (k + 1)) / (0.1 * (k + 1))
    assert grid.weights @ (x**k * y**k) == pytest.approx(e_alpha * e_beta, rel=1e-12)


def test_tensor_grid_agrees_with_chaospy():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2), pc.Uniform(-3, 1))
    dist = chaospy.J(
        chaospy.Normal(1.5, 0.2), chaospy.Uniform(0.1, 0.2), chaospy.Uniform(-3, 1)
    )
    for order in (0, 2, 4):
        grid = pc.tensor_grid(joint, order)
        nodes, weights = chaospy.generate_quadrature(order, dist, rule="gaussian")
        mine = np.lexsort(grid.points.T[::-1])
        theirs = np.lexsort(nodes[::-1])
        # two implementations of the same Golub-Welsch rules: rounding only
        np.testing.assert_allclose(
            grid.points[mine], nodes.T[theirs], rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            grid.weights[mine], weights[theirs], rtol=1e-10, atol=1e-15
        )


def test_genz_keister_rules_are_nested_and_exact():
    previous = np.array([])
    for n, degree in zip((1, 3, 9, 19, 35), (1, 5, 15, 29, 51), strict=True):
        nodes, weights = pc.genz_keister(n)
        assert nodes.shape == weights.shape == (n,)
        assert weights.sum() == pytest.approx(1.0, abs=1e-14)  # rounding
        assert np.all(np.isin(np.round(previous, 12), np.round(nodes, 12)))
        assert_integrates_basis(nodes, weights, "hermite", degree)
        # the published degree is sharp: degree + 1 (even) is missed
        missed = weights @ pc.orthonormal("hermite", degree + 1, nodes)[:, -1]
        assert abs(missed) > 1e-9
        previous = nodes


@pytest.mark.parametrize(("order", "n"), [(0, 1), (1, 3), (2, 9), (3, 19)])
def test_genz_keister_agrees_with_chaospy(order, n):
    nodes, weights = chaospy.quadrature.genz_keister_24(order)
    mine_nodes, mine_weights = pc.genz_keister(n)
    # the same published table, scaled the same way: rounding only
    np.testing.assert_allclose(mine_nodes, nodes[0], atol=1e-14)
    np.testing.assert_allclose(mine_weights, weights, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize("n", [1, 3, 5, 9, 17, 33])
def test_clenshaw_curtis_is_nested_and_exact(n):
    nodes, weights = pc.clenshaw_curtis(n)
    assert weights.sum() == pytest.approx(1.0, abs=1e-14)  # rounding
    assert_integrates_basis(nodes, weights, "legendre", n)
    smaller = pc.clenshaw_curtis((n - 1) // 2 + 1 if n > 3 else 1)[0]
    assert np.all(np.isin(np.round(smaller, 13), np.round(nodes, 13)))
    if n > 1:
        dist = chaospy.Uniform(-1, 1)
        theirs, their_weights = chaospy.generate_quadrature(
            n - 1, dist, rule="clenshaw_curtis"
        )
        # the same closed-form rule: rounding only
        np.testing.assert_allclose(nodes, theirs[0], atol=1e-14)
        np.testing.assert_allclose(weights, their_weights, atol=1e-14)


@pytest.mark.parametrize(
    "marginals",
    [
        (pc.Uniform(-1, 1), pc.Uniform(-1, 1)),
        (pc.Normal(0, 1), pc.Normal(0, 1), pc.Normal(0, 1)),
        (pc.Uniform(-1, 1), pc.Normal(0, 1), pc.Uniform(-1, 1)),
    ],
)
@pytest.mark.parametrize("level", [0, 1, 2, 3, 4])
def test_sparse_grid_integrates_total_degree_2l_plus_1(marginals, level):
    joint = pc.Joint(*marginals)
    grid = pc.sparse_grid(joint, level)
    # many weights of both signs cancel: the sum is 1 to a few hundred ulps
    assert grid.weights.sum() == pytest.approx(1.0, abs=1e-12)
    indices = pc.multi_indices(joint.dim, 2 * level + 1)
    basis = pc.evaluate_basis(joint, indices, grid.points)
    integral = grid.weights @ basis
    scale = np.abs(grid.weights) @ np.abs(basis)
    expected = np.zeros(indices.shape[0])
    expected[0] = 1.0
    # exact in exact arithmetic: rounding of sums of terms of size `scale`
    assert np.all(np.abs(integral - expected) <= 1e-12 * np.maximum(scale, 1.0))


def test_sparse_grid_uses_far_fewer_nodes_than_the_tensor_grid():
    joint = pc.Joint(*[pc.Uniform(0, 1)] * 5)
    sparse = pc.sparse_grid(joint, 3)
    tensor = pc.tensor_grid(joint, 3)  # same exactness 7 per input
    assert sparse.n_nodes < tensor.n_nodes / 4
    assert np.all((sparse.points >= 0) & (sparse.points <= 1))
    # no node twice
    assert np.unique(np.round(sparse.points, 12), axis=0).shape[0] == sparse.n_nodes


def test_sparse_grid_moments_of_a_mixed_model_match_chaospy():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2), pc.Normal(0, 1))
    dist = chaospy.J(
        chaospy.Normal(1.5, 0.2), chaospy.Uniform(0.1, 0.2), chaospy.Normal(0, 1)
    )

    def model(x):
        return x[:, 0] * np.exp(-5.0 * x[:, 1]) + 0.3 * x[:, 2] ** 3 * x[:, 0]

    grid = pc.sparse_grid(joint, 5)
    nodes, weights = chaospy.generate_quadrature(8, dist, rule="gaussian")
    y_pc, y_cp = model(grid.points), model(nodes.T)
    # both rules converge on a smooth model; 1e-8 is far above either error
    assert grid.weights @ y_pc == pytest.approx(weights @ y_cp, rel=1e-8)
    assert grid.weights @ y_pc**2 == pytest.approx(weights @ y_cp**2, rel=1e-8)


def test_bad_grid_arguments_are_refused():
    joint = pc.Joint(pc.Uniform(0, 1), pc.Normal(0, 1))
    with pytest.raises(ValueError, match=r"order must be an integer >= 0, got -1"):
        pc.tensor_grid(joint, -1)
    with pytest.raises(ValueError, match="order must be an integer"):
        pc.tensor_grid(joint, 2.0)
    with pytest.raises(ValueError, match=r"level must be an integer >= 0, got -1"):
        pc.sparse_grid(joint, -1)
    with pytest.raises(ValueError, match="level must be <= 25"):
        pc.sparse_grid(joint, 26)
    with pytest.raises(ValueError, match=r"joint must be a pc\.Joint"):
        pc.tensor_grid(pc.Uniform(0, 1), 2)
    with pytest.raises(ValueError, match="n must be one of"):
        pc.genz_keister(5)
