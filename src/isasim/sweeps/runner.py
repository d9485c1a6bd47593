"""What a worker does: run a batch of cases and return its table rows (and, on request, the Results).

A case is one variant on one schedule: :func:`isasim.simulate` with the variant's vehicle and
strategy, charge-balanced as the spec asks (``"j1711"``: two runs,
:func:`~isasim.simulation.charge_balance.simulate_j1711`; ``"search"``: the initial-SOC
search of :func:`~isasim.simulation.charge_balance.simulate_charge_balanced`; ``"rate"``: one
run corrected at the rate fitted once to the base vehicle, :func:`_at_rate`).  A case that raises is a row with ``status = "failed"`` and the error; the batch goes on.
A period rounded to whole time steps is not warned of by the runs (each worker process would say
it once more, a spawned one in Python's format): :func:`isasim.sweeps.spec.expand` has said it,
once, as it built the variants.
:func:`warm_up` loads the compiled kernels once per worker process before its first batch.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..components.battery import stored_energy_J
from ..errors import StepRoundingWarning, silenced
from ..simulation.ablation import correction_rate
from ..simulation.charge_balance import correct_at_rate, simulate_charge_balanced, simulate_j1711
from ..simulation.simulate import simulate

#: The identity columns of every row, first in the table.
ID_COLUMNS = ("case_id", "batch", "role", "variant", "sweep_vehicle", "sweep_cycle", "status", "error")
#: Columns computed from the variant's vehicle (hardware a trade-off plot needs).
VEHICLE_COLUMNS = ("added_mass_kg", "isa_power_kW", "pack_modules", "pack_usable_energy_kWh")
#: Summary keys that differ between two runs of the same case (timing, and whether the kernel was
#: compiled, read from numba's cache or already in memory): not compared bit for bit.
TIMING_COLUMNS = ("wall_time_s", "load_time_s", "kernel_load")


@dataclass
class Batch:
    """A task: cases, the schedules they run on (entry -> Cycle) and whether to return the Results."""

    name: str
    cases: list
    cycles: dict = field(repr=False)
    keep_results: bool = False


#: Charge-correction rates this process fitted (``charge_balance = "rate"``): rate key -> kg/J.
_RATES: dict = {}


def run_case(case, cycle):
    """The :class:`Result` of one case."""
    kw = {} if case.dt_s is None else {"dt_s": case.dt_s}
    if case.model != "forward":
        kw["model"] = case.model
    if case.charge_balance == "rate":
        return _at_rate(case, cycle, kw)
    if case.charge_balance == "j1711":
        return simulate_j1711(case.vehicle, cycle, case.strategy, **kw)
    if case.charge_balance == "search":
        return simulate_charge_balanced(case.vehicle, cycle, case.strategy, **kw)
    return simulate(case.vehicle, cycle, case.strategy, **kw)


def _at_rate(case, cycle, kw):
    """One run from the variant's initial SOC, corrected to zero net battery energy at the rate of
    Table 3's protocol fitted to the sweep's base vehicle on this schedule
    (:func:`~isasim.simulation.ablation.correction_rate`: three runs of the base hybrid, once per
    process and schedule), the same rate for every variant."""
    base = case.rate_vehicle
    if case.rate_key not in _RATES:
        _RATES[case.rate_key] = correction_rate(base, cycle, base.initial_soc)["rate_kg_J"]
    res = simulate(case.vehicle, cycle, case.strategy, **kw)
    res = correct_at_rate(res, _RATES[case.rate_key], f"SAE J1711-style correction from the initial SOC "
                          f"{res.initial_state['soc']:g} at the rate fitted to {base.name} (Table 3's protocol)")
    return replace(res, meta={**res.meta, "charge_balance_method": "rate", "charge_balance_runs": 1})


def vehicle_columns(vehicle) -> dict:
    """The hardware of a variant: added mass [kg], ISA power [kW], modules, usable pack energy [kWh]
    (the stored energy between the battery's SOC limits, :func:`stored_energy_J`)."""
    v = vehicle.values
    row = {"added_mass_kg": float(v["body"]["added_mass_kg"]), "isa_power_kW": None, "pack_modules": None,
           "pack_usable_energy_kWh": None}
    if vehicle.is_hybrid:
        b = vehicle.battery
        row.update(isa_power_kW=float(v["isa"]["power_max_kW"]), pack_modules=int(v["battery"]["modules"]),
                   pack_usable_energy_kWh=stored_energy_J(b, b.soc_min, b.soc_max) / 3.6e6)
    return row


def summary_row(summary: dict) -> dict:
    """A run summary as table cells: the lists (warnings, invalid) joined by '; '."""
    return {k: "; ".join(map(str, v)) if isinstance(v, (list, tuple)) else v for k, v in summary.items()}


def case_row(case, batch_name, result=None, error=None) -> dict:
    """One table row: identity, parameters (by key path), vehicle columns, and the summary or the error."""
    row = {"case_id": case.case_id, "batch": batch_name, "role": case.role, "variant": case.variant,
           "sweep_vehicle": case.vehicle_entry, "sweep_cycle": case.cycle_entry,
           "status": "ok" if error is None else "failed", "error": "" if error is None else error,
           "baseline_case": case.baseline_case, **case.params, **vehicle_columns(case.vehicle)}
    if result is not None:
        row["charge_balance_runs"] = int(result.meta.get("charge_balance_runs", 1))
        method = result.meta.get("charge_balance_method")
        fit = result.meta.get("charge_balance_fit")
        row["charge_balance_method"] = "none" if method is None else f"{method}-{fit}" if fit else method
        row.update(summary_row(result.summary()))
    return row


def run_batch(batch: Batch):
    """``(rows, results)``: a row per case in order; ``results`` case id -> Result if ``keep_results``."""
    rows, results = [], {}
    for case in batch.cases:
        try:
            with silenced(StepRoundingWarning):              # said by expand (the module docstring)
                res = run_case(case, batch.cycles[case.cycle_entry])
            rows.append(case_row(case, batch.name, res))
            if batch.keep_results:
                results[case.case_id] = res
        except Exception as exc:          # noqa: BLE001 - a failed variant is a row, never the end of the sweep
            rows.append(case_row(case, batch.name, error=f"{type(exc).__name__}: {exc}"))
    return rows, results


__all__ = ["Batch", "run_batch", "run_case", "ID_COLUMNS", "TIMING_COLUMNS"]
