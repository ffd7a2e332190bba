import pickle
import warnings

import pytest
import torch

from dmvsnet.errors import FormatError
from dmvsnet.model import load_network
from dmvsnet.model.checkpoint import describe_state_dict, extract_state_dict, read_checkpoint


def test_accepts_module_prefix_and_bare_state_dict(parity_dir, tmp_path):
    sd = read_checkpoint(parity_dir / "checkpoint.ckpt")["model"]
    torch.save({"model": {"module." + k: v for k, v in sd.items()}}, tmp_path / "ddp.ckpt")
    torch.save(dict(sd), tmp_path / "bare.pt")
    for name in ("ddp.ckpt", "bare.pt"):
        m, _ = load_network(tmp_path / name)
        assert torch.equal(m.feature.conv0[0].conv.weight, sd["feature.conv0.0.conv.weight"])


def test_wrong_architecture_lists_differing_keys(parity_dir, tmp_path):
    sd = dict(read_checkpoint(parity_dir / "checkpoint.ckpt")["model"])
    sd.pop("cost_regularization.2.cosR_huge.prob.weight")
    sd["extra.weight"] = torch.zeros(1)
    sd["feature.out1.weight"] = torch.zeros(32, 32, 1, 1)
    torch.save({"model": sd}, tmp_path / "bad.ckpt")
    with pytest.raises(FormatError) as e:
        load_network(tmp_path / "bad.ckpt")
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


class Opaque:
    """An object a checkpoint must not hold."""


def _refusal(path):
    """The FormatError of ``read_checkpoint(path)`` and the warnings it let through."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with pytest.raises(FormatError) as e:
            read_checkpoint(path)
    return str(e.value), [str(w.message) for w in seen]


@pytest.mark.parametrize("write", [lambda obj, p: torch.save(obj, p),
                                   lambda obj, p: p.write_bytes(pickle.dumps(obj))],
                         ids=["torch.save", "raw pickle"])
def test_a_pickle_of_objects_is_refused_as_unsafe_naming_the_file(tmp_path, write):
    write({"model": Opaque()}, tmp_path / "evil.ckpt")
    msg, seen = _refusal(tmp_path / "evil.ckpt")
    assert msg.startswith(f"{tmp_path / 'evil.ckpt'}: refused as unsafe")
    assert "objects other than tensors and plain containers" in msg and "Opaque" in msg
    assert "not a pickle torch wrote" not in msg
    assert seen == []  # torch's protocol warning does not reach the user beside the error


def test_a_raw_pickle_of_plain_values_is_named_as_such_without_warnings(tmp_path):
    (tmp_path / "plain.pkl").write_bytes(pickle.dumps({"weights": [1.0, 2.0]}))
    msg, seen = _refusal(tmp_path / "plain.pkl")
    assert msg.startswith(f"{tmp_path / 'plain.pkl'}: ") and "plain Python pickle" in msg
    assert seen == []
