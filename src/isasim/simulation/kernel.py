"""The fixed-step forward simulation loop (compiled by numba unless ISASIM_NO_JIT=1).

Contract
--------
1. One explicit fixed step ``dt`` for every continuous state: engine speed
   ``omega_e``, vehicle speed ``v``, boost ``b``, idle-governor integral, driver
   integral, heave compression and its rate, ISA torque (first-order lag), battery
   SOC and its two RC voltages.  Discrete states: gear, time in gear, lock-up
   (locked/open) and its timer, engine state (off / cranking / running), and the
   strategy's held decision.
2. Each step, in signal-flow order: schedule -> driver -> gearbox controller (shift,
   lock-up) -> power management (every ``decide_every`` steps: ISA torque command,
   engine on/off) -> fuel-injection controller -> torques -> accelerations -> state
   update.  Torques are evaluated at the start of the step (explicit Euler); the
   vehicle and crank speeds are then advanced, the heave state by semi-implicit
   Euler, the ISA lag and the battery RC branches by their exact exponential update.
3. Energy bookkeeping: every mechanical power flow is integrated as torque x mid-step
   speed x dt, which makes the discrete energy balance of each rigid body exact; the
   audit closes to rounding unless a flow is missing.  Instantaneous events (shift,
   lock-up engagement) are inelastic impacts whose kinetic-energy loss is booked.
   Electrical flows are integrated at the step's power.
4. Outputs: a row of ``OUT_COLUMNS`` every ``record_every`` steps (states at the start
   of the sample interval; the ``FLOW_COLUMNS`` as means over it, so that summing them
   times the interval gives the loop's exact energy), the totals ``ENERGY_KEYS`` and the
   final state ``STATE_KEYS``.
5. The strategy enters as its compiled ``decide`` function, bound into the loop by
   :func:`kernel_for`, and its parameter tuple ``sp``; the loop knows nothing else about
   it (see ``isasim.strategies``), so a new strategy needs no change here.
"""
import hashlib
import inspect
import types

import numpy as np

from .._jit import NO_JIT, jit
from ..interp import interp1
from ..components.engine import (boost_limited_fuel, boost_rate, brake_torque, fuel_command, fuel_flow,
                                 fuel_for_torque_jit, full_load_fuel)
from ..components.torque_converter import fluid_torques
from ..components.transmission import shift_decision, lockup_command
from ..components.vehicle_body import aero_force, grade_force, heave_accel
from ..components.accessories import accessory_torque
from ..components.driver import pedals
from ..components.driveline import directed, spin_loss_torque
from ..components import isa as isa_m
from ..components import battery as bat_m

OUT_COLUMNS = (
    "time_s", "schedule_speed_m_s", "speed_m_s", "gear", "accelerator", "brake_pedal",
    "engine_speed_rad_s", "engine_torque_Nm", "fuel_rate_kg_s", "fuel_per_cycle_mg",
    "boost", "turbine_speed_rad_s", "pump_torque_Nm", "turbine_torque_Nm", "lockup",
    "friction_brake_torque_Nm", "engine_power_W", "accessory_power_W",
    "converter_loss_W", "clutch_loss_W", "gearbox_loss_W", "driveline_loss_W",
    "aero_power_W", "rolling_power_W", "grade_power_W", "friction_brake_power_W",
    "wheel_power_W", "normal_load_N", "grade_rad",
    "driver_torque_request_Nm", "driver_power_request_W", "isa_torque_Nm", "isa_power_W",
    "isa_electrical_power_W", "soc", "battery_voltage_V", "battery_current_A", "engine_state",
    "pm_mode",
)
ENERGY_KEYS = (   # order = index into the kernel's ``energy`` array
    "fuel_J", "engine_brake_work_J", "accessory_J", "converter_loss_J", "clutch_loss_J",
    "gearbox_loss_J", "driveline_loss_J", "aero_J", "rolling_J", "friction_brake_J",
    "grade_work_J", "shift_loss_J", "heave_damper_J", "heave_gravity_work_J",
    "fuel_kg", "distance_m",
    "isa_work_J", "isa_motor_work_J", "isa_generator_work_J", "regen_work_J", "isa_loss_J",
    "battery_terminal_J", "electrical_accessory_J", "battery_heat_J", "battery_coulombic_J",
    "engine_off_time_s", "engine_starts", "soc_min", "soc_max", "chemical_drawn_J",
)
STATE_KEYS = ("speed_m_s", "engine_speed_rad_s", "gear", "lockup", "heave_m", "heave_rate_m_s",
              "time_s", "soc", "v_polarization_V", "v_incipient_V", "isa_torque_Nm")
N_OUT = len(OUT_COLUMNS)
#: Columns written as the mean over their sample interval (flows); all others are the
#: instantaneous value at the start of the interval (states, commands, torques).
FLOW_COLUMNS = (
    "fuel_rate_kg_s", "engine_power_W", "accessory_power_W", "converter_loss_W", "clutch_loss_W",
    "gearbox_loss_W", "driveline_loss_W", "aero_power_W", "rolling_power_W", "grade_power_W",
    "friction_brake_power_W", "wheel_power_W", "isa_power_W", "isa_electrical_power_W",
)
FLOW_INDEX = np.array([OUT_COLUMNS.index(c) for c in FLOW_COLUMNS])
N_FLOW = len(FLOW_COLUMNS)
ENGINE_OFF, ENGINE_CRANKING, ENGINE_RUNNING = 0, 1, 2
FIRE_FRACTION = 0.3          # fuel is admitted above this fraction of idle speed (210 rpm) while cranking
RUN_FRACTION = 0.9           # cranking ends at this fraction of idle speed
STOPPED_RAD_S = 5.0          # an unfuelled engine below this speed stops
REGEN_MIN_SPEED_M_S = 0.5    # below this the brake request is holding, not slowing


@jit
def advance(xp, i, x):
    """Index of the schedule sample at or before ``x``, moving forward from ``i`` (time only grows)."""
    n = xp.shape[0]
    while i < n - 2 and xp[i + 1] <= x:
        i += 1
    return i


@jit
def sample(xp, fp, i, x):
    """Linear value of the schedule at ``x`` in the segment starting at sample ``i``, clamped."""
    if x <= xp[0]:
        return fp[0]
    if x >= xp[xp.shape[0] - 1]:
        return fp[xp.shape[0] - 1]
    return fp[i] + (x - xp[i]) / (xp[i + 1] - xp[i]) * (fp[i + 1] - fp[i])


@jit
def equivalent_masses(pb, pdl, ptc, ratio):
    """(m_eq without turbine, m_eq with turbine) [kg] for an overall gearbox ratio."""
    r = pb.wheel_radius_m
    base = pb.mass_kg + (pdl.wheel_inertia_kgm2 + pdl.prop_inertia_kgm2 * pdl.axle_ratio ** 2) / (r * r)
    g = ratio * pdl.transfer_ratio * pdl.axle_ratio
    return base, base + ptc.turbine_inertia_kgm2 * g * g / (r * r)


#: The strategy's decision function, bound per strategy by :func:`kernel_for` (see ``_loop``).
decide = None


def _loop(pe, ptc, ptx, pdl, pb, pd, pa, pi, pbat, has_isa, elec_on_battery_W, sp, decide_every,
        cyc_t, cyc_v, cyc_grade, dt, n_steps, record_every, v0, omega0, gear0, soc0,
        test_mode, test_accel, test_brake):
    """Integrate ``n_steps`` steps.  ``test_mode``: 0 driver in the loop; 1 fixed pedals
    (``test_accel``, ``test_brake``, no shifts); 2 neutral coast (no drive torque, no pedals)."""
    n_rec = (n_steps + record_every - 1) // record_every
    out = np.zeros((n_rec, N_OUT))
    energy = np.zeros(len(ENERGY_KEYS))
    flow = np.zeros(N_FLOW)
    n_flow = 0
    r = pb.wheel_radius_m
    i_fd = pdl.transfer_ratio * pdl.axle_ratio
    eta_fd = pdl.transfer_efficiency * pdl.axle_efficiency
    t0 = cyc_t[0]

    v = v0
    w_e = omega0
    gear = gear0
    t_gear = 1e3
    locked = False
    lock_t = 0.0
    boost = 0.0
    idle_int = 0.0
    drv_int = 0.0
    grade0 = interp1(t0, cyc_t, cyc_grade)
    i_now = 0
    i_la = 0
    delta = pb.mass_kg * 9.80665 * np.cos(grade0) / pb.heave_stiffness_N_m
    delta_dot = 0.0
    # hybrid states
    soc = soc0
    v_p = 0.0
    v_i = 0.0
    t_isa = 0.0
    t_isa_cmd = 0.0
    engine_on_cmd = True
    mode = 0
    engine_state = ENGINE_RUNNING if omega0 > 0.0 else ENGINE_OFF
    t_crank_max = 0.0
    t_mot_max = 0.0
    t_gen_max = 0.0
    t_sustain = 0.0
    energy[27] = soc0
    energy[28] = soc0

    for k in range(n_steps):
        t = t0 + k * dt
        i_now = advance(cyc_t, i_now, t)
        i_la = advance(cyc_t, i_la, t + pd.lookahead_s)
        v_ref = sample(cyc_t, cyc_v, i_now, t)
        v_la = sample(cyc_t, cyc_v, i_la, t + pd.lookahead_s)
        a_ref = (v_la - v_ref) / pd.lookahead_s
        grade = sample(cyc_t, cyc_grade, i_now, t)

        m_base, m_eq = equivalent_masses(pb, pdl, ptc, ptx.ratios[gear])
        if test_mode == 2:
            m_eq = m_base               # neutral: the turbine is not on the wheels
        h_acc, normal = heave_accel(pb, grade, delta, delta_dot)
        f_roll_max = pb.rolling_resistance * normal
        f_grade = grade_force(pb, grade)
        f_ff = m_eq * a_ref + aero_force(pb, v_ref) + f_roll_max + f_grade
        accel, brake, integ = pedals(pd, m_eq, v, v_ref, f_ff, drv_int)
        if test_mode != 0:
            accel, brake, integ = test_accel, test_brake, 0.0
        if v_ref <= 0.0 and v < pd.stop_speed_m_s:
            drv_int = 0.0
        else:
            drv_int += integ * (v_ref - v) * dt
        braking = brake > 0.0
        standstill = v_ref <= 0.0 and v < pd.stop_speed_m_s and braking
        wants_to_move = v_la > 0.0

        # ---- gearbox controller: shift (inelastic clutch engagement), lock-up command
        new_gear = shift_decision(ptx, gear, v, accel, t_gear) if test_mode == 0 else gear
        shift_loss = 0.0
        if new_gear != gear:
            g_old = ptx.ratios[gear] * i_fd
            g_new = ptx.ratios[new_gear] * i_fd
            jt = ptc.turbine_inertia_kgm2 / (r * r)
            ke0 = 0.5 * m_base * v * v + 0.5 * jt * (g_old * v) ** 2
            v = (m_base + jt * g_old * g_new) * v / (m_base + jt * g_new * g_new)
            gear = new_gear
            m_base, m_eq = equivalent_masses(pb, pdl, ptc, ptx.ratios[gear])
            shift_loss = ke0 - 0.5 * m_eq * v * v
            t_gear = 0.0
            locked = False
        lock_cmd = lockup_command(ptx, gear, ptx.ratios[gear] * i_fd * v / r, braking and not ptx.lockup_while_braking,
                                  t_gear)
        if lock_cmd:
            lock_t += dt
        else:
            lock_t = 0.0
            locked = False

        g_all = ptx.ratios[gear] * i_fd
        eta_g = ptx.efficiency[gear]
        w_t = g_all * v / r

        # ---- driver's torque request and the engine's present capability
        m_full = full_load_fuel(pe, w_e)
        t_driver = brake_torque(pe, w_e, accel * m_full)
        t_full = brake_torque(pe, w_e, boost_limited_fuel(pe, m_full, boost))
        f_brake_req = brake * pdl.brake_force_max_N

        # ---- power management at its decision rate; the ISA limits (eqs. 4, 5: machine curve and
        #      battery power limits at the present SOC) are evaluated there and held in between
        if k % decide_every == 0:
            if has_isa:
                w_isa = isa_m.isa_speed(pi, w_e)
                p_dis, p_chg = bat_m.windowed_power_limits_W(pbat, soc, v_p, v_i)
                p_dis_raw = bat_m.discharge_power_limit_W(pbat, soc, v_p, v_i)
                t_mot_max = isa_m.motor_torque_limit(pi, w_isa, max(0.0, p_dis - elec_on_battery_W)) * pi.ratio
                t_gen_max = isa_m.generator_torque_limit(pi, w_isa, p_chg + elec_on_battery_W) * pi.ratio
                t_crank_max = 0.0
                if engine_state != ENGINE_RUNNING:
                    t_crank_max = isa_m.motor_torque_limit(pi, w_isa, max(0.0, p_dis_raw - elec_on_battery_W)) \
                        * pi.ratio
                t_sustain = 0.0
                if w_e > 1.0 and soc <= pbat.soc_min:   # generator torque giving 1.1 x the electrical load
                    t_sustain = min(t_gen_max, isa_m.generator_torque_limit(pi, w_isa, 1.1 * elec_on_battery_W)
                                    * pi.ratio)
            t_brake_crank = 0.0
            if braking and v > REGEN_MIN_SPEED_M_S:
                t_brake_crank = f_brake_req * r * eta_g * eta_fd / g_all
            t_isa_cmd, engine_on_cmd, mode = decide(
                sp, pe, soc, w_e, t_driver, t_full, t_mot_max, t_gen_max, braking, t_brake_crank,
                standstill, wants_to_move, engine_state == ENGINE_RUNNING, t_sustain)

        # ---- engine state: off / cranking by the ISA / running
        if engine_state == ENGINE_RUNNING and not engine_on_cmd:
            engine_state = ENGINE_OFF
        elif engine_state == ENGINE_OFF and engine_on_cmd and has_isa:
            engine_state = ENGINE_CRANKING
            energy[26] += 1.0
        elif engine_state == ENGINE_CRANKING and w_e >= RUN_FRACTION * pe.idle_speed_rad_s:
            engine_state = ENGINE_RUNNING

        # ---- ISA torque: command through the first-order lag, inside the present limits
        if has_isa:
            cmd = t_isa_cmd
            if engine_state == ENGINE_CRANKING:
                cmd = t_crank_max
            elif engine_state == ENGINE_OFF:
                cmd = 0.0
            t_isa = isa_m.lag_step(pi, t_isa, cmd, dt)
            top = t_crank_max if engine_state == ENGINE_CRANKING else t_mot_max
            bottom = -t_gen_max
            machine = isa_m.max_torque(pi, isa_m.isa_speed(pi, w_e)) * pi.ratio   # every step
            if top > machine:
                top = machine
            if bottom < -machine:
                bottom = -machine
            if t_isa > top:
                t_isa = top
            if t_isa < bottom:
                t_isa = bottom

        # ---- engine: the power management sets the engine torque T_drv - T_ISA in traction
        if engine_state == ENGINE_OFF or (engine_state == ENGINE_CRANKING
                                          and w_e < FIRE_FRACTION * pe.idle_speed_rad_s):
            m_f = 0.0
            idle_int = 0.0
        else:
            demand = accel
            if has_isa and not braking and engine_state == ENGINE_RUNNING and m_full > 0.0:
                demand = min(1.0, fuel_for_torque_jit(pe, w_e, t_driver - t_isa) / m_full)
            m_f, m_full = fuel_command(pe, demand, w_e, boost, idle_int)
        t_eng = brake_torque(pe, w_e, m_f)
        mdot = fuel_flow(pe, w_e, m_f)
        t_acc = accessory_torque(pa, w_e)
        t_src = t_eng - t_acc + t_isa

        # ---- brakes: the ISA's regenerative torque first, friction for the rest
        f_brake = f_brake_req
        if t_isa < 0.0 and braking and locked:      # rigid path: the ISA's torque reaches the wheels
            f_brake = max(0.0, f_brake_req + t_isa * g_all / (eta_g * eta_fd * r))

        # ---- resistive forces (static at standstill: resolved by the clamp below)
        f_aero = aero_force(pb, v)
        f_spin = spin_loss_torque(pdl, i_fd * v / r) * i_fd / r
        f_res = f_aero + f_roll_max + f_grade + f_spin

        t_p = 0.0
        t_t = 0.0
        t_c = 0.0
        s_dir = 1.0          # +1 power flows to the wheels, -1 from them, 0 lossless (edge case)
        dw_e = 0.0
        if locked:
            # one rigid body: engine + vehicle; pick the efficiency direction that is consistent
            s_dir = 0.0
            for s in (1.0, -1.0):
                eff = directed(eta_g * eta_fd, s)
                a_try = (g_all * eff * t_src / r - f_res - f_brake) / (
                    m_eq + eff * g_all * g_all * pe.inertia_kgm2 / (r * r))
                tin_try = t_src - pe.inertia_kgm2 * g_all * a_try / r
                if (s > 0.0 and tin_try >= 0.0) or (s < 0.0 and tin_try < 0.0):
                    s_dir = s
                    break
            eff = directed(eta_g * eta_fd, s_dir)
            a = (g_all * eff * t_src / r - f_res - f_brake) / (
                m_eq + eff * g_all * g_all * pe.inertia_kgm2 / (r * r))
            t_in = t_src - pe.inertia_kgm2 * g_all * a / r
            if abs(t_in) > ptc.lockup_torque_Nm:
                locked = False
            else:
                t_c = t_in
                dw_e = g_all * a / r
        if not locked:
            t_p, t_t = fluid_torques(ptc, w_e, w_t)
            if lock_cmd:
                cap = ptc.lockup_torque_Nm * min(1.0, lock_t / ptc.lockup_engage_s)
                t_c = cap if w_e > w_t else -cap
            else:
                t_c = 0.0
            t_in = t_t + t_c
            if test_mode == 2:          # neutral: the gearbox output is free
                t_p = 0.0
                t_t = 0.0
                t_in = 0.0
            s_dir = 1.0 if t_in >= 0.0 else -1.0
            eff = directed(eta_g * eta_fd, s_dir)
            dw_e = (t_src - t_p - t_c) / pe.inertia_kgm2
            a = (g_all * eff * t_in / r - f_res - f_brake) / m_eq

        # ---- vehicle update with static clamp at standstill
        f_x = g_all * eff * t_in / r
        v_new = v + a * dt
        f_brake_act = f_brake
        f_roll = f_roll_max
        if v_new < 0.0:
            deficit = -v_new * m_eq / dt      # force that the static brake/rolling did not need
            take = min(deficit, f_brake_act)
            f_brake_act -= take
            deficit -= take
            take = min(deficit, f_roll)
            f_roll -= take
            deficit -= take
            f_brake_act -= deficit            # remainder: the brake/park hold reacts it
            v_new = 0.0
            if locked:
                dw_e = g_all * (v_new - v) / (r * dt)
        w_e_new = w_e + dw_e * dt
        if locked:
            w_e_new = g_all * v_new / r
            if v_new <= 0.0:
                locked = False
        if w_e_new < 0.0:
            w_e_new = 0.0
        if engine_state == ENGINE_OFF and w_e_new < STOPPED_RAD_S and not locked:
            w_e_new = 0.0             # a stopped engine stays stopped (static friction)

        # ---- energy bookkeeping with mid-step speeds
        v_mid = 0.5 * (v + v_new)
        we_mid = 0.5 * (w_e + w_e_new)
        wt_mid = g_all * v_mid / r
        wo_mid = i_fd * v_mid / r
        t_out = ptx.ratios[gear] * directed(eta_g, s_dir) * t_in
        energy[0] += mdot * pe.lhv_J_kg * dt
        energy[1] += t_eng * we_mid * dt
        energy[2] += t_acc * we_mid * dt
        if locked:
            p_conv = 0.0
            p_clutch = 0.0
        else:
            p_conv = t_p * we_mid - t_t * wt_mid
            p_clutch = t_c * (we_mid - wt_mid)
        p_gear = t_in * wt_mid - t_out * wo_mid
        p_fd = t_out * wo_mid - f_x * v_mid + f_spin * v_mid
        energy[3] += p_conv * dt
        energy[4] += p_clutch * dt
        energy[5] += p_gear * dt
        energy[6] += p_fd * dt
        energy[7] += f_aero * v_mid * dt
        energy[8] += f_roll * v_mid * dt
        energy[9] += f_brake_act * v_mid * dt
        energy[10] += f_grade * v_mid * dt
        energy[11] += shift_loss
        energy[14] += mdot * dt
        energy[15] += v_mid * dt

        # ---- ISA electrical side and battery (eq. 6; exact RC update)
        p_isa_mech = t_isa * we_mid
        p_isa_elec = 0.0
        i_bat = 0.0
        e_term = 0.0
        if has_isa:
            p_isa_elec = isa_m.electrical_power_W(pi, t_isa / pi.ratio, pi.ratio * we_mid)
            e_term = bat_m.terminal_voltage(pbat, soc, v_p, v_i)
            i_bat = (p_isa_elec + elec_on_battery_W) / e_term
            heat = bat_m.branch_loss_power_W(pbat, soc, v_p, v_i, i_bat)
            coul = bat_m.coulombic_loss_power_W(pbat, soc, i_bat)
            soc_new, v_p, v_i = bat_m.step(pbat, soc, v_p, v_i, i_bat, dt)
            voc_mid = bat_m.open_circuit_voltage(pbat, 0.5 * (soc + soc_new))
            energy[29] += (soc - soc_new) * 3600.0 * pbat.capacity_Ah * pbat.n_modules * voc_mid
            soc = soc_new
            energy[16] += p_isa_mech * dt
            if p_isa_mech > 0.0:
                energy[17] += p_isa_mech * dt
            else:
                energy[18] -= p_isa_mech * dt
                if braking and m_f == 0.0:     # generator fed by the vehicle, not by fuel
                    energy[19] -= p_isa_mech * dt
            energy[20] += (p_isa_elec - p_isa_mech) * dt
            energy[21] += e_term * i_bat * dt
            energy[22] += elec_on_battery_W * dt
            energy[23] += heat * dt
            energy[24] += coul * dt
            if soc < energy[27]:
                energy[27] = soc
            if soc > energy[28]:
                energy[28] = soc
        if engine_state == ENGINE_OFF:
            energy[25] += dt

        # ---- lock-up engagement when the slip closes (inelastic, loss booked to the clutch)
        if (not locked) and lock_cmd and w_e_new > 0.0:
            s0 = w_e - w_t
            s1 = w_e_new - g_all * v_new / r
            if s0 * s1 <= 0.0 and v_new > 0.0:
                j_veh = m_eq * r * r / (g_all * g_all)
                w_c = (pe.inertia_kgm2 * w_e_new + j_veh * g_all * v_new / r) / (pe.inertia_kgm2 + j_veh)
                ke0 = 0.5 * pe.inertia_kgm2 * w_e_new ** 2 + 0.5 * m_eq * v_new ** 2
                w_e_new = w_c
                v_new = w_c * r / g_all
                energy[4] += ke0 - (0.5 * pe.inertia_kgm2 * w_c ** 2 + 0.5 * m_eq * v_new ** 2)
                locked = True

        # ---- heave (semi-implicit Euler)
        dd_new = delta_dot + h_acc * dt
        energy[12] += pb.heave_damping_Ns_m * delta_dot * dd_new * dt
        energy[13] += pb.mass_kg * 9.80665 * np.cos(grade) * dd_new * dt
        delta += dd_new * dt
        delta_dot = dd_new

        # ---- other states
        boost += boost_rate(pe, m_f, m_full, boost) * dt
        boost = min(1.0, max(0.0, boost))
        if engine_state != ENGINE_OFF and w_e < pe.cutoff_speed_rad_s:
            idle_int += (pe.idle_speed_rad_s - w_e) * dt
            if idle_int < 0.0:
                idle_int = 0.0

        if k % record_every == 0:
            row = k // record_every
            out[row, 0] = t
            out[row, 1] = v_ref
            out[row, 2] = v
            out[row, 3] = gear + 1
            out[row, 4] = accel
            out[row, 5] = brake
            out[row, 6] = w_e
            out[row, 7] = t_eng
            out[row, 9] = m_f * 1e6
            out[row, 10] = boost
            out[row, 11] = w_t
            out[row, 12] = t_p
            out[row, 13] = t_t
            out[row, 14] = 1.0 if locked else 0.0
            out[row, 15] = f_brake_act * r
            out[row, 27] = normal
            out[row, 28] = grade
            out[row, 29] = t_driver
            out[row, 30] = t_driver * w_e
            out[row, 31] = t_isa
            out[row, 34] = soc
            out[row, 35] = e_term
            out[row, 36] = i_bat
            out[row, 37] = engine_state
            out[row, 38] = mode

        # interval means of the flows (exact integrals when multiplied by the sample interval)
        flow[0] += mdot
        flow[1] += t_eng * we_mid
        flow[2] += t_acc * we_mid
        flow[3] += p_conv
        flow[4] += p_clutch
        flow[5] += p_gear
        flow[6] += p_fd
        flow[7] += f_aero * v_mid
        flow[8] += f_roll * v_mid
        flow[9] += f_grade * v_mid
        flow[10] += f_brake_act * v_mid
        flow[11] += f_x * v_mid
        flow[12] += p_isa_mech
        flow[13] += p_isa_elec
        n_flow += 1
        if (k + 1) % record_every == 0 or k == n_steps - 1:
            row = k // record_every
            for j in range(N_FLOW):
                out[row, FLOW_INDEX[j]] = flow[j] / n_flow
                flow[j] = 0.0
            n_flow = 0

        v = v_new
        w_e = w_e_new
        t_gear += dt

    state = np.array([v, w_e, float(gear), 1.0 if locked else 0.0, delta, delta_dot,
                      t0 + n_steps * dt, soc, v_p, v_i, t_isa])
    return out, energy, state


_KERNELS = {}


def kernel_for(decide_fn):
    """The loop compiled with ``decide_fn`` (a strategy's compiled ``decide``) bound in.

    Each strategy gets its own copy of :func:`_loop` whose global ``decide`` is that
    strategy's function, named after the strategy's module, function and source hash, so
    that numba caches one kernel per strategy on disk and a changed strategy compiles anew.
    (Passing ``decide`` as an argument instead would make every process compile the loop:
    numba's type for a function argument carries its address.)
    """
    py = getattr(decide_fn, "py_func", decide_fn)
    key = (py.__module__, py.__qualname__)
    if key not in _KERNELS:
        try:
            source = inspect.getsource(py).encode()
        except (OSError, TypeError):          # defined interactively: hash its byte code
            source = py.__code__.co_code + repr(py.__code__.co_consts).encode()
        digest = hashlib.sha1(source).hexdigest()[:10]
        name = f"run__{py.__module__.rsplit('.', 1)[-1]}_{py.__name__}_{digest}"
        fn = types.FunctionType(_loop.__code__, {**_loop.__globals__, "decide": decide_fn}, name)
        fn.__qualname__ = name
        fn.__doc__ = _loop.__doc__
        _KERNELS[key] = fn if NO_JIT else jit(fn)
    return _KERNELS[key]
