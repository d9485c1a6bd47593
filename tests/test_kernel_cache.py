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
