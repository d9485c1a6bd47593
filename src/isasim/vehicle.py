"""Vehicles: a TOML file a user can copy and edit, validated and turned into component parameters.

``load_vehicle("hmmwv")`` loads a packaged vehicle; ``load_vehicle("my_truck.toml")``
a user file.  A file may start with ``extends = "hmmwv"`` (a packaged name or a
path) and then give only the keys it changes.  Every key carries its unit in its
name; speeds of the engine are in rpm and shift points in mph because that is how
they are quoted, and are converted to SI here.  See :data:`SCHEMA` for every key,
its meaning and its accepted range; docs/MODEL.md for the values and sources.  The engine's
tables may also be VECTO ``.vmap`` / ``.vfld`` files or CSV in other units
(:mod:`isasim.formats.engine_tables`, docs/FORMATS.md).
"""
from __future__ import annotations

import functools
import importlib.resources
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .components.accessories import AccessoryParams
from .components.battery import BatteryParams, build_battery
from .components.isa import IsaParams, build_isa
from .components.driver import DriverParams
from .components.driveline import DrivelineParams
from .components.engine import EngineParams
from .components.engine_map import build_engine_tables
from .components.engine_scaling import FAMILIES, FUELS, capacity_scale_for_stall, family_tables
from .components.torque_converter import TorqueConverterParams
from .components.shift_schedule import (HYSTERESIS, MIN_TIME_IN_GEAR_S, generic_lockup, generic_shift_lines,
                                        peak_torque_speed)
from .components.transmission import TransmissionParams, check_hysteresis
from .components.vehicle_body import BodyParams
from .errors import InputError, InputWarning, warn_user
from .formats.engine_tables import read_engine_table
from .road_load import LB_TO_KG, body_terms, coefficients_SI
from .schema import Field, load_toml, merge, validate
from .units import MPH_TO_M_S, RPM_TO_RAD_S


def F(lo, hi, doc, **kw):
    """A float field in [lo, hi]."""
    return Field("float", lo, hi, doc, **kw)


SCHEMA = {
    "": {
        "name": Field("str", doc="vehicle name"),
        "description": Field("str", doc="one-line description", optional=True, default=""),
        "extends": Field("str", doc="packaged vehicle or path this file modifies", optional=True),
    },
    "body": {
        "test_mass_kg": F(500, 30000, "test mass incl. payload [kg] (or etw_lb)", optional=True),
        "etw_lb": F(1000, 66000, "equivalent test weight, the dynamometer's inertia class [lb] (or test_mass_kg)",
                    optional=True),
        "drag_area_m2": F(0.1, 20, "drag coefficient x frontal area Cd*A [m^2] (or [road_load])", optional=True),
        "air_density_kg_m3": F(0.5, 1.5, "air density [kg/m^3]"),
        "rolling_resistance": F(0.001, 0.1, "rolling-resistance coefficient Crr [-] (or [road_load])",
                                optional=True),
        "wheel_radius_m": F(0.1, 1.5, "tyre rolling radius [m]"),
        "heave_stiffness_N_m": F(1e3, 1e8, "lumped vertical stiffness, suspension in series with tyres [N/m]"),
        "heave_damping_Ns_m": F(0, 1e7, "lumped vertical damping [N*s/m]"),
        "added_mass_kg": F(0, 10000, "mass added to the test mass, e.g. a hybrid's machine and pack [kg]",
                           optional=True, default=0.0),
    },
    "road_load": {      # a coast-down's road force, the alternative to drag_area_m2 + rolling_resistance
        "A_lbf": F(0, 2000, "coast-down constant term A (EPA target coefficient) [lbf]", optional=True),
        "B_lbf_per_mph": F(-50, 50, "coast-down linear term B [lbf/mph]", optional=True),
        "C_lbf_per_mph2": F(-1, 1, "coast-down quadratic term C (positive on any real vehicle) [lbf/mph^2]", optional=True),
        "f0_N": F(0, 1e4, "coast-down constant term f0 [N]", optional=True),
        "f1_N_per_m_s": F(-500, 500, "coast-down linear term f1 [N/(m/s)]", optional=True),
        "f2_N_per_m2_s2": F(-10, 10, "coast-down quadratic term f2 (positive on any real vehicle) [N/(m/s)^2]", optional=True),
    },
    "fuel": {
        "lower_heating_value_MJ_kg": F(10, 60, "fuel lower heating value [MJ/kg]"),
        "density_kg_L": F(0.5, 1.2, "fuel density [kg/L]"),
    },
    "engine": {
        "cylinders": Field("int", 1, 24, "number of cylinders (four-stroke)"),
        "displacement_L": F(0.1, 50, "swept volume [L]"),
        "crank_inertia_kgm2": F(0.01, 50, "crankshaft + flywheel inertia [kg*m^2]"),
        "fuel_map": Field("table", doc="brake fuel map, long format (or family and ratings)",
                          columns=("speed_rad_s", "torque_Nm", "fuel_kg_s"), axes=("speed_rad_s", "torque_Nm"),
                          optional=True, reader=read_engine_table),
        "fuel_map_full_load": Field("table", doc="full-load brake torque of the fuel map's own engine vs speed",
                                    columns=("speed_rad_s", "torque_Nm"), axes=("speed_rad_s",), optional=True,
                                    reader=read_engine_table),
        "family": Field("str", doc="packaged engine family whose map is scaled to the ratings ("
                        + ", ".join(FAMILIES) + "), instead of the four tables", optional=True),
        "rated_power_kW": F(1, 5000, "rated power at rated_speed_rpm [kW] (with family)", optional=True),
        "peak_torque_Nm": F(1, 2e4, "peak full-load torque [N*m] (with family)", optional=True),
        "peak_torque_speed_rpm": F(300, 10000, "speed of the peak torque [rpm] (with family)", optional=True),
        "no_load_idle_fuel_g_s": F(0.01, 20, "measured fuel flow idling with no load [g/s]: the map's "
                                   "light-load line below its lowest speed ends here", optional=True),
        "friction": Field("table", doc="friction torque vs speed", columns=("speed_rad_s", "friction_torque_Nm"),
                          axes=("speed_rad_s",), optional=True, reader=read_engine_table),
        "full_load": Field("table", doc="full-load brake torque vs speed", columns=("speed_rad_s", "torque_Nm"),
                           axes=("speed_rad_s",), optional=True, reader=read_engine_table),
        "idle_speed_rpm": F(200, 3000, "idle speed [rpm]"),
        "rated_speed_rpm": F(500, 10000, "rated speed, start of the governor droop [rpm]"),
        "high_idle_speed_rpm": F(500, 12000, "governed zero-fuel speed [rpm]"),
        "cutoff_speed_rpm": F(200, 5000, "overrun fuel cut-off above this speed [rpm]"),
        "idle_governor_kp_mg_per_rad_s": F(0, 100, "idle governor gain [mg/cyl/cycle per rad/s]"),
        "idle_governor_ki_mg_per_rad": F(0, 1000, "idle governor integral gain [mg/cyl/cycle per rad]"),
        "boost_time_constant_s": F(0.01, 20, "turbocharger lag time constant [s]"),
        "boost_na_fuel_fraction": F(0.05, 1, "fraction of full-load fuel allowed with no boost [-]"),
    },
    "torque_converter": {
        "curves": Field("table", doc="torque ratio and capacity vs speed ratio",
                        columns=("speed_ratio", "torque_ratio", "capacity_Nm_s2_rad2"), axes=("speed_ratio",)),
        "capacity_factor_scale": F(0.05, 20, "scale on the capacity factor K (stall speed scales with it) [-] "
                                   "(or stall_speed_rpm)", optional=True),
        "stall_speed_rpm": F(500, 6000, "stall speed on the engine's full load, turbine held [rpm] (or "
                             "capacity_factor_scale)", optional=True),
        "impeller_inertia_kgm2": F(0, 10, "impeller inertia, added to the crank [kg*m^2]"),
        "turbine_inertia_kgm2": F(0, 10, "turbine + gearbox input inertia [kg*m^2]"),
        "lockup_torque_Nm": F(0, 2e4, "lock-up clutch capacity [N*m] (1-3 x engine peak torque in practice; "
                              "above 20 kN*m the explicit step can drive the crank through the turbine speed)"),
        "lockup_engage_s": F(0.01, 10, "lock-up clutch capacity ramp time [s]"),
    },
    "transmission": {
        "gear_ratios": Field("floats", 0.2, 20, "gear ratios, 1st first [-]", min_length=1),
        "gear_efficiency": Field("floats", 0.5, 1.0, "mesh efficiency per gear [-]", min_length=1),
        "upshift_light_mph": Field("floats", 0, 200, "upshift speed at zero throttle from gear 1, 2, ... [mph] (all "
                                   "four lines or none: the generic schedule)", optional=True, increasing=True),
        "upshift_full_mph": Field("floats", 0, 200, "upshift speed at full throttle from gear 1, 2, ... [mph]",
                                  optional=True, increasing=True),
        "downshift_light_mph": Field("floats", 0, 200, "downshift speed at zero throttle to gear 1, 2, ... [mph]",
                                     optional=True, increasing=True),
        "downshift_full_mph": Field("floats", 0, 200, "downshift speed at full throttle to gear 1, 2, ... [mph]",
                                    optional=True, increasing=True),
        "shift_hysteresis": F(0.01, 0.9, "generic schedule: downshift at (1 - this) x the upshift speed [-]",
                              optional=True, default=HYSTERESIS),
        "min_time_in_gear_s": F(0, 30, "minimum time between shifts [s]", optional=True, default=MIN_TIME_IN_GEAR_S),
        "lockup_min_gear": Field("int", 1, 20, "lowest gear with converter lock-up (default: 2nd with six or "
                                 "more speeds, else 3rd, or the top gear of a 2-speed)", optional=True),
        "lockup_min_turbine_rpm": F(0, 10000, "turbine speed above which lock-up is allowed [rpm] (default: the "
                                    "generic schedule's lug floor)", optional=True),
        "lockup_delay_s": F(0, 30, "delay after a shift before lock-up [s]"),
        "lockup_while_braking": Field("bool", doc="keep the converter clutch applied while braking",
                                      optional=True, default=False),
        "lockup_while_regenerating": Field("bool", doc="keep the converter clutch applied while braking if the "
                                           "ISA generates", optional=True, default=False),
    },
    "driveline": {
        "transfer_ratio": F(0.2, 10, "transfer case ratio (high range) [-]"),
        "transfer_efficiency": F(0.5, 1, "transfer case efficiency [-]"),
        "differential_ratio": F(0.5, 20, "axle differential ratio [-]"),
        "hub_ratio": F(0.2, 10, "wheel-end (geared hub) reduction [-]"),
        "axle_efficiency": F(0.5, 1, "differential x hub efficiency [-]"),
        "spin_loss_Nm": F(0, 1000, "constant drag torque at the gearbox output [N*m]"),
        "spin_loss_Nm_per_rad_s": F(0, 100, "viscous drag at the gearbox output [N*m/(rad/s)]"),
        "prop_inertia_kgm2": F(0, 50, "gearbox output + propeller shafts + diff inputs [kg*m^2]"),
        "wheel_ends": Field("int", 2, 16, "number of driven wheel ends"),
        "wheel_end_inertia_kgm2": F(0, 100, "inertia of one wheel end: tyre, rim, hub, half-shaft [kg*m^2]"),
        "brake_torque_max_Nm_per_wheel": F(100, 1e5, "friction brake torque per wheel end [N*m]"),
    },
    "accessories": {
        "pump_torque_Nm": F(0, 500, "engine-driven pumps (steering, brake boost, transmission): drag torque [N*m]"),
        "fan_power_kW": F(0, 100, "cooling fan power at fan_speed_rpm, rising with speed cubed [kW]"),
        "fan_speed_rpm": F(100, 10000, "engine speed at which the fan absorbs fan_power_kW [rpm]"),
        "electrical_kW": F(0, 100, "electrical accessory load [kW]"),
        "alternator_efficiency": F(0.2, 1, "belt alternator efficiency (conventional) [-]"),
    },
    "driver": {
        "kp_per_s": F(0, 100, "proportional gain per unit mass [1/s]"),
        "ki_per_s2": F(0, 100, "integral gain per unit mass [1/s^2]"),
        "lookahead_s": F(0.1, 10, "feed-forward look-ahead on the schedule [s]"),
        "drive_force_max_kN": F(0.1, 1000, "approximate full-pedal tractive force at low speed [kN]"),
        "drive_power_kW": F(1, 5000, "approximate full-pedal power at the wheels [kW]"),
        "hold_brake_fraction": F(0, 1, "brake fraction held at standstill [-]"),
        "stop_speed_mph": F(0, 5, "below this speed with a zero schedule the driver holds the brake [mph]"),
    },
}

#: Sections of a hybrid vehicle (an ISA on the crankshaft and a battery pack).
HYBRID_SCHEMA = {
    "isa": {
        "efficiency_map": Field("table", doc="machine efficiency map, long format (signed torque)",
                                columns=("speed_rad_s", "torque_Nm", "efficiency"), axes=("speed_rad_s", "torque_Nm")),
        "map_peak_torque_Nm": F(0.1, 1e4, "peak torque of the machine the map comes from [N*m]"),
        "map_max_speed_rpm": F(100, 1e5, "top speed of the machine the map comes from [rpm]"),
        "torque_max_Nm": F(1, 5000, "ISA maximum torque, motor and generator [N*m]"),
        "power_max_kW": F(0.1, 500, "ISA maximum power [kW]"),
        "speed_max_rpm": F(100, 30000, "ISA top speed [rpm]"),
        "ratio": F(0.1, 10, "ISA speed / engine speed [-]"),
        "rotor_inertia_kgm2": F(0, 10, "rotor inertia, added to the crank [kg*m^2]"),
        "lag_time_constant_s": F(0.001, 5, "first-order torque lag (paper: 0.05 s) [s]"),
        "spin_loss_Nm": F(0, 100, "no-load drag torque at the shaft: iron + windage loss [N*m]",
                          optional=True, default=0.0),
        "carries_electrical_load": Field("bool", doc="the ISA and pack carry the electrical load (false: the "
                                         "belt alternator of [accessories] does)", optional=True, default=True),
    },
    "battery": {
        "module_table": Field("table", doc="module Voc and resistances vs SOC",
                              columns=("soc", "voc_V", "r_discharge_ohm", "r_charge_ohm"), axes=("soc",)),
        "modules": Field("int", 1, 1000, "modules in series"),
        "capacity_Ah": F(0.1, 1000, "module capacity [A*h]"),
        "terminal_resistance_ohm": F(1e-5, 1, "module terminal resistance R_t [ohm]"),
        "polarization_time_constant_s": F(0.1, 1e4, "R_int C_p at 50 % SOC [s]"),
        "incipient_time_constant_s": F(0.01, 1e3, "R_t C_i [s]"),
        "coulombic_efficiency": F(0.5, 1, "charge acceptance efficiency [-]"),
        "module_min_voltage_V": F(1, 100, "module voltage floor on discharge [V]"),
        "module_max_voltage_V": F(1, 100, "module voltage ceiling on charge [V]"),
        "soc_min": F(0, 1, "lower end of the SOC window [-]"),
        "soc_max": F(0, 1, "upper end of the SOC window [-]"),
        "initial_soc": F(0, 1, "SOC at the start of a run (before any charge balancing) [-]"),
    },
}

#: The four shift lines of [transmission] (all given, or none for the generic schedule).
SHIFT_LINES = ("upshift_light_mph", "upshift_full_mph", "downshift_light_mph", "downshift_full_mph")

#: Appended to the source of a vehicle made by :meth:`Vehicle.modified`.
MODIFIED_SUFFIX = " (modified)"

PACKAGED_VEHICLES = {
    "hmmwv": "HMMWV with 6.0 L V8 diesel, torque converter and 4L80-E (the paper's conventional truck)",
    "hmmwv-isa": "hmmwv + 10 kW crank-mounted ISA and 25-module 12 Ah VRLA pack (the paper's mild hybrid)",
    "ram1500-ecodiesel": "RAM 1500 4x2, 3.0 L V6 turbo-diesel, 8-speed automatic (published specs, uncalibrated)",
    "ram1500-ecodiesel-isa": "ram1500-ecodiesel + 48 V 5 kW crank-mounted ISA and 4-module 12 Ah VRLA pack",
    "colorado-duramax": "Chevrolet Colorado 2WD, 2.8 L I4 turbo-diesel, 6-speed automatic (published specs, uncalibrated)",
    "colorado-duramax-isa": "colorado-duramax + 48 V 5 kW crank-mounted ISA and 4-module 12 Ah VRLA pack",
}


@dataclass(frozen=True)
class Vehicle:
    """A validated vehicle: its values by section, and the component parameter objects."""

    name: str
    description: str
    source: str
    values: dict
    engine: EngineParams
    torque_converter: TorqueConverterParams
    transmission: TransmissionParams
    driveline: DrivelineParams
    body: BodyParams
    driver: DriverParams
    accessories: AccessoryParams
    fuel_density_kg_L: float
    isa: IsaParams | None = None
    battery: BatteryParams | None = None
    initial_soc: float | None = None
    doc: dict = field(repr=False, default_factory=dict)

    @property
    def is_hybrid(self) -> bool:
        return self.isa is not None

    def modified(self, changes: dict) -> "Vehicle":
        """A copy with ``changes`` (section -> key -> value, as in the file) applied and validated.

        ``changes`` must be a dict; it cannot hold ``extends`` (a vehicle is modified, not
        re-based: load the other vehicle and modify that).
        """
        if not isinstance(changes, dict):
            raise InputError(f"{self.name}: modified(changes): expected a dict of section -> key -> value, "
                             f"found {type(changes).__name__}")
        if "extends" in changes:
            raise InputError(f"{self.name}: modified(changes): 'extends' cannot be changed; load the vehicle "
                             f"to extend with load_vehicle({changes['extends']!r}) and modify that")
        return from_document(merge(self.doc, changes), self.source + MODIFIED_SUFFIX, self.base_dir)

    @property
    def base_dir(self) -> Path | None:
        """The folder relative table paths are read from: the source file's (None: the current directory)."""
        p = Path(self.source)
        return p.parent if p.exists() else None


def _packaged_path(name: str) -> Path:
    return Path(str(importlib.resources.files("isasim") / "data" / "vehicles" / f"{name}.toml"))


def _resolve(name_or_path) -> Path:
    key = str(name_or_path)
    if not key.strip():
        raise InputError(f"empty vehicle name {key!r}: expected one of {', '.join(PACKAGED_VEHICLES)} "
                         "or a vehicle TOML file path")
    if key.strip().lower() in PACKAGED_VEHICLES:          # (as a schedule's name: spaces and case aside)
        return _packaged_path(key.strip().lower())
    path = Path(key)
    if path.is_file():
        return path
    if path.is_dir():
        raise InputError(f"{key}: is a directory; expected a vehicle TOML file or one of "
                         f"{', '.join(PACKAGED_VEHICLES)}")
    raise InputError(f"{key}: no such file, and not a packaged vehicle (packaged: {', '.join(PACKAGED_VEHICLES)})")


def _extends_chain(path: Path) -> list[tuple[Path, dict]]:
    """``(file, parsed document)`` of ``path`` and of each file it ``extends``, base first.

    ``extends`` names a packaged vehicle or a path relative to the extending file.
    """
    chain, seen = [], set()
    while True:
        doc = load_toml(path)
        chain.insert(0, (path, doc))
        seen.add(path.resolve())
        parent = doc.get("extends")
        if parent is None:
            return chain
        if not isinstance(parent, str):
            raise InputError(f"{path}: extends = {parent!r}: expected a vehicle name or path (a string)")
        ppath = _resolve(parent) if parent.lower() in PACKAGED_VEHICLES else (path.parent / parent)
        if not ppath.is_file():
            raise InputError(f"{path}: extends = \"{parent}\": no such file (relative to {path.parent}), and not a "
                             f"packaged vehicle (packaged: {', '.join(PACKAGED_VEHICLES)})")
        if ppath.resolve() in seen:
            raise InputError(f"{path}: extends = \"{parent}\": circular extends")
        path = ppath


def _read_with_extends(path: Path) -> dict:
    """The document of ``path`` merged over the files it extends (the top file's ``extends`` kept)."""
    (_, doc), *children = _extends_chain(path)
    for _, child in children:
        doc.pop("extends", None)
        doc = merge(doc, child)
    return doc


def source_files(vehicle: "Vehicle") -> list[Path]:
    """The TOML files ``vehicle`` was read from, base first: its file and those it extends.

    Empty when its source is no file.  A vehicle made by :meth:`Vehicle.modified` lists
    the files of the vehicle it was made from.
    """
    path = Path(vehicle.source.removesuffix(MODIFIED_SUFFIX))
    return [p for p, _ in _extends_chain(path)] if path.is_file() else []


def conventional_counterpart(vehicle: "Vehicle") -> "Vehicle | None":
    """The conventional vehicle a hybrid was built on: the nearest file of its ``extends``
    chain whose merged document has neither ``[isa]`` nor ``[battery]`` (``hmmwv`` for
    ``hmmwv-isa``), loaded; ``None`` when the chain has none (a hybrid written whole).
    Merging only adds sections, so that is the last file before the first one that has them."""
    base = _counterpart_file(vehicle)
    return None if base is None else load_vehicle(base)


def _source_file(vehicle) -> Path | None:
    """The file a vehicle was read from (a modified copy's: its original's), or None."""
    path = Path(vehicle.source.removesuffix(MODIFIED_SUFFIX))
    return path if path.is_file() else None


def _counterpart_file(vehicle) -> Path | None:
    """The file of :func:`conventional_counterpart`, or None."""
    path = _source_file(vehicle)
    if not vehicle.is_hybrid or path is None:
        return None
    base = None
    for file, doc in _extends_chain(path):
        if any(section in doc for section in HYBRID_SECTIONS):
            break
        base = file
    return base


#: The sections that make a vehicle a hybrid.
HYBRID_SECTIONS = ("isa", "battery")
#: Top-level keys that name a file rather than describe the truck.
_LABEL_KEYS = ("extends", "name", "description")


def counterpart_differences(vehicle: "Vehicle", other: "Vehicle | None" = None) -> list[tuple[str, object, object]]:
    """How a hybrid differs from its :func:`conventional_counterpart` (or from ``other``, a vehicle read
    from a file) outside ``[isa]`` and ``[battery]``: ``(key, hybrid's value, the other's value)`` for
    every key of the two merged documents that differs (``"[body] added_mass_kg"``, ``152.0``, ``None``
    where the other does not set it), in file order.  Empty where there is nothing to compare with."""
    base = _counterpart_file(vehicle) if other is None else _source_file(other)
    own = _source_file(vehicle)
    if base is None or own is None:
        return []
    mine, theirs = _read_with_extends(own), _read_with_extends(base)
    out = []
    for key in list(mine) + [k for k in theirs if k not in mine]:
        if key in HYBRID_SECTIONS or key in _LABEL_KEYS:
            continue
        a, b = mine.get(key), theirs.get(key)
        if isinstance(a, dict) or isinstance(b, dict):
            a, b = a if isinstance(a, dict) else {}, b if isinstance(b, dict) else {}
            out += [(f"[{key}] {k}", a.get(k), b.get(k)) for k in list(a) + [k for k in b if k not in a]
                    if a.get(k) != b.get(k)]
        elif a != b:
            out.append((key, a, b))
    return out


@functools.lru_cache(maxsize=1)
def hybridization_keys() -> frozenset:
    """The keys in which a packaged hybrid differs from its packaged conventional counterpart outside
    ``[isa]`` and ``[battery]`` (the hardware's added mass, the lock-up while regenerating...): what
    making a truck a hybrid changes, as opposed to a different truck."""
    keys = set()
    for name in PACKAGED_VEHICLES:
        veh = load_vehicle(name)
        keys.update(k for k, _, _ in counterpart_differences(veh))
    return frozenset(keys)


def load_vehicle(name_or_path) -> Vehicle:
    """Load and validate a vehicle by packaged name (see ``isasim vehicles``) or TOML path.

    Raises :class:`~isasim.errors.InputError` naming the file and key for a missing
    or unknown key, a wrong type, a value outside its physical range, or
    inconsistent values (e.g. idle speed above rated speed).
    """
    if isinstance(name_or_path, Vehicle):
        return name_or_path
    path = _resolve(name_or_path)
    return from_document(_read_with_extends(path), str(path), path.parent)


def _require(cond, source, key, msg):
    if not cond:
        raise InputError(f"{source}: {key}: {msg}")


def from_document(doc: dict, source: str, base_dir) -> Vehicle:
    """Validate a parsed vehicle document and build the component parameters."""
    hybrid = "isa" in doc or "battery" in doc
    vals = validate(doc, {**SCHEMA, **HYBRID_SCHEMA} if hybrid else SCHEMA, source, base_dir)
    top, b, fu, e, tc, tx, dl, ac, dr = (vals[s] for s in (
        "", "body", "fuel", "engine", "torque_converter", "transmission", "driveline",
        "accessories", "driver"))

    # --- consistency between keys
    _require(e["idle_speed_rpm"] < e["rated_speed_rpm"] < e["high_idle_speed_rpm"], source,
             "[engine] idle_speed_rpm, rated_speed_rpm, high_idle_speed_rpm", "must increase in this order")
    n = len(tx["gear_ratios"])
    _require(len(tx["gear_efficiency"]) == n, source, "[transmission] gear_efficiency",
             f"needs one value per gear ({n})")
    _require(all(a > c for a, c in zip(tx["gear_ratios"], tx["gear_ratios"][1:])), source,
             "[transmission] gear_ratios", "must decrease from 1st gear upwards")
    lines = [k for k in SHIFT_LINES if tx[k] is not None]
    _require(len(lines) in (0, 4), source, "[transmission] " + ", ".join(SHIFT_LINES),
             "give all four shift lines, or none for the generic schedule (docs/VEHICLES.md); given: " + ", ".join(lines))
    for key in lines:
        _require(len(tx[key]) == n - 1, source, f"[transmission] {key}", f"needs {n - 1} values (one per shift)")

    lhv = fu["lower_heating_value_MJ_kg"] * 1e6
    rpm = RPM_TO_RAD_S
    fm, fms, fr, fl = _engine_tables(e, source, fu)
    speed_axis = np.arange(0.0, e["high_idle_speed_rpm"] + 300.0, 50.0) * rpm
    idle_fuel = e.get("no_load_idle_fuel_g_s")
    try:
        fuel_axis, table, max_fuel, friction, full_load = _built_engine_tables(
            fm["speed_rad_s"], fm["torque_Nm"], fm["fuel_kg_s"], fms["speed_rad_s"], fms["torque_Nm"],
            fr["speed_rad_s"], fr["friction_torque_Nm"], fl["speed_rad_s"], fl["torque_Nm"],
            e["cylinders"], speed_axis, idle_speed=e["idle_speed_rpm"] * rpm,
            idle_fuel_kg_s=None if idle_fuel is None else idle_fuel * 1e-3)
    except ValueError as exc:
        raise InputError(f"{source}: [engine] fuel_map: {exc}") from None
    engine = EngineParams(
        n_cyl=float(e["cylinders"]), displacement_m3=e["displacement_L"] * 1e-3,
        inertia_kgm2=e["crank_inertia_kgm2"] + tc["impeller_inertia_kgm2"], lhv_J_kg=lhv,
        idle_speed_rad_s=e["idle_speed_rpm"] * rpm, rated_speed_rad_s=e["rated_speed_rpm"] * rpm,
        high_idle_speed_rad_s=e["high_idle_speed_rpm"] * rpm, cutoff_speed_rad_s=e["cutoff_speed_rpm"] * rpm,
        idle_kp=e["idle_governor_kp_mg_per_rad_s"] * 1e-6, idle_ki=e["idle_governor_ki_mg_per_rad"] * 1e-6,
        boost_tau_s=e["boost_time_constant_s"], boost_na_fraction=e["boost_na_fuel_fraction"],
        speed_axis_rad_s=speed_axis, fuel_axis_kg=fuel_axis, torque_table_Nm=table,
        max_fuel_kg=max_fuel, friction_Nm=friction, full_load_Nm=full_load)

    curves = tc["curves"]            # (its speed_ratio checked increasing as read: the Field's axes)
    converter = TorqueConverterParams(
        speed_ratio=curves["speed_ratio"], torque_ratio=curves["torque_ratio"],
        capacity_Nm_s2=curves["capacity_Nm_s2_rad2"], capacity_scale=_capacity_scale(tc, engine, source),
        turbine_inertia_kgm2=tc["turbine_inertia_kgm2"], lockup_torque_Nm=tc["lockup_torque_Nm"],
        lockup_engage_s=tc["lockup_engage_s"])

    transmission = _transmission(tx, engine, dl, b["wheel_radius_m"], source)
    try:
        check_hysteresis(transmission)
    except ValueError as exc:
        raise InputError(f"{source}: [transmission] shift lines: {exc}") from None

    driveline = DrivelineParams(
        transfer_ratio=dl["transfer_ratio"], transfer_efficiency=dl["transfer_efficiency"],
        axle_ratio=dl["differential_ratio"] * dl["hub_ratio"], axle_efficiency=dl["axle_efficiency"],
        spin_loss_Nm=dl["spin_loss_Nm"], spin_loss_Nm_per_rad_s=dl["spin_loss_Nm_per_rad_s"],
        prop_inertia_kgm2=dl["prop_inertia_kgm2"],
        wheel_inertia_kgm2=dl["wheel_ends"] * dl["wheel_end_inertia_kgm2"],
        brake_force_max_N=dl["wheel_ends"] * dl["brake_torque_max_Nm_per_wheel"] / b["wheel_radius_m"])
    test_mass = _test_mass_kg(b, source)
    drag_area, crr, linear = _road_load_terms(b, vals["road_load"], test_mass, dl, driveline, source)
    body = BodyParams(
        mass_kg=test_mass + b["added_mass_kg"], drag_area_m2=drag_area, air_density_kg_m3=b["air_density_kg_m3"],
        rolling_resistance=crr, wheel_radius_m=b["wheel_radius_m"],
        heave_stiffness_N_m=b["heave_stiffness_N_m"], heave_damping_Ns_m=b["heave_damping_Ns_m"],
        rolling_linear_N_s_m=linear)
    driver = DriverParams(
        kp_per_s=dr["kp_per_s"], ki_per_s2=dr["ki_per_s2"], lookahead_s=dr["lookahead_s"],
        drive_force_max_N=dr["drive_force_max_kN"] * 1e3, drive_power_W=dr["drive_power_kW"] * 1e3,
        brake_force_max_N=driveline.brake_force_max_N, hold_brake_fraction=dr["hold_brake_fraction"],
        stop_speed_m_s=dr["stop_speed_mph"] * MPH_TO_M_S)
    accessories = AccessoryParams(
        pump_torque_Nm=ac["pump_torque_Nm"], fan_power_W=ac["fan_power_kW"] * 1e3,
        fan_speed_rad_s=ac["fan_speed_rpm"] * rpm, electrical_W=ac["electrical_kW"] * 1e3,
        alternator_efficiency=ac["alternator_efficiency"], min_speed_rad_s=e["idle_speed_rpm"] * rpm)
    isa = battery = initial_soc = None
    belt = not hybrid or not vals["isa"]["carries_electrical_load"]     # the belt alternator carries the load
    unloaded = accessories._replace(electrical_W=0.0)                   # (the accessories where it does not)
    if hybrid:
        isa, battery, initial_soc = _build_hybrid(vals, source)
        _check_pack_carries(isa, battery, engine, unloaded if belt else accessories, source)
        engine = engine._replace(inertia_kgm2=engine.inertia_kgm2 + isa.inertia_kgm2 * isa.ratio**2)
    _check_idle_holds(engine, converter, accessories if belt else unloaded, isa, source)
    return Vehicle(
        name=top["name"], description=top.get("description", ""), source=source, values=vals,
        engine=engine, torque_converter=converter, transmission=transmission, driveline=driveline,
        body=body, driver=driver, accessories=accessories, fuel_density_kg_L=fu["density_kg_L"],
        isa=isa, battery=battery, initial_soc=initial_soc, doc=doc)


_ENGINE_TABLES: dict = {}     # inputs -> tables: a sweep builds many variants of one engine
_ENGINE_TABLES_KEPT = 16


def _built_engine_tables(*args, **kwargs):
    """:func:`build_engine_tables`, remembered by the bytes of its inputs (the 4 ms of a vehicle's
    6 ms build); each call gets its own copies of the arrays."""
    key = tuple(a.tobytes() if isinstance(a, np.ndarray) else a for a in args) + tuple(sorted(kwargs.items()))
    if key not in _ENGINE_TABLES:
        if len(_ENGINE_TABLES) >= _ENGINE_TABLES_KEPT:
            _ENGINE_TABLES.pop(next(iter(_ENGINE_TABLES)))
        _ENGINE_TABLES[key] = build_engine_tables(*args, **kwargs)
    return tuple(np.array(x, copy=True) if isinstance(x, np.ndarray) else x for x in _ENGINE_TABLES[key])


def _check_family_fuel(family, fu, source):
    """An :class:`InputWarning` when the [fuel] values are not those of the fuel the family's map
    was measured with (a gasoline engine with a copied diesel [fuel] section, say)."""
    fam = FAMILIES.get(family)
    if fam is None:
        return
    (lhv_lo, lhv_hi), (rho_lo, rho_hi) = FUELS[fam.fuel]
    lhv, rho = fu["lower_heating_value_MJ_kg"], fu["density_kg_L"]
    if not (lhv_lo <= lhv <= lhv_hi and rho_lo <= rho <= rho_hi):
        warn_user(InputWarning(
            f"{source}: [fuel] lower_heating_value_MJ_kg = {lhv:g}, density_kg_L = {rho:g}: not {fam.fuel} "
            f"({lhv_lo:g}-{lhv_hi:g} MJ/kg, {rho_lo:g}-{rho_hi:g} kg/L), the fuel of [engine] family = "
            f"\"{family}\"'s map; its fuel flow is booked at these values (energy, litres, MPG)"))


def _engine_tables(e, source, fu):
    """``(fuel_map, fuel_map_full_load, friction, full_load)``: the four tables of the file, or its
    family's map scaled to its ratings (components.engine_scaling); exactly one of the two."""
    tables = ("fuel_map", "fuel_map_full_load", "friction", "full_load")
    ratings = ("rated_power_kW", "peak_torque_Nm", "peak_torque_speed_rpm")
    if e["family"] is None:
        missing = [k for k in tables if e[k] is None]
        _require(not missing, source, "[engine] " + ", ".join(missing),
                 "missing: give the four tables, or family with " + ", ".join(ratings))
        extra = [k for k in ratings if e[k] is not None]
        _require(not extra, source, "[engine] " + ", ".join(extra), "only used with family")
        return tuple(e[k] for k in tables)
    given = [k for k in tables if e[k] is not None]
    _require(not given, source, "[engine] family and " + ", ".join(given),
             "two engine descriptions: give family with its ratings, or the four tables, not both")
    missing = [k for k in ratings if e[k] is None]
    _require(not missing, source, "[engine] " + ", ".join(missing), f"missing: family = \"{e['family']}\" needs "
             + ", ".join(ratings))
    _check_family_fuel(e["family"], fu, source)
    rpm = RPM_TO_RAD_S
    try:
        return family_tables(e["family"], e["displacement_L"] * 1e-3, e["rated_power_kW"] * 1e3,
                             e["rated_speed_rpm"] * rpm, e["peak_torque_Nm"], e["peak_torque_speed_rpm"] * rpm,
                             e["idle_speed_rpm"] * rpm, e["high_idle_speed_rpm"] * rpm)
    except ValueError as exc:
        raise InputError(f"{source}: [engine] family ratings: {exc}") from None


def _capacity_scale(tc, engine, source):
    """The converter's capacity scale: given, or chosen for the stated stall speed on the full load."""
    given = [k for k in ("capacity_factor_scale", "stall_speed_rpm") if tc[k] is not None]
    _require(len(given) == 1, source, "[torque_converter] capacity_factor_scale, stall_speed_rpm",
             "give exactly one of them" + (" (both given)" if given else " (neither given)"))
    if tc["capacity_factor_scale"] is not None:
        return tc["capacity_factor_scale"]
    try:
        return float(capacity_scale_for_stall(tc["stall_speed_rpm"] * RPM_TO_RAD_S,
                                              float(np.interp(0.0, tc["curves"]["speed_ratio"],
                                                              tc["curves"]["capacity_Nm_s2_rad2"])),
                                              engine.speed_axis_rad_s, engine.full_load_Nm))
    except ValueError as exc:
        raise InputError(f"{source}: [torque_converter] stall_speed_rpm: {exc}") from None


def _transmission(tx, engine, dl, radius_m, source):
    """The gearbox parameters: the file's shift lines, or the generic schedule of the ratios and the
    engine's idle, peak-torque and rated speeds (components.shift_schedule) when it gives none."""
    ratios = np.array(tx["gear_ratios"], dtype=np.float64)
    w_idle, w_rated = engine.idle_speed_rad_s, engine.rated_speed_rad_s
    w_peak = peak_torque_speed(engine.speed_axis_rad_s, engine.full_load_Nm)
    if tx["upshift_light_mph"] is None:
        try:
            lines = generic_shift_lines(ratios, dl["transfer_ratio"] * dl["differential_ratio"] * dl["hub_ratio"],
                                        radius_m, w_idle, w_peak, w_rated, tx["shift_hysteresis"])
        except ValueError as exc:
            raise InputError(f"{source}: [transmission] generic shift schedule: {exc}") from None
    else:
        lines = [np.array(tx[k], dtype=np.float64) * MPH_TO_M_S for k in SHIFT_LINES]
    min_gear, min_turbine = generic_lockup(ratios.size, w_idle, w_peak)
    if tx["lockup_min_gear"] is not None:
        min_gear = tx["lockup_min_gear"]
    _require(min_gear <= ratios.size, source, "[transmission] lockup_min_gear", f"{min_gear}: expected at most the number of gears, {ratios.size}")
    if tx["lockup_min_turbine_rpm"] is not None:
        min_turbine = tx["lockup_min_turbine_rpm"] * RPM_TO_RAD_S
    return TransmissionParams(
        ratios=ratios, efficiency=np.array(tx["gear_efficiency"], dtype=np.float64),
        upshift_light_m_s=lines[0], upshift_full_m_s=lines[1], downshift_light_m_s=lines[2],
        downshift_full_m_s=lines[3], min_time_in_gear_s=tx["min_time_in_gear_s"], lockup_min_gear=float(min_gear),
        lockup_min_turbine_rad_s=min_turbine, lockup_delay_s=tx["lockup_delay_s"],
        lockup_while_braking=bool(tx["lockup_while_braking"]),
        lockup_while_regenerating=bool(tx["lockup_while_regenerating"]))


def _test_mass_kg(b, source):
    """The inertia mass without added mass: ``test_mass_kg`` or ``etw_lb``, exactly one of them."""
    given = [k for k in ("test_mass_kg", "etw_lb") if b[k] is not None]
    _require(len(given) == 1, source, "[body] test_mass_kg, etw_lb",
             "missing: give the test mass, test_mass_kg [kg] or etw_lb [lb]" if not given else
             "both given: give one of them (the test mass in kg or the equivalent test weight in lb)")
    return b["test_mass_kg"] if given[0] == "test_mass_kg" else b["etw_lb"] * LB_TO_KG


def _road_load_terms(b, rl, test_mass, dl, driveline, source):
    """``(drag area, Crr, linear term)`` of the body: from drag_area_m2 + rolling_resistance or from
    a [road_load] coast-down (isasim.road_load), exactly one of the two descriptions."""
    coastdown = any(v is not None for v in rl.values())
    physical = [k for k in ("drag_area_m2", "rolling_resistance") if b[k] is not None]
    if not coastdown:
        _require(len(physical) == 2, source, "[body] drag_area_m2, rolling_resistance",
                 "missing: give both, or the coast-down road load as a [road_load] section")
        return b["drag_area_m2"], b["rolling_resistance"], 0.0
    _require(not physical, source, "[road_load] and [body] " + ", ".join(physical),
             "two road-load descriptions: give [road_load] or drag_area_m2 + rolling_resistance, not both")
    try:
        f0, f1, f2 = coefficients_SI(rl)
        return body_terms(f0, f1, f2, test_mass, b["air_density_kg_m3"], dl["spin_loss_Nm"],
                          dl["spin_loss_Nm_per_rad_s"], driveline.transfer_ratio * driveline.axle_ratio,
                          b["wheel_radius_m"])
    except ValueError as exc:
        raise InputError(f"{source}: [road_load] {exc}") from None


def _build_hybrid(vals, source):
    """ISA and battery parameters from the [isa] and [battery] sections."""
    i, bt = vals["isa"], vals["battery"]
    try:
        isa = build_isa(i["efficiency_map"], torque_max_Nm=i["torque_max_Nm"], power_max_W=i["power_max_kW"] * 1e3,
                        speed_max_rpm=i["speed_max_rpm"], ratio=i["ratio"], inertia_kgm2=i["rotor_inertia_kgm2"],
                        lag_tau_s=i["lag_time_constant_s"], pm8_peak_torque_Nm=i["map_peak_torque_Nm"],
                        pm8_max_speed_rpm=i["map_max_speed_rpm"], spin_loss_Nm=i["spin_loss_Nm"])
    except ValueError as exc:
        raise InputError(f"{source}: [isa] {exc}") from None
    _require(bt["soc_min"] < bt["soc_max"] and bt["soc_min"] <= bt["initial_soc"] <= bt["soc_max"], source,
             "[battery] soc_min, initial_soc, soc_max",
             f"need soc_min < soc_max and initial_soc inside [soc_min, soc_max] (the rule initial_soc= and "
             f"--initial-soc follow), found {bt['soc_min']:g}, {bt['initial_soc']:g}, {bt['soc_max']:g}")
    _require(bt["module_min_voltage_V"] < bt["module_max_voltage_V"], source,
             "[battery] module_min_voltage_V, module_max_voltage_V", "must increase in this order")
    try:
        battery = build_battery(
            bt["module_table"], n_modules=bt["modules"], capacity_Ah=bt["capacity_Ah"],
            r_terminal_ohm=bt["terminal_resistance_ohm"], tau_polarization_s=bt["polarization_time_constant_s"],
            tau_incipient_s=bt["incipient_time_constant_s"], coulombic_efficiency=bt["coulombic_efficiency"],
            v_min=bt["module_min_voltage_V"], v_max=bt["module_max_voltage_V"], soc_min=bt["soc_min"],
            soc_max=bt["soc_max"])
    except ValueError as exc:
        raise InputError(f"{source}: [battery] {exc}") from None
    return isa, battery, bt["initial_soc"]


def _check_pack_carries(isa, battery, engine, accessories, source):
    """A hybrid that cannot restart its engine is no working vehicle: the ISA must overcome the
    engine's friction up to the end of cranking (``RUN_FRACTION`` x idle speed), and the pack, at
    the bottom of its SOC window and at rest (the paper's Fig. 3 limit), must give that electrical
    power plus the electrical load.  Say how many modules would."""
    from .components.battery import module_power_limits
    from .components.engine import RUN_FRACTION, friction_torque
    from ._jit import plain
    from .components.isa import electrical_power_W, max_torque
    friction, isa_max, isa_power = plain(friction_torque), plain(max_torque), plain(electrical_power_W)
    need = 0.0
    for w in np.linspace(1.0, RUN_FRACTION * engine.idle_speed_rad_s, 40):
        t_fr = float(friction(engine, w)) + isa.spin_loss_Nm * isa.ratio
        t_isa = float(isa_max(isa, isa.ratio * w)) * isa.ratio
        if t_isa < t_fr:
            raise InputError(f"{source}: [isa] its {t_isa:.0f} N*m at {w * 30 / np.pi:.0f} rpm cannot overcome the "
                             f"engine's {t_fr:.0f} N*m of friction: it could never restart the engine")
        need = max(need, float(isa_power(isa, t_fr / isa.ratio, isa.ratio * w)))
    per_module = float(module_power_limits(battery, battery.soc_min)[0])
    have = per_module * battery.n_modules
    if have < need + accessories.electrical_W:
        modules = int(np.ceil((need + accessories.electrical_W) / per_module)) if per_module > 0 else "more"
        raise InputError(
            f"{source}: [battery] modules = {battery.n_modules:g}: the pack gives {have / 1e3:.1f} kW at its "
            f"window's floor (SOC {battery.soc_min:g}), less than the {need / 1e3:.1f} kW the ISA needs to crank "
            f"the engine plus the {accessories.electrical_W / 1e3:g} kW electrical load; expected at least "
            f"{modules} modules")


def _check_idle_holds(engine, converter, accessories, isa, source):
    """The engine must hold its idle stopped in gear, with what it carries there: the accessories'
    torque at idle speed (pumps, fan and, where its belt alternator carries the electrical load,
    ``P_elec / (eta_alt omega_idle)``; ``accessories.electrical_W`` is 0 where the ISA carries it), the
    converter's with its turbine held and an idle ISA's spin loss at most the engine's full-load torque
    there (docs/VEHICLES.md section 7).  Beyond it the engine stalls at the first stop and the truck
    never drives the schedule; say what the limit is.  A hybrid whose engine cannot idle in gear even
    unloaded is not refused: its strategy may stop the engine at rest (shut-off), and its run's
    checks report a stall."""
    from ._jit import plain
    from .components.accessories import accessory_torque
    from .components.torque_converter import fluid_torques
    w = engine.idle_speed_rad_s
    rpm = w * 30 / np.pi
    full = float(np.interp(w, engine.speed_axis_rad_s, engine.full_load_Nm))
    converter_Nm = float(plain(fluid_torques)(converter, w, 0.0)[0])
    others_Nm = float(plain(accessory_torque)(accessories._replace(electrical_W=0.0), w))
    others_Nm += 0.0 if isa is None else isa.spin_loss_Nm * isa.ratio
    what = f"the converter's {converter_Nm:.0f} N*m and the {others_Nm:.0f} N*m of the pumps and fan" + (
        "" if isa is None else " and the idle ISA")
    if full <= converter_Nm + others_Nm:
        if isa is not None:            # a hybrid's strategy may stop its engine at rest: its run says what it does
            return
        raise InputError(
            f"{source}: the engine cannot hold its idle ({rpm:.0f} rpm) stopped in gear: {what} take more than "
            f"its {full:.0f} N*m of full-load torque there; expected less [accessories] pump_torque_Nm or "
            f"fan_power_kW, a larger [torque_converter] capacity_factor_scale or another [engine] idle_speed_rpm")
    limit_W = (full - converter_Nm - others_Nm) * w * accessories.alternator_efficiency
    if accessories.electrical_W > limit_W:
        limit_kW = np.floor(limit_W / 100.0) / 10.0           # (rounded down: the limit itself holds idle)
        raise InputError(
            f"{source}: [accessories] electrical_kW = {accessories.electrical_W / 1e3:g}: more than the engine can "
            f"carry through its belt alternator: at idle ({rpm:.0f} rpm), stopped in gear, its {full:.0f} N*m of "
            f"full-load torque less {what} leave {limit_W / accessories.alternator_efficiency / 1e3:.1f} kW of "
            f"shaft power, {limit_kW:.1f} kW of electrical power at alternator_efficiency = "
            f"{accessories.alternator_efficiency:g}; expected at most {limit_kW:.1f} kW (or less pump or fan torque)")


def list_vehicles():
    """(name, description) of every packaged vehicle."""
    return list(PACKAGED_VEHICLES.items())
