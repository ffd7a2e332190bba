"""The shared flags of the commands (cli/common.py)."""
import argparse

import pytest

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.cli.common import adapt_from_args, add_adapt_args


def _parse(argv, default_steps=0):
    p = argparse.ArgumentParser()
    add_adapt_args(p, default_steps=default_steps)
    p.add_argument("--data")
    return adapt_from_args(p.parse_args(argv))


def test_adapt_alone_is_what_reconstruct_does_by_default():
    from dmvsnet.pipeline.reconstruct import ReconstructOptions

    assert _parse(["--adapt", "--data", "x"]) == AdaptOptions.photos() == ReconstructOptions().predict.adapt
    assert _parse(["--adapt", "--adapt-lr", "1e-4"]) == AdaptOptions.photos(lr=1e-4)


@pytest.mark.parametrize("argv, steps", [([], 0), (["--adapt", "0"], 0), (["--adapt", "12"], 12)])
def test_adapt_with_a_number_or_none(argv, steps):
    assert _parse(argv).steps == steps
    assert _parse(argv, default_steps=30).steps == (30 if not argv else steps)


def test_a_number_of_steps_keeps_the_setting_and_zero_is_off():
    assert _parse(["--adapt", "12"]) == AdaptOptions.photos(steps=12)
    assert _parse(["--adapt", "12", "--adapt-lr", "2e-4"]) == AdaptOptions.photos(steps=12, lr=2e-4)
    assert _parse(["--adapt", "0", "--adapt-lr", "2e-4"]) == AdaptOptions.off()
