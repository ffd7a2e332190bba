"""A table of bad inputs a user meets: each gets one line naming the culprit, exit code 2, no traceback
and no output written."""
import logging
from pathlib import Path

import numpy as np
import pytest
import torch

from dmvsnet.cli.main import main
from dmvsnet.io.ply import write_ply

PARITY = str(Path(__file__).resolve().parents[1] / "fixtures/official-parity/data")


class Opaque:
    """An object a checkpoint must not hold."""


def _files(tmp_path):
    (tmp_path / "empty.ckpt").touch()
    (tmp_path / "folder.ckpt").mkdir()
    (tmp_path / "text.ckpt").write_text("hello, not a checkpoint")
    torch.save({"x": 1}, tmp_path / "foreign.ckpt")
    torch.save({"model": Opaque()}, tmp_path / "pickled.ckpt")  # refused, never unpickled
    (tmp_path / "a_file").write_text("x")
    ckpt = torch.load(Path(PARITY).parent / "checkpoint.ckpt", weights_only=True)
    ckpt["model"]["feature.conv0.0.conv.weight"][0, 0, 0, 0] = float("nan")
    torch.save(ckpt, tmp_path / "nan.ckpt")
    gt = tmp_path / "gt"  # DTU evaluation files whose mask is not a MAT-file
    (gt / "ObsMask").mkdir(parents=True)
    (gt / "Points" / "stl").mkdir(parents=True)
    write_ply(gt / "Points/stl/stl001_total.ply", np.random.default_rng(0).random((50, 3)).astype(np.float32))
    (gt / "ObsMask/ObsMask1_10.mat").write_bytes(b"MATLAB 5.0 MAT-file, cut short")
    (gt / "ObsMask/Plane1.mat").write_bytes(b"junk")
    write_ply(tmp_path / "scan1.ply", np.random.default_rng(1).random((50, 3)).astype(np.float32))


def _predict(tmp_path, *extra):
    return ["predict", "--data", PARITY, "--out", str(tmp_path / "out"), "--max-h", "64", "--max-w", "64",
            *extra]


CASES = {
    "empty checkpoint": (lambda t: _predict(t, "--checkpoint", str(t / "empty.ckpt")), "empty file"),
    "checkpoint is a folder": (lambda t: _predict(t, "--checkpoint", str(t / "folder.ckpt")), "is a folder"),
    "text checkpoint": (lambda t: _predict(t, "--checkpoint", str(t / "text.ckpt")),
                        "not a readable PyTorch checkpoint"),
    "foreign checkpoint": (lambda t: _predict(t, "--checkpoint", str(t / "foreign.ckpt")), "is not a tensor"),
    "pickled objects": (lambda t: _predict(t, "--checkpoint", str(t / "pickled.ckpt")),
                        "never runs code from a checkpoint"),
    "NaN weights": (lambda t: _predict(t, "--checkpoint", str(t / "nan.ckpt")),
                    "nan.ckpt: 1 weight tensor(s) hold NaN or inf values, e.g. feature.conv0.0.conv.weight"),
    "corrupt mask file": (lambda t: ["evaluate", "dtu", "--ply", str(t / "scan1.ply"),
                                     "--gt-root", str(t / "gt")], "ObsMask1_10.mat: not a readable MAT-file"),
    "output is a file": (lambda t: ["predict", "--data", PARITY, "--out", str(t / "a_file")],
                         "is a file, not a folder"),
    "bogus device": (lambda t: _predict(t, "--device", "bogus"), "--device must be cpu, cuda or cuda:N"),
    "one view": (lambda t: _predict(t, "--num-views", "1"), "num_views must be an integer of at least 2"),
    "negative threads": (lambda t: _predict(t, "--threads", "-1"), "--threads: must be 0 or more"),
    "train threads": (lambda t: ["train", "--preset", "synthetic", "--data", PARITY,
                                 "--out", str(t / "run"), "--threads", "0"], "--threads: must be at least 1"),
    "negative seed": (lambda t: ["synth", "--seed", "-1", "--out", str(t / "synth")],
                      "--seed: must be 0 or more"),
    "onnx view count": (lambda t: ["export-onnx", "--out", str(t / "m.onnx"), "--num-views", "1"],
                        "--num-views must be at least 2"),
    "onnx suffix": (lambda t: ["export-onnx", "--out", str(t / "m.pt")], "must be an .onnx file"),
    "onnx backend without file": (lambda t: _predict(t, "--backend", "onnxruntime"),
                                  "give it as --checkpoint"),
    "dtu cloud name": (lambda t: ["evaluate", "dtu", "--ply", str(t / "a_file"), "--gt-root", str(t)],
                       "cannot tell the scan number"),
    "fp16 on the CPU": (lambda t: _predict(t, "--precision", "fp16"), "fp16 runs on CUDA only"),
    "bf16 without the fast path": (lambda t: _predict(t, "--precision", "bf16", "--no-fast"),
                                   "drop --no-fast"),
    "amp without the fast path": (lambda t: _predict(t, "--amp", "--no-fast"),
                                  "bf16 (also what --amp means on the CPU)"),
    "precision with onnx": (lambda t: _predict(t, "--backend", "onnxruntime", "--precision", "fp16"),
                            "apply to the torch backend only"),
    "adapt with onnx": (lambda t: _predict(t, "--backend", "onnxruntime", "--adapt", "5"),
                        "apply to the torch backend only"),
    "negative adapt steps": (lambda t: _predict(t, "--adapt", "-1"), "--adapt: must be 0 or more"),
    "adapt lr": (lambda t: _predict(t, "--adapt", "3", "--adapt-lr", "nan"),
                 "adapt: lr must be a positive number, got nan"),
    "reconstruct adapt lr": (lambda t: ["reconstruct", "--images", str(t), "--out", str(t / "rec"),
                                        "--adapt", "3", "--adapt-lr", "-1"],
                             "adapt: lr must be a positive number, got -1"),
    "demo fp16 on the CPU": (lambda t: ["demo", "--out", str(t / "demo"), "--precision", "fp16"],
                             "fp16 runs on CUDA only"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_exit_2_nothing_written(case, tmp_path, caplog, capsys):
    _files(tmp_path)
    args, fragment = CASES[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    with caplog.at_level(logging.ERROR):
        try:
            code = main(args(tmp_path))
        except SystemExit as e:  # argparse's usage errors
            code = e.code
    err = capsys.readouterr().err + caplog.text
    assert code == 2, err
    assert fragment in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
