"""Charge-sustaining comparison: make a hybrid run end at the SOC it started with.

A hybrid's fuel can only be compared with the conventional truck's when its battery
ends where it started (the paper: 50 % initial and final SOC).  Two methods:

1. **Initial-SOC search** (used first), at an interior SOC only.  ``f(s0) =
   SOC_final(s0) - s0`` is bisected on ``s0`` between ``soc_min + edge_margin`` and
   ``soc_max - edge_margin`` (default 2 points inside each edge of the strategy's
   window), for a run with ``|SOC_final - SOC_initial| <= tol`` (default 0.5 % SOC).  A
   balance found at a window edge would compare the hybrid where the window itself
   forbids a function (no regeneration at the ceiling, no shut-off near the floor), so the
   search never goes there.
2. **SAE J1711-style correction from the vehicle's initial SOC** (when ``f`` does not
   change sign inside that range, i.e. the strategy cannot sustain charge at an interior
   SOC, or the search does not converge; and for an ECMS of fixed ``s``, which ends with
   about the same ``dE`` from any initial SOC, without the search): the run from the
   vehicle file's initial SOC (50 %) is corrected to zero net battery energy change ``dE``
   (stored chemical energy), ``correction = -rate dE``, at ``rate_kg_J`` if given, else at
   the truck's own J1711 rate on the cycle: the slope of fuel against ``dE`` over its base
   hybrid's runs at several alternator loads (:func:`isasim.simulation.ablation.correction_rate`,
   three runs), the rate ``isasim reproduce`` (Table 3's protocol) and ``isasim optimal``
   correct at, so the three commands give one number for one run.  Where no rate can be
   fitted, and in a sweep's two-run correction (:func:`simulate_j1711`, a fixed cost of two
   runs), two runs at different initial SOCs give fuel against ``dE`` and the straight line
   through them is read at ``dE = 0``; when ``dE`` does not depend on the initial SOC (no
   line to draw), or the line does not rise (more stored energy for no more fuel), ``dE`` is
   converted to fuel at the run's own average engine brake efficiency and ISA efficiency.
   The charge-balance text says why the search was not used.  The correction (corrected
   fuel minus the run's own) is kept in ``Result.fuel_correction_kg``, apart from the
   loop's totals: the summary's fuel, MPG and fuel energy include it
   (``fuel_kg_uncorrected`` is the run's own), the energy audit does not (it books what
   the loop burnt, so it still closes).  When the engine did no work (it never ran),
   there is no efficiency to convert ``dE`` at: an :class:`~isasim.errors.InputError`
   says the vehicle does not sustain its charge.

The summary's ``charge_balance`` says which was done and how large the residual or the
correction is; ``meta["charge_balance_method"]`` is ``"search"`` or ``"j1711"`` (then
``meta["charge_balance_fit"]`` is ``"line"``, ``"rate"`` or ``"efficiency"``, the ways of method 2).
:func:`correct_at_rate` corrects any hybrid run at a given rate (Table 3's protocol,
isasim.simulation.ablation).  :func:`find_sustaining_s` is ECMS's own method: the
equivalence factor searched so that the run from the vehicle's initial SOC ends there.
"""
from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

from ..errors import InputError
from .simulate import simulate


EDGE_MARGIN = 0.02     # the balanced initial SOC is at least this far inside both window edges


def simulate_charge_balanced(vehicle, cycle, strategy=None, tol_soc: float = 0.005, max_iter: int = 30,
                             edge_margin: float = EDGE_MARGIN, rate_kg_J: float | None = None, **kwargs):
    """Run ``simulate`` with the initial SOC searched (inside the window, ``edge_margin`` from its
    edges) so that the final SOC equals it; else the J1711-style correction from the vehicle's
    initial SOC (at ``rate_kg_J`` [kg/J] if given), with the reason.

    Returns the balanced :class:`Result`; its ``meta["charge_balance"]`` (and summary
    key ``charge_balance``) describes the method, and ``meta["charge_balance_runs"]``
    the number of simulations used.
    """
    from ..vehicle import load_vehicle, Vehicle
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    if not veh.is_hybrid:
        raise InputError(f"{veh.name} has no battery: there is no charge to balance")
    if _fixed_ecms(strategy):
        res, runs = None, 0
        reason = ("because an ECMS of fixed s ends with about the same battery energy change from any initial "
                  "SOC (an initial-SOC search finds at most the edge of its range)")
    else:
        res, reason, runs = search_balanced(veh, cycle, strategy, tol_soc, max_iter, edge_margin, **kwargs)
    if res is not None:
        return res
    how = "the rate given"
    if rate_kg_J is None and (fitted := _rate_or_none(veh, cycle, kwargs)) is not None:
        rate_kg_J, runs = fitted["rate_kg_J"], runs + len(fitted["factors"])
        how = (f"the truck's own rate (its base hybrid at {', '.join(f'{x:g}' for x in fitted['factors'])} x the "
               "electrical load, as isasim reproduce and isasim optimal correct)")
    if rate_kg_J is not None:
        base = simulate(veh, cycle, strategy, initial_soc=veh.initial_soc, **kwargs)
        res = correct_at_rate(base, rate_kg_J, f"SAE J1711-style correction from the initial SOC "
                                               f"{veh.initial_soc:g} at {how}, {reason}")
        return replace(res, meta={**res.meta, "charge_balance_runs": runs + 1, "charge_balance_fit": "rate"})
    return _j1711_correction(veh, cycle, strategy, runs, reason, **kwargs)


def _fixed_ecms(strategy) -> bool:
    """Whether ``strategy`` is an ECMS of fixed equivalence factor (not the adaptive one)."""
    from ..strategies.ecms import EcmsStrategy
    return type(strategy) is EcmsStrategy


def simulate_j1711(vehicle, cycle, strategy=None, **kwargs):
    """Method 2 alone, in two runs (no initial-SOC search): the run from the vehicle's initial SOC
    corrected to zero net battery energy change by the straight line of fuel against ``dE``
    through it and a run from midway between that SOC and the window's top (or, without a rising
    line, at the run's own efficiencies).  The fixed cost a design sweep needs (isasim.sweep,
    docs/SWEEPS.md); ``meta["charge_balance_runs"]`` is 2."""
    from ..vehicle import load_vehicle, Vehicle
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    if not veh.is_hybrid:
        raise InputError(f"{veh.name} has no battery: there is no charge to balance")
    return _j1711_correction(veh, cycle, strategy, 0, "two runs without an initial-SOC search", **kwargs)


def search_window(veh, strategy, edge_margin=EDGE_MARGIN) -> tuple[float, float]:
    """The initial SOCs the search may use: the strategy's window (the battery's if it has none),
    ``edge_margin`` inside each edge."""
    lo, hi = strategy.window(veh) if hasattr(strategy, "window") else (veh.battery.soc_min, veh.battery.soc_max)
    if not 0.0 <= edge_margin < 0.5 * (hi - lo):
        raise InputError(f"charge balance: edge_margin = {edge_margin}: expected from 0 to half the SOC "
                         f"window's width ({0.5 * (hi - lo):g})")
    return lo + edge_margin, hi - edge_margin


def search_balanced(veh, cycle, strategy, tol_soc=0.005, max_iter=30, edge_margin=EDGE_MARGIN, **kwargs):
    """Bisection for an interior balanced initial SOC: ``(Result or None, reason, runs)``.

    The Result (when found) carries ``meta["charge_balance"]``; otherwise ``reason`` says why
    none was found (the SOC change at both ends of the search range, or no convergence)."""
    lo, hi = search_window(veh, strategy, edge_margin)
    runs = 0

    def f(s0):
        nonlocal runs
        runs += 1
        res = simulate(veh, cycle, strategy, initial_soc=s0, **kwargs)
        return res.final_state["soc"] - s0, res

    f_lo, r_lo = f(lo)
    f_hi, r_hi = f(hi)
    ends = f"SOC change {f_lo:+.4f} from {lo:.3f} and {f_hi:+.4f} from {hi:.3f}"
    best = min((abs(f_lo), r_lo), (abs(f_hi), r_hi), key=lambda x: x[0])
    if not f_lo >= 0.0 >= f_hi and best[0] > tol_soc:
        return None, (f"because the strategy does not sustain charge at an interior SOC ({ends}: no sign change "
                      f"{100 * edge_margin:.0f} points inside the window)"), runs
    a, b = lo, hi
    for _ in range(max_iter):
        if best[0] <= tol_soc:
            break
        mid = 0.5 * (a + b)
        f_mid, r_mid = f(mid)
        if abs(f_mid) < best[0]:
            best = (abs(f_mid), r_mid)
        if f_mid > 0.0:
            a = mid
        else:
            b = mid
    if best[0] > tol_soc:
        return None, (f"because the search inside [{lo:.3f}, {hi:.3f}] did not reach |dSOC| <= {100 * tol_soc:.2g} % "
                      f"in {runs} runs (best {100 * best[0]:.2f} %)"), runs
    res = best[1]
    s0, s1 = res.initial_state["soc"], res.final_state["soc"]
    how = (f"initial SOC searched inside [{lo:.3f}, {hi:.3f}] ({100 * edge_margin:.0f} points inside the window): "
           f"{s0:.4f} -> final {s1:.4f} (|dSOC| {100 * abs(s1 - s0):.2f} % <= {100 * tol_soc:.1f} %)")
    return replace(res, meta={**res.meta, "charge_balance": how, "charge_balance_method": "search",
                              "charge_balance_runs": runs}), "", runs


def correct_at_rate(res, rate_kg_J: float, how: str):
    """``res`` corrected to zero net battery energy change at ``rate_kg_J`` [kg of fuel per J stored]:
    ``correction = -rate dE`` with ``dE`` the stored-energy change (positive: charged), on top of no
    earlier correction; ``meta["charge_balance"]`` gets ``how`` and the figures."""
    from ..components.battery import stored_energy_J
    d_e = stored_energy_J(res.vehicle.battery, res.initial_state["soc"], res.final_state["soc"])
    correction = -rate_kg_J * d_e
    text = (f"{how}: battery energy change {d_e / 1e6:+.3f} MJ at {rate_kg_J * 1e6:.4f} kg/MJ, "
            f"correction {correction:+.4f} kg")
    return replace(res, fuel_correction_kg=correction,
                   meta={**res.meta, "charge_balance": text, "charge_balance_method": res.meta.get(
                       "charge_balance_method", "j1711"), "charge_correction_rate_kg_J": rate_kg_J})


def _j1711_correction(veh, cycle, strategy, runs, reason="", **kwargs):
    """Fuel read at zero net battery energy change from two runs (SAE J1711-style); without a rising
    line, at the run's own efficiencies."""
    from ..components.battery import stored_energy_J
    pts = []
    for s0 in (veh.initial_soc, 0.5 * (veh.initial_soc + veh.battery.soc_max)):
        res = simulate(veh, cycle, strategy, initial_soc=s0, **kwargs)
        d_e = stored_energy_J(veh.battery, res.initial_state["soc"], res.final_state["soc"])
        pts.append((d_e, res.totals["fuel_kg"], res))
    (e1, f1, base), (e2, f2, _) = pts
    e = base.totals
    if abs(e2 - e1) >= 1e3 and (f2 - f1) / (e2 - e1) > 0.0:
        # storing more energy costs more fuel: the line through the two runs is read at dE = 0
        fuel0 = f1 - e1 * (f2 - f1) / (e2 - e1)
        how, fit = "SAE J1711-style correction (fuel vs battery energy change, two runs)", "line"
    elif e["fuel_J"] <= 0.0 or e["engine_brake_work_J"] <= 0.0:
        raise InputError(f"charge balance of {veh.name} on {base.cycle_name}: failed: the engine did no net "
                         f"brake work (fuel {f1:.4g} kg, battery energy change {e1 / 1e6:+.3f} MJ), so the battery's "
                         f"energy cannot be converted to fuel; the vehicle does not sustain its charge "
                         f"on this cycle (run without the charge balance to see the run)")
    else:
        # the energy change does not depend on the initial SOC (or the fuel does not follow it):
        # convert it at the run's own average efficiencies (engine brake efficiency x ISA
        # generator efficiency)
        eta_engine = e["engine_brake_work_J"] / e["fuel_J"]
        gen = e["isa_generator_work_J"]
        eta_isa = (gen - e["isa_loss_J"]) / gen if gen > 0 else 0.85
        eta_isa = min(max(eta_isa, 0.5), 1.0)
        fuel0 = f1 - e1 / (veh.engine.lhv_J_kg * eta_engine * eta_isa)
        how = (f"SAE J1711-style correction (battery energy change at engine efficiency {eta_engine:.3f} "
               f"x ISA efficiency {eta_isa:.3f})")
        fit = "efficiency"
    correction = fuel0 - f1
    meta = {**base.meta,
            "charge_balance": (f"{how} from the initial SOC {veh.initial_soc:g}{', ' + reason if reason else ''}: "
                               f"fuel at zero battery energy change {fuel0:.4f} kg, "
                               f"correction {correction:+.4f} kg (run dE {e1 / 1e6:+.3f} MJ)"),
            "charge_balance_method": "j1711", "charge_balance_fit": fit, "charge_balance_runs": runs + 2}
    return replace(base, fuel_correction_kg=correction, meta=meta)


def _rate_or_none(veh, cycle, kwargs):
    """:func:`~isasim.simulation.ablation.correction_rate` from the vehicle's initial SOC (the run's
    step and output interval), or None where it cannot be fitted."""
    from .ablation import correction_rate
    try:
        return correction_rate(veh, cycle, veh.initial_soc, **kwargs)
    except ValueError:
        return None


class SustainingS(NamedTuple):
    """The outcome of :func:`find_sustaining_s`."""

    s: float                 # the equivalence factor of the returned run [-]
    residual_soc: float      # its SOC_final - SOC_initial [-]
    runs: int                # simulations used
    result: object           # the run at ``s`` (a Result; meta["charge_balance"] says how it was found)


def find_sustaining_s(vehicle, cycle, strategy=None, initial_soc: float | None = None, s_lo: float = 1.0,
                      s_hi: float = 5.0, tol_soc: float = 0.002, max_iter: int = 30, **kwargs) -> SustainingS:
    """The equivalence factor ``s`` for which an ECMS run from ``initial_soc`` (default the vehicle's,
    50 %) ends at the SOC it started from: bisection on ``f(s) = SOC_final(s) - SOC_initial``.

    A larger ``s`` prices battery energy higher, so the strategy charges more: ``f`` rises with
    ``s``.  ``[s_lo, s_hi]`` is widened (``s_lo`` halved, ``s_hi`` doubled, up to 4 times) until
    ``f`` changes sign; the bisection stops at ``|f| <= tol_soc`` (default 0.2 % SOC) or after
    ``max_iter`` runs and returns the best run found (the residual is reported, never hidden).
    ``strategy``: an :class:`~isasim.strategies.ecms.EcmsStrategy` (or A-ECMS) whose other
    settings are kept; its ``s`` is replaced.  Raises :class:`InputError` if no sign change is
    found.
    """
    from ..strategies.ecms import EcmsStrategy
    from ..vehicle import load_vehicle, Vehicle
    veh = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    base = EcmsStrategy() if strategy is None else strategy
    if not isinstance(base, EcmsStrategy):
        raise InputError(f"find_sustaining_s: strategy {base!r} has no equivalence factor (expected an EcmsStrategy)")
    soc0 = veh.initial_soc if initial_soc is None else initial_soc
    runs = 0

    def f(s):
        nonlocal runs
        runs += 1
        res = simulate(veh, cycle, replace(base, s=s, **({"s_max": max(base.s_max, s)} if hasattr(base, "s_max")
                                                          else {})), initial_soc=soc0, **kwargs)
        return res.final_state["soc"] - soc0, res

    (f_lo, r_lo), (f_hi, r_hi) = f(s_lo), f(s_hi)
    for _ in range(4):
        if f_lo <= 0.0 <= f_hi:
            break
        if f_lo > 0.0:
            s_lo *= 0.5
            f_lo, r_lo = f(s_lo)
        if f_hi < 0.0:
            s_hi *= 2.0
            f_hi, r_hi = f(s_hi)
    if not f_lo <= 0.0 <= f_hi:
        raise InputError(f"find_sustaining_s on {veh.name}, {cycle}: no sign change of SOC_final - SOC_initial "
                         f"({f_lo:+.4f} at s = {s_lo:g}, {f_hi:+.4f} at s = {s_hi:g})")
    best = min((abs(f_lo), s_lo, f_lo, r_lo), (abs(f_hi), s_hi, f_hi, r_hi), key=lambda b: b[0])
    a, b = s_lo, s_hi
    while best[0] > tol_soc and runs < max_iter:
        mid = 0.5 * (a + b)
        f_mid, r_mid = f(mid)
        if abs(f_mid) < best[0]:
            best = (abs(f_mid), mid, f_mid, r_mid)
        if f_mid < 0.0:
            a = mid
        else:
            b = mid
    _, s, resid, res = best
    how = (f"equivalence factor searched from the initial SOC {soc0:g}: s = {s:.4f}, SOC {soc0:.4f} -> "
           f"{res.final_state['soc']:.4f} (residual {100 * resid:+.2f} %, {runs} runs)")
    res = replace(res, meta={**res.meta, "charge_balance": how, "charge_balance_method": "s-search",
                             "charge_balance_runs": runs, "equivalence_factor": s})
    return SustainingS(s, resid, runs, res)
