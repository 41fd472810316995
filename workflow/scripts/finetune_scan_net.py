from synthloc.smk import stage

stage(snakemake)  # the rule's entry: synthloc.stage.STAGES
