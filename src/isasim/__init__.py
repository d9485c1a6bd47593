"""isasim: forward-dynamic simulation of conventional and ISA mild-hybrid powertrains.

>>> import isasim
>>> result = isasim.simulate(isasim.load_vehicle("hmmwv"), isasim.load_cycle("paper-combined"))
>>> result.summary()["fuel_kg"]  # doctest: +SKIP
"""
from .cycles import Cycle, list_cycles, load_cycle
from .errors import InputError
from .simulation.result import Result
from .simulation.simulate import simulate
from .vehicle import Vehicle, list_vehicles, load_vehicle

__version__ = "0.1.0"
__all__ = ["Cycle", "InputError", "Result", "Vehicle", "list_cycles", "list_vehicles",
           "load_cycle", "load_vehicle", "simulate", "__version__"]
