"""The fixed-step forward simulation loop (compiled by numba unless ISASIM_NO_JIT=1).

Contract
--------
1. One explicit fixed step ``dt`` for every continuous state: engine speed, vehicle
   speed, boost, idle-governor integral, driver integral, heave compression and its
   rate, ISA torque (first-order lag), battery SOC and its two RC voltages.  Discrete
   states: gear (1-based), time in gear, lock-up (locked/open) and its timer, engine
   state (off / cranking / running), the strategy's held decision and its own state.
2. Each step is a sequence of component calls in signal-flow order (docs/ARCHITECTURE.md):
   schedule -> body forces -> pedal source (the driver) -> gearbox controller (shift
   impact, lock-up command) -> engine capability -> power management (every
   ``decide_every`` steps) -> engine state -> ISA torque -> fuel injection -> brakes ->
   converter or rigid driveline -> vehicle and crank update (standstill clamp) -> books
   -> battery -> lock-up engagement impact -> heave -> engine sub-states -> record.
   Torques are evaluated at the start of the step (explicit Euler).
3. Energy books: each mechanical flow is torque x mid-step speed x dt, which makes the
   discrete energy balance of each rigid body exact; impacts (shift, lock-up) book the
   kinetic energy they lose.  All of a step's flows go into one vector ``f`` (indices
   :data:`books.F`) that updates both the totals and the open output interval; a step whose
   mean speed is below :data:`books.STOPPED_M_S` also adds its time and fuel to the stopped totals.
4. Outputs: a row of :data:`books.COLUMNS` every ``record_every`` steps (the states
   at the start of the interval, or after its first step for those the step updates
   first, see docs/OUTPUT.md; the flows as means over it), the totals
   (:data:`books.TOTALS`), the final state (:data:`books.FINAL`) and the strategy's state.
5. Two functions are bound into the loop by :func:`kernel_for`: the strategy's
   ``decide`` and the pedal source (the driver, or a bench test's fixed pedals); the
   loop knows nothing else about either.
"""
import dis
import enum
import hashlib
import importlib.metadata
import types
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._jit import NO_JIT, jit, sources_digest
from ..components import battery as bat
from ..components import engine as eng
from ..components import isa as isa_m
from ..components.accessories import accessory_torque
from ..components.driveline import (blended_friction_force, crank_brake_torque, directed, rigid_acceleration,
                                    spin_loss_torque)
from ..components.driver import DRIVE, NEUTRAL
from ..components.torque_converter import engagement_impact, regen_turbine_torque, slip_closes, slipping_torques
from ..components.transmission import lockup_command, shift_decision, shift_impact
from ..components.vehicle_body import (aero_force, grade_force, heave_accel, heave_step, rolling_force,
                                      standstill_clamp, static_compression)
from ..strategies.base import MISSING_RETURN, Components, DecisionInputs, checked_decide, returns_problem
from .books import F, N_COLUMNS, N_FLOW, N_STATE, S, STOPPED_M_S, TOTALS, T, X, FINAL
from .schedule import advance, sample


class Settings(NamedTuple):
    dt: float                # step [s]
    n_steps: int
    record_every: int        # steps per output row
    decide_every: int        # steps per decision
    v0: float                # initial vehicle speed [m/s]
    omega0: float            # initial engine speed [rad/s]
    gear0: int               # initial gear (1-based)
    soc0: float              # initial SOC [-]


@jit
def equivalent_masses(pb, pdl, ptc, ratio):
    """(m_eq without turbine, m_eq with turbine) [kg] for a gearbox ratio."""
    r = pb.wheel_radius_m
    base = pb.mass_kg + (pdl.wheel_inertia_kgm2 + pdl.prop_inertia_kgm2 * pdl.axle_ratio ** 2) / (r * r)
    g = ratio * pdl.transfer_ratio * pdl.axle_ratio
    return base, base + ptc.turbine_inertia_kgm2 * g * g / (r * r)


@jit
def record_states(o, i, t, v_ref, v, gear, accel, brake, w_e, t_eng, m_f, boost, w_t, t_p, t_t, locked, f_brake_act,
                  r, normal, grade, t_driver, t_isa, soc, e_term, i_bat, engine_state, mode):
    """Row ``i`` of the output ``o``: the states of :data:`books.STATES` (SI; fuel per cycle [mg] from
    ``m_f`` [kg], the friction brake's torque at the wheels from its force ``f_brake_act`` and the
    wheel radius ``r``, the driver's power request from his torque and the engine speed).  A
    function of its own, not the loop's statements, so that every loop compiles it once (about
    an eighth of the loop's own compile time, issue 12)."""
    o[i, S.time_s] = t
    o[i, S.schedule_speed_m_s] = v_ref
    o[i, S.speed_m_s] = v
    o[i, S.gear] = gear
    o[i, S.accelerator] = accel
    o[i, S.brake_pedal] = brake
    o[i, S.engine_speed_rad_s] = w_e
    o[i, S.engine_torque_Nm] = t_eng
    o[i, S.fuel_per_cycle_mg] = m_f * 1e6
    o[i, S.boost] = boost
    o[i, S.turbine_speed_rad_s] = w_t
    o[i, S.pump_torque_Nm] = t_p
    o[i, S.turbine_torque_Nm] = t_t
    o[i, S.lockup] = 1.0 if locked else 0.0
    o[i, S.friction_brake_torque_Nm] = f_brake_act * r
    o[i, S.normal_load_N] = normal
    o[i, S.grade_rad] = grade
    o[i, S.driver_torque_request_Nm] = t_driver
    o[i, S.driver_power_request_W] = t_driver * w_e
    o[i, S.isa_torque_Nm] = t_isa
    o[i, S.soc] = soc
    o[i, S.battery_voltage_V] = e_term
    o[i, S.battery_current_A] = i_bat
    o[i, S.engine_state] = engine_state
    o[i, S.pm_mode] = mode


#: Bound per kernel by :func:`kernel_for` (see the module docstring, point 5).
decide = None
pedal_source = None


def _loop(plant, sp, sstate, pp, cyc_t, cyc_v, cyc_grade, cfg):
    """Integrate ``cfg.n_steps`` steps; returns ``(out, totals, final, strategy_state)``.

    ``out`` has one row per output interval (states at its start, flows as its means) and one
    last row: the state at the end of the run, whose interval is empty (flows 0)."""
    pe, ptc, ptx, pdl, pb, pd = plant.engine, plant.converter, plant.gearbox, plant.driveline, plant.body, plant.driver
    pi, pbat, has_isa, elec_W = plant.isa, plant.battery, plant.has_isa, plant.electrical_load_W
    dt = cfg.dt
    n_rec = (cfg.n_steps + cfg.record_every - 1) // cfg.record_every + 1     # + the final state
    out = np.zeros((n_rec, N_COLUMNS))
    totals = np.zeros(len(TOTALS))
    f = np.zeros(N_FLOW)            # this step's flows
    interval = np.zeros(N_FLOW)     # the open output interval's flows
    n_in_interval = 0               # steps in the open output interval (row ``row``)
    row = np.int64(0)               # (typed, not the literal 0: record_states is compiled for one row type)
    next_decision, n_decisions = 0, 0
    r = pb.wheel_radius_m
    i_fd = pdl.transfer_ratio * pdl.axle_ratio
    eta_fd = pdl.transfer_efficiency * pdl.axle_efficiency
    coupled = pp.selector != NEUTRAL
    j_turbine = ptc.turbine_inertia_kgm2 / (r * r)
    n_gears = ptx.ratios.shape[0]
    m_bases, m_eqs = np.zeros(n_gears), np.zeros(n_gears)      # equivalent masses per gear
    for g in range(n_gears):
        m_bases[g], m_eqs[g] = equivalent_masses(pb, pdl, ptc, ptx.ratios[g])
    t0 = cyc_t[0]
    comp = Components(pe, pi, pbat)      # what a strategy's decide sees of the components

    v, w_e, gear, soc = cfg.v0, cfg.omega0, cfg.gear0, cfg.soc0
    t_gear, locked, lock_t, boost, idle_int, drv_int = 1e3, np.bool_(False), 0.0, 0.0, 0.0, 0.0
    i_now, i_la = np.int64(0), np.int64(0)     # (typed: a literal 0 compiles advance twice)
    delta = static_compression(pb, np.cos(cyc_grade[0]))
    delta_dot = 0.0
    grade_now, cos_g, sin_g = np.nan, 1.0, 0.0
    v_p, v_i, t_isa, t_isa_cmd, engine_on_cmd, mode = 0.0, 0.0, 0.0, 0.0, True, np.int64(0)
    engine_state = eng.ENGINE_RUNNING if cfg.omega0 > 0.0 else eng.ENGINE_OFF
    t_crank_max, t_mot_max, t_gen_max, e_term, i_bat, p_dis_now = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    totals[T.soc_min] = cfg.soc0
    totals[T.soc_max] = cfg.soc0
    accel, brake, t_eng, m_f, t_p, t_t, f_brake_act, t_driver = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0

    for k in range(cfg.n_steps):
        for j in range(N_FLOW):         # (a loop, not f[:] = 0: a slice is a view, refcounted)
            f[j] = 0.0
        # ---- schedule
        t = t0 + k * dt
        i_now = advance(cyc_t, i_now, t)
        i_la = advance(cyc_t, i_la, t + pd.lookahead_s)
        v_ref = sample(cyc_t, cyc_v, i_now, t)
        v_la = sample(cyc_t, cyc_v, i_la, t + pd.lookahead_s)
        grade = sample(cyc_t, cyc_grade, i_now, t)
        if grade != grade_now:          # trigonometry only when the grade changes
            grade_now, cos_g, sin_g = grade, np.cos(grade), np.sin(grade)

        # ---- body forces and the pedal source (the driver)
        m_base, m_eq = m_bases[gear - 1], m_eqs[gear - 1]
        if not coupled:
            m_eq = m_base               # neutral: the turbine is not on the wheels
        h_acc, normal = heave_accel(pb, cos_g, delta, delta_dot)
        f_roll_max = rolling_force(pb, normal, v)
        f_grade = grade_force(pb, sin_g)
        accel, brake, drv_int = pedal_source(pp, pd, pb, m_eq, v, v_ref, (v_la - v_ref) / pd.lookahead_s,
                                             f_roll_max, f_grade, drv_int, dt)
        braking = brake > 0.0
        standstill = v_ref <= 0.0 and v < pd.stop_speed_m_s and braking

        # ---- gearbox controller: shift (an inelastic impact), lock-up command
        new_gear = shift_decision(ptx, gear, v, accel, t_gear) if pp.selector == DRIVE else gear
        if new_gear != gear:
            v, f[F.shift_loss_J] = shift_impact(m_base, j_turbine, ptx.ratios[gear - 1] * i_fd,
                                                ptx.ratios[new_gear - 1] * i_fd, v)
            gear = new_gear
            m_base, m_eq = m_bases[gear - 1], m_eqs[gear - 1]
            t_gear = 0.0
            locked = False
        g_all = ptx.ratios[gear - 1] * i_fd
        eta_g = ptx.efficiency[gear - 1]
        eta = eta_g * eta_fd
        w_t = g_all * v / r
        lock_cmd = coupled and lockup_command(ptx, gear, w_t, braking, braking and t_isa_cmd < 0.0, t_gear)
        lock_t = lock_t + dt if lock_cmd else 0.0
        locked = locked and lock_cmd

        # ---- the driver's torque request and the engine's present capability
        m_full = eng.full_load_fuel(pe, w_e)
        t_driver = eng.brake_torque(pe, w_e, accel * m_full)
        t_full = eng.brake_torque(pe, w_e, eng.boost_limited_fuel(pe, m_full, boost))
        f_brake_req = brake * pdl.brake_force_max_N

        # ---- power management at its decision rate; the ISA's window is held in between
        if k == next_decision:
            next_decision += cfg.decide_every
            w_isa, p_dis, p_chg, voc, e_now = 0.0, 0.0, 0.0, 0.0, 0.0
            if has_isa:
                starting = engine_state != eng.ENGINE_RUNNING
                p_dis, p_chg, p_raw, voc, e_now = bat.decision_limits(pbat, soc, v_p, v_i, starting)
                w_isa, t_mot_max, t_gen_max, t_crank_max = isa_m.crank_torque_limits(
                    pi, w_e, p_dis, p_chg, p_raw, elec_W, starting)
            x = DecisionInputs(
                time_s=t - t0, decision_index=n_decisions, speed_m_s=v, schedule_speed_m_s=v_ref,
                lookahead_speed_m_s=v_la, lookahead_s=pd.lookahead_s, grade_rad=grade, gear=gear,
                converter_locked=locked, accelerator=accel, braking=braking,
                brake_torque_request_Nm=crank_brake_torque(f_brake_req, g_all, eta, r), standstill=standstill,
                wants_to_move=v_la > 0.0, engine_state=engine_state,
                engine_running=engine_state == eng.ENGINE_RUNNING, engine_speed_rad_s=w_e, driver_torque_Nm=t_driver,
                full_load_torque_Nm=t_full, isa_speed_rad_s=w_isa, isa_torque_Nm=t_isa, motor_torque_max_Nm=t_mot_max,
                generator_torque_max_Nm=t_gen_max, soc=soc, open_circuit_voltage_V=voc, terminal_voltage_V=e_now,
                discharge_power_max_W=p_dis, charge_power_max_W=p_chg, electrical_load_W=elec_W)
            t_isa_cmd, engine_on_cmd, mode = decide(sp, comp, x, sstate)
            n_decisions += 1

        # ---- engine state (off / cranking by the ISA / running), ISA torque through its lag and window
        engine_state, started = eng.next_state(engine_state, engine_on_cmd, has_isa, w_e, pe.idle_speed_rad_s)
        if started:
            totals[T.engine_starts] += 1.0
        if has_isa:
            cranking = engine_state == eng.ENGINE_CRANKING
            cmd = t_crank_max if cranking else (t_isa_cmd if engine_state == eng.ENGINE_RUNNING else 0.0)
            machine = isa_m.max_torque(pi, isa_m.isa_speed(pi, w_e)) * pi.ratio
            t_isa = isa_m.torque_step(t_isa, cmd, dt, pi.lag_tau_s, t_crank_max if cranking else t_mot_max, -t_gen_max,
                                      machine)
            # the pack's physical envelope now: the electrical load first, the ISA what is left
            p_dis_now, p_chg_now = bat.envelope_W(pbat, soc, v_p, v_i, dt)
            if isa_m.may_exceed(t_isa, w_e, p_dis_now - elec_W, p_chg_now + elec_W):
                t_isa = isa_m.torque_in_envelope(pi, t_isa, w_e, p_dis_now - elec_W, p_chg_now + elec_W)

        # ---- fuel injection: in traction the power management sets the engine torque T_drv - T_ISA
        fuelled = eng.is_fuelled(engine_state, w_e, pe.idle_speed_rad_s)
        m_f = 0.0
        if fuelled:
            demand = accel
            if has_isa and not braking and engine_state == eng.ENGINE_RUNNING and m_full > 0.0:
                demand = min(1.0, eng.fuel_for_torque_jit(pe, w_e, t_driver - t_isa) / m_full)
            m_f, m_full = eng.fuel_command(pe, demand, w_e, boost, idle_int)
        else:
            idle_int = 0.0
        t_eng = eng.brake_torque(pe, w_e, m_f)
        mdot = eng.fuel_flow(pe, w_e, m_f)
        t_acc = accessory_torque(plant.accessories, w_e)
        t_spin = isa_m.spin_torque(pi, isa_m.isa_speed(pi, w_e)) * pi.ratio if has_isa else 0.0
        t_src = t_eng - t_acc + t_isa - t_spin

        # ---- brakes (blended: the regenerative torque reaching the wheels, friction the rest), resistances
        f_brake = blended_friction_force(f_brake_req, t_isa, g_all, eta, r)     # (the rigid path's)
        f_aero = aero_force(pb, v)
        f_spin = spin_loss_torque(pdl, i_fd * v / r) * i_fd / r
        f_res = f_aero + f_roll_max + f_grade + f_spin

        # ---- driveline: locked (one rigid body) or through the converter
        t_p, t_t, t_c = 0.0, 0.0, 0.0
        if locked:
            a, t_in, s_dir = rigid_acceleration(eta, g_all, r, t_src, f_res, f_brake, m_eq, pe.inertia_kgm2)
            locked = abs(t_in) <= ptc.lockup_torque_Nm        # else the clutch slips
            t_c = t_in
            dw_e = g_all * a / r
        if not locked:
            t_p, t_t, t_c = slipping_torques(ptc, w_e, w_t, lock_cmd, lock_t)
            if not coupled:
                t_p, t_t = 0.0, 0.0
            t_in = t_t + t_c if coupled else 0.0
            f_brake = blended_friction_force(f_brake_req, regen_turbine_torque(t_isa, t_src, t_p, t_t, t_c),
                                             g_all, eta, r)
            s_dir = 1.0 if t_in >= 0.0 else -1.0
            dw_e = (t_src - t_p - t_c) / pe.inertia_kgm2
        f_x = g_all * directed(eta, s_dir) * t_in / r
        if not locked:
            a = (f_x - f_res - f_brake) / m_eq

        # ---- vehicle and crank update (a stopped vehicle is held, never pushed back)
        v_new, f_brake_act, f_roll = standstill_clamp(v, v + a * dt, dt, m_eq, f_brake, f_roll_max)
        w_raw = g_all * v_new / r if locked else w_e + dw_e * dt
        locked = locked and v_new > 0.0
        w_e_new = eng.crank_speed(w_raw, engine_state, locked)

        # ---- mechanical books, mid-step speeds
        v_mid = 0.5 * (v + v_new)
        we_mid = 0.5 * (w_e + w_raw)        # = (w_e + w_e_new) / 2 unless the crank was stopped below
        if w_raw < 0.0:
            # the crank stops inside the step, at t* = dt w_e / (w_e - w_raw): its torques work until then,
            # at the mean speed w_e / 2, so sum(T) we_mid dt = J dw_e we_mid dt = -J w_e^2 / 2 exactly
            we_mid = 0.5 * w_e * w_e / (w_e - w_raw)
        wt_mid = g_all * v_mid / r
        wo_mid = i_fd * v_mid / r
        t_out = ptx.ratios[gear - 1] * directed(eta_g, s_dir) * t_in
        f[F.fuel_kg] = mdot * dt
        f[F.fuel_J] = mdot * pe.lhv_J_kg * dt
        f[F.engine_brake_work_J] = t_eng * we_mid * dt
        if w_e_new == 0.0 and w_raw > 0.0:
            # an unfuelled crank below STOPPED_RAD_S is held by static friction: its kinetic energy
            # J w^2 / 2 becomes engine friction heat (booked as negative brake work, i.e. engine loss)
            f[F.engine_brake_work_J] -= 0.5 * pe.inertia_kgm2 * w_raw * w_raw
        f[F.accessory_J] = t_acc * we_mid * dt
        if not locked:
            f[F.converter_loss_J] = (t_p * we_mid - t_t * wt_mid) * dt
            f[F.clutch_loss_J] = t_c * (we_mid - wt_mid) * dt
        f[F.gearbox_loss_J] = (t_in * wt_mid - t_out * wo_mid) * dt
        f[F.driveline_loss_J] = (t_out * wo_mid - f_x * v_mid + f_spin * v_mid) * dt
        f[F.aero_J] = f_aero * v_mid * dt
        f[F.rolling_J] = f_roll * v_mid * dt
        f[F.friction_brake_J] = f_brake_act * v_mid * dt
        f[F.grade_work_J] = f_grade * v_mid * dt
        f[F.wheel_work_J] = f_x * v_mid * dt
        f[F.distance_m] = v_mid * dt
        if v_mid < STOPPED_M_S:         # stopped at the step's mean speed: its time and fuel (books.TOTALS)
            totals[T.time_stopped_s] += dt
            totals[T.stopped_fuel_kg] += f[F.fuel_kg]
        if engine_state == eng.ENGINE_OFF:
            f[F.engine_off_time_s] = dt

        # ---- ISA electrical side and battery (eq. 6; exact RC update and exact books)
        if has_isa:
            p_isa_em = t_isa * we_mid                  # electromagnetic (commanded) torque's power
            p_isa_mech = p_isa_em - t_spin * we_mid    # on the crank: less the spin drag
            p_isa_elec = isa_m.electrical_power_W(pi, t_isa / pi.ratio, pi.ratio * we_mid)
            load = elec_W
            if p_isa_elec + load > p_dis_now:          # the accessories get what the pack can still give
                load = p_dis_now - p_isa_elec if p_dis_now > p_isa_elec else 0.0
                f[F.electrical_shortfall_J] = (elec_W - load) * dt
            soc, v_p, v_i, e_term, i_bat, f[F.battery_terminal_J], f[F.battery_heat_J], \
                f[F.battery_coulombic_J], f[F.chemical_drawn_J] = bat.electrical_step(
                    pbat, soc, v_p, v_i, p_isa_elec + load, dt)
            f[F.isa_work_J] = p_isa_em * dt
            f[F.isa_electrical_J] = p_isa_elec * dt
            f[F.isa_loss_J] = (p_isa_elec - p_isa_mech) * dt      # the spin loss included
            f[F.isa_spin_loss_J] = t_spin * we_mid * dt
            f[F.electrical_accessory_J] = load * dt
            if p_isa_em > 0.0:
                f[F.isa_motor_work_J] = p_isa_em * dt
            else:
                f[F.isa_generator_work_J] = -p_isa_em * dt
                if braking and m_f == 0.0:     # generator fed by the vehicle, not by fuel
                    f[F.regen_work_J] = -p_isa_em * dt
            if soc < totals[T.soc_min]:          # (ifs: numba's min/max cost 10 % of the hybrid's time)
                totals[T.soc_min] = soc
            if soc > totals[T.soc_max]:
                totals[T.soc_max] = soc

        # ---- lock-up engagement when the slip closes (inelastic, loss booked to the clutch)
        if (not locked) and lock_cmd and w_e_new > 0.0 and v_new > 0.0:
            if slip_closes(w_e, w_t, w_e_new, g_all * v_new / r):
                w_e_new, loss = engagement_impact(pe.inertia_kgm2, w_e_new, m_eq * r * r / (g_all * g_all),
                                                  g_all * v_new / r)
                v_new = w_e_new * r / g_all
                f[F.clutch_loss_J] += loss
                locked = True

        # ---- heave, engine sub-states
        delta, delta_dot, f[F.heave_damper_J], f[F.heave_gravity_work_J] = heave_step(
            pb, cos_g, delta, delta_dot, h_acc, dt)
        boost = eng.boost_step(m_f, m_full, boost, pe.boost_tau_s, dt)
        idle_int = eng.idle_governor_step(engine_state != eng.ENGINE_OFF, w_e, idle_int, pe.idle_speed_rad_s,
                                          pe.cutoff_speed_rad_s, dt)

        # ---- books and output: the states at the start of the interval, the flows as its means
        for j in range(N_FLOW):
            totals[j] += f[j]
            interval[j] += f[j]
        n_in_interval += 1
        if n_in_interval == 1:
            record_states(out, row, t, v_ref, v, gear, accel, brake, w_e, t_eng, m_f, boost, w_t, t_p, t_t, locked,
                          f_brake_act, r, normal, grade, t_driver, t_isa, soc, e_term, i_bat, engine_state, mode)
        if n_in_interval == cfg.record_every or k == cfg.n_steps - 1:
            for j in range(N_FLOW):
                out[row, N_STATE + j] = interval[j] / (n_in_interval * dt)
                interval[j] = 0.0
            n_in_interval = 0
            row += 1

        v = v_new
        w_e = w_e_new
        t_gear += dt

    # ---- the last row: the state at the end of the run (an empty interval: its flows stay 0).  Integrated
    # states are the end values; what a step computes (pedals, torques, fuel, current) is the last step's.
    t_end = t0 + cfg.n_steps * dt
    i_end = advance(cyc_t, i_now, t_end)
    grade_end = sample(cyc_t, cyc_grade, i_end, t_end)
    record_states(out, row, t_end, sample(cyc_t, cyc_v, i_end, t_end), v, gear, accel, brake, w_e, t_eng, m_f, boost,
                  ptx.ratios[gear - 1] * i_fd * v / r, t_p, t_t, locked, f_brake_act, r,
                  heave_accel(pb, np.cos(grade_end), delta, delta_dot)[1], grade_end, t_driver, t_isa, soc,
                  bat.terminal_voltage(pbat, soc, v_p, v_i) if has_isa else 0.0, i_bat, engine_state, mode)

    final = np.zeros(len(FINAL))
    final[X.speed_m_s], final[X.engine_speed_rad_s], final[X.gear], final[X.lockup] = v, w_e, gear, 1.0 if locked else 0.0
    final[X.heave_m], final[X.heave_rate_m_s], final[X.time_s] = delta, delta_dot, t0 + cfg.n_steps * dt
    final[X.soc], final[X.v_polarization_V], final[X.v_incipient_V], final[X.isa_torque_Nm] = soc, v_p, v_i, t_isa
    return out, totals, final, sstate


def on_disk(loop) -> bool:
    """Whether numba's disk cache holds an index of ``loop`` (compiled before, by this or another
    process); True where that cannot be told (numba's internals changed)."""
    try:
        return Path(loop._cache._cache_file._index_path).exists()
    except AttributeError:
        return True


def loop_calls(plant, pedal_fn, pp, decide, sp, sstate, cyc_t):
    """``[(function, argument types)]``: every compiled function the loop calls, with the types
    the loop passes it, in the order the loop first calls them (its set-up, then one step).

    A second process can compile these, and write them to numba's disk cache, while this one
    compiles the loop; the loop then reads each one the helper has finished.  The helper goes
    through the list from its end while this process, compiling the loop, goes from its start:
    they meet about half-way (:func:`isasim.simulation.simulate._compiling_alongside`, a run on an
    empty cache).  ``pedal_fn`` and ``pp`` are the pedal source and its parameters, ``decide``
    the strategy function the loop calls, with its parameters ``sp`` and state ``sstate``: for
    the shared loop of the default strategies (:mod:`isasim.strategies.default`, whose
    ``decide_default`` is inlined) ``decide_paper`` with its own parameters; ``cyc_t`` one of
    the schedule's arrays (read-only or not).  tests/test_default_kernel.py checks that the
    loop compiles each with exactly these types, and every function below them once.
    """
    import numba
    from numba.core.types import boolean, float64, int64
    ty = numba.typeof
    pe, pi, pbat, pb, ptx = ty(plant.engine), ty(plant.isa), ty(plant.battery), ty(plant.body), ty(plant.gearbox)
    f8, b1, i8 = float64, boolean, int64
    cyc = ty(cyc_t)
    return [(equivalent_masses, (pb, ty(plant.driveline), ty(plant.converter), f8)),
            (static_compression, (pb, f8)),
            (advance, (cyc, i8, f8)),
            (sample, (cyc, cyc, i8, f8)),
            (heave_accel, (pb, f8, f8, f8)),
            (rolling_force, (pb, f8, f8)),
            (grade_force, (pb, f8)),
            (pedal_fn, (ty(pp), ty(plant.driver), pb) + (f8,) * 8),
            (shift_decision, (ptx, i8, f8, f8, f8)),
            (shift_impact, (f8,) * 5),
            (lockup_command, (ptx, i8, f8, b1, b1, f8)),
            (eng.full_load_fuel, (pe, f8)),
            (eng.brake_torque, (pe, f8, f8)),
            (eng.boost_limited_fuel, (pe, f8, f8)),
            (crank_brake_torque, (f8,) * 4),
            (bat.decision_limits, (pbat, f8, f8, f8, b1)),
            (isa_m.crank_torque_limits, (pi, f8, f8, f8, f8, f8, b1)),
            (decide, decide_types(plant, sp, sstate)),
            (eng.next_state, (i8, b1, b1, f8, f8)),
            (isa_m.isa_speed, (pi, f8)),
            (isa_m.max_torque, (pi, f8)),
            (isa_m.torque_step, (f8,) * 7),
            (bat.envelope_W, (pbat, f8, f8, f8, f8)),
            (isa_m.may_exceed, (f8,) * 4),
            (isa_m.torque_in_envelope, (pi, f8, f8, f8, f8)),
            (eng.is_fuelled, (i8, f8, f8)),
            (eng.fuel_for_torque_jit, (pe, f8, f8)),
            (eng.fuel_command, (pe, f8, f8, f8, f8)),
            (eng.fuel_flow, (pe, f8, f8)),
            (accessory_torque, (ty(plant.accessories), f8)),
            (isa_m.spin_torque, (pi, f8)),
            (blended_friction_force, (f8,) * 5),
            (aero_force, (pb, f8)),
            (spin_loss_torque, (ty(plant.driveline), f8)),
            (rigid_acceleration, (f8,) * 8),
            (slipping_torques, (ty(plant.converter), f8, f8, b1, f8)),
            (regen_turbine_torque, (f8,) * 5),
            (directed, (f8, f8)),
            (standstill_clamp, (f8,) * 6),
            (eng.crank_speed, (f8, i8, b1)),
            (isa_m.electrical_power_W, (pi, f8, f8)),
            (bat.electrical_step, (pbat, f8, f8, f8, f8, f8)),
            (slip_closes, (f8,) * 4),
            (engagement_impact, (f8,) * 4),
            (heave_step, (pb, f8, f8, f8, f8, f8)),
            (eng.boost_step, (f8,) * 5),
            (eng.idle_governor_step, (b1, f8, f8, f8, f8, f8)),
            (record_states, (ty(np.zeros((1, 1))), i8) + (f8,) * 3 + (i8,) + (f8,) * 9 + (b1,) + (f8,) * 9 + (i8, i8)),
            (bat.terminal_voltage, (pbat, f8, f8, f8))]


def decide_types(plant, sp, sstate) -> tuple:
    """The types of the arguments the loop passes its decide: ``(sp, comp, x, state)``."""
    import numba
    from ..strategies.default import typed
    ty = numba.typeof
    return ty(sp), ty(Components(plant.engine, plant.isa, plant.battery)), ty(typed(DecisionInputs)), ty(sstate)


def decide_problem(loop, plant, sp, sstate) -> str | None:
    """What is wrong with the types the decide bound into ``loop`` returns for the arguments the
    loop passes it (:func:`isasim.strategies.base.returns_problem`), None if nothing: numba types
    it as the loop's compilation would, which then reuses it (no work added to a cold compile).
    A decide that does not type raises numba's TypingError."""
    from numba.core import types
    bound = loop.py_func.__globals__["decide"]
    sig = decide_types(plant, sp, sstate)
    bound.compile(sig)
    returned = next(s.return_type for s in bound.nopython_signatures if tuple(s.args) == sig)
    def items_of(t):
        return [types.unliteral(i) for i in t.types] if isinstance(t, types.BaseTuple) else None

    def shown(t):
        items = items_of(t)
        return str(types.unliteral(t)) if items is None else f"({', '.join(map(str, items))})"

    if isinstance(returned, types.Optional) or returned == types.none:      # None on some path, or every one
        return returns_problem(None, "None" if returned == types.none else f"{shown(returned.type)} or None",
                               [MISSING_RETURN])
    items = items_of(returned)
    kinds = None if items is None else [
        "bool" if isinstance(t, types.Boolean) else "int" if isinstance(t, types.Integer)
        else "float" if isinstance(t, types.Float) else None for t in items]
    return returns_problem(kinds, shown(returned))


def compiled_for(loop, args) -> bool:
    """Whether ``loop`` is compiled for the types of ``args``, in this process or in numba's disk
    cache (by a run that checked its decide: the check is in the loop's digested sources); False
    where that cannot be told (numba's internals changed)."""
    import numba
    from .._jit import is_ready
    if is_ready(loop, args):               # (loaded for these types by this process: no typing, 20 us)
        return True
    sig = tuple(numba.typeof(a) for a in args)
    if any(tuple(s) == sig for s in loop.signatures):
        return True
    try:
        cache = loop._cache
        return cache._index_key(sig, loop.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:                      # noqa: BLE001 - then the decide is checked (only time is at stake)
        return False


_KERNELS = {}     # digest -> compiled loop
_DIGESTS = {}     # code object -> digest of it
_PACKAGE = []     # digest of the package's compiled sources and numba's version, computed once


def _code_bytes(code) -> bytes:
    """Everything that makes a code object do what it does: byte code, names, constants, nested code."""
    parts = [code.co_code, repr(code.co_names).encode(), repr(code.co_varnames).encode(),
             repr(code.co_freevars).encode()]
    parts += [_code_bytes(c) if isinstance(c, types.CodeType) else _const_bytes(c) for c in code.co_consts]
    return b"|".join(parts)


def _const_bytes(c) -> bytes:
    """A code object's constant as bytes, the same in every process (a frozenset's order, ``x in
    {"a", "b"}``, follows the strings' hashes, which differ from process to process)."""
    if isinstance(c, frozenset):
        return b"frozenset" + repr(sorted(map(repr, c))).encode()
    return repr(c).encode()


def _source_digest(fn) -> str:
    """A digest of what ``fn`` compiles to, from what this process has loaded (a file edited since
    would name a kernel after code it does not hold, and numba would cache that kernel under the
    name): its code object and, for a function not isasim's own, its defaults, its closure and what
    it reads as globals (:func:`_globals_read`), which numba freezes into the machine code.
    isasim's own are in the package digest.  Under ``ISASIM_NO_JIT`` the code alone: plain Python
    reads its globals as it runs."""
    return _digest_of(fn, set())


def _digest_of(fn, seen) -> str:
    py = getattr(fn, "py_func", fn)
    code = py.__code__
    if code not in _DIGESTS:
        _DIGESTS[code] = hashlib.sha1(_code_bytes(code)).hexdigest()[:10]
    if own(fn) or NO_JIT:
        return _DIGESTS[code]
    seen.add(fn)
    cells = tuple(c.cell_contents for c in py.__closure__ or () if _filled(c))
    kwdefaults = tuple(sorted((py.__kwdefaults__ or {}).items()))
    read = ";".join([_globals_read(py, seen)] + [_value_digest(v, seen) for v in (py.__defaults__, kwdefaults, cells)])
    return hashlib.sha1((_DIGESTS[code] + read).encode()).hexdigest()[:10]


def _filled(cell) -> bool:
    try:
        cell.cell_contents
    except ValueError:                         # a cell not yet filled
        return False
    return True


#: The instructions by which a function reads a module-level name, and an attribute of what it read.
_GLOBAL_READS = frozenset({"LOAD_GLOBAL", "LOAD_NAME"})
_ATTRIBUTE_READS = frozenset({"LOAD_ATTR", "LOAD_METHOD"})
_READS = {}       # code object -> the (name, attributes) its code and nested code read


def _global_reads(code) -> tuple:
    """``((name, (attribute, ...)), ...)``: the module-level names ``code`` (and the code nested in it)
    reads, each with the attributes read from it at once (``cfg.LEVEL`` is ``("cfg", ("LEVEL",))``);
    not the names of attributes of anything else (``x.soc``)."""
    if code not in _READS:
        found = set()
        instructions = list(dis.get_instructions(code))
        for k, ins in enumerate(instructions):
            if ins.opname in _GLOBAL_READS:
                path = []
                for nxt in instructions[k + 1:]:
                    if nxt.opname in ("EXTENDED_ARG", "CACHE"):   # (a name index above 255)
                        continue
                    if nxt.opname not in _ATTRIBUTE_READS:
                        break
                    path.append(nxt.argval)
                found.add((ins.argval, tuple(path)))
        for c in code.co_consts:
            if isinstance(c, types.CodeType):
                found.update(_global_reads(c))
        _READS[code] = tuple(sorted(found))
    return _READS[code]


def _read_through(value, path) -> list:
    """``[value, ...]``: ``value`` and what each attribute of ``path`` read from it is, while what
    is read is a module (``cfg.LEVEL``: the module, then the constant; ``np.exp``: numpy, then its
    function); the last item is what the code reads."""
    chain = [value]
    for name in path:
        if not isinstance(chain[-1], types.ModuleType) or not hasattr(chain[-1], name):
            break
        chain.append(getattr(chain[-1], name))
    return chain


def _globals_read(py, seen) -> str:
    """What the code of ``py`` reads as globals (:func:`_global_reads`), each by a digest of what it
    is now (:func:`_value_digest`): a module's attributes as read (``cfg.LEVEL``, ``helpers.f``)."""
    env = getattr(py, "__globals__", {})
    parts = []
    for name, path in _global_reads(py.__code__):
        if name in env:
            chain = _read_through(env[name], path)
            parts.append(f"{name}.{'.'.join(path[:len(chain) - 1])}={_value_digest(chain[-1], seen)}")
    return ";".join(parts)


def _value_digest(value, seen) -> str:
    """What a value that compiled code reads is, as text that changes when the machine code would
    (numba freezes a global's value in): a function by :func:`_digest_of` (a compiled one by its
    Python function); a number, string or None by its repr; an array by its bytes (hashed each
    time: it may have changed in place); a tuple item by item; an Enum class by its members; a
    module by its name (its attributes are digested as read); a class, a ufunc or a builtin by its
    module and name; anything else by its type's name (never a repr, which may hold a memory
    address)."""
    py = getattr(value, "py_func", value)
    if isinstance(py, types.FunctionType):
        return "function " + ("(digested above)" if value in seen else _digest_of(value, seen))
    if isinstance(value, (bool, int, float, complex, str, bytes, type(None), np.generic, enum.Enum)):
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"array {value.dtype}{value.shape} " + hashlib.sha1(np.ascontiguousarray(value).tobytes()).hexdigest()
    if isinstance(value, tuple):
        return "(" + ",".join(_value_digest(v, seen) for v in value) + ")"
    if isinstance(value, type) and issubclass(value, enum.Enum):
        return f"enum {value.__qualname__} " + repr([(m.name, m.value) for m in value])
    if isinstance(value, types.ModuleType):
        return f"module {value.__name__}"
    try:
        named = getattr(value, "__qualname__", None) or getattr(value, "__name__", None)
    except Exception:                                  # noqa: BLE001 - an object that refuses: by its type
        named = None
    if isinstance(named, str):                         # a class, a ufunc, a builtin: by its name
        return f"named {getattr(value, '__module__', None) or ''}.{named}"
    return "object " + type(value).__module__ + "." + type(value).__qualname__


def _package_digest() -> str:
    """A digest of every package source compiled into the loop (:data:`isasim._jit.COMPILED_SOURCES`)
    and of the numba version: the kernels' names carry it, so an edited component or another numba
    gets a new kernel in this process and on disk (numba's cache index of a kernel sees kernel.py)."""
    if not _PACKAGE:
        _PACKAGE.append(hashlib.sha1((_numba_version() + sources_digest()).encode()).hexdigest()[:10])
    return _PACKAGE[0]


def _numba_version() -> str:
    try:
        return importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:
        return "none"


def _compiled_here(fn):
    """``fn`` itself if it is isasim's own, else a dispatcher of a copy of its Python function that
    is compiled in this process, never read from numba's disk cache, and whose compiled functions of
    the user's are such copies in turn (:func:`_fresh`).

    numba's cache of a function checks only that function's file: a user's ``decide``
    compiled with ``cache=True`` that calls isasim's ``decide_paper`` would keep the old
    ``decide_paper`` after isasim changes, and a cached helper of the user's reading ``cfg.LEVEL``
    kept the old value after cfg.py changed, though the kernel's name followed it.  The kernel
    itself is cached under the digest (:func:`_source_digest`, package sources included), so this
    costs a compilation only when the kernel is new.
    """
    if NO_JIT or getattr(fn, "py_func", None) is None or own(fn):
        return fn
    return _fresh(fn, {}, top=True)


def _freshened(value) -> bool:
    """Whether ``value`` is a function of the user's compiled with isasim's ``jit`` (a ``Compiled``,
    whose options are all in hand): what :func:`_fresh` compiles afresh.  A plain numba dispatcher is
    used as it is: a copy would lose what numba keeps beside its options (explicit signatures,
    ``locals``, a pipeline class), and with them the user's types."""
    from .._jit import Compiled
    return isinstance(value, Compiled) and not own(value)


def _fresh(fn, made, top=False):
    """A dispatcher of ``fn``'s Python function compiled in this process, without numba's disk
    cache.  Where the function reads functions of the user's compiled with isasim's ``jit``
    (:func:`_freshened`) as globals, through modules (``helpers.f``, ``pkg.sub.f``: copies of the
    modules on the way), in its closure or its defaults, it is a copy whose globals (those it reads)
    name copies so made.  The decide (``top``) is compiled with isasim's options, as before; a
    helper with its own."""
    from .._jit import Compiled
    if fn in made:
        return made[fn]
    py = fn.py_func
    made[fn] = fresh = jit(py, cache=False) if top else Compiled(py, {**fn._opts, "cache": False})
    env, copies, rebound = py.__globals__, {}, {}

    def module_copy(module):
        if id(module) not in copies:
            copies[id(module)] = types.ModuleType(module.__name__)
            copies[id(module)].__dict__.update(module.__dict__)
        return copies[id(module)]

    reads = _global_reads(py.__code__)
    for name, path in reads:
        chain = _read_through(env.get(name), path)     # the modules read through, then what is read
        if _freshened(chain[-1]):
            inner = _fresh(chain[-1], made)
            for k in range(len(chain) - 2, -1, -1):    # (each module on the way: a copy naming the next)
                setattr(module_copy(chain[k]), path[k], inner)
                inner = module_copy(chain[k])
            rebound[name] = inner
    cells = tuple(types.CellType(_fresh(c.cell_contents, made)) if _filled(c) and _freshened(c.cell_contents) else c
                  for c in py.__closure__ or ())
    defaults = tuple(_fresh(v, made) if _freshened(v) else v for v in py.__defaults__ or ()) or None
    if not rebound and cells == (py.__closure__ or ()) and defaults == py.__defaults__:
        return fresh
    copy_env = {k: env[k] for k in ("__builtins__", "__name__", *(name for name, _ in reads)) if k in env}
    copy_env.update(rebound)                           # (only what it reads: not the whole namespace)
    copy = types.FunctionType(py.__code__, copy_env, py.__name__, defaults, cells or None)
    copy.__qualname__, copy.__module__, copy.__kwdefaults__ = py.__qualname__, py.__module__, py.__kwdefaults__
    made[fn] = fresh = jit(copy, cache=False) if top else Compiled(copy, {**fn._opts, "cache": False})
    return fresh


def own(fn) -> bool:
    """Whether ``fn`` is isasim's own (a packaged strategy's decide, a pedal source): known to keep the contract."""
    return (getattr(getattr(fn, "py_func", fn), "__module__", None) or "").split(".")[0] == "isasim"


def kernel_for(decide_fn, pedal_fn):
    """The loop compiled with a strategy's ``decide`` and a pedal source bound in.

    Each pair gets its own copy of :func:`_loop` whose globals ``decide`` and
    ``pedal_source`` are those functions, named after them and a digest of their code
    (:func:`_source_digest`) and of the package sources compiled into the loop (:data:`isasim._jit.COMPILED_SOURCES`) and the
    numba version, so that numba caches one kernel per pair on disk, and a changed
    function (a strategy redefined in a notebook) or an edited component gets a new kernel,
    in this process and on disk; a cache index written by another version (whose types may
    no longer exist) is never read.  A function of yours is digested with what it reads (the
    functions it calls and the constants numba freezes in), so an edited helper or constant gets a
    new kernel too.  (Passing the functions as
    arguments instead would make every process compile the loop: numba's type for a
    function argument carries its address.)
    """
    sources = _source_digest(decide_fn) + _source_digest(pedal_fn) + _package_digest()
    digest = hashlib.sha1(sources.encode()).hexdigest()[:10]
    if digest not in _KERNELS:
        decide_fn, pedal_fn = _compiled_here(decide_fn), _compiled_here(pedal_fn)
        if NO_JIT and not own(decide_fn):            # nothing types a plain decide: each decision is checked
            decide_fn = checked_decide(decide_fn)
        pys = [getattr(fn, "py_func", fn) for fn in (decide_fn, pedal_fn)]
        module = (pys[0].__module__ or "interactive").rsplit(".", 1)[-1]
        name = f"run__{module}_{pys[0].__name__}_{pys[1].__name__}_{digest}"
        fn = types.FunctionType(_loop.__code__, {**_loop.__globals__, "decide": decide_fn,
                                                 "pedal_source": pedal_fn}, name)
        fn.__qualname__ = name
        fn.__doc__ = _loop.__doc__
        _KERNELS[digest] = fn if NO_JIT else jit(fn, entry=True, function_passes=False)
    return _KERNELS[digest]
