"""The learned stages on the command line: `descriptors` (trained Siamese nets) and `relocalise` (a trained PoseNet)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..utils import SynthlocError
from .options import add_block, add_common, read_block

DESCRIPTORS_HELP = """\
Per-frame place descriptors of a TUM folder from trained Siamese nets, as the extract_descriptors rule writes them
(Sizikova et al. 2016, sec. 3.2-3.3): Depth (the depth net's layer on HHA frames), Intensity (the RGB Siamese
net, or Places AlexNet weights), the grey Thumbnail and HHA-thumbnail baselines, and with their models the
Depth-untrained (init.pt) and ORB-BoW (a vocabulary .npz) baselines.

input:  SEQ, a TUM folder; --depth-model, a depth Siamese model.pt (results/models/siamese/depth/); and
        --rgb-model (results/models/siamese/rgb/model.pt) or --intensity-weights (Places AlexNet).
        The HHA / RGB frames at the nets' input size are encoded into OUT/frames/ as the encode_frames rule
        does, unless --hha-frames / --rgb-frames give those files (each with its .json beside it, which
        says its modality: a swapped pair is refused). Models are read without running code from them.
output: OUT/<method>.npy (float32 N x F, one row per frame in depth.txt order) for depth, intensity, thumbnail,
        hha_thumbnail [, depth_untrained, orb_bow]; OUT/frames.csv (index, timestamp, rgb, depth);
        OUT/meta.yaml (networks, layer, normalisation, SHA-256 of the models).
"""

RELOCALISE_HELP = """\
Relocalise the frames of one or more TUM folders with a trained PoseNet (Li et al. 2016), as the encode_posenet
and evaluate_posenet rules do for a test set (posenet.test_sets).

input:  SEQ ..., TUM folders (frames and their ground-truth poses); --model, a PoseNet model.pt
        (results/posenet/<room>/<input>/model.pt: it records its input encoding and frame size).
output: OUT/<input>/predictions.txt (TUM trajectory, camera-to-world: `timestamp tx ty tz qx qy qz qw`, what
        `evo_ape tum OUT/groundtruth_test.txt OUT/<input>/predictions.txt` reads), OUT/groundtruth_test.txt,
        OUT/<input>/metrics.json (median / mean position and rotation errors), OUT/<input>/timing.json, and the
        encoded frames OUT/frames/test_<input>.npy + .tsv.
"""


def register(sub) -> None:
    """Add the descriptors and relocalise subcommands."""
    p = sub.add_parser(
        "descriptors",
        help="a TUM folder + trained Siamese nets -> descriptors",
        description=DESCRIPTORS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("seq", metavar="SEQ", help="a TUM folder")
    p.add_argument("out", metavar="OUT", help="the folder to write the descriptors to")
    g = p.add_argument_group("models and frames")
    g.add_argument("--depth-model", required=True, help="the depth Siamese net's model.pt")
    g.add_argument(
        "--rgb-model", help="the RGB Siamese net's model.pt (the intensity descriptor without Places weights)"
    )
    g.add_argument("--untrained-model", help="the depth net's init.pt: also write the Depth-untrained baseline")
    g.add_argument("--bow-vocabulary", help="an ORB-BoW vocabulary.npz (train_bow rule): also write ORB-BoW")
    g.add_argument(
        "--hha-frames",
        help="the sequence's HHA frames file (encode_frames' hha.npy, its hha.json beside it recording the "
        "modality) instead of encoding them",
    )
    g.add_argument(
        "--rgb-frames",
        help="the sequence's RGB frames file (encode_frames' rgb.npy, its rgb.json beside it) instead of encoding them",
    )
    g.add_argument("--key", help="the sequence's name in meta.yaml (default: the folder's last two path parts)")
    add_block(p, "descriptors")
    add_block(p, "intensity", prefix="intensity-")
    add_block(p, "baselines", keys=["hha_thumbnail_size"])
    add_common(p, device=True)
    p.set_defaults(run=run_descriptors)

    p = sub.add_parser(
        "relocalise",
        help="TUM folder(s) + a trained PoseNet -> TUM pose predictions",
        description=RELOCALISE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("seqs", metavar="SEQ", nargs="+", help="TUM folders")
    p.add_argument("out", metavar="OUT", help="the folder to write predictions to")
    p.add_argument("--model", required=True, help="a PoseNet model.pt")
    add_block(p, "posenet", keys=["max_test_frames"])
    add_common(p, device=True)
    p.set_defaults(run=run_relocalise)


def _key(seq: Path) -> str:
    """The default sequence name: the folder's last two path parts, as the workflow's <dataset>/<sequence>."""
    r = seq.resolve()
    return f"{r.parent.name}/{r.name}"


def _check_inputs(args, inten: dict) -> dict:
    """Read every model, weights and frames file given before any work, so a bad one (a planted payload, a
    garbage file, a swapped frames file) stops the command in one line naming it and nothing is written.
    Returns {flag: the Siamese model's meta} for the Siamese models given. No file runs code when read:
    Siamese models by `siamese.load_model`, Places weights by `places.check_file` (`weights_io`)."""
    from ..bow import Vocabulary
    from ..contracts.frames import check_frames_modality
    from ..nets import places
    from ..siamese import load_model

    metas = {}
    for flag in ("depth_model", "rgb_model", "untrained_model"):
        path = getattr(args, flag)
        if path:
            metas[flag] = load_model(path)[1]
    if args.bow_vocabulary:
        Vocabulary.load(args.bow_vocabulary)
    if inten["mean"]:
        places.load_mean(inten["mean"])
    if inten["weights"]:
        places.check_file(inten["weights"], inten["layout"], bool(inten["allow_pickle"]))
    for flag, modality in (("hha_frames", "hha"), ("rgb_frames", "rgb")):
        if getattr(args, flag):
            check_frames_modality(getattr(args, flag), modality)
    return metas


def _frames(seq: str, meta: dict, modality: str, given: str | None, out: Path, threads: int) -> str:
    """The sequence's frames file for a Siamese model (`meta`): `given`, or encoded into out/frames/ at its
    input size."""
    from ..encode_frames import encode_frames

    if given:
        return given
    size = int(meta["input_size"])
    path = out / "frames" / f"{modality}.npy"
    encode_frames(seq, path, modality, size, threads=threads, info_path=path.with_suffix(".json"))
    return str(path)


def run_descriptors(args) -> None:
    """`synthloc descriptors`: encode the frames the models need (unless given) and call `descriptors.extract`."""
    from ..contracts import descriptors as descriptor_files
    from ..descriptors import extract

    d = read_block(args, "descriptors")
    inten = read_block(args, "intensity", prefix="intensity-")
    base = read_block(args, "baselines")
    if not inten["weights"] and not args.rgb_model:
        raise SynthlocError("the intensity descriptor needs --rgb-model or --intensity-weights")
    if inten["weights"] and args.rgb_model:
        raise SynthlocError("give --rgb-model or --intensity-weights, not both")
    for flag in ("depth_model", "rgb_model", "untrained_model", "bow_vocabulary", "hha_frames", "rgb_frames"):
        f = getattr(args, flag)
        if f and not Path(f).is_file():
            raise SynthlocError(f"--{flag.replace('_', '-')} {f}: file not found")
    seq, out = Path(args.seq), Path(args.out)
    if not seq.is_dir():
        raise SynthlocError(f"{seq}: sequence folder not found")
    metas = _check_inputs(args, inten)
    hha = _frames(args.seq, metas["depth_model"], "hha", args.hha_frames, out, args.threads)
    rgb = None if inten["weights"] else _frames(args.seq, metas["rgb_model"], "rgb", args.rgb_frames, out, args.threads)
    methods = ["depth", "intensity", "thumbnail", "hha_thumbnail"]
    methods += ["depth_untrained"] if args.untrained_model else []
    methods += ["orb_bow"] if args.bow_vocabulary else []
    meta = extract(
        args.key or _key(seq),
        seq,
        hha,
        args.depth_model,
        {m: out / f"{m}.npy" for m in methods},
        out / descriptor_files.FRAMES,
        out / descriptor_files.META,
        layer=d["layer"],
        l2=bool(d["l2_normalise"]),
        batch_size=int(d["batch_size"]),
        device=args.device,
        intensity_weights=inten["weights"],
        rgb_frames=rgb,
        rgb_model=args.rgb_model,
        intensity_layout=inten["layout"],
        intensity_mean=inten["mean"],
        intensity_allow_pickle=bool(inten["allow_pickle"]),
        untrained_model=args.untrained_model,
        bow_vocabulary=args.bow_vocabulary,
        hha_thumbnail_size=base["hha_thumbnail_size"],
    )
    dims = ", ".join(f"{m} {v['dim']}-D" for m, v in meta["methods"].items())
    print(f"{out}: {meta['frames']} frames; {dims}")


def run_relocalise(args) -> None:
    """`synthloc relocalise`: encode the folders' frames as the model was trained, write the ground truth, and
    predict with `posenet.evaluate`."""
    import torch

    from .. import posenet
    from ..contracts.posenet import write_poses
    from ..posenet.data import read_table, targets
    from ..posenet.training import load_model

    for s in args.seqs:
        if not Path(s).is_dir():
            raise SynthlocError(f"{s}: sequence folder not found")
    if not Path(args.model).is_file():
        raise SynthlocError(f"--model {args.model}: file not found")
    cap = read_block(args, "posenet")["max_test_frames"]
    meta = load_model(args.model, torch.device("cpu"))[1]  # runs no code from the file (weights_io)
    kind, size = meta["input"], tuple(int(v) for v in meta["frame_size"])
    out = Path(args.out)
    frames, table = out / "frames" / f"test_{kind}.npy", out / "frames" / f"test_{kind}.tsv"
    posenet.encode(list(args.seqs), kind, size, cap, frames, table, threads=args.threads)
    test = read_table(table)
    write_poses(
        out / "groundtruth_test.txt",
        test["stamp"].to_numpy(),
        targets(test).astype("float64"),
        f"ground truth of {', '.join(map(str, args.seqs))}, camera-to-world",
    )
    m = posenet.evaluate(
        kind,
        args.model,
        frames,
        table,
        out / kind / "predictions.txt",
        out / kind / "metrics.json",
        device=args.device,
        threads=args.threads,
    )
    print(
        f"{out / kind / 'predictions.txt'}: {m['n_test']} frames, median {m['median_t_m']:.3f} m / "
        f"{m['median_r_deg']:.2f} deg"
    )
