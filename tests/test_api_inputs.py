"""Issue 9, "API inputs": bad values given in code are one-line InputErrors, never a traceback
or a silent wrong answer.  One test per reproducer, plus a hypothesis fuzz over Cycle values."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import isasim
from isasim.cli import build_parser, main
from isasim.cycles import MAX_GRADE_RAD, MAX_SPEED_M_S, Cycle, load_cycle
from isasim.errors import InputError
from isasim.simulation.charge_balance import _j1711_correction
from isasim.simulation.result import trace_errors
from isasim.simulation.simulate import MAX_SAMPLES, MAX_STEPS
from isasim.units import MPH_TO_M_S

NAN, INF = float("nan"), float("inf")
#: A short schedule at rest (10 s): cheap to simulate.
SHORT = Cycle("short", [0.0, 10.0], [0.0, 0.0])


def one_line_error(fn, *parts):
    """``fn()`` raises an InputError of one line that names each of ``parts``."""
    with pytest.raises(InputError) as info:
        fn()
    msg = str(info.value)
    assert "\n" not in msg, msg
    for part in parts:
        assert part in msg, msg
    return msg


# ------------------------------------------------------------------ Cycle values
@pytest.mark.parametrize("time, speed, grade, parts", [
    ([0, 1, 2, 3], [0, NAN, 1, 0], None, ("speed_m_s[1]", "finite")),
    ([0, 1, 2, 3], [0, INF, 1, 0], None, ("speed_m_s[1]", "finite")),
    ([0, NAN, 2], [0, 1, 0], None, ("time_s[1]", "finite")),
    ([0, 1, 2], [0, 1, 0], [0, NAN, 0], ("grade_rad[1]", "finite")),
    ([0, 1, 2], [0, -1, 0], None, ("speed_m_s[1]", "speed >= 0")),
    ([0, 2, 1], [0, 1, 0], None, ("time_s[2]", "strictly increasing", "after 2.0")),
    ([0, 1, 1], [0, 1, 0], None, ("time_s[2]", "strictly increasing")),
    ([0, 1, 2], [0, 1e4, 0], None, ("speed_m_s[1]", "speed <= 100 m/s")),
    ([0, 1, 2], [0, 1, 0], [0, 10, 0], ("grade_rad[1]", "60 %")),
    ([0, 1], ["a", 0], None, ("speed_m_s", "array of numbers")),
])
def test_cycle_applies_the_loader_rules(time, speed, grade, parts):
    one_line_error(lambda: Cycle("x", time, speed, grade), "cycle 'x'", *parts)


def test_cycle_limits_are_the_loaders(tmp_path):
    """The same edge values are accepted by both and the first one past them refused by both."""
    assert Cycle("x", [0, 1], [0, MAX_SPEED_M_S], [0, MAX_GRADE_RAD]).speed_m_s[1] == MAX_SPEED_M_S
    p = tmp_path / "edge.csv"
    p.write_text("time_s,speed_m_s,grade_pct\n0,0,0\n1,100,60\n2,100,-60\n")
    assert load_cycle(p).grade_rad[1] == pytest.approx(MAX_GRADE_RAD)
    one_line_error(lambda: Cycle("x", [0, 1], [0, np.nextafter(MAX_SPEED_M_S, 1e9)]), "speed_m_s[1]")


def test_cycle_checked_after_replace():
    udds = load_cycle("udds")
    one_line_error(lambda: dataclasses.replace(udds, speed_m_s=-udds.speed_m_s), "cycle 'udds'", "speed_m_s[")
    one_line_error(lambda: dataclasses.replace(udds, time_s=udds.time_s[::-1].copy()), "time_s[1]")
    assert dataclasses.replace(udds, name="copy").name == "copy"


def test_cycle_name_must_be_a_string():
    one_line_error(lambda: Cycle(None, [0, 1], [0, 0]), "cycle name", "string")


def test_nan_schedule_no_longer_gives_nan_fuel():
    one_line_error(lambda: isasim.simulate("hmmwv", isasim.Cycle("x", [0, 1, 2, 3], [0, NAN, 1, 0])),
                   "speed_m_s[1]")


# a random array that may hold NaN, inf, negative, huge or repeated values
_values = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.floats(-1.0, 30.0), st.sampled_from([0.0, -0.0, 1.0, 2.0, 5.0]))


def _arrays(n, clean, wild_share=st.booleans()):
    """Lists of length ``n``: from ``clean`` values, or (half the time) with wild values mixed in."""
    return wild_share.flatmap(lambda wild: st.lists(st.one_of(clean, _values) if wild else clean,
                                                    min_size=n, max_size=n))


@settings(max_examples=60, deadline=None)
@given(data=st.data(), n=st.integers(0, 6))
def test_fuzz_cycle_values(data, n):
    """Construction raises InputError, or the Cycle simulates with finite summary numbers."""
    time = data.draw(st.one_of(
        st.lists(_values, min_size=n, max_size=n),
        _arrays(n, st.floats(0.5, 3.0)).map(lambda d: list(np.cumsum(d))),
    ), label="time")
    speed = data.draw(_arrays(n, st.floats(0.0, 30.0)).map(lambda v: [0.0] + v[1:]), label="speed")
    grade = data.draw(st.one_of(st.none(), _arrays(n, st.floats(-0.6, 0.6))), label="grade")
    try:
        cyc = Cycle("fuzz", time, speed, grade)
    except InputError:
        return
    assert np.all(np.isfinite(cyc.time_s)) and np.all(np.diff(cyc.time_s) > 0)
    # a short schedule: keep the first few seconds
    keep = cyc.time_s <= cyc.time_s[0] + 6.0
    if keep.sum() < 2:
        keep[:2] = True
    cyc = dataclasses.replace(cyc, time_s=cyc.time_s[keep], speed_m_s=cyc.speed_m_s[keep],
                              grade_rad=cyc.grade_rad[keep])
    try:
        res = isasim.simulate("hmmwv", cyc)
    except InputError:
        return      # e.g. a schedule that does not start at rest, or is shorter than one step
    for key, value in res.summary().items():
        if isinstance(value, float):
            assert math.isfinite(value), (key, value)


# ------------------------------------------------------------------ simulate() arguments
def test_strategy_by_name():
    assert isasim.simulate("hmmwv-isa", SHORT, "paper").meta["strategy"]["strategy"] == "paper"
    assert isasim.simulate("hmmwv", SHORT, "none").summary()["fuel_kg"] > 0
    one_line_error(lambda: isasim.simulate("hmmwv-isa", SHORT, "papr"), "'papr'", "'paper'", "'none'")
    one_line_error(lambda: isasim.simulate("hmmwv", SHORT, "paper"), "needs a vehicle with an ISA")
    one_line_error(lambda: isasim.simulate("hmmwv-isa", SHORT, 42), "strategy 42 lacks")


@pytest.mark.parametrize("kwargs, parts", [
    ({"dt_s": "0.02"}, ("dt_s", "expected a number", "str")),
    ({"dt_s": NAN}, ("dt_s", "finite")),
    ({"dt_s": INF}, ("dt_s", "finite")),
    ({"dt_s": 0.5}, ("dt_s", "1e-05 to 0.1")),
    ({"dt_s": True}, ("dt_s", "bool")),
    ({"sample_dt_s": 0}, ("sample_dt_s", "from the time step")),
    ({"sample_dt_s": -1}, ("sample_dt_s", "from the time step")),
    ({"sample_dt_s": 0.01}, ("sample_dt_s", "from the time step")),
    ({"sample_dt_s": 1e6}, ("sample_dt_s = 1e+06 s", "lasts 10 s, shorter than one output interval")),
    ({"sample_dt_s": NAN}, ("sample_dt_s", "finite")),
    ({"sample_dt_s": None}, ("sample_dt_s", "expected a number")),
])
def test_simulate_argument_types_and_ranges(kwargs, parts):
    one_line_error(lambda: isasim.simulate("hmmwv", SHORT, **kwargs), *parts)


@pytest.mark.parametrize("end", [1e300, 1e9, 1e7])
def test_schedule_length_is_bounded(end):
    one_line_error(lambda: isasim.simulate("hmmwv", Cycle("long", [0, end], [0, 0])),
                   "cycle long", f"{MAX_STEPS:,} steps")


def test_schedule_shorter_than_one_step():
    one_line_error(lambda: isasim.simulate("hmmwv", Cycle("blip", [0, 0.01], [0, 0])), "shorter than one time step")


def test_schedule_shorter_than_one_output_interval():
    """0.05 s at the default 0.02 s step: longer than a step, shorter than the 0.1 s output interval."""
    one_line_error(lambda: isasim.simulate("hmmwv", Cycle("tiny", [0, 0.05], [0, 0])),
                   "cycle tiny: lasts 0.05 s, shorter than one output interval (sample_dt_s = 0.1 s, "
                   "isasim run --sample-dt)")


def test_output_rows_are_bounded():
    gap = Cycle("gap", [0, 100_000], [0, 0])
    one_line_error(lambda: isasim.simulate("hmmwv", gap), f"{MAX_SAMPLES:,}", "sample_dt_s >= 0.2")


def test_sample_dt_equal_to_the_duration_is_accepted():
    res = isasim.simulate("hmmwv", SHORT, sample_dt_s=10.0)
    assert res.meta["sample_dt_s"] == 10.0 and len(res.series["time_s"]) >= 1


# ------------------------------------------------------------------ initial SOC
@pytest.mark.parametrize("soc", [0.0, 1.0, 0.3, 0.9])
def test_initial_soc_outside_the_window(soc):
    one_line_error(lambda: isasim.simulate("hmmwv-isa", SHORT, initial_soc=soc),
                   "initial_soc", "SOC window [0.35, 0.85]")


def test_initial_soc_must_be_a_number():
    one_line_error(lambda: isasim.simulate("hmmwv-isa", SHORT, initial_soc="0.6"), "initial_soc", "str")


def test_initial_soc_edges_of_the_window_are_accepted_in_both():
    veh = isasim.load_vehicle("hmmwv-isa")
    assert isasim.simulate(veh, SHORT, initial_soc=0.35).initial_state["soc"] == 0.35
    assert veh.modified({"battery": {"initial_soc": 0.85}}).initial_soc == 0.85
    one_line_error(lambda: veh.modified({"battery": {"initial_soc": 0.9}}), "initial_soc", "[soc_min, soc_max]")


def test_charge_balance_note_names_the_given_soc():
    assert isasim.simulate("hmmwv-isa", SHORT, initial_soc=0.6).summary()["charge_balance"] == \
        "none (initial SOC given: 0.6)"
    assert isasim.simulate("hmmwv-isa", SHORT).summary()["charge_balance"] == \
        "none (initial SOC from the vehicle file)"


def test_cli_initial_soc_follows_the_window(capsys):
    assert main(["run", "--vehicle", "hmmwv-isa", "--cycle", "nycc", "--initial-soc", "0.0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("isasim: error: --initial-soc 0: ") and "SOC window" in err and err.count("\n") == 1


# ------------------------------------------------------------------ Vehicle.modified
def test_modified_none():
    one_line_error(lambda: isasim.load_vehicle("hmmwv").modified(None), "modified", "expected a dict", "NoneType")


def test_modified_extends():
    one_line_error(lambda: isasim.load_vehicle("hmmwv").modified({"extends": "hmmwv-isa"}), "'extends'",
                   "load_vehicle('hmmwv-isa')")


# ------------------------------------------------------------------ charge balance
def test_charge_balance_when_the_engine_does_no_work():
    """3 modules: the engine never restarts; the J1711 fallback used to divide by zero fuel
    (or read 0 kg off a flat line while the pack gave up 3 MJ)."""
    import dataclasses
    base = isasim.load_vehicle("hmmwv-isa")      # a 3-module pack is refused on load (it cannot crank): build it
    veh = dataclasses.replace(base, battery=base.battery._replace(n_modules=3.0))
    one_line_error(lambda: _j1711_correction(veh, "udds", None, 0), "charge balance", "no net brake work",
                   "does not sustain its charge")


# ------------------------------------------------------------------ trace error
def test_trace_max_error_on_a_square_wave():
    t = np.arange(0.0, 20.0, 0.1)
    ref = np.where((t // 2) % 2 == 1, 10.0, 0.0) * MPH_TO_M_S
    act = np.clip(ref, 0, 1.5 * MPH_TO_M_S)
    _, _, worst = trace_errors(t, ref, act)
    assert worst == pytest.approx(8.5)


def test_trace_max_error_in_the_summary(paper_run):
    s = paper_run.summary()
    err = np.abs(paper_run.series["speed_m_s"] - paper_run.series["schedule_speed_m_s"]) / MPH_TO_M_S
    assert s["trace_max_error_mph"] == pytest.approx(err.max())
    assert s["trace_max_error_mph"] >= s["trace_rms_error_mph"]


# ------------------------------------------------------------------ CLI
def test_dt_range_in_help():
    help_text = build_parser()._subparsers._group_actions[0].choices["run"].format_help()
    assert "from 1e-05 to 0.1" in help_text


def test_cycle_directory(tmp_path, capsys):
    assert main(["run", "--vehicle", "hmmwv", "--cycle", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_cycle_empty(capsys):
    assert main(["run", "--vehicle", "hmmwv", "--cycle", ""]) == 2
    err = capsys.readouterr().err
    assert "empty cycle name" in err and "udds" in err and "'.'" not in err


@pytest.mark.parametrize("name", ["", "  "])
def test_vehicle_empty(capsys, name):
    assert main(["run", "--vehicle", name, "--cycle", "udds"]) == 2
    err = capsys.readouterr().err
    assert f"empty vehicle name {name!r}: expected one of hmmwv" in err and "directory" not in err, err


def test_a_packaged_vehicle_name_with_spaces_or_capitals_is_that_vehicle():
    """As a packaged schedule's name is (' UDDS '): ' hmmwv-isa ' said 'no such file'."""
    assert isasim.load_vehicle(" HMMWV-isa ").name == isasim.load_vehicle("hmmwv-isa").name == "hmmwv-isa"
    assert isasim.load_cycle(" UDDS ").name == "udds"


def test_a_converter_too_stiff_for_the_time_step_is_refused():
    """capacity_factor_scale 0.06 made the explicit crank step unstable (crank speed 2.5e10 rad/s,
    pack at -147 V per module in an invalid run): refused before any work, naming the key and the
    bound; just inside the bound the run is stable and its books close."""
    hyb = isasim.load_vehicle("hmmwv-isa")
    one_line_error(lambda: isasim.simulate(hyb.modified({"torque_converter": {"capacity_factor_scale": 0.06}}),
                                           "nycc"),
                   "capacity_factor_scale = 0.06", "too stiff for the time step", "dt_s <=")
    res = isasim.simulate(hyb.modified({"torque_converter": {"capacity_factor_scale": 0.24}}), "nycc")
    assert abs(res.summary()["energy_audit_rel_error"]) < 1e-9 and not res.summary()["invalid"]


def test_a_lockup_clutch_beyond_its_range_is_refused_and_the_top_of_it_stays_in_the_envelope():
    """The vehicle-key fuzz found lock-up capacity 77475 N*m ramped in 31 ms: the slipping clutch drove
    the crank through the turbine speed to a stop in one step and the pack charged 5 A past its
    envelope.  Refused now (at most 20 kN*m); at the top of the range the run stays inside it."""
    import test_fuzz_vehicle as fuzz
    hyb = isasim.load_vehicle("hmmwv-isa")
    one_line_error(lambda: hyb.modified({"torque_converter": {"lockup_torque_Nm": 77475.0}}),
                   "lockup_torque_Nm = 77475", "from 0 to 20000")
    for engage in (0.01, 0.03125):
        res = isasim.simulate(hyb.modified({"torque_converter": {"lockup_torque_Nm": 2e4,
                                                                 "lockup_engage_s": engage}}), fuzz.RAMP)
        assert not res.summary()["invalid"]
        fuzz.check_envelope(res)
