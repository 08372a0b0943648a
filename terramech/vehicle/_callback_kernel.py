"""The coupling as MuJoCo's control callback, compiled (numba ``cfunc``).

MuJoCo calls ``mjcb_control`` once per copy and step (four times with RK4,
once per stage) on the batch's own threads, without the GIL. The callback
built here (:func:`callback`) reads its copy's context from ``userdata``
(:data:`USERDATA`: a marker, the copy's index, the address of its batch's
context and the number of calls so far), then does for that copy what
:meth:`terramech.vehicle.coupling.WheelSoilCoupling.step` and
:class:`~terramech.vehicle.coupling.CarCoupling` do for all copies at once:

1. stop the copy where MuJoCo warned (its counters rose), its wheel
   velocities are not finite, or a gap is not finite;
2. read the wheel-centre heights from ``xipos``, form the gaps with the
   prescribed terrain heights of the step (RK4: of the stage's half step),
   look each up in the wheel table (:func:`terramech.wheel.lookup.lookup_one`,
   the same compiled arithmetic as the Python loop's);
3. hand the wheels the table leaves to Python (a numba object-mode call
   that takes the GIL: :func:`solve_left` of the batch's context), as rare
   as the table's fallbacks and its first visits to a block of cells;
4. write the tire loads as generalised forces (``J^T F``,
   :func:`terramech.vehicle.joint_forces.add_loads`) and the MR damper's
   force into ``qfrc_applied``;
5. at a recorded step's first stage, write the sample (the chassis and
   slide positions, wheel heights and wheel states) into the copy's rows of
   the recorder's arrays.

Data that is not marked (any other model stepped in the process meanwhile)
is left alone: the callback checks ``mjModel.nuserdata`` and the marker
first. The offsets of the fields in MuJoCo's structs come from
:func:`terramech.vehicle.data_layout.layout`; they are constants of the
compiled callback: numba caches it on disk by their values (a closure's
cache entry is keyed by what it closes over), so a process loads it in
0.2-0.3 s instead of compiling it for a second.

Defined when numba imports; :data:`AVAILABLE` says whether the package uses
it (``TERRAMECH_NUMBA=0`` switches it off).
"""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np

from terramech.vehicle import _coupling_kernel, joint_forces
from terramech.vehicle.run import RK4_HALF_STEPS
from terramech.wheel import lookup
from terramech.wheel.state import VALUE_FIELDS

__all__ = [
    "AVAILABLE",
    "CTX",
    "MAGIC",
    "STATUS",
    "USERDATA",
    "callback",
]

#: Whether the compiled callback can be used (numba, and not switched off).
AVAILABLE = lookup.IMPLEMENTATION == "numba"

#: ``userdata`` of a copy: what each slot holds.
USERDATA = ("marker", "copy", "context", "calls", "spare")
#: The marker of a copy of ours (any other value: not ours, left alone).
MAGIC = 7.0e19 + 1.25e5

#: The integer context of a batch: the slot of each entry.
CTX = (
    "n", "W", "F", "stages", "every", "T", "nq", "nv", "nbody", "K", "mr",
    "S", "heights", "bodies", "dofs", "radius", "base", "columns", "PK",
    "ints", "ncell", "floats", "out", "codes", "flags", "z", "gaps", "mrf",
    "mrv", "rec_ptrs", "rec_index", "status",
    "warnings", "nwarn", "key", "fctx", "prev_warn", "nodes", "J", "NW",
    "jbodies", "jdofs", "jjoints", "jhinge", "jchain", "D", "nchain", "njnt",
)  # fmt: skip
# The slots as constants the compiled code reads (numba freezes globals).
(_N, _W, _F, _STAGES, _EVERY, _T, _NQ, _NV, _NBODY, _K, _MR, _S, _HEIGHTS, _BODIES,
 _DOFS, _RADIUS, _BASE, _COLUMNS, _PK, _INTS, _NCELL, _FLOATS, _OUT, _CODES, _FLAGS,
 _Z, _GAPS, _MRF, _MRV, _REC_PTRS, _REC_INDEX, _STATUS,
 _WARNINGS, _NWARN, _KEY, _FCTX, _PREV_WARN, _NODES, _J,
 _NW, _JBODIES, _JDOFS, _JJOINTS, _JHINGE, _JCHAIN, _D, _NCHAIN,
 _NJNT) = range(len(CTX))  # fmt: skip

#: A copy's row of the ``status`` array: what each column holds.
STATUS = ("reason", "stop", "last_call", "left")
#: Reasons a copy stopped (``status[c, 0]``); 0 while it runs.
#: RESET: MuJoCo reset the copy's data after a warning (seen from Python).
RUNNING, WARNED, NOT_FINITE, FAILED, ERROR, RESET = 0, 1, 2, 3, 4, 5

callback = None

if lookup.numba is not None:
    import numba
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    lookup_one, lookup_rows = lookup.lookup_one, lookup.lookup_rows
    mr_one = _coupling_kernel.mr_one
    add_loads = joint_forces.add_loads
    # The fields a step that is not recorded needs: the load, and the warm
    # start of a direct solve at the next step (rigid sinkage, deflection).
    _NEEDED = np.array(
        [VALUE_FIELDS.index(n) for n in ("load", "rigid_sinkage", "deflection")]
    )

    @intrinsic
    def _pointer_at(typingctx, base, offset):
        """The pointer stored at ``base + offset`` bytes."""
        sig = types.voidptr(types.voidptr, types.intp)

        def codegen(context, builder, signature, args):
            p = builder.gep(args[0], [args[1]])
            slot = builder.bitcast(p, ir.PointerType(ir.PointerType(ir.IntType(8))))
            return builder.load(slot)

        return sig, codegen

    @intrinsic
    def _offset(typingctx, base, offset):
        """``base + offset`` bytes."""
        sig = types.voidptr(types.voidptr, types.intp)

        def codegen(context, builder, signature, args):
            return builder.gep(args[0], [args[1]])

        return sig, codegen

    @intrinsic
    def _address(typingctx, value):
        """An address held as an integer, as a pointer."""
        sig = types.voidptr(types.int64)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], ir.PointerType(ir.IntType(8)))

        return sig, codegen

    @numba.njit(cache=True, nogil=True)
    def _stop(status, c, stop, reason):
        status[c, 0] = reason
        status[c, 1] = stop

    @numba.njit(cache=True, nogil=True)
    def _record(ctx, c, k, qpos, out, codes, flags, z):
        """Sample ``k // every`` of copy c, straight into the recorder's arrays.

        ``rec_ptrs`` holds their addresses (0: a field not kept): the F value
        fields (n, T, W), heave, pitch and roll (n, T), compression and the
        wheel heights (n, T, W), then mode and status (int8) and converged
        (bool); ``rec_index`` the chassis' three qpos addresses, then the
        slides'.
        """
        every, T, W, F = ctx[_EVERY], ctx[_T], ctx[_W], ctx[_F]
        if k % every != 0 or k // every >= T:
            return
        s = k // every
        n = ctx[_N]
        ptrs = numba.carray(_address(ctx[_REC_PTRS]), (F + 8,), np.int64)
        index = numba.carray(_address(ctx[_REC_INDEX]), (3 + W,), np.int64)
        for f in range(F):
            if ptrs[f]:
                field = numba.carray(_address(ptrs[f]), (n, T, W), np.float64)
                for w in range(W):
                    field[c, s, w] = out[f, W * c + w]
        for j in range(3):
            chassis = numba.carray(_address(ptrs[F + j]), (n, T), np.float64)
            chassis[c, s] = qpos[index[j]]
        compression = numba.carray(_address(ptrs[F + 3]), (n, T, W), np.float64)
        bounce = numba.carray(_address(ptrs[F + 4]), (n, T, W), np.float64)
        for w in range(W):
            compression[c, s, w] = qpos[index[3 + w]]
            bounce[c, s, w] = z[c, w]
        for j in range(2):
            if ptrs[F + 5 + j]:
                code = numba.carray(_address(ptrs[F + 5 + j]), (n, T, W), np.int8)
                for w in range(W):
                    code[c, s, w] = codes[j, W * c + w]
        if ptrs[F + 7]:
            converged = numba.carray(_address(ptrs[F + 7]), (n, T, W), np.bool_)
            for w in range(W):
                converged[c, s, w] = flags[1, W * c + w]

    @numba.njit(cache=True, nogil=True)
    def _forces(ctx, c, qvel_p, xipos_p, xaxis_p, xanchor_p, qfrc_p):
        """Copy c's loads as ``J^T F`` and the MR force into ``qfrc_applied``.

        The arithmetic of :meth:`~terramech.vehicle.coupling.CarCoupling.step`
        (:func:`~terramech.vehicle.joint_forces.add_loads`, then the MR force
        added on each slide).
        """
        n, W, F = ctx[_N], ctx[_W], ctx[_F]
        nv, nbody, njnt, D = ctx[_NV], ctx[_NBODY], ctx[_NJNT], ctx[_D]
        qfrc = numba.carray(qfrc_p, (nv,), np.float64)
        out = numba.carray(_address(ctx[_OUT]), (F, n * W), np.float64)
        add_loads(
            qfrc, out[0, W * c : W * (c + 1)],
            numba.carray(xipos_p, (nbody, 3), np.float64),
            numba.carray(xaxis_p, (njnt, 3), np.float64),
            numba.carray(xanchor_p, (njnt, 3), np.float64),
            numba.carray(_address(ctx[_JBODIES]), (W,), np.int64),
            numba.carray(_address(ctx[_JDOFS]), (W, D), np.int64),
            numba.carray(_address(ctx[_JJOINTS]), (W, D), np.int64),
            numba.carray(_address(ctx[_JHINGE]), (W, D), np.int8),
            numba.carray(_address(ctx[_JCHAIN]), (ctx[_NCHAIN],), np.int64),
        )  # fmt: skip
        if ctx[_MR]:
            qvel = numba.carray(qvel_p, (nv,), np.float64)
            dofs = numba.carray(_address(ctx[_DOFS]), (W,), np.int64)
            mrf = numba.carray(_address(ctx[_MRF]), (n,), np.float64)
            mrv = numba.carray(_address(ctx[_MRV]), (n,), np.float64)
            for w in range(W):
                qfrc[dofs[w]] += mr_one(qvel[dofs[w]], mrf[c], mrv[c])

    @numba.njit(cache=True, nogil=True)
    def _step_copy(ud, ctx, fctx, qpos_p, qvel_p, xipos_p, xaxis_p, xanchor_p,
                   qfrc_p, warn_p):  # fmt: skip
        """One call for one copy; 1 where Python must solve wheels, else 0."""
        c = int(ud[1])
        j = int(ud[3])
        ud[3] = j + 1
        n, W, F, S = ctx[_N], ctx[_W], ctx[_F], ctx[_STAGES]
        status = numba.carray(_address(ctx[_STATUS]), (n, 4), np.int64)
        if status[c, 0] != RUNNING:
            return 0
        status[c, 2] = j
        k = j // S
        stage = j - k * S
        later = 1 if stage > 0 else 0
        nwarn = ctx[_NWARN]
        warn = numba.carray(warn_p, (nwarn, 2), np.int32)
        prev = numba.carray(_address(ctx[_PREV_WARN]), (n, nwarn), np.int32)
        for w in range(nwarn):
            if warn[w, 1] != prev[c, w]:
                snap = numba.carray(_address(ctx[_WARNINGS]), (n, nwarn, 2), np.int32)
                for v in range(nwarn):
                    snap[c, v, 0] = warn[v, 0]
                    snap[c, v, 1] = warn[v, 1]
                _stop(status, c, k + later, WARNED)
                return 0
        nv, nbody = ctx[_NV], ctx[_NBODY]
        qvel = numba.carray(qvel_p, (nv,), np.float64)
        xipos = numba.carray(xipos_p, (nbody, 3), np.float64)
        bodies = numba.carray(_address(ctx[_BODIES]), (W,), np.int64)
        dofs = numba.carray(_address(ctx[_DOFS]), (W,), np.int64)
        for w in range(W):
            if not math.isfinite(qvel[dofs[w]]):
                _stop(status, c, k + later, NOT_FINITE)
                return 0
        row = k if S == 1 else 2 * k + RK4_HALF_STEPS[stage]
        heights = numba.carray(_address(ctx[_HEIGHTS]), (n, ctx[_S], W), np.float64)
        radius = numba.carray(_address(ctx[_RADIUS]), (n,), np.float64)
        base = numba.carray(_address(ctx[_BASE]), (n * W,), np.int64)
        columns = numba.carray(_address(ctx[_COLUMNS]), (F, ctx[_PK]), np.float64)
        ints = numba.carray(_address(ctx[_INTS]), (5, ctx[_NCELL]), np.int64)
        floats = numba.carray(_address(ctx[_FLOATS]), (2, ctx[_NCELL]), np.float64)
        nodes = numba.carray(_address(ctx[_NODES]), (ctx[_J], 2, ctx[_NW]), np.float64)
        out = numba.carray(_address(ctx[_OUT]), (F, n * W), np.float64)
        codes = numba.carray(_address(ctx[_CODES]), (2, n * W), np.int8)
        flags = numba.carray(_address(ctx[_FLAGS]), (2, n * W), np.bool_)
        z = numba.carray(_address(ctx[_Z]), (n, W), np.float64)
        gaps = numba.carray(_address(ctx[_GAPS]), (n, W), np.float64)
        log_gap0, step = fctx[0], fctx[1]
        recorded = stage == 0 and k % ctx[_EVERY] == 0
        n_left = 0
        for w in range(W):
            i = W * c + w
            zi = xipos[bodies[w], 2]
            z[c, w] = zi
            gi = heights[c, row, w] - (zi - radius[c])
            gaps[c, w] = gi
            if recorded:
                r = lookup_one(i, gi, base[i], log_gap0, step, ctx[_K], columns,
                               ints, floats, nodes, out, codes, flags)  # fmt: skip
            else:  # only what the force and the next warm start need
                r = lookup_rows(i, gi, base[i], log_gap0, step, ctx[_K], columns,
                                ints, floats, nodes, out, codes, flags,
                                _NEEDED)  # fmt: skip
            if r == 2:
                _stop(status, c, k + later, NOT_FINITE)
                return 0
            n_left += r
        if n_left:  # the forces once Python solved the wheels left
            status[c, 3] += n_left
            return 1
        _forces(ctx, c, qvel_p, xipos_p, xaxis_p, xanchor_p, qfrc_p)
        if recorded:
            qpos = numba.carray(qpos_p, (ctx[_NQ],), np.float64)
            _record(ctx, c, k, qpos, out, codes, flags, z)
        return 0

    @numba.njit(cache=True, nogil=True)
    def _after_python(ud, ctx, qpos_p, qvel_p, xipos_p, xaxis_p, xanchor_p, qfrc_p,
                      solved):  # fmt: skip
        """Write the forces once Python solved; stop the copy where it failed."""
        c = int(ud[1])
        j = int(ud[3]) - 1
        n, W, F, S = ctx[_N], ctx[_W], ctx[_F], ctx[_STAGES]
        status = numba.carray(_address(ctx[_STATUS]), (n, 4), np.int64)
        k = j // S
        stage = j - k * S
        if solved != 0:
            reason = FAILED if solved == 1 else ERROR
            _stop(status, c, k + (1 if stage > 0 else 0), reason)
            return
        out = numba.carray(_address(ctx[_OUT]), (F, n * W), np.float64)
        codes = numba.carray(_address(ctx[_CODES]), (2, n * W), np.int8)
        flags = numba.carray(_address(ctx[_FLAGS]), (2, n * W), np.bool_)
        z = numba.carray(_address(ctx[_Z]), (n, W), np.float64)
        _forces(ctx, c, qvel_p, xipos_p, xaxis_p, xanchor_p, qfrc_p)
        if stage == 0:
            qpos = numba.carray(qpos_p, (ctx[_NQ],), np.float64)
            _record(ctx, c, k, qpos, out, codes, flags, z)

    #: The Python side of each batch's context, by key (object mode reads it).
    CONTEXTS: dict = {}

    def _solve_left(key: int, c: int) -> int:
        """Python's part of a call: the wheels of copy c the table left."""
        try:
            return CONTEXTS[key].solve_left(c)
        except Exception as error:  # it cannot cross C: kept, raised after
            context = CONTEXTS.get(key)
            if context is not None:
                context.errors.append((c, error))
            return 2

    # Not nogil: called from the callback only, where no GIL is held, and
    # object mode takes the GIL itself (numba warns about nogil with it).
    @numba.njit(cache=True)
    def _python(key, c):
        with numba.objmode(solved="int64"):
            solved = _solve_left(key, c)
        return solved

    @functools.cache
    def callback(layout):
        """The ctypes function to install as ``mjcb_control`` (compiled once).

        Args:
            layout: the :class:`~terramech.vehicle.data_layout.Layout`.
        """
        nud_offset = layout.nuserdata
        off = layout.offset
        ud_o, qpos_o, qvel_o = off("userdata"), off("qpos"), off("qvel")
        xipos_o, qfrc_o = off("xipos"), off("qfrc_applied")
        xaxis_o, xanchor_o = off("xaxis"), off("xanchor")
        warn_o = layout.warning
        nud = len(USERDATA)

        def control(m, d):
            nuser = numba.carray(_offset(m, nud_offset), (1,), np.int32)
            if nuser[0] != nud:
                return
            ud = numba.carray(_pointer_at(d, ud_o), (nud,), np.float64)
            if ud[0] != MAGIC:
                return
            ctx = numba.carray(_address(int(ud[2])), (len(CTX),), np.int64)
            fctx = numba.carray(_address(ctx[_FCTX]), (2,), np.float64)
            qpos_p, xipos_p = _pointer_at(d, qpos_o), _pointer_at(d, xipos_o)
            qvel_p, qfrc_p = _pointer_at(d, qvel_o), _pointer_at(d, qfrc_o)
            xaxis_p, xanchor_p = _pointer_at(d, xaxis_o), _pointer_at(d, xanchor_o)
            warn_p = _offset(d, warn_o)
            left = _step_copy(ud, ctx, fctx, qpos_p, qvel_p, xipos_p, xaxis_p,
                              xanchor_p, qfrc_p, warn_p)  # fmt: skip
            if left:
                solved = _python(ctx[_KEY], int(ud[1]))
                _after_python(ud, ctx, qpos_p, qvel_p, xipos_p, xaxis_p, xanchor_p,
                              qfrc_p, solved)  # fmt: skip

        # Cached on disk per set of offsets (numba keys a closure's cache
        # entry by the values it closes over).
        signature = types.void(types.voidptr, types.voidptr)
        compiled = numba.cfunc(signature, cache=True)(control)
        function = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
        return compiled, ctypes.cast(compiled.address, function)
