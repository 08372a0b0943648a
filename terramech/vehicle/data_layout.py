"""Where MuJoCo keeps the fields a compiled callback reads, found at run time.

A C callback gets MuJoCo's ``mjModel*`` and ``mjData*`` and nothing else:
to read the wheel positions and write the tire forces it needs the byte
offsets of the pointer fields in ``mjData`` (``qpos``, ``qvel``, ``xipos``,
``xfrc_applied``, ``qfrc_applied``, ``userdata``), of the warning counters
and of ``mjModel.nuserdata``. They change between MuJoCo versions (the
structs grow), so they are not written down here: :func:`layout` finds them
in this process's MuJoCo by looking for known values in two small models of
different sizes, and refuses (:class:`~terramech.errors.InputError`) unless
every offset is found once and agrees between the two.
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco.introspect import structs

from terramech.errors import InputError

__all__ = ["POINTER_FIELDS", "Layout", "layout"]

#: The ``mjData`` pointer fields a callback reads.
POINTER_FIELDS = (
    "qpos", "qvel", "xipos", "xaxis", "xanchor", "qfrc_applied", "userdata",
)  # fmt: skip

# Two probe models: distinct sizes make every looked-for value unique.
_PROBE = """<mujoco><size nuserdata="{nud}"/><worldbody>{bodies}</worldbody></mujoco>"""
_BODY = '<body pos="0 0 {z}"><joint type="slide"/><geom size=".1" mass="1"/></body>'
_LIMIT = 1 << 20  # bytes: a bound; the scan stops where the last field is


@dataclass(frozen=True)
class Layout:
    """Byte offsets in MuJoCo's structs, for one MuJoCo build.

    Attributes:
        data: (name, offset) of each :data:`POINTER_FIELDS` pointer in
            ``mjData`` (:meth:`offset` reads it).
        warning: offset of ``mjData.warning`` (``mjNWARNING`` pairs of int32
            ``lastinfo, number``).
        n_warning: ``mjNWARNING``.
        nuserdata: offset of ``mjModel.nuserdata`` (read as int32).
        version: ``mujoco.__version__`` it was found in.
    """

    data: tuple
    warning: int
    n_warning: int
    nuserdata: int
    version: str

    def offset(self, name: str) -> int:
        """The offset of the ``mjData`` pointer ``name`` [bytes]."""
        return dict(self.data)[name]


def _probe(n_bodies: int, nud: int):
    xml = _PROBE.format(
        nud=nud, bodies="".join(_BODY.format(z=i) for i in range(n_bodies))
    )
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model)


def _scan(address: int, targets: dict, dtype, limit: int, what: str) -> dict:
    """Offsets of ``targets`` (name -> value) in memory at ``address``.

    Reads forward a page at a time and stops as soon as every value is seen
    (the fields lie inside the struct, so nothing past it is read unless
    one is missing). Each value must occur once in the bytes read by then.
    """
    found: dict = {}
    chunk = 4096
    for start in range(0, limit, chunk):
        words = np.ctypeslib.as_array(
            (ctypes.c_char * chunk).from_address(address + start)
        ).view(dtype)
        for name, value in targets.items():
            for hit in np.flatnonzero(words == value):
                found.setdefault(name, []).append(start + int(hit) * words.itemsize)
        if len(found) == len(targets):
            break
    for name in targets:
        hits = found.get(name, [])
        if len(hits) != 1:
            raise InputError(
                "mujoco",
                f"{mujoco.__version__}: {what}.{name} was found {len(hits)} times, "
                "not once, so the compiled callback cannot read it. Run with "
                "TERRAMECH_NUMBA=0 (the coupling in Python) and report this MuJoCo "
                "version.",
            )
    return {name: found[name][0] for name in targets}


def _offsets(n_bodies: int, nud: int) -> tuple:
    """The offsets in a probe model of ``n_bodies`` bodies and ``nud`` user data.

    The pointers of mjData follow one another from ``buffer`` on (8-byte
    words, in the order ``mujoco.introspect`` lists them): one of them found
    by its value places all, and each is then checked against its value (a
    zero-size array shares its pointer with the next, so values alone are
    ambiguous).
    """
    model, data = _probe(n_bodies, nud)
    names = [f.name for f in structs.STRUCTS["mjData"].fields]
    anchor = "xipos"
    found = _scan(
        data._address, {anchor: data.xipos.ctypes.data}, np.uint64, _LIMIT, "mjData"
    )[anchor]
    words = (ctypes.c_uint64 * 1).from_address
    data_offsets = {}
    for name in POINTER_FIELDS:
        offset = found + 8 * (names.index(name) - names.index(anchor))
        if words(data._address + offset)[0] != getattr(data, name).ctypes.data:
            raise InputError(
                "mujoco",
                f"{mujoco.__version__}: mjData.{name} is not where the field order "
                "puts it, so the compiled callback cannot read it. Run with "
                "TERRAMECH_NUMBA=0 (the coupling in Python) and report this version.",
            )
        data_offsets[name] = offset
    warning = np.asarray(data.warning.number).ctypes.data - data._address - 4
    sizes = _scan(model._address, {"nuserdata": nud}, np.int32, 1 << 14, "mjModel")
    return data_offsets, int(warning), len(data.warning), sizes["nuserdata"]


@functools.cache
def layout() -> Layout:
    """The offsets in this process's MuJoCo, found once and checked.

    Raises:
        terramech.errors.InputError: an offset not found once, or two probes
            that disagree (a MuJoCo build this cannot read).
    """
    a = _offsets(3, 37)
    b = _offsets(5, 41)
    if a != b:
        raise InputError(
            "mujoco",
            f"{mujoco.__version__}: the offsets of its struct fields differ between "
            "two models, so the compiled callback cannot read them. Run with "
            "TERRAMECH_NUMBA=0 (the coupling in Python) and report this version.",
        )
    return Layout(
        data=tuple(a[0].items()), warning=a[1], n_warning=a[2], nuserdata=a[3],
        version=mujoco.__version__,
    )  # fmt: skip
