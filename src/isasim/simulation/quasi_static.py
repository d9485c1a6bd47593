"""The quasi-static (backward) model: ``simulate_quasi_static(vehicle, cycle) -> Result``.

From the schedule, step by step (default 1 s), the wheel force, then the gearbox, the converter,
the engine and, for the hybrid, the ISA and the battery: the same component functions and maps
as the forward model (:mod:`isasim.simulation.qs_kernel` holds the loop and its equations;
docs/QUASI_STATIC.md what it models, what it leaves out, and how it compares).  The gears and
the converter lock-up come from the forward model's shift schedule, or are replayed from a
forward run (``replay=``, a :class:`Result`).  A hybrid takes an ISA crank-torque trajectory
(``isa_torque_Nm``, one value per step, default zero: the ISA idles, the battery carries the
electrical load); the engine always runs (no stop-start in this model yet).
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from .._jit import load as load_kernel, plain
from ..errors import InputError
from .plant import plant_of
from .qs_kernel import EXTRA, QsSettings, qs_kernel
from .result import Result, kinetic_energy

DEFAULT_DT_S = 1.0
DT_MIN_S, DT_MAX_S = 0.01, 10.0       # the steps the quasi-static model accepts [s]


def forward_trace(forward: Result):
    """The speed the forward truck drove (and the grade), as a schedule under the schedule's name:
    the quasi-static model on it, with ``replay=forward``, meets the forward model's wheel work."""
    from ..cycles import Cycle
    s = forward.series
    return Cycle(name=forward.cycle_name, time_s=np.asarray(s["time_s"]), speed_m_s=np.asarray(s["speed_m_s"]),
                 grade_rad=np.asarray(s["grade_rad"]))


def replayed_controls(forward: Result, time_s, dt_s):
    """``(gear, lockup)`` per quasi-static step from a forward run: the forward row at each step's
    mid time ``t + dt / 2`` (``time_s`` the steps' start times [s]); int64 and bool arrays."""
    ft = np.asarray(forward.series["time_s"], dtype=float)
    idx = np.clip(np.searchsorted(ft, np.asarray(time_s) + 0.5 * dt_s, side="right") - 1, 0, len(ft) - 1)
    return (np.asarray(forward.series["gear"])[idx].astype(np.int64),
            np.asarray(forward.series["lockup"])[idx].astype(np.bool_))


def simulate_quasi_static(veh, cyc, dt_s: float | None = None, replay: Result | None = None,
                          isa_torque_Nm=None, initial_soc: float | None = None) -> Result:
    """Run ``veh`` backward over ``cyc`` (a :class:`Vehicle` and a :class:`Cycle`).

    ``dt_s`` [s]: the step (default :data:`DEFAULT_DT_S`); ``replay``: a forward
    :class:`Result` of the same schedule whose gear and lock-up columns are replayed (else the
    shift schedule and the lock-up command decide); ``isa_torque_Nm``: the hybrid's ISA crank
    torque per step [N*m] (+ motoring; clipped to the machine and the pack's envelope);
    ``initial_soc``: the hybrid's initial SOC (default the vehicle file's)."""
    run = run_loop(veh, cyc, dt_s, replay, isa_torque_Nm, initial_soc)
    return _result(veh, cyc, run.out, run.totals, run.final, run.extra, run.dt_s, run.n_steps, run.soc0,
                   (run.wall_time_s, run.load_time_s, run.kernel), replay is not None, isa_torque_Nm is not None,
                   run.plant)


class LoopRun(NamedTuple):
    """The quasi-static loop's raw outputs (:mod:`isasim.simulation.qs_kernel`) and its settings."""

    out: np.ndarray          # one row per step and a final row (books.COLUMNS)
    totals: np.ndarray
    final: np.ndarray
    extra: np.ndarray        # qs_kernel.EXTRA
    crank_req: np.ndarray    # (N, 2) per step: crank speed [rad/s], torque engine + ISA must give [N*m] (qs_kernel 4.)
    dt_s: float
    n_steps: int
    soc0: float
    wall_time_s: float       # the compiled loop's run
    load_time_s: float       # loading (or compiling) the kernel before it (isasim._jit.load)
    kernel: object           # what load_kernel says of the kernel (meta "kernel")
    plant: object


def run_loop(veh, cyc, dt_s=None, replay=None, isa_torque_Nm=None, initial_soc=None) -> LoopRun:
    """The quasi-static loop on checked inputs (:func:`simulate_quasi_static`'s arguments), raw."""
    dt_s = DEFAULT_DT_S if dt_s is None else dt_s
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(dt_s) and DT_MIN_S <= dt_s <= DT_MAX_S):
        raise InputError(f"dt_s = {dt_s!r}: the quasi-static model expects a step from {DT_MIN_S:g} to {DT_MAX_S:g} s")
    dt_s = float(dt_s)
    duration = float(cyc.time_s[-1] - cyc.time_s[0])
    if duration < dt_s:
        raise InputError(f"cycle {cyc.name}: lasts {duration:g} s, shorter than one step ({dt_s:g} s)")
    n_steps = int(round(duration / dt_s))
    t_steps = float(cyc.time_s[0]) + dt_s * np.arange(n_steps)
    if initial_soc is not None and not veh.is_hybrid:
        raise InputError(f"initial_soc given, but {veh.name} has no battery")
    soc0 = (veh.initial_soc if initial_soc is None else float(initial_soc)) if veh.is_hybrid else 0.0
    if veh.is_hybrid and not veh.battery.soc_min <= soc0 <= veh.battery.soc_max:
        raise InputError(f"initial_soc = {soc0:g}: expected a value inside {veh.name}'s SOC window "
                         f"[{veh.battery.soc_min:g}, {veh.battery.soc_max:g}]")
    if isa_torque_Nm is None:
        isa = np.zeros(n_steps)
    else:
        if not veh.is_hybrid:
            raise InputError(f"isa_torque_Nm given, but {veh.name} has no ISA")
        isa = np.asarray(isa_torque_Nm, dtype=float)
        if isa.shape != (n_steps,) or not np.isfinite(isa).all():
            raise InputError(f"isa_torque_Nm: expected {n_steps} finite values (one per {dt_s:g} s step), "
                             f"found shape {isa.shape}")
    if replay is None:
        gears, lockup = np.ones(n_steps, dtype=np.int64), np.zeros(n_steps, dtype=np.bool_)
    else:
        if replay.cycle_name != cyc.name:
            raise InputError(f"replay: a run of cycle {replay.cycle_name}, not of {cyc.name}")
        gears, lockup = replayed_controls(replay, t_steps, dt_s)
    plant = plant_of(veh)
    cfg = QsSettings(dt_s, n_steps, float(soc0), replay is not None)
    args = (plant, np.ascontiguousarray(cyc.time_s, dtype=float), np.ascontiguousarray(cyc.speed_m_s, dtype=float),
            np.ascontiguousarray(cyc.grade_rad, dtype=float), gears, lockup, np.ascontiguousarray(isa), cfg)
    loop = qs_kernel()
    load_s, loaded = load_kernel(loop, args)
    start = time.perf_counter()
    out, totals, state, extra, crank_req = loop(*args)
    wall = time.perf_counter() - start
    return LoopRun(out, totals, state, extra, crank_req, dt_s, n_steps, float(soc0), wall, load_s, loaded, plant)


def _result(veh, cyc, out, totals, state, extra, dt_s, n_steps, soc0, timing, replayed, isa_given, plant):
    from .simulate import interval_lengths, loop_outputs, neutral_idle_fuel_rate   # (simulate imports this module on demand)
    series, totals, fin = loop_outputs(veh, out, totals, state, interval_lengths(n_steps, 1, dt_s))
    w0 = veh.engine.idle_speed_rad_s
    initial = {"kinetic_energy_J": kinetic_energy(veh, 0.0, w0, 1), "heave_energy_J": 0.0,
               "soc": soc0, "v_polarization_V": 0.0, "v_incipient_V": 0.0}
    final = {**fin, "strategy_state": [],
             "kinetic_energy_J": kinetic_energy(veh, fin["speed_m_s"], fin["engine_speed_rad_s"], fin["gear"]),
             "heave_energy_J": 0.0}
    # as Python (as the forward run's): a compiled copy called from here made numba load its whole compiler
    idle_rate = plain(neutral_idle_fuel_rate)(veh.engine, plant.accessories)
    control = "ISA torque trajectory (given)" if isa_given else "ISA idle (zero torque)"
    meta = {"model": "quasi-static", "dt_s": dt_s, "sample_dt_s": dt_s, "duration_s": n_steps * dt_s,
            "wall_time_s": timing[0], "load_time_s": timing[1], "kernel": timing[2], "fuel_density_kg_L": veh.fuel_density_kg_L,
            "idle_fuel_rate_neutral_g_s": idle_rate * 1e3, "hybrid": veh.is_hybrid,
            "strategy": {"strategy": control if veh.is_hybrid else "none"}, "decision_period_s": dt_s,
            "gears": "replayed from a forward run" if replayed else "shift schedule",
            **{k: float(v) for k, v in zip(EXTRA, extra)},
            "charge_balance": None if not veh.is_hybrid else f"none (initial SOC {soc0:g})"}
    return Result(vehicle_name=veh.name, cycle_name=cyc.name, series=series, totals=totals,
                  initial_state=initial, final_state=final, meta=meta, vehicle=veh)
