"""`einet show`: a picture of one frame (the paper's Fig. 4)."""

from __future__ import annotations

from .common import add_dataroot_args, output_in


def register(sub) -> None:
    p = sub.add_parser("show", help="draw one frame: images with depth targets, raw and rendered range images",
                       description="Write a PNG of one keyframe (the paper's Fig. 4): the six camera images in "
                                   "the clockwise order used everywhere with their sparse LiDAR depth targets, "
                                   "the 32 x 1056 LiDAR range image and the appearance-rendered range image.")
    add_dataroot_args(p)
    p.add_argument("--token", help="sample token (default: the first keyframe); an index like '#120' also works")
    p.add_argument("--out", required=True, help="folder to write the PNG into (OUT/<sample token>.png)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import DatasetError
    from ..nuscenes import NuScenesReader
    from ..report.frame_figure import frame_figure

    output_in(args.out, "<sample token>.png")  # refused before the tables are read
    reader = NuScenesReader(args.dataroot, args.version)
    frames = reader.frames()
    if args.token is None:
        frame = frames[0]
    elif args.token.startswith("#"):
        index = args.token[1:]
        if not index.isdigit() or int(index) >= len(frames):
            raise DatasetError(f"--token {args.token!r}: '#N' takes a keyframe number from 0 to {len(frames) - 1} "
                               f"({reader.dataroot}/{args.version} has {len(frames)} keyframes)")
        frame = frames[int(index)]
    else:
        match = [f for f in frames if f.sample_token == args.token]
        if not match:
            raise DatasetError(f"sample token {args.token!r} is not a keyframe of {reader.dataroot}/{args.version}")
        frame = match[0]
    print(f"written {frame_figure(reader, frame, output_in(args.out, frame.sample_token + '.png'))}")
    return 0
