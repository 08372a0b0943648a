"""A vectorised, bracketed root finder for increasing functions.

Each element is a separate 1-D problem r(x) = 0 with r increasing on
[lo, hi] and r(lo) < 0. Steps are Newton steps with a model slope on the
first iteration and secant slopes afterwards; a step that leaves the bracket
is replaced by bisection. Where the sign of r at ``hi`` is not known in
advance, a step past ``hi`` evaluates ``hi`` itself: if r(hi) < 0 there is no
root and the element is reported as ``beyond``. Only the elements still
iterating are evaluated.

Kept over ``scipy.optimize.elementwise.find_root`` because it warm-starts
from the previous step's root and returns the residual's side values the
force evaluation needs: 2.5-2.9x fewer evaluations and 1.8-3.5x faster on
the wheel solves (``benchmarks/bench_library_choices.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

#: Iteration cap; a well-posed wheel converges in 2 to 6 evaluations.
MAX_ITERATIONS = 60


class Root(NamedTuple):
    """Result of :func:`solve_increasing` (all (M,) but ``values`` (K, M))."""

    x: np.ndarray
    values: np.ndarray
    converged: np.ndarray
    beyond: np.ndarray
    evaluations: int


def solve_increasing(
    evaluate: Callable[[np.ndarray, np.ndarray], np.ndarray],
    residual: Callable[
        [np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]
    ],
    slope: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    x0: np.ndarray,
    *,
    rtol: float,
    hi_known: np.ndarray,
    n_values: int,
) -> Root:
    """Solve r(x) = 0 elementwise.

    Args:
        evaluate: ``evaluate(x, index) -> values (K, m)`` for the elements
            ``index`` (the expensive model evaluation).
        residual: ``residual(x, values, index) -> (r, scale)``; the element
            has converged when ``|r| <= rtol * scale``.
        slope: ``slope(x, values, index) -> dr/dx`` estimate (> 0) for the
            first Newton step.
        lo: (M,) lower bracket, r(lo) < 0.
        hi: (M,) upper bracket.
        x0: (M,) starting point (clipped into the bracket).
        rtol: relative tolerance on the residual.
        hi_known: (M,) whether r(hi) > 0 is known.
        n_values: K, the number of rows ``evaluate`` returns.

    Returns:
        The roots, the values at them, and per element whether it converged
        and whether the root lies beyond ``hi``.
    """
    m = lo.shape[0]
    lo, hi, hi_known = lo.copy(), hi.copy(), hi_known.copy()
    x = np.clip(x0, lo, hi)
    x = np.where(x > lo, x, 0.5 * (lo + hi))
    values = np.zeros((n_values, m))
    converged = np.zeros(m, dtype=bool)
    beyond = np.zeros(m, dtype=bool)
    x_prev = np.full(m, np.nan)
    r_prev = np.full(m, np.nan)
    active = np.arange(m)
    evaluations = 0
    for _ in range(MAX_ITERATIONS):
        if active.size == 0:
            break
        xa = x[active]
        va = evaluate(xa, active)
        evaluations += 1
        values[:, active] = va
        r, scale = residual(xa, va, active)
        done = np.abs(r) <= rtol * scale
        positive = r > 0.0
        at_hi = xa >= hi[active]
        no_root = at_hi & ~positive & ~done
        lo_a = np.where(positive, lo[active], xa)
        hi_a = np.where(positive, xa, hi[active])
        known_a = hi_known[active] | positive
        lo[active], hi[active], hi_known[active] = lo_a, hi_a, known_a

        xp, rp = x_prev[active], r_prev[active]
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = (r - rp) / (xa - xp)
        model = slope(xa, va, active)
        s = np.where(np.isfinite(secant) & (secant > 0.0), secant, model)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = xa - r / s
        inside = np.isfinite(step) & (step > lo_a) & (step < hi_a)
        fallback = np.where(known_a, 0.5 * (lo_a + hi_a), hi_a)
        step = np.where(inside, step, fallback)
        # A bracket narrower than rounding: nothing more to gain.
        stalled = (hi_a - lo_a) <= 4.0 * np.finfo(float).eps * np.maximum(
            np.abs(hi_a), 1e-300
        )

        converged[active[done]] = True
        beyond[active[no_root]] = True
        x_prev[active], r_prev[active] = xa, r
        keep = ~done & ~no_root & ~stalled
        x[active[keep]] = step[keep]
        active = active[keep]
    return Root(
        x=x, values=values, converged=converged, beyond=beyond, evaluations=evaluations
    )
