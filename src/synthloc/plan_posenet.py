"""The PoseNet part of the workflow plan (`Plan` inherits it): which rooms PoseNet trains in, on which inputs, and
which test sets each room is scored on.

Kept apart from `plan.py` (which stays under the size rule) because the rooms became a list: `posenet.rooms`
names several synthetic rooms, each with its own test sets and inputs (the default run: the procedural living_00,
tested on its interpolation ring and extrapolation poses, beside the fused 7-Scenes redkitchen, trained on renders
of paths planned in its fused mesh and tested on the real depth of the frames the fusion held out). Without
`posenet.rooms`, `posenet.scene` with `posenet.test_sets` and `posenet.inputs` is the one room, as before.
"""

from __future__ import annotations

from .contracts.posenet import EXTRAPOLATION_TRAJ, RESERVED_SET_NAMES
from .contracts.posenet import NON_TRAINING_KEYS as POSENET_NON_TRAINING_KEYS
from .utils import SynthlocError

POSENET_ROLES = ("posenet_train", "posenet_test")
REAL_SOURCES = ("held_out",)  # test sources of real frames only: no dim colour, colour not registered to depth


class PoseNetPlanning:
    """PoseNet rooms, inputs and test sets from `posenet:` (a mixin of `synthloc.plan.Plan`)."""

    def _posenet_room_entries(self) -> list[dict]:
        """The synthetic PoseNet rooms, [{scene, test_sets, inputs, key}] (key: the config key to name in errors),
        checked against the PoseNet trajectories' scenes. [] when no trajectory has a PoseNet role (PoseNet off:
        the room list of an overlaid default config then names scenes the overlay may not have)."""
        pn = self.config["posenet"]
        pn_trajs = self.with_role(*POSENET_ROLES)
        if pn.get("rooms") is None:
            scene = pn.get("scene")
            if scene is None:
                living = [n for n, s in self.scenes.items() if s.get("type") == "living_room"]
                scene = living[0] if living else (pn_trajs[0][0] if pn_trajs else None)
            entries = [{"scene": scene, "test_sets": pn["test_sets"], "inputs": pn["inputs"], "key": "posenet.scene"}]
        else:
            if pn.get("scene") is not None:
                raise SynthlocError(
                    "config key posenet.scene: give posenet.scene (one room) or posenet.rooms (a list), not both "
                    "(set posenet.rooms: null in an overlay that names posenet.scene)"
                )
            entries = [
                {
                    "scene": r["scene"],
                    "test_sets": r.get("test_sets", pn["test_sets"]),
                    "inputs": r.get("inputs", pn["inputs"]),
                    "key": f"posenet.rooms[{k}]",
                }
                for k, r in enumerate(pn["rooms"])
            ]
        if not pn_trajs:
            return entries if entries[0]["scene"] is not None else []
        scenes = [e["scene"] for e in entries]
        for k, e in enumerate(entries):
            if e["scene"] not in self.scenes:
                raise SynthlocError(f"config key {e['key']}: {e['scene']!r} is not a scene of the config")
            if e["scene"] in scenes[:k]:
                raise SynthlocError(f"config key {e['key']}: room {e['scene']!r} is listed twice")
        for s, t in pn_trajs:
            if s not in scenes:
                raise SynthlocError(
                    f"config key roles.{self.role_of[(s, t)]}: {s}/{t} is not in a PoseNet room "
                    f"({', '.join(scenes)}: posenet.scene or posenet.rooms); PoseNet is scene-specific"
                )
        for e in entries:
            has = {self.role_of[t] for t in pn_trajs if t[0] == e["scene"]}
            if "posenet_train" not in has:
                what = "PoseNet test trajectories but no" if has else "no"
                raise SynthlocError(
                    f"config key {e['key']}: room {e['scene']!r} has {what} roles.posenet_train trajectories "
                    f"(PoseNet needs training trajectories in each of its rooms)"
                )
        return entries

    @property
    def posenet_scenes(self) -> list[str]:
        """The synthetic PoseNet rooms' scenes, in config order."""
        return [e["scene"] for e in self._pn_entries]

    def _pn_entry(self, room: str) -> dict | None:
        for e in self._pn_entries:
            if e["scene"] == room:
                return e
        return None

    def posenet_enabled(self) -> bool:
        return bool(self.with_role("posenet_train")) and bool(self.posenet_inputs())

    def posenet_inputs(self) -> list[str]:
        """Every input some PoseNet room trains on, in the order of `INPUTS` as the rooms list them."""
        out = list(self.config["posenet"]["inputs"]) if self.datasets_posenet_rooms() else []
        for e in self._pn_entries:
            out += [i for i in e["inputs"] if i not in out]
        return list(dict.fromkeys(out))

    def posenet_room_inputs(self, room: str) -> list[str]:
        """The inputs of one PoseNet room: its posenet.rooms entry's `inputs` (default posenet.inputs)."""
        e = self._pn_entry(room)
        return list(e["inputs"] if e is not None else self.config["posenet"]["inputs"])

    def datasets_posenet_rooms(self) -> list[str]:
        """The real datasets that are PoseNet rooms of their own (entries with posenet_train sequences)."""
        return list(dict.fromkeys(k.dataset for k in self.sequences(*POSENET_ROLES) if not k.synthetic))

    def posenet_train_settings(self) -> dict:
        """The `posenet` keys that change training (a rule param: others leave trained models alone)."""
        return {k: v for k, v in self.config["posenet"].items() if k not in POSENET_NON_TRAINING_KEYS}

    def posenet_weights(self) -> list[str]:
        """The user's GoogLeNet initialisation file (an input, so that a new file retrains), or nothing."""
        w = self.config["posenet"]["init_weights"]
        return [str(self.path(w))] if w else []

    def posenet_test_sets(self, room: str | None = None) -> list[dict]:
        """A room's test sets (default the first room's; a real dataset room's are `posenet.test_sets`), checked:
        unique names that are no other PoseNet path part, a `path` exactly for `source: folder`, held_out only in a
        fused room, and no colour input where the test frames are real held-out ones."""
        e = self._pn_entry(room or self.posenet_scene)
        sets = list(e["test_sets"] if e is not None else self.config["posenet"]["test_sets"])
        base = e["key"] + ".test_sets" if e is not None and e["key"] != "posenet.scene" else "posenet.test_sets"
        seen = set()
        for k, t in enumerate(sets):
            key = f"config key {base}[{k}]"
            if t["name"] in seen:
                raise SynthlocError(f"{key}: test set {t['name']!r} is named twice")
            if t["name"] in RESERVED_SET_NAMES:
                raise SynthlocError(f"{key}: {t['name']!r} is reserved (names PoseNet files); pick another name")
            if (t["source"] == "folder") != ("path" in t):
                raise SynthlocError(f"{key} ({t['name']}): `path` goes with source folder, and only with it")
            if "frame" in t and t["source"] != "folder":
                raise SynthlocError(f"{key} ({t['name']}): `frame` goes with source folder only")
            if e is not None and t["source"] == "held_out" and self.posenet_synthetic():
                if e["scene"] not in self.fused_scenes():
                    raise SynthlocError(
                        f"{key} ({t['name']}): source held_out needs a fused posenet.scene (a `fusion:` entry); "
                        f"{e['scene']!r} is not one"
                    )
                if "rgb" in e["inputs"]:
                    where = "posenet.inputs" if e["key"] == "posenet.scene" else f"{e['key']}.inputs"
                    raise SynthlocError(
                        f"config key {where}: room {e['scene']!r} is tested on real held-out frames ({t['name']}), "
                        f"whose colour is not registered to depth and has no dim version: list depth inputs only"
                    )
            seen.add(t["name"])
        return sets

    def posenet_rooms(self, results: str = "results") -> dict[str, dict]:
        """The PoseNet rooms: {room: {"train": [TUM folders], "tests": {test set: [TUM folders]}}} (rooms without
        inputs left out).

        A synthetic room (`posenet.scene`, or each `posenet.rooms` entry): training folders are its posenet_train
        renders with lights on; its test sets are the posenet_test renders dim (source posenet_test), the
        extrapolation poses rendered dim (source extrapolation), a fused room's held-out real frames (held_out) and
        TUM folders of real frames (folder). A real dataset whose `datasets:` entries include both posenet_train and
        posenet_test sequences is a room of its own, named by the dataset, with the imported folders as they are:
        its test sets are those of `posenet.test_sets` of source posenet_test.
        """
        train: dict[str, list[str]] = {}
        test: dict[str, list[str]] = {}
        for split, role, light in ((train, "posenet_train", "on"), (test, "posenet_test", "dim")):
            for k in self.sequences(role):
                folder = f"{results}/render/{k.id}/{light}" if k.synthetic else f"{results}/datasets/{k.id}"
                split.setdefault(k.dataset, []).append(folder)
        for room in set(test) - set(train):
            raise SynthlocError(
                f"config key datasets: PoseNet room {room!r} has no posenet_train sequence "
                f"(a real dataset feeds PoseNet only with both posenet_train and posenet_test)"
            )
        out = {}
        for room, folders in train.items():
            if not self.posenet_room_inputs(room):
                continue
            synthetic = self._pn_entry(room) is not None
            tests = {}
            for t in self.posenet_test_sets(room) if synthetic else self.config["posenet"]["test_sets"]:
                if t["source"] == "posenet_test":
                    if not test.get(room):
                        raise SynthlocError(
                            f"config key posenet.test_sets: test set {t['name']!r} (source posenet_test) has no "
                            f"posenet_test sequence in PoseNet room {room!r}; add one to roles.posenet_test (or the "
                            f"room's dataset entries) or drop the test set"
                        )
                    tests[t["name"]] = list(test[room])
                elif synthetic and t["source"] == "extrapolation":
                    tests[t["name"]] = [f"{results}/render/{room}/{EXTRAPOLATION_TRAJ}/dim"]
                elif synthetic and t["source"] == "held_out":
                    tests[t["name"]] = [f"{results}/fusion/{room}/test"]
                elif synthetic and t["source"] == "folder":
                    tests[t["name"]] = [str(self.path(t["path"]))]
            if not tests:
                raise SynthlocError(f"config key posenet.test_sets: no test set applies to PoseNet room {room!r}")
            out[room] = {"train": folders, "tests": tests}
        return out

    def posenet_synthetic(self) -> bool:
        """Whether a synthetic PoseNet room trains: some trajectory has the posenet_train role."""
        return bool(self.with_role("posenet_train"))

    def posenet_test_set(self, name: str, room: str | None = None) -> dict:
        """The test set named `name` of `room` (default the first room)."""
        for t in self.posenet_test_sets(room):
            if t["name"] == name:
                return t
        raise SynthlocError(f"unknown PoseNet test set {name!r}" + (f" of room {room!r}" if room else ""))

    def posenet_world_frame(self, room: str, name: str, results: str = "results") -> str | None:
        """The scene.yaml whose mesh_to_world takes a test set's poses into the room's frame: for a folder test
        set of a synthetic room with `frame: mesh` (real frames posed in the mesh file's frame, like
        trajectory.files); else None (renders, imported datasets and the fusion stage's held-out folder are posed
        in the room's frame already)."""
        if self._pn_entry(room) is None:
            return None
        t = self.posenet_test_set(name, room)
        if t["source"] == "folder" and t.get("frame", "scene") == "mesh":
            return f"{results}/scenes/{room}/scene.yaml"
        return None

    def posenet_training_poses(self, results: str = "results", scene: str | None = None) -> list[str]:
        """The groundtruth.txt of every posenet_train trajectory of `scene` (all rooms' when None): the poses a
        room's extrapolation set keeps away from."""
        return [
            f"{results}/trajectories/{s}/{t}/groundtruth.txt"
            for s, t in self.with_role("posenet_train")
            if scene is None or s == scene
        ]

    def posenet_trajectory(self, scene: str, traj: str) -> bool:
        """A trajectory PoseNet renders: a posenet_train / posenet_test one, or a room's extrapolation poses."""
        own = traj == EXTRAPOLATION_TRAJ and scene in self.posenet_scenes
        return own or self.role_of.get((scene, traj)) in POSENET_ROLES
