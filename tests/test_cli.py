"""Tests for the command line (isasim.cli), run in-process through main(argv)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import isasim
import isasim.cli
import isasim.io
import isasim.reproduce
from isasim.cli import main

SRC = Path(__file__).resolve().parents[1] / "src"

SUMMARY_KEYS = {"fuel_kg", "fuel_L", "mpg", "distance_mi", "distance_km", "duration_s",
                "energy_audit_rel_error", "trace_rms_error_mph", "trace_time_outside_2mph_s",
                "soc_initial", "soc_final", "wall_time_s"}


@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory):
    """A 90 s schedule: 0 -> 30 mph in 20 s, cruise, stop at 80 s, idle to 90 s."""
    path = tmp_path_factory.mktemp("cycle") / "short.csv"
    rows = ["# short test schedule", "time_s,speed_mph"]
    for t in range(91):
        v = 1.5 * t if t <= 20 else 30.0 if t <= 60 else max(0.0, 30.0 - 1.5 * (t - 60))
        rows.append(f"{t},{v:g}")
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return str(path)


def run_json(capsys, *argv):
    code = main(["run", "--vehicle", "hmmwv", *argv, "--json"])
    out, err = capsys.readouterr()
    return code, out, err


def assert_input_error(code, capsys_result, *fragments):
    out, err = capsys_result
    assert code == 2
    assert err.startswith("isasim: error:"), err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err
    return out, err


# ---------------------------------------------------------------------- run
def test_run_json_is_one_object(capsys, short_cycle):
    code, out, err = run_json(capsys, "--cycle", short_cycle)
    assert code == 0, err
    summary = json.loads(out)                 # the whole of stdout is one JSON document
    assert isinstance(summary, dict)
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["duration_s"] == pytest.approx(90.0)
    assert summary["distance_mi"] == pytest.approx(0.5, rel=0.05)
    assert summary["fuel_kg"] > 0
    assert summary["soc_initial"] is None and summary["soc_final"] is None
    assert abs(summary["energy_audit_rel_error"]) < 1e-6
    for key in SUMMARY_KEYS - {"soc_initial", "soc_final"}:
        assert type(summary[key]) is float, key


def test_run_json_packaged_cycle_and_dt(capsys):
    code, out, err = run_json(capsys, "--cycle", "nycc", "--dt", "0.02")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["cycle"] == "nycc"
    assert summary["time_step_s"] == pytest.approx(0.02)


def test_run_human_table(capsys, short_cycle):
    assert main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle]) == 0
    out, _ = capsys.readouterr()
    for label in ("fuel", "kg", "L", "MPG", "L/100 km", "mi", "km", "duration",
                  "trace error", "+/-2 mph", "energy audit", "simulation time", "kernel load"):
        assert label in out, label
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


def test_run_out_no_overwrite_then_force(capsys, short_cycle, tmp_path, monkeypatch):
    out_dir = tmp_path / "new" / "results"
    argv = ["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--out", str(out_dir)]
    assert main(argv + ["--json"]) == 0
    out, err = capsys.readouterr()
    csv_path, json_path = out_dir / "timeseries.parquet", out_dir / "summary.json"
    assert sorted(p.name for p in out_dir.iterdir()) == ["result.json", "summary.json", "timeseries.parquet"]
    assert json.loads(out) == json.loads(json_path.read_text())
    saved = isasim.Result.load(out_dir)
    assert "time_s" in saved.series and "speed_m_s" in saved.series
    assert len(saved.series["time_s"]) > 800                     # 10 Hz over 90 s
    assert isasim.io.jsonable(saved.summary()) == json.loads(out)

    # make the files recognisable and old, then try again without --force
    csv_path.write_text("old csv\n")
    json_path.write_text("{}\n")
    for p in (csv_path, json_path):
        os.utime(p, (1_000_000_000, 1_000_000_000))
    before = {p: (p.read_bytes(), p.stat().st_mtime) for p in (csv_path, json_path)}

    def no_simulation(*a, **k):
        raise AssertionError("simulated although the output files exist")
    with monkeypatch.context() as m:
        m.setattr(isasim.cli, "simulate", no_simulation)
        code = main(argv)
        _, err = assert_input_error(code, capsys.readouterr(), "already exists", "--force")
    assert err.count("\n") == 1                                 # one line
    assert str(csv_path) in err or str(json_path) in err
    assert {p: (p.read_bytes(), p.stat().st_mtime) for p in before} == before

    # only one of the two files present: still refused
    csv_path.unlink()
    assert_input_error(main(argv), capsys.readouterr(), str(json_path))
    assert not csv_path.exists() and json_path.read_text() == "{}\n"

    assert main(argv + ["--force"]) == 0
    out, err = capsys.readouterr()
    assert "fuel" in out
    assert json.loads(json_path.read_text())["fuel_kg"] > 0
    assert isasim.Result.load(out_dir).summary()["fuel_kg"] > 0
    assert json_path.stat().st_mtime > 1_000_000_000
    assert not [p for p in out_dir.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_run_unwritable_out(capsys, short_cycle, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for out in (blocker, blocker / "sub"):
        code = main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--out", str(out)])
        stdout, _ = assert_input_error(code, capsys.readouterr(), "not a directory")
        assert stdout == ""


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("vehicle,cycle,fragment", [
    ("no-such-truck", "nycc", "no-such-truck"),
    ("hmmwv", "no-such-cycle", "no-such-cycle"),
    ("hmmwv", "missing/file.csv", "missing/file.csv"),
])
def test_unknown_names(capsys, vehicle, cycle, fragment):
    code = main(["run", "--vehicle", vehicle, "--cycle", cycle])
    out, _ = assert_input_error(code, capsys.readouterr(), fragment)
    assert out == ""


def test_bad_csv(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,speed_mph\n0,0\n1,fast\n2,3\n")
    code = main(["run", "--vehicle", "hmmwv", "--cycle", str(bad), "--json"])
    out, _ = assert_input_error(code, capsys.readouterr(), str(bad), "line 3", "speed_mph")
    assert out == ""


def test_csv_columns_not_read(capsys, tmp_path):
    """A column isasim does not read is named on stderr; a grade it cannot read is an error,
    not a flat road (the review's route: grade_pct renamed to grade gave 13 % less fuel)."""
    route = "time_s,speed_mph,{}\n0,0,0\n20,30,3\n60,30,3\n80,0,0\n"
    extra, grade = tmp_path / "extra.csv", tmp_path / "grade.csv"
    extra.write_text(route.format("note"))
    grade.write_text(route.format("grade"))
    code = main(["run", "--vehicle", "hmmwv", "--cycle", str(extra), "--json"])
    err = capsys.readouterr().err
    assert code == 0 and f"isasim: warning: {extra}: line 1: column note ignored" in err
    code = main(["run", "--vehicle", "hmmwv", "--cycle", str(grade), "--json"])
    out, _ = assert_input_error(code, capsys.readouterr(), f"{grade}: line 1, column grade: expected", "grade_pct")
    assert out == ""


def test_bad_toml_key(capsys, tmp_path, short_cycle):
    bad = tmp_path / "truck.toml"
    bad.write_text('extends = "hmmwv"\n\n[body]\ndrag_aera_m2 = 3.0\n')
    code = main(["run", "--vehicle", str(bad), "--cycle", short_cycle])
    assert_input_error(code, capsys.readouterr(), str(bad), "drag_aera_m2")


def test_bad_toml_several_problems_printed_as_is(capsys, tmp_path, short_cycle):
    bad = tmp_path / "truck.toml"
    bad.write_text('extends = "hmmwv"\n\n[body]\nbogus = 1\ntest_mass_kg = -5\n')
    code = main(["run", "--vehicle", str(bad), "--cycle", short_cycle])
    _, err = assert_input_error(code, capsys.readouterr(), "2 problems", "bogus", "test_mass_kg")
    assert len(err.strip().splitlines()) == 3


def test_invalid_toml_syntax(capsys, tmp_path, short_cycle):
    bad = tmp_path / "broken.toml"
    bad.write_text('name = "x\n')
    code = main(["run", "--vehicle", str(bad), "--cycle", short_cycle])
    assert_input_error(code, capsys.readouterr(), "invalid TOML")


@pytest.mark.parametrize("dt", ["0", "-0.01", "abc", "nan", "inf", "5"])
def test_invalid_dt(capsys, short_cycle, dt, tmp_path):
    out_dir = tmp_path / "out"
    code = main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--dt", dt,
                 "--out", str(out_dir)])
    assert_input_error(code, capsys.readouterr())
    assert not out_dir.exists()


@pytest.mark.parametrize("model, dt, words", [
    ("forward", "1", "the forward model expects a time step from 1e-05 to 0.1 s"),
    ("quasi-static", "0.001", "the quasi-static model expects a time step from 0.01 to 10 s"),
])
def test_dt_out_of_range_names_the_option_and_the_model(capsys, short_cycle, model, dt, words):
    """The range error says '--dt 1', the option typed, not the API's 'dt_s = 1.0'."""
    code = main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--model", model, "--dt", dt])
    err = capsys.readouterr().err
    assert code == 2 and f"--dt {dt}: {words}" in err and "dt_s" not in err


def test_run_sample_dt_sets_the_output_interval_not_the_answer(capsys, short_cycle, tmp_path):
    code, out, err = run_json(capsys, "--cycle", short_cycle, "--sample-dt", "1", "--out", str(tmp_path / "a"))
    assert code == 0, err
    code, ref, err = run_json(capsys, "--cycle", short_cycle)
    assert code == 0, err
    assert json.loads(out)["fuel_kg"] == json.loads(ref)["fuel_kg"]
    res = isasim.Result.load(tmp_path / "a")
    assert res.meta["sample_dt_s"] == 1.0 and len(res.series["time_s"]) == 91     # 90 intervals and the end


def test_too_many_output_rows_advise_an_option_that_works(capsys, short_cycle, monkeypatch):
    """The advice of the output-row limit is an option of 'isasim run', and following it works."""
    import isasim.simulation.simulate as sim
    monkeypatch.setattr(sim, "MAX_SAMPLES", 200)          # 90 s at 0.1 s is 900 rows
    code, _, err = run_json(capsys, "--cycle", short_cycle)
    assert code == 2 and "isasim run --sample-dt 0.46" in err, err
    code, _, err = run_json(capsys, "--cycle", short_cycle, "--sample-dt", "0.46")
    assert code == 0, err


@pytest.mark.parametrize("argv, words", [
    (["--sample-dt", "abc"], "--sample-dt abc: expected an output interval in seconds, e.g. 0.1"),
    (["--sample-dt", "0"], "--sample-dt 0: expected a positive output interval in seconds, e.g. 0.1"),
    (["--sample-dt", "nan"], "--sample-dt nan: expected a positive output interval"),
    (["--sample-dt", "0.01"], "sample_dt_s = 0.01 s (isasim run --sample-dt): expected an output interval "
                              "from the time step (0.02 s) to the schedule's duration (90 s)"),
    (["--sample-dt", "1", "--model", "quasi-static"], "--sample-dt: the quasi-static model records one row "
                                                       "per time step (--dt)"),
])
def test_bad_sample_dt(capsys, short_cycle, argv, words):
    code = main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, *argv])
    assert_input_error(code, capsys.readouterr(), words)


def test_a_file_where_a_saved_directory_is_expected(capsys, tmp_path):
    path = tmp_path / "route.csv"
    path.write_text("time_s,speed_mph\n0,0\n1,0\n")
    code = main(["plot", str(path)])
    assert_input_error(code, capsys.readouterr(), f"{path}: is a file; expected a directory written by "
                       "'isasim run --out', 'isasim reproduce' or 'isasim sweep'")
    for load, words in ((isasim.Result.load, "a run directory"), (isasim.load_sweep, "a sweep directory")):
        with pytest.raises(isasim.InputError, match=f"^{path}: is a file; expected {words}"):
            load(path)


def test_usage_errors_exit_2(capsys):
    assert main([]) == 2
    assert main(["run", "--cycle", "nycc"]) == 2               # --vehicle missing
    assert main(["fly"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_unexpected_errors_propagate(monkeypatch, short_cycle):
    def boom(*a, **k):
        raise RuntimeError("a real bug")
    monkeypatch.setattr(isasim.cli, "simulate", boom)
    with pytest.raises(RuntimeError, match="a real bug"):
        main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle])


# ------------------------------------------------------------- listings, help
def test_cycles(capsys):
    assert main(["cycles"]) == 0
    out = capsys.readouterr().out
    names = [line.split()[0] for line in out.splitlines()[1:]]
    assert "paper-combined" in names and "udds" in names
    assert "1400" in out and "10.10" in out


def test_vehicles(capsys):
    assert main(["vehicles"]) == 0
    out = capsys.readouterr().out
    assert "hmmwv" in [line.split()[0] for line in out.splitlines()[1:]]


@pytest.mark.parametrize("argv", [[], ["run"], ["cycles"], ["vehicles"], ["reproduce"]])
def test_help(capsys, argv):
    assert main(argv + ["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: isasim")
    assert "example" in out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert isasim.__version__ in capsys.readouterr().out


def test_python_m_isasim_help():
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run([sys.executable, "-m", "isasim", "--help"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: isasim")
    for command in ("run", "cycles", "vehicles", "reproduce"):
        assert command in proc.stdout


# ---------------------------------------------------------------- reproduce
TABLE2_KEYS = {"conventional", "isa", "improvement_pct"}
TABLE3_KEYS = {"shutoff_pct", "regen_pct", "load_point_pct", "interaction_pct"}
TABLE3_NEW_KEYS = {"contributions_kg", "electrical_path_kg", "protocol"}


def test_reproduce(capsys, tmp_path):
    out_dir = tmp_path / "repro"
    assert main(["reproduce", "--out", str(out_dir)]) == 0
    out, err = capsys.readouterr()
    assert "Table 2" in out and "Table 3" in out
    assert "3.143" in out and "9.54" in out and "4.29 %" in out and "48 %" in out
    assert "[1/7] conventional: hmmwv on paper-combined ..." in err
    assert "[7/7]" in err and "elapsed" in err
    assert "Table 3 protocol: every hybrid case starts from the full hybrid's initial SOC" in out

    report = json.loads((out_dir / "summary.json").read_text())
    assert TABLE2_KEYS <= report["table2"].keys() and TABLE2_KEYS <= report["paper"]["table2"].keys()
    assert TABLE3_KEYS <= report["table3"].keys() and TABLE3_KEYS <= report["paper"]["table3"].keys()
    assert TABLE3_NEW_KEYS <= report["table3"].keys()
    assert set(report["table3"]["contributions_kg"]) == {"shutoff", "regen", "load_point"}
    assert {"soc_initial", "soc_final", "charge_balance"} <= report["table2"]["isa"].keys()
    assert report["paper"]["table2"]["conventional"] == {"fuel_kg": 3.143, "mpg": 9.54}
    assert report["paper"]["table2"]["isa"] == {"fuel_kg": 3.025, "mpg": 9.95}
    for key in ("conventional", "isa"):
        row, run = report["table2"][key], report["runs"][key]
        assert {"fuel_kg", "mpg"} <= set(row)
        assert SUMMARY_KEYS <= run.keys()
        assert row["fuel_kg"] == run["fuel_kg"] and row["mpg"] == run["mpg"]
        assert isasim.Result.load(out_dir / "runs" / key).summary()["fuel_kg"] == run["fuel_kg"]
    assert report["runs"]["isa"]["vehicle"] == "hmmwv-isa"
    balance = report["runs"]["isa"]["charge_balance"]
    assert "initial SOC searched inside" in balance or ("J1711" in balance and "because" in balance)
    assert report["table2"]["isa"]["charge_balance"] == balance
    t3 = report["table3"]
    shares = t3["shutoff_pct"] + t3["regen_pct"] + t3["load_point_pct"]
    assert shares == pytest.approx(100.0)
    assert report["table2"]["improvement_pct"] == pytest.approx(
        100 * (report["runs"]["isa"]["mpg"] / report["runs"]["conventional"]["mpg"] - 1))

    mtimes = {p: p.stat().st_mtime_ns for p in out_dir.iterdir()}
    assert_input_error(main(["reproduce", "--out", str(out_dir)]), capsys.readouterr(),
                       "already exists")
    assert {p: p.stat().st_mtime_ns for p in out_dir.iterdir()} == mtimes


def test_reproduce_help_gives_the_measured_cost_of_optimal(capsys):
    """`reproduce --help` gave --optimal "0.2 s warm" (the one-state DP's figure; the default two-state DP
    alone solves paper-combined in 1.5 s, and the step measured 3.0-5.2 s here): the warm figure it gives is at
    least the DP's own benchmarked solve, and the help's words are those of docs/OPTIMAL.md."""
    import re
    assert main(["reproduce", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    said = re.search(r"--optimal also .*?\(([^()]*)\)", text).group(1)
    warm = re.search(r"([0-9.]+)(?:-[0-9.]+)? s (?:more )?warm", said)
    docs = " ".join((Path(__file__).resolve().parents[1] / "docs" / "OPTIMAL.md").read_text().split())
    dp_solve = float(re.search(r"solves in \*\*([0-9.]+) / ([0-9.]+) s\*\*", docs).group(1))
    assert warm and float(warm.group(1)) >= dp_solve, (said, dp_solve)
    assert said.split(": docs/")[0] in docs, said


def test_reproduce_force_and_default_dir(capsys, tmp_path, monkeypatch):
    """--force overwrites; the default directory is ./isasim-out (simulation stubbed out)."""
    calls = []
    runs = {"conventional": {"fuel_kg": 3.0, "mpg": 10.0}, "isa": {"fuel_kg": 2.9, "mpg": 10.5},
            "no_shutoff": {"fuel_kg": 2.95}, "no_regen": {"fuel_kg": 2.92}, "no_load_point": {"fuel_kg": 2.93}}

    def fake_reproduce(out_dir, force, optimal=False):
        calls.append((out_dir, force) + ((True,) if optimal else ()))
        return {"table2": isasim.reproduce.table2(runs), "table3": isasim.reproduce.table3(runs),
                "paper": isasim.reproduce.PAPER, "runs": {}, "figures": {}, "report_html": None}
    monkeypatch.setattr(isasim.cli, "reproduce", fake_reproduce)
    assert main(["reproduce"]) == 0
    assert main(["reproduce", "--out", str(tmp_path), "--force"]) == 0
    assert calls == [("isasim-out", False), (str(tmp_path), True)]
    assert main(["reproduce", "--out", str(tmp_path), "--force", "--optimal"]) == 0
    assert calls[-1] == (str(tmp_path), True, True)
    out = capsys.readouterr().out
    assert "5.00 %" in out                                       # 10.5 vs 10.0 MPG
    assert "50 %" in out and "20 %" in out and "30 %" in out      # 0.05 : 0.02 : 0.03 kg
    assert "+0 %" in out or "-0 %" in out                        # additive: no interaction


def test_reproduce_function_force(tmp_path, monkeypatch):
    monkeypatch.setattr(isasim.reproduce, "CYCLE", "nycc")       # a short schedule keeps this quick
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(isasim.InputError, match="already exists"):
        isasim.reproduce.reproduce(tmp_path, False, figures=False, log=lambda text: None)
    assert (tmp_path / "summary.json").read_text() == "{}"
    report = isasim.reproduce.reproduce(tmp_path, True, figures=False, log=lambda text: None)
    assert json.loads((tmp_path / "summary.json").read_text()) == report
    assert report["cycle"] == "nycc"
    assert report["figures"] == {} and report["report_html"] is None and not (tmp_path / "figures").exists()


# ---------------------------------------------------------------- hybrid options of run
def test_run_charge_balance_of_ecms_searches_its_equivalence_factor(capsys):
    """A review found `run --strategy ecms --charge-balance` correcting ECMS at about twice the truck's own
    rate (its run drains the same energy from any initial SOC, so neither the initial-SOC search nor the
    two-run line has anything to find, and the efficiency conversion counted the motoring losses): ECMS
    came out the worst strategy in `run` and the best in `isasim optimal`.  Without --ecms-s the balance is
    ECMS's own, the equivalence factor searched as `isasim optimal` does; with --ecms-s the run keeps its
    factor and is corrected at the truck's own rate."""
    from isasim.simulation.charge_balance import find_sustaining_s
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "udds", "--strategy", "ecms", "--charge-balance",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["charge_balance"].startswith("equivalence factor searched from the initial SOC 0.5")
    assert abs(s["soc_final"] - s["soc_initial"]) <= 0.002
    found = find_sustaining_s("hmmwv-isa", "udds")
    assert s["fuel_kg"] == found.result.summary()["fuel_kg"]
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "udds", "--strategy", "ecms", "--ecms-s", "2.5",
                 "--charge-balance", "--json"]) == 0
    fixed = json.loads(capsys.readouterr().out)
    assert "at the truck's own rate" in fixed["charge_balance"]
    assert fixed["fuel_kg"] == pytest.approx(s["fuel_kg"], rel=0.005)      # the two balances agree within 0.5 %
    # the searched s from another initial SOC (it was refused: "--initial-soc and --charge-balance exclude ...")
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "udds", "--strategy", "ecms", "--charge-balance",
                 "--initial-soc", "0.8", "--json"]) == 0
    high = json.loads(capsys.readouterr().out)
    assert high["soc_initial"] == 0.8 and abs(high["soc_final"] - 0.8) <= 0.002


def test_run_hybrid_options(capsys):
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--json", "--no-shutoff",
                 "--initial-soc", "0.6"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["soc_initial"] == 0.6 and s["engine_off_time_s"] == 0.0 and s["engine_starts"] == 0
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--charge-balance"]) == 0
    out = capsys.readouterr().out
    assert "charge balance:" in out and "engine off" in out
    # what the regeneration row counts (with --no-regen --no-load-point the alternator's braking work is there)
    assert next(line for line in out.splitlines() if line.startswith("regeneration")).endswith(
        "kJ (generated while braking, unfuelled)")
    soc_row = next(line for line in out.splitlines() if line.startswith("state of charge"))
    assert soc_row.endswith("(fraction)")                    # every number printed carries its unit
    # the simulation time is one run's; the balance's runs are counted and timed on their own row
    assert "s (wall, the compiled loop, of the run shown)" in out
    row = next(line for line in out.splitlines() if line.startswith("charge balance runs"))
    runs = int(row.split("all ")[1].split(" simulations")[0])
    assert runs >= 2 and float(row.split()[3]) > 0


@pytest.mark.parametrize("argv, words", [
    (["--vehicle", "hmmwv", "--no-regen"], "--no-regen: needs a hybrid vehicle (one with an ISA, e.g. hmmwv-isa); "
                                           "hmmwv has none"),
    (["--vehicle", "hmmwv", "--strategy", "ecms", "--initial-soc", "0.6"], "--strategy, --initial-soc: need a hybrid"),
    (["--vehicle", "hmmwv-isa", "--model", "quasi-static", "--no-shutoff"],
     "runs the hybrid with the ISA idle (zero torque): --no-shutoff and the other"),
    (["--vehicle", "hmmwv-isa", "--initial-soc", "0.5", "--charge-balance"], "exclude each other"),
])
def test_run_hybrid_options_bad_input(capsys, argv, words):
    assert_input_error(main(["run", "--cycle", "nycc", *argv]), capsys.readouterr(), words)


def test_run_initial_soc_out_of_range(capsys):
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--initial-soc", "1.5"]) == 2
    err = capsys.readouterr().err
    assert "fraction from 0 to 1" in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["-1", "1e9", "abc"])
def test_ecms_s_out_of_range_is_a_usage_error_naming_the_option(capsys, value):
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--strategy", "ecms", "--ecms-s", value]) == 2
    err = capsys.readouterr().err
    assert "argument --ecms-s: expected an equivalence factor from 0 to 100" in err and "EcmsStrategy" not in err


def test_run_initial_soc_outside_the_window_names_the_option(capsys):
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--initial-soc", "0.95"]) == 2
    err = capsys.readouterr().err
    assert "--initial-soc 0.95: expected a fraction inside hmmwv-isa's SOC window [0.35, 0.85]" in err
    assert "initial_soc =" not in err


def test_map_json_has_the_island_and_the_full_load_curve(capsys, hmmwv):
    assert main(["map", "--vehicle", "hmmwv", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert set(m) >= {"speed_rpm", "torque_Nm", "bsfc_g_kWh", "full_load_Nm", "min_bsfc_g_kWh", "min_at"}
    assert len(m["bsfc_g_kWh"]) == len(m["torque_Nm"]) and len(m["bsfc_g_kWh"][0]) == len(m["speed_rpm"])
    assert 1400 <= m["min_at"]["speed_rpm"] <= 2200 and 0.65 <= m["min_at"]["load_fraction"] <= 0.9
    flat = [b for row in m["bsfc_g_kWh"] for b in row if b is not None]
    assert m["min_bsfc_g_kWh"] == min(flat)
    # null exactly above the full-load curve
    for j, t_full in enumerate(m["full_load_Nm"]):
        for i, t in enumerate(m["torque_Nm"]):
            assert (m["bsfc_g_kWh"][i][j] is None) == (t > t_full)


def test_map_table_headings_carry_units(capsys):
    assert main(["map", "--vehicle", "hmmwv"]) == 0
    heading = capsys.readouterr().out.splitlines()[1]
    assert heading.split("  ")[-1].strip() == "BSFC at full load [g/kWh]"
    assert all("[" in cell for cell in heading.split("  ") if cell.strip())


def test_map_out_writes_json_and_fig1_and_never_overwrites(capsys, tmp_path):
    out = tmp_path / "m"
    assert main(["map", "--vehicle", "hmmwv-isa", "--out", str(out)]) == 0
    assert "minimum BSFC" in capsys.readouterr().out
    for name in ("map.json", "figures/fig1_bsfc_map.png", "figures/fig1_bsfc_map.svg"):
        assert (out / name).stat().st_size > 0
    before = (out / "map.json").read_bytes()
    assert main(["map", "--vehicle", "hmmwv-isa", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "map.json").read_bytes() == before
    assert main(["map", "--vehicle", "hmmwv", "--out", str(out), "--force"]) == 0    # replaced as a whole
    assert json.loads((out / "map.json").read_text())["vehicle"] == "hmmwv"


def test_force_says_it_replaces_the_whole_directory(capsys, short_cycle, tmp_path):
    """--force replaces --out as a whole (docs/OUTPUT.md section 2): a map written over a saved run
    leaves no run files.  The help of each command with --out and the refusal without --force say so
    (they said "overwrite existing files in --out")."""
    out = tmp_path / "o"
    assert main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["map", "--vehicle", "hmmwv", "--out", str(out)]) == 2
    assert f"to replace {out} as a whole" in capsys.readouterr().err
    assert main(["map", "--vehicle", "hmmwv", "--out", str(out), "--force"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["figures", "map.json"]
    for command in ("run", "map", "optimal", "reproduce"):
        assert main([command, "--help"]) == 0
        assert "the whole directory" in " ".join(capsys.readouterr().out.split()), command


# ---------------------------------------------------------------- --force and files isasim did not write
FOREIGN = b"mine, not isasim's\n"


def tree(directory):
    """Every file and folder below ``directory``: relative path -> bytes (None for a folder)."""
    return {p.relative_to(directory).as_posix(): None if p.is_dir() else p.read_bytes()
            for p in sorted(Path(directory).rglob("*"))}


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory, short_cycle):
    """A saved run of the 90 s schedule (isasim run --out): its three files."""
    out = tmp_path_factory.mktemp("saved") / "run"
    assert main(["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--out", str(out)]) == 0
    return out


def output_with(tmp_path, saved_run, foreign):
    """An output directory of isasim's files (a run at the top and in runs/isa/, figure files in both
    figures/ folders) with the file ``foreign`` written below it (its folders made as needed)."""
    import shutil
    out = tmp_path / "o"
    shutil.copytree(saved_run, out)
    shutil.copytree(saved_run, out / "runs" / "isa")
    for figures in (out / "figures", out / "runs" / "isa" / "figures"):
        figures.mkdir()
        (figures / "fig09_speed.png").write_bytes(b"png")
        (figures / "fig09_speed.svg").write_bytes(b"svg")
    (out / foreign).parent.mkdir(parents=True, exist_ok=True)
    (out / foreign).write_bytes(FOREIGN)
    return out


# (the foreign file written, the path the refusal names: its first entry isasim does not write)
FOREIGN_CASES = [("figures/notes.txt", "figures/notes.txt"),          # the reviewer's case
                 ("figures/x.png/notes.txt", "figures/x.png"),        # a folder named like a figure
                 ("runs/isa/notes.txt", "runs/isa/notes.txt"),        # reproduce's runs/<run>/
                 ("runs/isa/figures/a/b/notes.txt", "runs/isa/figures/a"),
                 ("runs/notes.txt", "runs/notes.txt")]                # a file where a run's folder goes


@pytest.mark.parametrize("command, foreign, named",   # plot replaces figures/: only what is below it counts
                         [(c, f, n) for f, n in FOREIGN_CASES for c in ("run", "map", "optimal", "reproduce", "plot")
                          if c != "plot" or f.startswith("figures/")])
def test_force_refuses_a_foreign_file_below_the_top(capsys, short_cycle, saved_run, tmp_path, monkeypatch,
                                                    command, foreign, named):
    """--force replaced a directory whose top held only isasim's names, whatever they held: `run --plot`,
    a notes.txt put into figures/, then `run --force` removed notes.txt (the check listed the top level
    only).  Every command with --force refuses, naming the first foreign path, and changes nothing."""
    out = output_with(tmp_path, saved_run, foreign)
    before = tree(out)

    def no_work(*args, **kwargs):
        raise AssertionError("worked although --out holds a foreign file")
    monkeypatch.setattr(isasim.reproduce, "simulate_runs", no_work)
    monkeypatch.setattr(isasim.cli, "simulate", no_work)
    checked, shown = out, named
    argv = {"run": ["run", "--vehicle", "hmmwv", "--cycle", short_cycle, "--out", str(out)],
            "map": ["map", "--vehicle", "hmmwv", "--out", str(out)],
            "optimal": ["optimal", "--vehicle", "hmmwv-isa", "--cycle", short_cycle, "--out", str(out)],
            "reproduce": ["reproduce", "--out", str(out)],
            "plot": ["plot", str(out)]}[command]
    if command == "plot":
        checked, shown = out / "figures", named.removeprefix("figures/")
    _, err = assert_input_error(main(argv + ["--force"]), capsys.readouterr(),
                                f"{checked}: holds {shown}, which is not part of", "nothing was changed")
    assert err.count("\n") == 1
    assert tree(out) == before and (out / foreign).read_bytes() == FOREIGN
    assert sorted(os.listdir(tmp_path)) == ["o"]                  # no staging directory left


def test_force_still_replaces_isasim_output_in_subdirectories(capsys, saved_run, tmp_path, monkeypatch):
    """What isasim writes below the top (figure files, a run in runs/<run>/ with its own figures) is
    still replaced as a whole: by run --force, and by reproduce --force (a short schedule, no figures)."""
    monkeypatch.setattr(isasim.reproduce, "CYCLE", "nycc")
    out = output_with(tmp_path, saved_run, "runs/isa/figures/fig10_power.png")
    assert main(["run", "--vehicle", "hmmwv", "--cycle", "nycc", "--out", str(out), "--force"]) == 0
    assert sorted(os.listdir(out)) == ["result.json", "summary.json", "timeseries.parquet"]
    out = output_with(tmp_path / "again", saved_run, "figures/fig10_power.svg")
    report = isasim.reproduce.reproduce(out, True, figures=False, log=lambda text: None)
    assert sorted(os.listdir(out)) == ["runs", "summary.json"] and report["cycle"] == "nycc"
    assert not (out / "runs" / "isa" / "figures").exists()


def test_run_plot_then_a_note_in_figures_then_force(capsys, tmp_path):
    """The reviewer's steps: the note in figures/ survives `run --force` byte for byte; removed, the
    directory is replaced."""
    out = tmp_path / "runC"
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--out", str(out), "--plot"]) == 0
    (out / "figures" / "notes.txt").write_bytes(FOREIGN)
    before = tree(out)
    capsys.readouterr()
    argv = ["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--dt", "0.05", "--out", str(out), "--force"]
    assert_input_error(main(argv), capsys.readouterr(), f"{out}: holds figures/notes.txt, which is not part of")
    assert tree(out) == before
    (out / "figures" / "notes.txt").unlink()
    assert main(argv) == 0
    assert sorted(os.listdir(out)) == ["result.json", "summary.json", "timeseries.parquet"]


def test_a_closed_pipe_is_not_a_traceback():
    """`isasim map --json | head -c 20`: the reader stops early; no BrokenPipeError traceback."""
    proc = subprocess.run(f"{sys.executable} -m isasim map --vehicle hmmwv --json | head -c 20",
                          shell=True, capture_output=True, text=True, timeout=120)
    assert proc.stdout.startswith('{"vehicle"')
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr
