"""``terramech wheel`` and ``terramech sweep``: one wheel, or a range of them.

The columns are the wheel record's
(:meth:`terramech.wheel.state.WheelState.record`), with the units its
outputs declare.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from terramech.errors import InputError
from terramech.wheel.soil import SOIL_NAMES, Soil
from terramech.wheel.solve import solve_load
from terramech.wheel.state import RECORD_UNITS
from terramech.wheel.sweep import SWEEP_VARIABLES, Sweep, sweep
from terramech.wheel.tire import Tire

__all__ = ["WHEEL_FLAGS", "print_table", "register", "units"]

#: The inputs the wheel options set, and their flags (for error messages).
WHEEL_FLAGS = {
    "load": "--load",
    "soil.moisture": "--moisture",
    "tire.slip": "--slip",
    "tire.ground_pressure": "--p-agp",
    "tire.radius": "--radius",
    "tire.width": "--width",
    "tire.rebound_ratio": "--rebound",
}


def _soil(args) -> Soil:
    if args.soil == "michigan-sandy-loam":
        return Soil.michigan_sandy_loam(args.moisture)
    if args.moisture_given:
        raise InputError(
            "--moisture",
            f"applies only to --soil michigan-sandy-loam; got --soil {args.soil}. "
            "Drop --moisture or choose michigan-sandy-loam.",
        )
    return Soil.named(args.soil)


def _tire(args) -> Tire:
    return Tire(
        radius=args.radius,
        width=args.width,
        ground_pressure=args.p_agp,
        slip=args.slip,
        rebound_ratio=args.rebound,
    )


def _print_record(record: dict[str, object]) -> None:
    width = max(map(len, record))
    for key, value in record.items():
        unit = RECORD_UNITS.get(key, "")
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text} {unit}".rstrip())


def print_table(rows: list[dict[str, object]], unit_of: dict[str, str]) -> None:
    """Print rows of values as a right-aligned table, units in the heads."""
    if not rows:
        return
    keys = list(rows[0])
    cells = [
        [f"{r[k]:.5g}" if isinstance(r[k], float) else str(r[k]) for k in keys]
        for r in rows
    ]
    heads = [f"{k} [{unit_of[k]}]" if unit_of.get(k) else k for k in keys]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    print("  ".join(h.rjust(w) for h, w in zip(heads, widths, strict=True)))
    for c in cells:
        print("  ".join(v.rjust(w) for v, w in zip(c, widths, strict=True)))


def units(variable: str) -> dict[str, str]:
    """The units of a sweep's columns: the swept variable's, then the record's."""
    return {**RECORD_UNITS, variable: SWEEP_VARIABLES[variable]}


def _cmd_wheel(args) -> int:
    record = solve_load(args.load, _tire(args), _soil(args)).record()
    if args.json:
        print(json.dumps(record))
    else:
        _print_record(record)
    return 0


def _cmd_sweep(args) -> int:
    if args.num < 2:
        raise InputError(
            "--num", f"must be >= 2; got {args.num}. Give the number of points."
        )
    values = np.linspace(args.start, args.stop, args.num)
    if args.variable == "moisture":  # the swept values set the moisture
        args.flags = {**args.flags, "soil.moisture": "--start/--stop"}
    soil = None if args.variable == "moisture" else _soil(args)
    result: Sweep = sweep(
        args.variable, values, load=args.load, moisture=args.moisture,
        tire=_tire(args), soil=soil,
    )  # fmt: skip
    rows = result.rows()
    if args.json:
        print(json.dumps({"variable": args.variable, "rows": rows}))
    else:
        print_table(rows, units(args.variable))
    if args.plot:
        from terramech.viz.plots import plot_sweep

        plot_sweep(result, args.plot)
        if not args.json:
            print(f"plot written to {args.plot}")
    return 0


def _add_wheel_options(p: argparse.ArgumentParser, *, load_required: bool) -> None:
    p.add_argument(
        "--load", type=float, required=load_required, default=8000.0, metavar="N",
        help="wheel load W [N]" + ("" if load_required else " (default 8000)"),
    )  # fmt: skip
    p.add_argument(
        "--moisture", type=float, default=None, metavar="PCT",
        help="moisture of Michigan sandy loam [%%], 0 to 30 (default 15)",
    )  # fmt: skip
    p.add_argument(
        "--slip", type=float, default=0.2, metavar="I",
        help="slip ratio in [0, 1] (default 0.2)",
    )  # fmt: skip
    p.add_argument(
        "--p-agp", type=float, default=200e3, metavar="PA",
        help="average ground pressure [Pa] (default 200000)",
    )  # fmt: skip
    p.add_argument(
        "--radius", type=float, default=0.5, metavar="M",
        help="tire radius [m] (default 0.5)",
    )  # fmt: skip
    p.add_argument(
        "--width", type=float, default=0.15, metavar="M",
        help="tire width [m] (default 0.15)",
    )  # fmt: skip
    p.add_argument(
        "--rebound", type=float, default=0.0, metavar="L",
        help="soil rebound ratio in [0, 1] (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--soil", choices=SOIL_NAMES, default="michigan-sandy-loam",
        help="soil (default michigan-sandy-loam)",
    )  # fmt: skip
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (SI units)"
    )
    p.set_defaults(flags=WHEEL_FLAGS, wheel_options=True)


def register(subparsers) -> None:
    """Add ``wheel`` and ``sweep`` to the top-level subparsers."""
    p = subparsers.add_parser(
        "wheel",
        help="one wheel for a given load: mode, sinkage, forces, torque",
        description="The single-wheel calculation for a given load.",
    )
    _add_wheel_options(p, load_required=True)
    p.set_defaults(func=_cmd_wheel)

    p = subparsers.add_parser(
        "sweep",
        help="one wheel over a range of slip, load or moisture",
        description="Evaluate one wheel over a range of one variable; print a table "
        "and optionally save a plot.",
    )
    p.add_argument("variable", choices=list(SWEEP_VARIABLES), help="what to vary")
    p.add_argument(
        "--start", type=float, required=True, help="first value (SI; moisture in %%)"
    )
    p.add_argument("--stop", type=float, required=True, help="last value")
    p.add_argument("--num", type=int, default=21, help="number of values (default 21)")
    p.add_argument("--plot", metavar="FILE.png", help="save a plot to this PNG")
    _add_wheel_options(p, load_required=False)
    p.set_defaults(func=_cmd_sweep)
