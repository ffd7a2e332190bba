"""``dmvsnet`` entry point: dispatches to the subcommand modules listed in :data:`COMMANDS`."""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import List, Optional

from dmvsnet import __version__
from dmvsnet.errors import DMVSNetError

log = logging.getLogger("dmvsnet")

# Module names under dmvsnet.cli; each defines register(subparsers) which adds one or more subcommands
# and sets ``func(args) -> int`` on its parser.
COMMANDS = [
    "demo", "predict", "fuse", "info", "synth", "evaluate", "experiment", "train",
    "import_colmap", "sfm", "reconstruct",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dmvsnet",
        description="DMVSNet multi-view stereo: predict dual-depth maps with saddle-shaped cells, "
                    "fuse them into point clouds, evaluate, train.")
    parser.add_argument("--version", action="version", version=f"dmvsnet {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"dmvsnet.cli.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"dmvsnet.cli.{name}":
                continue  # subcommand not part of this build
            raise
        module.register(sub)
    return parser


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if not verbose:
        for noisy in ("matplotlib", "PIL", "trimesh"):
            logging.getLogger(noisy).setLevel(logging.WARNING)


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.verbose, args.quiet)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except DMVSNetError as e:
        log.error("%s", e)
        return 2
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
