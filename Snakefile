# synthloc: synthetic depth -> Siamese/PoseNet learning -> RGB-D place recognition and relocalisation.
# Wiring only: the stages live in workflow/rules/*.smk, their logic in the synthloc package (src/synthloc).

import os
import sys

from snakemake.utils import min_version

from synthloc import config as slconfig
from synthloc.utils import SynthlocError

min_version("9.0")

# absolute, so that --directory elsewhere still finds the embedded default; read by synthloc first so that a YAML
# slip gets a message naming the file and line instead of Snakemake's generic one
DEFAULT_CONFIG = os.path.join(workflow.basedir, "config", "config.yaml")
try:
    slconfig.read_file(DEFAULT_CONFIG)
except SynthlocError as e:
    sys.exit(f"synthloc: invalid configuration: {e}")


configfile: DEFAULT_CONFIG


# the schema (config/schema/config.schema.yaml) fills every default; an error names the key, the value, what was
# expected and the file that set it, in one line
try:
    slconfig.validate(config, sources=slconfig.workflow_sources(DEFAULT_CONFIG, workflow.config_settings))
except SynthlocError as e:
    sys.exit(f"synthloc: invalid configuration: {e}")


include: "workflow/rules/common.smk"
include: "workflow/rules/scenes.smk"
include: "workflow/rules/trajectories.smk"
include: "workflow/rules/render.smk"
include: "workflow/rules/datasets.smk"
include: "workflow/rules/fusion.smk"
include: "workflow/rules/overlap.smk"
include: "workflow/rules/revisit_gap.smk"
include: "workflow/rules/shards.smk"
include: "workflow/rules/siamese.smk"
include: "workflow/rules/descriptors.smk"
include: "workflow/rules/joint.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/posenet.smk"
include: "workflow/rules/scan.smk"
include: "workflow/rules/previews.smk"
include: "workflow/rules/report.smk"


rule all:
    default_target: True
    input:
        all_targets,
