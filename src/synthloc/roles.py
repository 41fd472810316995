"""What a trajectory's role implies beyond the stages that use it: which rooms roles may share, and which renders
go through the depth noise model. `plan.Plan` asks these for every trajectory; kept apart so the rules read in one
place (and plan.py stays a plan).
"""

from __future__ import annotations

from .utils import SynthlocError


def check_unseen_rooms(role_of: dict) -> None:
    """Refuse a Siamese validation room that training uses, and calibration or evaluation rooms that training or
    validation use (a room seen in validation would choose the revisit gap on the room it then evaluates), and
    evaluation rooms that calibration uses (the joint model's coefficients and the calibration thresholds would
    be fitted on the room they are judged in): one line naming the role key and the room. role_of: (scene, traj)
    -> role. `allow_seen_rooms` skips the check."""
    train = {s for (s, _), r in role_of.items() if r == "siamese_train"}
    val = {s for (s, _), r in role_of.items() if r == "siamese_val"}
    for (s, t), r in role_of.items():
        if r == "siamese_val" and s in train:
            raise SynthlocError(
                f"config key roles.siamese_val: {s}/{t} is in room {s!r}, which Siamese training uses; the "
                f"validation room must be unseen (or set allow_seen_rooms: true)"
            )
        if r in ("evaluation", "calibration") and s in train | val:
            which = "training" if s in train else "validation"
            raise SynthlocError(
                f"config key roles.{r}: {s}/{t} is in room {s!r}, which Siamese {which} uses; evaluation "
                f"rooms must be unseen (or set allow_seen_rooms: true)"
            )
    cal = {s for (s, _), r in role_of.items() if r == "calibration"}
    for (s, t), r in role_of.items():
        if r == "evaluation" and s in cal:
            raise SynthlocError(
                f"config key roles.evaluation: {s}/{t} is in room {s!r}, which calibration uses; the joint model "
                f"and the thresholds are calibrated where no evaluation sequence is (or set allow_seen_rooms: true)"
            )


def depth_noise(config: dict, role: str | None, posenet: bool) -> bool:
    """Whether a trajectory with `role` (None: no role; `posenet`: one PoseNet renders) is rendered through the
    depth noise model: PoseNet's as posenet.noise says; every other one with render.noise.enabled; else Siamese
    training and validation ones with siamese.train_noise, calibration and evaluation ones with eval.depth_noise,
    and one without a role clean."""
    if posenet:
        return bool(config["posenet"]["noise"])
    if config["render"]["noise"]["enabled"]:
        return True
    if role in ("siamese_train", "siamese_val"):
        return bool(config["siamese"]["train_noise"])
    return role in ("calibration", "evaluation") and bool(config["eval"]["depth_noise"])
