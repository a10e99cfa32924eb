"""Prefect for the flow tests: a temporary PREFECT_HOME, no analytics, one local test server.

Prefect never reaches the network here: ``prefect_test_harness`` runs a temporary server on the
loopback interface with a temporary database, and every subprocess gets our PREFECT_* settings only.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from collections.abc import Iterator

import pytest

# Before prefect is imported anywhere in these tests: its home (profiles, local storage) in tmp.
_HOME = tempfile.mkdtemp(prefix="motiontrans-prefect-home-")
atexit.register(shutil.rmtree, _HOME, ignore_errors=True)
os.environ["PREFECT_HOME"] = _HOME
os.environ["PREFECT_SERVER_ANALYTICS_ENABLED"] = "false"
os.environ.pop("PREFECT_API_URL", None)
os.environ.pop("PREFECT_PROFILE", None)


@pytest.fixture(scope="session")
def prefect_api() -> Iterator[str]:
    """A temporary Prefect server for this test session; its API URL."""
    from prefect.settings import PREFECT_API_URL, PREFECT_HOME, temporary_settings
    from prefect.testing.utilities import prefect_test_harness

    with temporary_settings({PREFECT_HOME: _HOME}), prefect_test_harness(server_startup_timeout=180):
        yield str(PREFECT_API_URL.value())
