"""``isasim sweep`` and ``isasim plot`` on a sweep directory: exit codes, the table, the figures' data
(heat map cells, sensitivities, Pareto front) and the self-contained report."""
import re

import numpy as np
import pandas as pd
import pytest

import isasim
from isasim.cli import main
from isasim.plots.sweep import pareto_front, sensitivities
from isasim.sweeps import load_sweep

SPEC = '''[sweep]
vehicles = ["hmmwv-isa"]
cycles = ["{cycle}"]
charge_balance = "rate"
baseline = "hmmwv"
[grid]
"isa.power_max_kW" = [5, 15, 30]
"battery.modules" = [15, 30]
'''


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """A small sweep with every figure: charge_balance = "rate", one method for every design (with the
    two-run line, half of these 200 s designs fall back to the efficiency conversion, and the
    sensitivities, from the ranked designs only, have too few to fit; tests/test_sweep.py covers it)."""
    folder = tmp_path_factory.mktemp("cli")
    nycc = isasim.load_cycle("nycc")
    keep = nycc.time_s <= 200.0
    (folder / "short.csv").write_text("time_s,speed_m_s\n" + "\n".join(
        f"{t:g},{v:.6f}" for t, v in zip(nycc.time_s[keep], nycc.speed_m_s[keep])) + "\n")
    spec = folder / "spec.toml"
    spec.write_text(SPEC.format(cycle="short.csv"))
    out = folder / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--serial", "--no-progress", "--plot"]) == 0
    return out


def test_sweep_command_writes_the_table_figures_and_report(sweep_dir, capsys):
    df = load_sweep(sweep_dir)
    assert len(df) == 7 and df.attrs["sweep"]["batches_done"] == df.attrs["sweep"]["batches_total"]
    figures = {p.name for p in (sweep_dir / "figures").iterdir()}
    for stem in ("sweep_heat_map", "sweep_tornado", "sweep_pareto_energy"):
        assert {f"{stem}.png", f"{stem}.svg"} <= figures
    html = (sweep_dir / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 3
    assert not re.search(r"""(src|href)=["']https?:""", html)          # self-contained
    # isasim plot redraws them (needs --force to replace them)
    assert main(["plot", str(sweep_dir)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["plot", str(sweep_dir), "--force"]) == 0


def test_bad_spec_exits_2_naming_the_key(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nvehicles = ["hmmwv-isa"]\ncycles = ["nycc"]\n[grid]\n"battery.modules" = [0]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "isasim: error:" in err and "variant 0 (battery.modules = 0)" in err and "modules = 0" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()
    assert main(["sweep", "--out", str(tmp_path / "o")]) == 2


@pytest.mark.parametrize("strategy, says", [
    ('{ name = "paper", shutoff = "no" }', 'bad.toml: [sweep] strategy.shutoff = "no": expected true or false'),
    ('{ name = "ecms", s = "high" }', 'bad.toml: [sweep] strategy.s = "high": expected a number')])
def test_a_bad_strategy_option_exits_2_naming_the_key_and_what_was_expected(tmp_path, capsys, strategy, says):
    """(a ValueError traceback, exit 1; and "'<=' not supported between instances of 'float' and 'str'")"""
    spec = tmp_path / "bad.toml"
    spec.write_text(f'[sweep]\nvehicles = ["hmmwv-isa"]\ncycles = ["nycc"]\nstrategy = {strategy}\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--serial", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"isasim: error: {spec}: " in err and says in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_heat_map_sensitivities_and_pareto_are_the_table(sweep_dir):
    from isasim.plots.sweep import heat_map
    df = load_sweep(sweep_dir)
    design = df[df.role == "design"]
    fig = heat_map(df, "isa.power_max_kW", "battery.modules")
    z = fig.isasim_data["short.csv:z"]
    for (i, m), (j, p) in [((0, 15), (0, 5)), ((1, 30), (2, 30))]:
        row = design[(design["battery.modules"] == m) & (design["isa.power_max_kW"] == p)]
        assert z[i, j] == row["fuel_saving_pct"].iloc[0]
    # sensitivities: the plane's coefficients reproduce a plane exactly (R^2 = 1)
    fake = design.copy()
    fake["fuel_saving_pct"] = 2.0 + 0.1 * fake["isa.power_max_kW"] - 0.05 * fake["battery.modules"]
    fake["charge_balance_method"] = "j1711-line"          # one method: every design is ranked
    effects, r2 = sensitivities(fake, ["isa.power_max_kW", "battery.modules"])
    assert effects["isa.power_max_kW"] == pytest.approx(0.1 * 25) and effects["battery.modules"] == pytest.approx(-0.75)
    assert r2 == pytest.approx(1.0)


def test_pareto_front_is_the_non_dominated_set():
    rng = np.random.default_rng(4)
    cost, value = rng.uniform(0, 10, 60), rng.uniform(0, 5, 60)
    front = set(pareto_front(cost, value).tolist())
    for i in range(60):
        dominated = np.any((cost <= cost[i]) & (value >= value[i]) & ((cost < cost[i]) | (value > value[i])))
        assert (i in front) == (not dominated)


def test_best_designs_table_names_the_vehicle_and_shows_the_fuel_once():
    """The printed table: a vehicle column when the spec has several (the rows of two trucks were
    indistinguishable), and the fuel once when it is also the metric (no baseline)."""
    import pandas as pd
    from isasim.sweeps.report import best_rows
    df = pd.DataFrame({"role": ["design"] * 3, "status": ["ok"] * 3, "sweep_cycle": ["nycc"] * 3,
                       "sweep_vehicle": ["a", "b", "b"], "isa.power_max_kW": [5.0, 5.0, 8.0],
                       "fuel_kg": [0.30, 0.29, 0.31], "fuel_saving_pct": [float("nan")] * 3})
    df.attrs["sweep"] = {"parameters": ["isa.power_max_kW"]}
    rows = best_rows(df)
    assert rows[0] == ["schedule", "vehicle", "isa.power_max_kW", "fuel [kg]"]
    assert [r[1] for r in rows[1:]] == ["b", "a", "b"]                   # least fuel first
    one = best_rows(df[df["sweep_vehicle"] == "b"])
    assert one[0] == ["schedule", "isa.power_max_kW", "fuel [kg]"]



def test_best_designs_by_fuel_rank_each_schedule_apart_and_say_so():
    """Without a baseline the table ranks by fuel [kg], which compares runs of one schedule only: the
    best of each schedule (udds's five all ranked above nycc's before), under a line that says what is
    ranked and how many runs are left out (an untitled top 5 of 12 before)."""
    import pandas as pd
    from isasim.cli import format_sweep
    from isasim.sweeps.report import best_rows
    fuel = [0.30 + 0.01 * i for i in range(6)] + [1.10 + 0.01 * i for i in range(6)]
    df = pd.DataFrame({"role": ["design"] * 12, "status": ["ok"] * 12, "sweep_cycle": ["nycc"] * 6 + ["udds"] * 6,
                       "sweep_vehicle": ["a"] * 12, "isa.power_max_kW": [float(i % 6) for i in range(12)],
                       "fuel_kg": fuel[6:] + fuel[:6], "fuel_saving_pct": [float("nan")] * 12})
    df.attrs["sweep"] = {"parameters": ["isa.power_max_kW"]}
    rows = best_rows(df, 2)
    assert [(r[0], r[-1]) for r in rows[1:]] == [("udds", "0.3000"), ("udds", "0.3100"),
                                                 ("nycc", "1.1000"), ("nycc", "1.1100")]
    text = format_sweep(df)
    assert text.splitlines()[0].startswith("the best 10 of 12 design runs by fuel, each schedule apart")
    df["fuel_saving_pct"] = [float(i) for i in range(12)]             # a saving compares across schedules
    assert format_sweep(df).splitlines()[0].startswith("the best 5 of 12 design runs by fuel saving vs baseline (")


def _mixed_methods(methods=None):
    """The reviewer's sweep in small (hmmwv-isa on udds against hmmwv, charge_balance = true): the 5 kW
    cells at 25 and 35 modules fell back to the efficiency conversion and show 7.1-7.2 %, against 5.1 %
    by the two-run line for 5 kW at 15 modules and 5.3-5.7 % for the 10 kW cells."""
    import pandas as pd
    methods = methods or ["j1711-line", "j1711-efficiency", "j1711-efficiency"] + ["j1711-line"] * 3
    df = pd.DataFrame({"role": "design", "status": "ok", "sweep_cycle": "udds", "sweep_vehicle": "hmmwv-isa",
                       "variant": range(6), "isa.power_max_kW": [5.0] * 3 + [10.0] * 3,
                       "battery.modules": [15.0, 25.0, 35.0] * 2,
                       "fuel_kg": [2.4224, 2.3709, 2.3695, 2.4164, 2.4142, 2.4084],
                       "fuel_saving_pct": [5.10, 7.12, 7.18, 5.34, 5.43, 5.65], "charge_balance_method": methods})
    df.attrs["sweep"] = {"parameters": ["isa.power_max_kW", "battery.modules"], "batches_total": 1}
    return df


def test_best_designs_rank_the_runs_of_one_charge_balance_method_and_say_so():
    """The best designs were the fallback's 5 kW cells (7.1-7.2 %, j1711-efficiency) above every cell
    corrected by the line fit, with nothing on screen saying that the two ways differ by more than
    the designs do.  Now only the runs of the most common method are ranked, and a note says how many
    are left out and why."""
    from isasim.cli import format_sweep
    from isasim.sweeps.report import best_rows, sweep_section, unranked_note
    df = _mixed_methods()
    rows = best_rows(df)
    assert [(r[1], r[2], r[-1]) for r in rows[1:]] == [("10", "35", "5.650"), ("10", "25", "5.430"),
                                                       ("10", "15", "5.340"), ("5", "15", "5.100")]
    assert format_sweep(df).splitlines()[0].startswith(
        "the best 4 of 4 design runs by fuel saving vs baseline, charge balance j1711-line only (")
    note = unranked_note(df)
    assert note.startswith("2 of 6 design runs were charge-balanced by j1711-efficiency, not j1711-line: they are "
                           "not ranked among the best designs")
    assert "they are not ranked" in sweep_section(df, {})
    # the most common method is ranked (here the fallback), the two-run line on a tie
    most = _mixed_methods(["j1711-efficiency"] * 4 + ["j1711-line"] * 2)
    assert best_rows(most)[1][-1] == "7.180" and len(best_rows(most)) == 5
    tie = _mixed_methods(["j1711-efficiency"] * 3 + ["j1711-line"] * 3)
    assert best_rows(tie)[1][-1] == "5.650" and "3 of 6" in unranked_note(tie)
    # a run with nothing to correct (a conventional design) is ranked with any method; one method: no note
    assert len(best_rows(_mixed_methods(["none", "j1711-efficiency"] + ["j1711-line"] * 4))) == 6
    assert unranked_note(_mixed_methods(["j1711-line"] * 6)) is None


def test_a_switch_in_the_best_designs_reads_true_or_false_as_in_the_spec():
    """A boolean strategy option of the grid was printed 1/0 in the best designs (report and command
    line): a Python bool is an int to :g.  With a baseline row (no such column: an object column of
    bools and None) and without (a bool column)."""
    from isasim.cli import format_sweep
    from isasim.sweeps.report import best_rows
    df = _mixed_methods(["j1711-line"] * 6)
    df["strategy.shutoff"] = [True, False] * 3
    df.attrs["sweep"]["parameters"] = ["isa.power_max_kW", "strategy.shutoff"]
    with_baseline = pd.concat([df, pd.DataFrame({"role": ["baseline"], "status": ["ok"], "sweep_cycle": ["udds"]})])
    with_baseline.attrs = df.attrs
    assert with_baseline["strategy.shutoff"].dtype == object and df["strategy.shutoff"].dtype == bool
    for table in (df, with_baseline):
        rows = best_rows(table)
        assert rows[0][:3] == ["schedule", "isa.power_max_kW", "strategy.shutoff"]
        assert [r[2] for r in rows[1:]] == ["true", "false", "false", "true", "false"], rows
    assert " false " in format_sweep(df).splitlines()[3] and " 0 " not in format_sweep(df)


def test_the_heat_maps_star_is_the_best_ranked_cell_and_the_others_keep_their_crosses():
    from isasim.plots.sweep import heat_map
    fig = heat_map(_mixed_methods(), "isa.power_max_kW", "battery.modules")
    (ax,) = [a for a in fig.axes if a.get_title() == "udds"]
    (star,) = [line for line in ax.lines if line.get_label().startswith("best")]
    # not the fallback's 7.18 % at 5 kW, 35 modules
    assert (list(star.get_xdata()), list(star.get_ydata()), star.get_label()) == ([10.0], [35.0], "best 5.65 (j1711-line)")
    assert list(fig.isasim_data["udds:best"]) == [10.0, 35.0]
    crosses = [line for line in ax.lines if line.get_label().startswith("charge balance not j1711-line")]
    assert len(crosses) == 1 and list(crosses[0].get_ydata()) == [25.0, 35.0]


def test_the_sweep_command_warns_of_the_runs_it_does_not_rank(tmp_path, capsys, monkeypatch):
    from isasim.sweeps import job
    monkeypatch.setattr(job, "sweep", lambda *args, **kwargs: _mixed_methods())
    assert main(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "o"), "--serial", "--no-progress"]) == 0
    out, err = capsys.readouterr()
    assert "charge balance j1711-line only" in out.splitlines()[0]
    assert ("isasim: warning: 2 of 6 design runs were charge-balanced by j1711-efficiency, not j1711-line: they are "
            "not ranked among the best designs") in err


def test_the_heat_maps_contours_leave_the_crossed_cells_out(monkeypatch):
    """The contour lines were drawn through the crossed cells (their value is partly the other
    charge-balance method's): the array contoured holds no value there, nor where no run is."""
    from matplotlib.axes import Axes
    from isasim.plots.sweep import heat_map
    drawn = []
    contour = Axes.contour
    monkeypatch.setattr(Axes, "contour", lambda self, *args, **kw: drawn.append(args[2]) or contour(self, *args, **kw))
    df = pd.DataFrame({"role": "design", "status": "ok", "sweep_cycle": "udds", "variant": range(9),
                       "isa.power_max_kW": [5.0] * 3 + [10.0] * 3 + [15.0] * 3, "battery.modules": [15.0, 25.0, 35.0] * 3,
                       "fuel_saving_pct": [5.1, 5.3, 5.6, 5.3, 5.4, 5.7, 5.5, 5.8, 6.0],
                       "charge_balance_method": ["j1711-line"] * 2 + ["j1711-efficiency"] + ["j1711-line"] * 6})
    fig = heat_map(df, "isa.power_max_kW", "battery.modules")
    (z,) = drawn
    crossed = np.zeros((3, 3), bool)
    crossed[2, 0] = True                                                    # (rows: modules; columns: kW)
    assert np.ma.getmaskarray(z)[crossed].all() and not np.ma.getmaskarray(z)[~crossed].any()
    assert np.array_equal(np.ma.filled(z, np.nan)[~crossed], fig.isasim_data["udds:z"][~crossed])
    assert np.isnan(fig.isasim_data["udds:contoured"][crossed]).all()
    # no 2 x 2 block of cells left without a cross (the 5 kW cells at 25 and 35 modules): no contour
    drawn.clear()
    heat_map(_mixed_methods(), "isa.power_max_kW", "battery.modules")
    assert drawn == []


def test_the_tornado_and_pareto_use_the_ranked_runs_only():
    """The sensitivities and the Pareto front used the designs of both charge-balance methods (the
    fallback's 5 kW cells at 7.1-7.2 % pulled the ISA power's effect negative and sat on the front),
    as the best designs did before (a re-review): they use the ranked runs, the front draws the others
    apart."""
    from isasim.plots.sweep import pareto, sensitivities
    df = _mixed_methods()
    effects, _ = sensitivities(df, ["isa.power_max_kW", "battery.modules"])
    assert effects["isa.power_max_kW"] > 0.0          # 5.10 at 5 kW against 5.34-5.65 at 10 kW (was < 0)
    df["pack_usable_energy_kWh"] = df["battery.modules"] / 10.0
    fig = pareto(df, "pack_usable_energy_kWh")
    assert sorted(fig.isasim_data["value"]) == [5.10, 5.34, 5.43, 5.65]
    assert sorted(fig.isasim_data["left_out_cost"]) == [2.5, 3.5]


def test_a_sweep_leaves_no_thread_behind(tmp_path):
    """tqdm's monitor thread outlived the sweep's progress bar, and a process with another thread does
    not fork: isasim reproduce's drawing process, or the figure tests run after a sweep, then drew in
    turn (tests/test_figures.py's drawing-process tests failed after tests/test_sweep.py)."""
    import threading
    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nvehicles = ["hmmwv-isa"]\ncycles = ["nycc"]\n[grid]\n"battery.modules" = [15, 25]\n')
    before = set(threading.enumerate())
    isasim.sweep(spec, tmp_path / "o", engine="serial", progress=True)
    assert [t.name for t in set(threading.enumerate()) - before] == []


def _with_switch(saving, methods=None):
    """The reviewer's grid in small: ISA 5 / 10 kW x 15 / 25 / 35 modules x strategy.shutoff true / false
    (12 variants on udds), a saving of ``saving(kW, modules, shutoff)`` and a baseline row without the
    switch (so the column is an object column of bools and None, as a sweep's table has it)."""
    grid = [(p, m, s) for p in (5.0, 10.0) for m in (15.0, 25.0, 35.0) for s in (True, False)]
    df = pd.DataFrame({"role": "design", "status": "ok", "sweep_cycle": "udds", "sweep_vehicle": "hmmwv-isa",
                       "variant": range(12), "isa.power_max_kW": [g[0] for g in grid],
                       "battery.modules": [g[1] for g in grid], "strategy.shutoff": [g[2] for g in grid],
                       "fuel_kg": 2.4, "fuel_saving_pct": [saving(*g) for g in grid],
                       "charge_balance_method": methods or ["j1711-efficiency"] * 12})
    df = pd.concat([pd.DataFrame({"role": ["baseline"], "status": ["ok"], "sweep_cycle": ["udds"], "variant": [-1]}),
                    df], ignore_index=True)
    df.attrs["sweep"] = {"parameters": ["isa.power_max_kW", "battery.modules", "strategy.shutoff"], "batches_total": 1}
    return df


@pytest.mark.parametrize("step", [10.0, -3.0])
def test_the_tornado_takes_a_switch_as_a_two_level_parameter(step):
    """The tornado left out strategy.shutoff (a bool, not a number), the largest effect by far, and showed
    R^2 = 0.00 with no word of it: a switch is now a two-level parameter (u = 0 for false, 1 for true),
    its bar the change from false to true, the same sign as a number's (positive: more saving)."""
    from isasim.plots.sweep import sweep_builders, tornado
    df = _with_switch(lambda p, m, s: 1.0 + 0.1 * p - 0.02 * m + step * s)
    assert df["strategy.shutoff"].dtype == object
    parameters = df.attrs["sweep"]["parameters"]
    effects, r2 = sensitivities(df, parameters)
    assert effects == pytest.approx({"isa.power_max_kW": 0.5, "battery.modules": -0.4, "strategy.shutoff": step})
    assert r2 == pytest.approx(1.0)
    fig = tornado(df, parameters)
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert labels[-1] == "strategy.shutoff (false -> true)"                 # largest, drawn at the top
    assert fig.isasim_data["effects"][-1] == pytest.approx(step) and list(fig.isasim_data["switch"]) == [0, 0, 1]
    assert fig.texts == []                                                  # nothing left out: no note
    # a sweep whose only parameter is a switch has a tornado
    only = df.drop(columns=["isa.power_max_kW", "battery.modules"])
    assert [stem for stem, _ in sweep_builders(only, ["strategy.shutoff"])] == ["sweep_tornado"]


def test_the_tornado_names_a_parameter_it_leaves_out_and_why():
    """A parameter that is neither a number nor a switch has no place on the plane: the figure says so
    under the bars (it was left out silently), and so is one with one value among the ranked designs."""
    from isasim.plots.sweep import tornado
    df = _with_switch(lambda p, m, s: 1.0 + 0.1 * p + 2.0 * s)
    df["engine.map"] = ["a", "b"] * 6 + [None]
    fig = tornado(df, df.attrs["sweep"]["parameters"] + ["engine.map"])
    (note,) = [t.get_text() for t in fig.texts]
    assert note.replace("\n", " ") == ("left out of the plane: engine.map (neither a number nor a switch: no axis of "
                                       "the plane)")
    # the ranked runs (j1711-line, most of them) all have shutoff on: one value there
    df["charge_balance_method"] = ["j1711-line", "j1711-efficiency"] * 6 + [None]
    fig = tornado(df, df.attrs["sweep"]["parameters"])
    assert [t.get_text() for t in fig.texts] == ["left out of the plane: strategy.shutoff (one value among the "
                                                 "ranked designs)"]
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["battery.modules", "isa.power_max_kW"]


def test_the_heat_map_says_its_cells_are_means_over_the_other_parameters():
    """The star sat on a cell that is the mean over shutoff on and off, while the best designs list
    single runs, and nothing said so: each panel and the caption name what a cell averages over."""
    from isasim.plots.sweep import heat_map
    df = _with_switch(lambda p, m, s: 1.0 + 0.1 * p + 0.01 * m + 10.0 * s)
    fig = heat_map(df, "isa.power_max_kW", "battery.modules")
    (ax,) = [a for a in fig.axes if a.get_title() == "udds"]
    assert "mean over strategy.shutoff (2 values)" in [t.get_text() for t in ax.texts]
    assert np.array_equal(fig.isasim_data["udds:runs"], np.full((3, 2), 2.0))
    assert fig.isasim_data["udds:z"][2, 1] == pytest.approx(1.0 + 1.0 + 0.35 + 5.0)   # the mean, as before
    (star,) = [line for line in ax.lines if line.get_label().startswith("best")]
    assert star.get_label() == "best mean 7.35"
    from isasim.plots.sweep import captions                                 # (new: the sweep's own captions)
    caption = captions(df, df.attrs["sweep"]["parameters"])["sweep_heat_map"]
    assert "each cell is the mean over strategy.shutoff (2 values), named on each panel: not a single design" in caption
    # no other parameter: a cell is one run, and neither panel nor caption says mean
    one = _mixed_methods(["j1711-line"] * 6)
    fig = heat_map(one, "isa.power_max_kW", "battery.modules")
    assert not [t for t in fig.axes[0].texts if t.get_text().startswith("mean over")]
    assert "each cell is one design run" in captions(one, one.attrs["sweep"]["parameters"])["sweep_heat_map"]


def test_the_heat_maps_caption_names_the_method_its_crosses_mark(tmp_path):
    """The caption said a cross marks a cell whose two-run J1711 line fell back to the efficiency
    conversion, also when most runs fell back and the crossed cells were the line's: it now names the
    method of the crossed cells and the one ranked, and the report prints the sweep's own caption."""
    from isasim.plots.sweep import CAPTIONS, captions, heat_map
    from isasim.sweeps.report import sweep_section
    parameters = ["isa.power_max_kW", "battery.modules"]
    line = captions(_mixed_methods(), parameters)["sweep_heat_map"]
    assert ("a cross marks a cell with a run charge-balanced by j1711-efficiency, not by j1711-line, the method "
            "ranked, that of most corrected runs (the two-run J1711 line falls back to the efficiency conversion "
            "in those cells)") in line
    most = _mixed_methods(["j1711-efficiency"] * 4 + ["j1711-line"] * 2)
    fallback = captions(most, parameters)["sweep_heat_map"]
    assert ("a cross marks a cell with a run charge-balanced by j1711-line, not by j1711-efficiency, the method "
            "ranked, that of most corrected runs (the two-run J1711 line fell back to the efficiency conversion in "
            "most runs; the crossed cells' runs are on the line)") in fallback
    tie = captions(_mixed_methods(["j1711-efficiency"] * 3 + ["j1711-line"] * 3), parameters)["sweep_heat_map"]
    assert "not by j1711-line, the method ranked, on a tie, the two-run J1711 line" in tie
    assert "cross" not in captions(_mixed_methods(["j1711-line"] * 6), parameters)["sweep_heat_map"]
    assert "took another way than most" not in CAPTIONS["sweep_heat_map"]
    png = tmp_path / "sweep_heat_map.png"
    heat_map(most, *parameters).savefig(png)
    assert fallback.replace("'", "&#x27;") in sweep_section(most, {"sweep_heat_map": [png]})
