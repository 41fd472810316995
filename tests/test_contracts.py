"""The files between stages are read and written only through synthloc.contracts (issue 22 part 2)."""

from __future__ import annotations

import json
import re

import pytest
from conftest import ROOT

from synthloc.contracts import revisit_gap
from synthloc.utils import SynthlocError

CODE = [p for d in ("src", "bench", "workflow") for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".smk")]


def test_the_revisit_gap_file_is_named_only_by_its_contract():
    """A module that spells the file's name parses it by hand (or will): only the contract may."""
    found = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in CODE
        if "contracts" not in p.parts
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"revisit_gap\.json|\"revisit_gap\"\s*/|/ \"revisit_gap", line)
    ]
    assert CODE and not found, f"the revisit gap file named outside synthloc/contracts: {found}"


def test_revisit_gap_round_trip_and_bad_files(tmp_path):
    g = revisit_gap.RevisitGap(
        2.5, "planted", 0.3, [{"sequence": "a/t00", "gap_s": 2.0}, {"sequence": "b", "gap_s": float("nan")}]
    )
    p = tmp_path / "gap.json"
    revisit_gap.write(p, g)
    back = revisit_gap.read(p)
    assert back.gap_s == 2.5 and back.source == "planted" and back.chosen_on() == ["a/t00"]
    assert json.loads(p.read_text())["sequences"][1]["gap_s"] is None  # NaN is not JSON
    for bad, why in (("{", "cannot read"), ('{"gap": 1}', "cannot read"), ('{"gap_s": -1}', ">= 0")):
        p.write_text(bad)
        with pytest.raises(SynthlocError, match=why) as e:
            revisit_gap.gap_s(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(SynthlocError, match="cannot read"):
        revisit_gap.read(tmp_path / "missing.json")
