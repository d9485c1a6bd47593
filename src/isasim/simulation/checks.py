"""Physical checks of a finished run: warnings a report should carry, and what makes it invalid.

A run is **invalid** (no number of it can be trusted; ``isasim run`` exits 3) when its energy
books do not close (audit above :data:`INVALID_AUDIT`), its SOC left [0, 1], or a summary
number or a time-series value is NaN.  It is **suspect** (a warning in the summary's
``warnings`` and on the command line's stderr) when the driver missed the schedule by more
than the EPA band for more than 2 % of the time, the schedule asked for more acceleration than
tyres can give any road vehicle (:data:`GRIP_ACCEL_M_S2`), the vehicle never moved, the SOC left the
battery's window, the pack could not carry more than :data:`SHORTFALL_SHARE` of the electrical
load, the books close worse than
:data:`WARN_AUDIT`, the engine stalled, or (quasi-static model) the schedule asked more than
the engine's full load.
"""
from __future__ import annotations

import math

import numpy as np

from ..units import G_ACCEL

WARN_AUDIT = 1e-6        # both trucks' books close to rounding, ~1e-13 (docs/MODEL.md, 'Energy audit')
INVALID_AUDIT = 1e-3
TRACE_SHARE = 0.02       # of the run's time outside the +-2 mph band
SOC_SLACK = 0.005        # beyond the window before it counts as leaving it
STALL_FRACTION = 0.5     # of idle speed, while the engine is meant to run
#: Of the electrical load's energy, undelivered, before it is warned about.  A cranking ISA's torque is held to
#: the pack's envelope at the step's starting crank speed and draws its power at the step's mean speed, which
#: the crank's acceleration makes higher: a first-order artefact that halves with dt (the 48 V trucks leave
#: 0.006-0.12 % of the load undelivered at dt = 0.02 s; docs/ROBUSTNESS.md), far below a pack that cannot carry
#: the load (a 15 kW load on the HMMWV's pack: 72 %).
SHORTFALL_SHARE = 0.01
#: What tyre grip allows a road vehicle, braking or accelerating: 1 g (a friction coefficient of 1, dry asphalt
#: and good tyres).  The packaged schedules ask at most 3.9 m/s^2 (paper-combined's).  A schedule that asks more for a
#: moment misses the EPA band only for that moment (a 0-60-0 mph jump in 2 s: 0.4 s), under the 2 % rule.
GRIP_ACCEL_M_S2 = G_ACCEL


def findings(result, summary: dict) -> tuple[list[str], list[str]]:
    """``(warnings, invalid)``: one line each, plain text."""
    warnings, invalid = [], []
    rel = summary.get("energy_audit_rel_error")
    nans = sorted(k for k, v in summary.items() if isinstance(v, float) and math.isnan(v))
    bad_columns = sorted(k for k, v in result.series.items()
                         if np.issubdtype(np.asarray(v).dtype, np.floating) and not np.isfinite(v).all())
    if nans:
        invalid.append(f"NaN in the summary: {', '.join(nans)}")
    if bad_columns:
        invalid.append(f"NaN or infinite values in the time series: {', '.join(bad_columns)}")
    if rel is not None and not math.isnan(rel) and abs(rel) > INVALID_AUDIT:
        invalid.append(f"the energy books do not close: audit error {rel:.2e} (more than {INVALID_AUDIT:g})")
    elif rel is not None and not math.isnan(rel) and abs(rel) > WARN_AUDIT:
        warnings.append(f"energy audit error {rel:.2e} is above {WARN_AUDIT:g}")
    if result.meta.get("hybrid"):
        lo, hi = result.totals["soc_min"], result.totals["soc_max"]
        if lo < -1e-9 or hi > 1.0 + 1e-9:
            invalid.append(f"SOC left [0, 1]: {lo:.3f} to {hi:.3f}")
        bat = result.vehicle.battery
        if lo < bat.soc_min - SOC_SLACK or hi > bat.soc_max + SOC_SLACK:
            warnings.append(f"SOC left the battery's window [{bat.soc_min:g}, {bat.soc_max:g}]: {lo:.3f} to {hi:.3f}")
        short = result.totals.get("electrical_shortfall_J", 0.0)
        asked = short + result.totals.get("electrical_accessory_J", 0.0)
        if short > SHORTFALL_SHARE * asked:
            warnings.append(f"the pack could not carry the electrical load: {short / 1e3:.1f} kJ of "
                            f"{asked / 1e3:.0f} kJ not delivered ({100 * short / asked:.1f} %)")
    short_s = result.meta.get("shortfall_time_s") or 0.0       # the quasi-static model's (docs/QUASI_STATIC.md)
    if short_s > 0.0:
        warnings.append(f"the schedule asks more than the engine's full load for {short_s:g} s "
                        f"({result.meta['shortfall_work_J'] / 1e6:.2f} MJ of crank work beyond it; "
                        "the fuel there is the full-load fuel)")
    outside = summary.get("trace_time_outside_2mph_s") or 0.0
    duration = summary.get("duration_s") or 0.0
    if duration > 0 and outside > TRACE_SHARE * duration:
        warnings.append(f"the driver missed the schedule by more than 2 mph for {outside:.1f} s "
                        f"({100 * outside / duration:.0f} % of the run)")
    s = result.series
    span = result.interval_s
    t, ref = np.asarray(s["time_s"]), np.asarray(s["schedule_speed_m_s"])
    if t.size > 1:
        accel = np.abs(np.diff(ref)) / np.maximum(np.diff(t), 1e-12)     # the schedule's own, sample to sample
        over = accel > GRIP_ACCEL_M_S2
        if over.any():
            warnings.append(f"the schedule asks for up to {accel.max():.1f} m/s^2 (first at {t[np.argmax(over)]:.1f} s), "
                            f"more than tyre grip gives any road vehicle (about {GRIP_ACCEL_M_S2:.1f} m/s^2, 1 g): "
                            "no vehicle can follow it")
    scheduled_m = float(np.sum(ref * span))
    if scheduled_m > 10.0 and result.totals["distance_m"] < 1.0:
        warnings.append(f"the vehicle never moved ({result.totals['distance_m']:.2f} m of {scheduled_m:.0f} m scheduled)")
    idle = result.vehicle.engine.idle_speed_rad_s
    stalled = (span > 0.0) & (s["engine_state"] == 2) & (s["engine_speed_rad_s"] < STALL_FRACTION * idle)
    if stalled.any():
        warnings.append(f"the engine stalled (below {STALL_FRACTION:g} x idle speed while running) "
                        f"for {np.sum(span[stalled]):.1f} s")
    return warnings, invalid
