"""``dmvsnet predict`` split over ranks by ``torchrun`` against one process, same machine, same run.

    python benchmarks/bench_predict_ranks.py [--views 16] [--size 256 320] [--ranks 2] [--repeats 1]

Renders a synthetic DTU-like scan (``dmvsnet synth``, seed 7: the demo's kind), then predicts it with
one process of one thread and with ``torchrun --nproc_per_node RANKS`` of one thread each (Gloo), each
in a fresh output folder, and prints the wall time of each (process start-up included, as a user
waits for it), their ratio, and whether every depth and confidence file is byte-identical. Run it on
an otherwise idle machine with at least RANKS cores: ranks that share a busy core are no faster.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(cmd, env) -> float:
    start = time.perf_counter()
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"{' '.join(cmd[:6])} ... failed:\n{r.stderr[-3000:]}")
    return time.perf_counter() - start


def outputs(folder: Path):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*.pfm"))}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--views", type=int, default=16)
    p.add_argument("--size", type=int, nargs=2, default=(256, 320), metavar=("H", "W"))
    p.add_argument("--ranks", type=int, default=2)
    p.add_argument("--repeats", type=int, default=1, help="runs of each, the best kept")
    args = p.parse_args()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
           "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    dmvsnet = [sys.executable, "-m", "dmvsnet"]
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        h, w = (str(x) for x in args.size)
        run(dmvsnet + ["synth", "--out", str(data), "--scenes", "1", "--views", str(args.views),
                       "--height", h, "--width", w, "--seed", "7", "--no-eval-assets"], env)
        predict = ["predict", "--data", str(data), "--threads", "1"]
        one, split = [], []
        for k in range(args.repeats):
            one.append(run(dmvsnet + predict + ["--out", str(Path(tmp) / f"one{k}")], env))
            torchrun = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node",
                        str(args.ranks), "-m", "dmvsnet"]
            split.append(run(torchrun + predict + ["--out", str(Path(tmp) / f"split{k}")], env))
        same = outputs(Path(tmp) / "one0") == outputs(Path(tmp) / "split0")
        files = len(outputs(Path(tmp) / "one0"))
    print(f"{args.views} views of {args.size[1]}x{args.size[0]}, 1 thread per process, os.cpu_count() "
          f"{os.cpu_count()}, load average before {os.getloadavg()[0]:.1f}")
    def runs(times):
        return f"{min(times):7.1f} s  (runs: {', '.join(f'{t:.1f}' for t in times)})"

    print(f"one process:          {runs(one)}")
    print(f"torchrun, {args.ranks} ranks:    {runs(split)}")
    print(f"ratio {min(split) / min(one):.2f}; {files} depth and confidence files, byte-identical: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
