"""The paper's real-time power management (section POWER MANAGEMENT ALGORITHM, eqs. 8-10).

At each decision instant (default 10 Hz):

* **Traction** (accelerating or cruising, engine running): the engine has one strategy,
  the driver's request ``T_drv``; the ISA five: motor 100 % / 50 %, off, generator 50 % /
  100 %, where 100 % is the largest torque the machine curve and the battery limits at
  the present speed and SOC allow (eqs. 4, 5).  The payoff of ISA strategy ``j`` is the
  engine BSFC at the resulting engine torque ``T_e = T_drv - T_j`` and the present speed
  (eq. 9; torque and power differ only by the common speed factor), infeasible points
  (``T_e <= 0`` or above the available full-load torque) excluded; the lowest wins
  (eq. 10).  When nothing is feasible because the request exceeds what the engine
  can give now (boost lag), the motor gives its 100 % (isasim choice).  Motor strategies propose zero at SOC <= ``soc_min``, generator strategies
  at SOC >= ``soc_max`` (the 35-85 % window).
* **Braking**: the ISA absorbs the most braking torque its limits allow, up to the
  driver's braking request reflected to the crank; the loop's friction brakes take the
  rest.  No regeneration at SOC >= ``soc_max``, and none once the engine speed has
  fallen to ``regen_min_speed_ratio`` x idle: below that the idle governor would fuel
  the engine to carry the generator, which is charging from fuel, not regeneration.
* **Shut-off**: the engine stops when the vehicle is at rest with the brake held, and
  is restarted by the ISA when the driver asks to move.
* Ablation switches ``shutoff``, ``regen``, ``load_point`` turn each function off
  (``load_point`` off = the ISA is "off" whenever the vehicle is not braking).

isasim additions, needed because the hybrid carries the electrical accessory load on
its battery (SPEC 5; the paper is silent on it): at SOC <= ``soc_min`` the ISA generates
at least the torque that carries the electrical load (``sustain charge``), and the
engine is not shut off unless SOC > ``soc_min + shutoff_soc_margin``; a stopped engine
is restarted when SOC falls to ``soc_min``.  Without these the electrical load would
drain the pack below the window.
"""
from dataclasses import dataclass
from typing import NamedTuple

from .._jit import jit
from ..errors import InputError
from ..components.engine import bsfc_jit


class PaperParams(NamedTuple):
    soc_min: float
    soc_max: float
    shutoff: float           # 1.0 on, 0.0 off
    regen: float
    load_point: float
    shutoff_soc_margin: float
    regen_min_speed_ratio: float


@jit
def decide_paper(sp, ep, soc, w_e, t_driver, t_full, t_mot_max, t_gen_max, braking, t_brake_crank,
                 standstill, wants_to_move, engine_running, t_sustain):
    low = soc <= sp.soc_min
    high = soc >= sp.soc_max
    # --- engine shut-off and restart
    if not engine_running:
        if wants_to_move or low or not standstill or sp.shutoff == 0.0:
            return 0.0, True, 6
        return 0.0, False, 4
    if standstill and not wants_to_move and sp.shutoff != 0.0 and soc > sp.soc_min + sp.shutoff_soc_margin:
        return 0.0, False, 4
    # --- braking: ISA absorbs what its limits allow, while the engine is unfuelled
    if braking:
        overrun = w_e > sp.regen_min_speed_ratio * ep.idle_speed_rad_s
        if sp.regen != 0.0 and not high and t_brake_crank > 0.0 and overrun:
            t = min(t_gen_max, t_brake_crank)
            if low and t < t_sustain:
                t = min(t_gen_max, t_sustain)
            return -t, True, 3
        if low:
            return -min(t_gen_max, t_sustain), True, 5
        return 0.0, True, 0
    # --- traction: the payoff matrix (one engine strategy x five ISA strategies)
    t_mot = 0.0 if low else t_mot_max
    t_gen = 0.0 if high else t_gen_max
    best_mode = 0
    best_t = 0.0
    if sp.load_point != 0.0 and t_driver > 0.0:
        best = bsfc_jit(ep, w_e, t_driver) if t_driver <= t_full else 1e300
        for mode in (2, 1, -1, -2):
            if mode == 2:
                t_isa = t_mot
            elif mode == 1:
                t_isa = 0.5 * t_mot
            elif mode == -1:
                t_isa = -0.5 * t_gen
            else:
                t_isa = -t_gen
            t_e = t_driver - t_isa
            if t_isa == 0.0 or t_e <= 0.0 or t_e > t_full:
                continue
            a = bsfc_jit(ep, w_e, t_e)
            if a < best:
                best = a
                best_mode = mode
                best_t = t_isa
        if best == 1e300 and t_mot > 0.0:
            # nothing feasible: the request exceeds what the engine can give now (turbo lag);
            # the ISA fills what it can
            best_mode = 2
            best_t = t_mot
    if low and best_t > -t_sustain:
        return -min(t_gen_max, t_sustain), True, 5
    return best_t, True, best_mode


@dataclass(frozen=True)
class PaperStrategy:
    """The paper's strategy with its three functions, each of which can be switched off."""

    shutoff: bool = True
    regen: bool = True
    load_point: bool = True
    soc_min: float = 0.35
    soc_max: float = 0.85
    decision_rate_hz: float = 10.0
    shutoff_soc_margin: float = 0.02
    regen_min_speed_ratio: float = 1.1

    name = "paper"
    decide = staticmethod(decide_paper)

    def __post_init__(self):
        if not 0.0 <= self.soc_min < self.soc_max <= 1.0:
            raise InputError(f"PaperStrategy: soc_min = {self.soc_min}, soc_max = {self.soc_max}: "
                             "need 0 <= soc_min < soc_max <= 1")
        if not 0.1 <= self.decision_rate_hz <= 1000.0:
            raise InputError(f"PaperStrategy: decision_rate_hz = {self.decision_rate_hz}: expected 0.1 to 1000 Hz")
        if not 0.0 <= self.shutoff_soc_margin < self.soc_max - self.soc_min:
            raise InputError(f"PaperStrategy: shutoff_soc_margin = {self.shutoff_soc_margin}: "
                             "expected from 0 to the width of the SOC window")

    @property
    def decision_period_s(self):
        return 1.0 / self.decision_rate_hz

    def params(self):
        return PaperParams(self.soc_min, self.soc_max, float(self.shutoff), float(self.regen),
                           float(self.load_point), self.shutoff_soc_margin, self.regen_min_speed_ratio)

    def describe(self):
        return {"strategy": self.name, "shutoff": self.shutoff, "regen": self.regen,
                "load_point": self.load_point, "soc_window": [self.soc_min, self.soc_max],
                "decision_rate_hz": self.decision_rate_hz}
