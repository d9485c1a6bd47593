"""A rule-based baseline: load-following engine, SOC thermostat for the ISA's charging.

At each traction decision (engine running, not braking, driver torque ``T_drv > 0``):

* **Load following**: the engine gives what the driver asks less the ISA's torque;
  the ISA does not shift the load point to chase BSFC.
* **Thermostat** (``state[2]``, the charging latch): charging switches on when the SOC
  falls to ``band_low`` and off when it reaches ``band_high``.  While on, the ISA
  generates the torque whose electrical output is the electrical load plus
  ``charge_power_W`` at the battery terminals (``omega |T| eta(T, omega) = P_load +
  P_charge``, eq. 6, :func:`isasim.components.isa.generator_torque_limit`), inside the generator
  limit and so that the engine torque ``T_drv + |T|`` stays within the available full
  load.  While off, the battery carries the electrical load (the SOC drifts down).
* **Motor assist**: above ``assist_fraction`` of the available full-load torque the motor
  supplies the excess ``T_drv - assist_fraction T_full`` (inside its limit), unless the
  thermostat is charging; a request the engine cannot give now (turbo lag) is filled
  by the motor in any case.

Shut-off at rest, restart, regeneration while braking and the window floor's sustain
charge are the paper's (:func:`isasim.strategies.paper.stop_start_and_braking`).
Units: W, N*m, SOC in 0-1.
"""
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..errors import InputError
from ..components.isa import generator_torque_limit
from .ecms import MODE_MOTOR
from .paper import load_torque, stop_start_and_braking, window_edges
from .shared import SHARED_PARAM_FIELDS, PaperFunctions

MODE_THERMOSTAT = 9     # the thermostat's charging torque


RuleParams = NamedTuple("RuleParams", [
    *SHARED_PARAM_FIELDS,
    ("band_low", float),          # thermostat: charging on at or below [-]
    ("band_high", float),         # ... off at or above [-]
    ("charge_power_W", float),    # terminal charging power while on, on top of the electrical load [W]
    ("assist_fraction", float)])  # motor assist above this fraction of the available full-load torque [-]


@jit
def decide_rule_based(sp, comp, x, state):
    """The rule-based baseline (module docstring)."""
    if x.soc <= sp.band_low:
        state[2] = 1.0
    elif x.soc >= sp.band_high:
        state[2] = 0.0
    charging = state[2] != 0.0
    low, high = window_edges(sp, x.soc, state)
    t_sustain = load_torque(comp.isa, x, sp.sustain_factor) if low else 0.0
    handled, t_isa, on, mode = stop_start_and_braking(sp, comp.engine, x, low, high, t_sustain)
    if handled:
        return t_isa, on, mode
    t_drv = x.driver_torque_Nm
    t_full = x.full_load_torque_Nm
    t = 0.0
    mode = 0
    if t_drv > 0.0:
        if charging and not high:
            p_target = x.electrical_load_W + sp.charge_power_W
            t_gen = generator_torque_limit(comp.isa, x.isa_speed_rad_s, p_target) * comp.isa.ratio
            t_gen = min(t_gen, x.generator_torque_max_Nm, max(0.0, t_full - t_drv))
            if t_gen > 0.0:
                t = -t_gen
                mode = MODE_THERMOSTAT
        t_mot = 0.0 if low else x.motor_torque_max_Nm
        if t_drv > t_full:
            t = min(t_mot, t_drv - t_full)
            mode = MODE_MOTOR
        elif not charging and t_drv > sp.assist_fraction * t_full:
            t = min(t_mot, t_drv - sp.assist_fraction * t_full)
            mode = MODE_MOTOR
    if low and t > -t_sustain:
        return -min(x.generator_torque_max_Nm, t_sustain), True, 5
    return t, True, mode


@dataclass(frozen=True)
class RuleStrategy(PaperFunctions):
    """Load-following engine with a SOC thermostat for the ISA's charging (module docstring); shut-off,
    regeneration and the sustain charge are the paper's (:class:`~isasim.strategies.shared.PaperFunctions`)."""

    band_low: float = 0.45
    band_high: float = 0.55
    charge_power_W: float = 3000.0
    assist_fraction: float = 0.9

    name = "rule"
    decide = staticmethod(decide_rule_based)

    def __post_init__(self):
        self.check_shared()
        if not 0.0 < self.band_low < self.band_high < 1.0:
            raise InputError(f"RuleStrategy: band [{self.band_low}, {self.band_high}]: "
                             "need 0 < band_low < band_high < 1")
        if not 0.0 <= self.charge_power_W <= 1e6:
            raise InputError(f"RuleStrategy: charge_power_W = {self.charge_power_W}: expected 0 to 1e6 W")
        if not 0.0 < self.assist_fraction <= 1.0:
            raise InputError(f"RuleStrategy: assist_fraction = {self.assist_fraction}: expected (0, 1]")

    def window(self, vehicle) -> tuple[float, float]:
        """The SOC window on ``vehicle``; the thermostat band must lie inside it."""
        lo, hi = super().window(vehicle)
        if not lo < self.band_low < self.band_high < hi:
            raise InputError(f"RuleStrategy: thermostat band [{self.band_low:g}, {self.band_high:g}] must lie "
                             f"inside the SOC window ({lo:g}, {hi:g})")
        return lo, hi

    def params(self, vehicle):
        return RuleParams(*self.shared_params(vehicle), self.band_low, self.band_high, self.charge_power_W,
                          self.assist_fraction)

    def initial_state(self, vehicle):
        return np.zeros(3)      # hysteresis latches (high, low), thermostat latch (1: charging)

    def describe(self):
        return {"strategy": self.name, "band": [self.band_low, self.band_high],
                "charge_power_W": self.charge_power_W, "assist_fraction": self.assist_fraction,
                **self.describe_shared()}
