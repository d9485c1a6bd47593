"""Golden summaries: every packaged vehicle x schedule against tests/golden/summaries.json (1e-9 relative).

A failure lists what moved.  If the change was deliberate, regenerate with
``python tools/make_golden.py`` in the same commit and say in its message what moved and why.
"""
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("make_golden", ROOT / "tools" / "make_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_golden_summaries_unchanged():
    tool = _tool()
    stored = json.loads(tool.GOLDEN.read_text())
    moved = tool.compare(stored, tool.compute())
    assert not moved, "golden summaries moved:\n" + "\n".join(moved[:40])


def test_compare_sees_a_change_in_the_ninth_digit():
    tool = _tool()
    stored = {"a|b": {"fuel_kg": 3.0, "cycle": "b"}}
    assert tool.compare(stored, {"a|b": {"fuel_kg": 3.0 * (1 + 1e-10), "cycle": "b"}}) == []
    assert tool.compare(stored, {"a|b": {"fuel_kg": 3.0 * (1 + 1e-8), "cycle": "b"}})
    assert tool.compare(stored, {"a|b": {"fuel_kg": 3.0, "cycle": "c"}})
    assert tool.compare(stored, {"a|b": {"fuel_kg": 3.0}})


def test_no_packaged_vehicle_and_schedule_warns():
    """docs/ROBUSTNESS.md: the summaries' warnings and invalid lists are empty on every packaged vehicle and
    schedule (the golden summaries, which test_golden_summaries_unchanged keeps those of the code)."""
    stored = json.loads(_tool().GOLDEN.read_text())
    said = {k: s["warnings"] + s["invalid"] for k, s in stored.items() if s["warnings"] or s["invalid"]}
    assert len(stored) == 42 and said == {}


def test_both_powertrains_have_the_same_summary_keys_but_the_hybrids_own():
    """A conventional summary lacked friction_brake_energy_kJ (a conventional truck brakes by friction alone)
    and strategy, which broke scripts comparing trucks (a review)."""
    import isasim
    conv = isasim.simulate("hmmwv", "nycc")
    c, h = conv.summary(), isasim.simulate("hmmwv-isa", "nycc").summary()
    assert set(c) <= set(h)
    assert c["friction_brake_energy_kJ"] == conv.totals["friction_brake_J"] / 1e3 > 0.0 and c["strategy"] == "none"
    assert h["strategy"] == "paper"
