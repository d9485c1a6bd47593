"""Run a vehicle over a schedule: ``simulate(vehicle, cycle) -> Result``."""
from __future__ import annotations

import math
import time

import numpy as np

from ..cycles import Cycle, load_cycle
from ..components.engine import fuel_flow, fuel_for_torque
from ..errors import InputError
from ..vehicle import Vehicle, load_vehicle
from . import kernel
from .result import Result, heave_energy, kinetic_energy

DEFAULT_DT_S = 0.01       # chosen by the step-convergence test (docs/MODEL.md)
SAMPLE_DT_S = 0.1         # output at 10 Hz


TEST_MODES = {"driver": 0, "fixed_pedals": 1, "neutral_coast": 2}


def simulate(vehicle, cycle, dt_s: float = DEFAULT_DT_S, sample_dt_s: float = SAMPLE_DT_S) -> Result:
    """Simulate ``vehicle`` (name, path or :class:`Vehicle`) over ``cycle`` (name, path or :class:`Cycle`).

    The run starts at rest (engine idling, 1st gear, converter open) at the
    schedule's first speed, and ends at its last sample time.
    """
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    if float(cyc.speed_m_s[0]) > 0:
        raise InputError(f"cycle {cyc.name}: starts at {float(cyc.speed_m_s[0]):.2f} m/s; schedules must start at rest")
    return _run(veh, cyc, dt_s, sample_dt_s, 0.0, "driver", 0.0, 0.0)


def bench_run(vehicle, duration_s, mode, initial_speed_m_s=0.0, accelerator=0.0, brake=0.0,
             gear=1, dt_s=DEFAULT_DT_S, sample_dt_s=SAMPLE_DT_S) -> Result:
    """A bench test without the driver: ``mode`` "neutral_coast" (coast-down from
    ``initial_speed_m_s`` in neutral) or "fixed_pedals" (constant pedals, fixed gear,
    e.g. a converter stall test with full accelerator and brake)."""
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    t = np.array([0.0, float(duration_s)])
    cyc = Cycle(name=f"test:{mode}", time_s=t, speed_m_s=np.zeros(2), grade_rad=np.zeros(2))
    return _run(veh, cyc, dt_s, sample_dt_s, initial_speed_m_s, mode, accelerator, brake, gear - 1)


def _run(veh, cyc, dt_s, sample_dt_s, v0, mode, accel, brake, gear0=0):
    if not (math.isfinite(dt_s) and 1e-5 <= dt_s <= 0.1):
        raise InputError(f"dt_s = {dt_s}: expected a time step from 1e-5 to 0.1 s")
    record_every = max(1, int(round(sample_dt_s / dt_s)))
    duration = float(cyc.time_s[-1] - cyc.time_s[0])
    n_steps = int(round(duration / dt_s))
    w0 = veh.engine.idle_speed_rad_s

    start = time.perf_counter()
    out, energy, state = kernel.run(
        veh.engine, veh.torque_converter, veh.transmission, veh.driveline, veh.body, veh.driver,
        veh.accessories, np.ascontiguousarray(cyc.time_s), np.ascontiguousarray(cyc.speed_m_s),
        np.ascontiguousarray(cyc.grade_rad), dt_s, n_steps, record_every, float(v0), w0, gear0,
        TEST_MODES[mode], float(accel), float(brake))
    wall = time.perf_counter() - start

    series = {name: out[:, i].copy() for i, name in enumerate(kernel.OUT_COLUMNS)}
    series["gear"] = series["gear"].astype(np.int64)
    series["lockup"] = series["lockup"].astype(bool)
    energy_J = {k: float(energy[i]) for i, k in enumerate(kernel.ENERGY_KEYS)}
    fin = dict(zip(kernel.STATE_KEYS, state.tolist()))
    b = veh.body
    delta0 = b.mass_kg * 9.80665 * math.cos(float(cyc.grade_rad[0])) / b.heave_stiffness_N_m
    initial = {"kinetic_energy_J": kinetic_energy(veh, v0, w0, gear0), "heave_energy_J": heave_energy(veh, delta0, 0.0)}
    final = {**fin,
             "kinetic_energy_J": kinetic_energy(veh, fin["speed_m_s"], fin["engine_speed_rad_s"], int(fin["gear"])),
             "heave_energy_J": heave_energy(veh, fin["heave_m"], fin["heave_rate_m_s"])}
    idle_w = veh.engine.idle_speed_rad_s
    idle_rate = fuel_flow(veh.engine, idle_w, fuel_for_torque(
        veh.engine, idle_w, veh.accessories.mechanical_W / idle_w
        + veh.accessories.electrical_W / veh.accessories.alternator_efficiency / idle_w))
    meta = {"dt_s": dt_s, "sample_dt_s": record_every * dt_s, "duration_s": n_steps * dt_s,
            "wall_time_s": wall, "fuel_density_kg_L": veh.fuel_density_kg_L,
            "idle_fuel_rate_g_s": idle_rate * 1e3}
    return Result(vehicle_name=veh.name, cycle_name=cyc.name, series=series, energy_J=energy_J,
                  initial_state=initial, final_state=final, meta=meta)
