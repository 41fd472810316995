"""The names the PoseNet stage shares with the workflow plan and its rules: the input kinds `posenet.inputs` may
name (`posenet.data.channels` checks against them), the test sources and the names a test set may not take, the
extrapolation poses' trajectory, and the `posenet` config keys that do not change a trained model (so that the plan
leaves them out of the training rule's params).

Which rooms and sequences PoseNet trains on is the workflow plan's business (`Plan.posenet_rooms`); the PoseNet
files themselves are written and read by `synthloc.posenet`.
"""

INPUTS = ("single", "triple", "normals", "jet", "rgb")
# the `posenet` config keys that do not change training (nn_size or the test cap leave trained models alone; noise
# changes the training renders, which are the training job's inputs)
NON_TRAINING_KEYS = (
    "scene",
    "rooms",
    "volume",
    "inputs",
    "nn_size",
    "max_test_frames",
    "threads",
    "allow_pickle",
    "noise",
    "test_sets",
    "extrapolation_min_m",
    "extrapolation_frames",
    "extrapolation_height",
    "block_s",
    "n_bootstrap",
    "ci",
)
TEST_SOURCES = ("posenet_test", "extrapolation", "held_out", "folder")
EXTRAPOLATION_TRAJ = (
    "pn_extrapolation"  # the extrapolation poses' trajectory name: trajectories/<scene>/pn_extrapolation
)
RESERVED_SET_NAMES = ("train", "frames", "sets", *INPUTS)  # a test set's name is a path part beside these
