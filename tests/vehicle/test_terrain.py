"""Terrains, the Karhunen-Loeve field, and the heightfield MuJoCo draws."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from terramech import mjcf
from terramech.vehicle.model import apply_heightfield, write_heightfield
from terramech.vehicle.terrain import (
    KL_EIGENVALUE_FLOOR,
    Bump,
    Bumps,
    Flat,
    Heightfield,
    Sinusoidal,
    Stochastic,
    heightfield,
    karhunen_loeve,
    sample,
)

TERRAINS = {
    "flat": Flat(0.1),
    "sinusoidal": Sinusoidal(amplitude=0.2, wavelength_x=1.3, wavelength_y=0.9),
    "bumps": Bumps((Bump(height=0.3, length=0.7, width=0.5, x=2.0, y=0.3),)),
    "stochastic": Stochastic(
        mean=Sinusoidal(),
        sigma=0.05,
        correlation_x=0.5,
        correlation_y=0.4,
        n_terms=6,
        xi=(1.0, -0.5, 2.0, 0.3, -1.2, 0.7),
    ),
}


def _compiled(hf: Heightfield):
    spec = mujoco.MjSpec.from_file(str(mjcf.path("scene.xml")))
    apply_heightfield(spec, hf)
    model = spec.compile()
    write_heightfield(model, hf)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _ray_heights(model, data, x, y, top):
    """Heights of the terrain geom under (x, y) by mj_ray straight down."""
    group = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # the terrain's group 0
    geom = np.zeros(1, dtype=np.int32)
    out = []
    for xi, yi in zip(x, y, strict=True):
        distance = mujoco.mj_ray(
            model,
            data,
            np.array([xi, yi, top]),
            np.array([0.0, 0.0, -1.0]),
            group,
            1,
            -1,
            geom,
        )
        assert geom[0] == model.geom("terrain").id
        out.append(top - distance)
    return np.array(out)


@pytest.mark.parametrize("name", TERRAINS)
def test_height_is_what_mujoco_draws(name):
    """Heightfield.height equals mj_ray on the compiled model at random points."""
    hf = heightfield(
        TERRAINS[name], x_range=(-3.0, 7.0), y_range=(-2.0, 1.5), resolution=0.1
    )
    model, data = _compiled(hf)
    rng = np.random.default_rng(7)
    x = rng.uniform(*hf.x_range, 400)
    y = rng.uniform(*hf.y_range, 400)
    top = hf.z_min + hf.elevation + 1.0
    got = hf.height(x, y)
    ray = _ray_heights(model, data, x, y, top)
    # Both evaluate the same float32 grid; the ray's arithmetic: 1e-8 of size.
    scale = max(hf.size)
    np.testing.assert_allclose(got, ray, rtol=0, atol=1e-8 * scale)
    if name == "sinusoidal":
        # Plain bilinear interpolation would not match (the test can fail).
        fx = (x - hf.x_range[0]) / 0.1
        fy = (y - hf.y_range[0]) / 0.1
        c, r = np.floor(fx).astype(int), np.floor(fy).astype(int)
        u, v = fx - c, fy - r
        h = hf.heights
        bilinear = (
            h[r, c] * (1 - u) * (1 - v)
            + h[r, c + 1] * u * (1 - v)
            + h[r + 1, c] * (1 - u) * v
            + h[r + 1, c + 1] * u * v
        )
        assert np.abs(bilinear - ray).max() > 1e3 * 1e-8 * scale


def test_grid_layout_matches_mujoco():
    hf = heightfield(Sinusoidal(), x_range=(1.0, 13.0), y_range=(-2.0, 2.0))
    assert (hf.nrow, hf.ncol) == (81, 241)
    assert hf.data.dtype == np.float32
    assert hf.data.min() == 0.0 and hf.data.max() == 1.0
    model, _ = _compiled(hf)
    hid = model.hfield("terrain").id
    assert (model.hfield_nrow[hid], model.hfield_ncol[hid]) == (81, 241)
    np.testing.assert_allclose(model.hfield_size[hid], hf.size)
    np.testing.assert_allclose(model.geom("terrain").pos, hf.center)
    # Row 0 is the lowest y; a column is an x: the grid nodes hold the terrain.
    exact = Sinusoidal().height(hf.x[None, :], hf.y[:, None])
    # float32 storage of heights normalised to [0, 1]: 6e-8 of the 0.1 m range.
    np.testing.assert_allclose(hf.heights, exact, rtol=0, atol=1e-8)


def test_heights_at_grid_nodes_and_off_grid():
    hf = heightfield(Bumps(), x_range=(8.0, 22.0), y_range=(-1.5, 1.5))
    np.testing.assert_allclose(hf.height(10.0, 0.8), 0.1, atol=1e-8)
    assert float(hf.height(15.0, 0.0)) == 0.0
    with pytest.raises(ValueError, match="off the heightfield"):
        hf.height(22.5, 0.0)


def test_bump_is_smooth_and_local():
    bump = Bump(height=0.1, length=1.0, width=0.8, x=10.0, y=0.8)
    x = np.linspace(9.0, 11.0, 2001)
    h = bump.elevation(x, 0.8)
    assert h.max() == pytest.approx(0.1)
    assert np.all(h[np.abs(x - 10.0) >= 0.5] == 0.0)
    # C1: the slope is continuous, so its largest jump shrinks with the step.
    slope = np.diff(h) / np.diff(x)
    assert np.abs(np.diff(slope)).max() < 2e-3


def test_sinusoid_puts_left_and_right_a_quarter_wave_apart():
    s = Sinusoidal()
    # 1.6 m track over a 6.4 m wavelength across: a pi / 2 phase, so the
    # right side sees the left side's profile a quarter of lx = 12 m later.
    x = np.linspace(0.0, 24.0, 97)
    np.testing.assert_allclose(s.height(x, 0.8), s.height(x + 3.0, -0.8), atol=1e-15)
    assert np.abs(s.height(x, 0.8) - s.height(x, -0.8)).max() > 0.07


class TestKarhunenLoeve:
    def test_converges_in_the_nodes(self, monkeypatch):
        """Eigenvalues and share barely move when the Nystrom nodes double."""
        import terramech.vehicle.terrain as t

        terrain = Stochastic(n_terms=6)
        base = karhunen_loeve(terrain, (0.0, 30.0), (-2.0, 2.0))
        original = t._modes_1d

        def finer(lo, hi, length, count):
            m = original(lo, hi, length, count)
            n = 2 * m.nodes.size
            xg, wg = np.polynomial.legendre.leggauss(n)
            nodes, weights = lo + 0.5 * (hi - lo) * (xg + 1), 0.5 * (hi - lo) * wg
            rw = np.sqrt(weights)
            matrix = rw[:, None] * t._se_kernel(nodes, nodes, length) * rw[None, :]
            vals = np.linalg.eigvalsh(matrix)[::-1][:count]
            return t._Modes1D(nodes, weights, vals, m.values, length)

        monkeypatch.setattr(t, "_modes_1d", finer)
        fine = karhunen_loeve(terrain, (0.0, 30.0), (-2.0, 2.0))
        # Spectral convergence of Gauss-Legendre Nystrom: 1e-10 relative.
        np.testing.assert_allclose(fine.eigenvalues, base.eigenvalues, rtol=1e-10)

    def test_modes_are_orthonormal_eigenfunctions(self):
        terrain = Stochastic(
            sigma=0.03, correlation_x=2.0, correlation_y=1.0, n_terms=5
        )
        kl = karhunen_loeve(terrain, (0.0, 12.0), (-1.5, 1.5))
        # Integrate on a fine trapezoid grid (error ~ h^2 f'' ~ 1e-5).
        x, y = np.linspace(0, 12, 1201), np.linspace(-1.5, 1.5, 301)
        wx = np.full(x.size, x[1] - x[0])
        wx[[0, -1]] /= 2
        wy = np.full(y.size, y[1] - y[0])
        wy[[0, -1]] /= 2
        modes = kl.modes(x, y)
        gram = np.einsum("kij,lij,i,j->kl", modes, modes, wy, wx)
        np.testing.assert_allclose(gram, np.eye(5), atol=1e-4)
        # Eigenfunction: the covariance operator applied to a mode gives
        # lambda times it (checked at a few points, same quadrature).
        xs, ys = np.array([1.0, 6.0, 11.0]), np.array([-1.0, 0.0, 1.2])
        for k in range(5):
            kx = np.exp(-0.5 * ((xs[:, None] - x[None, :]) / 2.0) ** 2)
            ky = np.exp(-0.5 * ((ys[:, None] - y[None, :]) / 1.0) ** 2)
            applied = 0.03**2 * np.einsum("ai,bj,ij,i,j->ab", ky, kx, modes[k], wy, wx)
            expected = kl.eigenvalues[k] * kl.modes(xs, ys)[k]
            np.testing.assert_allclose(applied, expected, rtol=1e-4, atol=1e-6)

    def test_variance_share(self):
        """All terms together keep the whole variance; 4 keep part of it."""
        few = karhunen_loeve(Stochastic(n_terms=4), (0.0, 4.0), (-1.0, 1.0))
        many = karhunen_loeve(Stochastic(n_terms=40), (0.0, 4.0), (-1.0, 1.0))
        assert 0.5 < few.variance_share < many.variance_share
        # 40 terms of a domain two correlation lengths long: the SE spectrum's
        # tail is below 1e-6.
        assert many.variance_share == pytest.approx(1.0, abs=1e-6)

    def test_pointwise_variance_matches_sigma(self):
        """With all terms, sum_k lambda_k f_k^2 = sigma^2 everywhere."""
        kl = karhunen_loeve(Stochastic(sigma=0.03, n_terms=60), (0.0, 4.0), (-1.0, 1.0))
        x, y = np.linspace(0, 4, 9), np.linspace(-1, 1, 5)
        var = np.einsum("k,kij->ij", kl.eigenvalues, kl.modes(x, y) ** 2)
        np.testing.assert_allclose(var, 0.03**2, rtol=1e-6)

    def test_more_terms_than_the_grid_resolves_are_refused(self):
        """The request is refused, saying how many terms the rectangle supports.

        On 4 m x 2 m with correlation lengths 2 m and 1 m each direction has
        10 modes above the floor (the 10th is 1.3e-11 of the first, the 11th
        3e-13: both far from the floor of 1e-12 against eigh's rounding of
        ~4e-15), so 100 terms in all, on any CPU.
        """
        with pytest.raises(ValueError, match=r"Keep at most 100 terms") as info:
            karhunen_loeve(Stochastic(n_terms=101), (0.0, 4.0), (-1.0, 1.0))
        assert info.value.parameter == "terrain.n_terms"
        kl = karhunen_loeve(Stochastic(n_terms=100), (0.0, 4.0), (-1.0, 1.0))
        assert np.all(np.isfinite(kl.modes(np.linspace(0, 4, 5), [0.0])))

    def test_no_mode_below_the_floor_is_divided_by(self):
        """60 terms on a 40-node grid: the trailing 1-D eigenvalues (rounding
        noise, 0 on some CPUs) are dropped, not divided by."""
        kl = karhunen_loeve(Stochastic(n_terms=60), (0.0, 4.0), (-1.0, 1.0))
        for modes in (kl._modes_x, kl._modes_y):
            assert modes.nodes.size == 40 and modes.eigenvalues.size < 40
            ratio = modes.eigenvalues / modes.eigenvalues[0]
            assert ratio.min() > KL_EIGENVALUE_FLOOR

    def test_xi_sets_the_realisation(self):
        kl_terrain = Stochastic(xi=(1.0, 0.0, 0.0, 0.0))
        x, y = np.linspace(0, 10, 11), np.linspace(-1, 1, 3)
        h = sample(kl_terrain, x, y)
        kl = karhunen_loeve(kl_terrain, (0, 10), (-1, 1))
        np.testing.assert_allclose(h, np.sqrt(kl.eigenvalues[0]) * kl.modes(x, y)[0])
        # Batched: one realisation per node, (nodes, ny, nx).
        xi = np.eye(4)
        fields = kl.field(x, y, xi)
        assert fields.shape == (4, 3, 11)
        np.testing.assert_allclose(fields[0], h, rtol=1e-12)
        np.testing.assert_array_equal(sample(Stochastic(), x, y), 0.0)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Sinusoidal(amplitude=-1.0), r"terrain\.amplitude must be >= 0"),
        (lambda: Sinusoidal(wavelength_x=0.0), r"terrain\.wavelength_x must be > 0"),
        (lambda: Bump(length=-1.0), r"bump\.length must be > 0"),
        (lambda: Bumps((1.0,)), r"terrain\.bumps\[0\] must be a Bump"),
        (lambda: Stochastic(n_terms=0), r"terrain\.n_terms must be an integer >= 1"),
        (lambda: Stochastic(xi=(1.0,)), r"terrain\.xi must hold n_terms = 4"),
        (lambda: Stochastic(sigma=-0.1), r"terrain\.sigma must be >= 0"),
        (
            lambda: heightfield(Flat(), x_range=(0, 1), y_range=(0, 1), resolution=0.0),
            r"resolution must be in \(0, 0.2\] m; got 0",
        ),
        (
            lambda: heightfield(Flat(), x_range=(1, 0), y_range=(0, 1)),
            r"x_range must be \(min, max\)",
        ),
        (
            lambda: heightfield(
                Flat(), x_range=(0, 1e4), y_range=(0, 1e3), resolution=0.01
            ),
            r"resolution = 0.01 m gives a 100001 x 1000001 heightfield",
        ),
    ],
)
def test_errors_name_the_input(build, match):
    with pytest.raises(ValueError, match=match):
        build()
