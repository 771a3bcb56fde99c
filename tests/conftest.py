"""Fixtures shared by the test files."""
import pytest

import tvad_mini as tv


@pytest.fixture(scope="session")
def env():
    """The moving-block world (stateless, so one instance serves every test)."""
    return tv.make_env("moving_block")
