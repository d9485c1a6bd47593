"""How good is each strategy: DP, its replay and every strategy charge-balanced on one vehicle and cycle.

``optimal_comparison(hybrid, cycle, conventional)`` returns the dict that ``isasim optimal --json``
prints (docs/OPTIMAL.md)::

    {"dp": {"fuel_kg", "soc_initial", "soc_final", "wall_time_s", "grid": {...}, ...},
     "replay": {"fuel_kg", "soc_final", ...},
     "strategies": {"paper": {"fuel_kg", "captured_pct", "soc_final", ...}, "ecms": ..., "aecms": ..., "rule": ...},
     "conventional": {"fuel_kg", ...}}

(each entry also carries ``mpg``, ``saving_pct`` and ``wall_time_s``).

Protocol.  DP runs on the quasi-static model (isasim.optimal.dp) along the speed the forward hybrid
drove with the paper's strategy (its gears and lock-up replayed), and its saving is against the
quasi-static conventional truck along the forward conventional truck's trace (the two models
agree there to 0.1 %, docs/QUASI_STATIC.md); ``dp.on_schedule`` is the DP on the schedule itself
(against the quasi-static conventional on the schedule).  Replay and the strategies run on the
forward model, their saving against the forward conventional truck.  The strategies are
charge-balanced as tools/compare_strategies.py does it (Table 3's protocol, docs/STRATEGIES.md):
every run from the vehicle's initial SOC, corrected to zero net battery energy change at the
truck's own J1711 rate on that cycle (:func:`isasim.simulation.ablation.correction_rate`); ECMS's
``s`` is first searched so that its run ends where it started (:func:`find_sustaining_s`), A-ECMS
starts from that ``s``.  The DP's fuel is corrected the same way (its final SOC is at least the initial;
where free regeneration at the end leaves it above, the surplus is credited at the same rate;
``fuel_kg_uncorrected`` is the DP's own).  The replay is reported as run (its SOC ends within a
point of the start, uncorrected; ``fuel_vs_dp_pct`` compares the two uncorrected fuels).
``captured_pct`` = 100 x (strategy's saving) / (DP's saving), None (JSON null, "n/a" in the tables) when
the DP's own saving is below :data:`MIN_DP_SAVING_PCT` (1 % of the conventional truck's fuel: not positive,
or of the size of the models' own differences, so the ratio means nothing); ``dp.captured_notes`` (the lines
``isasim optimal`` prints under its table, :func:`captured_notes`) says why, and names the runs that save
more than the DP (they beat the "optimum", which is optimal only on its grid and in its quasi-static model),
the strategies that burn less fuel than the DP but save less (the two savings' conventional trucks differ),
and how much of each strategy's fuel is correction.  ``conventional.reference`` names the conventional
vehicle and how it was chosen (the one the hybrid extends, or ``--conventional``), with the keys in which
the hybrid differs from it besides ``[isa]`` and ``[battery]`` (``differences``) and those of them that
no packaged hybrid changes of its own conventional truck (``not_hybridization``: a different truck, which
``isasim optimal`` warns of, since the savings then include the change).  The DP's MPG uses the hybrid's
fuel density.
``wall_time_s``: the DP's
compiled solve (``load_time_s`` apart: loading or compiling its kernels); for a strategy its
run's compiled loop (``meta["wall_time_s"]``); for ECMS the whole ``s`` search, loading its
kernel included on a process's first search.
"""
from __future__ import annotations

import time

from ..components.battery import stored_energy_J
from ..cycles import Cycle, load_cycle
from ..errors import InputError
from ..simulation.ablation import correction_rate
from ..simulation.charge_balance import correct_at_rate, find_sustaining_s
from ..simulation.quasi_static import forward_trace
from ..simulation.simulate import simulate
from ..strategies import AdaptiveEcmsStrategy, PaperStrategy, RuleStrategy
from ..vehicle import Vehicle, conventional_counterpart, counterpart_differences, hybridization_keys, load_vehicle
from . import dp as dp_m
from .replay import replay

STRATEGIES = ("paper", "ecms", "aecms", "rule")
OPTIMAL_NAME = "optimal.json"             # written by ``isasim optimal --out``
OPTIMAL_FIGURE = "fig_optimal_soc_isa"


def _timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def charge_balanced_strategies(hyb, cycle, soc0=None) -> dict:
    """Every strategy's run, corrected to zero battery energy change (module docstring):
    ``{"strategies": {name: {"result", "raw", "s", "wall_time_s"}}, "rate_kg_J", "s_residual_soc", "s_runs"}``
    (``result`` corrected, ``raw`` as run; tools/compare_strategies.py prints them)."""
    soc0 = hyb.initial_soc if soc0 is None else soc0
    rate = correction_rate(hyb, cycle, soc0)["rate_kg_J"]
    found, t_ecms = _timed(lambda: find_sustaining_s(hyb, cycle, initial_soc=soc0))
    runs = {"ecms": (found.result, found.s, t_ecms)}
    for name, strategy in (("paper", PaperStrategy()), ("aecms", AdaptiveEcmsStrategy(s=found.s)),
                           ("rule", RuleStrategy())):
        res = simulate(hyb, cycle, strategy, initial_soc=soc0)
        runs[name] = (res, found.s if name == "aecms" else None, res.meta["wall_time_s"])
    out = {}
    for name in STRATEGIES:
        res, s, wall = runs[name]
        fixed = correct_at_rate(res, rate, f"from {soc0:g}, J1711 rate of {res.cycle_name}")
        out[name] = {"result": fixed, "raw": res, "s": s, "wall_time_s": wall}
    return {"strategies": out, "rate_kg_J": rate, "s_residual_soc": found.residual_soc, "s_runs": found.runs}


def _saving(conv_kg, fuel_kg):
    return 100.0 * (conv_kg - fuel_kg) / conv_kg


#: The DP's saving [% of the conventional truck's fuel] below which no share of it is given: the
#: forward and the quasi-static conventional trucks differ by up to 0.1 % (docs/QUASI_STATIC.md) and
#: the DP's grid error is up to 0.3 % (docs/OPTIMAL.md), so below 1 % those alone move a share by
#: tens of points, and a DP saving that is not positive makes the ratio's sign meaningless.
MIN_DP_SAVING_PCT = 1.0


def grid_text(grid: dict) -> str:
    """The DP's grid in words: ``201 SOC points x 5 polarization-voltage points x 41 ISA torque levels``
    (the voltage points where the DP's pack has them)."""
    vp = f" x {grid['vp_points']} polarization-voltage points" if grid.get("vp_points") else ""
    return f"{grid['soc_points']} SOC points{vp} x {grid['levels']} ISA torque levels"


def captured(saving_pct: float, dp_saving_pct: float):
    """The share [%] of the DP's saving a run's saving is, or None where the DP's saving is below
    :data:`MIN_DP_SAVING_PCT` (module docstring)."""
    return 100.0 * saving_pct / dp_saving_pct if dp_saving_pct >= MIN_DP_SAVING_PCT else None


def _notes(dp_saving: float, conv_fwd_kg: float, conv_qs_kg: float, grid: dict, runs: dict) -> list[str]:
    """The notes on the "captured" column: why it is n/a, and the runs (label -> entry) that save more
    than the DP and why they can."""
    notes = []
    if dp_saving < MIN_DP_SAVING_PCT:
        why = ("not positive: there is no saving to capture" if dp_saving <= 0.0
               else f"below {MIN_DP_SAVING_PCT:g} %: too small to divide by")
        notes.append(f"DP saving captured: n/a: the DP's own saving is {dp_saving:+.2f} % ({why}; the forward and "
                     f"quasi-static conventional trucks alone differ by "
                     f"{100.0 * abs(conv_fwd_kg - conv_qs_kg) / conv_fwd_kg:.2f} % here)")
    better = [(label, e) for label, e in runs.items() if e["saving_pct"] > dp_saving]
    if better:
        which = ", ".join(f"{label} {e['saving_pct']:+.2f} %"
                          + ("" if e["captured_pct"] is None else f" ({e['captured_pct']:.0f} % captured)")
                          for label, e in better)
        notes.append(f"saving more than the DP's {dp_saving:+.2f} %: {which}; the DP is optimal only on its grid "
                     f"({grid_text(grid)}, {grid['dt_s']:g} s steps) and in its quasi-static model, its saving against the quasi-static conventional "
                     "truck, the forward runs' against the forward one")
    return notes


def _signed_kg(x: float) -> str:
    """``+0.0041 kg``; a correction that rounds to zero is ``+0.0000 kg``, never ``-0.0000 kg``."""
    return f"{round(x, 4) + 0.0:+.4f} kg"


def _baseline_notes(out: dict, conv_fwd_kg: float, conv_qs_kg: float) -> list[str]:
    """The notes on the fuel column: the runs that burn less than the DP but save less (their savings and
    the DP's are against two conventional trucks), and how much of each strategy's fuel is correction."""
    dp_kg = out["dp"]["fuel_kg"]
    notes = []
    below = [(name, e) for name, e in out["strategies"].items()
             if e["fuel_kg"] < dp_kg and e["saving_pct"] <= out["dp"]["saving_pct"]]
    if below:
        which = ", ".join(f"{n} {e['fuel_kg']:.4f} kg" for n, e in below)
        notes.append(f"{which} below the DP's {dp_kg:.4f} kg "
                     f"but a smaller saving: the strategies' savings are against the forward conventional truck "
                     f"({conv_fwd_kg:.4f} kg), the DP's against the quasi-static one along the forward trace "
                     f"({conv_qs_kg:.4f} kg)")
    notes.append(f"fuel charge-balanced at the truck's own J1711 rate {out['conventional']['rate_kg_per_MJ']:.4f} "
                 f"kg/MJ, from the initial SOC: correction "
                 + ", ".join(f"{n} {_signed_kg(e['correction_kg'])} (final SOC {e['soc_final']:.3f})"
                             for n, e in out["strategies"].items())
                 + f"; DP {_signed_kg(out['dp']['fuel_kg'] - out['dp']['fuel_kg_uncorrected'])}; the replay is as run")
    return notes


def _shares(rows: dict, dp_saving: float, conv_fwd_kg: float, conv_qs_kg: float, grid: dict, runs: dict) -> None:
    """Set ``captured_pct`` of the DP's entry and of each run (label -> entry), and the DP entry's
    ``captured_notes`` (:func:`captured_notes`), in place."""
    rows["dp"]["captured_pct"] = captured(dp_saving, dp_saving)
    for entry in runs.values():
        entry["captured_pct"] = captured(entry["saving_pct"], dp_saving)
    rows["dp"]["captured_notes"] = _notes(dp_saving, conv_fwd_kg, conv_qs_kg, grid, runs)


def reference_text(out: dict) -> str:
    """What the savings are measured against, in words: ``savings against hmmwv (the conventional vehicle
    hmmwv-isa extends)``."""
    ref = out["conventional"]["reference"]
    return f"savings against {ref['vehicle']} ({ref['how']})"


#: The differences :func:`reference_warning` names (the JSON has them all).
MAX_SHOWN = 4


def reference_warning(out: dict) -> str | None:
    """A warning where the hybrid differs from its conventional counterpart in keys that no packaged hybrid
    changes of its own counterpart (:func:`isasim.vehicle.counterpart_differences`,
    :func:`isasim.vehicle.hybridization_keys`: a different truck, not its hybrid hardware), else None."""
    ref = out["conventional"]["reference"]
    if not ref["not_hybridization"]:
        return None
    shown, rest = ref["not_hybridization"][:MAX_SHOWN], len(ref["not_hybridization"]) - MAX_SHOWN
    keys = ", ".join(f"{key} = {a!r} (there {'unset' if b is None else repr(b)})" for key, a, b in shown)
    keys += f" and {rest} more (conventional.reference in --json)" if rest > 0 else ""
    return (f"the hybrid differs from {ref['vehicle']}, the conventional truck its savings are measured against, "
            f"in more than its hybrid hardware: {keys}; the savings include the effect of these changes (measure "
            "against a conventional file with the same changes: --conventional FILE)")


def captured_notes(out: dict) -> list[str]:
    """The notes on the "DP saving captured" column of a comparison or a reproduce section (one line each):
    why it is n/a, and which runs save more than the DP and why they can."""
    return list(out["dp"].get("captured_notes") or [])


def optimal_comparison(hybrid, cycle, conventional=None, soc_points: int = dp_m.DEFAULT_SOC_POINTS,
                       levels: int = dp_m.DEFAULT_LEVELS, keep_runs: bool = False, battery: str = "rc",
                       vp_points: int = dp_m.DEFAULT_VP_POINTS) -> dict:
    """DP, replay and the charge-balanced strategies on ``hybrid`` over ``cycle`` (module docstring).
    ``keep_runs``: also return the runs under ``"_runs"`` (DpResult, replay and strategy Results);
    ``battery``, ``vp_points``: the DP's pack (:func:`isasim.optimal.dp.solve_problem`)."""
    dp_m.check_grid(soc_points, levels, battery, vp_points)
    hyb = hybrid if isinstance(hybrid, Vehicle) else load_vehicle(hybrid)
    if not hyb.is_hybrid:
        raise InputError(f"--vehicle {hyb.name}: expected a hybrid (with ISA and battery)")
    if conventional is None:
        conv = conventional_counterpart(hyb)
        if conv is None:
            raise InputError(f"--vehicle {hyb.name}: it extends no conventional vehicle; name the one to "
                             "measure the savings against with --conventional")
        how = f"the conventional vehicle {hyb.name} extends"
    else:
        conv = load_vehicle(conventional)
        how = "given with --conventional"
    differences = [[key, a, b] for key, a, b in counterpart_differences(hyb, conv)]
    reference = {"vehicle": conv.name, "how": how, "differences": differences,
                 "not_hybridization": [d for d in differences if d[0] not in hybridization_keys()]}
    cyc = cycle if isinstance(cycle, Cycle) else load_cycle(cycle)
    if conv.is_hybrid:
        raise InputError(f"--conventional {conv.name}: expected a vehicle without ISA")
    conv_run = simulate(conv, cyc)
    conv_fwd = conv_run.summary()
    conv_qs = simulate(conv, forward_trace(conv_run), model="quasi-static", replay=conv_run).summary()
    conv_sched = simulate(conv, cyc, model="quasi-static").summary()
    balanced = charge_balanced_strategies(hyb, cyc)
    prob = dp_m.build_problem(hyb, cyc, trace=balanced["strategies"]["paper"]["raw"])
    opt = dp_m.solve_problem(prob, soc_points, levels, battery, vp_points)
    on_schedule = dp_m.solve(hyb, cyc, soc_points=soc_points, levels=levels, battery=battery, vp_points=vp_points)
    rep = replay(hyb, cyc, opt)
    rep_s = rep.summary()
    rate = balanced["rate_kg_J"]
    dp_fuel = opt.fuel_kg - rate * stored_energy_J(hyb.battery, opt.soc_initial, opt.soc_final)
    dp_saving = _saving(conv_qs["fuel_kg"], dp_fuel)
    sched_fuel = on_schedule.fuel_kg - rate * stored_energy_J(hyb.battery, on_schedule.soc_initial,
                                                              on_schedule.soc_final)
    out = {"dp": {"fuel_kg": dp_fuel, "fuel_kg_uncorrected": opt.fuel_kg, "soc_initial": opt.soc_initial,
                  "soc_final": opt.soc_final,
                  "wall_time_s": opt.wall_time_s, "load_time_s": opt.load_time_s, "grid": opt.grid,
                  # the quasi-static conventional's trace and distance, the hybrid's fuel density
                  "mpg": conv_qs["mpg"] * conv_qs["fuel_kg"] / dp_fuel * hyb.fuel_density_kg_L / conv.fuel_density_kg_L,
                  "saving_pct": dp_saving,
                  "engine_starts": opt.engine_starts, "soc_value_kg": opt.soc_value_kg,
                  "restart_fuel_kg": prob.restart_fuel_kg, "restart_dsoc": prob.restart_dsoc,
                  "on_schedule": {"fuel_kg_uncorrected": on_schedule.fuel_kg, "soc_final": on_schedule.soc_final,
                                  "saving_pct": _saving(conv_sched["fuel_kg"], sched_fuel),
                                  "conventional_fuel_kg": conv_sched["fuel_kg"]}},
           "replay": {"fuel_kg": rep_s["fuel_kg"], "soc_final": rep.final_state["soc"], "mpg": rep_s["mpg"],
                      "saving_pct": _saving(conv_fwd["fuel_kg"], rep_s["fuel_kg"]),
                      "wall_time_s": rep.meta["wall_time_s"],
                      "fuel_vs_dp_pct": 100.0 * (rep_s["fuel_kg"] / opt.fuel_kg - 1.0)},      # both uncorrected
           "strategies": {},
           "conventional": {"fuel_kg": conv_fwd["fuel_kg"], "mpg": conv_fwd["mpg"],
                            "fuel_kg_quasi_static": conv_qs["fuel_kg"], "mpg_quasi_static": conv_qs["mpg"],
                            "reference": reference}}
    for name, run in balanced["strategies"].items():
        summ = run["result"].summary()
        saving = _saving(conv_fwd["fuel_kg"], summ["fuel_kg"])
        out["strategies"][name] = {"fuel_kg": summ["fuel_kg"], "soc_final": run["raw"].final_state["soc"], "mpg": summ["mpg"],
                                   "saving_pct": saving, "wall_time_s": run["wall_time_s"],
                                   "correction_kg": run["result"].fuel_correction_kg, "s": run["s"]}
    out["conventional"]["rate_kg_per_MJ"] = rate * 1e6
    _shares(out, dp_saving, conv_fwd["fuel_kg"], conv_qs["fuel_kg"], opt.grid,
            {"DP replayed": out["replay"], **out["strategies"]})
    out["dp"]["captured_notes"] += _baseline_notes(out, conv_fwd["fuel_kg"], conv_qs["fuel_kg"])
    if keep_runs:
        out["_runs"] = {"dp": opt, "replay": rep, **{k: v["raw"] for k, v in balanced["strategies"].items()}}
    return out


def table_rows(out) -> list[list[str]]:
    """The table's rows: name, fuel [kg], MPG, saving [%], captured [%], final SOC, wall [s]."""
    def row(name, e, soc=True):
        return [name, f"{e['fuel_kg']:.4f}", f"{e['mpg']:.2f}",
                "-" if "saving_pct" not in e else f"{e['saving_pct']:+.2f}",
                "-" if "captured_pct" not in e else "n/a" if e["captured_pct"] is None else f"{e['captured_pct']:.0f}",
                f"{e['soc_final']:.3f}" if soc else "-",
                f"{e['wall_time_s']:.3f}" if "wall_time_s" in e else "-"]
    c = out["conventional"]
    rows = [row("conventional (forward)", c, soc=False),
            row("conventional (quasi-static, forward trace)",
                {"fuel_kg": c["fuel_kg_quasi_static"], "mpg": c["mpg_quasi_static"]}, soc=False),
            row("DP (quasi-static, forward trace)", out["dp"]), row("DP replayed (forward)", out["replay"])]
    rows += [row(name, e) for name, e in out["strategies"].items()]
    return rows


HEADER = ["run", "fuel [kg]", "MPG", "saving [%]", "DP saving captured [%]", "final SOC", "wall time [s]"]


def markdown_table(out) -> str:
    """The table as Markdown (docs/OPTIMAL.md), with the notes on its "captured" column below it."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    notes = captured_notes(out)
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in table_rows(out)]
                     + ([""] + [f"* {n}" for n in notes] if notes else []))


def reproduce_section(results: dict, cycle) -> dict:
    """The optimum beside the reproduced hybrid (``isasim reproduce --optimal``; the report's section
    "How far from the optimum"): DP along the ``isa`` run's trace from its initial SOC, corrected at its
    Table 3 rate; the replay; the paper's strategy (the ``isa`` run, Table 2's); savings against the
    conventional run (the DP's against the quasi-static conventional truck on that run's trace).
    Costs one quasi-static run, the DP and one forward run: 3.0-5.2 s measured warm on a shared two-core
    machine (most of it the two-state DP's solve, 1.5-1.7 s on a quiet one), 27-31 s on an empty numba
    cache, which compiles them (docs/OPTIMAL.md, "In the report": why it is opt-in).  Returns plain
    values (summary.json's ``optimal``)."""
    isa, conv = results["isa"], results["conventional"]
    veh = isa.vehicle
    soc0 = isa.initial_state["soc"]
    opt = dp_m.solve(veh, cycle, initial_soc=soc0, trace=isa)
    rate = isa.meta["table3_rate"]["rate_kg_J"]
    dp_fuel = opt.fuel_kg - rate * stored_energy_J(veh.battery, opt.soc_initial, opt.soc_final)
    conv_qs = simulate(conv.vehicle, forward_trace(conv), model="quasi-static", replay=conv).fuel_kg
    dp_saving = _saving(conv_qs, dp_fuel)
    rep = replay(veh, cycle, opt)
    rows = {"dp": {"fuel_kg": dp_fuel, "fuel_kg_uncorrected": opt.fuel_kg, "soc_initial": opt.soc_initial,
                   "soc_final": opt.soc_final, "saving_pct": dp_saving,
                   "wall_time_s": opt.wall_time_s, "grid": opt.grid},
            "replay": {"fuel_kg": rep.fuel_kg, "soc_initial": soc0, "soc_final": rep.final_state["soc"],
                       "saving_pct": _saving(conv.fuel_kg, rep.fuel_kg), "wall_time_s": rep.meta["wall_time_s"]},
            "paper": {"fuel_kg": isa.fuel_kg, "soc_initial": soc0, "soc_final": isa.final_state["soc"],
                      "saving_pct": _saving(conv.fuel_kg, isa.fuel_kg)},
            "conventional": {"fuel_kg": conv.fuel_kg, "fuel_kg_quasi_static": conv_qs}}
    _shares(rows, dp_saving, conv.fuel_kg, conv_qs, opt.grid,
            {"DP replayed": rows["replay"], "the paper's strategy": rows["paper"]})
    rows["trajectory"] = dp_m.dp_trajectory(opt)
    return rows
