"""The geometry stages on the command line: `import`, `overlap`, `hha` (no learning, byte-identical to the rules)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..utils import SynthlocError
from .options import add_block, add_common, read_block

IMPORT_HELP = """\
Import one RGB-D sequence of a supported dataset format as the TUM folder every later stage reads (what the
import_dataset rule does for a config `datasets:` entry).

input:  SOURCE, the dataset's sequence folder (tum: rgb.txt/depth.txt/groundtruth.txt; icl_nuim: depth/, rgb/
        and a pose file; icl_nuim_povray; 7scenes: a seq-XX folder or a scene folder; sun3d).
output: OUT, a TUM RGB-D folder: rgb/ (colour as given, or PNG), depth/ (uint16 PNG, 5000 = 1 m, z-depth),
        rgb.txt, depth.txt, associations.txt, groundtruth.txt (camera-to-world, OpenCV axes), camera.yaml,
        gravity.txt when the dataset knows gravity, and import.yaml (where it came from, frame counts, quirks).
Reader options a format does not take are refused with the list of those it takes. Every frame is kept
(--stride 1) unless --stride says otherwise; a config `datasets:` entry's stride defaults to 10.
"""

OVERLAP_HELP = """\
Ground-truth 3D point overlap of all frame pairs of a TUM folder (Sizikova et al. 2016, sec. 3.2), as the
compute_overlap rule computes it: O(i, j) = min(c_ij, c_ji) / max(|P_i|, |P_j|), symmetric, 1 on the diagonal.

input:  SEQ, a TUM folder (depth/, depth.txt, groundtruth.txt, camera.yaml; e.g. the output of `synthloc import`).
output: OUT/overlap.npy (N x N float32, frames in depth.txt order), OUT/pairs.parquet (i < j, O),
        OUT/overlap.png (the matrix as an image).
"""

HHA_HELP = """\
HHA images (Gupta et al. 2014: horizontal disparity, height above ground, angle with gravity) of every depth
frame, as the depth Siamese net sees them.

input:  DEPTH, a TUM folder (gravity from its poses when it has gravity.txt, else estimated per frame), or a plain
        folder of uint16 depth PNGs (--pattern) with a camera: --camera camera.yaml (width, height, fx, fy, cx,
        cy, depth_scale), or --fx --fy --cx --cy (size from the first image), or a camera.yaml in the folder or its
        parent. Gravity of a plain folder: estimated per frame, or --gravity "gx gy gz" in the camera frame.
output: OUT/<depth file stem>.png, RGB uint8 (R = disparity, G = height, B = angle; 0 where depth is missing),
        at full resolution; with --size S the workflow's Siamese frames instead: OUT/hha.npy (N x S x S x 3 uint8,
        the encode_frames rule's file byte for byte), OUT/hha.json, and S x S PNGs of the same arrays.
A frame without any valid depth pixel would give a black image: more than --max-frames-without-points of them
stop the command before anything is written (fewer are warned about).
"""


def register(sub) -> None:
    """Add the import, overlap and hha subcommands."""
    from ..io.datasets import FORMATS

    p = sub.add_parser(
        "import",
        help="a dataset sequence -> a TUM folder",
        description=IMPORT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SOURCE", help="the dataset's sequence folder")
    p.add_argument("out", metavar="OUT", help="the TUM folder to write (replaced if it exists)")
    p.add_argument("--format", required=True, choices=FORMATS, help="the dataset format")
    p.add_argument(
        "--label",
        help="how import.yaml and the lists record the source (default: SOURCE as given; the "
        "workflow records the entry's path relative to data_root)",
    )
    add_block(
        p,
        "datasets[]",
        keys=[
            "stride",
            "camera",
            "depth_scale",
            "gravity",
            "gravity_frame",
            "sequence",
            "undistort",
            "tolerance",
            "max_dt",
        ],
        title="reader options (a `datasets:` entry)",
        defaults={"stride": 1},  # a folder of the user's own: every frame unless told (the workflow's is 10)
    )
    add_block(p, "checks")
    add_common(p)
    p.set_defaults(run=run_import)

    p = sub.add_parser(
        "overlap",
        help="a TUM folder -> overlap.npy, pairs.parquet, overlap.png",
        description=OVERLAP_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("seq", metavar="SEQ", help="a TUM folder")
    p.add_argument("out", metavar="OUT", help="the folder to write overlap.npy, pairs.parquet and overlap.png to")
    p.add_argument(
        "--title",
        help="the figure's title (default: the folder's last two path parts, as the workflow's "
        "<dataset>/<sequence>, and the method)",
    )
    add_block(p, "overlap")
    add_block(p, "checks", keys=["max_frames_without_points"])
    add_common(p)
    p.set_defaults(run=run_overlap)

    from ..schema import block_schema

    size = block_schema("siamese").get("properties", {}).get("input_size", {}).get("default")
    p = sub.add_parser(
        "hha",
        help="depth PNGs (+ camera) -> HHA PNGs",
        description=HHA_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("depth", metavar="DEPTH", help="a TUM folder or a folder of depth PNGs")
    p.add_argument("out", metavar="OUT", help="the folder to write the HHA images to")
    p.add_argument("--camera", help="a camera.yaml (plain folder; default: one in the folder or its parent)")
    for k in ("fx", "fy", "cx", "cy"):
        p.add_argument(
            f"--{k}", type=float, help=f"camera {k} in pixels (0-based principal point), instead of --camera"
        )
    p.add_argument(
        "--depth-scale", type=float, help="stored depth units per metre (default: the camera.yaml's, else 5000)"
    )
    p.add_argument("--pattern", default="*.png", help="depth files of a plain folder (default: %(default)s)")
    p.add_argument(
        "--gravity",
        type=float,
        nargs=3,
        metavar=("GX", "GY", "GZ"),
        help="a plain folder's gravity (down) in the camera frame (default: estimated per frame)",
    )
    p.add_argument(
        "--size",
        type=int,
        help=f"the workflow's square Siamese frames of S px (config siamese.input_size, "
        f"default {size}) instead of full size",
    )
    add_block(p, "checks", keys=["max_frames_without_points"])
    add_common(p)
    p.set_defaults(run=run_hha)


def _label(path: str) -> str:
    """A config-style name (letters, digits, _) for a folder, for the import's entry."""
    return re.sub(r"[^A-Za-z0-9_]", "_", Path(path).resolve().name) or "sequence"


def run_import(args) -> None:
    """`synthloc import`: the options as a `datasets:` entry, imported by `io.datasets.import_dataset`."""
    from ..io.datasets import import_dataset

    source = Path(args.source)
    if not source.is_dir():
        raise SynthlocError(f"{source}: dataset folder not found" if not source.exists() else f"{source}: not a folder")
    entry = {"dataset": "cli", "name": _label(args.out), "format": args.format, "path": args.label or args.source}
    entry = read_block(args, "datasets[]", base=entry)
    entry.pop("roles", None)
    checks = read_block(args, "checks")
    info = import_dataset(entry, source, args.out, threads=args.threads, checks=checks, where=str(source))
    print(f"{args.out}: {info['frames_written']} frames (every {info['stride']} of {info['frames_read']} read)")


def run_overlap(args) -> None:
    """`synthloc overlap`: `overlap.compute_overlap` with the overlap and checks blocks from the options."""
    from ..contracts import overlap as overlap_file
    from ..overlap import compute_overlap

    o = read_block(args, "overlap")
    checks = read_block(args, "checks")
    seq = Path(args.seq)
    title = args.title or f"{seq.resolve().parent.name}/{seq.resolve().name} ({o['method']})"
    out = Path(args.out)
    O = compute_overlap(
        seq,
        out / overlap_file.NAME,
        out / "pairs.parquet",
        out / "overlap.png",
        stride=int(o["stride"]),
        max_depth=float(o["max_depth"]),
        eps=float(o["eps"]),
        method=o["method"],
        voxel_fraction=float(o["voxel_fraction"]),
        threads=args.threads,
        checks=checks,
        title=title,
    )
    print(f"{out}: overlap of {O.shape[0]} frames ({o['method']})")


def is_tum_folder(path: Path) -> bool:
    """A folder with depth.txt or an associations file (read as a TUM sequence, with poses)."""
    from ..io.tum_folder import ASSOCIATION_FILES

    return any((path / f).is_file() for f in ("depth.txt", *ASSOCIATION_FILES))


def run_hha(args) -> None:
    """`synthloc hha`: read a TUM folder or a plain depth folder (with its camera) and write its HHA images."""
    from ..hha_files import write_hha

    src = Path(args.depth)
    focal = [getattr(args, k) for k in ("fx", "fy", "cx", "cy")]
    if any(v is not None for v in focal) and not all(v is not None for v in focal):
        raise SynthlocError("give all four of --fx --fy --cx --cy, or --camera")
    if all(v is not None for v in focal) and args.camera:
        raise SynthlocError("give either --camera or --fx --fy --cx --cy, not both")
    if args.size is not None and args.size < 1:
        raise SynthlocError(f"--size must be >= 1 px, got {args.size}")
    camera = dict(zip(("fx", "fy", "cx", "cy"), focal)) if focal[0] is not None else args.camera
    if src.is_dir() and is_tum_folder(src):
        from ..io.tum_folder import read_sequence

        if args.gravity is not None:
            raise SynthlocError(f"{src}: a TUM folder takes gravity from its poses and gravity.txt, not --gravity")
        if isinstance(camera, str):
            from ..geometry import read_camera_yaml

            camera, scale = read_camera_yaml(camera)
            args.depth_scale = args.depth_scale if args.depth_scale is not None else scale
        seq = read_sequence(src, camera=camera, depth_scale=args.depth_scale)
    else:
        from ..io.depth_folder import read_depth_folder

        seq = read_depth_folder(src, camera, args.depth_scale, args.pattern, args.gravity)
    checks = read_block(args, "checks")
    info = write_hha(seq, args.out, size=args.size, threads=args.threads, source=str(src), checks=checks)
    print(f"{args.out}: {info['frames']} HHA images (gravity: {info['gravity']})")
