"""Which device a training process takes: the device rule of every command (cpu, cuda, cuda:N), and
under torchrun the GPU of each process's LOCAL_RANK."""
import pytest
import torch

from dmvsnet.errors import DMVSNetError
from dmvsnet.training.distributed import init_distributed


@pytest.fixture
def two_gpus(monkeypatch):
    """A machine with two GPUs, as far as the device choice can tell."""
    chosen = []
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setattr(torch.cuda, "set_device", chosen.append)
    for name in ("WORLD_SIZE", "RANK", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    return chosen


def test_one_process_takes_the_gpu_it_names(two_gpus):
    assert init_distributed("cuda:1").device == torch.device("cuda", 1) and two_gpus == [1]
    assert init_distributed("cuda").device == torch.device("cuda", 0)
    assert init_distributed("cpu").device == torch.device("cpu")


def test_a_gpu_the_machine_lacks_or_a_misspelt_device_is_refused(two_gpus):
    with pytest.raises(DMVSNetError, match="this machine has 2 GPU"):
        init_distributed("cuda:2")
    with pytest.raises(DMVSNetError, match="device must be cpu, cuda or cuda:N, got 'gpu'"):
        init_distributed("gpu")


def test_under_torchrun_the_local_rank_picks_the_gpu(two_gpus, monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("LOCAL_RANK", "1")
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: True)  # (no process group here)
    assert init_distributed("cuda").device == torch.device("cuda", 1)
    with pytest.raises(DMVSNetError, match="under torchrun each of the 2 processes takes the GPU"):
        init_distributed("cuda:0")
