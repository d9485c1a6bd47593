"""Compression-ignition engine: torque table, fuel-injection controller, crank dynamics.

Model (paper, section "Engine module", Fig. 7)
------------------------------------------------
* Brake torque comes from a table in engine speed and fuel mass injected per
  cylinder per cycle, ``T_b = T(omega, m_f)`` [N·m] (the paper's look-up table),
  built by :mod:`isasim.components.engine_map` from a public measured fuel map
  (ADVISOR FC_CI119) scaled at equal load fraction to the paper's full-load curve,
  so the measured BSFC island is kept.  With no fuel the engine absorbs its
  friction (motoring) torque ``T_fr``.
* Fuel flow [kg/s] of a 4-stroke engine: ``mdot_f = m_f * n_cyl * omega / (4 pi)``.
* Fuel-injection controller: the demand fraction ``d`` in [0, 1] (from the power
  management / driver) gives ``m_f = d * m_f,max(omega)`` where ``m_f,max`` is the
  full-load fuelling; then
    - rated-speed governor: the fuel limit falls linearly from full at the rated
      speed to zero at the high-idle speed;
    - boost (turbo-lag) limit: ``m_f <= m_f,max * (f_na + (1 - f_na) * b)`` with the
      normalised boost ``b`` obeying ``tau_b db/dt = m_f / m_f,max - b``;
    - idle governor: a PI governor on ``omega_idle - omega`` sets a fuel floor;
    - fuel cut-off on overrun: with zero demand above the cut-off speed, no fuel.
* Start and stop (hybrid): the engine is off, cranking (spun by the ISA) or
  running.  Off -> cranking when the power management asks it to run and a starter
  exists; fuel is admitted once cranking has passed ``FIRE_FRACTION`` x idle speed;
  cranking -> running at ``RUN_FRACTION`` x idle; running -> off when asked to stop
  (fuel cut at once; the crank coasts down and is held at rest below ``STOPPED_RAD_S``).
* Crankshaft dynamics (paper eq. 7): ``I_e domega/dt = T_b + T_ISA - T_load``, with
  ``T_load`` the converter pump torque, lock-up clutch torque and accessory torque
  (integrated by the simulation loop, which owns the state).

Sign conventions: speeds >= 0; brake torque positive when the engine drives the
crankshaft; fuel quantities >= 0.  Units: SI throughout (rad/s, N·m, kg, J).
"""
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..interp import bracket, interp1, interp2

FOUR_PI = 4.0 * np.pi
ENGINE_OFF, ENGINE_CRANKING, ENGINE_RUNNING = 0, 1, 2
FIRE_FRACTION = 0.3          # fuel is admitted above this fraction of idle speed (210 rpm) while cranking
RUN_FRACTION = 0.9           # cranking ends at this fraction of idle speed
STOPPED_RAD_S = 5.0          # an unfuelled engine below this speed stops (static friction holds it)


class EngineParams(NamedTuple):
    n_cyl: float                 # number of cylinders [-]
    displacement_m3: float       # swept volume [m^3]
    inertia_kgm2: float          # crank + flywheel + converter impeller [kg·m^2]
    lhv_J_kg: float              # fuel lower heating value [J/kg]
    idle_speed_rad_s: float
    rated_speed_rad_s: float     # full fuel up to here
    high_idle_speed_rad_s: float  # rated-speed governor reaches zero fuel here
    cutoff_speed_rad_s: float    # overrun fuel cut-off above this speed at zero demand
    idle_kp: float               # idle governor gain [kg/(rad/s)] per cylinder-cycle
    idle_ki: float               # idle governor integral gain [kg/rad]
    boost_tau_s: float           # turbo-lag time constant [s]
    boost_na_fraction: float     # fuel fraction available with no boost [-]
    speed_axis_rad_s: np.ndarray  # table axis [rad/s]
    fuel_axis_kg: np.ndarray     # fuel per cylinder per cycle axis [kg]
    torque_table_Nm: np.ndarray  # T_b[speed, fuel]
    max_fuel_kg: np.ndarray      # full-load fuel per cylinder per cycle vs speed [kg]
    friction_Nm: np.ndarray      # friction torque vs speed (positive drag) [N·m]
    full_load_Nm: np.ndarray     # full-load brake torque vs speed [N·m]


# ----------------------------------------------------------------------------------
# Equations used by the loop (compiled)
# ----------------------------------------------------------------------------------
@jit
def brake_torque(p, speed, m_f):
    """Brake torque [N·m] at ``speed`` [rad/s] with ``m_f`` [kg/cyl/cycle] (the paper's table)."""
    return interp2(speed, m_f, p.speed_axis_rad_s, p.fuel_axis_kg, p.torque_table_Nm)


@jit
def fuel_flow(p, speed, m_f):
    """Fuel mass flow [kg/s] of a four-stroke engine: m_f * n_cyl * omega / (4 pi)."""
    if speed <= 0.0:
        return 0.0
    return m_f * p.n_cyl * speed / FOUR_PI


@jit
def full_load_fuel(p, speed):
    """Full-load fuel per cylinder per cycle [kg] at ``speed`` after the rated-speed governor."""
    rated, high_idle = p.rated_speed_rad_s, p.high_idle_speed_rad_s     # (fields first: see _jit.py)
    m_max = interp1(speed, p.speed_axis_rad_s, p.max_fuel_kg)
    if speed > rated:
        g = (high_idle - speed) / (high_idle - rated)
        g = min(1.0, max(0.0, g))
        m_max *= g
    return m_max


@jit
def boost_limited_fuel(p, m_full, boost):
    """Most fuel per cylinder per cycle [kg] the present boost allows: m_full (f_na + (1 - f_na) b)."""
    return m_full * (p.boost_na_fraction + (1.0 - p.boost_na_fraction) * boost)


@jit
def fuel_command(p, demand, speed, boost, idle_integral):
    """Fuel-injection controller: fuel per cylinder per cycle [kg] for a demand fraction.

    Returns ``(m_f, m_f_unlimited_full_load)``.  ``boost`` in [0, 1] is the
    normalised boost state; ``idle_integral`` [rad] the idle governor's integral of
    the speed error.
    """
    m_full = full_load_fuel(p, speed)
    m_boost = boost_limited_fuel(p, m_full, boost)       # (every use of p before a branch: see _jit.py)
    cutoff = p.cutoff_speed_rad_s
    m_f = demand * m_full
    # idle governor (PI on the speed error); also the floor at low demand
    err = p.idle_speed_rad_s - speed
    m_gov = p.idle_kp * err + p.idle_ki * idle_integral
    if demand <= 0.0 and speed > cutoff:
        m_gov = 0.0                       # overrun fuel cut-off
    if m_gov > m_f:
        m_f = m_gov
    # boost (turbo-lag) limit
    if m_f > m_boost:
        m_f = m_boost
    if m_f < 0.0:
        m_f = 0.0
    return m_f, m_full


# The per-step state functions below take scalars, not EngineParams: called every step, a
# parameter record holding arrays costs the loop about a fifth of its time (measured).
@jit
def boost_step(m_f, m_full, boost, tau_s, dt):
    """Normalised boost after one explicit step of ``tau_b db/dt = m_f / m_f,max - b``, kept in [0, 1]."""
    target = m_f / m_full if m_full > 0.0 else 0.0
    boost += (target - boost) / tau_s * dt
    if boost > 1.0:
        return 1.0
    if boost < 0.0:
        return 0.0
    return boost


@jit
def idle_governor_step(engine_on, speed, idle_integral, idle_speed, cutoff_speed, dt):
    """The idle governor's integral [rad] after one step: it integrates ``omega_idle - omega``
    below the cut-off speed while the engine is on, never below zero."""
    if engine_on and speed < cutoff_speed:
        idle_integral += (idle_speed - speed) * dt
        if idle_integral < 0.0:
            idle_integral = 0.0
    return idle_integral


@jit
def crank_speed(speed_new, state, locked):
    """The crank speed after a step, never negative; an unfuelled engine that is off and below
    ``STOPPED_RAD_S`` stops (static friction holds it) unless the locked driveline turns it."""
    if speed_new < 0.0:
        return 0.0
    if state == ENGINE_OFF and speed_new < STOPPED_RAD_S and not locked:
        return 0.0
    return speed_new


@jit
def next_state(state, run_cmd, has_starter, speed, idle_speed):
    """Engine state after the power management's run command: ``(state, started)``."""
    if state == ENGINE_RUNNING and not run_cmd:
        return ENGINE_OFF, False
    if state == ENGINE_OFF and run_cmd and has_starter:
        return ENGINE_CRANKING, True
    if state == ENGINE_CRANKING and speed >= RUN_FRACTION * idle_speed:
        return ENGINE_RUNNING, False
    return state, False


@jit
def is_fuelled(state, speed, idle_speed):
    """Whether the injectors may deliver fuel: running, or cranking above ``FIRE_FRACTION`` x idle."""
    return state == ENGINE_RUNNING or (state == ENGINE_CRANKING and speed >= FIRE_FRACTION * idle_speed)


@jit
def friction_torque(p, speed):
    """Friction (motoring) torque [N·m], positive drag."""
    return interp1(speed, p.speed_axis_rad_s, p.friction_Nm)


# ----------------------------------------------------------------------------------
# Steady-state helpers (plain numpy; for BSFC maps, tests and power management)
# ----------------------------------------------------------------------------------
def fuel_for_torque(p, speed, torque):
    """Fuel per cylinder per cycle [kg] that gives brake ``torque`` at ``speed`` (table inverse).

    :func:`fuel_for_torque_jit`, but NaN outside [motoring torque, table maximum]
    instead of clamped.
    """
    if not brake_torque(p, speed, 0.0) <= torque <= brake_torque(p, speed, p.fuel_axis_kg[-1]):
        return np.nan
    return float(fuel_for_torque_jit(p, speed, torque))


def bsfc_g_kWh(p, speed, torque):
    """Brake specific fuel consumption [g/kWh] at a steady point: :func:`bsfc_jit`, NaN where the
    power is not positive or the torque is beyond the table."""
    if torque <= 0.0 or speed <= 0.0 or speed * torque <= 0.0:
        return np.nan
    m_f = fuel_for_torque(p, speed, torque)          # (inverted once: bsfc_jit's own steps with it)
    if np.isnan(m_f):
        return np.nan
    return float(fuel_flow(p, speed, m_f) * 3.6e9 / (speed * torque))


@jit
def fuel_for_torque_jit(p, speed, torque):
    """Table inverse: fuel per cylinder per cycle [kg] for brake ``torque`` at ``speed``.

    The table is bilinear, hence linear in fuel at a fixed speed within each cell, so the
    inverse is exact.  Clamped to [0, table maximum].
    """
    i, a = bracket(speed, p.speed_axis_rad_s)
    tab = p.torque_table_Nm
    fx = p.fuel_axis_kg
    m = fx.shape[0]
    t0 = (1.0 - a) * tab[i, 0] + a * tab[i + 1, 0]
    if torque <= t0:
        return 0.0
    t_top = (1.0 - a) * tab[i, m - 1] + a * tab[i + 1, m - 1]
    if torque >= t_top:
        return fx[m - 1]
    lo = 0
    hi = m - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if (1.0 - a) * tab[i, mid] + a * tab[i + 1, mid] <= torque:
            lo = mid
        else:
            hi = mid
    tl = (1.0 - a) * tab[i, lo] + a * tab[i + 1, lo]
    th = (1.0 - a) * tab[i, hi] + a * tab[i + 1, hi]
    return fx[lo] + (torque - tl) / (th - tl) * (fx[hi] - fx[lo])


@jit
def bsfc_jit(p, speed, torque):
    """Compiled BSFC [g/kWh] at a steady point; +inf where the brake power is not positive."""
    flow = fuel_flow(p, speed, fuel_for_torque_jit(p, speed, torque))   # (p before the branch: see _jit.py)
    power = speed * torque
    if torque <= 0.0 or speed <= 0.0 or power <= 0.0:
        return np.inf
    return flow * 3.6e9 / power
