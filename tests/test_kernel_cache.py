"""The compiled loop is cached per (strategy decide, pedal source) and by their source: a redefined
strategy gets a new kernel in the same process (bug: a notebook redefinition reused the old one)."""
import types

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
    monkeypatch.setattr(_jit, "_SOURCES", [])           # (the real sources again, before a kernel is made)
    monkeypatch.setattr(kernel.Path, "read_bytes", real)
    monkeypatch.setattr(kernel, "_PACKAGE", [before])
    assert _jit.sources_digest() != "" and kernel._package_digest() == before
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
    assert fresh is not user and fresh.py_func.__code__ is user.py_func.__code__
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
    namespace["LEVEL"] = -10.0                 # a constant the helper reads, its cell not run again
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


def test_the_digest_reads_only_the_names_the_decide_loads_as_globals():
    """``x.soc`` names an attribute, not a global: a notebook variable ``soc`` had been digested with
    the decide, so each change of it compiled a new kernel (4 s)."""
    namespace = {"jit": jit, "soc": 0.5}
    exec("@jit(cache=False)\ndef decide_a(sp, comp, x, state):\n    return -x.soc, True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_a"])
    namespace["soc"] = 0.7
    assert kernel._source_digest(namespace["decide_a"]) == before


def test_what_a_decide_reads_through_a_tuple_or_a_module_of_the_users_is_digested(tmp_path):
    """A constant in the user's module of settings (``cfg.LEVEL``), a large array in a tuple (whose
    repr numpy shortens with "..."), and a tuple of compiled functions (whose repr holds addresses,
    which differ from process to process) are digested by what they are: by what this process has
    loaded, not by the file (a file edited after the import had named a kernel after the new file
    compiled with the old value, which numba then cached under that name for every later process)."""
    import sys
    (tmp_path / "cfg_mod.py").write_text("LEVEL = -20.0\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import cfg_mod
        table = np.zeros(2000)
        namespace = {"jit": jit, "cfg_mod": cfg_mod, "TABLE": (table, 1.0)}
        exec("@jit(cache=False)\ndef h():\n    return 1.0\n", namespace)
        namespace["PAIR"] = (namespace["h"], namespace["h"])
        exec("@jit(cache=False)\ndef decide_t(sp, comp, x, state):\n"
             "    return cfg_mod.LEVEL + TABLE[0][1500] + PAIR[0](), True, -2\n", namespace)
        decide = namespace["decide_t"]
        before = kernel._source_digest(decide)
        text = kernel._globals_read(decide.py_func, set())
        assert "0x" not in text and "..." not in text
        table[1500] = 5.0                                        # (a new array, as a new run of its cell)
        namespace["TABLE"] = (table.copy(), 1.0)
        assert kernel._source_digest(decide) != before
        table[1500] = 0.0
        namespace["TABLE"] = (table.copy(), 1.0)
        assert kernel._source_digest(decide) == before
        (tmp_path / "cfg_mod.py").write_text("LEVEL = -40.0\n")
        assert kernel._source_digest(decide) == before           # what is loaded, not the file (see below)
        cfg_mod.LEVEL = -40.0                                    # as the next process, or a reload, has it
        assert kernel._source_digest(decide) != before
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("cfg_mod", None)


def test_an_odd_global_does_not_break_the_digest():
    from unittest import mock
    namespace = {"jit": jit, "thing": mock.Mock()}
    exec("@jit(cache=False)\ndef decide_m(sp, comp, x, state):\n    return thing, True, -2\n", namespace)
    assert len(kernel._source_digest(namespace["decide_m"])) == 10


USER_STRATEGY = '''
from isasim._jit import jit
from isasim.strategies.base import NoStrategy

LEVEL = -20.0


@jit
def helper():
    return LEVEL


@jit
def decide(sp, comp, x, state):
    return helper(), True, -2


class Fixed(NoStrategy):
    name = "fixed"
    decide = staticmethod(decide)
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
    torque, _how = run()
    assert torque == pytest.approx(-40.0, abs=0.5)          # (read from the cache on a later run of the suite)


def test_closures_defaults_and_enums_the_decide_reads_are_digested():
    """numba freezes a closure's cells, a function's defaults and an Enum's members into the machine
    code: a factory make(level) gave one kernel for every level (the second run read the first's)."""
    import enum
    namespace = {"jit": jit, "enum": enum}
    exec("def make(level):\n    @jit(cache=False)\n    def decide_f(sp, comp, x, state):\n"
         "        return level, True, -2\n    return decide_f\n", namespace)
    assert kernel._source_digest(namespace["make"](-20.0)) != kernel._source_digest(namespace["make"](-40.0))
    assert kernel._source_digest(namespace["make"](-20.0)) == kernel._source_digest(namespace["make"](-20.0))
    exec("@jit(cache=False)\ndef h(k=-20.0):\n    return k\n", namespace)
    exec("@jit(cache=False)\ndef decide_d(sp, comp, x, state):\n    return h(), True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_d"])
    namespace["h"].py_func.__defaults__ = (-40.0,)
    assert kernel._source_digest(namespace["decide_d"]) != before
    exec("class Level(enum.IntEnum):\n    CHARGE = -20\n", namespace)
    exec("@jit(cache=False)\ndef decide_e(sp, comp, x, state):\n    return float(Level.CHARGE), True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_e"])
    exec("class Level(enum.IntEnum):\n    CHARGE = -40\n", namespace)
    assert kernel._source_digest(namespace["decide_e"]) != before


SETTINGS_STRATEGY = '''
from isasim._jit import jit
from isasim.strategies.base import NoStrategy
import helpers_x


@jit
def decide(sp, comp, x, state):
    return helpers_x.helper(), True, -2


class Fixed(NoStrategy):
    name = "fixed"
    decide = staticmethod(decide)
'''

HELPERS = '''
from isasim._jit import jit
import cfg_x


@jit
def helper():
    return cfg_x.LEVEL
'''

SETTINGS_RUN = '''
import sys
import numpy as np, isasim, strategy_x
t = np.arange(0.0, 61.0)
cyc = isasim.Cycle(name="ramp", time_s=t, speed_m_s=np.clip((t - 5.0) / 10.0, 0.0, 1.0) * 8.0, grade_rad=np.zeros_like(t))
if len(sys.argv) > 1:                  # the settings file edited after the import, before the run
    open(sys.argv[1], "w").write("LEVEL = -40.0\\n")
r = isasim.simulate("hmmwv-isa", cyc, strategy_x.Fixed(), initial_soc=0.6)
print(float(np.median(r.series["isa_torque_Nm"][300:])), r.meta["kernel"])
'''


def test_a_settings_file_read_by_a_cached_helper_is_followed_and_never_poisons_the_cache(tmp_path):
    """decide -> helpers_x.helper (cached beside its file) -> cfg_x.LEVEL.  (1) A process that edits
    cfg_x.py after importing it runs what it loaded (-20); the file was digested before, so its
    kernel was named after the edit and cached with the old value for every later process.  (2) The
    next process follows the edit (-40): the kernel is compiled anew (or read, on a later run of the
    suite, as that kernel), and the helper with it (numba's cache of the helper checks only
    helpers_x.py, and had given -20 in a kernel compiled anew)."""
    import os
    import subprocess
    import sys
    from isasim._jit import NO_JIT
    if NO_JIT:
        pytest.skip("plain Python: nothing is cached")
    for name, text in (("strategy_x", SETTINGS_STRATEGY), ("helpers_x", HELPERS), ("cfg_x", "LEVEL = -20.0\n")):
        (tmp_path / f"{name}.py").write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}

    def run(*args):
        out = subprocess.run([sys.executable, "-c", SETTINGS_RUN, *args], capture_output=True, text=True, check=True,
                             env=env)
        torque, how = out.stdout.split()
        return float(torque), how

    assert run()[0] == pytest.approx(-20.0, abs=0.5)
    (tmp_path / "cfg_x.py").write_text("LEVEL = -20.0\n")
    assert run(str(tmp_path / "cfg_x.py"))[0] == pytest.approx(-20.0, abs=0.5)      # what it had loaded
    torque, _how = run()
    assert torque == pytest.approx(-40.0, abs=0.5)          # (read from the cache on a later run of the suite)


def test_a_plain_numba_helper_keeps_its_signature_and_types():
    """A helper compiled with numba's own njit and an explicit signature: a copy made afresh had lost
    the signature (numba keeps it beside the options), so pick(x.soc * 4.0) was typed with a float
    index and the decide no longer compiled (it did at cdef751).  Plain numba dispatchers are used
    as they are."""
    import numba
    namespace = {"jit": jit, "np": np, "LEVELS": np.array([-10.0, -20.0, -30.0, -40.0, -50.0])}
    namespace["pick"] = numba.njit("float64(int64)")(
        eval(compile("lambda i: LEVELS[i]", "<pick>", "eval"), namespace))
    exec("@jit(cache=False)\ndef decide_p(sp, comp, x, state):\n    return pick(x.soc * 4.0), True, -2\n", namespace)
    r = isasim.simulate("hmmwv-isa", _cycle(), Fixed(namespace["decide_p"]), initial_soc=0.6)
    assert np.median(r.series["isa_torque_Nm"][300:]) == pytest.approx(-30.0, abs=0.5)      # int(0.6 * 4) = 2


def test_helpers_reached_through_module_chains_closures_and_defaults_are_compiled_afresh():
    """pkg.sub.f() and a helper in the decide's closure or defaults were digested but read from
    numba's cache, so a kernel compiled anew around a stale helper was cached under the new name.
    Each is now a fresh copy; the copy's globals hold only what it reads (a copy of the whole
    namespace had kept every object of a notebook alive with the kernel)."""
    import gc
    import weakref
    from isasim._jit import NO_JIT
    if NO_JIT:
        pytest.skip("plain Python")
    pkg, sub = types.ModuleType("pkg_t"), types.ModuleType("pkg_t.sub")
    pkg.sub = sub
    helper_ns = {"jit": jit}
    exec("@jit(cache=False)\ndef f():\n    return -20.0\n", helper_ns)
    sub.f = helper_ns["f"]

    class Big:
        pass

    big = Big()
    namespace = {"jit": jit, "pkg_t": pkg, "big": big}
    exec("def make(g):\n    @jit(cache=False)\n    def decide_c(sp, comp, x, state, h=g):\n"
         "        return pkg_t.sub.f() + g() + h(), True, -2\n    return decide_c\n", namespace)
    decide = namespace["make"](helper_ns["f"])
    fresh = kernel._compiled_here(decide)
    py = fresh.py_func
    assert py.__globals__["pkg_t"] is not pkg and py.__globals__["pkg_t"].sub is not sub
    assert py.__globals__["pkg_t"].sub.f is not sub.f and pkg.sub.f is sub.f                # the user's untouched
    assert py.__closure__[0].cell_contents is not helper_ns["f"] and py.__defaults__[0] is not helper_ns["f"]
    assert py.__closure__[0].cell_contents.py_func is helper_ns["f"].py_func
    assert "big" not in py.__globals__
    gone = weakref.ref(big)
    del namespace["big"], big
    gc.collect()
    assert gone() is None


def test_ufuncs_and_long_functions_are_digested_by_what_they_read():
    """OP = np.sin changed to np.cos was digested by its type alone (the old kernel was read); a
    function reading more than 256 names put EXTENDED_ARG between ``cfg`` and ``.LEVEL``, and
    cfg.LEVEL was not followed."""
    namespace = {"jit": jit, "OP": np.sin}
    exec("@jit(cache=False)\ndef decide_u(sp, comp, x, state):\n    return OP(1.0), True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_u"])
    namespace["OP"] = np.cos
    assert kernel._source_digest(namespace["decide_u"]) != before
    cfg = types.ModuleType("cfg_long")
    cfg.LEVEL = -20.0
    body = "".join(f"    v{k} = x.a{k}\n" for k in range(300))
    namespace = {"jit": jit, "cfg_long": cfg}
    exec(f"def decide_l(sp, comp, x, state):\n{body}    return cfg_long.LEVEL, True, -2\n", namespace)
    before = kernel._source_digest(namespace["decide_l"])
    cfg.LEVEL = -40.0
    assert kernel._source_digest(namespace["decide_l"]) != before
