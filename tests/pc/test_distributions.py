import math

import numpy as np
import pytest

import pc


def test_uniform_maps_to_minus_one_one_and_back():
    u = pc.Uniform(0.1, 0.2)
    x = np.array([0.1, 0.15, 0.2])
    # exact affine map; only rounding of a few operations separates the sides
    np.testing.assert_allclose(u.to_standard(x), [-1.0, 0.0, 1.0], atol=1e-14)
    np.testing.assert_allclose(u.from_standard(u.to_standard(x)), x, rtol=1e-14)
    assert u.family == "legendre"
    assert math.isclose(u.std, 0.1 / math.sqrt(12.0), rel_tol=1e-14)  # rounding


def test_normal_maps_to_standard_and_back():
    n = pc.Normal(1.5, 0.2)
    x = np.array([1.3, 1.5, 1.9])
    # exact affine map; rounding only
    np.testing.assert_allclose(n.to_standard(x), [-1.0, 0.0, 2.0], atol=1e-14)
    np.testing.assert_allclose(n.from_standard(n.to_standard(x)), x, rtol=1e-14)
    assert n.family == "hermite"


def test_joint_properties_and_round_trip():
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    assert joint.dim == len(joint) == 2
    assert joint.families == ("hermite", "legendre")
    points = np.array([[1.3, 0.1], [1.7, 0.2]])
    # affine maps, rounding only
    np.testing.assert_allclose(
        joint.from_standard(joint.to_standard(points)), points, rtol=1e-14
    )
    np.testing.assert_allclose(joint.mean, [1.5, 0.15], rtol=1e-15)  # rounding


@pytest.mark.parametrize("rule", ["random", "lhs", "sobol"])
def test_samples_have_the_input_moments(rule):
    joint = pc.Joint(pc.Normal(1.5, 0.2), pc.Uniform(0.1, 0.2))
    x = joint.sample(4096, seed=3, rule=rule)
    assert x.shape == (4096, 2)
    assert np.all((x[:, 1] >= 0.1) & (x[:, 1] <= 0.2))
    # 4096 draws: random sampling has a standard error of std / 64 ~ 1.6 % of
    # the std; 5 % of the std is over three standard errors
    np.testing.assert_allclose((x.mean(axis=0) - joint.mean) / joint.std, 0, atol=0.05)
    np.testing.assert_allclose(x.std(axis=0), joint.std, rtol=0.05)


@pytest.mark.parametrize("rule", ["random", "lhs", "sobol"])
def test_samples_are_reproducible_with_a_seed(rule):
    joint = pc.Joint(pc.Uniform(0, 1), pc.Uniform(0, 1))
    a = joint.sample(10, seed=7, rule=rule)
    b = joint.sample(10, seed=7, rule=rule)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, joint.sample(10, seed=8, rule=rule))


def test_lhs_puts_one_point_in_each_stratum():
    u = pc.unit_samples(16, 3, seed=0, rule="lhs")
    for column in u.T:
        assert sorted(np.floor(column * 16).astype(int).tolist()) == list(range(16))


@pytest.mark.parametrize(
    ("make", "argument"),
    [
        (lambda: pc.Normal(0.0, 0.0), "std"),
        (lambda: pc.Normal(0.0, -1.0), "std"),
        (lambda: pc.Normal(0.0, np.inf), "std"),
        (lambda: pc.Normal(np.nan, 1.0), "mean"),
        (lambda: pc.Uniform(1.0, 1.0), "low must be < high"),
        (lambda: pc.Uniform(2.0, 1.0), "low must be < high"),
        (lambda: pc.Uniform(-np.inf, 1.0), "low"),
        (lambda: pc.Uniform(0.0, np.nan), "high"),
        (lambda: pc.Uniform(True, 2.0), "low"),
        (lambda: pc.Uniform("0", 2.0), "low"),
    ],
)
def test_bad_distribution_parameters_are_refused(make, argument):
    with pytest.raises(ValueError, match=argument) as info:
        make()
    assert "got" in str(info.value)  # says what came


def test_bad_joint_and_sampling_arguments_are_refused():
    with pytest.raises(ValueError, match="at least one"):
        pc.Joint()
    with pytest.raises(ValueError, match="marginal 0"):
        pc.Joint([pc.Uniform(0, 1)])
    joint = pc.Joint(pc.Uniform(0, 1))
    with pytest.raises(ValueError, match="rule"):
        joint.sample(4, rule="halton")
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        joint.sample(0)
    with pytest.raises(ValueError, match=r"shape \(n_points, 1\)"):
        joint.to_standard(np.zeros((3, 2)))
