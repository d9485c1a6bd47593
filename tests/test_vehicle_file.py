"""Vehicle TOML files: the packaged truck loads; every kind of bad edit names file and key."""
import re

import numpy as np
import pytest

import isasim
from isasim.errors import InputError
from isasim.vehicle import _packaged_path

HMMWV_TEXT = _packaged_path("hmmwv").read_text()


def write(tmp_path, text, name="truck.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def edit(key, new_line):
    """The packaged file with the line setting ``key`` replaced (or removed when new_line is None)."""
    lines = HMMWV_TEXT.splitlines()
    out = []
    found = False
    for line in lines:
        if re.match(rf"^{re.escape(key)}\s*=", line):
            found = True
            if new_line is not None:
                out.append(new_line)
        else:
            out.append(line)
    assert found, key
    return "\n".join(out) + "\n"


def test_packaged_vehicle_loads_and_is_the_papers_truck():
    v = isasim.load_vehicle("hmmwv")
    assert v.engine.n_cyl == 8 and v.engine.displacement_m3 == pytest.approx(6.0e-3)
    assert tuple(v.transmission.ratios) == (2.48, 1.48, 1.00, 0.75)
    assert v.driveline.axle_ratio == pytest.approx(2.56 * 1.92)


def test_a_user_copy_loads_with_package_tables(tmp_path):
    v = isasim.load_vehicle(write(tmp_path, HMMWV_TEXT))
    assert v.body.mass_kg == isasim.load_vehicle("hmmwv").body.mass_kg


@pytest.mark.parametrize("key, line, words", [
    ("test_mass_kg", None, ["truck.toml", "[body]", "test_mass_kg", "missing"]),
    ("test_mass_kg", "test_mass_kg = -5.0", ["truck.toml", "test_mass_kg", "500"]),
    ("test_mass_kg", 'test_mass_kg = "heavy"', ["truck.toml", "test_mass_kg"]),
    ("cylinders", "cylinders = 8.5", ["truck.toml", "cylinders"]),
    ("rolling_resistance", "rolling_resistance = 0.9", ["truck.toml", "rolling_resistance", "0.1"]),
    ("gear_ratios", "gear_ratios = [2.48, 1.48, 1.00]", ["truck.toml", "gear_efficiency"]),
    ("gear_ratios", "gear_ratios = [1.48, 2.48, 1.00, 0.75]", ["truck.toml", "gear_ratios", "decrease"]),
    ("idle_speed_rpm", "idle_speed_rpm = 3400.0", ["truck.toml", "idle_speed_rpm", "3000"]),
    ("rated_speed_rpm", "rated_speed_rpm = 3700.0", ["truck.toml", "idle_speed_rpm", "increase"]),
    ("downshift_light_mph", "downshift_light_mph = [6.0, 25.0, 26.0]", ["truck.toml", "shift", "below"]),
    ("fuel_map", 'fuel_map = "nowhere.csv"', ["truck.toml", "fuel_map", "nowhere.csv"]),
])
def test_bad_values_name_file_and_key(tmp_path, key, line, words):
    path = write(tmp_path, edit(key, line))
    with pytest.raises(InputError) as err:
        isasim.load_vehicle(path)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_unknown_key_is_rejected_with_a_suggestion(tmp_path):
    path = write(tmp_path, HMMWV_TEXT.replace("[body]\n", "[body]\ntest_mas_kg = 3000.0\n"))
    with pytest.raises(InputError, match=r"test_mas_kg.*test_mass_kg"):
        isasim.load_vehicle(path)


def test_toml_syntax_error_names_the_line(tmp_path):
    path = write(tmp_path, HMMWV_TEXT.replace("cylinders = 8", "cylinders = = 8"))
    with pytest.raises(InputError, match=r"truck.toml.*line \d+"):
        isasim.load_vehicle(path)


def test_a_file_saved_with_a_byte_order_mark_loads(tmp_path):
    """Windows editors save UTF-8 with a BOM; a CSV with one is read, so is a TOML file."""
    base = tmp_path / "base.toml"
    base.write_bytes(b"\xef\xbb\xbf" + HMMWV_TEXT.replace("name = \"hmmwv\"", "name = \"bom\"").encode())
    child = tmp_path / "child.toml"
    child.write_bytes(b"\xef\xbb\xbf" + b'extends = "base.toml"\n[body]\ntest_mass_kg = 4000.0\n')
    veh = isasim.load_vehicle(child)
    assert veh.name == "bom" and veh.body.mass_kg == 4000.0


def test_extends_changes_only_the_given_keys(tmp_path):
    path = write(tmp_path, 'extends = "hmmwv"\nname = "light"\n[body]\ntest_mass_kg = 3000.0\n')
    v = isasim.load_vehicle(path)
    base = isasim.load_vehicle("hmmwv")
    assert v.name == "light" and v.body.mass_kg == 3000.0
    assert v.body.drag_area_m2 == base.body.drag_area_m2
    lighter = isasim.simulate(v, "nycc").summary()["fuel_kg"]
    assert lighter < isasim.simulate(base, "nycc").summary()["fuel_kg"]


def test_unknown_vehicle_name_lists_the_packaged_ones():
    with pytest.raises(InputError, match="hmmwv"):
        isasim.load_vehicle("tank")


def test_source_files_follow_extends(tmp_path):
    from isasim.vehicle import source_files
    middle = write(tmp_path, 'extends = "hmmwv-isa"\nname = "mid"\n', "mid.toml")
    top = write(tmp_path, 'extends = "mid.toml"\nname = "top"\n[body]\ntest_mass_kg = 3000.0\n', "top.toml")
    v = isasim.load_vehicle(top)
    assert source_files(v) == [_packaged_path("hmmwv"), _packaged_path("hmmwv-isa"), middle, top]
    assert source_files(v.modified({"body": {"test_mass_kg": 3100.0}})) == source_files(v)
    assert v.name == "top" and v.is_hybrid and v.body.mass_kg == 3000.0 + v.values["body"]["added_mass_kg"]


def test_extends_a_misspelt_vehicle_lists_the_packaged_ones(tmp_path):
    path = write(tmp_path, 'extends = "hmmwvv"\nname = "x"\n', "x.toml")
    from isasim.vehicle import PACKAGED_VEHICLES
    with pytest.raises(InputError, match=re.escape(f"packaged: {', '.join(PACKAGED_VEHICLES)})")) as info:
        isasim.load_vehicle(path)
    assert str(info.value).startswith(f'{path}: extends = "hmmwvv": no such file (relative to {tmp_path})')


def test_a_directory_as_the_vehicle_says_it_is_one(tmp_path):
    from isasim.vehicle import PACKAGED_VEHICLES
    with pytest.raises(InputError, match=re.escape("is a directory; expected a vehicle TOML file or one of "
                                                   + ", ".join(PACKAGED_VEHICLES))):
        isasim.load_vehicle(tmp_path)


def test_a_soc_window_out_of_order_says_the_values_found(tmp_path):
    path = write(tmp_path, 'extends = "hmmwv-isa"\nname = "w"\n[battery]\nsoc_min = 0.85\nsoc_max = 0.35\n', "w.toml")
    with pytest.raises(InputError, match=r"\[battery\] soc_min, initial_soc, soc_max: need soc_min < soc_max .*"
                                         r"found 0.85, 0.5, 0.35$"):
        isasim.load_vehicle(path)


def test_circular_extends_is_an_input_error(tmp_path):
    write(tmp_path, 'extends = "b.toml"\nname = "a"\n', "a.toml")
    write(tmp_path, 'extends = "a.toml"\nname = "b"\n', "b.toml")
    with pytest.raises(InputError, match='b.toml: extends = "a.toml": circular extends'):
        isasim.load_vehicle(tmp_path / "a.toml")


# --- table axes: every axis of a table a user supplies is checked in the file's order, row by row

def copied(tmp_path, source):
    """``isasim new-vehicle t --from SOURCE --copy-tables`` in ``tmp_path``: the TOML and its tables folder."""
    from isasim.template import new_vehicle
    new_vehicle(tmp_path / "t.toml", source, copy_tables=True)
    return tmp_path / "t.toml", tmp_path / "t-tables"


def edit_rows(path, change):
    """Apply ``change(rows)`` to the data rows (lists of cells) of a CSV file, header and comments
    kept; the line number of each data row."""
    lines = path.read_text().splitlines()
    data = [n for n, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")][1:]
    rows = [lines[n].split(",") for n in data]
    change(rows)
    for n, row in zip(data, rows):
        lines[n] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    return [n + 1 for n in data], rows


def reverse(rows):                # the reviewer's: speeds descending
    rows.reverse()
    return 1


def swap_adjacent(rows):
    rows[3], rows[4] = rows[4], rows[3]
    return 4


def repeat(rows, col=0):
    rows[2][col] = rows[1][col]
    return 2


def first_group_last(rows):       # a long-format map's lowest speed moved to the end
    k = sum(r[0] == rows[0][0] for r in rows)
    rows[:] = rows[k:] + rows[:k]
    return len(rows) - k


def speed_again(rows):            # the last speed's rows given the first speed again
    j = next(i for i in range(len(rows)) if rows[i][0] == rows[-1][0])
    for r in rows[j:]:
        r[0] = rows[0][0]
    return j


def torque_swapped(rows):
    rows[0], rows[1] = rows[1], rows[0]
    return 1


def torque_repeated(rows):
    rows[1][1] = rows[0][1]
    return 1


CURVE = [reverse, swap_adjacent, repeat]
AXES = [  # (vehicle, section, key, table, change, axis column index, words)
    *[("hmmwv", "engine", key, table, change, 0, "strictly increasing") for change in CURVE
      for key, table in (("full_load", "engine_vt365_fullload.csv"), ("friction", "engine_chrono_hmmwv_friction.csv"),
                         ("fuel_map_full_load", "engine_advisor_ci119_fullload.csv"))],
    *[("hmmwv", "torque_converter", "curves", "tc_advisor_144k.csv", change, 0, "strictly increasing")
      for change in CURVE],
    *[("hmmwv-isa", "battery", "module_table", "battery_advisor_pb12_module.csv", change, 0, "strictly increasing")
      for change in CURVE],
]
MAPS = [("hmmwv", "engine", "fuel_map", "engine_advisor_ci119_fuel_map.csv"),
        ("hmmwv-isa", "isa", "efficiency_map", "isa_advisor_pm8_efficiency.csv")]


@pytest.mark.parametrize("source, section, key, table, change, col, words", AXES,
                         ids=[f"{a[2]}-{a[4].__name__}" for a in AXES])
def test_a_table_axis_out_of_order_or_repeated_is_refused_by_file_line_and_column(
        tmp_path, source, section, key, table, change, col, words):
    """A table's rows out of order (descending, two swapped) or an axis value repeated is refused,
    not sorted or read as a flat curve, naming the vehicle file and key, then the table's file,
    the line and column, what was expected and the row before (issue: the full-load curve
    reversed ran with 470 N*m at every speed)."""
    toml, folder = copied(tmp_path, source)
    wanted = []
    lines, rows = edit_rows(folder / table, lambda rows: wanted.append(change(rows)))
    i = wanted[0]
    header = (folder / table).read_text().splitlines()[lines[0] - 2].split(",")
    with pytest.raises(InputError) as info:
        isasim.load_vehicle(toml)
    msg = str(info.value)
    assert msg.startswith(f'{toml}: [{section}] {key} = "t-tables/{table}": '), msg
    assert f"{folder / table}: line {lines[i]}, column {header[col]}: expected {header[col]} {words}" in msg, msg
    assert msg.endswith(f", found {rows[i][col]} after {rows[i - 1][col]} on line {lines[i - 1]}"), msg
    assert "\n" not in msg


@pytest.mark.parametrize("source, section, key, table", MAPS, ids=[m[2] for m in MAPS])
@pytest.mark.parametrize("change", [speed_again, torque_repeated])
def test_a_map_point_given_twice_is_refused_by_file_and_lines(tmp_path, source, section, key, table, change):
    """A long-format map with a (speed, torque) point given twice is ambiguous: refused, naming both lines
    (a repeated torque at one speed loaded before)."""
    toml, folder = copied(tmp_path, source)
    wanted = []
    lines, rows = edit_rows(folder / table, lambda rows: wanted.append(change(rows)))
    with pytest.raises(InputError) as info:
        isasim.load_vehicle(toml)
    msg = str(info.value)
    assert msg.startswith(f'{toml}: [{section}] {key} = "t-tables/{table}": '), msg
    assert f"{folder / table}: line " in msg and "expected each point of the map once, found" in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize("source, section, key, table", MAPS, ids=[m[2] for m in MAPS])
@pytest.mark.parametrize("change", [first_group_last, torque_swapped, lambda rows: rows.reverse()])
def test_a_map_in_another_row_order_is_the_same_map(tmp_path, source, section, key, table, change):
    """A long-format map is a set of points: listed in any order (a speed's rows moved to the end, two
    rows swapped, all reversed, as other tools write them) it gives the same vehicle, bit for bit."""
    toml, folder = copied(tmp_path, source)
    before = isasim.load_vehicle(toml)
    edit_rows(folder / table, change)
    after = isasim.load_vehicle(toml)
    part = {"engine": lambda v: v.engine, "isa": lambda v: v.isa}[section]
    for field in part(before)._fields:
        a, b = getattr(part(before), field), getattr(part(after), field)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, field


def test_an_axis_out_of_order_is_refused_also_after_the_table_was_read_without_axes(tmp_path):
    """A table read before without an axis rule (``read_table`` of the API) is not remembered for
    a vehicle's key, which has one."""
    from isasim.formats.engine_tables import read_engine_table
    from isasim.schema import read_table
    toml, folder = copied(tmp_path, "hmmwv")
    edit_rows(folder / "engine_vt365_fullload.csv", reverse)
    assert read_table(folder / "engine_vt365_fullload.csv", ("speed_rad_s", "torque_Nm"), read_engine_table)
    with pytest.raises(InputError, match="expected speed_rad_s strictly increasing"):
        isasim.load_vehicle(toml)
