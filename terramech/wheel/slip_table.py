"""The section 4b wheel response tabulated against the gap and the slip.

:class:`~terramech.wheel.table.WheelTable` tabulates one wheel against the
gap at one fixed slip. A car whose wheels spin freely (a motor, a brake or
nothing on the axle: :mod:`terramech.plugin.contact`) has a different slip
on every wheel at every step, so :class:`SlipTable` tabulates the response of
one tire, soil and tire stiffness over (gap, slip) and answers each step by
tensor-product cubic interpolation: 4-point Lagrange in ``log(gap)`` times
4-point Lagrange in the slip, both on non-uniform nodes.

**The grid.** Gaps from 1e-6 m to R/2: 200 points uniform in log(gap)
(steps of 6.4 %, enough where the wheel is rigid), then each interval
halved, up to three times, where the grid's own fourth divided differences
along the gap estimate an error over 1e-6 of the scale, and next to a
change of mode (the flexible tire: steps down to 0.8 %): 310 to 420 gap
nodes on the Michigan soils. Slips over [-1, 1] (:func:`default_slips`, 119 nodes) with
a node at exactly 0: the response has a kink there (the shear
displacement's derivative in the slip differs for driven and braked
wheels, docs/model.md §16), so a stencil never straddles 0. Each side is
interpolated from its own nodes, one-sided next to 0 and at +-1, and is
denser toward 0, where the shear mobilises.

**Certification**, as in the wheel table: a cell whose 4 x 4 stencil mixes
modes or holds a point that did not converge with status OK has no
interpolant (a one-sided stencil in either direction is taken where that
avoids it), and every cell is probed at its centre (the midpoint in
``log(gap)`` and in slip) against a direct solve at rtol 1e-9. Uncertified
cells, and gaps or slips outside the grid, are answered by
:func:`~terramech.wheel.solve.solve_gap` at the exact (gap, slip) and the
caller's warm start: the numbers of that call. A switch between rigid and
flexible, a tire bottoming out or a wheel sinking is therefore never
interpolated across.

**The budget** (:data:`SLIP_CELL_RTOL`) is 1e-4 of each field's scale (the
load, the load times R, 10 R, 10 p_agp), a hundred times the wheel table's
:data:`~terramech.wheel.table.CELL_RTOL`. The reason is the braked response:
for small braking slips (about -0.13 < i < 0 on the rigid wheel) the shear
displacement changes sign inside the contact, and the 16-point rules of
docs/model.md §10 make the computed forces only once differentiable in the
slip there (their second derivative jumps each time the sign change crosses
a Gauss point; docs/model.md §16, Numerics). Cubic interpolation then
converges like the slip step squared: 1e-6 would take slip steps of about
5e-4 over that band (hundreds of nodes, several seconds of build), and a
budget that a few kinked cells exceed leaves them to the direct solve,
which costs a car step 20 times a lookup. The free-rolling and towed
wheels of a car sit in that band (the drawbar pull vanishes near i =
-0.03). With 1e-4, no cell of the rigid range is left out on the default
soil.

**Measured** against ``solve_gap`` (rtol 1e-6) on 20 000 random (gap,
slip) per soil, Michigan sandy loam at 0, 10, 15, 25 and 30 % moisture,
k1 = 250 kN/m, sound states with deflections below 0.1 m: the largest error
over every field, relative to its scale, is 3.6e-5 on the braked side where
the wheel is rigid and 9.4e-5 where it is flexible; on the driven side
3.8e-6 rigid and 1.3e-5 flexible (6.5e-6 below deflections of 0.05 m). The
direct solve meets its own load balance to 1e-6. tests/wheel/test_slip_table.py
checks 1.5e-4, 2.5e-5 and 6e-6.

**Cost** (a shared, loaded 2-core machine, numba): 0.6 to 0.9 s to build,
four to eight times a :class:`~terramech.wheel.table.WheelTable` in the same
runs (the first table of a process takes about 0.4 s more, loading the
compiled lookups); a lookup of 256 wheels 1.1 to 1.4 times the wheel
table's (30 to 50 us), against 1.4 to 2 ms for ``solve_gap``. The lookup is
numpy, or a compiled loop when :mod:`terramech.wheel.lookup` uses numba
(``TERRAMECH_NUMBA``); the numpy one is two to three times the wheel
table's numpy lookup.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError, check_range
from terramech.fields import outputs, params
from terramech.wheel import lookup as _lookup
from terramech.wheel.disk_cache import stored
from terramech.wheel.soil import Soil
from terramech.wheel.solve import DEFAULT_RTOL, check_gap, solve_gap
from terramech.wheel.state import (
    VALUE_FIELDS,
    Status,
    WheelState,
    pack_state,
    unpack_state,
)
from terramech.wheel.table import remembered
from terramech.wheel.tire import Tire

__all__ = [
    "GAP_POINTS",
    "IMPLEMENTATION",
    "SLIP_CELL_RTOL",
    "SlipTable",
    "default_slips",
    "lookup_numba",
    "lookup_numpy",
]

#: Grid points in log(gap) before refinement, from :data:`MIN_GAP` to R/2:
#: steps of about 6 %, enough where the wheel is rigid.
GAP_POINTS = 200

#: How many times a gap interval may be halved where the grid's own fourth
#: differences say the interpolation would miss :data:`REFINE_RTOL` (the
#: flexible tire, just past its onset, wants steps of about 1 %).
REFINE_LEVELS = 3

#: The estimated interpolation error (a share of each field's scale) above
#: which a gap interval is halved.
REFINE_RTOL = 1e-6

#: The braked slips [-] of finer, equal steps in :func:`default_slips`.
BRAKED_BAND = 0.15

#: Smallest tabulated gap [m]; below it the direct solve answers.
MIN_GAP = 1e-6

#: The interpolation error accepted at a cell's centre, as a share of each
#: field's scale (the module docstring says why it is a hundred times the
#: wheel table's).
SLIP_CELL_RTOL = 1e-4

_FIELDS = VALUE_FIELDS
_F = len(_FIELDS)
_TIRE = tuple(params(Tire))
_SOIL = tuple(params(Soil))
_TOLERANCES = tuple(o.tolerance for o in outputs(WheelState))
_SINKAGE, _DEFLECTION = _FIELDS.index("rigid_sinkage"), _FIELDS.index("deflection")

#: The load tolerance of the build's solves: 1000 times tighter than the
#: accuracy the grid aims at (:data:`REFINE_RTOL`), so that their own error
#: does not count against it.
_BUILD_RTOL = 1e-9

#: Tables built by :meth:`SlipTable.cached`, by parameter values.
_CACHE: dict[tuple, SlipTable] = {}


def _side(points: int, concentration: float) -> np.ndarray:
    """``points + 1`` nodes on [0, 1]: ``expm1(a u) / expm1(a)``, u uniform."""
    u = np.arange(points + 1) / points
    nodes = np.expm1(concentration * u) / np.expm1(concentration)
    nodes[0], nodes[-1] = 0.0, 1.0
    return nodes


def _banded(band: float, inside: int, outside: int) -> np.ndarray:
    """Nodes on [0, 1]: equal steps on [0, band], then growing ones to 1.

    ``inside`` equal steps on [0, band], then ``outside`` steps growing
    geometrically from the same step to 1.
    """
    h = band / inside
    lo, hi = 1.0, 2.0
    for _ in range(100):  # the ratio r with h r (r^n - 1) / (r - 1) = 1 - band
        r = 0.5 * (lo + hi)
        total = h * r * (r**outside - 1.0) / (r - 1.0)
        lo, hi = (r, hi) if total < 1.0 - band else (lo, r)
    steps = np.concatenate([np.full(inside, h), h * r ** np.arange(1, outside + 1)])
    nodes = np.concatenate([[0.0], np.cumsum(steps)])
    nodes[inside] = band
    nodes[-1] = 1.0
    return nodes


def default_slips(driven: int = 48, band: int = 40, braked: int = 30) -> np.ndarray:
    """The default slip nodes: [-1, 1], 0 a node, denser toward 0.

    Only the driven side, [0, 1], where :class:`~terramech.wheel.tire.Tire`
    refuses negative slips.

    - Driven, [0, 1]: ``driven`` steps ``expm1(a u) / expm1(a)`` for u
      uniform (a = 3): steps that grow geometrically away from 0, where the
      shear mobilises and the response curves fastest (0.0033 next to 0,
      0.066 at 1).
    - Braked, [-1, 0]: ``band`` equal steps on [-0.15, 0] (0.00375), where
      the braked response has kinks (see the module docstring) and its
      interpolation converges only like the step squared, then ``braked``
      steps growing geometrically to -1 (to 0.089).

    >>> s = default_slips()
    >>> s.size, float(s[0]), float(s[70]), float(s[-1])
    (119, -1.0, 0.0, 1.0)
    """
    driven_side = _side(driven, 3.0)
    return np.concatenate([-_banded(BRAKED_BAND, band, braked)[:0:-1], driven_side])


class _Axis(NamedTuple):
    """One grid axis: nodes, Lagrange denominators and an O(1) cell search.

    Attributes:
        nodes: (n,) increasing.
        inverse: (n, 4) for the stencil starting at each node (the last
            three rows unused), ``1 / prod_{b != a} (x_a - x_b)``.
        origin: ``nodes[0]``.
        width: the bucket width, half the smallest step: a bucket holds at
            most one node, so a value's cell is its bucket's or the next.
        buckets: per bucket, the cell of its left end.
    """

    nodes: np.ndarray
    inverse: np.ndarray
    origin: float
    width: float
    buckets: np.ndarray

    @classmethod
    def of(cls, nodes: np.ndarray) -> _Axis:
        n = nodes.size
        x = np.lib.stride_tricks.sliding_window_view(nodes, 4)  # (n - 3, 4)
        inverse = np.ones((n, 4))
        for a in range(4):
            den = np.ones(n - 3)
            for b in range(4):
                if b != a:
                    den *= x[:, a] - x[:, b]
            inverse[: n - 3, a] = 1.0 / den
        width = 0.5 * float(np.min(np.diff(nodes)))
        count = int(np.ceil((nodes[-1] - nodes[0]) / width)) + 2
        left = nodes[0] + width * np.arange(count)
        buckets = np.clip(np.searchsorted(nodes, left, side="right") - 1, 0, n - 2)
        buckets = buckets.astype(np.int64)
        for array in (nodes, inverse, buckets):
            array.setflags(write=False)
        return cls(nodes, inverse, float(nodes[0]), width, buckets)

    def cell(self, x: np.ndarray) -> np.ndarray:
        """The cell k with ``nodes[k] <= x < nodes[k + 1]`` of x inside the axis."""
        n = self.nodes.size
        b = ((x - self.origin) / self.width).astype(np.int64)
        k = self.buckets[np.clip(b, 0, self.buckets.size - 1)]
        return k + ((k < n - 2) & (x >= self.nodes[np.minimum(k + 1, n - 1)]))

    def weights(self, first: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(4, m) the Lagrange weights of nodes first..first + 3 at x."""
        d = x - self.nodes[first + np.arange(4)[:, None]]  # (4, m)
        w = np.empty_like(d)
        w[0] = d[1] * d[2] * d[3]
        w[1] = d[0] * d[2] * d[3]
        w[2] = d[0] * d[1] * d[3]
        w[3] = d[0] * d[1] * d[2]
        return w * self.inverse[first].T


def _scales(values: np.ndarray, radius: float, ground_pressure: float) -> np.ndarray:
    """Per field (the last axis), the magnitude the budget is relative to."""
    load = np.maximum(values[..., 0], 1.0)
    by_kind = {
        "force": load,
        "torque": load * radius,
        "length": np.full_like(load, 10 * radius),
        "pressure": np.full_like(load, 10 * ground_pressure),
    }
    return np.stack([by_kind[kind] for kind in _TOLERANCES], axis=-1)


def _scalar(name: str, value) -> float:
    array = np.asarray(value, dtype=float)
    if array.size != 1:
        raise InputError(
            name,
            f"must be a single value for a SlipTable; got shape {array.shape}. "
            "Build one table per tire, soil and tire stiffness (WheelTable "
            "takes sets of parameters, at a fixed slip).",
        )
    return float(array.reshape(()))


def _packed_warm(rigid_sinkage, deflection) -> WheelState:
    """A warm start carrying only the sinkage and the deflection."""
    zero = np.zeros_like(rigid_sinkage)
    fields_ = {f: zero for f in _FIELDS}
    fields_["rigid_sinkage"] = rigid_sinkage
    fields_["deflection"] = np.maximum(deflection, 0.0)
    return WheelState(mode=zero, status=zero, converged=zero, **fields_)


@dataclass(frozen=True, eq=False)
class SlipTable:
    """Wheel states against the gap and the slip for one tire, soil and k1.

    Build it with :meth:`build` (or :meth:`cached`); call :meth:`solve` like
    :func:`~terramech.wheel.solve.solve_gap`, with the slip as an array.

    Attributes:
        tire: the tire (scalar fields; its ``slip`` is not used).
        soil: the soil (scalar fields).
        tire_stiffness: k1 [N/m].
        rtol: the load tolerance of the direct solves.
        cell_rtol: the certification budget (:data:`SLIP_CELL_RTOL`).
        log_gaps: (G,) the gap nodes, log(gap [m]), increasing.
        slips: (S,) the slip nodes, increasing, 0 among them when they span
            both signs.
        values: (G, S, F) the fields at the grid points, in the order of
            :data:`~terramech.wheel.state.VALUE_FIELDS`.
        mode: (G, S) the mode at the grid points.
        ok: (G, S) whether each grid point converged with status OK.
        good: (G - 1, S - 1) whether cell (g, s) is certified.
        gap_first: (G - 1, S - 1) the first gap node of each cell's stencil.
        slip_first: (G - 1, S - 1) the first slip node of each cell's
            stencil (on the cell's side of 0).
    """

    tire: Tire
    soil: Soil
    tire_stiffness: float
    rtol: float
    cell_rtol: float
    log_gaps: np.ndarray
    slips: np.ndarray
    values: np.ndarray
    mode: np.ndarray
    ok: np.ndarray
    good: np.ndarray
    gap_first: np.ndarray
    slip_first: np.ndarray
    #: (G S, F) the values point-major (a view): what the lookups read.
    points: np.ndarray = field(init=False, repr=False)
    #: (n_cells, 5) int64 per cell (g (S - 1) + s): first stencil row, first
    #: gap node, first slip node, mode, certified.
    cells: np.ndarray = field(init=False, repr=False)
    gap_axis: _Axis = field(init=False, repr=False)
    slip_axis: _Axis = field(init=False, repr=False)
    #: The lookup's arguments after the gaps and slips: both axes' arrays,
    #: ``points`` and ``cells``.
    kernel: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        G, S = self.mode.shape
        cells = np.stack(
            [
                self.gap_first * S + self.slip_first,
                self.gap_first,
                self.slip_first,
                self.mode[:-1, :-1],
                self.good,
            ]
        ).astype(np.int64)
        cells = np.ascontiguousarray(cells.reshape(5, -1).T)
        cells.setflags(write=False)
        object.__setattr__(self, "points", self.values.reshape(G * S, _F))
        gap_axis, slip_axis = _Axis.of(self.log_gaps), _Axis.of(self.slips)
        object.__setattr__(self, "gap_axis", gap_axis)
        object.__setattr__(self, "slip_axis", slip_axis)
        object.__setattr__(self, "cells", cells)
        kernel = (*gap_axis, *slip_axis, self.points, cells)
        object.__setattr__(self, "kernel", kernel)

    # ------------------------------------------------------------------
    # Building

    @classmethod
    def build(
        cls,
        tire: Tire,
        soil: Soil,
        tire_stiffness: ArrayLike,
        *,
        rtol: float = DEFAULT_RTOL,
        slips: ArrayLike | None = None,
        gap_points: int = GAP_POINTS,
        refine: int = REFINE_LEVELS,
        max_gap: float | None = None,
        cell_rtol: float = SLIP_CELL_RTOL,
        refine_rtol: float = REFINE_RTOL,
    ) -> SlipTable:
        """Tabulate the wheel response over (gap, slip).

        1. Solve :func:`~terramech.wheel.solve.solve_gap` on ``gap_points``
           gaps uniform in log(gap) times the slip nodes, at rtol
           ``min(rtol, 1e-9)``.
        2. Halve, up to ``refine`` times, each gap interval where the
           grid's fourth divided differences (along the gap, at any slip)
           estimate an interpolation error over ``refine_rtol``, or that is
           next to a change of mode.
        3. Give each cell a 4 x 4 stencil of one mode and sound points, the
           slip stencil on the cell's side of 0, and certify it at its
           centre against a direct solve (to ``cell_rtol``).

        Args:
            tire: the tire; scalar fields (its slip is ignored).
            soil: the soil; scalar fields.
            tire_stiffness: k1 [N/m], a number.
            rtol: load tolerance of the direct solves.
            slips: the slip nodes, increasing in [-1, 1], with 0 among them
                if they span both signs and at least 4 on each side; default
                :func:`default_slips`. Slips outside them are solved
                directly.
            gap_points: grid points in log(gap) before refinement (>= 8).
            refine: how many times an interval may be halved (>= 0).
            max_gap: largest tabulated gap [m]; default R/2.
            cell_rtol: the certification budget.
            refine_rtol: the estimated error above which a gap interval is
                halved.

        Returns:
            The table.

        Raises:
            terramech.errors.InputError: for parameters that are not
                scalars, or bad slip nodes.

        >>> t = SlipTable.build(Tire(), Soil.michigan_sandy_loam(15.0), 250e3)
        >>> s = t.solve([0.03, 0.03], [0.2, -0.1])
        >>> bool(s.drawbar_pull[0] > 0 > s.drawbar_pull[1])
        True
        """
        k1 = _scalar("tire_stiffness", tire_stiffness)
        check_range(
            "tire_stiffness", k1, 0.0, low_open=True, unit="N/m",
            fix="Give the radial tire stiffness k1 in N/m.",
        )  # fmt: skip
        tire = Tire(**{n: _scalar(f"tire.{n}", getattr(tire, n)) for n in _TIRE})
        soil = Soil(
            name=soil.name,
            **{n: _scalar(f"soil.{n}", getattr(soil, n)) for n in _SOIL},
        )
        nodes = _check_slips(default_slips() if slips is None else slips)
        if int(gap_points) < 8:
            raise InputError(
                "gap_points",
                f"must be >= 8; got {gap_points}. The default is {GAP_POINTS}.",
            )
        cell_rtol = float(check_range("cell_rtol", cell_rtol, 0.0, 0.1, low_open=True))
        top = 0.5 * tire.radius if max_gap is None else float(max_gap)
        check_range(
            "max_gap", top, MIN_GAP * 10, low_open=True, unit="m",
            fix="Give the largest gap to tabulate in metres.",
        )  # fmt: skip
        tight = min(float(rtol), _BUILD_RTOL)
        x = np.linspace(np.log(MIN_GAP), np.log(top), int(gap_points))
        grid = _Grid(tire, soil, k1, nodes, tight)
        values, mode, ok = grid.rows(x)
        for _ in range(int(refine)):
            split = _gap_errors(x, values, mode, ok, tire) > refine_rtol
            if not split.any():
                break
            k = np.flatnonzero(split)
            new_x = 0.5 * (x[k] + x[k + 1])
            new = grid.rows(new_x, warm=0.5 * (values[k] + values[k + 1]))
            order = np.argsort(np.concatenate([x, new_x]), kind="stable")
            x = np.concatenate([x, new_x])[order]
            values, mode, ok = (
                np.concatenate([a, b])[order]
                for a, b in zip((values, mode, ok), new, strict=True)
            )
        values = np.ascontiguousarray(values)
        gap_first, slip_first, good = _stencils(mode, ok, nodes)
        # Read-only before the table sees them (the compiled lookup is
        # specialised for read-only arrays, once).
        for array in (x, nodes, values, mode, ok, gap_first, slip_first):
            array.setflags(write=False)
        table = cls(
            tire=tire, soil=soil, tire_stiffness=k1, rtol=float(rtol),
            cell_rtol=cell_rtol, log_gaps=x, slips=nodes, values=values,
            mode=mode, ok=ok, good=good, gap_first=gap_first,
            slip_first=slip_first,
        )  # fmt: skip
        good = _certified(table, tight)
        good.setflags(write=False)
        return dataclasses.replace(table, good=good)

    @classmethod
    def cached(
        cls,
        tire: Tire,
        soil: Soil,
        tire_stiffness: ArrayLike,
        rtol: float = DEFAULT_RTOL,
        slips: ArrayLike | None = None,
        **options,
    ) -> SlipTable:
        """:meth:`build`, remembered by parameter values (the last 8 tables).

        Also kept on disk for the next process (:mod:`terramech.wheel.disk_cache`).
        The tire's slip is not part of the key: it is not used. ``options``
        are :meth:`build`'s other keywords.
        """
        key = (
            tuple(_scalar(f"tire.{n}", getattr(tire, n)) for n in _TIRE if n != "slip"),
            tuple(_scalar(f"soil.{n}", getattr(soil, n)) for n in _SOIL),
            soil.name,
            _scalar("tire_stiffness", tire_stiffness),
            float(rtol),
            None if slips is None else np.asarray(slips, float).tobytes(),
            tuple(sorted(options.items())),
        )

        def build():
            return cls.build(tire, soil, tire_stiffness, rtol=rtol, slips=slips,
                             **options)  # fmt: skip

        return remembered(_CACHE, key, lambda: stored("slip", key, build, cls))

    # ------------------------------------------------------------------
    # Looking up

    @property
    def max_gap(self) -> float:
        """The largest tabulated gap [m]."""
        return float(np.exp(self.log_gaps[-1]))

    def solve(
        self, gap: ArrayLike, slip: ArrayLike, warm_start: WheelState | None = None
    ) -> WheelState:
        """The wheel states at gaps [m] and signed slips [-], by table.

        What :func:`~terramech.wheel.solve.solve_gap` gives for the table's
        tire at ``slip``, to the table's accuracy. Where the table does not
        answer (outside the grid, uncertified cells) it is that solve at the
        exact gap and slip, started from ``warm_start``: the same numbers.

        Args:
            gap: gaps [m], any shape.
            slip: signed slips in [-1, 1], broadcasting with ``gap``.
            warm_start: the previous state (of the broadcast shape), for the
                direct solves.

        Returns:
            The wheel states, fields of the broadcast shape.

        Raises:
            terramech.errors.InputError: for a gap that is not finite, a slip
                outside [-1, 1], or shapes that do not broadcast.
        """
        return unpack_state(*self.solve_packed(gap, slip, warm_start))

    def solve_packed(
        self, gap: ArrayLike, slip: ArrayLike, warm_start: WheelState | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`solve`, packed: ``(values, codes, converged)``.

        The layout of :func:`~terramech.wheel.state.pack_state`.
        """
        gap, slip = _broadcast(gap, slip)
        values, codes, flags, n_left, n_bad = self.lookup(gap, slip)
        if n_bad:
            check_gap(gap)
            _check_slip(slip)
        if n_left:
            self.complete(gap, slip, values, codes, flags, warm_start)
        return values, codes, flags[1]

    def lookup(self, gap: np.ndarray, slip: np.ndarray) -> tuple:
        """What the table answers, packed (as ``WheelTable.lookup``).

        Args:
            gap: (*shape) gaps [m].
            slip: (*shape) slips, of the same shape.

        Returns:
            ``(values, codes, flags, n_left, n_bad)``: (F, *shape) values
            in the order of :data:`~terramech.wheel.state.VALUE_FIELDS`,
            (2, *shape) int8 mode and status, (2, *shape) bool whether the
            table answered and whether converged, how many are left to
            :meth:`complete`, and how many gaps are not finite or slips not
            in [-1, 1] (then nothing else is meaningful). The compiled
            lookup writes the values point-major: ``values`` is then a
            transposed view, not C-contiguous.
        """
        shape = np.shape(gap)
        g = np.ascontiguousarray(gap, dtype=float).reshape(-1)
        s = np.ascontiguousarray(slip, dtype=float).reshape(-1)
        if not (g.flags.writeable and s.flags.writeable):  # one compiled type
            g, s = g.copy(), s.copy()
        out, codes, flags, n_left, n_bad = _LOOKUP(g, s, *self.kernel)
        return (
            out.reshape(_F, *shape),
            codes.reshape(2, *shape),
            flags.reshape(2, *shape),
            n_left,
            n_bad,
        )

    def complete(self, gap, slip, values, codes, flags, warm_start=None) -> None:
        """Solve directly, in place, what :meth:`lookup` left.

        Each is :func:`~terramech.wheel.solve.solve_gap` at its own gap and
        slip at the table's rtol, started from ``warm_start`` (a state of
        the gaps' shape, or None): the numbers of that call.
        """
        shape = np.shape(gap)
        left = np.nonzero(~flags[0])  # index arrays into ``shape``: in place
        warm = None
        if warm_start is not None:
            try:
                warm = WheelState(
                    **{
                        k: np.broadcast_to(np.asarray(v), shape)[left]
                        for k, v in warm_start.as_dict().items()
                    }
                )
            except ValueError:
                warm = None  # a state of another shape: start cold
        state = solve_gap(
            np.asarray(gap)[left], self.tire.with_(slip=np.asarray(slip)[left]),
            self.soil, self.tire_stiffness, warm_start=warm, rtol=self.rtol,
        )  # fmt: skip
        state_values, state_codes, converged = pack_state(state)
        values[(slice(None), *left)] = state_values
        codes[(slice(None), *left)] = state_codes
        flags[(1, *left)] = converged


def _certified(table: SlipTable, tight: float) -> np.ndarray:
    """``table.good`` where each cell's interpolant passes at its centre.

    The probe is the midpoint in log(gap) and in slip, solved directly
    (warm-started from the interpolated sinkage and deflection) at the
    build tolerance. A cell passes if the mode matches and every field is
    within ``cell_rtol`` of its scale. The check runs the lookup that
    :meth:`SlipTable.solve` runs.
    """
    good = table.good.copy()
    cg, cs = np.nonzero(good)
    if cg.size == 0:
        return good
    gap = np.exp(0.5 * (table.log_gaps[cg] + table.log_gaps[cg + 1]))
    slip = 0.5 * (table.slips[cs] + table.slips[cs + 1])
    guess, codes, flags, _, _ = table.lookup(gap, slip)
    check = solve_gap(
        gap, table.tire.with_(slip=slip), table.soil, table.tire_stiffness,
        rtol=tight, warm_start=_packed_warm(guess[_SINKAGE], guess[_DEFLECTION]),
    )  # fmt: skip
    exact = pack_state(check)[0]
    scale = _scales(exact.T, table.tire.radius, table.tire.ground_pressure).T
    fits = np.all(np.abs(guess - exact) <= table.cell_rtol * scale, axis=0)
    good[cg, cs] = fits & (np.asarray(check.mode) == codes[0]) & flags[0]
    return good


class _Grid:
    """Rows of the grid: every slip node at given log-gaps, solved directly."""

    def __init__(self, tire, soil, k1, slips, rtol):
        self.tire, self.soil, self.k1, self.slips, self.rtol = (
            tire, soil, k1, slips, rtol,
        )  # fmt: skip

    def rows(self, x: np.ndarray, warm: np.ndarray | None = None):
        """``(values (n, S, F), mode (n, S), ok (n, S))`` at log-gaps x.

        Without ``warm`` (n, S, F) values to start from, every third slip
        node is solved first and starts the others (by linear interpolation
        in slip): fewer iterations than starting every point cold.
        """
        S = self.slips.size
        if warm is None:
            coarse = np.unique(np.r_[np.arange(0, S, 3), S - 1])
            first = self._solve(x, coarse)
            warm = np.empty((x.size, S, _F))
            for f in (_SINKAGE, _DEFLECTION):
                for k in range(x.size):
                    warm[k, :, f] = np.interp(
                        self.slips, self.slips[coarse], first[0][k, :, f]
                    )
            rest = np.setdiff1d(np.arange(S), coarse)
            second = self._solve(x, rest, warm[:, rest])
            out = (
                np.empty((x.size, S, _F)),
                np.empty((x.size, S), dtype=np.int8),
                np.empty((x.size, S), dtype=bool),
            )
            for a, b, c in zip(out, first, second, strict=True):
                a[:, coarse], a[:, rest] = b, c
            return out
        return self._solve(x, np.arange(S), warm)

    def _solve(self, x, columns, warm=None):
        start = None
        if warm is not None:
            start = _packed_warm(warm[..., _SINKAGE], warm[..., _DEFLECTION])
        state = solve_gap(
            np.exp(x)[:, None], self.tire.with_(slip=self.slips[None, columns]),
            self.soil, self.k1, rtol=self.rtol, warm_start=start,
        )  # fmt: skip
        values = np.moveaxis(pack_state(state)[0], 0, -1)
        mode = np.asarray(state.mode)
        ok = np.asarray(state.converged) & (np.asarray(state.status) == Status.OK)
        return values, mode, ok


def _gap_errors(x, values, mode, ok, tire) -> np.ndarray:
    """(G - 1,) per gap interval, the estimated error of interpolating it.

    The fourth divided difference over five sound points of one mode next
    to the interval, times the node polynomial of its stencil at the
    interval's midpoint, relative to each field's scale; the largest over
    the slips and fields. Infinite where the interval is of one mode but no
    such five points exist because of a change of mode next to it; 0 where
    there is no estimate otherwise (next to bottoming out or sinking).
    """
    G = x.size
    d = values
    for order in range(1, 5):
        d = (d[1:] - d[:-1]) / (x[order:] - x[:-order])[:, None, None]
    # d: (G - 4, S, F) over nodes j..j + 4.
    same = np.ones(d.shape[:2], dtype=bool)
    for a in range(5):
        same &= ok[a : G - 4 + a] & (mode[a : G - 4 + a] == mode[: G - 4])
    scale = _scales(values, tire.radius, tire.ground_pressure)
    k = np.arange(G - 1)
    first = np.clip(k - 1, 0, G - 4)
    mid = 0.5 * (x[:-1] + x[1:])
    w = np.ones(G - 1)
    for a in range(4):
        w *= mid - x[first + a]
    error = np.zeros((G - 1, d.shape[1]))
    known = np.zeros((G - 1, d.shape[1]), dtype=bool)
    for j in (k - 2, k - 1):  # the windows holding the stencil k - 1..k + 2
        j = np.clip(j, 0, G - 5)
        e = np.abs(d[j]) * np.abs(w)[:, None, None] / scale[k]
        error = np.maximum(error, np.where(same[j], e.max(axis=2), 0.0))
        known |= same[j]
    # An interval of one mode next to a change of mode (its neighbours all
    # sound) has no estimate, and a one-sided stencil: just past the
    # flexible onset the response curves fastest. Halve it.
    inside = ok[:-1] & ok[1:] & (mode[:-1] == mode[1:])
    for a in (-2, -1, 2, 3):
        inside &= ok[np.clip(k + a, 0, G - 1)]
    error = np.where(inside & ~known, np.inf, error)
    return error.max(axis=1)


def _broadcast(gap, slip) -> tuple[np.ndarray, np.ndarray]:
    gap, slip = np.asarray(gap, dtype=float), np.asarray(slip, dtype=float)
    if gap.shape == slip.shape:
        return gap, slip
    try:
        shape = np.broadcast_shapes(gap.shape, slip.shape)
    except ValueError:
        raise InputError(
            "slip",
            f"has shape {slip.shape}, which does not broadcast with the gaps' "
            f"{gap.shape}. Give one slip per wheel.",
        ) from None
    return np.broadcast_to(gap, shape), np.broadcast_to(slip, shape)


def _check_slip(slip: np.ndarray) -> None:
    check_range(
        "slip", slip, -1.0, 1.0,
        fix="Give the signed slip ratio as a fraction (0.2 means 20 %; < 0: braked).",
    )  # fmt: skip


def _check_slips(slips: ArrayLike) -> np.ndarray:
    """The slip nodes as a float array, checked."""
    nodes = np.array(slips, dtype=float).reshape(-1)
    check_range("slips", nodes, -1.0, 1.0, fix="Give slip nodes in [-1, 1].")
    if nodes.size < 4 or np.any(np.diff(nodes) <= 0.0):
        raise InputError(
            "slips", f"must be at least 4 increasing values; got {nodes.tolist()}."
        )
    if nodes[0] < 0.0 < nodes[-1]:
        zero = np.flatnonzero(nodes == 0.0)
        if zero.size == 0 or zero[0] < 3 or zero[0] > nodes.size - 4:
            raise InputError(
                "slips",
                "span both signs, so must hold 0 exactly with at least 4 nodes "
                "on each side (the response has a kink at 0); got "
                f"{'no 0' if zero.size == 0 else 'too few on one side'}.",
            )
    return nodes


def _stencils(mode, ok, slips) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cell, a 4 x 4 stencil of one mode and sound points, if any.

    The slip stencil stays on the cell's side of 0. Centred stencils are
    preferred in each direction; next to a change of mode, a point that did
    not converge, 0 or an end, a one-sided one is taken.

    Returns:
        gap_first, slip_first (G - 1, S - 1) int64, the first node of each
        cell's stencil, and good (G - 1, S - 1), whether it has one.
    """
    G, S = mode.shape
    cs = np.arange(S - 1)
    if slips[0] < 0.0 < slips[-1]:
        z = int(np.flatnonzero(slips == 0.0)[0])
        lo = np.where(cs < z, 0, z)
        hi = np.where(cs < z, z - 3, S - 4)
    else:
        lo, hi = np.zeros(S - 1, np.int64), np.full(S - 1, S - 4)
    # window[g, s]: points g..g + 3 (gap) x s..s + 3 (slip) sound, one mode.
    window = np.ones((G - 3, S - 3), dtype=bool)
    for a in range(4):
        for b in range(4):
            window &= ok[a : G - 3 + a, b : S - 3 + b]
            window &= mode[a : G - 3 + a, b : S - 3 + b] == mode[: G - 3, : S - 3]
    cg = np.arange(G - 1)[:, None]
    gap_first = np.broadcast_to(np.clip(cg - 1, 0, G - 4), (G - 1, S - 1)).copy()
    slip_first = np.broadcast_to(np.clip(cs - 1, lo, hi), (G - 1, S - 1)).copy()
    good = np.zeros((G - 1, S - 1), dtype=bool)
    for og in (-1, 0, -2):  # preference order: centred first
        for os_ in (-1, 0, -2):
            g0, s0 = cg + og, cs[None, :] + os_
            valid = (g0 >= 0) & (g0 <= G - 4) & (s0 >= lo) & (s0 <= hi)
            fits = valid & window[np.clip(g0, 0, G - 4), np.clip(s0, 0, S - 4)]
            new = fits & ~good
            gap_first[new] = np.broadcast_to(g0, new.shape)[new]
            slip_first[new] = np.broadcast_to(s0, new.shape)[new]
            good |= fits
    return gap_first.astype(np.int64), slip_first.astype(np.int64), good


def lookup_numpy(g, s, gx, ginv, gorigin, gwidth, gbuckets, sx, sinv, sorigin,
                  swidth, sbuckets, points, cells):  # fmt: skip
    """The table's answers for flat gaps and slips, with numpy.

    Returns ``(out, codes, flags, n_left, n_bad)`` as :meth:`SlipTable.lookup`.
    """
    m, S = g.size, sx.size
    codes = np.zeros((2, m), dtype=np.int8)
    flags = np.ones((2, m), dtype=bool)
    out = np.zeros((_F, m))
    bad = ~np.isfinite(g) | ~(np.abs(s) <= 1.0)
    if bad.any():
        flags[0] = False
        return out, codes, flags, m, int(bad.sum())
    on = g > 0.0
    x = np.log(g, where=on, out=np.full(m, -np.inf))
    inside = on & (x >= gx[0]) & (x <= gx[-1]) & (s >= sx[0]) & (s <= sx[-1])
    idx = np.flatnonzero(inside)
    gaxis = _Axis(gx, ginv, gorigin, gwidth, gbuckets)
    saxis = _Axis(sx, sinv, sorigin, swidth, sbuckets)
    xi, si = x[idx], s[idx]
    flat = gaxis.cell(xi) * (S - 1) + saxis.cell(si)
    good = cells[flat, 4].astype(bool)
    idx, xi, si, c = idx[good], xi[good], si[good], cells[flat[good]]
    wg = gaxis.weights(c[:, 1], xi)  # (4, m)
    ws = saxis.weights(c[:, 2], si)
    rows = c[:, 0][:, None] + (S * np.arange(4)[:, None] + np.arange(4)).ravel()
    w = (wg[:, None, :] * ws[None, :, :]).reshape(16, -1)  # (16, m)
    stencil = points.take(rows.ravel(), axis=0).reshape(idx.size, 16, _F)
    out[:, idx] = np.matmul(w.T[:, None, :], stencil)[:, 0, :].T
    codes[0, idx] = c[:, 3]
    flags[0] = ~on
    flags[0, idx] = True
    return out, codes, flags, m - int(np.count_nonzero(flags[0])), 0


#: Which implementation :meth:`SlipTable.lookup` uses: ``"numba"`` (when
#: :mod:`terramech.wheel.lookup` does) or ``"numpy"``.
IMPLEMENTATION = "numpy"
_LOOKUP = lookup_numpy
#: :func:`lookup_numpy`, compiled; None without numba.
lookup_numba = None
#: The compiled lookup loop itself, ``(g, s, *kernel, out, codes, flags) ->
#: (n_left, n_bad)`` with ``out`` (m, F) point-major, for compiled callers
#: (:func:`terramech.plugin._contact_kernel.fused_step`); None without numba.
lookup_kernel = None

numba = _lookup.numba  # the optional extra's module, or None

if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")
    def _cell_one(x, nodes, origin, width, buckets):
        b = int((x - origin) / width)
        b = min(max(b, 0), buckets.size - 1)
        k = buckets[b]
        if k < nodes.size - 2 and x >= nodes[k + 1]:
            k += 1
        return k

    @numba.njit(cache=True, nogil=True)
    def _kernel(g, s, gx, ginv, gorigin, gwidth, gbuckets, sx, sinv, sorigin,
                swidth, sbuckets, points, cells, out, codes, flags):  # fmt: skip
        S = sx.size
        F = points.shape[1]
        n_left = n_bad = 0
        for i in range(g.size):
            gi, si = g[i], s[i]
            codes[1, i] = 0
            flags[1, i] = True
            if not (math.isfinite(gi) and abs(si) <= 1.0):
                flags[0, i] = False
                n_left += 1
                n_bad += 1
                continue
            if not gi > 0.0:  # off the ground
                for f in range(F):
                    out[i, f] = 0.0
                codes[0, i] = 0
                flags[0, i] = True
                continue
            x = math.log(gi)
            if not (x >= gx[0] and x <= gx[-1] and si >= sx[0] and si <= sx[-1]):
                flags[0, i] = False
                n_left += 1
                continue
            kg = _cell_one(x, gx, gorigin, gwidth, gbuckets)
            ks = _cell_one(si, sx, sorigin, swidth, sbuckets)
            cell = kg * (S - 1) + ks
            if not cells[cell, 4]:  # not certified
                flags[0, i] = False
                n_left += 1
                continue
            start, fg, fs = cells[cell, 0], cells[cell, 1], cells[cell, 2]
            d0, d1 = x - gx[fg], x - gx[fg + 1]
            d2, d3 = x - gx[fg + 2], x - gx[fg + 3]
            wg0 = d1 * d2 * d3 * ginv[fg, 0]
            wg1 = d0 * d2 * d3 * ginv[fg, 1]
            wg2 = d0 * d1 * d3 * ginv[fg, 2]
            wg3 = d0 * d1 * d2 * ginv[fg, 3]
            d0, d1 = si - sx[fs], si - sx[fs + 1]
            d2, d3 = si - sx[fs + 2], si - sx[fs + 3]
            ws0 = d1 * d2 * d3 * sinv[fs, 0]
            ws1 = d0 * d2 * d3 * sinv[fs, 1]
            ws2 = d0 * d1 * d3 * sinv[fs, 2]
            ws3 = d0 * d1 * d2 * sinv[fs, 3]
            r0, r1, r2, r3 = start, start + S, start + 2 * S, start + 3 * S
            for f in range(F):
                v = wg0 * (
                    ws0 * points[r0, f] + ws1 * points[r0 + 1, f]
                    + ws2 * points[r0 + 2, f] + ws3 * points[r0 + 3, f]
                )  # fmt: skip
                v += wg1 * (
                    ws0 * points[r1, f] + ws1 * points[r1 + 1, f]
                    + ws2 * points[r1 + 2, f] + ws3 * points[r1 + 3, f]
                )  # fmt: skip
                v += wg2 * (
                    ws0 * points[r2, f] + ws1 * points[r2 + 1, f]
                    + ws2 * points[r2 + 2, f] + ws3 * points[r2 + 3, f]
                )  # fmt: skip
                v += wg3 * (
                    ws0 * points[r3, f] + ws1 * points[r3 + 1, f]
                    + ws2 * points[r3 + 2, f] + ws3 * points[r3 + 3, f]
                )  # fmt: skip
                out[i, f] = v
            codes[0, i] = cells[cell, 3]
            flags[0, i] = True
        return n_left, n_bad

    lookup_kernel = _kernel

    def lookup_numba(g, s, *arrays):
        """:func:`lookup_numpy`, compiled: the fields come back point-major."""
        m = g.size
        out = np.empty((m, _F))  # point-major: each wheel's fields contiguous
        codes = np.empty((2, m), dtype=np.int8)
        flags = np.empty((2, m), dtype=bool)
        n_left, n_bad = _kernel(g, s, *arrays, out, codes, flags)
        return out.T, codes, flags, n_left, n_bad

    if _lookup.IMPLEMENTATION == "numba":
        IMPLEMENTATION = "numba"
        _LOOKUP = lookup_numba
