"""weights_io: weight files load without running code (a planted payload is refused, and runs with allow_pickle),
legitimate pickles of every protocol still load, and the header reader gives shapes without reading data."""

from __future__ import annotations

import logging
import pickle

import numpy as np
import pytest
import torch

from synthloc.nets import googlenet, places, weights_io
from synthloc.utils import SynthlocError


class Payload:
    """Unpickling this calls builtins.exec, which writes a marker file: proof that code from the file ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').close()",)


def write(kind: str, path, obj) -> None:
    if kind == "zip":
        torch.save(obj, path)
    elif kind == "legacy":
        torch.save(obj, path, _use_new_zipfile_serialization=False)
    elif kind == "npy":
        np.save(path, obj, allow_pickle=True)
    else:
        with open(path, "wb") as fh:
            pickle.dump(obj, fh, protocol=2)


CRAFTED = [("zip", "evil.pth"), ("legacy", "evil_legacy.pth"), ("npy", "evil.npy"), ("pkl", "evil.pkl")]


@pytest.mark.parametrize("how,name", CRAFTED)
def test_planted_code_is_refused_and_runs_only_with_allow_pickle(tmp_path, how, name, caplog):
    marker = tmp_path / "pwned"
    f = tmp_path / name
    write(how, f, {"w": torch.ones(2) if how in ("zip", "legacy") else np.ones(2), "x": Payload(marker)})
    kind = weights_io.container_of(f)
    message = (
        rf"{name}: refuses to load global builtins\.exec: weight files are loaded without running code; "
        r"set intensity\.allow_pickle: true only for a file you trust"
    )
    with pytest.raises(weights_io.RefusedGlobal, match=message):
        weights_io.read_weights(f, kind, key="intensity.allow_pickle")
    with pytest.raises(weights_io.RefusedGlobal, match=message):
        weights_io.read_shapes(f, kind, key="intensity.allow_pickle")
    with pytest.raises(SynthlocError, match=message):  # the Places loader and its DAG-time check
        places.load_places_alexnet(f)
    with pytest.raises(SynthlocError, match=message):
        places.check_file(f)
    posenet = rf"{name}: refuses to load global builtins\.exec: .*set posenet\.allow_pickle: true"
    with pytest.raises(SynthlocError, match=posenet):
        googlenet.check_file(f)
    with pytest.raises(SynthlocError, match=posenet):
        googlenet.load_googlenet_weights(googlenet.PoseNet(3, 56, width=0.25), f)
    assert not marker.exists()
    obj, _ = weights_io.read_weights(f, kind, allow_pickle=True, key="intensity.allow_pickle")
    assert marker.exists()  # the payload is real: trusted, it ran
    assert any(
        "global builtins.exec" in r.getMessage()
        and "unpickling it fully because intensity.allow_pickle is true" in r.getMessage()
        for r in caplog.records
        if r.levelno == logging.WARNING
    )
    assert np.asarray(obj["w"]).tolist() == [1.0, 1.0]


def test_npz_object_arrays_need_allow_pickle(tmp_path):
    marker = tmp_path / "pwned"
    f = tmp_path / "evil.npz"
    np.savez(f, w=np.ones(2), x=np.array([Payload(marker)], dtype=object))
    with pytest.raises(SynthlocError, match=r"evil\.npz: holds pickled object arrays.*intensity\.allow_pickle: true"):
        weights_io.read_weights(f, "npz", key="intensity.allow_pickle")
    with pytest.raises(SynthlocError, match="holds pickled object arrays"):
        places.check_file(f)
    assert not marker.exists()
    weights_io.read_weights(f, "npz", allow_pickle=True)
    assert marker.exists()


def test_codecs_encode_only_builds_latin1_bytes():
    assert weights_io.SAFE_GLOBALS["_codecs.encode"]("\xe9", "latin1") == b"\xe9"
    with pytest.raises(pickle.UnpicklingError):
        weights_io.SAFE_GLOBALS["_codecs.encode"]("x", "rot13")


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_numpy_pickles_of_every_protocol_load_and_give_shapes(tmp_path, protocol):
    """Protocol 2 writes bytes through _codecs.encode, 5 writes arrays through _frombuffer: all admitted."""
    d = {
        "conv1": {"weights": np.arange(24, dtype=np.float32).reshape(2, 3, 2, 2), "biases": np.ones(2)},
        "fc": [np.zeros((3, 4), np.float16), np.arange(3)],
        "scale": np.float64(2.5),
        "name": b"caf\xe9",
        "sets": {1, 2},
        "od": __import__("collections").OrderedDict(a=np.zeros(1)),
    }
    f = tmp_path / "w.pkl"
    f.write_bytes(pickle.dumps(d, protocol=protocol))
    obj, kind = weights_io.read_weights(f, "pickle")
    assert kind == "pickle" and obj["name"] == b"caf\xe9" and obj["sets"] == {1, 2} and obj["scale"] == 2.5
    np.testing.assert_array_equal(obj["conv1"]["weights"], d["conv1"]["weights"])
    shapes = weights_io.read_shapes(f, "pickle")
    assert shapes["conv1"]["weights"] == weights_io.TensorInfo((2, 3, 2, 2), "float32")
    assert shapes["fc"][0].shape == (3, 4) and shapes["fc"][1].shape == (3,) and shapes["od"]["a"].shape == (1,)


def test_headers_of_torch_and_numpy_containers(tmp_path):
    sd = {"a.weight": torch.zeros(4, 3, 5, 5), "a.bias": torch.zeros(4, dtype=torch.float64)}
    expect = {"a.weight": ((4, 3, 5, 5), "torch.float32"), "a.bias": ((4,), "torch.float64")}
    for how, name in (("zip", "w.pt"), ("legacy", "w.pth")):
        write(how, tmp_path / name, {"state_dict": sd})
        got = weights_io.read_shapes(tmp_path / name, "torch")["state_dict"]
        assert {k: (v.shape, v.dtype) for k, v in got.items()} == expect
    np.savez(tmp_path / "w.npz", a=np.zeros((2, 7), np.float32), b=np.zeros(3, np.int64))
    got = weights_io.read_shapes(tmp_path / "w.npz", "npz")
    assert got == {"a": weights_io.TensorInfo((2, 7), "float32"), "b": weights_io.TensorInfo((3,), "int64")}
    np.save(tmp_path / "one.npy", np.zeros((5, 6), np.float32))
    assert weights_io.read_shapes(tmp_path / "one.npy", "npy").shape == (5, 6)


def test_headers_are_cached_by_path_size_and_mtime(tmp_path, monkeypatch):
    f = tmp_path / "w.npz"
    np.savez(f, a=np.zeros(2))
    assert weights_io.read_shapes(f, "npz")["a"].shape == (2,)
    calls = []
    monkeypatch.setattr(weights_io, "_read_shapes", lambda *a: calls.append(a) or {"a": None})
    weights_io.read_shapes(f, "npz")
    assert not calls  # cached
    np.savez(f, a=np.zeros(3))  # a new file: read again
    weights_io.read_shapes(f, "npz")
    assert len(calls) == 1
