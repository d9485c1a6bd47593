"""Tests for isasim.cycles: packaged schedules, user CSV parsing, validation."""
import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from isasim.cycles import PACKAGED_CYCLES, Cycle, list_cycles, load_cycle
from isasim.errors import InputError, InputWarning
from isasim.simulation.simulate import simulate
from isasim.units import MPH_TO_M_S


def write(tmp_path, text, name="cyc.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def raises(path, *parts):
    """Load `path`, expect InputError starting with the path and naming `parts`."""
    with pytest.raises(InputError) as info:
        load_cycle(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    for part in parts:
        assert part in msg, msg
    return msg


# --- packaged schedules -----------------------------------------------------

@pytest.mark.parametrize("name, duration, miles, tol", [
    ("udds", 1369, 7.45, 0.01),
    ("hwfet", 765, 10.26, 0.01),
    ("us06", 600, 8.01, 0.01),
    ("nycc", 598, 1.18, 0.01),
])
def test_packaged_match_published(name, duration, miles, tol):
    c = load_cycle(name)
    assert c.duration_s == duration
    assert c.distance_mi == pytest.approx(miles, abs=tol)
    assert np.all(np.diff(c.time_s) == 1.0)


def test_wltc3b_distance():
    c = load_cycle("wltc3b")
    assert c.duration_s == 1800
    assert c.distance_m / 1000 == pytest.approx(23.266, abs=0.01)


def test_nedc_duration():
    assert load_cycle("nedc").duration_s == 1180


def test_name_case_insensitive_and_cached():
    assert load_cycle("UDDS") is load_cycle(" udds ")


def test_paper_combined():
    c, u, h = load_cycle("paper-combined"), load_cycle("udds"), load_cycle("hwfet")
    assert len(c.time_s) == 1401 and c.duration_s == 1400
    assert c.distance_mi == pytest.approx(10.10, abs=0.01)
    np.testing.assert_array_equal(c.time_s, np.arange(1401.0))
    np.testing.assert_array_equal(c.speed_m_s[:1091], u.speed_m_s[:1091])
    np.testing.assert_array_equal(c.speed_m_s[1091:], h.speed_m_s[1:311])
    # the step at the join is kept as the data give it
    assert c.speed_m_s[1090] == pytest.approx(8.8 * MPH_TO_M_S, abs=1e-4)
    assert c.speed_m_s[1091] == 0.0
    assert "8.8 mph" in c.description


def test_list_cycles():
    rows = list_cycles()
    assert [r[0] for r in rows] == list(PACKAGED_CYCLES)
    for name, desc, duration, miles in rows:
        assert desc and duration > 0 and miles > 0


def test_arrays_read_only_float64():
    c = load_cycle("udds")
    for arr in (c.time_s, c.speed_m_s, c.grade_rad):
        assert arr.dtype == np.float64
        with pytest.raises(ValueError):
            arr[0] = 1.0
    assert np.all(c.grade_rad == 0.0)


def test_cycle_passthrough_and_speed_at():
    c = Cycle("x", [0, 10], [0, 5])
    assert load_cycle(c) is c
    assert c.speed_at(4.0) == pytest.approx(2.0)
    assert c.distance_m == pytest.approx(25.0)
    assert not c.time_s.flags.writeable


# --- user CSV files ---------------------------------------------------------

def test_units_give_same_m_s(tmp_path):
    v_ms = [0.0, 4.4704, 13.4112, 0.0]
    mph = write(tmp_path, "# mph\ntime_s,speed_mph\n0,0\n1,10\n2,30\n3,0\n", "a.csv")
    kmh = write(tmp_path, "time_s,speed_km_h\n0,0\n1,16.09344\n2,48.28032\n3,0\n", "b.csv")
    ms = write(tmp_path, "time_s,speed_m_s\n0,0\n1,4.4704\n2,13.4112\n3,0\n", "c.csv")
    for p in (mph, kmh, ms):
        c = load_cycle(p)
        np.testing.assert_allclose(c.speed_m_s, v_ms, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(c.time_s, [0, 1, 2, 3])
    assert load_cycle(str(ms)).name == "c"
    assert load_cycle(mph).description == "mph"


def test_grade_pct_converted(tmp_path):
    p = write(tmp_path, "time_s,speed_m_s,grade_pct\n0,0,5\n1,1,-5\n2,0,0\n")
    c = load_cycle(p)
    np.testing.assert_allclose(c.grade_rad, [math.atan(0.05), -math.atan(0.05), 0.0])
    assert not c.grade_rad.flags.writeable


def test_extra_columns_ignored_with_a_warning_and_header_spaces(tmp_path):
    p = write(tmp_path, "# c\n\nTime_s, note ,speed_mph,\n0,hi,0,\n1,,10,\n")
    with pytest.warns(InputWarning) as caught:
        c = load_cycle(p)
    np.testing.assert_allclose(c.speed_m_s, [0.0, 10 * MPH_TO_M_S])
    assert [str(w.message) for w in caught] == [
        f"{p}: line 3: columns note, 4 (no name) ignored: isasim reads time_s, speed_mph only"]


def test_only_the_columns_read_give_no_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_cycle(write(tmp_path, "time_s,speed_mph,grade_pct\n0,0,0\n1,1,1\n"))


@pytest.mark.parametrize("column", ["grade", "grade_deg", "Slope", "elevation_m", "altitude_ft", "grade (%)"])
def test_a_grade_in_a_unit_not_read_is_refused(tmp_path, column):
    """Without grade_pct, a grade column isasim does not read is an error, not a flat road."""
    raises(write(tmp_path, f"# x\ntime_s,speed_mph,{column}\n0,0,1\n1,1,1\n"), "line 2",
           f"column {column.lower()}", "grade_pct", "speed_mph, speed_m_s, speed_km_h", "the road would be flat")


@pytest.mark.parametrize("column", ["timestamp", "speed_limit_mph", "speed (mph)", "time_min", "elevation_m"])
def test_a_column_beside_the_ones_read_is_ignored_with_a_warning(tmp_path, column):
    """A timestamp, a second speed, or an elevation beside grade_pct: isasim reads time, speed and
    grade from their own columns, so another such column is named on stderr, not refused (a route
    log with a speed limit was refused)."""
    p = write(tmp_path, f"time_s,speed_mph,grade_pct,{column}\n0,0,1,5\n1,1,1,5\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = load_cycle(p)
    np.testing.assert_allclose(c.speed_m_s, [0.0, MPH_TO_M_S])
    assert [str(w.message) for w in caught] == [
        f"{p}: line 1: column {column.lower()} ignored: isasim reads time_s, speed_mph, grade_pct only"]


def test_time_may_start_after_zero(tmp_path):
    c = load_cycle(write(tmp_path, "time_s,speed_m_s\n5,0\n7.5,2\n"))
    assert c.duration_s == 2.5


# --- bad input: one test per rule ------------------------------------------

def test_unknown_name_lists_packaged():
    with pytest.raises(InputError) as info:
        load_cycle("no-such-cycle")
    msg = str(info.value)
    assert msg.startswith("no-such-cycle")
    for name in PACKAGED_CYCLES:
        assert name in msg


def test_file_not_found(tmp_path):
    raises(tmp_path / "missing.csv", "no such file")


def test_bad_type():
    with pytest.raises(InputError):
        load_cycle(42)


def test_empty_file(tmp_path):
    raises(write(tmp_path, ""), "empty")


def test_only_comments(tmp_path):
    raises(write(tmp_path, "# nothing here\n# still nothing\n"), "empty", "only comments")


def test_only_header(tmp_path):
    raises(write(tmp_path, "# c\ntime_s,speed_mph\n"), "line 2", "found none")


def test_missing_time_column(tmp_path):
    raises(write(tmp_path, "t,speed_mph\n0,0\n1,1\n"), "line 1", "column time_s", "found columns t")


def test_missing_speed_column(tmp_path):
    raises(write(tmp_path, "time_s,speed\n0,0\n1,1\n"), "line 1",
           "speed_mph", "speed_m_s", "speed_km_h", "found columns time_s, speed")


def test_two_speed_columns(tmp_path):
    raises(write(tmp_path, "#\ntime_s,speed_mph,speed_km_h\n0,0,0\n1,1,1.6\n"),
           "line 2", "speed_mph and speed_km_h", "exactly one")


def test_duplicate_column(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph,time_s\n0,0,0\n1,1,1\n"), "line 1", "column time_s")


def test_wrong_cell_count(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph\n0,0\n1,1,7\n2,0\n"), "line 3", "expected 2", "found 3")


def test_non_numeric_cell(tmp_path):
    raises(write(tmp_path, "# x\ntime_s,speed_mph\n0,0\n1,fast\n"),
           "line 4", "column speed_mph", "'fast'")


@pytest.mark.parametrize("cell", ["nan", "inf", "-inf", "NaN"])
def test_nan_or_inf(tmp_path, cell):
    raises(write(tmp_path, f"time_s,speed_m_s\n0,0\n1,{cell}\n"),
           "line 3", "column speed_m_s", "finite", cell)


def test_non_finite_time(tmp_path):
    raises(write(tmp_path, "time_s,speed_m_s\n-inf,0\n1,0\n"), "line 2", "column time_s", "finite")


def test_negative_speed(tmp_path):
    raises(write(tmp_path, "time_s,speed_km_h\n0,0\n1,-3\n"), "line 3", "column speed_km_h", "-3")


def test_time_not_increasing(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph\n0,0\n1,1\n1,2\n"),
           "line 4", "column time_s", "strictly increasing", "1 s after 1 s on line 3")


def test_time_decreasing(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph\n0,0\n2,1\n1.5,2\n"),
           "line 4", "1.5 s after 2 s on line 3")


def test_absurd_grade(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph,grade_pct\n0,0,0\n1,1,-75\n"),
           "line 3", "column grade_pct", "-75")


def test_absurd_speed(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph\n0,0\n1,250\n"), "line 3", "column speed_mph", "250")


def test_one_row(tmp_path):
    raises(write(tmp_path, "time_s,speed_mph\n0,0\n"), "line 2", "at least 2", "found 1")


def test_not_utf8(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes("# Geschwindigkeit \u00fcber Zeit\ntime_s,speed_mph\n0,0\n".encode("latin-1"))
    raises(p, "line 1", "UTF-8")


def test_directory_is_not_a_file(tmp_path):
    raises(tmp_path, "is a directory")


@pytest.mark.parametrize("model", ["forward", "quasi-static"])
def test_a_schedule_not_at_rest_is_named_by_file_line_and_unit(tmp_path, model):
    """It loads (a schedule may be inspected), but a run refuses it in the file's own terms."""
    p = write(tmp_path, "# moving\ntime_s,speed_mph\n0,10\n10,0\n")
    cycle = load_cycle(p)
    with pytest.raises(InputError) as info:
        simulate("hmmwv", cycle, model=model)
    assert str(info.value) == (f"{p}: line 3, column speed_mph: expected 0 on the first data row "
                               "(a run starts at rest), found 10")


def test_a_cycle_not_at_rest_is_named_by_field_and_index():
    moving = Cycle("x", [0, 10], [0, 0])
    for cycle in (Cycle("x", [0, 10], [4.5, 0]), dataclasses.replace(moving, speed_m_s=[4.5, 0])):
        with pytest.raises(InputError, match=r"^cycle 'x': speed_m_s\[0\]: expected 0 \(a run starts "
                                             r"at rest\), found 4\.5$"):
            simulate("hmmwv", cycle)


def test_str_path_works(tmp_path):
    p = write(tmp_path, "time_s,speed_mph\n0,0\n1,1\n")
    assert isinstance(load_cycle(str(p)), Cycle)
    assert isinstance(load_cycle(Path(str(p))), Cycle)


def test_cycle_constructor_checks_shapes():
    with pytest.raises(InputError):
        Cycle("x", [0, 1, 2], [0, 1])
    with pytest.raises(InputError):
        Cycle("x", [0], [0])
