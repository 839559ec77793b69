"""`einet preprocess`: the per-frame cache that training and evaluation read."""

from __future__ import annotations

from ..spec import PAPER_IMAGE_SIZE, ImageSize
from .common import add_dataroot_args, add_workers_arg


def register(sub) -> None:
    p = sub.add_parser("preprocess", help="cache range images, appearance rendering and depth targets per frame",
                       description="For every frame a NUSC-PR split uses, compute the LiDAR range image with "
                                   "rendered RGB and visibility (5 x 32 x 1056), the sparse LiDAR depth targets "
                                   "of the six cameras at the working resolution, and the calibration. "
                                   "Parallel, resumable (finished frames are skipped), written atomically.")
    add_dataroot_args(p)
    p.add_argument("--split", required=True, help="NUSC-PR split folder (einet benchmark build)")
    p.add_argument("--out", required=True, help="cache folder")
    p.add_argument("--image-size", default=str(PAPER_IMAGE_SIZE), metavar="WxH",
                   help=f"working resolution of the camera branch (default: {PAPER_IMAGE_SIZE}, the paper's)")
    add_workers_arg(p, pool=True)
    p.add_argument("--no-images", action="store_true",
                   help="do not cache the six views at the working resolution (JPEG, ~120 KiB a frame at 640x352); "
                        "training then decodes the original JPEGs, about 8x the time (benchmarks/loader.py)")
    p.add_argument("--skip-bad", action="store_true",
                   help="skip frames whose files are missing or corrupt and list them in report.json "
                        "(default: stop at the first)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..preprocess.cache import CacheConfig
    from ..preprocess.run import preprocess

    cfg = CacheConfig(ImageSize.parse(args.image_size), images=not args.no_images)
    result = preprocess(args.dataroot, args.version, args.split, args.out, cfg,
                        workers=args.workers, skip_bad=args.skip_bad, progress=not args.quiet)
    print(f"cached {result['frames']} frames in {args.out} ({result['processed']} new, "
          f"{result['seconds']:.1f} s, {result['bad_frames']} bad; see report.json)")
    return 0 if not result["bad_frames"] else 1
