"""Two Gloo processes on CPU against one process accumulating the same two samples."""
import os
import socket

import torch
import torch.multiprocessing as mp
from torch.utils.data import default_collate

from dmvsnet.data.dtu import DTUTrainDataset
from dmvsnet.losses import dmvsnet_loss
from dmvsnet.model import DMVSNet, ModelOptions
from dmvsnet.model.checkpoint import read_checkpoint
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.distributed import init_distributed, shutdown, wrap_model
from dmvsnet.training.loop import Trainer

TINY = ModelOptions(ndepths=(8, 8, 8), num_depth=32)


def _config(data, output, accumulate):
    return TrainConfig.synthetic(data=str(data), train_list="all", lights=(0,), model=TINY, views=3,
                                 batch_size=1, accumulate=accumulate, epochs=1, max_steps=2,
                                 output=str(output), checkpoint_every=0, summary_every=0, device="cpu")


def _gradient(model, sample):
    batch = default_collate([sample])
    out = model(batch["images"], batch["intrinsics"], batch["extrinsics"], batch["planes"])
    dmvsnet_loss(out.stages, batch["depth"], batch["mask"]).total.backward()


def _worker(rank, world, port, data, out):
    os.environ.update(RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank), MASTER_ADDR="127.0.0.1",
                      MASTER_PORT=str(port))
    torch.set_num_threads(1)
    env = init_distributed("cpu")
    try:
        torch.manual_seed(0)
        ddp, bare = wrap_model(DMVSNet(TINY), env, sync_bn=True)
        _gradient(ddp, DTUTrainDataset(data, "all", 3, 32, lights=(0,))[rank])
        torch.save({n: p.grad for n, p in bare.named_parameters()}, os.path.join(out, f"grad{rank}.pt"))
        result = Trainer(_config(data, os.path.join(out, "ddp"), 1), env=env).run()
        torch.save(result.losses, os.path.join(out, f"losses{rank}.pt"))
    finally:
        shutdown(env)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_gloo_matches_single_process(small_dtu, tmp_path):
    mp.spawn(_worker, args=(2, _free_port(), str(small_dtu), str(tmp_path)), nprocs=2, join=True)

    # gradient of one step: DDP averages the two processes' gradients
    torch.manual_seed(0)
    model = DMVSNet(TINY)
    ds = DTUTrainDataset(small_dtu, "all", 3, 32, lights=(0,))
    _gradient(model, ds[0])
    _gradient(model, ds[1])
    for rank in range(2):
        ddp = torch.load(tmp_path / f"grad{rank}.pt")
        for name, p in model.named_parameters():
            expected = p.grad / 2
            atol = 1e-6 * float(expected.abs().max())
            assert torch.allclose(ddp[name], expected, rtol=1e-4, atol=atol), name

    # a few steps of the training loop: same losses as one process accumulating 2 micro-batches of 1
    single = Trainer(_config(small_dtu, tmp_path / "single", 2)).run()
    losses = [torch.load(tmp_path / f"losses{r}.pt") for r in range(2)]
    assert len(single.losses) == 2 and losses[0] == losses[1]
    assert torch.allclose(torch.tensor(losses[0]), torch.tensor(single.losses), rtol=1e-4)
    a = read_checkpoint(tmp_path / "ddp" / "last.ckpt")
    b = read_checkpoint(tmp_path / "single" / "last.ckpt")
    assert a["progress"] == b["progress"] == {"epoch": 0, "step": 2, "global_step": 2}
    weights = [k for k in b["model"] if b["model"][k].is_floating_point() and "running" not in k]
    close = sum(torch.allclose(a["model"][k], b["model"][k], atol=1e-5) for k in weights)
    assert close == len(weights)
