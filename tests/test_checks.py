"""Physical checks of a finished run: warnings in the summary and on stderr, exit 3 when invalid."""
import numpy as np
import pytest

import isasim
from isasim.cli import EXIT_INVALID, main
from isasim.units import MPH_TO_M_S


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("vehicle", ["hmmwv", "hmmwv-isa"])
def test_standard_runs_carry_no_warning(vehicle):
    for cycle in ("udds", "nycc", "us06"):
        s = isasim.simulate(vehicle, cycle).summary()
        assert s["warnings"] == [] and s["invalid"] == [], (cycle, s["warnings"], s["invalid"])


@pytest.mark.parametrize("modules", [1, 2, 5])
def test_a_pack_too_small_to_crank_the_engine_is_refused(tmp_path, capsys, modules):
    path = write(tmp_path, "small.toml", f'extends = "hmmwv-isa"\n[battery]\nmodules = {modules}\n')
    assert main(["run", "--vehicle", path, "--cycle", "nycc"]) == 2
    err = capsys.readouterr().err
    assert f"[battery] modules = {modules}: the pack gives" in err and "expected at least 7 modules" in err


@pytest.mark.parametrize("changes", [{"accessories": {"electrical_kW": 15.0}}, {"battery": {"modules": 8}}])
def test_the_pack_stays_in_its_envelope_and_records_what_it_could_not_give(changes):
    """A load beyond the pack (15 kW) or a pack at the edge of what can crank (8 modules): SOC stays in
    [0, 1], the module voltage inside its limits, the books close, and the shortfall is recorded, not
    invented; it is warned about where it is more than 1 % of the load (the 15 kW load, 72 %; the
    8-module pack's 0.02 % is the cranking artefact test_a_cranking_shortfall_is_first_order_in_dt
    shows)."""
    veh = isasim.load_vehicle("hmmwv-isa").modified(changes)
    res = isasim.simulate(veh, "paper-combined")
    s, bat = res.summary(), veh.battery
    v = res.series["battery_voltage_V"] / bat.n_modules
    assert -1e-9 <= s["soc_min"] and s["soc_max"] <= 1.0
    assert v.min() >= bat.v_min_module_V - 0.05 and v.max() <= bat.v_max_module_V + 0.05
    assert abs(s["energy_audit_rel_error"]) < 1e-4
    assert res.totals["electrical_shortfall_J"] > 0.0
    warned = any("could not carry the electrical load" in w for w in s["warnings"])
    asked = res.totals["electrical_shortfall_J"] + res.totals["electrical_accessory_J"]
    assert warned == (res.totals["electrical_shortfall_J"] > 0.01 * asked) and s["invalid"] == []
    assert warned == ("electrical_kW" in changes.get("accessories", {}))


@pytest.mark.parametrize("vehicle", ["ram1500-ecodiesel-isa", "colorado-duramax-isa"])
def test_a_cranking_shortfall_is_first_order_in_dt(vehicle):
    """The 48 V trucks' packs leave a little of the electrical load undelivered while the ISA cranks
    (its torque held to the pack's envelope at the step's starting speed, its power drawn at the
    step's mean speed): it halves with dt, so the continuous model has none, and it is not warned
    about.  nycc: the most starts per second of the packaged schedules, the largest share (0.12 %)."""
    veh, cyc = isasim.load_vehicle(vehicle), isasim.load_cycle("nycc")
    runs = [isasim.simulate(veh, cyc, dt_s=dt) for dt in (0.02, 0.01)]
    short = [r.totals["electrical_shortfall_J"] for r in runs]
    assert short[0] > 0.0 and 1.8 < short[0] / short[1] < 2.2
    for r in runs:
        assert r.totals["engine_starts"] == runs[0].totals["engine_starts"] > 0
        assert not any("could not carry" in w for w in r.summary()["warnings"])


def test_an_isa_too_weak_to_crank_is_refused(tmp_path, capsys):
    path = write(tmp_path, "weak.toml", 'extends = "hmmwv-isa"\n[isa]\npower_max_kW = 0.1\n')
    assert main(["run", "--vehicle", path, "--cycle", "nycc", "--json"]) == 2
    assert "could never restart the engine" in capsys.readouterr().err


def test_a_pack_that_does_not_carry_the_electrical_load_need_only_crank():
    """With [isa] carries_electrical_load = false the belt alternator carries the load, yet the pack
    check asked 7 modules to give the 10 kW load besides cranking ("expected at least 16 modules")."""
    veh = isasim.load_vehicle("hmmwv-isa").modified({"isa": {"carries_electrical_load": False},
                                                     "battery": {"modules": 7}, "accessories": {"electrical_kW": 10.0}})
    assert veh.battery.n_modules == 7
    with pytest.raises(isasim.InputError, match=r"plus the 10 kW electrical load; expected at least 16 modules"):
        isasim.load_vehicle("hmmwv-isa").modified({"battery": {"modules": 7}, "accessories": {"electrical_kW": 10.0}})


def test_a_load_the_pack_cannot_carry_at_all_is_refused():
    with pytest.raises(isasim.InputError, match="plus the 100 kW electrical load; expected at least 114 modules"):
        isasim.load_vehicle("hmmwv-isa").modified({"accessories": {"electrical_kW": 100.0}})


def test_an_engine_that_cannot_carry_its_accessories_stalls_and_is_invalid(tmp_path, capsys, monkeypatch):
    """100 kW of electrical load on the belt alternator (2.5 kN*m at idle): the engine cannot idle
    (NaN idle fuel rate), stalls, never moves.  (Such a load is refused when the vehicle is loaded,
    test_a_load_the_belt_alternator_cannot_carry_is_refused_when_the_truck_is_loaded; bypassed here:
    the run's own checks of a truck that cannot idle.)"""
    from isasim import vehicle
    monkeypatch.setattr(vehicle, "_check_idle_holds", lambda *args: None)
    path = write(tmp_path, "mech.toml", 'extends = "hmmwv"\n[accessories]\nelectrical_kW = 100\n')
    assert main(["run", "--vehicle", path, "--cycle", "nycc"]) == EXIT_INVALID
    err = capsys.readouterr().err
    for text in ("the engine stalled", "the vehicle never moved", "invalid result: NaN in the summary"):
        assert text in err


def test_a_missed_trace_warns():
    """A schedule no truck can follow (0 to 40 m/s in 2 s) misses the band for most of its time."""
    t = np.arange(0.0, 61.0)
    v = np.where((t > 5) & (t < 55), 40.0, 0.0)
    cyc = isasim.Cycle(name="impossible", time_s=t, speed_m_s=v, grade_rad=np.zeros_like(t))
    s = isasim.simulate("hmmwv", cyc).summary()
    assert any("missed the schedule" in w for w in s["warnings"])
    assert s["invalid"] == []


def test_a_missed_trace_of_a_short_schedule_says_its_time_as_the_table_does():
    """0 to 90 mph in 1 s, 2 s long: 0.4 s outside the band (20 %); the warning said '0 s',
    the summary table '0.4 s'.  Both print tenths now."""
    cyc = isasim.Cycle(name="jump", time_s=np.array([0.0, 1.0, 2.0]),
                       speed_m_s=np.array([0.0, 40.2336, 0.0]), grade_rad=np.zeros(3))
    s = isasim.simulate("hmmwv", cyc).summary()
    outside = s["trace_time_outside_2mph_s"]
    assert 0.05 < outside < 1.0
    assert any(f"for {outside:.1f} s" in w for w in s["warnings"]), s["warnings"]


def test_nan_in_a_summary_is_invalid():
    from isasim.simulation.checks import findings
    res = isasim.simulate("hmmwv", "nycc")
    summary = res.summary()
    summary["fuel_kg"] = float("nan")
    _, invalid = findings(res, summary)
    assert invalid and "NaN in the summary: fuel_kg" in invalid[0]


@pytest.mark.parametrize("vehicle", ["hmmwv", "hmmwv-isa"])
def test_the_audit_warns_above_1e6_and_is_invalid_above_1e3(vehicle):
    """A flow of 2e-6 of the fuel energy left out of the books warns; 5e-7 does not (both trucks'
    books close to ~1e-13, so 1e-6 is a real threshold); 2e-3 makes the run invalid."""
    import dataclasses
    res = isasim.simulate(vehicle, "nycc")
    assert abs(res.summary()["energy_audit_rel_error"]) < 1e-10
    for share, warned, invalid in ((5e-7, False, False), (2e-6, True, False), (2e-3, False, True)):
        totals = dict(res.totals, aero_J=res.totals["aero_J"] - share * res.totals["fuel_J"])
        s = dataclasses.replace(res, totals=totals).summary()
        assert s["energy_audit_rel_error"] == pytest.approx(share, rel=1e-6)
        assert any("energy audit error" in w and "above 1e-06" in w for w in s["warnings"]) == warned
        assert any("do not close" in r for r in s["invalid"]) == invalid


def test_a_schedule_beyond_tyre_grip_warns_though_its_miss_is_short():
    """0 to 60 mph and back in 2 s, then 28 s at rest: the driver is outside the EPA band for only
    0.4 s (1.3 %, under the 2 % rule), but 26.8 m/s^2 is more than tyres give any road vehicle (1 g),
    so the run says so; the packaged schedules (at most 3.93 m/s^2, paper-combined; us06 3.76) do not."""
    cyc = isasim.Cycle(name="jump", time_s=np.array([0.0, 1.0, 2.0, 30.0]),
                       speed_m_s=np.array([0.0, 60 * MPH_TO_M_S, 0.0, 0.0]), grade_rad=np.zeros(4))
    for model in ("forward", "quasi-static"):
        s = isasim.simulate("hmmwv", cyc, model=model).summary()
        grip = [w for w in s["warnings"] if "tyre grip" in w]
        assert len(grip) == 1 and "up to 26.8 m/s^2 (first at 0.0 s)" in grip[0], s["warnings"]
        assert s["trace_time_outside_2mph_s"] < 0.02 * s["duration_s"]
    for name in ("paper-combined", "us06", "wltc3b", "nycc"):
        ref = isasim.simulate("hmmwv", name).series["schedule_speed_m_s"]
        assert np.max(np.abs(np.diff(ref))) / 0.1 < 4.0


def test_a_nan_in_the_books_is_a_nan_audit_error_not_a_perfect_one():
    """A run whose decide returned NaN had residual_J = nan but rel_error = 0.0 (the scale's `> 0` test is
    False for NaN), a review found: the summary showed a perfectly closing audit for a broken run."""
    import dataclasses
    import math
    res = isasim.simulate("hmmwv", "nycc")
    for key in ("fuel_J", "aero_J"):
        broken = dataclasses.replace(res, totals={**res.totals, key: math.nan})
        audit = broken.energy_audit()
        assert math.isnan(audit["residual_J"]) and math.isnan(audit["rel_error"]), key
    assert abs(res.energy_audit()["rel_error"]) < 1e-9


def test_a_load_the_belt_alternator_cannot_carry_is_refused_when_the_truck_is_loaded(tmp_path, capsys):
    """A conventional truck with a 40 kW electrical load ran: its engine stalled for 598 s of nycc, it
    never moved, and the result was invalid (NaN in the summary).  Its belt alternator's load must
    leave the engine its idle, stopped in gear (docs/VEHICLES.md section 7): the HMMWV's 470 N*m at
    700 rpm less the converter's 75 N*m and the pumps' and fan's 13 N*m, through the 0.55 alternator,
    is 15.4 kW.  So is a hybrid's whose belt alternator carries the load."""
    path = write(tmp_path, "big.toml", 'extends = "hmmwv"\n[accessories]\nelectrical_kW = 40.0\n')
    assert main(["run", "--vehicle", path, "--cycle", "nycc"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: [accessories] electrical_kW = 40: more than the engine can carry through its belt alternator" in err
    assert "expected at most 15.4 kW" in err and "Traceback" not in err
    belt = {"isa": {"carries_electrical_load": False}, "accessories": {"electrical_kW": 40.0}}
    with pytest.raises(isasim.InputError, match=r"electrical_kW = 40: .* and the idle ISA .*expected at most 15.3 kW"):
        isasim.load_vehicle("hmmwv-isa").modified(belt)
    with pytest.raises(isasim.InputError, match=r"alternator_efficiency = 0.3; expected at most 8.4 kW"):
        isasim.load_vehicle("hmmwv").modified({"accessories": {"alternator_efficiency": 0.3, "electrical_kW": 9.0}})
    isasim.load_vehicle("hmmwv").modified({"accessories": {"electrical_kW": 15.4}})
    isasim.load_vehicle("hmmwv-isa").modified({"accessories": {"electrical_kW": 18.0}})   # the pack carries it


def test_an_engine_that_cannot_idle_even_unloaded_is_refused_when_the_truck_is_loaded():
    """500 N*m of pump drag against the HMMWV's 470 N*m at 700 rpm: no electrical load could be carried,
    and the engine stalls at the first stop.  Refused when loaded; before, the check stood aside and the
    run stalled (invalid).  A hybrid is not refused: its strategy may stop the engine at rest (a stiff
    converter, capacity_factor_scale 0.24, with 1300 N*m at idle, runs nycc valid), its run says."""
    with pytest.raises(isasim.InputError, match=r"the engine cannot hold its idle \(700 rpm\) stopped in gear: the "
                       r"converter's 75 N\*m and the 50\d N\*m of the pumps and fan take more than its 470 N\*m"):
        isasim.load_vehicle("hmmwv").modified({"accessories": {"pump_torque_Nm": 500.0}})
    isasim.load_vehicle("hmmwv-isa").modified({"accessories": {"pump_torque_Nm": 500.0}})
    isasim.load_vehicle("hmmwv-isa").modified({"torque_converter": {"capacity_factor_scale": 0.24}})


def test_the_idle_refusal_says_one_limit_and_names_the_keys_to_change():
    """A review: pump torque 382 N*m said 'leave ... 0.5 kW of electrical power ... expected at most 0.4 kW'
    (one figure rounded, the other floored), and the cannot-idle message named 'the converter's
    K-factor', which is no key."""
    import re
    for pump in (380.0, 381.0, 382.0):
        with pytest.raises(isasim.InputError) as err:
            isasim.load_vehicle("hmmwv").modified({"accessories": {"pump_torque_Nm": pump}})
        have, most = re.search(r"([\d.]+) kW of electrical power .* expected at most ([\d.]+) kW \(or less pump or "
                               r"fan torque\)$", str(err.value)).groups()
        assert have == most, str(err.value)
    with pytest.raises(isasim.InputError, match=r"expected less \[accessories\] pump_torque_Nm or fan_power_kW, a "
                       r"larger \[torque_converter\] capacity_factor_scale or another \[engine\] idle_speed_rpm$"):
        isasim.load_vehicle("hmmwv").modified({"accessories": {"pump_torque_Nm": 500.0}})


def test_the_belt_alternators_limit_is_where_the_engine_loses_its_idle(monkeypatch):
    """At the limit (15.4 kW) the engine holds its idle speed stopped in gear; just above it (16 kW, the
    check bypassed) it settles below idle, at full load (the alternator sheds load below idle), and a
    truck so loaded misses the schedule at every drive-away (udds: 16 kW misses it by more than 2 mph,
    17 kW drives 1.4 of its 7.45 mi, 22 kW stalls): the limit is the engine's, not a margin of isasim's."""
    from isasim import vehicle
    stop = isasim.Cycle("stop", np.array([0.0, 60.0]), np.array([0.0, 0.0]))
    monkeypatch.setattr(vehicle, "_check_idle_holds", lambda *args: None)
    settled = {}
    for kW in (15.4, 16.0):
        veh = isasim.load_vehicle("hmmwv").modified({"accessories": {"electrical_kW": kW}})
        settled[kW] = float(isasim.simulate(veh, stop).series["engine_speed_rad_s"][-1]) / veh.engine.idle_speed_rad_s
    assert settled[15.4] == pytest.approx(1.0, abs=0.002) and settled[16.0] < 0.98, settled
