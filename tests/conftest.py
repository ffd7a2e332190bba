import os
import shutil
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


@pytest.fixture(autouse=True, scope="session")
def _private_cache(tmp_path_factory):
    # Caches written by the code under test (and by the commands it starts) stay out of the home folder.
    os.environ["DMVSNET_CACHE"] = str(tmp_path_factory.mktemp("dmvsnet-cache"))
    yield


@pytest.fixture(autouse=True)
def _single_thread_torch():
    # Tests run under xdist with 2 workers on 2 cores: one thread each avoids oversubscription.
    import torch
    torch.set_num_threads(int(os.environ.get("DMVSNET_TEST_THREADS", "1")))
    yield


# A real headless browser (Debian's chromium driven by Playwright) for pages a person looks at.

def _chromium() -> str:
    for name in (os.environ.get("DMVSNET_CHROMIUM", ""), "chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return ""


@pytest.fixture(scope="module")
def browser():
    """A launched chromium with software WebGL (SwiftShader), as on a machine without a GPU."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="pip install playwright")
    path = _chromium()
    if not path:
        pytest.skip("no chromium on PATH (apt install chromium); .ci/run installs it")
    with sync_api.sync_playwright() as pw:
        flags = ["--no-sandbox", "--disable-dev-shm-usage", "--enable-unsafe-swiftshader",
                 "--use-angle=swiftshader"]
        b = pw.chromium.launch(executable_path=path, args=flags)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    """A fresh page whose console errors and uncaught exceptions are collected in ``page.errors``."""
    p = browser.new_page(viewport={"width": 800, "height": 700})
    p.errors = []
    p.on("console", lambda m: p.errors.append(m.text) if m.type == "error" else None)
    p.on("pageerror", lambda e: p.errors.append(str(e)))
    yield p
    p.close()
