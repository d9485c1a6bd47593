"""The compiled loop is cached per (strategy decide, pedal source) and by their source: a redefined
strategy gets a new kernel in the same process (bug: a notebook redefinition reused the old one)."""
import numpy as np
import pytest

import isasim
from isasim._jit import jit
from isasim.simulation import kernel
from conftest import MinimalStrategy


class Fixed(MinimalStrategy):
    """A strategy that always asks the ISA for ``decide``'s torque."""

    name = "fixed"

    def __init__(self, decide):
        self.decide = decide


def _cycle():
    t = np.arange(0.0, 61.0)
    v = np.clip((t - 5.0) / 10.0, 0.0, 1.0) * 8.0
    return isasim.Cycle(name="ramp", time_s=t, speed_m_s=v, grade_rad=np.zeros_like(t))


def test_redefining_decide_in_the_same_process_compiles_a_new_kernel():
    # the same name and module, as a notebook cell run twice with an edit
    namespace = {"jit": jit}
    exec("@jit(cache=False)\ndef decide_x(sp, comp, x, state):\n    return -20.0, True, -2\n", namespace)
    first = isasim.simulate("hmmwv-isa", _cycle(), Fixed(namespace["decide_x"]), initial_soc=0.6)
    exec("@jit(cache=False)\ndef decide_x(sp, comp, x, state):\n    return -60.0, True, -2\n", namespace)
    second = isasim.simulate("hmmwv-isa", _cycle(), Fixed(namespace["decide_x"]), initial_soc=0.6)
    late = slice(len(first.series["time_s"]) // 2, None)
    assert np.median(first.series["isa_torque_Nm"][late]) == pytest.approx(-20.0, abs=0.5)
    assert np.median(second.series["isa_torque_Nm"][late]) == pytest.approx(-60.0, abs=0.5)
    assert second.summary()["fuel_kg"] > first.summary()["fuel_kg"]


def test_functions_without_source_that_read_different_fields_get_different_kernels():
    """exec'd (or plain-REPL) functions have no source: their code object is digested, names included."""
    namespace = {"jit": jit}
    exec("@jit(cache=False)\ndef decide_y(sp, comp, x, state):\n    return -x.generator_torque_max_Nm, True, -2\n",
         namespace)
    first = isasim.simulate("hmmwv-isa", _cycle(), Fixed(namespace["decide_y"]), initial_soc=0.6)
    exec("@jit(cache=False)\ndef decide_y(sp, comp, x, state):\n    return -0.01 * x.electrical_load_W, True, -2\n",
         namespace)
    second = isasim.simulate("hmmwv-isa", _cycle(), Fixed(namespace["decide_y"]), initial_soc=0.6)
    late = slice(len(first.series["time_s"]) // 2, None)
    load_W = isasim.load_vehicle("hmmwv-isa").accessories.electrical_W
    assert np.median(second.series["isa_torque_Nm"][late]) == pytest.approx(-0.01 * load_W, abs=0.5)
    assert np.median(first.series["isa_torque_Nm"][late]) < -50.0


def test_an_edited_component_changes_the_kernel_name(monkeypatch):
    """numba's cache sees only kernel.py: the package's compiled sources are in the digest."""
    from isasim.components.driver import driver_pedals
    from isasim.strategies.base import decide_none
    from isasim import _jit
    before = kernel._package_digest()
    monkeypatch.setattr(kernel, "_PACKAGE", [])
    monkeypatch.setattr(_jit, "_SOURCES", [])
    real = kernel.Path.read_bytes
    monkeypatch.setattr(kernel.Path, "read_bytes",
                        lambda self: real(self) + (b"# edited" if self.name == "engine.py" else b""))
    assert kernel._package_digest() != before
    monkeypatch.setattr(kernel, "_PACKAGE", [before])
    assert kernel._package_digest() == before
    assert kernel.kernel_for(decide_none, driver_pedals) is kernel.kernel_for(decide_none, driver_pedals)


def test_kernel_cache_key_is_the_source_digest():
    from isasim.components.driver import driver_pedals
    from isasim.strategies.base import decide_none
    k = kernel.kernel_for(decide_none, driver_pedals)
    assert k is kernel.kernel_for(decide_none, driver_pedals)
    name = getattr(k, "py_func", k).__name__
    digest = name.rsplit("_", 1)[-1]
    assert name.startswith("run__base_decide_none_driver_pedals_") and len(digest) == 10
    assert kernel._KERNELS[digest] is k


def test_a_users_decide_is_compiled_with_the_kernel_not_read_from_its_own_cache():
    """numba's cache of a user's decide tracks only the user's file: after isasim changes, a cached
    decide that calls isasim's functions would carry their old code into the new kernel."""
    from isasim._jit import NO_JIT
    if NO_JIT:
        pytest.skip("plain Python: nothing is cached")
    from isasim.strategies.paper import decide_paper
    from isasim.simulation.kernel import _compiled_here
    import types
    py = decide_paper.py_func                  # a copy stands for a user's cached decide in their own module
    copy = types.FunctionType(py.__code__, py.__globals__, "my_decide")
    copy.__module__ = "my_strategies"
    user = jit(copy)
    fresh = _compiled_here(user)
    assert fresh is not user and fresh.py_func is user.py_func
    assert type(fresh._cache).__name__ == "NullCache" != type(user._cache).__name__   # never from disk
    assert _compiled_here(decide_paper) is decide_paper         # isasim's own: its cache tracks its file


def _helper_strategy(namespace):
    exec("@jit(cache=False)\ndef decide_h(sp, comp, x, state):\n    return helper(), True, -2\n", namespace)
    return Fixed(namespace["decide_h"])


def test_an_edited_helper_or_constant_of_a_users_decide_gets_a_new_kernel():
    """The kernel is named after a digest of the decide: a helper it calls, or a constant numba froze
    into it, changed without the decide, reused the kernel of the old one (the same digest), as a
    notebook does when only the helper's cell is run again.  The digest now covers what the decide
    reads from its module."""
    namespace = {"jit": jit, "LEVEL": -20.0}
    exec("@jit(cache=False)\ndef helper():\n    return LEVEL\n", namespace)
    strategy = _helper_strategy(namespace)
    late = slice(300, None)
    first = isasim.simulate("hmmwv-isa", _cycle(), strategy, initial_soc=0.6)
    assert np.median(first.series["isa_torque_Nm"][late]) == pytest.approx(-20.0, abs=0.5)
    exec("@jit(cache=False)\ndef helper():\n    return 3.0 * LEVEL\n", namespace)      # the helper's cell again
    second = isasim.simulate("hmmwv-isa", _cycle(), strategy, initial_soc=0.6)
    assert np.median(second.series["isa_torque_Nm"][late]) == pytest.approx(-60.0, abs=0.5)
    namespace["LEVEL"] = -10.0                 # a constant the helper reads: the helper's cell run again
    exec("@jit(cache=False)\ndef helper():\n    return 3.0 * LEVEL\n", namespace)
    third = isasim.simulate("hmmwv-isa", _cycle(), strategy, initial_soc=0.6)
    assert np.median(third.series["isa_torque_Nm"][late]) == pytest.approx(-30.0, abs=0.5)


def test_a_constant_the_decide_reads_is_digested():
    namespace = {"jit": jit, "LEVEL": -20.0}
    exec("@jit(cache=False)\ndef decide_c(sp, comp, x, state):\n    return LEVEL, True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_c"])
    namespace["LEVEL"] = -60.0
    assert kernel._source_digest(namespace["decide_c"]) != before
    namespace["LEVEL"] = -20.0
    assert kernel._source_digest(namespace["decide_c"]) == before
    namespace["unrelated"] = 1.0                # a name the decide does not read
    assert kernel._source_digest(namespace["decide_c"]) == before


USER_STRATEGY = '''
import numpy as np
from isasim._jit import jit
from isasim.strategies.base import NoParams

LEVEL = -20.0


@jit
def helper():
    return LEVEL


@jit
def decide(sp, comp, x, state):
    return helper(), True, -2


class Fixed:
    name = "fixed"
    decision_period_s = 0.1
    decide = staticmethod(decide)

    def params(self, vehicle):
        return NoParams(0.0)

    def initial_state(self, vehicle):
        return np.zeros(1)

    def describe(self):
        return {"strategy": self.name}
'''

USER_RUN = '''
import numpy as np, isasim, mystrategy
t = np.arange(0.0, 61.0)
cyc = isasim.Cycle(name="ramp", time_s=t, speed_m_s=np.clip((t - 5.0) / 10.0, 0.0, 1.0) * 8.0, grade_rad=np.zeros_like(t))
r = isasim.simulate("hmmwv-isa", cyc, mystrategy.Fixed(), initial_soc=0.6)
print(float(np.median(r.series["isa_torque_Nm"][300:])), r.meta["kernel"])
'''


def test_an_edited_helper_in_a_users_file_is_not_read_from_the_cache(tmp_path):
    """A user's strategy file whose decide calls a helper: after an edit of the helper alone (the
    decide's source unchanged) the next process read the old kernel from numba's cache (-20 N*m
    where the edited helper asks for -40)."""
    import os
    import subprocess
    import sys
    from isasim._jit import NO_JIT
    if NO_JIT:
        pytest.skip("plain Python: nothing is cached")
    (tmp_path / "mystrategy.py").write_text(USER_STRATEGY)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}

    def run():
        out = subprocess.run([sys.executable, "-c", USER_RUN], capture_output=True, text=True, check=True, env=env)
        torque, how = out.stdout.split()
        return float(torque), how

    assert run()[0] == pytest.approx(-20.0, abs=0.5)
    (tmp_path / "mystrategy.py").write_text(USER_STRATEGY.replace("    return LEVEL", "    return 2.0 * LEVEL"))
    torque, how = run()
    assert torque == pytest.approx(-40.0, abs=0.5) and how == "compiled"
