import pytest
import torch

from dmvsnet.errors import FormatError
from dmvsnet.model import DMVSNet, load_weights
from dmvsnet.model.checkpoint import describe_state_dict, extract_state_dict, read_checkpoint


def test_accepts_module_prefix_and_bare_state_dict(parity_dir, tmp_path):
    sd = read_checkpoint(parity_dir / "checkpoint.ckpt")["model"]
    torch.save({"model": {"module." + k: v for k, v in sd.items()}}, tmp_path / "ddp.ckpt")
    torch.save(dict(sd), tmp_path / "bare.pt")
    for name in ("ddp.ckpt", "bare.pt"):
        m = DMVSNet()
        load_weights(m, tmp_path / name)
        assert torch.equal(m.feature.conv0[0].conv.weight, sd["feature.conv0.0.conv.weight"])


def test_wrong_architecture_lists_differing_keys(parity_dir, tmp_path):
    sd = dict(read_checkpoint(parity_dir / "checkpoint.ckpt")["model"])
    sd.pop("cost_regularization.2.cosR_huge.prob.weight")
    sd["extra.weight"] = torch.zeros(1)
    sd["feature.out1.weight"] = torch.zeros(32, 32, 1, 1)
    torch.save({"model": sd}, tmp_path / "bad.ckpt")
    with pytest.raises(FormatError) as e:
        load_weights(DMVSNet(), tmp_path / "bad.ckpt")
    msg = str(e.value)
    assert "bad.ckpt" in msg and "cost_regularization.2.cosR_huge.prob.weight" in msg
    assert "extra.weight" in msg and "feature.out1.weight (32, 32, 1, 1) vs (64, 32, 1, 1)" in msg


def test_not_a_checkpoint(tmp_path):
    (tmp_path / "x.ckpt").write_bytes(b"garbage")
    with pytest.raises(FormatError, match="x.ckpt: not a readable PyTorch checkpoint"):
        read_checkpoint(tmp_path / "x.ckpt")


def test_describe(parity_dir):
    params, info = describe_state_dict(extract_state_dict(read_checkpoint(parity_dir / "checkpoint.ckpt")))
    assert params == 2_673_048
    assert info["dual_branch"] and info["cascade_dual_depth"] and info["doubled_features"]
