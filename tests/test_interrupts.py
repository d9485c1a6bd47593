"""Ctrl-C and whole-directory outputs: a real SIGINT sent to an ``isasim`` process at several moments
gives exit code 130, ``isasim: interrupted`` and no traceback; an output directory is absent, the
previous complete output or the new one (docs/ROBUSTNESS.md, "Interrupts and outputs")."""
import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import isasim
from isasim.cli import main
from isasim.io import OUTPUT_ENTRIES, check_output_dir, staged_directory
from isasim.errors import InputError

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals")

SRC = str(Path(isasim.__file__).resolve().parents[1])


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "isasim", *args], cwd=cwd, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def read_until(proc, marker: bytes, timeout=60.0) -> bytes:
    """stderr of ``proc`` up to and including ``marker`` (the progress lines end without a newline)."""
    buf, end = b"", time.monotonic() + timeout
    fd = proc.stderr.fileno()
    while marker not in buf:
        left = end - time.monotonic()
        assert left > 0 and proc.poll() is None, f"no {marker!r} in {buf!r}"
        if select.select([fd], [], [], left)[0]:
            chunk = os.read(fd, 4096)
            assert chunk, f"stderr closed before {marker!r}: {buf!r}"
            buf += chunk
    return buf


def interrupt(proc, before=b"", timeout=30.0):
    """Send SIGINT; return (exit code, stderr); the stdout is kept as ``proc.out``."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, (before + err).decode(errors="replace")


def assert_clean_interrupt(code, err):
    assert code == 130, err
    assert err.splitlines()[-1] == "isasim: interrupted", err           # on a line of its own
    assert "Traceback" not in err and "Error" not in err, err


@pytest.fixture(scope="module")
def long_schedule(tmp_path_factory):
    """A 50,000 s schedule (UDDS-like repeats): the compiled loop runs for seconds."""
    path = tmp_path_factory.mktemp("sched") / "long50000.csv"
    rows = ["time_s,speed_mph"]
    for t in range(50_001):
        phase = t % 200
        rows.append(f"{t},{0.0 if phase < 20 or t == 50_000 else min(30.0, 0.5 * (phase - 20)):g}")
    path.write_text("\n".join(rows) + "\n")
    return path


# ------------------------------------------------------------------ the command line, real signals
@pytest.mark.parametrize("delay_s", [0.15, 0.4])
def test_interrupt_while_importing(tmp_path, delay_s):
    """Early: Python and numpy / numba / pandas loading (the handler is installed before them)."""
    proc = start(["run", "--vehicle", "hmmwv", "--cycle", "nycc"], tmp_path)
    time.sleep(delay_s)
    assert_clean_interrupt(*interrupt(proc))


def test_interrupt_during_long_run_and_cache_load(tmp_path, long_schedule):
    """At several moments of a long run: loading the cached kernel, inside the compiled loop (which
    segfaulted: the pending signal was raised inside numba's boxing of the returned arrays)."""
    isasim.simulate("hmmwv-isa", "nycc")         # the kernel on disk, so that 1.4 s and 2 s fall in the loop
    for delay_s in (0.9, 1.4, 2.0):
        # the hybrid at dt 0.01 s: 5 million steps, 2-3 s of loop (the conventional truck at the
        # default step, 0.4 s since issue 12, could finish before the signal)
        proc = start(["run", "--vehicle", "hmmwv-isa", "--cycle", str(long_schedule), "--dt", "0.01", "--json",
                      "--out", str(tmp_path / "out")], tmp_path)
        time.sleep(delay_s)
        t0 = time.monotonic()
        code, err = interrupt(proc)
        assert_clean_interrupt(code, err)
        assert time.monotonic() - t0 < 2.0                      # prompt, also inside the compiled loop
        assert proc.out == b""                                  # no summary printed
        assert sorted(os.listdir(tmp_path)) == []               # no output, no staging directory left


@pytest.mark.parametrize("marker", [b"[2/7]", b"figures ->"])
def test_interrupted_reproduce_leaves_no_directory(tmp_path, marker):
    """During the simulations and while the figures are drawn (the staging directory is full then)."""
    proc = start(["reproduce", "--out", "job"], tmp_path)
    before = read_until(proc, marker)
    time.sleep(0.3)
    assert_clean_interrupt(*interrupt(proc, before))
    assert os.listdir(tmp_path) == []                           # neither job/ nor .job.isasim-*


def test_interrupted_force_keeps_the_previous_job(tmp_path, monkeypatch):
    """reproduce --force interrupted while drawing: the previous complete job stays, byte for byte."""
    monkeypatch.setattr(isasim.reproduce, "CYCLE", "nycc")      # a quick previous job
    job = tmp_path / "job"
    isasim.reproduce.reproduce(job, figures=False, log=lambda text: None)
    before = {p.relative_to(job): p.read_bytes() for p in job.rglob("*") if p.is_file()}
    proc = start(["reproduce", "--out", "job", "--force"], tmp_path)
    seen = read_until(proc, b"figures ->")
    time.sleep(0.3)
    assert_clean_interrupt(*interrupt(proc, seen))
    assert {p.relative_to(job): p.read_bytes() for p in job.rglob("*") if p.is_file()} == before
    assert os.listdir(tmp_path) == ["job"]


# ------------------------------------------------------------------ whole-directory outputs, in process
def test_run_plot_force_leaves_only_this_runs_figures(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--out", str(out), "--plot"]) == 0
    assert (out / "figures" / "fig10_power.png").exists()
    assert main(["run", "--vehicle", "hmmwv", "--cycle", "nycc", "--out", str(out), "--plot", "--force"]) == 0
    names = sorted(p.stem for p in (out / "figures").glob("*.png"))
    assert names == ["energy_flow", "fig09_speed", "fig13_operating_points_conventional", "fig15_fuel_soc"]
    assert json.loads((out / "summary.json").read_text())["vehicle"] == "hmmwv"
    assert sorted(os.listdir(tmp_path)) == ["r"]


def test_reproduce_into_unwritable_place_fails_at_once(tmp_path, capsys, monkeypatch):
    def no_sim(*args, **kwargs):
        raise AssertionError("simulated before the output was checked")
    monkeypatch.setattr(isasim.reproduce, "simulate_runs", no_sim)
    targets = [tmp_path / "file" / "x"]
    (tmp_path / "file").write_text("")
    if Path("/proc").is_dir():
        targets.append(Path("/proc/x"))                    # os.access says writable to root
    for target in targets:
        assert main(["reproduce", "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("isasim: error: ") and err.count("\n") == 1, err


def test_staged_directory_failure_and_foreign_files(tmp_path):
    out = tmp_path / "d"
    with staged_directory(out) as tmp:
        (tmp / "summary.json").write_text("{}")
    assert os.listdir(out) == ["summary.json"]
    with pytest.raises(RuntimeError):
        with staged_directory(out, force=True) as tmp:
            (tmp / "result.json").write_text("new")
            raise RuntimeError("fails half-way")
    assert os.listdir(out) == ["summary.json"] and sorted(os.listdir(tmp_path)) == ["d"]
    with pytest.raises(InputError, match="already exists"):
        check_output_dir(out, ["summary.json"])
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="notes.txt, which is not part of an isasim output .a run's, a map's, an optimum's or reproduce's."):
        check_output_dir(out, force=True)
    with pytest.raises(InputError, match="current directory"):
        os.chdir(out)
        try:
            check_output_dir(".", force=True)
        finally:
            os.chdir(tmp_path)


def test_check_output_dir_looks_below_the_top(tmp_path):
    """The first entry isasim does not write, depth first in sorted order, relative to the directory:
    a foreign file or folder, a file where isasim writes a folder (and the reverse), a link."""
    out = tmp_path / "d"
    for name in ("summary.json", "runs/isa/result.json", "runs/isa/figures/fig09_speed.png", "figures/a.svg"):
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text("x")
    check_output_dir(out, force=True)
    for foreign, named in [("runs/isa/figures/z/notes.txt", "runs/isa/figures/z"), ("figures/b.txt", "figures/b.txt"),
                           ("runs/isa/map.json/x", "runs/isa/map.json"), ("runs/a.json", "runs/a.json")]:
        (out / foreign).parent.mkdir(parents=True, exist_ok=True)
        (out / foreign).write_text("mine")
        with pytest.raises(InputError, match=f"{out}: holds {named}, which is not part of .*nothing was changed"):
            check_output_dir(out, force=True)
        (out / foreign).unlink()
        if (out / foreign).parent != (out / named).parent:
            (out / named).rmdir()
    os.symlink(tmp_path, out / "figures" / "c.png")                 # a link: not isasim's
    with pytest.raises(InputError, match="holds figures/c.png, which"):
        check_output_dir(out, force=True)
    os.unlink(out / "figures" / "c.png")
    check_output_dir(out, force=True)


def test_a_foreign_file_that_comes_in_while_the_block_runs_is_kept(tmp_path):
    """The check before the work is made again where the previous output is replaced: a file written
    into it meanwhile (reproduce takes minutes) refuses the swap; the previous output stays as it was."""
    out = tmp_path / "d"
    with staged_directory(out) as tmp:
        (tmp / "figures").mkdir()
        (tmp / "figures" / "a.png").write_text("old")
    with pytest.raises(InputError, match="holds figures/notes.txt, which is not part of"):
        with staged_directory(out, force=True) as tmp:
            (tmp / "summary.json").write_text("new")
            (out / "figures" / "notes.txt").write_text("mine")
    assert sorted(os.listdir(tmp_path)) == ["d"]
    assert (out / "figures" / "notes.txt").read_text() == "mine" and (out / "figures" / "a.png").read_text() == "old"


def test_a_figures_folder_holds_only_figure_files(tmp_path):
    """isasim plot and a sweep's figures replace figures/ only if it holds figure files, nothing below:
    a folder named like a figure was removed with what it held."""
    figures = tmp_path / "figures"
    (figures / "x.png").mkdir(parents=True)
    (figures / "x.png" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=f"{figures}: holds x.png, which is not part of"):
        with staged_directory(figures, True, holds="figures") as tmp:
            (tmp / "y.png").write_text("new")
    assert (figures / "x.png" / "notes.txt").read_text() == "mine"
    (figures / "x.png" / "notes.txt").unlink()
    (figures / "x.png").rmdir()
    (figures / "x.png").write_text("old")
    with staged_directory(figures, True, holds="figures") as tmp:
        (tmp / "y.png").write_text("new")
    assert os.listdir(figures) == ["y.png"]


def test_output_entries_cover_what_isasim_writes():
    from isasim.reproduce import FIGURES_DIR, REPORT_NAME, RUNS_DIR, SUMMARY_NAME
    from isasim.simulation.storage import FILES
    from isasim.cli import MAP_NAME
    from isasim.optimal.compare import OPTIMAL_NAME
    assert {SUMMARY_NAME, RUNS_DIR, FIGURES_DIR, REPORT_NAME, MAP_NAME, OPTIMAL_NAME, *FILES} == set(OUTPUT_ENTRIES)


# ------------------------------------------------------------------ what a SIGKILL leaves behind
def _dead_pid():
    """The PID of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_sigkilled_reproduce_leaves_a_staging_sibling_that_the_next_write_sweeps(tmp_path):
    """A real SIGKILL while reproduce fills its staging directory (drawing the figures): the sibling
    stays (nothing can clean up), the next write into the folder removes it and writes its own output."""
    proc = start(["reproduce", "--out", "job"], tmp_path)
    read_until(proc, b"figures ->", timeout=120.0)
    proc.kill()
    proc.communicate(timeout=30)
    left = os.listdir(tmp_path)
    assert len(left) == 1 and left[0].startswith(f".job.isasim-{proc.pid}-"), left
    out = tmp_path / "run"
    assert main(["run", "--vehicle", "hmmwv", "--cycle", "nycc", "--out", str(out)]) == 0
    assert os.listdir(tmp_path) == ["run"]


def test_the_sweep_removes_only_stale_siblings_isasim_made(tmp_path):
    dead, live = _dead_pid(), os.getppid()
    made = {}

    def sibling(name, *files):
        path = tmp_path / name
        path.mkdir()
        for f in files:
            (path / f).parent.mkdir(parents=True, exist_ok=True)
            (path / f).write_text("x")
        made[name] = path
        return path

    sibling(f".job.isasim-{dead}-abcd1234", "summary.json", "runs/isa/result.json", ".summary.json.77.tmp")
    sibling(f".figures.isasim-{dead}-efgh5678", "fig09_speed.png", "report.html")
    sibling(f".job.isasim-{dead}-probe-ijkl9012")
    sibling(f".job.isasim-{live}-mnop3456", "summary.json")                  # a live job: kept
    sibling(f".job.isasim-{dead}-qrst7890", "summary.json", "notes.txt")     # holds a user's file: kept
    sibling(f".job.isasim-{dead}-cdef1234", "runs/isa/notes.txt")            # and below its top: kept
    sibling(f".job.isasim-{dead}-probe-uvwx1234", "x.txt")                     # a probe is empty: kept
    sibling(".job.isasim-mine")                                                # not isasim's name: kept
    (tmp_path / f".other.isasim-{dead}-abcd5678").write_text("a file, not a directory: kept")
    old = sibling(f".job.isasim-{live}-yzab5678", "summary.json")              # live PID, but two days old
    os.utime(old, (time.time() - 2 * 86400, time.time() - 2 * 86400))
    isasim.simulate("hmmwv", "nycc").save(tmp_path / "run")
    kept = sorted(os.listdir(tmp_path))
    assert kept == sorted(["run", f".job.isasim-{live}-mnop3456", f".job.isasim-{dead}-qrst7890",
                           f".job.isasim-{dead}-probe-uvwx1234", ".job.isasim-mine", f".other.isasim-{dead}-abcd5678",
                           f".job.isasim-{dead}-cdef1234"])
    assert (tmp_path / f".job.isasim-{dead}-qrst7890" / "notes.txt").read_text() == "x"


def test_a_swap_cut_short_gets_its_previous_output_back(tmp_path):
    """Killed between moving the previous output aside and renaming the new one in: the next write
    puts the previous output back (it is not lost), and then refuses to overwrite it without --force."""
    dead = _dead_pid()
    previous = tmp_path / f".job.isasim-{dead}-old-abcd1234" / "previous"
    previous.mkdir(parents=True)
    (previous / "summary.json").write_text('{"previous": true}')
    with pytest.raises(InputError, match="already exists"):
        check_output_dir(tmp_path / "job", ["summary.json"])
    assert sorted(os.listdir(tmp_path)) == ["job"]
    assert json.loads((tmp_path / "job" / "summary.json").read_text()) == {"previous": True}
    # the new output made it: the set-aside previous one is garbage
    stale = tmp_path / f".job.isasim-{dead}-old-efgh5678" / "previous"
    stale.mkdir(parents=True)
    (stale / "summary.json").write_text("{}")
    check_output_dir(tmp_path / "other")
    assert sorted(os.listdir(tmp_path)) == ["job"]
    assert json.loads((tmp_path / "job" / "summary.json").read_text()) == {"previous": True}
    # a set-aside output holding a file isasim did not write below its top: not removed
    stale = tmp_path / f".job.isasim-{dead}-old-ijkl9012" / "previous" / "figures"
    stale.mkdir(parents=True)
    (stale / "notes.txt").write_text("mine")
    check_output_dir(tmp_path / "other")
    assert (stale / "notes.txt").read_text() == "mine"
    # ... but put back when its namesake is absent, whatever it holds (putting back removes nothing)
    cut = tmp_path / f".job2.isasim-{dead}-old-mnop3456" / "previous" / "figures"
    cut.mkdir(parents=True)
    (cut / "notes.txt").write_text("mine")
    check_output_dir(tmp_path / "other")
    assert (tmp_path / "job2" / "figures" / "notes.txt").read_text() == "mine"
    assert not cut.parents[1].exists()


CTRL_C_IN_A_CACHE_WRITE = """
import os, signal, sys, time
from pathlib import Path
from isasim import _jit, interrupts
from numba.core.caching import IndexDataCacheFile
out = Path(sys.argv[1])

class Slow:                         # numba's cache file, with a Ctrl-C between its index and data
    def _load_index(self):
        return {}
    def _data_name(self, number):
        return f"f.{number}.nbc"
    def _save_index(self, overloads):
        (out / "index").write_text(repr(overloads))
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)
    def _save_data(self, name, data):
        (out / name).write_text(data)

interrupts.install()
IndexDataCacheFile.save(Slow(), "key", "machine code")
time.sleep(5)
"""


from isasim._jit import NO_JIT as _NO_JIT  # noqa: E402


@pytest.mark.skipif(_NO_JIT, reason="numba's cache")
def test_ctrl_c_inside_a_numba_cache_write_ends_after_it(tmp_path):
    """numba writes a cache entry as the index, then the data file: a Ctrl-C between the two
    (the command line's exit, a KeyboardInterrupt) left an index naming a data file not yet
    written, or a stale one of the function's previous source, which the next run loads.  The
    command line's exit waits for the write's end."""
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-c", CTRL_C_IN_A_CACHE_WRITE, str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 130 and "isasim: interrupted" in proc.stderr
    assert (tmp_path / "f.1.nbc").read_text() == "machine code"
