# The depth-transfer study (issue 14): each change of the default switched back to the previous behaviour, one
# at a time, against the default (the reference, built with `all`: it is the default run), and the precision
# question of issue 16 (bf16 against fp32, judged by an fp32 seed-to-seed spread).
#   python -m synthloc.study run config/study_depth.yaml --cores 2
#   python -m synthloc.study table config/study_depth.yaml --out docs/study_depth
# Each variant's folder (study/depth/<variant>) starts as a copy of the reference's, so only what the changed
# keys touch reruns (rendering of added trajectories, Siamese training, descriptors, joint fits, evaluation).
# Results: docs/study_depth.md (its reading: docs/study_depth_reading.md, kept across regenerations).
base: [config/config.yaml]
workdir: study/depth
reference: default
targets: [evaluate_place_recognition]
notes: docs/study_depth_reading.md
variants:
  default:
    description: "the default (4 trajectories in each of the 5 training rooms, hard negatives, positives beyond the revisit gap, noisy depth, unseen validation room, bf16 on a bf16 CPU)"
    targets: [all]
  ten_traj:
    description: "part 4: the previous default's training data, 2 trajectories in each of the 5 training rooms (10)"
    set:
      scenes:
        - {name: bathroom_00, type: bathroom}
        - {name: bathroom_01, type: bathroom}
        - {name: bathroom_02, type: bathroom}
        - {name: living_00, type: living_room, trajectories: 6, room_size: {x: [5.0, 6.5], y: [4.5, 6.0]}}
        - {name: living_01, type: living_room}
        - {name: living_02, type: living_room}
        - {name: office_00, type: office}
        - {name: office_01, type: office}
        - {name: office_02, type: office}
        - {name: office_03, type: office, trajectories: 1}
        - {name: living_04, type: living_room, trajectories: 1}
      roles.siamese_train: [bathroom_00/t00, bathroom_00/t01, bathroom_01/t00, bathroom_01/t01, living_01/t00,
                            living_01/t01, office_00/t00, office_00/t01, office_01/t00, office_01/t01]
  paper_pairs:
    description: "the paper's pair sampling: no hard negatives, positives at any lag"
    set: {shards.hard_negative_share: 0.0, shards.positive_min_gap_s: 0}
  clean_depth:
    description: "noise-free synthetic depth for training, validation, calibration and evaluation renders"
    set: {siamese.train_noise: false, eval.depth_noise: false}
  fp32:
    description: "Siamese training, validation and descriptors in fp32 (issue 16: is bf16 harmless?)"
    set: {siamese.precision: fp32}
  more_rooms:
    description: "part 4: twice ten_traj's training data from twice the rooms (5 new rooms, 2 trajectories each: 20 trajectories in 10 rooms), against ten_traj"
    compare_to: ten_traj
    set:
      scenes:
        - {name: bathroom_00, type: bathroom}
        - {name: bathroom_01, type: bathroom}
        - {name: bathroom_02, type: bathroom}
        - {name: bathroom_03, type: bathroom}
        - {name: bathroom_04, type: bathroom}
        - {name: living_00, type: living_room, trajectories: 6, room_size: {x: [5.0, 6.5], y: [4.5, 6.0]}}
        - {name: living_01, type: living_room}
        - {name: living_02, type: living_room}
        - {name: living_03, type: living_room}
        - {name: office_00, type: office}
        - {name: office_01, type: office}
        - {name: office_02, type: office}
        - {name: office_03, type: office, trajectories: 1}
        - {name: living_04, type: living_room, trajectories: 1}
        - {name: office_04, type: office}
        - {name: office_05, type: office}
      roles.siamese_train: [bathroom_00/t00, bathroom_00/t01, bathroom_01/t00, bathroom_01/t01,
                            bathroom_03/t00, bathroom_03/t01, bathroom_04/t00, bathroom_04/t01,
                            living_01/t00, living_01/t01, living_03/t00, living_03/t01,
                            office_00/t00, office_00/t01, office_01/t00, office_01/t01,
                            office_04/t00, office_04/t01, office_05/t00, office_05/t01]
  fp32_seed:
    description: "issue 16: fp32 with another Siamese seed (siamese.seed 7), against fp32: the seed-to-seed spread that |bf16 - fp32| is judged by"
    set: {siamese.precision: fp32, siamese.seed: 7}
    compare_to: fp32
  bf16_seed:
    description: "issue 16: bf16 (the default) with another Siamese seed (siamese.seed 7), against the default: bf16's own seed-to-seed spread"
    set: {siamese.seed: 7}
# issue 16's question: is |bf16 - fp32| within the spread of two runs with different Siamese seeds (two fp32
# seeds; two bf16 seeds)?
judge:
  - {effect: fp32, noise: fp32_seed}
  - {effect: fp32, noise: bf16_seed}
