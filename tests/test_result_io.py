"""Result.save / Result.load: round trips of the summary, the audit and the series dtypes; frozen
Results; clear one-line errors for a missing or garbled directory.  Short NYCC runs keep this quick."""
import dataclasses
import json
import math

import numpy as np
import pytest

import isasim
import isasim.cli
import isasim.io
from conftest import AUDIT_TOL_HYBRID
from isasim import InputError, Result
from isasim.errors import InputWarning
from isasim.simulation import storage
from isasim.simulation.charge_balance import simulate_charge_balanced

CYCLE = "nycc"


@pytest.fixture(scope="module")
def conv():
    return isasim.simulate("hmmwv", CYCLE)


@pytest.fixture(scope="module")
def corrected():
    """A hybrid run with the J1711-style correction (the search cannot reach its tolerance)."""
    res = simulate_charge_balanced("hmmwv-isa", CYCLE, tol_soc=1e-12, max_iter=2)
    assert res.fuel_correction_kg != 0.0
    return res


@pytest.fixture(scope="module")
def saved_conv(conv, tmp_path_factory):
    d = tmp_path_factory.mktemp("saved") / "conv"
    conv.save(d)
    return d


def same(a, b):
    """Dict equality that counts NaN equal to NaN."""
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        assert x == y, k


@pytest.mark.parametrize("which", ["conv", "corrected"])
def test_round_trip(which, request, tmp_path):
    res = request.getfixturevalue(which)
    paths = res.save(tmp_path / "run")
    assert [p.name for p in paths] == list(storage.FILES)
    back = Result.load(tmp_path / "run")
    same(back.summary(), res.summary())
    same(back.energy_audit(), res.energy_audit())
    assert back.totals == res.totals and back.initial_state == res.initial_state
    assert back.final_state == res.final_state and back.meta == res.meta
    assert back.fuel_correction_kg == res.fuel_correction_kg
    assert (back.vehicle_name, back.cycle_name) == (res.vehicle_name, res.cycle_name)
    assert back.vehicle.name == res.vehicle.name and back.vehicle.values.keys() == res.vehicle.values.keys()
    assert list(back.series) == list(res.series)
    for name, col in res.series.items():
        assert back.series[name].dtype == col.dtype, name
        np.testing.assert_array_equal(back.series[name], col)
    for name in ("gear", "engine_state", "pm_mode"):
        assert back.series[name].dtype == np.int64
    assert back.series["lockup"].dtype == np.bool_
    # summary.json is the summary as strict JSON
    assert json.loads((tmp_path / "run" / "summary.json").read_text()) == isasim.io.jsonable(res.summary())


def test_only_discrete_columns_are_dictionary_encoded(saved_conv):
    """Floats stored plain (a dictionary of 14,000 distinct floats is larger than the floats);
    gear, engine state and mode with a dictionary (storage._write_parquet; Parquet run-length
    encodes booleans whatever it is asked)."""
    import pyarrow.parquet as pq
    meta = pq.ParquetFile(saved_conv / storage.SERIES_FILE).metadata
    group = meta.row_group(0)
    for i in range(meta.num_columns):
        column = group.column(i)
        dictionary = any("DICTIONARY" in e for e in column.encodings)
        if column.physical_type in ("DOUBLE", "INT64"):
            assert dictionary == (column.physical_type == "INT64"), (column.path_in_schema, column.encodings)


def test_corrected_run_keeps_its_correction_apart(corrected, tmp_path):
    corrected.save(tmp_path)
    back = Result.load(tmp_path)
    s = back.summary()
    assert s["fuel_kg"] == back.totals["fuel_kg"] + back.fuel_correction_kg
    assert s["fuel_kg_uncorrected"] == back.totals["fuel_kg"]
    assert "J1711" in s["charge_balance"]
    assert abs(s["energy_audit_rel_error"]) < AUDIT_TOL_HYBRID


def test_saved_vehicle_is_the_run_s_even_if_the_file_changes(tmp_path):
    toml = tmp_path / "light.toml"
    toml.write_text('extends = "hmmwv"\nname = "light"\n[body]\ntest_mass_kg = 3000.0\n')
    res = isasim.simulate(isasim.load_vehicle(toml), CYCLE)
    res.save(tmp_path / "run")
    toml.write_text('extends = "hmmwv"\nname = "light"\n[body]\ntest_mass_kg = 9000.0\n')
    back = Result.load(tmp_path / "run")
    assert back.vehicle.values["body"]["test_mass_kg"] == 3000.0
    same(back.summary(), res.summary())
    # an explicit vehicle replaces it; another truck's name is warned of (a review drew a hmmwv-isa run's
    # operating points on the Colorado's BSFC map in silence)
    with pytest.warns(InputWarning, match=r"the run is of light, read with the vehicle hmmwv: its figures"):
        other = Result.load(tmp_path / "run", vehicle="hmmwv")
    assert other.vehicle.name == "hmmwv"
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Result.load(tmp_path / "run", vehicle=tmp_path / "light.toml").vehicle.name == "light"   # the run's own


def test_a_vehicle_of_the_other_kind_is_refused(tmp_path, conv, capsys):
    """A conventional vehicle given for a hybrid run (and back) was a numba TypingError traceback
    in `isasim plot DIR --vehicle hmmwv`; now one line naming the file and both vehicles."""
    hybrid = isasim.simulate("hmmwv-isa", CYCLE)
    hybrid.save(tmp_path / "hyb")
    conv.save(tmp_path / "conv")
    with pytest.raises(InputError, match=r"result.json: the run is of a hybrid \(hmmwv-isa\), the vehicle given "
                                         r"to read it with, hmmwv, is a conventional vehicle"):
        Result.load(tmp_path / "hyb", vehicle="hmmwv")
    with pytest.raises(InputError, match="the run is of a conventional vehicle"):
        Result.load(tmp_path / "conv", vehicle="hmmwv-isa")
    assert isasim.cli.main(["plot", str(tmp_path / "hyb"), "--vehicle", "hmmwv"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("isasim: error: ") and "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "hyb" / "figures").exists()


def test_result_is_frozen(conv):
    with pytest.raises(dataclasses.FrozenInstanceError):
        conv.totals = {}
    changed = dataclasses.replace(conv, meta={**conv.meta, "note": 1})
    assert "note" not in conv.meta and changed.meta["note"] == 1 and changed.series is conv.series


def test_nothing_overwritten_without_force(conv, saved_conv):
    before = {p.name: p.read_bytes() for p in saved_conv.iterdir()}
    with pytest.raises(InputError, match="already exists"):
        conv.save(saved_conv)
    assert {p.name: p.read_bytes() for p in saved_conv.iterdir()} == before
    conv.save(saved_conv, force=True)


def _copy(src, dst):
    dst.mkdir()
    for p in src.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


def _edit_record(d, change):
    path = d / "result.json"
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize("damage, message", [
    (lambda d: d.rename(d.with_name("gone")), "no such directory"),
    (lambda d: (d / "result.json").unlink(), "no result.json: not a run saved by isasim"),
    (lambda d: (d / "result.json").write_text("{garbled"), "result.json: cannot read"),
    (lambda d: (d / "result.json").write_text("[1, 2]"), "not an isasim result"),
    (lambda d: _edit_record(d, lambda r: r.update(format_version=99)), "format_version 99"),
    (lambda d: _edit_record(d, lambda r: r.pop("totals")), "totals: missing"),
    (lambda d: _edit_record(d, lambda r: r.update(fuel_correction_kg="x")), "fuel_correction_kg: expected a number"),
    (lambda d: _edit_record(d, lambda r: r["series_columns"].append("nope_m")), "column nope_m missing"),
    (lambda d: (d / "timeseries.parquet").unlink(), "timeseries.parquet: missing"),
    (lambda d: (d / "timeseries.parquet").write_bytes(b"not parquet at all"), "cannot read the time series"),
    (lambda d: _edit_record(d, lambda r: r["vehicle"]["document"]["body"].update(test_mass_kg=-1.0)),
     "the run's vehicle cannot be rebuilt"),
])
def test_missing_or_garbled_directory_is_a_clear_error(saved_conv, tmp_path, damage, message):
    d = _copy(saved_conv, tmp_path / "run")
    damage(d)
    with pytest.raises(InputError, match=message) as info:
        Result.load(d)
    assert "\n" not in str(info.value)


def test_cli_plot_reports_a_garbled_directory(saved_conv, tmp_path, capsys):
    d = _copy(saved_conv, tmp_path / "run")
    (d / "timeseries.parquet").write_bytes(b"garbage")
    assert isasim.cli.main(["plot", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("isasim: error: ") and "timeseries.parquet" in err and "Traceback" not in err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert isasim.cli.main(["plot", str(empty)]) == 2
    err = capsys.readouterr().err
    assert "neither a saved run" in err and "'isasim sweep' directory (sweep.json)" in err     # the three kinds plot reads


def test_a_version_1_result_without_the_final_row_still_loads(conv, tmp_path):
    """Version 1 saved no final-state row and no interval_s: its rows are all intervals (the last one
    the remainder), and its summary is the run's."""
    import pyarrow.parquet as pq
    d = tmp_path / "v1"
    conv.save(d)
    table = pq.read_table(d / "timeseries.parquet")
    old = table.drop(["interval_s"]).slice(0, table.num_rows - 1)
    pq.write_table(old, d / "timeseries.parquet")
    _edit_record(d, lambda r: (r.update(format_version=1), r["series_columns"].remove("interval_s")))
    back = Result.load(d)
    assert len(back.series["time_s"]) == len(conv.series["time_s"]) - 1
    assert np.allclose(back.interval_s, conv.interval_s[:-1], rtol=0.0, atol=1e-12)
    fresh, loaded = conv.summary(), back.summary()
    timing = ("wall_time_s", "load_time_s", "kernel_load")
    assert {k: v for k, v in loaded.items() if k not in timing} == \
        {k: v for k, v in fresh.items() if k not in timing}


def test_a_result_saved_without_the_stopped_totals_still_loads(conv, tmp_path):
    """The stopped totals (time_stopped_s, stopped_fuel_kg) are saved and read back; a result saved by
    an isasim before them loads, and its summary falls back to the output rows whose speed at their
    start is below STOPPED_M_S (the old estimate, docs/OUTPUT.md)."""
    from isasim.simulation.result import STOPPED_M_S
    d = tmp_path / "old"
    conv.save(d)
    back = Result.load(d)
    assert back.totals["time_stopped_s"] == conv.totals["time_stopped_s"] > 0.0
    assert back.totals["stopped_fuel_kg"] == conv.totals["stopped_fuel_kg"] > 0.0
    _edit_record(d, lambda r: [r["totals"].pop(k) for k in ("time_stopped_s", "stopped_fuel_kg")])
    old = Result.load(d)
    assert "time_stopped_s" not in old.totals
    s, span = old.series, old.interval_s
    stopped = (span > 0.0) & (s["speed_m_s"] < STOPPED_M_S)
    summary = old.summary()
    assert summary["time_stopped_s"] == pytest.approx(np.sum(span[stopped]), rel=1e-12)
    assert summary["idle_fuel_rate_g_s"] == pytest.approx(
        1e3 * np.sum(s["fuel_rate_kg_s"][stopped] * span[stopped]) / np.sum(span[stopped]), rel=1e-12)
    fresh = conv.summary()      # the estimate is close at the default 0.1 s output interval
    assert summary["time_stopped_s"] == pytest.approx(fresh["time_stopped_s"], rel=1e-2)
    assert summary["idle_fuel_rate_g_s"] == pytest.approx(fresh["idle_fuel_rate_g_s"], rel=1e-2)
    rest = [k for k in fresh if k not in ("time_stopped_s", "idle_fuel_rate_g_s", "wall_time_s")]
    assert {k: summary[k] for k in rest} == {k: fresh[k] for k in rest}


def test_a_run_and_its_save_leave_pandas_unimported(tmp_path):
    """Issue 12: pandas (60 MiB, 0.3 s) only where a DataFrame is built; a run saved as Parquet
    does not import it (pyarrow's ``pa.array`` would), and the saved series read back exactly."""
    import subprocess
    import sys
    code = ("import sys, isasim; r = isasim.simulate('hmmwv-isa', 'nycc'); r.save(sys.argv[1]); "
            "print('pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == "False"
    back, fresh = Result.load(tmp_path / "run"), isasim.simulate("hmmwv-isa", "nycc")
    for name, col in fresh.series.items():
        assert back.series[name].dtype == col.dtype and np.array_equal(back.series[name], col), name


@pytest.mark.parametrize("n", [0, 1, 511, 512, 513, 1537, 14001])
def test_the_blocked_transposing_copy_is_the_transpose(n):
    """The series' copy of the loop's output (simulate.transposed, a block of rows at a time): each
    column of the output is a contiguous row of it, every value as it was, for any number of rows
    (a partial last block included) and for a column selection (the conventional truck's)."""
    from isasim.simulation.simulate import TRANSPOSE_BLOCK, transposed
    assert TRANSPOSE_BLOCK == 512
    a = np.random.default_rng(n).normal(size=(n, 56))
    for columns in (None, [0, 3, 4, 38]):
        src = a if columns is None else a[:, columns]
        t = transposed(a, columns)
        assert t.flags.c_contiguous and t.shape == src.shape[::-1] and t.dtype == src.dtype
        assert np.array_equal(t, src.T)
