"""Run a vehicle over a schedule: ``simulate(vehicle, cycle, strategy=None) -> Result``."""
from __future__ import annotations

import contextlib
import math
import time

import numpy as np

from ..components.driver import DRIVER, driver_pedals
from ..components.accessories import accessory_torque
from ..components.engine import fuel_flow, fuel_for_torque
from ..components.vehicle_body import static_compression
from .._jit import NO_JIT, load as load_kernel, plain
from ..cycles import Cycle, check_at_rest, load_cycle
from ..errors import InputError, StepRoundingWarning, warn_user
from ..strategies import AdaptiveEcmsStrategy, EcmsStrategy, NoStrategy, PaperStrategy, RuleStrategy
from ..strategies.base import ReturnError, bind, expected_returns
from ..strategies.default import decide_default, paper_part, shared as shared_decide
from ..vehicle import Vehicle, load_vehicle
from . import books, kernel
from .plant import plant_of
from .result import Result, heave_energy, kinetic_energy

DEFAULT_DT_S = 0.02       # chosen by the step-convergence test (docs/MODEL.md)
SAMPLE_DT_S = 0.1         # output at 10 Hz
DT_MIN_S, DT_MAX_S = 1e-5, 0.1        # the time steps a run accepts [s]
MAX_STEPS = 10_000_000    # integration steps of one run (200,000 s at the default step, about a minute of loop time)
MAX_SAMPLES = 500_000     # output rows of one run (50,000 s at 10 Hz, ~220 MB of time series in memory)
#: Strategies that may be named by a string in :func:`simulate`.
STRATEGY_NAMES = {"paper": PaperStrategy, "ecms": EcmsStrategy, "aecms": AdaptiveEcmsStrategy,
                  "rule": RuleStrategy, "none": NoStrategy}


def default_strategy(vehicle: Vehicle):
    """The paper's strategy for a hybrid, the no-ISA strategy for a conventional truck."""
    return PaperStrategy() if vehicle.is_hybrid else NoStrategy()


def simulate(vehicle, cycle, strategy=None, dt_s: float | None = None, sample_dt_s: float = SAMPLE_DT_S,
             initial_soc: float | None = None, model: str = "forward", **model_options) -> Result:
    """Simulate ``vehicle`` (name, path or :class:`Vehicle`) over ``cycle`` (name, path or :class:`Cycle`).

    ``model``: a name of :data:`MODELS`: ``"forward"`` (default; the forward-dynamic model, the
    driver follows the schedule) or ``"quasi-static"`` (the backward model of
    :mod:`isasim.simulation.quasi_static`, the schedule followed exactly; its step ``dt_s``
    defaults to 1 s and it takes no strategy and no ``sample_dt_s``; ``model_options``:
    ``replay=`` a forward :class:`Result` whose gears and lock-up it replays, ``isa_torque_Nm=``
    the hybrid's ISA torque per step).  ``dt_s`` defaults to each model's step
    (:data:`DEFAULT_DT_S` for the forward model).

    ``strategy``: a power-management object (see :mod:`isasim.strategies`); default
    :class:`~isasim.strategies.PaperStrategy` for a hybrid, none for a conventional
    truck.  ``initial_soc`` overrides the vehicle file's (hybrids only).  The run
    starts at rest (engine idling, 1st gear, converter open) and ends at the
    schedule's last sample time, or the nearest whole number of steps to it where ``dt_s`` does not
    divide the schedule's duration (within ``dt_s / 2``: ``dt_s = 0.03`` ends udds at 1368.99 s;
    ``meta["duration_s"]`` is the run's).  ``strategy`` may also be a name of :data:`STRATEGY_NAMES`
    (``"paper"``, ``"ecms"``, ``"aecms"``, ``"rule"``, ``"none"``; each with its defaults).

    Inputs are checked before any work (:class:`~isasim.errors.InputError`, one line): ``dt_s``
    a number from ``DT_MIN_S`` to ``DT_MAX_S``; ``sample_dt_s`` a number from ``dt_s`` to the
    schedule's duration; at most :data:`MAX_STEPS` steps and :data:`MAX_SAMPLES` output rows;
    ``initial_soc`` inside the battery's SOC window (the vehicle file's rule).  ``sample_dt_s`` and
    the strategy's ``decision_period_s`` run as whole numbers of steps: one that is not is rounded
    with a :class:`~isasim.errors.StepRoundingWarning`, an InputWarning (:func:`whole_steps`;
    ``meta["sample_dt_s"]``, ``meta["decision_period_s"]`` the periods used).
    """
    key = model.strip().lower() if isinstance(model, str) else model
    if key not in MODELS:
        raise InputError(f"model = {model!r}: expected one of {', '.join(map(repr, MODELS))}")
    if key == "quasi-static":
        return _simulate_quasi_static(vehicle, cycle, strategy, dt_s, sample_dt_s, initial_soc, model_options)
    if model_options:
        raise InputError(f"{', '.join(sorted(model_options))}: options of model='quasi-static', not of the forward model")
    dt_s = DEFAULT_DT_S if dt_s is None else _number("dt_s", dt_s)
    sample_dt_s = _number("sample_dt_s", sample_dt_s)
    if initial_soc is not None:
        initial_soc = _number("initial_soc", initial_soc)
    _check_dt(dt_s)
    if isinstance(strategy, str):
        if strategy.strip().lower() not in STRATEGY_NAMES:
            raise InputError(f"strategy = {strategy!r}: expected one of {', '.join(map(repr, STRATEGY_NAMES))} "
                             "or a strategy object (see isasim.strategies)")
        strategy = STRATEGY_NAMES[strategy.strip().lower()]()
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    check_at_rest(cyc)
    _check_schedule(cyc, dt_s, sample_dt_s)
    _check_converter_stiffness(veh, dt_s)
    if initial_soc is not None and veh.is_hybrid:
        lo, hi = veh.battery.soc_min, veh.battery.soc_max
        if not lo <= initial_soc <= hi:
            raise InputError(f"initial_soc = {initial_soc:g}: expected a value inside {veh.name}'s SOC window "
                             f"[{lo:g}, {hi:g}] ([battery] soc_min, soc_max)")
    return run_loop(veh, cyc, strategy, DRIVER, driver_pedals, dt_s, sample_dt_s, initial_soc, 0.0, 1)


def _simulate_quasi_static(vehicle, cycle, strategy, dt_s, sample_dt_s, initial_soc, options):
    """``simulate(..., model="quasi-static")``: the arguments checked, then the backward model."""
    from .quasi_static import simulate_quasi_static
    if strategy is not None and not (isinstance(strategy, str) and strategy.strip().lower() == "none"):
        raise InputError("model='quasi-static' takes no strategy (its hybrid runs an ISA torque trajectory, "
                         "isa_torque_Nm=)")
    if sample_dt_s != SAMPLE_DT_S:
        raise InputError("model='quasi-static' records one row per step: set dt_s, not sample_dt_s")
    unknown = set(options) - {"replay", "isa_torque_Nm"}
    if unknown:
        raise InputError(f"{', '.join(sorted(unknown))}: model='quasi-static' takes replay= and isa_torque_Nm=")
    if initial_soc is not None:
        initial_soc = _number("initial_soc", initial_soc)
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    check_at_rest(cyc)
    return simulate_quasi_static(veh, cyc, dt_s=dt_s, initial_soc=initial_soc, **options)


#: The models :func:`simulate` runs, by name (``model=``).
MODELS = ("forward", "quasi-static")


def _check_dt(dt_s):
    """The one rule for a time step (simulate checks it before any work; bench runs reach it in run_loop)."""
    if not (math.isfinite(dt_s) and DT_MIN_S <= dt_s <= DT_MAX_S):
        raise InputError(f"dt_s = {dt_s!r}: expected a time step from {DT_MIN_S:g} to {DT_MAX_S:g} s")


#: Largest ``dt k / J`` of the crank's converter coupling the explicit step is allowed (2 is the
#: stability limit of the explicit step on ``J dw/dt = -k w``; 1 leaves a margin).
CONVERTER_STIFFNESS_LIMIT = 1.0


def _check_converter_stiffness(veh, dt_s):
    """Refuse a converter too stiff for the explicit crank step: the pump torque
    ``T_p = C w^2 / s_K^2`` has the stiffness ``k = dT_p/dw = 2 C(0) w / s_K^2`` at stall, at most at
    the high-idle speed; with the crank's inertia ``J`` the explicit step is stable only for
    ``dt k / J < 2`` (beyond it the crank speed grows without bound and the run is garbage)."""
    tc, pe = veh.torque_converter, veh.engine
    c0 = float(np.max(tc.capacity_Nm_s2))
    k = 2.0 * c0 * pe.high_idle_speed_rad_s / tc.capacity_scale**2
    ratio = dt_s * k / pe.inertia_kgm2
    if ratio > CONVERTER_STIFFNESS_LIMIT:
        s_min = math.sqrt(dt_s * 2.0 * c0 * pe.high_idle_speed_rad_s / (CONVERTER_STIFFNESS_LIMIT * pe.inertia_kgm2))
        raise InputError(f"{veh.name}: [torque_converter] capacity_factor_scale = {tc.capacity_scale:g} makes the "
                         f"converter too stiff for the time step: dt k / J = {ratio:.3g} (the explicit step needs "
                         f"at most {CONVERTER_STIFFNESS_LIMIT:g}); use capacity_factor_scale >= {s_min:.3g} or "
                         f"dt_s <= {dt_s * CONVERTER_STIFFNESS_LIMIT / ratio:.3g} s")


def _number(name, value) -> float:
    """``value`` as a finite float (a real number, not a bool or a string), else InputError naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} = {value!r}: expected a number, found {type(value).__name__}")
    if not math.isfinite(value):
        raise InputError(f"{name} = {value!r}: expected a finite number")
    return float(value)


def _check_schedule(cyc, dt_s, sample_dt_s):
    """The schedule is at least one step and at most MAX_STEPS steps; the output sampling fits it."""
    duration = float(cyc.time_s[-1] - cyc.time_s[0])
    if duration < dt_s:
        raise InputError(f"cycle {cyc.name}: lasts {duration:g} s, shorter than one time step ({dt_s:g} s)")
    steps = duration / dt_s
    if steps > MAX_STEPS:
        raise InputError(f"cycle {cyc.name}: {duration:g} s at dt_s = {dt_s:g} s is {steps:.3g} steps; "
                         f"at most {MAX_STEPS:,} steps per run (split the schedule or use a larger time step: "
                         "dt_s, isasim run --dt)")
    if dt_s <= duration < sample_dt_s:
        raise InputError(f"cycle {cyc.name}: lasts {duration:g} s, shorter than one output interval "
                         f"(sample_dt_s = {sample_dt_s:g} s, isasim run --sample-dt)")
    if not dt_s <= sample_dt_s <= duration:
        raise InputError(f"sample_dt_s = {sample_dt_s:g} s (isasim run --sample-dt): expected an output interval "
                         f"from the time step ({dt_s:g} s) to the schedule's duration ({duration:g} s)")
    interval = steps_in(sample_dt_s, dt_s) * dt_s       # a whole number of steps, as run_loop records
    rows = duration / interval
    if rows > MAX_SAMPLES:
        least = math.ceil(duration / MAX_SAMPLES / dt_s) * dt_s
        raise InputError(f"cycle {cyc.name}: {duration:g} s sampled every {interval:g} s is {rows:.3g} output "
                         f"rows; at most {MAX_SAMPLES:,} per run (use a longer output interval: sample_dt_s >= "
                         f"{least:g} s, isasim run --sample-dt {least:g})")


def steps_in(period_s, dt_s) -> int:
    """The whole number of time steps (at least one) the loop takes for ``period_s``: its output
    interval, its strategy's decision period."""
    return max(1, int(round(period_s / dt_s)))


def whole_steps(period_s, dt_s, asked, what) -> int:
    """:func:`steps_in`, with a :class:`~isasim.errors.StepRoundingWarning` (an InputWarning) that
    names the period ``asked`` for, the step and the period used (``what`` happens every ...) when
    ``period_s`` is not a whole number of steps, to rounding (0.7 s at 1/300 s is 209.99999999999997 steps)."""
    n = steps_in(period_s, dt_s)
    if not math.isclose(period_s, n * dt_s, rel_tol=1e-9):
        warn_user(StepRoundingWarning(f"{asked} is not a whole number of time steps of {dt_s:g} s: {what} "
                                          f"every {n * dt_s:g} s ({n} step{'' if n == 1 else 's'})"))
    return n


def step_counts(veh, strategy, dt_s, sample_dt_s) -> tuple[int | None, int]:
    """``(record_every, decide_every)``: the steps of an output interval and of a decision period
    (:func:`whole_steps`: a warning for each that is rounded; not for a conventional truck's decision
    period, whose decisions are constants).  ``sample_dt_s`` None: no output interval (a sweep's
    variant, whose totals do not depend on it; ``record_every`` None)."""
    record_every = None if sample_dt_s is None else whole_steps(
        sample_dt_s, dt_s, f"sample_dt_s = {sample_dt_s:g} s (the output interval, isasim run --sample-dt)", "output")
    period = strategy.decision_period_s
    asked = f"strategy '{strategy.name}': decision_period_s = {period:g} s"
    decide_every = whole_steps(period, dt_s, asked, "decisions") if veh.is_hybrid else steps_in(period, dt_s)
    return record_every, decide_every


def interval_lengths(n_steps, record_every, dt_s) -> np.ndarray:
    """The time series' ``interval_s`` column [s]: the length of the interval each row's flows are
    the mean of: ``record_every * dt_s`` for every row but the last two, the remainder for the last
    interval (shorter when the duration is not a whole number of sample periods), and 0 for the last
    row, the run's final state (an empty interval).  ``sum(flow * interval_s)`` is the run total."""
    n_intervals = (n_steps + record_every - 1) // record_every
    steps = np.full(n_intervals + 1, record_every, dtype=np.int64)
    steps[n_intervals - 1] = n_steps - record_every * (n_intervals - 1)
    steps[n_intervals] = 0
    return steps * dt_s


def neutral_idle_fuel_rate(engine, accessories) -> float:
    """Fuel flow [kg/s] of the engine idling with its accessories and no other load (in neutral)."""
    w = engine.idle_speed_rad_s
    return fuel_flow(engine, w, fuel_for_torque(engine, w, float(accessory_torque(accessories, w))))


#: Rows of the loop's output :func:`transposed` copies at a time (56 columns: 229 kB read and written).
TRANSPOSE_BLOCK = 512


def transposed(a, columns=None) -> np.ndarray:
    """A C-ordered copy of ``a[:, columns].T`` (its rows are those columns of ``a``, contiguous;
    ``columns`` None: all), made :data:`TRANSPOSE_BLOCK` rows of ``a`` at a time so that each block's
    strided reads stay in the cache.  A 1400 s hybrid run's output (14,001 x 56, 6.3 MB, just
    written by the loop): 1.9-2.0 ms with numpy's one transposing copy, 1.05-1.16 ms so; the
    conventional truck's 39 of the 56 columns about 1.4 ms either way (docs/MODEL.md section 10).
    A copy of each column was 2-3x slower than either."""
    n = a.shape[0]
    out = np.empty((a.shape[1] if columns is None else len(columns), n), dtype=a.dtype)
    for i in range(0, n, TRANSPOSE_BLOCK):
        block = a[i:i + TRANSPOSE_BLOCK]
        out[:, i:i + TRANSPOSE_BLOCK] = (block if columns is None else block[:, columns]).T
    return out


def loop_outputs(veh, out, totals, state, interval_s):
    """A loop's arrays as named books: ``(series, totals, final)`` dicts (:mod:`books` keys; a
    conventional truck without the hybrid columns; gear, engine state and mode as integers, lock-up
    as booleans; ``interval_s`` the rows' interval lengths [s])."""
    kept = [i for i, name in enumerate(books.COLUMNS) if veh.is_hybrid or name not in books.HYBRID_COLUMNS]
    rows = transposed(out, None if veh.is_hybrid else kept)
    series = dict(zip((books.COLUMNS[i] for i in kept), rows))
    series["interval_s"] = interval_s
    for key in books.INTEGER_COLUMNS:
        series[key] = series[key].astype(np.int64)
    for key in books.BOOLEAN_COLUMNS:
        series[key] = series[key].astype(bool)
    totals = {k: float(totals[i]) for i, k in enumerate(books.TOTALS)}
    fin = dict(zip(books.FINAL, state.tolist()))
    fin["gear"] = int(fin["gear"])
    return series, totals, fin


def _strategy_for(veh, strategy, dt_s):
    """The strategy to run (default for the vehicle), checked against the contract and the vehicle."""
    strategy = default_strategy(veh) if strategy is None else strategy
    if not veh.is_hybrid and not isinstance(strategy, NoStrategy):
        raise InputError(f"strategy '{getattr(strategy, 'name', strategy)}' needs a vehicle with an ISA; "
                         f"{veh.name} has none")
    return (strategy, *bind(strategy, veh, dt_s))


def _compiling_alongside(loop, decide, plant, pedal_fn, pp, sp_loop, sstate, cyc_t):
    """A block in which a second process compiles the functions the default strategies' loop
    calls (:func:`kernel.loop_calls`), if this process is about to compile that loop on an
    empty cache (no index of it on disk) and may start one (:func:`warm.compile_in_background`,
    forked only): the loop, compiled here from the first call on, reads each one the helper
    has finished from numba's cache.  Else a block alone.

    The helper starts with the strategy's decide, the largest of them (a fifth of their compile
    time, with the functions it calls), then goes from the last call back
    (:func:`helper_order`): started from the last, the two processes met at the decide, half
    way, and both compiled it."""
    if decide is not decide_default or NO_JIT or loop.signatures or kernel.on_disk(loop):
        return contextlib.nullcontext()
    from .warm import compile_in_background
    try:
        paper, paper_sp = paper_part(sp_loop)
        calls = kernel.loop_calls(plant, pedal_fn, pp, paper, paper_sp, sstate, cyc_t)
    except Exception:                      # noqa: BLE001 - only time is at stake: the loop compiles alone
        return contextlib.nullcontext()
    return compile_in_background(helper_order(calls, paper), fork_only=True)


def _check_returns(strategy, loop, plant, sp_loop, sstate, args):
    """InputError if the strategy's decide, typed for the arguments the loop passes it, does not return
    (a number, a boolean, a whole number) (:func:`kernel.decide_problem`).  Not for isasim's own
    strategies (known good: their cold compile stays as it was), nor for a loop compiled before for
    these types (checked then), nor in plain Python (each decision is checked in the run instead)."""
    if NO_JIT or kernel.own(strategy.decide) or kernel.compiled_for(loop, args):
        return
    problem = kernel.decide_problem(loop, plant, sp_loop, sstate)
    if problem:
        raise InputError(f"strategy '{strategy.name}': {problem}")


def helper_order(calls, decide) -> list:
    """The order in which the cold start's helper compiles the loop's ``calls``: the calls of
    ``decide`` first, then the others from the last (:func:`_compiling_alongside`)."""
    return [c for c in calls if c[0] is decide] + [c for c in calls[::-1] if c[0] is not decide]


def run_loop(veh, cyc, strategy, pedals, pedal_fn, dt_s, sample_dt_s, initial_soc, v0, gear0) -> Result:
    """Run the compiled loop with ``strategy`` and a pedal source; build the :class:`Result`."""
    _check_dt(dt_s)
    strategy, sp, sstate = _strategy_for(veh, strategy, dt_s)
    if initial_soc is not None and not veh.is_hybrid:
        raise InputError(f"initial_soc given, but {veh.name} has no battery")
    soc0 = (veh.initial_soc if initial_soc is None else float(initial_soc)) if veh.is_hybrid else 0.0
    if veh.is_hybrid and not 0.0 <= soc0 <= 1.0:
        raise InputError(f"initial_soc = {soc0}: expected a fraction from 0 to 1")
    record_every, decide_every = step_counts(veh, strategy, dt_s, sample_dt_s)
    duration = float(cyc.time_s[-1] - cyc.time_s[0])
    n_steps = int(round(duration / dt_s))
    w0 = veh.engine.idle_speed_rad_s
    plant = plant_of(veh)
    cfg = kernel.Settings(float(dt_s), n_steps, record_every, decide_every, float(v0), float(w0), int(gear0),
                          float(soc0))

    decide, sp_loop = shared_decide(strategy.decide, sp)      # the default strategies share one loop
    loop = kernel.kernel_for(decide, pedal_fn)
    args = (plant, sp_loop, sstate, pedals, np.ascontiguousarray(cyc.time_s), np.ascontiguousarray(cyc.speed_m_s),
            np.ascontiguousarray(cyc.grade_rad), cfg)
    try:
        _check_returns(strategy, loop, plant, sp_loop, sstate, args)
        with _compiling_alongside(loop, decide, plant, pedal_fn, pedals, sp_loop, sstate, args[4]):
            load_s, loaded = load_kernel(loop, args)
        start = time.perf_counter()
        out, totals, state, sstate = loop(*args)
    except ReturnError as exc:                        # a plain decide's values (ISASIM_NO_JIT), found in the run
        raise InputError(f"strategy '{strategy.name}': {exc}") from None
    except Exception as exc:
        if type(exc).__name__ != "TypingError":       # numba's compile error (numba is absent with NO_JIT)
            raise
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        first = next((line for line in lines if not line.startswith("Failed in")), lines[0] if lines else "")
        raise InputError(f"strategy '{strategy.name}': its decide does not compile with the loop: {first.strip()} "
                         f"(decide(sp, comp, x, state) must return {expected_returns()} and read only "
                         "DecisionInputs fields; see docs/ARCHITECTURE.md)") from None
    wall = time.perf_counter() - start

    series, totals, fin = loop_outputs(veh, out, totals, state, interval_lengths(n_steps, record_every, dt_s))
    b = veh.body
    delta0 = plain(static_compression)(b, math.cos(float(cyc.grade_rad[0])))
    initial = {"kinetic_energy_J": kinetic_energy(veh, v0, w0, gear0), "heave_energy_J": heave_energy(veh, delta0, 0.0),
               "soc": soc0, "v_polarization_V": 0.0, "v_incipient_V": 0.0}
    final = {**fin, "strategy_state": sstate.tolist(),
             "kinetic_energy_J": kinetic_energy(veh, fin["speed_m_s"], fin["engine_speed_rad_s"], int(fin["gear"])),
             "heave_energy_J": heave_energy(veh, fin["heave_m"], fin["heave_rate_m_s"])}
    idle_rate = plain(neutral_idle_fuel_rate)(veh.engine, plant.accessories)
    meta = {"dt_s": dt_s, "sample_dt_s": record_every * dt_s, "duration_s": n_steps * dt_s,
            "wall_time_s": wall, "load_time_s": load_s, "kernel": loaded, "fuel_density_kg_L": veh.fuel_density_kg_L,
            "idle_fuel_rate_neutral_g_s": idle_rate * 1e3, "hybrid": veh.is_hybrid,
            "strategy": strategy.describe(), "decision_period_s": decide_every * dt_s,
            "charge_balance": (None if not veh.is_hybrid else "none (initial SOC from the vehicle file)"
                               if initial_soc is None else f"none (initial SOC given: {soc0:g})")}
    return Result(vehicle_name=veh.name, cycle_name=cyc.name, series=series, totals=totals,
                  initial_state=initial, final_state=final, meta=meta, vehicle=veh)
