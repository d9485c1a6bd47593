"""Driveline downstream of the gearbox: transfer case, differentials, geared hubs, brakes.

Model
-----
* Rigid shafts (no compliance): wheel speed ``omega_w = v / r`` (no tyre slip),
  propeller-shaft speed ``omega_prop = i_axle * omega_w`` with ``i_axle = i_diff * i_hub``,
  gearbox output ``omega_out = i_tc * omega_prop``, turbine ``omega_t = i_g * omega_out``.
* Torque path: ``T_wheels = i_tc * i_axle * eta_tc**s * eta_axle**s * T_out`` (``s`` = +1
  driving, -1 coasting) so mesh losses are never negative; plus a drag (spin) loss
  at the gearbox output, ``T_spin = T_spin0 + c_spin * omega_out``, opposing rotation.
  The transfer case splits torque 50/50 front/rear; with rigid shafts and equal
  tyres the split does not change the longitudinal dynamics, so the axles are lumped.
* Rotating inertias are reflected to the vehicle as equivalent mass:
  ``m_rot = (J_wheels + J_prop * i_axle**2 + J_t * (i_g i_tc i_axle)**2) / r**2``.
* Friction brakes: force ``F_b = b * F_b,max`` at the tyres for a brake fraction ``b``
  in [0, 1]; at standstill they hold the vehicle (static friction up to ``F_b``).

Units: N·m, rad/s, m, kg·m^2.
"""
from typing import NamedTuple

from .._jit import jit


class DrivelineParams(NamedTuple):
    transfer_ratio: float
    transfer_efficiency: float
    axle_ratio: float                # differential x geared hub
    axle_efficiency: float
    spin_loss_Nm: float              # constant drag at the gearbox output [N·m]
    spin_loss_Nm_per_rad_s: float    # viscous drag at the gearbox output
    prop_inertia_kgm2: float         # gearbox output + propeller shafts + diff input, at prop speed
    wheel_inertia_kgm2: float        # all four wheel ends (tyre, rim, hub, half-shaft)
    brake_force_max_N: float


@jit
def directed(eta, s):
    """Mesh efficiency in the direction of power flow: ``eta`` forward (``s > 0``), ``1/eta`` when the
    wheels drive (``s < 0``), 1 for ``s = 0``; so ``T_out = i * directed(eta, s) * T_in`` never
    creates energy."""
    if s > 0.0:
        return eta
    if s < 0.0:
        return 1.0 / eta
    return 1.0


@jit
def spin_loss_torque(p, output_speed):
    """Drag torque [N·m] at the gearbox output: ``T_spin0 min(1, w/1 rad/s) + c_spin w`` (zero at rest)."""
    return p.spin_loss_Nm * min(1.0, output_speed) + p.spin_loss_Nm_per_rad_s * output_speed
