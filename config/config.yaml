# synthloc default configuration: the laptop run (`snakemake --cores 2 all`), sized to finish in under 40 minutes on
# 2 CPU cores with results that mean something. Every key is typed and documented in schema/config.schema.yaml
# and config/README.md. Relative paths are relative to the project root (the folder holding the Snakefile).

seed: 2016
device: auto            # auto = CUDA when present, else CPU
data_root: ../shared/data

camera: {width: 640, height: 480, fx: 525.0, fy: 525.0, cx: 319.5, cy: 239.5}

# Procedural rooms of the paper's three types (SceneNet is not redistributable; see config/README.md).
# The five Siamese training rooms have 2 trajectories each (10 in all: config/README.md "How much training data"
# and "Budget" say which data chose it and why it is 10, not 20, on an AVX2-only 2-core machine). The evaluation
# rooms keep 2, the validation and calibration rooms 1.
scenes:
  - {name: bathroom_00, type: bathroom}
  - {name: bathroom_01, type: bathroom}
  - {name: bathroom_02, type: bathroom}
  - {name: living_00, type: living_room, trajectories: 5, room_size: {x: [5.0, 6.5], y: [4.5, 6.0]}}
  - {name: living_01, type: living_room}
  - {name: living_02, type: living_room}
  - {name: office_00, type: office}
  - {name: office_01, type: office}
  - {name: office_02, type: office}
  - {name: office_03, type: office, trajectories: 1}   # the Siamese validation room, unseen in training (~30 s)
  - {name: living_04, type: living_room, trajectories: 1}  # the calibration room: no evaluation sequence uses it

trajectory:
  per_scene: 2          # trajectories t00, t01, ... per scene unless the scene says otherwise
  n_poses: 1000         # poses on the full curve (the paper: 3000): 100 kept frames a trajectory
  rate_hz: 30
  keep_every: 10        # the paper keeps every 10th pose
  loops: [2, 4]         # the path circles the room this many times (drawn per trajectory)
  height: [1.1, 1.7]    # handheld camera heights (m)
  clearance: 0.35       # minimum distance of the camera from walls and furniture (m)
  files: {}             # optional: "scene/traj": path to a TUM pose file used instead of planning

# Each synthetic trajectory plays exactly one role. The validation room is unseen in training; evaluation and
# calibration rooms are unseen in training and validation (a config error otherwise, unless allow_seen_rooms).
roles:
  siamese_train: [bathroom_00/t00, bathroom_00/t01, bathroom_01/t00, bathroom_01/t01, living_01/t00,
                  living_01/t01, office_00/t00, office_00/t01, office_01/t00, office_01/t01]
  siamese_val: [office_03/t00]
  calibration: [living_04/t00]
  evaluation: [bathroom_02/t00, bathroom_02/t01, living_02/t00, living_02/t01, office_02/t00, office_02/t01]
  posenet_train: [living_00/t00, living_00/t01, living_00/t02, living_00/t03]
  posenet_test: [living_00/t04]

render:
  noise:
    enabled: false      # true: Kinect-like depth noise on every render but PoseNet's (posenet.noise); false: only
                        # where siamese.train_noise and eval.depth_noise (both true) ask for it. The overlap ground
                        # truth always uses clean depth

overlap:
  stride: 4
  max_depth: 8.0
  eps: 0.075
  method: fast          # fast (voxel product) | exact (KD-tree reference)

siamese:
  input_size: 112
  width: 0.5            # layer-width factor (1.0 = CaffeNet widths)
  iterations: 1600      # depth net (paper 100,000); batch 32 pairs = 64 images a step
  rgb_iterations: 400   # RGB net (a method beside Intensity-ImageNet, which is the joint model's intensity term)
  batch_size: 32
  val_every: 200
  threshold_pairs: 1000
  # triplet (semi-hard negatives within the batch, cross-room negatives) rather than the paper's contrastive loss:
  # chosen on the validation room and the calibration sequence only (docs/study_training.md): validation AUC 0.986
  # against 0.926, +0.060 [+0.006, +0.143]; calibration Depth AP +0.081 [+0.011, +0.158]; the only setting whose
  # trained net beats its initialisation there (+0.029 [+0.000, +0.058])
  loss: triplet

descriptors:
  imagenet: true        # Intensity-ImageNet (EfficientNet-Lite0, ImageNet weights from a wheel): ~80 ms CPU a frame

joint:
  # the joint model's I term is the paper's role: a pretrained intensity net that never saw the rooms (Intensity-
  # ImageNet); `intensity` would use the RGB Siamese net trained on the same synthetic rooms as the depth net
  intensity: intensity_imagenet

posenet:
  # the procedural living room (interpolation ring and extrapolation poses, every input). The real kitchen is the
  # scan below: its PoseNet room (trained on renders of paths planned in the fused kitchen, tested on held-out real
  # depth) reached 1.56-1.66 m, no better than lookup (1.62 m); the scan relocalises the same room's real frames
  rooms:
    - {scene: living_00}
  # The CPU default trains GoogLeNet-PoseNet from scratch (no pre-trained weights can be had) in a few minutes
  # an input: Adam with a cosine rate, small frames and a narrow net, the paper's beta; config/README.md "PoseNet"
  # gives the measurements behind each departure from config/paper.yaml.
  resize: [85, 64]
  crop: 56
  width: 0.25
  lrn: false
  optimizer: adam
  lr: 0.001
  lr_schedule: cosine
  epochs: 40
  batch_size: 32
  beta: 300.0

# Real RGB-D samples evaluated beside the synthetic sequences (paths under data_root).
datasets:
  - {dataset: tum, name: fr3_cabinet, format: tum, path: tum/fr3_cabinet_58keyframes, stride: 1, roles: [evaluation]}
  - {dataset: 7scenes, name: redkitchen, format: 7scenes, path: 7scenes/redkitchen, stride: 1, roles: [evaluation]}
  # a benchmark the paper evaluated on: ICL-NUIM office kt0, every 10th frame (151 frames, 50 s, revisits,
  # simulated Kinect noise): synthetic, but with a sensor model
  - {dataset: icl, name: office_kt0, format: icl_nuim, path: icl_nuim/office_kt0_every10, stride: 1, roles: [evaluation]}

# Bring your scan (issue 23; config/README.md "Bring your scan"): the shared 7-Scenes redkitchen seq-01 as a
# cross-pass case: its frames 0-499 (50 frames) map the kitchen, the later pass 500-990 (50 frames) is relocalised
# in it (results/scans/redkitchen/). The fusion stage stays available for users (`fusion:`), none by default.
scans:
  - {name: redkitchen, format: 7scenes, path: 7scenes/redkitchen, map: {last: 499}, query: {first: 500}}
