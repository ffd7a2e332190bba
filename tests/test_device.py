"""One device rule everywhere: cpu, cuda or cuda:N, and a device this machine lacks is refused where a
command is about to use it."""
import pytest
import torch

from dmvsnet.device import check_device, torch_device
from dmvsnet.errors import DMVSNetError


@pytest.mark.parametrize("name", ["cpu", "cuda", "cuda:0", "cuda:12"])
def test_device_names(name):
    assert check_device(name) == name


@pytest.mark.parametrize("name", ["gpu", "cuda:", "cuda:x", "CPU", "mps", "", None, "cpu:0"])
def test_other_names_are_refused_naming_the_setting(name):
    with pytest.raises(DMVSNetError, match=f"--device must be cpu, cuda or cuda:N, got {name!r}"):
        check_device(name, "--device")


def test_torch_device_without_cuda(monkeypatch):
    assert torch_device("cpu") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(DMVSNetError, match="--device cuda:1: CUDA is not available"):
        torch_device("cuda:1")


def test_torch_device_names_a_gpu_this_machine_has(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    assert torch_device("cuda:1") == torch.device("cuda", 1)
    assert torch_device("cuda") == torch.device("cuda")
    with pytest.raises(DMVSNetError, match="--device cuda:2: this machine has 2 GPU"):
        torch_device("cuda:2")


@pytest.mark.parametrize("command", ["predict", "fuse", "demo", "reconstruct"])
def test_every_command_takes_the_same_rule(command, tmp_path, caplog):
    from dmvsnet.cli.main import main

    needs = {"predict": ["--data", "d", "--out", str(tmp_path / "o")],
             "fuse": ["--data", "d", "--depths", "e", "--out", str(tmp_path / "o")],
             "demo": ["--out", str(tmp_path / "o")],
             "reconstruct": ["--images", "i", "--out", str(tmp_path / "o")]}
    assert main([command, *needs[command], "--device", "tpu"]) == 2
    assert "--device must be cpu, cuda or cuda:N, got 'tpu'" in caplog.text
    assert not (tmp_path / "o").exists()
