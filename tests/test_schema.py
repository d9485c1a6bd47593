"""Tests of the generic vehicle-file validator, on a small made-up schema."""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from isasim import schema as sm
from isasim.errors import InputError
from isasim.schema import Field, load_toml, merge, resolve_table_path, validate

SCHEMA = {
    "": {"name": Field("str", doc="vehicle name"),
         "description": Field("str", optional=True, default="")},
    "body": {
        "test_mass_kg": Field("float", min=500, max=20000, doc="test mass [kg]"),
        "axles": Field("int", min=1, max=5, doc="number of axles"),
        "four_wheel_drive": Field("bool", optional=True, default=False),
        "drag_coefficient": Field("float", min=0, max=2, optional=True, default=0.5),
    },
    "gearbox": {
        "gear_ratios": Field("floats", min=0.1, max=20, min_length=2, doc="gear ratios [-]"),
        "shift_speeds_m_s": Field("floats", length=3, min=0, increasing=True,
                                  doc="upshift speeds [m/s]", optional=True, default=(5.0, 10.0, 15.0)),
        "converter": Field("table", columns=("speed_ratio", "torque_ratio"),
                           doc="torque converter map", optional=True),
    },
}

VALID = """\
name = "test truck"
[body]
test_mass_kg = 3500   # integer accepted for a float
axles = 2
four_wheel_drive = true
[gearbox]
gear_ratios = [2.48, 1.48, 1, 0.75]
shift_speeds_m_s = [4, 8.5, 14]
"""

CSV = """\
# made-up converter
# source: nowhere
speed_ratio,torque_ratio,capacity
0.0,2.0,1e-3
0.5,1.5,2e-3
1.0,1.0,3e-3
"""


def run(text, tmp_path, name="my.toml"):
    """Write ``text`` as a TOML file, load and validate it."""
    path = tmp_path / name
    path.write_text(text)
    return validate(load_toml(path), SCHEMA, name, path.parent)


def fails(text, tmp_path, *needles):
    """Assert validation fails and the message contains the file name and each needle."""
    with pytest.raises(InputError) as info:
        run(text, tmp_path)
    msg = str(info.value)
    assert "my.toml" in msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"
    return msg


def test_valid_document_returns_typed_values(tmp_path):
    out = run(VALID, tmp_path)
    assert out[""] == {"name": "test truck", "description": ""}
    body = out["body"]
    assert body["test_mass_kg"] == 3500.0 and isinstance(body["test_mass_kg"], float)
    assert body["axles"] == 2 and isinstance(body["axles"], int)
    assert body["four_wheel_drive"] is True
    assert out["gearbox"]["gear_ratios"] == (2.48, 1.48, 1.0, 0.75)
    assert all(isinstance(x, float) for x in out["gearbox"]["gear_ratios"])
    assert out["gearbox"]["shift_speeds_m_s"] == (4.0, 8.5, 14.0)


def test_defaults_for_optional_fields(tmp_path):
    text = 'name = "x"\n[body]\ntest_mass_kg = 1000.0\naxles = 2\n[gearbox]\ngear_ratios = [3, 1]\n'
    out = run(text, tmp_path)
    assert out[""]["description"] == ""
    assert out["body"]["four_wheel_drive"] is False
    assert out["body"]["drag_coefficient"] == 0.5
    assert out["gearbox"]["shift_speeds_m_s"] == (5.0, 10.0, 15.0)
    assert out["gearbox"]["converter"] is None


def test_missing_key(tmp_path):
    fails(VALID.replace("axles = 2\n", ""), tmp_path, "[body] missing key 'axles'", "number of axles")


def test_missing_top_level_key(tmp_path):
    fails(VALID.replace('name = "test truck"\n', ""), tmp_path, "missing key 'name'")


def test_missing_section(tmp_path):
    text = VALID[:VALID.index("[gearbox]")]
    fails(text, tmp_path, "missing section [gearbox]", "gear_ratios")


def test_unknown_key_with_suggestion(tmp_path):
    msg = fails(VALID.replace("test_mass_kg", "mass_kg"), tmp_path,
                "my.toml: [body] unknown key 'mass_kg' (did you mean 'test_mass_kg'?)")
    assert "missing key 'test_mass_kg'" in msg


def test_key_in_wrong_section_says_where_it_belongs(tmp_path):
    fails(VALID + "axles = 3\n", tmp_path, "[gearbox] unknown key 'axles' (it belongs in [body])")


def test_unknown_section(tmp_path):
    fails(VALID + "[gearbx]\nx = 1\n", tmp_path, "unknown section [gearbx] (did you mean [gearbox]?)")


def test_unknown_top_level_key(tmp_path):
    fails("nam = 1\n" + VALID, tmp_path, "unknown key 'nam'", "did you mean 'name'")


def test_unknown_top_level_key_without_top_level_schema():
    schema = {"body": SCHEMA["body"]}
    doc = {"stray": 1, "body": {"test_mass_kg": 1000, "axles": 1}}
    with pytest.raises(InputError, match=r"f\.toml: unknown key 'stray'"):
        validate(doc, schema, "f.toml", None)


def test_section_given_as_value(tmp_path):
    msg = fails('body = 3\n' + VALID.replace("[body]", "[bodyx]"), tmp_path,
                "my.toml: body = 3: expected a section [body]", "unknown section [bodyx]")
    assert "missing section" not in msg                    # reported once, not twice


@pytest.mark.parametrize("line, shown", [
    ('test_mass_kg = "heavy"', 'test_mass_kg = "heavy"'),      # string for a float
    ("test_mass_kg = true", "test_mass_kg = true"),            # bool for a float
    ("axles = 2.5", "axles = 2.5"),                            # a fraction for an int
    ("axles = true", "axles = true"),                          # bool for an int
    ("test_mass_kg = [1000]", "test_mass_kg = [1000]"),        # array for a float
])
def test_wrong_type(tmp_path, line, shown):
    key = line.split(" =")[0]
    text = VALID.replace(next(l for l in VALID.splitlines() if l.startswith(key + " ")), line)
    fails(text, tmp_path, f"[body] {shown}: expected")


def test_a_whole_number_written_as_a_float_is_the_integer(tmp_path):
    """TOML writes 2.0 for a float; 2.0 is a whole number: an int field reads it as 2 (it was refused
    as "expected ..., a whole number"), with its range; a fraction, a boolean or inf is still refused."""
    out = run(VALID.replace("axles = 2", "axles = 2.0"), tmp_path)
    assert out["body"]["axles"] == 2 and isinstance(out["body"]["axles"], int)
    assert run(VALID.replace("axles = 2", "axles = 5e0"), tmp_path)["body"]["axles"] == 5
    fails(VALID.replace("axles = 2", "axles = 6.0"), tmp_path, "[body] axles = 6.0: expected number of axles, "
          "a whole number from 1 to 5")
    fails(VALID.replace("axles = 2", "axles = inf"), tmp_path, "[body] axles = inf: expected")
    assert [sm.whole_number(v) for v in (20, 20.0, np.float64(3.0), np.int64(4), 20.5, True, "20", math.nan)] == \
        [20, 20, 3, 4, None, None, None, None]


def test_wrong_type_bool_str_and_floats(tmp_path):
    fails(VALID.replace("four_wheel_drive = true", 'four_wheel_drive = "yes"'), tmp_path,
          'four_wheel_drive = "yes": expected true or false')
    fails(VALID.replace('name = "test truck"', "name = 7"), tmp_path,
          "my.toml: name = 7: expected vehicle name, a string")
    fails(VALID.replace("gear_ratios = [2.48, 1.48, 1, 0.75]", "gear_ratios = 3"), tmp_path,
          "[gearbox] gear_ratios = 3: expected gear ratios [-], an array of at least 2 numbers")
    fails(VALID.replace("1.48", '"x"'), tmp_path, 'item 2 is "x"')


@pytest.mark.parametrize("value", ["-5", "499.9", "20000.5", "1e9"])
def test_out_of_range(tmp_path, value):
    fails(VALID.replace("test_mass_kg = 3500", f"test_mass_kg = {value}"), tmp_path,
          f"my.toml: [body] test_mass_kg = {value if value != '1e9' else '1000000000.0'}: "
          "expected test mass [kg], a number from 500 to 20000")


def test_range_limits_are_inclusive(tmp_path):
    out = run(VALID.replace("test_mass_kg = 3500", "test_mass_kg = 20000"), tmp_path)
    assert out["body"]["test_mass_kg"] == 20000.0
    out = run(VALID.replace("axles = 2", "axles = 5"), tmp_path)
    assert out["body"]["axles"] == 5
    fails(VALID.replace("axles = 2", "axles = 0"), tmp_path, "[body] axles = 0: expected number of axles,"
          " a whole number from 1 to 5")


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf"])
def test_nan_and_inf_rejected(tmp_path, literal):
    schema = {"body": {"x": Field("float", doc="unbounded [-]")}}
    doc = tomllib.loads(f"[body]\nx = {literal}\n")
    with pytest.raises(InputError, match=rf"f\.toml: \[body\] x = {literal}: expected unbounded"):
        validate(doc, schema, "f.toml", None)
    fails(VALID.replace("test_mass_kg = 3500", f"test_mass_kg = {literal}"), tmp_path,
          f"[body] test_mass_kg = {literal}")
    fails(VALID.replace("1.48", literal), tmp_path, "gear_ratios", f"item 2 is {literal}")


def test_floats_wrong_length(tmp_path):
    fails(VALID.replace("[4, 8.5, 14]", "[4, 8.5]"), tmp_path,
          "[gearbox] shift_speeds_m_s = [4, 8.5]: has 2 item(s); expected upshift speeds [m/s], "
          "an array of 3 numbers, each at least 0, strictly increasing")
    fails(VALID.replace("[2.48, 1.48, 1, 0.75]", "[2.48]"), tmp_path, "gear_ratios = [2.48]: has 1 item(s)")


def test_floats_not_increasing(tmp_path):
    fails(VALID.replace("[4, 8.5, 14]", "[4, 8.5, 8.5]"), tmp_path,
          "[gearbox] shift_speeds_m_s = [4, 8.5, 8.5]: not strictly increasing")


def test_floats_element_out_of_range(tmp_path):
    fails(VALID.replace("[2.48, 1.48, 1, 0.75]", "[2.48, 25, 1]"), tmp_path,
          "gear_ratios = [2.48, 25, 1]: item 2 is 25; expected gear ratios [-]", "each from 0.1 to 20")


def test_several_errors_reported_together(tmp_path):
    text = (VALID.replace("test_mass_kg = 3500", "test_mass_kg = -5")
            .replace("axles = 2", "axels = 2")
            .replace("[4, 8.5, 14]", "[4, 3, 14]") + "[engine]\n")
    with pytest.raises(InputError) as info:
        run(text, tmp_path)
    lines = str(info.value).splitlines()
    assert lines[0] == "my.toml: 5 problems found:"
    assert len(lines) == 6 and len(info.value.problems) == 5
    body = "\n".join(lines[1:])
    for needle in ("test_mass_kg = -5", "unknown key 'axels' (did you mean 'axles'?)",
                   "missing key 'axles'", "not strictly increasing", "unknown section [engine]"):
        assert needle in body
    assert all(line.startswith("my.toml: ") for line in lines)


def test_single_error_is_one_line(tmp_path):
    msg = fails(VALID.replace("axles = 2", "axles = 9"), tmp_path)
    assert "\n" not in msg


# ---- tables -----------------------------------------------------------------

def table_doc(path_value):
    return VALID + f'converter = "{path_value}"\n'


def test_table_loads_relative_to_toml_file(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "tc.csv").write_text(CSV)
    tc = run(table_doc("maps/tc.csv"), tmp_path)["gearbox"]["converter"]
    assert set(tc) == {"speed_ratio", "torque_ratio"}            # extra column ignored
    np.testing.assert_array_equal(tc["torque_ratio"], [2.0, 1.5, 1.0])
    assert tc["speed_ratio"].dtype == np.float64


def test_table_missing_file(tmp_path):
    fails(table_doc("nothere.csv"), tmp_path, "[gearbox] converter = \"nothere.csv\"",
          str(tmp_path / "nothere.csv"), "not found")


def test_table_missing_column(tmp_path):
    (tmp_path / "tc.csv").write_text(CSV.replace("torque_ratio", "tr"))
    fails(table_doc("tc.csv"), tmp_path, "[gearbox] converter", "tc.csv line 3",
          "missing column(s) 'torque_ratio'")


@pytest.mark.parametrize("bad", ["abc", "", "nan", "inf"])
def test_table_non_numeric_cell(tmp_path, bad):
    (tmp_path / "tc.csv").write_text(CSV.replace("0.5,1.5", f"0.5,{bad}"))
    fails(table_doc("tc.csv"), tmp_path, "[gearbox] converter", "tc.csv line 5, column 'torque_ratio'",
          f"{bad!r} is not a finite number")


def test_table_short_row(tmp_path):
    (tmp_path / "tc.csv").write_text(CSV.replace("0.5,1.5,2e-3", "0.5"))
    fails(table_doc("tc.csv"), tmp_path, "tc.csv line 5, column 'torque_ratio'")


def test_table_needs_two_rows(tmp_path):
    (tmp_path / "tc.csv").write_text("\n".join(CSV.splitlines()[:4]) + "\n")
    fails(table_doc("tc.csv"), tmp_path, "[gearbox] converter", "1 data row(s), needs at least 2")


def test_table_empty_file(tmp_path):
    (tmp_path / "tc.csv").write_text("# only a comment\n")
    fails(table_doc("tc.csv"), tmp_path, "tc.csv has no header row")


def test_table_value_must_be_string(tmp_path):
    fails(VALID + "converter = 3\n", tmp_path, "converter = 3: expected torque converter map, a path")


def test_resolve_table_path(tmp_path):
    import importlib.resources
    pkg = Path(str(importlib.resources.files("isasim") / "data" / "tables"))
    assert resolve_table_path("package:tc.csv", tmp_path) == pkg / "tc.csv"
    assert resolve_table_path("a/b.csv", tmp_path) == tmp_path / "a" / "b.csv"
    assert resolve_table_path("b.csv", None) == Path("b.csv")
    assert resolve_table_path(str(tmp_path / "c.csv"), Path("/elsewhere")) == tmp_path / "c.csv"


def test_package_table_loads(tmp_path, monkeypatch):
    """``package:`` tables load end to end (package folder redirected to a temp dir)."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "tc.csv").write_text(CSV)
    monkeypatch.setattr(sm, "_package_tables", lambda: pkg)
    tc = run(table_doc("package:tc.csv"), tmp_path)["gearbox"]["converter"]
    np.testing.assert_array_equal(tc["speed_ratio"], [0.0, 0.5, 1.0])
    fails(table_doc("package:missing.csv"), tmp_path, str(pkg / "missing.csv"), "not found")


def test_shipped_package_table_reads():
    tables = sm._package_tables()
    path = tables / "engine_chrono_hmmwv_friction.csv"
    if not path.exists():
        pytest.skip("shipped table not present")
    t = sm.read_table(path, ("speed_rad_s", "friction_torque_Nm"))
    assert len(t["speed_rad_s"]) >= 2 and np.all(np.isfinite(t["friction_torque_Nm"]))


# ---- load_toml and merge ----------------------------------------------------------

def test_toml_syntax_error_names_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\n[body]\ntest_mass_kg = = 3\n')
    with pytest.raises(InputError) as info:
        load_toml(path)
    msg = str(info.value)
    assert str(path) in msg and "line 3" in msg and "column" in msg


def test_toml_missing_file(tmp_path):
    with pytest.raises(InputError, match="nope.toml: file not found"):
        load_toml(tmp_path / "nope.toml")


def test_toml_not_utf8(tmp_path):
    path = tmp_path / "latin.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(InputError, match="latin.toml"):
        load_toml(path)


def test_merge_is_deep_and_does_not_modify_inputs():
    base = {"name": "a", "body": {"m": 1, "cd": 0.5, "sub": {"x": 1, "y": 2}}, "gears": {"r": [3, 2, 1]}}
    over = {"name": "b", "body": {"m": 2, "sub": {"y": 3}}, "gears": {"r": [4, 1]}, "new": {"k": True}}
    out = merge(base, over)
    assert out == {"name": "b", "body": {"m": 2, "cd": 0.5, "sub": {"x": 1, "y": 3}},
                   "gears": {"r": [4, 1]}, "new": {"k": True}}
    assert base["body"] == {"m": 1, "cd": 0.5, "sub": {"x": 1, "y": 2}} and base["name"] == "a"
    out["gears"]["r"].append(0)
    out["body"]["sub"]["x"] = 99
    assert over["gears"]["r"] == [4, 1] and base["body"]["sub"]["x"] == 1


def test_merge_then_validate(tmp_path):
    base = tomllib.loads(VALID)
    child = merge(base, {"name": "heavy truck", "body": {"test_mass_kg": 5000}})
    out = validate(child, SCHEMA, "child.toml", tmp_path)
    assert out["body"]["test_mass_kg"] == 5000.0 and out["body"]["axles"] == 2
    assert out[""]["name"] == "heavy truck"


def test_field_rejects_bad_kind():
    with pytest.raises(ValueError):
        Field("double")
    with pytest.raises(ValueError):
        Field("table")
    assert math.isclose(Field("float", min=1).min, 1)
