"""The compiled twin of :meth:`terramech.plugin.contact.SoilContact.step`.

Loops over the wheels of n copies, numba when the optional ``fast`` extra
is installed (:data:`AVAILABLE`; ``TERRAMECH_NUMBA=0`` switches it off),
the same arithmetic as the numpy step (tests hold them together to 1e-12):

- :func:`frames`: each wheel's centre, axle, forward direction, spin rate,
  ground speed, signed slip, direction of travel and standstill fade
  (:mod:`terramech.plugin.kinematics`), and whether each copy is finite;
- :func:`grid_heights`: the terrain under the wheels, each copy on its own
  heightfield, interpolated as MuJoCo does;
- :func:`write_forces`: the load along the normal, the drawbar pull along
  the forward direction and the soil torque about the axle into
  ``xfrc_applied``;
- :func:`fused_step`: the whole step in one call where the wheels share
  one slip table and the ground is heightfields or level: the three above,
  the gaps and the table's lookup
  (:data:`terramech.wheel.slip_table.lookup_kernel`); the wheels the table
  does not answer are left to the caller (a direct solve, then
  :func:`write_forces` again).
"""

from __future__ import annotations

import math

import numpy as np

from terramech.wheel import lookup, slip_table
from terramech.wheel.state import VALUE_FIELDS

__all__ = ["AVAILABLE", "frames", "fused_step", "grid_heights", "write_forces"]

#: Whether the contact uses the compiled loops (numba, and not switched off).
AVAILABLE = lookup.IMPLEMENTATION == "numba"

frames = write_forces = grid_heights = fused_step = None

#: Where the load, the drawbar pull and the torque lie in a packed state.
LOAD, PULL, TORQUE = (VALUE_FIELDS.index(f) for f in ("load", "drawbar_pull", "torque"))
#: The fields of a packed state.
F = len(VALUE_FIELDS)

if lookup.numba is not None:
    numba = lookup.numba

    @numba.njit(cache=True, nogil=True)
    def frames(xipos, xmat, xaxis, cvel, subtree_com, bodies, joints, roots,
               normal, radius, speed_floor, prescribed, active, centre, axle,
               forward, spin, speed, slip, direction, weight, finite):  # fmt: skip
        """Fill the (n, W[, 3]) outputs; active (n,) bool (all True: all run)."""
        n, W = spin.shape
        for c in range(n):
            ok = True
            for k in range(W):
                b = bodies[k]
                for i in range(3):
                    centre[c, k, i] = xipos[c, b, i]
                if joints[k] >= 0:
                    for i in range(3):
                        axle[c, k, i] = xaxis[c, joints[k], i]
                else:
                    for i in range(3):
                        axle[c, k, i] = xmat[c, b, 3 * i + 1]
                a0, a1, a2 = axle[c, k, 0], axle[c, k, 1], axle[c, k, 2]
                f0 = a1 * normal[2] - a2 * normal[1]
                f1 = a2 * normal[0] - a0 * normal[2]
                f2 = a0 * normal[1] - a1 * normal[0]
                norm = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
                if norm > 1e-9:
                    f0, f1, f2 = f0 / norm, f1 / norm, f2 / norm
                else:
                    f0 = f1 = f2 = math.nan
                forward[c, k, 0], forward[c, k, 1], forward[c, k, 2] = f0, f1, f2
                r = roots[k]
                w0, w1, w2 = cvel[c, b, 0], cvel[c, b, 1], cvel[c, b, 2]
                d0 = centre[c, k, 0] - subtree_com[c, r, 0]
                d1 = centre[c, k, 1] - subtree_com[c, r, 1]
                d2 = centre[c, k, 2] - subtree_com[c, r, 2]
                v0 = cvel[c, b, 3] + (w1 * d2 - w2 * d1)
                v1 = cvel[c, b, 4] + (w2 * d0 - w0 * d2)
                v2 = cvel[c, b, 5] + (w0 * d1 - w1 * d0)
                total = (centre[c, k, 0] + centre[c, k, 1] + centre[c, k, 2] + w0
                         + w1 + w2 + v0 + v1 + v2 + f0 + f1 + f2)  # fmt: skip
                if not math.isfinite(total):
                    ok = False
                om = w0 * a0 + w1 * a1 + w2 * a2 if joints[k] >= 0 else 0.0
                vv = v0 * f0 + v1 * f1 + v2 * f2
                spin[c, k], speed[c, k] = om, vv
            finite[c] = ok
            keep = ok and active[c]
            for k in range(W):
                if not keep:
                    spin[c, k] = 0.0
                    speed[c, k] = 0.0
                if joints[k] < 0:
                    slip[c, k] = prescribed[c, k]
                    direction[c, k] = 1.0
                    weight[c, k] = 1.0
                    continue
                rim = spin[c, k] * radius[c, k]
                vv = speed[c, k]
                s = 1.0 if rim + vv >= 0.0 else -1.0
                scale = max(max(abs(rim), abs(vv)), speed_floor)
                i = s * (rim - vv) / scale
                slip[c, k] = min(1.0, max(-1.0, i))
                direction[c, k] = s
                weight[c, k] = min(1.0, max(abs(rim), abs(vv)) / speed_floor)

    @numba.njit(cache=True, nogil=True)
    def grid_heights(heights, offset, ncol, nrow, box, grid_of, x, y, out, off):
        """Heights at the (n, W) points (x, y), each copy on its own heightfield.

        As MuJoCo interpolates it (the two triangles of each cell:
        :meth:`terramech.vehicle.terrain.Heightfield.height`). The grids lie
        one after the other in ``heights`` (grid g's from ``offset[g]``, its
        ``ncol[g] x nrow[g]`` heights row-major, its x0, x1, y0, y1 in
        ``box[g]``); copy c reads grid ``grid_of[c]`` (-1: level ground at
        0). Points off a grid are read at its edge and their copy flagged
        in ``off``.
        """
        n, W = x.shape
        for c in range(n):
            g = grid_of[c]
            off[c] = False
            if g < 0:
                for k in range(W):
                    out[c, k] = 0.0
                continue
            x0, x1, y0, y1 = box[g, 0], box[g, 1], box[g, 2], box[g, 3]
            nc, nr, base = ncol[g], nrow[g], offset[g]
            for k in range(W):
                xs, ys = x[c, k], y[c, k]
                xc, yc = min(max(xs, x0), x1), min(max(ys, y0), y1)
                if xc != xs or yc != ys:
                    off[c] = True
                fx = (xc - x0) / (x1 - x0) * (nc - 1)
                fy = (yc - y0) / (y1 - y0) * (nr - 1)
                col = min(math.floor(fx), nc - 2)
                row = min(math.floor(fy), nr - 2)
                u, v = fx - col, fy - row
                corner = base + row * nc + col
                h00, h10 = heights[corner], heights[corner + 1]
                h01, h11 = heights[corner + nc], heights[corner + (nc + 1)]
                if u >= v:
                    out[c, k] = h00 + u * (h10 - h00) + v * (h11 - h10)
                else:
                    out[c, k] = h00 + v * (h01 - h00) + u * (h11 - h01)

    @numba.njit(cache=True, nogil=True)
    def write_forces(xfrc, bodies, joints, normal, forward, axle, load, pull,
                     torque, direction, weight, keep, longitudinal):  # fmt: skip
        """Forces and torques into xfrc (n, nbody, 6); longitudinal (n, W) out."""
        n, W = load.shape
        for c in range(n):
            for k in range(W):
                b = bodies[k]
                fx = direction[c, k] * weight[c, k] * pull[c, k]
                longitudinal[c, k] = fx
                if not keep[c]:
                    for i in range(6):
                        xfrc[c, b, i] = 0.0
                    continue
                t = (
                    direction[c, k] * weight[c, k] * torque[c, k]
                    if joints[k] >= 0
                    else 0.0
                )
                for i in range(3):
                    xfrc[c, b, i] = load[c, k] * normal[i] + fx * forward[c, k, i]
                    xfrc[c, b, 3 + i] = -t * axle[c, k, i]

    table_lookup = slip_table.lookup_kernel

    @numba.njit(cache=True, nogil=True)
    def fused_step(xipos, xmat, xaxis, cvel, subtree_com, xfrc, active, centre,
                   planar, flags2, values, codes, flags, bodies, joints, roots,
                   normal, radius, speed_floor, prescribed, heights, offset, ncol,
                   nrow, box, grid_of, grade_add, level, cos, gx, ginv, gorigin,
                   gwidth, gbuckets, sx, sinv, sorigin, swidth, sbuckets, points,
                   cells, axle, forward, x, y, off):  # fmt: skip
        """One step of n copies by slip table; ``(n_left, n_bad, n_nonfinite)``.

        The arguments: MuJoCo's arrays and ``active`` as :func:`frames`
        takes them; the outputs that the step returns, fresh each call
        (``centre`` (n, W, 3); ``planar`` (8, n, W): slip, spin, h, speed,
        direction, weight, gap and the longitudinal force; ``flags2``
        (2, n): finite, keep; ``values`` (n, W, F) point-major; ``codes``,
        ``flags`` (2, n, W) as the lookup's); then what does not change
        from step to step: the wheels and the tires as :func:`frames` takes
        them, the terrain as :func:`grid_heights` does, the grade
        (``grade_add``: the slope to add to the heights, 0 where they hold
        it; ``level``: no grade; ``cos``: its cosine), the table's lookup
        arrays (:attr:`~terramech.wheel.slip_table.SlipTable.kernel`), and
        scratch (axle, forward (n, W, 3), x, y (n, W); ``off`` (n,) out).
        ``n_left`` wheels were not answered: their values are unset and
        their forces must be written again once they are solved;
        ``n_bad`` as the lookup's; ``n_nonfinite`` copies are not finite.
        """
        slip, spin, h, speed = planar[0], planar[1], planar[2], planar[3]
        direction, weight = planar[4], planar[5]
        gap, longitudinal = planar[6], planar[7]
        finite, keep = flags2[0], flags2[1]
        frames(xipos, xmat, xaxis, cvel, subtree_com, bodies, joints, roots,
               normal, radius, speed_floor, prescribed, active, centre, axle,
               forward, spin, speed, slip, direction, weight, finite)  # fmt: skip
        n, W = spin.shape
        n_nonfinite = 0
        for c in range(n):
            n_nonfinite += not finite[c]
            keep[c] = finite[c] and active[c]
            for k in range(W):
                x[c, k] = centre[c, k, 0] if keep[c] else 0.0
                y[c, k] = centre[c, k, 1] if keep[c] else 0.0
        grid_heights(heights, offset, ncol, nrow, box, grid_of, x, y, h, off)
        for c in range(n):
            for k in range(W):
                if grade_add != 0.0:
                    h[c, k] = h[c, k] + grade_add * x[c, k]
                if not keep[c]:
                    gap[c, k] = -1.0
                elif level:
                    gap[c, k] = h[c, k] - (centre[c, k, 2] - radius[c, k])
                else:
                    gap[c, k] = radius[c, k] - (centre[c, k, 2] - h[c, k]) * cos
        m = n * W
        n_left, n_bad = table_lookup(
            gap.reshape(m), slip.reshape(m), gx, ginv, gorigin, gwidth, gbuckets,
            sx, sinv, sorigin, swidth, sbuckets, points, cells,
            values.reshape(m, values.shape[2]), codes.reshape(2, m),
            flags.reshape(2, m),
        )  # fmt: skip
        write_forces(xfrc, bodies, joints, normal, forward, axle,
                     values[:, :, LOAD], values[:, :, PULL], values[:, :, TORQUE],
                     direction, weight, keep, longitudinal)  # fmt: skip
        return n_left, n_bad, n_nonfinite


def outputs(n: int, W: int) -> tuple[np.ndarray, ...]:
    """Fresh output arrays of :func:`frames` for n copies of W wheels."""
    three = [np.empty((n, W, 3)) for _ in range(3)]
    two = [np.empty((n, W)) for _ in range(5)]
    return (*three, *two, np.empty(n, dtype=bool))
