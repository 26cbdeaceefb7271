"""Every process a test started is stopped when it ends, whatever happened in it."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.deploy.loopback import stop_leftovers


@pytest.fixture(autouse=True)
def _stop_processes() -> Iterator[None]:
    yield
    stop_leftovers()
