"""A period that is not a whole number of time steps (a strategy's ``decision_period_s``, the output
interval ``sample_dt_s``) runs at the nearest one that is (``simulate.steps_in``): a review found
0.15 s at the 0.02 s step run every 0.16 s in silence.  An InputWarning names the period asked for,
the step and the period used; the command line and a sweep say it once."""
import warnings

import numpy as np
import pytest

import isasim
from isasim.cli import main
from isasim.errors import InputWarning
from isasim.strategies import PaperStrategy

RAMP = isasim.Cycle(name="ramp", time_s=np.arange(0.0, 31.0), speed_m_s=np.clip(np.arange(0.0, 31.0) - 5, 0, 5.0),
                    grade_rad=np.zeros(31))
OUTPUT = ("sample_dt_s = {asked} s (the output interval, isasim run --sample-dt) is not a whole number of time steps of {dt} s: "
          "output every {used} s ({n} steps)")
DECISIONS = ("strategy 'paper': decision_period_s = {asked} s is not a whole number of time steps of {dt} s: "
             "decisions every {used} s ({n} steps)")


@pytest.fixture(scope="module")
def ramp_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("ramp") / "ramp.csv"
    path.write_text("time_s,speed_m_s\n" + "".join(f"{t:g},{v:g}\n" for t, v in zip(RAMP.time_s, RAMP.speed_m_s)))
    return path


def test_a_rounded_period_is_named_with_the_period_used():
    with pytest.warns(InputWarning) as caught:
        res = isasim.simulate("hmmwv-isa", RAMP, PaperStrategy(decision_rate_hz=1 / 0.15), sample_dt_s=0.15)
    assert sorted(str(w.message) for w in caught) == [OUTPUT.format(asked=0.15, dt=0.02, used=0.16, n=8),
                                                     DECISIONS.format(asked=0.15, dt=0.02, used=0.16, n=8)]
    assert res.meta["decision_period_s"] == pytest.approx(0.16) and res.meta["sample_dt_s"] == pytest.approx(0.16)


def test_a_whole_number_of_steps_to_rounding_is_not_warned_of():
    assert 0.7 / (1 / 300) != 210.0 and (1 / 3) / (1 / 300) != 100.0     # 209.99999999999997, 99.99999999999999
    with warnings.catch_warnings():
        warnings.simplefilter("error", InputWarning)
        isasim.simulate("hmmwv-isa", RAMP)
        isasim.simulate("hmmwv-isa", RAMP, PaperStrategy(decision_rate_hz=3.0), dt_s=1 / 300, sample_dt_s=0.7)


def test_a_conventional_trucks_decisions_are_not_warned_of():
    """Its decide returns constants: when it decides changes nothing."""
    with pytest.warns(InputWarning) as caught:
        isasim.simulate("hmmwv", RAMP, dt_s=0.03)
    assert [str(w.message) for w in caught] == [OUTPUT.format(asked=0.1, dt=0.03, used=0.09, n=3)]


def test_the_command_line_says_it_once_for_a_run_of_several_runs(ramp_file, capsys):
    """--charge-balance runs the schedule several times, each with the same rounding."""
    code = main(["run", "--vehicle", "hmmwv-isa", "--cycle", str(ramp_file), "--sample-dt", "0.15",
                 "--charge-balance", "--json"])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err
    assert err.count("isasim: warning: ") == 1 and f"isasim: warning: {OUTPUT}".format(
        asked=0.15, dt=0.02, used=0.16, n=8) in err, err


@pytest.mark.parametrize("engine", [["--serial"], ["--workers", "2"]])
def test_a_sweep_says_each_once_not_once_per_run_or_worker(ramp_file, tmp_path, capfd, engine):
    """Two decision rates rounded, each for two designs, run in this process or by two worker
    processes (whose stderr is this one's: capfd)."""
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[sweep]\nvehicles = ["hmmwv-isa"]\ncycles = ["{ramp_file}"]\ncharge_balance = false\n'
                    '[grid]\n"strategy.decision_rate_hz" = [3.0, 6.0]\n"battery.modules" = [15, 30]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress", *engine]) == 0
    err = capfd.readouterr().err
    assert err.count("warning") == 2, err
    for asked, used, n in ((1 / 3, 0.34, 17), (1 / 6, 0.16, 8)):
        assert f"isasim: warning: {DECISIONS.format(asked=f'{asked:g}', dt=0.02, used=used, n=n)}\n" in err, err


def test_a_charge_balanced_run_says_it_once_though_scipy_resets_pythons_registry(ramp_file, capsys, monkeypatch):
    """A review: `isasim run --charge-balance` on nycc printed each warning twice: the J1711 fallback
    imports scipy, whose import runs ``warnings.catch_warnings`` and so resets the once-a-place
    registry the command line relied on.  The command line now says a text once itself."""
    import warnings as w

    from isasim.simulation import simulate as sim
    real = sim.whole_steps

    def and_reset(*args):                      # what an import of scipy does between two runs
        with w.catch_warnings():
            w.simplefilter("ignore")
        return real(*args)

    monkeypatch.setattr(sim, "whole_steps", and_reset)
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", str(ramp_file), "--dt", "0.03", "--charge-balance",
                 "--json"]) == 0
    err = capsys.readouterr().err
    assert err.count("isasim: warning: ") == 2, err                                # output and decisions, once each
    assert err.count("decisions every 0.09 s (3 steps)") == 1, err


def test_a_sweep_does_not_warn_of_the_output_interval(ramp_file, tmp_path, capfd):
    """A review: a sweep with dt_s = 0.03 said 'sample_dt_s = 0.1 s (isasim run --sample-dt) ...',
    an option a sweep has not; its totals do not depend on the output interval."""
    spec = tmp_path / "spec.toml"
    spec.write_text(f'[sweep]\nvehicles = ["hmmwv-isa"]\ncycles = ["{ramp_file}"]\ncharge_balance = false\n'
                    'dt_s = 0.03\n[grid]\n"battery.modules" = [15, 30]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress", "--serial"]) == 0
    err = capfd.readouterr().err
    assert "sample_dt_s" not in err and err.count("decisions every 0.09 s (3 steps)") == 1, err


def test_python_names_the_callers_line():
    """The warning is attributed to the line that called isasim (it named simulate.py's own)."""
    with pytest.warns(InputWarning) as caught:
        isasim.simulate("hmmwv", RAMP, dt_s=0.03)
    assert caught[0].filename == __file__


def test_a_sweeps_silenced_rounding_is_this_threads_alone(monkeypatch):
    """A sweep's runs drop the rounding warning (the sweep says it once).  They did so with
    warnings.catch_warnings, which changes the process's filters: on a Dask worker that runs tasks in
    threads, a batch hid another thread's warnings while it ran.  Now the silence is the thread's
    (errors.silenced): here a batch waits inside its block while the main thread warns."""
    import threading
    from isasim.errors import StepRoundingWarning, warn_user
    from isasim.sweeps import runner
    inside, done = threading.Event(), threading.Event()
    seen = []

    def run_case(case, cycle):
        warn_user(StepRoundingWarning("the batch's own rounding"))       # dropped: the sweep says it
        warn_user(InputWarning("the batch's other warning"))              # not dropped
        inside.set()
        done.wait(10)
        raise RuntimeError("no run")

    monkeypatch.setattr(runner, "run_case", run_case)
    monkeypatch.setattr(runner, "case_row", lambda case, name, result=None, error=None: {"error": error})
    case = type("Case", (), {"cycle_entry": "c", "case_id": "x"})()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        batch = threading.Thread(target=lambda: seen.append(runner.run_batch(runner.Batch("b", [case], {"c": None}))))
        batch.start()
        assert inside.wait(10)
        warn_user(StepRoundingWarning("the main thread's rounding"))
        done.set()
        batch.join(10)
    messages = [str(w.message) for w in caught]
    assert "the main thread's rounding" in messages and "the batch's other warning" in messages
    assert "the batch's own rounding" not in messages
    assert seen[0][0] == [{"error": "RuntimeError: no run"}]
