from synthloc.scan.run import run_scan
from synthloc.smk import run


def main(smk):
    block = dict(smk.params.block)
    if smk.input.get("net"):  # the depth_net descriptor's model: the configured file or the run's depth net
        block["net"] = str(smk.input.net)
    run_scan(smk.input.map, smk.input.query, smk.output.run, block, smk.threads, dict(smk.params.checks))


run(snakemake, main)
