# tqpipe — TianQin tilt-to-length study. Thin entry point: rules live in workflow/rules/.
#   snakemake --cores 2                                  # full reproduction
#   snakemake --cores 2 --configfile config/ci.yaml      # reduced DAG (CI)
#   snakemake --cores 2 --configfile config/sensitivity.yaml   # 6 h study + parameter sweep
#   snakemake --cores 2 --configfile config/monte_carlo.yaml   # 6 h, 20 seeds

configfile: "config/config.yaml"

# the HTML report: snakemake --report results/report.html (captions in workflow/report/)
report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
if IMPORTED:  # input.lisainstrument: one import rule instead of the simulation
    include: "workflow/rules/import.smk"
else:
    include: "workflow/rules/orbits.smk"
    include: "workflow/rules/jitter.smk"
    include: "workflow/rules/measurements.smk"
include: "workflow/rules/tdi.smk"
include: "workflow/rules/estimate.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/budget.smk"
include: "workflow/rules/sweep.smk"
include: "workflow/rules/monte_carlo.smk"
include: "workflow/rules/gw.smk"


rule all:
    input:
        all_outputs(),
        sensitivity_outputs(),
        mc_outputs(),
    default_target: True
