"""The ISA mild hybrid: the paper's power management, shut-off, regeneration, SOC window, books."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import isasim
from conftest import AUDIT_TOL_HYBRID, audit_tolerance
from isasim.components.engine import bsfc_g_kWh
from isasim.cycles import Cycle, PACKAGED_CYCLES
from isasim.errors import InputError
from isasim.simulation.charge_balance import simulate_charge_balanced
from isasim.strategies import PaperStrategy
from isasim.components.isa import electrical_power_W, generator_torque_limit
from isasim.strategies.base import Components, DecisionInputs
from isasim.strategies.paper import decide_paper
from isasim.units import RPM_TO_RAD_S

WINDOW_SLACK = 0.002      # one decision period of 10 kW in a 3.6 kWh pack is < 0.1 % SOC


@pytest.fixture(scope="module")
def hybrid():
    return isasim.load_vehicle("hmmwv-isa")


@pytest.fixture(scope="module")
def hybrid_run(hybrid):
    return isasim.simulate(hybrid, "paper-combined", initial_soc=0.6)


def inputs(hybrid, soc=0.6, rpm=1500.0, t_driver=100.0, t_full=700.0, t_mot=60.0, t_gen=60.0, braking=False,
           t_brake=0.0, standstill=False, wants_to_move=False, running=True, speed=10.0, load_W=1250.0, locked=False):
    """A decision record with the given values (the rest plausible for a truck in 3rd)."""
    w = rpm * RPM_TO_RAD_S
    return DecisionInputs(
        time_s=100.0, decision_index=1000, converter_locked=locked, isa_torque_Nm=0.0, terminal_voltage_V=318.0,
        speed_m_s=0.0 if standstill else speed, schedule_speed_m_s=0.0 if standstill else speed,
        lookahead_speed_m_s=1.0 if wants_to_move else (0.0 if standstill else speed), lookahead_s=1.0,
        grade_rad=0.0, gear=3, accelerator=0.0 if braking else 0.3, braking=braking,
        brake_torque_request_Nm=t_brake, standstill=standstill, wants_to_move=wants_to_move,
        engine_state=2 if running else 0, engine_running=running, engine_speed_rad_s=w if running else 0.0,
        driver_torque_Nm=t_driver, full_load_torque_Nm=t_full, isa_speed_rad_s=w * hybrid.isa.ratio,
        motor_torque_max_Nm=t_mot, generator_torque_max_Nm=t_gen, soc=soc, open_circuit_voltage_V=320.0,
        discharge_power_max_W=20e3, charge_power_max_W=20e3, electrical_load_W=load_W)


def decide(hybrid, strategy=None, **kw):
    sp = (strategy or PaperStrategy()).params(hybrid)
    comp = Components(hybrid.engine, hybrid.isa, hybrid.battery)
    return decide_paper(sp, comp, inputs(hybrid, **kw), np.zeros(1))


def expected_choice(hybrid, rpm, t_driver, t_full, t_mot, t_gen):
    """The payoff matrix by hand: BSFC of T_drv - T_isa for the five ISA strategies, infeasible excluded."""
    w = rpm * RPM_TO_RAD_S
    options = {0: 0.0, 2: t_mot, 1: 0.5 * t_mot, -1: -0.5 * t_gen, -2: -t_gen}
    payoff = {}
    for mode, t_isa in options.items():
        t_e = t_driver - t_isa
        if (mode != 0 and t_isa == 0.0) or t_e <= 0.0 or t_e > t_full:
            continue
        payoff[mode] = bsfc_g_kWh(hybrid.engine, w, t_e)
    if not payoff:                   # nothing feasible: the request exceeds the engine; full motor
        return (2 if t_mot > 0.0 else 0), options
    return min(payoff, key=payoff.get), options


def test_low_load_picks_full_generator(hybrid):
    t_isa, on, mode = decide(hybrid, t_driver=100.0)
    # BSFC falls with load at 1500 rpm: 160 N*m beats 130, 100, 70, 40
    assert bsfc_g_kWh(hybrid.engine, 1500 * RPM_TO_RAD_S, 160.0) < bsfc_g_kWh(hybrid.engine, 1500 * RPM_TO_RAD_S, 100.0)
    assert (mode, t_isa, on) == (-2, -60.0, True)


def test_soc_at_the_top_of_the_window_removes_the_generator(hybrid):
    t_isa, _, mode = decide(hybrid, soc=0.85, t_driver=100.0)
    assert mode == 0 and t_isa == 0.0          # motoring would raise BSFC, generating is not offered


def test_soc_at_the_bottom_of_the_window_removes_the_motor(hybrid):
    # near full load the motor would be preferred; at 35 % it is not offered
    high = decide(hybrid, soc=0.6, t_driver=690.0, t_full=700.0)
    assert high[2] in (1, 2)
    t_isa, _, mode = decide(hybrid, soc=0.35, t_driver=690.0, t_full=700.0)
    assert t_isa <= 0.0 and mode not in (1, 2)


def test_sustain_charge_carries_the_electrical_load_at_the_window_floor(hybrid):
    """At SOC <= soc_min the generator gives at least 1.1 x the electrical load (its own rule)."""
    w = 1500.0 * RPM_TO_RAD_S
    want = generator_torque_limit(hybrid.isa, w * hybrid.isa.ratio, 1.1 * 1250.0) * hybrid.isa.ratio
    assert 5.0 < want < 60.0
    t_isa, on, mode = decide(hybrid, soc=0.35, t_driver=690.0, t_full=700.0, load_W=1250.0)
    assert (t_isa, on, mode) == (pytest.approx(-want), True, 5)
    # twice the load: the electrical power delivered (eq. 6) is 1.1 x 2500 W; a narrower strategy
    # window moves the floor with it
    t2 = decide(hybrid, soc=0.35, t_driver=690.0, t_full=700.0, load_W=2500.0)[0]
    assert -electrical_power_W(hybrid.isa, t2 / hybrid.isa.ratio, w * hybrid.isa.ratio) == pytest.approx(2750.0, rel=1e-3)
    narrow = PaperStrategy(soc_min=0.5, soc_max=0.7)
    assert decide(hybrid, soc=0.5, t_driver=690.0, t_full=700.0, strategy=narrow)[2] == 5
    assert decide(hybrid, soc=0.5, t_driver=690.0, t_full=700.0)[2] in (1, 2)


def test_infeasible_strategies_are_excluded(hybrid):
    # T_drv = 20 N*m: motor 100 % (-40) and 50 % (-10) would leave no engine torque
    mode, _ = expected_choice(hybrid, 1500.0, 20.0, 700.0, 60.0, 60.0)
    assert decide(hybrid, t_driver=20.0)[2] == mode == -2
    # near full load: the generator would push the engine above its available torque
    t_isa, _, mode = decide(hybrid, soc=0.6, t_driver=680.0, t_full=700.0)
    assert mode not in (-1, -2)


@settings(max_examples=300, deadline=None)
@given(rpm=st.floats(750.0, 3400.0), t_driver=st.floats(-50.0, 760.0), t_full=st.floats(300.0, 760.0),
       t_mot=st.floats(0.0, 120.0), t_gen=st.floats(0.0, 120.0), soc=st.floats(0.36, 0.84))
def test_decision_is_the_argmin_of_the_payoff_matrix(hybrid, rpm, t_driver, t_full, t_mot, t_gen, soc):
    t_isa, on, mode = decide(hybrid, soc=soc, rpm=rpm, t_driver=t_driver, t_full=t_full, t_mot=t_mot, t_gen=t_gen)
    assert on
    if t_driver <= 0.0:
        assert (t_isa, mode) == (0.0, 0)
        return
    best, options = expected_choice(hybrid, rpm, t_driver, t_full, t_mot, t_gen)
    w = rpm * RPM_TO_RAD_S
    if t_driver - options[best] > t_full or t_driver - options[best] <= 0.0:
        assert t_isa == options[best]
        return
    got = bsfc_g_kWh(hybrid.engine, w, t_driver - t_isa) if t_driver - t_isa > 0 else math.inf
    want = bsfc_g_kWh(hybrid.engine, w, t_driver - options[best])
    assert got == pytest.approx(want, rel=1e-9)


def test_braking_rule(hybrid):
    assert decide(hybrid, braking=True, t_brake=50.0, t_gen=120.0, rpm=1500.0)[:3:2] == (-50.0, 3)
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, rpm=1500.0)[0] == -120.0
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, soc=0.85)[0] == 0.0
    # at or below idle the generator would be fed by the idle governor's fuel: no "regeneration"
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, rpm=700.0)[0] == 0.0
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, rpm=690.0, locked=True)[0] == 0.0
    # open converter just above idle: at most half the crank's speed margin per decision period,
    # T <= J_e (w - w_idle) / (2 tau_d); locked, the wheels hold the crank: no cap
    w, pe = 720.0 * RPM_TO_RAD_S, hybrid.engine
    cap = pe.inertia_kgm2 * (w - pe.idle_speed_rad_s) / (2.0 * PaperStrategy().decision_period_s)
    assert 0.0 < cap < 120.0
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, rpm=720.0)[0] == pytest.approx(-cap)
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, rpm=720.0, locked=True)[0] == -120.0
    # the cap keeps the engine above idle even if the fluid carried none of the generator's torque
    assert w - cap * PaperStrategy().decision_period_s / pe.inertia_kgm2 > pe.idle_speed_rad_s
    assert decide(hybrid, braking=True, t_brake=500.0, strategy=PaperStrategy(regen=False))[0] == 0.0
    # at walking pace the brake is holding the truck, not slowing it: no regeneration (speed gate)
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, speed=0.4)[0] == 0.0
    assert decide(hybrid, braking=True, t_brake=500.0, t_gen=120.0, speed=0.6)[0] == -120.0


def test_shutoff_and_restart_rule(hybrid):
    assert decide(hybrid, standstill=True, braking=True)[1:] == (False, 4)
    assert decide(hybrid, standstill=True, braking=True, wants_to_move=True)[1] is True
    assert decide(hybrid, standstill=True, braking=True, soc=0.36)[1] is True      # too low to stop
    assert decide(hybrid, standstill=True, braking=True, strategy=PaperStrategy(shutoff=False))[1] is True
    assert decide(hybrid, running=False, standstill=True, wants_to_move=True)[1:] == (True, 6)
    assert decide(hybrid, running=False, standstill=True)[1] is False


def test_engine_never_fuels_while_off_and_restarts_are_counted(hybrid_run):
    s = hybrid_run.series
    off = s["engine_state"] == 0
    assert off.sum() > 1000                               # > 100 s of engine-off at the stops
    assert np.all(s["fuel_rate_kg_s"][off] == 0.0)
    starts = np.count_nonzero((s["engine_state"][1:] == 1) & (s["engine_state"][:-1] == 0))
    summary = hybrid_run.summary()
    assert summary["engine_starts"] >= starts >= 5
    cranking = s["engine_state"] == 1
    assert s["isa_torque_Nm"][cranking].max() > 50.0     # the ISA cranks
    assert s["battery_current_A"][cranking].max() > 5.0   # and the battery pays for it
    assert summary["engine_off_time_s"] == pytest.approx(off.sum() * 0.1, abs=2.0)


def test_isa_torque_stays_inside_the_machine_curve(hybrid_run, hybrid):
    s = hybrid_run.series
    assert np.abs(s["isa_torque_Nm"]).max() <= hybrid.isa.torque_max_Nm + 1e-9
    assert np.abs(s["isa_power_W"]).max() <= hybrid.isa.power_max_W * 1.05


def test_hybrid_energy_audit_closes_with_battery_and_isa_terms(hybrid_run):
    audit = hybrid_run.energy_audit()
    assert abs(audit["rel_error"]) < audit_tolerance(hybrid_run)
    for key in ("isa_loss_J", "battery_loss_J", "electrical_accessory_J"):
        assert audit[key] > 1e4, key
    assert abs(audit["battery_stored_change_J"]) > 1e4


@pytest.mark.parametrize("name", sorted(PACKAGED_CYCLES))
def test_soc_stays_in_the_window_on_every_packaged_schedule(hybrid, name):
    s = isasim.simulate(hybrid, name, initial_soc=0.5).summary()
    assert s["soc_min"] >= 0.35 - WINDOW_SLACK and s["soc_max"] <= 0.85 + WINDOW_SLACK
    assert s["trace_time_outside_2mph_s"] < 0.02 * s["duration_s"]


@st.composite
def schedules(draw):
    """Random trips: stops, launches to random speeds, cruises, decelerations (1 Hz)."""
    speeds = [0.0] * draw(st.integers(3, 20))
    for _ in range(draw(st.integers(1, 5))):
        top = draw(st.floats(3.0, 27.0))
        accel = draw(st.floats(0.4, 1.5))
        speeds += list(np.arange(0.0, top, accel))
        speeds += [top] * draw(st.integers(0, 120))
        speeds += list(np.arange(top, 0.0, -draw(st.floats(0.5, 2.0))))
        speeds += [0.0] * draw(st.integers(1, 60))
    v = np.array(speeds)
    t = np.arange(v.size, dtype=float)
    return Cycle(name="random", time_s=t, speed_m_s=v, grade_rad=np.zeros_like(t))


@settings(max_examples=15, deadline=None)
@given(cycle=schedules(), soc0=st.floats(0.36, 0.84))
def test_soc_stays_in_the_window_on_random_schedules(hybrid, cycle, soc0):
    s = isasim.simulate(hybrid, cycle, initial_soc=soc0).summary()
    assert s["soc_min"] >= 0.35 - WINDOW_SLACK and s["soc_max"] <= 0.85 + WINDOW_SLACK


def test_charge_balanced_run_ends_where_it_started(hybrid):
    """Searched at an interior SOC, or corrected from 50 % with the reason (tests/test_table3_protocol.py)."""
    res = simulate_charge_balanced(hybrid, "paper-combined")
    s = res.summary()
    if res.meta["charge_balance_method"] == "search":
        assert abs(s["soc_final"] - s["soc_initial"]) <= 0.005
        assert "initial SOC searched" in s["charge_balance"]
    else:
        assert "because" in s["charge_balance"] and res.fuel_correction_kg != 0.0


def test_each_function_can_be_switched_off(hybrid):
    no_shut = isasim.simulate(hybrid, "paper-combined", PaperStrategy(shutoff=False), initial_soc=0.6)
    assert no_shut.summary()["engine_off_time_s"] == 0.0 and no_shut.summary()["engine_starts"] == 0
    no_regen = isasim.simulate(hybrid, "paper-combined", PaperStrategy(regen=False), initial_soc=0.6)
    assert np.count_nonzero(no_regen.series["pm_mode"] == 3) == 0
    assert no_regen.summary()["regen_energy_kJ"] < 1.0
    no_lp = isasim.simulate(hybrid, "paper-combined", PaperStrategy(load_point=False), initial_soc=0.6)
    assert not np.isin(no_lp.series["pm_mode"], [1, 2, -1, -2]).any()
    assert np.count_nonzero(no_lp.series["pm_mode"] == 7) > 0           # the ISA a plain alternator


def test_a_conventional_truck_cannot_take_the_hybrid_strategy():
    with pytest.raises(InputError, match="needs a vehicle with an ISA"):
        isasim.simulate("hmmwv", "nycc", PaperStrategy())


def test_j1711_correction_is_used_and_reported_when_the_search_cannot_balance(hybrid):
    """With an unreachable tolerance the search gives up and the J1711-style correction is reported."""
    from isasim.components.battery import stored_energy_J
    res = simulate_charge_balanced(hybrid, "nycc", tol_soc=1e-12, max_iter=2)
    s = res.summary()
    assert "J1711" in s["charge_balance"] and "correction" in s["charge_balance"]
    raw = isasim.simulate(hybrid, "nycc", initial_soc=hybrid.initial_soc)
    d_e = stored_energy_J(hybrid.battery, hybrid.initial_soc, raw.final_state["soc"])
    assert d_e > 1e5                                     # the run charged the battery ...
    assert res.fuel_correction_kg < 0.0                  # ... so the corrected fuel is lower
    assert s["fuel_kg"] == pytest.approx(raw.totals["fuel_kg"] + res.fuel_correction_kg, rel=1e-12)
    assert s["fuel_kg"] == res.fuel_kg
    # the correction is reported apart: the loop's totals are the run's own, and the audit closes on them
    assert res.totals == raw.totals
    assert s["fuel_kg_uncorrected"] == raw.totals["fuel_kg"]
    assert s["fuel_L"] == pytest.approx(s["fuel_kg"] / hybrid.fuel_density_kg_L, rel=1e-12)
    assert s["fuel_energy_MJ"] == pytest.approx(
        (raw.totals["fuel_J"] + res.fuel_correction_kg * hybrid.engine.lhv_J_kg) / 1e6, rel=1e-12)
    assert res.energy_audit() == pytest.approx(raw.energy_audit(), rel=1e-12)
    assert abs(s["energy_audit_rel_error"]) < AUDIT_TOL_HYBRID
    assert "fuel_kg_uncorrected" not in raw.summary()
    # the correction is the stored energy at a plausible fuel-to-battery efficiency (20-40 %)
    eta = d_e / (-res.fuel_correction_kg * hybrid.engine.lhv_J_kg)
    assert 0.2 < eta < 0.4


def test_without_an_interior_balance_the_correction_is_at_the_trucks_own_rate(hybrid):
    """ECMS of fixed s ends with the same battery energy change from any initial SOC: no SOC to search and
    no line through two runs.  The correction is at the truck's own J1711 rate on the cycle (Table 3's and
    `isasim optimal`'s), without the search; it was the run's average engine x ISA efficiency, whose ISA
    term counted the motoring and spin losses (0.127 kg/MJ against the rate's 0.0625 on udds, a review
    found).  The paper's rule, which no interior SOC balances, is corrected at the same rate, so `isasim
    run --charge-balance` gives Table 2's number (it gave the two-run line's: 3.043 kg against 3.105 on
    paper-combined, 2.415 against optimal's 2.469 on udds)."""
    from isasim.components.battery import stored_energy_J
    from isasim.simulation.ablation import correction_rate
    from isasim.strategies import EcmsStrategy
    res = simulate_charge_balanced(hybrid, "udds", EcmsStrategy(s=2.5))
    assert res.meta["charge_balance_method"] == "j1711" and res.meta["charge_balance_fit"] == "rate"
    rate = correction_rate(hybrid, "udds", hybrid.initial_soc)
    d_e = stored_energy_J(hybrid.battery, res.initial_state["soc"], res.final_state["soc"])
    assert res.fuel_correction_kg == pytest.approx(-rate["rate_kg_J"] * d_e, rel=1e-12)
    assert f"{rate['rate_kg_per_MJ']:.4f} kg/MJ" in res.summary()["charge_balance"]
    assert res.meta["charge_balance_runs"] == len(rate["factors"]) + 1          # no search: the rate and the run
    paper = simulate_charge_balanced(hybrid, "udds")
    assert paper.meta["charge_balance_fit"] == "rate" and "does not sustain charge" in paper.meta["charge_balance"]
    d_e = stored_energy_J(hybrid.battery, paper.initial_state["soc"], paper.final_state["soc"])
    assert paper.fuel_correction_kg == pytest.approx(-rate["rate_kg_J"] * d_e, rel=1e-12)


@pytest.mark.parametrize("kwargs", [{"soc_min": 0.9, "soc_max": 0.8}, {"decision_rate_hz": 0.0},
                                    {"regen_min_speed_m_s": -1.0}, {"sustain_factor": 0.5}])
def test_bad_strategy_settings_are_input_errors(kwargs):
    with pytest.raises(InputError, match="PaperStrategy"):
        PaperStrategy(**kwargs)


@pytest.mark.parametrize("kwargs, says", [
    ({"soc_min": 0.3}, r"\[0.3, 0.85\] must lie inside the battery's \[0.35, 0.85\]"),
    ({"soc_min": 0.5, "soc_max": 0.9}, "must lie inside the battery's"),
    ({"soc_min": 0.9}, r"soc_min = 0.9 must be below soc_max = 0.85"),
    ({"soc_max": 0.3}, r"soc_min = 0.35 must be below soc_max = 0.3"),
    ({"shutoff_soc_margin": 0.6}, "shutoff_soc_margin"),
])
def test_a_strategy_window_outside_the_batterys_is_refused_by_simulate(hybrid, kwargs, says):
    with pytest.raises(InputError, match=says):
        isasim.simulate(hybrid, "nycc", PaperStrategy(**kwargs))


@pytest.mark.parametrize("name", sorted(PACKAGED_CYCLES))
def test_soc_stays_in_a_narrow_strategy_window_on_every_packaged_schedule(hybrid, name):
    """Bug: PaperStrategy(soc_min=0.5, soc_max=0.7, load_point=False) drained the pack to 0.376,
    because the loop applied the sustain charge at the battery's 0.35, not the strategy's 0.5."""
    strategy = PaperStrategy(soc_min=0.5, soc_max=0.7, load_point=False)
    for soc0 in (0.52, 0.68):
        s = isasim.simulate(hybrid, name, strategy, initial_soc=soc0).summary()
        assert s["soc_min"] >= 0.5 - WINDOW_SLACK and s["soc_max"] <= 0.7 + WINDOW_SLACK, (name, soc0, s["soc_min"])


def test_decision_rate_is_configurable(hybrid):
    slow = isasim.simulate(hybrid, "nycc", PaperStrategy(decision_rate_hz=1.0), initial_soc=0.6)
    fast = isasim.simulate(hybrid, "nycc", PaperStrategy(decision_rate_hz=10.0), initial_soc=0.6)
    assert slow.meta["decision_period_s"] == pytest.approx(1.0)
    # held decisions change within a second only at 10 Hz
    changes = lambda r: np.count_nonzero(np.diff(r.series["pm_mode"]))  # noqa: E731
    assert changes(fast) > changes(slow) > 0


def test_a_new_strategy_runs_without_touching_the_loop(hybrid):
    """A strategy written here (always generate 30 N*m while driving) plugs into simulate()."""
    from typing import NamedTuple
    from isasim._jit import jit

    class P(NamedTuple):
        torque_Nm: float

    @jit(cache=False)
    def decide_constant(sp, comp, x, state):
        if x.braking or x.soc >= 0.85 or x.driver_torque_Nm <= 0.0:
            return 0.0, True, 0
        return -min(sp.torque_Nm, x.generator_torque_max_Nm), True, -2

    class ConstantGenerator:
        name = "constant-generator"
        decision_period_s = 0.1
        decide = staticmethod(decide_constant)

        def params(self, vehicle):
            return P(30.0)

        def initial_state(self, vehicle):
            return np.zeros(1)

        def describe(self):
            return {"strategy": self.name}

    res = isasim.simulate(hybrid, "nycc", ConstantGenerator(), initial_soc=0.5)
    s = res.series
    driving = (s["pm_mode"] == -2) & (s["engine_state"] == 2)
    assert driving.sum() > 100
    on_target = np.abs(s["isa_torque_Nm"][driving] + 30.0) < 1.0      # all but the lagging first samples
    assert on_target.mean() > 0.9
    summary = res.summary()
    assert summary["isa_generator_energy_kJ"] > 100.0 and summary["isa_motor_energy_kJ"] < 50.0
    assert summary["engine_off_time_s"] == 0.0          # it never asks for shut-off
    assert summary["strategy"] == "constant-generator"
