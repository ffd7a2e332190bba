"""Argument helpers shared by subcommands."""
from __future__ import annotations

import argparse
import logging

import torch

from dmvsnet.cli.argtypes import non_negative_int
from dmvsnet.device import DEVICE_CHOICES, torch_device

logger = logging.getLogger(__name__)


def add_device_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", default="cpu", help=f"{DEVICE_CHOICES} (default: cpu)")
    parser.add_argument("--threads", type=non_negative_int, default=0,
                        help="CPU threads for torch (default 0: all cores)")


def resolve_device(args) -> torch.device:
    if getattr(args, "threads", 0):
        torch.set_num_threads(args.threads)
    return torch_device(args.device, "--device")


def add_adapt_args(parser: argparse.ArgumentParser, default_steps: int = 0) -> None:
    """``--adapt [STEPS]`` (default ``default_steps``; 0: off; with no number: what ``reconstruct``
    does by default, :meth:`AdaptOptions.photos`) and ``--adapt-lr``."""
    from dmvsnet.adaptation import AdaptOptions

    default = "0: off" if default_steps == 0 else f"{default_steps}; 0 turns it off"
    parser.add_argument("--adapt", type=non_negative_int, nargs="?", const=None, default=default_steps,
                        metavar="STEPS",
                        help="first fine-tune a copy of the network on each scene's own views for this many "
                             "steps, without ground truth (photometric consistency between the views; "
                             f"default {default}; --adapt alone: reconstruct's setting, "
                             f"{AdaptOptions.photos().steps} steps, docs/adaptation.md)")
    parser.add_argument("--adapt-lr", type=float, default=None,
                        help=f"Adam learning rate of --adapt (default {AdaptOptions.photos().lr:g})")


def adapt_from_args(args):
    """The :class:`~dmvsnet.adaptation.AdaptOptions` of ``--adapt`` / ``--adapt-lr``, checked:
    :meth:`AdaptOptions.photos` (what ``reconstruct`` does) with ``--adapt``'s steps where it has a
    number (0: off) and ``--adapt-lr``'s learning rate where given."""
    from dmvsnet.adaptation import AdaptOptions

    lr = {} if args.adapt_lr is None else {"lr": args.adapt_lr}
    if args.adapt == 0:
        return AdaptOptions.off()
    if args.adapt is None:
        return AdaptOptions.photos(**lr)
    return AdaptOptions.photos(steps=args.adapt, **lr)
