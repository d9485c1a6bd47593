"""Figures of the paper (Figs. 1, 3, 4, 9-15), the energy flow and the Table 3 bars.

Every function takes :class:`~isasim.Result` objects (simulated, or read back with
:meth:`Result.load <isasim.Result.load>`) and the vehicle parameters they carry, only looks up their
arrays and the vehicle's maps (nothing is simulated), and returns a
:class:`matplotlib.figure.Figure` on an Agg canvas whose ``isasim_data`` dict holds the
arrays plotted.  ``save_figure(fig, out_dir, stem)`` writes PNG and SVG.

* :mod:`.maps`: ``fig1_bsfc_map(vehicle)``, ``fig3_4_power_limits(vehicle)``
* :mod:`.traces`: ``fig9_speed(conv, isa)``, ``fig10_power(isa)``, ``fig11_engine_isa(conv, isa)``,
  ``fig12_regen_zoom(isa, window=None)``, ``fig15_fuel_soc(conv, isa)``
* :mod:`.operating_points`: ``fig13_14_operating_points(result)``
* :mod:`.energy`: ``energy_flow(results)``, ``ablation_bars(report)``
"""
import importlib

#: Each public name -> the submodule that defines it: imported on first use (PEP 562), so that
#: ``isasim.plots.captions`` (and :mod:`.drawing`) can be read without importing matplotlib.
_WHERE = {
    "ablation_bars": "energy", "energy_flow": "energy",
    "fig1_bsfc_map": "maps", "fig3_4_power_limits": "maps",
    "fig13_14_operating_points": "operating_points",
    "save_figure": "sets",
    "fig9_speed": "traces", "fig10_power": "traces", "fig11_engine_isa": "traces", "fig12_regen_zoom": "traces",
    "fig15_fuel_soc": "traces", "regen_window": "traces",
    "CAPTIONS": "captions", "REPRODUCE_STEMS": "captions", "INEFFICIENT_FACTOR": "captions",
}

__all__ = list(_WHERE)


#: The submodules that ``import isasim.plots`` bound as attributes when it imported them all
#: (``isasim.plots.traces.REGEN_PAD_S``): imported on first use too.
_SUBMODULES = ("captions", "drawing", "energy", "maps", "operating_points", "optimal", "sets", "sweep", "traces")


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name not in _WHERE:
        raise AttributeError(f"module 'isasim.plots' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)


def __dir__():
    return sorted(set(globals()) | set(__all__))
