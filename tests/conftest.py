import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Outputs of the authors' released code, carried in the repository (tests/fixtures/official-parity/README.md)
PARITY = ROOT / "tests" / "fixtures" / "official-parity"


@pytest.fixture(scope="session")
def parity_dir() -> Path:
    if not PARITY.exists():
        pytest.fail(f"parity fixtures not found at {PARITY}")
    return PARITY


@pytest.fixture(autouse=True)
def _single_thread_torch():
    # Tests run under xdist with 2 workers on 2 cores: one thread each avoids oversubscription.
    import torch
    torch.set_num_threads(int(os.environ.get("DMVSNET_TEST_THREADS", "1")))
    yield
