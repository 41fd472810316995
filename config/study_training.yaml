# The training study (issue 24, parts 2 and 3): does any training choice make the depth net beat its own
# initialisation on the unseen validation room? Each variant changes one group of `siamese` keys from the default
# (the reference, the default run) and is judged ONLY on data no evaluation sequence is: the validation room's
# ROC-AUC with its moving-block interval and the paired trained - untrained difference (OUT_validation.csv,
# synthloc.validate_siamese), and the calibration sequence's Depth / joint AP and F1 (`roles: [calibration]`: the
# evaluation sequences are rendered and evaluated by the run but never compared here).
#   python -m synthloc.study check config/study_training.yaml      # every variant's config validated, seconds
#   python -m synthloc.study run config/study_training.yaml --cores 2
#   python -m synthloc.study table config/study_training.yaml --out docs/study_training
# Every variant names its loss: config/config.yaml's default became triplet by this study (2026-12-21), and the
# variants were run, and are compared, against the contrastive reference.
# Each variant's folder (study/training/<variant>) starts as a copy of the reference's, so only Siamese training
# and what follows it reruns (renders, overlap and shards are the reference's). Costs on the 2-core machine
# (config/README.md "siamese", bench/bench_siamese_backbone.py): an AlexNet variant ~ the default's training time
# (2x for iters_2x), an EfficientNet-Lite0 variant ~8x it (several hours at 2000 iterations): run those
# with `--only` on a GPU or overnight.
base: [config/config.yaml]
workdir: study/training
reference: default
targets: [evaluate_place_recognition]
roles: [calibration]
variants:
  default:
    description: "the reference (the default until this study chose triplet): AlexNet width 0.5 at 112 px from random init, contrastive loss, 1600 iterations, lr 0.01"
    set: {siamese.loss: contrastive}
    targets: [all]
  iters_2x:
    description: "twice the iterations (3200; the rate steps at the same fraction): is the default under-trained?"
    set: {siamese.iterations: 3200, siamese.loss: contrastive}
  lr_low:
    description: "learning rate / 3 (0.00333)"
    set: {siamese.lr: 0.00333, siamese.loss: contrastive}
  lr_high:
    description: "learning rate x 3 (0.03)"
    set: {siamese.lr: 0.03, siamese.loss: contrastive}
  triplet:
    description: "triplet loss (semi-hard negatives mined in the batch over known labels, margin 0.2 on unit vectors)"
    set: {siamese.loss: triplet}
  triplet_hardest:
    description: "triplet loss with the hardest known negative, against semi-hard"
    set: {siamese.loss: triplet, siamese.triplet_mining: hardest}
    compare_to: triplet
  multi_similarity:
    description: "multi-similarity loss (Wang et al. 2019: alpha 2, beta 50, lambda 0.5, epsilon 0.1) on the batch's known labels"
    set: {siamese.loss: multi_similarity}
  ms_same_room_only:
    description: "multi-similarity without cross-room negatives (only the pair table's labels), against multi_similarity"
    set: {siamese.loss: multi_similarity, siamese.cross_room_negatives: false}
    compare_to: multi_similarity
  effnet_random:
    description: "EfficientNet-Lite0 branch on HHA from random init (contrastive): the architecture alone"
    set: {siamese.backbone: efficientnet_lite0, siamese.init: random, siamese.loss: contrastive}
  effnet_imagenet:
    description: "EfficientNet-Lite0 fine-tuned from the wheel's ImageNet weights (Gupta et al. 2014 on HHA), against effnet_random; its untrained baseline is the ImageNet net"
    set: {siamese.backbone: efficientnet_lite0, siamese.init: imagenet, siamese.loss: contrastive}
    compare_to: effnet_random
  effnet_imagenet_ms:
    description: "EfficientNet-Lite0 from ImageNet with the multi-similarity loss, against effnet_imagenet"
    set: {siamese.backbone: efficientnet_lite0, siamese.init: imagenet, siamese.loss: multi_similarity}
    compare_to: effnet_imagenet
  seed_7:
    description: "the default with another Siamese seed (siamese.seed 7): the seed-to-seed spread each effect is judged by"
    set: {siamese.seed: 7, siamese.loss: contrastive}
judge:
  - {effect: iters_2x, noise: seed_7}
  - {effect: lr_low, noise: seed_7}
  - {effect: lr_high, noise: seed_7}
  - {effect: triplet, noise: seed_7}
  - {effect: multi_similarity, noise: seed_7}
