import numpy as np
import pytest

import isasim
from isasim.cycles import Cycle


@pytest.fixture(scope="session")
def hmmwv():
    return isasim.load_vehicle("hmmwv")


@pytest.fixture(scope="session")
def paper_run(hmmwv):
    return isasim.simulate(hmmwv, "paper-combined")


def ramp_hold_cycle(speed_m_s, ramp_s, total_s, name="ramp-hold"):
    """Schedule: rest, linear ramp to ``speed_m_s`` over ``ramp_s``, then hold to ``total_s``."""
    t = np.arange(0.0, total_s + 1.0, 1.0)
    v = np.clip((t - 5.0) / ramp_s, 0.0, 1.0) * speed_m_s
    return Cycle(name=name, time_s=t, speed_m_s=v, grade_rad=np.zeros_like(t))
