import pytest

from tiny_layouts import write_tiny_blendedmvs, write_tiny_dtu


@pytest.fixture(scope="session")
def tiny_dtu(tmp_path_factory):
    """2 scans x 4 views x 2 lights at 64x96."""
    return write_tiny_dtu(tmp_path_factory.mktemp("dtu"))


@pytest.fixture(scope="session")
def small_dtu(tmp_path_factory):
    """2 scans x 4 views x 1 light at 32x64: 8 samples, fast to train on."""
    return write_tiny_dtu(tmp_path_factory.mktemp("dtu_small"), lights=(0,), size=(32, 64), hole=False)


@pytest.fixture(scope="session")
def tiny_blendedmvs(tmp_path_factory):
    return write_tiny_blendedmvs(tmp_path_factory.mktemp("blendedmvs"))
