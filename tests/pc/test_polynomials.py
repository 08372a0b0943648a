from math import comb

import numpy as np
import pytest

import pc


@pytest.mark.parametrize("family", ["legendre", "hermite"])
def test_polynomials_are_orthonormal(family):
    # 20 Gauss points integrate degree 39 >= 2 * 12 exactly
    nodes, weights = pc.gauss(family, 20)
    table = pc.orthonormal(family, 12, nodes)
    gram = table.T @ (weights[:, None] * table)
    # exact quadrature; what is left is rounding, growing with He_12 at the
    # outer Hermite nodes
    np.testing.assert_allclose(gram, np.eye(13), atol=1e-11)


def test_orthonormal_scaling_matches_the_classical_polynomials():
    x = np.array([0.3])
    # sqrt(2k+1) P_k and He_k / sqrt(k!): P_2(0.3) = -0.365, He_3(0.3) = -0.873
    np.testing.assert_allclose(
        pc.orthonormal("legendre", 2, x)[0, 2], np.sqrt(5) * -0.365, rtol=1e-14
    )
    np.testing.assert_allclose(
        pc.orthonormal("hermite", 3, x)[0, 3], -0.873 / np.sqrt(6), rtol=1e-14
    )


@pytest.mark.parametrize(("dim", "degree"), [(1, 5), (3, 4), (9, 4)])
def test_multi_index_counts(dim, degree):
    total = pc.multi_indices(dim, degree)
    assert total.shape == (comb(dim + degree, dim), dim)
    assert total.shape[0] == pc.n_terms(dim, degree)
    assert np.all(total[0] == 0)
    assert np.all(np.diff(total.sum(axis=1)) >= 0)  # graded
    assert len({tuple(r) for r in total.tolist()}) == total.shape[0]


def test_tensor_multi_indices():
    tensor = pc.multi_indices(3, 2, basis="tensor")
    assert tensor.shape == (27, 3) == (pc.n_terms(3, 2, basis="tensor"), 3)
    assert tensor.max() == 2


def test_evaluate_basis_uses_the_standard_variables():
    joint = pc.Joint(pc.Uniform(0, 2), pc.Normal(10.0, 2.0))
    indices = pc.multi_indices(2, 1)
    matrix = pc.evaluate_basis(joint, indices, np.array([[2.0, 12.0]]))
    # xi = (1, 1): psi = 1, sqrt(3) * 1, He_1(1) = 1; rounding only
    np.testing.assert_allclose(matrix, [[1.0, np.sqrt(3.0), 1.0]], rtol=1e-14)


def test_bad_polynomial_arguments_are_refused():
    with pytest.raises(ValueError, match="family"):
        pc.orthonormal("laguerre", 2, np.zeros(2))
    with pytest.raises(ValueError, match="degree must be an integer >= 0"):
        pc.multi_indices(2, -1)
    with pytest.raises(ValueError, match="basis"):
        pc.multi_indices(2, 2, basis="hyperbolic")
