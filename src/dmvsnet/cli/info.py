"""``dmvsnet info``: what a checkpoint holds."""
from __future__ import annotations

import argparse
import json

from dmvsnet.model.checkpoint import describe_state_dict, extract_state_dict, load_network, read_checkpoint
from dmvsnet.model.macs import count_macs
from dmvsnet.weights import checkpoint_or_shipped


def register(sub) -> None:
    p = sub.add_parser("info", help="parameters, MACs and implied settings of a checkpoint")
    p.add_argument("--checkpoint", help="checkpoint file (default: the shipped weights)")
    p.add_argument("--height", type=int, default=864, help="image height for the MAC count (default 864)")
    p.add_argument("--width", type=int, default=1152, help="image width for the MAC count (default 1152)")
    p.add_argument("--views", type=int, default=5, help="views for the MAC count (default 5)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path = checkpoint_or_shipped(args.checkpoint)
    ckpt = read_checkpoint(path)
    sd = extract_state_dict(ckpt, path)
    params, implied = describe_state_dict(sd)
    model, _ = load_network(path, ckpt=ckpt)  # strict: a foreign checkpoint gets the keys that differ
    opts = model.options
    macs = count_macs(model.eval(), args.height, args.width, args.views)
    macs_thop = count_macs(model, args.height, args.width, args.views, convention="thop")
    info = {"checkpoint": str(path), "epoch": ckpt.get("epoch"), "parameters": params,
            "macs_G": round(macs / 1e9, 1), "macs_thop_G": round(macs_thop / 1e9, 1),
            "mac_size": f"{args.width}x{args.height}x{args.views}",
            "variant": opts.variant, "ndepths": list(opts.ndepths),
            "interval_ratios": list(opts.interval_ratios),
            "num_depth": opts.num_depth, "inverse_depth": opts.inverse_depth, "implied": implied,
            "dtypes": sorted({str(v.dtype).replace("torch.", "") for v in sd.values()}),
            "extra": {k: v for k, v in ckpt.items()
                      if k not in ("model", "optimizer", "lr_scheduler", "state_dict")
                      and isinstance(v, (int, float, str, list, dict))}}
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    else:
        rows = [("checkpoint", f"{info['checkpoint']} (epoch {info['epoch']})"),
                ("parameters", f"{params:,} ({params / 1e6:.2f} M)"),
                ("MACs", f"{info['macs_G']} G at {info['mac_size']} (width x height x views); "
                         f"{info['macs_thop_G']} G as thop counts them (the paper's Table 8 convention)"),
                ("variant", f"{opts.variant}; hypotheses {list(opts.ndepths)}, ratios "
                            f"{list(opts.interval_ratios)}, {opts.num_depth} planes, inverse depth "
                            f"{opts.inverse_depth}")]
        rows += [(k, v) for k, v in implied.items() if k != "variant"]  # variant: the row above
        sections = []
        for k, v in info["extra"].items():
            if k in ("epoch", "variant", "options"):
                continue
            if isinstance(v, dict):
                sections.append((k, v))
            else:
                rows.append((k, v))
        width = max(len(k) for k, _ in rows) + 2
        for k, v in rows:
            print(f"{k:<{width}}{v}")
        for title, entries in sections:
            print(title)
            inner = max((len(str(sub)) for sub in entries), default=0) + 2
            for sub, value in entries.items():
                print(f"  {str(sub):<{inner}}{value}")
    return 0
