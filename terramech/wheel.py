"""One wheel on deformable soil: the rigid/flexible choice and the load solves.

Two entry points, both pure and vectorised over arrays of any shape:

- :func:`solve_load`: the paper's single-wheel calculation. Given the wheel
  load W, choose the model by the critical pressure (eq. 16), iterate the
  sinkage (rigid) or the deflection (flexible) until the normal load N of
  eq. 20 matches W (the paper's wheel load check), and return every force.
- :func:`solve_gap`: MODEL.md section 4b, what the car calls every step.
  Given the overlap ``gap = h - (Z - R)`` of the undeformed tire with the
  undisturbed ground, solve the tire spring ``W = k1 (gap - z)`` and the soil
  together.

Both return a :class:`WheelState`. Pass the previous step's state as
``warm_start`` to start the root finds where they ended.

Edge cases (MODEL.md §6): a non-positive gap or a zero load is airborne
(every force zero); just past the switch, where even a vanishing deflection
carries more than W, the tire does not deform and the rigid result is kept
(mode rigid); a tire that no deflection below R - z0 can make carry W is
``Status.BOTTOMED_OUT``; a rigid wheel that would sink past its radius (or,
given a gap, past it) is ``Status.SUNK``. Neither is silent: ``converged`` is
False there.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from terramech._quadrature import QUADRATURE_POINTS
from terramech._roots import solve_increasing
from terramech._validation import check_range
from terramech.bekker import WheelSoil, broadcast_shape, flatten
from terramech.flexible_tire import FlexibleTire, flexible_forces
from terramech.rigid_wheel import RigidWheel, rigid_forces
from terramech.soil import Soil
from terramech.tire import Tire

__all__ = [
    "DEFAULT_RTOL",
    "VALUE_FIELDS",
    "WHEEL_MODELS",
    "Mode",
    "Status",
    "WheelState",
    "pack_state",
    "solve_gap",
    "solve_load",
    "unpack_state",
]

#: Default relative tolerance of the load balance |N - W| <= rtol W. The
#: paper's wheel load check is 1e-3; the default is tighter so that the force
#: a car feels is smooth in its state.
DEFAULT_RTOL = 1e-6

#: The wheel models by name; both have ``forces(x, tire, soil)``.
WHEEL_MODELS = {"rigid": RigidWheel, "flexible": FlexibleTire}


class Mode(enum.IntEnum):
    """Which model carries the wheel (stored as int8; CF flag values)."""

    AIRBORNE = 0
    RIGID = 1
    FLEXIBLE = 2


class Status(enum.IntEnum):
    """Why a root find ended (stored as int8)."""

    OK = 0
    BOTTOMED_OUT = 1
    SUNK = 2
    NOT_CONVERGED = 3


@dataclass(frozen=True, eq=False)
class WheelState:
    """Everything one evaluation gives, each an array of the input's shape.

    Attributes:
        mode: :class:`Mode` as int8.
        status: :class:`Status` as int8.
        converged: whether |N - W| <= rtol W was reached (True when airborne).
        load: wheel load W [N] (given, or ``k1 (gap - sinkage)``).
        normal_load: N [N] from eq. 20 over the contact.
        sinkage: sinkage z0 [m].
        deflection: tire deflection delta [m] (0 unless flexible).
        critical_pressure: p_cr [Pa] at the load W (eq. 16).
        tractive_force: F [N] (eq. 21).
        drawbar_pull: Fd [N] (eq. 23).
        torque: T [N m] (eq. 24).
        resistance: compaction resistance Rc [N] (eq. 22 rigid, eq. 31
            flexible).
        rigid_sinkage: the rigid-wheel sinkage [m] of section 4b step 2 (0
            where not computed); kept to warm-start the next step.
    """

    mode: np.ndarray
    status: np.ndarray
    converged: np.ndarray
    load: np.ndarray
    normal_load: np.ndarray
    sinkage: np.ndarray
    deflection: np.ndarray
    critical_pressure: np.ndarray
    tractive_force: np.ndarray
    drawbar_pull: np.ndarray
    torque: np.ndarray
    resistance: np.ndarray
    rigid_sinkage: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        """The shape of every field."""
        return self.load.shape

    def as_dict(self) -> dict[str, np.ndarray]:
        """The fields by name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __getitem__(self, index) -> WheelState:
        """The state of some wheels (numpy indexing on every field)."""
        return WheelState(**{k: v[index] for k, v in self.as_dict().items()})


#: The float fields of :class:`WheelState`, in the order of a packed state.
VALUE_FIELDS = (
    "load",
    "normal_load",
    "sinkage",
    "deflection",
    "critical_pressure",
    "tractive_force",
    "drawbar_pull",
    "torque",
    "resistance",
    "rigid_sinkage",
)


def pack_state(state: WheelState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A state as three arrays: the step loops' and the wheel table's layout.

    Returns:
        ``(values, codes, converged)``: (10, *shape) floats in the order of
        :data:`VALUE_FIELDS`, (2, *shape) int8 mode and status, and
        (*shape) bool.
    """
    values = np.stack([np.asarray(getattr(state, f), float) for f in VALUE_FIELDS])
    codes = np.stack([state.mode, state.status]).astype(np.int8)
    return values, codes, np.asarray(state.converged, dtype=bool)


def unpack_state(values, codes, converged) -> WheelState:
    """The :class:`WheelState` of packed arrays (its fields are views of them).

    Equal to ``WheelState(**fields)`` at a fraction of the cost of a frozen
    dataclass's ``__init__`` (there is nothing to check).
    """
    state = object.__new__(WheelState)
    state.__dict__.update(zip(VALUE_FIELDS, values, strict=True))
    state.__dict__.update(mode=codes[0], status=codes[1], converged=converged)
    return state


# --------------------------------------------------------------------------
# Closed forms on flat arrays.


def _critical_pressure(W, ws: WheelSoil):
    e = 2.0 * ws.n + 1.0
    base = 3.0 * np.maximum(W, 0.0) / ((3.0 - ws.n) * ws.b * np.sqrt(2.0 * ws.R))
    return ws.k ** (1.0 / e) * base ** (2.0 * ws.n / e)


def _rigid_guess(W, ws: WheelSoil):
    base = 3.0 * np.maximum(W, 0.0) / (ws.b * (3.0 - ws.n) * ws.k * np.sqrt(2.0 * ws.R))
    return base ** (2.0 / (2.0 * ws.n + 1.0))


def _resistance_rigid(W, ws: WheelSoil):
    e = 2.0 * ws.n + 1.0
    base = 3.0 * np.maximum(W, 0.0) / ((3.0 - ws.n) * np.sqrt(2.0 * ws.R))
    return base ** ((2.0 * ws.n + 2.0) / e) / ((ws.n + 1.0) * ws.kbk ** (1.0 / e))


def _flexible_sinkage(ws: WheelSoil):
    return (ws.p_agp / ws.k) ** (1.0 / ws.n)


def _resistance_flexible(ws: WheelSoil):
    return (
        ws.b / (ws.n + 1.0) * ws.k ** (-1.0 / ws.n) * ws.p_agp ** ((ws.n + 1.0) / ws.n)
    )


# --------------------------------------------------------------------------
# The two solves on flat arrays.


class _Out:
    """Flat output arrays being filled in."""

    def __init__(self, m: int):
        self.mode = np.zeros(m, dtype=np.int8)
        self.status = np.zeros(m, dtype=np.int8)
        self.converged = np.ones(m, dtype=bool)
        self.load = np.zeros(m)
        self.forces = np.zeros((4, m))
        self.sinkage = np.zeros(m)
        self.deflection = np.zeros(m)
        self.critical_pressure = np.zeros(m)
        self.resistance = np.zeros(m)
        self.rigid_sinkage = np.zeros(m)

    def state(self, shape) -> WheelState:
        def r(a):
            return a.reshape(shape)

        return WheelState(
            mode=r(self.mode),
            status=r(self.status),
            converged=r(self.converged),
            load=r(self.load),
            normal_load=r(self.forces[0]),
            sinkage=r(self.sinkage),
            deflection=r(self.deflection),
            critical_pressure=r(self.critical_pressure),
            tractive_force=r(self.forces[1]),
            drawbar_pull=r(self.forces[2]),
            torque=r(self.forces[3]),
            resistance=r(self.resistance),
            rigid_sinkage=r(self.rigid_sinkage),
        )


def _warm(warm_start: WheelState | None, name: str, shape) -> np.ndarray | None:
    if warm_start is None:
        return None
    value = np.asarray(getattr(warm_start, name), dtype=float)
    try:
        return np.broadcast_to(value, shape).ravel()
    except ValueError:
        raise ValueError(
            f"warm_start has shape {value.shape}, which does not broadcast to the "
            f"input shape {tuple(shape)}. Pass the state of the previous call."
        ) from None


def _solve_rigid_load(out, idx, W, ws, x0, rtol, points):
    """Rigid wheel given the load: N(z) = W on 0 < z <= R."""
    sub = ws.take(idx)
    Wi = W[idx]

    def evaluate(z, a):
        return rigid_forces(z, sub.take(a), points)

    def residual(z, v, a):
        return v[0] - Wi[a], Wi[a]

    def slope(z, v, a):
        # N grows like z^((2n + 1) / 2) (eq. 17 inverted).
        return (
            (2.0 * sub.n[a] + 1.0)
            / (2.0 * np.maximum(z, 1e-15))
            * np.maximum(v[0], 1e-12 * Wi[a])
        )

    root = solve_increasing(
        evaluate,
        residual,
        slope,
        lo=np.zeros(idx.size),
        hi=sub.R.copy(),
        x0=x0,
        rtol=rtol,
        hi_known=np.zeros(idx.size, dtype=bool),
        n_values=4,
    )
    out.mode[idx] = Mode.RIGID
    out.load[idx] = Wi
    out.sinkage[idx] = root.x
    out.rigid_sinkage[idx] = root.x
    out.forces[:, idx] = root.values
    out.converged[idx] = root.converged
    out.status[idx] = np.where(
        root.beyond,
        Status.SUNK,
        np.where(root.converged, Status.OK, Status.NOT_CONVERGED),
    )
    out.resistance[idx] = _resistance_rigid(Wi, sub)
    out.deflection[idx] = 0.0


def _solve_flexible(out, idx, W, N0, z0, ws, x0, rtol, points):
    """Flexible tire given its load W > N0 = N_flex(0): N_flex(delta) = W.

    The root is found in ``s = sqrt(delta)``: the flat grows like
    ``sqrt(delta)``, so ``N - N0`` is nearly linear in s and the secant steps
    converge quickly even just past the onset, where in delta they crawl.
    """
    sub = ws.take(idx)
    Wi, N0i, z0i = W[idx], N0[idx], z0[idx]

    def evaluate(s, a):
        return flexible_forces(s * s, z0i[a], sub.take(a), points)

    def residual(s, v, a):
        return v[0] - Wi[a], Wi[a]

    def slope(s, v, a):
        return np.maximum(v[0] - N0i[a], 1e-9 * Wi[a]) / np.maximum(s, 1e-12)

    # Each wheel starts from its own warm deflection where it has one (> 0),
    # else from the flat patch that would carry W - N0 at p_agp.
    half_flat = (Wi - N0i) / (2.0 * sub.p_agp * sub.b)
    guess = half_flat**2 / (2.0 * sub.R)
    x0 = guess if x0 is None else np.where(x0 > 0.0, x0, guess)
    root = solve_increasing(
        evaluate,
        residual,
        slope,
        lo=np.zeros(idx.size),
        hi=np.sqrt(sub.R - z0i),
        x0=np.sqrt(x0),
        rtol=rtol,
        hi_known=np.zeros(idx.size, dtype=bool),
        n_values=4,
    )
    root = root._replace(x=root.x * root.x)
    out.mode[idx] = Mode.FLEXIBLE
    out.load[idx] = Wi
    out.sinkage[idx] = z0i
    out.deflection[idx] = root.x
    out.forces[:, idx] = root.values
    out.converged[idx] = root.converged
    out.status[idx] = np.where(
        root.beyond,
        Status.BOTTOMED_OUT,
        np.where(root.converged, Status.OK, Status.NOT_CONVERGED),
    )
    out.resistance[idx] = _resistance_flexible(sub)


def _check_rtol(rtol: float) -> float:
    check_range(
        "rtol",
        rtol,
        0.0,
        0.1,
        low_open=True,
        fix="The paper's wheel load check is 1e-3.",
    )
    return float(rtol)


def solve_load(
    load: ArrayLike,
    tire: Tire,
    soil: Soil,
    *,
    warm_start: WheelState | None = None,
    rtol: float = DEFAULT_RTOL,
    quadrature_points: int = QUADRATURE_POINTS,
) -> WheelState:
    """The single-wheel calculation for a given load (MODEL.md §4-6).

    Per wheel: airborne if W = 0; else rigid if p_cr(W) < p_agp (eq. 16), with
    the sinkage iterated from eq. 17 until |N - W| <= rtol W; else flexible,
    with the sinkage of eq. 25 and the deflection iterated until
    |N - W| <= rtol W. A flexible tire whose undeflected shape already
    carries more than W does not deform: it is solved as rigid.

    Args:
        load: wheel load W [N], >= 0, any shape.
        tire: the tire; fields broadcast against ``load``.
        soil: the soil; fields broadcast against ``load``.
        warm_start: a previous state of the same shape whose sinkage and
            deflection start the root finds.
        rtol: relative load tolerance (default 1e-6; the paper uses 1e-3).
        quadrature_points: Gauss-Legendre points per contact section.

    Returns:
        The wheel state, fields of the broadcast shape.

    Raises:
        ValueError: for a negative or non-finite load, or shapes that do not
            broadcast.

    >>> s = solve_load(8000.0, Tire(), Soil.michigan_sandy_loam(15.0))
    >>> Mode(int(s.mode)).name, bool(abs(s.normal_load - 8000.0) <= 8.0)
    ('FLEXIBLE', True)
    """
    W = check_range(
        "load", load, 0.0, unit="N", fix="Give the wheel load in newtons (>= 0)."
    )
    rtol = _check_rtol(rtol)
    shape = broadcast_shape(W, tire, soil)
    ws = flatten(shape, tire, soil)
    W = np.broadcast_to(W, shape).ravel()
    m = W.size
    out = _Out(m)
    on = W > 0.0
    out.critical_pressure = np.where(on, _critical_pressure(W, ws), 0.0)
    wants_flex = on & (out.critical_pressure >= ws.p_agp)

    z0f = np.where(wants_flex, _flexible_sinkage(ws), 0.0)
    flex = np.flatnonzero(wants_flex & (z0f < ws.R))
    N0 = np.zeros(m)
    if flex.size:
        N0[flex] = rigid_forces(z0f[flex], ws.take(flex), quadrature_points)[0]
    deforms = np.zeros(m, dtype=bool)
    deforms[flex] = N0[flex] < W[flex]

    rigid = np.flatnonzero(on & ~deforms)
    if rigid.size:
        guess = _rigid_guess(W[rigid], ws.take(rigid))
        warm = _warm(warm_start, "rigid_sinkage", shape)
        if warm is not None:
            guess = np.where(warm[rigid] > 0.0, warm[rigid], guess)
        _solve_rigid_load(out, rigid, W, ws, guess, rtol, quadrature_points)
    flex = np.flatnonzero(deforms)
    if flex.size:
        warm = _warm(warm_start, "deflection", shape)
        x0 = None if warm is None else warm[flex]
        _solve_flexible(out, flex, W, N0, z0f, ws, x0, rtol, quadrature_points)
    return out.state(shape)


def solve_gap(
    gap: ArrayLike,
    tire: Tire,
    soil: Soil,
    tire_stiffness: ArrayLike,
    *,
    warm_start: WheelState | None = None,
    rtol: float = DEFAULT_RTOL,
    quadrature_points: int = QUADRATURE_POINTS,
) -> WheelState:
    """One wheel, one step: the tire spring and the soil solved together (§4b).

    1. ``gap <= 0``: airborne, everything zero.
    2. Rigid: the sinkage z with ``N_rigid(z) = k1 (gap - z)``, 0 < z < gap.
    3. If ``p_cr(k1 (gap - z)) < p_agp``: rigid, done.
    4. Else flexible: sinkage z0 from eq. 25, ``W = k1 (gap - z0)``, and the
       deflection from ``N_flex(delta) = W``; if even delta -> 0 carries more
       than W the rigid result of step 2 is kept (mode rigid).

    Args:
        gap: overlap ``h - (Z - R)`` [m] of the undeformed tire with the
            undisturbed ground, any shape.
        tire: the tire; fields broadcast against ``gap``.
        soil: the soil; fields broadcast against ``gap``.
        tire_stiffness: radial tire stiffness k1 [N/m], > 0; broadcasts.
        warm_start: the previous step's state (same shape).
        rtol: relative load tolerance (default 1e-6; the paper uses 1e-3).
        quadrature_points: Gauss-Legendre points per contact section.

    Returns:
        The wheel state; ``load`` is the tire force k1 (gap - sinkage) [N].

    >>> soil, tire = Soil.michigan_sandy_loam(15.0), Tire()
    >>> s = solve_gap([-0.01, 0.05], tire, soil, 250e3)
    >>> [Mode(int(m)).name for m in s.mode]
    ['AIRBORNE', 'RIGID']
    >>> bool(abs(s.load[1] - 250e3 * (0.05 - s.sinkage[1])) < 1e-9)
    True
    """
    g = np.asarray(gap, dtype=float)
    if np.any(~np.isfinite(g)):
        raise ValueError(
            f"gap must be finite; got {float(g[~np.isfinite(g)].flat[0])}. "
            "Check the wheel-centre and terrain heights."
        )
    k1 = check_range(
        "tire_stiffness",
        tire_stiffness,
        0.0,
        low_open=True,
        unit="N/m",
        fix="Give the radial tire stiffness k1 in N/m.",
    )
    rtol = _check_rtol(rtol)
    shape = np.broadcast_shapes(broadcast_shape(g, tire, soil), k1.shape)
    ws = flatten(shape, tire, soil)
    g = np.broadcast_to(g, shape).ravel()
    k1 = np.broadcast_to(k1, shape).ravel()
    m = g.size
    out = _Out(m)
    on = np.flatnonzero(g > 0.0)
    if on.size == 0:
        return out.state(shape)

    # Step 2: the rigid wheel and the tire spring in series.
    sub, gi, ki = ws.take(on), g[on], k1[on]
    hi = np.minimum(gi, sub.R)
    warm = _warm(warm_start, "rigid_sinkage", shape)
    if warm is None:
        x0 = _series_guess(gi, ki, sub)
    else:
        x0 = warm[on].copy()
        cold = ~((x0 > 0.0) & (x0 < hi))
        if np.any(cold):
            x0[cold] = _series_guess(gi[cold], ki[cold], sub.take(np.flatnonzero(cold)))

    def evaluate(z, a):
        return rigid_forces(z, sub.take(a), quadrature_points)

    def residual(z, v, a):
        W = ki[a] * (gi[a] - z)
        return v[0] - W, W

    def slope(z, v, a):
        return (2.0 * sub.n[a] + 1.0) / (2.0 * np.maximum(z, 1e-15)) * np.maximum(
            v[0], 0.0
        ) + ki[a]

    root = solve_increasing(
        evaluate,
        residual,
        slope,
        lo=np.zeros(on.size),
        hi=hi,
        x0=x0,
        rtol=rtol,
        hi_known=gi <= sub.R,
        n_values=4,
    )
    z_r = root.x
    W_r = ki * (gi - z_r)
    out.mode[on] = Mode.RIGID
    out.load[on] = W_r
    out.sinkage[on] = z_r
    out.rigid_sinkage[on] = z_r
    out.forces[:, on] = root.values
    out.converged[on] = root.converged
    out.status[on] = np.where(
        root.beyond,
        Status.SUNK,
        np.where(root.converged, Status.OK, Status.NOT_CONVERGED),
    )
    out.critical_pressure[on] = _critical_pressure(W_r, sub)
    out.resistance[on] = _resistance_rigid(W_r, sub)

    # Step 3-4: the flexible tire where the soil is harder than the tire.
    candidates = out.critical_pressure[on] >= sub.p_agp
    if not np.any(candidates):
        return out.state(shape)
    z0f = _flexible_sinkage(sub)
    W_f = ki * (gi - z0f)
    cand = np.flatnonzero(candidates & (z0f < z_r) & (W_f > 0.0))
    if cand.size == 0:
        return out.state(shape)
    N0 = rigid_forces(z0f[cand], sub.take(cand), quadrature_points)[0]
    deforms = N0 < W_f[cand]
    flex_local = cand[deforms]
    if flex_local.size == 0:
        return out.state(shape)
    idx = on[flex_local]
    W_full = np.zeros(m)
    N0_full = np.zeros(m)
    z0_full = np.zeros(m)
    W_full[idx] = W_f[flex_local]
    N0_full[idx] = N0[deforms]
    z0_full[idx] = z0f[flex_local]
    warm_d = _warm(warm_start, "deflection", shape)
    x0 = None if warm_d is None else warm_d[idx]
    _solve_flexible(out, idx, W_full, N0_full, z0_full, ws, x0, rtol, quadrature_points)
    out.critical_pressure[idx] = _critical_pressure(W_full[idx], ws.take(idx))
    return out.state(shape)


def _series_guess(gap, k1, ws: WheelSoil) -> np.ndarray:
    """First guess of the rigid sinkage under a tire spring, from eq. 17.

    Solves ``C z^a = k1 (gap - z)`` (the closed-form load-sinkage law,
    ``a = (2n + 1) / 2``) by a few safeguarded Newton steps: no integrals.
    """
    a = (2.0 * ws.n + 1.0) / 2.0
    C = ws.b * (3.0 - ws.n) * ws.k * np.sqrt(2.0 * ws.R) / 3.0
    z = np.minimum(_rigid_guess(k1 * gap, ws), gap)
    lo, hi = np.zeros_like(z), gap.copy()
    for _ in range(8):
        h = C * z**a - k1 * (gap - z)
        lo = np.where(h < 0.0, z, lo)
        hi = np.where(h > 0.0, z, hi)
        z_new = z - h / (a * C * z ** (a - 1.0) + k1)
        z = np.where((z_new > lo) & (z_new < hi), z_new, 0.5 * (lo + hi))
    return z
