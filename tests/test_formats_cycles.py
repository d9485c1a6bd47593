"""Schedules in standard formats (isasim.formats): EPA schedule text files, VECTO driving cycles,
detection by content; round trips, the distance-to-time conversion and located errors."""
import numpy as np
import pytest

from isasim.cycles import PACKAGED_CYCLES, Cycle, load_cycle
from isasim.errors import InputError
from isasim.formats import epa, vecto
from isasim.formats.detect import detect
from isasim.units import KMH_TO_M_S, MPH_TO_M_S

PACKAGED = [name for name in PACKAGED_CYCLES]


def write(tmp_path, text, name="cycle.txt"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8", newline="")
    return path


def error(path, *parts, **kw):
    """Load ``path``; expect an InputError starting with the path and naming ``parts``."""
    with pytest.raises(InputError) as info:
        load_cycle(path, **kw)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    for part in parts:
        assert part in msg, msg
    return msg


def standstills(cycle):
    """(distance [m], duration [s]) of every interval between two samples at rest."""
    t, v = cycle.time_s, cycle.speed_m_s
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
    out, i = [], 0
    while i < len(t) - 1:
        j = i
        while j + 1 < len(t) and v[j] == 0.0 and v[j + 1] == 0.0:
            j += 1
        if j > i:
            out.append((s[i], t[j] - t[i]))
        i = j + 1
    return out


# --- EPA ---------------------------------------------------------------------

@pytest.mark.parametrize("name", PACKAGED)
def test_epa_round_trip_of_every_packaged_schedule(tmp_path, name):
    c = load_cycle(name)
    path = write(tmp_path, epa.epa_text(c), f"{name}col.txt")
    for fmt in ("auto", "epa"):
        back = load_cycle(path, format=fmt)
        assert np.array_equal(back.time_s, c.time_s)
        assert np.max(np.abs(back.speed_m_s - c.speed_m_s)) <= 0.5e-3 * MPH_TO_M_S + 1e-12  # 3 decimals of mph
        assert back.description.startswith(f"{name.upper()}.TXT")
    assert detect(path.read_text(), str(path)) == "epa"


def test_epa_file_as_published(tmp_path):
    """EPA's layout: DOS line ends, a title with a tab, headings separated by spaces, tab rows."""
    path = write(tmp_path, "UDDSCOL.TXT\tEPA Urban Dynamometer Driving Schedule\r\n"
                           "Test Time, secs Target Speed, mph\r\n0\t0\r\n1\t0\r\n2\t3\r\n3\t5.9\r\n", "uddscol.txt")
    c = load_cycle(path)
    assert np.array_equal(c.time_s, [0, 1, 2, 3])
    assert np.allclose(c.speed_m_s, np.array([0, 0, 3, 5.9]) * MPH_TO_M_S)
    assert c.description == "UDDSCOL.TXT EPA Urban Dynamometer Driving Schedule"
    assert np.all(c.grade_rad == 0.0)


def test_epa_other_speed_unit(tmp_path):
    path = write(tmp_path, "my route\nTime, s\tSpeed, km/h\n0 0\n10 36\n")
    assert load_cycle(path).speed_m_s[1] == pytest.approx(10.0)


def test_epa_writer_refuses_grade():
    c = load_cycle("udds")
    graded = Cycle("g", c.time_s, c.speed_m_s, np.full(c.time_s.shape, 0.01))
    with pytest.raises(InputError, match="grade"):
        epa.epa_text(graded)


HEAD = "TITLE\tsome schedule\nTest Time, secs\tTarget Speed, mph\n"


@pytest.mark.parametrize("body, parts", [
    ("0\t0\n1\tfast\n", ["line 4, column 2 (speed [mph])", "expected a number", "'fast'"]),
    ("0\t0\n1\n", ["line 4", "expected 2 cells (time [s], speed [mph]), found 1"]),
    ("0\t0\n1\t2\t3\n", ["line 4", "expected 2 cells", "found 3"]),
    ("0\t0\n2\t1\n1\t2\n", ["line 5, column 1 (time [s])", "expected time strictly increasing", "1 after 2 on line 4"]),
    ("0\t0\n1\t-2\n", ["line 4, column 2 (speed [mph])", "expected speed >= 0", "found -2"]),
    ("0\t0\n1\tnan\n", ["line 4, column 2 (speed [mph])", "expected a finite number"]),
    ("0\t0\n", ["line 3", "expected at least 2 data rows, found 1"]),
    ("", ["line 2", "expected at least 2 data rows after the headings, found none"]),
])
def test_epa_malformed(tmp_path, body, parts):
    error(write(tmp_path, HEAD + body), *parts, format="epa")


def test_epa_heading_without_a_unit(tmp_path):
    error(write(tmp_path, "TITLE\nTest Time, secs\tTarget Speed\n0 0\n1 1\n"),
          "line 2", "expected column headings naming the speed unit", "mph", format="epa")


def test_epa_title_only_and_empty(tmp_path):
    error(write(tmp_path, "TITLE\n"), "line 1", "expected a heading line", format="epa")
    error(write(tmp_path, "\n\n"), "empty file", format="epa")


# --- VECTO: time-based ---------------------------------------------------------

@pytest.mark.parametrize("name", PACKAGED)
def test_vecto_time_based_round_trip(tmp_path, name):
    c = load_cycle(name)
    grade = 0.03 * np.sin(c.time_s / 97.0)                      # the format has grade: exercise it
    c = Cycle(name, c.time_s, c.speed_m_s, grade, c.description)
    path = write(tmp_path, vecto.time_text(c), f"{name}.vdri")
    back = load_cycle(path)
    assert np.array_equal(back.time_s, c.time_s)
    assert np.max(np.abs(back.speed_m_s - c.speed_m_s)) <= 0.5e-6 * KMH_TO_M_S + 1e-12   # 6 decimals of km/h
    assert np.max(np.abs(np.tan(back.grade_rad) - np.tan(c.grade_rad))) <= 0.5e-8 + 1e-15  # 6 decimals of %
    assert detect(path.read_text(), str(path)) == "vecto"


def test_vecto_time_ignores_s_like_vecto(tmp_path):
    c = load_cycle(write(tmp_path, "<t>,<s>,<v>\n0,5,0\n1,3,3.6\n"))       # s decreasing: ignored
    assert np.allclose(c.speed_m_s, [0, 1])


def test_vecto_columns_not_read_are_named_in_a_warning(tmp_path, capsys):
    """Padd (auxiliary power) and the like are not modelled: the user is told, in Python and on the
    command line, instead of getting a lower fuel figure without a word."""
    from isasim.cli import main
    from isasim.errors import InputWarning
    path = write(tmp_path, "s [m], v [km/h], grad [%], stop [s], Padd [kW]\n0,0,0,2,1.5\n400,40,0,0,1.5\n"
                           "800,0,0,0,1.5\n", name="aux.vdri")
    with pytest.warns(InputWarning, match=r"column Padd \[kW\] ignored"):
        load_cycle(path)
    assert main(["run", "--vehicle", "hmmwv", "--cycle", str(path), "--json"]) == 0
    err = capsys.readouterr().err
    assert "isasim: warning: " in err and "Padd [kW] ignored" in err and "Warning" not in err


# --- VECTO: distance-based -----------------------------------------------------

@pytest.mark.parametrize("name", PACKAGED)
def test_vecto_distance_round_trip_keeps_distance_and_stops(tmp_path, name):
    """A schedule written as a distance-based cycle (stops as stop times) and read back: the
    converted schedule drives the same distance and stands still at the same places for the
    same times (its speeds between stops follow the 1 m/s^2 conversion, not the original)."""
    c = load_cycle(name)
    path = write(tmp_path, vecto.distance_text(c), f"{name}.vdri")
    back = load_cycle(path)
    assert back.distance_m == pytest.approx(c.distance_m, abs=1e-3)      # rows at 0.1 mm
    mine, theirs = standstills(back), standstills(c)
    assert theirs[0][0] == 0.0          # every packaged schedule starts standing (else VECTO's 1 s start stop)
    assert len(mine) == len(theirs)
    for (s1, d1), (s2, d2) in zip(mine, theirs):
        assert s1 == pytest.approx(s2, abs=2e-3) and d1 == pytest.approx(d2, abs=1e-4)
    a = np.diff(back.speed_m_s) / np.diff(back.time_s)
    assert a.max() <= vecto.ACCEL_M_S2 * (1 + 1e-9) and a.min() >= -vecto.DECEL_M_S2 * (1 + 1e-9)


def test_vecto_distance_closed_form(tmp_path):
    """Stand 5 s, 0 -> 72 km/h at 1 m/s^2 (20 s, 200 m), cruise, brake at 1 m/s^2 to rest exactly
    at 2000 m (20 s, 200 m), stand 10 s: 5 + 20 + 1600/20 + 20 + 10 = 135 s."""
    path = write(tmp_path, "# test\ns [m], v [km/h], stop [s], grad [%]\n0,0,5,0\n1000,72,0,0\n2000,0,10,0\n")
    c = load_cycle(path)
    assert c.duration_s == pytest.approx(135.0)
    assert c.distance_m == pytest.approx(2000.0)
    assert c.speed_m_s.max() == pytest.approx(20.0)
    assert standstills(c) == [(0.0, 5.0), (pytest.approx(2000.0), pytest.approx(10.0))]
    assert c.speed_at(15.0) == pytest.approx(10.0)                       # 10 s into the launch
    assert c.speed_at(135.0 - 10.0 - 5.0) == pytest.approx(5.0)          # 5 s before rest
    fast = vecto.load(path, accel_m_s2=2.0, decel_m_s2=0.5)
    assert fast.duration_s == pytest.approx(5 + 10 + (2000 - 100 - 400) / 20 + 40 + 10)
    assert fast.distance_m == pytest.approx(2000.0)


def test_vecto_distance_short_segment_is_a_triangle(tmp_path):
    """Too short to reach 90 km/h between two stops 100 m apart: accelerate to sqrt(a L) = 10 m/s
    at the middle and brake to rest, 10 s each way."""
    c = load_cycle(write(tmp_path, "<s>,<v>,<grad>,<stop>\n0,0,0,1\n50,90,0,0\n100,0,0,1\n"))
    assert c.speed_m_s.max() == pytest.approx(10.0)
    assert c.duration_s == pytest.approx(22.0)


def test_vecto_distance_starts_and_ends_like_vecto(tmp_path):
    standing = load_cycle(write(tmp_path, "<s>,<v>,<stop>\n0,0,0\n100,36,0\n", "a.vdri"))
    assert standstills(standing)[0] == (0.0, 1.0)                 # a first row at rest stands 1 s
    rolling = load_cycle(write(tmp_path, "<s>,<v>,<stop>\n0,36,0\n100,36,0\n", "b.vdri"))
    assert rolling.speed_m_s[0] == pytest.approx(10.0) and rolling.duration_s == pytest.approx(10.0)


def test_vecto_distance_grade_is_linear_in_distance(tmp_path):
    c = load_cycle(write(tmp_path, "<s>,<v>,<grad>,<stop>\n0,36,0,0\n100,36,2,0\n200,36,2,0\n"))
    assert np.allclose(np.tan(c.grade_rad), np.interp(10.0 * c.time_s, [0, 100, 200], [0, 0.02, 0.02]))


@pytest.mark.parametrize("text, parts", [
    ("<s>,<v>,<stop>\n0,0,1\n10,x,0\n", ["line 3, column v", "expected a number", "'x'"]),
    ("<s>,<v>,<stop>\n0,0,1\n10,5\n", ["line 3", "expected 3 cells (<s>, <v>, <stop>), found 2: 10,5"]),
    ("<s>,<v>,<stop>\n0,0,1\n10,5,0\n10,5,0\n", ["line 4, column s", "expected s strictly increasing",
                                                 "10 after 10 on line 3"]),
    ("<s>,<v>,<stop>\n0,0,1\n10,-5,0\n", ["line 3, column v", "expected speed >= 0", "found -5"]),
    ("<s>,<v>,<stop>\n0,0,1\n10,5,-2\n", ["line 3, column stop", "expected a stop time >= 0 s"]),
    ("<s>,<v>\n0,0\n10,5\n", ["line 1", "expected a <stop> column"]),
    ("s [m],v [mph],stop [s]\n0,0,1\n10,5,0\n", ["line 1, column v", "expected unit [km/h], found [mph]"]),
    ("<s>,<v>,<stop>\n0,10,0\n10,0,0\n20,0,0\n", ["line 3", "expected a positive target speed", "to s = 20 m"]),
    ("<s>,<v>,<stop>\n0,10,0\n", ["line 2", "expected at least 2 data rows, found 1"]),
    ("<s>,<v>,<grad>,<stop>\n0,0,0,1\n10,5,70,0\n", ["line 3, column grad", "expected |grade| <= 60 %"]),
    ("# only a comment\n", ["empty file", "VECTO cycle header"]),
    ("<v>,<grad>\n0,0\n30,0\n", ["line 1", "expected a <t> column", "VECTO reads as 1 Hz", "add <t>"]),
])
def test_vecto_malformed(tmp_path, text, parts):
    error(write(tmp_path, text, "bad.vdri"), *parts, format="vecto")


def test_vecto_bad_limits():
    with pytest.raises(InputError, match="accel_m_s2"):
        vecto.parse("<s>,<v>,<stop>\n0,0,1\n10,5,0\n", "x", "x", accel_m_s2=0.0)


# --- detection and load_cycle(format=) --------------------------------------------

@pytest.mark.parametrize("text, words", [
    ("EPA.TXT\tx\nTest Time, secs\tTarget Speed, mph\n0\t10\n1\t0\n",
     "line 3, column 2 (speed [mph]): expected 0 on the first data row (a run starts at rest), found 10"),
    ("<t>,<v>\n0,18\n1,0\n", "line 2, column v: expected 0 on the first data row (a run starts at rest), "
                              "found 18"),
    ("<s>,<v>,<stop>\n0,40,0\n100,40,0\n", "line 2, columns v and stop: expected v = 0 or a stop time "
                                           "> 0 on the first row (a run starts at rest), found 40 and 0"),
])
def test_a_file_not_starting_at_rest_is_named_in_its_own_terms(tmp_path, text, words):
    from isasim.simulation.simulate import simulate
    path = write(tmp_path, text, name="moving.txt")
    with pytest.raises(InputError) as info:
        simulate("hmmwv", load_cycle(path))
    assert str(info.value) == f"{path}: {words}"


@pytest.mark.parametrize("text, fmt", [
    ("# my route\ntime_s,speed_mph\n0,0\n1,2\n", "csv"),
    ("Speed_MPH, Time_s\n0,0\n1,2\n", "csv"),
    (HEAD + "0\t0\n1\t1\n", "epa"),
    ("<s>,<v>,<grad>,<stop>\n0,0,0,2\n100,50,0,0\n", "vecto"),
    ("# c\nt [s], v [km/h]\n0,0\n1,2\n", "vecto"),
])
def test_auto_detection(tmp_path, text, fmt):
    path = write(tmp_path, text)
    assert detect(text, str(path)) == fmt
    auto, explicit = load_cycle(path), load_cycle(path, format=fmt)
    assert np.array_equal(auto.time_s, explicit.time_s) and np.array_equal(auto.speed_m_s, explicit.speed_m_s)


def test_unknown_format_is_a_clear_error(tmp_path):
    path = write(tmp_path, "hello,world\n1,2\n3,4\n")
    msg = error(path, "line 1", "cannot tell the schedule format", "'hello,world'", "time_s", "<s>,<v>,<stop>",
                "Test Time, secs", "--format csv|epa|vecto")
    assert "\n" not in msg
    error(write(tmp_path, "\n \n", "empty.txt"), "empty file", "a drive schedule")


def test_explicit_format_wrong_for_the_file(tmp_path):
    path = write(tmp_path, HEAD + "0\t0\n1\t1\n")
    error(path, "line 1", "expected a time_s column", format="csv")
    error(path, "line 1", "expected a VECTO cycle header", format="vecto")


def test_unknown_format_name_and_packaged_name(tmp_path):
    with pytest.raises(InputError, match="unknown schedule format; expected one of auto, csv, epa, vecto"):
        load_cycle(write(tmp_path, HEAD + "0\t0\n1\t1\n"), format="xml")
    with pytest.raises(InputError, match="a packaged cycle"):
        load_cycle("udds", format="epa")
