"""``dmvsnet predict`` under a real ``torchrun`` (2 CPU ranks, Gloo): the same files as one process,
each rank a share of the views; a killed rank's views are redone by the same command, no finished
view twice; a folder another run holds is refused by every rank."""
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dmvsnet.inference.manifest import LOCK
from dmvsnet.inference.runner import view_done
from dmvsnet.inference.sharded import rank_share

SRC = Path(__file__).resolve().parents[2] / "src"
SCENES = ("scan1", "scan2")
VIEWS = 4  # per scene (the parity scene's)


@pytest.fixture(scope="module")
def data(parity_dir, tmp_path_factory):
    """Two scenes (copies of the parity scene): 8 views, so both the scenes and the views are split."""
    root = tmp_path_factory.mktemp("data")
    for name in SCENES:
        shutil.copytree(parity_dir / "data/scan1", root / name)
    return root


def _args(parity_dir, data, out, *extra):
    return ["predict", "--data", str(data), "--out", str(out), "--checkpoint",
            str(parity_dir / "checkpoint.ckpt"), "--num-views", "3", "--max-h", "64", "--max-w", "64",
            "--threads", "1", *extra]


def _torchrun(parity_dir, data, out, *extra):
    return [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
            "-m", "dmvsnet", *_args(parity_dir, data, out, *extra)]


def _env():
    return {**os.environ, "PYTHONPATH": str(SRC), "OMP_NUM_THREADS": "1"}


def _run(cmd, timeout=240):
    return subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=timeout)


def _one_process(parity_dir, data, out, *extra):
    """``dmvsnet predict`` in a process of its own, as the ranks are: in this one, earlier tests changed
    torch's thread settings, after which adaptation's float32 arithmetic differs in the last bits."""
    r = _run([sys.executable, "-m", "dmvsnet", *_args(parity_dir, data, out, *extra)])
    assert r.returncode == 0, r.stderr[-3000:]


@pytest.fixture(scope="module")
def single(parity_dir, data, tmp_path_factory):
    """The outputs of one process (no torchrun)."""
    out = tmp_path_factory.mktemp("single")
    _one_process(parity_dir, data, out)
    return out


def _files(out):
    return {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name != LOCK}


def _assert_same(out, single, scenes=SCENES):
    got, want = _files(out), _files(single)
    assert sorted(got) == sorted(want)
    assert len([p for p in want if p.parts[1] in ("depth_est", "confidence")]) == 2 * len(scenes) * VIEWS
    different = [str(p) for p in want if got[p] != want[p]]
    assert not different, different


def _done(out):
    return sum(view_done(out / s, v) for s in SCENES for v in range(VIEWS))


def test_views_are_dealt_out_as_cards():
    cards = [("a", 0), ("a", 1), ("a", 2), ("b", 0), ("b", 1)]
    assert rank_share(cards, 0, 2) == [("a", 0), ("a", 2), ("b", 1)]
    assert rank_share(cards, 1, 2) == [("a", 1), ("b", 0)]
    assert rank_share(cards, 2, 3) == [("a", 2)] and rank_share(cards[:1], 1, 2) == []


def test_two_ranks_write_what_one_process_writes(parity_dir, data, single, tmp_path):
    r = _run(_torchrun(parity_dir, data, tmp_path))
    assert r.returncode == 0, r.stderr[-3000:]
    _assert_same(tmp_path, single)
    assert "views predicted by rank: 0: 4, 1: 4" in r.stderr
    assert "predicted 8 views of 2 scene(s) on 2 ranks" in r.stdout
    assert r.stderr.count("8 views to predict over 2 ranks") == 1  # (rank 0 reports; rank 1 is quiet)


def _worker_of_rank(parent: int, rank: int):
    """The pid of the torchrun worker ``parent`` started for ``rank`` (None while there is none)."""
    for entry in Path("/proc").iterdir():
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            environ = (entry / "environ").read_bytes().split(b"\0")
        except (OSError, ValueError, IndexError):
            continue
        if ppid == parent and f"RANK={rank}".encode() in environ:
            return int(entry.name)
    return None


def test_a_killed_rank_is_redone_by_the_same_command(parity_dir, data, single, tmp_path):
    cmd = _torchrun(parity_dir, data, tmp_path)
    job = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.time() + 180
    while time.time() < deadline and job.poll() is None and killed is None:
        if _done(tmp_path):  # a first view is written
            killed = _worker_of_rank(job.pid, 1)
            if killed is not None:
                os.kill(killed, signal.SIGKILL)
        time.sleep(0.02)
    _, err = job.communicate(timeout=120)
    assert killed is not None and job.returncode != 0, err[-3000:]
    done = _done(tmp_path)
    assert 1 <= done < len(SCENES) * VIEWS  # killed mid-run: some views finished, some not
    again = _run(cmd)
    assert again.returncode == 0, again.stderr[-3000:]
    # (every unfinished view once, no finished one again)
    assert f"predicted {len(SCENES) * VIEWS - done} views of 2 scene(s) on 2 ranks" in again.stdout
    _assert_same(tmp_path, single)
    assert not list(tmp_path.rglob(".*.tmp*"))


def test_a_folder_another_run_writes_is_refused_by_every_rank(parity_dir, data, tmp_path):
    (tmp_path / "scan2").mkdir()
    with open(tmp_path / "scan2" / LOCK, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        r = _run(_torchrun(parity_dir, data, tmp_path))
    assert r.returncode != 0
    assert r.stderr.count("another dmvsnet process is writing this folder") == 2, r.stderr[-3000:]
    assert not list(tmp_path.glob("*/depth_est/*"))


def test_adapted_on_rank_0_every_rank_predicts_with_its_weights(parity_dir, data, tmp_path):
    adapt = ("--scenes", "scan1", "--adapt", "1")
    _one_process(parity_dir, data, tmp_path / "single", *adapt)
    r = _run(_torchrun(parity_dir, data, tmp_path / "ranks", *adapt))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "views predicted by rank: 0: 2, 1: 2" in r.stderr
    # (rank 1's views too: predicted with the weights rank 0 adapted and broadcast)
    _assert_same(tmp_path / "ranks", tmp_path / "single", scenes=("scan1",))
