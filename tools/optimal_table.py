"""The tables and the figure of docs/OPTIMAL.md: `isasim optimal` on five schedules, and the DP's checks.

Run:  python tools/optimal_table.py [cycle ...] [--figures DIR] [--json]
      (default paper-combined udds hwfet us06 nycc; about 10 s per schedule; --figures DIR writes
      fig_optimal_soc_isa.png|svg of paper-combined into DIR, e.g. docs/figures)

Prints, per schedule, the table of `isasim optimal` (isasim.optimal.compare), then one table of
the DP's checks: the grid convergence (both grids doubled), the replay against the DP, and the
lower bound in the DP's own model (every strategy's forward trajectory through the DP's stage
model, corrected to the DP's final SOC at the DP's price of charge; the margin is how much
dearer than the DP the cheapest of them is).
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

import isasim
from isasim.io import jsonable
from isasim.optimal import dp
from isasim.optimal.compare import HEADER, captured_notes, optimal_comparison, table_rows
from isasim.optimal.replay import trajectory_of
from isasim.plots.optimal import dp_trajectory, fig_optimal
from isasim.plots.sets import save_figure

CYCLES = ("paper-combined", "udds", "hwfet", "us06", "nycc")


def checks(hyb, cycle, out, runs):
    prob = dp.build_problem(hyb, cycle, trace=runs["paper"])
    opt = runs["dp"]
    grid = dp.grid_convergence(prob)
    n = len(prob.time_s)
    margins = {}
    for name in ("paper", "ecms", "aecms", "rule"):
        fuel, soc = dp.evaluate(prob, *trajectory_of(runs[name], 1.0, n))
        margins[name] = 100.0 * ((fuel + opt.soc_value_kg * (opt.soc_final - soc[-1])) / opt.fuel_kg - 1.0)
    rep = runs["replay"]
    t = np.asarray(rep.series["time_s"])
    sec = np.isclose(t, np.round(t)) & (t <= n)
    soc_dev = float(np.max(np.abs(np.asarray(rep.series["soc"])[sec] - opt.soc[np.round(t[sec]).astype(int)])))
    return {"grid_change_pct": grid["change_pct"], "fuel_fine_kg": grid["fuel_fine_kg"],
            "replay_fuel_vs_dp_pct": out["replay"]["fuel_vs_dp_pct"], "replay_soc_max_dev": soc_dev,
            "lower_bound_margin_pct": margins, "soc_value_kg": opt.soc_value_kg}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cycles", nargs="*", default=list(CYCLES))
    ap.add_argument("--figures", metavar="DIR", help="write the paper-combined figure into DIR")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    hyb = isasim.load_vehicle("hmmwv-isa")
    t = np.arange(0.0, 121.0)
    warm = isasim.Cycle("warm-up", t, np.clip(np.minimum(t - 10.0, 60.0 - t), 0.0, None) * 0.5)
    optimal_comparison(hyb, warm)                     # every kernel loaded: the wall times are the runs'
    results = {}
    for cycle in args.cycles:
        out = optimal_comparison(hyb, cycle, keep_runs=True)
        runs = out.pop("_runs")
        out["checks"] = checks(hyb, cycle, out, runs)
        results[cycle] = out
        if args.figures and cycle == "paper-combined":
            save_figure(fig_optimal(dp_trajectory(runs["dp"]), runs["paper"], runs["replay"]), Path(args.figures),
                        "fig_optimal_soc_isa")
        print(f"{cycle}: done", file=sys.stderr)
    if args.json:
        print(json.dumps(jsonable(results), indent=1))
        return
    print("| schedule | " + " | ".join(HEADER) + " |")
    print("|---|" + "---|" * len(HEADER))
    for cycle, out in results.items():
        for row in table_rows(out):
            print(f"| {cycle} | " + " | ".join(row) + " |")
    print()
    notes = [f"* {cycle}: {note}" for cycle, out in results.items() for note in captured_notes(out)]
    if notes:
        print("\n".join(notes) + "\n")
    print("| schedule | grid doubled: fuel change [%] | replay fuel vs DP [%] | replay SOC, max deviation [points] "
          "| lower bound in the DP's model: margin paper / ecms / aecms / rule [%] "
          "| DP price of charge [kg per unit SOC] |")
    print("|---|---|---|---|---|---|")
    for cycle, out in results.items():
        c = out["checks"]
        m = " / ".join(f"{c['lower_bound_margin_pct'][k]:+.2f}" for k in ("paper", "ecms", "aecms", "rule"))
        print(f"| {cycle} | {c['grid_change_pct']:+.3f} | {c['replay_fuel_vs_dp_pct']:+.2f} | "
              f"{100 * c['replay_soc_max_dev']:.2f} | {m} | {c['soc_value_kg']:.3f} |")


if __name__ == "__main__":
    main()
