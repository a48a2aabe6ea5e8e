"""Shared fixtures. The paper's numbers come from ``frictobs.model.paper`` (one home for them)."""

from __future__ import annotations

import pytest

from frictobs import rotating_arm


@pytest.fixture(scope="session")
def arm():
    """The paper's 1-DOF arm (eq. 27, Table I)."""
    return rotating_arm()
