"""Terrain heights h(x, y) and the heightfield the car drives on (docs/model.md §7).

Four kinds of terrain, each a frozen dataclass:

- :class:`Flat`: a level plane.
- :class:`Sinusoidal`: ``h = A sin(2 pi x / lx + 2 pi y / ly)``.
- :class:`Bumps`: a sum of smooth :class:`Bump` s,
  ``H cos^2(pi (x - xc) / l) cos^2(pi (y - yc) / w)`` inside the bump.
- :class:`Stochastic`: a deterministic mean plus a Gaussian random field with
  squared-exponential covariance
  ``sigma^2 exp(-(dx^2 / (2 lx^2) + dy^2 / (2 ly^2)))``, written as its
  Karhunen-Loeve (KL) expansion truncated to S terms,
  ``h = mean + sum_k sqrt(lambda_k) f_k(x, y) xi_k``.

Every terrain is sampled onto a grid, a :class:`Heightfield`, which becomes the
MuJoCo heightfield; the wheels read heights from that same grid with MuJoCo's
own interpolation (:meth:`Heightfield.height`), so what is drawn is what is
driven on.

The KL modes are computed numerically. The kernel is separable, so the 2-D
modes are products ``f_i(x) g_j(y)`` of 1-D modes with eigenvalues
``sigma^2 lambda_i mu_j``; each 1-D eigenproblem is solved by the Nystrom
method on Gauss-Legendre nodes spanning the grid's extent and extended to any
point by the Nystrom formula ``f(x) = sum_j w_j k(x, t_j) f(t_j) / lambda``.
The modes are those of the field restricted to the heightfield's rectangle:
the same xi give different heights on a different rectangle. A 1-D mode
whose eigenvalue is below :data:`KL_EIGENVALUE_FLOOR` of the largest is
rounding noise and is never used (the Nystrom formula divides by the
eigenvalue); a request for more terms than the grid then resolves is
refused, saying how many it supports (the scenario parser asks before
anything runs). At most :data:`MAX_KL_TERMS` terms are kept, and a field of
many terms on a large grid is summed in blocks of rows, so that its memory
stays bounded.

This module is pure (numpy and scipy); :mod:`terramech.vehicle.model`
writes a :class:`Heightfield` into a MuJoCo model.

>>> hf = heightfield(Sinusoidal(), x_range=(0.0, 12.0), y_range=(-2.0, 2.0))
>>> hf.nrow, hf.ncol
(81, 241)
>>> bool(abs(hf.height(3.0, 0.0) - 0.05) < 1e-6)
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError, check_integer, check_range
from terramech.fields import check_params, param

__all__ = [
    "DEFAULT_RESOLUTION",
    "KL_EIGENVALUE_FLOOR",
    "MAX_GRADE",
    "MAX_KL_TERMS",
    "Bump",
    "Bumps",
    "Flat",
    "Heightfield",
    "KarhunenLoeve",
    "Sinusoidal",
    "Stochastic",
    "Terrain",
    "check_grade",
    "grid_axes",
    "heightfield",
    "karhunen_loeve",
    "sample",
]

#: Default grid spacing of the heightfield [m]: resolves the 0.8 m wide bumps
#: with 16 cells and the 6.4 m sine wavelength with 128.
DEFAULT_RESOLUTION = 0.05

#: Largest grid spacing accepted [m]: a quarter of the default bump width.
MAX_RESOLUTION = 0.2

#: Largest grade accepted, |rise / run| (45 degrees).
MAX_GRADE = 1.0

#: Largest heightfield accepted (grid points); 20 M float32 are 80 MB.
MAX_GRID_POINTS = 20_000_000

#: Smallest eigenvalue of a 1-D Karhunen-Loeve mode, relative to the largest,
#: that the expansion uses. ``scipy.linalg.eigh`` resolves an eigenvalue to
#: about n eps of the largest (n <= 1200 nodes: ~3e-13), and the Nystrom
#: formula divides by it: modes below this floor are rounding noise (exactly
#: 0, or of either sign, depending on the CPU's BLAS).
KL_EIGENVALUE_FLOOR = 1e-12

#: Most Karhunen-Loeve terms a stochastic terrain keeps. Each term is one
#: input of a study (a dimension of its collocation grid); the 1-D
#: eigenproblems have at most 1200 nodes, and 1000 terms of the default
#: 5 s grid (81 x 1101 points) are 0.7 GB of modes.
MAX_KL_TERMS = 1000

#: Values of the modes (terms x grid points) a field is summed over at once:
#: beyond it (2 GiB of float64), in blocks of grid rows of that size, which
#: differ from one sum over the whole grid by rounding (BLAS sums by shape).
_KL_BLOCK = 2**28

_METRES = "Give the amplitude and wavelengths in metres."


def _number(name: str, value, low=None, high=None, *, low_open=False, unit="", fix=""):
    return float(
        check_range(name, value, low, high, low_open=low_open, unit=unit, fix=fix)
    )


@dataclass(frozen=True)
class Flat:
    """A level plane.

    Attributes:
        level: the height of the plane [m]. Default 0.
    """

    level: float = param(0.0, "m", scalar=True)

    def __post_init__(self) -> None:
        check_params(self, "terrain")

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Heights [m] at points (x, y) [m]; broadcast shape of x and y."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return np.full(x.shape, self.level)


@dataclass(frozen=True)
class Sinusoidal:
    """``h = A sin(2 pi x / lx + 2 pi y / ly)`` (docs/model.md §7).

    The defaults put the left and right wheels (1.6 m apart) a quarter wave
    apart, so the terrain excites heave, pitch and roll.

    Attributes:
        amplitude: A [m], >= 0. Default 0.05.
        wavelength_x: lx [m], > 0. Default 12.
        wavelength_y: ly [m], > 0; ``math.inf`` for no variation across.
            Default 6.4.

    >>> float(Sinusoidal().height(3.0, 0.0))
    0.05
    """

    amplitude: float = param(0.05, "m", low=0.0, scalar=True, fix=_METRES)
    wavelength_x: float = param(12.0, "m", low=0.0, low_open=True, scalar=True,
                                infinite=True, fix=_METRES)  # fmt: skip
    wavelength_y: float = param(6.4, "m", low=0.0, low_open=True, scalar=True,
                                infinite=True, fix=_METRES)  # fmt: skip

    def __post_init__(self) -> None:
        check_params(self, "terrain")

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Heights [m] at points (x, y) [m]; broadcast shape of x and y."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        phase = 2.0 * np.pi * (x / self.wavelength_x + y / self.wavelength_y)
        return self.amplitude * np.sin(phase)


_BUMP = "Give the bump's height, length, width and centre in metres."


@dataclass(frozen=True)
class Bump:
    """One smooth bump ``H cos^2(pi (x - xc) / l) cos^2(pi (y - yc) / w)``.

    Zero outside ``|x - xc| < l / 2, |y - yc| < w / 2``; the height and its
    slope are continuous everywhere.

    Attributes:
        height: H [m]; negative for a pothole. Default 0.1.
        length: l, the extent along x [m], > 0. Default 1.0.
        width: w, the extent along y [m], > 0. Default 0.8.
        x: xc, the centre's x [m]. Default 10.
        y: yc, the centre's y [m]. Default 0.8 (under the left wheels).
    """

    height: float = param(0.1, "m", scalar=True, fix=_BUMP)
    length: float = param(1.0, "m", low=0.0, low_open=True, scalar=True, fix=_BUMP)
    width: float = param(0.8, "m", low=0.0, low_open=True, scalar=True, fix=_BUMP)
    x: float = param(10.0, "m", scalar=True, fix=_BUMP)
    y: float = param(0.8, "m", scalar=True, fix=_BUMP)

    def __post_init__(self) -> None:
        check_params(self, "bump")

    def elevation(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """The bump's heights [m] at points (x, y) [m]."""
        u = (np.asarray(x, float) - self.x) / self.length
        v = (np.asarray(y, float) - self.y) / self.width
        inside = (np.abs(u) < 0.5) & (np.abs(v) < 0.5)
        shape = np.cos(np.pi * u) ** 2 * np.cos(np.pi * v) ** 2
        return np.where(inside, self.height * shape, 0.0)


def _default_bumps() -> tuple[Bump, ...]:
    return (Bump(x=10.0, y=0.8), Bump(x=20.0, y=-0.8))


@dataclass(frozen=True)
class Bumps:
    """A sum of :class:`Bump` s on a level plane (docs/model.md §7).

    Attributes:
        bumps: the bumps. Default: two 0.1 m bumps, 1.0 m long and 0.8 m wide,
            under the left wheels at x = 10 m and under the right wheels at
            x = 20 m.

    >>> round(float(Bumps().height(10.0, 0.8)), 6), float(Bumps().height(15.0, 0.8))
    (0.1, 0.0)
    """

    bumps: tuple[Bump, ...] = field(default_factory=_default_bumps)

    def __post_init__(self) -> None:
        bumps = tuple(self.bumps)
        for i, bump in enumerate(bumps):
            if not isinstance(bump, Bump):
                raise InputError(
                    f"terrain.bumps[{i}]",
                    f"must be a Bump; got {type(bump).__name__}. Build each with "
                    "Bump(height, length, width, x, y).",
                )
        object.__setattr__(self, "bumps", bumps)

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Heights [m] at points (x, y) [m]; broadcast shape of x and y."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        total = np.zeros(x.shape)
        for bump in self.bumps:
            total = total + bump.elevation(x, y)
        return total


#: The deterministic terrains (a stochastic terrain's mean is one of these).
DeterministicTerrain = Flat | Sinusoidal | Bumps


_FIELD = "Give the field's standard deviation and correlation lengths in metres."


@dataclass(frozen=True)
class Stochastic:
    """A mean terrain plus a truncated KL expansion of a Gaussian field.

    ``h = mean(x, y) + sum_{k<S} sqrt(lambda_k) f_k(x, y) xi_k`` with the
    squared-exponential covariance
    ``sigma^2 exp(-(x - x')^2 / (2 lx^2) - (y - y')^2 / (2 ly^2))``. The KL
    pairs depend on the rectangle the field lives on: they are computed for
    the heightfield's grid (:func:`karhunen_loeve`).

    Attributes:
        mean: the deterministic mean terrain. Default :class:`Flat`.
        sigma: standard deviation of the field [m], >= 0. Default 0.03.
        correlation_x: correlation length lx along x [m], > 0. Default 2.
        correlation_y: correlation length ly along y [m], > 0. Default 1.
        n_terms: S, the number of KL terms kept, in [1, 1000]
            (:data:`MAX_KL_TERMS`) and at most what the grid resolves
            (:func:`karhunen_loeve`). Default 4.
        xi: the S standard-normal KL coordinates of this realisation (a
            collocation node or a Monte Carlo sample). Default all zero: the
            mean terrain.
    """

    mean: DeterministicTerrain = field(default_factory=Flat)
    sigma: float = param(0.03, "m", low=0.0, scalar=True, key="std", fix=_FIELD)
    correlation_x: float = param(
        2.0, "m", low=0.0, low_open=True, scalar=True, fix=_FIELD
    )
    correlation_y: float = param(
        1.0, "m", low=0.0, low_open=True, scalar=True, fix=_FIELD
    )
    n_terms: int = 4
    xi: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.mean, Flat | Sinusoidal | Bumps):
            raise InputError(
                "terrain.mean",
                f"must be Flat, Sinusoidal or Bumps; got {type(self.mean).__name__}. "
                "Give a deterministic mean terrain.",
            )
        check_params(self, "terrain")
        n_terms = check_integer(
            "terrain.n_terms", self.n_terms, 1, MAX_KL_TERMS,
            fix="Give the number of Karhunen-Loeve terms to keep (default 4).",
        )  # fmt: skip
        object.__setattr__(self, "n_terms", n_terms)
        xi = np.zeros(self.n_terms) if self.xi is None else np.asarray(self.xi, float)
        if xi.shape != (self.n_terms,):
            raise InputError(
                "terrain.xi",
                f"must hold n_terms = {self.n_terms} values; got shape {xi.shape}. "
                "Give one KL coordinate per term.",
            )
        check_range("terrain.xi", xi, fix="Give finite standard-normal coordinates.")
        object.__setattr__(self, "xi", tuple(float(v) for v in xi))


#: Any terrain this module samples.
Terrain = Flat | Sinusoidal | Bumps | Stochastic


# --------------------------------------------------------------------------
# Karhunen-Loeve expansion of the squared-exponential field.


def _se_kernel(s: np.ndarray, t: np.ndarray, length: float) -> np.ndarray:
    return np.exp(-0.5 * ((s[:, None] - t[None, :]) / length) ** 2)


@dataclass(frozen=True, eq=False)
class _Modes1D:
    """The leading eigenpairs of the 1-D SE kernel on [lo, hi] (Nystrom)."""

    nodes: np.ndarray  # (n,) Gauss-Legendre nodes [m]
    weights: np.ndarray  # (n,) quadrature weights [m]
    eigenvalues: np.ndarray  # (k,) [m], descending
    values: np.ndarray  # (k, n) modes at the nodes [m^-1/2]
    length: float

    def at(self, x: np.ndarray) -> np.ndarray:
        """The modes at points x [m]: (k, x.size), by the Nystrom formula."""
        kernel = _se_kernel(np.ravel(x), self.nodes, self.length)
        return ((kernel * self.weights) @ self.values.T / self.eigenvalues).T


@functools.lru_cache(maxsize=16)
def _modes_1d(lo: float, hi: float, length: float, count: int) -> _Modes1D:
    """The modes on [lo, hi], cached and read-only.

    A scenario's check, its run and its terrain report ask for the same ones.
    """
    extent = hi - lo
    # Gauss-Legendre Nystrom converges spectrally for this smooth kernel once
    # the nodes resolve the correlation length; 8 nodes per length plus 24 is
    # well past that (the test halves and doubles it).
    n = int(min(1200, max(24, math.ceil(8.0 * extent / length) + 24)))
    t, w = np.polynomial.legendre.leggauss(n)
    nodes = lo + 0.5 * extent * (t + 1.0)
    weights = 0.5 * extent * w
    root_w = np.sqrt(weights)
    matrix = root_w[:, None] * _se_kernel(nodes, nodes, length) * root_w[None, :]
    count = min(count, n)
    import scipy.linalg  # here: 0.1 s of start-up for runs without a random field

    vals, vecs = scipy.linalg.eigh(matrix, subset_by_index=[n - count, n - 1])
    order = np.argsort(vals)[::-1]
    vals, vecs = vals[order], vecs[:, order]
    resolved = vals > KL_EIGENVALUE_FLOOR * vals[0]  # vals[0] > 0: the trace is n w
    count = int(np.count_nonzero(resolved))
    vals, vecs = vals[:count], vecs[:, :count]
    modes = (vecs / root_w[:, None]).T
    # A deterministic sign: the largest value of each mode is positive.
    peak = np.argmax(np.abs(modes), axis=1)
    modes *= np.sign(modes[np.arange(count), peak])[:, None]
    for array in (nodes, weights, vals, modes):
        array.setflags(write=False)
    return _Modes1D(nodes, weights, vals, modes, length)


@dataclass(frozen=True, eq=False)
class KarhunenLoeve:
    """The S leading KL terms of a :class:`Stochastic` field on a rectangle.

    Attributes:
        eigenvalues: lambda_k [m^4] of the covariance operator on the
            rectangle, ``sigma^2 lambda_i mu_j`` with the 1-D kernels'
            eigenvalues lambda_i, mu_j [m], descending, shape (S,). The modes
            ``f_k g_k`` [1/m] have unit norm over the rectangle.
        index: (S, 2) the 1-D mode numbers (i along x, j along y) of each term.
        variance_share: share of the field's variance over the rectangle that
            the S terms keep, ``sum_k lambda_k / (sigma^2 area)``, in [0, 1].
        x_range: (x_min, x_max) [m] of the rectangle.
        y_range: (y_min, y_max) [m].
    """

    eigenvalues: np.ndarray
    index: np.ndarray
    variance_share: float
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    _modes_x: _Modes1D = field(repr=False)
    _modes_y: _Modes1D = field(repr=False)

    @property
    def n_terms(self) -> int:
        """S, the number of terms."""
        return int(self.eigenvalues.size)

    def modes(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """The products ``f_k(x) g_k(y)`` on a grid [m^-1], shape (S, ny, nx).

        Args:
            x: grid x coordinates [m], (nx,).
            y: grid y coordinates [m], (ny,).
        """
        fx = self._modes_x.at(np.asarray(x, float))[self.index[:, 0]]
        fy = self._modes_y.at(np.asarray(y, float))[self.index[:, 1]]
        return fy[:, :, None] * fx[:, None, :]

    def field(self, x: ArrayLike, y: ArrayLike, xi: ArrayLike) -> np.ndarray:
        """``sum_k sqrt(lambda_k) f_k g_k xi_k`` on a grid [m].

        Args:
            x: grid x coordinates [m], (nx,).
            y: grid y coordinates [m], (ny,).
            xi: KL coordinates, (..., S): one realisation per leading index
                (for instance one per collocation node).

        Returns:
            The field, shape (..., ny, nx).
        """
        xi = np.asarray(xi, float)
        if xi.shape[-1:] != (self.n_terms,):
            raise InputError(
                "xi",
                f"must end in the number of KL terms {self.n_terms}; got shape "
                f"{xi.shape}. Give one coordinate per term.",
            )
        scaled = xi * np.sqrt(self.eigenvalues)
        x, y = np.asarray(x, float), np.asarray(y, float)
        rows = max(1, _KL_BLOCK // max(1, self.n_terms * x.size))
        if rows >= y.size:  # the modes at once
            return np.tensordot(scaled, self.modes(x, y), axes=([-1], [0]))
        fx = self._modes_x.at(x)[self.index[:, 0]]  # (S, nx), once
        out = np.empty((*scaled.shape[:-1], y.size, x.size))
        for r in range(0, y.size, rows):
            fy = self._modes_y.at(y[r : r + rows])[self.index[:, 1]]
            block = fy[:, :, None] * fx[:, None, :]  # (S, rows, nx)
            out[..., r : r + rows, :] = np.tensordot(scaled, block, axes=([-1], [0]))
        return out


def karhunen_loeve(
    terrain: Stochastic, x_range: tuple[float, float], y_range: tuple[float, float]
) -> KarhunenLoeve:
    """The KL expansion of a stochastic terrain's field on a rectangle.

    Args:
        terrain: the stochastic terrain (its sigma, correlation lengths and
            n_terms are used; its mean and xi are not).
        x_range: (x_min, x_max) [m].
        y_range: (y_min, y_max) [m].

    Returns:
        The S leading terms and the share of the variance they keep.

    >>> kl = karhunen_loeve(Stochastic(), (0.0, 6.0), (-1.0, 1.0))
    >>> kl.index.tolist()
    [[0, 0], [1, 0], [0, 1], [2, 0]]
    >>> round(kl.variance_share, 3)
    0.885
    """
    (x0, x1), (y0, y1) = (
        _check_range2("x_range", x_range),
        _check_range2("y_range", y_range),
    )
    s = terrain.n_terms
    mx = _modes_1d(x0, x1, terrain.correlation_x, s)
    my = _modes_1d(y0, y1, terrain.correlation_y, s)
    products = np.outer(mx.eigenvalues, my.eigenvalues)  # (kx, ky)
    flat = np.argsort(products, axis=None, kind="stable")[::-1][:s]
    i, j = np.unravel_index(flat, products.shape)
    if flat.size < s:
        raise InputError(
            "terrain.n_terms",
            f"must be in [1, {flat.size}] on this {x1 - x0:.6g} m x {y1 - y0:.6g} m "
            f"rectangle, the terms it resolves ({mx.eigenvalues.size} modes along x "
            f"times {my.eigenvalues.size} along y with eigenvalues above "
            f"{KL_EIGENVALUE_FLOOR:g} of the largest); got {s}. Keep at most "
            f"{flat.size} terms (a longer run or shorter correlation lengths "
            "resolve more).",
        )
    area = (x1 - x0) * (y1 - y0)
    share = float(np.sum(products[i, j]) / area)
    return KarhunenLoeve(
        eigenvalues=terrain.sigma**2 * products[i, j],
        index=np.stack([i, j], axis=1),
        variance_share=share,
        x_range=(x0, x1),
        y_range=(y0, y1),
        _modes_x=mx,
        _modes_y=my,
    )


def _check_range2(name: str, value) -> tuple[float, float]:
    pair = np.asarray(value, float)
    if pair.shape != (2,) or not np.all(np.isfinite(pair)) or not pair[1] > pair[0]:
        raise InputError(
            name,
            f"must be (min, max) with min < max, finite, in metres; got {value!r}. "
            "Give the grid's extent.",
        )
    return float(pair[0]), float(pair[1])


# --------------------------------------------------------------------------
# Sampling onto a grid, and the heightfield.


def sample(terrain: Terrain, x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """A terrain's heights on a grid [m], shape (ny, nx): row = y, column = x.

    For a :class:`Stochastic` terrain the KL expansion is computed on the
    grid's bounding rectangle and evaluated at the terrain's ``xi``.

    Args:
        terrain: any terrain.
        x: increasing grid x coordinates [m], (nx,).
        y: increasing grid y coordinates [m], (ny,).

    Returns:
        The heights, (ny, nx).

    >>> sample(Flat(0.2), [0.0, 1.0, 2.0], [0.0, 1.0]).tolist()
    [[0.2, 0.2, 0.2], [0.2, 0.2, 0.2]]
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if isinstance(terrain, Stochastic):
        mean = sample(terrain.mean, x, y)
        if terrain.sigma == 0.0:
            return mean
        kl = karhunen_loeve(terrain, (x[0], x[-1]), (y[0], y[-1]))
        return mean + kl.field(x, y, terrain.xi)
    if not isinstance(terrain, Flat | Sinusoidal | Bumps):
        raise InputError(
            "terrain",
            f"must be Flat, Sinusoidal, Bumps or Stochastic; got "
            f"{type(terrain).__name__}. Build one of the terrain dataclasses.",
        )
    return terrain.height(x[None, :], y[:, None])


@dataclass(frozen=True, eq=False)
class Heightfield:
    """A terrain grid as MuJoCo stores it, and heights read the way MuJoCo does.

    MuJoCo's ``<hfield nrow ncol size="rx ry elevation base">`` on a geom at
    ``(cx, cy, cz)`` places vertex (r, c) at
    ``x = cx + rx (2 c / (ncol - 1) - 1)``, ``y = cy + ry (2 r / (nrow - 1) - 1)``,
    ``z = cz + elevation * data[r, c]``: row 0 is the lowest y, a column is an
    x. :meth:`height` splits each cell into two triangles along the
    (c, r)-(c + 1, r + 1) diagonal and is linear on each, as MuJoCo's
    collision and ray tests are, rather than bilinear.

    Attributes:
        data: (nrow, ncol) float32 in [0, 1], row-major; ``model.hfield_data``.
        x_range: (x_min, x_max) [m], the first and last column.
        y_range: (y_min, y_max) [m], the first and last row.
        z_min: the geom's z [m], the height of data 0.
        elevation: size[2] [m], the height of data 1 above ``z_min``.
        base: size[3] [m], the depth of the drawn box below ``z_min``.
    """

    data: np.ndarray
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    z_min: float
    elevation: float
    base: float = 0.5

    @classmethod
    def from_heights(
        cls,
        heights: ArrayLike,
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        base: float = 0.5,
    ) -> Heightfield:
        """A heightfield holding given heights [m] (nrow, ncol) on a rectangle.

        The heights are stored as MuJoCo stores them: float32 in [0, 1] over
        ``z_min = min(h)`` and ``elevation = max(h) - min(h)`` (1 m where
        the grid is level).
        """
        h = np.asarray(heights, float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise InputError(
                "heights",
                f"must be a (nrow, ncol) grid with nrow, ncol >= 2; got shape "
                f"{h.shape}. Sample the terrain on a grid.",
            )
        check_range(
            "heights", h, unit="m", fix="The terrain sampled non-finite heights."
        )
        _check_range2("x_range", x_range)
        _check_range2("y_range", y_range)
        lo, hi = float(h.min()), float(h.max())
        elevation = hi - lo if hi > lo else 1.0
        data = ((h - lo) / elevation).astype(np.float32)
        data.setflags(write=False)
        base = _number("base", base, 0.0, low_open=True, unit="m", fix="Give a depth.")
        return cls(
            data=data,
            x_range=(float(x_range[0]), float(x_range[1])),
            y_range=(float(y_range[0]), float(y_range[1])),
            z_min=lo,
            elevation=elevation,
            base=base,
        )

    @property
    def nrow(self) -> int:
        """Rows (along y)."""
        return int(self.data.shape[0])

    @property
    def ncol(self) -> int:
        """Columns (along x)."""
        return int(self.data.shape[1])

    @property
    def size(self) -> tuple[float, float, float, float]:
        """MuJoCo's ``size="rx ry elevation base"`` [m]."""
        rx = 0.5 * (self.x_range[1] - self.x_range[0])
        ry = 0.5 * (self.y_range[1] - self.y_range[0])
        return (rx, ry, self.elevation, self.base)

    @property
    def center(self) -> tuple[float, float, float]:
        """The hfield geom's position [m]: centre in x and y, ``z_min``."""
        return (
            0.5 * (self.x_range[0] + self.x_range[1]),
            0.5 * (self.y_range[0] + self.y_range[1]),
            self.z_min,
        )

    @property
    def x(self) -> np.ndarray:
        """Column x coordinates [m], (ncol,)."""
        return np.linspace(*self.x_range, self.ncol)

    @property
    def y(self) -> np.ndarray:
        """Row y coordinates [m], (nrow,)."""
        return np.linspace(*self.y_range, self.nrow)

    @cached_property
    def heights(self) -> np.ndarray:
        """The grid heights as driven [m], float64 (nrow, ncol)."""
        return self.z_min + self.elevation * self.data.astype(np.float64)

    @cached_property
    def flat_heights(self) -> np.ndarray:
        """The grid heights as driven [m], float64, row-major (nrow * ncol,)."""
        return self.heights.reshape(-1)

    def contains(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Whether points (x, y) [m] lie on the grid (edges included)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)

    def height(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Terrain heights [m] at points (x, y) [m], as MuJoCo interpolates.

        Args:
            x: x coordinates [m], any shape.
            y: y coordinates [m], broadcasting against ``x``.

        Returns:
            Heights [m], the broadcast shape.

        Raises:
            terramech.errors.InputError: if a point lies off the grid.
        """
        x, y = np.asarray(x, float), np.asarray(y, float)
        if x.shape != y.shape:
            x, y = np.broadcast_arrays(x, y)
        fx = (
            (x - self.x_range[0])
            / (self.x_range[1] - self.x_range[0])
            * (self.ncol - 1)
        )
        fy = (
            (y - self.y_range[0])
            / (self.y_range[1] - self.y_range[0])
            * (self.nrow - 1)
        )
        inside = self.contains(x, y)
        if not inside.all():
            bad = np.argwhere(~inside)[0]
            raise InputError(
                "point",
                f"(x, y) = ({x[tuple(bad)]:.6g}, {y[tuple(bad)]:.6g}) m lies off the "
                f"heightfield, x in [{self.x_range[0]:.6g}, {self.x_range[1]:.6g}], "
                f"y in [{self.y_range[0]:.6g}, {self.y_range[1]:.6g}]. Build the "
                "heightfield over the whole run.",
            )
        # On the grid, 0 <= floor(f) <= n - 1: only the last column and row
        # move back to the cell they close.
        c = np.minimum(np.floor(fx).astype(np.intp), self.ncol - 2)
        r = np.minimum(np.floor(fy).astype(np.intp), self.nrow - 2)
        u, v = fx - c, fy - r
        h = self.flat_heights
        corner = r * self.ncol + c
        h00, h10 = h[corner], h[corner + 1]
        h01, h11 = h[corner + self.ncol], h[corner + (self.ncol + 1)]
        # Lower-right triangle (c, r), (c+1, r), (c+1, r+1) where u >= v;
        # upper-left (c, r), (c, r+1), (c+1, r+1) where u < v.
        lower = h00 + u * (h10 - h00) + v * (h11 - h10)
        upper = h00 + v * (h01 - h00) + u * (h11 - h01)
        return np.where(u >= v, lower, upper)


def check_grade(grade, name: str = "terrain.grade") -> float:
    """A grade (rise over run along +x) [-], checked to be in [-1, 1]."""
    return _number(
        name, grade, -MAX_GRADE, MAX_GRADE,
        fix="Give the grade as rise over run (0.1 is a 10 % climb, 5.7 degrees).",
    )  # fmt: skip


def heightfield(
    terrain: Terrain,
    *,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    resolution: float = DEFAULT_RESOLUTION,
    base: float = 0.5,
    grade: float = 0.0,
) -> Heightfield:
    """Sample a terrain onto a grid covering a rectangle.

    The grid spacing is ``resolution`` exactly in both directions; the
    rectangle grows (to the right and up) to a whole number of cells.

    Args:
        terrain: any terrain.
        x_range: (x_min, x_max) [m] to cover.
        y_range: (y_min, y_max) [m] to cover.
        resolution: grid spacing [m], in (0, 0.2]. Default 0.05.
        base: depth of the drawn box below the lowest point [m].
        grade: rise over run along +x [-], in [-1, 1]: the terrain is
            tilted, heights ``h(x, y) + grade x``. Default 0.

    Returns:
        The heightfield.

    Raises:
        terramech.errors.InputError: for a bad range, a resolution outside
            (0, 0.2] m, or a grid of more than 20 million points.
    """
    x, y = grid_axes(x_range, y_range, resolution)
    heights = sample(terrain, x, y)
    grade = check_grade(grade, "grade")
    if grade != 0.0:
        heights = heights + grade * x
    return Heightfield.from_heights(heights, (x[0], x[-1]), (y[0], y[-1]), base)


def grid_axes(
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    resolution: float = DEFAULT_RESOLUTION,
) -> tuple[np.ndarray, np.ndarray]:
    """The x and y coordinates of :func:`heightfield`'s grid [m], (ncol,), (nrow,).

    The spacing is ``resolution`` exactly; the rectangle grows (to the right
    and up) to a whole number of cells.

    Raises:
        terramech.errors.InputError: for a bad range, a resolution outside
            (0, 0.2] m, or a grid of more than 20 million points.

    >>> x, y = grid_axes((0.0, 0.12), (0.0, 0.1), 0.05)
    >>> x.round(6).tolist(), y.round(6).tolist()
    ([0.0, 0.05, 0.1, 0.15], [0.0, 0.05, 0.1])
    """
    (x0, x1), (y0, y1) = (
        _check_range2("x_range", x_range),
        _check_range2("y_range", y_range),
    )
    res = _number(
        "resolution",
        resolution,
        0.0,
        MAX_RESOLUTION,
        low_open=True,
        unit="m",
        fix="Give the heightfield grid spacing in metres (default 0.05).",
    )
    ncol = math.ceil((x1 - x0) / res - 1e-9) + 1
    nrow = math.ceil((y1 - y0) / res - 1e-9) + 1
    if nrow * ncol > MAX_GRID_POINTS:
        raise InputError(
            "resolution",
            f"= {res:.6g} m gives a {nrow} x {ncol} heightfield, more than "
            f"{MAX_GRID_POINTS} points. Use a coarser resolution or a shorter run.",
        )
    x_end, y_end = x0 + (ncol - 1) * res, y0 + (nrow - 1) * res
    return np.linspace(x0, x_end, ncol), np.linspace(y0, y_end, nrow)
