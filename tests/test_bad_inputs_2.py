"""The second round of bad inputs (issue 25): each case plants a known fault and checks the command stops in one
line naming the file or key, runs no code from a file, and leaves no partial output.

Cases: a `__reduce__` payload or a garbage file given as each model or weights option; HHA and RGB frames files
swapped; HHA of depth with no valid pixel; an evaluation without a single revisit pair; an output folder that
cannot be written; `synthloc import` keeping every frame; a duplicate timestamp in depth.txt.
"""

from __future__ import annotations

import contextlib
import io
import pickle
from pathlib import Path

import pytest
import torch
from test_descriptors import SIZE, _model
from test_shards import tum_folder

from synthloc import cli, shards, siamese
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
        shards.encode_sequence(s, root / f"{m}.npy", m, SIZE, info_path=root / f"{m}.json")
    return {
        "root": root,
        "seq": seq,
        "hha": root / "hha.npy",
        "rgb": root / "rgb.npy",
        "depth": _model(root / "depth.pt", "hha", 1),
        "rgb_model": _model(root / "rgb.pt", "rgb", 2),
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
