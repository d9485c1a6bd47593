"""The default strategies' shared loop (isasim.strategies.default): one kernel for the conventional
truck and the hybrid, and the same numbers as each strategy's own loop."""
import numpy as np
import pytest

import isasim
from isasim import _jit
from isasim.components.driver import DRIVER, driver_pedals
from isasim.simulation import kernel
from isasim.simulation.plant import plant_of
from isasim.simulation.simulate import default_strategy
from isasim.simulation.warm import WarmCase, _kernel_name
from isasim.strategies import EcmsStrategy, NoStrategy, PaperStrategy
from isasim.strategies.base import bind, decide_none
from isasim.strategies.default import NONE, PAPER, decide_default, loop_decide, shared
from isasim.strategies.paper import PaperParams, decide_paper

CONV, HYBRID = isasim.load_vehicle("hmmwv"), isasim.load_vehicle("hmmwv-isa")


def test_both_default_strategies_get_the_one_loop():
    for veh in (CONV, HYBRID):
        strategy = default_strategy(veh)
        sp, _ = bind(strategy, veh, 0.02)
        decide, sp_loop = shared(strategy.decide, sp)
        assert decide is decide_default and loop_decide(strategy.decide) is decide_default
        assert sp_loop[0] == (PAPER if veh.is_hybrid else NONE)
        assert sp_loop[2 if veh.is_hybrid else 1] == sp
    assert kernel.kernel_for(decide_default, driver_pedals) is kernel.kernel_for(
        loop_decide(NoStrategy().decide), driver_pedals)


def test_other_strategies_keep_their_own_loop():
    strategy = EcmsStrategy()
    sp = object()
    assert shared(strategy.decide, sp) == (strategy.decide, sp)
    assert loop_decide(strategy.decide) is strategy.decide


def test_the_unchosen_slot_and_coerced_values_have_the_annotated_types():
    """A field given as an int (``shutoff=1``) is a float in the loop's parameters: the same types,
    so the same compiled loop, and the same value."""
    floats = PaperParams(*[float(i) for i in range(len(PaperParams._fields))])
    ints = PaperParams(*range(len(PaperParams._fields)))
    a, b = shared(decide_paper, floats)[1], shared(decide_paper, ints)[1]
    assert a == b and all(type(v) is float for v in b[2])
    assert all(type(v) is float for v in shared(decide_none, NoStrategy().params())[1][2])


def test_decide_default_passes_through():
    """Called as Python: what the chosen decide returns, for the conventional and the hybrid."""
    x = isasim.strategies.DecisionInputs(*([0.0] * len(isasim.strategies.DecisionInputs._fields)))
    assert _jit.plain(decide_default)(shared(decide_none, NoStrategy().params())[1], None, x, np.zeros(1)) \
        == (0.0, True, 0)


def test_warm_up_locks_the_shared_loop_once():
    """A sweep of both powertrains warms one kernel under one lock, not the same kernel twice."""
    assert _kernel_name(WarmCase(CONV)) == _kernel_name(WarmCase(HYBRID)) \
        == _kernel_name(WarmCase(HYBRID, PaperStrategy(shutoff=False)))
    assert _kernel_name(WarmCase(HYBRID, EcmsStrategy())) != _kernel_name(WarmCase(HYBRID))


def _own_and_shared(veh, cycle):
    """The loop's outputs with the strategy's own kernel and with the shared one."""
    strategy = default_strategy(veh)
    sp, state = bind(strategy, veh, 0.02)
    cfg = kernel.Settings(0.02, int(round(cycle.time_s[-1] / 0.02)), 5, 5, 0.0, float(veh.engine.idle_speed_rad_s),
                          1, float(veh.initial_soc) if veh.is_hybrid else 0.0)
    rest = (DRIVER, np.ascontiguousarray(cycle.time_s), np.ascontiguousarray(cycle.speed_m_s),
            np.ascontiguousarray(cycle.grade_rad), cfg)
    own = kernel.kernel_for(strategy.decide, driver_pedals)(plant_of(veh), sp, state.copy(), *rest)
    decide, sp_loop = shared(strategy.decide, sp)
    one = kernel.kernel_for(decide, driver_pedals)(plant_of(veh), sp_loop, state.copy(), *rest)
    return own, one


@pytest.mark.parametrize("veh", [HYBRID], ids=["hybrid"])
def test_the_shared_loop_gives_the_own_loops_numbers_bit_for_bit(veh):
    """The hybrid (shut-off, regeneration, load-point shifting all exercised on udds): every
    output row, total, final state and strategy state identical to the paper strategy's own loop.
    (The conventional truck's own loop is not compiled here: its decide returns constants.)"""
    own, one = _own_and_shared(veh, isasim.load_cycle("udds"))
    for a, b in zip(own, one):
        np.testing.assert_array_equal(a, b)


LOOP_CALLS = """
import isasim
from isasim.simulation import kernel, simulate
from isasim.simulation.plant import plant_of
from isasim.simulation.warm import WARM_CYCLE
from isasim.strategies.base import bind
from isasim.strategies.default import shared
from isasim.strategies.paper import decide_paper
veh = isasim.load_vehicle("{vehicle}")
strategy = isasim.strategies.PaperStrategy() if veh.is_hybrid else isasim.strategies.NoStrategy()
sp, state = bind(strategy, veh, 0.02)
from isasim.components.driver import DRIVER, driver_pedals
calls = kernel.loop_calls(plant_of(veh), driver_pedals, DRIVER, decide_paper, shared(strategy.decide, sp)[1][2], state,
                          WARM_CYCLE.time_s)
for fn, sig in calls:
    fn.inner.compile(tuple(sig))
listed = {}
for fn, sig in calls:
    listed.setdefault(fn, set()).add(str(tuple(sig)))
simulate._compiling_alongside = lambda *args: __import__("contextlib").nullcontext()    # (no helper here)
isasim.simulate(veh, WARM_CYCLE)           # compiles the loop: a call of other types would compile anew
print([(fn.__name__, sorted(map(str, fn.inner.signatures))) for fn in listed
       if set(map(str, fn.inner.signatures)) != listed[fn]])
import gc
from numba.core.registry import CPUDispatcher
print(sorted(d.py_func.__qualname__ for d in gc.get_objects() if isinstance(d, CPUDispatcher)
             and d.py_func.__module__.startswith("isasim.") and len(d.signatures) > 1))
"""


@pytest.mark.parametrize("vehicle", ["hmmwv"])
def test_loop_calls_are_what_the_loop_compiles(tmp_path, vehicle):
    """What a run on an empty cache has a second process compile (kernel.loop_calls) is what the
    loop calls, with the same types: compiled first in a process with an empty cache, none is
    compiled again by the loop.  (A call of other types would leave the helper's work unused: a
    slower cold start, the same numbers.)  The conventional truck's run, the usual first one,
    starts the helper; its shared loop compiles the hybrid's functions too, with the same types
    (its plant's ISA and battery records are placeholders of the hybrid's types).  Nor is any
    function below them compiled twice: a literal argument (``True``, a ``0`` a loop starts
    from) is a type of its own to numba, and compiled ``battery._room_W``, with what it calls,
    and ``advance`` again (about 0.5 s of an empty cache's compile)."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", LOOP_CALLS.replace("{vehicle}", vehicle)], capture_output=True,
                         text=True, env=env, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "[]"], out.stdout


def test_params_of_another_record_keep_the_strategys_own_loop():
    """A strategy that binds ``decide_paper`` with a record of its own (here PaperParams' fields in
    another order) keeps its own loop, where numba reads the fields by name: copied into a
    PaperParams by position, its values would land in the wrong fields."""
    from typing import NamedTuple
    Reordered = NamedTuple("Reordered", [(f, float) for f in reversed(PaperParams._fields)])
    sp = Reordered(*[float(i) for i in range(len(PaperParams._fields))])
    decide, sp_loop = shared(decide_paper, sp)
    assert decide is decide_paper and sp_loop is sp


def test_the_cold_start_helper_compiles_the_decide_first_then_from_the_last():
    """The helper starts with the paper strategy's decide, at the middle of the loop where the two
    processes would otherwise meet (and both compile it), then goes from the loop's last call."""
    from isasim.simulation.simulate import helper_order
    from isasim.simulation.warm import WARM_CYCLE
    strategy = PaperStrategy()
    sp, state = bind(strategy, HYBRID, 0.02)
    calls = kernel.loop_calls(plant_of(HYBRID), driver_pedals, DRIVER, decide_paper, shared(strategy.decide, sp)[1][2],
                              state, WARM_CYCLE.time_s)
    order = helper_order(calls, decide_paper)
    assert sorted(map(id, order)) == sorted(map(id, calls))          # every call once
    assert order[0][0] is decide_paper and all(c[0] is not decide_paper for c in order[1:])
    assert order[1:] == [c for c in calls[::-1] if c[0] is not decide_paper]
