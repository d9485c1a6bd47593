"""Engine tables from VECTO .vmap / .vfld files and CSV with units in the names
(isasim.formats.engine_tables), read through a vehicle TOML."""
import numpy as np
import pytest

from isasim.errors import InputError
from isasim.formats.engine_tables import read_engine_table, vfld_text, vmap_text
from isasim.schema import read_table, resolve_table_path
from isasim.units import RPM_TO_RAD_S
from isasim.vehicle import load_vehicle

MAP = ("speed_rad_s", "torque_Nm", "fuel_kg_s")
CURVE = ("speed_rad_s", "torque_Nm")
FRICTION = ("speed_rad_s", "friction_torque_Nm")


def packaged(name, columns):
    return read_table(resolve_table_path(f"package:{name}", None), columns)


@pytest.fixture(scope="module")
def ci119():
    return packaged("engine_advisor_ci119_fuel_map.csv", MAP)


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def same(a, b, rtol=1e-9):
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_allclose(a[k], b[k], rtol=rtol, atol=0.0, err_msg=k)


def test_vmap_round_trip(tmp_path, ci119):
    path = write(tmp_path, "ci119.vmap", vmap_text(ci119["speed_rad_s"], ci119["torque_Nm"], ci119["fuel_kg_s"],
                                                    "ADVISOR FC_CI119\nin VECTO units"))
    assert path.read_text().splitlines()[2] == "engine speed [rpm], torque [Nm], fuel consumption [g/h]"
    same(read_engine_table(path, MAP), ci119)             # 10 significant digits


def test_plain_csv_in_other_units(tmp_path, ci119):
    rows = ["speed_rpm,torque_Nm,fuel_g_h,comment"]
    rows += [f"{float(w / RPM_TO_RAD_S)!r},{float(t)!r},{float(f * 3.6e6)!r},x" for w, t, f in zip(*(ci119[c] for c in MAP))]
    same(read_engine_table(write(tmp_path, "map.csv", "\n".join(rows) + "\n"), MAP), ci119, rtol=1e-12)


def test_vmap_drops_the_motoring_and_zero_torque_rows(tmp_path):
    text = ("engine speed [rpm],torque [Nm],fuel consumption [g/h]\n"
            "600,-45,0\n600,0,767\n600,100,1759\n600,200,2890\n800,-50,0\n800,100,2000\n800,200,3300\n")
    t = read_engine_table(write(tmp_path, "a.vmap", text), MAP)
    assert np.array_equal(t["torque_Nm"], [100, 200, 100, 200])
    np.testing.assert_allclose(t["fuel_kg_s"], np.array([1759, 2890, 2000, 3300]) / 3.6e6)
    np.testing.assert_allclose(t["speed_rad_s"], np.array([600, 600, 800, 800]) * RPM_TO_RAD_S)


def test_vfld_round_trip_gives_full_load_and_friction(tmp_path):
    full = packaged("engine_vt365_fullload.csv", CURVE)
    fric = packaged("engine_chrono_hmmwv_friction.csv", FRICTION)
    axis = np.union1d(full["speed_rad_s"], fric["speed_rad_s"])
    path = write(tmp_path, "e.vfld", vfld_text(axis, np.interp(axis, full["speed_rad_s"], full["torque_Nm"]),
                                               np.interp(axis, fric["speed_rad_s"], fric["friction_torque_Nm"])))
    got_full, got_fric = read_engine_table(path, CURVE), read_engine_table(path, FRICTION)
    np.testing.assert_allclose(np.interp(full["speed_rad_s"], got_full["speed_rad_s"], got_full["torque_Nm"]),
                               full["torque_Nm"], rtol=1e-9)
    np.testing.assert_allclose(np.interp(fric["speed_rad_s"], got_fric["speed_rad_s"],
                                         got_fric["friction_torque_Nm"]), fric["friction_torque_Nm"], rtol=1e-9)
    assert np.all(got_fric["friction_torque_Nm"] >= 0.0)          # VECTO's motoring torque is negative


def test_a_vehicle_with_vecto_engine_files_has_the_same_engine(tmp_path, ci119):
    """hmmwv with its fuel map as a .vmap and its full-load and friction curves in one .vfld
    builds the same engine tables as the packaged CSVs."""
    full = packaged("engine_vt365_fullload.csv", CURVE)
    fric = packaged("engine_chrono_hmmwv_friction.csv", FRICTION)
    own = packaged("engine_advisor_ci119_fullload.csv", CURVE)
    axis = np.union1d(full["speed_rad_s"], fric["speed_rad_s"])
    write(tmp_path, "map.vmap", vmap_text(*(ci119[c] for c in MAP)))
    write(tmp_path, "own.vfld", vfld_text(own["speed_rad_s"], own["torque_Nm"], 0 * own["torque_Nm"]))
    write(tmp_path, "engine.vfld", vfld_text(axis, np.interp(axis, full["speed_rad_s"], full["torque_Nm"]),
                                             np.interp(axis, fric["speed_rad_s"], fric["friction_torque_Nm"])))
    toml = write(tmp_path, "truck.toml", 'extends = "hmmwv"\nname = "truck"\n[engine]\nfuel_map = "map.vmap"\n'
                 'fuel_map_full_load = "own.vfld"\nfull_load = "engine.vfld"\nfriction = "engine.vfld"\n')
    a, b = load_vehicle("hmmwv").engine, load_vehicle(toml).engine
    for field, atol in (("fuel_axis_kg", 0.0), ("max_fuel_kg", 0.0), ("torque_table_Nm", 1e-6),
                        ("friction_Nm", 1e-6), ("full_load_Nm", 1e-6)):      # 10 digits in the files
        np.testing.assert_allclose(getattr(b, field), getattr(a, field), rtol=1e-8, atol=atol, err_msg=field)


@pytest.mark.parametrize("text, parts", [
    ("engine speed [rpm],torque [Nm]\n600,100\n800,100\n", ["line 1", "expected a column fuel_kg_s",
                                                            "fuel consumption [g/h]", "fuel_g_h"]),
    ("engine speed [rpm],torque [Nm],fuel consumption [g/h]\n600,100,1759\n600,abc,2000\n",
     ["line 3, column torque [Nm]", "expected a number", "'abc'"]),
    ("engine speed [rpm],torque [Nm],fuel consumption [g/h]\n600,100,1759\n600,200\n",
     ["line 3", "expected 3 cells", "found 2"]),
    ("engine speed [rpm],torque [Nm],fuel consumption [g/h]\n600,100,inf\n600,200,2\n",
     ["line 2, column fuel consumption [g/h]", "expected a finite number"]),
    ("engine speed [rpm],torque [Nm],fuel consumption [g/h]\n600,100,1759\n", ["line 2", "at least 2 data rows"]),
    ("# nothing but a comment\n", ["empty file", "speed_rad_s, torque_Nm, fuel_kg_s"]),
])
def test_malformed_tables(tmp_path, text, parts):
    path = write(tmp_path, "bad.vmap", text)
    with pytest.raises(InputError) as info:
        read_engine_table(path, MAP)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    for part in parts:
        assert part in msg, msg


VFLD = "engine speed [rpm], full load torque [Nm], motoring torque [Nm]\n"
VMAP = "engine speed [rpm],torque [Nm],fuel consumption [g/h]\n"


@pytest.mark.parametrize("name, text, columns, axes, parts", [
    ("e.vfld", VFLD + "600,300,-40\n1200,400,-50\n1000,420,-45\n", CURVE, ("speed_rad_s",),
     ["line 4, column engine speed [rpm]: expected engine speed [rpm] strictly increasing, found 1000 after 1200 "
      "on line 3"]),
    ("e.vfld", VFLD + "600,300,-40\n600,400,-50\n", FRICTION, ("speed_rad_s",),
     ["line 3, column engine speed [rpm]: expected engine speed [rpm] strictly increasing, found 600 after 600"]),
    ("a.vmap", VMAP + "600,0,767\n600,100,1759\n600,0,800\n600,200,2890\n", MAP, ("speed_rad_s", "torque_Nm"),
     ["line 4, columns engine speed [rpm], torque [Nm]: expected each point of the map once, found 600, 0 again "
      "(line 2)"]),      # rows later dropped (torque 0) are checked too
], ids=["vfld-descending", "vfld-repeated", "vmap-point-twice"])
def test_an_axis_out_of_order_is_named_in_the_files_own_terms(tmp_path, name, text, columns, axes, parts):
    """With ``axes`` (as a vehicle's keys read them) rows out of order are refused, not sorted: the
    column by its header, the values as written (rpm, not rad/s); without, the file reads."""
    path = write(tmp_path, name, text)
    with pytest.raises(InputError) as info:
        read_engine_table(path, columns, axes)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    for part in parts:
        assert part in msg, msg
    assert read_engine_table(path, columns)


def test_malformed_table_named_by_the_vehicle_file(tmp_path):
    write(tmp_path, "bad.vmap", "engine speed [rpm],torque [Nm],fuel consumption [g/h]\n600,100,1\n600,x,2\n")
    toml = write(tmp_path, "t.toml", 'extends = "hmmwv"\nname = "t"\n[engine]\nfuel_map = "bad.vmap"\n')
    with pytest.raises(InputError) as info:
        load_vehicle(toml)
    msg = str(info.value)
    assert msg.startswith(f"{toml}: [engine] fuel_map = \"bad.vmap\": {tmp_path / 'bad.vmap'}: line 3, column torque"), msg


def test_a_table_read_again_is_parsed_again_only_when_the_file_changed(tmp_path, ci119):
    """``read_table`` with a reader: an unchanged file gives equal arrays (own copies); an edited file
    (another size) gives its new contents, never the remembered ones."""
    path = write(tmp_path, "ci119.vmap", vmap_text(ci119["speed_rad_s"], ci119["torque_Nm"], ci119["fuel_kg_s"]))
    first = read_table(path, MAP, read_engine_table)
    again = read_table(path, MAP, read_engine_table)
    same(first, again, rtol=0.0)
    again["fuel_kg_s"][0] = -1.0                       # the caller's copy, not the remembered table
    assert read_table(path, MAP, read_engine_table)["fuel_kg_s"][0] == first["fuel_kg_s"][0]
    write(tmp_path, "ci119.vmap", vmap_text(ci119["speed_rad_s"], 2.0 * ci119["torque_Nm"], ci119["fuel_kg_s"],
                                            "torque doubled"))
    edited = read_table(path, MAP, read_engine_table)
    np.testing.assert_allclose(edited["torque_Nm"], 2.0 * first["torque_Nm"], rtol=1e-9)
