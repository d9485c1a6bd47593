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


def test_an_isasim_functions_stamp_carries_the_sources_digest_and_a_users_does_not(tmp_path):
    from numba.core.caching import FunctionCache
    from isasim.components import battery
    stamp = FunctionCache(battery.open_circuit_voltage.inner.py_func)._impl.locator.get_source_stamp()
    assert isinstance(stamp, tuple) and stamp[1] == _jit.sources_digest()
    mine = tmp_path / "mine.py"
    mine.write_text("def f(x):\n    return x + 1.0\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import mine
        user = FunctionCache(mine.f)._impl.locator.get_source_stamp()
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("mine", None)
    assert isinstance(user, bytes)                               # numba's own: the file's hash


def test_every_file_with_a_compiled_function_is_a_compiled_source():
    root = _jit.PACKAGE_ROOT
    covered = {p for pattern in _jit.COMPILED_SOURCES for p in root.glob(pattern)}
    compiled = {p for p in root.rglob("*.py") if re.search(r"^\s*@jit\b|\bjit\(", p.read_text(), re.M)}
    assert compiled, "no compiled function found: the pattern is wrong"
    assert compiled <= covered, sorted(str(p.relative_to(root)) for p in compiled - covered)
