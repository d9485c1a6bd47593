"""Unit conversions used at the edges (loading data, printing reports).

Inside the model everything is SI: m, s, kg, rad/s, N·m, W, J.
"""
import math

MPH_TO_M_S = 0.44704          # exact, 1 mile = 1609.344 m
KMH_TO_M_S = 1.0 / 3.6
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)
M_PER_MILE = 1609.344
L_PER_US_GALLON = 3.785411784
G_ACCEL = 9.80665             # standard gravity [m/s^2]
