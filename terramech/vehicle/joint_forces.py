"""The tire loads as generalised forces: ``J^T F`` for vertical forces at the wheels.

MuJoCo applies a Cartesian force in ``xfrc_applied`` by projecting it
through its body's Jacobian (``mj_applyFT``, a full ``mj_jac`` per body)
in every step: four wheels cost about 0.26 us a step of the 7-DOF car,
whose own step is about 1.5 us. The car's wheels hang from chains of slide
and hinge joints, for which the projection of a vertical force W at the
wheel centre p is a few products: each joint j above the wheel gets W times
the vertical component of its axis a_j (a slide) or of
``a_j x (p - anchor_j)`` (a hinge). The coupling writes that sum into
``qfrc_applied`` itself (docs/model.md §11); the physics is MuJoCo's own
projection, to rounding.

:class:`LoadJacobian` holds the chains, read from the model by body;
:meth:`LoadJacobian.apply` is the numpy step, and :func:`add_loads` the
compiled one (numba) that the step loops and MuJoCo's control callback
share, so that they agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from terramech.errors import InputError
from terramech.wheel import lookup

__all__ = ["AVAILABLE", "LoadJacobian", "add_loads"]

#: Whether the compiled :func:`add_loads` is used (numba, not switched off).
AVAILABLE = lookup.IMPLEMENTATION == "numba"

#: The compiled projection of one copy's loads, or None without numba.
add_loads = _add_all = _move_all = None

_SLIDE, _HINGE = int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)


@dataclass(frozen=True, eq=False)
class LoadJacobian:
    """The joints above each wheel body, for vertical forces at its centre.

    Attributes:
        bodies: (W,) the wheel bodies.
        dofs: (W, D) the DOFs from each wheel body's own up to the root,
            -1 after the last.
        joints: (W, D) their joints.
        hinge: (W, D) int8, 1 for a hinge, 0 for a slide.
        chain: the DOFs of all the chains, sorted: the entries of
            ``qfrc_applied`` the loads are written into (and nothing else).
    """

    bodies: np.ndarray
    dofs: np.ndarray
    joints: np.ndarray
    hinge: np.ndarray
    chain: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel, bodies) -> LoadJacobian:
        """The chains of the wheel bodies ``bodies`` (ids) of ``model``.

        Raises:
            InputError: a joint above a wheel is neither a slide nor a hinge
                (a ball or free joint: its rotations are not about one axis);
                such a model takes its loads in ``xfrc_applied``.
        """
        chains = []
        for b in np.asarray(bodies, dtype=np.int64):
            owner = int(b)  # a body welded to its parent moves with the parent
            while owner > 0 and model.body_dofnum[owner] == 0:
                owner = int(model.body_parentid[owner])
            dof = int(model.body_dofadr[owner] + model.body_dofnum[owner]) - 1
            dof = dof if owner > 0 else -1
            chain = []
            while dof >= 0:
                jnt = int(model.dof_jntid[dof])
                kind = int(model.jnt_type[jnt])
                if kind not in (_SLIDE, _HINGE):
                    raise InputError(
                        "model",
                        f"has a {mujoco.mjtJoint(kind).name} joint above wheel body "
                        f"{int(b)}; the coupling projects loads through slides and "
                        "hinges only. Give the loads to xfrc_applied instead.",
                    )
                chain.append((dof, jnt, int(kind == _HINGE)))
                dof = int(model.dof_parentid[dof])
            chains.append(chain)
        D = max(1, max(len(c) for c in chains))
        W = len(chains)
        dofs = np.full((W, D), -1, dtype=np.int64)
        joints = np.full((W, D), -1, dtype=np.int64)
        hinge = np.zeros((W, D), dtype=np.int8)
        for w, chain in enumerate(chains):
            for d, (dof, jnt, h) in enumerate(chain):
                dofs[w, d], joints[w, d], hinge[w, d] = dof, jnt, h
        used = np.unique(dofs[dofs >= 0]).astype(np.int64)
        arrays = (np.asarray(bodies, dtype=np.int64), dofs, joints, hinge, used)
        for array in arrays:
            array.setflags(write=False)
        return cls(*arrays)

    def apply(self, qfrc, load, xipos, xaxis, xanchor) -> None:
        """Write the loads' generalised forces into ``qfrc``, in place.

        The chains' entries of ``qfrc`` are set to ``J^T F`` (the others are
        left alone), summed wheel by wheel in order, as :func:`add_loads`
        sums them; compiled where numba is used.

        Args:
            qfrc: (n, nv) ``qfrc_applied``.
            load: (n, W) the vertical force on each wheel [N].
            xipos: (n, nbody, 3) the bodies' centres of mass [m].
            xaxis: (n, njnt, 3) the joints' world axes.
            xanchor: (n, njnt, 3) their world anchors [m].
        """
        if AVAILABLE:
            _add_all(qfrc, np.ascontiguousarray(load), xipos, xaxis, xanchor,
                     self.bodies, self.dofs, self.joints, self.hinge,
                     self.chain)  # fmt: skip
            return
        qfrc[:, self.chain] = 0.0
        for w, b in enumerate(self.bodies):
            px, py = xipos[:, b, 0], xipos[:, b, 1]
            on = load[:, w] != 0.0  # a wheel off the ground adds nothing
            for dof, j, hinge in self._links(w):
                a = xaxis[:, j]
                if hinge:
                    anchor = xanchor[:, j]
                    arm = a[:, 0] * (py - anchor[:, 1]) - a[:, 1] * (px - anchor[:, 0])
                else:
                    arm = a[:, 2]
                qfrc[:, dof] += np.where(on, load[:, w] * arm, 0.0)

    def _links(self, w: int):
        """Wheel w's chain, from its own joint up: ``(dof, joint, hinge)``."""
        for d in range(self.dofs.shape[1]):
            if self.dofs[w, d] < 0:
                return
            yield int(self.dofs[w, d]), int(self.joints[w, d]), bool(self.hinge[w, d])

    def move_wrenches(self, qfrc, xfrc, xipos, xaxis, xanchor) -> None:
        """Move the wheel bodies' forces and moments from ``xfrc`` into ``qfrc``.

        For a contact that writes a full wrench at each wheel centre (the
        soil plugin: the load, the drawbar pull and the torque about the
        axle): the chains' entries of ``qfrc`` are set to ``J^T`` of the
        wrenches (a slide gets ``a . F``, a hinge ``a . (r x F) + a . T``,
        r from its anchor to the wheel centre), and the wheel bodies' rows
        of ``xfrc`` are zeroed, so MuJoCo does not project them again.

        Args:
            qfrc: (n, nv) ``qfrc_applied``.
            xfrc: (n, nbody, 6) ``xfrc_applied``.
            xipos: (n, nbody, 3) the bodies' centres of mass [m].
            xaxis: (n, njnt, 3) the joints' world axes.
            xanchor: (n, njnt, 3) their world anchors [m].
        """
        if AVAILABLE:
            _move_all(qfrc, xfrc, xipos, xaxis, xanchor, self.bodies, self.dofs,
                      self.joints, self.hinge, self.chain)  # fmt: skip
            return
        qfrc[:, self.chain] = 0.0
        for w, b in enumerate(self.bodies):
            f, t, p = xfrc[:, b, :3], xfrc[:, b, 3:], xipos[:, b]
            on = np.any(xfrc[:, b] != 0.0, axis=1)  # off the ground: nothing
            for dof, j, hinge in self._links(w):
                a = xaxis[:, j]
                if hinge:
                    r = p - xanchor[:, j]
                    arm = a[:, 0] * (r[:, 1] * f[:, 2] - r[:, 2] * f[:, 1])
                    arm += a[:, 1] * (r[:, 2] * f[:, 0] - r[:, 0] * f[:, 2])
                    arm += a[:, 2] * (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0])
                    arm += a[:, 0] * t[:, 0] + a[:, 1] * t[:, 1] + a[:, 2] * t[:, 2]
                else:
                    arm = a[:, 0] * f[:, 0] + a[:, 1] * f[:, 1] + a[:, 2] * f[:, 2]
                qfrc[:, dof] += np.where(on, arm, 0.0)
        xfrc[:, self.bodies] = 0.0


if lookup.numba is not None:
    numba = lookup.numba

    @numba.njit(cache=True, nogil=True)
    def add_loads(qfrc, load, xipos, xaxis, xanchor, bodies, dofs, joints, hinge,
                  chain):  # fmt: skip
        """One copy's :meth:`LoadJacobian.apply` (compiled; 1-D ``qfrc``, ``load``)."""
        for k in range(chain.size):
            qfrc[chain[k]] = 0.0
        for w in range(bodies.size):
            f = load[w]
            if f == 0.0:
                continue
            b = bodies[w]
            px, py = xipos[b, 0], xipos[b, 1]
            for d in range(dofs.shape[1]):
                dof = dofs[w, d]
                if dof < 0:
                    break
                j = joints[w, d]
                if hinge[w, d]:
                    arm = xaxis[j, 0] * (py - xanchor[j, 1])
                    arm -= xaxis[j, 1] * (px - xanchor[j, 0])
                else:
                    arm = xaxis[j, 2]
                qfrc[dof] += f * arm

    @numba.njit(cache=True, nogil=True)
    def _add_all(qfrc, load, xipos, xaxis, xanchor, bodies, dofs, joints, hinge,
                 chain):  # fmt: skip
        """:func:`add_loads` of every copy: (n, ...) arrays."""
        for c in range(qfrc.shape[0]):
            add_loads(qfrc[c], load[c], xipos[c], xaxis[c], xanchor[c], bodies,
                      dofs, joints, hinge, chain)  # fmt: skip

    @numba.njit(cache=True, nogil=True)
    def _move_all(qfrc, xfrc, xipos, xaxis, xanchor, bodies, dofs, joints, hinge,
                  chain):  # fmt: skip
        """:meth:`LoadJacobian.move_wrenches`, compiled: (n, ...) arrays."""
        for c in range(qfrc.shape[0]):
            for k in range(chain.size):
                qfrc[c, chain[k]] = 0.0
            for w in range(bodies.size):
                b = bodies[w]
                f0, f1, f2 = xfrc[c, b, 0], xfrc[c, b, 1], xfrc[c, b, 2]
                t0, t1, t2 = xfrc[c, b, 3], xfrc[c, b, 4], xfrc[c, b, 5]
                if abs(f0) + abs(f1) + abs(f2) + abs(t0) + abs(t1) + abs(t2) == 0.0:
                    continue  # a wheel off the ground adds nothing
                for d in range(dofs.shape[1]):
                    dof = dofs[w, d]
                    if dof < 0:
                        break
                    j = joints[w, d]
                    a0, a1, a2 = xaxis[c, j, 0], xaxis[c, j, 1], xaxis[c, j, 2]
                    if hinge[w, d]:
                        r0 = xipos[c, b, 0] - xanchor[c, j, 0]
                        r1 = xipos[c, b, 1] - xanchor[c, j, 1]
                        r2 = xipos[c, b, 2] - xanchor[c, j, 2]
                        arm = a0 * (r1 * f2 - r2 * f1)
                        arm += a1 * (r2 * f0 - r0 * f2)
                        arm += a2 * (r0 * f1 - r1 * f0)
                        arm += a0 * t0 + a1 * t1 + a2 * t2
                    else:
                        arm = a0 * f0 + a1 * f1 + a2 * f2
                    qfrc[c, dof] += arm
                for i in range(6):
                    xfrc[c, b, i] = 0.0
