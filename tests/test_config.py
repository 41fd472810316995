"""Config validation: schema types and defaults, roles, names, and the derived plan."""

import copy
from pathlib import Path

import pytest
import yaml

from synthloc import config
from synthloc.plan import ROLES, Plan
from synthloc.utils import SynthlocError

ROOT = Path(__file__).resolve().parents[1]


def base():
    return yaml.safe_load((ROOT / "config" / "smoke.yaml").read_text())


@pytest.mark.parametrize("name", ["config.yaml", "smoke.yaml", "paper.yaml"])
def test_shipped_configs_validate(name):
    c = config.load(ROOT / "config" / name)
    plan = Plan(c)
    assert plan.trajectories and set(plan.role_of.values()) <= set(ROLES)
    assert all(plan.role_of[t] for t in plan.trajectories)


def test_defaults_are_filled():
    c = base()
    c["siamese"].pop("positive_overlap", None)  # smoke lowers T for its 30-frame trajectories
    c.pop("overlap", None)
    c = config.validate(c)
    assert c["overlap"]["eps"] == 0.075 and c["overlap"]["stride"] == 4
    assert c["eval"]["positive_overlap"] == 0.3
    assert c["siamese"]["positive_overlap"] == 0.75


def test_paper_config_has_134_trajectories_of_3000_poses():
    c = config.load(ROOT / "config" / "paper.yaml")
    plan = Plan(c)
    assert len(plan.sequences("siamese_train", "siamese_val", "calibration", "evaluation")) == 134
    assert c["trajectory"]["n_poses"] == 3000 and c["trajectory"]["keep_every"] == 10
    assert c["siamese"]["input_size"] == 227 and c["siamese"]["iterations"] == 100000


def test_type_error_names_the_key():
    c = base()
    c["overlap"] = {"eps": "big"}
    with pytest.raises(SynthlocError, match=r"overlap\.eps"):
        config.validate(c)


def test_unknown_key_is_rejected():
    c = base()
    c["overlapp"] = {}
    with pytest.raises(SynthlocError, match="overlapp"):
        config.validate(c)


def test_two_roles_rejected():
    c = base()
    c["roles"]["evaluation"] = ["smoke_room/t03", "smoke_room/t00"]
    with pytest.raises(SynthlocError, match="exactly one role"):
        config.validate(c)


def test_a_trajectory_may_have_no_role_but_unknown_ones_are_rejected():
    c = base()
    c["roles"]["evaluation"] = []
    plan = Plan(config.validate(copy.deepcopy(c)))
    assert plan.unassigned == ["smoke_room/t03"] and ("smoke_room", "t03", "on") in plan.renders()
    assert "smoke_room/t03" not in [k.id for k in plan.overlap_sequences()]
    c["roles"]["evaluation"] = ["smoke_room/t09"]
    with pytest.raises(SynthlocError, match="does not exist"):
        config.validate(c)


def test_evaluation_rooms_unseen_by_default():
    c = base()
    c["allow_seen_rooms"] = False
    with pytest.raises(SynthlocError, match="unseen"):
        config.validate(c)


def _default():
    return yaml.safe_load((ROOT / "config" / "config.yaml").read_text())


@pytest.mark.parametrize("name", ["config.yaml", "paper.yaml"])
def test_shipped_validation_rooms_are_unseen_by_training_and_evaluation(name):
    plan = Plan(config.load(ROOT / "config" / name))
    rooms = {
        r: {s for s, _ in plan.with_role(r)} for r in ("siamese_train", "siamese_val", "calibration", "evaluation")
    }
    assert rooms["siamese_val"] and not rooms["siamese_val"] & rooms["siamese_train"]
    assert not (rooms["calibration"] | rooms["evaluation"]) & (rooms["siamese_train"] | rooms["siamese_val"])
    assert not plan.config["allow_seen_rooms"]


def test_a_validation_trajectory_in_a_training_room_is_a_one_line_error():
    c = _default()
    c["roles"]["siamese_train"].remove("office_01/t01")
    c["roles"]["siamese_val"] = ["office_01/t01"]  # office_01/t00 trains
    with pytest.raises(SynthlocError) as e:
        config.validate(copy.deepcopy(c))
    msg = str(e.value)
    assert "\n" not in msg and "roles.siamese_val" in msg and "'office_01'" in msg and "allow_seen_rooms" in msg
    c["allow_seen_rooms"] = True
    assert [k.id for k in Plan(config.validate(c)).siamese_val()] == ["office_01/t01"]


def test_an_evaluation_trajectory_in_the_validation_room_is_an_error():
    c = _default()
    next(s for s in c["scenes"] if s["name"] == "office_03")["trajectories"] = 2  # office_03: t00 validates
    c["roles"]["evaluation"].append("office_03/t01")
    with pytest.raises(
        SynthlocError, match=r"roles\.evaluation: office_03/t01 is in room 'office_03', which Siamese validation"
    ):
        config.validate(copy.deepcopy(c))
    c["allow_seen_rooms"] = True
    config.validate(c)


def test_an_evaluation_trajectory_in_the_calibration_room_is_an_error():
    """The default calibrates in a room of its own; evaluating a second trajectory of that room is refused."""
    c = _default()
    cal_room = c["roles"]["calibration"][0].split("/")[0]
    assert not any(t.startswith(cal_room + "/") for t in c["roles"]["evaluation"])
    next(s for s in c["scenes"] if s["name"] == cal_room)["trajectories"] = 2
    c["roles"]["evaluation"].append(f"{cal_room}/t01")
    with pytest.raises(SynthlocError, match=rf"roles\.evaluation: {cal_room}/t01 is in room '{cal_room}', which calib"):
        config.validate(copy.deepcopy(c))
    c["allow_seen_rooms"] = True
    config.validate(c)


def test_dataset_name_clash_with_scene():
    c = base()
    c["datasets"] = [{"dataset": "smoke_room", "name": "x", "format": "tum", "path": "tum"}]
    with pytest.raises(SynthlocError, match="also a scene name"):
        config.validate(c)


def test_posenet_trajectories_must_be_in_posenet_scene():
    c = base()
    c["scenes"].append({"name": "other", "type": "office", "trajectories": 1})
    c["roles"]["posenet_train"] = ["other/t00"]
    c["roles"]["siamese_train"] = ["smoke_room/t00", "smoke_room/t04"]
    with pytest.raises(SynthlocError, match="PoseNet room"):
        config.validate(c)


def test_plan_lists():
    plan = Plan(config.validate(base()))
    assert ("smoke_room", "t05", "dim") in plan.renders()
    assert ("smoke_room", "t00", "dim") not in plan.renders()
    ids = [k.id for k in plan.eval_sequences()]
    assert ids[:2] == ["smoke_room/t03", "smoke_room/t02"] or set(ids[:2]) == {"smoke_room/t02", "smoke_room/t03"}
    assert "7scenes/redkitchen" in ids
    assert plan.seq_dir("smoke_room", "t03") == "results/render/smoke_room/t03/on"
    assert plan.seq_dir("7scenes", "redkitchen") == "results/datasets/7scenes/redkitchen"
    assert plan.posenet_scene == "smoke_room" and plan.posenet_enabled()


def test_scene_seed_is_stable_and_name_dependent():
    p1 = Plan(config.validate(base()))
    p2 = Plan(config.validate(base()))
    assert p1.scene("smoke_room")["seed"] == p2.scene("smoke_room")["seed"]
    c = base()
    c["scenes"][0]["name"] = "other_room"
    for r, v in c["roles"].items():
        c["roles"][r] = [t.replace("smoke_room", "other_room") for t in v]
    c["posenet"]["scene"] = "other_room"
    assert Plan(config.validate(c)).scene("other_room")["seed"] != p1.scene("smoke_room")["seed"]


KEYWORDS = {
    "$schema",
    "$id",
    "$ref",
    "title",
    "description",
    "type",
    "properties",
    "additionalProperties",
    "required",
    "items",
    "minItems",
    "maxItems",
    "minimum",
    "maximum",
    "exclusiveMinimum",
    "exclusiveMaximum",
    "default",
    "enum",
    "pattern",
    "propertyNames",
    "definitions",
    "$defs",
    "oneOf",
    "anyOf",
    "allOf",
    "const",
    "uniqueItems",
    "examples",
    "minLength",
    "maxLength",
    "not",
    "if",
    "then",
    "else",
    "minProperties",
    "maxProperties",
    "format",
}


def _schemas(node, path="#"):
    """Every subschema of the config schema with its path."""
    yield path, node
    for k in ("properties", "definitions", "$defs"):
        for name, sub in (node.get(k) or {}).items():
            yield from _schemas(sub, f"{path}/{k}/{name}")
    for k in ("items", "additionalProperties", "propertyNames"):
        if isinstance(node.get(k), dict):
            yield from _schemas(node[k], f"{path}/{k}")


def test_schema_is_well_formed_and_every_key_is_described():
    """Catches YAML slips (an unquoted comma in a flow mapping silently makes garbage keys)."""
    schema = yaml.safe_load(config.SCHEMA.read_text())
    for path, node in _schemas(schema):
        unknown = set(node) - KEYWORDS
        assert not unknown, f"{path}: not JSON-schema keywords: {unknown}"
    for name, sub in schema["properties"].items():
        assert "description" in sub or "properties" in sub, f"top-level key {name} has no description"
