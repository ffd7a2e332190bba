"""The training loop's starting weights (``init``): loaded through the one loader into the network the
run's options describe; another architecture is refused naming the keys that differ."""
import pytest
import torch

from dmvsnet.errors import FormatError
from dmvsnet.model import DMVSNet, ModelOptions, save_checkpoint
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.loop import Trainer

MODEL = ModelOptions(ndepths=(8, 8, 8), num_depth=32, base_channels=8)


def config(data, output, **changes):
    return TrainConfig.synthetic(data=str(data), train_list=["scan1"], lights=(0,), views=3, epochs=1,
                                 batch_size=1, model=MODEL, output=str(output), summary_every=0,
                                 device="cpu", **changes)


def test_init_weights_are_loaded_into_the_runs_network(small_dtu, tmp_path):
    torch.manual_seed(3)
    source = DMVSNet(MODEL)
    save_checkpoint(tmp_path / "init.ckpt", source, 0)
    trainer = Trainer(config(small_dtu, tmp_path / "run", init=str(tmp_path / "init.ckpt")))
    assert trainer.bare.options == MODEL
    loaded = trainer.bare.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in source.state_dict().items())


def test_init_of_another_architecture_is_refused_naming_keys(small_dtu, tmp_path):
    save_checkpoint(tmp_path / "single.ckpt", DMVSNet(MODEL.with_(variant="single-depth")), 0)
    with pytest.raises(FormatError, match="single.ckpt: checkpoint does not match this network") as e:
        Trainer(config(small_dtu, tmp_path / "run", init=str(tmp_path / "single.ckpt")))
    assert "missing" in str(e.value)
