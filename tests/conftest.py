"""Shared fixtures. The paper's numbers come from ``frictobs.model.paper`` (one home for them)."""

from __future__ import annotations

import os
import tempfile

import pytest

from frictobs import rotating_arm

# the store of compiled LMIs (frictobs.synthesis.store) goes to a folder of this test session, never
# to the user's ~/.cache; set before any test runs, so that the commands the tests start inherit it
_CACHE = tempfile.TemporaryDirectory(prefix="frictobs-test-cache-")
os.environ["FRICTOBS_CACHE_DIR"] = _CACHE.name


@pytest.fixture(scope="session")
def arm():
    """The paper's 1-DOF arm (eq. 27, Table I)."""
    return rotating_arm()
