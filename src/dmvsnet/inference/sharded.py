"""``dmvsnet predict`` under ``torchrun``: the views of every scene split over the ranks of one job.

Rank 0 alone takes each output scene's lock, checks what is there, removes an interrupted run's
temporary files and writes the manifest (:func:`~dmvsnet.inference.runner.plan_scene`), all before any
rank writes a view; the plan then goes to every rank. The views still to do, over all scenes in order,
are dealt out as cards: the i-th goes to rank ``i % world_size``. Each rank writes its own views with
the atomic writes of the one-process path, so a killed job leaves whole views or none, and the same
command run again (or ``torchrun --max-restarts``) plans again from what is on disk: finished views
are skipped, the rest dealt out anew. Rank 0 releases the locks once every rank has finished.

With adaptation, rank 0 adapts each scene's copy of the network and broadcasts its weights: every
rank then predicts the scene with the one network, which per-rank adaptation would guarantee only
where every rank's arithmetic is bitwise the same (not on GPUs, whose kernels need not be
deterministic), and adapting once on every rank would take the same wall time anyway.
"""
from __future__ import annotations

import contextlib
import copy
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Sequence, Tuple, TypeVar

import torch
import torch.distributed as dist

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.inference.adapted import adapted_copy
from dmvsnet.inference.manifest import scene_lock
from dmvsnet.inference.model import prepared_for
from dmvsnet.inference.options import PredictOptions
from dmvsnet.inference.estimator import DepthEstimator, NetworkEstimator, check_adaptable
from dmvsnet.inference.runner import SceneResult, open_scene, plan_scene, predict_views
from dmvsnet.training.distributed import DistEnv, all_gather_objects, init_distributed

logger = logging.getLogger(__name__)

T = TypeVar("T")


def under_torchrun() -> bool:
    """Whether this process is one of several that ``torchrun`` started (WORLD_SIZE > 1)."""
    value = os.environ.get("WORLD_SIZE", "1")
    try:
        return int(value) > 1
    except ValueError:
        raise DMVSNetError(f"environment variable WORLD_SIZE={value!r} is not an integer") from None


def join_job(device: str) -> DistEnv:
    """Join the ``torchrun`` job (Gloo on CPU, NCCL with one GPU per rank by LOCAL_RANK); ranks other
    than 0 log warnings and errors only, so progress and the summary are read once, from rank 0."""
    env = init_distributed(device)
    if not env.is_main:
        logging.getLogger("dmvsnet").setLevel(logging.WARNING)
    return env


def rank_share(items: Sequence[T], rank: int, world_size: int) -> List[T]:
    """The items of ``rank``: ``items[i]`` for every ``i`` with ``i % world_size == rank``."""
    return list(items[rank::world_size])


@dataclass
class ShardedResult:
    """Per scene, the views predicted by all ranks together (``seconds``: the ranks' time on them,
    summed); ``per_rank``: how many views each rank predicted; ``seconds``: the job's wall time."""

    scenes: List[SceneResult]
    per_rank: List[int]
    seconds: float


def broadcast_from_main(obj: Any, env: DistEnv) -> Any:
    """Rank 0's ``obj`` (picklable) on every rank."""
    if not env.distributed:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def _plans_on_main(scenes, options: Sequence[PredictOptions], out_root: Path,
                   locks: contextlib.ExitStack) -> List[Tuple[List[int], int]]:
    """Rank 0: each scene's lock (held in ``locks``) and plan: ``(refs to predict, views kept)``."""
    plans = []
    for scene, opts in zip(scenes, options):
        out_scene = out_root / scene.name
        locks.enter_context(scene_lock(out_scene))
        todo, skipped = plan_scene(scene, out_scene, opts)
        plans.append(([p.ref for p in todo], skipped))
    return plans


def shared_plans(scenes, options: Sequence[PredictOptions], out_root: Path, env: DistEnv,
                 locks: contextlib.ExitStack) -> List[Tuple[List[int], int]]:
    """Every rank gets rank 0's plans; where rank 0 refuses (another job holds a lock, other settings)
    or cannot write the folder, every rank raises, so the whole job stops with the one message rather
    than leaving the others waiting for a plan."""
    plans, failure = None, None
    if env.is_main:
        try:
            plans = _plans_on_main(scenes, options, out_root, locks)
        except (DMVSNetError, OSError) as e:
            failure = e
    plans, message = broadcast_from_main((plans, None if failure is None else str(failure)), env)
    if failure is not None:
        raise failure
    if message is not None:
        raise DMVSNetError(message)
    return plans


def shared_adapted_model(model: torch.nn.Module, scene, options: PredictOptions, env: DistEnv,
                         progress: bool) -> torch.nn.Module:
    """The scene's adapted network on every rank: rank 0 adapts a copy, the others receive its weights
    (parameters and BatchNorm statistics) into a copy of their own; each prepares it for prediction."""
    if env.is_main:
        own = adapted_copy(model, scene, options, env.device, progress)
    else:
        own = copy.deepcopy(model).to(env.device).eval()
    for tensor in own.state_dict().values() if env.distributed else ():
        dist.broadcast(tensor, src=0)  # (a view of the module's own storage: filled in place)
    return prepared_for(own, options, env.device)


def predict_sharded(estimator: DepthEstimator, scene_dirs: Sequence[PathLike], out_root: PathLike,
                    options: PredictOptions, env: DistEnv, progress: bool = True) -> ShardedResult:
    """Predict every reference view of ``scene_dirs`` with this rank's share of the views; call it on
    every rank of the job with the same arguments. Returns the whole job's counts on every rank.

    Raises:
        DMVSNetError: as :func:`~dmvsnet.inference.runner.predict_scene`, on every rank where rank 0
            refuses an output folder; on the rank where a view fails.
    """
    out_root = Path(out_root)
    scenes = [open_scene(d, options) for d in scene_dirs]
    per_scene = [options.for_scene(s.name) for s in scenes]
    start = time.perf_counter()
    with contextlib.ExitStack() as locks:
        plans = shared_plans(scenes, per_scene, out_root, env, locks)
        cards = [(k, ref) for k, (todo, _) in enumerate(plans) for ref in todo]
        mine = rank_share(cards, env.rank, env.world_size)
        logger.info("%d views to predict over %d ranks; rank %d predicts %d", len(cards), env.world_size,
                    env.rank, len(mine))
        counts, seconds = [0] * len(scenes), [0.0] * len(scenes)
        for k, (scene, opts) in enumerate(zip(scenes, per_scene)):
            if not plans[k][0]:
                continue
            own = estimator
            if opts.adapt.enabled:  # (every rank joins the broadcast, with views of this scene or not)
                check_adaptable(estimator)
                own = NetworkEstimator(shared_adapted_model(estimator.network, scene, opts, env,
                                                            progress and env.is_main),
                                       env.device, estimator.precision)
            pairs = {p.ref: p for p in scene.pairs}
            todo = [pairs[ref] for j, ref in mine if j == k]
            began = time.perf_counter()
            predict_views(own, scene, todo, out_root / scene.name, progress and env.is_main)
            counts[k], seconds[k] = len(todo), time.perf_counter() - began
        # (the gather returns once every rank has written its views: only then are the locks released)
        gathered = all_gather_objects((counts, seconds), env)
    results = [SceneResult(s.name, sum(g[0][k] for g in gathered), plans[k][1],
                           sum(g[1][k] for g in gathered), s.size) for k, s in enumerate(scenes)]
    return ShardedResult(results, [sum(g[0]) for g in gathered], time.perf_counter() - start)


__all__ = ["under_torchrun", "join_job", "rank_share", "ShardedResult", "broadcast_from_main",
           "shared_plans", "shared_adapted_model", "predict_sharded"]
