"""Interruptions (issue 25 item 6): a signalled training stops after its step with a resumable checkpoint, a second
trainer of one checkpoint folder stops at once, a resume with another thread count warns, and a checkpoint file
cannot run code."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
from helpers.shards import panorama_shards
from helpers.siamese import TINY

from synthloc import folder_lock, interrupt, siamese
from synthloc.siamese.checkpoint import CKPT_MAGIC
from synthloc.utils import SynthlocError

SRC = Path(__file__).resolve().parents[1] / "src"
# long enough to be running when the signal comes, short enough to finish in a few seconds
LONG = dict(TINY, iterations=40, val_every=20, checkpoint_every=3, keep_checkpoints=2, dropout=0.0, workers=1)

# a Snakemake job as workflow/scripts/train_siamese.py runs it, through synthloc.smk.run (threads=1)
JOB = """
import json, sys
from types import SimpleNamespace
from synthloc import siamese
from synthloc.smk import run

a = json.loads(sys.argv[1])
smk = SimpleNamespace(log=[a["log"]], threads=1, rule="train_siamese")

def main(smk):
    out = a["out"]
    siamese.train("depth", a["cfg"], a["train_dir"], a["val_dir"], a["frames"], out + "/model.pt",
                  out + "/train_log.csv", out + "/loss.png", out + "/ckpt", seed=11, device="cpu")

run(smk, main)
"""


@pytest.fixture(scope="module")
def pano(tmp_path_factory):
    return panorama_shards(tmp_path_factory.mktemp("pano"), n_train=3, n=40, size=48)


@pytest.fixture
def one_thread():
    """torch on one thread, as the job subprocess runs (threads=1), so that weights compare bit for bit."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def uninterrupted(pano, tmp_path_factory):
    """The final weights of `LONG` trained without a stop, on one thread."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        out = tmp_path_factory.mktemp("full")
        _run(pano, out, LONG, workers=0)
    finally:
        torch.set_num_threads(before)
    return _state(out / "model.pt")


def _env():
    return dict(os.environ, PYTHONPATH=f"{SRC}{os.pathsep}{Path(__file__).parent}", OMP_NUM_THREADS="1")


def _start_job(pano, out: Path, cfg: dict) -> subprocess.Popen:
    import json

    args = {
        "cfg": cfg,
        "train_dir": str(pano["train_dir"]),
        "val_dir": str(pano["val_dir"]),
        "frames": {k: str(v) for k, v in pano["frames"].items()},
        "out": str(out),
        "log": str(out / "train.log"),
    }
    out.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [sys.executable, "-c", JOB, json.dumps(args)],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's Ctrl-C or a scheduler's SIGTERM reaches it
    )


def _wait_for(predicate, timeout: float, proc: subprocess.Popen | None = None) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"job ended early ({proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.02)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _run(pano, out: Path, cfg: dict, **kw):
    return siamese.train(
        "depth",
        cfg,
        pano["train_dir"],
        pano["val_dir"],
        pano["frames"],
        out / "model.pt",
        out / "train_log.csv",
        out / "loss.png",
        out / "ckpt",
        seed=11,
        device="cpu",
        **kw,
    )


def _state(path):
    return torch.load(path, map_location="cpu", weights_only=True)["state_dict"]


# -- SIGTERM to a training job ---------------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signalled_training_stops_within_seconds_and_the_rerun_resumes_exactly(
    pano, tmp_path, one_thread, uninterrupted, caplog, sig
):
    out = tmp_path / "job"
    proc = _start_job(pano, out, LONG)
    try:
        _wait_for(lambda: siamese.checkpoints(out / "ckpt"), 60, proc)  # training is under way (iteration 3)
        t0 = time.monotonic()
        os.killpg(proc.pid, sig)  # the whole group: the trainer and its DataLoader worker
        _, err = proc.communicate(timeout=10)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, err
    assert took < 5, f"took {took:.1f} s to stop"
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    ((it, path),) = siamese.checkpoints(out / "ckpt")[-1:]
    assert 3 <= it < LONG["iterations"]
    assert lines[0] == (
        f"synthloc: rule train_siamese interrupted: siamese depth: stopped by {name}; checkpoint {path} "
        f"(iteration {it} of {LONG['iterations']}); run again to resume"
    )
    assert not (out / "model.pt").exists()
    assert not list(out.rglob("*.tmp")), "a temporary file was left behind"
    _wait_for(lambda: not _group_alive(proc.pid), 2)  # the DataLoader worker went with its trainer
    with folder_lock.hold(out / "ckpt", "test"):  # and nothing holds the lock
        pass
    # the rerun resumes from that checkpoint and ends with an uninterrupted run's weights
    with caplog.at_level(logging.INFO, logger="synthloc.siamese"):
        _run(pano, out, LONG, workers=0)
    assert f"resumed from {path} (iteration {it} of {LONG['iterations']})" in caplog.text
    resumed = _state(out / "model.pt")
    assert resumed.keys() == uninterrupted.keys()
    assert all(torch.equal(resumed[k], uninterrupted[k]) for k in resumed)


def test_the_rerun_says_where_it_resumed(pano, tmp_path, caplog):
    out = tmp_path / "r"
    _run(pano, out, dict(LONG, iterations=6), stop_after=4)
    ((it, path),) = siamese.checkpoints(out / "ckpt")
    with caplog.at_level(logging.INFO, logger="synthloc.siamese"):
        _run(pano, out, dict(LONG, iterations=6))
    assert f"resumed from {path} (iteration 3 of 6)" in caplog.text


# -- one trainer per checkpoint folder -------------------------------------------------------------------------
HOLD = """
import sys, time
from synthloc import folder_lock
with folder_lock.hold(sys.argv[1], "Siamese depth training"):
    print("held", flush=True)
    time.sleep(60)
"""


def test_a_second_trainer_of_one_folder_stops_at_once_naming_it(pano, tmp_path):
    ckpt = tmp_path / "r" / "ckpt"
    other = subprocess.Popen([sys.executable, "-c", HOLD, str(ckpt)], env=_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "held"
        t0 = time.monotonic()
        with pytest.raises(SynthlocError) as e:
            _run(pano, tmp_path / "r", dict(LONG, iterations=6))
        assert time.monotonic() - t0 < 2
        msg = str(e.value)
        assert "\n" not in msg
        assert msg.startswith(f"{ckpt}: another Siamese depth training (pid {other.pid}) is using this folder")
        assert "two Snakemake processes" in msg
        assert [p.name for p in ckpt.iterdir()] == [".lock"]  # nothing trained, nothing written
        assert not (tmp_path / "r" / "model.pt").exists()
    finally:
        other.kill()  # SIGKILL: no cleanup in the holder, the kernel releases its lock
        other.wait(10)
    _run(pano, tmp_path / "r", dict(LONG, iterations=3))
    assert (tmp_path / "r" / "model.pt").exists()


def test_the_lock_is_released_when_the_block_ends(tmp_path):
    with folder_lock.hold(tmp_path / "f", "job"):
        pass
    with folder_lock.hold(tmp_path / "f", "job"):  # taken again without waiting
        assert (tmp_path / "f" / ".lock").read_text().strip() == str(os.getpid())


# -- thread count ----------------------------------------------------------------------------------------------
def test_a_resume_with_another_thread_count_warns(pano, tmp_path, caplog):
    before = torch.get_num_threads()
    cfg = dict(LONG, iterations=6, workers=0)
    try:
        torch.set_num_threads(1)
        _run(pano, tmp_path / "same", cfg, stop_after=4)
        _run(pano, tmp_path / "other", cfg, stop_after=4)
        with caplog.at_level(logging.WARNING, logger="synthloc.siamese"):
            _run(pano, tmp_path / "same", cfg)
        assert "torch threads" not in caplog.text  # same count: no warning
        ((_, path),) = siamese.checkpoints(tmp_path / "other" / "ckpt")
        torch.set_num_threads(2)
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="synthloc.siamese"):
            _run(pano, tmp_path / "other", cfg)
    finally:
        torch.set_num_threads(before)
    warnings = [r.getMessage() for r in caplog.records if "torch threads" in r.getMessage()]
    assert warnings == [
        f"{path} was written with 1 torch threads, this resume runs with 2: the weights will differ slightly from "
        f"an uninterrupted run's (resume with the same --cores / threads to repeat it exactly)"
    ]


# -- no code from a checkpoint file ----------------------------------------------------------------------------
class _Payload:
    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))  # unpickling it creates the marker file


def _plant(path: Path, marker: Path) -> None:
    import hashlib
    import io

    buf = io.BytesIO()
    torch.save({"fingerprint": "x", "model": _Payload(marker)}, buf)
    data = buf.getvalue()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(CKPT_MAGIC + hashlib.sha256(data).digest() + data)  # a valid header and hash: only the pickle


def test_a_planted_checkpoint_runs_no_code(pano, tmp_path):
    import io

    path = tmp_path / "r" / "ckpt" / "iter_0000009.pt"
    _plant(path, tmp_path / "control")
    # the payload is live: the loader the checkpoints had before would have run it
    torch.load(io.BytesIO(path.read_bytes()[len(CKPT_MAGIC) + 32 :]), weights_only=False)
    assert (tmp_path / "control").exists()
    _plant(path, tmp_path / "marker")
    with pytest.raises(SynthlocError) as e:
        siamese.load_checkpoint(path)
    with pytest.raises(SynthlocError) as e2:
        _run(pano, tmp_path / "r", dict(LONG, iterations=3))  # through the trainer's resume
    assert not (tmp_path / "marker").exists()
    for msg in (str(e.value), str(e2.value)):
        assert "\n" not in msg
        assert msg.startswith(f"{path}: checkpoint holds more than tensors and plain values (it asks for io.open)")
        assert msg.endswith("delete it to start this training over")


def test_checkpoints_are_plain_tensors_and_values(pano, tmp_path):
    _run(pano, tmp_path / "r", dict(LONG, iterations=6), stop_after=3)
    ((_, path),) = siamese.checkpoints(tmp_path / "r" / "ckpt")
    ck = siamese.load_checkpoint(path)  # weights_only=True
    assert ck["iteration"] == 3 and ck["threads"] == torch.get_num_threads()
    assert isinstance(ck["state"]["rows"][0]["val_auc"], float)


# -- PoseNet --------------------------------------------------------------------------------------------------
def test_a_signalled_posenet_training_stops_after_its_step(tmp_path, monkeypatch):
    from helpers.posenet import K_TINY, circle_poses, tum_folder
    from helpers.posenet import TINY as POSENET_TINY

    from synthloc import posenet
    from synthloc.posenet import training

    npy, tsv = tmp_path / "train.npy", tmp_path / "train.tsv"
    posenet.encode([tum_folder(tmp_path / "t00", circle_poses(16), K_TINY)], "single", [64, 48], None, npy, tsv)
    calls = []
    loss = training.posenet_loss

    def signalling_loss(*a, **kw):  # SIGTERM arrives during the second step
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return loss(*a, **kw)

    monkeypatch.setattr(training, "posenet_loss", signalling_loss)
    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(interrupt.Interrupted) as e:
        training.train(
            "single",
            npy,
            tsv,
            tmp_path / "model.pt",
            tmp_path / "log.csv",
            POSENET_TINY,
            seed=1,
            scene="box",
            device="cpu",
        )
    assert signal.getsignal(signal.SIGTERM) is previous  # the loop gave the handler back
    assert len(calls) == 2  # the step that was running finished, no other began
    assert e.value.exit_status == 143
    assert str(e.value).startswith("PoseNet single: stopped by SIGTERM; iteration 2 of ")
    assert not (tmp_path / "model.pt").exists() and not (tmp_path / "log.csv").exists()


# -- the pieces ------------------------------------------------------------------------------------------------
def test_cancelling_pool_drops_its_queue_when_interrupted():
    done = []

    def one(i):
        time.sleep(0.05)
        done.append(i)

    t0 = time.monotonic()
    with pytest.raises(interrupt.Interrupted):
        with interrupt.cancelling_pool(2) as ex:
            for _ in ex.map(one, range(200)):  # 5 s of work
                raise interrupt.Interrupted(signal.SIGINT, "stopped by SIGINT")
    assert time.monotonic() - t0 < 1
    assert len(done) <= 4


def test_outside_a_stoppable_loop_a_signal_raises_at_once():
    previous = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    try:
        interrupt.install()
        with pytest.raises(interrupt.Interrupted, match="stopped by SIGTERM") as e:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
        assert e.value.exit_status == 143
        with interrupt.stoppable():
            os.kill(os.getpid(), signal.SIGTERM)  # first: a flag
            time.sleep(0.05)
            assert interrupt.requested() == signal.SIGTERM
            with pytest.raises(interrupt.Interrupted):  # second: at once
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1)
        assert interrupt.requested() is None
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    assert threading.current_thread() is threading.main_thread()


def test_a_forked_child_does_not_keep_the_lock(tmp_path):
    """A DataLoader worker is a fork of the trainer: its copy of the lock's descriptor must not outlive the trainer's
    hold (else a rerun after a kill -9 would be refused while the orphaned worker lingers)."""
    ready, tell = os.pipe()
    with folder_lock.hold(tmp_path / "f", "job"):
        child = os.fork()
        if child == 0:  # the child (its fork hooks have run): say so, then linger as an orphaned worker does
            os.write(tell, b"1")
            time.sleep(3)
            os._exit(0)
        assert os.read(ready, 1) == b"1"
    try:
        with folder_lock.hold(tmp_path / "f", "job"):  # the parent let go; the child still runs
            assert os.waitpid(child, os.WNOHANG) == (0, 0)
    finally:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
