# Smoke: one tiny room, every stage of the workflow in a few minutes (used by the test suite and CI).
# Use as: snakemake --cores 2 all --configfile config/smoke.yaml
seed: 7
allow_seen_rooms: true   # one room only: evaluation necessarily shares the training room

camera: {width: 320, height: 240, fx: 262.5, fy: 262.5, cx: 159.5, cy: 119.5}

scenes:
  - {name: smoke_room, type: living_room, trajectories: 6, room_size: {x: [5.0, 5.5], y: [4.5, 5.0]}}

trajectory:
  per_scene: 6
  n_poses: 300
  keep_every: 10
  loops: [2, 2]

roles:
  siamese_train: [smoke_room/t00]
  siamese_val: [smoke_room/t01]
  calibration: [smoke_room/t02]
  evaluation: [smoke_room/t03]
  posenet_train: [smoke_room/t04]
  posenet_test: [smoke_room/t05]

siamese:
  input_size: 64
  width: 0.25
  iterations: 40
  rgb_iterations: 40      # (config.yaml's value would apply otherwise: --configfile overlays it)
  loss: contrastive       # the paper's loss (config.yaml's triplet is run by tests/test_siamese_losses.py)
  batch_size: 32
  positive_overlap: 0.5   # smoke only: 30-frame trajectories have ~15 pairs above the paper's 0.75
  warmup: 5
  val_every: 10
  checkpoint_every: 20
  val_pairs: 500
  threshold_pairs: 500
  # fp32 (today's weights bit for bit) rather than auto's bf16 on CPUs with native bf16: 40 iterations leave the
  # validation ROC-AUC within seed noise (depth, seeds 7/8/9: fp32 0.786/0.825/0.766, bf16 0.764/0.839/0.737), and
  # the smoke test's "+0.03 over the untrained net" held for fp32 at seed 7 (+0.048) but not bf16 (+0.026); the
  # bf16 path has its own unit tests (tests/test_precision.py)
  precision: fp32

descriptors:
  imagenet: true          # as the default run: Intensity-ImageNet (EfficientNet-Lite0)

joint:
  intensity: intensity_imagenet   # as the default run: the joint model's I term is Intensity-ImageNet
  n_bootstrap: 5
  bootstrap_pairs: 200
  per_sequence_bootstrap: 2

posenet:
  scene: smoke_room
  rooms: null               # one room (config.yaml's two would apply otherwise)
  # 30 training frames: small batches and many epochs (about 30 s an input on one core) so that every depth
  # input beats the mean-pose baseline
  resize: [85, 64]
  crop: 56
  width: 0.25
  epochs: 100
  batch_size: 8
  extrapolation_frames: 30  # as many as the test ring's kept frames
  block_s: 1.0              # 30 test frames at 3 Hz: blocks of 3 frames, 10 blocks (the default 3 s gives 3)

fusion: []              # (config.yaml's fused redkitchen would apply otherwise; tests/test_fusion.py runs the stage)

datasets:
  - {dataset: 7scenes, name: redkitchen, format: 7scenes, path: 7scenes/redkitchen, stride: 4, roles: [evaluation]}

# Bring your scan, small (tests the wiring, not the accuracy: the default config's scan is the measured one): 13 real
# 7-Scenes kitchen frames map the room, 5 frames of a later pass are relocalised
scans:
  - {name: kitchen, format: 7scenes, path: 7scenes/redkitchen, map: {last: 499, every: 40}, query: {first: 500, every: 100}}
scan:
  threshold_folds: 3
  candidates: 5
  candidate_yaws: [-30, 0, 30]
  refine_top: 2
  icp_max_iterations: 12
  query_stride: 8
  map_voxel: 0.03
  map_truncation: 0.09
  map_points: 60000
  n_bootstrap: 200
  # the scan's PoseNet once, small: two training views a mapping frame, four epochs
  posenet: {views_per_frame: 2, train: {resize: [85, 64], crop: 56, width: 0.25, lrn: false, optimizer: adam, lr: 0.001, lr_schedule: cosine, epochs: 4, batch_size: 16, beta: 300.0}}
