"""Shared fixtures: the paper's arm and its reference numbers (section V, Tables I and II)."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs import rotating_arm

#: lambda used by the paper for the arm (section V.A) [N m s/rad]
PAPER_LAMBDA = -2.572
#: nominal gains of Table II
NOMINAL_K = 98.0
NOMINAL_L = np.array([[100.0], [80.0]])
NOMINAL_N = np.array([[-8.0, -0.9]])


@pytest.fixture(scope="session")
def arm():
    return rotating_arm()
