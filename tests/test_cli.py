"""`synthloc <stage>`: each subcommand writes what its workflow rule writes for the same inputs (byte for byte for
import, overlap and hha), documents its options, and answers a bad argument with one line and a non-zero exit.

The geometry stages are compared with a small workflow run of their own (the 9-frame TUM sample: import, overlap,
HHA frames; a few seconds); the learned stages with the shared smoke run's models and files."""

from __future__ import annotations

import filecmp
import os
import re
import subprocess
import sys

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import ROOT, SHARED_DATA, loop_sequence, snakemake

from synthloc import cli
from synthloc import config as slconfig
from synthloc.plan import Plan
from synthloc.schema import block_schema

FR1 = {"dataset": "tum", "name": "fr1_desk", "format": "tum", "path": "tum/fr1_desk_9frames", "stride": 1}
SMOKE = slconfig.load(ROOT / "config" / "config.yaml", overlays=(ROOT / "config" / "smoke.yaml",))
SMOKE_PLAN = Plan(SMOKE, ROOT)


def run_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    """`python -m synthloc ARGS` in a subprocess (the package from this checkout)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "synthloc", *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True
    )


def ok(p: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert p.returncode == 0, p.stderr[-3000:]
    return p


def main_in(cwd, *args) -> None:
    """`synthloc ARGS` in this process (no interpreter start-up), run from `cwd`; it must succeed."""
    here = os.getcwd()
    os.chdir(cwd)
    try:
        assert cli.main([str(a) for a in args]) == 0
    finally:
        os.chdir(here)


def same_file(a, b) -> bool:
    return filecmp.cmp(a, b, shallow=False)


# -- the command line itself ----------------------------------------------------------------------------------
STAGES = {
    "import": ["--format", "--stride", "--camera", "--depth-scale", "--undistort", "--label", "--median-depth-m"],
    "overlap": ["--eps", "--max-depth", "--method", "--stride", "--voxel-fraction", "--max-frames-without-points"],
    "hha": ["--camera", "--fx", "--cy", "--depth-scale", "--pattern", "--gravity", "--size"],
    "descriptors": ["--depth-model", "--rgb-model", "--untrained-model", "--layer", "--l2-normalise", "--device"],
    "evaluate": ["--overlap", "--descriptors", "--score", "--gap-json", "--revisit-gap-s", "--n-bootstrap", "--seed"],
    "relocalise": ["--model", "--max-test-frames", "--device", "--threads"],
    "scan": ["--out", "--icp-voxels", "--candidate-yaws", "--threshold-folds", "--inlier-distance", "--threads"],
    "scan-tune": [
        "--out",
        "--grid",
        "--tune-folds",
        "--tune-withhold-deg",
        "--candidate-yaws",
        "--refine-top",
        "--threads",
    ],
    "scan-finetune": ["--out", "--net", "--finetune", "--threads"],
    "stage": ["--list", "--describe", "--input", "--output", "--set", "--config", "--threads"],
}


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_help_lists_inputs_outputs_and_options(stage, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([stage, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "input" in text and "output" in text
    for flag in STAGES[stage]:
        assert flag in text, f"{stage} --help lacks {flag}"


def test_option_defaults_come_from_the_schema(capsys):
    """The help shows the schema's default of every overlap key; a changed schema would change it."""
    with pytest.raises(SystemExit):
        cli.main(["overlap", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for key, sub in block_schema("overlap")["properties"].items():
        flag = "--" + key.replace("_", "-")
        assert re.search(re.escape(flag) + r" \S+ .*?\(default: " + re.escape(str(sub["default"])) + r"\)", text), key


def test_every_stage_is_a_subcommand_and_the_console_script_is_declared():
    import tomllib

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "stage")
    assert set(sub.choices) == set(STAGES)
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"synthloc": "synthloc.cli:main"}


def exit_of(args) -> tuple[int, str]:
    """(exit status, stderr) of `synthloc ARGS` run in this process."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = cli.main(args)
        except SystemExit as e:
            rc = e.code
    return rc, err.getvalue().strip()


@pytest.mark.parametrize(
    "args, code, words",
    [
        (["overlap", "SEQ", "OUT", "--eps", "-1"], 1, ["--eps", "config key overlap.eps", "> 0"]),
        (["overlap", "SEQ", "OUT", "--eps", "abc"], 2, ["--eps", "invalid float"]),
        (["overlap", "SEQ", "OUT", "--method", "slow"], 2, ["--method", "invalid choice"]),
        (["overlap", "/no/such/folder", "OUT"], 1, ["/no/such/folder", "not found"]),
        (["import", "SRC", "OUT"], 2, ["--format"]),
        (["import", "/no/such/folder", "OUT", "--format", "tum"], 1, ["/no/such/folder"]),
        (["import", "{tmp}", "OUT", "--format", "tum", "--stride", "0"], 1, ["--stride", "datasets.stride", ">= 1"]),
        (["hha", "SEQ", "OUT", "--fx", "500"], 1, ["--fx --fy --cx --cy"]),
        (["evaluate", "OUT", "--overlap", "{tmp}/O.npy", "--score", "noequals"], 1, ["--score", "NAME=FILE"]),
        (["evaluate", "OUT", "--overlap", "{tmp}/O.npy", "--key", "a", "--key", "b"], 1, ["--key", "2 times"]),
        (["relocalise", "SEQ", "OUT"], 2, ["--model"]),
        (["descriptors", "SEQ", "OUT", "--depth-model", "m.pt", "--layer", "fc9"], 2, ["--layer"]),
        (["nosuchstage"], 2, ["invalid choice"]),
    ],
)
def test_a_bad_argument_is_one_line_and_a_nonzero_exit(args, code, words, tmp_path):
    np.save(tmp_path / "O.npy", np.eye(3, dtype=np.float32))
    rc, err = exit_of([a.replace("{tmp}", str(tmp_path)) for a in args])
    assert rc == code, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith("synthloc") and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_a_bad_argument_in_a_real_process_exits_without_traceback(tmp_path):
    p = run_cli("overlap", tmp_path / "missing", tmp_path / "out")
    assert p.returncode == 1 and p.stderr.strip().count("\n") == 0 and "Traceback" not in p.stderr
    assert "sequence folder not found" in p.stderr


# -- geometry: byte-identical to a small workflow run -------------------------------------------------------------
@pytest.fixture(scope="module")
def fr1_workflow(tmp_path_factory):
    """The workflow's import, overlap and HHA frames of the 9-frame TUM sample (default config plus its entry)."""
    tmp = tmp_path_factory.mktemp("fr1_workflow")
    cfg = tmp / "fr1.yaml"
    cfg.write_text(yaml.safe_dump({"data_root": str(SHARED_DATA), "datasets": [{**FR1, "roles": ["evaluation"]}]}))
    targets = [f"results/overlap/tum/fr1_desk/{f}" for f in ("overlap.npy", "pairs.parquet", "overlap.png")]
    targets += ["results/shards/frames/tum/fr1_desk/hha.npy"]
    snakemake(tmp, *targets, "--cores", "2", configfile=cfg, timeout=600)
    return tmp


def test_import_is_byte_identical_to_the_rule(fr1_workflow, tmp_path):
    out = tmp_path / "fr1"
    args = ["--format", "tum", "--stride", 1, "--label", FR1["path"]]
    main_in(tmp_path, "import", SHARED_DATA / FR1["path"], out, *args)
    ref = fr1_workflow / "results" / "datasets" / "tum" / "fr1_desk"
    files = sorted(p.relative_to(ref) for p in ref.rglob("*") if p.is_file() and p.name != ".snakemake_timestamp")
    assert len(files) == 9 * 2 + 6  # depth, rgb; rgb/depth/associations/groundtruth lists, camera.yaml, import.yaml
    assert sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file()) == files
    for f in files:
        assert same_file(out / f, ref / f), f


def test_overlap_and_hha_are_byte_identical_to_the_rules(fr1_workflow, tmp_path):
    seq = "results/datasets/tum/fr1_desk"  # relative, as the rules see it (hha.json records it)
    main_in(fr1_workflow, "overlap", seq, tmp_path / "ov")
    for f in ("overlap.npy", "pairs.parquet", "overlap.png"):
        assert same_file(tmp_path / "ov" / f, fr1_workflow / "results/overlap/tum/fr1_desk" / f), f
    size = slconfig.load(ROOT / "config" / "config.yaml")["siamese"]["input_size"]
    main_in(fr1_workflow, "hha", seq, tmp_path / "hha", "--size", size)
    ref = fr1_workflow / "results/shards/frames/tum/fr1_desk"
    assert same_file(tmp_path / "hha" / "hha.npy", ref / "hha.npy")
    assert same_file(tmp_path / "hha" / "hha.json", ref / "hha.json")
    frames = np.load(ref / "hha.npy")
    pngs = sorted((tmp_path / "hha").glob("*.png"))
    assert len(pngs) == 9 and frames.shape == (9, size, size, 3)
    assert np.array_equal(cv2.imread(str(pngs[0]))[..., ::-1], frames[0])  # PNGs of the same arrays, RGB order
    # a different setting changes the answer: the options reach the function
    main_in(fr1_workflow, "overlap", seq, tmp_path / "ov2", "--eps", 0.02)
    O1, O2 = np.load(tmp_path / "ov" / "overlap.npy"), np.load(tmp_path / "ov2" / "overlap.npy")
    assert (O2[np.triu_indices(9, 1)] < O1[np.triu_indices(9, 1)]).all()


def test_stage_runs_a_rules_own_entry_byte_for_byte(fr1_workflow, tmp_path, capsys):
    """`synthloc stage RULE` calls the entry the rule's script calls: the same files, byte for byte; a different
    conf value reaches the function; a missing output or an unknown name is one line naming it."""
    seq = "results/datasets/tum/fr1_desk"
    cfg = [ROOT / "config" / "config.yaml", fr1_workflow / "fr1.yaml"]
    ov = slconfig.load(cfg[0], (cfg[1],))["overlap"]
    outs = [f"--output={k}={tmp_path / 'ov' / f}" for k, f in (("overlap", "overlap.npy"), ("pairs", "pairs.parquet"))]
    sets = [f"--set={k}={ov[k]}" for k in ("stride", "max_depth", "eps", "method", "voxel_fraction")]
    args = ["stage", "compute_overlap", f"--input=seq={seq}", *outs, f"--output=plot={tmp_path / 'ov' / 'overlap.png'}"]
    args += [*sets, "--set=dataset=tum", "--set=sequence=fr1_desk", "--config", *cfg]
    main_in(fr1_workflow, *args)
    for f in ("overlap.npy", "pairs.parquet", "overlap.png"):
        assert same_file(tmp_path / "ov" / f, fr1_workflow / "results/overlap/tum/fr1_desk" / f), f
    size = slconfig.load(cfg[0], (cfg[1],))["siamese"]["input_size"]
    frames = [f"--output=frames={tmp_path / 'f' / 'hha.npy'}", f"--output=info={tmp_path / 'f' / 'hha.json'}"]
    main_in(
        fr1_workflow,
        "stage",
        "encode_frames",
        f"--input=seq={seq}",
        *frames,
        "--set=modality=hha",
        f"--set=size={size}",
    )
    for f in ("hha.npy", "hha.json"):
        assert same_file(tmp_path / "f" / f, fr1_workflow / "results/shards/frames/tum/fr1_desk" / f), f
    main_in(fr1_workflow, *[str(a).replace("eps=0.075", "eps=0.02").replace("/ov/", "/ov2/") for a in args])
    O1, O2 = np.load(tmp_path / "ov" / "overlap.npy"), np.load(tmp_path / "ov2" / "overlap.npy")
    assert (O2[np.triu_indices(9, 1)] < O1[np.triu_indices(9, 1)]).all()
    code, err = exit_of(["stage", "compute_overlap", f"--input=seq={seq}", *sets])
    assert code == 1 and "give dataset, overlap, pairs, plot, sequence" in err and len(err.strip().splitlines()) == 1
    code, err = exit_of(["stage", "compute_overlap", "--set=nonsense=1"])
    assert code == 1 and "['nonsense'] are not read by its entry" in err
    code, err = exit_of(["stage", "no_such_rule"])
    assert code == 1 and "no rule 'no_such_rule'" in err
    assert cli.main(["stage", "compute_overlap", "--describe"]) == 0
    text = capsys.readouterr().out
    assert "synthloc.overlap.main" in text and "outputs: overlap, pairs, plot" in text


def test_hha_of_a_plain_depth_folder_matches_the_reference(tmp_path):
    """The golden image of the HHA design note (D = RD = 0.png, NYU camera, 1/10000 m; MATLAB principal point)."""
    folder = tmp_path / "depth"
    folder.mkdir()
    (folder / "0.png").write_bytes((SHARED_DATA / "hha" / "0.png").read_bytes())
    cam = ["--fx", 518.85790117450188, "--fy", 519.46961112127485, "--cx", 324.58244941119034]
    main_in(tmp_path, "hha", folder, tmp_path / "out", *cam, "--cy", 252.73616633400465, "--depth-scale", 10000)
    got = cv2.imread(str(tmp_path / "out" / "0.png"))[..., ::-1].astype(int)
    ref = cv2.imread(str(SHARED_DATA / "hha" / "hha_complete.png"))[..., ::-1].astype(int)
    assert got.shape == ref.shape == (480, 640, 3)
    assert (np.abs(got - ref) <= 1).mean() > 0.99
    main_in(tmp_path, "hha", folder, tmp_path / "wrong", *cam, "--cy", 252.7, "--depth-scale", 1000)  # 10x too far
    wrong = cv2.imread(str(tmp_path / "wrong" / "0.png"))[..., ::-1].astype(int)
    assert (np.abs(wrong - ref) <= 1).mean() < 0.5


def test_readme_one_stage_commands_work_from_the_project_root(tmp_path):
    """The README's worked commands, run in a project root whose ../shared/data is the shared samples."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Use one stage on your data", 1)[1].split("\n## ", 1)[0]
    commands = [line.split()[1:] for line in section.splitlines() if line.startswith(".venv/bin/synthloc ")]
    assert [c[0] for c in commands] == ["import", "overlap", "hha"]
    root = tmp_path / "project"
    root.mkdir()
    (tmp_path / "shared").symlink_to(SHARED_DATA.parent)
    for c in commands:
        main_in(root, *c)
    O = np.load(root / "results/cli/fr1_desk_overlap/overlap.npy")
    assert O.shape == (9, 9) and np.allclose(np.diag(O), 1) and O[0, 1] > 0.75  # consecutive Kinect frames
    assert len(list((root / "results/cli/fr1_desk_hha").glob("*.png"))) == 9


# -- evaluate: planted scores -----------------------------------------------------------------------------------
def test_evaluate_a_score_matrix_of_your_own(tmp_path):
    """An oracle score (the overlap itself) recognises every place; a random one sits near the floor; a score of
    the wrong size is refused in one line."""
    n = 60
    loop = loop_sequence(n, seed=3)
    np.save(tmp_path / "overlap.npy", loop["overlap"])
    np.save(tmp_path / "oracle.npy", loop["overlap"].astype(np.float64))
    np.save(tmp_path / "random.npy", np.random.default_rng(0).random((n, n)))
    np.save(tmp_path / "depth.npy", loop["depth"])
    pd.DataFrame({"index": range(n), "timestamp": np.arange(n) * 0.5}).to_csv(tmp_path / "frames.csv", index=False)
    common = ["--overlap", tmp_path / "overlap.npy", "--frames", tmp_path / "frames.csv", "--key", "loop/seq"]
    common += ["--revisit-gap-s", "3", "--n-bootstrap", "20"]
    rc = cli.main(
        ["evaluate", str(tmp_path / "out"), *map(str, common), "--score", f"Oracle={tmp_path / 'oracle.npy'}"]
        + ["--score", f"Random={tmp_path / 'random.npy'}", "--descriptor", f"Mine={tmp_path / 'depth.npy'}"]
    )
    assert rc == 0
    fs = pd.read_csv(tmp_path / "out" / "fscores.csv")
    assert set(fs["method"]) == {"Oracle", "Random", "Mine", "Time"}
    best = fs.set_index(["protocol", "method"])["best_f1"]
    floor = fs.set_index(["protocol", "method"])["floor_f1"]
    for protocol in ("revisit", "all_pairs"):
        assert best[protocol, "Oracle"] == pytest.approx(1.0)
        assert best[protocol, "Random"] < floor[protocol, "Random"] + 0.1
        assert best[protocol, "Mine"] > best[protocol, "Random"] + 0.2
    assert (tmp_path / "out" / "fig2.png").stat().st_size > 1000
    np.save(tmp_path / "small.npy", np.zeros((n - 1, n - 1)))
    rc = cli.main(["evaluate", str(tmp_path / "bad"), *map(str, common), "--score", f"S={tmp_path / 'small.npy'}"])
    assert rc == 1 and not (tmp_path / "bad" / "fscores.csv").exists()


# -- learned stages: the smoke run's models and files --------------------------------------------------------------
@pytest.mark.workflow
def test_descriptors_match_the_workflow(smoke_run, tmp_path):
    key = SMOKE_PLAN.sequences("evaluation")[0]
    seq = SMOKE_PLAN.seq_dir(key.dataset, key.sequence, "results")
    m = "results/models"
    args = ["--depth-model", f"{m}/siamese/depth/model.pt", "--rgb-model", f"{m}/siamese/rgb/model.pt"]
    args += ["--untrained-model", f"{m}/siamese/depth/init.pt", "--bow-vocabulary", f"{m}/bow/vocabulary.npz"]
    ok(run_cli("descriptors", seq, tmp_path / "d", *args, "--key", key.id, "--threads", 2, cwd=smoke_run))
    ref = smoke_run / "results" / "descriptors" / key.id
    for stem in ("depth", "intensity", "thumbnail", "hha_thumbnail", "depth_untrained", "orb_bow"):
        a, b = np.load(tmp_path / "d" / f"{stem}.npy"), np.load(ref / f"{stem}.npy")
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-5), stem
    assert same_file(tmp_path / "d" / "frames.csv", ref / "frames.csv")
    hha = f"results/shards/frames/{key.id}/hha.npy"
    assert same_file(tmp_path / "d" / "frames" / "hha.npy", smoke_run / hha)  # encoded as encode_frames does


@pytest.mark.workflow
def test_evaluate_reproduces_the_workflow_tables(smoke_run, tmp_path):
    args = []
    for k in SMOKE_PLAN.descriptor_sequences():
        args += ["--overlap", f"results/overlap/{k.id}/overlap.npy", "--descriptors", f"results/descriptors/{k.id}"]
        args += ["--seq", SMOKE_PLAN.seq_dir(k.dataset, k.sequence, "results"), "--key", k.id]
        args += ["--role", SMOKE_PLAN.eval_role(k.id), "--kind", SMOKE_PLAN.kind_of(k)]
    args += ["--gap-json", "results/eval/revisit_gap.json", "--models", "results/joint/models.json"]
    ok(run_cli("evaluate", tmp_path / "e", *args, "--seed", SMOKE["seed"], cwd=smoke_run))
    for f in ("fscores.csv", "differences.csv", "summary.csv", "gap_curve.csv", "pr_curves.csv", "fig2.png"):
        assert same_file(tmp_path / "e" / f, smoke_run / "results" / "eval" / f), f
    ok(run_cli("evaluate", tmp_path / "s", *args, "--seed", SMOKE["seed"] + 1, cwd=smoke_run))
    assert not same_file(tmp_path / "s" / "fscores.csv", smoke_run / "results" / "eval" / "fscores.csv")


@pytest.mark.workflow
def test_relocalise_writes_the_workflow_predictions(smoke_run, tmp_path):
    room, splits = next(iter(SMOKE_PLAN.posenet_rooms("results").items()))
    pn = smoke_run / "results" / "posenet" / room
    threads = SMOKE["posenet"]["threads"] or 1  # the rule's: one thread a job by default
    model = pn / "jet" / "model.pt"
    test = splits["tests"]["interpolation"]  # one of the room's test sets
    ok(run_cli("relocalise", *test, tmp_path / "r", "--model", model, "--threads", threads, cwd=smoke_run))
    assert same_file(tmp_path / "r" / "frames" / "test_jet.npy", pn / "frames" / "interpolation_jet.npy")
    assert same_file(tmp_path / "r" / "jet" / "predictions.txt", pn / "jet" / "interpolation" / "predictions.txt")
    from evo.tools import file_interface

    est = file_interface.read_tum_trajectory_file(str(tmp_path / "r" / "jet" / "predictions.txt"))
    gt = file_interface.read_tum_trajectory_file(str(tmp_path / "r" / "groundtruth_test.txt"))
    n = len(pd.read_csv(pn / "frames" / "interpolation_jet.tsv", sep="\t"))
    assert est.num_poses == gt.num_poses == n and np.array_equal(est.timestamps, gt.timestamps)
