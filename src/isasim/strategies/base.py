"""The strategy contract, and the strategy of a conventional truck (no ISA).

A power-management strategy is an object (:class:`Strategy`) whose compiled
``decide`` the loop calls every ``decision_period_s``; the loop holds its outputs in
between and never looks inside a strategy, so a new strategy needs no change to the
loop (docs/ARCHITECTURE.md has a worked example).

``decide(sp, comp, x, state) -> (t_isa_cmd, engine_on, mode)``

* ``sp``: the strategy's parameters, the ``NamedTuple`` its ``params(vehicle)`` returned;
* ``comp``: the parameters of the components a strategy may need, :class:`Components`
  (``comp.engine``, ``comp.isa``, ``comp.battery``), e.g. to look up BSFC or price
  electrical energy;
* ``x``: a :class:`DecisionInputs` record of the present instant (below);
* ``state``: the strategy's own state, a float64 array that the loop owns and passes
  back at every decision (start value ``initial_state(vehicle)``; adaptive ECMS keeps
  its SOC-error integral there, a replayed policy its index).  ``decide`` may change it
  in place; the loop never reads it.  The final state is ``Result.final_state["strategy_state"]``.

Outputs: the ISA torque command [N*m] on the crankshaft (positive motor, negative
generator; the loop applies the ISA's lag and its torque window), whether the engine
should run (an off engine is cranked by the ISA when asked to run), and a mode code for
the time series (:data:`MODES`; any int).  In traction the engine then makes
``x.driver_torque_Nm - t_isa``.  Their types: the torque a number (float or int),
``engine_on`` a boolean (``True``/``False``; 1 and 0 are refused), ``mode`` a whole number
(an int; 1.7 is refused, not cast to 1).  ``simulate`` checks them before the run by typing
``decide`` for the arguments the loop passes it (:func:`returns_problem`; with
``ISASIM_NO_JIT`` it checks each decision's values as the run goes, :func:`checked_decide`).

Units SI, torques at the crankshaft, positive driving.  The SOC window in ``x``'s power
limits is the battery's (vehicle file); a strategy may keep a narrower one of its own.
"""
import dataclasses
import functools
import inspect
import math
import typing
from typing import Callable, NamedTuple, Protocol, runtime_checkable

import numpy as np

from .._jit import NO_JIT, jit
from ..errors import InputError
from ..schema import whole_number

MODES = {0: "off", 1: "motor 50 %", 2: "motor 100 %", -1: "generator 50 %", -2: "generator 100 %",
         3: "regeneration", 4: "engine off", 5: "sustain charge", 6: "cranking",
         7: "alternator", 8: "motor", -8: "generator", 9: "thermostat charge"}


class Components(NamedTuple):
    """The component parameters ``decide`` gets (see their modules in isasim.components)."""

    engine: object      # isasim.components.engine.EngineParams
    isa: object         # isasim.components.isa.IsaParams
    battery: object     # isasim.components.battery.BatteryParams


class DecisionInputs(NamedTuple):
    """What a strategy sees at a decision instant: SI units; torques at the crankshaft, positive
    driving; every value at the start of the step the decision is made in."""

    time_s: float                  # time since the schedule's start
    decision_index: int            # 0, 1, 2, ... (a time-indexed policy's row: time_s / decision_period_s)
    speed_m_s: float               # vehicle speed
    schedule_speed_m_s: float      # schedule speed now
    lookahead_speed_m_s: float     # schedule speed lookahead_s ahead (what the driver sees coming)
    lookahead_s: float
    grade_rad: float               # road grade now (uphill positive)
    gear: int                      # 1-based
    converter_locked: bool         # lock-up clutch locked: a generator torque then reaches the wheels
    accelerator: float             # driver's accelerator fraction [0, 1]
    braking: bool                  # the driver presses the brake
    brake_torque_request_Nm: float  # the driver's total brake demand (regenerative + friction) at the crank (>= 0)
    standstill: bool               # stopped, schedule at rest, brake held
    wants_to_move: bool            # the schedule ahead is moving
    engine_state: int              # 0 off, 1 cranking, 2 running (isasim.components.engine)
    engine_running: bool           # the loop applies the ISA command only while the engine runs
    engine_speed_rad_s: float
    driver_torque_Nm: float        # brake torque the engine gives at the driver's accelerator
    full_load_torque_Nm: float     # most brake torque the engine can give now (full load, boost limit)
    isa_speed_rad_s: float         # the ISA's own shaft speed (comp.isa.ratio x engine speed)
    isa_torque_Nm: float           # the ISA's present torque on the crank (after its lag)
    motor_torque_max_Nm: float     # largest motor torque: machine curve and battery discharge limit (eq. 4)
    generator_torque_max_Nm: float  # largest generator torque magnitude: curve and charge limit (eq. 5)
    soc: float                     # battery state of charge [-]
    open_circuit_voltage_V: float  # pack open-circuit voltage
    terminal_voltage_V: float      # pack terminal voltage (open-circuit less the RC branches' voltages)
    discharge_power_max_W: float   # battery terminal power limits inside the battery's SOC window
    charge_power_max_W: float
    electrical_load_W: float       # electrical accessories carried by the battery


@runtime_checkable
class Strategy(Protocol):
    """What ``simulate(..., strategy=...)`` needs of a power-management strategy."""

    name: str                       # short name for summaries
    decision_period_s: float        # how often ``decide`` is called [s] (whole time steps, else rounded, warned)
    decide: Callable                # compiled (isasim._jit.jit) decide(sp, comp, x, state)

    def params(self, vehicle) -> NamedTuple:
        """The settings ``decide`` gets as ``sp``: a NamedTuple of numbers.  Raise
        :class:`isasim.InputError` if they do not fit ``vehicle``."""

    def initial_state(self, vehicle) -> np.ndarray:
        """The strategy's state at the start of a run: a 1-D float64 array (length >= 1)."""

    def describe(self) -> dict:
        """Plain values that describe the strategy for the summary."""


#: What a value of each option kind must be (an option's kind is its dataclass field's annotation).
OPTION_EXPECTED = {"bool": "true or false", "int": "a whole number", "float": "a number"}
_KINDS = {bool: "bool", int: "int", float: "float"}


def option_kinds(cls) -> dict[str, str]:
    """The options of a strategy class (its dataclass fields, in order) and their kinds, read from the
    fields' annotations: ``"bool"``, ``"int"`` or ``"float"`` (``float | None`` is ``"float"``: None,
    where it is the field's default, stands for the vehicle's value).  A field of another type has no
    kind (None: not checked here); a class that is not a dataclass has no options."""
    if not dataclasses.is_dataclass(cls):
        return {}
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        types = [t for t in typing.get_args(hints[f.name]) or [hints[f.name]] if t is not type(None)]
        out[f.name] = _KINDS.get(types[0]) if len(types) == 1 else None
    return out


def option_problem(kind, value) -> str | None:
    """``"expected ..."`` if ``value`` is not a value of an option of ``kind`` (:func:`option_kinds`), else
    None.  A boolean is never a number (TOML's ``true`` is not 1), a number is finite, and a whole
    number is an integer or a float with no fractional part (``41.0``, read as 41: the vehicle files'
    rule, :func:`isasim.schema.whole_number`; ``41.5`` is not)."""
    boolean = isinstance(value, (bool, np.bool_))
    if kind == "bool":
        ok = boolean
    elif kind == "int":
        ok = whole_number(value) is not None
    elif kind == "float":
        ok = isinstance(value, (int, float, np.integer, np.floating)) and not boolean and _finite(value)
    else:
        ok = True
    return None if ok else f"expected {OPTION_EXPECTED[kind]}"


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:                     # an integer beyond any float
        return False


def check_option_types(strategy) -> None:
    """InputError naming the first option of ``strategy`` (a dataclass) whose value is not of its kind
    (:func:`option_problem`); None is accepted where it is the field's default.  A whole-number option
    given as a float (``n_levels = 41.0``) is set to the int (41)."""
    defaults = {f.name: f.default for f in dataclasses.fields(strategy)}
    for name, kind in option_kinds(type(strategy)).items():
        value = getattr(strategy, name)
        if value is None and defaults[name] is None:
            continue
        problem = option_problem(kind, value)
        if problem:
            raise InputError(f"{type(strategy).__name__}: {name} = {value!r}: {problem}")
        if kind == "int":
            object.__setattr__(strategy, name, whole_number(value))     # (a frozen dataclass)


#: What ``decide`` returns, item by item: its name, what it must be, the kinds that are that
#: (:func:`value_kind`) and what to write instead.
RETURNS = (("torque [N*m]", "a number", ("float", "int"), "torque: return a float, e.g. 0.0"),
           ("engine_on", "a boolean", ("bool",), "engine_on: return True or False, not 1 or 0"),
           ("mode", "a whole number", ("int",), "mode: return an int, e.g. 1, not 1.0 or True"))

#: The hint for a decide that returns None on some path (a ``return`` forgotten at the end of a branch).
MISSING_RETURN = "a path that ends without a return gives None: a missing return?"


def value_kind(value) -> str | None:
    """``"bool"``, ``"int"`` or ``"float"``: the kind of a value ``decide`` returned (None for another)."""
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.integer)):
        return "int"
    return "float" if isinstance(value, (float, np.floating)) else None


def expected_returns() -> str:
    """What ``decide`` must return, as the messages say it (:data:`RETURNS`)."""
    return "(" + ", ".join(f"{name}: {what}" for name, what, _, _ in RETURNS) + ")"


def returns_problem(kinds, shown, hints=()) -> str | None:
    """What is wrong with what ``decide`` returns, None if it keeps the contract (:data:`RETURNS`).
    ``kinds``: the kind of each item it returns (:func:`value_kind`), None if it returns no tuple;
    ``shown``: its types as the message names them, e.g. ``"(float64, int64, float64)"``; ``hints``:
    more to say (:data:`MISSING_RETURN`)."""
    three = kinds is not None and len(kinds) == len(RETURNS)
    wrong = [hint for kind, (_, _, ok, hint) in zip(kinds, RETURNS) if kind not in ok] if three else []
    wrong += list(hints)
    if three and not wrong:
        return None
    return f"decide must return {expected_returns()}; it returns {shown}" + (f" ({'; '.join(wrong)})" if wrong else "")


class ReturnError(InputError):
    """A decision whose values break the contract, found as the run goes (plain Python); the run
    names the strategy."""


def checked_decide(decide):
    """``decide`` (plain Python, ``ISASIM_NO_JIT``) with each decision's values checked against the
    contract (:func:`returns_problem`): without numba nothing types them before the run."""
    @functools.wraps(decide)
    def checked(sp, comp, x, state):
        out = decide(sp, comp, x, state)
        items = out if isinstance(out, tuple) else None
        shown = type(out).__name__ if items is None else f"({', '.join(type(v).__name__ for v in items)})"
        problem = returns_problem(None if items is None else [value_kind(v) for v in items], shown,
                                  [MISSING_RETURN] if out is None else [])
        if problem:
            raise ReturnError(problem)
        return out
    return checked


def _signature(fn) -> str:
    """``fn``'s parameters as Python writes them, ``(sp, comp, x)`` (``(...)`` where there are none to read)."""
    try:
        return str(inspect.signature(fn))
    except (TypeError, ValueError):
        return "(...)"


class NoParams(NamedTuple):
    unused: float


@jit
def decide_none(sp, comp, x, state):
    """Conventional truck: no ISA, the engine always runs."""
    return 0.0, True, 0


class NoStrategy:
    """The conventional powertrain's (non-)strategy: the ISA does nothing, the engine runs."""

    name = "none"
    decision_period_s = 0.1
    decide = staticmethod(decide_none)

    def params(self, vehicle=None):
        return NoParams(0.0)

    def initial_state(self, vehicle=None):
        return np.zeros(1)

    def describe(self):
        return {"strategy": self.name}


def bind(strategy, vehicle, dt_s):
    """Check ``strategy`` against the contract and ``vehicle``; return ``(params, state)`` for the loop.

    Each broken promise is an :class:`InputError` that says what was expected.
    """
    if not isinstance(strategy, Strategy):
        missing = [m for m in ("name", "decision_period_s", "decide", "params", "initial_state", "describe")
                   if not hasattr(strategy, m)]
        raise InputError(f"strategy {strategy!r} lacks {', '.join(missing)} (see isasim.strategies.base.Strategy)")
    name = strategy.name
    if not NO_JIT and not hasattr(strategy.decide, "py_func"):
        raise InputError(f"strategy '{name}': decide must be compiled with isasim._jit.jit (numba), "
                         f"got {strategy.decide!r}")
    decide = getattr(strategy.decide, "py_func", strategy.decide)
    try:
        inspect.signature(decide).bind(None, None, None, None)
    except (TypeError, ValueError):
        raise InputError(f"strategy '{name}': decide must take four arguments, decide(sp, comp, x, state); "
                         f"got {getattr(decide, '__name__', repr(decide))}{_signature(decide)}") from None
    period = strategy.decision_period_s
    if not (isinstance(period, (int, float)) and dt_s <= period <= 3600.0):
        raise InputError(f"strategy '{name}': decision_period_s = {period!r}: expected from the time step "
                         f"({dt_s:g} s) to 3600 s")
    for method in ("params", "initial_state"):
        try:
            inspect.signature(getattr(strategy, method)).bind(vehicle)
        except TypeError:
            raise InputError(f"strategy '{name}': {method} must take the vehicle as its one argument, "
                             f"{method}(vehicle)") from None
    params = strategy.params(vehicle)
    if not (isinstance(params, tuple) and hasattr(params, "_fields")
            and all(isinstance(v, (bool, int, float, np.integer, np.floating)) for v in params)):
        raise InputError(f"strategy '{name}': params(vehicle) must return a NamedTuple of numbers, got {params!r}")
    state = np.array(strategy.initial_state(vehicle), dtype=np.float64)
    if state.ndim != 1 or state.size < 1 or not np.isfinite(state).all():
        raise InputError(f"strategy '{name}': initial_state(vehicle) must be a 1-D array of finite numbers, "
                         f"length >= 1; got shape {state.shape}")
    return params, state
