"""Speed and memory of the forward simulation.  Run:  python benchmarks/bench_forward.py

Prints, for the conventional HMMWV and the ISA hybrid over paper-combined (1400 s,
dt = 0.02 s): compile time (empty numba cache) and kernel load time (warm cache), each in a
fresh child process, the import times, wall time per run
(median and minimum of N after compilation; the whole `simulate` call, and the compiled
loop alone), real-time factor, peak memory (RSS of this process, and the Python-heap
peak of one run), and the wall time of `isasim reproduce` (a fresh process, with a warm and
an empty numba cache) and its peak RSS.  Warm: the kernel load is the median of 5 processes,
`reproduce` of 3; every child has Python's bytecode cache on (:func:`child_env`).  Targets (issue 12, median on one core): conventional
>= 50,000 x real time, hybrid >= 30,000 x; compile <= 5 s; kernel load <= 0.3 s; import <= 0.3 s;
reproduce <= 15 s cold and <= 5 s warm, peak RSS <= 250 MiB.  The machine is
shared and noisy: compare versions by the minimum, alternating them (docs/MODEL.md 10).
"""
import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc

CHILD = """
import isasim
cyc = isasim.load_cycle('paper-combined')
load, how = 0.0, []
for name in ('hmmwv', 'hmmwv-isa'):
    meta = isasim.simulate(isasim.load_vehicle(name), cyc).meta
    load += meta['load_time_s']
    how.append(meta['kernel'])
print(load, ' then '.join(how))
"""

IMPORT = "import time; t = time.perf_counter(); {stmt}; print(time.perf_counter() - t)"


def child_env(cache=None):
    """The environment of a measured child process: numba's cache as it is, or the empty folder
    ``cache``; Python's bytecode cache on, as an installed package has it (pip compiles the .pyc files
    at install; ``PYTHONDONTWRITEBYTECODE``, set on some machines, would make every process of a
    source checkout compile isasim's modules again: about 0.2 s of `isasim reproduce`'s start)."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    return env if cache is None else dict(env, NUMBA_CACHE_DIR=cache)


def kernel_load_time(cache=None):
    """``(seconds, how)``: getting both powertrains' kernels in a fresh process (the runs'
    ``load_time_s``): from numba's disk cache as it is, or compiled into an empty ``cache``."""
    out = subprocess.run([sys.executable, "-c", CHILD], env=child_env(cache), capture_output=True, text=True,
                         check=True)
    seconds, how = out.stdout.split(maxsplit=1)
    return float(seconds), how.strip()


def import_time(stmt):
    """Seconds ``stmt`` takes in a fresh process (the median of 5)."""
    runs = [float(subprocess.run([sys.executable, "-c", IMPORT.format(stmt=stmt)], capture_output=True,
                                 text=True, check=True, env=child_env()).stdout) for _ in range(5)]
    return statistics.median(runs)


def reproduce_time(cache=None):
    """Wall time [s] of `python -m isasim reproduce` in a fresh process (into a temporary folder),
    with numba's cache as it is or an empty one (``cache``: a new folder)."""
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "isasim", "reproduce", "--out", out, "--force"],
                       capture_output=True, text=True, check=True, env=child_env(cache))
        return time.perf_counter() - t0


def _proc_kib(pid, path, key):
    """The ``key`` line of ``/proc/<pid>/<path>`` [KiB] (0 once the process is gone)."""
    try:
        with open(f"/proc/{pid}/{path}") as fh:
            return next((int(line.split()[1]) for line in fh if line.startswith(key)), 0)
    except (OSError, ValueError):
        return 0


def _descendants(pid):
    """The process ids under ``pid`` (Linux: /proc/<pid>/task/<pid>/children, recursively)."""
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            kids = [int(k) for k in fh.read().split()]
    except OSError:
        return []
    return kids + [d for k in kids for d in _descendants(k)]


def reproduce_memory():
    """``(own, largest, tree)`` [MiB] of `isasim reproduce` run as the command (a fresh process, warm
    cache), sampled every 20 ms from /proc: its own peak RSS (VmHWM), the largest peak RSS of the
    processes it starts (the drawing process and the two it forks for each batch; their VmRSS: a
    forked process's VmHWM starts at its parent's RSS at the fork), and the peak of the whole
    tree's proportional set size (PSS: each shared page counted once across the processes)."""
    with tempfile.TemporaryDirectory() as out:
        job = subprocess.Popen([sys.executable, "-m", "isasim", "reproduce", "--out", out, "--force"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=child_env())
        own = largest = tree = 0
        while job.poll() is None:
            own = max(own, _proc_kib(job.pid, "status", "VmHWM"))
            kids = _descendants(job.pid)
            largest = max([largest] + [_proc_kib(k, "status", "VmRSS") for k in kids])
            tree = max(tree, sum(_proc_kib(p, "smaps_rollup", "Pss:") for p in [job.pid] + kids))
            time.sleep(0.02)
    if job.returncode:
        raise RuntimeError(f"isasim reproduce exited with {job.returncode}")
    return own / 1024, largest / 1024, tree / 1024


#: Real-time factor targets of issue 12 (median of >= 9 warm runs, one core).
TARGET_X = {"hmmwv": 50_000, "hmmwv-isa": 30_000}


def bench(vehicle, cycle, runs):
    import isasim
    veh = isasim.load_vehicle(vehicle)
    cyc = isasim.load_cycle(cycle)
    isasim.simulate(veh, cyc)                      # compile or load the cache
    walls = []
    for _ in range(runs):
        t0 = time.perf_counter()
        res = isasim.simulate(veh, cyc)
        walls.append(time.perf_counter() - t0)
    kernel = [isasim.simulate(veh, cyc).meta["wall_time_s"] for _ in range(runs)]
    tracemalloc.start()
    isasim.simulate(veh, cyc)
    _, heap_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    duration = res.meta["duration_s"]
    med = statistics.median(walls)
    print(f"vehicle {vehicle}, cycle {cycle}: {duration:.0f} s simulated, dt {res.meta['dt_s']} s, "
          f"{int(duration / res.meta['dt_s'])} steps")
    print(f"wall time per run, median {runs}: {med:8.4f} s  (min {min(walls):.4f}, max {max(walls):.4f})")
    print(f"  of which compiled loop     : {statistics.median(kernel):8.4f} s  (min {min(kernel):.4f})")
    target = TARGET_X[vehicle]
    print(f"real-time factor             : {duration / med:8.0f} x   (loop alone {duration / statistics.median(kernel):.0f} x; "
          f"target >= {target} x, i.e. <= {duration / target:.3f} s per run)")
    print(f"peak Python heap, one run    : {heap_peak / 2**20:8.1f} MiB")
    print(f"peak RSS of this process     : {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:8.1f} MiB")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    ap.add_argument("--cycle", default="paper-combined")
    ap.add_argument("--no-reproduce", action="store_true", help="skip timing `isasim reproduce`")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        print(f"compile time (empty cache)   : {kernel_load_time(cache)[0]:8.2f} s  (both powertrains, one process; "
              "target <= 5 s)")
    kernel_load_time()                             # fill numba's cache if it is stale
    loads = [kernel_load_time() for _ in range(5)]
    seconds, how = statistics.median(t for t, _ in loads), loads[-1][1]
    print(f"kernel load, fresh process   : {seconds:8.2f} s  (both powertrains, {how}; median of 5; "
          "target <= 0.3 s)")
    print(f"import isasim                : {import_time('import isasim'):8.3f} s  (target <= 0.3 s)")
    print(f"from isasim import simulate : {import_time('from isasim import simulate'):8.3f} s  "
          "(numpy and numba; pandas and matplotlib only where used)")
    for vehicle in ("hmmwv", "hmmwv-isa"):
        bench(vehicle, args.cycle, args.runs)
    if not args.no_reproduce:
        warm = statistics.median(reproduce_time() for _ in range(3))
        print(f"isasim reproduce, fresh process, warm cache : {warm:6.1f} s  (median of 3; target <= 5 s)")
        own, child, tree = reproduce_memory()
        print(f"isasim reproduce, peak RSS   : {own:8.1f} MiB  (its own process; target <= 250 MiB; the largest it "
              f"starts: {child:.1f} MiB; all its processes, PSS: {tree:.1f} MiB)")
        with tempfile.TemporaryDirectory() as cache:
            print(f"isasim reproduce, fresh process, empty cache: {reproduce_time(cache):6.1f} s  (target <= 15 s)")


if __name__ == "__main__":
    main()
