"""Vehicle body: longitudinal point mass and heave, coupled through the tyre normal load.

Model (paper, "Vehicle dynamics module", Fig. 8)
------------------------------------------------
Longitudinal (x along the road, positive forward)::

    m_eq dv/dt = F_x - F_aero - F_roll - F_grade - F_brake - F_spin
    F_aero  = 0.5 * rho * CdA * v**2
    F_roll  = Crr * N                     (N = tyre normal load, below)
    F_grade = m * g * sin(theta)          (theta = road grade angle, uphill positive)

with ``m_eq = m + m_rot`` (rotating inertias reflected, see driveline).  Heave (z
normal to the road, ``delta`` = compression of the lumped suspension + tyre spring,
positive down)::

    m d2(delta)/dt2 = m * g * cos(theta) - N,     N = k * delta + c * d(delta)/dt

The two are coupled by ``F_roll = Crr * N``: on a level road in steady state
``N = m g``; a change of grade changes the normal load through the heave
dynamics.  The lumped spring is the four suspension springs in series with the tyres.

At standstill rolling resistance and brakes are static forces: they hold the body
but never push it backwards (the loop clamps ``v >= 0``).  Units: SI.
"""
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..units import G_ACCEL


class BodyParams(NamedTuple):
    mass_kg: float
    drag_area_m2: float          # Cd * A
    air_density_kg_m3: float
    rolling_resistance: float    # Crr [-]
    wheel_radius_m: float        # rolling radius
    heave_stiffness_N_m: float
    heave_damping_Ns_m: float


@jit
def aero_force(p, v):
    """Aerodynamic drag [N] (still air), opposing forward motion."""
    return 0.5 * p.air_density_kg_m3 * p.drag_area_m2 * v * abs(v)


@jit
def grade_force(p, grade_rad):
    """Gravity component along the road [N], positive resisting uphill motion."""
    return p.mass_kg * G_ACCEL * np.sin(grade_rad)


@jit
def heave_accel(p, grade_rad, delta, delta_dot):
    """d2(delta)/dt2 [m/s^2] and the normal load N [N] for the heave state."""
    normal = p.heave_stiffness_N_m * delta + p.heave_damping_Ns_m * delta_dot
    if normal < 0.0:
        normal = 0.0
    acc = G_ACCEL * np.cos(grade_rad) - normal / p.mass_kg
    return acc, normal


def coastdown_speed(p, m_eq, f0, v0, t):
    """Closed-form coast-down of ``m_eq dv/dt = -(f0 + a v^2)`` (level road, no driveline).

    ``f0`` [N] is the constant resistance (rolling), ``a = 0.5 rho CdA``.  Returns v(t)
    [m/s], zero after the vehicle stops:  v = sqrt(f0/a) tan(atan(v0 sqrt(a/f0)) - t sqrt(a f0)/m_eq).
    """
    a = 0.5 * p.air_density_kg_m3 * p.drag_area_m2
    w = np.sqrt(f0 / a)
    phase = np.arctan(v0 / w) - np.asarray(t) * np.sqrt(a * f0) / m_eq
    return np.where(phase > 0.0, w * np.tan(np.maximum(phase, 0.0)), 0.0)
