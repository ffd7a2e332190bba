"""Exported inference weights: fp16, options and variant kept, loadable without being told the variant."""
import torch
from support.tiny_model import TINY, tiny_inputs

from dmvsnet.cli.main import main
from dmvsnet.model import DMVSNet, load_network
from dmvsnet.model.checkpoint import read_checkpoint
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.state import Progress, save_training_state
from dmvsnet.weights import export_weights


def _training_checkpoint(path, variant):
    torch.manual_seed(1)
    model = DMVSNet(TINY.with_(variant=variant))
    opt = torch.optim.Adam(model.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    config = TrainConfig.synthetic(model=model.options)
    save_training_state(path, model, opt, sched, config, Progress(3, 0, 30), 1)
    return model


def test_export_keeps_what_inference_needs(tmp_path):
    model = _training_checkpoint(tmp_path / "last.ckpt", "single-branch")
    state = export_weights(tmp_path / "last.ckpt", tmp_path / "w.pt",
                           training={"command": "dmvsnet train ..."})
    stored = read_checkpoint(tmp_path / "w.pt")
    assert "optimizer" not in stored and stored["variant"] == "single-branch" and stored["epoch"] == 2
    assert stored["training"] == {"command": "dmvsnet train ..."} and state["variant"] == "single-branch"
    assert all(v.dtype == torch.float16 for k, v in stored["model"].items() if "num_batches" not in k)
    loaded, _ = load_network(tmp_path / "w.pt")
    assert loaded.variant == "single-branch" and loaded.options.ndepths == TINY.ndepths
    model.eval()
    loaded.eval()
    with torch.no_grad():
        a, b = model(*tiny_inputs()).depth, loaded(*tiny_inputs()).depth
    assert (a - b).abs().max() < 0.5 and (a - b).abs().mean() < 0.05  # fp16 weights, mm-scale depths


def test_export_cli(tmp_path, capsys):
    _training_checkpoint(tmp_path / "last.ckpt", "full")
    (tmp_path / "how.json").write_text('{"data": "synthetic"}')
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--out", str(tmp_path / "w.pt"),
                 "--training", str(tmp_path / "how.json")]) == 0
    assert "variant full" in capsys.readouterr().out
    assert read_checkpoint(tmp_path / "w.pt")["training"] == {"data": "synthetic"}
    assert "inference_size" not in read_checkpoint(tmp_path / "w.pt")  # nothing declared unless asked
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--out", str(tmp_path / "s.pt"),
                 "--inference-size", "64", "96"]) == 0
    assert read_checkpoint(tmp_path / "s.pt")["inference_size"] == [64, 96]
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--out", str(tmp_path / "t.pt"),
                 "--inference-size", "16", "96"]) == 2
    assert not (tmp_path / "t.pt").exists()
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--out", str(tmp_path / "x.pt"),
                 "--training", str(tmp_path / "bad.json")]) == 2
    assert not (tmp_path / "x.pt").exists()


def test_export_averages_several_checkpoints(tmp_path, capsys):
    a = _training_checkpoint(tmp_path / "a.ckpt", "full")
    torch.manual_seed(2)
    b = DMVSNet(TINY)
    opt = torch.optim.Adam(b.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    save_training_state(tmp_path / "b.ckpt", b, opt, sched, TrainConfig.synthetic(model=b.options),
                        Progress(4, 0, 40), 1)
    assert main(["export-weights", str(tmp_path / "a.ckpt"), str(tmp_path / "b.ckpt"), "--fp32",
                 "--out", str(tmp_path / "avg.pt")]) == 0
    stored = read_checkpoint(tmp_path / "avg.pt")
    sa, sb = a.state_dict(), b.state_dict()
    for k, v in stored["model"].items():
        if v.is_floating_point():
            assert torch.allclose(v, (sa[k] + sb[k]) / 2, atol=1e-6), k
        else:
            assert torch.equal(v, sb[k]), k  # BN counters: the last checkpoint's
    assert stored["training"]["averaged"] == ["a.ckpt", "b.ckpt"] and stored["progress"]["global_step"] == 40
    other = _training_checkpoint(tmp_path / "c.ckpt", "single-branch")
    del other
    assert main(["export-weights", str(tmp_path / "a.ckpt"), str(tmp_path / "c.ckpt"),
                 "--out", str(tmp_path / "bad.pt")]) == 2
    assert not (tmp_path / "bad.pt").exists()


def test_export_recomputes_batchnorm_statistics_over_training_samples(tmp_path, small_dtu):
    torch.manual_seed(3)
    model = DMVSNet(TINY)
    for name, buf in model.named_buffers():
        if "running_mean" in name:
            buf.fill_(5.0)  # statistics no sample would give
    opt = torch.optim.Adam(model.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    config = TrainConfig.synthetic(data="elsewhere", train_list="all", lights=(0,), model=TINY, views=3)
    save_training_state(tmp_path / "last.ckpt", model, opt, sched, config, Progress(1, 0, 10), 1)
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--fp32", "--out", str(tmp_path / "w.pt"),
                 "--recompute-bn", str(small_dtu), "--bn-samples", "3", "--threads", "1"]) == 0
    stored = read_checkpoint(tmp_path / "w.pt")
    assert "over 3 training samples of" in stored["training"]["batchnorm"]
    before = model.state_dict()
    for k, v in stored["model"].items():
        if "running_mean" in k:
            assert torch.isfinite(v).all() and not torch.allclose(v, before[k]), k
        elif "running" not in k and "num_batches" not in k:
            assert torch.equal(v, before[k]), k  # the weights are kept
    # the samples are drawn with a seed: the same command gives the same statistics
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--fp32", "--out", str(tmp_path / "v.pt"),
                 "--recompute-bn", str(small_dtu), "--bn-samples", "3", "--threads", "1"]) == 0
    again = read_checkpoint(tmp_path / "v.pt")["model"]
    assert all(torch.equal(again[k], v) for k, v in stored["model"].items())


def test_export_recompute_refuses_what_it_cannot_read_before_writing(tmp_path, small_dtu, caplog):
    _training_checkpoint(tmp_path / "last.ckpt", "full")  # its settings name no data: --recompute-bn gives it
    assert main(["export-weights", str(tmp_path / "last.ckpt"), "--out", str(tmp_path / "x.pt"),
                 "--recompute-bn", str(tmp_path / "missing")]) == 2
    assert "missing: DTU training folder not found" in caplog.text and not (tmp_path / "x.pt").exists()
    export_weights(tmp_path / "last.ckpt", tmp_path / "w.pt")  # an exported file stores no training settings
    assert main(["export-weights", str(tmp_path / "w.pt"), "--out", str(tmp_path / "y.pt"),
                 "--recompute-bn", str(small_dtu)]) == 2
    assert "w.pt: stores no training settings" in caplog.text and not (tmp_path / "y.pt").exists()
