"""The workflow's plan: every list and decision the rule files need, derived from a validated config.

`workflow/rules/common.smk` builds one `Plan` and each rule file reads only it and common.smk's path helpers, so
the rule files share no globals and can be included in any order. Keeping the planning here (scenes,
trajectories and their roles, what is rendered in which lighting, which sequences are trained on, calibrated on
and evaluated, which nets and PoseNet rooms exist) makes it unit-testable without Snakemake.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .plan_posenet import POSENET_ROLES, PoseNetPlanning
from .plan_scan import ScanPlanning
from .roles import check_unseen_rooms, depth_noise
from .utils import SynthlocError, stable_seed

ROLES = ("siamese_train", "siamese_val", "calibration", "evaluation", "posenet_train", "posenet_test")


def descriptor_inputs(
    key: str,
    seq_dir: str,
    results: str,
    places_weights: str | None = None,
    places_mean: str | None = None,
    baselines: bool = False,
    imagenet: bool = False,
) -> dict:
    """Named inputs of the extract_descriptors rule for sequence `key` ("dataset/sequence"): its TUM folder,
    HHA frames and the depth model, plus the Places weights (and mean image) when given, else its RGB frames
    and the RGB Siamese model; with `baselines`, also the depth net's init.pt (`untrained_model`) and the
    ORB-BoW vocabulary (`bow_vocabulary`); with `imagenet`, the EfficientNet-Lite0 weights file of the installed
    wheel (`imagenet_weights`: a one-line error here, at DAG time, when the wheel is not installed)."""
    from .bow import BOW_VOCABULARY
    from .contracts.frames import frames_paths

    frames = {m: str(frames_paths(f"{results}/shards/frames", [key], m)[key]) for m in ("hha", "rgb")}
    d = {
        "seq": seq_dir,
        "hha": frames["hha"],
        "depth_model": f"{results}/models/siamese/depth/model.pt",
    }
    if baselines:
        d["untrained_model"] = f"{results}/models/siamese/depth/init.pt"
        d["bow_vocabulary"] = f"{results}/{BOW_VOCABULARY}"
    if imagenet:
        from .nets.efficientnet import weights_path

        d["imagenet_weights"] = str(weights_path())
    if places_weights:
        d["places"] = places_weights
        if places_mean:
            d["places_mean"] = places_mean
    else:
        d["rgb"] = frames["rgb"]
        d["rgb_model"] = f"{results}/models/siamese/rgb/model.pt"
    return d


@dataclass(frozen=True)
class SeqKey:
    """A sequence from overlap onward: synthetic (dataset = scene, sequence = trajectory) or real."""

    dataset: str
    sequence: str
    synthetic: bool

    @property
    def id(self) -> str:
        return f"{self.dataset}/{self.sequence}"


def rule_path(p: str | Path | None, cwd: str | Path | None = None) -> str | None:
    """A path as a rule records it (inputs and params go into .snakemake/metadata): relative to the working
    directory when it lies inside it, so it moves with the run folder; else its real absolute path (links and
    `..` resolved), which stays the same when the run folder is copied or moved and the data stays where it is.
    A path spelled `<project>/../shared/data/x` would otherwise change with the project's folder, and every job
    that reads it would plan again ("Set of input files has changed")."""
    if p is None:
        return None
    here = os.path.abspath(cwd or os.getcwd())
    full = os.path.join(here, p)  # relative paths are relative to the working directory
    for path, base in ((os.path.normpath(full), here), (os.path.realpath(full), os.path.realpath(here))):
        if path == base or path.startswith(base.rstrip(os.sep) + os.sep):  # lexically first: results/ may be a link
            return os.path.relpath(path, base)
    return os.path.realpath(full)


class Plan(PoseNetPlanning, ScanPlanning):
    """Everything the workflow derives from the config, checked for consistency."""

    def __init__(self, config: dict, root: str | Path | None = None):
        """`config` is validated (`synthloc.config.validate`, or Snakemake's `validate` in the Snakefile), so every
        key is present with the schema's default; `root` is the project root that config paths are relative to."""
        self.config = config
        self.root = Path(root) if root is not None else Path(__file__).resolve().parents[2]
        self.scenes = self._scenes()
        self.trajectories = self._trajectories()
        self.role_of = self._roles()
        self.datasets = self._datasets()
        self._pn_entries = self._posenet_room_entries()
        self.posenet_scene = self._pn_entries[0]["scene"] if self._pn_entries else None  # the first PoseNet room
        self.scans()  # names unique
        self._check_joint_intensity()

    # -- paths ------------------------------------------------------------------------------------------------
    def path(self, p: str | Path) -> Path:
        """A config path resolved against the project root (absolute paths unchanged)."""
        p = Path(p).expanduser()
        return p if p.is_absolute() else (self.root / p)

    def data_path(self, p: str | Path) -> Path:
        p = Path(p).expanduser()
        return p if p.is_absolute() else self.path(self.config["data_root"]) / p

    def configured_files(self) -> list[tuple[str, Path, str]]:
        """Every path the config names, as (config key, resolved path, "file" | "folder")."""
        out = [
            (f"scenes[{k}].mesh", self.path(s["mesh"]), "file")
            for k, s in enumerate(self.config["scenes"])
            if "mesh" in s
        ]
        out += [(f"trajectory.files[{tid!r}]", Path(p), "file") for tid, p in self.user_poses().items()]
        out += [
            (f"datasets[{k}].path", self.data_path(d["path"]), "folder")
            for k, d in enumerate(self.config["datasets"] or [])
        ]
        out += [
            (f"fusion[{k}].path", self.data_path(f["path"]), "folder")
            for k, f in enumerate(self.config.get("fusion") or [])
        ]
        for key in ("weights", "mean"):
            if self.config["intensity"].get(key):
                out.append((f"intensity.{key}", self.path(self.config["intensity"][key]), "file"))
        if self.config["posenet"]["init_weights"]:
            out.append(("posenet.init_weights", self.path(self.config["posenet"]["init_weights"]), "file"))
        return out

    def check_weights(self) -> None:
        """Check the shapes of the configured Places and GoogLeNet weights from their file headers (and that the
        EfficientNet-Lite0 wheel is installed when descriptors.imagenet asks for it), at DAG time:
        a wrong file fails before the run starts (not 20 minutes in), naming the file, key and shapes. Reads
        no weights (cached by path, size and mtime), and refuses files that would run code unless allow_pickle."""
        if self.imagenet_descriptor():  # Intensity-ImageNet: the wheel that holds its weights is installed
            from .nets import efficientnet

            efficientnet.weights_path()
        weights, _ = self.places_files()
        if weights:
            from .nets import places

            cfg = self.config["intensity"]
            places.check_file(weights, cfg["layout"], cfg["allow_pickle"])
        if self.posenet_weights() and self.posenet_rooms():
            from .nets import googlenet

            pn = self.config["posenet"]
            channels = sorted({1 if i == "single" else 3 for i in pn["inputs"]})
            googlenet.check_file(
                self.posenet_weights()[0],
                width=pn["width"],
                input_size=pn["crop"],
                in_channels=channels,
                allow_pickle=pn["allow_pickle"],
            )

    def check_files(self) -> None:
        """Fail at DAG time, naming the config key, when a configured file or folder is missing or of the wrong
        kind: otherwise a mistyped path after an earlier run would leave the old outputs silently in use."""
        for key, p, kind in self.configured_files():
            base = "data_root" if key.startswith(("datasets", "fusion")) else "the project root"
            if not p.exists():
                raise SynthlocError(
                    f"config key {key}: {p} not found (relative paths are resolved against {base}, "
                    f"{self.data_path('.') if base == 'data_root' else self.root})"
                )
            if kind == "folder" and not p.is_dir():
                raise SynthlocError(
                    f"config key {key}: {p} is a file, not a folder (a dataset entry names the sequence's folder)"
                )
            if kind == "file" and not p.is_file():
                raise SynthlocError(f"config key {key}: {p} is a folder, not a file")

    # -- scenes and trajectories ---------------------------------------------------------------------------
    def _scenes(self) -> dict:
        scenes = {}
        for k, s in enumerate(self.config["scenes"]):
            name = s["name"]
            if name in scenes:
                raise SynthlocError(f"config key scenes[{k}].name: scene {name!r} is defined twice")
            if ("type" in s) == ("mesh" in s):
                raise SynthlocError(
                    f"config key scenes[{k}] ({name}): give exactly one of 'type' (procedural) or 'mesh' (a file)"
                )
            s = dict(s)
            s.setdefault("seed", stable_seed(self.config["seed"], "scene", name) % (2**31))
            s.setdefault("trajectories", self.config["trajectory"]["per_scene"])
            scenes[name] = s
        for k, f in enumerate(self.config.get("fusion") or []):
            name = f["name"]
            if name in scenes:
                raise SynthlocError(f"config key fusion[{k}].name: scene {name!r} is defined twice")
            if f["offset"] >= f["every"] or f["test_offset"] >= f["every"] or f["offset"] == f["test_offset"]:
                raise SynthlocError(
                    f"config key fusion[{k}] ({name}): offset {f['offset']} and test_offset {f['test_offset']} must "
                    f"differ and lie in [0, every = {f['every']})"
                )
            from .io.datasets import reader_options

            extra = sorted(set(f.get("reader") or {}) - set(reader_options(f["format"])))
            if extra:
                raise SynthlocError(
                    f"config key fusion[{k}].reader ({name}): format {f['format']!r} takes no option "
                    f"{', '.join(extra)} (it takes: {', '.join(sorted(reader_options(f['format'])))})"
                )
            scenes[name] = {
                "name": name,
                "fusion": dict(f),
                "seed": f.get("seed", stable_seed(self.config["seed"], "scene", name) % (2**31)),
                "trajectories": f.get("trajectories", self.config["trajectory"]["per_scene"]),
                "scale": 1.0,  # the fused mesh is in metres (the render checks name a scene's scale)
            }
        return scenes

    def scene(self, name: str) -> dict:
        try:
            return self.scenes[name]
        except KeyError:
            raise SynthlocError(f"unknown scene {name!r}") from None

    def fused_scenes(self) -> list[str]:
        """The scenes fused from real frames (config `fusion:`), in config order."""
        return [name for name, s in self.scenes.items() if "fusion" in s]

    def fused_pattern(self) -> str:
        """A wildcard regex matching exactly the fused scenes' names (one that matches nothing without any)."""
        return "|".join(self.fused_scenes()) or "(?!x)x"

    def fusion(self, name: str) -> dict:
        """The config `fusion:` entry of a fused scene."""
        s = self.scene(name)
        if "fusion" not in s:
            raise SynthlocError(f"scene {name!r} is not fused (no fusion: entry)")
        return dict(s["fusion"])

    def fusion_source(self, name: str) -> str:
        """The source folder of a fused scene (its entry's path under data_root); an error naming data_root if not."""
        p = self.data_path(self.fusion(name)["path"])
        if not p.is_dir():
            raise SynthlocError(
                f"fusion entry {name}: source folder {p} not found (its path is relative to the config key data_root "
                f"{self.config['data_root']!r}, resolved to {self.data_path('.')})"
            )
        return str(p)

    def render_camera(self, scene: str) -> dict:
        """The pinhole camera a scene's trajectories are rendered with: a fused scene's entry `camera` when given
        (the real sensor's, so that its renders and its held-out real frames have the same field of view and
        pixel geometry), else the config `camera`."""
        s = self.scene(scene)
        cam = (s.get("fusion") or {}).get("camera")
        return dict(cam) if cam else dict(self.config["camera"])

    def _trajectories(self) -> list[tuple[str, str]]:
        return [(name, f"t{k:02d}") for name, s in self.scenes.items() for k in range(int(s["trajectories"]))]

    def _roles(self) -> dict:
        roles = self.config["roles"]
        known = set(self.trajectories)
        role_of: dict = {}
        for role in ROLES:
            for tid in roles.get(role, []) or []:
                scene, traj = tid.split("/")
                if (scene, traj) not in known:
                    n = self.scenes[scene]["trajectories"] if scene in self.scenes else 0
                    why = (
                        f"scene {scene!r} is not defined"
                        if scene not in self.scenes
                        else f"scene {scene!r} has {n} trajectories (t00..t{n - 1:02d})"
                    )
                    raise SynthlocError(f"config key roles.{role}: trajectory {tid!r} does not exist ({why})")
                if (scene, traj) in role_of:
                    raise SynthlocError(
                        f"config key roles.{role}: trajectory {tid!r} already has the role "
                        f"{role_of[(scene, traj)]!r}; each trajectory plays exactly one role"
                    )
                role_of[(scene, traj)] = role
        # a trajectory without a role is planned and rendered (its TUM folder is there to use) but used by no stage
        self.unassigned = [f"{s}/{t}" for s, t in self.trajectories if (s, t) not in role_of]
        if bool(roles.get("siamese_train")) != bool(roles.get("siamese_val")):
            have, lack = (
                ("siamese_train", "siamese_val") if roles.get("siamese_train") else ("siamese_val", "siamese_train")
            )
            raise SynthlocError(
                f"config key roles.{lack}: empty while roles.{have} is not; Siamese training needs both "
                f"(or neither, for a run without the Siamese branch)"
            )
        if not self.config["allow_seen_rooms"]:
            check_unseen_rooms(role_of)
        for tid in self.config["trajectory"]["files"] or {}:
            if tuple(tid.split("/")) not in known:
                raise SynthlocError(f"config key trajectory.files: {tid!r} is not a trajectory of the config")
        return role_of

    def with_role(self, *roles: str) -> list[tuple[str, str]]:
        return [t for t in self.trajectories if self.role_of.get(t) in roles]

    def lightings(self, scene: str, traj: str) -> list[str]:
        lights = list(self.config["render"]["lightings"])
        if "on" not in lights:
            lights.insert(0, "on")
        if self.role_of.get((scene, traj)) == "posenet_test" and "dim" not in lights:
            lights.append("dim")
        return lights

    def renders(self) -> list[tuple[str, str, str]]:
        return [(s, t, l) for s, t in self.trajectories for l in self.lightings(s, t)]

    def depth_noise(self, scene: str, traj: str) -> bool:
        """Whether a trajectory's renders go through the depth noise model (`roles.depth_noise`)."""
        return depth_noise(self.config, self.role_of.get((scene, traj)), self.posenet_trajectory(scene, traj))

    # -- real datasets -------------------------------------------------------------------------------------
    def _datasets(self) -> dict:
        out = {}
        for k, d in enumerate(self.config["datasets"] or []):
            key = (d["dataset"], d["name"])
            if d["dataset"] in self.scenes:
                raise SynthlocError(
                    f"config key datasets[{k}].dataset: {d['dataset']!r} is also a scene name; "
                    f"sequence keys dataset/sequence must be unique"
                )
            if key in out:
                raise SynthlocError(f"config key datasets[{k}]: {key[0]}/{key[1]} is defined twice")
            out[key] = dict(d)
        from .io.datasets import check_entries  # options a format's reader does not take fail at start-up

        check_entries(list(out.values()))
        return out

    def dataset(self, dataset: str, name: str) -> dict:
        try:
            return self.datasets[(dataset, name)]
        except KeyError:
            raise SynthlocError(f"unknown dataset sequence {dataset}/{name}") from None

    # -- sequences from overlap onward ---------------------------------------------------------------------
    def sequences(self, *roles: str) -> list[SeqKey]:
        """Synthetic trajectories with one of `roles`, then real sequences with one of them."""
        out = [SeqKey(s, t, True) for s, t in self.with_role(*roles)]
        out += [SeqKey(d, n, False) for (d, n), e in self.datasets.items() if set(e["roles"]) & set(roles)]
        return out

    def is_synthetic(self, dataset: str, sequence: str) -> bool:
        if (dataset, sequence) in self.datasets:
            return False
        if (dataset, sequence) in self.role_of:
            return True
        raise SynthlocError(f"unknown sequence {dataset}/{sequence}")

    def seq_dir(self, dataset: str, sequence: str, results: str = "results") -> str:
        """The TUM folder holding a sequence's frames."""
        if self.is_synthetic(dataset, sequence):
            return f"{results}/render/{dataset}/{sequence}/on"
        return f"{results}/datasets/{dataset}/{sequence}"

    def overlap_sequences(self) -> list[SeqKey]:
        return self.sequences("siamese_train", "siamese_val", "calibration", "evaluation")

    def eval_sequences(self) -> list[SeqKey]:
        return self.sequences("evaluation", "calibration")

    def kind_of(self, k: SeqKey) -> str:
        """What a sequence is, for the report: procedural synthetic, a benchmark's synthetic frames with a sensor
        model (ICL-NUIM), or a real sensor's (TUM, 7-Scenes, SUN3D)."""
        if k.synthetic:
            return "procedural synthetic"
        fmt = self.dataset(k.dataset, k.sequence)["format"]
        return "benchmark synthetic (simulated sensor noise)" if fmt.startswith("icl_nuim") else "real sensor"

    def gap_sequences(self) -> list[SeqKey]:
        """The sequences that choose the revisit gap and the bootstrap block length: calibration and Siamese
        validation, never evaluation ones."""
        return self.sequences("calibration", "siamese_val")

    def accuracy_sequence(self) -> SeqKey | None:
        """The sequence on which the run measures the fast overlap against the exact one (the first that chooses
        the revisit gap; never an evaluation one unless there is nothing else); None with exact overlap."""
        if self.config["overlap"]["method"] != "fast":
            return None
        return (self.gap_sequences() or self.overlap_sequences() or [None])[0]

    def role_label(self, k: SeqKey) -> str:
        """A sequence's role(s) as the report prints them: one role, or a real dataset's comma-joined roles."""
        if k.synthetic:
            return self.role_of[(k.dataset, k.sequence)]
        return ",".join(self.dataset(k.dataset, k.sequence)["roles"])

    def other_roles(self) -> dict[str, str]:
        """Role of each trajectory outside the place-recognition branch ("scene/traj" -> role): PoseNet's, and
        those without a role ("none: rendered only")."""
        out = {f"{s}/{t}": self.role_of[(s, t)] for s, t in self.with_role(*POSENET_ROLES)}
        return out | {key: "none: rendered only" for key in self.unassigned}

    # -- user files (rule inputs, so that a changed file reruns what uses it) ---------------------------------
    def scene_meshes(self) -> dict[str, str]:
        """scene -> the user's mesh file (resolved against the project root), for user-mesh scenes."""
        return {name: str(self.path(s["mesh"])) for name, s in self.scenes.items() if "mesh" in s}

    def user_poses(self) -> dict[str, str]:
        """ "scene/traj" -> a user's TUM pose file used instead of planning."""
        files = self.config["trajectory"]["files"] or {}
        return {k: str(self.path(v)) for k, v in files.items()}

    def trajectory_volume(self, scene: str, traj: str) -> list | None:
        """The PoseNet volume a PoseNet trajectory's camera stays inside; None for every other trajectory."""
        if self.role_of.get((scene, traj)) in POSENET_ROLES:
            return list(self.config["posenet"]["volume"])
        return None

    def places_files(self) -> tuple[str | None, str | None]:
        """The Places AlexNet weights and mean image files of `intensity:` (None where not given)."""
        cfg = self.config["intensity"]
        weights = str(self.path(cfg["weights"])) if cfg["weights"] else None
        mean = str(self.path(cfg["mean"])) if cfg.get("mean") else None
        return weights, mean

    # -- Siamese branch -----------------------------------------------------------------------------------------
    def siamese_enabled(self) -> bool:
        """The Siamese branch runs when roles name training and validation trajectories (both or neither)."""
        return bool(self.siamese_train())

    def descriptor_files(self) -> dict[str, str]:
        """Evaluation method -> the descriptor file stem extract_descriptors writes (none without the Siamese
        branch): the learned ones and the baselines a sceptic asks for."""
        from .contracts.descriptors import FILES

        if not self.siamese_enabled():
            return {}
        return {m: f for m, f in FILES.items() if m != "Intensity-ImageNet" or self.imagenet_descriptor()}

    def imagenet_descriptor(self) -> bool:
        """Whether extract_descriptors also writes Intensity-ImageNet (EfficientNet-Lite0; descriptors.imagenet)."""
        return self.siamese_enabled() and bool(self.config["descriptors"]["imagenet"])

    def descriptor_sequences(self) -> list[SeqKey]:
        """The sequences that get descriptors and are scored: the evaluated ones, when there are nets to use."""
        return self.eval_sequences() if self.siamese_enabled() else []

    def missing_for(self, stage: str) -> str | None:
        """Why an aggregate target (`snakemake <stage>`) has nothing to build, or None when it has something."""
        if stage == "scan":
            return None if self.scans() else "target 'scan' has nothing to build: the config has no scans entry"
        if stage == "fusion":
            none = "target 'fusion' has nothing to build: the config has no fusion entry"
            return None if self.fused_scenes() else none
        need = {
            "shards": ("siamese_train", "siamese_val"),
            "siamese": ("siamese_train", "siamese_val"),
            "descriptors": ("siamese_train", "siamese_val", "evaluation or calibration"),
            "evaluate": ("siamese_train", "siamese_val", "evaluation or calibration"),
            "joint": ("siamese_train", "siamese_val", "calibration"),
            "overlap": ("siamese_train, siamese_val, calibration or evaluation",),
            "posenet": ("posenet_train", "posenet_test"),
            "revisit_gap": ("siamese_train", "siamese_val"),
        }.get(stage)
        if need is None:
            return None
        listed = ", ".join(f"roles.{r}" for r in need)
        return f"target {stage!r} has nothing to build: it needs {listed} (a dataset entry's roles count too)"

    def needs_revisit_gap(self) -> bool:
        """Whether any stage reads the revisit gap: the evaluation, the joint model's blocks or the shards."""
        return bool(self.descriptor_sequences()) or self.joint_enabled() or self.shards_use_revisit_gap()

    def shards_use_revisit_gap(self) -> bool:
        """Whether build_shards takes the positives' minimum time gap from the evaluation's revisit gap
        (choose_revisit_gap's file, chosen on calibration and validation sequences): shards.positive_min_gap_s null."""
        return self.siamese_enabled() and self.config["shards"]["positive_min_gap_s"] is None

    def siamese_train(self) -> list[SeqKey]:
        return self.sequences("siamese_train")

    def siamese_val(self) -> list[SeqKey]:
        return self.sequences("siamese_val")

    def use_siamese_rgb(self) -> bool:
        """The intensity descriptor is the RGB-trained Siamese net unless Places weights are given."""
        return not self.config["intensity"]["weights"]

    def siamese_nets(self) -> list[str]:
        """The Siamese nets trained: depth, and rgb unless Places weights give the intensity descriptor."""
        if not self.siamese_enabled():
            return []
        return ["depth", "rgb"] if self.use_siamese_rgb() else ["depth"]

    def frame_modalities(self) -> list[str]:
        """The frame arrays the shards stage writes: HHA always, RGB only for the RGB Siamese net."""
        return ["hha", "rgb"] if self.use_siamese_rgb() else ["hha"]

    def frame_keys(self) -> list[SeqKey]:
        """Every sequence whose frames are encoded: Siamese training and validation, then the evaluated ones."""
        return list(dict.fromkeys(self.siamese_train() + self.siamese_val() + self.descriptor_sequences()))

    # -- joint model --------------------------------------------------------------------------------------------
    def calibration(self) -> list[SeqKey]:
        return self.sequences("calibration")

    def joint_enabled(self) -> bool:
        """Without a calibration sequence (or without descriptors) there is nothing to fit: evaluation then
        scores the single modalities only."""
        return bool(self.calibration()) and self.siamese_enabled()

    def _check_joint_intensity(self) -> None:
        """joint.intensity intensity_imagenet reads intensity_imagenet.npy, which only descriptors.imagenet writes."""
        if self.config["joint"]["intensity"] == "intensity_imagenet" and not self.config["descriptors"]["imagenet"]:
            raise SynthlocError(
                "config key joint.intensity: intensity_imagenet needs descriptors.imagenet: true (only then is "
                "intensity_imagenet.npy written); set descriptors.imagenet: true or joint.intensity: intensity"
            )

    def joint_intensity(self) -> str:
        """The descriptor file stem the joint model's I term reads (joint.intensity: intensity or
        intensity_imagenet)."""
        return str(self.config["joint"]["intensity"])

    def joint_models(self) -> dict:
        """slug -> Formula of every joint model to fit (`joint.models` plus `joint.eval_models`)."""
        from .joint import model_set

        return model_set(self.config["joint"]["models"], self.config["joint"]["eval_models"])

    def joint_per_sequence(self) -> list[SeqKey]:
        """The sequences the per-sequence refit diagnostic runs on (none when joint.per_sequence_bootstrap is 0)."""
        return self.descriptor_sequences() if self.config["joint"]["per_sequence_bootstrap"] > 0 else []

    def eval_role(self, key: str) -> str:
        """ "calibration" for a calibration sequence ("dataset/sequence"), else "evaluation"."""
        return "calibration" if key in {k.id for k in self.calibration()} else "evaluation"

    def joint_runtime_min(self, n_fits: int) -> int:
        """Minutes for `n_fits` MM fits of joint.bootstrap_pairs pairs: ~1.5 s per 2,000 pairs on a loaded core."""
        return 5 + int(n_fits * 1.5 * self.config["joint"]["bootstrap_pairs"] / 2000 / 60)

    def trajectory_settings(self) -> dict:
        """The `trajectory` block as the planner takes it (without the user files and the per-scene count)."""
        return {k: v for k, v in self.config["trajectory"].items() if k not in ("files", "per_scene")}

    def render_settings(self, scene: str, traj: str, lighting: str) -> dict:
        """The render config of one render job: without the list of lightings and the other lighting's levels
        (adding a lighting or retuning 'dim' does not rerun the 'on' renders), the noise switched on as
        `depth_noise` decides for this trajectory (so changing another role's noise does not rerun it either)."""
        r = self.config["render"]
        keep = ("lights", "sensor", "background", f"lighting_{lighting}")
        return {"noise": {**r["noise"], "enabled": self.depth_noise(scene, traj)}} | {
            k: v for k, v in r.items() if k in keep
        }
