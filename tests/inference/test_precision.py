"""The opt-in reduced precision of predict: where it may run, what it records, what it computes."""
import numpy as np
import pytest
import torch

from dmvsnet.errors import DMVSNetError
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference import precision as prec
from dmvsnet.inference.manifest import settings_of
from dmvsnet.inference.model import build_estimator
from dmvsnet.io import read_pfm

SMALL = dict(num_views=3, max_h=64, max_w=64)


def test_fp32_is_the_default_and_reduced_precisions_are_checked(monkeypatch):
    assert PredictOptions().precision == "fp32"
    with pytest.raises(DMVSNetError, match="one of fp32, bf16, fp16"):
        PredictOptions(precision="int8").check()
    with pytest.raises(DMVSNetError, match="fp16 runs on CUDA only"):
        PredictOptions(precision="fp16").check()
    with pytest.raises(DMVSNetError, match="drop --no-fast"):
        PredictOptions(precision="bf16", fast=False).check()
    monkeypatch.setattr(prec, "cpu_has_amx_bf16", lambda: False)
    with pytest.raises(DMVSNetError, match="needs a CPU with AMX-BF16"):
        PredictOptions(precision="bf16").check()
    PredictOptions(precision="fp16", device="cuda").check()  # autocast there: checked by torch at run time
    monkeypatch.setattr(prec, "cpu_has_amx_bf16", lambda: True)
    PredictOptions(precision="bf16").check()


def test_amx_flag_read_from_cpuinfo(tmp_path, monkeypatch):
    fake = tmp_path / "cpuinfo"
    fake.write_text("processor\t: 0\nflags\t\t: fpu avx512f amx_tile amx_bf16 amx_int8\n")
    real_path = prec.Path
    monkeypatch.setattr(prec, "Path", lambda p: fake if p == "/proc/cpuinfo" else real_path(p))
    prec.cpu_has_amx_bf16.cache_clear()
    try:
        assert prec.cpu_has_amx_bf16()
        fake.write_text("processor\t: 0\nflags\t\t: fpu avx512f amx_tile\n")
        prec.cpu_has_amx_bf16.cache_clear()
        assert not prec.cpu_has_amx_bf16()
    finally:
        prec.cpu_has_amx_bf16.cache_clear()


def test_manifest_of_fp32_is_unchanged_and_bf16_is_its_own_setting(monkeypatch):
    monkeypatch.setattr(prec, "cpu_has_amx_bf16", lambda: True)  # (options refuse bf16 where it cannot run)
    fp32 = settings_of(PredictOptions(), (64, 64))
    assert fp32["amp"] is False and "precision" not in fp32  # folders of earlier versions stay current
    bf16 = settings_of(PredictOptions(precision="bf16"), (64, 64))
    assert bf16["precision"] == "bf16" and bf16 != fp32


def test_bf16_prediction_is_written_near_fp32(parity_dir, tmp_path, monkeypatch):
    """bf16 on the CPU really runs (the convolutions in bfloat16) and lands near the exact maps."""
    monkeypatch.setattr(prec, "cpu_has_amx_bf16", lambda: True)  # runs, emulated, where AMX is absent
    maps = {}
    for name in ("fp32", "bf16"):
        options = PredictOptions(precision=name, **SMALL)
        estimator, opts = build_estimator(parity_dir / "checkpoint.ckpt", options, "cpu")
        kinds = {p.dtype for p in estimator.network.cost_regularization.parameters()}
        assert kinds == ({torch.bfloat16} if name == "bf16" else {torch.float32})
        predict_scene(estimator, parity_dir / "data/scan1", tmp_path / name, opts.check(), progress=False)
        maps[name] = read_pfm(tmp_path / name / "scan1/depth_est/00000000.pfm")
    rel = np.abs(maps["bf16"] - maps["fp32"]) / maps["fp32"]
    assert 0 < np.median(rel) < 5e-3
