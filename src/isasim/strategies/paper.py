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
  rest (blended: friction = demand - what the regenerative torque delivers at the
  wheels).  No regeneration at SOC >= ``soc_max``, and only while the wheels overrun
  the engine without fuel.  The idle governor fuels the engine only below idle (above
  it its speed error is negative and, at zero demand, the fuel is cut), so the rule is
  ``omega_e > omega_idle`` and, with the converter open, a cap on the torque::

      T_regen = min(T_gen,max, T_brake)                                     locked
      T_regen = min(T_gen,max, T_brake, J_e (omega_e - omega_idle) / (2 tau_d))   open

  Locked, the crank turns with the wheels and the generator cannot pull it below
  them.  Open, the generator slows a crank the fluid does not fully carry; the cap lets
  it take, even if the fluid carried none of its torque, at most half of the engine's
  speed margin above idle in one decision period ``tau_d`` (crank inertia ``J_e``, ISA
  rotor included), so the engine is still above idle, unfuelled, at the next decision,
  and the crank settles where the fluid carries drag plus generator (a load that falls
  with the margin is stable; a switch at a fixed speed made a 10 Hz limit cycle).
  Regenerative energy is counted by the loop only while braking with zero fuel.
* **Shut-off**: the engine stops when the vehicle is at rest with the brake held, and
  is restarted by the ISA when the driver asks to move.
* Ablation switches ``shutoff``, ``regen``, ``load_point`` turn each function off.
  ``load_point`` off makes the ISA a plain alternator (**alternator mode**): whenever the
  engine runs it generates the torque whose electrical output carries the electrical
  load, ``omega |T| eta(T, omega) = P_elec`` (:func:`alternator_torque`), at any SOC,
  and never shifts the engine's load point otherwise; shut-off and regeneration are
  unchanged (regeneration absorbs more than that torque when it can).  So the battery
  sees only the engine-off load, cranking and regeneration, which is what switching off
  load-point shifting alone should leave.  ``alternator_load_factor`` (default 1) lets
  it carry a multiple of the load: the charge-correction rate of Table 3 is fitted to
  runs at several factors (isasim.simulation.ablation).

isasim additions, needed because the hybrid carries the electrical accessory load on
its battery (SPEC 5; the paper is silent on it): at SOC <= ``soc_min`` the ISA generates
at least the torque that carries ``sustain_factor`` x the electrical load (``sustain
charge``), and the engine is not shut off unless SOC > ``soc_min + shutoff_soc_margin``;
a stopped engine is restarted when SOC falls to ``soc_min``.  Without these the
electrical load would drain the pack below the window.  Regeneration needs the vehicle
to move faster than ``regen_min_speed_m_s``: below it the brake request is holding the
truck, not slowing it.

Hysteresis at the window edges (``soc_hysteresis`` = h, default 0: the paper's rule has
none): once the SOC reaches ``soc_max`` the generator strategies stay forbidden until it
has fallen to ``soc_max - h``; once it reaches ``soc_min`` the motor stays forbidden, the
sustain charge stays on and the engine is not shut off until it has risen to
``soc_min + h``.  The two latches are the strategy's state (``state[0]`` high,
``state[1]`` low).  With h = 0 the rule is the paper's, evaluated afresh at every decision.

The window: ``soc_min`` / ``soc_max`` default to the battery's (the vehicle file's
``[battery] soc_min``, ``soc_max``, the paper's 35-85 %); a narrower window may be given,
and ``simulate`` refuses one that does not lie inside the battery's.
"""
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..errors import InputError
from ..components.engine import bsfc_jit
from ..components.isa import generator_torque_limit
from .base import check_option_types


class PaperParams(NamedTuple):
    soc_min: float
    soc_max: float
    shutoff: float           # 1.0 on, 0.0 off
    regen: float
    load_point: float
    shutoff_soc_margin: float
    decision_period_s: float
    regen_min_speed_m_s: float
    sustain_factor: float
    soc_hysteresis: float
    alternator_load_factor: float


MODE_ALTERNATOR = 7      # alternator mode: the ISA carries the electrical load (load_point off)


@jit
def load_torque(pi, x, factor):
    """Generator torque magnitude [N*m] on the crank whose electrical output is ``factor`` x the
    electrical load (``omega |T| eta = factor P_elec``, eq. 6), inside the generator limit of the
    ISA ``pi`` (its record); 0 with the engine stopped."""
    if x.engine_speed_rad_s <= 1.0 or x.electrical_load_W <= 0.0:
        return 0.0
    t = generator_torque_limit(pi, x.isa_speed_rad_s, factor * x.electrical_load_W) * pi.ratio
    return min(x.generator_torque_max_Nm, t)


@jit
def sustain_torque(sp, pi, x):
    """Generator torque magnitude [N*m] of the sustain charge (the caller applies it at the
    window's floor): ``sustain_factor`` x the electrical load, or in alternator mode the
    alternator's own torque (it never shifts load)."""
    factor = sp.alternator_load_factor if sp.load_point == 0.0 else sp.sustain_factor
    return load_torque(pi, x, factor)            # (= alternator_torque in alternator mode)


@jit
def alternator_torque(sp, pi, x):
    """Alternator mode's generator torque magnitude [N*m]: ``alternator_load_factor`` x the load."""
    return load_torque(pi, x, sp.alternator_load_factor)


@jit
def window_edges(sp, soc, state):
    """``(low, high)``: whether the SOC is at the window's floor / ceiling, with the hysteresis
    latches in ``state`` (``state[0]`` high, ``state[1]`` low) when ``soc_hysteresis`` > 0."""
    h = sp.soc_hysteresis
    if h <= 0.0:
        return soc <= sp.soc_min, soc >= sp.soc_max
    if soc >= sp.soc_max:
        state[0] = 1.0
    elif soc <= sp.soc_max - h:
        state[0] = 0.0
    if soc <= sp.soc_min:
        state[1] = 1.0
    elif soc >= sp.soc_min + h:
        state[1] = 0.0
    return state[1] != 0.0, state[0] != 0.0


@jit
def decide_paper(sp, comp, x, state):
    """The paper's rule (module docstring); in alternator mode the ISA's generator torque is never
    less than the alternator's while the engine runs.

    Its helpers take the engine's and the ISA's records, not ``comp``: numba counts the references
    of every array of a record a function receives (``comp`` holds 13), at each decision; about
    1 % of the hybrid's loop (issue 12)."""
    ep, pi = comp.engine, comp.isa
    low, high = window_edges(sp, x.soc, state)
    t_isa, on, mode = decide_rule(sp, ep, pi, x, low, high)
    if sp.load_point == 0.0 and on and x.engine_running:
        t_alt = alternator_torque(sp, pi, x)
        if t_isa > -t_alt or mode == 5:       # (the sustain charge is the alternator's torque here)
            return -t_alt, on, MODE_ALTERNATOR
    return t_isa, on, mode


@jit
def stop_start_and_braking(sp, ep, x, low, high, t_sustain):
    """The paper's engine shut-off / restart and braking (regeneration) rules, shared by every
    strategy that keeps them (module docstring): ``(handled, t_isa, engine_on, mode)``; ``ep`` is
    the engine's record.

    ``handled`` False means the instant is traction with the engine running: the caller
    chooses the ISA torque.  ``sp`` needs ``shutoff``, ``regen``, ``soc_min``,
    ``shutoff_soc_margin``, ``decision_period_s``, ``regen_min_speed_m_s``; ``low`` /
    ``high`` are the window edges (:func:`window_edges`), ``t_sustain`` the sustain-charge
    generator torque magnitude [N*m] (0 unless ``low``)."""
    idle, inertia = ep.idle_speed_rad_s, ep.inertia_kgm2     # (fields first: see isasim/_jit.py)
    soc = x.soc
    t_gen_max = x.generator_torque_max_Nm
    # --- engine shut-off and restart
    if not x.engine_running:
        if x.wants_to_move or low or not x.standstill or sp.shutoff == 0.0:
            return True, 0.0, True, 6
        return True, 0.0, False, 4
    if x.standstill and not x.wants_to_move and sp.shutoff != 0.0 and not low \
            and soc > sp.soc_min + sp.shutoff_soc_margin:
        return True, 0.0, False, 4
    # --- braking: ISA absorbs what its limits allow, while the engine is unfuelled
    if x.braking:
        margin = x.engine_speed_rad_s - idle
        t = min(t_gen_max, x.brake_torque_request_Nm)
        if not x.converter_locked:
            t = min(t, inertia * margin / (2.0 * sp.decision_period_s))
        overrun = margin > 0.0
        slowing = x.speed_m_s > sp.regen_min_speed_m_s
        if sp.regen != 0.0 and not high and x.brake_torque_request_Nm > 0.0 and slowing and overrun:
            if low and t < t_sustain:
                t = min(t_gen_max, t_sustain)
            return True, -t, True, 3
        if low:
            return True, -min(t_gen_max, t_sustain), True, 5
        return True, 0.0, True, 0
    return False, 0.0, True, 0


@jit
def decide_rule(sp, ep, pi, x, low, high):
    t_sustain = sustain_torque(sp, pi, x) if low else 0.0
    t_gen_max = x.generator_torque_max_Nm
    handled, t_isa, on, mode = stop_start_and_braking(sp, ep, x, low, high, t_sustain)
    if handled:
        return t_isa, on, mode
    # --- traction: the payoff matrix (one engine strategy x five ISA strategies)
    t_driver = x.driver_torque_Nm
    t_full = x.full_load_torque_Nm
    w_e = x.engine_speed_rad_s
    t_mot = 0.0 if low else x.motor_torque_max_Nm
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


def strategy_window(label, vehicle, soc_min, soc_max, shutoff_soc_margin, soc_hysteresis) -> tuple[float, float]:
    """A strategy's SOC window ``(soc_min, soc_max)`` on ``vehicle``: its own (None: the battery's).

    Raises :class:`InputError` (naming ``label``) if it does not lie inside the battery's
    window or the shut-off margin or the hysteresis does not fit inside it.
    """
    bat = vehicle.battery
    lo = bat.soc_min if soc_min is None else soc_min
    hi = bat.soc_max if soc_max is None else soc_max
    if not lo < hi:
        raise InputError(f"{label}: soc_min = {lo:g} must be below soc_max = {hi:g} (one of them is "
                         f"the battery's, [battery] soc_min, soc_max of {vehicle.name})")
    if not bat.soc_min <= lo < hi <= bat.soc_max:
        raise InputError(f"{label}: SOC window [{lo:g}, {hi:g}] must lie inside the battery's "
                         f"[{bat.soc_min:g}, {bat.soc_max:g}] ({vehicle.name}: [battery] soc_min, soc_max)")
    if not 0.0 <= shutoff_soc_margin < hi - lo:
        raise InputError(f"{label}: shutoff_soc_margin = {shutoff_soc_margin}: "
                         f"expected from 0 to the width of the SOC window ({hi - lo:g})")
    if not soc_hysteresis <= 0.5 * (hi - lo):
        raise InputError(f"{label}: soc_hysteresis = {soc_hysteresis}: expected at most half "
                         f"the width of the SOC window ({0.5 * (hi - lo):g})")
    return lo, hi


def check_shared_settings(strategy) -> None:
    """InputError unless every option of ``strategy`` (the paper's or one that keeps its functions,
    :mod:`.shared`) is of its annotated type (:func:`~isasim.strategies.base.check_option_types`) and
    the decision rate, the regeneration speed gate, the sustain factor and the SOC hysteresis are in
    range (the hysteresis is also checked against the window's width, :func:`strategy_window`)."""
    check_option_types(strategy)
    label = type(strategy).__name__
    if not 0.1 <= strategy.decision_rate_hz <= 1000.0:
        raise InputError(f"{label}: decision_rate_hz = {strategy.decision_rate_hz}: expected 0.1 to 1000 Hz")
    if not 0.0 <= strategy.regen_min_speed_m_s <= 10.0:
        raise InputError(f"{label}: regen_min_speed_m_s = {strategy.regen_min_speed_m_s}: expected 0 to 10 m/s")
    if not 1.0 <= strategy.sustain_factor <= 5.0:
        raise InputError(f"{label}: sustain_factor = {strategy.sustain_factor}: expected 1 to 5")
    if not 0.0 <= strategy.soc_hysteresis <= 0.5:
        raise InputError(f"{label}: soc_hysteresis = {strategy.soc_hysteresis}: expected 0 to 0.5")


@dataclass(frozen=True)
class PaperStrategy:
    """The paper's strategy with its three functions, each of which can be switched off."""

    shutoff: bool = True
    regen: bool = True
    load_point: bool = True
    soc_min: float | None = None          # None: the battery's (vehicle file)
    soc_max: float | None = None
    decision_rate_hz: float = 10.0
    shutoff_soc_margin: float = 0.02
    regen_min_speed_m_s: float = 0.5
    sustain_factor: float = 1.1
    soc_hysteresis: float = 0.0           # off: the paper's rule has none
    alternator_load_factor: float = 1.0   # alternator mode (load_point off): multiple of the load carried

    name = "paper"
    decide = staticmethod(decide_paper)

    def __post_init__(self):
        check_shared_settings(self)
        lo = 0.0 if self.soc_min is None else self.soc_min
        hi = 1.0 if self.soc_max is None else self.soc_max
        if not 0.0 <= lo < hi <= 1.0:
            raise InputError(f"PaperStrategy: soc_min = {self.soc_min}, soc_max = {self.soc_max}: "
                             "need 0 <= soc_min < soc_max <= 1")
        if not 0.0 <= self.alternator_load_factor <= 5.0:
            raise InputError(f"PaperStrategy: alternator_load_factor = {self.alternator_load_factor}: "
                             "expected 0 to 5")

    def window(self, vehicle) -> tuple[float, float]:
        """The SOC window ``(soc_min, soc_max)`` on ``vehicle``: the strategy's, else the battery's.

        Raises :class:`InputError` if it does not lie inside the battery's window or the
        shut-off margin does not fit inside it.
        """
        return strategy_window("PaperStrategy", vehicle, self.soc_min, self.soc_max,
                               self.shutoff_soc_margin, self.soc_hysteresis)

    @property
    def decision_period_s(self):
        return 1.0 / self.decision_rate_hz

    def params(self, vehicle):
        lo, hi = self.window(vehicle)
        return PaperParams(lo, hi, float(self.shutoff), float(self.regen), float(self.load_point),
                           self.shutoff_soc_margin, self.decision_period_s, self.regen_min_speed_m_s,
                           self.sustain_factor, self.soc_hysteresis, self.alternator_load_factor)

    def initial_state(self, vehicle):
        return np.zeros(2)      # the hysteresis latches: high, low

    def describe(self):
        return {"strategy": self.name, "shutoff": self.shutoff, "regen": self.regen,
                "load_point": self.load_point,
                "soc_window": "battery's" if self.soc_min is None and self.soc_max is None
                else [self.soc_min, self.soc_max],
                "decision_rate_hz": self.decision_rate_hz,
                **({"soc_hysteresis": self.soc_hysteresis} if self.soc_hysteresis else {}),
                **({"alternator_load_factor": self.alternator_load_factor}
                   if self.alternator_load_factor != 1.0 else {})}
