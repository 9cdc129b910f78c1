"""Helpers of the API tests (the shared ``client`` fixture is in tests/conftest.py, for every test directory)."""

from __future__ import annotations

import copy

from fastapi.testclient import TestClient


def wait_until_warm(entered: TestClient) -> None:
    """Block until the lifespan's background warm-up of an entered TestClient's app is done (/healthz 200 from then on)."""
    warm = entered.app.state.warm
    if warm is not None:
        entered.portal.call(warm.wait)


def without_solve_time(response: dict) -> dict:
    """A plan response with the one field that differs between two runs (the wall time) removed."""
    response = copy.deepcopy(response)
    response["solver"].pop("solve_time_s")
    return response
