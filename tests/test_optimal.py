"""Dynamic programming (isasim.optimal.dp), its replay in the forward model, and the `isasim optimal` command.

Already tested elsewhere (issue 10's other "done means"): ECMS with s = 0 charges the battery by
regeneration only (tests/test_ecms.py::test_with_s_zero_the_battery_is_charged_by_regeneration_only);
the quasi-static model against the forward model at steady cruise, 0.5 %
(tests/test_quasi_static.py::test_steady_cruise_same_fuel_as_forward).
"""
import itertools
import json

import numpy as np
import pytest

import isasim
from isasim.cli import main
from isasim.components import battery as bat
from isasim.optimal import dp, dp_kernel as K, dp_rc_kernel as KRC
from isasim.optimal.replay import TrajectoryStrategy, replay, trajectory_of
from isasim.strategies import AdaptiveEcmsStrategy, EcmsStrategy, PaperStrategy, RuleStrategy

TABLE_CYCLES = ("paper-combined", "udds", "hwfet", "us06", "nycc")
GRID_ERROR = 0.003          # the grid-convergence bound of the issue (relative fuel)


@pytest.fixture(scope="module")
def hyb():
    return isasim.load_vehicle("hmmwv-isa")


@pytest.fixture(scope="module")
def paper_runs(hyb):
    return {c: isasim.simulate(hyb, c, PaperStrategy()) for c in TABLE_CYCLES}


@pytest.fixture(scope="module")
def problems(hyb, paper_runs):
    return {c: dp.build_problem(hyb, c, trace=paper_runs[c]) for c in TABLE_CYCLES}


@pytest.fixture(scope="module")
def solutions(problems):
    return {c: dp.solve_problem(p) for c, p in problems.items()}


def _slice(prob, a, b):
    return prob._replace(time_s=prob.time_s[a:b], engine_speed_rad_s=prob.engine_speed_rad_s[a:b],
                         crank_req_Nm=prob.crank_req_Nm[a:b], stop=prob.stop[a:b])


def _brute_force(prob, levels):
    """The least ``fuel + TERMINAL_PRICE x deficit`` over every sequence of the DP's controls (levels, and
    engine off where allowed), SOC followed exactly (no grid); the same feasibility rules as the DP."""
    pl = prob.plant
    pb, load, dt = pl.battery, pl.electrical_load_W, prob.dt_s
    _, fuel, power = K.stage_tables(pl.engine, pl.isa, load, prob.engine_speed_rad_s, prob.crank_req_Nm, levels, dt)
    n = len(prob.time_s)
    choices = [list(range(levels)) + ([-1] if prob.stop[k] else []) for k in range(n)]
    best = np.inf
    for seq in itertools.product(*choices):
        soc, total, on_prev, ok = prob.soc0, 0.0, True, True
        for k, j in enumerate(seq):
            p_dis, p_chg = bat.envelope_W(pb, soc, 0.0, 0.0, dt)     # (the DP's: at the step's start)
            p = power[k, j] if j >= 0 else load
            if p > p_dis or -p > p_chg:
                ok = False
                break
            if j >= 0 and not on_prev:
                soc -= prob.restart_dsoc
                total += prob.restart_fuel_kg
            total += fuel[k, j] if j >= 0 else 0.0
            soc = K.soc_next(pb, soc, p, dt)
            if not pb.soc_min <= soc <= pb.soc_max:
                ok = False
                break
            on_prev = j >= 0
        if ok:
            best = min(best, total + K.TERMINAL_PRICE_KG * max(0.0, prob.soc0 - soc))
    return best


def test_dp_equals_brute_force_on_a_tiny_problem(problems):
    """Six steps around the end of a stop (shut-off allowed, then a restart and a launch), 5 torque
    levels: the DP's run (its cost on the exact SOC) is the exhaustive optimum.  The grid must be
    fine against one step's SOC move here (2.5e-6 against ~1e-4): on 20001 points the interpolated
    cost-to-go picks a run 0.1 % dearer (measured), on 200001 and finer the optimum itself."""
    prob = problems["udds"]
    k = int(np.argmax(prob.stop & ~np.roll(prob.stop, -1)))          # the last stopped step of the first stop
    assert prob.stop[k] and not prob.stop[k + 1]
    tiny = _slice(prob, k - 2, k + 4)
    assert tiny.stop.sum() == 3 and (tiny.crank_req_Nm[3:] > 100.0).any()     # a stop, then a real launch
    levels = 5
    best = _brute_force(tiny, levels)
    res = dp.solve_problem(tiny, soc_points=200001, levels=levels, battery="steady")
    objective = res.fuel_kg + K.TERMINAL_PRICE_KG * max(0.0, tiny.soc0 - res.soc_final)
    assert objective >= best - 1e-12          # the DP's run is one of the enumerated sequences
    assert objective == pytest.approx(best, rel=1e-9)
    assert not res.engine_on[:3].all()        # it shuts the engine off where it may


def test_grid_convergence_paper_combined(problems):
    g = dp.grid_convergence(problems["paper-combined"])
    assert g["grid"]["soc_points"] >= 201 and g["grid"]["levels"] >= 41
    assert g["grid"]["battery"] == "rc" and g["grid_fine"]["vp_points"] == 2 * g["grid"]["vp_points"] - 1
    assert abs(g["change_pct"]) < 100 * GRID_ERROR


def _pack_without_incipient_lag(pb):
    """The packaged pack with the incipient branch's time constant 1e-9 s: steady, as the two-state DP has it."""
    return pb._replace(c_incipient_F=1e-9 / pb.r_terminal_ohm)


@pytest.mark.parametrize("power_W", [-15e3, -2e3, 3e3, 20e3])
def test_two_state_pack_step_is_the_forward_packs(hyb, power_W):
    """The two-state DP's pack step (dp_rc_kernel.rc_next) is the forward pack's exact step
    (battery.electrical_step) with the incipient branch steady, from a polarised state, over 1 s and 20 s
    (to the dVoc/dSOC term the DP leaves out, which grows with the step: 1e-3 of the move over 1 s, 5e-3
    over 20 s)."""
    pb = _pack_without_incipient_lag(hyb.battery)
    for vp0, dt in ((0.0, 1.0), (0.4, 1.0), (-1.2, 1.0), (0.3, 20.0)):
        fwd = bat.electrical_step(pb, 0.55, vp0, 0.0, power_W, dt)
        soc, vp = KRC.rc_next(pb, 0.55, vp0, power_W, dt)
        tol = 1e-3 if dt == 1.0 else 5e-3
        assert soc - 0.55 == pytest.approx(fwd[0] - 0.55, rel=tol)
        assert vp == pytest.approx(fwd[1], rel=tol, abs=1e-9)


def test_two_state_pack_limits(hyb):
    """Held at one power, the two-state pack's SOC rate tends to the steady pack's and the polarization
    voltage to i R_int (tables flattened at SOC 0.55, so that nothing drifts); over a 2 s pulse from rest
    it draws less charge than the steady pack for a discharge and stores more for a charge (the branch's
    capacitor carries part of the current's work)."""
    pb = hyb.battery
    flat = lambda a: np.full_like(a, np.interp(0.55, pb.soc_axis, a))      # noqa: E731
    pb = pb._replace(voc_V=flat(pb.voc_V), r_int_discharge_ohm=flat(pb.r_int_discharge_ohm),
                     r_int_charge_ohm=flat(pb.r_int_charge_ohm))
    for p in (8e3, -8e3):
        soc, vp = 0.55, 0.0
        for _ in range(400):                              # 400 s, > 10 charge time constants
            before = soc
            soc, vp = KRC.rc_next(pb, soc, vp, p, 1.0)
        r = bat.internal_resistance(pb, before, p)
        steady_rate = before - K.soc_next(pb, before, p, 1.0)
        assert before - soc == pytest.approx(steady_rate, rel=1e-5)      # (the transient: exp(-400 s / 38 s))
        i = (before - soc) * bat.SECONDS_PER_HOUR * pb.capacity_Ah / (1.0 if p > 0 else pb.coulombic_efficiency)
        assert vp == pytest.approx(i * r, rel=1e-4)
        pulse, s = (0.55, 0.0), 0.55
        for _ in range(2):
            pulse = KRC.rc_next(pb, *pulse, p, 1.0)
            s = K.soc_next(pb, s, p, 1.0)
        assert pulse[0] > s                               # less drawn / more stored than the steady pack


@pytest.mark.parametrize("cycle", TABLE_CYCLES)
def test_dp_is_a_lower_bound_in_its_model(hyb, problems, solutions, cycle):
    """Every strategy's trajectory (its forward run from 50 %), pushed through the DP's own stage model
    and corrected to the DP's final SOC at the DP's own price of charge, costs at least the DP's fuel
    less the grid error.  (The tangent correction is a lower bound for a convex cost of final SOC,
    so a strategy ending far from 50 % is not favoured.)"""
    prob, opt = problems[cycle], solutions[cycle]
    assert opt.soc_final >= opt.soc_initial - 1e-9
    assert 0.3 < opt.soc_value_kg < 3.0          # kg per unit SOC: 13.3 MJ stored, fuel to store it at 25-60 %
    n = len(prob.time_s)
    for strategy in (PaperStrategy(), EcmsStrategy(s=2.5), AdaptiveEcmsStrategy(s=2.5), RuleStrategy()):
        run = isasim.simulate(hyb, cycle, strategy)
        fuel, soc = dp.evaluate(prob, *trajectory_of(run, 1.0, n))
        corrected = fuel + opt.soc_value_kg * (opt.soc_final - soc[-1])
        assert corrected >= opt.fuel_kg * (1.0 - GRID_ERROR), (strategy.name, fuel, soc[-1])


def test_dp_own_trajectory_evaluates_to_its_fuel(problems, solutions):
    prob, opt = problems["paper-combined"], solutions["paper-combined"]
    fuel, soc = dp.evaluate(prob, opt.isa_torque_Nm, opt.engine_on)
    assert fuel == pytest.approx(opt.fuel_kg, rel=1e-12)
    np.testing.assert_allclose(soc, opt.soc, atol=1e-12)
    assert opt.engine_starts > 5 and (~opt.engine_on).sum() > 100      # it uses the stops


@pytest.mark.parametrize("cycle", ("paper-combined", "udds"))
def test_replay_follows_the_dp(hyb, solutions, cycle):
    """The DP's trajectory replayed in the forward model: fuel within 2 %, SOC within 1 point of the
    DP's at every second and at the end within 1 point of the start."""
    opt = solutions[cycle]
    run = replay(hyb, cycle, opt)
    t = np.asarray(run.series["time_s"])
    soc = np.asarray(run.series["soc"])
    seconds = np.isclose(t, np.round(t)) & (t <= opt.time_s[-1] + 1.0)
    dp_soc = opt.soc[np.round(t[seconds]).astype(int)]
    assert np.max(np.abs(soc[seconds] - dp_soc)) < 0.01
    assert abs(run.final_state["soc"] - opt.soc_initial) < 0.01
    assert run.totals["fuel_kg"] == pytest.approx(opt.fuel_kg, rel=0.02)
    assert run.totals["engine_off_time_s"] > 50.0


def test_trajectory_strategy_bad_input():
    with pytest.raises(isasim.InputError, match="same length"):
        TrajectoryStrategy(np.zeros(3), np.ones(4, bool))
    with pytest.raises(isasim.InputError, match="dt_s"):
        TrajectoryStrategy(np.zeros(3), np.ones(3, bool), dt_s=0.0)


def test_dp_bad_input(hyb):
    with pytest.raises(isasim.InputError, match="hybrid"):
        dp.build_problem("hmmwv", "udds")
    prob = _slice(dp.build_problem(hyb, "udds"), 0, 10)
    with pytest.raises(isasim.InputError, match="odd"):
        dp.solve_problem(prob, levels=40)
    with pytest.raises(isasim.InputError, match="soc_points"):
        dp.solve_problem(prob, soc_points=2)
    with pytest.raises(isasim.InputError, match="battery"):
        dp.solve_problem(prob, battery="lithium")
    with pytest.raises(isasim.InputError, match="vp_points"):
        dp.solve_problem(prob, vp_points=1)
    for grid in ({"levels": dp.MAX_LEVELS + 2}, {"vp_points": dp.MAX_VP_POINTS + 1}, {"levels": True}):
        with pytest.raises(isasim.InputError, match="expected an"):
            dp.solve_problem(prob, **grid)
    with pytest.raises(isasim.InputError, match="cost-to-go cells"):      # before any work (minutes, GB)
        dp.solve_problem(dp.build_problem(hyb, "udds"), soc_points=100001)


def test_cli_optimal_json(capsys, tmp_path):
    """`isasim optimal` on a short schedule: the JSON shape of the issue, and --out writes it."""
    t = np.arange(0.0, 121.0)
    v = np.clip(np.minimum(t - 10.0, 60.0 - t), 0.0, None) * 0.5
    path = tmp_path / "hill.csv"
    path.write_text("time_s,speed_m_s\n" + "".join(f"{a:g},{b:g}\n" for a, b in zip(t, v)))
    code = main(["optimal", "--vehicle", "hmmwv-isa", "--cycle", str(path), "--json", "--out", str(tmp_path / "o")])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"dp", "replay", "strategies", "conventional"}
    assert {"fuel_kg", "soc_initial", "soc_final", "wall_time_s", "grid"} <= set(out["dp"])
    assert {"fuel_kg", "soc_final"} <= set(out["replay"])
    assert set(out["strategies"]) == {"paper", "ecms", "aecms", "rule"}
    for entry in out["strategies"].values():
        assert {"fuel_kg", "captured_pct", "soc_final"} <= set(entry)
    assert "fuel_kg" in out["conventional"]
    assert json.loads((tmp_path / "o" / "optimal.json").read_text())["dp"]["fuel_kg"] == out["dp"]["fuel_kg"]
    assert main(["optimal", "--vehicle", "hmmwv", "--cycle", str(path)]) == 2
    assert main(["optimal", "--vehicle", "hmmwv-isa", "--cycle", str(path), "--levels", "40"]) == 2


def test_savings_against_the_vehicle_the_hybrid_extends(tmp_path):
    """The conventional reference is the hybrid's own base vehicle (it was always the hmmwv: a pickup
    hybrid's saving was measured against the 4.7 t truck), also through a user's files."""
    from isasim.vehicle import conventional_counterpart, source_files
    for hybrid, base in (("hmmwv-isa", "hmmwv"), ("colorado-duramax-isa", "colorado-duramax"),
                         ("ram1500-ecodiesel-isa", "ram1500-ecodiesel")):
        conv = conventional_counterpart(isasim.load_vehicle(hybrid))
        assert conv.name == base and not conv.is_hybrid
    assert conventional_counterpart(isasim.load_vehicle("hmmwv")) is None
    # a user's hybrid (the packaged one's sections) extending a user's conventional file
    (tmp_path / "base.toml").write_text('extends = "colorado-duramax"\nname = "base"\n')
    hybrid_text = source_files(isasim.load_vehicle("colorado-duramax-isa"))[-1].read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text('extends = "base.toml"\nname = "mine"\n' + "".join(
        line + "\n" for line in hybrid_text.splitlines() if not line.startswith(("extends", "name"))))
    assert conventional_counterpart(isasim.load_vehicle(mine)).name == "base"


@pytest.fixture(scope="module")
def comparisons(hyb):
    from isasim.optimal.compare import optimal_comparison
    return {c: optimal_comparison(hyb, c) for c in TABLE_CYCLES}


@pytest.mark.parametrize("cycle", TABLE_CYCLES)
def test_no_charge_balanced_strategy_below_the_dp(problems, comparisons, cycle):
    """The issue's check in the forward model's terms: every strategy's charge-balanced fuel is at least
    the DP's (corrected alike) less the DP's measured grid-convergence error on that schedule (every grid
    doubled, the polarization voltage's included).  The DP with the one-state pack fails it on udds
    (ECMS 0.09 % below it, its grid error 0.05 %: docs/OPTIMAL.md, "The DP's pack")."""
    out = comparisons[cycle]
    error = abs(dp.grid_convergence(problems[cycle])["change_pct"]) / 100.0
    for name, entry in out["strategies"].items():
        assert entry["fuel_kg"] >= out["dp"]["fuel_kg"] * (1.0 - error), (name, entry["fuel_kg"], out["dp"]["fuel_kg"])


@pytest.mark.parametrize("cycle", TABLE_CYCLES)
def test_replay_on_every_schedule(comparisons, cycle):
    """Replay: forward fuel within 2 % of the DP's, SOC at the end within 1 point of the start."""
    out = comparisons[cycle]
    assert abs(out["replay"]["fuel_vs_dp_pct"]) < 2.0
    assert abs(out["replay"]["soc_final"] - out["dp"]["soc_initial"]) < 0.01
    assert out["dp"]["saving_pct"] > 0.0 and out["dp"]["wall_time_s"] > 0.0
    # the DP row's MPG is its charge-balanced fuel over the distance of the trace it follows (it was the
    # uncorrected fuel's: 5.99 instead of 6.03 on nycc, where the DP ends 0.4 points above its start)
    conv = out["conventional"]
    assert out["dp"]["mpg"] * out["dp"]["fuel_kg"] == pytest.approx(conv["mpg_quasi_static"]
                                                                    * conv["fuel_kg_quasi_static"], rel=1e-12)


@pytest.mark.parametrize("soc0", [0.6123, 0.35, 0.85])
def test_grid_holds_any_initial_soc(hyb, soc0):
    """The initial SOC is a node of a grid of soc_points nodes inside the window, wherever it lies."""
    res = dp.solve_problem(_slice(dp.build_problem(hyb, "udds", initial_soc=soc0), 0, 200))
    lo, hi = res.grid["soc_range"]
    assert res.grid["soc_points"] == dp.DEFAULT_SOC_POINTS
    assert hyb.battery.soc_min - 1e-12 <= lo and hi <= hyb.battery.soc_max + 1e-12
    assert abs((soc0 - lo) / res.grid["soc_step"] - round((soc0 - lo) / res.grid["soc_step"])) < 1e-6
    assert res.soc_final >= soc0 - 1e-4


def test_reproduce_optimal_section_leaves_matplotlib_unimported():
    """``isasim reproduce --optimal``'s own process draws no figure (plots/drawing.py does): its
    section (the DP, its replay, the trajectory kept for the figure) imports no matplotlib.  The DP
    and the runs are stubbed: only the section's own imports are at stake."""
    import subprocess
    import sys
    code = """
import sys
from types import SimpleNamespace as NS
import numpy as np
import isasim.optimal.compare as c
opt = NS(fuel_kg=3.0, soc_initial=0.6, soc_final=0.6, grid={"dt_s": 1.0, "soc_points": 201, "levels": 41},
         wall_time_s=0.1,
         soc=np.array([0.6, 0.6]), isa_torque_Nm=np.array([0.0]))
c.dp_m.solve = lambda *a, **k: opt
c.stored_energy_J = lambda *a: 0.0
c.forward_trace = lambda run: None
c.simulate = lambda *a, **k: NS(fuel_kg=3.2)
c.replay = lambda *a, **k: NS(fuel_kg=3.05, final_state={"soc": 0.6}, meta={"wall_time_s": 0.1})
isa = NS(vehicle=NS(battery=None), initial_state={"soc": 0.6}, meta={"table3_rate": {"rate_kg_J": 0.0}},
         fuel_kg=3.1, final_state={"soc": 0.6})
rows = c.reproduce_section({"isa": isa, "conventional": NS(vehicle=None, fuel_kg=3.3)}, None)
print(rows["trajectory"]["soc"], "matplotlib" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[-1] == "False"


def _table_cells(text):
    """run name -> its "DP saving captured [%]" cell, from `isasim optimal`'s printed table."""
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("run "))
    col = header.index("DP saving captured [%]")
    end = col + len("DP saving captured [%]")
    return {line[:col].split("  ")[0].strip(): line[col:end].strip() for line in lines[lines.index(header) + 1:]
            if line and not line.startswith("note:")}


def test_cli_optimal_gives_no_share_of_a_dp_saving_that_is_not_positive(capsys, tmp_path):
    """On a 20 s schedule the DP saves nothing (its quasi-static model, the restart, the charge
    correction outweigh the ISA): the "captured" column is n/a with the note why, not 844 % for a
    strategy that costs fuel; the runs that save more than the DP are named with the reason they can."""
    path = tmp_path / "s20.csv"
    path.write_text("time_s,speed_mph\n" + "".join(
        f"{t},{min(2.0 * t, 15.0) if t < 12 else max(0.0, 15.0 - 2.5 * (t - 12)):g}\n" for t in range(21)))
    assert main(["optimal", "--vehicle", "hmmwv-isa", "--cycle", str(path), "--out", str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    out = json.loads((tmp_path / "o" / "optimal.json").read_text())
    grid = out["dp"]["grid"]        # the grid as solved, the default pack's polarization points too (were left out)
    assert text.splitlines()[0] == (f"hmmwv-isa on s20 (DP grid: {grid['soc_points']} SOC points x {grid['vp_points']} "
                                    f"polarization-voltage points x {grid['levels']} ISA torque levels, "
                                    f"{grid['dt_s']:g} s steps); savings against hmmwv (the conventional vehicle "
                                    "hmmwv-isa extends)")
    dp_saving = out["dp"]["saving_pct"]
    assert dp_saving < 1.0                                            # (-0.32 % measured)
    cells = _table_cells(text)
    for name in ("DP (quasi-static, forward trace)", "DP replayed (forward)", "paper", "ecms", "aecms", "rule"):
        assert cells[name] == "n/a", (name, cells)
    assert out["dp"]["captured_pct"] is None and out["replay"]["captured_pct"] is None
    assert all(e["captured_pct"] is None for e in out["strategies"].values())
    notes = [line[len("note: "):] for line in text.splitlines() if line.startswith("note: ")]
    assert notes == out["dp"]["captured_notes"]
    assert notes[0].startswith(f"DP saving captured: n/a: the DP's own saving is {dp_saving:+.2f} %")
    better = [n for n, e in out["strategies"].items() if e["saving_pct"] > dp_saving]
    if better:
        assert "the DP is optimal only on its grid" in notes[1]
        for name in better:
            assert f"{name} {out['strategies'][name]['saving_pct']:+.2f} %" in notes[1]


def test_captured_share_rule_and_its_notes_in_the_report():
    """The share is given only for a DP saving of at least 1 %; a run saving more than the DP is named
    (its share above 100 %, and why), in `isasim optimal`'s notes and the report's section alike."""
    from isasim.optimal import compare as c
    from isasim.report import _optimal_html
    assert c.captured(2.0, 4.0) == 50.0 and c.captured(2.0, 0.99) is None and c.captured(-5.41, -0.64) is None
    grid = {"soc_points": 21, "levels": 5, "dt_s": 1.0}

    def section(dp_saving, paper_saving):
        rows = {"dp": {"fuel_kg": 3.0, "soc_initial": 0.5, "soc_final": 0.5, "saving_pct": dp_saving,
                       "wall_time_s": 0.1, "grid": grid},
                "replay": {"fuel_kg": 3.05, "soc_initial": 0.5, "soc_final": 0.5, "saving_pct": dp_saving - 0.3},
                "paper": {"fuel_kg": 3.1, "soc_initial": 0.5, "soc_final": 0.85, "saving_pct": paper_saving},
                "conventional": {"fuel_kg": 3.2, "fuel_kg_quasi_static": 3.21}}
        c._shares(rows, dp_saving, 3.2, 3.21, grid, {"DP replayed": rows["replay"], "paper": rows["paper"]})
        return rows, "\n".join(_optimal_html(rows, {}))

    rows, page = section(0.5, 1.2)
    assert rows["dp"]["captured_pct"] is None and rows["paper"]["captured_pct"] is None
    assert page.count("<td class=\"num\">n/a</td>") == 3
    assert "the DP&#x27;s own saving is +0.50 % (below 1 %: too small to divide by" in page
    assert "paper +1.20 %; the DP is optimal only on its grid (21 SOC points x 5 ISA torque levels" in page
    rows, page = section(4.0, 4.4)
    assert rows["paper"]["captured_pct"] == pytest.approx(110.0) and "<td class=\"num\">110</td>" in page
    assert "paper +4.40 % (110 % captured)" in page and "n/a" not in page
    rows, page = section(4.0, 2.0)
    assert c.captured_notes(rows) == [] and "<td class=\"num\">50</td>" in page and "Note:" not in page


def test_the_reference_is_named_and_a_different_truck_is_warned_of(tmp_path, capsys):
    """A review found `isasim optimal` on a user's hybrid with a lighter body and a shorter axle measuring
    its saving against the stock hmmwv, silently (about 3 points of "saving" were the mass and gearing).
    The heading names the reference; keys no packaged hybrid changes of its own conventional truck are
    warned of; the hybrid hardware's own (its added mass, the lock-up while regenerating) are not."""
    from isasim.optimal.compare import reference_text, reference_warning
    from isasim.vehicle import counterpart_differences, hybridization_keys, source_files
    assert hybridization_keys() == {"[body] added_mass_kg", "[transmission] lockup_while_regenerating"}
    hyb = isasim.load_vehicle("hmmwv-isa")
    assert [k for k, _, _ in counterpart_differences(hyb)] == sorted(hybridization_keys())
    text = source_files(hyb)[-1].read_text().replace("added_mass_kg = 152.0", "added_mass_kg = 200.0\ntest_mass_kg = 4200.0")
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace('name = "hmmwv-isa"', 'name = "mine"') + "\n[driveline]\ndifferential_ratio = 3.08\n")
    found = {k: (a, b) for k, a, b in counterpart_differences(isasim.load_vehicle(mine))}
    assert found["[body] test_mass_kg"] == (4200.0, 4670.0) and found["[driveline] differential_ratio"] == (3.08, 2.56)
    assert found["[body] added_mass_kg"] == (200.0, None)
    diffs = [[k, a, b] for k, (a, b) in found.items()]
    out = {"conventional": {"reference": {"vehicle": "hmmwv", "how": "the conventional vehicle mine extends",
                                          "differences": diffs,
                                          "not_hybridization": [d for d in diffs if d[0] not in hybridization_keys()]}}}
    assert reference_text(out) == "savings against hmmwv (the conventional vehicle mine extends)"
    warning = reference_warning(out)
    assert "[body] test_mass_kg = 4200.0 (there 4670.0)" in warning and "differential_ratio = 3.08" in warning
    assert "added_mass_kg" not in warning
    out["conventional"]["reference"]["not_hybridization"] = []
    assert reference_warning(out) is None
    # a conventional truck given with --conventional is compared alike (a pickup against the HMMWV hybrid: -106 %
    # "saving" with no warning, a re-review found); the hybrid's own base truck given so differs in its hardware only
    assert {k for k, _, _ in counterpart_differences(hyb, isasim.load_vehicle("hmmwv"))} == hybridization_keys()
    other = {k for k, _, _ in counterpart_differences(hyb, isasim.load_vehicle("colorado-duramax"))}
    assert "[body] wheel_radius_m" in other and len(other - hybridization_keys()) > 10


def test_the_dp_mpg_uses_the_hybrids_fuel_density(tmp_path):
    """With a conventional truck of another fuel density (--conventional), the DP's MPG used that truck's
    (10.02 MPG for the DP against 9.25 for ECMS at about the same fuel, a review found): miles per gallon
    of the hybrid's fuel, over the distance of the quasi-static conventional's trace, as before."""
    from isasim.optimal.compare import optimal_comparison
    t = np.arange(0.0, 121.0)
    v = np.clip(np.minimum(t - 10.0, 60.0 - t), 0.0, None) * 0.5
    path = tmp_path / "hill.csv"
    path.write_text("time_s,speed_m_s\n" + "".join(f"{a:g},{b:g}\n" for a, b in zip(t, v)))
    hyb, conv = isasim.load_vehicle("hmmwv-isa"), isasim.load_vehicle("colorado-duramax")
    assert abs(hyb.fuel_density_kg_L / conv.fuel_density_kg_L - 1.0) > 0.01      # the case at stake
    out = optimal_comparison(hyb, isasim.load_cycle(path), conv)
    c = out["conventional"]
    gallons_per_mile_conv = 1.0 / c["mpg_quasi_static"]
    miles = c["fuel_kg_quasi_static"] / conv.fuel_density_kg_L / gallons_per_mile_conv      # in litres x miles/gal
    assert out["dp"]["mpg"] == pytest.approx(miles / (out["dp"]["fuel_kg"] / hyb.fuel_density_kg_L), rel=1e-12)
    assert c["reference"]["vehicle"] == "colorado-duramax" and c["reference"]["how"] == "given with --conventional"
    assert len(c["reference"]["not_hybridization"]) > 10          # another truck: warned of
