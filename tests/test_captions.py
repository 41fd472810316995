"""Report captions show the config values of the run (issue 22 part 6, as the snakemake-workflows catalog's Jinja
captions do): every caption renders against the default, smoke and paper configs with no undefined name."""

from __future__ import annotations

import types

import jinja2
import pytest
from conftest import ROOT

from synthloc import config as slconfig

CAPTIONS = sorted((ROOT / "workflow" / "report").glob("*.rst"))
CONFIGS = {
    "default": lambda: slconfig.load(ROOT / "config" / "config.yaml"),
    "smoke": lambda: slconfig.load(ROOT / "config" / "config.yaml", (ROOT / "config" / "smoke.yaml",)),
    "paper": lambda: slconfig.load(ROOT / "config" / "config.yaml", (ROOT / "config" / "paper.yaml",)),
}


def render(text: str, config: dict, **wildcards) -> str:
    sm = types.SimpleNamespace(config=config, wildcards=types.SimpleNamespace(**wildcards))
    # Snakemake's report renders captions with trim_blocks and lstrip_blocks (a block tag eats its newline)
    env = jinja2.Environment(trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    return env.from_string(text).render(snakemake=sm)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_every_caption_renders_with_the_config_values(name):
    cfg = CONFIGS[name]()
    templated = [p for p in CAPTIONS if "{{" in p.read_text()]
    assert len(templated) >= 18, "captions should show the config values of the run"
    for p in templated:
        for net in ("depth", "rgb"):
            out = render(p.read_text(), cfg, net=net, scan="kitchen")
            assert "{{" not in out and "None" not in out, p.name
    s = cfg["siamese"]
    text = render((ROOT / "workflow" / "report" / "siamese_loss.rst").read_text(), cfg, net="depth", scan="k")
    flat = " ".join(text.split())
    assert f" {s['iterations']} iterations of {s['batch_size']} pairs" in flat and f"{s['loss']} loss" in flat


def test_a_misspelt_key_in_a_caption_is_caught():
    with pytest.raises(jinja2.UndefinedError):
        render('{{ snakemake.config["siamese"]["iteration"] }}', CONFIGS["smoke"]())
