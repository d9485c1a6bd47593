"""isasim._jit: a kernel read from numba's cache without numba's whole start-up (issue 12).

numba's cache read first refreshes its target context: every typing and lowering registry, among them
numba.np.arraymath, which imports scipy.linalg.  isasim._jit.load reads a kernel with only what its
machine code calls (the reference-counting runtime's, the hash secret's and any numba extension's
symbols); numba's compiler refreshes the context itself before anything is compiled.  ``ISASIM_EAGER_REGISTRIES=1`` keeps
numba's way."""
import os
import subprocess
import sys

import pytest

from isasim._jit import NO_JIT

pytestmark = pytest.mark.skipif(NO_JIT, reason="numba's cache only")

#: Runs the hybrid (its kernel read from the cache, or compiled the first time), then compiles a
#: function of its own that needs numba's array registries.
RUN = """
import sys
import numpy as np
import isasim
r = isasim.simulate(isasim.load_vehicle('hmmwv-isa'), isasim.load_cycle('udds'))
registries = 'numba.np.arraymath' in sys.modules
import numba
sorted_sum = numba.njit(lambda a: np.sort(a)[::-1].cumsum()[-1])(np.arange(5.0))
print(r.meta['kernel'], registries, repr(r.summary()['fuel_kg']), sorted_sum)
"""

#: Records every symbol numba registers with LLVM: what isasim's lazy read registers, then what
#: numba's full refresh of the target context adds to it.
SYMBOLS = """
import llvmlite.binding as ll
added = []
add_symbol, load_library = ll.add_symbol, ll.load_library_permanently
def recorded_symbol(name, address):
    added.append(name)
    return add_symbol(name, address)
def recorded_library(name):
    added.append('library ' + name)
    return load_library(name)
ll.add_symbol, ll.load_library_permanently = recorded_symbol, recorded_library
from isasim import _jit
from numba.core.registry import cpu_target
context = cpu_target.target_context
_jit._symbols_for_machine_code(context)
lazy = set(added)
context.refresh()
print(len(lazy), any(name.startswith('NRT_') for name in lazy), 'isasim_test_extension_cos' in lazy,
      sorted(set(added) - lazy))
"""


def _child(code, **env):
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, **env))
    return out.stdout.split()


def test_a_cached_kernel_is_read_without_the_registries_and_gives_the_same_numbers():
    _child(RUN)                                            # (the kernel cached, if it was not)
    how, registries, fuel, sorted_sum = _child(RUN)
    eager_how, eager_registries, eager_fuel, _ = _child(RUN, ISASIM_EAGER_REGISTRIES="1")
    assert how == eager_how == "cache"
    assert registries == "False" and eager_registries == "True"
    assert fuel == eager_fuel                              # bit for bit (repr of the float)
    assert sorted_sum == "10.0"                            # compiling afterwards: the registries then


QUASI_STATIC = """
import sys
import isasim
r = isasim.simulate('hmmwv-isa', 'udds', model='quasi-static')
print(r.meta['kernel'], 'numba.np.arraymath' in sys.modules, repr(r.meta['idle_fuel_rate_neutral_g_s']))
"""


def test_a_quasi_static_run_read_from_the_cache_needs_no_registries_either():
    """The quasi-static run read its kernel the short way, then called a compiled copy of the idle
    fuel rate from Python, which made numba load its whole start-up (0.1-0.3 s, the review of the
    ninth part).  That rate is now computed as the forward run's is (as Python)."""
    _child(QUASI_STATIC)
    how, registries, idle = _child(QUASI_STATIC)
    assert how == "cache" and registries == "False"
    assert idle == _child(QUASI_STATIC, ISASIM_EAGER_REGISTRIES="1")[2]      # bit for bit


#: A numba extension (as rocket-fft or numba-scipy are): its ``numba_extensions`` entry point, which
#: numba runs at its full start-up, registers a symbol its functions call.
EXTENSION = """
import ctypes
import llvmlite.binding as ll

def init():
    libm = ctypes.CDLL("libm.so.6")
    ll.add_symbol("isasim_test_extension_cos", ctypes.cast(libm.cos, ctypes.c_void_p).value)
"""


def test_numbas_full_start_up_registers_no_symbol_the_lazy_read_does_not(tmp_path):
    """Machine code that calls a symbol LLVM does not know ends the process (SIGSEGV): a numba whose
    refresh registers a symbol beyond the runtime's, the hash secret's and the extensions' fails here
    first; so does a lazy read that leaves an installed extension's symbol out."""
    (tmp_path / "isasim_test_extension.py").write_text(EXTENSION)
    info = tmp_path / "isasim_test_extension-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: isasim-test-extension\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[numba_extensions]\ninit = isasim_test_extension:init\n")
    path = os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH")) if p)
    count, runtime, extension, *missing = _child(SYMBOLS, PYTHONPATH=path)
    assert int(count) > 10 and runtime == "True"           # (the recording works)
    assert extension == "True"                             # (the extension is installed, and started)
    assert " ".join(missing) == "[]"
