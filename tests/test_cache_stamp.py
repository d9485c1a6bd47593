"""numba's disk cache of an isasim function goes stale with any compiled source of the package, not
only with its own file (isasim._jit._stamp_with_sources).

Bug: numba stamps a cached function with its own file's hash, and a compiled function holds the code
of what it calls.  After an edit of ``interp.interp1``, ``battery.open_circuit_voltage`` read from the
cache still ran the old interpolation (12.2975 V where the edited source gives 24.595 V), and so did
every function linking it, the kernels among them."""
import os
import re
import shutil
import subprocess
import sys
import textwrap

import pytest

from isasim import _jit

pytestmark = pytest.mark.skipif(_jit.NO_JIT, reason="plain Python: nothing is cached")

VOLTAGE = textwrap.dedent("""
    import isasim
    from isasim.components import battery
    print(repr(float(battery.open_circuit_voltage(isasim.load_vehicle('hmmwv-isa').battery, 0.5))))
""")


def _voltage(root, cache, **env):
    out = subprocess.run([sys.executable, "-c", VOLTAGE], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(root), "NUMBA_CACHE_DIR": str(cache), **env})
    return float(out.stdout)


def test_an_edit_of_a_callees_file_recompiles_the_cached_caller(tmp_path):
    """A copy of the package: the open-circuit voltage is compiled and cached, then interp.py (whose
    interp1 it calls, another file) is edited to double every interpolation; the next process must
    run the edited code, as plain Python does, not read the old code from the cache."""
    root = tmp_path / "src"
    shutil.copytree(_jit.PACKAGE_ROOT, root / "isasim", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    before = _voltage(root, cache)
    assert _voltage(root, cache) == before                       # read from the cache
    interp = root / "isasim" / "interp.py"
    source = interp.read_text()
    edited = source.replace("    return fp[i] + w * (fp[i + 1] - fp[i])", "    return 2.0 * (fp[i] + w * (fp[i + 1] - fp[i]))")
    assert edited != source
    interp.write_text(edited)
    assert _voltage(root, cache, ISASIM_NO_JIT="1") == pytest.approx(2.0 * before, rel=1e-12)
    assert _voltage(root, cache) == pytest.approx(2.0 * before, rel=1e-12)


def _stamp(py_func):
    from numba.core.caching import FunctionCache
    return FunctionCache(py_func)._impl.locator.get_source_stamp()


def _user_module(tmp_path, name, source):
    (tmp_path / f"{name}.py").write_text(source)
    sys.path.insert(0, str(tmp_path))
    try:
        return __import__(name)
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop(name, None)


def test_the_stamp_carries_the_sources_digest_where_the_code_may_hold_isasims(tmp_path):
    """isasim's own functions, and a user's in a module that holds anything of isasim's (a file, or
    a zipped module, whose locator numba's file mixin does not serve: notebook cells are served
    the same way), are stamped with the sources digest; a function of a module that has nothing of
    isasim's keeps numba's own stamp (whatever its numba version makes it)."""
    import zipfile
    from numba.core.caching import FunctionCache
    from isasim.components import battery
    stamp = _stamp(battery.open_circuit_voltage.inner.py_func)
    assert isinstance(stamp, tuple) and stamp[1] == _jit.sources_digest()
    plain = _user_module(tmp_path, "plain_mod", "def f(x):\n    return x + 1.0\n")
    locator = FunctionCache(plain.f)._impl.locator
    assert "get_source_stamp" not in vars(locator)                    # numba's own method
    uses = _user_module(tmp_path, "uses_mod", "from isasim.interp import interp1\n\ndef f(x):\n    return x\n")
    assert _stamp(uses.f)[1] == _jit.sources_digest()
    with zipfile.ZipFile(tmp_path / "zipped.zip", "w") as z:
        z.writestr("zip_mod.py", "from isasim.interp import interp1\n\ndef f(x):\n    return x\n")
    sys.path.insert(0, str(tmp_path / "zipped.zip"))
    try:
        import zip_mod
        locator = FunctionCache(zip_mod.f)._impl.locator
        assert type(locator).__name__.lstrip("_") == "ZipCacheLocator"
        assert locator.get_source_stamp()[1] == _jit.sources_digest()
    finally:
        sys.path.remove(str(tmp_path / "zipped.zip"))
        sys.modules.pop("zip_mod", None)


HELPER = textwrap.dedent("""
    import numpy as np
    from isasim._jit import jit
    from isasim.interp import interp1

    AXIS = np.array([0.0, 1.0])
    VALUES = np.array([0.0, 10.0])


    @jit
    def helper(x):
        return interp1(x, AXIS, VALUES)
""")


def test_a_users_cached_helper_that_calls_isasim_follows_an_edit_of_isasim(tmp_path):
    """A user's compiled helper calling interp1, cached beside the user's file: after an edit of
    interp.py (or an upgrade of isasim) it kept the old interp1 (5.0 where the edited source gives
    10.0), and so did any kernel linking it."""
    root = tmp_path / "src"
    shutil.copytree(_jit.PACKAGE_ROOT, root / "isasim", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "myhelper.py").write_text(HELPER)
    path = os.pathsep.join([str(root), str(tmp_path / "user")])

    def value(**env):
        out = subprocess.run([sys.executable, "-c", "import myhelper; print(repr(float(myhelper.helper(0.5))))"],
                             capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONPATH": path, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), **env})
        return float(out.stdout)

    assert value() == 5.0 and value() == 5.0
    interp = root / "isasim" / "interp.py"
    interp.write_text(interp.read_text().replace("    return fp[i] + w * (fp[i + 1] - fp[i])",
                                                 "    return 2.0 * (fp[i] + w * (fp[i + 1] - fp[i]))"))
    assert value(ISASIM_NO_JIT="1") == 10.0
    assert value() == 10.0


def test_every_file_with_a_compiled_function_is_a_compiled_source():
    root = _jit.PACKAGE_ROOT
    covered = {p for pattern in _jit.COMPILED_SOURCES for p in root.glob(pattern)}
    compiled = {p for p in root.rglob("*.py") if re.search(r"^\s*@jit\b|\bjit\(", p.read_text(), re.M)}
    assert compiled, "no compiled function found: the pattern is wrong"
    assert compiled <= covered, sorted(str(p.relative_to(root)) for p in compiled - covered)
