"""isasim._jit's compiled functions (two faces: machine code for compiled callers, a copy for
Python) and the background warm-up (simulation/warm.py)."""
import pickle

import numpy as np
import pytest

import isasim
from isasim import _jit
from isasim._jit import NO_JIT, jit
from isasim.components.vehicle_body import aero_force
from isasim.simulation import warm

pytestmark = pytest.mark.skipif(NO_JIT, reason="compiled functions only")


@jit(cache=False)
def _square(x):
    return x * x


@jit(cache=False)
def _sum_of_squares(a):
    s = 0.0
    for x in a:
        s += _square(x)
    return s


def test_a_compiled_caller_uses_the_machine_code_without_a_python_copy():
    assert _sum_of_squares(np.array([1.0, 2.0, 3.0])) == 14.0
    assert _square._python is None                 # the callee was never compiled for Python
    assert _square.inner.signatures                # ... but for its compiled caller
    assert _square(3.0) == 9.0                     # a Python call builds and compiles the copy
    assert _square._python is not None and _square._python.signatures


def test_python_calls_and_plain_agree():
    body = isasim.load_vehicle("hmmwv").body
    expected = 0.5 * body.air_density_kg_m3 * body.drag_area_m2 * 625.0
    assert aero_force(body, 25.0) == _jit.plain(aero_force)(body, 25.0) == pytest.approx(expected, rel=1e-15)


def test_pickled_by_reference():
    assert pickle.loads(pickle.dumps(aero_force)) is aero_force


def test_load_compiles_the_python_copy_once():
    seconds, how = _jit.load(_square, (2.0,))
    assert how in ("in memory", "compiled")
    assert _jit.load(_square, (2.0,)) == (0.0, "in memory")


@jit(cache=False, entry=True)
def _first(a):
    return a[0]


def test_load_remembers_the_types_it_made_ready_and_no_others(monkeypatch):
    """A second load with arguments of the same types is answered from numba's fingerprint of them,
    without numba.typeof (0.5 ms of a run's set-up); arguments of another type (a read-only array, a
    schedule's) are typed and compiled, not taken for the first."""
    import numba
    writable = np.array([1.0, 2.0])
    read_only = writable.copy()
    read_only.flags.writeable = False
    assert _jit.load(_first, (writable,))[1] == "compiled"
    real_typeof = numba.typeof
    monkeypatch.setattr(numba, "typeof", lambda *a: pytest.fail("typeof called for a type made ready"))
    assert _jit.load(_first, (np.array([5.0, 6.0, 7.0]),)) == (0.0, "in memory")
    monkeypatch.setattr(numba, "typeof", real_typeof)
    assert _jit.load(_first, (read_only,))[1] == "compiled"
    assert len(_first.signatures) == 2 and _first(read_only) == 1.0


@jit(cache=False)
def _cube(x):
    return x * _square(x)


def test_plain_runs_the_compiled_functions_it_calls_as_python():
    assert _jit.plain(_cube)(2.0) == 8.0
    assert _cube._python is None and _cube.inner.signatures == []
    assert _jit.plain(_cube).__name__ == "_cube"


FRESH_RUN = """
import gc, isasim
from isasim import _jit
import isasim.simulation.simulate, isasim.strategies.paper
vehicle, cycle = isasim.load_vehicle("hmmwv-isa"), isasim.load_cycle("udds")
compiled = [o for o in gc.get_objects() if isinstance(o, _jit.Compiled)]
assert len(compiled) > 50 and all(o._python is None for o in compiled)
isasim.simulate(vehicle, cycle).summary()
print(sorted(o.py_func.__name__ for o in compiled if o._python is not None))
"""


def test_a_run_compiles_no_python_copies():
    """A run's set-up (initial heave, idle rate, the pack's restart check) and its summary (the
    energy balance) run as Python (``plain``): in a fresh process, no compiled function gets a
    copy compiled for Python."""
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", FRESH_RUN], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_pickled_by_value_where_no_module_has_it():
    cloudpickle = pytest.importorskip("cloudpickle")
    namespace = {}
    exec("def triple(x):\n    return 3.0 * x\n", namespace)
    fn = jit(namespace["triple"], cache=False)
    copy = cloudpickle.loads(cloudpickle.dumps(fn))
    assert isinstance(copy, _jit.Compiled) and copy is not fn and copy(2.0) == 6.0


NOTEBOOK = """
import sys, cloudpickle
from isasim._jit import jit
@jit(cache=False)
def triple(x):
    return 3.0 * x
sys.stdout.buffer.write(cloudpickle.dumps(triple))
"""
WORKER = "import sys, cloudpickle; print(cloudpickle.loads(sys.stdin.buffer.read())(2.0))"


def test_a_notebooks_function_reaches_a_worker_whose_main_lacks_it():
    """A function of ``__main__`` (a notebook, a script) is sent by value to a process whose
    ``__main__`` is another (a dask worker): by name it would not be found there."""
    pytest.importorskip("cloudpickle")
    import subprocess
    import sys
    data = subprocess.run([sys.executable, "-c", NOTEBOOK], capture_output=True, check=True).stdout
    out = subprocess.run([sys.executable, "-c", WORKER], input=data, capture_output=True, check=True)
    assert out.stdout.decode().strip() == "6.0"


def test_one_usable_core_by_affinity(monkeypatch):
    """``taskset -c 0`` or a one-core cpuset: the machine has more cores than the process may use."""
    if not hasattr(__import__("os"), "sched_getaffinity"):
        pytest.skip("no CPU affinity on this platform")
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0})
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert warm.usable_cores() == 1


OLD_STYLE = """
import numba
from isasim.components.vehicle_body import aero_force
import isasim
body = isasim.load_vehicle("hmmwv").body
@numba.njit
def caller(b, v):
    return aero_force(b, v)
caller(body, 25.0)                                     # aero_force's machine code, no CPython wrapper
old = numba.njit(cache=True, nogil=True, error_model="numpy")(aero_force.py_func)
print(old(body, 25.0))                                 # isasim before 919a66b: the function's own cache
"""


def test_a_dispatcher_with_a_python_wrapper_never_loads_the_inner_machine_code(tmp_path):
    """numba's cache index does not record the wrappers: a plain ``numba.njit(cache=True)`` of a
    component (isasim before 919a66b on the same unchanged source file: a checkout of an older
    commit) that loaded the wrapper-less machine code crashed (SIGSEGV) at its Python call."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", OLD_STYLE], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-500:]
    body = isasim.load_vehicle("hmmwv").body
    assert float(out.stdout) == pytest.approx(0.5 * body.air_density_kg_m3 * body.drag_area_m2 * 625.0, rel=1e-15)


WINDOW_STYLE = """
import numba
from isasim.components.vehicle_body import aero_force
import isasim
body = isasim.load_vehicle("hmmwv").body
inner = numba.njit(cache=True, nogil=True, error_model="numpy", no_cfunc_wrapper=True,
                   no_cpython_wrapper=True)(aero_force.py_func)
@numba.njit
def caller(b, v):
    return inner(b, v)
caller(body, 25.0)        # isasim 919a66b-4ba69ab: wrapper-less code under the function's own name
"""


def test_a_python_call_never_loads_wrapper_less_code_of_the_functions_own_name(tmp_path):
    """A cache from isasim 919a66b-4ba69ab (the inner machine code under the function's own name)
    is never read by the Python copy (``<name>__py``): reading it crashed (SIGSEGV)."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    subprocess.run([sys.executable, "-c", WINDOW_STYLE], check=True, env=env)
    call = "import isasim; from isasim.components.vehicle_body import aero_force; " \
           "print(aero_force(isasim.load_vehicle('hmmwv').body, 25.0))"
    out = subprocess.run([sys.executable, "-c", call], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr[-500:]
    body = isasim.load_vehicle("hmmwv").body
    assert float(out.stdout) == pytest.approx(0.5 * body.air_density_kg_m3 * body.drag_area_m2 * 625.0, rel=1e-15)


@pytest.mark.parametrize("text, cores", [("max 100000\n", None), ("100000 100000\n", 1.0), ("150000 100000", 1.5),
                                         ("garbled", None)])
def test_cgroup_cpu_quota(tmp_path, text, cores):
    path = tmp_path / "cpu.max"
    path.write_text(text)
    assert warm.cpu_quota(path) == cores
    assert warm.cpu_quota(tmp_path / "missing") is None


def test_a_cpu_quota_of_one_core(monkeypatch):
    monkeypatch.setattr(warm, "cpu_quota", lambda path=None: 1.0)
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert warm.usable_cores() == 1


class _Recorder:
    """Stands for a compiled function: its ``compile`` writes the signature into a file."""

    def __init__(self, path):
        self.path = path

    def compile(self, sig):
        with open(self.path, "a") as fh:
            fh.write(f"{sig}\n")


def test_compile_in_background_needs_two_cores_and_calls(tmp_path):
    with warm.compile_in_background([(_Recorder(tmp_path / "x"), (1,))], cores=1) as child:
        assert child is None
    with warm.compile_in_background([], cores=2) as child:
        assert child is None
    assert not (tmp_path / "x").exists()


def test_compile_in_background_compiles_each_call_in_a_child(tmp_path):
    rec = _Recorder(tmp_path / "x")
    with warm.compile_in_background([(rec, ("a",)), (object(), ()), (rec, ("b",))], cores=2) as child:
        child.join(60)
        assert child.exitcode == 0            # a call that fails (no compile) is left to the loop
    assert (tmp_path / "x").read_text().split() == ["('a',)", "('b',)"]


PARENT = """
import time
from isasim.simulation import warm
class Slow:
    def compile(self, sig):
        time.sleep(60)
with warm.compile_in_background([(Slow(), ())], cores=2) as child:
    print(child.pid, flush=True)
    time.sleep(60)
"""


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_background_child_ends_with_a_killed_parent():
    """A parent ended by SIGKILL (or SIGTERM) runs no clean-up: the kernel ends the child."""
    import os
    import signal
    import subprocess
    import sys
    import time
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    pid = int(parent.stdout.readline())
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10.0
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = _alive(pid)
    if alive:
        os.kill(pid, signal.SIGKILL)
    assert not alive


class _SlowCacheFile:
    """Stands for numba's cache file (``IndexDataCacheFile``): ``save`` writes the index, naming
    the data file, and then the data file; here a second passes between the two."""

    def __init__(self, path):
        self.path = path

    def _load_index(self):
        return {}

    def _data_name(self, number):
        return f"f.{number}.nbc"

    def _save_index(self, overloads):
        (self.path / "index").write_text(repr(overloads))
        __import__("time").sleep(1.0)

    def _save_data(self, name, data):
        (self.path / name).write_text(data)


class _Saving:
    """A compiled function whose compilation ends in numba's cache write (of ``_SlowCacheFile``)."""

    def __init__(self, path):
        self.file = _SlowCacheFile(path)

    def compile(self, sig):
        from numba.core.caching import IndexDataCacheFile
        IndexDataCacheFile.save(self.file, sig, "machine code")


@pytest.mark.skipif(NO_JIT, reason="numba's cache")
def test_the_block_ends_the_child_between_two_cache_writes(tmp_path):
    """The block ends (the loop compiled) while the child writes a cache entry: the child ends
    after the write, not between the index and the data file.  Ended there, the index names a
    data file not yet written, or one left by the function's previous source (numba numbers a
    new source's files from 1 again), whose stale machine code the next process would load."""
    import time
    with warm.compile_in_background([(_Saving(tmp_path), ("a",)), (_Recorder(tmp_path / "x"), ("b",))],
                                    cores=2) as child:
        deadline = time.monotonic() + 60.0
        while not (tmp_path / "index").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert (tmp_path / "index").exists()
    assert not child.is_alive()
    assert (tmp_path / "f.1.nbc").read_text() == "machine code"     # the entry whole
    assert not (tmp_path / "x").exists()                            # and nothing after it


def test_the_block_ends_a_compiling_child_at_once():
    """Outside a cache write the child ends as soon as the block does (here: inside a 60 s call)."""
    import time

    class Slow:
        def compile(self, sig):
            time.sleep(60)

    with warm.compile_in_background([(Slow(), ())], cores=2) as child:
        time.sleep(0.5)
        start = time.monotonic()
    assert time.monotonic() - start < 5.0 and not child.is_alive()


def test_no_helper_forks_beside_other_threads_even_from_stdin(tmp_path, monkeypatch):
    """A library call (``fork_only``) starts no child while another Python thread runs, also in a
    script read from stdin (``python -``, where :func:`warm.start_method` forks anyway since a
    spawned child could not read the script again): a fork beside other threads can deadlock
    the child on a lock one of them held."""
    import sys
    import threading
    monkeypatch.setattr(sys.modules["__main__"], "__file__", "<stdin>", raising=False)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        with warm.compile_in_background([(_Recorder(tmp_path / "x"), (1,))], cores=2, fork_only=True) as child:
            assert child is None
    finally:
        stop.set()
        other.join()


def test_a_helper_that_cannot_be_started_leaves_the_block_alone(tmp_path, monkeypatch):
    """fork() may fail (EAGAIN at a process limit, ENOMEM under strict overcommit): the helper only
    saves time, so the block then runs alone instead of the run failing."""
    import multiprocessing.process

    def refuse(self):
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", refuse)
    with warm.compile_in_background([(_Recorder(tmp_path / "x"), (1,))], cores=2) as child:
        assert child is None


def test_no_helper_forks_off_linux_even_from_stdin(tmp_path, monkeypatch):
    """macOS' system libraries are not fork-safe: a library call (``fork_only``) starts no child
    there, also in a script read from stdin (where :func:`warm.start_method` forks anyway)."""
    import sys
    monkeypatch.setattr(sys.modules["__main__"], "__file__", "<stdin>", raising=False)
    monkeypatch.setattr(sys, "platform", "darwin")
    with warm.compile_in_background([(_Recorder(tmp_path / "x"), (1,))], cores=2, fork_only=True) as child:
        assert child is None


PLAIN_RUN = """
import numpy as np, isasim
from isasim.cycles import Cycle
cyc = Cycle(name="short", time_s=np.array([0.0, 5.0, 10.0, 20.0]), speed_m_s=np.array([0.0, 3.0, 3.0, 0.0]))
print(repr(isasim.simulate("hmmwv-isa", cyc).fuel_kg), isasim._jit.NO_JIT)
"""


@pytest.mark.parametrize("switch", ["ISASIM_NO_JIT", "NUMBA_DISABLE_JIT"])
def test_either_switch_runs_plain_python(switch):
    """numba's own NUMBA_DISABLE_JIT=1 runs isasim as plain Python too (it raised AttributeError:
    numba's decorators then return Python functions, which have no dispatcher to load)."""
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k not in ("ISASIM_NO_JIT", "NUMBA_DISABLE_JIT")}
    out = subprocess.run([sys.executable, "-c", PLAIN_RUN], capture_output=True, text=True, check=True,
                         env={**env, switch: "1"}).stdout.split()
    fuel = isasim.simulate("hmmwv-isa", isasim.cycles.Cycle(
        name="short", time_s=np.array([0.0, 5.0, 10.0, 20.0]), speed_m_s=np.array([0.0, 3.0, 3.0, 0.0]))).fuel_kg
    assert out[1] == "True" and float(out[0]) == pytest.approx(fuel, rel=1e-12)


def _slow_reader_cache_file(folder, pause_s):
    """numba's IndexDataCacheFile of one function in ``folder``, whose index read is followed by a
    pause: the window in which another writer reads the same index."""
    from numba.core.caching import IndexDataCacheFile

    class SlowReader(IndexDataCacheFile):
        def _load_index(self):
            overloads = super()._load_index()
            __import__("time").sleep(pause_s)
            return overloads

    return SlowReader(str(folder), "f-1.py311", "stamp")


@pytest.mark.skipif(NO_JIT, reason="numba's cache")
def test_two_writers_of_one_function_keep_their_own_entries(tmp_path):
    """Two processes (threads here) writing different signatures of one function at once: with
    numba's write both read the empty index and took data file 1, so one entry was lost and the
    index could name the other's machine code for its signature.  Under the folder's lock each
    signature keeps its own data file."""
    import threading
    writers = [threading.Thread(target=lambda k=k: _slow_reader_cache_file(tmp_path, 0.3).save(k, f"code of {k}"))
               for k in ("sig a", "sig b")]
    for w in writers:
        w.start()
    for w in writers:
        w.join(30)
    reader = _slow_reader_cache_file(tmp_path, 0.0)
    assert reader.load("sig a") == "code of sig a" and reader.load("sig b") == "code of sig b"
    assert sorted(reader._load_index().values()) == ["f-1.py311.1.nbc", "f-1.py311.2.nbc"]
    assert (tmp_path / _jit.CACHE_LOCK_NAME).exists()


@pytest.mark.skipif(NO_JIT, reason="numba's cache")
def test_an_entry_s_data_file_is_written_before_the_index_names_it(tmp_path):
    """A reader that finds a signature in the index finds its machine code (numba wrote the index
    first: a reader between the two found no data file, or a previous source's)."""
    cache_file = _slow_reader_cache_file(tmp_path, 0.0)
    seen = []
    save_index = type(cache_file)._save_index

    def checking_save_index(self, overloads):
        seen.append({key: self._load_data(name) for key, name in overloads.items()})
        save_index(self, overloads)

    type(cache_file)._save_index = checking_save_index
    cache_file.save("sig a", "code of a")
    cache_file.save("sig a", "code of a, again")           # a known signature: its data file only
    cache_file.save("sig b", "code of b")
    assert seen == [{"sig a": "code of a"}, {"sig a": "code of a, again", "sig b": "code of b"}]
    assert cache_file.load("sig a") == "code of a, again"


@pytest.mark.skipif(NO_JIT, reason="numba's cache")
def test_a_file_system_that_refuses_the_lock_still_gets_the_entry(tmp_path, monkeypatch):
    """Where flock fails (Lustre without -o flock: ENOSYS; some NFS mounts: ENOLCK) the entry is
    written as numba would, without the lock (the first version of the lock raised, and so every
    compile on such a file system)."""
    import errno
    import fcntl

    def refuse(fd, op):
        raise OSError(errno.ENOSYS, "Function not implemented")

    monkeypatch.setattr(fcntl, "flock", refuse)
    cache_file = _slow_reader_cache_file(tmp_path, 0.0)
    cache_file.save("sig a", "code of a")
    assert cache_file.load("sig a") == "code of a"
    ran = []
    with warm.kernel_lock("refused-flock-test"):              # the warm-up's lock too (it raised)
        ran.append(True)
    assert ran


@pytest.mark.skipif(NO_JIT, reason="numba's cache")
def test_a_new_sources_entry_leaves_the_files_a_stale_index_names(tmp_path):
    """After an edit, numba numbered the new source's data files from 1 again; written before the
    index, the new file replaced machine code that a process still running the old source could
    read by the old index (another signature's code for its key).  The new entry takes a number
    neither index names."""
    from numba.core.caching import IndexDataCacheFile
    old = IndexDataCacheFile(str(tmp_path), "f-1.py311", "old stamp")
    old.save("float64", "old machine code for float64")
    new = IndexDataCacheFile(str(tmp_path), "f-1.py311", "new stamp")
    assert new.load("float64") is None                                  # the index is stale for it
    new.save("int64", "new machine code for int64")
    # a reader that read the old index before the new one was written reads its file as it was
    assert old._load_data("f-1.py311.1.nbc") == "old machine code for float64"
    assert new.load("int64") == "new machine code for int64"
    assert new._load_index() == {"int64": "f-1.py311.2.nbc"}
