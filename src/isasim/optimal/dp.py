"""Deterministic dynamic programming on the quasi-static hybrid: ``solve(vehicle, cycle) -> DpResult``.

The fuel-optimal ISA torque and engine on/off trajectory over a known schedule, with the final
SOC at least the initial (charge-sustaining), on the quasi-static (backward) model: the same
component maps and functions (isasim.simulation.qs_kernel for the engine speed and the crank's
demand per step; the engine's torque table, the ISA's efficiency map and the battery's
open-circuit voltage, resistances and envelope for the stage costs).  The equations, the grid
and the treatment of the final SOC are in :mod:`isasim.optimal.dp_kernel`; the pack is by default
the two-state one (SOC and the polarization voltage, :mod:`isasim.optimal.dp_rc_kernel`), the
one-state pack at rest an option (``battery="steady"``); what the DP leaves out and how it
compares are in docs/OPTIMAL.md.

Choices where the issue is silent (docs/OPTIMAL.md, "Choices"):

* Shut-off is allowed where the vehicle is at rest over the whole step (schedule speed 0 at
  both ends), the paper's rule (at rest, brake held); restarts cost what the forward model
  books for one (:func:`restart_cost`).
* The engine speed and the crank's demand come from one quasi-static run with the ISA at
  (practically) zero torque and the lock-up held under braking as for a regenerating ISA
  (``lockup_while_regenerating``); the ISA's torque does not change them (it changes only the
  engine's torque).  Where the converter is open and the engine unfuelled, the speed is the one
  before the quasi-static model lets the crank run up (idle, or the pump speed the demand
  needs): a generator there takes what the fluid gives the crank beyond its drag, without fuel.
* The levels span the machine's limits at the step's speed; the battery's envelope at each
  SOC node removes those it cannot carry.
"""
from __future__ import annotations

import functools
import time
from typing import NamedTuple

import numpy as np

from .._jit import load as load_kernel
from ..components.engine import ENGINE_CRANKING
from ..cycles import Cycle, load_cycle
from ..errors import InputError
from ..vehicle import Vehicle, load_vehicle
from . import dp_kernel as K
from . import dp_rc_kernel as KRC

DEFAULT_SOC_POINTS = 201
DEFAULT_LEVELS = 41
#: Polarization-voltage nodes of the two-state DP (``battery="rc"``, :mod:`isasim.optimal.dp_rc_kernel`).
DEFAULT_VP_POINTS = 5
BATTERIES = ("steady", "rc")
#: ISA torque (N*m) the demand run passes so that the lock-up behaves as for a regenerating ISA.
DEMAND_RUN_ISA_NM = -1e-6


class DpProblem(NamedTuple):
    """Per-step inputs of the DP (arrays of length N) and the restart cost."""

    dt_s: float
    time_s: np.ndarray              # start of each step [s]
    engine_speed_rad_s: np.ndarray
    crank_req_Nm: np.ndarray        # torque engine + ISA must give the crank [N*m]
    stop: np.ndarray                # bool: the vehicle is at rest over the step (shut-off allowed)
    soc0: float
    restart_fuel_kg: float
    restart_dsoc: float
    plant: object


class DpResult(NamedTuple):
    fuel_kg: float                  # along the optimal run, restarts included
    soc_initial: float
    soc_final: float
    time_s: np.ndarray              # N step start times [s]
    isa_torque_Nm: np.ndarray       # N: ISA crank torque per step (0 with the engine off)
    engine_on: np.ndarray           # N bool
    soc: np.ndarray                 # N+1: SOC at each step's start and the end
    engine_starts: int
    wall_time_s: float              # stage tables + backward + forward (compiled, warm)
    grid: dict                      # soc_points, levels, soc_step, dt_s
    soc_value_kg: float             # -dV/dSOC at the start: the fuel [kg] one unit of initial SOC saves
    load_time_s: float = 0.0        # loading (or, on an empty numba cache, compiling) the kernels [s]


def dp_trajectory(dp_result) -> dict:
    """The plotted part of a :class:`DpResult` as plain values: ``{"dt_s", "soc" (N+1), "isa_torque_Nm" (N)}``
    (:func:`isasim.plots.optimal.fig_optimal` draws it).  Here, not in :mod:`isasim.plots.optimal`,
    so that ``isasim reproduce --optimal`` keeps it in summary.json without importing matplotlib into
    the job's own process (its figures are drawn by :mod:`isasim.plots.drawing`)."""
    return {"dt_s": float(dp_result.grid["dt_s"]), "soc": [float(x) for x in dp_result.soc],
            "isa_torque_Nm": [float(x) for x in dp_result.isa_torque_Nm]}


def _vehicle_and_cycle(vehicle, cycle):
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    if not veh.is_hybrid:
        raise InputError(f"{veh.name} has no ISA and battery: dynamic programming needs a hybrid")
    return veh, cyc


_RESTART_COSTS = {}     # id(vehicle) -> (vehicle, cost): one forward probe per vehicle object


def _measure_restart(veh):
    from ..simulation.simulate import simulate
    from ..strategies import PaperStrategy
    t = np.arange(0.0, 41.0)
    v = np.where(t < 20.0, 0.0, np.minimum(t - 20.0, 5.0) * 1.0)
    cyc = Cycle("restart-probe", t, v, description="20 s at rest, then away at 1 m/s^2 to 5 m/s")
    res = simulate(veh, cyc, PaperStrategy(), sample_dt_s=0.02)
    s = res.series
    crank = np.asarray(s["engine_state"]) == ENGINE_CRANKING
    dt = np.asarray(s["interval_s"])
    if not crank.any():
        raise InputError(f"{veh.name}: the forward model never restarted the engine on the restart probe")
    fuel = float(np.sum(np.asarray(s["fuel_rate_kg_s"])[crank] * dt[crank]))
    e_isa = float(np.sum(np.asarray(s["isa_electrical_power_W"])[crank] * dt[crank]))
    t_crank = float(np.sum(dt[crank]))
    pb = veh.battery
    soc = veh.initial_soc
    dsoc = soc - float(K.soc_next(pb, soc, e_isa / t_crank, t_crank))
    return fuel, dsoc, t_crank, e_isa


def restart_cost(veh) -> tuple[float, float, float, float]:
    """What one engine restart costs in the forward model: ``(fuel_kg, dsoc, crank_time_s, isa_J)``.

    Measured on a forward run of the paper's strategy (shut-off at rest, restart when the
    schedule ahead moves): the fuel and the ISA's electrical energy over the steps the engine is
    cranking (``engine_state`` 1); ``dsoc`` is that energy drawn from the pack at its initial
    SOC (:func:`isasim.optimal.dp_kernel.soc_next`).  The electrical accessories are not in it:
    the DP books them in every step anyway."""
    if id(veh) not in _RESTART_COSTS or _RESTART_COSTS[id(veh)][0] is not veh:
        _RESTART_COSTS[id(veh)] = (veh, _measure_restart(veh))
    return _RESTART_COSTS[id(veh)][1]


def build_problem(vehicle, cycle, dt_s: float = 1.0, initial_soc: float | None = None, trace=None) -> DpProblem:
    """The DP's per-step inputs from one quasi-static run of ``vehicle`` over ``cycle``.

    ``trace``: a forward :class:`Result` of ``vehicle`` on ``cycle``; the quasi-static run then
    follows the speed it drove, with its gears and lock-up replayed
    (:func:`isasim.simulation.quasi_static.forward_trace`), so that the DP and the forward
    strategies move the same wheel work (docs/OPTIMAL.md, "Which schedule")."""
    from ..simulation.books import S
    from ..simulation.quasi_static import forward_trace, run_loop
    veh, cyc = _vehicle_and_cycle(vehicle, cycle)
    if trace is not None:
        if trace.cycle_name != cyc.name or trace.vehicle_name != veh.name:
            raise InputError(f"trace: a run of {trace.vehicle_name} on {trace.cycle_name}, "
                             f"not of {veh.name} on {cyc.name}")
        cyc = forward_trace(trace)
    n = int(round(float(cyc.time_s[-1] - cyc.time_s[0]) / float(dt_s)))
    run = run_loop(veh, cyc, dt_s, trace, np.full(max(n, 1), DEMAND_RUN_ISA_NM), initial_soc)
    out = run.out
    v = out[:, S.speed_m_s]
    stop = (v[:-1] <= 0.0) & (v[1:] <= 0.0)
    fuel, dsoc, _, _ = restart_cost(veh)
    return DpProblem(run.dt_s, out[:-1, S.time_s].copy(), run.crank_req[:, 0].copy(),
                     run.crank_req[:, 1].copy(), stop, run.soc0, fuel, dsoc, run.plant)


#: Bounds of the DP's grids.  The levels and v_p points are bounded outright; the SOC points by
#: the work they make with the schedule's steps: the cost-to-go table holds (steps + 1) x 2 x
#: SOC points x v_p points float32 values (MAX_CELLS: 1 GB) and a solve evaluates that many cells
#: times the levels (MAX_WORK: about ten minutes on one core).  The defaults on paper-combined are
#: 2.8 million cells; doubling every grid, which changes the fuel by less than 0.3 %, 10 million.
MAX_LEVELS, MAX_VP_POINTS = 401, 41
MAX_CELLS, MAX_WORK = 2.5e8, 2e10


def _timed_call(timing, fn, *args):
    """``fn(*args)``, its machine code first made ready for the arguments (``_jit.load``: numba's
    disk cache or a compilation, added to ``timing[1]``), the call itself added to ``timing[0]``:
    a DP's ``wall_time_s`` is the solve, not the compilation of a process's first solve."""
    timing[1] += load_kernel(fn, args)[0]
    start = time.perf_counter()
    out = fn(*args)
    timing[0] += time.perf_counter() - start
    return out


def check_grid(soc_points, levels, battery: str = "steady", vp_points: int = DEFAULT_VP_POINTS,
               n_steps: int | None = None) -> None:
    """InputError unless ``soc_points`` is an integer >= 3, ``levels`` an odd integer from 3 to
    :data:`MAX_LEVELS`, ``battery`` one of :data:`BATTERIES`, for ``"rc"`` ``vp_points`` an integer
    from 2 to :data:`MAX_VP_POINTS`, and, with the schedule's ``n_steps``, the solve within
    :data:`MAX_CELLS` and :data:`MAX_WORK`.  The messages name the command-line option too
    (``--soc-points``, ``--levels``, ``--dp-battery``, ``--vp-points``)."""
    def integer(x):
        return isinstance(x, (int, np.integer)) and not isinstance(x, bool)
    if not (integer(soc_points) and soc_points >= 3):
        raise InputError(f"--soc-points / soc_points = {soc_points!r}: expected an integer >= 3")
    if not (integer(levels) and 3 <= levels <= MAX_LEVELS and levels % 2 == 1):
        raise InputError(f"--levels / levels = {levels!r}: expected an odd integer from 3 to {MAX_LEVELS} "
                         "(zero torque is a level)")
    if battery not in BATTERIES:
        raise InputError(f"--dp-battery / battery = {battery!r}: expected one of {', '.join(BATTERIES)}")
    if battery == "rc" and not (integer(vp_points) and 2 <= vp_points <= MAX_VP_POINTS):
        raise InputError(f"--vp-points / vp_points = {vp_points!r}: expected an integer from 2 to {MAX_VP_POINTS}")
    if n_steps is not None:
        cells = (n_steps + 1) * 2.0 * soc_points * (vp_points if battery == "rc" else 1)
        if cells > MAX_CELLS or cells * levels > MAX_WORK:
            raise InputError(f"--soc-points / soc_points = {soc_points}, --levels {levels}"
                             + (f", --vp-points {vp_points}" if battery == "rc" else "")
                             + f" on {n_steps} steps: {cells:.3g} cost-to-go cells x {levels} levels; at most "
                             f"{MAX_CELLS:.3g} cells ({MAX_CELLS * 4 / 2**30:.0f} GiB) and {MAX_WORK:.3g} cell-levels "
                             "(minutes on one core); the default grids are converged to 0.3 %")


def vp_range(pb, power_W) -> tuple[float, float]:
    """``(lo, hi)`` [V]: the polarization voltage per module the stage powers ``power_W`` [W] can reach,
    the steady ``i R_int`` of the largest charge and discharge currents (``|P| / (n Voc_min)`` on charge,
    the terminal voltage above the open-circuit one; ``P / (n V_min)`` on discharge, the envelope keeps
    the module at or above ``V_min``), ``R_int`` the largest in the SOC window; ``v_p`` approaches
    ``i R_int`` from 0 monotonically at constant current, so no step leaves the range."""
    s = np.linspace(pb.soc_min, pb.soc_max, 101)
    n = pb.n_modules
    voc_min = float(np.interp(s, pb.soc_axis, pb.voc_V).min())
    r_dis = float(np.interp(s, pb.soc_axis, pb.r_int_discharge_ohm).max())
    r_chg = float(np.interp(s, pb.soc_axis, pb.r_int_charge_ohm).max())
    p_lo, p_hi = min(float(np.min(power_W)), 0.0), max(float(np.max(power_W)), 0.0)
    return p_lo / (n * voc_min) * r_chg, p_hi / (n * pb.v_min_module_V) * r_dis


def solve_problem(prob: DpProblem, soc_points: int = DEFAULT_SOC_POINTS, levels: int = DEFAULT_LEVELS,
                  battery: str = "rc", vp_points: int = DEFAULT_VP_POINTS) -> DpResult:
    """Solve ``prob`` on a SOC grid of ``soc_points`` nodes and ``levels`` ISA torque levels; ``battery``
    ``"rc"`` (default: the polarization voltage a second state on ``vp_points`` nodes,
    :mod:`isasim.optimal.dp_rc_kernel`) or ``"steady"`` (the one-state pack at rest,
    :mod:`isasim.optimal.dp_kernel`; 8 x faster, no lower bound of the forward model: docs/OPTIMAL.md)."""
    check_grid(soc_points, levels, battery, vp_points, len(prob.stop))
    pl = prob.plant
    pb = pl.battery
    lo, hi = pb.soc_min, pb.soc_max
    # soc_points nodes inside the window, the initial SOC one of them: i0 below it, the rest above,
    # spaced by the smaller of the two spacings that fit (the window's width / (soc_points - 1) when
    # the initial SOC falls on that uniform grid, as 50 % does in 35-85 %)
    m = int(soc_points)
    i0 = int(round((prob.soc0 - lo) / (hi - lo) * (m - 1)))
    h = min((prob.soc0 - lo) / i0 if i0 > 0 else np.inf, (hi - prob.soc0) / (m - 1 - i0) if i0 < m - 1 else np.inf)
    lo = prob.soc0 - i0 * h
    timing = [0.0, 0.0]                               # [compiled calls, loading / compiling them] [s]
    call = functools.partial(_timed_call, timing)
    torque, fuel, power = call(K.stage_tables, pl.engine, pl.isa, pl.electrical_load_W, prob.engine_speed_rad_s,
                               prob.crank_req_Nm, int(levels), prob.dt_s)
    grid = {"soc_points": int(m), "levels": int(levels), "battery": battery}
    if battery == "rc":
        vlo, vhi = vp_range(pb, power)
        mv = int(vp_points)
        vh = (vhi - vlo) / (mv - 1)
        v = call(KRC.backward_rc, pb, fuel, power, prob.stop, pl.electrical_load_W, prob.dt_s, lo, h, m, i0, vlo, vh, mv,
                            prob.restart_fuel_kg, prob.restart_dsoc)
        js, ons, socs, _, total, starts = call(KRC.forward_rc, pb, v, fuel, power, prob.stop, pl.electrical_load_W,
                                                         prob.dt_s, lo, h, m, vlo, vh, mv, prob.soc0,
                                                         prob.restart_fuel_kg, prob.restart_dsoc)
        grid.update(vp_points=mv, vp_range_V=[float(vlo), float(vhi)])
        y = -vlo / vh                                 # the cost-to-go at v_p = 0 (the price of charge below)
        j = min(int(y), mv - 2)
        v = (1.0 - (y - j)) * v[:, :, :, j].astype(float) + (y - j) * v[:, :, :, j + 1].astype(float)
    else:
        v = call(K.backward, pb, fuel, power, prob.stop, pl.electrical_load_W, prob.dt_s, lo, h, m, i0,
                       prob.restart_fuel_kg, prob.restart_dsoc)
        js, ons, socs, total, starts = call(K.forward, pb, v, fuel, power, prob.stop, pl.electrical_load_W, prob.dt_s,
                                                 lo, h, m, prob.soc0, prob.restart_fuel_kg, prob.restart_dsoc)
    wall = timing[0]
    if (js == -2).any():
        k = int(np.argmax(js == -2))
        raise InputError(f"dynamic programming: no feasible control at t = {prob.time_s[k]:g} s "
                         f"(SOC {socs[k]:.4f}): the schedule cannot be driven charge-sustaining inside the window")
    n = len(js)
    isa = np.where(js >= 0, torque[np.arange(n), np.maximum(js, 0)], 0.0)
    grid.update(soc_step=float(h), soc_range=[float(lo), float(lo + (m - 1) * h)], dt_s=prob.dt_s)
    value = -(v[0, 1, i0 + 1] - v[0, 1, i0 - 1]) / (2.0 * h) if 0 < i0 < m - 1 else np.nan
    return DpResult(float(total), prob.soc0, float(socs[-1]), prob.time_s, isa, ons, socs, int(starts), wall, grid,
                    float(value), timing[1])


def solve(vehicle, cycle, dt_s: float = 1.0, soc_points: int = DEFAULT_SOC_POINTS, levels: int = DEFAULT_LEVELS,
          initial_soc: float | None = None, trace=None, battery: str = "rc",
          vp_points: int = DEFAULT_VP_POINTS) -> DpResult:
    """The fuel-optimal charge-sustaining run of ``vehicle`` over ``cycle`` (module docstring;
    ``trace`` as in :func:`build_problem`, ``battery`` and ``vp_points`` as in :func:`solve_problem`)."""
    return solve_problem(build_problem(vehicle, cycle, dt_s, initial_soc, trace), soc_points, levels, battery,
                         vp_points)


def grid_convergence(prob: DpProblem, soc_points: int = DEFAULT_SOC_POINTS, levels: int = DEFAULT_LEVELS,
                     battery: str = "rc", vp_points: int = DEFAULT_VP_POINTS) -> dict:
    """Fuel on the grid and on the grid with every point count doubled (intervals halved: SOC, levels
    and, for ``battery="rc"``, the polarization voltage): ``{"fuel_kg", "fuel_fine_kg", "change_pct"}``."""
    coarse = solve_problem(prob, soc_points, levels, battery, vp_points)
    fine = solve_problem(prob, 2 * soc_points - 1, 2 * levels - 1, battery, 2 * vp_points - 1)
    return {"fuel_kg": coarse.fuel_kg, "fuel_fine_kg": fine.fuel_kg,
            "change_pct": 100.0 * (coarse.fuel_kg - fine.fuel_kg) / fine.fuel_kg,
            "grid": coarse.grid, "grid_fine": fine.grid}


def evaluate(prob: DpProblem, isa_torque_Nm, engine_on, battery: str = "rc") -> tuple[float, np.ndarray]:
    """``(fuel_kg, soc)`` of any trajectory (one ISA torque [N*m] and engine flag per step) through the
    DP's own stage model with the pack ``battery`` (:func:`isasim.optimal.dp_rc_kernel.trajectory_cost_rc`,
    :func:`isasim.optimal.dp_kernel.trajectory_cost`); the engine may be off only where ``prob.stop``."""
    if battery not in BATTERIES:
        raise InputError(f"battery = {battery!r}: expected one of {', '.join(BATTERIES)}")
    u = np.ascontiguousarray(isa_torque_Nm, dtype=float)
    on = np.ascontiguousarray(engine_on, dtype=np.bool_)
    n = len(prob.time_s)
    if u.shape != (n,) or on.shape != (n,):
        raise InputError(f"evaluate: expected {n} torques and engine flags, got {u.shape} and {on.shape}")
    on = on | ~prob.stop
    pl = prob.plant
    cost = KRC.trajectory_cost_rc if battery == "rc" else K.trajectory_cost
    return cost(pl.engine, pl.isa, pl.battery, pl.electrical_load_W, prob.engine_speed_rad_s,
                prob.crank_req_Nm, u, on, prob.dt_s, prob.soc0, prob.restart_fuel_kg, prob.restart_dsoc)
