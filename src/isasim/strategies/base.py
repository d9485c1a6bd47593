"""The strategy contract, and the strategy of a conventional truck (no ISA).

``decide(sp, ep, soc, w_e, t_driver, t_full, t_mot_max, t_gen_max, braking, t_brake_crank,
standstill, wants_to_move, engine_running, t_sustain) -> (t_isa_cmd, engine_on, mode)``

Inputs (SI; torques at the crankshaft, positive driving):

* ``sp``: the strategy's parameters (its ``params()``); ``ep``: the engine parameters;
* ``soc`` [-]; ``w_e`` engine speed [rad/s];
* ``t_driver``: the driver's torque request, the brake torque the engine would give at
  the driver's accelerator (paper: the driver's power request ``t_driver * w_e``);
* ``t_full``: the most brake torque the engine can give now (full load, boost limit);
* ``t_mot_max`` / ``t_gen_max``: the largest motor / generator torque magnitude that the
  ISA curve and the battery's discharge / charge power limits allow now (eqs. 4, 5);
* ``braking`` (bool) and ``t_brake_crank``: the driver's friction-brake request
  reflected to the crankshaft [N*m, >= 0];
* ``standstill`` (bool): stopped with the brake held; ``wants_to_move`` (bool): the
  driver is about to release the brake (the schedule ahead is moving);
* ``engine_running`` (bool); ``t_sustain`` [N*m]: generator torque that would carry the
  electrical accessory load at this speed.

Outputs: ISA torque command [N*m] (positive motor, negative generator; the loop applies
the ISA's lag), whether the engine should run, and a mode code for the time series
(:data:`MODES`).  The engine then makes ``t_driver - t_isa``.
"""
from typing import NamedTuple

from .._jit import jit

MODES = {0: "off", 1: "motor 50 %", 2: "motor 100 %", -1: "generator 50 %", -2: "generator 100 %",
         3: "regeneration", 4: "engine off", 5: "sustain charge", 6: "cranking"}


class NoParams(NamedTuple):
    unused: float


@jit
def decide_none(sp, ep, soc, w_e, t_driver, t_full, t_mot_max, t_gen_max, braking, t_brake_crank,
                standstill, wants_to_move, engine_running, t_sustain):
    """Conventional truck: no ISA, the engine always runs."""
    return 0.0, True, 0


class NoStrategy:
    """The conventional powertrain's (non-)strategy: the ISA does nothing, the engine runs."""

    name = "none"
    decision_period_s = 0.1
    decide = staticmethod(decide_none)

    def params(self):
        return NoParams(0.0)

    def describe(self):
        return {"strategy": self.name}
