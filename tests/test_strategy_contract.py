"""A strategy that breaks the contract is an InputError that says what was expected."""
import numpy as np
import pytest

import isasim
from isasim._jit import NO_JIT, jit
from conftest import MinimalStrategy
from isasim.strategies.base import NoParams


@jit
def decide_two_values(sp, comp, x, state):
    return 0.0, True


@jit
def decide_ok(sp, comp, x, state):
    return 0.0, True, 0


def decide_plain(sp, comp, x, state):
    return 0.0, True, 0


class Minimal(MinimalStrategy):
    decide = staticmethod(decide_ok)


def broken(**changes):
    cls = type("Broken", (Minimal,), {k: (staticmethod(v) if k == "decide" else v) for k, v in changes.items()})
    return cls()


CYCLE = isasim.Cycle(name="ramp", time_s=np.arange(0.0, 31.0), speed_m_s=np.clip(np.arange(0.0, 31.0) - 5, 0, 5.0),
                     grade_rad=np.zeros(31))


def test_the_minimal_strategy_runs():
    assert isasim.simulate("hmmwv-isa", CYCLE, Minimal()).summary()["strategy"] == "minimal"


@pytest.mark.parametrize("changes, says", [
    ({"decision_period_s": -1.0}, r"decision_period_s = -1.0: expected from the time step"),
    ({"decision_period_s": float("nan")}, "decision_period_s = nan"),
    ({"params": lambda self: NoParams(0.0)}, r"params must take the vehicle as its one argument"),
    ({"params": lambda self, v: {"a": 1.0}}, "params\\(vehicle\\) must return a NamedTuple of numbers"),
    ({"initial_state": lambda self, v: np.zeros((2, 2))}, "initial_state\\(vehicle\\) must be a 1-D array"),
    ({"initial_state": lambda self, v: np.array([np.nan])}, "initial_state\\(vehicle\\) must be a 1-D array"),
])
def test_a_broken_promise_is_named(changes, says):
    with pytest.raises(isasim.InputError, match=says):
        isasim.simulate("hmmwv-isa", CYCLE, broken(**changes))


@jit
def decide_mode_float(sp, comp, x, state):
    return 0.0, True, 1.7


@jit
def decide_engine_on_int(sp, comp, x, state):
    return 0.0, 1, 0


@jit
def decide_four_values(sp, comp, x, state):
    return 0.0, True, 0, 0


@jit
def decide_torque_only(sp, comp, x, state):
    return 0.0


@jit
def decide_missing_return(sp, comp, x, state):
    if x.braking:
        return 0.0, True, 3
    t = 0.0  # noqa: F841 - (the return forgotten)


F, I = r"float(64)?", r"int(64)?"          # numba's names (compiled), Python's (ISASIM_NO_JIT)


@pytest.mark.parametrize("decide, returns", [
    (decide_mode_float, rf"\({F}, bool, {F}\) \(mode: return an int, e.g. 1, not 1.0 or True\)$"),
    (decide_engine_on_int, rf"\({F}, {I}, {I}\) \(engine_on: return True or False, not 1 or 0\)$"),
    (decide_two_values, rf"\({F}, bool\)$"),
    (decide_four_values, rf"\({F}, bool, {I}, {I}\)$"),
    (decide_torque_only, rf"{F}$"),
    (decide_missing_return, r"(\(float64, bool, int64\) or None|NoneType) \(a path that ends without a return "
                            r"gives None: a missing return\?\)$"),
])
def test_a_decide_of_the_wrong_return_types_is_named(decide, returns):
    """A review: a mode of 1.7 ran as 1 and an engine_on of 1 ran, cast in silence; a tuple of the
    wrong length was numba's "wrong tuple length for $3378call.142".  Each is one InputError naming
    the strategy, the contract and what decide returns, before the run (compiled) or at its first
    decision (plain Python)."""
    with pytest.raises(isasim.InputError, match=r"^strategy 'minimal': decide must return \(torque \[N\*m\]: a "
                       rf"number, engine_on: a boolean, mode: a whole number\); it returns {returns}"):
        isasim.simulate("hmmwv-isa", CYCLE, broken(decide=decide))


@jit
def decide_three_arguments(sp, comp, x):
    return 0.0, True, 0


def test_a_decide_of_another_number_of_arguments_is_named():
    """A review: a decide without ``state`` was numba's "Signature mismatch: 4 argument types given"
    (a TypeError, no strategy named) once the return types were checked before the run."""
    with pytest.raises(isasim.InputError, match=r"^strategy 'minimal': decide must take four arguments, "
                       r"decide\(sp, comp, x, state\); got decide_three_arguments\(sp, comp, x\)$"):
        isasim.simulate("hmmwv-isa", CYCLE, broken(decide=decide_three_arguments))


@jit
def decide_reads_no_field(sp, comp, x, state):
    return x.throttle, True, 0


@pytest.mark.skipif(NO_JIT, reason="numba's typing error")
def test_a_decide_that_does_not_compile_is_named_with_the_contract():
    """A decide reading a field DecisionInputs has not: numba's first line, then the contract as the
    return-type check says it (it said "(float, bool, int)")."""
    with pytest.raises(isasim.InputError, match=r"^strategy 'minimal': its decide does not compile with the loop: .*"
                       r"throttle.*\(decide\(sp, comp, x, state\) must return \(torque \[N\*m\]: a number, "
                       r"engine_on: a boolean, mode: a whole number\) and read only DecisionInputs fields"):
        isasim.simulate("hmmwv-isa", CYCLE, broken(decide=decide_reads_no_field))


@jit
def decide_other_numbers(sp, comp, x, state):
    return 0, np.bool_(x.soc > 0.5), np.int32(2)


@pytest.mark.skipif(NO_JIT, reason="numba's types")
def test_an_int_torque_a_numpy_boolean_and_an_int32_mode_keep_the_contract():
    from isasim.components.driver import driver_pedals
    from isasim.simulation import kernel
    from isasim.simulation.plant import plant_of
    plant = plant_of(isasim.load_vehicle("hmmwv-isa"))

    def problem(decide):          # typed for the loop's arguments; the loop itself is not compiled
        return kernel.decide_problem(kernel.kernel_for(decide, driver_pedals), plant, NoParams(0.0), np.zeros(1))
    assert problem(decide_other_numbers) is None
    assert "it returns (float64, bool, float64)" in problem(decide_mode_float)


def test_a_plain_decide_is_checked_at_every_decision():
    from isasim.strategies.base import ReturnError, checked_decide
    assert checked_decide(decide_plain)(None, None, None, None) == (0.0, True, 0)
    with pytest.raises(ReturnError, match=r"it returns \(float, bool, float\) \(mode: return an int"):
        checked_decide(lambda sp, comp, x, state: (0.0, True, 1.0))(None, None, None, None)
    with pytest.raises(ReturnError, match=r"it returns list$"):
        checked_decide(lambda sp, comp, x, state: [0.0, True, 0])(None, None, None, None)


def test_the_packaged_strategies_are_not_checked(monkeypatch):
    """Known good: their cold compile (a tracked speed target) types no decide beforehand."""
    from isasim.simulation import kernel

    def refuse(*args):
        raise AssertionError("a packaged strategy's decide was checked")
    monkeypatch.setattr(kernel, "decide_problem", refuse)
    isasim.simulate("hmmwv-isa", CYCLE)
    isasim.simulate("hmmwv", CYCLE)


def test_an_uncompiled_decide_is_named():
    if NO_JIT:
        pytest.skip("with ISASIM_NO_JIT every decide is plain Python")
    with pytest.raises(isasim.InputError, match="decide must be compiled with isasim._jit.jit"):
        isasim.simulate("hmmwv-isa", CYCLE, broken(decide=decide_plain))


def test_an_object_that_is_no_strategy_is_named():
    with pytest.raises(isasim.InputError, match="lacks .*initial_state"):
        isasim.simulate("hmmwv-isa", CYCLE, type("Half", (), {"name": "half", "decide": decide_ok})())


@pytest.mark.skipif(NO_JIT, reason="numba's disk cache")
def test_a_strategy_typed_at_the_python_prompt_compiles(tmp_path):
    """A decide defined at the plain Python prompt, in `python -c` or through exec has no source file:
    numba cannot cache it, and isasim's @jit raised "cannot cache function 'd__cc': no locator available
    for file '<stdin>'" at decoration (a review).  It is compiled without the disk cache; the loop, keyed
    by its byte code, is cached as any (the second process reads it)."""
    import os
    import subprocess
    import sys
    code = ("import isasim\nfrom isasim._jit import jit\nfrom isasim.strategies import PaperStrategy\n"
            "@jit\ndef decide_idle(sp, comp, x, state):\n    return 0.0, True, 0\n"
            "class Idle(PaperStrategy):\n    name = 'idle'\n    decide = staticmethod(decide_idle)\n"
            "r = isasim.simulate('hmmwv-isa', 'nycc', Idle())\n"
            "print(r.summary()['engine_off_time_s'], r.meta['kernel'])\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    runs = [subprocess.run([sys.executable, "-"], input=code, env=env, capture_output=True, text=True)
            for _ in range(2)]
    for run in runs:
        assert run.returncode == 0, run.stderr[-2000:]
    assert [run.stdout.split() for run in runs] == [["0.0", "compiled"], ["0.0", "cache"]]
