"""The shared test helpers (tests/helpers/): the tiny Siamese settings follow the schema, and no test file imports
another test file (shared helpers live in tests/helpers/, shared fixtures in tests/conftest.py)."""

from __future__ import annotations

import ast
from pathlib import Path

from helpers.siamese import TINY, TINY_OVERRIDES

from synthloc import siamese
from synthloc.schema import complete

TESTS = Path(__file__).resolve().parent

# the tiny values the Siamese tests rely on (sizes the panorama shards are cut at, iteration counts the logs and
# checkpoints are checked against, the settings test_precision's fp32 checksums were recorded with)
RELIED_ON = dict(
    input_size=48,
    width=0.125,
    embedding_dim=16,
    margin=1.0,
    positive_overlap=0.75,
    iterations=8,
    batch_size=16,
    lr=0.01,
    momentum=0.9,
    weight_decay=5e-4,
    warmup=2,
    lr_steps=[0.75],
    lr_gamma=0.1,
    lrn=True,
    dropout=0.5,
    augment=True,
    checkpoint_every=3,
    keep_checkpoints=2,
    val_every=4,
    val_pairs=60,
    threshold_pairs=60,
    workers=0,
    rgb_iterations=None,
)


def test_tiny_siamese_settings_are_the_schema_block_with_the_tiny_values():
    schema = complete({}, "siamese")
    assert set(TINY) == set(schema)  # every schema key, none of its own
    assert {k: TINY[k] for k in RELIED_ON} == RELIED_ON
    assert {k: v for k, v in TINY.items() if k not in TINY_OVERRIDES} == {
        k: v for k, v in schema.items() if k not in TINY_OVERRIDES
    }
    # the overrides are only what differs from the schema (a key the schema gains, or a default that comes to
    # equal the tiny value, needs no line here)
    assert all(TINY_OVERRIDES[k] != schema[k] for k in TINY_OVERRIDES), TINY_OVERRIDES
    # what the trainer reads: the same settings as the hand-written block the tests had, key for key
    assert siamese.Settings.from_config(TINY) == siamese.Settings.from_config(RELIED_ON)


def imports_of_test_modules(path: Path, root: Path = TESTS) -> list[str]:
    """`file:line: module` for each import of a test module (a dotted name with a test_* part) in the file, at the
    top or inside a function, `import`, `from ... import` or relative."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            names = [base, *(f"{base.rstrip('.')}.{a.name}" if node.module else f"{base}{a.name}" for a in node.names)]
        else:
            continue
        hits = [n for n in names if any(part.startswith("test_") for part in n.split("."))]
        out.update(f"{path.relative_to(root)}:{node.lineno}: {n}" for n in hits)
    return sorted(out)


def test_no_test_file_imports_another_test_file():
    """Importing a test file runs its import-time code and couples the two (and pytest may collect its tests
    twice): what several test files share belongs in tests/helpers/ (or, for fixtures, tests/conftest.py)."""
    files = sorted(p for p in TESTS.rglob("*.py") if "__pycache__" not in p.parts)
    assert TESTS / "test_helpers.py" in files and TESTS / "helpers" / "siamese.py" in files
    found = [hit for p in files for hit in imports_of_test_modules(p)]
    assert not found, "import the shared helper from tests/helpers/ instead:\n" + "\n".join(found)


def test_the_import_check_sees_each_form_of_import(tmp_path):
    f = tmp_path / "test_x.py"
    f.write_text(
        "import test_a\nimport os, test_b as b\nfrom test_c import x\nfrom helpers import test_d\n"
        "from . import test_f\ndef f():\n    from test_e.sub import y\n\n"
        "from helpers.shards import tum_folder\nimport helpers.scan\nimport pytest\n"
    )
    hits = {h.split(": ")[1] for h in imports_of_test_modules(f, tmp_path)}
    assert hits == {".test_f", "helpers.test_d", "test_a", "test_b", "test_c", "test_c.x", "test_e.sub", "test_e.sub.y"}
