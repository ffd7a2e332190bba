import numba
import torch

from dmvsnet.compiled_threads import compiled_threads


def test_compiled_threads_follow_torch_and_are_restored():
    before = numba.get_num_threads()
    torch.set_num_threads(1)
    with compiled_threads() as n:
        assert n == 1 and numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    with compiled_threads(10_000) as n:  # capped at the threads numba started with
        assert n == numba.config.NUMBA_NUM_THREADS == numba.get_num_threads()
    assert numba.get_num_threads() == before
