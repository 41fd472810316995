"""The precision policy (synthloc.precision): its rules, fp32 as the unchanged code path, bf16 determinism, records.

fp32 must be today's path bit for bit: a tiny Siamese net and a tiny PoseNet trained a few steps with
`precision: fp32` are compared (1) with the checksums recorded from main's code before the policy existed, where
this machine is like the one they were recorded on (same torch, CPU capability and bf16 flags: another CPU's
kernels round differently), and (2) everywhere with an inline reimplementation of the pre-policy training step.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from precision_reference import (
    POSENET,
    SIAMESE,
    one_thread,
    posenet_frames,
    posenet_run,
    siamese_batches,
    siamese_pairs,
    siamese_run,
    siamese_trainer,
    weights_sha256,
)

from synthloc import precision
from synthloc.schema import complete
from synthloc.utils import SynthlocError, stable_seed

# recorded with tests/precision_reference.py, one thread, on code before the policy: Siamese on main d17443d,
# PoseNet on 3ccec6c, whose sign-blind quaternion loss changed its training on purpose (d17443d's PoseNet checksum
# was 0fda5689fe330b07); current code with `precision: fp32` gives both again
RECORDED_ON = ("2.13.0+cpu", "x86_64, torch CPU capability AVX512, bf16 flags: avx512_bf16, amx_bf16")
RECORDED = {"siamese": "13934c61019d2f8f", "posenet": "dfbb3853e49486e5"}
RERECORD = (
    "fp32 weights differ from the recorded checksum: if this net's training changed on purpose (a new loss, "
    "initialisation or schedule), and the inline test of the pre-policy step still passes, re-record with "
    "`PYTHONPATH=src python tests/precision_reference.py fp32`"
)
LIKE_THE_RECORDING_MACHINE = (str(torch.__version__), precision.cpu_description()) == RECORDED_ON


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    return siamese_pairs(tmp_path_factory.mktemp("pairs"))


@pytest.fixture
def native(monkeypatch):
    """Simulate a CPU with (True) or without (False) native bf16."""

    def set_native(value: bool):
        monkeypatch.setattr(precision, "cpu_bf16_native", lambda: value)

    return set_native


# -- the rules ----------------------------------------------------------------------------------------------------
def test_probe_reads_the_cpu_flags(monkeypatch):
    monkeypatch.setattr(precision.platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX512")
    for flags, want in (({"avx512f", "avx512_bf16"}, True), ({"amx_bf16"}, True), ({"avx512f", "avx2"}, False)):
        monkeypatch.setattr(precision, "_cpu_flags", lambda f=flags: frozenset(f))
        assert precision.cpu_bf16_native() is want, flags
    monkeypatch.setattr(precision, "_cpu_flags", lambda: frozenset({"avx512_bf16"}))
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX2")  # torch built without AVX-512
    assert not precision.cpu_bf16_native()
    monkeypatch.setattr(precision.platform, "machine", lambda: "aarch64")
    assert not precision.cpu_bf16_native()


def test_explicit_precisions_and_the_formats_of_auto(native):
    native(False)
    for net, fp32_cl in (("siamese", False), ("posenet", True)):
        p = precision.resolve(net, "fp32", "auto", "cpu")
        assert (p.precision, p.channels_last, p.dtype, p.grad_scaler) == ("fp32", fp32_cl, None, False)
        p = precision.resolve(net, "bf16", "auto", "cpu")
        assert (p.precision, p.dtype) == ("bf16", torch.bfloat16)
        assert p.channels_last == precision.CPU_BF16_CHANNELS_LAST[net]
        assert "emulated" in p.reason
        assert precision.resolve(net, "fp32", True, "cpu").channels_last is True
        assert precision.resolve(net, "bf16", "false", "cpu").channels_last is False
    assert precision.resolve("siamese", "bf16", False, "cpu").label() == "bf16"
    assert precision.resolve("siamese", "bf16", True, "cpu").label() == "bf16 + channels-last"


def test_auto_falls_back_to_fp32_without_native_bf16(native):
    native(False)
    for net in precision.NETS:
        p = precision.resolve(net, "auto", "auto", torch.device("cpu"))
        assert p.precision == "fp32" and p.channels_last == precision.PREVIOUS_CHANNELS_LAST[net]
        assert "no native bf16" in p.reason


def test_auto_takes_bf16_on_a_cpu_with_native_bf16(native, monkeypatch):
    native(True)
    for (net, phase), bf16 in precision.AUTO_CPU_BF16.items():
        p = precision.resolve(net, "auto", "auto", "cpu", phase=phase)
        assert p.precision == ("bf16" if bf16 else "fp32"), (net, phase)
    # the benches' decision: PoseNet trains in bf16 but predicts in fp32 (its single-image latency)
    assert precision.resolve("posenet", "auto", "auto", "cpu").label() == "bf16 + channels-last"
    assert precision.from_settings("posenet", {"precision": "auto"}, "cpu").label() == "fp32 + channels-last"
    auto = {"precision": "auto", "channels_last": "auto"}
    assert precision.from_settings("siamese", auto, "cpu").label() == "bf16 + channels-last"
    monkeypatch.setitem(precision.AUTO_CPU_BF16, ("posenet", "training"), False)
    assert precision.resolve("posenet", "auto", "auto", "cpu").precision == "fp32"
    assert precision.resolve("posenet", "bf16", "auto", "cpu").precision == "bf16"  # explicit wins
    assert precision.from_settings("posenet", {"precision": "bf16"}, "cpu").precision == "bf16"


def test_auto_picks_cuda_amp_on_a_gpu(native, monkeypatch):
    native(False)  # the host CPU does not matter on a GPU
    cuda = torch.device("cuda", 0)  # a device object needs no GPU
    s = precision.resolve("siamese", "auto", "auto", cuda)
    assert (s.device, s.precision, s.dtype, s.grad_scaler) == ("cuda", "fp16", torch.float16, True)
    assert not s.channels_last  # a GPU runs as before the policy: Siamese NCHW
    assert not precision.resolve("siamese", "bf16", "auto", cuda).channels_last
    assert precision.resolve("siamese", "auto", True, cuda).channels_last
    for supported, want in ((True, "bf16"), (False, "fp16")):
        monkeypatch.setattr(precision, "cuda_bf16_supported", lambda v=supported: v)
        p = precision.resolve("posenet", "auto", "auto", cuda)
        assert p.precision == want and p.grad_scaler is (want == "fp16") and p.channels_last
    assert precision.resolve("posenet", "auto", "auto", cuda, amp=False).precision == "fp32"
    assert precision.resolve("siamese", "fp32", "auto", "cuda").precision == "fp32"
    assert precision.resolve("siamese", "bf16", "auto", "cuda").grad_scaler is False
    from synthloc.posenet import training

    p = training.training_settings(dict(POSENET))
    assert training.training_policy(p, cuda).precision == "fp16"  # bf16 unsupported (patched above)


def test_bad_values_name_the_key():
    with pytest.raises(SynthlocError, match="siamese.precision"):
        precision.resolve("siamese", "fp16", "auto", "cpu")
    with pytest.raises(SynthlocError, match="posenet.channels_last"):
        precision.resolve("posenet", "auto", "yes", "cpu")
    with pytest.raises(ValueError, match="phase"):
        precision.resolve("posenet", "auto", "auto", "cpu", phase="eval")
    from synthloc import schema

    with pytest.raises(SynthlocError, match="siamese.precision"):
        schema.complete({"precision": "half"}, "siamese")
    assert schema.complete({}, "posenet")["channels_last"] == "auto"


def test_a_model_from_before_the_policy_runs_in_fp32():
    s = precision.from_settings("siamese", {"width": 0.5}, "cpu")
    p = precision.from_settings("posenet", {"channels_last": True}, "cpu")
    assert (s.precision, s.channels_last, p.precision, p.channels_last) == ("fp32", False, "fp32", True)


# -- fp32 is the unchanged path ---------------------------------------------------------------------------------
def siamese_inline(pairs) -> str:
    """The Siamese training step as it was before the precision policy (main d17443d), written out."""
    from synthloc import siamese
    from synthloc.siamese.trainer import _param_groups

    cfg = siamese.Settings.from_config(dict(SIAMESE, precision="fp32"))
    with one_thread():
        torch.use_deterministic_algorithms(True, warn_only=True)
        branch = siamese.initial_branch(siamese.arch_args(cfg), 11, "depth")
        opt = torch.optim.SGD(_param_groups(branch, cfg.weight_decay), lr=cfg.lr, momentum=cfg.momentum)
        for t, (a, b, y) in enumerate(siamese_batches()):
            torch.manual_seed(stable_seed(11, "siamese-dropout", t))
            for g in opt.param_groups:
                g["lr"] = siamese.lr_at(t, cfg)
            a, b = (((x.permute(0, 3, 1, 2).float() - 128.0) / 64.0).contiguous() for x in (a, b))
            g = torch.Generator().manual_seed(stable_seed(11, "siamese-augment", t))
            flip = (torch.rand(a.shape[0], generator=g) < 0.5)[:, None, None, None]
            a, b = torch.where(flip, a.flip(-1), a), torch.where(flip, b.flip(-1), b)
            opt.zero_grad(set_to_none=True)
            e = branch(torch.cat([a, b]))
            loss = siamese.contrastive_loss(e[: len(y)].float(), e[len(y) :].float(), y, cfg.margin)
            loss.backward()
            opt.step()
        return weights_sha256(branch.state_dict())


def posenet_inline(root) -> str:
    """PoseNet training on the CPU as it was before the precision policy (main d17443d), written out."""
    from synthloc.posenet import data, training

    npy, tsv = posenet_frames(root)
    p = training.training_settings(dict(POSENET, precision="fp32"))
    frames, y = data.load_frames(npy, "triple"), data.targets(data.read_table(tsv))
    with one_thread():
        run_seed = stable_seed(5, "posenet", "box")
        torch.manual_seed(run_seed)
        torch.use_deterministic_algorithms(True, warn_only=True)
        model = training.build_model("triple", p)
        model.init_pose_bias(y[:, :3].mean(axis=0), training.chordal_mean_quat(y[:, 3:]))
        norm = data.normalisation(frames, p["input_norm"])
        model = model.to("cpu", memory_format=torch.channels_last)
        opt = training.make_optimizer(model, p)
        batch, iters = training.iterations_for(len(frames), p)
        per_epoch = max(1, len(frames) // batch)
        batches = data.Batches(frames, y, batch, p["crop"], iters, seed=stable_seed(run_seed, "batches"))
        model.train()
        for it, (xb, yb) in enumerate(batches, start=1):
            for g in opt.param_groups:
                g["lr"] = training.lr_at((it - 1) / per_epoch, p)
            heads = model(data.to_input(xb, norm, torch.device("cpu"), True))
            loss, _ = training.posenet_loss(heads, yb[:, :3], yb[:, 3:], p["beta"], tuple(p["head_weights"]))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        return weights_sha256(model.state_dict())


def test_fp32_siamese_is_the_step_from_before_the_policy(pairs, tmp_path):
    got, _ = siamese_run(tmp_path, pairs, precision="fp32")
    assert got == siamese_inline(pairs)


def test_fp32_posenet_is_the_training_from_before_the_policy(tmp_path):
    got, meta = posenet_run(tmp_path / "a", precision="fp32", channels_last="auto")  # auto: today's NHWC
    assert got == posenet_inline(tmp_path / "b")
    assert meta["precision"]["precision"] == "fp32" and meta["precision"]["channels_last"] is True


@pytest.mark.skipif(not LIKE_THE_RECORDING_MACHINE, reason=f"checksums recorded on torch {RECORDED_ON}")
def test_fp32_weights_equal_the_checksums_recorded_on_main(pairs, tmp_path):
    assert siamese_run(tmp_path / "s", pairs, precision="fp32")[0] == RECORDED["siamese"], RERECORD
    assert posenet_run(tmp_path / "p", precision="fp32", channels_last="auto")[0] == RECORDED["posenet"], RERECORD


def test_auto_without_native_bf16_is_fp32(pairs, tmp_path, native):
    native(False)
    assert siamese_run(tmp_path, pairs, precision="auto")[0] == siamese_run(tmp_path, pairs, precision="fp32")[0]


# -- bf16 ---------------------------------------------------------------------------------------------------------
def test_bf16_is_deterministic_and_keeps_fp32_state(pairs, tmp_path):
    a, la = siamese_run(tmp_path / "a", pairs, precision="bf16")
    b, lb = siamese_run(tmp_path / "b", pairs, precision="bf16")
    fp32, l32 = siamese_run(tmp_path / "c", pairs, precision="fp32")
    assert a == b and la == lb
    assert a != fp32  # autocast ran
    assert la[0] == pytest.approx(l32[0], rel=0.01)  # the same weights' loss, up to bf16 rounding
    with one_thread():
        tr = siamese_trainer(tmp_path / "d", pairs, precision="bf16")
        a0, b0, y0 = siamese_batches(1)[0]
        tr.step(0, a0, b0, y0)
    assert tr.policy.channels_last == precision.CPU_BF16_CHANNELS_LAST["siamese"]
    assert all(p.dtype == torch.float32 for p in tr.branch.parameters())
    assert all(v.dtype == torch.float32 for s in tr.opt.state.values() for v in s.values() if torch.is_tensor(v))
    pa, _ = posenet_run(tmp_path / "pa", precision="bf16")
    pb, meta = posenet_run(tmp_path / "pb", precision="bf16")
    assert pa == pb and meta["precision"]["precision"] == "bf16"
    assert pa != posenet_run(tmp_path / "pc", precision="fp32")[0]


def test_lrn_is_computed_in_fp32_under_autocast():
    from synthloc.nets.alexnet import FastLRN

    lrn = FastLRN()
    x = (torch.rand(2, 8, 5, 5) * 60).bfloat16()
    y = lrn(x)
    want = lrn(x.float()).bfloat16()
    assert y.dtype == torch.bfloat16 and torch.equal(y, want)
    assert (y.float() < x.float() * 0.99).any()  # the normalisation acts (in bf16 its denominator would be 1)


# -- records ------------------------------------------------------------------------------------------------------
def test_the_policy_is_recorded_in_model_meta_timing_and_descriptors(pairs, tmp_path):
    from helpers.shards import panorama_shards

    from synthloc import descriptors, siamese

    p = panorama_shards(tmp_path / "pano", n_train=2, n=24, size=48)
    out = tmp_path / "run"
    with one_thread():
        siamese.train(
            "depth",
            dict(SIAMESE, iterations=2, val_every=2, precision="bf16", channels_last=True),
            p["train_dir"],
            p["val_dir"],
            p["frames"],
            out / "model.pt",
            out / "log.csv",
            out / "loss.png",
            out / "ckpt",
            seed=3,
            device="cpu",
        )
    meta = torch.load(out / "model.pt", weights_only=False)["meta"]
    assert (
        meta["precision"]["label"] == "bf16 + channels-last" and meta["precision"]["requested"]["precision"] == "bf16"
    )
    assert meta["siamese"]["precision"] == "bf16"
    assert json.loads((out / siamese.TIMING_FILE).read_text())["precision"] == "bf16 + channels-last"
    branch, meta = siamese.load_model(out / "model.pt")
    frames = np.load(next(iter(p["frames"].values())))
    pol = precision.from_settings("siamese", meta["siamese"], "cpu")
    with one_thread():
        f1 = descriptors.siamese_features(branch, frames, "fc6", "cpu", 16, policy=pol)
        f2 = descriptors.siamese_features(branch, frames, "fc6", "cpu", 16, policy=pol)
        branch32, _ = siamese.load_model(out / "model.pt")
        f32 = descriptors.siamese_features(branch32, frames, "fc6", "cpu", 16)
    assert np.array_equal(f1, f2) and not np.array_equal(f1, f32)
    assert np.abs(f1 - f32).max() <= 0.05 * np.abs(f32).max()


def test_the_report_names_the_precision_of_every_network(tmp_path):
    from synthloc.report import Doc, Inputs
    from synthloc.report.provenance import precision_used, section_provenance

    def write(path, text):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        return str(path)

    t = [
        write(tmp_path / f"{n}/timing.json", json.dumps({"precision": lab, "precision_reason": "auto: native bf16"}))
        for n, lab in (("depth", "bf16 + channels-last"), ("rgb", "bf16 + channels-last"))
    ]
    meta = write(
        tmp_path / "d/meta.yaml",
        "methods:\n  depth: {modality: hha, precision: bf16 + channels-last}\n  thumbnail: {network: none}\n",
    )
    table = write(tmp_path / "pn/room/table2.csv", "method,input\n")
    rec = {"method": "PoseNet", "precision": {"training": "bf16", "inference": "fp32"}}
    for kind, where in (("jet", "jet/posenet_test"), ("jet", "jet/extrapolation"), ("single", "single/posenet_test")):
        write(tmp_path / f"pn/room/{where}/metrics.json", json.dumps({**rec, "input": kind}))
    inp = Inputs(nets=["depth", "rgb"], siamese_timings=t, meta=[meta], posenet_tables=[table])
    config = {"siamese": complete({}, "siamese"), "posenet": complete({"inputs": ["jet", "single"]}, "posenet")}
    line = precision_used(inp, config)
    assert line.startswith("Siamese training depth, rgb: bf16 + channels-last (`siamese.precision: auto`")
    assert "descriptors depth: bf16 + channels-last" in line and "thumbnail" not in line
    assert "PoseNet training bf16, inference fp32 (`posenet.precision: auto`" in line  # jet, in two test sets
    assert line.endswith("; why (Siamese): auto: native bf16")
    write(
        tmp_path / "pn/room/single/posenet_test/metrics.json", json.dumps({**rec, "input": "single", "precision": {}})
    )
    assert "PoseNet training jet: bf16; single: not recorded, inference" in precision_used(inp, config)
    old = Inputs(nets=["depth"], siamese_timings=[write(tmp_path / "old.json", "{}")])
    assert precision_used(old, config).startswith("Siamese training depth: not recorded")  # a record without it
    assert precision_used(Inputs(), {}) is None
    doc = Doc(tmp_path / "report.md")
    section_provenance(doc, {"device": "cpu", "seed": 1}, "d", str(tmp_path), str(tmp_path / "b"), {}, line)
    assert f"- precision (`synthloc.precision`): {line}" in doc.text()


def test_a_checkpoint_of_another_precision_is_not_resumed(pairs, tmp_path):
    with one_thread():
        fps = {p: siamese_trainer(tmp_path / p, pairs, precision=p).fingerprint for p in ("fp32", "bf16")}
        cl = siamese_trainer(tmp_path / "cl", pairs, precision="fp32", channels_last=True).fingerprint
    assert len({fps["fp32"], fps["bf16"], cl}) == 3


def test_posenet_auto_trains_in_bf16_and_predicts_in_fp32_on_a_native_cpu(tmp_path, native):
    from synthloc.posenet import evaluation

    native(True)
    _, meta = posenet_run(tmp_path, precision="auto", channels_last="auto")
    assert meta["precision"]["label"] == "bf16 + channels-last"
    timing = json.loads((tmp_path / "train_timing.json").read_text())
    assert timing["precision"] == "bf16 + channels-last" and "natively" in timing["precision_reason"]
    npy, tsv = tmp_path / "frames.npy", tmp_path / "frames.tsv"
    with one_thread():
        m = evaluation.evaluate("triple", tmp_path / "model.pt", npy, tsv, tmp_path / "p", tmp_path / "m.json", "cpu")
    assert m["precision"] == {"training": "bf16 + channels-last", "inference": "fp32 + channels-last"}
    native(False)  # the same model on a machine without native bf16
    assert evaluation.inference_policy(meta, torch.device("cpu")).label() == "fp32 + channels-last"
