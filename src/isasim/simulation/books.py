"""The loop's books: what it records, under which names, at which index.

Every index the compiled loop uses is generated here from a key tuple (no literal
indices in the loop):

* ``FLOWS``: the per-step flows, as ``(total key, time-series column)`` pairs.  Each
  step the loop fills one flow vector ``f`` (indexed by :data:`F`) with the step's
  energies [J] (and fuel [kg], distance [m], engine-off time [s]); that one vector
  updates both the run totals and the open output interval, so the interval means
  (column = interval sum / interval length) integrate to the totals exactly.
* ``TOTALS``: the flow totals plus counters and extremes (:data:`T`), and the stopped books:
  ``time_stopped_s`` and ``stopped_fuel_kg``, the time and the fuel of the steps whose mean
  speed (the speed the step's distance is booked at) is below :data:`STOPPED_M_S`, booked per
  step so that the summary's time stopped and idle fuel rate do not depend on the output interval.
* ``STATES``: the time-series columns that are instantaneous values at the start of
  each output interval (:data:`S`).
* ``FINAL``: the state the loop ends in (:data:`X`).
"""
from collections import namedtuple


def index(name: str, keys: tuple):
    """A namedtuple instance whose field ``key`` is the position of ``key`` in ``keys``.

    numba reads it as a tuple of constants: ``energy[T.fuel_J]`` compiles to a fixed index.
    """
    return namedtuple(name, keys)(*range(len(keys)))


FLOWS = (
    ("fuel_kg", "fuel_rate_kg_s"),
    ("fuel_J", "fuel_power_W"),
    ("engine_brake_work_J", "engine_power_W"),
    ("accessory_J", "accessory_power_W"),
    ("converter_loss_J", "converter_loss_W"),
    ("clutch_loss_J", "clutch_loss_W"),              # slipping clutch + lock-up engagement impacts
    ("gearbox_loss_J", "gearbox_loss_W"),
    ("driveline_loss_J", "driveline_loss_W"),
    ("shift_loss_J", "shift_loss_W"),                # shift impacts
    ("aero_J", "aero_power_W"),
    ("rolling_J", "rolling_power_W"),
    ("grade_work_J", "grade_power_W"),
    ("friction_brake_J", "friction_brake_power_W"),
    ("wheel_work_J", "wheel_power_W"),               # tractive force x speed at the tyres
    ("heave_damper_J", "heave_damper_power_W"),
    ("heave_gravity_work_J", "heave_gravity_power_W"),
    ("distance_m", "mean_speed_m_s"),
    ("engine_off_time_s", "engine_off_fraction"),
    ("isa_work_J", "isa_power_W"),                   # electromagnetic, on the crankshaft, + motoring
    ("isa_motor_work_J", "isa_motor_power_W"),
    ("isa_generator_work_J", "isa_generator_power_W"),
    ("regen_work_J", "regen_power_W"),               # generator work while braking, unfuelled
    ("isa_electrical_J", "isa_electrical_power_W"),  # battery side, + discharge
    ("isa_loss_J", "isa_loss_W"),                    # electrical side - shaft, the spin loss included
    ("isa_spin_loss_J", "isa_spin_loss_W"),          # the no-load drag's part of it (the crank's further load)
    ("battery_terminal_J", "battery_terminal_power_W"),
    ("electrical_accessory_J", "electrical_accessory_power_W"),   # as delivered
    ("electrical_shortfall_J", "electrical_shortfall_W"),   # electrical load the pack could not carry
    ("battery_heat_J", "battery_heat_W"),
    ("battery_coulombic_J", "battery_coulombic_loss_W"),
    ("chemical_drawn_J", "battery_chemical_power_W"),
)
FLOW_KEYS = tuple(k for k, _ in FLOWS)
FLOW_COLUMNS = tuple(c for _, c in FLOWS)
TOTALS = FLOW_KEYS + ("engine_starts", "soc_min", "soc_max", "time_stopped_s", "stopped_fuel_kg")
#: Below this mean speed [m/s] a step counts as stopped (the totals ``time_stopped_s``, ``stopped_fuel_kg``).
STOPPED_M_S = 0.05
STATES = (
    "time_s", "schedule_speed_m_s", "speed_m_s", "gear", "accelerator", "brake_pedal",
    "engine_speed_rad_s", "engine_torque_Nm", "fuel_per_cycle_mg", "boost", "turbine_speed_rad_s",
    "pump_torque_Nm", "turbine_torque_Nm", "lockup", "friction_brake_torque_Nm", "normal_load_N",
    "grade_rad", "driver_torque_request_Nm", "driver_power_request_W", "isa_torque_Nm", "soc",
    "battery_voltage_V", "battery_current_A", "engine_state", "pm_mode",
)
COLUMNS = STATES + FLOW_COLUMNS
FINAL = ("speed_m_s", "engine_speed_rad_s", "gear", "lockup", "heave_m", "heave_rate_m_s",
         "time_s", "soc", "v_polarization_V", "v_incipient_V", "isa_torque_Nm")

F = index("FlowIndex", FLOW_KEYS)
T = index("TotalIndex", TOTALS)
S = index("StateIndex", STATES)
X = index("FinalIndex", FINAL)
N_FLOW = len(FLOWS)
N_STATE = len(STATES)
N_COLUMNS = len(COLUMNS)

#: Columns that only a hybrid has (dropped from a conventional truck's series).
HYBRID_COLUMNS = ("isa_torque_Nm", "soc", "battery_voltage_V", "battery_current_A", "isa_power_W",
                  "isa_motor_power_W", "isa_generator_power_W", "regen_power_W", "isa_electrical_power_W",
                  "isa_loss_W", "isa_spin_loss_W", "battery_terminal_power_W", "electrical_accessory_power_W",
                  "electrical_shortfall_W", "battery_heat_W", "battery_coulombic_loss_W", "battery_chemical_power_W")
INTEGER_COLUMNS = ("gear", "engine_state", "pm_mode")
BOOLEAN_COLUMNS = ("lockup",)

assert all(c in COLUMNS for c in HYBRID_COLUMNS + INTEGER_COLUMNS + BOOLEAN_COLUMNS)
assert len(set(COLUMNS)) == N_COLUMNS and len(set(TOTALS)) == len(TOTALS)
