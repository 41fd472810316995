# siamese stage: the depth Siamese net (HHA frames) and, unless Places weights are given, the RGB Siamese net
# (synthetic RGB renders), trained on the balanced overlap pairs of the shards stage.

from synthloc.siamese import MODALITY_OF_NET, net_config, siamese_seed


rule train_siamese:
    input:
        train=res("shards/pairs/train"),
        val=res("shards/pairs/val"),
        frames=lambda wc: [frames_file(MODALITY_OF_NET[wc.net], k=k) for k in PLAN.siamese_train() + PLAN.siamese_val()],
    output:
        model=siamese_file("model.pt"),
        log=report(
            siamese_file("train_log.csv"),
            caption="../report/siamese_loss.rst",
            category="Siamese",
            subcategory="{net} net",
        ),
        png=report(
            siamese_file("loss.png"), caption="../report/siamese_loss.rst", category="Siamese", subcategory="{net} net"
        ),
        timing=siamese_file("timing.json"),
        init=siamese_file("init.pt"),  # the weights at the seeded initialisation: the Depth-untrained baseline  # wall-clock figures, kept out of the model and log: reruns are byte-identical
    log:
        log_of("train_siamese", "{net}"),
    benchmark:
        bench_of("train_siamese", "{net}")
    wildcard_constraints:
        net="depth|rgb",
    conda:
        "../../envs/learning.yaml"
    threads: workflow.cores
    resources:
        mem_mb=4000,
        runtime=lambda wc: 20 if net_config(config["siamese"], wc.net)["iterations"] <= 5000 else 48 * 60,
        gpu=1,
    params:
        ids=[k.id for k in PLAN.siamese_train() + PLAN.siamese_val()],
        siamese=lambda wc: net_config(config["siamese"], wc.net),
        seed=siamese_seed(config),
        device=config["device"],
        ckpt=lambda wc: siamese_file("ckpt", wc.net),
        code=code("siamese", "schema", "shards", "nets.alexnet", "precision"),
    script:
        "../scripts/train_siamese.py"


TARGETS["siamese"] = [
    siamese_file(f, net) for net in PLAN.siamese_nets() for f in ("model.pt", "train_log.csv", "loss.png")
]


rule siamese:
    input:
        stage_targets("siamese"),
