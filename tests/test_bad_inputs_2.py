"""The second round of bad inputs (issue 25): each case plants a known fault and checks the command stops in one
line naming the file or key, runs no code from a file, and leaves no partial output.

Cases: a `__reduce__` payload or a garbage file given as each model or weights option; HHA and RGB frames files
swapped; HHA of depth with no valid pixel; an evaluation without a single revisit pair; an output folder that
cannot be written; `synthloc import` keeping every frame; a duplicate timestamp in depth.txt.
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers.descriptors import SIZE, tiny_model
from helpers.shards import tum_folder

from synthloc import cli, encode_frames, siamese
from synthloc.io.tum_folder import read_sequence
from synthloc.utils import SynthlocError


def exit_of(args) -> tuple[int, str]:
    """(exit status, stderr) of `synthloc ARGS` run in this process."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = cli.main([str(a) for a in args])
        except SystemExit as e:
            rc = e.code
    return rc, err.getvalue().strip()


def one_line_error(args, *words) -> str:
    """Run `synthloc ARGS`: it must fail with exit 1 and one line (no traceback) holding each of `words`."""
    rc, err = exit_of(args)
    assert rc == 1, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert str(w) in err, (w, err)
    return err


class Payload:
    """Unpickling this calls `exec`, which creates the marker file: the proof that a loader ran code."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (exec, (f"open({self.marker!r}, 'w').close()",))


def plant(path: Path, marker: Path, how: str) -> Path:
    """A file at `path` that runs code when unpickled (`torch`: inside a torch zip, as model.pt's meta;
    `pickle`: a bare pickle, what torch reads as a legacy file), or `garbage` bytes."""
    if how == "torch":
        torch.save({"format": siamese.MODEL_FORMAT, "state_dict": {}, "meta": Payload(marker)}, path)
    elif how == "pickle":
        path.write_bytes(pickle.dumps({"format": siamese.MODEL_FORMAT, "meta": Payload(marker)}, protocol=2))
    else:
        path.write_bytes(b"not a model\n" + bytes(range(256)) * 4)
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 5-frame TUM folder, its HHA and RGB frames (with their sidecars) and two small Siamese models."""
    root = tmp_path_factory.mktemp("bad2")
    seq = tum_folder(root / "seq", n=5)
    s = read_sequence(seq)
    for m in ("hha", "rgb"):
        encode_frames.encode_sequence(s, root / f"{m}.npy", m, SIZE, info_path=root / f"{m}.json")
    return {
        "root": root,
        "seq": seq,
        "hha": root / "hha.npy",
        "rgb": root / "rgb.npy",
        "depth": tiny_model(root / "depth.pt", "hha", 1),
        "rgb_model": tiny_model(root / "rgb.pt", "rgb", 2),
    }


def descriptors_args(t: dict, out: Path, **over) -> list:
    """`synthloc descriptors` on the tiny sequence, with options `over` replacing the defaults."""
    opts = {"--depth-model": t["depth"], "--rgb-model": t["rgb_model"], "--hha-frames": t["hha"]}
    opts["--rgb-frames"] = t["rgb"]
    opts.update(over)
    args = ["descriptors", t["seq"], out, "--device", "cpu", "--threads", "1"]
    for k, v in opts.items():
        if v is not None:
            args += [k, v]
    return args


# -- case 1: no code runs from a model file -----------------------------------------------------------------
MODEL_OPTIONS = ["--depth-model", "--rgb-model", "--untrained-model", "--intensity-weights"]


@pytest.mark.parametrize("how", ["torch", "pickle", "garbage"])
@pytest.mark.parametrize("option", MODEL_OPTIONS)
def test_a_planted_model_file_runs_no_code_through_descriptors(tiny, tmp_path, option, how):
    marker = tmp_path / "pwned"
    bad = plant(tmp_path / "evil.pt", marker, how)
    over = {option: bad}
    if option == "--intensity-weights":
        over["--rgb-model"] = over["--rgb-frames"] = None
    out = tmp_path / "out"
    one_line_error(descriptors_args(tiny, out, **over), bad)
    assert not marker.exists(), f"{option}: unpickling ran the payload"
    assert not out.exists() or not any(out.iterdir()), "a partial output"


@pytest.mark.parametrize("how", ["torch", "pickle", "garbage"])
def test_a_planted_bow_vocabulary_or_mean_runs_no_code(tiny, tmp_path, how):
    marker = tmp_path / "pwned"
    weights = plant(tmp_path / "places.pth", marker, "garbage")  # the mean is read first
    for option, name in (("--bow-vocabulary", "vocabulary.npz"), ("--intensity-mean", "mean.npy")):
        bad = plant(tmp_path / name, marker, how)
        over = {option: bad}
        if option == "--intensity-mean":
            over.update({"--intensity-weights": weights, "--rgb-model": None, "--rgb-frames": None})
        one_line_error(descriptors_args(tiny, tmp_path / "out", **over), bad)
        assert not marker.exists(), option
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("how", ["torch", "pickle", "garbage"])
def test_a_planted_posenet_model_runs_no_code_through_relocalise(tiny, tmp_path, how):
    marker = tmp_path / "pwned"
    bad = plant(tmp_path / "model.pt", marker, how)
    one_line_error(["relocalise", tiny["seq"], tmp_path / "out", "--model", bad, "--device", "cpu"], bad)
    assert not marker.exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("how", ["torch", "pickle"])
def test_the_package_loaders_behind_the_workflow_scripts_run_no_code(tmp_path, how):
    """What extract_descriptors, the study's validation and evaluate_posenet read model.pt / init.pt with, and
    the weights of config keys intensity.weights and posenet.init_weights."""
    from synthloc.nets import googlenet, places
    from synthloc.posenet.training import load_model as load_posenet

    marker = tmp_path / "pwned"
    bad = plant(tmp_path / "m.pt", marker, how)
    for load in (
        siamese.load_model,
        lambda p: load_posenet(p, torch.device("cpu")),
        places.check_file,
        lambda p: places.load_places_alexnet(p),
        googlenet.read_weights_file,
    ):
        with pytest.raises(SynthlocError) as e:
            load(bad)
        assert str(bad) in str(e.value) and "\n" not in str(e.value)
        assert not marker.exists()


def test_models_written_by_the_current_code_still_load(tiny):
    branch, meta = siamese.load_model(tiny["depth"])
    assert meta["modality"] == "hha" and meta["input_size"] == SIZE
    assert all(torch.equal(a, b) for a, b in zip(branch.state_dict().values(), _state(tiny["depth"]).values()))


def _state(path):
    return torch.load(path, map_location="cpu", weights_only=True)["state_dict"]


# -- case 4: silent wrong results -----------------------------------------------------------------------------
def test_swapped_hha_and_rgb_frames_are_refused_in_one_line(tiny, tmp_path):
    out = tmp_path / "out"
    one_line_error(
        descriptors_args(tiny, out, **{"--hha-frames": tiny["rgb"], "--rgb-frames": tiny["hha"]}),
        tiny["rgb"],
        "'rgb' frames",
        "expected 'hha'",
    )
    assert not out.exists()
    bare = tmp_path / "bare.npy"  # a frames file without its sidecar says nothing of its modality: refused
    shutil.copy(tiny["hha"], bare)
    one_line_error(descriptors_args(tiny, out, **{"--hha-frames": bare}), bare, "bare.json")
    assert not out.exists()
    # the package function behind the extract_descriptors rule refuses the swap too
    from synthloc import descriptors

    with pytest.raises(SynthlocError, match="expected 'rgb' frames"):
        descriptors.extract(
            "tiny/seq",
            tiny["seq"],
            tiny["hha"],
            tiny["depth"],
            {m: out / f"{m}.npy" for m in ("depth", "intensity", "thumbnail")},
            out / "frames.csv",
            out / "meta.yaml",
            layer="fc6",
            batch_size=2,
            device="cpu",
            rgb_frames=tiny["hha"],
            rgb_model=tiny["rgb_model"],
        )
    assert not out.exists()


def zero_depth(seq: Path, frames) -> None:
    """Overwrite the depth PNGs of `frames` (indices in depth.txt order) with no valid pixel."""
    from synthloc.io.images import write_depth_png

    s = read_sequence(seq)
    for i in frames:
        write_depth_png(s.depth_paths[i], np.zeros((60, 80)))


def test_hha_of_depth_without_valid_pixels_is_an_error_or_a_warning_below_the_limit(tmp_path):
    seq = tum_folder(tmp_path / "seq", n=5)
    zero_depth(seq, range(5))
    out = tmp_path / "hha"
    one_line_error(["hha", seq, out], seq, "5 of 5 frames have no 3D point", "checks.max_frames_without_points")
    assert not out.exists()
    seq2 = tum_folder(tmp_path / "seq2", n=5)
    zero_depth(seq2, [3])  # 1 of 5 = 20 %: past the default 5 %, within a limit of 50 %
    one_line_error(["hha", seq2, out], "1 of 5 frames", "(frames 3)")
    rc, err = exit_of(["hha", seq2, out, "--max-frames-without-points", "0.5", "--threads", "1"])
    assert rc == 0 and len(list(out.glob("*.png"))) == 5
    assert "1 of 5 frames have no 3D point (frames 3): their HHA images are black" in err


# -- case 5: an evaluation without pairs, an output folder that cannot be written -----------------------------
def evaluate_args(tmp_path: Path, n: int, gap: float) -> list:
    import pandas as pd
    from conftest import loop_sequence

    loop = loop_sequence(max(n, 2), seed=3)
    np.save(tmp_path / "overlap.npy", loop["overlap"][:n, :n])
    np.save(tmp_path / "mine.npy", loop["depth"][:n])
    pd.DataFrame({"index": range(n), "timestamp": np.arange(n) * 0.5}).to_csv(tmp_path / "frames.csv", index=False)
    return [
        "evaluate",
        tmp_path / "out",
        "--overlap",
        tmp_path / "overlap.npy",
        "--frames",
        tmp_path / "frames.csv",
        "--key",
        "loop/seq",
        "--revisit-gap-s",
        gap,
        "--n-bootstrap",
        "10",
        "--descriptor",
        f"Mine={tmp_path / 'mine.npy'}",
    ]


@pytest.mark.parametrize("n, gap, protocols", [(12, 100.0, ["revisit"]), (1, 3.0, ["revisit", "all_pairs"])])
def test_an_evaluation_without_revisit_pairs_writes_its_tables_and_says_why(tmp_path, n, gap, protocols):
    import pandas as pd

    rc, err = exit_of(evaluate_args(tmp_path, n, gap))
    assert rc == 0, err
    out = tmp_path / "out"
    fs = pd.read_csv(out / "fscores.csv")
    for protocol in protocols:
        rows = fs[fs["protocol"] == protocol]
        assert (rows["n_pairs"] == 0).all() and rows["best_f1"].isna().all()
        assert (rows["best_f1_note"] == "no pairs").all()
        said = [ln for ln in err.splitlines() if f"its {protocol} rows are blank" in ln]  # the log, on stderr
        assert len(said) == 1 and "WARNING synthloc.evaluate: loop/seq: no pair of its" in said[0]
    for png in ("fig2.png", "fig2_all_pairs.png", "pr_curves.png", "gap_curve.png"):
        assert (out / png).stat().st_size > 1000, png


CLI_RUNS = {
    "import": lambda t, out: ["import", t["seq"], out, "--format", "tum"],
    "overlap": lambda t, out: ["overlap", t["seq"], out],
    "hha": lambda t, out: ["hha", t["seq"], out],
    "descriptors": lambda t, out: descriptors_args(t, out),
    "relocalise": lambda t, out: ["relocalise", t["seq"], out, "--model", t["depth"]],
    "evaluate": lambda t, out: [
        "evaluate",
        out,
        "--overlap",
        t["root"] / "O.npy",
        "--score",
        f"S={t['root']}/O.npy",
        "--revisit-gap-s",
        "1",
    ],
}


@pytest.mark.parametrize("stage", sorted(CLI_RUNS))
@pytest.mark.parametrize("fault", ["read-only", "disk full"])
def test_every_cli_checks_its_output_folder_before_any_work(tiny, tmp_path, monkeypatch, stage, fault):
    import errno
    import tempfile

    np.save(tiny["root"] / "O.npy", np.eye(5, dtype=np.float32))
    err = OSError(errno.EROFS, "Read-only file system") if fault == "read-only" else None

    def no_probe(*a, **k):
        raise err

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    if fault == "read-only":
        monkeypatch.setattr(tempfile, "mkstemp", no_probe)
    else:
        monkeypatch.setattr(os, "fsync", full)
    for name in ("read_sequence", "compute_overlap", "extract", "load_model", "run_job", "import_dataset"):
        for mod in (
            "synthloc.io.tum_folder",
            "synthloc.overlap",
            "synthloc.descriptors",
            "synthloc.evaluate",
            "synthloc.io.datasets",
            "synthloc.siamese",
            "synthloc.posenet.training",
        ):
            if hasattr(sys.modules.get(mod), name):  # no stage may start its work
                monkeypatch.setattr(sys.modules[mod], name, lambda *a, **k: pytest.fail("work before the check"))
    out = tmp_path / "out"
    why = "Read-only file system" if fault == "read-only" else "No space left on device"
    one_line_error(CLI_RUNS[stage](tiny, out), out, "cannot write there", why)
    assert not out.exists()


def test_a_disk_filling_up_while_writing_is_one_line_naming_the_file(tiny, tmp_path, monkeypatch):
    import errno

    import synthloc.overlap

    target = tmp_path / "out" / "overlap.npy"

    def fill(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(target))

    monkeypatch.setattr(synthloc.overlap, "compute_overlap", fill)
    one_line_error(["overlap", tiny["seq"], tmp_path / "out"], target, "No space left on device")


def test_the_write_probe_leaves_nothing_behind(tmp_path):
    from synthloc.utils import check_writable

    check_writable(tmp_path / "a" / "b")
    check_writable(tmp_path, replaced=True)
    assert list(tmp_path.iterdir()) == [] and not list(tmp_path.parent.glob(".synthloc-write-probe*"))
    (tmp_path / "f").write_text("x")
    with pytest.raises(SynthlocError, match="is not a folder"):
        check_writable(tmp_path / "f")


# -- case 8: the CLI keeps every frame of a user's folder -------------------------------------------------------
def test_import_keeps_every_frame_unless_told_and_the_workflow_default_is_unchanged(tmp_path, capsys):
    from synthloc.schema import complete

    seq = tum_folder(tmp_path / "seq", n=12)
    assert exit_of(["import", seq, tmp_path / "all", "--format", "tum", "--threads", "1"])[0] == 0
    assert len(read_sequence(tmp_path / "all")) == 12
    assert exit_of(["import", seq, tmp_path / "some", "--format", "tum", "--stride", "5", "--threads", "1"])[0] == 0
    assert len(read_sequence(tmp_path / "some")) == 3
    entry = {"dataset": "d", "name": "s", "format": "tum", "path": "p"}
    assert complete(entry, "datasets[]")["stride"] == 10  # a config entry keeps the schema's default
    with pytest.raises(SystemExit):
        cli.main(["import", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--stride STRIDE" in text and "(default here: 1; the config key's default is 10)" in text


# -- case 9: a duplicate timestamp -----------------------------------------------------------------------------
def test_a_duplicate_timestamp_names_the_file_and_both_lines(tmp_path):
    seq = tum_folder(tmp_path / "seq", n=5)
    lines = (seq / "depth.txt").read_text().splitlines()
    first = next(k for k, ln in enumerate(lines) if not ln.startswith("#"))
    stamp = lines[first + 1].split()[0]
    lines[first + 2] = f"{stamp} {lines[first + 2].split()[1]}"  # the third frame takes the second's timestamp
    (seq / "depth.txt").write_text("\n".join(lines) + "\n")
    where = f"{seq / 'depth.txt'}:{first + 3}: timestamp {stamp} repeats line {first + 2}'s"
    for args in (
        ["import", seq, tmp_path / "imp", "--format", "tum"],
        ["overlap", seq, tmp_path / "ov"],
        ["hha", seq, tmp_path / "hha"],
    ):
        err = one_line_error(args, where)
        assert "no rgb" not in err
        assert not (tmp_path / args[2]).exists()
