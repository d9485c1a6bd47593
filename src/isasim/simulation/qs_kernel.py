"""The quasi-static (backward) loop (compiled by numba unless ISASIM_NO_JIT=1).

Contract
--------
1. The schedule is followed exactly.  Step ``k`` spans ``[t_k, t_k + dt]``; the vehicle speed
   is linear over it, from ``v_k`` to ``v_k+1`` (the schedule's values), so the acceleration
   is ``a = (v_k+1 - v_k) / dt`` and every flow is evaluated at the mid-step speed
   ``v = (v_k + v_k+1) / 2`` (aero at the speed whose drag power is the step's mean,
   :func:`aero_speed`).  No state is integrated but the battery's (exact RC step) and the
   engine's kinetic energy (point 3).
2. Backward, in signal-flow order reversed: wheel force -> gearbox input torque -> converter
   (locked: rigid; open: the pump speed solved from the turbine speed and torque) -> crank
   (accessories, ISA torque and spin drag, engine inertia) -> engine torque -> fuel from the
   engine map (cut off where the crank asks for less than the motoring torque; held at the
   full-load fuel where it asks for more, a *shortfall*) -> ISA electrical power -> battery.
   What the driveline cannot absorb while braking the friction brakes take.
3. Equations (SI, torques positive driving the wheels, see docs/QUASI_STATIC.md)::

       F_x  = m_eq(gear) a + F_aero + F_roll + F_grade + F_spin           (tractive force)
       T_in = F_x r / (g eta**s)                                          (gearbox input, s = sign F_x)
       T_e  = T_load + T_J + T_acc(w) + T_spin - T_ISA                    (engine brake torque)
       T_J  = J_e (w**2 - w_prev**2) / (2 dt w)                          (engine inertia)

   with ``T_load = T_in`` locked (``w = g v / r``) or the pump torque ``T_p(w, w_t)`` open
   (``w`` from :func:`pump_speed_for_turbine_torque`), ``w_prev`` the previous step's engine
   speed (idle at the start): the engine's kinetic energy changes by exactly
   ``J_e (w**2 - w_prev**2) / 2`` over the step.  A gear change between steps changes the
   turbine's share of ``m_eq``: ``0.5 (m_eq,old - m_eq,new) v**2`` is booked as shift loss
   (signed: > 0 on an upshift, the turbine's energy the clutch dissipates; < 0 on a downshift).
4. The crank's demand, for the dynamic programme (isasim.optimal.dp): ``crank_req[k] = (w, T)``,
   the crank speed [rad/s] and the torque [N*m] engine and ISA together must give the crank at it
   in step ``k`` (``T_e + T_ISA`` before the overrun clip: locked, below the motoring torque the
   friction brakes take the rest; open, the speed before the unfuelled crank is let run up, so
   that a generator may take what the fluid gives the crank beyond its drag there).
5. Books: the forward loop's flow vector (:data:`books.F`), each flow its power x ``dt``, and its
   stopped totals (a step of mean speed below :data:`books.STOPPED_M_S`); one output row per step
   (states at its start or at its mid-point, docs/QUASI_STATIC.md) and a final row (an empty
   interval).  The energy balance closes exactly by construction.
"""
import hashlib
import types
from typing import NamedTuple

import numpy as np

from .._jit import NO_JIT, jit
from ..components import battery as bat
from ..components import engine as eng
from ..components import isa as isa_m
from ..components.accessories import accessory_torque
from ..components.driveline import directed, spin_loss_torque
from ..components.torque_converter import (ROOT_ITERATIONS, ROOT_TOLERANCE, fluid_torques, illinois_update,
                                          pump_speed_for_turbine_torque)
from ..components.transmission import lockup_command, shift_decision
from ..components.vehicle_body import aero_force, grade_force, rolling_force
from ..units import G_ACCEL
from .books import F, FINAL, N_COLUMNS, N_FLOW, N_STATE, S, STOPPED_M_S, TOTALS, T, X
from .kernel import _package_digest, _source_digest, equivalent_masses
from .schedule import advance, sample

#: Indices of the loop's extra outputs (what the forward books have no key for).
EXTRA = ("shortfall_time_s", "shortfall_work_J", "converter_solves")


class QsSettings(NamedTuple):
    dt: float           # step [s]
    n_steps: int
    soc0: float         # initial SOC [-] (hybrid)
    replay: bool        # gears and lock-up from the given arrays, else the shift schedule


@jit
def aero_speed(v0, v1):
    """Speed [m/s] whose drag force times the mid speed is the step's mean drag power.

    With ``v`` linear from ``v0`` to ``v1``, the mean of ``v**3`` is ``(v0 + v1)(v0**2 + v1**2) / 4``;
    ``aero_force(v_a) v_mid`` equals it for ``v_a**2 = (v0 + v1)(v0**2 + v1**2) / (4 v_mid)``."""
    v_mid = 0.5 * (v0 + v1)
    if v_mid <= 0.0:
        return 0.0
    return np.sqrt((v0 + v1) * (v0 * v0 + v1 * v1) / (4.0 * v_mid))


@jit
def inertia_torque(j, w_prev, w, dt):
    """Crank torque [N*m] that changes the engine's kinetic energy from ``J w_prev**2 / 2`` to
    ``J w**2 / 2`` over ``dt`` at the speed ``w`` (> 0): ``J (w**2 - w_prev**2) / (2 dt w)``."""
    return 0.5 * j * (w * w - w_prev * w_prev) / (dt * w)


@jit
def crank_demand(pe, pacc, t_load, w, w_prev, t_other, dt):
    """Engine brake torque [N*m] the crank needs at ``w``: ``T_load + T_J + T_acc(w) - T_other``
    (``T_other = T_ISA - T_spin``, the ISA's net torque on the crank)."""
    return t_load + inertia_torque(pe.inertia_kgm2, w_prev, w, dt) + accessory_torque(pacc, w) - t_other


@jit
def unfuelled_speed(pe, pacc, ptc, w_t, w_lo, w_hi, w_prev, t_other, dt):
    """Open converter, engine unfuelled: the crank speed [rad/s] in ``[w_lo, w_hi]`` at which the
    fluid's torque on the crank carries the engine's motoring drag,
    ``T_p(w, w_t) + T_J + T_acc - T_other = T_b(w, 0)``.  ``h(w) = demand - T_b(w, 0)`` rises with
    ``w``: the Illinois root find of the converter solve (:func:`illinois_update`).  Returns
    ``w_lo`` when the demand there is already above the motoring torque (the engine is fuelled
    there), ``w_hi`` when it is below it there."""
    a, b = w_lo, w_hi
    fa = crank_demand(pe, pacc, fluid_torques(ptc, a, w_t)[0], a, w_prev, t_other, dt) - eng.brake_torque(pe, a, 0.0)
    if fa >= 0.0:
        return a
    fb = crank_demand(pe, pacc, fluid_torques(ptc, b, w_t)[0], b, w_prev, t_other, dt) - eng.brake_torque(pe, b, 0.0)
    if fb <= 0.0:
        return b
    c, side = a, 0
    for _ in range(ROOT_ITERATIONS):
        c = (a * fb - b * fa) / (fb - fa)
        fc = crank_demand(pe, pacc, fluid_torques(ptc, c, w_t)[0], c, w_prev, t_other, dt) \
            - eng.brake_torque(pe, c, 0.0)
        if abs(fc) <= ROOT_TOLERANCE * max(1.0, abs(fc + eng.brake_torque(pe, c, 0.0))):
            break
        a, fa, b, fb, side = illinois_update(a, fa, b, fb, c, fc, side)
    return c


@jit
def fuel_for_crank(pe, w, t_e):
    """``(m_f, shortfall)``: fuel per cylinder per cycle [kg] for the brake torque ``t_e`` [N*m] at
    ``w`` [rad/s] (the torque table's inverse), 0 at or below the motoring torque (cut off), the
    full-load fuel above the full-load torque, and by how much [N*m] the torque exceeds it (0 else)."""
    m_full = eng.full_load_fuel(pe, w)
    if t_e <= eng.brake_torque(pe, w, 0.0):
        return 0.0, 0.0
    t_full = eng.brake_torque(pe, w, m_full)
    if t_e > t_full:
        return m_full, t_e - t_full
    return eng.fuel_for_torque_jit(pe, w, t_e), 0.0


def _qs_loop(plant, cyc_t, cyc_v, cyc_grade, gear_in, lock_in, isa_in, cfg):
    """Run ``cfg.n_steps`` backward steps; returns ``(out, totals, final, extra, crank_req)`` (module docstring)."""
    pe, ptc, ptx, pdl, pb = plant.engine, plant.converter, plant.gearbox, plant.driveline, plant.body
    pi, pbat, has_isa, elec_W, pacc = plant.isa, plant.battery, plant.has_isa, plant.electrical_load_W, plant.accessories
    dt = cfg.dt
    out = np.zeros((cfg.n_steps + 1, N_COLUMNS))
    totals = np.zeros(len(TOTALS))
    extra = np.zeros(len(EXTRA))
    crank_req = np.zeros((cfg.n_steps, 2))
    f = np.zeros(N_FLOW)
    r = pb.wheel_radius_m
    i_fd = pdl.transfer_ratio * pdl.axle_ratio
    eta_fd = pdl.transfer_efficiency * pdl.axle_efficiency
    n_gears = ptx.ratios.shape[0]
    m_eqs = np.zeros(n_gears)
    for g in range(n_gears):
        m_eqs[g] = equivalent_masses(pb, pdl, ptc, ptx.ratios[g])[1]
    w_idle, w_top = pe.idle_speed_rad_s, pe.high_idle_speed_rad_s
    t0 = cyc_t[0]

    gear, gear_prev, t_gear, demand_prev = 1, 1, 1e3, 0.0
    w_prev = w_idle
    soc, v_p, v_i = cfg.soc0, 0.0, 0.0
    totals[T.soc_min] = cfg.soc0
    totals[T.soc_max] = cfg.soc0
    i_s = 0
    locked = False
    t_isa, e_term, i_bat, p_dis_now = 0.0, 0.0, 0.0, 0.0
    for k in range(cfg.n_steps):
        for j in range(N_FLOW):
            f[j] = 0.0
        # ---- schedule: linear speed over the step
        t = t0 + k * dt
        i_s = advance(cyc_t, i_s, t)
        v0 = sample(cyc_t, cyc_v, i_s, t)
        v1 = sample(cyc_t, cyc_v, advance(cyc_t, i_s, t + dt), t + dt)
        grade = sample(cyc_t, cyc_grade, advance(cyc_t, i_s, t + 0.5 * dt), t + 0.5 * dt)
        v = 0.5 * (v0 + v1)
        a = (v1 - v0) / dt
        moving = v > 0.0

        # ---- gear: replayed, or the shift schedule on the mid speed and the last step's demand
        if cfg.replay:
            gear = gear_in[k]
        else:
            gear = shift_decision(ptx, gear, v, demand_prev, t_gear)
        if gear != gear_prev:
            t_gear = 0.0
        m_eq = m_eqs[gear - 1]
        if gear != gear_prev:       # the turbine's kinetic energy at the shift (signed, module docstring)
            f[F.shift_loss_J] = 0.5 * (m_eqs[gear_prev - 1] - m_eq) * v0 * v0
        g_all = ptx.ratios[gear - 1] * i_fd
        eta_g = ptx.efficiency[gear - 1]
        eta = eta_g * eta_fd
        w_t = g_all * v / r

        # ---- wheel force and gearbox input torque
        sin_g, cos_g = np.sin(grade), np.cos(grade)
        normal = pb.mass_kg * G_ACCEL * cos_g
        f_aero = aero_force(pb, aero_speed(v0, v1))
        f_roll = rolling_force(pb, normal, v)
        f_grade = grade_force(pb, sin_g)
        f_spin = spin_loss_torque(pdl, i_fd * v / r) * i_fd / r
        f_req = m_eq * a + f_aero + f_roll + f_grade + f_spin if moving else 0.0
        s_req = 1.0 if f_req >= 0.0 else -1.0
        t_in_req = f_req * r / (g_all * directed(eta, s_req))
        braking = f_req < 0.0

        # ---- lock-up: replayed, or the gearbox controller's command (engaged at once)
        if cfg.replay:
            locked = lock_in[k] and w_t > 1.0
        else:
            locked = lockup_command(ptx, gear, w_t, braking, braking and isa_in[k] < 0.0, t_gear) and w_t > 1.0
        if locked and abs(t_in_req) > ptc.lockup_torque_Nm:
            locked = False          # beyond the clutch's capacity it slips: the fluid path

        # ---- the engine's speed, the ISA's torque on it, the engine's torque
        t_p, t_t = 0.0, 0.0
        if locked:
            w = w_t
        else:
            t_p, t_t = fluid_torques(ptc, w_idle, w_t)
            w = w_idle
            if t_in_req > t_t:
                w = pump_speed_for_turbine_torque(ptc, w_t, t_in_req, w_idle, w_top)
                extra[2] += 1.0
        t_isa, t_spin = 0.0, 0.0
        if has_isa:
            w_isa = isa_m.isa_speed(pi, w)
            machine = isa_m.max_torque(pi, w_isa) * pi.ratio
            t_isa = min(machine, max(-machine, isa_in[k]))
            p_dis_now, p_chg_now = bat.envelope_W(pbat, soc, v_p, v_i, dt)
            t_isa = isa_m.torque_in_envelope(pi, t_isa, w, p_dis_now - elec_W, p_chg_now + elec_W)
            t_spin = isa_m.spin_torque(pi, w_isa) * pi.ratio
        t_other = t_isa - t_spin
        if locked:
            t_in = t_in_req
            t_e = crank_demand(pe, pacc, t_in, w, w_prev, t_other, dt)
            t_mot = eng.brake_torque(pe, w, 0.0)
            crank_req[k, 0], crank_req[k, 1] = w, t_e + t_isa
            if t_e < t_mot:         # overrun: the engine gives its motoring torque, the brakes the rest
                t_e = t_mot
                t_in = t_mot - accessory_torque(pacc, w) - inertia_torque(pe.inertia_kgm2, w_prev, w, dt) + t_other
        else:
            t_p = fluid_torques(ptc, w, w_t)[0]
            t_e = crank_demand(pe, pacc, t_p, w, w_prev, t_other, dt)
            crank_req[k, 0], crank_req[k, 1] = w, t_e + t_isa
            if t_e < eng.brake_torque(pe, w, 0.0):
                # the fluid drives the crank harder than its drag: unfuelled, it turns faster, up to
                # where the fluid carries its drag
                w = unfuelled_speed(pe, pacc, ptc, w_t, w, max(w, w_t, w_prev), w_prev, t_other, dt)
                t_p = fluid_torques(ptc, w, w_t)[0]
                t_e = crank_demand(pe, pacc, t_p, w, w_prev, t_other, dt)
            t_p, t_t = fluid_torques(ptc, w, w_t)
            t_in = t_t
        t_acc = accessory_torque(pacc, w)

        # ---- fuel: the map's inverse, cut off below the motoring torque, held at full load
        m_full = eng.full_load_fuel(pe, w)
        m_f, short = fuel_for_crank(pe, w, t_e)
        if short > 0.0:
            extra[0] += dt
            extra[1] += short * w * dt
        mdot = eng.fuel_flow(pe, w, m_f)
        demand_prev = m_f / m_full if m_full > 0.0 and not braking else 0.0

        # ---- what reaches the wheels; the friction brakes take what is not needed
        s_dir = 1.0 if t_in > 0.0 else (-1.0 if t_in < 0.0 else 0.0)
        f_x = g_all * directed(eta, s_dir) * t_in / r
        f_brake = f_x - f_req
        t_out = ptx.ratios[gear - 1] * directed(eta_g, s_dir) * t_in
        w_o = i_fd * v / r

        # ---- books (each flow its power x dt)
        f[F.fuel_kg] = mdot * dt
        f[F.fuel_J] = mdot * pe.lhv_J_kg * dt
        f[F.engine_brake_work_J] = t_e * w * dt
        f[F.accessory_J] = t_acc * w * dt
        if not locked:
            f[F.converter_loss_J] = (t_p * w - t_t * w_t) * dt
        f[F.gearbox_loss_J] = (t_in * w_t - t_out * w_o) * dt
        f[F.driveline_loss_J] = (t_out * w_o - f_x * v + f_spin * v) * dt
        f[F.aero_J] = f_aero * v * dt
        f[F.rolling_J] = f_roll * v * dt
        f[F.grade_work_J] = f_grade * v * dt
        f[F.friction_brake_J] = f_brake * v * dt
        f[F.wheel_work_J] = f_x * v * dt
        f[F.distance_m] = v * dt
        if v < STOPPED_M_S:             # stopped at the step's mean speed: its time and fuel (books.TOTALS)
            totals[T.time_stopped_s] += dt
            totals[T.stopped_fuel_kg] += f[F.fuel_kg]

        # ---- ISA electrical side and battery (as the forward loop)
        soc_start = soc
        if has_isa:
            p_em = t_isa * w
            p_elec = isa_m.electrical_power_W(pi, t_isa / pi.ratio, pi.ratio * w)
            load = elec_W                    # p_dis_now: the envelope read above, at this step's SOC
            if p_elec + load > p_dis_now:
                load = p_dis_now - p_elec if p_dis_now > p_elec else 0.0
                f[F.electrical_shortfall_J] = (elec_W - load) * dt
            soc, v_p, v_i, e_term, i_bat, f[F.battery_terminal_J], f[F.battery_heat_J], \
                f[F.battery_coulombic_J], f[F.chemical_drawn_J] = bat.electrical_step(
                    pbat, soc, v_p, v_i, p_elec + load, dt)
            f[F.isa_work_J] = p_em * dt
            f[F.isa_electrical_J] = p_elec * dt
            f[F.isa_loss_J] = (p_elec - p_em + t_spin * w) * dt
            f[F.isa_spin_loss_J] = t_spin * w * dt
            f[F.electrical_accessory_J] = load * dt
            if p_em > 0.0:
                f[F.isa_motor_work_J] = p_em * dt
            else:
                f[F.isa_generator_work_J] = -p_em * dt
                if braking and m_f == 0.0:
                    f[F.regen_work_J] = -p_em * dt
            if soc < totals[T.soc_min]:
                totals[T.soc_min] = soc
            if soc > totals[T.soc_max]:
                totals[T.soc_max] = soc

        # ---- record: one row per step, its flows as the step's means
        for j in range(N_FLOW):
            totals[j] += f[j]
            out[k, N_STATE + j] = f[j] / dt
        o = out
        o[k, S.time_s], o[k, S.schedule_speed_m_s], o[k, S.speed_m_s], o[k, S.gear] = t, v0, v0, gear
        o[k, S.accelerator], o[k, S.brake_pedal] = demand_prev, max(0.0, f_brake) / pdl.brake_force_max_N
        o[k, S.engine_speed_rad_s], o[k, S.engine_torque_Nm], o[k, S.fuel_per_cycle_mg] = w, t_e, m_f * 1e6
        o[k, S.turbine_speed_rad_s], o[k, S.pump_torque_Nm], o[k, S.turbine_torque_Nm] = w_t, t_p, t_t
        o[k, S.lockup], o[k, S.friction_brake_torque_Nm] = 1.0 if locked else 0.0, f_brake * r
        o[k, S.normal_load_N], o[k, S.grade_rad], o[k, S.driver_torque_request_Nm] = normal, grade, t_e
        o[k, S.driver_power_request_W], o[k, S.isa_torque_Nm], o[k, S.soc] = t_e * w, t_isa, soc_start
        o[k, S.battery_voltage_V], o[k, S.battery_current_A] = e_term, i_bat
        o[k, S.engine_state], o[k, S.pm_mode] = eng.ENGINE_RUNNING, 0

        w_prev = w
        gear_prev = gear
        t_gear += dt

    # ---- the final row: the state at the end of the run (an empty interval)
    n = cfg.n_steps
    t_end = t0 + n * dt
    i_end = advance(cyc_t, i_s, t_end)
    v_end = sample(cyc_t, cyc_v, i_end, t_end)
    grade_end = sample(cyc_t, cyc_grade, i_end, t_end)
    o = out
    o[n, S.time_s], o[n, S.schedule_speed_m_s], o[n, S.speed_m_s], o[n, S.gear] = t_end, v_end, v_end, gear
    o[n, S.engine_speed_rad_s] = w_prev
    o[n, S.turbine_speed_rad_s] = ptx.ratios[gear - 1] * i_fd * v_end / r
    o[n, S.lockup] = 1.0 if locked else 0.0
    o[n, S.normal_load_N], o[n, S.grade_rad] = pb.mass_kg * G_ACCEL * np.cos(grade_end), grade_end
    o[n, S.isa_torque_Nm], o[n, S.soc] = t_isa, soc
    o[n, S.battery_voltage_V] = bat.terminal_voltage(pbat, soc, v_p, v_i) if has_isa else 0.0
    o[n, S.battery_current_A] = i_bat
    o[n, S.engine_state] = eng.ENGINE_RUNNING
    final = np.zeros(len(FINAL))
    final[X.speed_m_s], final[X.engine_speed_rad_s], final[X.gear] = v_end, w_prev, gear
    final[X.lockup], final[X.time_s] = 1.0 if locked else 0.0, t_end
    final[X.soc], final[X.v_polarization_V], final[X.v_incipient_V], final[X.isa_torque_Nm] = soc, v_p, v_i, t_isa
    return out, totals, final, extra, crank_req


_COMPILED = []


def qs_kernel():
    """The compiled :func:`_qs_loop`, named after a digest of its source and of the package sources it
    calls (as :func:`isasim.simulation.kernel.kernel_for` does: numba's disk cache checks only this
    file, so an edited component gets a new kernel)."""
    if not _COMPILED:
        digest = hashlib.sha1((_source_digest(_qs_loop) + _package_digest()).encode()).hexdigest()[:10]
        name = f"qs_loop_{digest}"
        fn = types.FunctionType(_qs_loop.__code__, _qs_loop.__globals__, name)
        fn.__qualname__ = name
        fn.__doc__ = _qs_loop.__doc__
        _COMPILED.append(fn if NO_JIT else jit(fn, entry=True, function_passes=False))
    return _COMPILED[0]
