"""Shared fixtures: the default design and its reference values."""

from __future__ import annotations

import pytest

from ttdesign.design import Design, load_design
from ttdesign.design.paper import reference


@pytest.fixture(scope="session")
def design() -> Design:
    return load_design()


@pytest.fixture(scope="session")
def paper() -> dict:
    return reference()
