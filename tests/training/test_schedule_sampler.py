"""LR schedule of the release and the resumable, sharded sample order."""
import pytest
import torch

from dmvsnet.training.sampler import ShardedSampler
from dmvsnet.training.schedule import WarmupMultiStep, make_scheduler


def test_schedule_factor_at_fractional_epochs():
    f = WarmupMultiStep(steps_per_epoch=10, warmup=0.2, milestones=(10, 12, 14), decay=0.5)
    assert f.factor_at(0.0) == pytest.approx(1 / 3)
    assert f.factor_at(0.1) == pytest.approx(1 / 3 * 0.5 + 0.5)
    assert f.factor_at(0.2) == 1.0 and f.factor_at(9.99) == 1.0
    assert f.factor_at(10.0) == 0.5 and f.factor_at(12.5) == 0.25 and f.factor_at(15.0) == 0.125


def test_scheduler_steps_like_the_release():
    """The release steps with the position of the batch just done, so batch g >= 1 uses t = (g-1)/L."""
    param = torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.Adam([param], lr=1e-3)
    steps = 5
    sched = make_scheduler(opt, steps, warmup=1.0, milestones=(2,), decay=0.1)
    f = WarmupMultiStep(steps, 1.0, (2,), 0.1)
    used = []
    for g in range(3 * steps):
        used.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    expected = [1e-3 * f.factor_at(max(g - 1, 0) / steps) for g in range(3 * steps)]
    assert used == pytest.approx(expected)
    assert used[0] == used[1] == pytest.approx(1e-3 / 3) and used[-1] == pytest.approx(1e-4)


def test_sampler_is_deterministic_per_epoch_and_resumable():
    s = ShardedSampler(23, samples_per_step=2, seed=7)
    assert s.steps_per_epoch == 11
    first = list(s)
    assert len(first) == 22 and len(set(first)) == 22 and first == list(s)
    s.set_epoch(1)
    second = list(s)
    assert second != first
    s.set_start(4)
    assert list(s) == second[8:]


def test_shards_interleave_like_accumulation():
    """Step k of N processes with batch 1 sees the samples one process accumulating N sees."""
    single = list(ShardedSampler(10, samples_per_step=2, world_size=1, seed=1))
    ranks = [list(ShardedSampler(10, samples_per_step=1, rank=r, world_size=2, seed=1)) for r in range(2)]
    assert [[single[2 * k], single[2 * k + 1]] for k in range(5)] == [list(p) for p in zip(*ranks)]
    val = [list(ShardedSampler(5, rank=r, world_size=2, shuffle=False)) for r in range(2)]
    assert sorted(val[0] + val[1]) == list(range(5))
