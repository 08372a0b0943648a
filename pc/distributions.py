"""Input distributions and their standard variables.

Each marginal names the orthogonal polynomial family of its chaos basis and
maps between physical units ``x`` and its standard variable ``xi``:

* :class:`Uniform` ``U(low, high)``: ``xi ~ U(-1, 1)``, Legendre polynomials.
* :class:`Normal` ``N(mean, std)``: ``xi ~ N(0, 1)``, probabilists' Hermite.

Every expansion is built in the standard variables; the physical units only
appear at the edge (nodes handed out, points evaluated).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import ndtr, ndtri

from pc._checks import _finite_float, _points
from pc.sampling import unit_samples


@dataclass(frozen=True)
class Uniform:
    """Uniform distribution on ``[low, high]``; its chaos basis is Legendre.

    The standard variable is ``xi = (2 x - low - high) / (high - low)``,
    uniform on ``[-1, 1]``.

    Attributes:
        low: Lower bound, finite.
        high: Upper bound, finite and > ``low``.

    Examples:
        >>> u = Uniform(0.1, 0.2)
        >>> round(float(u.to_standard(np.array(0.175))), 12)
        0.5
        >>> round(u.std, 6)
        0.028868
    """

    low: float
    high: float
    family: ClassVar[str] = "legendre"

    def __post_init__(self) -> None:
        fix = "pass finite bounds of the interval"
        low = _finite_float("Uniform", "low", self.low, fix)
        high = _finite_float("Uniform", "high", self.high, fix)
        if not low < high:
            raise ValueError(
                f"Uniform: low must be < high, got low={low}, high={high}; "
                f"pass the bounds in increasing order with high > low."
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def mean(self) -> float:
        """Mean ``(low + high) / 2``."""
        return 0.5 * (self.low + self.high)

    @property
    def std(self) -> float:
        """Standard deviation ``(high - low) / sqrt(12)``."""
        return float((self.high - self.low) / np.sqrt(12.0))

    def to_standard(self, x: np.ndarray) -> np.ndarray:
        """Map physical values to the standard variable on ``[-1, 1]``."""
        return (2.0 * np.asarray(x, dtype=float) - self.low - self.high) / (
            self.high - self.low
        )

    def from_standard(self, xi: np.ndarray) -> np.ndarray:
        """Map standard values on ``[-1, 1]`` to physical units."""
        return self.mean + 0.5 * (self.high - self.low) * np.asarray(xi, dtype=float)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF: physical value at probability ``u`` in ``[0, 1]``."""
        return self.low + (self.high - self.low) * np.asarray(u, dtype=float)

    def cdf(self, x: np.ndarray) -> np.ndarray:
        """Cumulative distribution function at physical values ``x``."""
        u = (np.asarray(x, dtype=float) - self.low) / (self.high - self.low)
        return np.clip(u, 0.0, 1.0)

    def in_support(self, x: np.ndarray) -> np.ndarray:
        """Whether each ``x`` lies in ``[low, high]`` (to 1e-12 relative slack)."""
        slack = 1e-12 * (self.high - self.low)
        x = np.asarray(x, dtype=float)
        return (x >= self.low - slack) & (x <= self.high + slack)


@dataclass(frozen=True)
class Normal:
    """Normal distribution ``N(mean, std)``; its chaos basis is probabilists' Hermite.

    The standard variable is ``xi = (x - mean) / std``, standard normal.

    Attributes:
        mean: Mean, finite.
        std: Standard deviation, finite and > 0 (not the variance).

    Examples:
        >>> n = Normal(1.5, 0.2)
        >>> float(n.from_standard(np.array(-1.0)))
        1.3
    """

    mean: float
    std: float
    family: ClassVar[str] = "hermite"

    def __post_init__(self) -> None:
        mean = _finite_float("Normal", "mean", self.mean, "pass a finite mean")
        std = _finite_float(
            "Normal", "std", self.std, "pass a finite standard deviation"
        )
        if not std > 0.0:
            raise ValueError(
                f"Normal: std must be > 0, got {std}; pass a positive standard "
                f"deviation (a fixed input is a constant, not a distribution)."
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)

    def to_standard(self, x: np.ndarray) -> np.ndarray:
        """Map physical values to the standard normal variable."""
        return (np.asarray(x, dtype=float) - self.mean) / self.std

    def from_standard(self, xi: np.ndarray) -> np.ndarray:
        """Map standard normal values to physical units."""
        return self.mean + self.std * np.asarray(xi, dtype=float)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF: physical value at probability ``u`` in ``(0, 1)``."""
        return self.from_standard(ndtri(np.asarray(u, dtype=float)))

    def cdf(self, x: np.ndarray) -> np.ndarray:
        """Cumulative distribution function at physical values ``x``."""
        return ndtr(self.to_standard(x))

    def in_support(self, x: np.ndarray) -> np.ndarray:
        """Whether each ``x`` lies in the support (every finite value does)."""
        return np.isfinite(np.asarray(x, dtype=float))


Marginal = Uniform | Normal
"""Type of one independent input."""


@dataclass(frozen=True, init=False)
class Joint:
    """Independent inputs: the product of its marginals.

    Args:
        *marginals: One :class:`Uniform` or :class:`Normal` per input, in the
            order of the columns of every points array.

    Attributes:
        marginals: The marginals, a tuple of length ``dim``.

    Examples:
        >>> joint = Joint(Normal(1.5, 0.2), Uniform(0.1, 0.2))
        >>> joint.dim, joint.families
        (2, ('hermite', 'legendre'))
        >>> joint.sample(4, seed=0, rule="sobol").shape
        (4, 2)
    """

    marginals: tuple[Marginal, ...]

    def __init__(self, *marginals: Marginal) -> None:
        if not marginals:
            raise ValueError(
                "Joint: marginals must be at least one distribution, got none; "
                "pass e.g. Joint(Uniform(0, 1), Normal(0, 1))."
            )
        for position, marginal in enumerate(marginals):
            if not isinstance(marginal, Uniform | Normal):
                raise ValueError(
                    f"Joint: marginal {position} must be a pc.Uniform or pc.Normal, "
                    f"got {marginal!r} of type {type(marginal).__name__}; pass the "
                    f"marginals themselves, not a list of them."
                )
        object.__setattr__(self, "marginals", tuple(marginals))

    def __len__(self) -> int:
        return len(self.marginals)

    @property
    def dim(self) -> int:
        """Number of inputs ``d``."""
        return len(self.marginals)

    @property
    def families(self) -> tuple[str, ...]:
        """Polynomial family of each input, ``"legendre"`` or ``"hermite"``."""
        return tuple(m.family for m in self.marginals)

    @property
    def mean(self) -> np.ndarray:
        """Means of the inputs, shape (d,)."""
        return np.array([m.mean for m in self.marginals])

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of the inputs, shape (d,)."""
        return np.array([m.std for m in self.marginals])

    def to_standard(self, points: np.ndarray) -> np.ndarray:
        """Map physical points to the standard variables.

        Args:
            points: Physical points, shape (n, d).

        Returns:
            Standard points, shape (n, d).
        """
        points = _points("Joint.to_standard", "points", points, self.dim)
        return np.column_stack(
            [m.to_standard(points[:, j]) for j, m in enumerate(self.marginals)]
        )

    def from_standard(self, xi: np.ndarray) -> np.ndarray:
        """Map standard points to physical units.

        Args:
            xi: Standard points, shape (n, d).

        Returns:
            Physical points, shape (n, d).
        """
        xi = _points("Joint.from_standard", "xi", xi, self.dim)
        return np.column_stack(
            [m.from_standard(xi[:, j]) for j, m in enumerate(self.marginals)]
        )

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Map points of the unit hypercube to physical units by inverse CDFs.

        Args:
            u: Probabilities, shape (n, d).

        Returns:
            Physical points, shape (n, d).
        """
        u = _points("Joint.ppf", "u", u, self.dim)
        return np.column_stack([m.ppf(u[:, j]) for j, m in enumerate(self.marginals)])

    def sample(
        self, n: int, seed: int | None = None, rule: str = "random"
    ) -> np.ndarray:
        """Draw ``n`` points in physical units.

        Args:
            n: Number of points, >= 1.
            seed: Seed of the generator; ``None`` draws fresh entropy.
            rule: ``"random"``, ``"lhs"`` or ``"sobol"`` (see
                :func:`pc.sampling.unit_samples`).

        Returns:
            Array of shape (n, d).
        """
        return self.ppf(unit_samples(n, self.dim, seed=seed, rule=rule))

    def in_support(self, points: np.ndarray) -> np.ndarray:
        """Whether each row of ``points`` (n, d) lies in the support, shape (n,)."""
        points = _points("Joint.in_support", "points", points, self.dim)
        inside = [m.in_support(points[:, j]) for j, m in enumerate(self.marginals)]
        return np.all(np.column_stack(inside), axis=1)
