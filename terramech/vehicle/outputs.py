"""The catalogue of everything a car run records, derived from the declarations.

Each output is declared once, on the field that holds it: the car's on
:class:`~terramech.vehicle.result.CarResult`, the wheels' on
:class:`~terramech.wheel.state.WheelState` (see
:func:`terramech.fields.output`). :data:`OUTPUTS` collects them in results
order; the results files, the study statistics, the plots and the replays
read it. The integer fields (``mode``, ``status``, ``converged``) are flags,
written by the results files with their CF flag meanings.

>>> OUTPUTS["wheel_load"].field, OUTPUTS["wheel_load"].units, OUTPUTS["roll"].per_wheel
('load', 'N', False)
"""

from __future__ import annotations

from terramech.fields import Output, outputs
from terramech.vehicle.params import WHEELS
from terramech.vehicle.result import CarResult
from terramech.wheel.state import WheelState

__all__ = ["OUTPUTS", "STATISTICS", "WHEEL_LABELS", "WHEEL_OUTPUTS"]

#: Labels of the ``wheel`` dimension, in the order of every (..., 4) array.
WHEEL_LABELS: tuple[str, ...] = tuple(name.upper() for name in WHEELS)

#: The recorded wheel outputs, by results name.
WHEEL_OUTPUTS: dict[str, Output] = {
    o.name: o for o in outputs(WheelState) if o.recorded
}

#: Every recorded float output of a run, by results name: the car's, then
#: the wheels'.
OUTPUTS: dict[str, Output] = {
    **{o.name: o for o in outputs(CarResult)},
    **WHEEL_OUTPUTS,
}

#: The outputs a study reports statistics of (mean, std, accuracy).
STATISTICS: dict[str, Output] = {k: o for k, o in OUTPUTS.items() if o.statistics}
