"""Dynamic programming against the paper's strategy: SOC and ISA torque over the schedule.

``fig_optimal(trajectory, paper, replayed=None)``: top, the SOC of the DP's optimum (its grid
model, one value per step), of the paper's strategy (a forward run) and, if given, of the DP
replayed in the forward model; bottom, the ISA crank torque [N*m] of the DP (per step) and of
the paper's strategy (its mean over each DP step, so the two are read on the same time base).
``trajectory``: ``{"dt_s", "soc" (N+1 values), "isa_torque_Nm" (N)}`` (:func:`dp_trajectory`;
``summary.json`` of ``isasim reproduce --optimal`` keeps it, so ``isasim plot`` redraws it).
"""
from __future__ import annotations

import numpy as np

from ..optimal.dp import dp_trajectory   # (defined without matplotlib; re-exported here)
from ..optimal.replay import trajectory_of
from ._common import COLOURS, keep, new_figure, series


def fig_optimal(trajectory, paper, replayed=None):
    fig = new_figure(10.0, 6.0)
    ax_soc, ax_t = fig.subplots(2, 1, sharex=True)
    step = float(trajectory["dt_s"])
    isa_dp = np.asarray(trajectory["isa_torque_Nm"], dtype=float)
    n = len(isa_dp)
    t_dp = keep(fig, "dp_time_s", np.arange(n + 1) * step)
    ax_soc.plot(t_dp, 100.0 * keep(fig, "dp_soc", trajectory["soc"]), color="k", lw=1.2, label="dynamic programming")
    paper_soc = keep(fig, "paper_soc", series(paper, "soc"))
    ax_soc.plot(keep(fig, "paper_time_s", series(paper, "time_s")), 100.0 * paper_soc, color=COLOURS["isa"], lw=1.0,
                label=f"paper's strategy (forward, from {100.0 * paper_soc[0]:.0f} %, as run)")
    if replayed is not None:
        ax_soc.plot(keep(fig, "replay_time_s", series(replayed, "time_s")),
                    100.0 * keep(fig, "replay_soc", series(replayed, "soc")), color="tab:purple", lw=0.8, ls="--",
                    label="DP replayed (forward)")
    ax_soc.set_ylabel("SOC [%]")
    ax_soc.legend(loc="best", fontsize=8)
    ax_soc.set_title(f"{paper.vehicle_name} on {paper.cycle_name}: the optimum against the paper's strategy")
    t_mid = t_dp[:-1]
    ax_t.step(t_mid, keep(fig, "dp_isa_torque_Nm", isa_dp), where="post", color="k", lw=0.8,
              label="dynamic programming")
    ax_t.step(t_mid, keep(fig, "paper_isa_torque_Nm", trajectory_of(paper, step, n)[0]), where="post",
              color=COLOURS["isa"], lw=0.8, alpha=0.8, label=f"paper's strategy (mean over {step:g} s)")
    ax_t.axhline(0.0, color="0.6", lw=0.5)
    ax_t.set_ylabel("ISA crank torque [N·m]\n(+ motor, − generator)")
    ax_t.set_xlabel("time [s]")
    ax_t.legend(loc="best", fontsize=8)
    return fig


__all__ = ["fig_optimal", "dp_trajectory"]
