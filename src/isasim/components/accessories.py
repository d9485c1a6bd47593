"""Accessory loads carried by the engine crankshaft.

Model: a constant mechanical power ``P_mech`` (cooling fan, steering and brake pumps,
transmission pump) and an electrical power ``P_elec`` supplied by a belt alternator
of efficiency ``eta_alt``, drawn at and above idle speed ``omega_idle``::

    T_acc = (P_mech + P_elec / eta_alt) / omega                  omega >= omega_idle
    T_acc = (P_mech + P_elec / eta_alt) * omega / omega_idle**2   below idle

Below idle the belt-driven loads (fans, pumps) fall with speed (torque linear in
speed), so a stopped engine carries none and a cranking engine little.
Units: W, rad/s, N·m.
"""
from typing import NamedTuple

from .._jit import jit


class AccessoryParams(NamedTuple):
    mechanical_W: float
    electrical_W: float
    alternator_efficiency: float
    min_speed_rad_s: float      # idle speed: below it the loads fall with speed


@jit
def accessory_torque(p, speed):
    """Accessory drag torque [N·m] on the crankshaft (zero when the engine is stopped)."""
    if speed <= 0.0:
        return 0.0
    power = p.mechanical_W + p.electrical_W / p.alternator_efficiency
    if speed < p.min_speed_rad_s:
        return power * speed / (p.min_speed_rad_s * p.min_speed_rad_s)
    return power / speed
