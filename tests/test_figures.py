"""Figures: each figure plots exactly the Result's arrays (or the vehicle's maps), with units on every axis.

A short pair of runs over NYCC (598 s: stops, engine shut-offs, braking with
regeneration) keeps this quick.
"""
import json
import multiprocessing as mp
import os
import re
import types

import numpy as np
import pytest
from matplotlib.figure import Figure

import isasim
import isasim.reproduce as rep
from isasim.cli import main
from isasim.components.battery import module_power_limits
from isasim.components.engine import bsfc_g_kWh
from isasim.plots import (INEFFICIENT_FACTOR, ablation_bars, energy_flow, fig1_bsfc_map, fig3_4_power_limits,
                          fig9_speed, fig10_power, fig11_engine_isa, fig12_regen_zoom, fig13_14_operating_points,
                          fig15_fuel_soc, regen_window, save_figure)
from isasim.maps import full_load_curve
from isasim.reproduce import load_saved
from isasim.units import MPH_TO_M_S, RAD_S_TO_RPM

CYCLE = "nycc"
UNIT = re.compile(r"[\(\[][^\)\]]+[\)\]]")


@pytest.fixture(scope="module")
def conv():
    return isasim.simulate(isasim.load_vehicle("hmmwv"), CYCLE)


@pytest.fixture(scope="module")
def isa():
    return isasim.simulate(isasim.load_vehicle("hmmwv-isa"), CYCLE)


# ------------------------------------------------------------------ helpers
def lines_by_label(fig):
    """label -> [Line2D] over all axes of the figure."""
    out = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            out.setdefault(line.get_label(), []).append(line)
    return out


def legend_labels(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def _numeric(text):
    try:
        float(text.replace("\u2212", "-"))
        return True
    except ValueError:
        return False


def assert_axes_have_units(fig):
    """Every axis label names its unit in brackets or parentheses; categorical axes (text ticks) excepted."""
    fig.canvas.draw()
    for ax in fig.axes:
        if not ax.has_data() and not hasattr(ax, "_colorbar"):
            continue
        if hasattr(ax, "_colorbar"):          # a colour bar: its one label
            label = ax.get_ylabel() or ax.get_xlabel()
            assert UNIT.search(label), f"colour bar label {label!r} without a unit"
            continue
        for name, label, ticks, shared in (
                ("x", ax.get_xlabel(), ax.get_xticklabels(), ax.get_shared_x_axes()),
                ("y", ax.get_ylabel(), ax.get_yticklabels(), ax.get_shared_y_axes())):
            texts = [t.get_text() for t in ticks if t.get_text() and t.get_visible()]
            if texts and not all(_numeric(t) for t in texts):
                continue                      # categorical axis: the tick labels name the categories
            if not texts and not UNIT.search(label):
                # an inner panel of a shared axis (ticks hidden): the panel showing the axis labels it
                siblings = [a for a in shared.get_siblings(ax) if a is not ax]
                assert any(UNIT.search(a.get_xlabel() if name == "x" else a.get_ylabel()) for a in siblings), \
                    f"{ax.get_title()!r}: hidden {name} axis without a labelled sibling"
                continue
            assert UNIT.search(label), f"{ax.get_title()!r}: {name} label {label!r} without a unit"


def title_text(fig):
    return " ".join([fig.get_suptitle()] + [ax.get_title() for ax in fig.axes])


def s(result, name):
    return np.asarray(result.series[name], dtype=float)


# ------------------------------------------------------------------ maps
def test_fig1_bsfc_map(conv):
    veh = conv.vehicle
    fig = fig1_bsfc_map(veh)
    assert isinstance(fig, Figure)
    assert "Fig. 1" in title_text(fig)
    assert_axes_have_units(fig)
    d = fig.isasim_data
    rpm, tq, bsfc = d["speed_rpm"], d["torque_Nm"], d["bsfc_g_kWh"]
    rng = np.random.default_rng(1)
    for _ in range(20):                      # the map plotted is the engine's own BSFC
        i, j = rng.integers(tq.size), rng.integers(rpm.size)
        expect = bsfc_g_kWh(veh.engine, rpm[j] / RAD_S_TO_RPM, tq[i])
        if np.isnan(bsfc[i, j]):
            assert tq[i] > d["full_load_Nm"][j]          # blank only above the full-load curve
        else:
            assert bsfc[i, j] == pytest.approx(expect)
    full = lines_by_label(fig)["full load"][0]
    np.testing.assert_allclose(full.get_ydata(), full_load_curve(veh.engine, rpm / RAD_S_TO_RPM))
    assert float(d["inefficient_threshold_g_kWh"]) == pytest.approx(INEFFICIENT_FACTOR * np.nanmin(bsfc))
    assert any(f"{INEFFICIENT_FACTOR:g} x minimum" in t for t in legend_labels(fig))


def test_fig3_4_power_limits(isa):
    bat = isa.vehicle.battery
    fig = fig3_4_power_limits(isa.vehicle)
    assert "Fig. 3" in title_text(fig) and "Fig. 4" in title_text(fig)
    assert_axes_have_units(fig)
    lines = lines_by_label(fig)
    soc = lines["charging limit"][0].get_xdata() / 100.0
    p_dis, p_chg = module_power_limits(bat, soc)
    np.testing.assert_allclose(lines["charging limit"][0].get_ydata(), p_chg / 1e3)
    np.testing.assert_allclose(lines["discharging limit"][0].get_ydata(), p_dis / 1e3)
    with pytest.raises(ValueError):
        fig3_4_power_limits(isasim.load_vehicle("hmmwv"))


# ------------------------------------------------------------------ time histories
def test_fig9_speed(conv, isa):
    fig = fig9_speed(conv, isa)
    assert "Fig. 9" in title_text(fig)
    assert_axes_have_units(fig)
    labels = legend_labels(fig)
    assert any("conventional" in t for t in labels) and any("ISA" in t for t in labels)
    lines = lines_by_label(fig)
    for r, label in ((conv, "simulated, conventional"), (isa, "simulated, ISA hybrid")):
        (line,) = lines[label]
        np.testing.assert_array_equal(line.get_xdata(), s(r, "time_s"))
        np.testing.assert_allclose(line.get_ydata(), s(r, "speed_m_s") / 0.44704)
    schedules = lines["schedule"]
    assert len(schedules) == 2
    for line, r in zip(schedules, (conv, isa)):
        np.testing.assert_allclose(line.get_ydata(), s(r, "schedule_speed_m_s") / MPH_TO_M_S)
    single = fig9_speed(conv, None)                      # one powertrain alone
    assert len(lines_by_label(single)["schedule"]) == 1
    with pytest.raises(ValueError):
        fig9_speed(None, None)


def test_fig10_power(isa):
    fig = fig10_power(isa)
    assert "Fig. 10" in title_text(fig)
    assert_axes_have_units(fig)
    lines = lines_by_label(fig)
    for label, col in (("driver's power request", "driver_power_request_W"), ("engine power", "engine_power_W"),
                       ("ISA power (+ motor, - generator)", "isa_power_W")):
        np.testing.assert_allclose(lines[label][0].get_ydata(), s(isa, col) / 1e3)
        np.testing.assert_array_equal(lines[label][0].get_xdata(), s(isa, "time_s"))


def test_fig11_engine_isa(conv, isa):
    fig = fig11_engine_isa(conv, isa)
    assert "Fig. 11" in title_text(fig)
    assert_axes_have_units(fig)
    axes = [ax for ax in fig.axes if ax.get_lines()]
    assert len(axes) == 4
    for k, (col, scale) in enumerate((("engine_speed_rad_s", RAD_S_TO_RPM), ("engine_torque_Nm", 1.0))):
        by_label = {ln.get_label(): ln for ln in axes[k].get_lines()}
        assert {"conventional", "ISA hybrid"} <= set(by_label)
        np.testing.assert_allclose(by_label["conventional"].get_ydata(), s(conv, col) * scale)
        np.testing.assert_allclose(by_label["ISA hybrid"].get_ydata(), s(isa, col) * scale)
    isa_torque = [ln for ln in axes[2].get_lines() if ln.get_label() == "ISA hybrid"][0]
    np.testing.assert_allclose(isa_torque.get_ydata(), s(isa, "isa_torque_Nm"))
    soc = [ln for ln in axes[3].get_lines() if ln.get_label() == "ISA hybrid"][0]
    np.testing.assert_allclose(soc.get_ydata(), s(isa, "soc") * 100.0)
    # the hybrid's engine stops at rest; the conventional one idles
    assert s(isa, "engine_speed_rad_s").min() < 1.0 < s(conv, "engine_speed_rad_s").min()


def _braking_stretches(r):
    """(start, stop) sample indices of runs with the brake pressed and the ISA generating (test's own loop)."""
    mask = (s(r, "brake_pedal") > 0) & (s(r, "isa_torque_Nm") < 0)
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, mask.size))
    return out


def test_fig12_regen_zoom(isa):
    t = s(isa, "time_s")
    stretches = _braking_stretches(isa)
    assert stretches, "NYCC should regenerate"
    p = -s(isa, "isa_power_W")
    best = max(stretches, key=lambda ab: (p[ab[0]:ab[1]].sum(), ab[1] - ab[0]))
    t0, t1 = regen_window(isa)
    assert t0 == pytest.approx(max(t[0], t[best[0]] - 5.0))
    assert t1 == pytest.approx(min(t[-1], t[best[1] - 1] + 5.0))

    fig = fig12_regen_zoom(isa)
    assert "Fig. 12" in title_text(fig)
    assert_axes_have_units(fig)
    sel = (t >= t0) & (t <= t1)
    lines = lines_by_label(fig)
    np.testing.assert_array_equal(lines["ISA torque"][0].get_xdata(), t[sel])
    np.testing.assert_allclose(lines["ISA torque"][0].get_ydata(), s(isa, "isa_torque_Nm")[sel])
    np.testing.assert_allclose(lines["SOC"][0].get_ydata(), s(isa, "soc")[sel] * 100.0)
    np.testing.assert_allclose(lines["simulated, ISA hybrid"][0].get_ydata(), s(isa, "speed_m_s")[sel] / MPH_TO_M_S)
    assert lines["ISA torque"][0].get_ydata().min() < 0.0          # it does regenerate in the window

    fig = fig12_regen_zoom(isa, window=(100.0, 130.0))
    x = lines_by_label(fig)["ISA torque"][0].get_xdata()
    assert x[0] >= 100.0 and x[-1] <= 130.0
    with pytest.raises(ValueError):
        fig12_regen_zoom(isa, window=(5000.0, 6000.0))


def test_the_isa_figures_of_a_run_that_cannot_have_them_say_why(conv):
    """Fig. 10 and Fig. 12 of a conventional run raised a bare KeyError ('isa_power_W'), and Fig. 12 of a
    run with regeneration switched off (0.04 kJ) drew its load-point charging while braking as "brake
    regeneration" (a review): a ValueError that says why, which the figure sets turn into a skipped-figure
    note."""
    from isasim.strategies import PaperStrategy
    for fig in (fig10_power, fig12_regen_zoom, regen_window):
        with pytest.raises(ValueError, match="hmmwv on .*: the vehicle has no ISA"):
            fig(conv)
    off = isasim.simulate("hmmwv-isa", "nycc", PaperStrategy(regen=False))
    assert 0.0 <= off.summary()["regen_energy_kJ"] < 1.0
    with pytest.raises(ValueError, match=r"no regenerative braking to show \(0\.\d\d kJ in all, below 1 kJ\)"):
        fig12_regen_zoom(off)


@pytest.mark.parametrize("which", ["conv", "isa"])
def test_fig13_14_operating_points(which, conv, isa):
    r = conv if which == "conv" else isa
    fig = fig13_14_operating_points(r)
    assert ("Fig. 13" if which == "conv" else "Fig. 14") in title_text(fig)
    assert_axes_have_units(fig)
    d = fig.isasim_data
    np.testing.assert_allclose(d["speed_rpm"], s(r, "engine_speed_rad_s") * RAD_S_TO_RPM)
    np.testing.assert_allclose(d["torque_Nm"], s(r, "engine_torque_Nm"))
    # the time spent adds up to the run's duration (every sample is counted once)
    assert d["time_per_cell_s"].sum() == pytest.approx(r.meta["duration_s"], rel=1e-9)
    assert d["time_per_cell_s"].sum() == pytest.approx(r.summary()["duration_s"], rel=1e-9)
    # and the plotted mesh is that histogram
    mesh = [c for ax in fig.axes for c in ax.collections if hasattr(c, "get_array") and c.get_array() is not None
            and np.ma.getdata(c.get_array()).size == d["time_per_cell_s"].size]
    assert mesh and np.ma.sum(mesh[0].get_array()) == pytest.approx(r.meta["duration_s"], rel=1e-9)


def test_load_point_shifting_leaves_the_inefficient_region(conv, isa):
    """Figs. 13 and 14 report the time driven at a BSFC above 1.3 x the minimum; the hybrid's
    generator raises the engine's light-load points, so it spends less time there."""
    t_conv = fig13_14_operating_points(conv).isasim_data["inefficient_time_s"]
    t_isa = fig13_14_operating_points(isa).isasim_data["inefficient_time_s"]
    assert 0.0 < t_isa < 0.85 * t_conv                     # nycc: 162 s against 216 s


def test_fig15_fuel_soc(conv, isa):
    fig = fig15_fuel_soc(conv, isa)
    assert "Fig. 15" in title_text(fig)
    assert_axes_have_units(fig)
    labels = legend_labels(fig)
    assert any(t.startswith("conventional") for t in labels) and any(t.startswith("ISA hybrid") for t in labels)
    fuel_lines = [ln for ln in fig.axes[0].get_lines()]
    assert len(fuel_lines) == 2
    for line, r in zip(fuel_lines, (conv, isa)):
        t, f = s(r, "time_s"), s(r, "fuel_rate_kg_s")
        np.testing.assert_allclose(line.get_ydata()[1:], np.cumsum(np.diff(t) * 0.5 * (f[1:] + f[:-1])))
        assert line.get_ydata()[-1] == pytest.approx(r.summary()["fuel_kg"], rel=0.01)
    soc = [ln for ln in fig.axes[1].get_lines()]
    assert len(soc) == 1
    np.testing.assert_allclose(soc[0].get_ydata(), s(isa, "soc") * 100.0)


def test_fig15_legend_names_the_runs_total_and_its_charge_correction_apart(isa):
    """The legend's "run total" is what the loop burned; a run whose fuel was corrected to zero battery
    energy change (SAE J1711-style) shows the correction and the corrected fuel as such, also when
    drawn by a forked process from pickled arguments (the drawing process's way)."""
    import pickle
    from isasim.simulation.charge_balance import correct_at_rate
    fixed = correct_at_rate(isa, 0.06e-6, "test correction")
    burned, correction = fixed.totals["fuel_kg"], fixed.fuel_correction_kg
    assert correction < -0.001 and fixed.summary()["fuel_kg"] == pytest.approx(burned + correction)
    for run in (fixed, pickle.loads(pickle.dumps(fixed))):
        [label] = [t for t in legend_labels(fig15_fuel_soc(None, run)) if t.startswith("ISA hybrid:")]
        curve = fig15_fuel_soc(None, run).isasim_data["isa cumulative_fuel_kg"][-1]
        assert label == (f"ISA hybrid: {curve:.3f} kg (run total {burned:.3f} kg; {correction:+.3f} kg SOC "
                         f"correction to zero battery energy change: {burned + correction:.3f} kg)")
    [plain] = [t for t in legend_labels(fig15_fuel_soc(None, isa)) if t.startswith("ISA hybrid:")]
    assert plain.endswith(f"(run total {isa.totals['fuel_kg']:.3f} kg)") and "correction" not in plain


def test_fig15_caption_follows_the_runs_charge_balance(isa):
    """The report's Fig. 15 caption says what the hybrid run's data say: a searched initial SOC that
    balances, a J1711 correction of a run whose SOC moved, or neither (and no hybrid: no SOC claim)."""
    from dataclasses import replace
    from isasim.plots.captions import CAPTIONS, fig15_caption
    from isasim.simulation.charge_balance import correct_at_rate
    s0, s1 = isa.initial_state["soc"], isa.final_state["soc"]
    assert abs(s1 - s0) > 0.005                                     # (nycc from 0.5: the SOC moves)
    assert fig15_caption(None) == CAPTIONS["fig15_fuel_soc"]
    plain = fig15_caption(isa)
    assert f"does not end at the SOC it started at: its SOC goes from {s0:.3f} to {s1:.3f}" in plain
    assert "not corrected for that battery energy change" in plain and "charge-balanced" not in plain
    fixed = correct_at_rate(isa, 0.06e-6, "test correction")
    c, burned = fixed.fuel_correction_kg, fixed.totals["fuel_kg"]
    text = fig15_caption(fixed)
    assert (f"corrected by {c:+.3f} kg to zero battery energy change (SAE J1711-style), from the {burned:.3f} kg "
            f"the run burned to {burned + c:.3f} kg") in text and "charge-balanced" not in text
    searched = replace(isa, final_state={**isa.final_state, "soc": s0 + 0.001},
                       meta={**isa.meta, "charge_balance_method": "search"})
    text = fig15_caption(searched)
    assert "charge-balanced by its initial SOC, searched" in text and f"from {s0:.3f} to {s0 + 0.001:.3f}" in text
    assert "its fuel is not corrected." in text


def test_optimal_figure_legend_gives_the_paper_runs_own_initial_soc(isa):
    """fig_optimal's legend said "from 50 %" whatever the run's initial SOC; it quotes the run's."""
    from dataclasses import replace
    from isasim.plots.optimal import fig_optimal
    n = int(s(isa, "time_s")[-1])
    trajectory = {"dt_s": 1.0, "soc": np.full(n + 1, 0.6), "isa_torque_Nm": np.zeros(n)}
    moved = replace(isa, series={**isa.series, "soc": isa.series["soc"] + 0.1123})
    labels = legend_labels(fig_optimal(trajectory, moved))
    assert "paper's strategy (forward, from 61 %, as run)" in labels, labels
    assert "paper's strategy (forward, from 50 %, as run)" in legend_labels(fig_optimal(trajectory, isa))


# ------------------------------------------------------------------ energy and Table 3
def test_energy_flow(conv, isa):
    fig = energy_flow({"conventional": conv, "isa": isa})
    assert_axes_have_units(fig)
    sums = {"conventional": 0.0, "isa": 0.0}
    for ax in fig.axes:
        for patch in ax.patches:
            name, term, width = patch.isasim_term
            assert patch.get_width() == pytest.approx(abs(width))
            sums[name] += width
    for name, r in (("conventional", conv), ("isa", isa)):
        audit = r.energy_audit()
        fuel_MJ = audit["fuel_J"] / 1e6
        # the segments add up to the fuel energy, to the audit's residual
        assert abs(sums[name] - fuel_MJ) <= abs(audit["residual_J"]) / 1e6 + 1e-9 * fuel_MJ
        assert abs(sums[name] - fuel_MJ) <= 1e-3 * fuel_MJ
        assert fig.isasim_data[f"{name} fuel_MJ"] == pytest.approx(fuel_MJ)
        np.testing.assert_allclose(fig.isasim_data[name].sum(), sums[name])
    assert "fuel energy" in legend_labels(fig)
    hybrid_terms = fig.isasim_data["isa term_names"]
    assert "isa_loss_J" in hybrid_terms and "isa_loss_J" not in fig.isasim_data["conventional term_names"]


def fake_report():
    runs = {"conventional": {"fuel_kg": 3.0, "mpg": 10.0}, "isa": {"fuel_kg": 2.9, "mpg": 10.5},
            "no_shutoff": {"fuel_kg": 2.95}, "no_regen": {"fuel_kg": 2.92}, "no_load_point": {"fuel_kg": 2.93}}
    return {"table2": rep.table2(runs), "table3": rep.table3(runs), "paper": rep.PAPER, "runs": runs}


def test_ablation_bars():
    report = fake_report()
    fig = ablation_bars(report)
    assert_axes_have_units(fig)
    ax_s, ax_k = fig.axes[:2]
    t3, paper = report["table3"], report["paper"]["table3"]
    keys = ("shutoff_pct", "regen_pct", "load_point_pct", "interaction_pct")
    heights = [p.get_height() for p in ax_s.patches]
    ours, theirs = heights[:4], heights[4:]
    np.testing.assert_allclose(ours, [t3[k] for k in keys], atol=1e-9)
    assert ours[:3] == pytest.approx([50.0, 20.0, 30.0])
    np.testing.assert_allclose(theirs[:3], [paper[k] for k in keys[:3]])
    assert theirs[3] == 0.0 and np.isnan(fig.isasim_data["paper_pct"][3])     # the paper gives no interaction
    kg = [p.get_height() for p in ax_k.patches]
    np.testing.assert_allclose(kg[:3], [t3["contributions_kg"][k] for k in ("shutoff", "regen", "load_point")])
    assert kg[3:5] == [0.0, 0.0] and np.isnan(fig.isasim_data["contributions_kg"][3:5]).all()  # no such runs
    assert kg[5] == pytest.approx(t3["saving_kg"])
    assert {"isasim", "paper (Table 3)"} <= set(legend_labels(fig))


def test_save_figure(tmp_path, conv):
    paths = save_figure(fig9_speed(conv), tmp_path / "out", "speed")
    assert [p.name for p in paths] == ["speed.png", "speed.svg"]
    png, svg = paths
    assert png.stat().st_size > 1000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert svg.stat().st_size > 1000 and b"<svg" in svg.read_bytes()[:2000]


def test_a_figure_of_the_same_data_is_the_same_bytes(tmp_path, conv):
    """Saved twice, the same figure is byte for byte the same PNG and SVG (matplotlib's random SVG
    ids are salted with the figure's name, and neither file has a date): outputs diff clean."""
    a = save_figure(fig9_speed(conv), tmp_path / "a", "speed")
    b = save_figure(fig9_speed(conv), tmp_path / "b", "speed")
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes(), x.name


def test_figures_drawn_in_parallel_are_those_drawn_in_turn(tmp_path, conv):
    """Two forked drawing processes write the same PNG bytes, in the builders' order, and a
    figure the data do not allow is skipped with its note either way."""
    from isasim.plots.sets import run_builders, write_figures

    def refuse():
        raise ValueError("no data for it")

    builders = run_builders(conv)[:2] + [("refused", refuse)]
    notes = {1: [], 2: []}
    written = {n: write_figures(builders, tmp_path / str(n), log=notes[n].append, workers=n) for n in (1, 2)}
    assert list(written[1]) == list(written[2]) == [stem for stem, _ in builders[:2]]
    for stem in written[1]:
        png = [paths[0].read_bytes() for paths in (written[1][stem], written[2][stem])]
        assert png[0] == png[1] and len(png[0]) > 1000
    assert notes[1] == notes[2] == ["figure refused skipped: no data for it\n"]


def test_the_drawing_process_draws_what_the_job_draws_in_turn(tmp_path, conv, isa):
    """A drawing process (isasim.plots.drawing) draws its first builders, then each batch the job
    sends (by name and pickled arguments), each figure once: the same PNG bytes as drawn in turn."""
    from isasim.plots.drawing import drawing_process
    from isasim.plots.sets import run_figure_builders, vehicle_builders, write_figures
    with drawing_process(tmp_path / "p", "isasim.plots.sets:vehicle_builders", conv.vehicle, isa.vehicle) as d:
        assert d is not None                            # (Linux, 2 cores: started)
        d.draw("isasim.plots.sets:run_figure_builders", conv, isa)
        d.draw("isasim.plots.sets:vehicle_builders", conv.vehicle, isa.vehicle)     # already drawn: not again
        drawn = d.outcomes()
    builders = vehicle_builders(conv.vehicle, isa.vehicle) + run_figure_builders(conv, isa)
    assert list(drawn) == [stem for stem, _ in builders]
    in_turn = write_figures(builders, tmp_path / "t", workers=1)
    got = write_figures(builders, tmp_path / "unused", drawn=drawn)
    assert list(got) == list(in_turn)
    for stem in in_turn:
        assert got[stem][0].read_bytes() == in_turn[stem][0].read_bytes()
    assert not (tmp_path / "unused").exists()           # (nothing left to draw)


def _timed_figure(log, pause_s=0.3):
    """A builder of a small figure that writes when it started and ended into ``log`` (one line each)."""
    def build():
        import time
        with open(log, "a") as fh:
            fh.write(f"start {time.monotonic()}\n")
        time.sleep(pause_s)
        fig = Figure(figsize=(2, 2))
        fig.add_subplot().plot([0, 1], [0, 1])
        with open(log, "a") as fh:
            fh.write(f"end {time.monotonic()}\n")
        return fig
    return build


def test_figures_are_drawn_by_a_process_each_at_most_workers_at_once(tmp_path):
    """One forked process a figure, two at a time (none waits for a batch's slowest): the outcomes in
    the builders' order, each figure written once."""
    from isasim.plots.sets import _draw_all
    log = tmp_path / "times"
    builders = [(f"f{i}", _timed_figure(log)) for i in range(5)]
    outcomes = _draw_all(builders, tmp_path / "out", 2)
    assert [paths[0].rsplit("/", 1)[1] for paths, _ in outcomes] == [f"f{i}.png" for i in range(5)]
    events = sorted((float(t), kind) for kind, t in (line.split() for line in log.read_text().splitlines()))
    running = peak = 0
    for _, kind in events:
        running += 1 if kind == "start" else -1
        peak = max(peak, running)
    assert peak == 2 and len(events) == 10


def broken_figure():
    raise RuntimeError("drawing bug")


def test_a_figure_that_raises_in_its_process_raises_in_the_caller_with_its_traceback(tmp_path):
    from isasim.plots.sets import _draw_all
    builders = [("fine", _timed_figure(tmp_path / "times", 0.0)), ("broken", broken_figure)]
    with pytest.raises(RuntimeError, match="drawing bug") as raised:
        _draw_all(builders, tmp_path, 2)
    assert "broken_figure" in str(raised.value.__cause__)         # (where it was raised, in its process)


def test_a_figure_whose_process_dies_is_named(tmp_path):
    from isasim.plots.sets import _draw_all

    def dies():
        os._exit(9)

    with pytest.raises(RuntimeError, match="figure gone: its drawing process ended without drawing it"):
        _draw_all([("fine", _timed_figure(tmp_path / "times", 0.0)), ("gone", dies)], tmp_path, 2)


class TwoArgumentError(Exception):
    """An exception that pickles but does not unpickle (its __init__ takes more than its args)."""

    def __init__(self, field, reason):
        super().__init__(f"{field}: {reason}")


def unpicklable_failure():
    raise TwoArgumentError("soc", "all NaN")


def test_an_exception_that_does_not_unpickle_still_names_the_figure_and_its_error(tmp_path):
    from isasim.plots.sets import _draw_all
    with pytest.raises(RuntimeError, match=r"figure odd: TwoArgumentError\('soc: all NaN'\)") as raised:
        _draw_all([("fine", _timed_figure(tmp_path / "times", 0.0)), ("odd", unpicklable_failure)], tmp_path, 2)
    assert "unpicklable_failure" in str(raised.value.__cause__)
    assert mp.active_children() == []                            # (each figure's process joined)


def test_outcomes_that_come_with_a_failure_are_kept(tmp_path):
    """Two figures' processes done at once, the failed one read first: the other's outcome is kept."""
    import time
    from multiprocessing.connection import wait
    from isasim.plots.sets import Forks
    forks = Forks(tmp_path)
    forks.start("failed", broken_figure)
    forks.start("drawn", _timed_figure(tmp_path / "times", 0.0))
    readers = forks.connections()
    deadline = time.monotonic() + 30
    while len(wait(readers, 0.05)) < 2 and time.monotonic() < deadline:
        pass
    outcomes = {}
    with pytest.raises(RuntimeError, match="drawing bug"):
        forks.finished(readers, outcomes)
    assert list(outcomes) == ["drawn"] and (tmp_path / "drawn.png").is_file()


def test_forking_a_figure_leaves_this_process_s_garbage_collection_as_it_was(tmp_path):
    """The child freezes what it inherits, not this process: a young garbage cycle here is collected
    by a young collection, and an application's own frozen objects stay frozen."""
    import gc
    import weakref
    from isasim.plots.sets import _draw_all

    class Cycle:
        pass

    gc.collect()
    gc.disable()
    try:
        gc.freeze()
        frozen = gc.get_freeze_count()
        garbage = Cycle()
        garbage.itself = garbage
        alive = weakref.ref(garbage)
        del garbage
        _draw_all([(f"f{i}", _timed_figure(tmp_path / "times", 0.0)) for i in range(2)], tmp_path, 2)
        assert gc.get_freeze_count() == frozen
        gc.collect(0)
        assert alive() is None
    finally:
        gc.unfreeze()
        gc.enable()


def test_figures_are_drawn_in_turn_beside_another_thread_or_when_a_fork_is_refused(tmp_path, monkeypatch):
    """A fork beside a running thread may hang the child on a lock the thread held; a refused fork
    (a process limit) leaves the figures to this process: drawn in turn, the same files."""
    import threading
    from isasim.plots.sets import Forks, _draw_all
    pids = tmp_path / "pids"

    def figure(i):
        def build():
            with open(pids, "a") as fh:
                fh.write(f"{os.getpid()}\n")
            return _timed_figure(tmp_path / "times", 0.0)()
        return (f"f{i}", build)

    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        _draw_all([figure(i) for i in range(3)], tmp_path / "threads", 2)
    finally:
        stop.set()
        thread.join()
    assert set(pids.read_text().split()) == {str(os.getpid())}
    pids.unlink()
    started = Forks.start

    def refused_after_one(self, stem, build):
        if len(self):
            raise BlockingIOError(11, "Resource temporarily unavailable")
        started(self, stem, build)

    monkeypatch.setattr(Forks, "start", refused_after_one)
    outcomes = _draw_all([figure(i) for i in range(3)], tmp_path / "refused", 2)
    assert [paths[0].rsplit("/", 1)[1] for paths, _ in outcomes] == ["f0.png", "f1.png", "f2.png"]
    assert len(set(pids.read_text().split())) == 2                # f0 forked, f1 and f2 drawn here


def endless_figure(out_dir):
    """A batch of one figure that writes files into ``out_dir`` until its process is ended."""
    def build():
        from pathlib import Path
        n = 0
        while True:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            (Path(out_dir) / f"tick{n % 10}").write_text("x")
            n += 1
    return [("endless", build)]


def test_an_ended_drawing_leaves_no_process_writing(tmp_path):
    """At a Ctrl-C the job ends its drawing process and then removes its staging directory: by then no
    figure's process may be left to write into it (one recreated it)."""
    import shutil
    import time
    from isasim.plots.drawing import drawing_process
    out = tmp_path / "staging"
    with drawing_process(tmp_path / "figures", f"{__name__}:endless_figure", str(out)) as d:
        deadline = time.monotonic() + 30
        while not (out / "tick0").exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        d.kill()                                               # (what the Ctrl-C's clean-up calls)
        shutil.rmtree(out)
        time.sleep(0.3)
        assert not out.exists()


def refused_and_broken(conv):
    """A batch of three: a skip, a figure that raises, and one after it."""
    from isasim.plots.sets import run_builders

    def refuse():
        raise ValueError("no data for it")

    def broken():
        raise RuntimeError("drawing bug")

    return [("refused", refuse), ("broken", broken)] + [b for b in run_builders(conv) if b[0] == "fig09_speed"]


def test_a_figure_that_fails_in_the_drawing_process_is_drawn_again_and_reported_by_the_job(tmp_path, conv):
    """An error in the drawing process is not lost there: the figure and those after it are missing
    from the outcomes, so the job draws them itself and the error is raised where the user sees it."""
    from isasim.plots.drawing import drawing_process
    from isasim.plots.sets import write_figures
    builders = refused_and_broken(conv)
    with pytest.raises(RuntimeError, match="drawing bug"):
        with drawing_process(tmp_path, f"{__name__}:refused_and_broken", conv) as d:
            d.draw("isasim.plots.sets:vehicle_builders", conv.vehicle, None)    # (after the error: not drawn)
            drawn = d.outcomes()
            assert set(drawn) <= {"refused"}         # (drawn before the error, when it came first)
            write_figures(builders, tmp_path, drawn=drawn, workers=1)


def test_a_killed_drawing_process_leaves_its_figures_to_the_job(tmp_path, conv, isa):
    """A drawing process that died (killed, out of memory) costs only time: the job draws all."""
    from isasim.plots.drawing import drawing_process
    from isasim.plots.sets import vehicle_builders, write_figures
    with drawing_process(tmp_path, "isasim.plots.sets:vehicle_builders", conv.vehicle, isa.vehicle) as d:
        d._proc.kill()
        d._proc.join()
        d.draw("isasim.plots.sets:run_figure_builders", conv, isa)       # (to a dead process: no error)
        assert d.outcomes() == {}
    written = write_figures(vehicle_builders(conv.vehicle, isa.vehicle), tmp_path, drawn=d.outcomes(), workers=1)
    assert list(written) == ["fig01_bsfc_map", "fig03_04_power_limits"]


def no_figures(*args):
    """A batch of no figure (a drawing process to test its spool alone)."""
    return []


def test_a_spool_left_by_a_killed_job_is_swept_and_batches_do_not_stay_on_disk(tmp_path, monkeypatch):
    """A job ended by SIGTERM or SIGKILL runs no clean-up and its drawing process ends with it: the
    next job's removes the spool (a batch of pickled runs, 11 MB for reproduce's), and only that; a
    batch is removed from the spool once the drawing process has read it."""
    import subprocess
    import tempfile
    from isasim.plots.drawing import drawing_process
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    gone = subprocess.Popen(["true"])
    gone.wait()
    stale = tmp_path / f"isasim-drawing-{gone.pid}-abc123"
    stale.mkdir()
    (stale / "batch-1.pickle").write_bytes(b"x")
    foreign = tmp_path / f"isasim-drawing-{gone.pid}-def456"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not ours")
    with drawing_process(tmp_path / "figures", f"{__name__}:no_figures") as d:
        assert d is not None
        d.draw(f"{__name__}:no_figures", "an argument")
        assert d.outcomes() == {}
        assert os.listdir(d._spool) == []                # (read, then removed)
    assert not stale.exists() and foreign.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [foreign.name]


def test_a_batch_that_cannot_be_spooled_is_drawn_by_the_job(tmp_path, monkeypatch):
    """A full temporary disk while a batch is pickled does not stop the job: the batch is not sent,
    and the job draws its figures itself."""
    import errno
    import isasim.plots.drawing as drawing
    from isasim.plots.sets import vehicle_builders, write_figures

    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    veh = isasim.load_vehicle("hmmwv")
    with drawing.drawing_process(tmp_path, f"{__name__}:no_figures") as d:
        monkeypatch.setattr(drawing.pickle, "dump", no_space)
        d.draw("isasim.plots.sets:vehicle_builders", veh, None)
        monkeypatch.undo()
        assert d.outcomes() == {}
        assert os.listdir(d._spool) == []
    written = write_figures(vehicle_builders(veh, None), tmp_path, drawn=d.outcomes(), workers=1)
    assert list(written) == ["fig01_bsfc_map"]


def test_a_drawing_process_whose_parent_ended_before_it_started_ends_too(tmp_path, monkeypatch):
    """A figure's process ends with the process that forked it, also when that one was killed between
    the fork and the figure's start (its parent is then another process): it does not draw on alone,
    holding the drawing process's pipe (the job would wait for its end for ever)."""
    import time
    import isasim.plots.sets as sets
    seen = []

    class Recorder:                                   # the fork context: what each figure's process starts with
        def Pipe(self, duplex=True):
            return mp.Pipe(duplex)

        def Process(self, target, args, name=None):
            seen.append((target, args))
            return types.SimpleNamespace(start=lambda: None)

    monkeypatch.setattr(sets.mp, "get_context", lambda method: Recorder())
    marker = tmp_path / "drew on alone"
    first = os.fork()
    if first == 0:                                    # the drawing process: starts a figure, forks, is killed
        try:
            sets.Forks(tmp_path).start("a", None)
            target, args = seen[0]
            me = os.getpid()
            if os.fork() == 0:                        # the figure's process, started after its parent ended
                while os.getppid() == me:
                    time.sleep(0.005)
                _, writer = mp.Pipe(False)            # (its own: the recorded one is closed in the parent)
                target(writer, *args[1:])
                marker.write_text("yes")
        finally:
            os._exit(0)
    os.waitpid(first, 0)
    time.sleep(1.0)
    assert not marker.exists()


def test_no_drawing_process_on_one_core(tmp_path, conv, monkeypatch):
    import isasim.plots.drawing as drawing
    monkeypatch.setattr(drawing, "usable_cores", lambda: 1)
    with drawing.drawing_process(tmp_path, "isasim.plots.sets:vehicle_builders", conv.vehicle, None) as d:
        assert d is None
    assert not list(tmp_path.iterdir())


def test_the_jobs_process_needs_no_matplotlib_to_name_caption_and_report_figures():
    """reproduce's own process imports neither matplotlib nor the figure modules: the drawing process
    does (about 30 MiB of the job's peak RSS, issue 12)."""
    import subprocess
    import sys
    code = ("import sys, isasim.reproduce, isasim.report, isasim.plots.drawing, isasim.plots.captions, isasim.plots\n"
            "print(isasim.reproduce.output_names()[-1], 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["figures/table3_ablation.svg", "False"]


def test_the_lazy_plots_package_still_gives_its_submodules_as_attributes():
    """``import isasim.plots`` imports its modules on first use; its submodules are still reached as
    its attributes (``isasim.plots.traces.REGEN_PAD_S``), as when it imported them all."""
    import subprocess
    import sys
    code = ("import isasim.plots as p\n"
            "print(p.traces.REGEN_PAD_S, p.maps.INEFFICIENT_FACTOR, p.sets.save_figure is p.save_figure)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["5.0", "1.3", "True"]


def test_inefficient_time_is_the_maps_bsfc_at_each_sample(conv, isa):
    """Figs. 13-14's inefficient time takes each sample's BSFC as n_cyl m_f / (4 pi T) (the fuel per
    cycle over the brake work per cycle); that is the map's BSFC at the sample's speed and torque
    (bsfc_g_kWh, which inverts the torque table), sample by sample."""
    from isasim.components.engine import FOUR_PI
    from isasim.plots.operating_points import inefficient_time_s
    from isasim.plots._common import sample_dt, series
    for r in (conv, isa):
        e = r.vehicle.engine
        w, tq = series(r, "engine_speed_rad_s"), series(r, "engine_torque_Nm")
        on = (w > 1.0) & (tq > 0.0)
        from_cycle = e.n_cyl * series(r, "fuel_per_cycle_mg")[on] * 1e-6 / (FOUR_PI * tq[on]) * 3.6e9
        from_map = np.array([bsfc_g_kWh(e, float(a), float(b)) for a, b in zip(w[on], tq[on])])
        np.testing.assert_allclose(from_cycle, from_map, rtol=1e-9)
        threshold = float(np.median(from_map))
        assert inefficient_time_s(r, e, threshold) == pytest.approx(np.sum(from_map > threshold) * sample_dt(r))


# ------------------------------------------------------------------ saved runs and the command line
def test_saved_run_round_trip(tmp_path, isa):
    """A saved run directory reads back into the Result's arrays, audit and figures."""
    d = tmp_path / "run"
    isa.save(d)
    kind, results, report = load_saved(d)
    assert kind == "run" and report is None
    saved = results["run"]
    assert saved.vehicle.name == "hmmwv-isa"
    for col in ("time_s", "speed_m_s", "soc", "isa_torque_Nm", "fuel_rate_kg_s"):
        np.testing.assert_array_equal(saved.series[col], isa.series[col])
    assert saved.energy_audit() == isa.energy_audit()
    fig_a, fig_b = fig15_fuel_soc(None, saved), fig15_fuel_soc(None, isa)
    np.testing.assert_allclose(fig_a.isasim_data["isa cumulative_fuel_kg"], fig_b.isasim_data["isa cumulative_fuel_kg"])


def test_cli_plot_and_run_plot(tmp_path, capsys, isa):
    d = tmp_path / "run"
    isa.save(d)
    assert main(["plot", str(d)]) == 0
    figs = sorted(p.name for p in (d / "figures").iterdir())
    assert "fig14_operating_points_isa.png" in figs and "fig12_regen_zoom.svg" in figs
    assert all((d / "figures" / name).stat().st_size > 0 for name in figs)
    mtimes = {p: p.stat().st_mtime_ns for p in (d / "figures").iterdir()}
    capsys.readouterr()
    assert main(["plot", str(d)]) == 2                       # nothing overwritten without --force
    assert "already exists" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in (d / "figures").iterdir()} == mtimes
    assert main(["plot", str(d), "--force"]) == 0

    assert main(["plot", str(tmp_path / "nothing")]) == 2
    assert "no such directory" in capsys.readouterr().err
    assert main(["run", "--vehicle", "hmmwv", "--cycle", "nycc", "--plot"]) == 2
    assert "--plot needs --out" in capsys.readouterr().err


def test_cli_run_plot_conventional(tmp_path, capsys):
    path = tmp_path / "short.csv"
    path.write_text("time_s,speed_mph\n" + "".join(f"{t},{min(1.5 * t, 25.0) if t < 60 else max(0.0, 25.0 - 2.0 * (t - 60)):g}\n"
                                                   for t in range(91)))
    out = tmp_path / "conv"
    assert main(["run", "--vehicle", "hmmwv", "--cycle", str(path), "--out", str(out), "--plot"]) == 0
    names = sorted(p.stem for p in (out / "figures").glob("*.png"))
    assert names == ["energy_flow", "fig09_speed", "fig13_operating_points_conventional", "fig15_fuel_soc"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["vehicle"] == "hmmwv"
    capsys.readouterr()
    assert main(["run", "--vehicle", "hmmwv", "--cycle", str(path), "--out", str(out), "--plot"]) == 2
    assert "already exists" in capsys.readouterr().err
