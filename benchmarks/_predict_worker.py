"""One measurement process of bench_predict.py: loads a network, runs N predictions, reports JSON.

Run by bench_predict.py in a fresh process per configuration so peak memory is measured cleanly: the
resident set on the CPU, the allocator's peak on CUDA (timed between synchronisations).
"""
from __future__ import annotations

import contextlib
import json
import resource
import sys
import time

import numpy as np
import torch


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    cfg = json.loads(sys.argv[1])
    torch.set_num_threads(cfg["threads"])
    data = np.load(cfg["inputs"])
    device = torch.device(cfg.get("device", "cpu"))
    imgs, intr, extr, planes = (torch.from_numpy(data[k]).to(device)
                                for k in ("images", "intrinsics", "extrinsics", "planes"))
    cuda = device.type == "cuda"
    sd = torch.load(cfg["checkpoint"], map_location="cpu", weights_only=True)["model"]
    if cfg["impl"] == "reference":
        sys.path.insert(0, cfg["reference"])
        from networks.mvsnet import MVSNet  # the reference implementation, from a checkout outside this repo
        net = MVSNet(ndepths=[48, 32, 8], depth_interval_ratio=[4, 2, 1], inverse_depth=True)
        net.load_state_dict(sd)
        net.eval().to(device)
        k4 = intr.clone()
        k4[:, :, :2] /= 4

        def run():
            pm = {}
            for s, f in (("stage1", 1), ("stage2", 2), ("stage3", 4)):
                m = torch.zeros(1, intr.shape[1], 2, 4, 4, device=device)
                m[:, :, 0] = extr
                m[:, :, 1, :3, :3] = k4
                m[:, :, 1, :2, :] *= f
                pm[s] = m
            out = net(imgs, pm, planes)
            return out["depth"], out["photometric_confidence"]
    else:
        from dmvsnet.model import DMVSNet
        net = DMVSNet()
        net.load_state_dict(sd)
        net.eval().to(device)
        if cfg["impl"] in ("fast", "baseline", "bf16", "fp16"):  # baseline: another checkout's fast path
            try:
                from dmvsnet.model.inference_rewrite import prepare_for_inference
            except ImportError:  # a baseline checkout from before the module's rename
                from dmvsnet.model.fast import prepare_for_inference
            # bf16 on the CPU: bfloat16 convolutions; reduced precision on CUDA: autocast. (Older
            # checkouts, as baselines, take no dtype.)
            extra = (torch.bfloat16,) if cfg["impl"] == "bf16" and not cuda else ()
            net = prepare_for_inference(net, *extra)
        reduced = {"bf16": torch.bfloat16, "fp16": torch.float16}.get(cfg["impl"]) if cuda else None

        def run():
            with torch.autocast("cuda", dtype=reduced) if reduced else contextlib.nullcontext():
                out = net(imgs, intr, extr, planes)
            return out.depth.float(), out.confidence.float()

    times = []
    base = 0.0 if cuda else rss_mb()
    if cuda:
        torch.cuda.reset_peak_memory_stats(device)
        base = torch.cuda.memory_allocated(device) / 2 ** 20
    with torch.no_grad():
        for _ in range(cfg["repeats"]):
            if cuda:
                torch.cuda.synchronize(device)
            t0 = time.perf_counter()
            depth, conf = run()
            if cuda:
                torch.cuda.synchronize(device)
            times.append(time.perf_counter() - t0)
    if cuda:
        peak = torch.cuda.max_memory_allocated(device) / 2 ** 20
    else:
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    np.save(cfg["output"], np.stack([depth[0].cpu().numpy(), conf[0].cpu().numpy()]))
    print(json.dumps({"impl": cfg["impl"], "times": times, "rss_before_mb": base, "peak_rss_mb": peak}))


if __name__ == "__main__":
    main()
