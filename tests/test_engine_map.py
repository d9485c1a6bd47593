"""The engine map built from the measured FC_CI119 map, and the idle fuel from its parts."""
import numpy as np
import pytest

import isasim
from isasim.components import engine as eng
from isasim.components import engine_map
from isasim.components.accessories import accessory_torque
from isasim.components.torque_converter import fluid_torques
from isasim.cycles import Cycle
from isasim.units import RPM_TO_RAD_S

from conftest import ramp_hold_cycle


def _bsfc_curve(p, rpm, n=191):
    w = rpm * RPM_TO_RAD_S
    t_max = float(np.interp(w, p.speed_axis_rad_s, p.full_load_Nm))
    x = np.linspace(0.05, 1.0, n)
    return x, np.array([eng.bsfc_g_kWh(p, w, xi * t_max) for xi in x])


@pytest.mark.parametrize("rpm", [1400, 1500, 1750, 2000, 2200])
def test_the_island_lies_where_the_measured_map_has_it(hmmwv, rpm):
    """Minimum 205-225 g/kWh at 65-90 % of that speed's full load (FC_CI119: 220 at 1500 rpm, 79 %)."""
    x, b = _bsfc_curve(hmmwv.engine, rpm)
    j = int(np.nanargmin(b))
    assert 205.0 <= b[j] <= 225.0
    assert 0.65 <= x[j] <= 0.90


@pytest.mark.parametrize("rpm", [1500, 1750, 2000])
def test_bsfc_rises_toward_full_load(hmmwv, rpm):
    x, b = _bsfc_curve(hmmwv.engine, rpm)
    assert b[-1] >= 1.02 * np.nanmin(b)
    j = int(np.nanargmin(b))
    assert np.all(np.diff(b[j:]) >= -1e-3)                 # no second dip above the island (a plateau at most)
    assert np.all(np.diff(b[:j + 1]) <= 1e-3)              # light load: BSFC falls toward the island


def test_bsfc_at_equal_load_fraction_is_the_measured_maps(hmmwv):
    """Scaling at equal load fraction keeps BSFC point by point: FC_CI119 at 1500 rpm, 300 of 380 N*m
    is 220 g/kWh, at 2000 rpm, 300 of 400 N*m 221 g/kWh, at 3000 rpm, 260 of 368 N*m 238 g/kWh."""
    p = hmmwv.engine
    for rpm, x, bsfc in ((1500, 300 / 380, 220.0), (2000, 300 / 400, 221.0), (3000, 260 / 368, 238.0)):
        w = rpm * RPM_TO_RAD_S
        t = x * float(np.interp(w, p.speed_axis_rad_s, p.full_load_Nm))
        assert eng.bsfc_g_kWh(p, w, t) == pytest.approx(bsfc, rel=2e-3)


def test_light_load_follows_the_measured_willans_line():
    """Below the lowest measured load the fuel is the least-squares line of the lowest loads."""
    speed = np.full(4, 100.0)
    torque = np.array([100.0, 150.0, 200.0, 300.0])
    fuel = 1e-3 * (0.2 + 0.004 * torque)                   # an exact Willans line, 0.2 g/s at no load
    fuel[-1] *= 1.05                                       # ... bending up at high load
    speeds, rows = engine_map.normalised_rows(speed, torque, fuel, np.array([0.0, 200.0]),
                                              np.array([300.0, 300.0]), 4)
    mu0 = engine_map.fuel_per_cycle(0.2e-3, 100.0, 4) / 300.0
    assert rows[0][2] == pytest.approx(mu0, rel=1e-9)


def test_zero_fuel_is_minus_friction_and_no_load_idle_is_the_datum(hmmwv):
    p = hmmwv.engine
    w = p.idle_speed_rad_s
    assert eng.brake_torque(p, w, 0.0) == pytest.approx(-eng.friction_torque(p, w), rel=1e-12)
    no_load = eng.fuel_flow(p, w, eng.fuel_for_torque(p, w, 0.0))
    assert no_load == pytest.approx(hmmwv.values["engine"]["no_load_idle_fuel_g_s"] * 1e-3, rel=1e-9)
    assert 0.33e-3 <= no_load <= 0.42e-3                    # DOE VTO Fact #861 range for 6-10 L diesels


def test_accessory_torque_by_hand(hmmwv):
    """12 N*m of pumps + 2 kW fan at 2000 rpm (cube law) + 1.5 kW through a 0.55 alternator."""
    a = hmmwv.accessories
    for rpm in (700.0, 1500.0, 2600.0):
        w = rpm * RPM_TO_RAD_S
        w_ref = 2000.0 * RPM_TO_RAD_S
        hand = 12.0 + 2000.0 * w**2 / w_ref**3 + 1500.0 / (0.55 * w)
        assert accessory_torque(a, w) == pytest.approx(hand, rel=1e-12)
    w_idle = 700.0 * RPM_TO_RAD_S                        # below idle the pumps and alternator fade linearly
    assert accessory_torque(a, 0.5 * w_idle) == pytest.approx(
        6.0 + 2000.0 * (0.5 * w_idle)**2 / (2000.0 * RPM_TO_RAD_S)**3 + 0.5 * 1500.0 / (0.55 * w_idle), rel=1e-12)
    assert accessory_torque(a, 0.0) == 0.0


def _stand(vehicle, seconds=40.0):
    t = np.arange(0.0, seconds + 1.0)
    cyc = Cycle(name="stand", time_s=t, speed_m_s=np.zeros_like(t), grade_rad=np.zeros_like(t))
    return isasim.simulate(vehicle, cyc)


def test_idle_in_drive_burns_the_parts_sum(hmmwv):
    """Standing in Drive with the brake held: fuel = table fuel at (accessories + converter stall drag)."""
    res = _stand(hmmwv)
    s = res.series
    tail = (s["time_s"] > 20.0) & (res.interval_s > 0.0)        # not the final-state row (its flows are 0)
    w = float(np.mean(s["engine_speed_rad_s"][tail]))
    assert w == pytest.approx(hmmwv.engine.idle_speed_rad_s, rel=2e-3)   # the idle governor holds idle
    t_pump, _ = fluid_torques(hmmwv.torque_converter, w, 0.0)
    t_load = float(accessory_torque(hmmwv.accessories, w)) + t_pump
    hand = eng.fuel_flow(hmmwv.engine, w, eng.fuel_for_torque(hmmwv.engine, w, t_load))
    assert float(np.mean(s["fuel_rate_kg_s"][tail])) == pytest.approx(hand, rel=5e-3)
    k_rpm = w / np.sqrt(t_pump) / RPM_TO_RAD_S
    assert 80.0 <= k_rpm <= 86.0                           # 4L80-E class capacity (SPEC 5)


def test_summary_idle_rates(hmmwv):
    """idle_fuel_rate_g_s is what the truck burns at its stops as run; the neutral figure is the
    steady fuel at idle speed with the accessories alone."""
    s = _stand(hmmwv).summary()
    res = isasim.simulate(hmmwv, ramp_hold_cycle(10.0, 10.0, 60.0))
    assert s["idle_fuel_rate_g_s"] > s["idle_fuel_rate_neutral_g_s"]     # the converter's drag in Drive
    w = hmmwv.engine.idle_speed_rad_s
    neutral = eng.fuel_flow(hmmwv.engine, w, eng.fuel_for_torque(hmmwv.engine, w, accessory_torque(hmmwv.accessories, w)))
    assert s["idle_fuel_rate_neutral_g_s"] == pytest.approx(1e3 * neutral, rel=1e-12)
    # the fuel of the steps at rest over their time (booked per step; tests/test_idle_books.py), near the
    # 10 Hz rows' mean at rest
    e = res.totals
    assert res.summary()["idle_fuel_rate_g_s"] == 1e3 * e["stopped_fuel_kg"] / e["time_stopped_s"]
    stopped = res.series["speed_m_s"] < 0.05
    assert res.summary()["idle_fuel_rate_g_s"] == pytest.approx(1e3 * np.mean(res.series["fuel_rate_kg_s"][stopped]),
                                                                rel=1e-3)
