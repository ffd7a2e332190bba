"""Checkpoints and resume: a killed run, resumed, ends exactly where an uninterrupted run ends; bad input."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from dmvsnet.data.dtu import DTUTrainDataset
from dmvsnet.errors import DMVSNetError
from dmvsnet.model import ModelOptions
from dmvsnet.model.checkpoint import read_checkpoint
from dmvsnet.model.network import DMVSNet
from dmvsnet.training.config import TrainConfig, resumed_config
from dmvsnet.training.loop import Trainer

SRC = Path(__file__).resolve().parents[2] / "src"
EPOCHS = 2  # 4 samples (one scan), batch 1: 4 steps per epoch
STEPS = 4


def config(data, output, **changes):
    base = TrainConfig.synthetic(data=str(data), train_list=["scan1"], lights=(0,), views=3, epochs=EPOCHS,
                                 batch_size=1, model=ModelOptions(ndepths=(8, 8, 8), num_depth=32),
                                 output=str(output), checkpoint_every=1, summary_every=0, milestones=(1,),
                                 device="cpu")
    return base.with_(**changes)


def weights(path):
    return read_checkpoint(path)["model"]


def assert_same_weights(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


@pytest.fixture(scope="module")
def uninterrupted(small_dtu, tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    torch.set_num_threads(1)  # as the tests it is compared with: bitwise equality needs the same kernels
    result = Trainer(config(small_dtu, out)).run()
    assert result.progress.epoch == EPOCHS and len(result.losses) == STEPS * EPOCHS
    ckpt = read_checkpoint(out / "last.ckpt")
    assert ckpt["epoch"] == EPOCHS - 1 and {"model", "optimizer", "lr_scheduler"} <= ckpt.keys()
    assert (out / "model_000000.ckpt").is_file() and (out / "model_000001.ckpt").is_file()
    return result


def test_stop_mid_epoch_then_resume_is_exact(small_dtu, tmp_path, uninterrupted):
    first = Trainer(config(small_dtu, tmp_path, max_steps=STEPS + 2)).run()
    ckpt = read_checkpoint(tmp_path / "last.ckpt")
    assert ckpt["progress"] == {"epoch": 1, "step": 2, "global_step": STEPS + 2} and ckpt["epoch"] == 0
    second = Trainer(config(small_dtu, tmp_path), resume=tmp_path / "last.ckpt").run()
    assert first.losses + second.losses == uninterrupted.losses
    assert_same_weights(weights(tmp_path / "last.ckpt"), weights(uninterrupted.output / "last.ckpt"))
    assert read_checkpoint(tmp_path / "last.ckpt")["lr_scheduler"] == \
        read_checkpoint(uninterrupted.output / "last.ckpt")["lr_scheduler"]


def test_killed_run_resumes_exactly(small_dtu, tmp_path, uninterrupted):
    out = tmp_path / "killed"
    scans = tmp_path / "scans.txt"
    scans.write_text("scan1\n")
    cmd = [sys.executable, "-m", "dmvsnet", "-q", "train", "--preset", "synthetic", "--data", str(small_dtu),
           "--train-list", str(scans), "--lights", "0", "--views", "3", "--batch-size", "1",
           "--epochs", str(EPOCHS),
           "--ndepths", "8", "8", "8", "--num-depth", "32", "--milestones", "1", "--checkpoint-every", "1",
           "--summary-every", "0", "--device", "cpu", "--threads", "1", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    killed_at = None
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if (out / "last.ckpt").is_file():
            step = read_checkpoint(out / "last.ckpt")["progress"]["global_step"]
            if step >= STEPS + 1:  # within the second epoch
                os.kill(proc.pid, signal.SIGKILL)
                killed_at = step
                break
        time.sleep(0.05)
    proc.wait()
    assert killed_at is not None and proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()[-2000:]
    ckpt = read_checkpoint(out / "last.ckpt")
    assert ckpt["progress"]["global_step"] < STEPS * EPOCHS  # it was stopped inside the run
    stored = TrainConfig.from_dict(ckpt["config"])
    resumed = Trainer(resumed_config(stored, {"output": str(out)}, {}), resume=out / "last.ckpt").run()
    done = ckpt["progress"]["global_step"]
    assert resumed.losses == uninterrupted.losses[done:]
    assert_same_weights(weights(out / "last.ckpt"), weights(uninterrupted.output / "last.ckpt"))


class NaNAt(torch.utils.data.Dataset):
    """A real dataset whose sample ``index`` has a NaN pixel."""

    def __init__(self, base, index):
        self.base, self.index = base, index

    def __len__(self):
        return len(self.base)

    def set_epoch(self, epoch):
        self.base.set_epoch(epoch)

    def __getitem__(self, i):
        s = self.base[i]
        if i == self.index:
            s["images"] = s["images"].copy()
            s["images"][0, 0, 3, 3] = np.nan
        return s


def test_nan_loss_names_step_and_samples(small_dtu, tmp_path):
    cfg = config(small_dtu, tmp_path)
    base = DTUTrainDataset(small_dtu, ["scan1"], 3, 32, lights=(0,))
    order = Trainer(cfg, train_set=base).sampler.order()  # epoch 0's order
    bad = order[2]
    with pytest.raises(DMVSNetError, match=rf"epoch 0, step 2 \(global step 3\).*{base[bad]['id']}"):
        Trainer(cfg, train_set=NaNAt(base, bad)).run()


def test_nan_step_is_skipped_when_allowed(small_dtu, tmp_path, caplog):
    """With max_bad_steps the NaN step updates nothing (weights, BatchNorm statistics) and the run goes on."""
    cfg = config(small_dtu, tmp_path, max_bad_steps=1, epochs=1, checkpoint_every=0)
    base = DTUTrainDataset(small_dtu, ["scan1"], 3, 32, lights=(0,))
    trainer = Trainer(cfg, train_set=NaNAt(base, Trainer(cfg, train_set=base).sampler.order()[2]))
    before = {}
    original = trainer._train_step

    def step(groups, epoch, index):
        if index == 2:
            before.update({k: v.clone() for k, v in trainer.bare.state_dict().items()})
        out = original(groups, epoch, index)
        if index == 2:
            assert out is None
            after = trainer.bare.state_dict()
            for k, v in before.items():
                assert torch.equal(v, after[k]), k  # parameters and BN running statistics untouched
        return out

    trainer._train_step = step
    result = trainer.run()
    assert result.progress.global_step == STEPS and len(result.losses) == STEPS - 1
    assert trainer.bad_steps == 1 and "step skipped (1 of at most 1)" in caplog.text
    assert all(np.isfinite(result.losses))


def test_resume_from_another_variant_is_refused(small_dtu, tmp_path):
    Trainer(config(small_dtu, tmp_path, max_steps=1, model=ModelOptions(ndepths=(8, 8, 8), num_depth=32,
                                                                        variant="single-depth"))).run()
    with pytest.raises(DMVSNetError, match="variant 'single-depth', this run trains 'full'"):
        Trainer(config(small_dtu, tmp_path / "other"), resume=tmp_path / "last.ckpt")
    stored = TrainConfig.from_dict(read_checkpoint(tmp_path / "last.ckpt")["config"])
    with pytest.raises(DMVSNetError, match="keeps its variant"):
        resumed_config(stored, {}, {"variant": "full"})
    with pytest.raises(DMVSNetError, match="lr=0.01"):
        resumed_config(stored, {"lr": 0.01, "epochs": 5}, {})
    assert resumed_config(stored, {"epochs": 5}, {}).epochs == 5


def test_too_few_samples_for_a_step(small_dtu, tmp_path):
    with pytest.raises(DMVSNetError, match="fewer than one step"):
        Trainer(config(small_dtu, tmp_path, batch_size=3, accumulate=3))


def test_amp_on_cpu_trains_in_bfloat16(small_dtu, tmp_path):
    result = Trainer(config(small_dtu, tmp_path, amp=True, max_steps=2)).run()
    assert len(result.losses) == 2 and all(np.isfinite(result.losses))


def test_compiled_correlation_trains_like_grid_sample(small_dtu, tmp_path, uninterrupted, monkeypatch):
    """The compiled warp-and-correlate (with its own backward) gives the default path's loss before
    any update, and after one update the loss of a gradient equal to rounding (the checkerboard min/max
    makes later steps drift apart by a few per cent, as any rounding change does); the run takes it."""
    import dmvsnet.model.network as network

    calls = []
    compiled = network.trainable_correlation_volume
    monkeypatch.setattr(network, "trainable_correlation_volume",
                        lambda *a: calls.append(1) or compiled(*a))
    torch.set_num_threads(1)
    result = Trainer(config(small_dtu, tmp_path, compiled_correlation=True, max_steps=2)).run()
    assert calls, "the compiled correlation was not used"
    assert result.losses[0] == pytest.approx(uninterrupted.losses[0], rel=1e-5)
    assert result.losses[1] == pytest.approx(uninterrupted.losses[1], rel=5e-3)


def test_compiled_correlation_kept_checkpoints_and_frozen_batchnorm_may_change_on_resume():
    stored = TrainConfig.photo()
    changed = resumed_config(stored, {"compiled_correlation": True, "keep_step_checkpoints": True,
                                      "freeze_bn": True}, {})
    assert changed.compiled_correlation and changed.keep_step_checkpoints and changed.freeze_bn


def test_step_checkpoints_are_kept_as_they_were(small_dtu, tmp_path):
    """Each periodic checkpoint stays as step_NNNNNNN.ckpt holding that step's weights, though
    last.ckpt is rewritten after it."""
    torch.set_num_threads(1)
    Trainer(config(small_dtu, tmp_path, max_steps=3, checkpoint_every=2, keep_step_checkpoints=True)).run()
    assert sorted(p.name for p in tmp_path.glob("step_*.ckpt")) == ["step_0000002.ckpt"]
    kept = read_checkpoint(tmp_path / "step_0000002.ckpt")
    assert kept["progress"]["global_step"] == 2
    assert read_checkpoint(tmp_path / "last.ckpt")["progress"]["global_step"] == 3
    moved = [k for k, v in weights(tmp_path / "last.ckpt").items() if not torch.equal(v, kept["model"][k])]
    assert moved, "the kept checkpoint follows last.ckpt"


def test_frozen_batchnorm_keeps_its_statistics_and_learns_its_affine(small_dtu, tmp_path):
    """With freeze_bn every BatchNorm layer normalises with its running statistics, which stay as they
    started (across an epoch's end and a validation), while its scale and shift still move; without
    it the statistics follow the batches."""
    torch.set_num_threads(1)
    # 6 steps of 4 per epoch, with a validation between the epochs: the second epoch freezes again
    frozen_run = config(small_dtu, tmp_path / "frozen", freeze_bn=True, max_steps=STEPS + 2,
                        val_list=["scan2"], val_views=3)
    Trainer(frozen_run).run()
    Trainer(config(small_dtu, tmp_path / "free", max_steps=2)).run()
    fresh = DMVSNet(config(small_dtu, tmp_path).model).state_dict()
    frozen, free = weights(tmp_path / "frozen" / "last.ckpt"), weights(tmp_path / "free" / "last.ckpt")
    stats = [k for k in fresh if k.endswith(("running_mean", "running_var", "num_batches_tracked"))]
    affine = [k[: -len("running_mean")] + "weight" for k in stats if k.endswith("running_mean")]
    assert stats and affine
    assert all(torch.equal(frozen[k], fresh[k]) for k in stats)
    assert not any(torch.equal(free[k], fresh[k]) for k in stats if k.endswith("running_mean"))
    assert sum(not torch.equal(frozen[k], fresh[k]) for k in affine) > len(affine) // 2
