"""isasim._jit: numba's first optimisation of each function, skipped for the kernels (issue 12).

numba runs LLVM's function passes on each function's IR as it is added to a library, then the
whole module pipeline (which runs them again) when the library is finished.  An entry compiled
with ``function_passes=False`` (the forward and quasi-static loops) skips the first; the results
are the same numbers; ``ISASIM_FUNCTION_PASSES=1`` keeps numba's way."""
import os
import subprocess
import sys

import pytest

from isasim._jit import NO_JIT

pytestmark = pytest.mark.skipif(NO_JIT, reason="numba's passes only")

#: Compiles one entry each way, uncached, and prints the names of the LLVM pass records numba kept.
CHILD = """
import math
from isasim._jit import jit

def f(x, n):
    s = 0.0
    for i in range(n):
        s += math.sin(x * i) / (1.0 + i) - math.sqrt(abs(x - i)) * 1e-3
    return s

for passes in (True, False):
    g = jit(f, entry=True, function_passes=passes, cache=False)
    value = g(0.37, 1000)
    cres = g.overloads[g.signatures[0]]
    names = [rec.name for rec in cres.metadata['llvm_pass_timings']]
    print(passes, repr(value), any(name.startswith('Function passes') for name in names),
          any(name.startswith('Module passes (full') for name in names))
"""


def _child(**env):
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True,
                         env=dict(os.environ, NUMBA_LLVM_PASS_TIMINGS="1", **env))
    return [line.split() for line in out.stdout.splitlines()]


def test_an_entry_without_function_passes_skips_them_and_gives_the_same_number():
    (on, v_on, fp_on, full_on), (off, v_off, fp_off, full_off) = _child()
    assert (on, off) == ("True", "False")
    assert fp_on == "True" and fp_off == "False"            # numba's function passes: run, skipped
    assert full_on == full_off == "True"                    # the module pipeline: run by both
    assert v_on == v_off                                     # bit for bit (repr of the float)


def test_switched_off_by_the_environment():
    (_, v_on, fp_on, _), (_, v_off, fp_off, _) = _child(ISASIM_FUNCTION_PASSES="1")
    assert fp_on == fp_off == "True" and v_on == v_off


def test_the_loops_are_compiled_without_them():
    from isasim import _jit
    from isasim.simulation.kernel import kernel_for
    from isasim.simulation.qs_kernel import qs_kernel
    from isasim.strategies.default import decide_default
    from isasim.components.driver import driver_pedals
    forward, quasi_static = kernel_for(decide_default, driver_pedals), qs_kernel()
    assert {forward.py_func.__qualname__, quasi_static.py_func.__qualname__} <= _jit.NO_FUNCTION_PASSES
