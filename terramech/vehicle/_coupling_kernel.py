"""The compiled twin of :meth:`terramech.vehicle.coupling.WheelSoilCoupling.step`.

One call per step for n copies with a tabulated soil: the wheel-centre
heights read from ``xipos``, the joint velocities checked in ``qvel``, the
gaps ``h - (Z - R)``, the table lookup of every wheel
(:func:`terramech.wheel.lookup.lookup_one`, inlined) and the tire loads
written into ``xfrc_applied`` where the table answered. Each wheel's numbers
are the numpy step's to an ulp or two (the logarithm comes from different
libraries; ``tests`` hold the two together).

Defined when numba imports (the optional ``fast`` extra); :data:`AVAILABLE`
says whether the package uses it (``TERRAMECH_NUMBA=0`` switches it off).
"""

from __future__ import annotations

import math

import numpy as np

from terramech.wheel import lookup

__all__ = ["AVAILABLE", "couple", "mr_force", "mr_one"]

#: Whether the coupling uses the compiled step (numba, and not switched off).
AVAILABLE = lookup.IMPLEMENTATION == "numba"

#: The compiled step, or None without numba.
couple = None
#: The compiled MR damper force (of all slides; of one), or None without numba.
mr_force = mr_one = None

if lookup.numba is not None:
    numba = lookup.numba
    lookup_one = lookup.lookup_one

    @numba.njit(cache=True, nogil=True)
    def _couple_kernel(xipos, bodies, qvel, dofs, h, radius, base, log_gap0,
                       step, K, columns, ints, floats, nodes, xfrc, z, out, codes,
                       flags):  # fmt: skip
        n, W = h.shape
        for c in range(n):
            for d in range(dofs.size):
                if not math.isfinite(qvel[c, dofs[d]]):
                    return n * W, 1
        n_left = n_nonfinite = 0
        for c in range(n):
            for w in range(W):
                i = W * c + w
                zi = xipos[c, bodies[w], 2]
                z[c, w] = zi
                gi = h[c, w] - (zi - radius[c])
                r = lookup_one(i, gi, base[i], log_gap0, step, K, columns, ints,
                               floats, nodes, out, codes, flags)  # fmt: skip
                n_left += r != 0
                n_nonfinite += r == 2
                if r == 0:
                    xfrc[c, bodies[w], 2] = out[0, i]
        return n_left, n_nonfinite

    def couple(xipos, bodies, qvel, dofs, h, radius, base, log_gap0, step,
               columns, cells, xfrc):  # fmt: skip
        """One coupling step of n copies, compiled.

        Args:
            xipos: (n, nbody, 3) body centres of mass [m].
            bodies: (W,) the wheel bodies.
            qvel: (n, nv) velocities.
            dofs: the DOFs whose velocities must be finite.
            h: (n, W) terrain heights [m].
            radius: (n,) tire radii [m].
            base: (n W,) each gap's first flat table cell.
            log_gap0: log of the table's first grid gap.
            step: the table's grid step in log(gap).
            columns: (F, P K) the tabulated fields.
            cells: the table's :class:`~terramech.wheel.lookup.Cells`.
            xfrc: (n, nbody, 6) applied forces; the vertical force on each
                wheel body is set to its tire load where the table answered.

        Returns:
            ``(z, out, codes, flags, n_left, n_nonfinite)``: (n, W)
            wheel-centre heights, and :func:`~terramech.wheel.lookup.lookup`'s
            answers on the (n W) gaps; ``n_nonfinite`` also counts non-finite
            velocities (then nothing else is meaningful: a non-finite
            velocity stops the call before anything is written, a non-finite
            gap leaves the loads of the wheels before it written, and the
            numpy step that follows rewrites them).
        """
        n, W = h.shape
        m = n * W
        z = np.empty((n, W))
        out = np.empty((columns.shape[0], m))
        codes = np.empty((2, m), dtype=np.int8)
        flags = np.zeros((2, m), dtype=bool)
        n_left, n_nonfinite = _couple_kernel(
            xipos, bodies, qvel, dofs, h, radius, base, log_gap0, step,
            cells.n_points, columns, cells.ints, cells.floats, cells.nodes, xfrc, z,
            out, codes, flags,
        )  # fmt: skip
        return z, out, codes, flags, n_left, n_nonfinite

    @numba.njit(cache=True, nogil=True, inline="always")
    def mr_one(rate, yield_force, velocity):
        """``-F_mr tanh(v / v_mr)`` [N] of one slide (compiled, inlined)."""
        return -(yield_force * math.tanh(rate / velocity))

    @numba.njit(cache=True, nogil=True)
    def _mr_kernel(rate, f, vm, out):
        n, W = rate.shape
        for c in range(n):
            for w in range(W):
                out[c, w] = mr_one(rate[c, w], f[c], vm[c])

    def mr_force(rate, yield_force, velocity):
        """``-F_mr tanh(v / v_mr)`` [N], (n, W), with the C library's tanh.

        The compiled callback's arithmetic (numpy's own tanh may differ from
        it in the last bit), so that the Python loop and the callback agree
        bit for bit.

        Args:
            rate: (n, W) compression rates du/dt [m/s].
            yield_force: F_mr [N], a number or (n,).
            velocity: v_mr [m/s], a number or (n,).
        """
        n = rate.shape[0]
        f = np.ascontiguousarray(np.broadcast_to(np.asarray(yield_force, float), n))
        vm = np.ascontiguousarray(np.broadcast_to(np.asarray(velocity, float), n))
        out = np.empty(rate.shape)
        _mr_kernel(np.ascontiguousarray(rate, dtype=float), f, vm, out)
        return out
