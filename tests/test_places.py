"""Places AlexNet loader: every supported container and naming gives the same fc6; bad files are refused."""

from __future__ import annotations

import logging
import pickle
import struct
import types

import numpy as np
import pytest
import torch

from synthloc.nets import places, weights_io
from synthloc.nets.alexnet import AlexNet, TorchvisionAlexNet
from synthloc.utils import SynthlocError


class _Py2Pickler(pickle._Pickler):
    """Writes str and bytes as Python 2 byte strings (SHORT_BINSTRING / BINSTRING), as CSAIL's Python 2.7
    checkpoint has them, and numpy's globals under their Python 2 module (numpy.core), as Lasagne-era pickles of
    numpy arrays have them."""

    dispatch = pickle._Pickler.dispatch.copy()

    def save_py2_str(self, obj):
        b = obj.encode("latin-1") if isinstance(obj, str) else bytes(obj)
        if len(b) < 256:
            self.write(pickle.SHORT_BINSTRING + bytes([len(b)]) + b)
        else:
            self.write(pickle.BINSTRING + struct.pack("<i", len(b)) + b)
        self.memoize(obj)

    def save_global(self, obj, name=None):
        module = getattr(obj, "__module__", "") or ""
        if module.startswith("numpy._core"):
            self.write(
                pickle.GLOBAL + f"{module.replace('numpy._core', 'numpy.core')}\n{name or obj.__name__}\n".encode()
            )
            self.memoize(obj)
            return
        super().save_global(obj, name)

    dispatch[str] = save_py2_str
    dispatch[bytes] = save_py2_str


_PY2 = types.ModuleType("py2_pickle")  # a pickle module for torch.save(pickle_module=...)
_PY2.Pickler = _Py2Pickler
_PY2.dump = lambda obj, f, protocol=2: _Py2Pickler(f, protocol).dump(obj)


# narrow nets of the two layouts keep the test files small; the real (standard) widths are checked in memory
TV_SMALL = {"channels": (16, 48, 96, 64, 64), "fc_width": 256}
CAFFE_SMALL = 0.125


def test_standard_shapes_give_the_real_networks():
    """Checkpoints with the real shapes load as the standard nets (in memory: no 240 MB files in a test)."""
    tv = {k: torch.zeros(v.shape) for k, v in TorchvisionAlexNet(num_classes=365).state_dict().items()}
    model, info = places.from_state(
        {"state_dict": {k.replace("features.", "features.module."): v for k, v in tv.items()}, "arch": "alexnet"}
    )
    assert info["standard_widths"] and info["layout"] == "torchvision" and info["num_classes"] == 365
    assert model.widths == {"conv1": 64, "conv2": 192, "conv3": 384, "conv4": 256, "conv5": 256, "fc": 4096}
    del tv, model
    shapes = {k: v.shape for k, v in AlexNet(num_classes=205, embedding_dim=None).state_dict().items()}
    caffe = {
        n: {"weights": np.zeros(shapes[f"{n}.weight"], np.float32), "biases": np.zeros(shapes[f"{n}.bias"])}
        for n in ("conv1", "conv2", "conv3", "conv4", "conv5", "fc6", "fc7", "fc8")
    }
    model, info = places.from_state(caffe)
    assert info["standard_widths"] and info["layout"] == "caffe" and info["num_classes"] == 205
    assert model.pool5_size == 6 and model.use_lrn


@pytest.fixture(scope="module")
def image():
    return np.random.default_rng(3).integers(0, 256, size=(2, 240, 320, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def mean_path(shared_data):
    return shared_data / "places" / "places205_mean.npy"


# ------------------------------------------------------------------------------------- torchvision layout


@pytest.fixture(scope="module")
def tv_files(tmp_path_factory):
    torch.manual_seed(11)
    net = TorchvisionAlexNet(num_classes=365, **TV_SMALL).eval()
    sd = net.state_dict()
    d = tmp_path_factory.mktemp("places_tv")
    csail = {k.replace("features.", "features.module.", 1): v for k, v in sd.items()}
    ckpt = {"epoch": 90, "arch": "alexnet", "state_dict": csail, "best_prec1": 53.17, "note": "caf\xe9"}
    legacy = d / "alexnet_places365.pth.tar"
    torch.save(ckpt, legacy, _use_new_zipfile_serialization=False, pickle_module=_PY2, pickle_protocol=2)
    plain = d / "legacy_plain.pth"
    torch.save(csail, plain, _use_new_zipfile_serialization=False)
    zipped = d / "module_prefix.pt"
    torch.save({"module." + k: v for k, v in sd.items()}, zipped)
    return net, [legacy, plain, zipped]


def test_torchvision_containers_same_fc6(tv_files, image, caplog):
    net, files = tv_files
    x = places.preprocess(image, "torchvision")
    assert x.shape == (2, 3, 224, 224)
    with torch.no_grad():
        ref = net.features(x, "fc6")
        for f in files:
            model, info = places.load_places_alexnet(f)
            assert info["layout"] == "torchvision" and info["num_classes"] == 365 and info["input_size"] == 224
            assert not model.training
            torch.testing.assert_close(model.features(x, "fc6"), ref, atol=1e-5, rtol=0)
    _, info = places.load_places_alexnet(files[0])
    assert info["container"] == "torch-legacy" and info["arch"] == "alexnet" and info["epoch"] == 90
    assert "features.module" in info["naming"]
    assert places.load_places_alexnet(files[2])[1]["container"] == "torch-zip"
    assert not [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]  # no unsafe fallback


def test_python2_strings_need_latin1(tv_files):
    """The legacy file's strings are Python 2 byte strings (one not valid UTF-8): only latin-1 reads it."""
    _, files = tv_files
    with pytest.raises(UnicodeDecodeError):
        torch.load(files[0], weights_only=False)  # torch's default utf-8 decoding
    model, info = places.load_places_alexnet(files[0], layout="torchvision")
    assert isinstance(model, TorchvisionAlexNet)


# ------------------------------------------------------------------------------------------- Caffe layout


@pytest.fixture(scope="module")
def caffe_files(tmp_path_factory):
    torch.manual_seed(12)
    net = AlexNet(num_classes=205, embedding_dim=None, width=CAFFE_SMALL).eval()
    w = {k: v.numpy() for k, v in net.state_dict().items()}
    layers = ("conv1", "conv2", "conv3", "conv4", "conv5", "fc6", "fc7", "fc8")
    d = tmp_path_factory.mktemp("places_caffe")
    # (a) .npy of a nested dict, old Caffe 4-D blobs (biases (1, 1, 1, n), fc weights (1, 1, out, in)),
    #     with the empty entries converters leave for parameter-free layers
    blob = {}
    for n in layers:
        wt = w[f"{n}.weight"]
        blob[n] = {"weights": wt[None, None] if wt.ndim == 2 else wt, "biases": w[f"{n}.bias"][None, None, None]}
    blob.update(relu1=np.zeros(0), prob=[])
    nested = d / "places205_nested.npy"
    np.save(nested, blob, allow_pickle=True)
    # (b) .pkl of [weights, biases] pairs, (c) .npz of conv1_w / conv1_b names, (d) a torch file of conv1.weight
    pairs = d / "places205_pairs.pkl"
    with open(pairs, "wb") as fh:
        pickle.dump({n: [w[f"{n}.weight"], w[f"{n}.bias"]] for n in layers}, fh, protocol=2)
    flat = d / "places205_flat.npz"
    np.savez(flat, **{f"{n}_{p}": w[f"{n}.{q}"] for n in layers for p, q in (("w", "weight"), ("b", "bias"))})
    state = d / "places205_state.pt"
    torch.save(net.state_dict(), state)
    # (e) a Python 2 pickle of numpy arrays (numpy.core globals, array data as byte strings), in a .pkl and in a
    #     legacy torch file: torch's weights-only loader refuses both, the restricted unpickler reads them
    py2 = d / "places205_py2.pkl"
    with open(py2, "wb") as fh:
        _Py2Pickler(fh, 2).dump(blob)
    py2_torch = d / "places205_py2_numpy.pth"
    torch.save(w, py2_torch, _use_new_zipfile_serialization=False, pickle_module=_PY2, pickle_protocol=2)
    return net, w, [nested, pairs, flat, state, py2, py2_torch]


def test_caffe_containers_same_fc6(caffe_files, image, mean_path, caplog):
    net, _, files = caffe_files
    x = places.preprocess(image, "caffe", mean=mean_path)
    assert x.shape == (2, 3, 227, 227)
    with torch.no_grad():
        ref = net.features(x, "fc6")
        namings = set()
        for f in files:
            model, info = places.load_places_alexnet(f)
            assert info["layout"] == "caffe" and info["num_classes"] == 205 and info["input_size"] == 227
            assert not info["standard_widths"] and info["widths"]["conv1"] == 12
            assert isinstance(model, AlexNet) and model.use_lrn
            namings.add(info["naming"].split(" (")[1].split(",")[0])
            torch.testing.assert_close(model.features(x, "fc6"), ref, atol=1e-5, rtol=0)
    assert len(namings) >= 2  # nested and flat names both recognised
    _, info = places.load_places_alexnet(files[0])
    assert info["container"] == "npy" and sorted(info["ignored_keys"]) == ["prob", "relu1"]
    assert places.load_places_alexnet(files[2])[1]["naming"].startswith("caffe (flat names")
    assert not [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]  # no unsafe fallback


def test_places365_caffe_fc8(tmp_path):
    net = AlexNet(num_classes=365, embedding_dim=None, width=CAFFE_SMALL)
    f = tmp_path / "alexnet_places365_caffe.npz"
    np.savez(f, **{k.replace(".weight", "_w").replace(".bias", "_b"): v.numpy() for k, v in net.state_dict().items()})
    assert places.load_places_alexnet(f)[1]["num_classes"] == 365


# ------------------------------------------------------------------------------------------------ refusals


@pytest.mark.parametrize("check", [places.load_places_alexnet, places.check_file])
def test_wrong_shape_is_refused(caffe_files, tmp_path, check):
    _, w, _ = caffe_files
    bad = {f"{k.split('.')[0]}_{'w' if k.endswith('weight') else 'b'}": v for k, v in w.items()}
    bad["conv2_w"] = np.zeros((32, 12, 5, 5), np.float32)  # ungrouped conv2
    f = tmp_path / "ungrouped.npz"
    np.savez(f, **bad)
    with pytest.raises(
        SynthlocError,
        match=r"ungrouped\.npz: conv2\.weight has shape \[32, 12, 5, 5\], "
        r"expected \[32, 6, 5, 5\]",
    ):
        check(f)
    bad["conv2_w"] = w["conv2.weight"]
    bad["fc6_w"] = np.zeros((512, 1000), np.float32)  # fc6 that does not fit pool5 at 227 px
    np.savez(f, **bad)
    with pytest.raises(SynthlocError, match=r"fc6\.weight has shape \[512, 1000\], expected \[512, 1152\]"):
        check(f)


@pytest.mark.parametrize("check", [places.load_places_alexnet, places.check_file])
def test_wrong_torchvision_shape_and_keys_are_refused(tv_files, tmp_path, check):
    net, _ = tv_files
    sd = dict(net.state_dict())
    sd["classifier.1.weight"] = torch.zeros(256, 9000)
    f = tmp_path / "bad_fc6.pth"
    torch.save({"state_dict": sd}, f)
    with pytest.raises(SynthlocError, match=r"bad_fc6\.pth: classifier\.1\.weight has shape \[256, 9000\]"):
        check(f)
    sd = dict(net.state_dict())
    sd["features.2.weight"] = torch.zeros(3)
    f = tmp_path / "extra_key.pth"
    torch.save(sd, f)
    with pytest.raises(SynthlocError, match=r"extra_key\.pth: unexpected key 'features\.2\.weight'"):
        check(f)
    sd = {k: v for k, v in net.state_dict().items() if not k.startswith("features.6")}
    f = tmp_path / "missing.pth"
    torch.save(sd, f)
    with pytest.raises(SynthlocError, match=r"missing\.pth: missing key 'features\.6\.weight'"):
        check(f)


def test_other_bad_files(caffe_files, tv_files, tmp_path):
    _, w, files = caffe_files
    with pytest.raises(SynthlocError, match="holds caffe-layout weights but intensity.layout is 'torchvision'"):
        places.load_places_alexnet(files[2], layout="torchvision")
    no_fc7 = {k: v for k, v in w.items() if not k.startswith("fc7")}
    f = tmp_path / "no_fc7.npz"
    np.savez(f, **{k.replace(".weight", "_w").replace(".bias", "_b"): v for k, v in no_fc7.items()})
    with pytest.raises(SynthlocError, match=r"no_fc7\.npz: Caffe-style weights lack layer\(s\) fc7"):
        places.load_places_alexnet(f)
    f = tmp_path / "odd.npz"
    np.savez(f, conv1_w=w["conv1.weight"], conv1_b=w["conv1.bias"], mystery=np.ones(3))
    with pytest.raises(SynthlocError, match="odd.npz: unexpected key 'mystery'"):
        places.load_places_alexnet(f)
    f = tmp_path / "list.pkl"
    f.write_bytes(pickle.dumps([1, 2, 3]))
    with pytest.raises(SynthlocError, match="list.pkl: expected a dict of weights"):
        places.load_places_alexnet(f)
    f = tmp_path / "weights.h5"
    f.write_bytes(b"\x89HDF")
    with pytest.raises(SynthlocError, match="unknown weights container"):
        places.load_places_alexnet(f)
    f = tmp_path / "truncated.pth"
    f.write_bytes(tv_files[1][0].read_bytes()[:5000])
    with pytest.raises(SynthlocError, match="truncated.pth: cannot read Places weights"):
        places.load_places_alexnet(f)
    with pytest.raises(SynthlocError, match="not found"):
        places.load_places_alexnet(tmp_path / "absent.pth")
    nan = {k: v.clone() for k, v in tv_files[0].state_dict().items()}
    nan["features.3.bias"][0] = float("nan")
    f = tmp_path / "nan.pth"
    torch.save(nan, f)
    with pytest.raises(SynthlocError, match=r"nan\.pth: features\.3\.bias holds non-finite values"):
        places.load_places_alexnet(f)


# ------------------------------------------------------------------------------ DAG-time check from headers


def _garble_zip_records(path, prefix: str) -> None:
    """Overwrite the data of every zip member under `prefix` in place with 0xff bytes (NaN as float32)."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        spans = []
        for info in z.infolist():
            if info.filename.split("/", 1)[-1].startswith(prefix):
                with open(path, "rb") as fh:
                    fh.seek(info.header_offset + 26)
                    name_len, extra_len = struct.unpack("<HH", fh.read(4))
                spans.append((info.header_offset + 30 + name_len + extra_len, info.compress_size))
    data = bytearray(path.read_bytes())
    for start, n in spans:
        data[start : start + n] = b"\xff" * n
    path.write_bytes(bytes(data))


def test_check_file_passes_the_loadable_files(tv_files, caffe_files):
    for f in tv_files[1] + caffe_files[2]:
        places.check_file(f)
    places.check_file(tv_files[1][0], layout="torchvision")
    with pytest.raises(SynthlocError, match="holds caffe-layout weights but intensity.layout is 'torchvision'"):
        places.check_file(caffe_files[2][2], layout="torchvision")
    with pytest.raises(SynthlocError, match="not found"):
        places.check_file(tv_files[1][0].with_name("absent.pth"))


def test_check_file_reads_no_weights(tv_files, caffe_files, monkeypatch):
    """With torch.load and np.load broken, every container still passes: only headers (and, for a pickled dict,
    the pickle with arrays stubbed) are read."""

    def broken(*args, **kwargs):
        raise AssertionError("the header check loaded the weights")

    weights_io._SHAPES.clear()
    places._check_cached.cache_clear()
    monkeypatch.setattr(torch, "load", broken)
    monkeypatch.setattr(np, "load", broken)
    for f in tv_files[1] + caffe_files[2]:
        places.check_file(f)


def test_check_file_passes_a_file_whose_weights_are_garbage(tv_files, caffe_files, tmp_path):
    """Weights overwritten with NaN bytes: loading refuses the file, the header check (which reads none) passes."""
    legacy = tmp_path / "garbage_legacy.pth"  # legacy torch: storages follow the pickles, the smallest
    data = bytearray(tv_files[1][1].read_bytes())  # (features.0.bias) is 64 bytes: the last 48 are data
    data[-48:] = b"\xff" * 48
    legacy.write_bytes(bytes(data))
    zipped = tmp_path / "garbage_zip.pt"
    zipped.write_bytes(caffe_files[2][3].read_bytes())
    _garble_zip_records(zipped, "data/")
    npz = tmp_path / "garbage.npz"
    np.savez(
        npz,
        **{
            f"{k.split('.')[0]}_{'w' if k.endswith('weight') else 'b'}": np.full(v.shape, np.nan, v.dtype)
            for k, v in caffe_files[1].items()
        },
    )
    for f in (legacy, zipped, npz):
        with pytest.raises(SynthlocError, match=f"{f.name}: "):
            places.load_places_alexnet(f)
        places.check_file(f)


# ------------------------------------------------------------------------------------------- preprocessing


def test_preprocess_values(mean_path):
    img = np.empty((300, 400, 3), np.uint8)
    img[:] = (10, 20, 30)
    tv = places.preprocess(img, "torchvision")
    expect = (np.array([10, 20, 30]) / 255.0 - places.IMAGENET_MEAN) / places.IMAGENET_STD
    assert tv.shape == (1, 3, 224, 224)
    assert np.allclose(tv[0, :, 100, 50].numpy(), expect, atol=1e-5)
    mean = np.load(mean_path)
    cf = places.preprocess(img, "caffe", mean=mean_path)
    assert cf.shape == (1, 3, 227, 227)
    # BGR, 0..255, minus the mean image at Caffe's centre-crop offset (256 - 227) // 2 = 14
    assert np.allclose(cf[0, :, 0, 0].numpy(), np.array([30, 20, 10]) - mean[:, 14, 14], atol=1e-4)
    assert np.allclose(cf[0, :, 226, 100].numpy(), np.array([30, 20, 10]) - mean[:, 240, 114], atol=1e-4)
    ramp = np.repeat(np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], 256, 0), 3, 2)  # value = column
    out = places.preprocess(ramp, "caffe", mean=np.zeros((3, 256, 256)))
    assert out[0, 0, 5, :3].tolist() == [14.0, 15.0, 16.0]
    with pytest.raises(SynthlocError, match="intensity.mean"):
        places.preprocess(img, "caffe")
    with pytest.raises(SynthlocError, match=r"expected \[3, 256, 256\]"):
        places.preprocess(img, "caffe", mean=np.zeros((3, 224, 224)))
    with pytest.raises(SynthlocError, match="RGB images"):
        places.preprocess(img[..., 0], "torchvision")
