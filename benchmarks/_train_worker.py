"""One measurement process of bench_train_step.py: optimizer steps on a fixed sample, reports JSON."""
from __future__ import annotations

import json
import statistics
import sys
import time

import numpy as np
import torch


def main() -> None:
    cfg = json.loads(sys.argv[1])
    torch.set_num_threads(cfg["threads"])
    from dmvsnet.losses import dmvsnet_loss
    from dmvsnet.model.network import DMVSNet
    from dmvsnet.model.options import ModelOptions

    d = np.load(cfg["inputs"])
    t = {k: torch.from_numpy(d[k])[None] for k in d.files}
    depth = [t[f"depth{i}"] for i in range(3)]
    mask = [t[f"mask{i}"] for i in range(3)]
    torch.manual_seed(0)
    model = DMVSNet(ModelOptions())
    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    times, losses = [], []
    for _ in range(cfg["steps"]):
        start = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg["amp"]):
            out = model(t["images"], t["intrinsics"], t["extrinsics"], t["planes"])
        loss = dmvsnet_loss(out.stages, depth, mask, (0.5, 1.0, 2.0)).total
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - start)
        losses.append(float(loss.detach()))
    print(json.dumps({"impl": cfg["impl"], "times": times, "median_s": statistics.median(times[1:] or times),
                      "losses": losses}))


if __name__ == "__main__":
    main()
