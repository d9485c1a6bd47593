"""Lead-acid battery pack: two RC circuits in series per module, coulomb-counted SOC.

Model (paper, section "BATTERY MODEL", Fig. 5)
-----------------------------------------------
A pack of ``n`` identical 12 Ah VRLA modules (ADVISOR ESS_PB12, Hawker Genesis) in
series; every module carries the pack current ``i`` and has the same state, so the
states below are per module.  Per module::

    e      = Voc(SOC) - v_p - v_i                          terminal voltage [V]
    dv_p/dt = i / C_p - v_p / (R_int(SOC, sign i) C_p)      polarization branch R_int || C_p
    dv_i/dt = i / C_i - v_i / (R_t C_i)                     incipient branch   R_t  || C_i
    dSOC/dt = -i_eff / (3600 Q_Ah),  i_eff = i (i > 0),  eta_c * i (i < 0)

``Voc`` and ``R_int`` are functions of SOC (``R_int`` also of the current's sign);
``R_t``, ``C_p``, ``C_i`` are constant (paper).  The steady (DC) resistance
``R_int + R_t`` is ADVISOR's total resistance (``ess_r_dis`` for discharge,
``ess_r_chg`` for charge), so ``R_int(SOC) = R_advisor(SOC) - R_t``.  Three states:
``SOC``, ``v_p``, ``v_i`` (paper: "three-order dynamics").  Pack voltage = ``n e``.

Both resistors sit in RC branches, so ``e`` does not depend on ``i`` at the same
instant: the loop can compute ``i = P / (n e)`` directly from a power demand.

Integration over a step ``dt`` at constant current uses the exact solution of each
RC branch, ``v(t+dt) = v e^{-dt/tau} + i R (1 - e^{-dt/tau})`` with ``tau = R C``
(unconditionally stable, exact for any dt while R is constant; ``R_int`` is taken at
the SOC at the start of the step), and SOC by the exact coulomb count.  SOC is not
clamped: keeping it inside [0, 1] is the job of the power limits (:func:`envelope_W`).

Energy books of a step (:func:`electrical_step`): the loop asks for a terminal power ``P``;
the step's current is the constant ``i`` whose exact step delivers ``P dt`` (``i ~ P / e``,
the paper's eq. 6, corrected for the voltage's drift over the step), and the heat, the
charge-acceptance loss and the chemical energy are the exact integrals of that step, so
``chemical = terminal + heat + coulombic + Delta(capacitor energy)`` holds to rounding,
step by step and over a run (the hybrid's energy audit closes to ~1e-12, not ~1e-6).

Power limits (paper Figs. 3, 4, "data from ADVISOR"): ADVISOR's rule with the steady
resistance and the module voltage limits ``V_min`` (discharge) / ``V_max`` (charge)::

    P_dis = n V_min (E - V_min) / R_dis,     P_chg = n V_max (V_max - E) / R_chg,

with ``E = Voc - v_p - v_i`` the present (polarised) module voltage (``= Voc`` at
rest), clamped at >= 0.  These are the terminal powers that bring the module to its
voltage limit in the steady state.  They are physical limits and hold at any SOC;
the 35-85 % SOC window of the power management is stored in the parameters and
applied by :func:`windowed_power_limits_W` (not by the plain limit functions, so the
ISA can still crank the engine at low SOC).

Parameters (the paper gives no values for ``R_t``, ``C_p``, ``C_i``)
--------------------------------------------------------------------
:func:`build_battery` has no defaults: the values, each with its source, are in the
``[battery]`` section of the vehicle file (``data/vehicles/hmmwv-isa.toml``) and the
reasons in docs/MODEL.md section 8.  What each constant means:

* ``R_t`` per module: the fast (ohmic + charge-transfer) share of the module's DC
  resistance; it must stay below the smallest table resistance (``R_int > 0``).
* ``tau_p``: polarization (diffusion) relaxation; ``C_p = tau_p / R_int,dis(SOC = 0.5)``.
* ``tau_i``: the incipient (double-layer / charge-transfer) transient;
  ``C_i = tau_i / R_t``.
* ``eta_c``: coulombic efficiency on charge (ADVISOR ``ess_coulombic_eff``); discharge
  counts 1:1.
* ``V_min``, ``V_max`` per module: ADVISOR ``ess_min_volts`` / ``ess_max_volts``.
Caveat: ADVISOR's resistances come from ~10 s pulse tests; treating them as the
steady resistance makes the 10 s pulse resistance of this model smaller than
ADVISOR's (by how much depends on ``R_t``, ``tau_p``, ``tau_i``; MODEL.md section 8
gives the figure for the packaged pack).  Documented, not tuned.

Sign conventions: ``i`` is the pack current [A], positive out of the battery
(discharge), negative when charging; powers at the terminals positive out.  Limit
functions return positive magnitudes [W].  Units: V, A, ohm, F, s, W, J; SOC in 0-1.
"""
import math
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..interp import bracket, as_axis, interp1

SECONDS_PER_HOUR = 3600.0


class BatteryParams(NamedTuple):
    soc_axis: np.ndarray             # SOC breakpoints [-]
    voc_V: np.ndarray                # module open-circuit voltage at soc_axis [V]
    r_int_discharge_ohm: np.ndarray  # module R_int for i > 0 (ADVISOR R_dis - R_t) [ohm]
    r_int_charge_ohm: np.ndarray     # module R_int for i < 0 (ADVISOR R_chg - R_t) [ohm]
    r_terminal_ohm: float            # module R_t (incipient branch) [ohm]
    c_polarization_F: float          # module C_p [F]
    c_incipient_F: float             # module C_i [F]
    capacity_Ah: float               # module (= pack) capacity [A*h]
    coulombic_efficiency: float      # eta_c on charge [-]
    n_modules: float                 # modules in series [-]
    v_min_module_V: float            # discharge voltage limit per module [V]
    v_max_module_V: float            # charge voltage limit per module [V]
    soc_min: float                   # power-management window, lower end [-]
    soc_max: float                   # power-management window, upper end [-]


def build_battery(table, *, n_modules, capacity_Ah, r_terminal_ohm, tau_polarization_s,
                  tau_incipient_s, coulombic_efficiency, v_min, v_max, soc_min,
                  soc_max) -> BatteryParams:
    """Battery parameters from a per-module table and the constant RC parameters.

    Every parameter after ``table`` is a required keyword: the values live in the
    vehicle file's ``[battery]`` section (``isasim.load_vehicle("hmmwv-isa").battery`` is
    the packaged pack), not here.

    Parameters
    ----------
    table : dict[str, np.ndarray]
        Columns ``soc`` [-], ``voc_V`` [V], ``r_discharge_ohm``, ``r_charge_ohm``
        [ohm] per module (ADVISOR's total steady resistances), e.g. the packaged
        ``battery_advisor_pb12_module.csv``.
    n_modules : modules in series [-].
    capacity_Ah : module capacity [A*h].
    r_terminal_ohm : R_t per module [ohm]; must be below every table resistance.
    tau_polarization_s : R_int C_p at SOC 0.5 on discharge [s].
    tau_incipient_s : R_t C_i [s].
    coulombic_efficiency : charge efficiency eta_c in (0, 1].
    v_min, v_max : module voltage limits [V].
    soc_min, soc_max : the power management's SOC window [-].

    Raises
    ------
    ValueError
        On an invalid table or parameter, in particular ``R_t`` not below the
        smallest table resistance (``R_int`` would be <= 0).
    """
    soc = as_axis(table["soc"], "battery table soc")
    voc = np.ascontiguousarray(table["voc_V"], dtype=np.float64)
    r_dis = np.ascontiguousarray(table["r_discharge_ohm"], dtype=np.float64)
    r_chg = np.ascontiguousarray(table["r_charge_ohm"], dtype=np.float64)
    for name, arr in (("voc_V", voc), ("r_discharge_ohm", r_dis), ("r_charge_ohm", r_chg)):
        if arr.shape != soc.shape:
            raise ValueError(f"battery table {name}: needs one value per soc point ({soc.size})")
        if not np.all(arr > 0.0):
            raise ValueError(f"battery table {name}: values must be positive")
    r_min = float(min(r_dis.min(), r_chg.min()))
    if not 0.0 < r_terminal_ohm < r_min:
        raise ValueError(f"r_terminal_ohm = {r_terminal_ohm}: must be in (0, {r_min}) ohm, "
                         "below the smallest table resistance (R_int = R_table - R_t > 0)")
    for name, v in (("n_modules", n_modules), ("capacity_Ah", capacity_Ah),
                    ("tau_polarization_s", tau_polarization_s), ("tau_incipient_s", tau_incipient_s),
                    ("v_min", v_min)):
        if not v > 0.0:
            raise ValueError(f"{name} = {v}: must be positive")
    if not 0.0 < coulombic_efficiency <= 1.0:
        raise ValueError(f"coulombic_efficiency = {coulombic_efficiency}: must be in (0, 1]")
    if not v_min < v_max:
        raise ValueError(f"v_min = {v_min} V must be below v_max = {v_max} V")
    if not 0.0 <= soc_min < soc_max <= 1.0:
        raise ValueError(f"soc window [{soc_min}, {soc_max}]: need 0 <= soc_min < soc_max <= 1")
    r_int_dis = r_dis - r_terminal_ohm
    r_int_chg = r_chg - r_terminal_ohm
    return BatteryParams(
        soc_axis=soc, voc_V=voc, r_int_discharge_ohm=r_int_dis, r_int_charge_ohm=r_int_chg,
        r_terminal_ohm=float(r_terminal_ohm),
        c_polarization_F=float(tau_polarization_s / np.interp(0.5, soc, r_int_dis)),
        c_incipient_F=float(tau_incipient_s / r_terminal_ohm),
        capacity_Ah=float(capacity_Ah), coulombic_efficiency=float(coulombic_efficiency),
        n_modules=float(n_modules), v_min_module_V=float(v_min), v_max_module_V=float(v_max),
        soc_min=float(soc_min), soc_max=float(soc_max))


# ----------------------------------------------------------------------------------
# Equations used by the loop (compiled)
# ----------------------------------------------------------------------------------
@jit
def open_circuit_voltage(p, soc):
    """Module open-circuit voltage Voc(SOC) [V]."""
    return interp1(soc, p.soc_axis, p.voc_V)


@jit
def internal_resistance(p, soc, current_A):
    """Module polarization resistance R_int [ohm]: discharge branch for i >= 0, charge for i < 0."""
    if current_A < 0.0:
        return interp1(soc, p.soc_axis, p.r_int_charge_ohm)
    return interp1(soc, p.soc_axis, p.r_int_discharge_ohm)


@jit
def terminal_voltage(p, soc, v_p, v_i):
    """Pack terminal voltage n (Voc - v_p - v_i) [V] (independent of the present current)."""
    return p.n_modules * (open_circuit_voltage(p, soc) - v_p - v_i)


@jit
def step(p, soc, v_p, v_i, current_A, dt):
    """Advance ``(soc, v_p, v_i)`` over ``dt`` [s] at constant pack current ``current_A`` [A].

    Exact RC solution per branch (``R_int`` at the start-of-step SOC; for zero
    current the branch relaxes through the R_int of the sign of ``v_p``) and exact
    coulomb count with the coulombic efficiency on charge only.
    """
    sign_ref = current_A if current_A != 0.0 else v_p
    return rc_step(p, soc, v_p, v_i, current_A, dt, internal_resistance(p, soc, sign_ref))


@jit
def rc_step(p, soc, v_p, v_i, current_A, dt, r_int):
    """:func:`step` with the polarization resistance ``r_int`` [ohm] already looked up.

    ``v(t+dt) = v a + i R (1 - a)`` per branch with ``a = exp(-dt / (R C))`` and
    ``SOC' = SOC - i_eff dt / (3600 Q)``."""
    g_p = -math.expm1(-dt / (r_int * p.c_polarization_F))          # 1 - a_p, accurate for dt << tau
    g_i = -math.expm1(-dt / (p.r_terminal_ohm * p.c_incipient_F))
    v_p_new = v_p * (1.0 - g_p) + current_A * r_int * g_p
    v_i_new = v_i * (1.0 - g_i) + current_A * p.r_terminal_ohm * g_i
    i_eff = current_A if current_A > 0.0 else p.coulombic_efficiency * current_A
    soc_new = soc - i_eff * dt / (SECONDS_PER_HOUR * p.capacity_Ah)
    return soc_new, v_p_new, v_i_new


@jit
def branch_integrals(v0, v_inf, tau, g, dt):
    """``(int v dt, int v^2 dt)`` over one step of an RC branch at constant current [V s, V^2 s].

    The exact branch voltage is ``v(t) = v_inf + (v0 - v_inf) exp(-t / tau)`` with
    ``v_inf = i R``; with ``g = 1 - exp(-dt / tau)`` and ``d = v0 - v_inf``::

        int v dt   = v_inf dt + d tau g
        int v^2 dt = v_inf^2 dt + 2 v_inf d tau g + d^2 tau g (2 - g) / 2

    (``1 - exp(-2 dt / tau) = g (2 - g)``).  The branch's power balance ``v i = d/dt(C v^2 / 2)
    + v^2 / R`` then holds exactly over the step: ``i int v dt = Delta(C v^2 / 2) + int v^2 dt / R``.
    """
    d = v0 - v_inf
    tg = tau * g
    return v_inf * dt + d * tg, v_inf * v_inf * dt + 2.0 * v_inf * d * tg + 0.5 * d * d * tg * (2.0 - g)


@jit
def branch_gains(p, r_int, dt):
    """``(tau_p, g_p, tau_i, g_i)``: the branches' time constants ``R C`` [s] and ``g = 1 - exp(-dt / tau)``."""
    tau_p = r_int * p.c_polarization_F
    tau_i = p.r_terminal_ohm * p.c_incipient_F
    return tau_p, -math.expm1(-dt / tau_p), tau_i, -math.expm1(-dt / tau_i)


@jit
def step_energy_coefficients(p, voc, slope, v_p, v_i, r_int, charging, dt, tau_p, g_p, tau_i, g_i):
    """``(A, B)`` with the exact terminal energy per module of one step at constant pack current
    ``i``: ``W(i) = n i (A - B i)`` [J] (for ``i`` of the sign that ``r_int`` and ``charging``
    describe; ``tau``, ``g`` from :func:`branch_gains`).

    Over the step ``e(t) = Voc(SOC(t)) - v_p(t) - v_i(t)`` per module; SOC moves linearly,
    ``SOC(t) = SOC - c i t / (3600 Q)`` (``c = 1`` on discharge, ``eta_c`` on charge), so on one
    linear stretch of Voc (slope ``k = dVoc/dSOC``) ``int Voc dt = Voc dt - k c i dt^2 / (7200 Q)``,
    and each RC branch gives :func:`branch_integrals` with ``v_inf = i R``::

        A = Voc dt - v_p tau_p g_p - v_i tau_i g_i                                     [V s]
        B = R_int (dt - tau_p g_p) + R_t (dt - tau_i g_i) + k c dt^2 / (7200 Q)          [ohm s]

    ``A / dt`` is the step's mean module voltage at zero current, ``B / dt`` its effective resistance.
    """
    c = p.coulombic_efficiency if charging else 1.0
    a = voc * dt - v_p * tau_p * g_p - v_i * tau_i * g_i
    b = r_int * (dt - tau_p * g_p) + p.r_terminal_ohm * (dt - tau_i * g_i) \
        + slope * c * dt * dt / (2.0 * SECONDS_PER_HOUR * p.capacity_Ah)
    return a, b


@jit
def current_for_energy(n, a, b, energy_J):
    """The constant pack current [A] whose step delivers ``energy_J`` [J] at the terminals:
    the root of ``n i (A - B i) = W`` on the branch through ``i = 0``,
    ``i = 2 W / (n A (1 + sqrt(1 - 4 B W / (n A^2))))`` (no cancellation for small ``W``).
    Beyond the most the step can give (``4 B W > n A^2``) the current of that most,
    ``A / (2 B)``, is returned; the envelope keeps the loop far below it."""
    if energy_J == 0.0:
        return 0.0
    disc = 1.0 - 4.0 * b * energy_J / (n * a * a)
    if disc < 0.0:
        disc = 0.0
    return 2.0 * energy_J / (n * a * (1.0 + math.sqrt(disc)))


@jit
def discharge_power_limit_W(p, soc, v_p, v_i):
    """Largest pack discharge power [W] at the terminals keeping the module voltage >= V_min.

    ``n V_min (E - V_min) / R_dis`` with ``E = Voc - v_p - v_i`` and the steady
    resistance ``R_dis = R_int,dis + R_t``; >= 0.
    """
    e = open_circuit_voltage(p, soc) - v_p - v_i
    r = interp1(soc, p.soc_axis, p.r_int_discharge_ohm) + p.r_terminal_ohm
    pw = p.v_min_module_V * (e - p.v_min_module_V) / r
    return p.n_modules * pw if pw > 0.0 else 0.0


@jit
def charge_power_limit_W(p, soc, v_p, v_i):
    """Largest pack charge power [W] (positive) at the terminals keeping the module voltage <= V_max.

    ``n V_max (V_max - E) / R_chg`` with ``E = Voc - v_p - v_i`` and the steady
    resistance ``R_chg = R_int,chg + R_t``; >= 0.
    """
    e = open_circuit_voltage(p, soc) - v_p - v_i
    r = interp1(soc, p.soc_axis, p.r_int_charge_ohm) + p.r_terminal_ohm
    pw = p.v_max_module_V * (p.v_max_module_V - e) / r
    return p.n_modules * pw if pw > 0.0 else 0.0


@jit
def windowed_power_limits_W(p, soc, v_p, v_i):
    """``(P_dis, P_chg)`` [W] with the SOC window applied: discharge 0 at SOC <= soc_min,
    charge 0 at SOC >= soc_max, otherwise the voltage limits above."""
    p_dis = 0.0 if soc <= p.soc_min else discharge_power_limit_W(p, soc, v_p, v_i)
    p_chg = 0.0 if soc >= p.soc_max else charge_power_limit_W(p, soc, v_p, v_i)
    return p_dis, p_chg


@jit
def envelope_W(p, soc, v_p, v_i, dt):
    """``(P_dis, P_chg)`` [W, >= 0]: the most terminal power the pack can give and take over the next
    step ``dt`` [s], inside its physical envelope: the module voltage limits (the formulas of
    :func:`discharge_power_limit_W` and :func:`charge_power_limit_W`, which are also its current
    limits) and SOC in [0, 1] (a step may not discharge more than the charge left, nor charge more
    than the room left: the power ``W(i_room) / dt`` of :func:`electrical_step`'s exact step at the
    current ``i_room = SOC 3600 Q / dt`` that empties the pack in one step, or
    ``-(1 - SOC) 3600 Q / (eta_c dt)`` that fills it).  The SOC window is not applied.

    Called every step: the three tables share one SOC look-up (``bracket``), inline."""
    k, w = bracket(soc, p.soc_axis)
    voc = p.voc_V[k] + w * (p.voc_V[k + 1] - p.voc_V[k])
    r_dis = p.r_int_discharge_ohm[k] + w * (p.r_int_discharge_ohm[k + 1] - p.r_int_discharge_ohm[k]) \
        + p.r_terminal_ohm
    r_chg = p.r_int_charge_ohm[k] + w * (p.r_int_charge_ohm[k + 1] - p.r_int_charge_ohm[k]) + p.r_terminal_ohm
    e = voc - v_p - v_i                                       # module voltage behind the terminal resistance
    p_dis = p.n_modules * (p.v_min_module_V * (e - p.v_min_module_V) / r_dis)
    p_chg = p.n_modules * (p.v_max_module_V * (p.v_max_module_V - e) / r_chg)
    coulombs = SECONDS_PER_HOUR * p.capacity_Ah / dt          # current that moves SOC by 1 in one step [A]
    # SOC room: the terminal power whose step (electrical_step: W(i) = n i (A - B i)) moves SOC exactly
    # to 0 or 1; worked out only near the ends (its cheap bound n e i_room below twice the voltage limit)
    if p.n_modules * e * soc * coulombs < 2.0 * p_dis:
        room_dis = _room_W(p, k, w, soc, v_p, v_i, r_dis - p.r_terminal_ohm, np.bool_(False), soc * coulombs, dt)
        if room_dis < p_dis:
            p_dis = room_dis
    if p.n_modules * e * (1.0 - soc) * coulombs / p.coulombic_efficiency < 2.0 * p_chg:
        room_chg = -_room_W(p, k, w, soc, v_p, v_i, r_chg - p.r_terminal_ohm, np.bool_(True),
                            -(1.0 - soc) * coulombs / p.coulombic_efficiency, dt)
        if room_chg < p_chg:
            p_chg = room_chg
    if p_dis < 0.0:
        p_dis = 0.0
    if p_chg < 0.0:
        p_chg = 0.0
    return p_dis, p_chg


@jit
def _voc_slope(p, k):
    """dVoc/dSOC [V] of the table's stretch ``k`` (per module)."""
    return (p.voc_V[k + 1] - p.voc_V[k]) / (p.soc_axis[k + 1] - p.soc_axis[k])


@jit
def _room_W(p, k, w, soc, v_p, v_i, r_int, charging, current_A, dt):
    """Terminal power [W, signed] of :func:`electrical_step`'s step at ``current_A``: ``n i (A - B i) / dt``.
    Past the current of the step's largest power (``A / 2B``) the SOC room does not bind: +-inf."""
    voc = p.voc_V[k] + w * (p.voc_V[k + 1] - p.voc_V[k])
    tau_p, g_p, tau_i, g_i = branch_gains(p, r_int, dt)
    a, b = step_energy_coefficients(p, voc, _voc_slope(p, k), v_p, v_i, r_int, charging, dt, tau_p, g_p, tau_i, g_i)
    if not charging and b > 0.0 and current_A > 0.5 * a / b:
        return np.inf
    return p.n_modules * current_A * (a - b * current_A) / dt


@jit
def decision_limits(p, soc, v_p, v_i, starting):
    """What the power management reads of the pack: ``(P_dis, P_chg, P_dis_raw, Voc, e)``.

    The terminal power limits inside the SOC window (:func:`windowed_power_limits_W`), the
    raw discharge limit a start may use (when ``starting``, else 0), and the pack's
    open-circuit and terminal voltage [W, W, W, V, V]."""
    p_dis, p_chg = windowed_power_limits_W(p, soc, v_p, v_i)
    p_raw = discharge_power_limit_W(p, soc, v_p, v_i) if starting else 0.0
    voc = p.n_modules * open_circuit_voltage(p, soc)
    return p_dis, p_chg, p_raw, voc, voc - p.n_modules * (v_p + v_i)


@jit
def chemical_power_W(p, soc, power_W):
    """Chemical power [W] the pack gives (+ discharge) for a steady terminal power ``power_W`` [W]
    at ``soc``: the battery's efficiency of the moment, for a strategy that prices electrical energy.

    Quasi-static pack: open-circuit voltage ``V = n Voc(SOC)`` behind the steady (DC)
    resistance ``R = n (R_int(SOC, sign) + R_t)`` (ADVISOR's ``R_dis`` / ``R_chg``), so
    ``P = V i - R i^2`` and ``i = (V - sqrt(V^2 - 4 R P)) / (2 R)``; the chemical power is
    ``V i_eff`` with ``i_eff = i`` on discharge and ``eta_c i`` on charge (as the SOC
    counts it, :func:`rc_step`).  Beyond the matched-load maximum ``V^2 / (4 R)`` the
    current of that maximum is used.  The present RC-branch voltages are not used: over a
    decision's time the branch heat approaches the DC resistance's ``R i^2``.
    """
    n, eta_c, r_t = p.n_modules, p.coulombic_efficiency, p.r_terminal_ohm     # (fields first: see _jit.py)
    v = n * open_circuit_voltage(p, soc)
    r = n * (internal_resistance(p, soc, power_W) + r_t)
    return steady_chemical_power_W(v, r, eta_c, power_W)


@jit
def steady_chemical_power_W(v_oc, r, eta_c, power_W):
    """:func:`chemical_power_W` with the pack's open-circuit voltage ``v_oc`` [V], its steady
    resistance ``r`` [ohm] for the sign of ``power_W`` and the coulombic efficiency ``eta_c`` given."""
    if power_W == 0.0:
        return 0.0
    disc = v_oc * v_oc - 4.0 * r * power_W
    if disc < 0.0:
        disc = 0.0
    i = 2.0 * power_W / (v_oc + np.sqrt(disc))         # = (V - sqrt(.)) / (2R), without the cancellation
    if i < 0.0:
        i *= eta_c
    return v_oc * i


@jit
def branch_loss_power_W(p, soc, v_p, v_i, current_A):
    """Pack resistor heat [W] with the R_int that :func:`step` uses for ``current_A``.

    ``n (v_p^2 / R_int(SOC, sign i) + v_i^2 / R_t)``; for ``i = 0`` the sign of ``v_p``
    picks R_int, as in :func:`step`.  This is the heat that closes the energy books
    exactly (see :func:`coulombic_loss_power_W`), also while ``i`` and ``v_p`` have
    opposite signs just after the current reverses.
    """
    sign_ref = current_A if current_A != 0.0 else v_p
    return branch_heat_W(p, v_p, v_i, internal_resistance(p, soc, sign_ref))


@jit
def branch_heat_W(p, v_p, v_i, r_int):
    """Pack resistor heat ``n (v_p^2 / R_int + v_i^2 / R_t)`` [W] for a given ``R_int`` [ohm]."""
    return p.n_modules * (v_p * v_p / r_int + v_i * v_i / p.r_terminal_ohm)


@jit
def loss_power_W(p, soc, v_p, v_i):
    """Pack resistor heat n (v_p^2 / R_int + v_i^2 / R_t) [W], R_int of the sign of v_p.

    Needs no current; equal to :func:`branch_loss_power_W` whenever ``i`` and ``v_p``
    have the same sign (or ``i = 0``).  Just after a current reversal it uses the
    other branch resistance, so an energy audit should use ``branch_loss_power_W``.
    """
    return branch_loss_power_W(p, soc, v_p, v_i, v_p)


@jit
def coulombic_loss_power_W(p, soc, current_A):
    """Pack charge-acceptance loss (1 - eta_c) |i| n Voc [W] while charging (0 on discharge).

    With it the books close: ``n Voc i_eff = e i + heat + d/dt(capacitor energy) + this``
    where ``n Voc i_eff`` is the rate of chemical energy withdrawn and ``heat`` is
    :func:`branch_loss_power_W`.
    """
    return coulombic_loss_W(p, current_A, open_circuit_voltage(p, soc))


@jit
def coulombic_loss_W(p, current_A, voc):
    """:func:`coulombic_loss_power_W` at a given module open-circuit voltage ``voc`` [V]."""
    if current_A >= 0.0:
        return 0.0
    return -(1.0 - p.coulombic_efficiency) * current_A * p.n_modules * voc


@jit
def capacitor_energy_J(p, v_p, v_i):
    """Energy stored in the pack's RC capacitors n (C_p v_p^2 + C_i v_i^2) / 2 [J]."""
    return 0.5 * p.n_modules * (p.c_polarization_F * v_p * v_p + p.c_incipient_F * v_i * v_i)


# ----------------------------------------------------------------------------------
# Plain-numpy helpers (figures, audit, tests)
# ----------------------------------------------------------------------------------
def module_current_limits(p, soc):
    """Per-module ``(I_dis, I_chg)`` [A] at rest vs SOC: the currents that bring the terminal
    voltage to ``V_min`` (discharge, ``(Voc - V_min)/R_dis``) and ``V_max`` (charge,
    ``(V_max - Voc)/R_chg``) with the steady resistance; the SOC window is not applied."""
    soc = np.asarray(soc, dtype=np.float64)
    voc = np.interp(soc, p.soc_axis, p.voc_V)
    r_dis = np.interp(soc, p.soc_axis, p.r_int_discharge_ohm) + p.r_terminal_ohm
    r_chg = np.interp(soc, p.soc_axis, p.r_int_charge_ohm) + p.r_terminal_ohm
    return np.maximum((voc - p.v_min_module_V) / r_dis, 0.0), np.maximum((p.v_max_module_V - voc) / r_chg, 0.0)


def module_power_limits(p, soc):
    """Per-module ``(P_dis, P_chg)`` [W] at rest (v_p = v_i = 0) vs SOC: the paper's Figs. 3-4.

    The power at the voltage limit times the current limit of :func:`module_current_limits`;
    ``soc`` may be a scalar or an array; the SOC window is not applied.
    """
    i_dis, i_chg = module_current_limits(p, soc)
    return p.v_min_module_V * i_dis, p.v_max_module_V * i_chg


def stored_energy_J(p, soc0, soc1):
    """Chemical energy [J] of the pack between ``soc0`` and ``soc1``: n 3600 Q int Voc(s) ds.

    Positive when ``soc1 > soc0``.  Exact for the piecewise-linear (end-clamped)
    Voc: trapezoids on the table breakpoints between the two SOCs.
    """
    lo, hi = (soc0, soc1) if soc1 >= soc0 else (soc1, soc0)
    inner = p.soc_axis[(p.soc_axis > lo) & (p.soc_axis < hi)]
    s = np.concatenate(([lo], inner, [hi]))
    v = np.interp(s, p.soc_axis, p.voc_V)
    integral = float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(s)))
    sign = 1.0 if soc1 >= soc0 else -1.0
    return sign * p.n_modules * SECONDS_PER_HOUR * p.capacity_Ah * integral


@jit
def electrical_step(p, soc, v_p, v_i, power_W, dt):
    """One step of the pack delivering ``power_W * dt`` [J] at its terminals (+ discharge), booked exactly.

    The pack current ``i`` is held over the step (the states advance by the exact RC solution and the
    exact coulomb count of :func:`rc_step`) and chosen so that the step's exact terminal energy is the
    demand: ``n i (A - B i) = P dt`` (:func:`step_energy_coefficients`, :func:`current_for_energy`;
    ``i ~ P / e``, eq. 6, with ``e`` the start-of-step terminal voltage).  The step's energies [J],
    each the exact integral over the step of the discrete update::

        terminal  = n i (Voc_mid dt - int v_p dt - int v_i dt)          (= P dt)
        heat      = n (int v_p^2 dt / R_int + int v_i^2 dt / R_t)       (branch_integrals)
        chemical  = n 3600 Q Voc_mid (SOC - SOC')                        (drawn; Voc_mid = Voc((SOC + SOC') / 2))
        coulombic = (1 - eta_c) |i| n Voc_mid dt  on charge, 0 on discharge

    ``Voc_mid dt = int Voc dt`` and ``chemical = n 3600 Q int Voc dSOC`` on a linear stretch of Voc
    (a step that crosses a table breakpoint is off by at most ``n 3600 Q |Delta k| dSOC^2 / 2``, ~1e-3 J
    for the packaged pack at 100 A, 1e-11 of a run's fuel energy).
    They close: ``chemical = terminal + heat + coulombic + Delta(capacitor energy)`` to rounding, since
    per branch ``i int v dt = Delta(C v^2 / 2) + int v^2 dt / R`` for the exact solution.  ``R_int`` is
    taken at the start-of-step SOC, of the sign of ``i`` (of ``v_p`` when ``i = 0``).

    Returns ``(soc, v_p, v_i, e, i, terminal_J, heat_J, coulombic_J, chemical_J)``: the new states,
    the start-of-step terminal voltage [V], the current [A] and the step's energies.
    """
    n = p.n_modules
    k, w = bracket(soc, p.soc_axis)                    # each table looked up once per step
    voc = p.voc_V[k] + w * (p.voc_V[k + 1] - p.voc_V[k])
    e = n * (voc - v_p - v_i)                          # = terminal_voltage
    charging_r = power_W < 0.0 or (power_W == 0.0 and v_p < 0.0)
    if charging_r:
        r_int = p.r_int_charge_ohm[k] + w * (p.r_int_charge_ohm[k + 1] - p.r_int_charge_ohm[k])
    else:
        r_int = p.r_int_discharge_ohm[k] + w * (p.r_int_discharge_ohm[k + 1] - p.r_int_discharge_ohm[k])
    tau_p, g_p, tau_i, g_i = branch_gains(p, r_int, dt)
    a, b = step_energy_coefficients(p, voc, _voc_slope(p, k), v_p, v_i, r_int, power_W < 0.0, dt,
                                    tau_p, g_p, tau_i, g_i)
    i = current_for_energy(n, a, b, power_W * dt)
    # the pack cannot give charge it does not hold, nor take more than it has room for: the
    # current is clamped so that SOC stays in [0, 1].  The envelope keeps every stable run far
    # from this; a run that gets here (a step's ISA power far beyond the start-of-step limit)
    # delivers less than the demand, its books open and it is reported invalid
    q_per_s = SECONDS_PER_HOUR * p.capacity_Ah / dt
    if i > soc * q_per_s:
        i = soc * q_per_s
    elif i < -(1.0 - soc) * q_per_s / p.coulombic_efficiency:
        i = -(1.0 - soc) * q_per_s / p.coulombic_efficiency
    vp_inf = i * r_int
    vi_inf = i * p.r_terminal_ohm
    v_p_new = v_p * (1.0 - g_p) + vp_inf * g_p
    v_i_new = v_i * (1.0 - g_i) + vi_inf * g_i
    i_eff = i if i > 0.0 else p.coulombic_efficiency * i
    soc_new = soc - i_eff * dt / (SECONDS_PER_HOUR * p.capacity_Ah)
    voc_mid = interp1(0.5 * (soc + soc_new), p.soc_axis, p.voc_V)
    ivp, ivp2 = branch_integrals(v_p, vp_inf, tau_p, g_p, dt)
    ivi, ivi2 = branch_integrals(v_i, vi_inf, tau_i, g_i, dt)
    heat = n * (ivp2 / r_int + ivi2 / p.r_terminal_ohm)
    coul = -(1.0 - p.coulombic_efficiency) * i * n * voc_mid * dt if i < 0.0 else 0.0
    chemical = (soc - soc_new) * SECONDS_PER_HOUR * p.capacity_Ah * n * voc_mid
    terminal = n * i * (voc_mid * dt - ivp - ivi)
    return soc_new, v_p_new, v_i_new, e, i, terminal, heat, coul, chemical
