"""Table 3's protocol: every case from one initial SOC, corrected to zero battery energy at one rate.

The paper attributes the hybrid's saving to three functions by switching each off.  Two
things make such a comparison unfair, and the protocol removes both:

1. **Different SOCs.**  A case balanced by its own initial-SOC search may sit where the
   window itself switches a function off (shut-off only above ``soc_min +
   shutoff_soc_margin``, no regeneration at ``soc_max``), so its "contribution" would
   contain another function's.  Here every hybrid case starts from the **full hybrid's
   balanced initial SOC** ``s*`` (:func:`~isasim.simulation.charge_balance.search_balanced`,
   interior by construction) and is run once.
2. **Different battery energy.**  Each case then ends with its own net battery energy
   change ``dE`` [J] (stored chemical energy, positive = charged).  Every case is
   corrected to ``dE = 0`` at **one** rate ``r`` [kg/J]::

       F_k* = F_k - r dE_k

   ``r`` is the SAE J1711 slope (fuel against net energy change), fitted to the truck's
   own runs: the base hybrid (the ISA a plain alternator, shut-off and regeneration off)
   run from ``s*`` carrying ``f`` x the electrical load for the factors in
   :data:`RATE_FACTORS`; its extra generation charges the pack at a known cost in fuel,
   so ``r`` is the fuel the engine and ISA spend per joule stored, the least-squares slope
   of ``F`` against ``dE`` over those runs.

With the same ``s*`` and ``r`` for every case, the cases differ only by the function
switched off.  ``table3`` in :mod:`isasim.reproduce` reads the corrected fuel of each case.
"""
from __future__ import annotations

import numpy as np

from ..components.battery import stored_energy_J
from ..strategies import PaperStrategy
from .simulate import simulate

#: Multiples of the electrical load the base hybrid's ISA carries in the rate's runs.
RATE_FACTORS = (1.0, 1.25, 1.5)


def base_strategy(alternator_load_factor: float = 1.0) -> PaperStrategy:
    """The base hybrid: the ISA a plain alternator (load-point shifting off), no shut-off, no regeneration."""
    return PaperStrategy(shutoff=False, regen=False, load_point=False, alternator_load_factor=alternator_load_factor)


def correction_rate(vehicle, cycle, initial_soc: float, factors=RATE_FACTORS, **kwargs) -> dict:
    """The J1711 slope ``r`` [kg/J] of fuel against the battery's stored-energy change over runs of the
    base hybrid from ``initial_soc`` carrying ``factor`` x the electrical load.

    Returns ``{"rate_kg_J", "rate_kg_per_MJ", "factors", "battery_energy_MJ", "fuel_kg",
    "efficiency"}``, where ``efficiency = 1 / (r LHV)`` is the fuel-to-stored-energy
    efficiency the rate implies (engine x ISA x battery charging).  Raises ValueError when
    the runs' energy changes do not spread (no slope to fit) or the slope is not positive.
    ``kwargs`` go to :func:`simulate` (its step ``dt_s``, its output interval).
    """
    d_e, fuel = [], []
    for f in factors:
        res = simulate(vehicle, cycle, base_strategy(f), initial_soc=initial_soc, **kwargs)
        d_e.append(stored_energy_J(res.vehicle.battery, res.initial_state["soc"], res.final_state["soc"]))
        fuel.append(res.totals["fuel_kg"])
    d_e, fuel = np.array(d_e), np.array(fuel)
    if np.ptp(d_e) < 1e4:
        raise ValueError(f"correction rate: the runs' battery energy changes do not spread ({d_e / 1e6} MJ)")
    slope = float(np.polyfit(d_e, fuel, 1)[0])
    if not slope > 0.0:
        raise ValueError(f"correction rate: fuel does not rise with stored energy (slope {slope:.3g} kg/J)")
    return {"rate_kg_J": slope, "rate_kg_per_MJ": slope * 1e6, "factors": list(factors),
            "battery_energy_MJ": (d_e / 1e6).tolist(), "fuel_kg": fuel.tolist(),
            "efficiency": 1.0 / (slope * vehicle.engine.lhv_J_kg)}
