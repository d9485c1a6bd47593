"""Four-speed automatic gearbox (GM 4L80-E): ratios, gear losses, shift and lock-up logic.

Model
-----
* Ratio ``i_g`` (input speed / output speed) per gear; output torque
  ``T_out = i_g * eta_g**s * T_in`` with ``s = +1`` when power flows forward
  (``T_in >= 0``) and ``s = -1`` when the wheels drive (coast), so the mesh loss
  ``T_in * omega_in - T_out * omega_out`` is never negative.
* Shift schedule on vehicle speed and accelerator fraction ``d``: upshift from
  gear n when ``v > v_up,n(d)``, downshift to gear n when ``v < v_down,n(d)``; each
  line is linear in ``d`` between its light-throttle and full-throttle speeds.
  Hysteresis: every downshift line lies below the upshift line it undoes (checked
  on load), and a gear is held at least ``min_time_in_gear_s``.  This cannot hunt:
  after an upshift at ``v_up``, a downshift needs the speed to fall below ``v_down <
  v_up`` at the same throttle, and not before the hold time.
* Shift: the off-going clutch releases and the on-coming one engages
  instantaneously, an inelastic impact (:func:`shift_impact`): the turbine-side
  inertia ``J_t`` is brought to the new synchronous speed with the angular momentum
  about the clutch conserved,
  ``v' = (m_b + j_t g_old g_new) v / (m_b + j_t g_new**2)`` with ``j_t = J_t / r**2``
  and ``g`` the overall ratio turbine/wheel, and the kinetic energy lost,
  ``0.5 m_b v**2 + 0.5 j_t (g_old v)**2 - 0.5 (m_b + j_t g_new**2) v'**2 >= 0``, is
  booked as shift loss.
* Lock-up: commanded in gears >= ``lockup_min_gear`` above a turbine speed, after a
  delay following a shift, and released while the driver brakes (the 4L80-E
  releases its converter clutch on the brake switch) unless ``lockup_while_braking``,
  or, with ``lockup_while_regenerating`` (the hybrid's file sets it), while the power
  management has the ISA generating during braking: a regenerating ISA needs the crank
  coupled to the wheels (through the open converter its torque reaches them only as
  far as the fluid carries it, and drags the engine toward idle, where the idle
  governor would fuel it).

Gears are numbered from 1 (1st) everywhere; ``ratios[gear - 1]`` is the ratio of ``gear``.
Units: speeds m/s (vehicle) and rad/s (shafts); torques N·m.
"""
from typing import NamedTuple

import numpy as np

from .._jit import jit


class TransmissionParams(NamedTuple):
    ratios: np.ndarray               # gear ratio per gear (index gear - 1) [-]
    efficiency: np.ndarray           # mesh efficiency per gear [-]
    upshift_light_m_s: np.ndarray    # v_up,n at d = 0, n = 1..N-1
    upshift_full_m_s: np.ndarray     # v_up,n at d = 1
    downshift_light_m_s: np.ndarray  # v_down to gear n, n = 1..N-1 (from gear n+1)
    downshift_full_m_s: np.ndarray
    min_time_in_gear_s: float
    lockup_min_gear: float           # 1-based
    lockup_min_turbine_rad_s: float
    lockup_delay_s: float            # after a shift
    lockup_while_braking: bool       # False: the clutch opens on the brake switch (4L80-E)
    lockup_while_regenerating: bool  # True: held while braking if the ISA generates (hybrid)


@jit
def shift_decision(p, gear, speed_m_s, accel, time_in_gear):
    """Next gear (1-based) from the schedule; ``gear`` is the present gear (1-based)."""
    # (every field is read before the first branch: a record read after one costs numba an atomic
    # reference count of each of its arrays per call, about 70 ns; see docs/MODEL.md section 10)
    n = p.ratios.shape[0]
    k_up = gear - 1 if gear < n else n - 2          # the thresholds of this gear (clamped indices,
    k_dn = gear - 2 if gear > 1 else 0              # read whether used or not)
    v_up = p.upshift_light_m_s[k_up] + accel * (p.upshift_full_m_s[k_up] - p.upshift_light_m_s[k_up])
    v_dn = p.downshift_light_m_s[k_dn] + accel * (p.downshift_full_m_s[k_dn] - p.downshift_light_m_s[k_dn])
    if time_in_gear < p.min_time_in_gear_s:
        return gear
    if gear < n and speed_m_s > v_up:
        return gear + 1
    if gear > 1 and speed_m_s < v_dn:
        return gear - 1
    return gear


@jit
def lockup_command(p, gear, turbine_speed, braking, regenerating, time_in_gear):
    """True when the converter clutch should be applied (``gear`` 1-based).

    ``braking``: the driver brakes; ``regenerating``: the ISA is commanded to generate while
    braking.  Braking releases the clutch unless ``lockup_while_braking``, or
    ``lockup_while_regenerating`` and ``regenerating``.
    """
    while_braking, while_regenerating = p.lockup_while_braking, p.lockup_while_regenerating   # (fields first)
    min_gear, min_turbine, delay = p.lockup_min_gear, p.lockup_min_turbine_rad_s, p.lockup_delay_s
    released = braking and not (while_braking or (while_regenerating and regenerating))
    return gear >= min_gear and turbine_speed > min_turbine and not released and time_in_gear > delay


@jit
def shift_impact(m_base, j_turbine, g_old, g_new, v):
    """Vehicle speed after an instantaneous shift and the kinetic energy it loses: ``(v', loss)``.

    ``m_base`` [kg]: equivalent mass without the turbine-side inertia; ``j_turbine``
    [kg]: that inertia reflected to the wheels per unit ratio squared (``J_t / r**2``);
    ``g_old``, ``g_new``: overall ratios turbine speed / wheel speed * r [-] before and
    after.  Momentum about the engaging clutch is conserved (inelastic impact).
    """
    ke0 = 0.5 * m_base * v * v + 0.5 * j_turbine * (g_old * v) ** 2
    v_new = (m_base + j_turbine * g_old * g_new) * v / (m_base + j_turbine * g_new * g_new)
    return v_new, ke0 - 0.5 * (m_base + j_turbine * g_new * g_new) * v_new * v_new


def check_hysteresis(p):
    """Raise ValueError unless every downshift line lies below its upshift line."""
    for n in range(len(p.ratios) - 1):
        for d in np.linspace(0.0, 1.0, 11):
            up = p.upshift_light_m_s[n] + d * (p.upshift_full_m_s[n] - p.upshift_light_m_s[n])
            dn = p.downshift_light_m_s[n] + d * (p.downshift_full_m_s[n] - p.downshift_light_m_s[n])
            if not dn < up:
                raise ValueError(f"downshift to gear {n + 1} is not below the upshift from it at throttle {d:.1f}")
