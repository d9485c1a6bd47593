"""Getting compiled kernels ready before the runs that need them.

A kernel is the loop compiled for one strategy (and one model); its machine code depends on the
argument types, not on their values, so a 2 s run at rest (:data:`WARM_CYCLE`) makes it ready: it
is compiled (an empty numba cache, about 5-10 s) or read from numba's disk cache (milliseconds).

* :func:`warm_up` makes each case's kernel ready in this process, one kernel at a time under a
  lock file of its own, so that processes warming the same kernels share the work: one compiles
  and writes it to the disk cache while another compiles the next, then each reads the rest.
* The default strategies of the conventional truck and of the hybrid share one kernel
  (:mod:`isasim.strategies.default`), and so one lock.
* :func:`compile_in_background` compiles a list of functions in a child process while this one
  goes on: a run that compiles the default strategies' loop on an empty cache has it compile
  the functions the loop calls (:func:`isasim.simulation.kernel.loop_calls`) meanwhile, and
  the loop reads from numba's disk cache each part the child has finished (2 cores).
"""
from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
from typing import NamedTuple

import numpy as np

from .. import __version__, interrupts
from .._jit import locked
from ..cycles import Cycle
from ..errors import StepRoundingWarning, silenced

#: A schedule of two samples at rest: enough to compile (or load) a kernel.
WARM_CYCLE = Cycle(name="warm-up", time_s=np.array([0.0, 2.0]), speed_m_s=np.zeros(2))


class WarmCase(NamedTuple):
    """What a kernel depends on: the vehicle (hybrid or not), the strategy and the model."""
    vehicle: object
    strategy: object = None
    model: str = "forward"


def warm_up(cases) -> None:
    """Load the compiled kernels for these cases (:class:`WarmCase`, or anything with its three
    attributes, e.g. :func:`isasim.sweeps.spec.warm_cases`): a 2 s run at rest each; errors are
    left for the real runs to report.

    Each kernel is warmed under a lock file of its own (POSIX ``flock``) and every process starts
    with another kernel (rotated by its process id): with an empty numba cache one process
    compiles a kernel and writes it to the cache while another compiles the next, then each
    loads the rest from the cache.  With a full cache the locks cost the wait for one load.  A
    period rounded to whole steps is not warned of: the real runs' step may differ, and say it."""
    from .simulate import simulate
    cases = list(cases)
    if not cases:
        return
    start = os.getpid() % len(cases)
    for case in cases[start:] + cases[:start]:
        kw = {} if case.model == "forward" else {"model": case.model}
        with kernel_lock(f"{_kernel_name(case)}-{case.model}-{_sources()}"):
            try:
                with silenced(StepRoundingWarning):
                    simulate(case.vehicle, WARM_CYCLE, case.strategy, **kw)
            except Exception:              # noqa: BLE001 - the real run reports it
                pass


def _kernel_name(case) -> str:
    """What names a case's kernel: the decide the forward loop is compiled with (one for both
    default strategies), the powertrain for another model."""
    from ..strategies.default import loop_decide
    from .simulate import default_strategy
    try:
        if case.model != "forward":
            return f"hybrid-{case.vehicle.is_hybrid}"
        strategy = default_strategy(case.vehicle) if case.strategy is None else case.strategy
        py = getattr(loop_decide(strategy.decide), "py_func", strategy.decide)
        return f"{py.__module__}.{py.__qualname__}"
    except Exception:                      # noqa: BLE001 - not a valid case: the real run reports it
        return f"{type(case.strategy).__name__}-{getattr(case.vehicle, 'is_hybrid', None)}"


def _sources() -> str:
    """The digest of the package sources compiled into the kernels: processes of another isasim
    (another checkout, another version) never wait on each other's locks."""
    from .kernel import _package_digest
    return _package_digest()


def kernel_lock(name):
    """An exclusive lock on ``<tmp>/isasim-<version>-warm-<name>.lock``, an empty file
    (:func:`isasim._jit.locked`: none where flock is missing or refused)."""
    return locked(os.path.join(tempfile.gettempdir(), f"isasim-{__version__}-warm-{name}.lock"))


def start_method() -> str:
    """``fork`` on Linux while this process runs no other Python thread (but the command line's
    Ctrl-C watcher, :data:`isasim.interrupts.WATCHER`, which holds no lock while it waits),
    else ``spawn``.

    A forked child starts with this process's imports (numpy, numba, pandas, isasim: about
    0.6 s of CPU a spawned one spends again) and any kernel already loaded here; forking a
    process with other threads can deadlock the child (a lock held at the fork), and macOS
    libraries are not fork-safe, so there ``spawn`` (the child imports everything anew).  A
    script piped to ``python -`` (``__main__.__file__`` is ``<stdin>``) cannot be read again by
    a spawned child: ``fork`` wherever POSIX has it."""
    forks = "fork" in multiprocessing.get_all_start_methods()
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    if forks and main is not None and not os.path.isfile(main):
        return "fork"
    if forks and sys.platform.startswith("linux") and not _other_threads():
        return "fork"
    return "spawn"


def forks_safely() -> bool:
    """Whether a child forked now is safe: on Linux, with no other Python thread running (unlike
    :func:`start_method`, which forks a script read from stdin anyway, a spawned child being unable
    to read it again)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods() \
        and not _other_threads()


def _other_threads() -> list:
    """The Python threads of this process but the main one and the Ctrl-C watcher."""
    return [t for t in threading.enumerate() if t is not threading.main_thread() and t.name != interrupts.WATCHER]


@contextlib.contextmanager
def compile_in_background(calls, cores=None, fork_only=False):
    """Compile ``calls`` (``[(compiled function, argument types)]``, in turn) into numba's disk cache
    in a child process while the block runs; the child is ended when the block ends (or at a
    Ctrl-C), finished or not, but never inside a write to the cache: SIGTERM ends it after the
    write it is inside (numba's writes are critical sections, ``isasim._jit._whole_cache_writes``;
    :func:`isasim.interrupts.end_quietly_on`).
    With a warm cache the child only reads the cache.

    Nothing is started (the block runs alone) with no calls, on a single core (``cores``:
    default: the cores this process may use, :func:`usable_cores`), where a child could only
    slow this process down, in a process that multiprocessing started (a process pool's or a
    Dask cluster's worker, whose siblings already use the other cores), or, with ``fork_only``
    (a library call: a spawned child would run a script without a ``__main__`` guard again),
    where the child could not be forked safely (:func:`forks_safely`: Linux, no other thread;
    :func:`start_method` forks a script read from stdin anyway); nor where the system
    refuses the child (``OSError``: a process limit, memory under strict overcommit)."""
    calls = list(calls)
    cores = usable_cores() if cores is None else cores
    if cores < 2 or not calls or multiprocessing.parent_process() is not None \
            or (fork_only and not forks_safely()):
        yield None
        return
    child = multiprocessing.get_context(start_method()).Process(target=_compile_child, args=(calls, os.getpid()),
                                                                name="isasim-compile", daemon=True)
    try:
        child.start()
    except OSError:                        # fork refused (a process limit, strict overcommit): alone
        yield None
        return

    def end():
        if child.is_alive():
            child.terminate()              # SIGTERM: it ends at once, or after a cache write it is inside
            child.join(END_GRACE_S)
        if child.is_alive():               # (a native call that outlasted the grace: no write under way)
            child.kill()

    try:
        with interrupts.on_interrupt(end):
            yield child
    finally:
        end()
        child.join()


#: cgroup v2's CPU bandwidth limit of this process's group (``docker --cpus``, Kubernetes' CPU limit).
CPU_MAX = "/sys/fs/cgroup/cpu.max"


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the platform has one (``taskset``,
    a batch system's or a container's cpuset restrict it; ``os.cpu_count()`` counts the machine's),
    at most a cgroup's CPU quota rounded up (``docker --cpus=1`` leaves the affinity whole)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    quota = cpu_quota()
    return cores if quota is None else max(1, min(cores, math.ceil(quota)))


def cpu_quota(path=CPU_MAX) -> float | None:
    """Cores' worth of CPU time the cgroup allows (``quota / period`` of cgroup v2's ``cpu.max``);
    None where there is no limit or no such file."""
    try:
        with open(path) as fh:
            quota, period = fh.read().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        return None


#: How long the end of :func:`compile_in_background`'s block waits for the child to end (SIGTERM)
#: before it kills it [s]: the child ends at its next Python byte code, or after the cache write
#: it is inside (milliseconds).
END_GRACE_S = 2.0


def _compile_child(calls, parent):
    signal.signal(signal.SIGINT, signal.SIG_IGN)      # the parent handles Ctrl-C and ends this process
    interrupts.end_quietly_on(signal.SIGTERM)        # at once, or after the cache write it is inside
    with contextlib.suppress(ValueError, OSError):
        signal.set_wakeup_fd(-1)                      # (a forked child: not the parent's Ctrl-C pipe)
    end_with(parent)
    for fn, sig in calls:
        try:
            getattr(fn, "inner", fn).compile(tuple(sig))
        except Exception:                             # noqa: BLE001 - the loop's own compilation reports it
            pass


def end_with(parent):
    """Linux: have the kernel end this process when its parent ends (``PR_SET_PDEATHSIG``).  A
    parent ended by SIGTERM or SIGKILL (``kill``, ``timeout``, a batch system, the OOM killer)
    runs no clean-up: the child went on compiling alone, holding the parent's stdout and stderr
    open, so a caller reading them (``subprocess.run(..., capture_output=True)``) waited for it."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)    # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:                        # the parent ended before the call
        os._exit(0)


__all__ = ["WARM_CYCLE", "WarmCase", "warm_up", "kernel_lock", "start_method", "forks_safely", "compile_in_background",
           "usable_cores", "end_with"]
