"""Fixtures shared by the test files."""
import pytest

import tvad_mini as tv


@pytest.fixture(scope="session")
def env():
    """The moving-block world (stateless, so one instance serves every test)."""
    return tv.make_env("moving_block")


@pytest.fixture
def usual_mode():
    """The permission bits a plain open() gives a new file under the current umask."""
    import os
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@pytest.fixture
def ctrl_c():
    """A stand-in for a writer that gets Ctrl-C: raises KeyboardInterrupt whatever it is given."""
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    return interrupted
