"""The summary's time stopped and idle fuel rate: booked per step by the loops (books.TOTALS
``time_stopped_s``, ``stopped_fuel_kg``; a step is stopped when its mean speed is below
books.STOPPED_M_S), so an output setting does not move them (they were computed from the output
rows: a row that starts stopped and pulls away counted its fuel as idle, 0.033 to 0.109 g/s for
the hybrid on udds from a 0.02 s to a 1 s output interval)."""
import numpy as np
import pytest

import isasim
from isasim.components import engine as eng
from isasim.components.accessories import accessory_torque
from isasim.components.torque_converter import fluid_torques
from isasim.cycles import Cycle
from isasim.simulation.bench import bench_run
from isasim.simulation.result import STOPPED_M_S

KEYS = ("time_stopped_s", "idle_fuel_rate_g_s")
#: The idle runs below start with the idle governor's integral at zero: its first steps burn less
#: than the steady idle (0.24 of 0.51 g/s in the first), about 0.04 s of idle fuel missing in 60 s
#: standing, 7e-4 (neutral) and 9e-4 (Drive) of the idle rate.  The steady part equals the closed
#: form to 1e-15; the tolerance is the transient with a margin of two.
IDLE_REL = 2e-3


@pytest.mark.parametrize("vehicle", ["hmmwv", "hmmwv-isa"])
def test_the_output_interval_does_not_move_time_stopped_or_the_idle_fuel_rate(vehicle):
    runs = [isasim.simulate(vehicle, "udds", sample_dt_s=sd).summary() for sd in (0.02, 0.1, 0.5, 1.0)]
    assert runs[0]["time_stopped_s"] > 200.0 and runs[0]["idle_fuel_rate_g_s"] > 0.0
    for s in runs[1:]:
        for key in KEYS:
            assert s[key] == pytest.approx(runs[0][key], rel=1e-9, abs=0.0), (s["vehicle"], key)


@pytest.mark.parametrize("model", ["forward", "quasi-static"])
@pytest.mark.parametrize("vehicle", ["hmmwv", "hmmwv-isa"])
def test_with_one_row_per_step_the_rows_give_the_stopped_books(vehicle, model):
    """Both models: with one output row per step (the forward model at ``sample_dt_s = dt_s``, the
    quasi-static model always) the stopped steps are the rows whose mean speed (``mean_speed_m_s``,
    the step's distance / dt) is below STOPPED_M_S; the summary's two values are theirs."""
    opts = {"sample_dt_s": 0.02} if model == "forward" else {}
    res = isasim.simulate(vehicle, "udds", model=model, **opts)
    s, span = res.series, res.interval_s
    assert np.all(span[:-1] == res.meta["dt_s"])
    stopped = (span > 0.0) & (s["mean_speed_m_s"] < STOPPED_M_S)
    summary = res.summary()
    assert summary["time_stopped_s"] == pytest.approx(np.sum(span[stopped]), rel=1e-9)
    assert summary["idle_fuel_rate_g_s"] == pytest.approx(
        1e3 * np.sum(s["fuel_rate_kg_s"][stopped] * span[stopped]) / np.sum(span[stopped]), rel=1e-9)
    assert res.totals["stopped_fuel_kg"] < res.totals["fuel_kg"]


def _stand_then_go(stand_s=60.0):
    """At rest for ``stand_s``, a ramp to 10 m/s over 10 s, a hold of 20 s."""
    t = np.arange(0.0, stand_s + 31.0)
    v = np.clip((t - stand_s) / 10.0, 0.0, 1.0) * 10.0
    return Cycle(name="stand-go", time_s=t, speed_m_s=v, grade_rad=np.zeros_like(t))


def test_standing_in_drive_then_driving_off_by_hand():
    """The conventional truck stands 60 s in Drive with the brake held, then drives off.  Time stopped
    is the time until its speed reaches STOPPED_M_S (from the trace at every step) to within one step,
    at any output interval; the idle fuel rate is the steady idle in Drive: the table fuel at idle
    speed for the accessories and the converter's stall drag.  The meta's neutral idle figure is the
    accessories alone (no converter load) and lies below it."""
    veh = isasim.load_vehicle("hmmwv")
    cyc = _stand_then_go()
    trace = isasim.simulate(veh, cyc, sample_dt_s=0.02)
    dt = trace.meta["dt_s"]
    s = trace.series
    reached = s["time_s"][np.argmax(s["speed_m_s"] >= STOPPED_M_S)]      # the speed at each step's start
    assert 60.0 < reached < 60.5                                           # the driver pulls away at once
    w = veh.engine.idle_speed_rad_s
    t_load = float(accessory_torque(veh.accessories, w)) + fluid_torques(veh.torque_converter, w, 0.0)[0]
    drive_idle = 1e3 * eng.fuel_flow(veh.engine, w, eng.fuel_for_torque(veh.engine, w, t_load))
    for sample_dt_s in (0.02, 0.1, 1.0):
        summary = isasim.simulate(veh, cyc, sample_dt_s=sample_dt_s).summary()
        assert abs(summary["time_stopped_s"] - reached) <= dt + 1e-9, sample_dt_s
        assert summary["idle_fuel_rate_g_s"] == pytest.approx(drive_idle, rel=IDLE_REL), sample_dt_s
        assert summary["idle_fuel_rate_neutral_g_s"] < 0.8 * summary["idle_fuel_rate_g_s"]


def test_standing_in_neutral_burns_the_neutral_idle_rate():
    """In neutral (the bench's coast-down from rest: no converter load) the truck's idle is what the
    meta's ``idle_fuel_rate_neutral_g_s`` means: the engine at idle speed with its accessories alone."""
    res = bench_run("hmmwv", 60.0, "neutral_coast")
    summary = res.summary()
    assert summary["time_stopped_s"] == pytest.approx(60.0, abs=res.meta["dt_s"])
    assert summary["idle_fuel_rate_g_s"] == pytest.approx(res.meta["idle_fuel_rate_neutral_g_s"], rel=IDLE_REL)
