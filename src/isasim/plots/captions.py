"""The figures' names and captions (the HTML report's), and the constants they quote: no matplotlib,
so that a job's own process can name and caption figures that other processes draw
(:mod:`isasim.plots.drawing`)."""

#: The "inefficient region" of Fig. 1: BSFC above this factor times the map's minimum.
INEFFICIENT_FACTOR = 1.3
#: Padding [s] around the braking stretch of Fig. 12.
REGEN_PAD_S = 5.0

#: Figure file stem -> caption (used by the HTML report).
CAPTIONS = {
    "fig01_bsfc_map": "Paper Fig. 1: brake specific fuel consumption of the engine model (the ADVISOR "
                      "FC_CI119 map scaled at equal load fraction to the paper's full-load curve, its own "
                      "Willans line at light load; docs/MODEL.md), with the governed full-load "
                      f"curve; hatched: the inefficient region, BSFC above {INEFFICIENT_FACTOR:g} x the map minimum.",
    "fig03_04_power_limits": "Paper Figs. 3 and 4: charge and discharge power limits of one 12 Ah VRLA module "
                             "at rest vs SOC (ADVISOR ESS_PB12 data, voltage-limit rule); shaded: the power "
                             "management's SOC window.",
    "fig09_speed": "Paper Fig. 9: the schedule and the simulated vehicle speed of each powertrain.",
    "fig10_power": "Paper Fig. 10: the driver's power request, the engine power and the ISA power at the "
                   "crankshaft (ISA positive as a motor, negative as a generator).",
    "fig11_engine_isa": "Paper Fig. 11: (a) engine speed (the hybrid's engine stops at rest), (b) engine "
                        "torque of both powertrains, (c) ISA torque, (d) battery SOC.",
    "fig12_regen_zoom": "Paper Fig. 12: one braking event: the braking stretch with the most regenerative "
                        f"ISA energy (brake pressed, ISA generating), padded by {REGEN_PAD_S:g} s.",
    "fig13_operating_points_conventional": "Paper Fig. 13: engine operating points of the conventional "
                                           "truck: time spent per 50 rpm x 20 N·m cell over the BSFC contours.",
    "fig14_operating_points_isa": "Paper Fig. 14: engine operating points of the ISA hybrid (engine-off "
                                  "time at 0 rpm), same cells and contours as Fig. 13.",
    # (the fixed part only: the report's caption says how the hybrid's charge was balanced,
    # from its run, fig15_caption)
    "fig15_fuel_soc": "Paper Fig. 15: cumulative fuel (trapezoid of the 10 Hz samples of the fuel rate; the "
                      "legend also gives each run's total from the loop's exact integral, and a hybrid's fuel "
                      "corrected for its battery energy change where it was) and the hybrid's SOC.",
    "energy_flow": "Where the fuel energy goes: the terms of each run's energy audit, positive ones stacked "
                   "right of zero, negative ones (energy given back: the vehicle's potential energy on a descent, "
                   "its motion or the battery's store) left of it; their signed sum is the fuel energy, marked by "
                   "the black tick, to the audit residual.  Not a figure of the paper.",
    "table3_ablation": "Table 3 as bars: the share of the fuel saving attributed to each function of the "
                       "power management, isasim beside the paper, and the absolute contributions.",
}

#: Every figure of the reproduce job, in report order.
REPRODUCE_STEMS = tuple(CAPTIONS)
#: The figure of ``isasim reproduce --optimal`` (drawn in the report's section "How far from the optimum").
OPTIMAL_CAPTIONS = {
    "fig_optimal_soc_isa": "The dynamic-programming optimum (quasi-static model along the hybrid's forward "
                           "trace, charge-sustaining) against the paper's strategy (the Table 2 hybrid's forward "
                           "run, its SOC as run; the table's fuel is its fuel corrected to zero battery energy "
                           "change where the run did not end at its initial SOC): SOC (top) and ISA crank torque "
                           "(bottom; the strategy's as its mean over each 1 s step of the DP).",
}
OPTIMAL_STEMS = tuple(OPTIMAL_CAPTIONS)


#: A hybrid run whose SOC changed by at most this much [-] ends, to the figure's eye, where it started
#: (the initial-SOC search's tolerance, isasim.simulation.charge_balance.search_balanced).
BALANCED_SOC = 0.005


def fig15_caption(isa=None) -> str:
    """The caption of Fig. 15 for the hybrid run ``isa`` (a :class:`~isasim.Result`, or None): the
    fixed part (:data:`CAPTIONS`) and what the run's own data say of its charge balance: its initial
    and final SOC, how the balance was recorded (``meta["charge_balance_method"]``: an initial SOC
    ``"search"``, ECMS's ``"s-search"``, a ``"j1711"`` correction, or none) and the fuel correction
    [kg] (``fuel_correction_kg``) that makes the fuel Table 2 quotes differ from the run's own."""
    text = CAPTIONS["fig15_fuel_soc"]
    if isa is None or "soc" not in isa.initial_state:
        return text
    s0, s1 = float(isa.initial_state["soc"]), float(isa.final_state["soc"])
    loop, correction = float(isa.totals["fuel_kg"]), float(isa.fuel_correction_kg)
    method = isa.meta.get("charge_balance_method")
    soc = f"its SOC goes from {s0:.3f} to {s1:.3f} ({100 * (s1 - s0):+.1f} points)"
    if method == "search" and abs(s1 - s0) <= BALANCED_SOC:
        how = (f"The hybrid run is charge-balanced by its initial SOC, searched so that the run ends where it "
               f"started (to {100 * BALANCED_SOC:.1f} points): {soc}")
    elif method == "s-search" and abs(s1 - s0) <= BALANCED_SOC:
        how = f"The hybrid run is charge-balanced by its ECMS equivalence factor, searched: {soc}"
    elif abs(s1 - s0) <= BALANCED_SOC:
        how = f"The hybrid run ends about where it started: {soc}"
    else:
        how = f"The hybrid run does not end at the SOC it started at: {soc}"
    if correction:
        how += (f"; its fuel is corrected by {correction:+.3f} kg to zero battery energy change (SAE J1711-style), "
                f"from the {loop:.3f} kg the run burned to {loop + correction:.3f} kg, the figure Table 2 quotes.")
    elif abs(s1 - s0) > BALANCED_SOC:
        how += "; its fuel is not corrected for that battery energy change."
    else:
        how += "; its fuel is not corrected."
    return f"{text}  {how}"


def captions_for(results) -> dict:
    """Figure stem -> caption of a reproduce job's runs (run key -> Result): :data:`CAPTIONS` with
    Fig. 15's built from the hybrid run (:func:`fig15_caption`)."""
    return {**CAPTIONS, "fig15_fuel_soc": fig15_caption((results or {}).get("isa"))}


def figure_files(stems) -> list[str]:
    """File names (PNG and SVG) of the figure stems."""
    return [f"{stem}{ext}" for stem in stems for ext in (".png", ".svg")]
