"""The generic N-speed shift schedule (components.shift_schedule): line properties, and no hunting
on every packaged schedule with 6-, 8- and 10-speed ratio sets."""
import re

import numpy as np
import pytest

import isasim
from isasim.components.shift_schedule import generic_shift_lines, lug_floor, peak_torque_speed
from isasim.components.transmission import check_hysteresis
from isasim.cycles import PACKAGED_CYCLES
from isasim.errors import InputError
from isasim.vehicle import SHIFT_LINES, _packaged_path

#: Published ratio sets: GM 6L50 (auto.wikisort.org/automobile/en/Automobile/GM_6L50_transmission),
#: ZF 8HP75 (wikizero.org/wiki/en/ZF_8HP), Ford 10R80 (therangerstation.com, "Ford 10R80 10-speed").
RATIO_SETS = {
    6: [4.06, 2.37, 1.55, 1.16, 0.85, 0.67],
    8: [4.714, 3.143, 2.106, 1.667, 1.285, 1.000, 0.839, 0.667],
    10: [4.696, 2.985, 2.146, 1.769, 1.520, 1.275, 1.000, 0.854, 0.689, 0.636],
}
HMMWV_TEXT = _packaged_path("hmmwv").read_text()
RAM_TEXT = _packaged_path("ram1500-ecodiesel").read_text()     # a chassis with the generic schedule


def generic_text(ratios, base=RAM_TEXT,
                 drop=SHIFT_LINES + ("gear_ratios", "gear_efficiency", "lockup_min_gear", "lockup_min_turbine_rpm")):
    """A vehicle file with ``ratios`` and no shift lines (the generic schedule)."""
    lines = [ln for ln in base.splitlines() if not any(re.match(rf"^{k}\s*=", ln) for k in drop)]
    text = "\n".join(lines) + "\n"
    return text.replace("[transmission]\n", f"[transmission]\ngear_ratios = {list(ratios)}\n"
                                              f"gear_efficiency = {[0.96] * len(ratios)}\n")


def load(tmp_path, text, name="truck.toml"):
    path = tmp_path / name
    path.write_text(text)
    return isasim.load_vehicle(path)


@pytest.fixture(scope="module", params=sorted(RATIO_SETS))
def geared(request, tmp_path_factory):
    return load(tmp_path_factory.mktemp(f"g{request.param}"), generic_text(RATIO_SETS[request.param]))


def line(light, full, d):
    return light + d * (full - light)


def test_lines_hysteresis_and_monotone_in_accelerator_and_gear(geared):
    p = geared.transmission
    check_hysteresis(p)                                              # down below up at every accelerator
    for d in np.linspace(0.0, 1.0, 21):
        up = line(p.upshift_light_m_s, p.upshift_full_m_s, d)
        dn = line(p.downshift_light_m_s, p.downshift_full_m_s, d)
        assert np.all(dn < up)
        assert np.all(np.diff(up) > 0) and np.all(np.diff(dn) > 0)  # higher gears shift at higher speeds
    assert np.all(p.upshift_full_m_s > p.upshift_light_m_s)         # rising with the accelerator
    assert np.all(p.downshift_full_m_s > p.downshift_light_m_s)


def test_lines_put_the_engine_where_the_rules_say(geared):
    """Full throttle: upshift at rated speed; light throttle: the next gear at the lug floor; the
    downshift at the accelerator that gives the same wheel force in the next gear is (1 - h) x up."""
    p, e, dl, r = geared.transmission, geared.engine, geared.driveline, geared.body.wheel_radius_m
    i_fd = dl.transfer_ratio * dl.axle_ratio
    w_lug = lug_floor(e.idle_speed_rad_s, peak_torque_speed(e.speed_axis_rad_s, e.full_load_Nm))
    np.testing.assert_allclose(p.upshift_full_m_s * p.ratios[:-1] * i_fd / r, e.rated_speed_rad_s, rtol=1e-12)
    np.testing.assert_allclose(p.upshift_light_m_s * p.ratios[1:] * i_fd / r, w_lug, rtol=1e-12)
    step = p.ratios[:-1] / p.ratios[1:]
    h = geared.values["transmission"]["shift_hysteresis"]
    for d in np.linspace(0.0, 1.0, 11):
        d_next = np.minimum(d * step, 1.0)
        ok = d * step <= 1.0
        up = line(p.upshift_light_m_s, p.upshift_full_m_s, d)
        dn = line(p.downshift_light_m_s, p.downshift_full_m_s, d_next)
        np.testing.assert_allclose(dn[ok], (1.0 - h) * up[ok], rtol=1e-12)


def test_lockup_rules_of_the_generic_schedule(geared):
    p, e = geared.transmission, geared.engine
    assert p.lockup_min_gear == 2.0                                 # six or more speeds: from 2nd
    assert p.lockup_min_turbine_rad_s == pytest.approx(
        lug_floor(e.idle_speed_rad_s, peak_torque_speed(e.speed_axis_rad_s, e.full_load_Nm)))


def hunts(gear, time_s, window_s):
    """Up-down-up or down-up-down sequences completed within ``window_s``."""
    idx = np.nonzero(np.diff(gear))[0] + 1
    sign = np.sign(np.diff(gear)[idx - 1])
    t = time_s[idx]
    return [(t[k], t[k + 2]) for k in range(len(sign) - 2)
            if sign[k] == -sign[k + 1] == sign[k + 2] and t[k + 2] - t[k] < window_s]


@pytest.mark.parametrize("cycle", sorted(PACKAGED_CYCLES))
def test_no_shift_within_the_minimum_time_and_a_bounded_shift_count(geared, cycle):
    res = isasim.simulate(geared, cycle)
    g, t = res.series["gear"], res.series["time_s"]
    p = geared.transmission
    idx = np.nonzero(np.diff(g))[0] + 1
    assert len(idx) > 5                                              # it does shift
    assert np.all(np.abs(np.diff(g)) <= 1)                           # one gear at a time
    assert np.all(np.diff(t[idx]) >= p.min_time_in_gear_s - 0.11)    # (10 Hz samples)
    n = len(p.ratios)
    segments = monotone_segments(res.series["schedule_speed_m_s"], 1.0)
    assert len(idx) <= (n - 1) * segments                          # at most every gear once per speed ramp
    assert len(idx) / (t[-1] / 60.0) < 15.0                         # and fewer than 15 a minute
    assert hunts(g, t, 3.0 * p.min_time_in_gear_s) == []             # no up-down-up (down-up-down) in 4.5 s


def monotone_segments(v, amplitude):
    """Rises and falls of the speed ``v`` by more than ``amplitude`` between turning points."""
    count, direction, ref = 0, 0, v[0]
    for x in v:
        if direction >= 0 and x < ref - amplitude:
            direction, count = -1, count + 1
        elif direction <= 0 and x > ref + amplitude:
            direction, count = 1, count + 1
        if (direction > 0 and x > ref) or (direction < 0 and x < ref) or direction == 0:
            ref = x if direction != 0 else ref
    return count


def test_some_shift_lines_but_not_all_is_an_error(tmp_path):
    text = generic_text(RATIO_SETS[6]).replace("[transmission]\n", "[transmission]\nupshift_full_mph = [1, 2, 3, 4, 5]\n")
    with pytest.raises(InputError, match=r"truck.toml: \[transmission\].*all four shift lines.*upshift_full_mph"):
        load(tmp_path, text)


def test_a_ratio_step_too_wide_for_the_engine_is_an_error(tmp_path):
    with pytest.raises(InputError, match=r"truck.toml: \[transmission\] generic shift schedule: the 1-2 ratio step"):
        load(tmp_path, generic_text([6.0, 1.0, 0.8], base=HMMWV_TEXT))
    with pytest.raises(ValueError, match="decreasing"):
        generic_shift_lines([1.0, 2.0], 3.0, 0.4, 80.0, 200.0, 400.0)


@pytest.mark.parametrize("ratios, expected", [([2.0, 1.0], 2.0), ([2.5, 1.5, 1.0], 3.0), ([3.0, 2.0, 1.4, 1.0], 3.0)])
def test_default_lockup_gear_exists_on_few_speeds(tmp_path, ratios, expected):
    """The default lock-up gear is one the gearbox has: a 2-speed was refused with an error on
    lockup_min_gear, a key the file did not set."""
    veh = load(tmp_path, generic_text(ratios))
    assert veh.transmission.lockup_min_gear == expected
    with pytest.raises(InputError, match=r"lockup_min_gear: 3: expected at most the number of gears, 2"):
        load(tmp_path, generic_text(ratios[-2:]).replace("[transmission]\n", "[transmission]\nlockup_min_gear = 3\n"),
             name="over.toml")


@pytest.mark.parametrize("key, values, item", [
    ("upshift_light_mph", "[20.0, 10.0, 32.0]", "item 2 (10.0) is not above item 1 (20.0)"),   # the reviewer's
    ("upshift_full_mph", "[26.0, 44.0, 44.0]", "item 3 (44.0) is not above item 2 (44.0)"),
    ("downshift_light_mph", "[14.0, 6.0, 26.0]", "item 2 (6.0) is not above item 1 (14.0)"),
    ("downshift_full_mph", "[16.0, 16.0, 52.0]", "item 2 (16.0) is not above item 1 (16.0)"),
])
def test_a_shift_line_out_of_order_names_its_own_key_and_values(tmp_path, key, values, item):
    """A shift list whose speeds do not rise from gear to gear is refused as such, naming the key,
    its values and the items, before any comparison between the up- and downshift lists (it said
    "downshift to gear 2 is not below the upshift from it", about a list it had not been given)."""
    text = re.sub(rf"^{key}\s*=.*$", f"{key} = {values}", HMMWV_TEXT, count=1, flags=re.MULTILINE)
    with pytest.raises(InputError) as info:
        load(tmp_path, text)
    msg = str(info.value)
    assert msg.startswith(f"{tmp_path / 'truck.toml'}: [transmission] {key} = {values}: not strictly increasing "
                          f"from one item to the next: {item}"), msg
    assert "downshift to gear" not in msg and "\n" not in msg
