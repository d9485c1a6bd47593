"""Closed-form road-load physics, the energy audit and the step convergence of the loop."""
import numpy as np
import pytest

import isasim
from conftest import audit_tolerance
from isasim.components.vehicle_body import coastdown_speed
from isasim.simulation.kernel import equivalent_masses
from isasim.simulation.bench import bench_run
from isasim.units import G_ACCEL


def test_coastdown_matches_closed_form(hmmwv):
    """Neutral coast-down from 60 mph: m_eq dv/dt = -(Crr m g + 0.5 rho CdA v^2)."""
    veh = hmmwv.modified({"driveline": {"spin_loss_Nm": 0.0, "spin_loss_Nm_per_rad_s": 0.0}})
    v0 = 26.8
    res = bench_run(veh, 120.0, "neutral_coast", initial_speed_m_s=v0, dt_s=0.001)
    t = res.series["time_s"]
    v = res.series["speed_m_s"]
    m_base, _ = equivalent_masses(veh.body, veh.driveline, veh.torque_converter, 1.0)
    f0 = veh.body.rolling_resistance * veh.body.mass_kg * G_ACCEL
    expected = coastdown_speed(veh.body, m_base, f0, v0, t)
    assert v[-1] < 0.5 * v0                       # something happened
    moving = expected > 1.0
    np.testing.assert_allclose(v[moving], expected[moving], rtol=2e-3)


def test_vehicle_stops_and_stays_stopped_after_coastdown(hmmwv):
    res = bench_run(hmmwv, 400.0, "neutral_coast", initial_speed_m_s=5.0)
    v = res.series["speed_m_s"]
    assert v.min() >= 0.0
    assert v[-100:].max() == 0.0


def test_energy_audit_closes_and_counts_every_term(paper_run):
    audit = paper_run.energy_audit()
    assert audit["fuel_J"] > 50e6                 # a real run, not a dead model
    assert abs(audit["rel_error"]) < audit_tolerance(paper_run)
    # every listed sink is active over this schedule, and dropping any one opens the books
    for key in ("engine_loss_J", "accessory_J", "converter_loss_J", "gearbox_loss_J", "driveline_loss_J",
                "aero_J", "rolling_J", "friction_brake_J"):
        assert audit[key] > 1e5, key
        assert abs(audit[key] / audit["fuel_J"]) > 5e-3, key
    assert paper_run.summary()["energy_audit_rel_error"] == pytest.approx(audit["rel_error"])


def test_road_load_work_matches_closed_form_on_the_trace(paper_run, hmmwv):
    """Aero and rolling energy recomputed from the 10 Hz trace agree with the loop's totals."""
    s = paper_run.series
    v = s["speed_m_s"]
    dt = paper_run.meta["sample_dt_s"]
    b = hmmwv.body
    aero = np.sum(0.5 * b.air_density_kg_m3 * b.drag_area_m2 * v**3) * dt
    roll = np.sum(b.rolling_resistance * b.mass_kg * G_ACCEL * v) * dt
    assert paper_run.totals["aero_J"] == pytest.approx(aero, rel=0.01)
    assert paper_run.totals["rolling_J"] == pytest.approx(roll, rel=0.01)


def test_fuel_converges_in_the_time_step(hmmwv):
    """The default step: fuel changes by less than 0.1 % when the step is divided by 10."""
    from isasim.simulation.simulate import DEFAULT_DT_S
    coarse = isasim.simulate(hmmwv, "paper-combined", dt_s=DEFAULT_DT_S).summary()["fuel_kg"]
    fine = isasim.simulate(hmmwv, "paper-combined", dt_s=DEFAULT_DT_S / 10).summary()["fuel_kg"]
    assert abs(coarse / fine - 1.0) < 1e-3


@pytest.mark.parametrize("vehicle", ["hmmwv", "hmmwv-isa"])
def test_time_series_flows_integrate_to_the_loop_totals(vehicle):
    """Flow columns are interval means: summed over the samples they give the exact energies."""
    res = isasim.simulate(vehicle, "udds")
    s, e, dt = res.series, res.totals, res.meta["sample_dt_s"]
    pairs = {"fuel_rate_kg_s": "fuel_kg", "engine_power_W": "engine_brake_work_J", "aero_power_W": "aero_J",
             "rolling_power_W": "rolling_J", "friction_brake_power_W": "friction_brake_J",
             "converter_loss_W": "converter_loss_J", "accessory_power_W": "accessory_J"}
    if vehicle == "hmmwv-isa":
        pairs["isa_power_W"] = "isa_work_J"
    for col, key in pairs.items():
        assert np.sum(s[col]) * dt == pytest.approx(e[key], rel=1e-9, abs=1e-6), col
