"""``dmvsnet synth``: render synthetic scenes with exact ground truth in a real dataset's layout."""
from __future__ import annotations

import argparse
import logging
import time

from dmvsnet.cli.argtypes import non_negative_int, output_folder
from dmvsnet.synthetic.photo.options import PHOTO_PRESETS
from dmvsnet.synthetic import LAYOUTS, SynthOptions, write_dataset
from dmvsnet.synthetic.options import SYNTH_PRESETS

log = logging.getLogger(__name__)

# Command-line flag -> SynthOptions field, applied over the preset when given.
_OVERRIDES = {"views": "num_views", "height": "height", "width": "width", "lights": "num_lights",
              "stl_spacing": "stl_spacing"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "synth", help="render synthetic multi-view scenes with exact depth (DTU / BlendedMVS layouts)",
        description="Render photo-consistent synthetic scenes (objects on a ground plane, textured by "
                    "functions of world position, Lambertian light conditions) with exact depth, in the "
                    "layout of a real dataset, plus DTU evaluation assets for the DTU layouts.")
    p.add_argument("--out", type=output_folder, required=True,
                   help="output folder (must be new or empty unless --overwrite)")
    p.add_argument("--layout", choices=LAYOUTS, default="dtu-test",
                   help="the dataset layout to write (default: dtu-test, the MVSNet test layout with DTU "
                        "evaluation files)")
    p.add_argument("--preset", choices=SYNTH_PRESETS + tuple(PHOTO_PRESETS),
                   default=None,
                   help="scene/camera preset (default: blendedmvs for that layout, dtu otherwise); photo, "
                        "photo-large (256x320), photo-tiny: closed rooms textured with real photographs, "
                        "shadows, highlights and camera noise, 2-7 views per scene, in the BlendedMVS "
                        "layout (training data for real photos)")
    p.add_argument("--scenes", type=int, default=1, help="number of scenes (scans)")
    p.add_argument("--views", type=int, default=None, help="views per scene (preset default: 49 for dtu)")
    p.add_argument("--height", type=int, default=None, help="image height, a multiple of 32")
    p.add_argument("--width", type=int, default=None, help="image width, a multiple of 32")
    p.add_argument("--lights", type=int, default=None, help="light conditions (DTU has 7)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="first scene's seed (default 0)")
    p.add_argument("--mesh", nargs="+", action="extend", default=[], metavar="PATH",
                   help="add user meshes (any format trimesh reads) to every scene")
    p.add_argument("--stl-spacing", type=float, default=None, metavar="MM",
                   help="spacing of the STL surface samples (default 0.2 mm)")
    p.add_argument("--no-eval-assets", action="store_true", help="skip Points/ and ObsMask/ (DTU layouts)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a dataset synth wrote (any other folder is refused); photo presets resume")
    p.add_argument("--workers", type=int, default=1, help="processes rendering photo scenes (default 1)")
    p.set_defaults(func=run)


def options_from_args(args: argparse.Namespace) -> SynthOptions:
    preset = args.preset or ("blendedmvs" if args.layout == "blendedmvs" else "dtu")
    changes = {field: getattr(args, flag) for flag, field in _OVERRIDES.items()
               if getattr(args, flag) is not None}
    if args.mesh:
        changes["meshes"] = tuple(args.mesh)
    if args.no_eval_assets:
        changes["eval_assets"] = False
    return SynthOptions.preset(preset, **changes)


def run_photo(args: argparse.Namespace) -> int:
    from dmvsnet.synthetic.photo.dataset import write_photo_dataset

    changes = {k: getattr(args, k) for k in ("height", "width") if getattr(args, k) is not None}
    if args.views is not None:
        changes["views"] = (2, args.views)
    options = PHOTO_PRESETS[args.preset](**changes)
    start = time.perf_counter()
    out = write_photo_dataset(args.out, options, args.scenes, args.seed, progress=True, workers=args.workers)
    print(f"photo: {args.scenes} scene(s) at {options.height}x{options.width} in {out} "
          f"({time.perf_counter() - start:.1f} s)")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.preset in PHOTO_PRESETS:
        return run_photo(args)
    options = options_from_args(args)
    start = time.perf_counter()
    out = write_dataset(args.out, options, args.layout, args.scenes, args.seed, overwrite=args.overwrite,
                        progress=True)
    seconds = time.perf_counter() - start
    print(f"{args.layout}: {args.scenes} scene(s) x {options.num_views} views at "
          f"{options.height}x{options.width} written to {out} in {seconds:.1f} s")
    return 0
