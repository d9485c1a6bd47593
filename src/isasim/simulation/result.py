"""The result of one run: time series, energy totals, and the summary a report quotes."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import math

import numpy as np

from ..components.battery import capacitor_energy_J, stored_energy_J
from .books import STOPPED_M_S
from .checks import findings
from .._jit import plain
from .kernel import equivalent_masses
from ..units import L_PER_US_GALLON, M_PER_MILE, MPH_TO_M_S

if TYPE_CHECKING:                  # (a run imports no pandas: import time, issue 12)
    import pandas as pd


def trace_errors(time_s, schedule_m_s, speed_m_s, tol_mph=2.0, window_s=1.0):
    """EPA-style trace check: (rms error [mph], time outside the tolerance band [s], largest |error| [mph]).

    The error is the speed minus the schedule at each sample.  The band at time t is [min v_ref - tol, max v_ref + tol] with the min and max taken
    over [t - window, t + window] (the EPA's +-2 mph, +-1 s rule).
    """
    t = np.asarray(time_s)
    ref = np.asarray(schedule_m_s) / MPH_TO_M_S
    act = np.asarray(speed_m_s) / MPH_TO_M_S
    dt = np.diff(t).mean() if t.size > 1 else 1.0
    half = max(1, int(round(window_s / dt)))
    padded = np.pad(ref, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    lo = windows.min(axis=1) - tol_mph
    hi = windows.max(axis=1) + tol_mph
    outside = (act < lo) | (act > hi)
    err = act - ref
    return float(np.sqrt(np.mean(err ** 2))), float(outside.sum() * dt), float(np.max(np.abs(err)))


@dataclass(frozen=True)
class Result:
    """Arrays of one run plus its energy books.

    ``series`` maps column name (SI, unit in the name) to a 1-D array sampled at
    ``sample_dt_s``, whose last row is the state at the end of the run (``interval_s`` 0); ``totals`` holds the loop's run totals, each with its unit in its
    name (energies [J], fuel [kg], distance [m], engine-off time [s], engine starts,
    SOC extremes, time stopped [s] and the fuel burnt then [kg]); ``meta`` the run's settings.  ``fuel_correction_kg`` is a fuel
    correction [kg] the loop did not burn (the SAE J1711-style charge-balance correction,
    described by ``meta["charge_balance"]``); :attr:`fuel_kg` and the summary's fuel, MPG
    and fuel energy include it, the totals and the energy audit do not.  A Result is
    frozen: code that adds to it (the charge balance, the reproduce job) builds a new one
    with :func:`dataclasses.replace`.
    """

    vehicle_name: str
    cycle_name: str
    series: dict
    totals: dict
    initial_state: dict
    final_state: dict
    meta: dict = field(default_factory=dict)
    vehicle: object = field(default=None, repr=False)
    fuel_correction_kg: float = 0.0

    @property
    def fuel_kg(self) -> float:
        """Fuel of the run [kg]: the loop's total plus :attr:`fuel_correction_kg`."""
        return self.totals["fuel_kg"] + self.fuel_correction_kg

    @property
    def fuel_energy_J(self) -> float:
        """Fuel energy [J] of :attr:`fuel_kg` (the loop's total plus the correction at the fuel's LHV)."""
        if not self.fuel_correction_kg:
            return self.totals["fuel_J"]
        return self.totals["fuel_J"] + self.fuel_correction_kg * self.vehicle.engine.lhv_J_kg

    @property
    def interval_s(self) -> np.ndarray:
        """Each time-series row's interval length [s] (the ``interval_s`` column; 0 for the last row, the
        final state): ``sum(flow column * interval_s)`` is the flow's run total."""
        if "interval_s" in self.series:
            return np.asarray(self.series["interval_s"], dtype=np.float64)
        n = len(self.series["time_s"])
        return np.full(n, float(self.meta["sample_dt_s"]))

    def to_dataframe(self) -> "pd.DataFrame":
        """One row per output sample; SI columns with units in their names."""
        import pandas as pd        # imported here: a run needs no pandas (import time, issue 12)
        return pd.DataFrame(self.series)

    # ------------------------------------------------------------ on disk
    def save(self, directory, force: bool = False) -> list:
        """Write the run into ``directory``: ``summary.json``, ``timeseries.parquet`` and
        ``result.json`` (see :mod:`isasim.simulation.storage`); return the paths written.

        An existing file is an :class:`~isasim.errors.InputError` unless ``force``.
        """
        from . import storage          # imported here: it needs the package (and pyarrow) fully loaded
        return storage.save(self, directory, force)

    @classmethod
    def load(cls, directory, vehicle=None) -> "Result":
        """The run saved in ``directory`` by :meth:`save`; its ``summary()`` and
        ``energy_audit()`` equal the saved run's.  ``vehicle`` (object, name or TOML path)
        replaces the vehicle saved with the run."""
        from . import storage
        return storage.load(directory, vehicle)

    # ------------------------------------------------------------------ audit
    def energy_audit(self) -> dict:
        """Fuel energy against where it went.  Returns the terms [J] and the relative error.

        fuel = engine loss + accessories + converter + lock-up clutch + gearbox + driveline
               + shift losses + aero + rolling + friction brakes + heave damper
               + change of kinetic energy + change of potential energy
        with engine loss = fuel - engine brake work (thermal and friction losses).
        The relative error is (fuel - sum of the right-hand side) / fuel (or / the largest term
        when no fuel was burnt).  The fuel is the
        loop's own (``totals``): a charge-balance correction is no energy that flowed.
        """
        e = self.totals
        d_kin = self.final_state["kinetic_energy_J"] - self.initial_state["kinetic_energy_J"]
        d_pot = e["grade_work_J"] + (self.final_state["heave_energy_J"] - self.initial_state["heave_energy_J"]) \
            - e["heave_gravity_work_J"]
        engine_loss = e["fuel_J"] - e["engine_brake_work_J"]
        hybrid = {}
        if self.meta.get("hybrid"):
            bat = self.vehicle.battery
            i0, f0 = self.initial_state, self.final_state
            caps_J = plain(capacitor_energy_J)
            caps = caps_J(bat, f0["v_polarization_V"], f0["v_incipient_V"]) \
                - caps_J(bat, i0["v_polarization_V"], i0["v_incipient_V"])
            hybrid = {
                "isa_loss_J": e["isa_loss_J"],
                "battery_loss_J": e["battery_heat_J"] + e["battery_coulombic_J"] + caps,
                "electrical_accessory_J": e["electrical_accessory_J"],
                "battery_stored_change_J": stored_energy_J(bat, i0["soc"], f0["soc"]),
            }
        sinks = {
            "engine_loss_J": engine_loss,
            "accessory_J": e["accessory_J"],
            "converter_loss_J": e["converter_loss_J"],
            "clutch_loss_J": e["clutch_loss_J"],
            "gearbox_loss_J": e["gearbox_loss_J"],
            "driveline_loss_J": e["driveline_loss_J"],
            "shift_loss_J": e["shift_loss_J"],
            "aero_J": e["aero_J"],
            "rolling_J": e["rolling_J"],
            "friction_brake_J": e["friction_brake_J"],
            "heave_damper_J": e["heave_damper_J"],
            "kinetic_change_J": d_kin,
            "potential_change_J": d_pot,
            **hybrid,
        }
        total = sum(sinks.values())
        fuel = e["fuel_J"]
        # relative to the fuel energy; a run that burns none (a hybrid that never restarts) is
        # measured against the largest energy that did flow, so its books are still checked
        scale = fuel if fuel > 0 else max([abs(v) for v in sinks.values()] + [0.0])
        # (a NaN anywhere in the books is a NaN error, never a perfect 0: the comparison below is False for it)
        rel = (fuel - total) / scale if scale > 0 else 0.0 if scale == 0 else math.nan
        return {"fuel_J": fuel, **sinks, "residual_J": fuel - total, "rel_error": rel}

    # ---------------------------------------------------------------- summary
    def summary(self) -> dict:
        """Plain numbers for a report (floats, ints, strings, or None)."""
        e = self.totals
        s = self.series
        fuel_kg = self.fuel_kg
        fuel_L = fuel_kg / self.meta["fuel_density_kg_L"]
        dist_m = e["distance_m"]
        dist_mi = dist_m / M_PER_MILE
        gallons = fuel_L / L_PER_US_GALLON
        span = self.interval_s
        rows = span > 0.0               # the rows that start an interval (all but the final state)
        rms, outside, worst = trace_errors(np.asarray(s["time_s"])[rows], np.asarray(s["schedule_speed_m_s"])[rows],
                                           np.asarray(s["speed_m_s"])[rows])
        audit = self.energy_audit()
        time_stopped, idle_rate = self._stopped(rows, span)
        out = {
            "vehicle": self.vehicle_name,
            "cycle": self.cycle_name,
            "fuel_kg": fuel_kg,
            "fuel_L": fuel_L,
            "mpg": dist_mi / gallons if gallons > 0 else None,
            "L_per_100km": 100.0 * fuel_L / (dist_m / 1000.0) if dist_m > 0 else None,
            "distance_mi": dist_mi,
            "distance_km": dist_m / 1000.0,
            "duration_s": self.meta["duration_s"],
            "energy_audit_rel_error": audit["rel_error"],
            "trace_rms_error_mph": rms,
            "trace_time_outside_2mph_s": outside,
            "trace_max_error_mph": worst,
            "soc_initial": self.initial_state["soc"] if self.meta.get("hybrid") else None,
            "soc_final": self.final_state["soc"] if self.meta.get("hybrid") else None,
            "wall_time_s": self.meta["wall_time_s"],
            "load_time_s": self.meta.get("load_time_s", 0.0),
            "kernel_load": self.meta.get("kernel", "in memory"),
            "time_step_s": self.meta["dt_s"],
            "fuel_energy_MJ": self.fuel_energy_J / 1e6,
            "engine_work_MJ": e["engine_brake_work_J"] / 1e6,
            "idle_fuel_rate_g_s": idle_rate,
            "idle_fuel_rate_neutral_g_s": self.meta.get("idle_fuel_rate_neutral_g_s"),
            "time_stopped_s": time_stopped,
            "shifts": int(np.count_nonzero(np.diff(np.asarray(s["gear"])))),
            # (both powertrains: a conventional truck brakes by friction alone, and its strategy is "none")
            "friction_brake_energy_kJ": e["friction_brake_J"] / 1e3,
            "strategy": (self.meta.get("strategy") or {}).get("strategy"),
        }
        if self.meta.get("hybrid"):
            out.update(self._hybrid_summary())
        for k, val in audit.items():
            if k.endswith("_J"):
                out["audit_" + k[:-2] + "_MJ"] = val / 1e6
        out = {k: _plain(v) for k, v in out.items()}
        out["warnings"], out["invalid"] = findings(self, out)
        return out

    def _stopped(self, rows, span) -> tuple:
        """``(time stopped [s], idle fuel rate [g/s] or None if it never stops)``: from the loop's
        stopped totals, booked per step (its mean speed below ``STOPPED_M_S``), so independent of
        the output interval.  A result saved by an isasim before them (its totals have no
        ``time_stopped_s``) falls back to the old estimate from the output rows ``rows`` (weights
        ``span``) whose speed at their start is below ``STOPPED_M_S``: it counts a row that pulls
        away as idle, more so the longer the output interval."""
        e = self.totals
        if "time_stopped_s" in e and "stopped_fuel_kg" in e:
            t = e["time_stopped_s"]
            return t, (1e3 * e["stopped_fuel_kg"] / t if t > 0.0 else None)
        stopped = rows & (np.asarray(self.series["speed_m_s"]) < STOPPED_M_S)
        return float(np.sum(span[stopped])), _mean_where(self.series["fuel_rate_kg_s"], stopped, span, 1e3)

    def _hybrid_summary(self) -> dict:
        e = self.totals
        return {
            "isa_motor_energy_kJ": e["isa_motor_work_J"] / 1e3,
            "isa_generator_energy_kJ": e["isa_generator_work_J"] / 1e3,
            "regen_energy_kJ": e["regen_work_J"] / 1e3,
            "engine_off_time_s": e["engine_off_time_s"],
            "engine_starts": int(round(e["engine_starts"])),
            "soc_min": e["soc_min"],
            "soc_max": e["soc_max"],
            "charge_balance": self.meta.get("charge_balance"),
            **({"fuel_kg_uncorrected": e["fuel_kg"]} if self.fuel_correction_kg else {}),
        }


def _mean_where(column, where, span, scale=1.0):
    """Time-weighted mean of a flow column (weights ``span``, the interval lengths) over the rows where
    ``where`` holds (None if it never does)."""
    col = np.asarray(column)
    if not np.any(where) or not np.sum(span[where]) > 0.0:
        return None
    return float(np.sum(col[where] * span[where]) / np.sum(span[where])) * scale


def _plain(value):
    """numpy scalars to Python int/float so that a summary serialises to JSON as is."""
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def kinetic_energy(vehicle, v, omega_e, gear):
    """Kinetic energy [J] of vehicle, rotating driveline and engine shaft (``gear`` 1-based)."""
    _, m_eq = plain(equivalent_masses)(vehicle.body, vehicle.driveline, vehicle.torque_converter,
                                vehicle.transmission.ratios[gear - 1])
    return 0.5 * m_eq * v * v + 0.5 * vehicle.engine.inertia_kgm2 * omega_e**2


def heave_energy(vehicle, delta, delta_dot):
    """Heave kinetic + spring energy [J]."""
    b = vehicle.body
    return 0.5 * b.mass_kg * delta_dot**2 + 0.5 * b.heave_stiffness_N_m * delta**2


__all__ = ["Result", "trace_errors", "kinetic_energy", "heave_energy"]
