"""Recompute a checkpoint's BatchNorm running statistics over training samples, then export it.

    python tools/weights/recompute_bn.py CKPT --data photo_train --samples 200 --out W.pt [--training T.json]

The samples come from ``--data`` in the checkpoint's own training layout and settings (the photo preset
when it stores none), drawn without replacement with a fixed seed. The weights are kept; only the
running means and variances change (see :mod:`dmvsnet.training.batchnorm_stats`). The output is an
fp16 weights file like ``dmvsnet export-weights`` writes.
"""
from __future__ import annotations

import argparse
import json
import logging
import tempfile
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from dmvsnet.model.checkpoint import load_model, read_checkpoint
from dmvsnet.training.batchnorm_stats import recompute_batchnorm_stats
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.datasets import build_dataset
from dmvsnet.weights import export_weights


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("--data", required=True, help="training data folder")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", required=True)
    ap.add_argument("--training", help="JSON describing how the weights were made (stored with them)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    torch.set_num_threads(args.threads)
    ckpt = read_checkpoint(args.checkpoint)
    stored = ckpt.get("config")
    config = TrainConfig.from_dict(stored) if isinstance(stored, dict) else TrainConfig.photo()
    config = config.with_(data=args.data, augment=False)
    data = build_dataset(config, "train")
    pick = np.random.default_rng(args.seed).choice(len(data), min(args.samples, len(data)), replace=False)
    model, _ = load_model(args.checkpoint, ckpt=ckpt)
    model = model.float()
    loader = DataLoader(Subset(data, pick.tolist()), batch_size=1)
    used = recompute_batchnorm_stats(
        model, tqdm(loader, desc="BatchNorm statistics", unit="sample"),
        lambda m, b: m(b["images"], b["intrinsics"], b["extrinsics"], b["planes"]))
    if args.training:
        training = json.loads(Path(args.training).read_text())
    else:
        training = dict(ckpt.get("training") or {})
    training["batchnorm"] = (f"running statistics recomputed over {used} training samples of "
                             f"{Path(args.data).name} (cumulative average, weights unchanged)")
    with tempfile.TemporaryDirectory() as tmp:
        full = dict(ckpt)
        full["model"] = model.state_dict()
        torch.save(full, Path(tmp) / "recomputed.ckpt")
        export_weights(Path(tmp) / "recomputed.ckpt", args.out, training=training)
    print(f"wrote {args.out}: BatchNorm statistics over {used} samples")


if __name__ == "__main__":
    main()
