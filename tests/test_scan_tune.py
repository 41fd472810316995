"""synthloc scan-tune (synthloc.scan.tune): the scan's retrieval and ranking settings chosen on the mapping frames by
leave-block-out. A setting that cannot reach turned frames (one candidate, no turns) is not chosen though it is
cheaper; the selection rule on planted tables; the CLI's files; bad input in one line naming the key."""

import json

import numpy as np
import pandas as pd
import pytest
from helpers.scan import BLOCK, ROOM_A, Frames, write_folder

from synthloc.geometry import look_at
from synthloc.scan.retrieval import Database
from synthloc.scan.tune import GRID, TUNED, choose, fold_blocks, read_grid, setting_blocks, withheld, withhold_angles
from synthloc.schema import complete
from synthloc.utils import SynthlocError

CENTRE = (2.2, 1.9)
OPTIONS = {k: BLOCK[k] for k in ("map_voxel", "map_truncation", "map_points", "min_points", "n_bootstrap")}
OPTIONS.update(query_stride=1, render_stride=2, block_s=0.3)  # 1-frame blocks: 18 frames give 18 blocks
WRONG = {"name": "wrong", "candidates": 1, "candidate_yaws": [0], "refine_top": 1}
RIGHT = {"name": "right", "candidates": 12, "candidate_yaws": [-80, -60, -40, -20, 0, 20, 40, 60, 80]}
RIGHT.update(refine_top=4, render_stride=1)  # dearer than WRONG: its renders at every pixel, four ICP runs


def turned_passes(n: int = 6, turns=(0, 40, 80), radius: float = 0.5, height: float = 1.3) -> np.ndarray:
    """Three passes round room A's centre, each at the same n camera centres and looking outwards (level cameras),
    pass p turned by turns[p] deg about the vertical: a held-out pass's frames stand where the other passes stood
    but look 40 or 80 deg away (and 20 deg or more from every other mapped view), beyond ICP's basin unless a
    candidate is turned."""
    out = []
    a = 2 * np.pi * np.arange(n) / n
    pos = np.stack([CENTRE[0] + radius * np.cos(a), CENTRE[1] + radius * np.sin(a), np.full(n, height)], axis=1)
    for turn in turns:
        h = a + np.radians(turn)
        out.append(look_at(pos, pos + np.stack([np.cos(h), np.sin(h), np.zeros(n)], axis=1)))
    return np.concatenate(out)


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """The CLI on a TUM folder of the three passes with the grid [WRONG, RIGHT]: its output folder."""
    import yaml

    from synthloc.cli import main

    root = tmp_path_factory.mktemp("tune")
    map_dir = write_folder(root / "map", Frames(ROOM_A, turned_passes()))
    opts = [x for k, v in OPTIONS.items() for x in (f"--{k.replace('_', '-')}", str(v))]
    opts += ["--descriptor", "depth_thumbnail", "--views", "{enabled: false}"]  # the database as the test was built
    grid = yaml.safe_dump([WRONG, RIGHT], default_flow_style=True)
    assert main(["scan-tune", str(map_dir), "--out", str(root / "out"), "--grid", grid, *opts, "--threads", "1"]) == 0
    return root / "out", map_dir


def test_a_setting_that_cannot_reach_turned_frames_is_not_chosen(tuned):
    """WRONG (one candidate, never turned) is the cheaper setting but decidedly worse on the held-out passes, so the
    rule passes it over; RIGHT relocalises nearly every held-out frame within 5 cm / 5 deg."""
    out, _ = tuned
    table = pd.read_csv(out / "tune.csv").set_index("setting")
    assert list(table.index) == ["wrong", "right"] and (table["n_frames"] == 18).all()
    assert table.loc["right", "within_5cm_5deg"] >= 0.9
    assert table.loc["wrong", "within_5cm_5deg"] <= table.loc["right", "within_5cm_5deg"] - 0.3
    assert table.loc["wrong", "diff_high"] < 0  # the paired interval excludes "as good as the best"
    assert table.loc["wrong", "cpu_s_per_frame"] < table.loc["right", "cpu_s_per_frame"]
    assert table.loc["right", "chosen"] and table.loc["right", "best"] and not table.loc["wrong", "chosen"]
    lo, p, hi = (table.loc["right", f"within_5cm_5deg{s}"] for s in ("_low", "", "_high"))
    assert lo <= p <= hi


def test_the_files_say_what_was_chosen_on_what(tuned):
    """choice.json: the chosen setting's six values, the rule, 3 folds of consecutive frames covering every mapping
    frame once, the command; frames.csv: one row per setting and mapping frame."""
    out, map_dir = tuned
    choice = json.loads((out / "choice.json").read_text())
    assert choice["chosen"]["setting"] == "right" and set(TUNED) <= set(choice["chosen"])
    assert choice["chosen"]["candidate_yaws"] == RIGHT["candidate_yaws"] and choice["chosen"]["candidates"] == 12
    assert choice["tune_folds"] == 3 and choice["bootstrap"]["folds"] == [[0, 5], [6, 11], [12, 17]]
    assert "cheapest" in choice["rule"] and "mapping frames" in choice["data"]
    assert choice["command"].startswith(f"synthloc scan-tune {map_dir} --out ")
    frames = pd.read_csv(out / "frames.csv")
    assert len(frames) == 36 and sorted(frames["fold"].unique()) == [0, 1, 2]
    # the later-pass proxy: one angle a frame from the default range, the same for both settings (paired)
    assert choice["withhold"]["range_deg"] == [3.0, 65.0]
    a = frames.pivot(index="timestamp", columns="setting", values="withhold_deg")
    assert (a["wrong"] == a["right"]).all() and a["wrong"].between(3, 65).all()
    assert (frames["n_withheld"] >= 0).all() and frames["n_withheld"].max() > 0


def yawed(yaws_deg, ts=None) -> np.ndarray:
    """Cameras at the origin turned by each yaw (deg) about the vertical, level."""
    a = np.radians(np.asarray(yaws_deg, np.float64))
    pos = np.zeros((len(a), 3))
    return look_at(pos, np.stack([np.cos(a), np.sin(a), np.zeros(len(a))], axis=1))


def test_the_later_pass_proxy_withholds_frames_turned_less_than_its_angle_and_their_views():
    """Four mapping frames turned 0, 10, 30 and 90 deg, and a view rendered from each of the first two (a view
    carries its frame's timestamp): a held-out frame at 0 deg with angle 20 loses frames 0 and 10 and both views,
    keeps 30 and 90; angle 0 withholds nothing; an angle that would withhold everything withholds nothing."""
    rest = yawed([0, 10, 30, 90])
    ts = np.array([1.0, 2.0, 3.0, 4.0])
    db = Database(
        np.zeros((6, 2), np.float32),
        np.concatenate([rest, yawed([45, -45])]),
        np.concatenate([ts, [1.0, 2.0]]),
        np.array(["real"] * 4 + ["render"] * 2),
    )
    held = yawed([0])[0]
    mask, n = withheld(db, rest, ts, held, 20.0)
    assert n == 2 and mask.tolist() == [True, True, False, False, True, True]
    assert withheld(db, rest, ts, held, 0.0) == (None, 0)
    assert withheld(db, rest, ts, held, 179.0) == (None, 0)


def test_the_withholding_angles_are_seeded_and_in_range():
    base = complete({}, "scan")
    a = withhold_angles(200, base)
    assert np.array_equal(a, withhold_angles(200, base)) and a.min() >= 3 and a.max() <= 65
    assert not np.array_equal(a, withhold_angles(200, {**base, "seed": 1}))
    assert not withhold_angles(5, {**base, "tune_withhold_deg": [0, 0]}).any()
    with pytest.raises(SynthlocError, match=r"config key scan\.tune_withhold_deg: \[10, 5\] is no range"):
        withhold_angles(5, {**base, "tune_withhold_deg": [10, 5]})


def row(share, diff_high, cost, median_t=0.02):
    return {"within_5cm_5deg": share, "diff_high": diff_high, "cpu_s_per_frame": cost, "median_t_m": median_t}


@pytest.mark.parametrize(
    "rows, best, chosen",
    [
        # the cheapest setting whose paired interval reaches 0 wins over the best and a cheaper, decidedly worse one
        ([row(0.80, 0.0, 4.0), row(0.74, 0.02, 2.0), row(0.50, -0.1, 1.0)], 0, 1),
        # a cheap setting without an interval (NaN) does not qualify: only the best does then
        ([row(0.80, 0.0, 4.0), row(0.79, np.nan, 1.0)], 0, 0),
        # equal shares: the best has the lower median; equal costs: the higher share is chosen
        ([row(0.80, 0.0, 4.0, 0.03), row(0.80, 0.0, 5.0, 0.02), row(0.70, 0.01, 4.0)], 1, 0),
        # the best itself is always eligible, whatever its own diff column says
        ([row(0.60, -1.0, 3.0), row(0.90, np.nan, 9.0)], 1, 1),
    ],
    ids=["cheapest_not_worse", "no_interval", "ties", "best_alone"],
)
def test_selection_rule_on_planted_tables(rows, best, chosen):
    assert choose(rows) == (best, chosen)


def test_the_study_grid_holds_the_settings_before_and_after_the_tuning_on_queries():
    names = [s["name"] for s in GRID]
    assert {"current", "pre-tuning"} <= set(names) and len(names) == len(set(names))
    assert all(set(TUNED) <= set(s) for s in GRID)  # explicit values: the table does not follow the defaults
    assert len(setting_blocks(complete({}, "scan"), None)) == len(GRID)


@pytest.mark.parametrize(
    "grid, words",
    [
        ([], "expected a non-empty list of settings"),
        ("[]", "expected a non-empty list of settings"),
        ([{"name": "a", "map_voxel": 0.01}], "scan-tune grid setting a: unknown key 'map_voxel'"),
        ([{"name": "a", "candidates": 0}], "scan-tune grid setting a: config key scan.candidates"),
        ([{"name": "a"}, {"name": "a"}], "setting name a given twice"),
        ("[oops", "--grid: not YAML"),
    ],
    ids=["empty", "empty_yaml", "unknown_key", "bad_value", "duplicate", "not_yaml"],
)
def test_a_bad_grid_is_one_line_naming_the_key(grid, words):
    with pytest.raises(SynthlocError) as e:
        setting_blocks(complete({}, "scan"), grid)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_too_few_frames_for_the_folds_names_the_key():
    with pytest.raises(SynthlocError, match=r"5 mapping frames are too few for config key scan\.tune_folds = 3"):
        fold_blocks(5, 3)
    assert [len(b) for b in fold_blocks(7, 3)] == [3, 2, 2]
    assert read_grid([{"candidates": 3}])[0]["name"] == "setting0"


@pytest.mark.parametrize("bad", ["empty_grid", "unknown_key", "few_frames", "folds_1"])
def test_scan_tune_cli_bad_input_is_one_line(tuned, tmp_path, capsys, bad):
    """On the command line the same errors end in one line on stderr, exit status 1, and nothing written."""
    from synthloc.cli import main

    _, map_dir = tuned
    args = ["scan-tune", str(map_dir), "--out", str(tmp_path / "o"), "--threads", "1"]
    want = {
        "empty_grid": "expected a non-empty list",
        "unknown_key": "unknown key 'icp_voxels'",
        "few_frames": "18 mapping frames are too few for config key scan.tune_folds = 10",
        "folds_1": "--tune-folds (config key scan.tune_folds)",
    }[bad]
    extra = {
        "empty_grid": ["--grid", "[]"],
        "unknown_key": ["--grid", "[{icp_voxels: [0.1]}]"],
        "few_frames": ["--tune-folds", "10"],
        "folds_1": ["--tune-folds", "1"],
    }[bad]
    assert main(args + extra) == 1
    err = capsys.readouterr().err.strip()
    assert want in err and len(err.splitlines()) == 1 and err.startswith("synthloc scan-tune: error:")
    assert not (tmp_path / "o").exists()


def test_the_report_says_the_defaults_came_from_the_mapping_frames():
    """The report's scan section: chosen on the mapping frames by leave-block-out, with the command; a run that sets
    a tuned key itself is told apart (the default config sets none, the smoke config several)."""
    from synthloc.report.scan import tuned_sentence

    text = tuned_sentence(complete({}, "scan"))
    assert "mapping frames" in text and "leave-block-out" in text and "synthloc scan-tune" in text
    assert "never on query frames" in text and "tuned on" not in text and "This run sets" not in text
    assert "This run sets candidates, refine_top itself" in tuned_sentence({"candidates": 5, "refine_top": 2})
