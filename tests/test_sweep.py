"""isasim.sweep: the spec and its validation before any run, the design, the table, failures, engines.

The sweeps run on a 150 s slice of the UDDS (a schedule file written here) so that the file stays
fast; the charge balance is the sweep's two-run J1711 fit (docs/SWEEPS.md)."""
import math
import multiprocessing
import sys
import threading

import numpy as np
import pytest

import isasim
from isasim.errors import InputError, StepRoundingWarning
from isasim.simulation.charge_balance import simulate_j1711
from isasim.sweeps import comparable, engines, load_spec, load_sweep, runner
from isasim.sweeps.spec import design_points

GRID_20 = '''
[grid]
"isa.power_max_kW" = [5, 10, 15, 20, 25]
"battery.modules" = [15, 25, 35, 45]
'''


@pytest.fixture(scope="module")
def short_cycle(tmp_path_factory):
    """The first 150 s of the UDDS as a schedule file."""
    udds = isasim.load_cycle("udds")
    keep = udds.time_s <= 150.0
    path = tmp_path_factory.mktemp("cycles") / "udds150.csv"
    rows = "\n".join(f"{t:.1f},{v:.6f}" for t, v in zip(udds.time_s[keep], udds.speed_m_s[keep]))
    path.write_text("time_s,speed_m_s\n" + rows + "\n")
    return path


def write_spec(folder, cycle, body=GRID_20, sweep_extra=""):
    path = folder / "spec.toml"
    path.write_text(f'''[sweep]
vehicles = ["hmmwv-isa"]
cycles = ["{cycle}"]
strategy = "paper"
charge_balance = true
baseline = "hmmwv"
batch_size = 4
{sweep_extra}
{body}''')
    return path


@pytest.fixture(scope="module")
def spec20(tmp_path_factory, short_cycle):
    return write_spec(tmp_path_factory.mktemp("spec"), short_cycle)


@pytest.fixture(scope="module")
def serial_table(spec20):
    return isasim.sweep(spec20, engine="serial", progress=False)


# ----------------------------------------------------------------- spec and validation
def _never_run(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("a run started before the spec was validated")
    monkeypatch.setattr(runner, "run_case", boom)


def test_bad_key_fails_before_any_run_naming_it(tmp_path, short_cycle, monkeypatch):
    _never_run(monkeypatch)
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"isa.power_max_kw" = [5, 10]\n')
    with pytest.raises(InputError, match=r'"isa.power_max_kw".*not a vehicle key.*isa.power_max_kW'):
        isasim.sweep(spec, tmp_path / "out", engine="serial")
    assert not (tmp_path / "out").exists()


def test_baseline_must_be_the_conventional_vehicle_the_hybrid_is_built_on(tmp_path, short_cycle, monkeypatch):
    """A pickup hybrid in a spec whose baseline is the HMMWV would get a 'fuel saving' of about 60 %
    against the 4.7 t truck: refused before any run.  Its own base, or a file extending it, is accepted."""
    _never_run(monkeypatch)
    body = '[grid]\n"isa.power_max_kW" = [5]\n'
    spec = write_spec(tmp_path, short_cycle, body=body).read_text()
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(spec.replace('vehicles = ["hmmwv-isa"]', 'vehicles = ["hmmwv-isa", "colorado-duramax-isa"]'))
    with pytest.raises(InputError, match=r'mixed.toml: \[sweep\] baseline "hmmwv": vehicle "colorado-duramax-isa" '
                                         r'is a hybrid built on colorado-duramax.*expected baseline = "colorado-duramax"'):
        isasim.sweep(mixed, engine="serial")
    (tmp_path / "heavier.toml").write_text('extends = "colorado-duramax"\nname = "heavier"\n[body]\netw_lb = 5000.0\n')
    own = tmp_path / "own.toml"
    own.write_text(spec.replace('"hmmwv-isa"', '"colorado-duramax-isa"').replace('baseline = "hmmwv"',
                                                                                 'baseline = "heavier.toml"'))
    from isasim.sweeps.spec import expand
    cases, _ = expand(load_spec(own))
    assert [c.role for c in cases] == ["baseline", "design"]


def test_a_hybrid_against_a_baseline_without_charge_balance_warns(tmp_path, short_cycle):
    """charge_balance = false (the default): the saving includes the pack's unpriced energy change."""
    from isasim.errors import InputWarning
    from isasim.sweeps.spec import expand
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"isa.power_max_kW" = [5]\n')
    spec.write_text(spec.read_text().replace("charge_balance = true\n", ""))
    with pytest.warns(InputWarning, match=r"charge_balance = false: the fuel saving of hmmwv-isa against hmmwv"):
        expand(load_spec(spec))


def test_bad_value_fails_before_any_run_naming_variant_and_key(tmp_path, short_cycle, monkeypatch):
    _never_run(monkeypatch)
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"isa.power_max_kW" = [10, 20, 600]\n')
    with pytest.raises(InputError) as err:
        isasim.sweep(spec, tmp_path / "out", engine="serial")
    text = str(err.value)
    assert "variant 2 (isa.power_max_kW = 600)" in text and "[isa] power_max_kW = 600" in text
    assert "from 0.1 to 500" in text
    assert not (tmp_path / "out").exists()


def test_bad_strategy_option_and_spec_keys(tmp_path, short_cycle, monkeypatch):
    _never_run(monkeypatch)
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"strategy.decision_rate_hz" = [10, 5000]\n')
    with pytest.raises(InputError, match=r"variant 1 .*decision_rate_hz = 5000"):
        isasim.sweep(spec, engine="serial")
    # a switch's value as written in the spec (it read "strategy.shutoff = True")
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"strategy.shutoff" = [false]\n'
                                                  '"strategy.decision_rate_hz" = [5000]\n')
    with pytest.raises(InputError, match=r"variant 0 \(strategy.shutoff = false, strategy.decision_rate_hz = 5000\)"):
        isasim.sweep(spec, engine="serial")
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"strategy.shutof" = [true]\n')
    with pytest.raises(InputError, match=r"strategy.shutof: not an option .*did you mean 'shutoff'"):
        isasim.sweep(spec, engine="serial")
    with pytest.raises(InputError, match=r"\[sweep\] cycle: unknown key .*did you mean 'cycles'"):
        load_spec({"sweep": {"vehicles": ["hmmwv"], "cycle": ["udds"]}})
    with pytest.raises(InputError, match=r"\[sample\] \"body.test_mass_kg\".*low < high"):
        load_spec({"sweep": {"vehicles": ["hmmwv"], "cycles": ["udds"]},
                   "sample": {"n": 4, "body.test_mass_kg": [4000, 3000]}})
    with pytest.raises(InputError, match=r"nope.csv"):
        isasim.sweep({"sweep": {"vehicles": ["hmmwv"], "cycles": ["nope.csv"]}}, engine="serial")


# (the strategy line of [sweep], the [grid] or [sample] section, what the error says)
BAD_STRATEGY_OPTIONS = [
    ('strategy = { name = "paper", shutoff = "no" }', "",
     r'spec.toml: \[sweep\] strategy.shutoff = "no": expected true or false$'),
    ('strategy = "paper"', '[grid]\n"strategy.regen" = [true, "off"]\n',
     r'spec.toml: \[grid\] strategy.regen = "off": expected true or false$'),
    ('strategy = "paper"', '[grid]\n"strategy.regen" = [true, 0.5]\n',           # bool and float in one column
     r'spec.toml: \[grid\] strategy.regen = 0.5: expected true or false$'),
    ('strategy = "paper"', '[grid]\n"strategy.decision_rate_hz" = [10, true]\n',  # TOML's true is not 1
     r'spec.toml: \[grid\] strategy.decision_rate_hz = true: expected a number$'),
    ('strategy = { name = "ecms", s = "high" }', "", r'spec.toml: \[sweep\] strategy.s = "high": expected a number$'),
    ('strategy = "ecms"', '[grid]\n"strategy.s" = ["a", 2]\n',                    # str and number in one column
     r'spec.toml: \[grid\] strategy.s = "a": expected a number$'),
    ('strategy = { name = "ecms", n_levels = 41.5 }', "",
     r'spec.toml: \[sweep\] strategy.n_levels = 41.5: expected a whole number$'),
    ('strategy = "ecms"', '[grid]\n"strategy.n_levels" = [41, 43.5]\n',
     r'spec.toml: \[grid\] strategy.n_levels = 43.5: expected a whole number$'),
    ('strategy = { name = "aecms", kp = true }', "", r'spec.toml: \[sweep\] strategy.kp = true: expected a number$'),
    ('strategy = "aecms"', '[grid]\n"strategy.soc_target" = [0.5, nan]\n',
     r'spec.toml: \[grid\] strategy.soc_target = nan: expected a number$'),
    ('strategy = "rule"', '[grid]\n"strategy.charge_power_W" = [3000, "3 kW"]\n',
     r'spec.toml: \[grid\] strategy.charge_power_W = "3 kW": expected a number$'),
    ('strategy = "paper"', '[sample]\nn = 2\n"strategy.shutoff" = [0, 1]\n',
     r'spec.toml: \[sample\] "strategy.shutoff": a sampled parameter takes numbers; strategy.shutoff is true or false'),
    ('strategy = { name = "paper", shutof = false }', "",
     r"spec.toml: \[sweep\] strategy.shutof: not an option of strategy 'paper' .*did you mean 'shutoff'"),
    # ranges: the class's own checks, of the [sweep] options when the spec is read
    ('strategy = { name = "ecms", s = 200 }', "", r"spec.toml: \[sweep\] strategy: EcmsStrategy: s = 200: expected 0 to 100$"),
    ('strategy = { name = "rule", soc_hysteresis = -0.1 }', "",
     r"spec.toml: \[sweep\] strategy: RuleStrategy: soc_hysteresis = -0.1: expected 0 to 0.5$"),
]


@pytest.mark.parametrize("strategy, body, says", BAD_STRATEGY_OPTIONS)
def test_a_strategy_option_of_the_wrong_type_is_refused_before_any_run(tmp_path, short_cycle, monkeypatch,
                                                                       strategy, body, says):
    """Every strategy option of a spec, in [sweep] and in [grid], for each strategy, is checked against
    the type of its field in the strategy class before any run (it was a ValueError traceback from
    float('no'), a "'<=' not supported between 'float' and 'str'" naming no key, or a sweep that ran
    and then could not be read: a bool column in one batch file, a float one in another)."""
    _never_run(monkeypatch)
    monkeypatch.setattr(engines, "warm_up", lambda cases: None)       # (no kernel to load for a refusal)
    spec = write_spec(tmp_path, short_cycle, body=body or '[grid]\n"isa.power_max_kW" = [5]\n')
    spec.write_text(spec.read_text().replace('strategy = "paper"', strategy))
    with pytest.raises(InputError, match=says):
        isasim.sweep(spec, tmp_path / "out", engine="serial", progress=False)
    assert not (tmp_path / "out").exists()


def test_whole_numbers_and_decimals_mix_in_a_grid(tmp_path, short_cycle):
    """A number option (or vehicle key) takes whole numbers and decimals in one grid: one column of
    floats (two batch files, int64 and double, read back as one)."""
    from isasim.sweeps import store
    from isasim.sweeps.spec import expand
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"strategy.decision_rate_hz" = [2, 10.5]\n'
                                                  '"isa.power_max_kW" = [5, 7.5]\n')
    with pytest.warns(StepRoundingWarning, match=r"decision_period_s = 0.0952381 s .* decisions every 0.1 s"):
        cases, _ = expand(load_spec(spec))                  # (10.5 Hz is no whole number of 0.02 s steps)
    design = [c for c in cases if c.role == "design"]
    assert [c.strategy.decision_rate_hz for c in design] == [2, 2, 10.5, 10.5]
    record = {"format": store.FORMAT, "identity": "x", "batches": ["a", "b"], "parameters": ["strategy.decision_rate_hz"]}
    store.prepare(tmp_path / "out", record, None)
    for name, value in (("a", 2), ("b", 10.5)):
        store.write_batch(tmp_path / "out", name, [{"case_id": name, "role": "design", "status": "ok",
                                                    "strategy.decision_rate_hz": value}], {})
    assert load_sweep(tmp_path / "out")["strategy.decision_rate_hz"].tolist() == [2.0, 10.5]


def test_a_whole_number_written_as_a_float_is_the_integer():
    """TOML writes 20.0 for a float: a whole-number vehicle key (battery.modules) or strategy option
    (n_levels) given so, in [grid] or [sweep], and the spec's own counts, are that integer (they were
    refused as "expected a whole number"), so the table's column holds ints."""
    spec = load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "batch_size": 2.0,
                                "strategy": {"name": "ecms", "n_levels": 41.0}},
                      "grid": {"battery.modules": [15, 20.0], "strategy.n_levels": [21.0], "isa.power_max_kW": [5.0]},
                      "sample": {"n": 2.0, "seed": 1.0, "body.test_mass_kg": [3500, 4700]}})
    assert spec.grid["battery.modules"] == [15, 20] and all(type(v) is int for v in spec.grid["battery.modules"])
    assert type(spec.grid["strategy.n_levels"][0]) is int and type(spec.grid["isa.power_max_kW"][0]) is float
    assert type(spec.strategy_options["n_levels"]) is int
    assert (spec.batch_size, spec.sample["n"], spec.sample["seed"]) == (2, 2, 1)
    from isasim.strategies import EcmsStrategy
    assert type(EcmsStrategy(n_levels=41.0).n_levels) is int                # in code too
    with pytest.raises(InputError, match=r"\[sweep\] batch_size: 2.5: expected a whole number of runs"):
        load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "batch_size": 2.5}})


def test_a_sampled_whole_number_option_is_rounded():
    spec = load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "strategy": "ecms"},
                      "sample": {"n": 8, "strategy.n_levels": [3, 41], "strategy.s": [1, 3]}})
    points = design_points(spec)
    assert all(isinstance(p["strategy.n_levels"], int) and isinstance(p["strategy.s"], float) for p in points)


def test_a_sampled_option_takes_only_the_values_its_strategy_accepts():
    """ECMS's n_levels is odd (zero torque a candidate): rounded to the nearest whole number, about
    half of a sample's variants failed with "expected an odd integer".  It is now the nearest odd one
    inside the range (whose ends here are even); a range that holds none is refused when the spec is
    read, as is a whole-number range with no whole number in it."""
    from isasim.strategies import EcmsStrategy
    spec = load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "strategy": "ecms"},
                      "sample": {"n": 64, "strategy.n_levels": [10, 60], "strategy.s": [1, 3]}})
    levels = [p["strategy.n_levels"] for p in design_points(spec)]
    assert all(isinstance(n, int) and n % 2 == 1 and 11 <= n <= 59 for n in levels)
    assert len(set(levels)) > 15                                     # spread over the range, not clamped
    assert all(EcmsStrategy(n_levels=n).n_levels == n for n in levels)
    with pytest.raises(InputError, match=r'\[sample\] "strategy.n_levels": \[20, 20.5\]: the range holds none of '
                                         r"the values it takes \(odd whole numbers\)$"):
        load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "strategy": "ecms"},
                   "sample": {"n": 4, "strategy.n_levels": [20, 20.5]}})
    with pytest.raises(InputError, match=r'\[sample\] "battery.modules": \[15.2, 15.8\]: the range holds none of '
                                         r"the values it takes \(whole numbers\)$"):
        load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"]},
                   "sample": {"n": 4, "battery.modules": [15.2, 15.8]}})


def test_a_directory_whose_batches_mixed_types_is_named_with_its_column(tmp_path):
    """A sweep run before the option types were checked ("strategy.regen" = [true, 0.5]) wrote a bool
    column in one batch file and a float one in another: load_sweep raised pyarrow's ArrowTypeError
    every time.  Now an InputError names the directory, the column and the two files."""
    from isasim.sweeps import store
    record = {"format": store.FORMAT, "identity": "x", "batches": ["a", "b"], "parameters": ["strategy.regen"]}
    store.prepare(tmp_path / "old", record, None)
    for name, value in (("a", True), ("b", 0.5)):
        store.write_batch(tmp_path / "old", name, [{"case_id": name, "role": "design", "status": "ok",
                                                    "strategy.regen": value}], {})
    with pytest.raises(InputError, match=r"old: the batch files cannot be read as one table: column 'strategy.regen' "
                                         r"is bool in batches/a.parquet and double in batches/b.parquet"):
        load_sweep(tmp_path / "old")


def test_the_strategy_classes_check_their_option_types():
    """The types the sweep checks are the classes' own (their fields' annotations), also in code: a
    string for a switch was a ValueError from float('no') when the run began."""
    from isasim.strategies import AdaptiveEcmsStrategy, EcmsStrategy, PaperStrategy, RuleStrategy
    from isasim.strategies.base import option_kinds
    assert option_kinds(PaperStrategy)["shutoff"] == "bool" and option_kinds(PaperStrategy)["soc_min"] == "float"
    assert option_kinds(EcmsStrategy)["n_levels"] == "int" and option_kinds(AdaptiveEcmsStrategy)["kp"] == "float"
    with pytest.raises(InputError, match=r"PaperStrategy: shutoff = 'no': expected true or false"):
        PaperStrategy(shutoff="no")
    with pytest.raises(InputError, match=r"AdaptiveEcmsStrategy: ki = inf: expected a number"):
        AdaptiveEcmsStrategy(ki=math.inf)
    with pytest.raises(InputError, match=r"RuleStrategy: soc_hysteresis = -0.1: expected 0 to 0.5"):
        RuleStrategy(soc_hysteresis=-0.1)                               # (the paper's rule refused it already)
    assert not PaperStrategy(soc_min=None, decision_rate_hz=np.float64(5), regen=np.bool_(False)).regen
    assert EcmsStrategy(s=3).s == 3                                      # a whole number is a number


def test_grid_is_full_factorial_in_file_order(spec20):
    points = design_points(load_spec(spec20))
    assert len(points) == 20
    assert points[0] == {"isa.power_max_kW": 5, "battery.modules": 15}
    assert points[1] == {"isa.power_max_kW": 5, "battery.modules": 25}
    assert {(p["isa.power_max_kW"], p["battery.modules"]) for p in points} == \
        {(a, b) for a in (5, 10, 15, 20, 25) for b in (15, 25, 35, 45)}


@pytest.mark.parametrize("method", ["sobol", "lhs"])
def test_sample_fills_the_box_and_rounds_whole_numbers(method):
    spec = load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"]},
                      "grid": {"isa.power_max_kW": [5, 10]},
                      "sample": {"method": method, "n": 16, "seed": 3, "body.test_mass_kg": [3500, 4700],
                                 "battery.modules": [15, 50]}})
    points = design_points(spec)
    assert len(points) == 2 * 16                         # the grid crossed with the sample
    mass = np.array([p["body.test_mass_kg"] for p in points[:16]])
    assert np.all((mass >= 3500) & (mass < 4700))
    assert all(isinstance(p["battery.modules"], int) and 15 <= p["battery.modules"] <= 50 for p in points)
    # both designs put exactly one point in each of 16 equal strata of every dimension (a scrambled
    # Sobol' net of 16 points in base 2 does, like a Latin hypercube)
    strata = np.floor((mass - 3500) / 1200 * 16).astype(int)
    assert sorted(strata) == list(range(16))
    assert points[:16] == design_points(spec)[:16]        # the seed makes it reproducible


# ----------------------------------------------------------------- the table
def test_table_rows_columns_and_physics(serial_table, short_cycle):
    df = serial_table
    design, base = df[df.role == "design"], df[df.role == "baseline"]
    assert len(design) == 20 and len(base) == 1 and (df.status == "ok").all()
    assert list(df.columns[:8]) == list(runner.ID_COLUMNS)
    for col in ("isa.power_max_kW", "battery.modules", "fuel_kg", "mpg", "energy_audit_rel_error", "soc_final",
                "fuel_saving_pct", "charge_balance"):
        assert col in df.columns
    # the parameters reached the vehicles: the hardware columns are read from each built variant
    assert (design["isa_power_kW"] == design["isa.power_max_kW"]).all()
    assert (design["pack_modules"] == design["battery.modules"]).all()
    # usable pack energy is proportional to the number of modules
    ratio = design["pack_usable_energy_kWh"] / design["battery.modules"]
    assert np.allclose(ratio, ratio.iloc[0], rtol=1e-12)
    # every hybrid run costs exactly two simulations, the baseline one; the books close
    assert (design["charge_balance_runs"] == 2).all() and (base["charge_balance_runs"] == 1).all()
    assert set(design["charge_balance_method"]) <= {"j1711-line", "j1711-efficiency"}
    assert (base["charge_balance_method"] == "none").all()
    line = design["charge_balance_method"] == "j1711-line"
    assert design.loc[line, "charge_balance"].str.contains("fuel vs battery energy change").all()
    assert (df["energy_audit_rel_error"].abs() < 1e-9).all()
    saving = 100.0 * (1.0 - design["fuel_kg"] / base["fuel_kg"].iloc[0])
    assert np.array_equal(saving.to_numpy(), design["fuel_saving_pct"].to_numpy())
    # a row is the same number as the run done by hand
    row = design.iloc[7]
    veh = isasim.load_vehicle("hmmwv-isa").modified({"isa": {"power_max_kW": float(row["isa.power_max_kW"])},
                                                     "battery": {"modules": int(row["battery.modules"])}})
    res = simulate_j1711(veh, isasim.load_cycle(short_cycle))
    assert res.summary()["fuel_kg"] == row["fuel_kg"]
    assert res.summary()["soc_final"] == row["soc_final"]


def test_failed_variant_is_a_row_and_the_sweep_goes_on(tmp_path, short_cycle):
    # a capacity factor the schema accepts, and with which the engine holds its idle, but the explicit crank step
    # cannot run at the sweep's 0.1 s step (simulate refuses it: at least 0.502; at 0.05 the baseline conventional
    # truck, whose engine cannot idle in gear against 9400 N*m of converter drag, is refused when loaded)
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"torque_converter.capacity_factor_scale" = [1.0, 0.45]\n',
                      sweep_extra='dt_s = 0.1')
    df = isasim.sweep(spec, tmp_path / "out", engine="serial", progress=False)
    design = df[df.role == "design"].set_index("variant")
    assert design.loc[0, "status"] == "ok" and math.isfinite(design.loc[0, "fuel_kg"])
    assert design.loc[1, "status"] == "failed"
    assert "InputError" in design.loc[1, "error"] and "capacity_factor_scale" in design.loc[1, "error"]
    assert math.isnan(design.loc[1, "fuel_kg"])
    assert load_sweep(tmp_path / "out").equals(df)


def test_out_dir_holding_another_sweep_is_refused(tmp_path, short_cycle):
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"battery.modules" = [20]\n')
    isasim.sweep(spec, tmp_path / "out", engine="serial", progress=False)
    before = sorted(p.name for p in (tmp_path / "out" / "batches").iterdir())
    other = write_spec(tmp_path, short_cycle, body='[grid]\n"battery.modules" = [30]\n')
    with pytest.raises(InputError, match="holds another sweep.*left as it is"):
        isasim.sweep(other, tmp_path / "out", engine="serial")
    assert sorted(p.name for p in (tmp_path / "out" / "batches").iterdir()) == before
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="notes.txt.*not a sweep directory"):
        isasim.sweep(spec, tmp_path / "foreign", engine="serial")


def test_timeseries_saves_each_run(tmp_path, short_cycle):
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"battery.modules" = [20]\n')
    df = isasim.sweep(spec, tmp_path / "out", engine="serial", timeseries=True, progress=False)
    for _, row in df.iterrows():
        res = isasim.Result.load(tmp_path / "out" / "runs" / row["case_id"])
        assert res.summary()["fuel_kg"] == row["fuel_kg"]


# ----------------------------------------------------------------- engines: the same table bit for bit
@pytest.mark.parametrize("start", ["spawn", "fork"])
def test_local_pool_gives_the_serial_table(serial_table, spec20, tmp_path, monkeypatch, start):
    if start not in multiprocessing.get_all_start_methods():
        pytest.skip(f"no {start} here")
    monkeypatch.setattr(engines, "_start_method", lambda: start)
    pool = isasim.sweep(spec20, tmp_path / "pool", engine="local", workers=2, progress=False)
    assert len(pool) == 21
    assert comparable(pool).equals(comparable(serial_table))
    assert list(pool.columns) == list(serial_table.columns)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork is chosen on Linux only")
def test_pool_forks_only_while_no_other_thread_runs():
    if threading.active_count() == 1:            # (an earlier test may have left a thread behind)
        assert engines._start_method() == "fork"
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert engines._start_method() == "spawn"
    finally:
        stop.set()
        other.join()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork is chosen on Linux only")
def test_pool_forks_beside_the_command_lines_ctrl_c_watcher():
    from isasim import interrupts
    if threading.active_count() != 1 or interrupts._installed:
        pytest.skip("another thread runs")
    with interrupts.guard():
        assert any(t.name == interrupts.WATCHER for t in threading.enumerate())
        assert engines._start_method() == "fork"


@pytest.fixture
def no_dask_thread_after():
    """After the test, no thread of dask's left in this process: distributed starts a thread of
    its own ("Dask-Offload") at its first use and keeps it, and a process with another thread
    does not fork, so the drawing-process tests of test_figures.py, run after this one, found
    their processes refused.  The idle executor is shut down and a new one, which starts its
    thread only when used, put in its place (distributed reads ``utils._offload_executor`` at
    each use)."""
    yield
    utils = sys.modules.get("distributed.utils")
    if utils is not None and hasattr(utils, "_offload_executor"):
        from concurrent.futures import ThreadPoolExecutor
        utils._offload_executor.shutdown(wait=True)
        utils._offload_executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="Dask-Offload")
    left = [t.name for t in threading.enumerate() if t.name.startswith("Dask")]
    assert not left, f"dask threads left: {left}"


def test_dask_local_cluster_gives_the_serial_table(serial_table, spec20, tmp_path, no_dask_thread_after):
    pytest.importorskip("distributed")
    dask = isasim.sweep(spec20, tmp_path / "dask", dask="local", workers=2, progress=False)
    assert comparable(dask).equals(comparable(serial_table))
    assert list(dask.columns) == list(serial_table.columns)


def test_rate_balance_prices_every_variant_at_one_rate(tmp_path, short_cycle):
    spec = write_spec(tmp_path, short_cycle, body=GRID_20.replace("[15, 25, 35, 45]", "[15, 45]"),
                      sweep_extra="").read_text().replace("charge_balance = true", 'charge_balance = "rate"')
    (tmp_path / "rate.toml").write_text(spec)
    df = isasim.sweep(tmp_path / "rate.toml", engine="serial", progress=False)
    design = df[df.role == "design"]
    assert (design["charge_balance_method"] == "rate").all() and (design["charge_balance_runs"] == 1).all()
    # correction = -r dE with one r for every variant: the ratio is the same to rounding
    d_e = design["audit_battery_stored_change_MJ"] * 1e6
    rate = -(design["fuel_kg"] - design["fuel_kg_uncorrected"]) / d_e
    assert rate.iloc[0] > 0 and np.allclose(rate, rate.iloc[0], rtol=1e-9, atol=0)
    # and it is Table 3's rate of the base vehicle on this schedule
    from isasim.simulation.ablation import correction_rate
    base = isasim.load_vehicle("hmmwv-isa")
    assert rate.iloc[0] == pytest.approx(correction_rate(base, isasim.load_cycle(short_cycle), 0.5)["rate_kg_J"],
                                         rel=1e-9)
    with pytest.raises(InputError, match='"rate" is fitted to forward runs'):
        load_spec({"sweep": {"vehicles": ["hmmwv-isa"], "cycles": ["udds"], "charge_balance": "rate",
                             "model": "quasi-static"}})


def test_pool_engine_refusing_the_out_dir_raises_the_input_error(tmp_path, short_cycle):
    """The pool is already started when DIR is checked: its exit must end the workers and let the
    InputError through (it raised AttributeError from the executor's dropped process table)."""
    spec = write_spec(tmp_path, short_cycle, body='[grid]\n"battery.modules" = [20]\n')
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="notes.txt.*not a sweep directory"):
        isasim.sweep(spec, tmp_path / "foreign", engine="local", workers=1, progress=False)
