"""One wheel on deformable soil: the rigid/flexible choice and the load solves.

Two entry points, both pure and vectorised over arrays of any shape:

- :func:`solve_load`: the paper's single-wheel calculation. Given the wheel
  load W, choose the model by the critical pressure (eq. 16), iterate the
  sinkage (rigid) or the deflection (flexible) until the normal load N of
  eq. 20 matches W (the paper's wheel load check), and return every force.
- :func:`solve_gap`: docs/model.md §4b, what a car calls every step. Given
  the overlap :func:`gap` ``h - (Z - R)`` of the undeformed tire with the
  undisturbed ground, solve the tire spring ``W = k1 (gap - z)`` and the soil
  together.

Both return a :class:`~terramech.wheel.state.WheelState`. Pass the previous
step's state as ``warm_start`` to start the root finds where they ended.

The soil chooses the rigid wheel's model: the paper's (eqs. 17-24), or
Wong-Reece's with slip sinkage where its coefficients are set
(:meth:`~terramech.wheel.soil.Soil.with_model`, docs/model.md §13). The
choice between rigid and flexible (eq. 16) and the flexible tire (eqs.
25-33) are the paper's for both.

Edge cases (docs/model.md §6): a non-positive gap or a zero load is airborne
(every force zero); just past the switch, where even a vanishing deflection
carries more than W, the tire does not deform and the rigid result is kept
(mode rigid); a tire that no deflection below R - z0 can make carry W is
``Status.BOTTOMED_OUT``; a rigid wheel that would sink past its radius (or,
given a gap, past it) is ``Status.SUNK``. Neither is silent: ``converged`` is
False there.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from terramech.errors import InputError, check_range
from terramech.wheel._quadrature import QUADRATURE_POINTS
from terramech.wheel._roots import solve_increasing
from terramech.wheel.bekker import WheelSoil, broadcast_shape, flatten
from terramech.wheel.flexible import (
    FlexibleTire,
    flexible_contact_forces,
    flexible_contact_resistance,
    flexible_contact_sinkage,
    undeflected_load,
)
from terramech.wheel.rigid import (
    RigidWheel,
    rigid_contact_forces,
    rigid_resistance,
)
from terramech.wheel.rut import bottom_pressure, rut_floor
from terramech.wheel.soil import Soil
from terramech.wheel.state import (
    VALUE_FIELDS,
    Mode,
    Status,
    WheelState,
    empty_state,
    unpack_state,
)
from terramech.wheel.tire import Tire

__all__ = [
    "DEFAULT_RTOL",
    "WHEEL_MODELS",
    "check_gap",
    "gap",
    "rigid_series_root",
    "solve_gap",
    "solve_load",
]

#: Default relative tolerance of the load balance |N - W| <= rtol W. The
#: paper's wheel load check is 1e-3; the default is tighter so that the force
#: a car feels is smooth in its state.
DEFAULT_RTOL = 1e-6

#: The wheel models by name; both have ``forces(x, tire, soil)``.
WHEEL_MODELS = {"rigid": RigidWheel, "flexible": FlexibleTire}


def gap(terrain_height: ArrayLike, wheel_height: ArrayLike, radius: ArrayLike):
    """The overlap ``h - (Z - R)`` [m] of the undeformed tire with the ground.

    Args:
        terrain_height: h, the undisturbed ground under the wheel [m].
        wheel_height: Z, the height of the wheel centre [m].
        radius: R, the undeformed tire radius [m].

    Returns:
        The gap [m], broadcast shape: > 0 in contact, <= 0 airborne
        (docs/model.md §4b).

    >>> float(gap(0.0, 0.375, 0.5))
    0.125
    """
    return terrain_height - (wheel_height - radius)


# --------------------------------------------------------------------------
# The two solves on flat arrays.

_ROW = {name: i for i, name in enumerate(VALUE_FIELDS)}
#: The rows of N, F, Fd and T (what the contact integrals return) in a
#: packed state.
_FORCES = np.array(
    [_ROW[n] for n in ("normal_load", "tractive_force", "drawbar_pull", "torque")]
)


class _Out:
    """Flat packed output arrays (see :func:`~terramech.wheel.state.pack_state`)."""

    def __init__(self, m: int):
        self.values, self.codes, self.converged = empty_state((m,))

    def set(self, name: str, idx, value) -> None:
        self.values[_ROW[name], idx] = value

    def get(self, name: str) -> np.ndarray:
        return self.values[_ROW[name]]

    def forces(self, idx, forces) -> None:
        self.values[np.ix_(_FORCES, idx)] = forces

    def result(self, idx, mode, converged, status) -> None:
        self.codes[0, idx] = mode
        self.converged[idx] = converged
        self.codes[1, idx] = status

    def state(self, shape) -> WheelState:
        F = self.values.shape[0]
        return unpack_state(
            self.values.reshape(F, *shape),
            self.codes.reshape(2, *shape),
            self.converged.reshape(shape),
        )


def check_gap(gap: np.ndarray) -> np.ndarray:
    """``gap`` [m] (a float array) if every gap is finite.

    Raises:
        terramech.errors.InputError: naming the first gap that is not.
    """
    bad = ~np.isfinite(gap)
    if np.any(bad):
        raise InputError(
            "gap",
            f"must be finite; got {float(gap[bad].flat[0])}. "
            "Check the wheel-centre and terrain heights.",
        )
    return gap


def _warm(warm_start: WheelState | None, name: str, shape) -> np.ndarray | None:
    if warm_start is None:
        return None
    value = np.asarray(getattr(warm_start, name), dtype=float)
    try:
        return np.broadcast_to(value, shape).ravel()
    except ValueError:
        raise InputError(
            "warm_start",
            f"has shape {value.shape}, which does not broadcast to the input shape "
            f"{tuple(shape)}. Pass the state of the previous call.",
        ) from None


def _rut_shape(shape: tuple[int, ...], compaction) -> tuple[int, ...]:
    """The input shape broadcast with the compaction's (None: as it is).

    Raises:
        terramech.errors.InputError: if they do not broadcast.
    """
    if compaction is None:
        return shape
    try:
        return np.broadcast_shapes(shape, np.shape(compaction))
    except ValueError:
        raise InputError(
            "compaction",
            f"has shape {np.shape(compaction)}, which does not broadcast to the "
            f"input shape {tuple(shape)}. Give one compaction depth per wheel.",
        ) from None


def _with_compaction(ws: WheelSoil, compaction, shape) -> WheelSoil:
    """The flat parameters with the ruts the wheels run in (docs/model.md §15).

    Raises:
        terramech.errors.InputError: for a compaction depth that is negative,
            not finite or does not broadcast, and for a rut under a wheel
            whose model has none (Wong-Reece's, or a tire with rebound).
    """
    if compaction is None:
        return ws
    zu = np.broadcast_to(np.asarray(compaction, dtype=float), shape).ravel()
    check_range("compaction", zu, 0.0, unit="m",
                fix="Give the rut's compaction depth (0 for virgin soil).")  # fmt: skip
    if not np.any(zu > 0.0):
        return ws
    ws = ws.with_compaction(zu)
    for bad, what in ((ws.wong_reece, "the Wong-Reece model (soil.model)"),
                      (ws.rebound > 0.0, "a tire rebound ratio > 0")):  # fmt: skip
        if np.any(bad & ws.in_rut):
            raise InputError(
                "compaction",
                f"> 0 (a rut) is modelled for the paper's wheel without rebound; got "
                f"a rut under a wheel with {what}. Run ruts with soil.model = "
                "'bekker-wong' and tire.rebound_ratio = 0, or without ruts.",
            )
    return ws


def _solve_rigid_load(out, idx, W, ws, x0, rtol, points):
    """Rigid wheel given the load: N(z) = W on 0 < z <= R."""
    sub = ws.take(idx)
    Wi = W[idx]

    def evaluate(z, a):
        return rigid_contact_forces(z, sub.take(a), points)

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
        lo=np.broadcast_to(rut_floor(sub), idx.shape).copy(),
        hi=sub.R.copy(),
        x0=x0,
        rtol=rtol,
        hi_known=np.zeros(idx.size, dtype=bool),
        n_values=4,
    )
    out.set("load", idx, Wi)
    out.set("sinkage", idx, root.x)
    out.set("rigid_sinkage", idx, root.x)
    out.forces(idx, root.values)
    out.result(idx, Mode.RIGID, root.converged, _status(root, Status.SUNK))
    out.set("resistance", idx, rigid_resistance(Wi, root.values, sub))
    out.set("deflection", idx, 0.0)


def _solve_flexible(out, idx, W, N0, z0, ws, x0, rtol, points):
    """Flexible tire given its load W > N0 = N_flex(0): N_flex(delta) = W.

    The root is found in ``s = sqrt(delta)``: the flat grows like
    ``sqrt(delta)``, so ``N - N0`` is nearly linear in s and the secant steps
    converge quickly even just past the onset, where in delta they crawl.
    """
    sub = ws.take(idx)
    Wi, N0i, z0i = W[idx], N0[idx], z0[idx]

    def evaluate(s, a):
        return flexible_contact_forces(s * s, z0i[a], sub.take(a), points)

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
    out.set("load", idx, Wi)
    out.set("sinkage", idx, z0i)
    out.set("deflection", idx, root.x)
    out.forces(idx, root.values)
    out.result(idx, Mode.FLEXIBLE, root.converged, _status(root, Status.BOTTOMED_OUT))
    out.set("resistance", idx, flexible_contact_resistance(z0i, sub))


def _status(root, beyond: Status) -> np.ndarray:
    """A root find's status: ``beyond`` past the bracket, else OK or not converged."""
    return np.where(
        root.beyond,
        beyond,
        np.where(root.converged, Status.OK, Status.NOT_CONVERGED),
    )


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
    compaction: ArrayLike | None = None,
) -> WheelState:
    """The single-wheel calculation for a given load (docs/model.md §4-6).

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
        compaction: the compaction depth z_u [m] of the rut each wheel runs
            in (docs/model.md §15), broadcasting against ``load``; None or 0:
            virgin soil. The sinkage stays measured from the undisturbed
            surface.

    Returns:
        The wheel state, fields of the broadcast shape.

    Raises:
        terramech.errors.InputError: for a negative or non-finite load or
            compaction, or shapes that do not broadcast.

    >>> s = solve_load(8000.0, Tire(), Soil.michigan_sandy_loam(15.0))
    >>> Mode(int(s.mode)).name, bool(abs(s.normal_load - 8000.0) <= 8.0)
    ('FLEXIBLE', True)
    """
    W = check_range(
        "load", load, 0.0, unit="N", fix="Give the wheel load in newtons (>= 0)."
    )
    rtol = _check_rtol(rtol)
    shape = _rut_shape(broadcast_shape(W, tire, soil), compaction)
    ws = _with_compaction(flatten(shape, tire, soil), compaction, shape)
    W = np.broadcast_to(W, shape).ravel()
    m = W.size
    out = _Out(m)
    on = W > 0.0
    p_cr = np.where(on, ws.critical_pressure(W), 0.0)
    solved = np.zeros(m, dtype=bool)
    rut = np.flatnonzero(on & ws.in_rut)
    if rut.size:  # p_cr from the rigid wheel's bottom in the rut (§15)
        sub = ws.take(rut)
        guess = rut_floor(sub) + sub.rigid_sinkage(W[rut])
        _solve_rigid_load(out, rut, W, ws, guess, rtol, quadrature_points)
        p_cr[rut] = bottom_pressure(out.get("sinkage")[rut], sub)
        solved[rut] = True
    out.set("critical_pressure", slice(None), p_cr)
    wants_flex = on & (p_cr >= ws.p_agp)

    z0f = np.where(wants_flex, flexible_contact_sinkage(ws), 0.0)
    flex = np.flatnonzero(wants_flex & (z0f < ws.R))
    N0 = np.zeros(m)
    if flex.size:
        # N_flex(0): the undeflected tire of the paper's flexible model (eqs.
        # 25-33, whatever the soil's rigid model; docs/model.md §13).
        N0[flex] = undeflected_load(z0f[flex], ws.take(flex), quadrature_points)
    deforms = np.zeros(m, dtype=bool)
    deforms[flex] = N0[flex] < W[flex]

    rigid = np.flatnonzero(on & ~deforms & ~solved)
    if rigid.size:
        guess = ws.take(rigid).rigid_sinkage(W[rigid])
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
    compaction: ArrayLike | None = None,
    modes_only: bool = False,
) -> WheelState:
    """One wheel, one step: the tire spring and the soil solved together.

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
        compaction: the compaction depth z_u [m] of the rut each wheel runs
            in (docs/model.md §15), broadcasting against ``gap``; None or 0:
            virgin soil.
        modes_only: stop once every wheel's mode is known (after step 4's
            test, before its deflection is solved): the flexible tires' other
            fields are then the rigid solution's. Where the mode changes is
            all a search for it needs (about a third of the cost).

    Returns:
        The wheel state; ``load`` is the tire force k1 (gap - sinkage) [N].

    >>> soil, tire = Soil.michigan_sandy_loam(15.0), Tire()
    >>> s = solve_gap([-0.01, 0.05], tire, soil, 250e3)
    >>> [Mode(int(m)).name for m in s.mode]
    ['AIRBORNE', 'RIGID']
    >>> bool(abs(s.load[1] - 250e3 * (0.05 - s.sinkage[1])) < 1e-9)
    True
    """
    g = check_gap(np.asarray(gap, dtype=float))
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
    shape = _rut_shape(shape, compaction)
    ws = _with_compaction(flatten(shape, tire, soil), compaction, shape)
    g = np.broadcast_to(g, shape).ravel()
    k1 = np.broadcast_to(k1, shape).ravel()
    m = g.size
    out = _Out(m)
    # A wheel above its rut's floor touches nothing: airborne (§15).
    on = np.flatnonzero(g > (rut_floor(ws) if ws.in_rut.any() else 0.0))
    if on.size == 0:
        return out.state(shape)

    # Step 2: the rigid wheel and the tire spring in series.
    sub, gi, ki = ws.take(on), g[on], k1[on]
    warm = _warm(warm_start, "rigid_sinkage", shape)
    root = rigid_series_root(
        gi, ki, sub, None if warm is None else warm[on], rtol, quadrature_points
    )
    z_r = root.x
    W_r = ki * (gi - z_r)
    out.set("load", on, W_r)
    out.set("sinkage", on, z_r)
    out.set("rigid_sinkage", on, z_r)
    out.forces(on, root.values)
    out.result(on, Mode.RIGID, root.converged, _status(root, Status.SUNK))
    p_cr = sub.critical_pressure(W_r)
    if sub.in_rut.any():  # the rut's pressure at the rigid wheel's bottom (§15)
        p_cr = np.where(sub.in_rut, bottom_pressure(z_r, sub), p_cr)
    out.set("critical_pressure", on, p_cr)
    out.set("resistance", on, rigid_resistance(W_r, root.values, sub))

    # Step 3-4: the flexible tire where the soil is harder than the tire.
    candidates = out.get("critical_pressure")[on] >= sub.p_agp
    if not np.any(candidates):
        return out.state(shape)
    z0f = flexible_contact_sinkage(sub)
    W_f = ki * (gi - z0f)
    cand = np.flatnonzero(candidates & (z0f < z_r) & (W_f > 0.0))
    if cand.size == 0:
        return out.state(shape)
    N0 = undeflected_load(z0f[cand], sub.take(cand), quadrature_points)  # N_flex(0)
    deforms = N0 < W_f[cand]
    flex_local = cand[deforms]
    if flex_local.size == 0:
        return out.state(shape)
    idx = on[flex_local]
    if modes_only:
        out.codes[0, idx] = Mode.FLEXIBLE
        return out.state(shape)
    W_full = np.zeros(m)
    N0_full = np.zeros(m)
    z0_full = np.zeros(m)
    W_full[idx] = W_f[flex_local]
    N0_full[idx] = N0[deforms]
    z0_full[idx] = z0f[flex_local]
    warm_d = _warm(warm_start, "deflection", shape)
    x0 = None if warm_d is None else warm_d[idx]
    _solve_flexible(out, idx, W_full, N0_full, z0_full, ws, x0, rtol, quadrature_points)
    flex = ws.take(idx)
    p_cr = flex.critical_pressure(W_full[idx])
    if flex.in_rut.any():  # a rut keeps the rigid series solution's (§15)
        p_cr = np.where(flex.in_rut, out.get("critical_pressure")[idx], p_cr)
    out.set("critical_pressure", idx, p_cr)
    return out.state(shape)


def rigid_series_root(
    gap: np.ndarray,
    tire_stiffness: np.ndarray,
    ws: WheelSoil,
    warm: np.ndarray | None,
    rtol: float,
    quadrature_points: int,
    forces=rigid_contact_forces,
):
    """Step 2 of :func:`solve_gap`: the rigid wheel in series with the spring.

    The sinkage z in (0, min(gap, R)) with ``N_rigid(z) = k1 (gap - z)``
    (docs/model.md §4b), for M wheels that touch (gap > 0).

    Args:
        gap: (M,) gaps [m], all > 0.
        tire_stiffness: (M,) k1 [N/m].
        ws: the M wheels' tires and soils.
        warm: (M,) sinkages [m] to start from (those outside the bracket
            start cold), or None for the series guess.
        rtol: relative tolerance on |N - W| / W.
        quadrature_points: Gauss points per contact section.
        forces: ``forces(z, ws, quadrature_points) -> (4, K)``, the rigid
            N, F, Fd, T of K wheels
            (:func:`~terramech.wheel.rigid.rigid_contact_forces`; a benchmark
            passes a counting wrapper).

    Returns:
        The :class:`~terramech.wheel._roots.Root`: ``x`` the sinkage (M,) [m]
        and ``values`` the forces (4, M) there.
    """
    gi, ki, sub = gap, tire_stiffness, ws
    hi = np.minimum(gi, sub.R)
    # A wheel in a rut touches below its floor (gap > floor, §15): the
    # series law of eq. 17 from there is its first guess.
    lo = np.broadcast_to(rut_floor(sub), gi.shape).copy()
    if warm is None:
        x0 = lo + _series_guess(gi - lo, ki, sub)
    else:
        x0 = warm.copy()
        cold = ~((x0 > lo) & (x0 < hi))
        if np.any(cold):
            c = np.flatnonzero(cold)
            x0[c] = lo[c] + _series_guess(gi[c] - lo[c], ki[c], sub.take(c))

    def evaluate(z, a):
        return forces(z, sub.take(a), quadrature_points)

    def residual(z, v, a):
        W = ki[a] * (gi[a] - z)
        return v[0] - W, W

    def slope(z, v, a):
        return (2.0 * sub.n[a] + 1.0) / (2.0 * np.maximum(z, 1e-15)) * np.maximum(
            v[0], 0.0
        ) + ki[a]

    return solve_increasing(
        evaluate,
        residual,
        slope,
        lo=lo,
        hi=hi,
        x0=x0,
        rtol=rtol,
        hi_known=gi <= sub.R,
        n_values=4,
    )


def _series_guess(gap: np.ndarray, k1: np.ndarray, ws: WheelSoil) -> np.ndarray:
    """First guess of the rigid sinkage under a tire spring, from eq. 17.

    Solves ``C z^a = k1 (gap - z)`` (the closed-form load-sinkage law,
    ``a = (2n + 1) / 2``) by a few safeguarded Newton steps: no integrals.
    """
    a = (2.0 * ws.n + 1.0) / 2.0
    C = ws.b * (3.0 - ws.n) * ws.k * np.sqrt(2.0 * ws.R) / 3.0
    z = np.minimum(ws.rigid_sinkage(k1 * gap), gap)
    lo, hi = np.zeros_like(z), gap.copy()
    for _ in range(8):
        h = C * z**a - k1 * (gap - z)
        lo = np.where(h < 0.0, z, lo)
        hi = np.where(h > 0.0, z, hi)
        z_new = z - h / (a * C * z ** (a - 1.0) + k1)
        z = np.where((z_new > lo) & (z_new < hi), z_new, 0.5 * (lo + hi))
    return z
