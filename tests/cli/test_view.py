import queue
import re
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from support.net import free_port

from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.report.viewer_server import listen
from dmvsnet.io import write_ply


def _cloud(tmp_path):
    rng = np.random.default_rng(0)
    write_ply(tmp_path / "cloud.ply", rng.normal(size=(2000, 3)), rng.integers(0, 255, (2000, 3), np.uint8))
    return tmp_path / "cloud.ply"


def _view(*args):
    return [sys.executable, "-m", "dmvsnet", "view", *map(str, args)]


def test_view_serves_a_ply_at_the_url_it_prints_until_stopped(tmp_path):
    port = free_port()
    proc = subprocess.Popen(_view(_cloud(tmp_path), "--port", port), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    try:
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            try:
                line = lines.get(timeout=1)
            except queue.Empty:
                assert proc.poll() is None, "view exited"
                continue
            found = re.search(r"viewer at (http://\S+)", line)
            url = found and found.group(1)
        assert url and url.startswith(f"http://127.0.0.1:{port}/?token=")
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "<html" in page.lower()
        with pytest.raises(urllib.error.HTTPError) as refused:  # the address without its token
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
        assert refused.value.code == 403
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def _fails_at_once(*args):
    """Run ``dmvsnet view ARGS``: it must exit 2 within seconds, with its one error line."""
    try:
        done = subprocess.run(_view(*args), capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        pytest.fail(f"dmvsnet view {' '.join(map(str, args))} hung")
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("ERROR")]
    assert len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    return errors[0]


def test_view_on_an_address_this_machine_lacks_exits_2_at_once(tmp_path):
    # 192.0.2.1 is TEST-NET-1 (RFC 5737): no machine has it
    line = _fails_at_once(_cloud(tmp_path), "--host", "192.0.2.1", "--port", free_port())
    assert "cannot listen on 192.0.2.1:" in line and "assign requested address" in line
    line = _fails_at_once(_cloud(tmp_path), "--host", "192.0.2.1")  # the default port: no retrying
    assert "cannot listen on 192.0.2.1:8080: " in line
    line = _fails_at_once(_cloud(tmp_path), "--host", "no-such-host.invalid")
    assert "cannot listen on no-such-host.invalid:8080: " in line


def test_view_on_a_port_taken_exits_2_when_that_port_was_asked_for(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        line = _fails_at_once(_cloud(tmp_path), "--port", port)
        assert f"cannot listen on 127.0.0.1:{port}: Address already in use" in line


def test_the_default_port_moves_on_to_the_next_free_one():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        sock = listen("127.0.0.1", port, next_free=True)
        try:
            assert sock.getsockname()[1] > port
        finally:
            sock.close()
        with pytest.raises(DMVSNetError, match=f"cannot listen on 127.0.0.1:{port}: Address already in use"):
            listen("127.0.0.1", port)


def test_view_refuses_bad_paths_before_serving(tmp_path, caplog):
    assert main(["view", str(tmp_path / "missing.ply")]) == 2
    assert "missing.ply: no such file or folder" in caplog.text
    (tmp_path / "notes.txt").write_text("x")
    assert main(["view", str(tmp_path / "notes.txt")]) == 2
    assert "not a .ply file" in caplog.text
    assert main(["view", str(tmp_path)]) == 2
    assert "neither a predicted scene" in caplog.text
