"""One measurement process of bench_fuse.py (see there)."""
from __future__ import annotations

import json
import sys
import time
import types


def main() -> None:
    cfg = json.loads(sys.argv[1])
    import torch
    torch.set_num_threads(cfg["threads"])
    if cfg["impl"] == "reference":
        sys.path.insert(0, cfg["reference"])
        # the reference fusion moves tensors with .cuda(); run it on the CPU as the parity fixture was made
        torch.Tensor.cuda = lambda self, *a, **k: self
        sys.modules.setdefault("tomlkit", types.SimpleNamespace(value=None))
        yacs = types.ModuleType("yacs")
        cfgmod = types.ModuleType("yacs.config")

        class CN(dict):
            def __getattr__(self, k):
                return self[k]

            def __setattr__(self, k, v):
                self[k] = v
        cfgmod.CfgNode = CN
        sys.modules["yacs"], sys.modules["yacs.config"] = yacs, cfgmod
        pkg = types.ModuleType("datasets")
        pkg.__path__ = [cfg["reference"] + "/datasets"]
        sys.modules["datasets"] = pkg
        import numpy as np
        np.bool = bool  # removed alias the reference still uses
        import builtins
        import glob
        import importlib
        import os
        import shutil
        module = importlib.import_module("filter.dypcd_tanks" if cfg["method"] == "dynamic" else "filter.pcd")
        builtins.print = lambda *a, **k: None
        args = types.SimpleNamespace(ndepths=[48, 32, 8], conf=[0.0, 0.0, 0.3], thres_view=cfg["min_views"],
                                     display=False, dist_base=0.25, rel_diff_base=1 / 1300)
        # dypcd reuses masks and averaged depths a previous run left in the scene: remove them first
        shutil.rmtree(os.path.join(cfg["scene"], "mask"), ignore_errors=True)
        for f in glob.glob(os.path.join(cfg["scene"], "depth_est", "*_averaged.pfm")):
            os.remove(f)
        t0 = time.perf_counter()
        module.filter_depth(args, cfg["pair_dir"], cfg["scene"], cfg["scene"], cfg["out"])
        dt = time.perf_counter() - t0
    else:
        sys.path.insert(0, cfg["src"])
        from dmvsnet.fusion import FusionOptions, fuse_scene
        t0 = time.perf_counter()
        fuse_scene(cfg["pair_dir"] + "/pair.txt", cfg["scene"], cfg["out"],
                   FusionOptions(method=cfg["method"], conf=(0.0, 0.0, 0.3), min_views=cfg["min_views"]),
                   progress=False)
        dt = time.perf_counter() - t0
    sys.stdout.write(json.dumps({"impl": cfg["impl"], "seconds": dt}) + "\n")


if __name__ == "__main__":
    main()
