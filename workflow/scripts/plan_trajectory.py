from synthloc import trajectories
from synthloc.smk import run


def main(smk):
    poses = smk.input.get("poses") or []  # a path, or an empty list when the trajectory is planned
    poses = [poses] if isinstance(poses, str) else list(poses)
    trajectories.plan_trajectory(
        smk.input.scene,
        smk.output.groundtruth,
        smk.output.full,
        name=f"{smk.wildcards.scene}/{smk.wildcards.traj}",
        seed=int(smk.params.seed),
        settings=dict(smk.params.settings),
        volume=smk.params.volume,
        user_file=poses[0] if poses else None,
    )


run(snakemake, main)
