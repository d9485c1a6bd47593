"""Equivalent consumption minimisation (ECMS) and adaptive ECMS (A-ECMS).

At each traction decision (engine running, not braking, driver torque ``T_drv > 0``)
the ISA crank torque ``T`` is chosen on a grid of candidates to minimise the
equivalent power (the Hamiltonian) [W]::

    J(T) = mdot_f(omega_e, T_drv - T) LHV  +  s P_chem(P_isa(T) + P_load)

* ``mdot_f`` [kg/s]: the engine's fuel flow for the brake torque ``T_e = T_drv - T`` at
  the present speed (the torque table's inverse, ``engine.fuel_for_torque_jit`` and
  ``fuel_flow``); candidates with ``T_e <= 0`` or ``T_e`` above the available full-load
  torque are excluded, as the paper's rule excludes them.  ``LHV`` [J/kg].
* ``P_isa(T)`` [W]: the ISA's battery-side power for the crank torque ``T`` at its speed
  (eq. 6 with the map's efficiency at ``(T, omega)``, ``isa.electrical_power_W``; positive
  when the ISA motors); ``P_load`` the electrical accessories the battery also carries.
* ``P_chem(P)`` [W]: the chemical power the pack gives for the terminal power ``P``
  (``battery.chemical_power_W``: open-circuit voltage behind the steady resistance,
  coulombic efficiency on charge), so a charging candidate is credited with the chemical
  energy it actually stores and a motoring one charged with what it actually draws.
* ``s`` [-]: the equivalence factor.  ``s = 1`` prices a joule of stored chemical energy
  at a joule of fuel; ``s = 0`` makes battery energy free; a charge-sustaining ``s`` is
  about ``1 / (eta_engine eta_isa eta_battery)`` of the marginal charging path (well
  above 1; found by search, :func:`find_sustaining_s`).

The candidates are ``n_levels = 2k + 1`` torques, ``k`` generator levels
``-T_gen j / k`` and ``k`` motor levels ``T_mot j / k`` (``j = 1..k``) and zero, where
``T_mot``, ``T_gen`` are the motor and generator limits of the moment (machine curve and
battery power limits, eqs. 4, 5; zero at the window's floor / ceiling).  If no candidate
is feasible (the request exceeds what the engine plus the motor can give now) the motor
gives its most (as the paper's rule).

**A-ECMS** corrects ``s`` by the SOC error (a PI law)::

    s = s0 + kp (SOC_target - SOC) + ki integral (SOC_target - SOC) dt

clamped to ``[0, s_max]``; the integral is the strategy's state (``state[2]``, last
decision time ``state[3]``), integrated over every decision (also while braking or
stopped).  ``kp`` [-], ``ki`` [1/s].  Fixed-s ECMS is ``kp = ki = 0``.

Shared with the paper's rule (:func:`isasim.strategies.paper.stop_start_and_braking`):
engine shut-off at rest and restart by the ISA; braking = regeneration (the most the
ISA's limits allow, free energy); the window floor's sustain charge (at SOC <=
``soc_min`` the ISA generates at least ``sustain_factor`` x the electrical load) and the
hysteresis latches (``state[0]``, ``state[1]``).  With ``T_drv <= 0`` in traction (the
engine unfuelled or at idle) the ISA is off.

Sign conventions: crank torque positive motoring; powers positive out of the battery.
"""
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..errors import InputError
from ..components.battery import chemical_power_W
from ..components.engine import fuel_flow, fuel_for_torque_jit
from ..components.isa import electrical_power_W
from .paper import load_torque, stop_start_and_braking, window_edges
from .shared import SHARED_PARAM_FIELDS, PaperFunctions

MODE_MOTOR = 8          # an optimising strategy's motor torque (any level)
MODE_GENERATOR = -8     # ... its generator torque


EcmsParams = NamedTuple("EcmsParams", [
    *SHARED_PARAM_FIELDS,
    ("s0", float),            # equivalence factor (A-ECMS: its base value) [-]
    ("kp", float),            # A-ECMS: per unit SOC error [-]
    ("ki", float),            # A-ECMS: per unit integrated SOC error [1/s]
    ("soc_target", float),    # A-ECMS target SOC [-]
    ("s_max", float),         # A-ECMS clamp: 0 <= s <= s_max
    ("half_levels", float)])  # k: generator and motor levels each (candidates 2k + 1)


@jit
def hamiltonian_W(comp, x, t_crank, s):
    """Equivalent power ``J(T)`` [W] of the crank torque ``t_crank`` [N*m] at ``s``, or +inf when the
    engine torque ``T_drv - T`` is infeasible (<= 0 or above the available full load)."""
    t_e = x.driver_torque_Nm - t_crank
    if t_e <= 0.0 or t_e > x.full_load_torque_Nm:
        return np.inf
    ep = comp.engine
    w_e = x.engine_speed_rad_s
    p_fuel = fuel_flow(ep, w_e, fuel_for_torque_jit(ep, w_e, t_e)) * ep.lhv_J_kg
    p_isa = electrical_power_W(comp.isa, t_crank / comp.isa.ratio, x.isa_speed_rad_s)
    return p_fuel + s * chemical_power_W(comp.battery, x.soc, p_isa + x.electrical_load_W)


@jit
def candidate_torque(t_mot, t_gen, j, k):
    """The ``j``-th of the ``2k + 1`` candidate crank torques [N*m], ``j = 0..2k``: ``-t_gen`` .. 0 .. ``t_mot``."""
    if j < k:
        return -t_gen * ((k - j) / k)
    return t_mot * ((j - k) / k)


@jit
def ecms_torque(comp, x, s, t_mot, t_gen, k):
    """``(T*, J*)``: the candidate crank torque of least :func:`hamiltonian_W` and its value; ``(t_mot,
    inf)`` when no candidate is feasible.  Ties go to the candidate nearest zero (scanned outwards)."""
    best_t = 0.0
    best = np.inf
    for m in range(2 * k + 1):
        # order 0, +1, -1, +2, -2, ...: among equal J the smaller |T| wins
        off = (m + 1) // 2
        j = k + off if m % 2 == 1 else k - off
        t = candidate_torque(t_mot, t_gen, j, k)
        if m > 0 and ((j > k and t_mot <= 0.0) or (j < k and t_gen <= 0.0)):
            continue
        val = hamiltonian_W(comp, x, t, s)
        if val < best:
            best = val
            best_t = t
    if best == np.inf:
        return t_mot, best
    return best_t, best


@jit
def equivalence_factor(sp, x, state):
    """``s`` of the moment: ``s0`` plus the PI correction on the SOC error (A-ECMS; zero gains: ECMS),
    clamped to ``[0, s_max]``; advances the error integral ``state[2]`` to ``x.time_s``."""
    err = sp.soc_target - x.soc
    state[2] += err * (x.time_s - state[3])
    state[3] = x.time_s
    if sp.kp == 0.0 and sp.ki == 0.0:
        return sp.s0
    s = sp.s0 + sp.kp * err + sp.ki * state[2]
    return min(max(s, 0.0), sp.s_max)


@jit
def decide_ecms(sp, comp, x, state):
    """ECMS / A-ECMS (module docstring)."""
    s = equivalence_factor(sp, x, state)
    low, high = window_edges(sp, x.soc, state)
    t_sustain = load_torque(comp.isa, x, sp.sustain_factor) if low else 0.0
    handled, t_isa, on, mode = stop_start_and_braking(sp, comp.engine, x, low, high, t_sustain)
    if handled:
        return t_isa, on, mode
    t_best = 0.0
    if x.driver_torque_Nm > 0.0:
        t_mot = 0.0 if low else x.motor_torque_max_Nm
        t_gen = 0.0 if high else x.generator_torque_max_Nm
        t_best, _ = ecms_torque(comp, x, s, t_mot, t_gen, int(sp.half_levels))
    if low and t_best > -t_sustain:
        return -min(x.generator_torque_max_Nm, t_sustain), True, 5
    if t_best > 0.0:
        return t_best, True, MODE_MOTOR
    if t_best < 0.0:
        return t_best, True, MODE_GENERATOR
    return 0.0, True, 0


S_LIMIT = 100.0   # the largest equivalence factor accepted (at s = 100 the motor already never assists traction)


@dataclass(frozen=True)
class EcmsStrategy(PaperFunctions):
    """ECMS with a fixed equivalence factor ``s``; A-ECMS (:class:`AdaptiveEcmsStrategy`) corrects it
    by the SOC error.  Shut-off, regeneration and the window floor's sustain charge are the paper's
    (:class:`~isasim.strategies.shared.PaperFunctions`)."""

    s: float = 2.5                        # equivalence factor [-] (find_sustaining_s finds the sustaining one)
    n_levels: int = 41                    # candidate ISA torques (odd: zero included)

    name = "ecms"
    decide = staticmethod(decide_ecms)
    #: The whole numbers an int option takes, ``offset + step k`` (a sweep's [sample] rounds to them).
    option_steps = {"n_levels": (1, 2)}

    def __post_init__(self):
        self.check_shared()
        if not 0.0 <= self.s <= S_LIMIT:
            raise InputError(f"{type(self).__name__}: s = {self.s}: expected 0 to {S_LIMIT:g}")
        if not (isinstance(self.n_levels, int) and 3 <= self.n_levels <= 401 and self.n_levels % 2 == 1):
            raise InputError(f"{type(self).__name__}: n_levels = {self.n_levels}: expected an odd integer "
                             "from 3 to 401 (zero torque is a candidate)")

    def _gains(self, vehicle):
        """``(kp, ki, soc_target, s_max)``: none for fixed-s ECMS."""
        return 0.0, 0.0, 0.0, self.s

    def params(self, vehicle):
        kp, ki, target, s_max = self._gains(vehicle)
        return EcmsParams(*self.shared_params(vehicle), float(self.s), kp, ki, target, s_max,
                          float((self.n_levels - 1) // 2))

    def initial_state(self, vehicle):
        return np.zeros(4)      # hysteresis latches (high, low), SOC-error integral [s], last decision time [s]

    def describe(self):
        return {"strategy": self.name, "s": self.s, "n_levels": self.n_levels, **self.describe_shared()}


@dataclass(frozen=True)
class AdaptiveEcmsStrategy(EcmsStrategy):
    """A-ECMS: ``s = s0 + kp (SOC_target - SOC) + ki integral(SOC_target - SOC) dt`` in ``[0, s_max]``,
    ``s0`` = ``s``.  ``soc_target`` None: the vehicle's initial SOC (vehicle file)."""

    kp: float = 5.0                       # [-] per unit SOC error: 10 points off move s by 0.5
    ki: float = 0.005                     # [1/s]
    soc_target: float | None = None
    s_max: float = 10.0

    name = "aecms"

    def __post_init__(self):
        super().__post_init__()
        if not (self.kp >= 0.0 and self.ki >= 0.0 and self.kp + self.ki > 0.0):
            raise InputError(f"AdaptiveEcmsStrategy: kp = {self.kp}, ki = {self.ki}: expected >= 0, not both 0")
        if not self.s <= self.s_max <= 100.0:
            raise InputError(f"AdaptiveEcmsStrategy: s_max = {self.s_max}: expected from s ({self.s}) to 100")

    def _gains(self, vehicle):
        target = vehicle.initial_soc if self.soc_target is None else self.soc_target
        lo, hi = self.window(vehicle)
        if not lo < target < hi:
            raise InputError(f"AdaptiveEcmsStrategy: soc_target = {target:g}: expected inside the SOC window "
                             f"({lo:g}, {hi:g})")
        return float(self.kp), float(self.ki), float(target), float(self.s_max)

    def describe(self):
        return {**super().describe(), "kp": self.kp, "ki": self.ki,
                "soc_target": "vehicle's initial SOC" if self.soc_target is None else self.soc_target,
                "s_max": self.s_max}
