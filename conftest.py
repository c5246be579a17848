"""Settings every test shares (the unit tests of each package under src/<pkg>/test and tests/integration): the
hypothesis profiles and the slow-test switch."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

# The suite draws the same examples on every run, so CI can't go red by the luck of the draw; `make fuzz`
# (profile "explore") draws new, many more, to look for what the fixed ones miss.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)  # timing is no verdict here
settings.register_profile("explore", max_examples=2000, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_addoption(parser):
    parser.addoption("--run-slow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with `make test-slow`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
