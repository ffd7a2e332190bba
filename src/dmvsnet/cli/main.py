"""``dmvsnet`` entry point: dispatches to the subcommand modules listed in :data:`COMMANDS`."""
from __future__ import annotations

import argparse
import errno
import importlib
import logging
import sys
from typing import Dict, List, Optional, Tuple

from dmvsnet import __version__
from dmvsnet.errors import DMVSNetError

log = logging.getLogger("dmvsnet")

# Subcommand -> (module under dmvsnet.cli defining register(subparsers), one-line help), in the order
# `dmvsnet --help` lists them. Only the module of the command being run is imported, so `--help` and
# `--version` answer without loading torch, numba, pycolmap or matplotlib.
COMMANDS: Dict[str, Tuple[str, str]] = {
    "demo": ("demo", "render a synthetic scene, reconstruct it, evaluate, write an HTML report"),
    "reconstruct": ("reconstruct", "photos -> SfM -> depth maps -> fused cloud -> HTML report"),
    "predict": ("predict", "predict depth maps (MVSNet test layout in, released layout out)"),
    "fuse": ("fuse", "fuse depth maps into point clouds (PLY_DIR/SCENE.ply)"),
    "mesh": ("mesh", "a fused cloud -> a trimmed, coloured surface mesh (screened Poisson; PLY, glb)"),
    "evaluate": ("evaluate", "evaluate point clouds (DTU, Tanks and Temples) or depth maps"),
    "sfm": ("sfm", "photos -> camera poses (COLMAP, CPU) -> MVSNet scene"),
    "import-colmap": ("import_colmap",
                      "COLMAP sparse model + images -> MVSNet scene (images, cams, pair.txt)"),
    "synth": ("synth", "render synthetic multi-view scenes with exact depth (DTU / BlendedMVS layouts)"),
    "train": ("train", "train the network (DTU, BlendedMVS, synthetic; DDP via torchrun)"),
    "export-weights": ("export_weights", "write a training checkpoint's weights for inference"),
    "export-onnx": ("export_onnx", "write the network as ONNX for COLMAP's learned-MVS estimator"),
    "view": ("view", "a local web viewer of a fused cloud, its cameras and depth maps"),
    "info": ("info", "parameters, MACs and implied settings of a checkpoint"),
    "experiment": ("experiment", "the paper's depth-geometry experiments"),
}
_GLOBAL_FLAGS = {"-v": "verbose", "--verbose": "verbose", "-q": "quiet", "--quiet": "quiet"}


def _split_global_flags(argv: List[str]) -> Tuple[List[str], Dict[str, bool]]:
    """``argv`` without -v/-q (accepted anywhere on the line, before or after the subcommand)."""
    flags = {"verbose": False, "quiet": False}
    rest = []
    for i, arg in enumerate(argv):
        if arg == "--":
            rest += argv[i:]
            break
        if arg in _GLOBAL_FLAGS:
            flags[_GLOBAL_FLAGS[arg]] = True
        else:
            rest.append(arg)
    return rest, flags


def build_parser(command: Optional[str] = None) -> argparse.ArgumentParser:
    """The ``dmvsnet`` parser with the full options of ``command`` (None: every command, for tests and
    documentation; unknown or absent: only the command list)."""
    parser = argparse.ArgumentParser(
        prog="dmvsnet",
        description="DMVSNet multi-view stereo: predict dual-depth maps with saddle-shaped cells, "
                    "fuse them into point clouds, evaluate, train.")
    parser.add_argument("--version", action="version", version=f"dmvsnet {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging (anywhere on the line)")
    parser.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only (anywhere)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = set(COMMANDS) if command is None else {command} & set(COMMANDS)
    modules = list(dict.fromkeys(COMMANDS[c][0] for c in COMMANDS if c in wanted))
    registered = set()
    for module_name in modules:
        module = importlib.import_module(f"dmvsnet.cli.{module_name}")
        before = set(sub.choices)
        module.register(sub)
        registered |= set(sub.choices) - before
    for name, (_, help_text) in COMMANDS.items():  # the others: listed, not loaded
        if name not in registered:
            sub.add_parser(name, help=help_text)
    return parser


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    if not verbose:
        for noisy in ("matplotlib", "PIL", "trimesh"):
            logging.getLogger(noisy).setLevel(logging.WARNING)


def main(argv: Optional[List[str]] = None) -> int:
    argv, flags = _split_global_flags(list(sys.argv[1:] if argv is None else argv))
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else "")
    args = parser.parse_args(argv)
    setup_logging(flags["verbose"] or args.verbose, flags["quiet"] or args.quiet)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except DMVSNetError as e:
        log.error("%s", e)
        return 2
    except OSError as e:  # the environment, not the program: a full disk, a file where a folder goes
        where = e.filename if e.filename is not None else "output"
        what = "disk full" if e.errno == errno.ENOSPC else (e.strerror or str(e))
        log.error("%s: %s", where, what)
        return 2
    except KeyboardInterrupt:
        log.error("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
