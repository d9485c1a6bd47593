"""Accessory loads carried by the engine crankshaft.

Model: a constant mechanical power ``P_mech`` (cooling fan, steering and brake pumps,
transmission pump) and an electrical power ``P_elec`` supplied by a belt alternator
of efficiency ``eta_alt``, drawn while the engine runs::

    T_acc = (P_mech + P_elec / eta_alt) / max(omega, omega_min)

``omega_min`` keeps the torque finite while cranking.  Units: W, rad/s, N·m.
"""
from typing import NamedTuple

from .._jit import jit


class AccessoryParams(NamedTuple):
    mechanical_W: float
    electrical_W: float
    alternator_efficiency: float
    min_speed_rad_s: float


@jit
def accessory_torque(p, speed):
    """Accessory drag torque [N·m] on the crankshaft (zero when the engine is stopped)."""
    if speed <= 0.0:
        return 0.0
    power = p.mechanical_W + p.electrical_W / p.alternator_efficiency
    return power / max(speed, p.min_speed_rad_s)
