"""Config errors are one readable line: the key, the value, what was expected and the file that set it."""

import pytest
import yaml
from conftest import ROOT, snakemake_with

from synthloc import config
from synthloc.utils import SynthlocError

DEFAULT = ROOT / "config" / "config.yaml"


def check(tmp_path, text: str, name: str = "mine.yaml") -> str:
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(SynthlocError) as e:
        config.load(DEFAULT, (ROOT / "config" / "smoke.yaml", f))
    return str(e.value)


def test_a_wrong_type_names_key_value_expectation_and_file(tmp_path):
    msg = check(tmp_path, "overlap:\n  eps: big\n")
    assert (
        msg == f"config key overlap.eps: got 'big', expected a value of type number (set in {tmp_path / 'mine.yaml'})"
    )


def test_a_range_error_says_the_bound(tmp_path):
    msg = check(tmp_path, "siamese:\n  iterations: 0\n")
    assert "config key siamese.iterations: got 0, expected a number >= 1" in msg and "mine.yaml" in msg


def test_an_unknown_key_lists_the_known_ones_and_names_the_file(tmp_path):
    msg = check(tmp_path, "overlap:\n  epss: 0.1\n")
    assert msg.startswith("config key overlap: unknown key 'epss' (known: eps, max_depth, method,")
    assert msg.endswith(f"(set in {tmp_path / 'mine.yaml'})") and "\n" not in msg


def test_the_file_that_set_a_key_is_the_one_named(tmp_path):
    """smoke.yaml sets siamese.iterations; an overlay setting only another key is not blamed for it."""
    f = tmp_path / "other.yaml"
    f.write_text("seed: 3\n")
    cfg = config.read_file(ROOT / "config" / "smoke.yaml")
    cfg["siamese"]["iterations"] = -5
    bad = tmp_path / "smoke_bad.yaml"
    bad.write_text(yaml.safe_dump(cfg))
    with pytest.raises(SynthlocError, match=r"siamese\.iterations: got -5.*\(set in .*smoke_bad\.yaml\)"):
        config.load(DEFAULT, (bad, f))


def test_yaml_slips_name_the_file_and_line(tmp_path):
    f = tmp_path / "tag.yaml"
    f.write_text("seed: 1\noverlap: !!python/object:os.system x\n")
    with pytest.raises(SynthlocError, match=r"tag\.yaml line 2: .*YAML tags .* not allowed"):
        config.read_file(f)
    f.write_text("seed: 1\n  overlap: [\n")
    with pytest.raises(SynthlocError, match=r"tag\.yaml line \d+: not a valid YAML config"):
        config.read_file(f)
    f.write_text("- a\n- b\n")
    with pytest.raises(SynthlocError, match="must be a mapping"):
        config.read_file(f)


def test_check_command(tmp_path, capsys):
    assert config.main(["check", str(ROOT / "config" / "smoke.yaml")]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("overlap:\n  eps: big\n")
    assert config.main(["check", str(bad)]) == 1
    assert "config key overlap.eps: got 'big'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, expected",
    [
        ("overlap:\n  eps: big\n", "config key overlap.eps: got 'big', expected a value of type number"),
        ("overlapp: {}\n", "config: unknown key 'overlapp'"),
    ],
)
def test_the_workflow_prints_one_line_not_the_schema(tmp_path, text, expected):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    p = snakemake_with(tmp_path, f, "-n", "--cores", "1", "all")
    out = p.stdout + p.stderr
    assert p.returncode != 0 and f"synthloc: invalid configuration: {expected}" in out and str(f) in out
    assert len(out.splitlines()) < 10, out[-3000:]  # Snakemake's own validation printed the schema (~2,400 lines)
