# siamese stage: the depth Siamese net (HHA frames) and, unless Places weights are given, the RGB Siamese net
# (synthetic RGB renders), trained on the balanced overlap pairs of the shards stage.

from synthloc.siamese import MODALITY_OF_NET, net_config, siamese_seed


rule train_siamese:
    input:
        train=shard_file("pairs/train"),
        val=shard_file("pairs/val"),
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
        code=code("siamese", "schema", "shards", "nets.alexnet", "nets.efficientnet", "precision"),
    script:
        "../scripts/train_siamese.py"


# the validation ROC-AUC of the trained and the untrained net with moving-block intervals and their paired
# difference (synthloc.validate_siamese, as the studies measure it): what the report's Siamese section shows
rule validate_siamese:
    input:
        model=siamese_file("model.pt"),
        init=siamese_file("init.pt"),
        val=shard_file("pairs/val"),
        frames=lambda wc: [frames_file(MODALITY_OF_NET[wc.net], k=k) for k in PLAN.siamese_val()],
        info=lambda wc: [frames_file(MODALITY_OF_NET[wc.net], "json", k=k) for k in PLAN.siamese_val()],
        gap=revisit_gap_file() if PLAN.needs_revisit_gap() else [],
    output:
        csv=report(
            siamese_file("validation.csv"),
            caption="../report/siamese_validation.rst",
            category="Siamese",
            subcategory="{net} net",
        ),
    log:
        log_of("validate_siamese", "{net}"),
    benchmark:
        bench_of("validate_siamese", "{net}")
    wildcard_constraints:
        net="depth|rgb",
    conda:
        "../../envs/learning.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        ids=[k.id for k in PLAN.siamese_val()],
        eval=config["eval"],
        seed=config["seed"],
        code=code("validate_siamese", "siamese", "blockboot", "nets.alexnet", "nets.efficientnet"),
    script:
        "../scripts/validate_siamese.py"


TARGETS["siamese"] = [
    siamese_file(f, net)
    for net in PLAN.siamese_nets()
    for f in ("model.pt", "train_log.csv", "loss.png", "validation.csv")
]


rule siamese:
    input:
        stage_targets("siamese"),
